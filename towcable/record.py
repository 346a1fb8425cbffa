"""The messages of a run log, built from a run's objects (and back, for replay)."""

from __future__ import annotations

import os
import sys
from datetime import datetime, timezone

import cyipopt
import fmpy
import numpy as np

import towcable
from towcable.model import VariableTable
from towcable.optimizer.plan import Plan
from towcable.scenario import Scenario
from towcable.terrain import profile

TRAJECTORY_RATE_HZ = 20.0


def identity(given: dict, scenario: dict, fmu_path, sources_sha256: str) -> dict:
    n = scenario["cable"]["n_links"]
    return {
        "scenario_given": given, "scenario": scenario, "fmu_guid": fmpy.read_model_description(str(fmu_path)).guid,
        "fmu_sources_sha256": sources_sha256, "n_links": n, "state_names": VariableTable(n).state_names,
        "versions": {"towcable": towcable.__version__, "fmpy": fmpy.__version__, "cyipopt": cyipopt.__version__,
                     "ipopt": ".".join(str(v) for v in cyipopt.IPOPT_VERSION), "numpy": np.__version__,
                     "python": sys.version.split()[0]},
        "command_line": list(sys.argv), "start_time_utc": datetime.now(timezone.utc).isoformat(),
        "host_cores": os.cpu_count() or 1,
    }


def iteration(rec) -> dict:
    return {"iteration": rec.iteration, "objective": rec.objective, "inf_pr": rec.inf_pr, "inf_du": rec.inf_du,
            "mu": rec.mu, "d_norm": rec.d_norm, "regularization": rec.regularization, "alpha_du": rec.alpha_du,
            "alpha_pr": rec.alpha_pr, "ls_trials": rec.ls_trials, "restoration": rec.restoration,
            "elapsed_s": rec.elapsed_s}


def _time(t: float) -> dict:
    sec = int(np.floor(t))
    return {"sec": sec, "nsec": int(round((t - sec) * 1e9)) % 1_000_000_000}


def entity(t: float, ident: str, lines=(), spheres=()) -> dict:
    return {"timestamp": _time(t), "frame_id": "world", "id": ident, "lifetime": _time(0.0), "frame_locked": False,
            "metadata": [], "arrows": [], "cubes": [], "spheres": list(spheres), "cylinders": [], "lines": list(lines),
            "triangles": [], "texts": [], "models": []}


_POSE = {"position": {"x": 0.0, "y": 0.0, "z": 0.0}, "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}}


def line(points, color, thickness) -> dict:
    return {"type": 0, "pose": _POSE, "thickness": thickness, "scale_invariant": True,
            "points": [{"x": float(x), "y": 0.0, "z": float(h)} for x, h in points],
            "color": dict(zip("rgba", color)), "colors": [], "indices": []}


def sphere(x, h, size, color) -> dict:
    return {"pose": {"position": {"x": float(x), "y": 0.0, "z": float(h)}, "orientation": _POSE["orientation"]},
            "size": {"x": size, "y": size, "z": size}, "color": dict(zip("rgba", color))}


def samples(traj: np.ndarray, plan: Plan, s: Scenario):
    """Trajectory and scene messages at TRAJECTORY_RATE_HZ: (t, trajectory message, SceneUpdate)."""
    n = s.cable.n_links
    state_names = VariableTable(n).state_names
    t_all = traj["time"]
    times = np.arange(t_all[0], t_all[-1] + 1e-9, 1.0 / TRAJECTORY_RATE_HZ)
    idx = np.unique(np.clip(np.searchsorted(t_all, times - 1e-9), 0, len(t_all) - 1))
    xs = np.linspace(min(traj["x_tip"].min(), traj["x_a"].min()) - 50, traj["x_a"].max() + 50, 80)
    ground = list(zip(xs, profile(s.terrain, xs)))
    targets = [sphere(p.x, p.h, 8.0, (0.9, 0.1, 0.1, 1.0)) for p in s.pickup]
    for i in idx:
        row = traj[i]
        t = float(row["time"])
        phase, u = int(plan.phase_index(t)), float(plan.control(t))
        xm = [float(row[f"x[{j}]"]) for j in range(1, n + 1)]
        hm = [float(row[f"h[{j}]"]) for j in range(1, n + 1)]
        ground_h = profile(s.terrain, np.array([row["x_tip"]]))[0]
        msg = {"t": t, "phase": phase, "u_reel": u, "x_tip": float(row["x_tip"]), "h_tip": float(row["h_tip"]),
               "tension": float(row["tension"]), "deflection_max": float(row["deflection_max"]),
               "l1": float(row["l1"]), "l1_dot": float(row["l1_dot"]), "clearance": float(row["h_tip"] - ground_h),
               "x": xm, "h": hm, "state": [float(row[name]) for name in state_names]}
        cable = [(row["x_a"], row["h_a"])] + list(zip(xm, hm))
        scene = {"deletions": [], "entities": [
            entity(t, "cable", lines=[line(cable, (0.1, 0.3, 0.9, 1.0), 3.0)],
                    spheres=[sphere(x, h, 4.0, (0.1, 0.3, 0.9, 1.0)) for x, h in cable[1:]]),
            entity(t, "terrain", lines=[line(ground, (0.4, 0.3, 0.2, 1.0), 2.0)]),
            entity(t, "targets", spheres=targets),
        ]}
        yield t, msg, scene


def trajectory_array(messages: list[dict], state_names: list[str], n: int) -> np.ndarray:
    """The logged trajectory as a structured array like a simulation result."""
    names = ["time", *state_names, "x_tip", "h_tip", "tension", "deflection_max"]
    names += [f"x[{j}]" for j in range(1, n + 1)] + [f"h[{j}]" for j in range(1, n + 1)]
    out = np.zeros(len(messages), dtype=[(name, float) for name in dict.fromkeys(names)])
    for k, m in enumerate(messages):
        out["time"][k] = m["t"]
        for name, v in zip(state_names, m["state"]):
            out[name][k] = v
        for name in ("x_tip", "h_tip", "tension", "deflection_max"):
            out[name][k] = m[name]
        for j in range(n):
            out[f"x[{j + 1}]"][k] = m["x"][j]
            out[f"h[{j + 1}]"][k] = m["h"][j]
    return out
