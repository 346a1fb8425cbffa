"""The FMU evaluated at points of a phase: each phase's tunables set before its points,
the signals the NLP reads at nodes, and a phase's event (its jump map and the signals its
event constraints read) at the state its last interval ends in."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from towcable.optimizer.layout import Layout, NodePoint
from towcable.optimizer.ocp import OCP, Discretisation
from towcable.optimizer.shooting import Interval


@dataclass(frozen=True)
class Jump:
    """A phase's event map: the phase, its last interval and the states that jump there."""

    phase: int
    interval: int
    states: tuple[int, ...]


def recorded_signals(ocp: OCP, disc: Discretisation) -> list[str]:
    """The signals the shooting records, sorted: those of the path, terminal and penalty
    terms, the rates of the path's, and the discretisation's error signals."""
    path_signals = {name for c in ocp.path for name in c.signals}
    path_signals |= {ocp.rates[name] for name in path_signals if name in ocp.rates}
    return sorted(path_signals | set(disc.error_signals)
                  | {name for ph in ocp.phases for c in (*ph.terminal, *ph.penalties) for name in c.signals})


def event_signals(ocp: OCP) -> list[list[str]]:
    """Per phase, the signals read at its event: its jump's outputs, then the event
    constraints' other signals."""
    return [list(dict.fromkeys([*ph.jump.values(), *(name for c in ph.event for name in c.signals)]))
            for ph in ocp.phases]


def jumps(ocp: OCP, layout: Layout) -> tuple[Jump, ...]:
    """Every phase's jump map, for the phases that have one."""
    states = ocp.model.state_names
    return tuple(Jump(p, int(layout.last_intervals[p]), tuple(states.index(name) for name in ph.jump))
                 for p, ph in enumerate(ocp.phases) if ph.jump)


def _complete_tunables(ocp: OCP) -> list[dict]:
    """Every phase's tunables, each naming every tunable any phase sets (a phase that
    leaves one out has it at its start value), so no phase inherits another's."""
    model = ocp.model
    names = {name for ph in ocp.phases for name in (*ph.tunables, *ph.jump_tunables)}
    start = {name: model.start_values.get(name, float(model.variable(name).start or 0.0)) for name in names}
    return [{**start, **ph.tunables} for ph in ocp.phases]


class PhaseModel:
    """The OCP's model at nodes and events, through `interval` (the shooting interval that
    records the NLP's signals)."""

    def __init__(self, ocp: OCP, interval: Interval):
        self.ocp = ocp
        self.interval = interval
        self.signal_names = list(interval.signals)
        self.signal_index = {name: i for i, name in enumerate(self.signal_names)}
        self.inputs = ocp.input_vector()  # the fixed inputs, the controls at 0
        self.control_index = [ocp.model.input_names.index(name) for name in ocp.controls]
        self.phase_tunables = _complete_tunables(ocp)

    def set_phase(self, p: int) -> None:
        """Sets phase p's tunables on the model (each phase's evaluation sets its own)."""
        if self.phase_tunables[p]:
            self.ocp.model.set_tunable(self.phase_tunables[p])

    def at_nodes(self, points: Sequence[NodePoint], z: np.ndarray, derivatives: bool):
        """The signals (k, ns) at these nodes and, when derivatives, their Jacobian wrt each
        node's (x, u) (k, ns, nx + nc), a batch per phase with its tunables."""
        nx, ns = self.ocp.model.nx, len(self.signal_names)
        values = np.zeros((len(points), ns))
        jacobian = np.zeros((len(points), ns, nx + len(self.ocp.controls))) if derivatives else None
        phases = np.array([point.phase for point in points])
        for p in np.unique(phases):
            which = np.flatnonzero(phases == p)
            self.set_phase(int(p))
            x = np.array([z[points[i].node * nx:(points[i].node + 1) * nx] for i in which])
            uc = np.array([z[points[i].columns[nx:]] for i in which])
            phase_values, on_states, on_controls = self.interval.signals_batch(x, uc, derivatives)
            values[which] = phase_values
            if derivatives:
                jacobian[which] = np.concatenate([on_states, on_controls], axis=2)
        return values, jacobian

    def at_event(self, p: int, x: np.ndarray, uc: np.ndarray, names: list[str], derivatives: bool):
        """The named signals at phase p's event, at the state x before it and the controls uc
        there, with the phase's tunables and its jump tunables: their values (k,) and (with
        derivatives) their Jacobians wrt x (k, nx) and uc (k, nc), else None."""
        model, phase = self.ocp.model, self.ocp.phases[p]
        model.set_tunable({**self.phase_tunables[p], **phase.jump_tunables})
        u = self.inputs.copy()
        u[self.control_index] = uc
        if not derivatives:
            return model.outputs_at(x, u, names), None, None
        jacobian = model.jacobian(x, u, list(self.ocp.controls), names)
        return jacobian.y, jacobian.C, jacobian.D

    def jumped(self, p: int, x: np.ndarray, uc: np.ndarray) -> np.ndarray:
        """The state after phase p's event, from the state x before it and the controls uc there."""
        jump = self.ocp.phases[p].jump
        after = np.array(x, dtype=float)
        after[[self.ocp.model.state_names.index(name) for name in jump]] = \
            self.at_event(p, x, uc, list(jump.values()), False)[0]
        return after
