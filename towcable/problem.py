"""The paper's snatch-pickup problem, built from a scenario, solved and verified.

One phase per pickup, free durations; at each phase end the tip is on the target with
zero reel rate; the payload is added to the tip mass at the event; the tip stays above
terrain + clearance at every node and RK4 step end; l1 >= l1_min."""

from __future__ import annotations

import math
import os

import numpy as np

from towcable.fmu_build import build_fmu
from towcable.optimizer.transcription import OCP, Constraint, Phase, Transcription
from towcable import scenario as scn
from towcable.model.cable_fmu import CableFMU
from towcable.terrain import smooth_pieces

MAX_STEP_S = 0.25  # first RK4 step bound when the scenario leaves steps_per_interval to us
# RK4 is stable for |dt lambda| up to about 2.8 on the imaginary axis; the margin covers the
# faster swing of a shortened first link.
STABLE_DT_LAMBDA = 1.5


def _equal(signal: str, target: float, scale: float) -> Constraint:
    return Constraint(f"{signal} = {target:g}", [signal], lambda y: (y[0] - target, np.ones(1)), 0.0, 0.0, scale)


def build(s: dict, fmu: CableFMU | None = None, steps: int | None = None) -> tuple[Transcription, CableFMU]:
    """The transcription of scenario s; `steps` overrides the RK4 steps per interval."""
    params = scn.fmu_parameters(s)
    start = scn.fmu_start(s)
    if fmu is None:
        fmu = CableFMU(build_fmu(s["cable"]["n_links"]), params, start)
    x0 = fmu.x0.copy()
    solver = s["solver"]
    V = s["aircraft"]["speed"]
    tip_x = fmu.outputs_at(x0, np.zeros(fmu.nu), ["x_tip"])[0]
    phases = []
    mass = s["body"]["mass"]
    prev_x = tip_x
    for pk in s["pickup"]:
        guess = max((pk["x"] - prev_x) / V, solver["phase_duration_min"] * 1.5)
        guess = min(guess, solver["phase_duration_max"] * 0.9)
        terminal = [_equal("x_tip", pk["x"], 10.0), _equal("h_tip", pk["h"], 10.0), _equal("l1_dot", 0.0, 1.0)]
        phases.append(Phase(solver["intervals_per_phase"], guess,
                            (solver["phase_duration_min"], solver["phase_duration_max"]), {"m_end": mass}, terminal))
        mass += pk["payload_mass"]
        prev_x = pk["x"]
    clearance = s["terrain"]["clearance"]

    def above(piece):
        def g(y):
            h, slope = piece(y[0])
            return y[1] - h, np.array([-slope, 1.0])
        return g

    path = [Constraint(f"tip above terrain ({i + 1})", ["x_tip", "h_tip"], above(piece), clearance, math.inf, 10.0)
            for i, piece in enumerate(smooth_pieces(s["terrain"]))]
    path.append(Constraint("l1 >= l1_min", ["l1"], lambda y: (y[0], np.ones(1)), solver["l1_min"], math.inf, 10.0))
    if math.isfinite(solver["l1_dot_max"]):
        path.append(Constraint("|l1_dot| <= max", ["l1_dot"], lambda y: (y[0], np.ones(1)),
                               -solver["l1_dot_max"], solver["l1_dot_max"], 1.0))
    if math.isfinite(solver["tension_min"]):
        path.append(Constraint("tension >= min", ["tension"], lambda y: (y[0], np.ones(1)),
                               solver["tension_min"], math.inf, 100.0))
    steps = steps or solver["steps_per_interval"]
    if steps == 0:
        longest = max(ph.duration_guess for ph in phases) / solver["intervals_per_phase"]
        fastest = float(np.max(np.abs(np.linalg.eigvals(fmu.jacobian(x0, np.zeros(fmu.nu))[1]))))
        dt = min(MAX_STEP_S, STABLE_DT_LAMBDA / fastest) if fastest > 0 else MAX_STEP_S
        steps = max(2, math.ceil(longest / dt))
    bounds = {"l1": (solver["l1_min"], math.inf)}
    if math.isfinite(solver["l1_dot_max"]):
        bounds["l1_dot"] = (-solver["l1_dot_max"], solver["l1_dot_max"])

    ocp = OCP(fmu=fmu, control="u_reel", x_initial=x0, phases=phases, path=path,
              control_kind=solver["control"], control_bounds=(-solver["u_reel_max"], solver["u_reel_max"]),
              state_bounds=bounds, steps_per_interval=steps,
              rates={"x_tip": "vx_tip", "h_tip": "vh_tip", "l1": "l1_dot", "l1_dot": "u_reel"},
              workers=solver["workers"] or min(4, os.cpu_count() or 1))
    return Transcription(ocp), fmu


def phase_grids(tr: Transcription, z: np.ndarray) -> list[dict]:
    """Per phase: node times (s), node states, control values at the nodes."""
    out, t = [], 0.0
    for p in range(tr.P):
        T = z[tr.T0 + p]
        N = tr.N[p]
        g0 = int(tr.node0[p])
        times = t + np.linspace(0.0, T, N + 1)
        states = np.array([z[tr.node_slice(g0 + k)] for k in range(N + 1)])
        u = z[int(tr.u0[p]):int(tr.u0[p]) + tr.nu_phase[p]]
        out.append({"t": times, "x": states, "u": u, "duration": T})
        t += T
    return out


def control_function(phase: dict, kind: str):
    """u_reel(t) of one phase of a plan (vectorized over t): linear between the node
    values, or constant over each interval."""
    t_nodes, u = np.asarray(phase["t"]), np.asarray(phase["u"])
    if kind == "linear":
        return lambda t: np.interp(t, t_nodes, u)
    h = t_nodes[1] - t_nodes[0]
    return lambda t: u[np.clip(((np.asarray(t) - t_nodes[0]) / h).astype(int), 0, len(u) - 1)]
