"""Replaying runs from their logs alone: summary, figures, re-simulation, comparison."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from towcable.figures import plots
from towcable.logs import runlog
from towcable.report import summary_text
from towcable.planning.run_summary import RunSummary
from towcable.problem.scenario import Scenario

RESIMULATION_MATCH_M = 1e-3  # two runs of the verifier at rtol 1e-10 on the same control agree far better
OUT = Path("out") / "replay"  # where a log's figures go by default, in a folder named after it, as other commands'


class LogError(ValueError):
    """The log cannot be used for what was asked; the message says why."""


def describe(log: runlog.RunLog) -> str:
    counts = ", ".join(f"{len(v)} {k}" for k, v in sorted(log.messages.items()))
    text = f"{log.path}: {log.state} ({counts or 'no messages'})"
    for p in log.problems:
        text += f"\n  - {p}"
    return text


def _scenario(log: runlog.RunLog) -> Scenario:
    scenario = log.scenario
    if scenario is None:
        raise LogError(f"{log.path} has no run identity message: it is not a towcable run log")
    return scenario


def figures_folder(path: Path, out_dir: Path | None = None) -> Path:
    """Where a log's replayed figures go: out_dir, else OUT/<the log's name>."""
    return out_dir if out_dir is not None else OUT / path.stem


def replay_flight(path: Path, out_dir: Path | None = None) -> tuple[runlog.RunLog, list[Path]]:
    """A flight's log: its summary and figures, from the log alone."""
    from towcable.figures.flight_figures import flight_figures
    from towcable.flight.flight_log import read_flight
    from towcable.report import flight_text

    log, flight = read_flight(path)
    print(describe(log))
    print(flight_text(flight.summary) if flight.summary else
          f"no summary: the flight stopped after {len(flight.replans)} logged re-plans")
    figs = flight_figures(flight, figures_folder(path, out_dir)) if flight.trajectory else []
    print(f"figures: {', '.join(str(f) for f in figs) or 'none (nothing to draw)'}")
    return log, figs


def replay(path: Path, out_dir: Path | None = None) -> tuple[runlog.RunLog, list[Path]]:
    """Prints what the log holds and redraws its figures (from the log alone)."""
    log = runlog.read(path)
    ident = log.first("/run/identity")
    if ident is not None and ident.get("kind") == "flight":
        return replay_flight(path, out_dir)
    print(describe(log))
    s = _scenario(log)
    iterations = log.all("/solver/iteration")
    summary = log.first("/summary")
    out_dir = figures_folder(path, out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    figs = []
    if iterations:
        figs.append(plots.convergence(iterations, out_dir / "convergence.png", f"IPOPT progress, {path.name}"))
    if summary is not None:
        print(summary_text(RunSummary.from_dict(summary)))
    else:
        last = iterations[-1] if iterations else None
        print(f"no summary: the run stopped after {len(iterations)} logged iterations"
              + (f" (last: J = {last['objective']:.5f}, inf_pr = {last['inf_pr']:.2e})" if last else ""))
    plan, traj = log.plan, log.trajectory
    if plan is not None and traj is not None:
        figs += plots.solve_figures(traj, plan, s, out_dir)
    print(f"figures in {out_dir}: {', '.join(f.name for f in figs) or 'none (nothing to draw)'}")
    return log, figs


def resimulate_log(path: Path) -> float:
    """Re-runs the logged control through the verifier's integrator and returns the largest
    difference (m) of the tip position from the logged trajectory."""
    from fmpy import read_model_description

    from towcable.fmu_build import build_fmu
    from towcable.planning.verify import resimulate as verify

    log = runlog.read(path)
    s = _scenario(log)
    ident = log.first("/run/identity")
    plan, logged = log.plan, log.trajectory
    if plan is None or logged is None:
        raise LogError(f"{path} has no solution and trajectory to re-simulate ({log.state})")
    fmu_path = build_fmu(ident["n_links"])
    guid = read_model_description(str(fmu_path)).guid
    if guid != ident["fmu_guid"]:
        print(f"note: the model built now ({guid}) differs from the logged one ({ident['fmu_guid']})")
    check = verify(s, plan)
    if check.trajectory is None:
        raise LogError(f"the logged plan could not be re-simulated: {check.error}")
    new = check.trajectory
    worst = 0.0
    for name in ("x_tip", "h_tip"):
        worst = max(worst, float(np.max(np.abs(np.interp(logged["time"], new["time"], new[name]) - logged[name]))))
    print(f"re-simulated {path.name}: largest tip-position difference from the log {worst:.2e} m "
          f"({'matches' if worst < RESIMULATION_MATCH_M else 'DOES NOT match'} within {RESIMULATION_MATCH_M:g} m)")
    return worst


def compare(a: Path, b: Path, out_dir: Path) -> Path:
    """Overlays two runs' controls and tip paths and prints their summaries side by side."""
    logs = [runlog.read(a), runlog.read(b)]
    rows = [("J (m^2/s^3)", "J"), ("status", "status"), ("verified", "verified"), ("iterations", "iterations"),
            ("wall (s)", "wall_s"), ("peak tension (N)", "peak_tension_N"), ("max deflection (m)", "max_deflection_m"),
            ("min clearance (m)", "min_clearance_m")]
    sums = [log.first("/summary") or {} for log in logs]
    print(f"{'':<22}{a.name[:40]:>42}{b.name[:40]:>42}")
    for label, key in rows:
        print(f"{label:<22}" + "".join(f"{_fmt(sm.get(key)):>42}" for sm in sums))
    print(f"{'event times (s)':<22}" + "".join(f"{', '.join(f'{t:.3f}' for t in sm.get('event_times', [])):>42}"
                                           for sm in sums))
    runs = []
    for path, log in zip((a, b), logs):
        plan, traj = log.plan, log.trajectory
        if plan is None or traj is None:
            raise LogError(f"{path} has no solution and trajectory to compare ({log.state})")
        runs.append((path.stem, plan, traj, _scenario(log)))
    out_dir.mkdir(parents=True, exist_ok=True)
    fig = plots.save(plots.compare_figure(runs), out_dir / "compare.png")
    print(f"wrote {fig}")
    return fig


def _fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    return "-" if v is None else str(v)


def table(folder: Path) -> list[dict]:
    """One row per log in a folder and its subfolders (a study's logs are in one of their
    own), named by its path in the folder: scenario, key parameters (h_t of a hill only),
    results."""
    rows = []
    for path in sorted(folder.rglob("*.mcap")):
        name = path.relative_to(folder).as_posix()
        try:
            log = runlog.read(path, {"/run/identity", "/summary"})
            s = log.first("/run/identity")["scenario"]
            sm = log.first("/summary") or {}
            hill = s["terrain"]["kind"] == "hill"
            rows.append({"log": name, "scenario": s["name"], "h_t": s["terrain"]["height"] if hill else None,
                         "wind": s["wind"]["pulse_amplitude"] or s["wind"]["speed"], "J": sm.get("J"),
                         "status": sm.get("status", log.state), "verified": sm.get("verified", False),
                         "wall_s": sm.get("wall_s")})
        except (runlog.NotAnMcapFile, TypeError, KeyError):
            rows.append({"log": name, "scenario": "?", "h_t": None, "wind": None, "J": None,
                         "status": "unreadable", "verified": False, "wall_s": None})
    return rows
