"""Figures of the studies (the paper's Figs. 3-13 and custom sweeps), drawn from the cases' logs."""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from towcable.figures import plots  # noqa: E402
from towcable.problem import paper
from towcable.studies.case_data import CaseData  # noqa: E402
from towcable.studies.reproduction import cost_fit  # noqa: E402
from towcable.problem.terrain import profile  # noqa: E402


DPI = 130  # of the studies' PNG files
SNAPSHOT_S = 2.0  # between the cable shapes of Figs. 7, 8 and 13
H_T = "h_t (m)"  # the legend's title of a figure with a line per hill height
V_W = "v_w (m/s)"  # the legend's title of a figure with a line per wind speed
GUST_STYLES = {"head": "bs-", "none": "ko-", "tail": "r^-"}  # Fig. 9's line per chain of the gust study


def _save(fig, out: Path, stem: str) -> list[Path]:
    plots.laid_out(fig, DPI)
    paths = [out / f"{stem}.png", out / f"{stem}.svg"]
    for p in paths:
        fig.savefig(p, dpi=DPI)
    plt.close(fig)
    return paths


def _style(ax, xlabel, ylabel, title=None):
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(True, color="0.85")
    if title:
        ax.set_title(title)


def _series(cases, param, key):
    """The solved cases' `key` against `param`, in the order of `param` (not of the chains
    the cases were solved along, which a line through them would zigzag between)."""
    pts = sorted(((param(c), getattr(c.summary, key)) for c in cases if c.ok), key=lambda p: p[0])
    return np.array([p for p, _ in pts]), np.array([v for _, v in pts], dtype=float)


def _ordered(cases, param) -> list:
    """The verified cases in the order of param, so that a legend lists them as the
    parameter runs (not in the order of the chains they were solved along)."""
    return sorted((c for c in cases if c.ok), key=param)


def _lines(ax, cases, param, curve, title: str) -> None:
    """A line per verified case, curve(case) -> (x, y), coloured and listed in the legend
    by param, under a legend titled with param's symbol and unit."""
    ok = _ordered(cases, param)
    if not ok:
        return
    cmap = plt.get_cmap("viridis")
    lo, hi = param(ok[0]), param(ok[-1])
    for c in ok:
        ax.plot(*curve(c), color=cmap((param(c) - lo) / ((hi - lo) or 1)), lw=1.0, label=f"{param(c):g}")
    ax.legend(fontsize=6, ncol=2, title=title, title_fontsize=7)


def _controls(ax, cases, param, title: str) -> None:
    """The plans' reel accelerations against time, a line per case, as _lines draws them."""
    _lines(ax, cases, param, lambda c: c.control(), title)


def _shapes(ax, c, title):
    tr = c.traj
    tow = np.column_stack([tr["x_a"], tr["h_a"]])
    masses = np.stack([np.column_stack([tr[f"x[{j}]"], tr[f"h[{j}]"]]) for j in range(1, c.n + 1)], axis=1)
    xs = np.linspace(tr["x_tip"].min() - 20, tr["x_a"].max(), 400)
    plots.draw_shapes(ax, tr["time"], tow, masses, SNAPSHOT_S, (xs, profile(c.scenario.terrain, xs)),
                      [(p.x, p.h) for p in c.scenario.pickup])
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    ax.set_title(title)


def _height(c: CaseData) -> float:
    return c.scenario.terrain.height


def _wind(c: CaseData) -> float:
    return c.scenario.wind.pulse_amplitude


def fig03_cost_vs_terrain(cases: list[CaseData], out: Path) -> list[Path]:
    x, J = _series(cases, _height, "J")
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(x, J, "ko-", ms=4, label="optimal cost")
    fit = cost_fit(x, J)
    if fit is not None:
        xf = np.linspace(0, x.max(), 100)
        ax.plot(xf, fit(xf), "k--", lw=0.8,
                label=f"J(0) + c h$_t^2$, c = {fit.c:.3g} s$^{{-3}}$ (R$^2$ = {fit.r2:.3f})")
    ax.legend()
    _style(ax, "terrain height h_t (m)", "J (m$^2$/s$^3$)", "Fig. 3: cost vs terrain height")
    return _save(fig, out, "fig03_cost_vs_terrain")


def fig04_controls(cases: list[CaseData], out: Path) -> list[Path]:
    fig, ax = plt.subplots(figsize=(7, 4))
    _controls(ax, cases, _height, H_T)
    _style(ax, "time (s)", "reel acceleration (m/s$^2$)", "Fig. 4: control for increasing terrain height")
    return _save(fig, out, "fig04_controls")


def fig05_first_pickup(cases: list[CaseData], out: Path) -> list[Path]:
    ok = _ordered(cases, _height)
    x, t1 = np.array([_height(c) for c in ok]), np.array([c.summary.event_times[0] for c in ok])
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(x, t1, "ko-", ms=4)
    _style(ax, "terrain height h_t (m)", "time of first pickup (s)", "Fig. 5: first pickup vs terrain height")
    return _save(fig, out, "fig05_first_pickup")


def fig06_tension(cases: list[CaseData], out: Path) -> list[Path]:
    fig, ax = plt.subplots(figsize=(7, 4))
    _lines(ax, cases, _height, lambda c: (c.traj["time"], c.traj["tension"]), H_T)
    ax.axhline(0.0, color="r", lw=0.8, ls=":")
    _style(ax, "time (s)", "tension at the aircraft (N)", "Fig. 6: tow-point tension")
    return _save(fig, out, "fig06_tension")


def _terrain_shapes(cases: list[CaseData], out: Path, number: str, heights: tuple[float, float]) -> list[Path]:
    picks = sorted((c for c in cases if c.ok and _height(c) in heights), key=_height)
    if not picks:
        return []
    fig, axes = plt.subplots(len(picks), 1, figsize=(9, 3.4 * len(picks)))
    for ax, c, panel in zip(np.atleast_1d(axes), picks, "ab"):
        _shapes(ax, c, f"{panel}) h_t = {_height(c):g} m")
    fig.suptitle(f"Fig. {int(number)}: cable orientation during the multiple pickup (every {SNAPSHOT_S:g} s)")
    return _save(fig, out, f"fig{number}_cable_shapes")


def fig07_cable_shapes(cases: list[CaseData], out: Path) -> list[Path]:
    return _terrain_shapes(cases, out, "07", (0.0, 40.0))


def fig08_cable_shapes(cases: list[CaseData], out: Path) -> list[Path]:
    return _terrain_shapes(cases, out, "08", (70.0, 110.0))


def deflection_vs_terrain(cases: list[CaseData], out: Path) -> list[Path]:
    x, d = _series(cases, _height, "max_deflection_m")
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(x, d, "ko-", ms=4, label="this model")
    ax.plot(list(paper.DEFLECTION_M), list(paper.DEFLECTION_M.values()), "rs", label="paper")
    ax.legend()
    _style(ax, "terrain height h_t (m)", "maximum lateral deflection (m)", "Maximum cable deflection")
    return _save(fig, out, "deflection_vs_terrain")


def fig09_cost_gust(cases: list[CaseData], out: Path) -> list[Path]:
    fig, ax = plt.subplots(figsize=(6, 4))
    amplitude = {c.outcome.case.chain: _wind(c) for c in cases if c.ok}
    for chain in sorted(amplitude, key=amplitude.get):
        x, J = _series([c for c in cases if c.outcome.case.chain == chain], _height, "J")
        ax.plot(x, J, GUST_STYLES.get(chain, "o-"), ms=4, label=f"{amplitude[chain]:g} ({chain})")
    if amplitude:
        ax.legend(title="gust amplitude (m/s)")
    _style(ax, "terrain height h_t (m)", "J (m$^2$/s$^3$)", "Fig. 9: cost with head and tail gusts")
    return _save(fig, out, "fig09_cost_gust")


def fig10_controls_gust(cases: list[CaseData], out: Path) -> list[Path]:
    fig, axes = plt.subplots(2, 1, figsize=(7, 7), sharex=True)
    for ax, chain in zip(axes, ("tail", "head")):
        _controls(ax, [c for c in cases if c.outcome.case.chain == chain], _height, H_T)
        _style(ax, "time (s)", "reel acceleration (m/s$^2$)", f"Fig. 10: control, {chain} gust")
    return _save(fig, out, "fig10_controls_gust")


def fig11_cost_vs_wind(cases: list[CaseData], out: Path) -> list[Path]:
    x, J = _series(cases, _wind, "J")
    order = np.argsort(x)
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(x[order], J[order], "ko-", ms=4)
    _style(ax, "maximum wind speed v_w (m/s, head < 0)", "J (m$^2$/s$^3$)", "Fig. 11: cost vs wind strength")
    return _save(fig, out, "fig11_cost_vs_wind")


def fig12_controls_wind(cases: list[CaseData], out: Path) -> list[Path]:
    fig, axes = plt.subplots(2, 1, figsize=(7, 7), sharex=True)
    for ax, (name, sel) in zip(axes, (("head winds", lambda c: _wind(c) < 0), ("tail winds", lambda c: _wind(c) > 0))):
        _controls(ax, [c for c in cases if c.ok and sel(c)], _wind, V_W)
        _style(ax, "time (s)", "reel acceleration (m/s$^2$)", f"Fig. 12: control, {name}")
    return _save(fig, out, "fig12_controls_wind")


def fig13_cable_shapes_wind(cases: list[CaseData], out: Path) -> list[Path]:
    picks = [c for c in cases if c.ok and abs(_wind(c)) == paper.STRONGEST_WIND_M_S]
    if not picks:
        return []
    fig, axes = plt.subplots(len(picks), 1, figsize=(9, 3.4 * len(picks)))
    for ax, c in zip(np.atleast_1d(axes), sorted(picks, key=lambda c: -_wind(c))):
        _shapes(ax, c, f"v_w = {_wind(c):+g} m/s ({'tail' if _wind(c) > 0 else 'head'} wind)")
    fig.suptitle(f"Fig. 13: cable orientation at {paper.STRONGEST_WIND_M_S:g} m/s tail and head wind "
                 f"(every {SNAPSHOT_S:g} s)")
    return _save(fig, out, "fig13_cable_shapes_wind")


def snatch_cost_vs_capture_speed(cases: list[CaseData], out: Path) -> list[Path]:
    """The cost of a softer snatch: J, the tow point's impulse and the elastic line's peak
    tension against the tip's speed at the first capture, a line per hill and reel-rate
    condition."""
    fig, (cost, impulse, tension) = plt.subplots(3, 1, figsize=(7, 9.5), sharex=True)
    for k, chain in enumerate(sorted({c.outcome.case.chain for c in cases})):
        ok = sorted((c for c in cases if c.ok and c.outcome.case.chain == chain),
                    key=lambda c: c.summary.captures[0].tip_ground_speed_mps)
        if not ok:
            continue
        first = [c.summary.captures[0] for c in ok]
        speed = [f.tip_ground_speed_mps for f in first]
        label = chain.replace("_", ", reel rate ")
        cost.plot(speed, [c.summary.J for c in ok], "o-", ms=4, color=f"C{k}", label=label)
        impulse.plot(speed, [f.tow_point_impulse_Ns for f in first], "o-", ms=4, color=f"C{k}")
        elastic = [(v, cd.summary.elastic.peak_tension_N) for v, cd in zip(speed, ok)
                   if cd.summary.elastic is not None and math.isfinite(cd.summary.elastic.peak_tension_N)]
        if elastic:
            tension.plot(*zip(*elastic), "o-", ms=4, color=f"C{k}")
    cost.set_yscale("log")
    if cost.lines:
        cost.legend(fontsize=8)
    _style(cost, "", "J (m$^2$/s$^3$)", "The cost of a softer snatch (impulsive capture)")
    _style(impulse, "", "tow point's impulse (N s)")
    _style(tension, "tip ground speed at the first capture (m/s)", "peak tension, elastic line (N)")
    return _save(fig, out, "snatch_cost_vs_capture_speed")


def cost_over_sweep(cases: list[CaseData], out: Path, keys: list[str]) -> list[Path]:
    """Cost against the swept key (a line for one key, a map for two)."""
    pts = [(c.outcome.case.coords, c.summary.J) for c in cases if c.ok]
    if not pts:
        return []
    fig, ax = plt.subplots(figsize=(6, 4))
    if len(keys) == 1:
        x = np.array([p[0][0] for p in pts])
        J = np.array([p[1] for p in pts])
        order = np.argsort(x)
        ax.plot(x[order], J[order], "ko-", ms=4)
        _style(ax, keys[0], "J (m$^2$/s$^3$)", "Cost over the sweep")
    else:
        sc = ax.scatter([p[0][0] for p in pts], [p[0][1] for p in pts], c=[p[1] for p in pts], s=80, cmap="viridis")
        fig.colorbar(sc, ax=ax, label="J (m$^2$/s$^3$)")
        _style(ax, keys[0], keys[1], "Cost over the sweep")
    return _save(fig, out, "cost_over_sweep")


def _cross_wind(c: CaseData) -> float:
    return c.scenario.wind.cross_speed


def _offset(c: CaseData) -> float:
    return c.scenario.pickup[0].y


def _by_path(cases: list[CaseData], path: str) -> list[CaseData]:
    return [c for c in cases if c.outcome.case.overrides.get("aircraft.path") == path]


def crosswind_cost(cases: list[CaseData], out: Path) -> list[Path]:
    """J against the cross-track wind, the reel alone and the flight path free; the cases
    that found no verified plan marked on the axis."""
    fig, ax = plt.subplots(figsize=(6, 4))
    floor = min([c.summary.J for c in cases if c.ok] or [1.0])
    for path, color, label in (("fixed", "tab:blue", "reel alone"), ("free", "k", "flight path free")):
        chain = _by_path(cases, path)
        v, J = _series(chain, _cross_wind, "J")
        ax.semilogy(v, J, "o-", color=color, ms=4, label=f"{label} ({len(v)} of {len(chain)} verified)")
        failed = [c.outcome.case.coords[0] for c in chain if not c.ok]
        ax.plot(failed, [floor] * len(failed), "x", color=color, ms=9)
    ax.legend(fontsize=8)
    _style(ax, "cross-track wind (m/s)", "J (m$^2$/s$^3$)", "Cost against the cross wind (x: no verified plan)")
    return _save(fig, out, "crosswind_cost")


def _plan_and_side(cases: list[CaseData], param, legend: str, title: str, out: Path, stem: str) -> list[Path]:
    """A plan view (x, y) of the tow point's and the tip's paths and a side view (x, h) of
    the tip's over the terrain, a line each per verified case coloured by param; the targets."""
    fig, (top, side) = plt.subplots(2, 1, figsize=(9, 7.5), sharex=True)
    ok = _ordered(cases, param)
    _lines(top, cases, param, lambda c: (c.traj["x_tip"], c.traj["y_tip"]), legend)
    for c in ok:
        top.plot(c.traj["x_a"], c.traj["y_a"], color="0.6", lw=0.6, ls="--")
    _lines(side, cases, param, lambda c: (c.traj["x_tip"], c.traj["h_tip"]), legend)
    if ok:
        xs = np.linspace(min(c.traj["x_tip"].min() for c in ok), max(c.traj["x_tip"].max() for c in ok), 400)
        side.fill_between(xs, profile(ok[0].scenario.terrain, xs), -5.0, color="0.8")
        for p in ok[0].scenario.pickup:
            side.plot(p.x, p.h, "rv", ms=7)
        for c in ok:
            top.plot([p.x for p in c.scenario.pickup], [p.y for p in c.scenario.pickup], "rv", ms=6)
    top.set_aspect("equal", adjustable="datalim")
    _style(top, "", "y (m), across the track", f"{title}: plan view (dashed: the tow point)")
    _style(side, "x (m)", "tip altitude h (m)", "side view: the tip over the terrain")
    return _save(fig, out, stem)


def _reel(c: CaseData) -> tuple[np.ndarray, np.ndarray]:
    """(t, u_reel) of the plan, the reel's own column of a plan of several controls."""
    t, u = c.control()
    u = np.asarray(u)
    return t, u[:, list(c.plan.controls).index("u_reel")] if u.ndim == 2 else u


def _controls_3d(cases: list[CaseData], param, legend: str, title: str, out: Path, stem: str) -> list[Path]:
    """The plans' reel accelerations and the aircraft's bank angles against time."""
    fig, (reel, bank) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    _lines(reel, cases, param, _reel, legend)
    _lines(bank, cases, param, lambda c: (c.traj["time"], plots.bank_deg(c.traj, c.plan, c.scenario)), legend)
    _style(reel, "", "u_reel (m/s$^2$)", title)
    _style(bank, "t (s)", "bank angle (deg)")
    return _save(fig, out, stem)


def crosswind_views(cases: list[CaseData], out: Path) -> list[Path]:
    paths = []
    for path, what in (("fixed", "the reel alone"), ("free", "the flight path free")):
        paths += _plan_and_side(_by_path(cases, path), _cross_wind, "cross wind (m/s)", f"Cross wind, {what}", out,
                                f"crosswind_paths_{path}")
    return paths


def crosswind_controls(cases: list[CaseData], out: Path) -> list[Path]:
    return _controls_3d(_by_path(cases, "free"), _cross_wind, "cross wind (m/s)",
                        "Cross wind, the flight path free: the controls", out, "crosswind_controls")


def offset_cost(cases: list[CaseData], out: Path) -> list[Path]:
    fig, ax = plt.subplots(figsize=(6, 4))
    y, J = _series(cases, _offset, "J")
    ax.plot(y, J, "ko-", ms=4)
    _style(ax, "first target across the track (m)", "J (m$^2$/s$^3$)",
           f"Cost against the target's offset ({len(y)} of {len(cases)} verified)")
    return _save(fig, out, "offset_cost")


def offset_views(cases: list[CaseData], out: Path) -> list[Path]:
    return _plan_and_side(cases, _offset, "offset (m)", "The first target off the track", out, "offset_paths")


def offset_controls(cases: list[CaseData], out: Path) -> list[Path]:
    return _controls_3d(cases, _offset, "offset (m)", "The first target off the track: the controls", out,
                        "offset_controls")


def _bank(c: CaseData) -> float:
    return c.outcome.case.coords[0]


def orbit_stillness(cases: list[CaseData], out: Path) -> list[Path]:
    """How still the tip hangs: its circle's radius about the orbit's centre and its ground
    speed against the bank (every case whose orbit settled, verified or not)."""
    settled = sorted((c for c in cases if c.summary is not None and c.summary.orbit), key=_bank)
    fig, (radius, speed) = plt.subplots(2, 1, figsize=(6.5, 6), sharex=True)
    banks = [_bank(c) for c in settled]
    radius.semilogy(banks, [c.summary.orbit.tip_radius_m for c in settled], "ko-", ms=4, label="the tip's circle")
    radius.semilogy(banks, [c.summary.orbit.radius_m for c in settled], "--", color="0.5", label="the aircraft's")
    speed.semilogy(banks, [c.summary.orbit.tip_speed_mps for c in settled], "ko-", ms=4, label="the tip")
    speed.semilogy(banks, [2.0 * np.pi * c.summary.orbit.radius_m / c.summary.orbit.period_s for c in settled], "--",
                   color="0.5", label="the aircraft")
    radius.legend(fontsize=8)
    speed.legend(fontsize=8)
    _style(radius, "", "radius about the centre (m)", "The settled orbit: how still the tip hangs")
    _style(speed, "bank (deg)", "ground speed (m/s)")
    return _save(fig, out, "orbit_stillness")


def orbit_views(cases: list[CaseData], out: Path) -> list[Path]:
    """The reel plans from each settled orbit onto the target at its centre: the tip's path
    from above and its height against time."""
    fig, (top, side) = plt.subplots(1, 2, figsize=(11, 4.8))
    _lines(top, cases, _bank, lambda c: (c.traj["x_tip"] - c.scenario.pickup[0].x,
                                         c.traj["y_tip"] - c.scenario.pickup[0].y), "bank (deg)")
    _lines(side, cases, _bank, lambda c: (c.traj["time"], c.traj["h_tip"]), "bank (deg)")
    top.plot([0.0], [0.0], "rv", ms=7)
    top.set_aspect("equal", adjustable="datalim")
    _style(top, "x from the target (m)", "y from the target (m)", "Reel plans from the orbit: the tip from above")
    _style(side, "t (s)", "tip altitude h (m)", "the tip's height")
    return _save(fig, out, "orbit_paths")


def orbit_controls(cases: list[CaseData], out: Path) -> list[Path]:
    fig, ax = plt.subplots(figsize=(7, 4))
    _lines(ax, cases, _bank, _reel, "bank (deg)")
    _style(ax, "t (s)", "u_reel (m/s$^2$)", "Reel plans from the orbit onto its centre")
    return _save(fig, out, "orbit_controls")


FIGURES = {  # each study's figures
    "terrain": (fig03_cost_vs_terrain, fig04_controls, fig05_first_pickup, fig06_tension, fig07_cable_shapes,
                fig08_cable_shapes, deflection_vs_terrain),
    "gust": (fig09_cost_gust, fig10_controls_gust),
    "wind": (fig11_cost_vs_wind, fig12_controls_wind, fig13_cable_shapes_wind),
    "snatch": (snatch_cost_vs_capture_speed,),
    "crosswind": (crosswind_cost, crosswind_views, crosswind_controls),
    "offset": (offset_cost, offset_views, offset_controls),
    "orbit": (orbit_stillness, orbit_views, orbit_controls),
}


def study_figures(name: str, cases: list[CaseData], out: Path, keys: list[str] | None = None,
                  part: tuple[int, int] = (0, 1)) -> list[Path]:
    """The figure files (PNG and SVG) of study `name`; of a custom one, the cost over the
    swept `keys`. part (i, k): only figures i, i + k, i + 2k, ... (k processes drawing the
    study's figures together, one part each)."""
    i, k = part
    if not 0 <= i < k:
        raise ValueError(f"part = {part}: give (i, k) with 0 <= i < k")
    figures = FIGURES.get(name, (lambda c, o: cost_over_sweep(c, o, keys or []),))
    return [path for figure in figures[i::k] for path in figure(cases, out)]
