"""The messages of a run log, built from a run's objects (and back, for replay)."""

from __future__ import annotations

import os
import sys
from datetime import datetime, timezone

import cyipopt
import fmpy
import numpy as np

from towcable.base.version import VERSION
from towcable.fmi import model_description
from towcable.model import CABLE3D_TABLE_PATH, TABLE_PATH, VariableTable
from towcable.optimizer.plan import Plan
from towcable.problem.scenario import Scenario
from towcable.problem.terrain import MAP_KINDS, ground_under_tip, profile

TRAJECTORY_RATE_HZ = 20.0


def _table(scenario: dict) -> VariableTable:
    """The variable table of the cable FMU of a scenario (as to_dict gives it)."""
    cable = scenario["cable"]
    return VariableTable(cable["n_links"], CABLE3D_TABLE_PATH if cable.get("dims", 2) == 3 else TABLE_PATH)


def identity(given: dict, scenario: dict, fmu_path, sources_sha256: str) -> dict:
    n = scenario["cable"]["n_links"]
    return {
        "scenario_given": given, "scenario": scenario, "fmu_guid": model_description(fmu_path).guid,
        "fmu_sources_sha256": sources_sha256, "n_links": n, "state_names": _table(scenario).state_names,
        "versions": {"towcable": VERSION, "fmpy": fmpy.__version__, "cyipopt": cyipopt.__version__,
                     "ipopt": ".".join(str(v) for v in cyipopt.IPOPT_VERSION), "numpy": np.__version__,
                     "python": sys.version.split()[0]},
        "command_line": list(sys.argv), "start_time_utc": datetime.now(timezone.utc).isoformat(),
        "host_cores": os.cpu_count() or 1,
    }


def iteration(rec) -> dict:
    return {"iteration": rec.iteration, "objective": rec.objective, "inf_pr": rec.inf_pr, "inf_du": rec.inf_du,
            "mu": rec.mu, "d_norm": rec.d_norm, "regularization": rec.regularization, "alpha_du": rec.alpha_du,
            "alpha_pr": rec.alpha_pr, "ls_trials": rec.ls_trials, "restoration": rec.restoration,
            "elapsed_s": rec.elapsed_s, "stage": rec.stage}


def _time(t: float) -> dict:
    sec = int(np.floor(t))
    return {"sec": sec, "nsec": int(round((t - sec) * 1e9)) % 1_000_000_000}


def entity(t: float, ident: str, lines=(), spheres=()) -> dict:
    return {"timestamp": _time(t), "frame_id": "world", "id": ident, "lifetime": _time(0.0), "frame_locked": False,
            "metadata": [], "arrows": [], "cubes": [], "spheres": list(spheres), "cylinders": [], "lines": list(lines),
            "triangles": [], "texts": [], "models": []}


_POSE = {"position": {"x": 0.0, "y": 0.0, "z": 0.0}, "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}}


def _point(p) -> dict:
    """A point (x, h) of the vertical plane or (x, y, h) in 3-D, m, in the scene's frame (z up)."""
    x, y, h = (p[0], 0.0, p[1]) if len(p) == 2 else p
    return {"x": float(x), "y": float(y), "z": float(h)}


def line(points, color, thickness) -> dict:
    """A line through points, each (x, h) or (x, y, h) in m."""
    return {"type": 0, "pose": _POSE, "thickness": thickness, "scale_invariant": True,
            "points": [_point(p) for p in points], "color": dict(zip("rgba", color)), "colors": [], "indices": []}


def sphere(x, h, size, color, y: float = 0.0) -> dict:
    return {"pose": {"position": _point((x, y, h)), "orientation": _POSE["orientation"]},
            "size": {"x": size, "y": size, "z": size}, "color": dict(zip("rgba", color))}


TERRAIN_COLOR = (0.4, 0.3, 0.2, 1.0)
MAP_LINE_SPACING_M = 50.0  # a height map's profiles in the scene, across the track
TARGET_COLOR = (0.9, 0.1, 0.1, 1.0)
CABLE_COLOR = (0.1, 0.3, 0.9, 1.0)


def static_scene(t: float, ground: list, scenario: Scenario, more_ground: tuple[list, ...] = ()) -> dict:
    """The SceneUpdate of what does not move, the terrain line (and a height map's further
    lines, more_ground) and the targets: written once, on a topic of its own, which
    Foxglove keeps shown (it shows each topic's last message)."""
    targets = [sphere(p.x, p.h, 8.0, TARGET_COLOR, p.y) for p in scenario.pickup]
    terrain = [line(points, TERRAIN_COLOR, 2.0) for points in (ground, *more_ground)]
    return {"deletions": [], "entities": [entity(t, "terrain", lines=terrain), entity(t, "targets", spheres=targets)]}


def trajectory_scene(traj: np.ndarray, scenario: Scenario) -> dict:
    """The static scene of a trajectory, stamped at its start: the terrain 50 m either side;
    over a height map in 3-D, its profiles every MAP_LINE_SPACING_M across the paths too."""
    xs = np.linspace(min(traj["x_tip"].min(), traj["x_a"].min()) - 50, traj["x_a"].max() + 50, 80)
    more: tuple[list, ...] = ()
    if scenario.terrain.kind in MAP_KINDS and "y_tip" in traj.dtype.names:
        low, high = min(traj["y_tip"].min(), traj["y_a"].min()), max(traj["y_tip"].max(), traj["y_a"].max())
        ys = np.arange(np.floor(low / MAP_LINE_SPACING_M) - 1, np.ceil(high / MAP_LINE_SPACING_M) + 2) * MAP_LINE_SPACING_M
        more = tuple(list(zip(xs.tolist(), [float(y)] * len(xs), profile(scenario.terrain, xs, y).tolist()))
                     for y in ys if y != 0.0)
    return static_scene(float(traj["time"][0]), list(zip(xs.tolist(), profile(scenario.terrain, xs).tolist())),
                        scenario, more)


def samples(traj: np.ndarray, plan: Plan, scenario: Scenario):
    """Trajectory and cable-scene messages at TRAJECTORY_RATE_HZ: (t, trajectory message, SceneUpdate)."""
    n = scenario.cable.n_links
    state_names = _table(scenario.to_dict()).state_names
    t_all = traj["time"]
    times = np.arange(t_all[0], t_all[-1] + 1e-9, 1.0 / TRAJECTORY_RATE_HZ)
    rows = traj[np.unique(np.clip(np.searchsorted(t_all, times - 1e-9), 0, len(t_all) - 1))]
    named = ("x_tip", "h_tip", "tension", "deflection_max", "l1", "l1_dot")
    t = rows["time"]
    columns = {name: rows[name].tolist() for name in named}
    phase, u = plan.phase_index(t).tolist(), np.asarray(plan.control(t), dtype=float).tolist()
    clearance = (rows["h_tip"] - ground_under_tip(scenario.terrain, rows)).tolist()
    xm = np.column_stack([rows[f"x[{j}]"] for j in range(1, n + 1)]).tolist()
    hm = np.column_stack([rows[f"h[{j}]"] for j in range(1, n + 1)]).tolist()
    three_d = scenario.cable.dims == 3
    ym = np.column_stack([rows[f"y[{j}]"] if three_d else np.zeros(len(t)) for j in range(1, n + 1)]).tolist()
    state = np.column_stack([rows[name] for name in state_names]).tolist()
    x_a, h_a = rows["x_a"].tolist(), rows["h_a"].tolist()
    y_a = rows["y_a"].tolist() if three_d else [0.0] * len(t)
    y_tip = rows["y_tip"].tolist() if three_d else None
    for i, ti in enumerate(t.tolist()):
        msg = {"t": ti, "phase": phase[i], "u_reel": u[i], **{name: columns[name][i] for name in named},
               "clearance": clearance[i], "x": xm[i], "h": hm[i], "state": state[i]}
        if three_d:
            msg.update({"y_tip": y_tip[i], "y": ym[i]})
        cable = [(x_a[i], y_a[i], h_a[i])] + list(zip(xm[i], ym[i], hm[i]))
        scene = {"deletions": [], "entities": [
            entity(ti, "cable", lines=[line(cable, CABLE_COLOR, 3.0)],
                   spheres=[sphere(x, h, 4.0, CABLE_COLOR, y) for x, y, h in cable[1:]])]}
        yield ti, msg, scene


def trajectory_array(messages: list[dict], state_names: list[str], n: int) -> np.ndarray:
    """The logged trajectory as a structured array like a simulation result."""
    three_d = bool(messages) and "y_tip" in messages[0]
    axes = ("x", "y", "h") if three_d else ("x", "h")
    tip = ("x_tip", "y_tip", "h_tip") if three_d else ("x_tip", "h_tip")
    names = ["time", *state_names, *tip, "tension", "deflection_max"]
    names += [f"{axis}[{j}]" for axis in axes for j in range(1, n + 1)]
    out = np.zeros(len(messages), dtype=[(name, float) for name in dict.fromkeys(names)])
    for k, m in enumerate(messages):
        out["time"][k] = m["t"]
        for name, v in zip(state_names, m["state"]):
            out[name][k] = v
        for name in (*tip, "tension", "deflection_max"):
            out[name][k] = m[name]
        for axis in axes:
            for j in range(n):
                out[f"{axis}[{j + 1}]"][k] = m[axis][j]
    return out
