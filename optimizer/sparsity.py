"""Structural sparsity of the shooting NLP from the FMU's declared dependencies: which of
an interval's or a node's z columns each state at an interval's end and each signal can
depend on. A state at an interval's end depends on whatever its derivative's dependency
graph reaches from it."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from towcable.optimizer.ocp import Constraint


@dataclass(frozen=True, eq=False)
class Sparsity:
    """Dependency masks over an interval's (x0, u_a, u_b, h) columns and a node's (x, u)
    columns; with a constant control u_b is u_a, so u_b's columns are folded into u_a's."""

    defect: np.ndarray  # (states, states + 2 controls + 1): the interval's end states
    interval_signals: np.ndarray  # (signals, states + 2 controls + 1): signals inside an interval
    node_signals: np.ndarray  # (signals, states + controls): signals at a node


def _derivative_dependencies(model_description, states: list[str], controls: list[str]):
    """Which states and controls each state's derivative depends on, and which derivatives
    are not identically zero (any dependency)."""
    state_index = {name: i for i, name in enumerate(states)}
    control_index = {name: c for c, name in enumerate(controls)}
    on_states = np.zeros((len(states), len(states)), dtype=bool)
    on_controls = np.zeros((len(states), len(controls)), dtype=bool)
    changing = np.zeros(len(states), dtype=bool)
    for unknown in model_description.derivatives:
        i = state_index[unknown.variable.derivative.name]
        dependencies = unknown.dependencies
        changing[i] = dependencies is None or len(dependencies) > 0
        names = states + controls if dependencies is None else [d.name for d in dependencies]
        for name in names:
            if name in state_index:
                on_states[i, state_index[name]] = True
            elif name in control_index:
                on_controls[i, control_index[name]] = True
    return on_states, on_controls, changing


def _signal_dependencies(model_description, signals: list[str], states: list[str], controls: list[str]):
    """Which states and controls each signal (a state, a control or an output) depends on."""
    state_index = {name: i for i, name in enumerate(states)}
    control_index = {name: c for c, name in enumerate(controls)}
    outputs = {u.variable.name: u.dependencies for u in model_description.outputs}
    on_states = np.zeros((len(signals), len(states)), dtype=bool)
    on_controls = np.zeros((len(signals), len(controls)), dtype=bool)
    for k, name in enumerate(signals):
        if name in state_index:
            on_states[k, state_index[name]] = True
            continue
        if name in control_index:
            on_controls[k, control_index[name]] = True
            continue
        dependencies = outputs[name]
        for dependency in (states + controls) if dependencies is None else [d.name for d in dependencies]:
            if dependency in state_index:
                on_states[k, state_index[dependency]] = True
            elif dependency in control_index:
                on_controls[k, control_index[dependency]] = True
    return on_states, on_controls


def _reach(on_states: np.ndarray) -> np.ndarray:
    """The transitive closure of the states' dependency graph, each state reaching itself."""
    reach = np.eye(len(on_states), dtype=bool)
    while True:
        wider = reach | ((on_states.astype(int) @ reach.astype(int)) > 0)
        if np.array_equal(wider, reach):
            return reach
        reach = wider


def sparsity(model, controls: list[str], signals: list[str], jumped_states: list[int], control_kind: str) -> Sparsity:
    """The dependency masks of a model's intervals and nodes. A state an event map sets
    may depend on every state and the controls."""
    model_description, states = model.model_description, model.state_names
    nx, nc = model.nx, len(controls)
    on_states, on_controls, changing = _derivative_dependencies(model_description, states, controls)
    reach = _reach(on_states)
    via_controls = (reach.astype(int) @ on_controls.astype(int)) > 0
    moves = (reach.astype(int) @ changing.astype(int)) > 0
    defect = np.column_stack([reach, via_controls, via_controls, moves])
    defect[jumped_states, :] = True
    signal_states, signal_controls = _signal_dependencies(model_description, signals, states, controls)
    through = (signal_states.astype(int) @ reach.astype(int)) > 0
    signal_via_controls = signal_controls | ((signal_states.astype(int) @ via_controls.astype(int)) > 0)
    signal_duration = (signal_states.astype(int) @ moves.astype(int)) > 0
    interval_signals = np.column_stack([through, signal_via_controls, signal_via_controls, signal_duration])
    if control_kind == "constant":
        defect[:, nx + nc:nx + 2 * nc] = False
        interval_signals[:, nx + nc:nx + 2 * nc] = False
    return Sparsity(defect, interval_signals, np.column_stack([signal_states, signal_controls]))


def constraint_mask(constraint: Constraint, signal_mask: np.ndarray, rates: dict,
                    signal_index: dict[str, int]) -> np.ndarray:
    """The columns a constraint can depend on: those of its signals and of their rates."""
    names = set(constraint.signals) | {rates[n] for n in constraint.signals if n in rates}
    names &= set(signal_index)
    return np.any([signal_mask[signal_index[n]] for n in names], axis=0)
