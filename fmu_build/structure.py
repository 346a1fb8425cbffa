"""Finds the FMU's true variable dependencies by probing a compiled instance.

Continuous-time dependencies come from the exact directional derivatives (an
entry that is structurally zero is exactly 0.0 in forward mode), at several
random points with every wind profile active so that no dependency hides.
Initialization dependencies come from perturbing each known (inputs, exact
states, parameters; array parameters as one group) and re-initializing: a
structurally independent unknown comes out bit-identical."""

from __future__ import annotations

import numpy as np

from towcable.fmi import FMUInstance
from towcable.fmu_build.model_description import initial_unknowns
from towcable.model import VariableTable

# Every wind profile active over the whole cable, so that x-dependence shows.
PROBE_PARAMETERS = {
    "wind_speed": 2.0, "wind_pulse_A": 4.0, "wind_pulse_x0": -3000.0, "wind_pulse_x1": 5000.0,
    "wind_table_n": 5,
    **{f"wind_table_x[{i + 1}]": x for i, x in enumerate([-3000.0, -1000.0, 0.0, 1000.0, 3000.0])},
    **{f"wind_table_v[{i + 1}]": v for i, v in enumerate([1.0, -2.0, 3.0, -1.0, 2.0])},
}


def continuous_dependencies(fmu: FMUInstance, table: VariableTable, points: int = 3,
                            seed: int = 1) -> dict[str, list[str]]:
    """Outputs and derivatives -> the states and inputs they depend on."""
    rng = np.random.default_rng(seed)
    unknowns = [v.name for v in table.derivatives + table.outputs]
    knowns = [v.name for v in table.states + table.inputs]
    nonzero = np.zeros((len(unknowns), len(knowns)), dtype=bool)
    n = table.n
    fmu.initialize(PROBE_PARAMETERS)
    for _ in range(points):
        x = fmu.x0.copy()
        x[0] += rng.uniform(-500.0, 500.0)
        x[2:4] += rng.uniform(-5.0, 5.0, 2)
        x[4:4 + n] += rng.uniform(-0.3, 0.3, n)
        x[4 + n:4 + 2 * n] = rng.uniform(-0.1, 0.1, n)
        x[4 + 2 * n] = rng.uniform(50.0, 150.0)
        x[5 + 2 * n] = rng.uniform(-3.0, 3.0)
        u = rng.uniform(-1.0, 1.0, fmu.nu)
        fmu.set_point(x, u)
        for k, known in enumerate(knowns):
            e = np.zeros(1)
            e[0] = 1.0
            nonzero[:, k] |= fmu.directional(unknowns, [known], e) != 0.0
    fmu.initialize()
    return {u: [knowns[k] for k in np.flatnonzero(nonzero[i])] for i, u in enumerate(unknowns)}


def _perturbed(v, value):
    if v.type == "Boolean":
        return not value
    if v.type == "Integer":  # a value that changes which table entries are used
        return 1 if value > 1 else value + 1
    return value * (1.0 + 1e-3) + 1e-3


def initial_dependencies(fmu: FMUInstance, table: VariableTable) -> dict[str, list[str]]:
    """Initial unknowns (outputs, derivatives, equilibrium angles) -> the knowns they depend on."""
    unknowns = [v.name for v in initial_unknowns(table)]
    base = {v.name: v.start for v in table.parameters}
    base.update(PROBE_PARAMETERS)
    start = {v.name: v.start for v in table.states if v.start != "equilibrium"}
    start.update({"l1_dot": 0.5})
    inputs = {v.name: 0.1 for v in table.inputs}

    def evaluate(params: dict, states: dict, ins: dict) -> np.ndarray:
        fmu.initialize({**{k: params[k] for k in params if k != "start_at_equilibrium"}, **states, **ins,
                        "start_at_equilibrium": params["start_at_equilibrium"]})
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
        if "wind_table_x[1]" in members:  # keep the table increasing: shift it as a whole
            for name in members:
                params[name] = base[name] + 1.0
        changed = evaluate(params, states, ins) != reference
        for i in np.flatnonzero(changed):
            depends[unknowns[i]].extend(members)
    fmu.initialize()
    return depends
