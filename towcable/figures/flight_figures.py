"""Figures of guided flights: one flight's path and time histories, and a Monte Carlo
campaign's miss distribution and tip paths."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from towcable.flight import monte_carlo
from towcable.flight.guidance import FlightResult
from towcable.figures.plots import draw_shapes, plt, save
from towcable.flight.replan import ReplanOutcome
from towcable.problem.terrain import profile


def _masses(traj: dict, links: int) -> np.ndarray:
    return np.stack([np.column_stack([traj[f"x[{j}]"], traj[f"h[{j}]"]]) for j in range(1, links + 1)], axis=1)


def path_figure(flight: FlightResult, path: Path) -> Path:
    """The true cable every 2 s, the tip's path, the tip paths the re-plans expected, the
    terrain and the targets."""
    s, traj, links = flight.scenario, flight.trajectory, flight.options.truth_links
    t = np.array(traj["time"])
    tow = np.column_stack([traj["x_a"], traj["h_a"]])
    fig, ax = plt.subplots(figsize=(11, 5))
    for k, r in enumerate(r for r in flight.replans if r.tip_path):
        tip = np.array(r.tip_path)  # (x, h) or (x, y, h): the height last
        ax.plot(tip[:, 0], tip[:, -1], "-", color="tab:green", lw=0.6, alpha=0.35,
                label="planned tip paths" if k == 0 else None)
    xs = np.linspace(min(traj["x_tip"]) - 50, max(traj["x_a"]) + 50, 400)
    draw_shapes(ax, t, tow, _masses(traj, links), 2.0, (xs, profile(s.terrain, xs)), [(p.x, p.h) for p in s.pickup])
    loop = "open loop" if flight.options.open_loop else f"re-planned every {flight.options.replan_every_s:g} s"
    misses = ", ".join("-" if m is None else f"{m:.2f}" for m in (flight.summary.miss_m if flight.summary else ()))
    ax.set_title(f"Flight ({loop}, {links}-link truth): misses {misses} m")
    ax.legend(loc="upper right")
    return save(fig, path)


def time_figure(flight: FlightResult, path: Path) -> Path:
    """Against time: the flown reel acceleration with the re-plans' takeovers, the tip's
    clearance, the tow-point tension and the planner's wind estimate."""
    traj = flight.trajectory
    t = np.array(traj["time"])
    fig, axes = plt.subplots(4, 1, figsize=(10, 10), sharex=True)
    axes[0].plot(t, traj["u_reel"], "-", lw=1)
    for r in flight.replans:
        if r.takes_over_s is not None:
            axes[0].axvline(r.takes_over_s, color="tab:orange" if r.outcome == ReplanOutcome.FALLBACK else "0.8",
                            lw=0.5, zorder=0)
        else:
            axes[0].axvline(r.t_s, color="tab:red", lw=0.8, zorder=0)
    axes[0].set_ylabel("u_reel (m/s^2)")
    axes[0].set_title("flown control (grey: re-plan takes over; orange: fallback; red: failed)")
    axes[1].plot(t, traj["clearance"], "-", lw=1)
    axes[1].axhline(flight.scenario.terrain.clearance, color="tab:red", ls="--", lw=0.8, label="clearance")
    axes[1].set_ylabel("tip above terrain (m)")
    axes[1].set_yscale("symlog", linthresh=2.0)
    axes[1].legend(loc="upper right")
    axes[2].plot(t, traj["tension"], "-", lw=1)
    axes[2].set_ylabel("tow-point tension (N)")
    if flight.replans:
        axes[3].step([r.t_s for r in flight.replans], [r.wind_estimate_mps for r in flight.replans], where="post")
    axes[3].set_ylabel("wind estimate (m/s)")
    axes[3].set_xlabel("t (s)")
    for ax in axes:
        ax.grid(True, alpha=0.3)
    return save(fig, path)


def estimate_figure(flight: FlightResult, path: Path) -> Path:
    """estimate_plot, saved at path."""
    return save(estimate_plot(flight), path)


def estimate_plot(flight: FlightResult):
    """The filter's tip error against the truth's on each axis, with its +-3 sigma band:
    where the error leaves the band the filter is overconfident."""
    track = flight.estimate
    fig, axes = plt.subplots(2, 1, figsize=(11, 6), sharex=True)
    for k, (ax, axis) in enumerate(zip(axes, ("x (along track)", "h (up)"))):
        error, band = track.estimate_m[:, k] - track.truth_m[:, k], 3.0 * track.sigma_m[:, k]
        ax.fill_between(track.t_s, -band, band, color="tab:blue", alpha=0.2, label="+-3 sigma")
        ax.plot(track.t_s, error, color="tab:blue", lw=0.8, label="estimate - truth")
        ax.set_ylabel(f"tip {axis} error (m)")
        ax.grid(True, alpha=0.3)
    for t in (flight.summary.capture_time_s if flight.summary else ()):
        for ax in axes:
            if t is not None:
                ax.axvline(t, color="tab:red", ls="--", lw=0.8)
    axes[0].legend(loc="upper right")
    axes[1].set_xlabel("time (s); dashed: captures")
    axes[0].set_title(f"The filter's tip: at most {track.error_max_m:.2f} m and {track.error_sigma_max:.1f} sigma off")
    return fig


def preview_plot(flight: FlightResult):
    """The wind preview's table along x against the truth's wind at the aircraft, binned
    alike, both less the nominal wind; the targets marked."""
    track = flight.preview
    fig, ax = plt.subplots(figsize=(11, 4))
    ax.plot(track.x_m, track.truth_mps, "-", color="0.3", lw=1.2, label="truth at the aircraft")
    ax.plot(track.x_m, track.preview_mps, ".-", color="tab:blue", lw=0.8, ms=3, label="preview (air data)")
    for pickup in flight.scenario.pickup:
        ax.axvline(pickup.x, color="tab:red", ls="--", lw=0.8)
    ax.set_xlabel("x (m); dashed: targets")
    ax.set_ylabel("wind along +x less nominal (m/s)")
    ax.set_title(f"The wind preview: rms {track.error_rms_mps:.2f} m/s, at most {track.error_max_mps:.2f} m/s off")
    ax.legend(loc="upper right")
    ax.grid(True, alpha=0.3)
    return fig


def flight_figures(flight: FlightResult, out: Path) -> list[Path]:
    """A flight's figures in `out`: its path and its time histories, with a filter its tip
    error against its 3 sigma, and with the wind preview its table against the truth."""
    out.mkdir(parents=True, exist_ok=True)
    figures = [path_figure(flight, out / "flight_path.png"), time_figure(flight, out / "flight_time.png")]
    if flight.estimate is not None and len(flight.estimate.t_s):
        figures.append(estimate_figure(flight, out / "flight_estimate.png"))
    if flight.preview is not None and len(flight.preview.x_m):
        figures.append(save(preview_plot(flight), out / "flight_wind_preview.png"))
    return figures


def miss_figure(misses: dict[str, np.ndarray], radius_m: float, path: Path) -> Path:
    """Histogram and empirical CDF of every target's miss, one series per loop (open,
    closed); misses maps a label to an array (flights, targets)."""
    fig, (ax_h, ax_c) = plt.subplots(1, 2, figsize=(11, 4.5))
    finite = np.concatenate([m[np.isfinite(m)].ravel() for m in misses.values()] + [np.array([radius_m])])
    bins = np.logspace(np.log10(max(finite.min(), 1e-3)), np.log10(finite.max() * 1.1), 30)
    for label, m in misses.items():
        values = np.sort(m[np.isfinite(m)].ravel())
        ax_h.hist(values, bins=bins, alpha=0.5, label=label)
        ax_c.step(values, np.arange(1, len(values) + 1) / max(len(values), 1), where="post", label=label)
    for ax in (ax_h, ax_c):
        ax.axvline(radius_m, color="tab:red", ls="--", lw=0.8, label="capture radius")
        ax.set_xscale("log")
        ax.set_xlabel("miss distance (m)")
        ax.grid(True, alpha=0.3)
        ax.legend()
    ax_h.set_ylabel("targets")
    ax_c.set_ylabel("fraction of targets within")
    return save(fig, path)


def paths_figure(scenario, tips: list[tuple[bool, list, list]], path: Path) -> Path:
    """The tip's path of every flight, (open_loop, x, h) each: closed loop solid, open loop faint."""
    fig, ax = plt.subplots(figsize=(11, 5))
    for open_loop, x, h in tips:
        style = dict(color="tab:orange", alpha=0.25, lw=0.5) if open_loop else dict(color="tab:blue", alpha=0.4,
                                                                                    lw=0.6)
        ax.plot(x, h, "-", **style)
    xs = np.linspace(min(min(x) for _, x, _ in tips) - 20, scenario.pickup[-1].x + 100, 400)
    ax.fill_between(xs, profile(scenario.terrain, xs), -5, color="0.8", label="terrain")
    for i, p in enumerate(scenario.pickup):
        ax.plot([p.x], [p.h], "kx", ms=8, mew=2, label="targets" if i == 0 else None)
    ax.plot([], [], color="tab:blue", label="closed loop")
    ax.plot([], [], color="tab:orange", label="open loop")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("h (m)")
    ax.set_ylim(bottom=-5)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="upper right")
    opened = sum(open_loop for open_loop, _, _ in tips)
    ax.set_title(f"Tip paths of {len(tips) - opened} closed-loop and {opened} open-loop flights")
    return save(fig, path)


def campaign_figures(s, records: list[dict], radius_m: float, out: Path) -> list[Path]:
    """A Monte Carlo campaign's figures: the miss distribution by loop and every tip path."""
    misses = {f"{loop} loop": np.array([flight.miss_m for flight in flights], dtype=float)
              for loop, flights in monte_carlo.by_loop(records).items()}
    return [miss_figure(misses, radius_m, out / "miss_distribution.png"),
            paths_figure(s, [(r["loop"] == "open", r["tip"]["x"], r["tip"]["h"]) for r in records],
                         out / "tip_paths.png")]
