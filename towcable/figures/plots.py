"""Figures drawn with matplotlib (no screen needed)."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402


def draw_shapes(ax, time: np.ndarray, tow: np.ndarray, masses: np.ndarray, every_s: float = 2.0,
                terrain: tuple[np.ndarray, np.ndarray] | None = None,
                targets: list[tuple[float, float]] | None = None) -> None:
    """Cable shape (tow point and masses, ground frame) every every_s seconds on ax, with
    the tip's path, each labelled for a legend. tow: (T, 2) tow point x, h; masses: (T, n, 2)."""
    picks = np.unique(np.searchsorted(time, np.arange(time[0], time[-1] + 1e-9, every_s)).clip(0, len(time) - 1))
    for i, k in enumerate(picks):
        xs = np.concatenate([[tow[k, 0]], masses[k, :, 0]])
        hs = np.concatenate([[tow[k, 1]], masses[k, :, 1]])
        ax.plot(xs, hs, "-o", color="tab:blue", lw=0.8, ms=2, alpha=0.7,
                label=f"cable every {every_s:g} s" if i == 0 else None)
    ax.plot(masses[:, -1, 0], masses[:, -1, 1], "--", color="tab:red", lw=1, label="tip path")
    if terrain is not None:
        ax.fill_between(terrain[0], terrain[1], -5, color="0.8", label="terrain")
    for i, (x, h) in enumerate(targets or []):
        ax.plot([x], [h], "kx", ms=8, mew=2, label="targets" if i == 0 else None)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("h (m)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(True, alpha=0.3)


def cable_shapes(time: np.ndarray, tow: np.ndarray, masses: np.ndarray, path: str | Path,
                 title: str, every_s: float = 2.0, terrain: tuple[np.ndarray, np.ndarray] | None = None,
                 targets: list[tuple[float, float]] | None = None) -> Path:
    """One figure of draw_shapes."""
    fig, ax = plt.subplots(figsize=(10, 5))
    draw_shapes(ax, time, tow, masses, every_s, terrain, targets)
    ax.set_title(title)
    ax.legend(loc="upper right")
    return save(fig, Path(path))


def draw_control(ax, plan, name: str = "u_reel", **style) -> None:
    """The plan's control `name` (of a plan of several controls; a plan of one has only it)
    against time, phase by phase (steps for a constant control)."""
    column = list(plan.controls).index(name) if len(plan.controls) > 1 else None
    for p, ph in enumerate(plan.phases):
        kw = dict(style, label=style.get("label") if p == 0 else None)
        u = ph.u if column is None else ph.u[:, column]
        if plan.control_kind == "linear":
            ax.plot(ph.t, u, "-", **kw)
        else:
            ax.step(ph.t, np.append(u, u[-1]), where="post", **kw)


DPI = 120  # of the PNG files


def laid_out(fig, dpi: float = DPI):
    """fig in its tight layout at the dpi it is saved at (so that the layout's text metrics
    serve the saving too), without the placeholder layout engine that tight_layout leaves
    behind, for which every savefig would draw the whole figure once more first."""
    fig.set_dpi(dpi)
    fig.tight_layout()
    fig.set_layout_engine(None)
    return fig


def save(fig, path: Path) -> Path:
    """Writes a figure and closes it."""
    laid_out(fig).savefig(path, dpi=DPI)
    plt.close(fig)
    return Path(path)


def _named(scenario) -> str:
    """A figure's scenario, in its title: its name, and h_t for a hill (not for a table terrain)."""
    return f"'{scenario.name}'" + (f" (h_t = {scenario.terrain.height:g} m)" if scenario.terrain.kind == "hill" else "")


def control_figure(traj: np.ndarray, plan, s):
    """The paper's Fig. 4 for one solve: reel acceleration, reel rate and l1 against time."""
    t = traj["time"]
    fig, axes = plt.subplots(3, 1, figsize=(9, 8), sharex=True)
    draw_control(axes[0], plan, color="tab:blue")
    axes[0].set_ylabel("reel acceleration (m/s$^2$)")
    axes[1].plot(t, traj["l1_dot"], color="tab:green")
    axes[1].set_ylabel("reel rate (m/s)")
    axes[2].plot(t, traj["l1"], color="tab:purple")
    axes[2].set_ylabel("$l_1$ (m)")
    axes[2].set_xlabel("time (s)")
    for ax in axes:
        ax.grid(True, alpha=0.3)
        for t_event in plan.event_times[:-1]:
            ax.axvline(t_event, color="0.5", ls=":")
    axes[0].set_title(f"Reel control, {_named(s)}")
    return fig


def tension_figure(traj: np.ndarray):
    """The paper's Fig. 6 for one solve: tension at the tow point against time."""
    fig, ax = plt.subplots(figsize=(9, 4))
    ax.plot(traj["time"], traj["tension"], color="tab:red")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("tension at the aircraft (N)")
    ax.set_title("Tow-point tension")
    ax.grid(True, alpha=0.3)
    return fig


def side_ground(traj: np.ndarray, scenario) -> tuple[np.ndarray, np.ndarray]:
    """The ground a side view draws, (x, h): a 3-D cable's over a height map, the ground
    under the tip's path; otherwise the track's profile."""
    from towcable.problem.terrain import MAP_KINDS, ground_under_tip, profile

    if scenario.terrain.kind in MAP_KINDS and "y_tip" in traj.dtype.names:
        order = np.argsort(traj["x_tip"], kind="stable")
        return traj["x_tip"][order], ground_under_tip(scenario.terrain, traj)[order]
    xs = np.linspace(min(traj["x_tip"].min(), 0), traj["x_a"].max(), 600)
    return xs, profile(scenario.terrain, xs)


def draw_map(ax, traj: np.ndarray, scenario) -> None:
    """A height map's contours under a plan view, over the trajectory's extent."""
    from towcable.problem.terrain import MAP_KINDS, profile

    if scenario.terrain.kind not in MAP_KINDS:
        return
    xs = np.linspace(min(traj["x_tip"].min(), traj["x_a"].min()), traj["x_a"].max(), 200)
    ys = np.linspace(min(traj["y_tip"].min(), traj["y_a"].min()) - 300, max(traj["y_tip"].max(), traj["y_a"].max()) + 300,
                     160)
    gx, gy = np.meshgrid(xs, ys)
    lines = ax.contour(gx, gy, profile(scenario.terrain, gx, gy), levels=6, cmap="Greys", linewidths=0.7)
    ax.clabel(lines, lines.levels[1::2], fontsize=7, fmt="%.0f m")


def shapes_figure(traj: np.ndarray, scenario):
    """The paper's Fig. 7 for one solve: cable shapes every 2 s over the terrain (in 3-D
    over a height map, the ground under the tip's path)."""
    n = scenario.cable.n_links
    tow = np.column_stack([traj["x_a"], traj["h_a"]])
    masses = np.stack([np.column_stack([traj[f"x[{j}]"], traj[f"h[{j}]"]]) for j in range(1, n + 1)], axis=1)
    fig, ax = plt.subplots(figsize=(10, 5))
    draw_shapes(ax, traj["time"], tow, masses, 2.0, side_ground(traj, scenario), [(p.x, p.h) for p in scenario.pickup])
    ax.set_title(f"Cable shapes every 2 s, {_named(scenario)}")
    ax.legend(loc="upper right")
    return fig


def plan_view_figure(traj: np.ndarray, scenario):
    """A 3-D solve from above: cable shapes every 2 s (x, y), the tip's and the tow point's
    paths and the targets, over a height map's contours."""
    n = scenario.cable.n_links
    tow = np.column_stack([traj["x_a"], traj["y_a"]])
    masses = np.stack([np.column_stack([traj[f"x[{j}]"], traj[f"y[{j}]"]]) for j in range(1, n + 1)], axis=1)
    fig, ax = plt.subplots(figsize=(10, 5))
    draw_map(ax, traj, scenario)
    draw_shapes(ax, traj["time"], tow, masses, 2.0, targets=[(p.x, p.y) for p in scenario.pickup])
    ax.plot(tow[:, 0], tow[:, 1], ":", color="0.3", lw=1, label="tow point path")
    ax.set_ylabel("y (m), across the track")
    ax.set_title(f"Plan view, every 2 s, {_named(scenario)}")
    ax.legend(loc="upper right")
    return fig


def bank_deg(traj: np.ndarray, plan, scenario) -> np.ndarray:
    """A 3-D solve's coordinated-turn bank angle along its trajectory, deg: atan(V_a r / g)
    of the plan's turn rate r (0 where the flight path is fixed), as the FMU's output bank."""
    t = traj["time"]
    turn = (np.asarray(plan.control(t))[:, list(plan.controls).index("turn_rate")] if "turn_rate" in plan.controls
            else np.zeros_like(t))
    return np.degrees(np.arctan(traj["V_a"] * turn / scenario.environment.g))


def aircraft_figure(traj: np.ndarray, plan, scenario):
    """A 3-D solve's flight path: bank angle, ground speed and climb rate against time."""
    t = traj["time"]
    fig, axes = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
    a = scenario.aircraft
    for ax, values, label, limits in ((axes[0], bank_deg(traj, plan, scenario), "bank (deg)",
                                       (-a.bank_max, a.bank_max)),
                                      (axes[1], traj["V_a"], "ground speed (m/s)", (a.speed_min, a.speed_max)),
                                      (axes[2], traj["vh_a"], "climb rate (m/s)", (-a.climb_rate_max, a.climb_rate_max))):
        ax.plot(t, values, color="tab:blue")
        if scenario.aircraft.path == "free":
            for limit in limits:
                ax.axhline(limit, color="tab:red", ls="--", lw=0.8)
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
        for t_event in plan.event_times[:-1]:
            ax.axvline(t_event, color="0.5", ls=":")
    axes[2].set_xlabel("time (s)")
    axes[0].set_title(f"The aircraft's flight path ({scenario.aircraft.path}; dashed: its limits), {_named(scenario)}")
    return fig


def solve_figures(traj: np.ndarray, plan, s, out: Path) -> list[Path]:
    """Figs. 4, 6 and 7 of one solve, as PNG files in out; of a 3-D solve its plan view and
    its flight path too."""
    out = Path(out)
    paths = [save(control_figure(traj, plan, s), out / "controls.png"), save(tension_figure(traj), out / "tension.png"),
             save(shapes_figure(traj, s), out / "cable_shapes.png")]
    if s.cable.dims == 3:
        paths += [save(plan_view_figure(traj, s), out / "plan_view.png"),
                  save(aircraft_figure(traj, plan, s), out / "aircraft.png")]
    return paths


def convergence(iterations: list[dict], path: Path, title: str) -> Path:
    """Objective and primal/dual infeasibility per IPOPT iteration, counted over every solve
    of the run (each starts at its iteration 0: a refinement pass, a finer RK4 step, a
    Hessian hand-over), one line per solve."""
    solves = _solves(iterations)
    fig, (a, b) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    for k, (count, ms) in enumerate(solves):
        first = k == 0
        a.plot(count, [m["objective"] for m in ms], "-o", ms=3, color="C0")
        b.semilogy(count, [max(m["inf_pr"], 1e-16) for m in ms], "-o", ms=3, color="C0",
                   label="primal infeasibility" if first else None)
        b.semilogy(count, [max(m["inf_du"], 1e-16) for m in ms], "-s", ms=3, color="C1",
                   label="dual infeasibility" if first else None)
    for count, _ in solves[1:]:
        for ax in (a, b):
            ax.axvline(count[0], color="0.6", lw=0.8, ls=":")
    a.set_ylabel("J (m$^2$/s$^3$)")
    b.set_xlabel(f"IPOPT iteration, over {len(solves)} solve(s)" if len(solves) > 1 else "IPOPT iteration")
    b.legend()
    for ax in (a, b):
        ax.grid(True, alpha=0.3)
    a.set_title(title)
    return save(fig, path)


def _solves(iterations: list[dict]) -> list[tuple[list[int], list[dict]]]:
    """The iteration records split into solves (at each iteration 0), each with its
    iterations counted on from the previous solve's last."""
    out, done = [], 0
    for m in iterations:
        if m["iteration"] == 0 or not out:
            done = out[-1][0][-1] if out else 0
            out.append(([], []))
        out[-1][0].append(done + m["iteration"])
        out[-1][1].append(m)
    return out


def compare_figure(runs: list[tuple]):
    """Two or more runs overlaid: reel acceleration and tip path. runs: (label, plan, trajectory, scenario)."""
    from towcable.problem.terrain import profile

    fig, (a, b) = plt.subplots(2, 1, figsize=(10, 8))
    for k, (label, plan, traj, s) in enumerate(runs):
        color = f"C{k}"
        draw_control(a, plan, color=color, label=label)
        b.plot(traj["x_tip"], traj["h_tip"], "-", color=color, label=label)
        xs = np.linspace(traj["x_tip"].min(), traj["x_tip"].max(), 400)
        b.plot(xs, profile(s.terrain, xs), ":", color=color)
    a.set_xlabel("time (s)")
    a.set_ylabel("reel acceleration (m/s$^2$)")
    b.set_xlabel("x (m)")
    b.set_ylabel("tip altitude h (m)")
    for ax in (a, b):
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    a.set_title("Runs compared")
    return fig
