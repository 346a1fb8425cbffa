"""Finds an FMU's true variable dependencies by probing a compiled instance.

Continuous-time dependencies come from the exact directional derivatives (an
entry that is structurally zero is exactly 0.0 in forward mode), at several
random points. Initialization dependencies come from perturbing each known
(inputs, exact states, parameters; array parameters as one group) and
re-initializing: a structurally independent unknown comes out bit-identical.
A Probe says where to look, so that no dependency hides behind a zero."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from towcable.fmi import FMUInstance
from towcable.fmu_build.model_description import initial_unknowns
from towcable.model import VariableTable

Sampler = Callable[[np.random.Generator, FMUInstance], tuple[np.ndarray, np.ndarray]]


def around_start(rng: np.random.Generator, fmu: FMUInstance) -> tuple[np.ndarray, np.ndarray]:
    """A state within half a nominal value of the start, inputs in [-1, 1]."""
    return fmu.x0 + fmu.nominals * rng.uniform(-0.5, 0.5, fmu.nx), rng.uniform(-1.0, 1.0, fmu.nu)


@dataclass(frozen=True)
class Probe:
    """Where to probe a model's dependencies."""

    parameters: dict = field(default_factory=dict)  # parameter values with every effect active
    starts: dict = field(default_factory=dict)  # state start values for the initialization probe
    sample: Sampler = around_start  # the random points of the continuous-time probe


def continuous_dependencies(fmu: FMUInstance, table: VariableTable, probe: Probe = Probe(), points: int = 3,
                            seed: int = 1) -> dict[str, list[str]]:
    """Outputs and derivatives -> the states and inputs they depend on."""
    rng = np.random.default_rng(seed)
    unknowns = [v.name for v in table.derivatives + table.outputs]
    knowns = [v.name for v in table.states + table.inputs]
    nonzero = np.zeros((len(unknowns), len(knowns)), dtype=bool)
    fmu.initialize(probe.parameters)
    for _ in range(points):
        fmu.set_point(*probe.sample(rng, fmu))
        for k, known in enumerate(knowns):
            nonzero[:, k] |= fmu.directional(unknowns, [known], np.ones(1)) != 0.0
    fmu.initialize()
    return {u: [knowns[k] for k in np.flatnonzero(nonzero[i])] for i, u in enumerate(unknowns)}


def _perturbed(v, value):
    if v.type == "Boolean":
        return not value
    if v.type == "Integer":  # a value that changes which table entries are used
        return 1 if value > 1 else value + 1
    return value * (1.0 + 1e-3) + 1e-3


def initial_dependencies(fmu: FMUInstance, table: VariableTable, probe: Probe = Probe()) -> dict[str, list[str]]:
    """Initial unknowns (outputs, derivatives, states computed at initialization) -> the
    knowns they depend on."""
    unknowns = [v.name for v in initial_unknowns(table)]
    base = {v.name: v.start for v in table.parameters}
    base.update(probe.parameters)
    start = {v.name: v.start for v in table.states if v.start != "equilibrium"}
    start.update(probe.starts)
    inputs = {v.name: 0.1 for v in table.inputs}

    def evaluate(params: dict, states: dict, ins: dict) -> np.ndarray:
        fmu.initialize({**params, **states, **ins})
        return fmu.get(unknowns)

    reference = evaluate(base, start, inputs)
    groups: dict[str, list[str]] = {}
    for v in table.parameters + [s for s in table.states if s.name in start] + table.inputs:
        groups.setdefault(v.base if v.index is not None and v.kind == "parameter" else v.name, []).append(v.name)
    depends = {u: [] for u in unknowns}
    for members in groups.values():
        params, states, ins = dict(base), dict(start), dict(inputs)
        for name in members:
            v = table[name]
            target = params if v.kind == "parameter" else states if v.kind == "state" else ins
            target[name] = _perturbed(v, target[name])
        changed = evaluate(params, states, ins) != reference
        for i in np.flatnonzero(changed):
            depends[unknowns[i]].extend(members)
    fmu.initialize()
    return depends
