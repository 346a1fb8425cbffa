"""The shooting NLP's initial guess without a plan: zero control, the phase durations as
guessed, the node states on the trajectory of that control."""

from __future__ import annotations

import numpy as np

from towcable.fmi.integrator import ControlTable, integrate
from towcable.optimizer.layout import Layout
from towcable.optimizer.phase_model import PhaseModel
from towcable.optimizer.ocp import OCP

GUESS_RTOL = 1e-6  # relative tolerance of the zero-control trajectory of the initial guess


def zero_control_guess(ocp: OCP, layout: Layout, phase_model: PhaseModel) -> np.ndarray:
    """z at zero control and the guessed durations, its nodes on that control's trajectory
    (through each phase's jump map at its end). Integrated adaptively: the RK4 steps are
    chosen for the optimum's path and can be unstable along one so far from it."""
    z = np.zeros(layout.size)
    x = np.array(ocp.x_initial, dtype=float)
    z[layout.node_columns(0)] = x
    for p, ph in enumerate(ocp.phases):
        z[layout.duration_column(p)] = ph.duration_guess
        phase_model.set_phase(p)
        t = ph.duration_guess * layout.node_fractions[p]
        zero = ControlTable(tuple(ocp.controls), t[[0, -1]], np.zeros((2, layout.controls)))
        states, _ = integrate(ocp.model, x, t, zero, phase_model.inputs, GUESS_RTOL)
        if ph.jump:
            states[-1] = phase_model.jumped(p, states[-1], np.zeros(layout.controls))
        z[layout.state_columns(layout.phase_nodes(p)[1:])] = states[1:]
        x = states[-1]
    return z
