"""Independent check of a plan: re-simulate its control with fmpy's CVode at tight
tolerance, phase by phase (the payload added between phases), and measure the miss at
each target and the clearance over the terrain along the whole path."""

from __future__ import annotations

import numpy as np

from towcable.model import VariableTable
from towcable import scenario as scn
from towcable.pickup import control_function
from towcable.simulate import simulate
from towcable.terrain import profile

SAMPLE_S = 0.005  # the control is handed to fmpy as a staircase of its averages over steps this long
MISS_LIMIT_M = 0.1
CLEARANCE_SLACK_M = 0.01


def _staircase(t0: float, t1: float, u_of_t) -> tuple[np.ndarray, np.ndarray]:
    """Piecewise-constant input whose steps carry the mean of u over each step (midpoint
    value, exact for a linear control), so fmpy's step handling reproduces it closely."""
    edges = np.linspace(t0, t1, max(2, int(np.ceil((t1 - t0) / SAMPLE_S)) + 1))
    mids = u_of_t(0.5 * (edges[:-1] + edges[1:]))
    t = np.repeat(edges, 2)[1:-1]
    u = np.repeat(mids, 2)
    return t - t0, u


def resimulate(fmu_path, s: dict, grids: list[dict], kind: str, x0: np.ndarray) -> dict:
    n = s["cable"]["n_links"]
    table = VariableTable(n)
    params = scn.fmu_parameters(s)
    mass = s["body"]["mass"]
    x = x0.copy()
    pieces = []
    t_offset = 0.0
    for ph, pk in zip(grids, s["pickup"]):
        t, u = _staircase(ph["t"][0], ph["t"][-1], control_function(ph, kind))
        values = dict(params)
        values["m_end"] = mass
        values["start_at_equilibrium"] = False
        values.update({name: float(v) for name, v in zip(table.state_names, x)})
        r = simulate(fmu_path, n, values, t, u, ph["duration"], output_interval=0.02, rtol=1e-10)
        x = np.array([r[name][-1] for name in table.state_names])
        r = r.copy()
        r["time"] += t_offset
        pieces.append(r)
        t_offset += ph["duration"]
        mass += pk["payload_mass"]
    misses = [float(np.hypot(p["x_tip"][-1] - pk["x"], p["h_tip"][-1] - pk["h"])) for p, pk in zip(pieces, s["pickup"])]
    traj = np.concatenate(pieces)
    clearance = traj["h_tip"] - profile(s["terrain"], traj["x_tip"])
    min_clear = float(np.min(clearance))
    verified = all(m < MISS_LIMIT_M for m in misses) and min_clear >= s["terrain"]["clearance"] - CLEARANCE_SLACK_M
    return {"trajectory": traj, "miss_m": misses, "min_clearance_m": min_clear, "verified": bool(verified),
            "peak_tension_N": float(np.max(traj["tension"])), "min_tension_N": float(np.min(traj["tension"])),
            "max_deflection_m": float(np.max(traj["deflection_max"]))}
