"""Parameter sweeps: one logged, verified solve per case, by continuation.

Cases are solved in sweep order along chains; each warm-starts from the nearest case
of its chain already verified, and independent chains may run in parallel processes.
A case that fails is retried from its other solved neighbours, then from the
equilibrium guess, before it is reported failed (with a mesh tolerance, each solve also
retries itself on a finer control mesh, see optimizer.mesh). A case
whose verified log exists is skipped, so an interrupted sweep resumes where it stopped."""

from __future__ import annotations

import concurrent.futures
import csv
import dataclasses
import itertools
import multiprocessing
import re
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from towcable import runlog, scenario as scn
from towcable.capture import Capture
from towcable.optimizer.plan import Plan
from towcable.run import solve

GUST_X = (200.0, 400.0)  # eq 68
WIND_X = (0.0, 800.0)  # eq 69
SNATCH_HEIGHTS = (0.0, 50.0)  # m, the hills of the snatch study
SNATCH_SPEEDS = (None, 35.0, 30.0, 25.0, 20.0, 15.0, 10.0, 5.0)  # m/s, its limits on the capture speed (None: none)
VERIFY_ON = {"snatch": "elastic"}  # the studies whose plans are also re-simulated on the elastic line
UNLIMITED_SPEED_M_S = 45.0  # where "no limit" sits among the limits, for the continuation's distances


@dataclass
class Case:
    label: str
    overrides: dict  # dotted scenario keys -> values
    coords: tuple  # position in the sweep, for the nearest-neighbour continuation
    chain: str = ""  # cases of one chain warm-start only from each other


@dataclass
class Outcome:
    case: Case
    summary: dict | None
    log: Path
    attempts: list[str] = field(default_factory=list)
    skipped: bool = False
    plan: Plan | None = None  # the solved plan, for neighbours to warm-start from

    @property
    def warm_start(self) -> Plan | Path:
        """What a neighbour warm-starts from: the plan in memory, else the case's log."""
        return self.plan if self.plan is not None else self.log

    @property
    def verified(self) -> bool:
        return bool(self.summary and self.summary.get("verified"))


def case_id(case: Case) -> str:
    return re.sub(r"[^A-Za-z0-9_.+-]", "_", case.label)


def parse_sweep(text: str) -> tuple[str, list[float]]:
    """'terrain.height=0:110:10' (inclusive range) or 'wind.speed=-5,0,5'."""
    key, sep, values = text.partition("=")
    if not sep or "." not in key:
        raise ValueError(f"--sweep {text!r}: expected section.key=start:stop:step or section.key=v1,v2,...")
    try:
        if ":" in values:
            start, stop, step = (float(v) for v in values.split(":"))
            if step <= 0 or stop < start:
                raise ValueError
            vals = list(np.round(np.arange(start, stop + step / 2, step), 10))
        else:
            vals = [float(v) for v in values.split(",")]
    except ValueError:
        raise ValueError(f"--sweep {text!r}: the values must be start:stop:step with step > 0, "
                         "or a list of numbers") from None
    section, _, name = key.partition(".")
    fields = {f.name: f for f in dataclasses.fields(scn.SECTIONS[section])} if section in scn.SECTIONS else {}
    if name not in fields:
        raise ValueError(f"--sweep {text!r}: {key} is not a scenario key")
    if fields[name].type not in ("int", "float"):
        raise ValueError(f"--sweep {text!r}: {key} is not a number, so it cannot be swept")
    if fields[name].type == "int":
        if any(v != int(v) for v in vals):
            raise ValueError(f"--sweep {text!r}: {key} takes whole numbers")
        vals = [int(v) for v in vals]
    return key, vals


def paper_cases(name: str) -> list[Case]:
    heights = [float(h) for h in range(0, 120, 10)]
    hill = lambda h: {"terrain.kind": "hill", "terrain.height": h}  # noqa: E731
    if name == "terrain":  # two chains: up from flat ground, down from the highest hill
        return ([Case(f"terrain_ht{h:g}", hill(h), (h,), "up") for h in heights if h <= 50]
                + [Case(f"terrain_ht{h:g}", hill(h), (h,), "down") for h in reversed(heights) if h > 50])
    if name == "gust":
        cases = []
        for chain, A in (("none", 0.0), ("head", -10.0), ("tail", 10.0)):
            gust = {"wind.pulse_amplitude": A, "wind.pulse_x0": GUST_X[0], "wind.pulse_x1": GUST_X[1]}
            cases += [Case(f"gust_{chain}_ht{h:g}", {**hill(h), **gust}, (h,), chain) for h in heights]
        return cases
    if name == "wind":
        speeds = [0.0] + [float(v) for v in range(1, 20, 2)] + [float(-v) for v in range(1, 20, 2)]
        return [Case(f"wind_vw{v:+g}", {"terrain.kind": "hill", "terrain.height": 0.0, "wind.pulse_amplitude": v,
                                        "wind.pulse_x0": WIND_X[0], "wind.pulse_x1": WIND_X[1]}, (v,),
                     "head" if v < 0 else "tail")
                for v in speeds]
    if name == "snatch":  # impulsive captures, ever softer: a chain per hill and reel-rate condition
        return [_snatch_case(h, reel, v) for h in SNATCH_HEIGHTS for reel in ("zero", "free") for v in SNATCH_SPEEDS]
    raise ValueError(f"unknown study {name!r}: terrain, gust, wind, snatch or custom")


def _snatch_case(height: float, reel: str, speed: float | None) -> Case:
    overrides = {"terrain.kind": "hill", "terrain.height": height, "pickup.capture": "impulsive",
                 "pickup.0.reel_rate_at_capture": reel}
    if speed is not None:
        overrides["pickup.0.max_capture_speed"] = speed
    label = f"snatch_ht{height:g}_{reel}_v{'none' if speed is None else f'{speed:g}'}"
    return Case(label, overrides, (UNLIMITED_SPEED_M_S if speed is None else speed,), f"ht{height:g}_{reel}")


def custom_cases(sweeps: list[str]) -> list[Case]:
    if not 1 <= len(sweeps) <= 2:
        raise ValueError("a custom study needs one or two --sweep options")
    axes = [parse_sweep(s) for s in sweeps]
    cases = []
    for combo in itertools.product(*[vals for _, vals in axes]):
        label = "_".join(f"{k.split('.')[-1]}{v:g}" for (k, _), v in zip(axes, combo))
        cases.append(Case(label, {k: v for (k, _), v in zip(axes, combo)}, tuple(float(v) for v in combo)))
    return cases


def _distance(a: Case, b: Case, scale: np.ndarray) -> float:
    return float(np.linalg.norm((np.array(a.coords) - np.array(b.coords)) / scale))


def run_study(cases: list[Case], out: Path, scenario_path: str | Path | None = None, base_overrides: dict | None = None,
              say=print, log_dir: Path | None = None, jobs: int = 1, verify_on: str = "rigid") -> list[Outcome]:
    """Solves every case (continuation, retries, resume); returns their outcomes in case
    order. Each case's run is logged in log_dir (default: out/logs) under a time-first
    name. With jobs > 1, independent chains run in that many processes at once (each
    solve then single-process). verify_on: as towcable.solve's, for every case."""
    out.mkdir(parents=True, exist_ok=True)
    log_dir = Path(log_dir) if log_dir is not None else out / "logs"
    log_dir.mkdir(parents=True, exist_ok=True)
    coords = np.array([c.coords for c in cases], dtype=float)
    scale = np.where(np.ptp(coords, axis=0) > 0, np.ptp(coords, axis=0), 1.0)
    chains: dict[str, list[tuple[int, Case]]] = {}
    for k, case in enumerate(cases, start=1):
        chains.setdefault(case.chain, []).append((k, case))
    jobs = max(1, min(jobs, len(chains)))
    overrides = dict(base_overrides or {})
    if jobs > 1:
        overrides.setdefault("solver.workers", 1)
    ctx = _Context(out, log_dir, scenario_path, overrides, scale, len(cases), verify_on)
    t0 = time.perf_counter()
    results: dict[int, Outcome] = {}
    if jobs == 1:
        for chain in chains.values():
            results.update(_run_chain(ctx, chain, say))
    else:
        mp = multiprocessing.get_context("fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn")
        with concurrent.futures.ProcessPoolExecutor(jobs, mp_context=mp) as pool:
            for done in pool.map(_run_chain, [ctx] * len(chains), list(chains.values()), [print] * len(chains)):
                results.update(done)
    outcomes = [results[k] for k in sorted(results)]
    say(f"{sum(o.verified for o in outcomes)}/{len(cases)} verified in {time.perf_counter() - t0:.0f} s")
    return outcomes


@dataclass
class _Context:
    out: Path
    log_dir: Path
    scenario_path: str | Path | None  # a file or a packaged scenario's name
    overrides: dict
    scale: np.ndarray
    total: int
    verify_on: str = "rigid"


def _run_chain(ctx: _Context, chain: list[tuple[int, Case]], say) -> dict[int, Outcome]:
    """Solves one chain's cases in order, each from its nearest verified predecessor."""
    done: dict[int, Outcome] = {}
    times = []
    for position, (k, case) in enumerate(chain):
        found = _verified_log(ctx.log_dir, case, _case_scenario(ctx, case)[1], ctx.verify_on)
        if found is not None:
            done[k] = Outcome(case, found[1], found[0], skipped=True)
            say(f"[{k}/{ctx.total}] {case.label}: verified log exists, skipped")
            continue
        start = time.perf_counter()
        done[k] = outcome = _solve_case(ctx, case, [o for o in done.values() if o.verified])
        times.append(time.perf_counter() - start)
        left = (len(chain) - position - 1) * float(np.mean(times))
        sm = outcome.summary or {}
        say(f"[{k}/{ctx.total}] {case.label}: {'verified' if outcome.verified else 'FAILED'} "
            f"J = {sm.get('J', float('nan')):.3f} ({outcome.attempts[-1]}, {times[-1]:.1f} s); "
            f"about {left:.0f} s left in this chain")
    return done


def _case_scenario(ctx: _Context, case: Case) -> tuple[dict, scn.Scenario]:
    """The case's scenario as given and resolved (named after the case)."""
    given = scn.read_raw(ctx.scenario_path, {**ctx.overrides, **case.overrides})
    return given, dataclasses.replace(scn.Scenario.from_dict(given), name=case_id(case))


def _solve_case(ctx: _Context, case: Case, solved: list[Outcome]) -> Outcome:
    given, s = _case_scenario(ctx, case)
    log = ctx.log_dir / runlog.log_name(s)
    neighbours = sorted(solved, key=lambda o: _distance(o.case, case, ctx.scale))
    attempts = [(f"warm from {o.case.label}", o.warm_start) for o in neighbours[:3]]
    attempts.append(("from the equilibrium guess", None))
    outcome = Outcome(case, None, log)
    for how, warm in attempts:
        outcome.attempts.append(how)
        result = solve(s, warm_start=warm, log_path=log, given=given, verify_on=ctx.verify_on)
        if result.interrupted:
            raise KeyboardInterrupt
        outcome.summary, outcome.plan = result.summary, result.plan
        if outcome.verified:
            break
    return outcome


def _verified_log(log_dir: Path, case: Case, s: scn.Scenario, verify_on: str) -> tuple[Path, dict] | None:
    """The newest verified log of this case, of this very scenario (a log of the same label
    from another scenario file or other overrides does not count), re-simulated on the
    elastic line too if verify_on asks for it."""
    expected = runlog.json_safe(s.to_dict())
    for log in sorted(log_dir.glob(f"*_{case_id(case)}_*.mcap"), reverse=True):
        try:
            read = runlog.read(log, {"/summary", "/run/identity"})
        except runlog.NotAnMcapFile:
            continue
        summary, ident = read.first("/summary"), read.first("/run/identity")
        elastic_done = verify_on != "elastic" or (summary or {}).get("elastic") is not None
        if summary and summary.get("verified") and elastic_done and ident and ident["scenario"] == expected:
            return log, summary
    return None


CSV_DIGITS = 12  # the CSV keeps J to compare runs; the Markdown table is for reading
COLUMNS = ["case", "status", "verified", "J", "J_mesh_error_rel", "intervals_per_phase", "event_times", "final_time",
           "iterations", "wall_s", "miss_m", "min_clearance_m", "peak_tension_N", "min_tension_N", "max_deflection_m",
           "capture_speed_mps", "impulse_ignored_Ns", "impulse_tow_point_Ns", "energy_dissipated_J",
           "elastic_peak_tension_N", "elastic_peak_time_s", "elastic_slack_links", "attempts"]


def results_rows(outcomes: list[Outcome]) -> list[dict]:
    rows = []
    for o in outcomes:
        sm = o.summary or {}
        times = sm.get("event_times", [])
        rows.append({"case": o.case.label, "status": sm.get("status", "not run"), "verified": o.verified,
                     "J": sm.get("J"), "J_mesh_error_rel": sm.get("J_mesh_error_rel"),
                     "intervals_per_phase": sm.get("intervals_per_phase"), "event_times": times,
                     "final_time": times[-1] if times else None,
                     "iterations": sm.get("iterations"), "wall_s": sm.get("wall_s"), "miss_m": sm.get("miss_m"),
                     "min_clearance_m": sm.get("min_clearance_m"), "peak_tension_N": sm.get("peak_tension_N"),
                     "min_tension_N": sm.get("min_tension_N"), "max_deflection_m": sm.get("max_deflection_m"),
                     **_capture_columns(sm.get("captures", [])), **_elastic_columns(sm.get("elastic")),
                     "attempts": "skipped (resumed)" if o.skipped else "; ".join(o.attempts)})
    return rows


def _capture_columns(captures: list[dict]) -> dict:
    """Per capture of a payload: the tip's speed, and the impulse of its model (the paper's,
    carried by nothing, or the tow point's) and the energy it dissipates."""
    taken = [Capture.from_dict(c) for c in captures if c["payload_mass_kg"] > 0]

    def each(field):
        return [getattr(c, field) for c in taken] if taken else None

    return {"capture_speed_mps": each("tip_ground_speed_mps"), "impulse_ignored_Ns": each("impulse_ignored_Ns"),
            "impulse_tow_point_Ns": each("tow_point_impulse_Ns"), "energy_dissipated_J": each("energy_dissipated_J")}


def _elastic_columns(elastic: dict | None) -> dict:
    """The plan on the elastic line: its peak tension, when, and the links that went slack."""
    e = elastic or {}
    return {"elastic_peak_tension_N": e.get("peak_tension_N"), "elastic_peak_time_s": e.get("peak_time_s"),
            "elastic_slack_links": e.get("slack_links")}


def _cell(v, digits: int = 4) -> str:
    """A table cell: floats to `digits` significant digits, lists space-separated."""
    if isinstance(v, float):
        return f"{v:.{digits}g}"
    if isinstance(v, list):
        return " ".join(_cell(x, digits) for x in v)
    return "" if v is None else str(v)


def write_tables(outcomes: list[Outcome], out: Path, name: str) -> tuple[Path, Path]:
    rows = results_rows(outcomes)
    csv_path, md_path = out / f"{name}_results.csv", out / f"{name}_results.md"
    with open(csv_path, "w", newline="") as f:
        w = csv.DictWriter(f, COLUMNS)
        w.writeheader()
        for r in rows:
            w.writerow({k: _cell(r[k], CSV_DIGITS) for k in COLUMNS})
    lines = ["| " + " | ".join(COLUMNS) + " |", "|" + "---|" * len(COLUMNS)]
    lines += ["| " + " | ".join(_cell(r[k]) for k in COLUMNS) + " |" for r in rows]
    md_path.write_text(f"# Study '{name}'\n\n" + "\n".join(lines) + "\n")
    return csv_path, md_path
