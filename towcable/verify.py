"""Independent check of a plan: re-simulate its control with fmpy's CVode at tight
tolerance, phase by phase (the payload added between phases), and measure the miss at
each target and the clearance over the terrain along the whole path."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from towcable.model import VariableTable
from towcable.optimizer.plan import Plan
from towcable.scenario import Scenario
from towcable.simulate import SimulationError, simulate
from towcable.terrain import profile

SAMPLE_S = 0.005  # the control is handed to fmpy as a staircase of its averages over steps this long
MISS_LIMIT_M = 0.1
CLEARANCE_SLACK_M = 0.01
RTOL = 1e-10


@dataclass(frozen=True)
class Verification:
    """What the re-simulation found; trajectory is None when it could not be run."""

    trajectory: np.ndarray | None
    miss_m: list = field(default_factory=list)  # per target, m
    min_clearance_m: float = math.nan
    verified: bool = False
    peak_tension_N: float = math.nan
    min_tension_N: float = math.nan
    max_deflection_m: float = math.nan
    error: str | None = None  # why the re-simulation failed

    @classmethod
    def not_run(cls, targets: int, error: str | None = None) -> "Verification":
        return cls(None, [math.nan] * targets, error=error)


def _staircase(t0: float, t1: float, u_of_t) -> tuple[np.ndarray, np.ndarray]:
    """Piecewise-constant input whose steps carry the mean of u over each step (midpoint
    value, exact for a linear control), so fmpy's step handling reproduces it closely."""
    edges = np.linspace(t0, t1, max(2, int(np.ceil((t1 - t0) / SAMPLE_S)) + 1))
    mids = u_of_t(0.5 * (edges[:-1] + edges[1:]))
    t = np.repeat(edges, 2)[1:-1]
    u = np.repeat(mids, 2)
    return t - t0, u


def _phases(fmu_path, s: Scenario, plan: Plan) -> list[np.ndarray]:
    table = VariableTable(s.cable.n_links)
    params = s.fmu_parameters()
    mass = s.body.mass
    x = plan.phases[0].x[0].copy()
    pieces, t_offset = [], 0.0
    for ph, pk in zip(plan.phases, s.pickup):
        t, u = _staircase(ph.t[0], ph.t[-1], lambda tt: ph.control(tt, plan.control_kind))
        values = {**params, "m_end": mass, "start_at_equilibrium": False}
        values.update({name: float(v) for name, v in zip(table.state_names, x)})
        r = simulate(fmu_path, s.cable.n_links, values, t, u, ph.duration, output_interval=0.02, rtol=RTOL).copy()
        x = np.array([r[name][-1] for name in table.state_names])
        r["time"] += t_offset
        pieces.append(r)
        t_offset += ph.duration
        mass += pk.payload_mass
    return pieces


def resimulate(fmu_path, s: Scenario, plan: Plan) -> Verification:
    """Re-runs the plan's control from its initial state; a failed simulation is reported,
    not raised."""
    try:
        pieces = _phases(fmu_path, s, plan)
    except SimulationError as e:
        return Verification.not_run(len(s.pickup), str(e))
    misses = [float(np.hypot(p["x_tip"][-1] - pk.x, p["h_tip"][-1] - pk.h)) for p, pk in zip(pieces, s.pickup)]
    traj = np.concatenate(pieces)
    min_clear = float(np.min(traj["h_tip"] - profile(s.terrain, traj["x_tip"])))
    verified = all(m < MISS_LIMIT_M for m in misses) and min_clear >= s.terrain.clearance - CLEARANCE_SLACK_M
    return Verification(traj, misses, min_clear, bool(verified), float(np.max(traj["tension"])),
                        float(np.min(traj["tension"])), float(np.max(traj["deflection_max"])))
