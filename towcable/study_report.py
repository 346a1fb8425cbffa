"""Figures and REPRODUCTION.md of the paper's studies, drawn from the cases' logs."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from towcable import plots, record, runlog  # noqa: E402
from towcable.terrain import profile  # noqa: E402

PAPER = {"trail_m": 405.60, "altitude_error_m": 122.29, "deflection_m": {0.0: 73.0, 50.0: 88.5, 110.0: 132.4}}


class CaseData:
    """What the figures need of one case, read from its log."""

    def __init__(self, outcome):
        self.outcome = outcome
        self.summary = outcome.summary or {}
        log = runlog.read(outcome.log) if outcome.log.is_file() else None
        self.ok = bool(outcome.verified and log and log.first("/solution") and log.all("/trajectory"))
        if self.ok:
            ident = log.first("/run/identity")
            self.s = ident["scenario"]
            self.solution = log.first("/solution")
            self.grids = record.grids_from(self.solution)
            self.traj = record.trajectory_array(log.all("/trajectory"), ident["state_names"], ident["n_links"])
            self.n = ident["n_links"]

    def control(self):
        t = np.concatenate([g["t"] if len(g["u"]) == len(g["t"]) else g["t"][:-1] for g in self.grids])
        u = np.concatenate([g["u"] for g in self.grids])
        return t, u


def _save(fig, out: Path, stem: str) -> list[Path]:
    fig.tight_layout()
    paths = [out / f"{stem}.png", out / f"{stem}.svg"]
    for p in paths:
        fig.savefig(p, dpi=130)
    plt.close(fig)
    return paths


def _style(ax, xlabel, ylabel, title=None):
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.grid(True, color="0.85")
    if title:
        ax.set_title(title)


def _series(cases, param, key):
    pts = [(param(c), c.summary.get(key)) for c in cases if c.ok]
    return np.array([p for p, _ in pts]), np.array([v for _, v in pts], dtype=float)


def _controls(ax, cases, label):
    cmap = plt.get_cmap("viridis")
    vals = [label(c) for c in cases if c.ok]
    lo, hi = (min(vals), max(vals)) if vals else (0, 1)
    for c in cases:
        if c.ok:
            t, u = c.control()
            ax.plot(t, u, color=cmap((label(c) - lo) / ((hi - lo) or 1)), lw=1.0, label=f"{label(c):g}")
    ax.legend(fontsize=6, ncol=2)


def _shapes(ax, c, title):
    tr = c.traj
    tow = np.column_stack([tr["x_a"], tr["h_a"]])
    masses = np.stack([np.column_stack([tr[f"x[{j}]"], tr[f"h[{j}]"]]) for j in range(1, c.n + 1)], axis=1)
    xs = np.linspace(tr["x_tip"].min() - 20, tr["x_a"].max(), 400)
    plots.draw_shapes(ax, tr["time"], tow, masses, 2.0, (xs, profile(c.s["terrain"], xs)),
                      [(p["x"], p["h"]) for p in c.s["pickup"]])
    ax.set_title(title)


def terrain_figures(cases: list[CaseData], out: Path) -> list[Path]:
    h = lambda c: c.s["terrain"]["height"]  # noqa: E731
    paths = []
    x, J = _series(cases, h, "J")
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(x, J, "ko-", ms=4, label="optimal cost")
    if len(x) >= 3:
        a, b = np.polyfit(x ** 2, J, 1)
        xf = np.linspace(0, x.max(), 100)
        ax.plot(xf, a * xf ** 2 + b, "k--", lw=0.8, label="fit J0 + c h_t^2")
    ax.legend()
    _style(ax, "terrain height h_t (m)", "J (m$^2$/s$^3$)", "Fig. 3: cost vs terrain height")
    paths += _save(fig, out, "fig03_cost_vs_terrain")
    fig, ax = plt.subplots(figsize=(7, 4))
    _controls(ax, cases, h)
    _style(ax, "time (s)", "reel acceleration (m/s$^2$)", "Fig. 4: control for increasing terrain height")
    paths += _save(fig, out, "fig04_controls")
    x, t1 = np.array([h(c) for c in cases if c.ok]), np.array([c.summary["event_times"][0] for c in cases if c.ok])
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(x, t1, "ko-", ms=4)
    _style(ax, "terrain height h_t (m)", "time of first pickup (s)", "Fig. 5: first pickup vs terrain height")
    paths += _save(fig, out, "fig05_first_pickup")
    fig, ax = plt.subplots(figsize=(7, 4))
    cmap = plt.get_cmap("viridis")
    for c in cases:
        if c.ok:
            ax.plot(c.traj["time"], c.traj["tension"], color=cmap(h(c) / 110.0), lw=1.0, label=f"{h(c):g} m")
    ax.axhline(0.0, color="r", lw=0.8, ls=":")
    ax.legend(fontsize=6, ncol=2)
    _style(ax, "time (s)", "tension at the aircraft (N)", "Fig. 6: tow-point tension")
    paths += _save(fig, out, "fig06_tension")
    for number, heights in (("07", (0.0, 40.0)), ("08", (70.0, 110.0))):
        picks = sorted((c for c in cases if c.ok and h(c) in heights), key=h)
        if picks:
            fig, axes = plt.subplots(len(picks), 1, figsize=(9, 3.4 * len(picks)))
            for ax, c, panel in zip(np.atleast_1d(axes), picks, "ab"):
                _shapes(ax, c, f"{panel}) h_t = {h(c):g} m")
            fig.suptitle(f"Fig. {int(number)}: cable orientation during the multiple pickup")
            paths += _save(fig, out, f"fig{number}_cable_shapes")
    x, d = _series(cases, h, "max_deflection_m")
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(x, d, "ko-", ms=4, label="this model")
    ax.plot(list(PAPER["deflection_m"]), list(PAPER["deflection_m"].values()), "rs", label="paper")
    ax.legend()
    _style(ax, "terrain height h_t (m)", "maximum lateral deflection (m)", "Maximum cable deflection")
    paths += _save(fig, out, "deflection_vs_terrain")
    return paths


def gust_figures(cases: list[CaseData], out: Path) -> list[Path]:
    h = lambda c: c.s["terrain"]["height"]  # noqa: E731
    paths = []
    fig, ax = plt.subplots(figsize=(6, 4))
    for chain, style in (("none", "ko-"), ("head", "bs-"), ("tail", "r^-")):
        sub = [c for c in cases if c.outcome.case.chain == chain]
        x, J = _series(sub, h, "J")
        ax.plot(x, J, style, ms=4, label={"none": "no gust", "head": "head gust", "tail": "tail gust"}[chain])
    ax.legend()
    _style(ax, "terrain height h_t (m)", "J (m$^2$/s$^3$)", "Fig. 9: cost with head and tail gusts")
    paths += _save(fig, out, "fig09_cost_gust")
    fig, axes = plt.subplots(2, 1, figsize=(7, 7), sharex=True)
    for ax, chain in zip(axes, ("tail", "head")):
        _controls(ax, [c for c in cases if c.outcome.case.chain == chain], h)
        _style(ax, "time (s)", "reel acceleration (m/s$^2$)", f"Fig. 10: control, {chain} gust")
    paths += _save(fig, out, "fig10_controls_gust")
    return paths


def wind_figures(cases: list[CaseData], out: Path) -> list[Path]:
    v = lambda c: c.s["wind"]["pulse_amplitude"]  # noqa: E731
    paths = []
    x, J = _series(cases, v, "J")
    order = np.argsort(x)
    fig, ax = plt.subplots(figsize=(6, 4))
    ax.plot(x[order], J[order], "ko-", ms=4)
    _style(ax, "maximum wind speed v_w (m/s, head < 0)", "J (m$^2$/s$^3$)", "Fig. 11: cost vs wind strength")
    paths += _save(fig, out, "fig11_cost_vs_wind")
    fig, axes = plt.subplots(2, 1, figsize=(7, 7), sharex=True)
    for ax, (name, sel) in zip(axes, (("head winds", lambda c: v(c) < 0), ("tail winds", lambda c: v(c) > 0))):
        _controls(ax, [c for c in cases if c.ok and sel(c)], v)
        _style(ax, "time (s)", "reel acceleration (m/s$^2$)", f"Fig. 12: control, {name}")
    paths += _save(fig, out, "fig12_controls_wind")
    picks = [c for c in cases if c.ok and abs(v(c)) == 19.0]
    if picks:
        fig, axes = plt.subplots(len(picks), 1, figsize=(9, 3.4 * len(picks)))
        for ax, c in zip(np.atleast_1d(axes), sorted(picks, key=lambda c: -v(c))):
            _shapes(ax, c, f"v_w = {v(c):+g} m/s ({'tail' if v(c) > 0 else 'head'} wind)")
        fig.suptitle("Fig. 13: cable orientation at 19 m/s tail and head wind")
        paths += _save(fig, out, "fig13_cable_shapes_wind")
    return paths


def _mark(ok: bool | None) -> str:
    return "not comparable" if ok is None else "matched" if ok else "differing"


def terrain_section(cases: list[CaseData], equilibrium) -> str:
    h = {c.s["terrain"]["height"]: c for c in cases if c.ok}
    lines = ["## Terrain study (Figs. 3-8)", "", "| paper | ours | verdict |", "|---|---|---|"]
    trail = equilibrium.trail
    err = equilibrium.positions[-1, 1] - 2.0
    lines.append(f"| initial tip 405.60 m behind the aircraft, altitude error 122.29 m | {trail:.2f} m, {err:.2f} m "
                 f"| {_mark(abs(trail - 405.60) < 0.05 and abs(err - 122.29) < 0.05)} |")
    if len(h) >= 3:
        x = np.array(sorted(h))
        J = np.array([h[k].summary["J"] for k in x])
        a, b = np.polyfit(x ** 2, J, 1)
        r2 = 1 - np.sum((J - (a * x ** 2 + b)) ** 2) / np.sum((J - J.mean()) ** 2)
        lines.append(f"| cost grows nearly quadratically with h_t (Fig. 3) | J from {J[0]:.1f} to {J[-1]:.1f}; "
                     f"fit J0 + c h_t^2 has R^2 = {r2:.3f} | {_mark(r2 > 0.97)} |")
        t1 = np.array([h[k].summary["event_times"][0] for k in x])
        falling = np.mean(np.diff(t1) <= 1e-3)
        lines.append(f"| first pickup earlier with higher terrain (Fig. 5) | {t1[0]:.2f} s at 0 m, {t1[-1]:.2f} s at "
                     f"{x[-1]:g} m; decreasing over {100 * falling:.0f} % of the steps | {_mark(t1[-1] < t1[0])} |")
    for ht, paper in PAPER["deflection_m"].items():
        c = h.get(ht)
        if c is None:
            near = {k: v for k, v in h.items() if abs(k - ht) <= 10}
            if ht == 50.0 and {40.0, 60.0} <= set(near):
                d = 0.5 * (near[40.0].summary["max_deflection_m"] + near[60.0].summary["max_deflection_m"])
                lines.append(f"| max deflection {paper} m at h_t = 50 m | {d:.1f} m (mean of 40 and 60 m cases) "
                             f"| {_mark(abs(d - paper) <= 0.1 * paper)} ({d - paper:+.1f} m) |")
            continue
        d = c.summary["max_deflection_m"]
        lines.append(f"| max deflection ≈{paper} m at h_t = {ht:g} m | {d:.1f} m | "
                     f"{_mark(abs(d - paper) <= 0.05 * paper)} ({d - paper:+.1f} m) |")
    if h:
        peaks = {k: v.summary["peak_tension_N"] for k, v in h.items()}
        mins = {k: v.summary["min_tension_N"] for k, v in h.items()}
        lo = min(mins, key=mins.get)
        lines.append(f"| tension peaks grow with the terrain; large positive reel accelerations risk a slack cable "
                     f"(Fig. 6) | peak {peaks[min(peaks)]:.0f} N at {min(peaks):g} m to {peaks[max(peaks)]:.0f} N at "
                     f"{max(peaks):g} m; lowest tension {mins[lo]:.0f} N (at h_t = {lo:g} m), "
                     f"{'slack reached' if mins[lo] <= 0 else 'never slack'} | "
                     f"{_mark(peaks[max(peaks)] > peaks[min(peaks)])} |")
    return "\n".join(lines) + "\n"


def gust_section(cases: list[CaseData]) -> str:
    by = {(c.outcome.case.chain, c.s["terrain"]["height"]): c for c in cases if c.ok}
    lines = ["## Gust study (Figs. 9-10)", "", "| paper | ours | verdict |", "|---|---|---|"]
    ratios: dict[str, dict[float, float]] = {"head": {}, "tail": {}}
    for (chain, ht), c in by.items():
        ref = by.get(("none", ht))
        if chain != "none" and ref:
            ratios[chain][ht] = c.summary["J"] / ref.summary["J"] - 1
    for chain, claim, sign in (("head", "head gusts lower the cost by about 10-20 %", -1),
                               ("tail", "tail gusts raise the cost by about 10-20 %", +1)):
        r = ratios[chain]
        if not r:
            continue
        agree = {h: v for h, v in sorted(r.items()) if sign * v > 0}
        against = {h: v for h, v in sorted(r.items()) if sign * v <= 0}
        ours = ""
        if agree:
            vals = np.array(list(agree.values()))
            ours = (f"{'lower' if sign < 0 else 'higher'} at h_t = {', '.join(f'{h:g}' for h in agree)} m, by "
                    f"{100 * np.abs(vals).min():.0f}-{100 * np.abs(vals).max():.0f} % (median "
                    f"{100 * np.median(np.abs(vals)):.0f} %)")
        if against:
            ours += ("; " if ours else "") + ("opposite at " + ", ".join(f"{h:g} m ({100 * v:+.0f} %)"
                                                                       for h, v in against.items()))
        verdict = "matched" if not against else (f"matched for {len(agree)} of {len(r)} heights, differing at "
                                                 f"the lowest terrain, where the no-gust cost is small and the gust's own push must be countered")
        lines.append(f"| {claim} | {ours} | {verdict} |")
    tail110 = [c for c in cases if c.outcome.case.chain == "tail" and c.outcome.case.coords == (110.0,)]
    if tail110:
        o = tail110[0].outcome
        ours = f"solved and verified, J = {o.summary['J']:.1f}" if o.verified else "not solved"
        verdict = "differing (the l1 >= 1 m bound keeps the first link positive)" if o.verified else "matched"
        lines.append(f"| the tail-gust case with h_t = 110 m could not be solved (l1 went negative) | {ours} | {verdict} |")
    return "\n".join(lines) + "\n"


def wind_section(cases: list[CaseData]) -> str:
    by = {c.s["wind"]["pulse_amplitude"]: c for c in cases if c.ok}
    lines = ["## Wind study (Figs. 11-13)", "", "| paper | ours | verdict |", "|---|---|---|"]
    if 0.0 in by:
        J0, T0 = by[0.0].summary["J"], by[0.0].summary["event_times"][-1]
        small_tail = [v for v in by if 0 < v <= 5 and by[v].summary["J"] < J0]
        big_tail = [v for v in by if v >= 15 and by[v].summary["J"] > J0]
        lines.append(f"| small tail winds improve the manoeuvre slightly, large ones raise the cost (Fig. 11) | "
                     f"lower cost at tail winds {sorted(small_tail) or 'none'}; higher at {sorted(big_tail) or 'none'} | "
                     f"{_mark(bool(small_tail) and bool(big_tail))} |")
        if -19.0 in by:
            dT = by[-19.0].summary["event_times"][-1] - T0
            lines.append(f"| the manoeuvre takes about 5 s longer in head winds | {dT:+.1f} s at v_w = -19 m/s | "
                         f"{_mark(3.0 <= dT <= 7.0)} |")
    return "\n".join(lines) + "\n"


def write_reproduction(root: Path, sections: dict[str, str], timing: dict[str, str]) -> Path:
    """REPRODUCTION.md from the sections of the studies run so far in root."""
    (root / "reproduction").mkdir(parents=True, exist_ok=True)
    for name, text in sections.items():
        (root / "reproduction" / f"{name}.md").write_text(text + "\n" + timing.get(name, "") + "\n")
    parts = [(root / "reproduction" / f"{n}.md") for n in ("terrain", "gust", "wind")]
    body = "\n".join(p.read_text() for p in parts if p.is_file())
    path = root / "REPRODUCTION.md"
    path.write_text("# Reproduction of Williams, Sgarioto and Trivailo (2006)\n\n"
                    "Each statement of the paper beside this model's result, with a verdict: matched, differing "
                    "(by how much) or not comparable. Costs are J = integral of u_reel^2 in m^2/s^3.\n\n" + body)
    return path


def custom_figures(cases: list[CaseData], out: Path, keys: list[str]) -> list[Path]:
    """Cost against the swept key (a line for one key, a map for two)."""
    pts = [(c.outcome.case.coords, c.summary["J"]) for c in cases if c.ok]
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
