"""Parameter sweeps: one logged, verified solve per case, by continuation, as a Dask task
graph (towcable.base.cluster).

Cases are solved in sweep order along chains: each case is a task that depends on the
cases of its chain before it (and on its seed, a case of another chain: a grid's
neighbour row), and warm-starts from the secant predictor of the two nearest of them that
were verified, when it lies on their line, else from the nearest, their plans travelling
as data; independent chains run at once. A case that fails is retried from its nearest
solved neighbours, then from the equilibrium guess, before it is reported
failed (with a mesh tolerance, each solve also retries itself on a finer control mesh,
see optimizer.mesh). A worker returns its case's log as bytes, which the client writes.
A case whose verified log exists is skipped (unless forced), so an interrupted sweep
resumes where it stopped; a worker that dies loses only its task, which Dask runs again elsewhere."""

from __future__ import annotations

import csv
import dataclasses
import itertools
import math
import os
import re
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np
from distributed import as_completed

from towcable.base import cluster
from towcable.logs import runlog
from towcable.problem import paper, scenario as scn
from towcable.problem.capture import Capture
from towcable.fmu_build import build_elastic3d_fmu, build_elastic_fmu
from towcable.planning.cable_model import model_fmu_path
from towcable.optimizer.plan import Plan, secant
from towcable.planning.elastic_line import ElasticRun
from towcable.planning.run import logged_plan, solve
from towcable.planning.run_summary import RunSummary
from towcable.studies import STUDIES
from towcable.studies.case import Case, Outcome, case_id

SNATCH_HEIGHTS = (0.0, 50.0)  # m, the hills of the snatch study
SNATCH_SPEEDS = (None, 35.0, 30.0, 25.0, 20.0, 15.0, 10.0, 5.0)  # m/s, its limits on the capture speed (None: none)
VERIFY_ON = {"snatch": "elastic"}  # the studies whose plans are also re-simulated on the elastic line
SECANT_LINE = 1e-9  # relative to the step between a case's two nearest: off their line beyond it, or past one step
UNLIMITED_SPEED_M_S = 45.0  # where "no limit" sits among the limits, for the continuation's distances
MAX_CASES = 1000  # a custom study's cases at most, a grid's included: each is a logged solve


def _sweep_values(text: str, values: str) -> list[float]:
    """The values of the --sweep `text`'s SPEC `values`, start:stop:step (inclusive) or
    v1,v2,...: finite numbers, at most MAX_CASES of them, refused before any is built."""
    ranged = ":" in values
    try:
        numbers = [float(v) for v in values.split(":" if ranged else ",")]
    except ValueError:
        numbers = []
    if not (numbers and all(math.isfinite(v) for v in numbers)
            and (not ranged or (len(numbers) == 3 and numbers[2] > 0 and numbers[1] >= numbers[0]))):
        raise ValueError(f"--sweep {text!r}: the values must be start:stop:step with step > 0 and stop >= start, "
                         "or a list of numbers, each finite")
    if ranged:
        start, stop, step = numbers
        if not (stop - start) / step < MAX_CASES:  # refused before numpy is asked for them
            raise ValueError(_too_many(f"--sweep {text!r}", (stop - start) / step + 1))
        numbers = [float(v) for v in np.round(np.arange(start, stop + step / 2, step), 10)]
    if len(numbers) > MAX_CASES:
        raise ValueError(_too_many(f"--sweep {text!r}", len(numbers)))
    return numbers


def _too_many(what: str, count: float) -> str:
    """The message for a custom study of more than MAX_CASES cases."""
    return f"{what}: {count:.0f} cases, allowed at most {MAX_CASES} in a custom study (each case is a solve)"


def parse_sweep(text: str) -> tuple[str, list[float]]:
    """'terrain.height=0:110:10' (inclusive range) or 'wind.speed=-5,0,5'."""
    key, sep, values = text.partition("=")
    if not sep or "." not in key:
        raise ValueError(f"--sweep {text!r}: expected section.key=start:stop:step or section.key=v1,v2,...")
    vals = _sweep_values(text, values)
    swept = scenario_field(key)
    if swept is None:
        raise ValueError(f"--sweep {text!r}: {key} is not a scenario key")
    if swept.type not in ("int", "float"):
        raise ValueError(f"--sweep {text!r}: {key} is not a number, so it cannot be swept")
    if swept.type == "int":
        if any(v != int(v) for v in vals):
            raise ValueError(f"--sweep {text!r}: {key} takes whole numbers")
        vals = [int(v) for v in vals]
    return key, vals


# The paper's problem sizes no line: its studies plan without a breaking load, and
# REPRODUCTION.md says which of their plans a 2 mm steel line would not carry.
PAPER_PROBLEM = {"cable.breaking_load": math.inf}


def scenario_field(key: str) -> dataclasses.Field | None:
    """The scenario field of a dotted key as --set takes it: section.key, pickup.key (every
    pickup) or pickup.N.key (the N-th, from 0); None if there is none."""
    section, _, name = key.partition(".")
    if section == "pickup":
        index, dot, rest = name.partition(".")
        name = rest if dot and index.isdigit() else name
        fields = dataclasses.fields(scn.Pickup)
    else:
        fields = dataclasses.fields(scn.SECTIONS[section]) if section in scn.SECTIONS else ()
    return next((f for f in fields if f.name == name), None)


UNIT = re.compile(r"[A-Za-z]{1,3}(\^\d)?([ /][A-Za-z]{1,3}(\^\d)?)*")  # m, m/s^2, N s, kg/m^3


def axis_label(key: str) -> str:
    """A swept key with its unit, for a figure's axis: the field's unit (an FMU variable's),
    else the unit its doc starts with ("m, hill height"), else the key alone."""
    swept = scenario_field(key)
    meta = swept.metadata if swept is not None else {}
    unit = meta.get("unit") or (meta.get("doc") or "").split(", ")[0]
    return f"{key} ({unit})" if UNIT.fullmatch(unit) else key


def study_name(kind: str, scenario_name: str, keys: list[str]) -> str:
    """The folder of a study's results and logs: the study's own name, and for a custom
    one its scenario's and swept keys' (so that custom studies do not overwrite each other)."""
    if kind != "custom":
        return kind
    return re.sub(r"[^A-Za-z0-9_.+-]", "_", "_".join([scenario_name, *keys]))


CROSS_WINDS = (0.0, 5.0, 10.0, 15.0)  # m/s, the crosswind study's cross-track winds, either sign
OFFSETS = tuple(float(y) for y in range(0, 225, 25))  # m, the offset study's first targets across the track
THREE_D = {**PAPER_PROBLEM, "terrain.height": 40.0, "cable.dims": 3}  # the 3-D studies' problem: the paper's at 40 m
ORBIT_BANKS = tuple(float(b) for b in range(30, 65, 5))  # deg, the orbit study's banks
ORBIT_SPEED_MPS = 35.0  # the orbit study's aircraft speed, the lowest of the default speed band
STUDY_SCENARIOS = {"orbit": "orbit"}  # the studies whose cases are posed on a packaged scenario other than the paper's


def study_scenario(kind: str) -> str:
    """The packaged scenario a named study's cases are posed on by default."""
    return STUDY_SCENARIOS.get(kind, "paper")


def paper_cases(name: str) -> list[Case]:
    """The cases of a named study: the paper's terrain, gust or wind study, snatch, or the
    3-D crosswind and offset studies."""
    heights = [float(h) for h in range(0, 120, 10)]
    hill = lambda h: {**PAPER_PROBLEM, **paper.hill(h)}  # noqa: E731
    if name == "terrain":  # two chains, up from flat ground and down from the highest hill, split where
        # they take about as long: the cold start at 110 m and the warm steps below it on L-BFGS
        # cost more per case than the warm steps from flat ground on the cost's Hessian, so the
        # downward chain has fewer cases. The high hills' constraint curvature matters: the cold
        # start at 110 m takes fewer iterations on L-BFGS from the first than when it tries the
        # cost's Hessian first (docs/benchmarks.md, "Studies").
        lbfgs = {"solver.hessian": "lbfgs"}
        return ([Case(f"terrain_ht{h:g}", hill(h), (h,), "up") for h in heights if h <= 70]
                + [Case(f"terrain_ht{h:g}", {**hill(h), **lbfgs}, (h,), "down") for h in reversed(heights) if h > 70])
    if name == "gust":
        cases = []
        for chain, A in (("none", 0.0), ("head", -10.0), ("tail", 10.0)):
            cases += [Case(f"gust_{chain}_ht{h:g}", {**hill(h), **paper.gust(A)}, (h,), chain) for h in heights]
        return cases
    if name == "wind":
        speeds = [0.0] + [float(v) for v in range(1, 20, 2)] + [float(-v) for v in range(1, 20, 2)]
        return [Case(f"wind_vw{v:+g}", {**hill(0.0), **paper.steady_wind(v)}, (v,), "head" if v < 0 else "tail")
                for v in speeds]
    if name == "snatch":  # impulsive captures, ever softer: a chain per hill and reel-rate condition
        return [_snatch_case(h, reel, v) for h in SNATCH_HEIGHTS for reel in ("zero", "free") for v in SNATCH_SPEEDS]
    if name == "crosswind":  # out from still air either way, the reel alone and the flight path free
        return [_crosswind_case(path, sign * v) for path in ("fixed", "free") for sign in (1.0, -1.0)
                for v in CROSS_WINDS if v or sign > 0]
    if name == "offset":  # the first target ever farther off the track, the flight path free
        return [Case(f"offset_y{y:g}", {**THREE_D, "aircraft.path": "free", "pickup.0.y": y}, (y,), "offset")
                for y in OFFSETS]
    if name == "orbit":  # ever tighter turns at one speed, each case cold (its own start: its settled orbit)
        return [Case(f"orbit_bank{b:g}", {"aircraft.path": "orbit", "aircraft.speed": ORBIT_SPEED_MPS,
                                          "aircraft.orbit_radius": _orbit_radius(b)}, (b,), f"bank{b:g}")
                for b in ORBIT_BANKS]
    raise ValueError(f"unknown study {name!r}: {', '.join(STUDIES)} or custom")


def _orbit_radius(bank_deg: float) -> float:
    """The radius of a coordinated turn at ORBIT_SPEED_MPS and this bank in standard
    gravity, m."""
    return ORBIT_SPEED_MPS ** 2 / (scn.Environment.g * math.tan(math.radians(bank_deg)))


def _crosswind_case(path: str, v: float) -> Case:
    """A case of the crosswind study: the cross-track wind v (m/s) with the flight path
    `path`; the chains run out from still air, the head of the negative one seeded by it."""
    chain = f"{path}_{'plus' if v >= 0 else 'minus'}"
    seed = f"crosswind_{path}_v0" if v == -CROSS_WINDS[1] else ""
    return Case(f"crosswind_{path}_v{v:g}", {**THREE_D, "aircraft.path": path, "wind.cross_speed": v}, (v,), chain,
                seed)


def _snatch_case(height: float, reel: str, speed: float | None) -> Case:
    overrides = {"terrain.kind": "hill", "terrain.height": height, "pickup.capture": "impulsive",
                 "pickup.0.reel_rate_at_capture": reel}
    if speed is not None:
        overrides["pickup.0.max_capture_speed"] = speed
    label = f"snatch_ht{height:g}_{reel}_v{'none' if speed is None else f'{speed:g}'}"
    return Case(label, overrides, (UNLIMITED_SPEED_M_S if speed is None else speed,), f"ht{height:g}_{reel}")


def custom_cases(sweeps: list[str]) -> list[Case]:
    """One key: a chain along it. Two: a grid whose rows (the second key fixed) continue
    along the first key, each row's first case seeded by the neighbour row's."""
    if not 1 <= len(sweeps) <= 2:
        raise ValueError("a custom study needs one or two --sweep options")
    axes = [parse_sweep(s) for s in sweeps]
    if math.prod(len(vals) for _, vals in axes) > MAX_CASES:
        raise ValueError(_too_many(" and ".join(f"--sweep {s!r}" for s in sweeps),
                                   math.prod(len(vals) for _, vals in axes)))
    cases = []
    rows = itertools.product(*[vals for _, vals in axes[1:]]) if len(axes) > 1 else [()]
    for j, row in enumerate(rows):
        for i, first in enumerate(axes[0][1]):
            combo = (first, *row)
            label = "_".join(f"{k.split('.')[-1]}{v:g}" for (k, _), v in zip(axes, combo))
            seed = cases[-len(axes[0][1])].label if i == 0 and j > 0 else ""
            chain = f"row{j}" if len(axes) > 1 else ""
            cases.append(Case(label, {k: v for (k, _), v in zip(axes, combo)}, tuple(float(v) for v in combo),
                              chain, seed))
    return cases


def _distance(a: Case, b: Case, scale: np.ndarray) -> float:
    return float(np.linalg.norm((np.array(a.coords) - np.array(b.coords)) / scale))


def run_study(cases: list[Case], out: Path, scenario_path: str | Path | None = None, base_overrides: dict | None = None,
              say: Callable[[str], None] = print, log_dir: Path | None = None, verify_on: str = "rigid",
              scheduler: str | None = None, workers: int | None = None, force: bool = False,
              dashboard: bool = False) -> list[Outcome]:
    """Solves every case (continuation, retries, resume) on a Dask cluster (see
    towcable.base.cluster: `scheduler`, else a local one of `workers` processes, serving Dask's
    dashboard if `dashboard`); returns their outcomes in case order. The cases pose the
    scenario of scenario_path (default: the paper's) with base_overrides and their own
    overrides. Each case's run is logged in log_dir (default: out/logs) as
    <time>_<scenario>_<case>.mcap; a case whose verified log of the same scenario is there
    is reused, not solved again, unless `force`. `say` gets a line as each case ends,
    [k/N] counting the cases finished. verify_on: as towcable.solve's, for every case.

    >>> import tempfile, towcable
    >>> from pathlib import Path
    >>> cases = towcable.custom_cases(["terrain.height=0,10"])
    >>> coarse = {"solver.intervals_per_phase": 6, "solver.mesh_tolerance": 0}
    >>> outcomes = towcable.run_study(cases, Path(tempfile.mkdtemp()), "paper", coarse, say=lambda line: None,
    ...                               workers=1)
    >>> [(o.case.label, o.verified, o.attempts[-1]) for o in outcomes]
    [('height0', True, 'from the equilibrium guess'), ('height10', True, 'warm from height0')]
    >>> towcable.read_log(outcomes[1].log).summary["J"] == outcomes[1].summary.J
    True
    """
    out.mkdir(parents=True, exist_ok=True)
    log_dir = Path(log_dir) if log_dir is not None else out / "logs"
    log_dir.mkdir(parents=True, exist_ok=True)
    coords = np.array([c.coords for c in cases], dtype=float)
    scale = np.where(np.ptp(coords, axis=0) > 0, np.ptp(coords, axis=0), 1.0)
    overrides = {**(base_overrides or {}), "solver.workers": 1}  # a Dask worker is one thread
    posed = {k: _case_scenario(scenario_path, overrides, case) for k, case in enumerate(cases, start=1)}
    done = {} if force else _resumed(cases, posed, log_dir, verify_on, say)
    t0 = time.perf_counter()
    if len(done) < len(cases):
        with cluster.client(scheduler, workers, dashboard) as c:
            if dashboard:
                say(f"Dask's dashboard: {c.dashboard_link}")
            cluster.ship(c, _built_files([s for _, s in posed.values()], verify_on))
            _solve_all(c, cases, posed, done, _Context(scale, len(cases), verify_on), log_dir, say)
    outcomes = [done[k] for k in sorted(done)]
    say(f"{sum(outcome.verified for outcome in outcomes)}/{len(cases)} verified in {time.perf_counter() - t0:.0f} s")
    return outcomes


@dataclass(frozen=True)
class _Context:
    """What every case's task shares (no path of the client's: workers share no files)."""

    scale: np.ndarray
    total: int
    verify_on: str = "rigid"


@dataclass
class _CaseRun:
    """A task's answer: the case's outcome and its log, as bytes, for the client to write."""

    k: int
    outcome: Outcome
    log_name: str
    log_bytes: bytes


def _built_files(scenarios: list[scn.Scenario], verify_on: str) -> list[Path]:
    """The FMUs and compiled helpers the cases' tasks need, built here once, to ship to the
    workers."""
    lines = sorted({(s.cable.dims, s.cable.n_links) for s in scenarios})
    build = {2: build_elastic_fmu, 3: build_elastic3d_fmu}
    elastic = [build[dims](n) for dims, n in lines] if verify_on == "elastic" else []
    models = {model_fmu_path(s) for s in scenarios}
    return [*sorted(models), *elastic, *cluster.native_libraries()]


def _resumed(cases: list[Case], posed: dict, log_dir: Path, verify_on: str, say) -> dict[int, Outcome]:
    """The cases whose verified log exists, with their plans read from it."""
    done = {}
    for k, case in enumerate(cases, start=1):
        found = _verified_log(log_dir, case, posed[k][1], verify_on)
        if found is not None:
            done[k] = Outcome(case, found[1], found[0], skipped=True, plan=logged_plan(found[0]))
            say(f"[{len(done)}/{len(cases)}] {case.label}: verified log exists, skipped")
    return done


def _sources(cases: list[Case]) -> dict[int, list[int]]:
    """Per case, the cases it may warm-start from: those of its chain before it, and its seed."""
    index = {case.label: k for k, case in enumerate(cases, start=1)}
    sources: dict[int, list[int]] = {}
    for k, case in enumerate(cases, start=1):
        earlier = [j for j in range(1, k) if cases[j - 1].chain == case.chain]
        sources[k] = earlier + ([index[case.seed]] if case.seed else [])
    return sources


def _solve_all(c, cases: list[Case], posed: dict, done: dict[int, Outcome], ctx: _Context, log_dir: Path,
               say) -> None:
    """Submits every case not done as a task on those it may start from, and writes each
    log as its task ends (so an interruption loses only the cases still running)."""
    inputs: dict[int, object] = dict(done)
    runs = []
    for k, sources in _sources(cases).items():
        if k in done:
            continue
        given, s = posed[k]
        run = c.submit(_solve_case, k, cases[k - 1], given, s, ctx, *[inputs[j] for j in sources],
                       key=f"case-{k}-{case_id(cases[k - 1])}", pure=False)
        inputs[k] = c.submit(_outcome_of, run, key=f"outcome-{k}-{case_id(cases[k - 1])}", pure=False)
        runs.append(run)
    started, solved = time.perf_counter(), 0
    for run in as_completed(runs):
        r: _CaseRun = run.result()
        run.release()
        path = log_dir / r.log_name
        partial = path.with_suffix(".partial")
        partial.write_bytes(r.log_bytes)
        os.replace(partial, path)
        done[r.k] = outcome = dataclasses.replace(r.outcome, log=path)
        solved += 1
        left = (time.perf_counter() - started) / solved * (len(runs) - solved)
        J = outcome.summary.J if outcome.summary else math.nan
        say(f"[{len(done)}/{ctx.total}] {outcome.case.label}: {'verified' if outcome.verified else 'FAILED'} "
            f"J = {J:.3f} ({outcome.attempts[-1]}, {outcome.wall_s:.1f} s); "
            f"about {left:.0f} s left")


def _outcome_of(run: _CaseRun) -> Outcome:
    """The outcome alone, for the cases that start from it (the log stays behind)."""
    return run.outcome


def _case_scenario(scenario_path: str | Path | None, overrides: dict, case: Case) -> tuple[dict, scn.Scenario]:
    """The case's scenario as given and resolved (its name the scenario's: the log's name
    adds the case's)."""
    given = scn.read_raw(scenario_path, {**overrides, **case.overrides})
    return given, scn.Scenario.from_dict(given)


def _solve_case(k: int, case: Case, given: dict, scenario: scn.Scenario, ctx: _Context, *earlier: Outcome) -> _CaseRun:
    """A case's task: solved from its nearest verified sources, then from the equilibrium
    guess, logged in a folder of the worker's own."""
    started = time.perf_counter()
    neighbours = sorted((o for o in earlier if o.verified), key=lambda o: _distance(o.case, case, ctx.scale))
    attempts = [(f"warm from {o.case.label}", o.plan) for o in neighbours[:3]]
    predicted = _secant_start(case, neighbours[:2], ctx.scale)
    if predicted:
        attempts.insert(0, predicted)
    attempts.append(("from the equilibrium guess", None))
    with tempfile.TemporaryDirectory(prefix="towcable-case-") as tmp:
        log = Path(tmp) / runlog.log_name(scenario, case=case_id(case))
        outcome = Outcome(case, None, Path(log.name))
        for how, warm in attempts:
            outcome.attempts.append(how)
            result = solve(scenario, warm_start=warm, log_path=log, given=given, verify_on=ctx.verify_on)
            if result.interrupted:
                raise KeyboardInterrupt
            outcome.summary, outcome.plan = result.summary, result.plan
            if outcome.verified:
                break
        outcome.wall_s = time.perf_counter() - started
        return _CaseRun(k, outcome, log.name, log.read_bytes())


def _secant_start(case: Case, nearest: list[Outcome], scale: np.ndarray) -> tuple[str, Plan] | None:
    """The secant predictor from the two nearest verified cases, when this case lies on their
    line at most one of their steps beyond the nearer one, or between them (and their plans
    solved NLPs of one shape and mesh); else None."""
    if len(nearest) < 2 or any(o.plan is None for o in nearest):
        return None
    near, far = nearest
    c, c0, c1 = (np.asarray(o.coords, dtype=float) / scale for o in (case, near.case, far.case))
    step = c0 - c1
    if not np.dot(step, step) > 0.0:
        return None
    ratio = float(np.dot(c - c0, step) / np.dot(step, step))
    off_line = np.linalg.norm(c - c0 - ratio * step) > SECANT_LINE * np.linalg.norm(step)
    plan = None if off_line or not 0.0 < abs(ratio) <= 1.0 + SECANT_LINE else secant(far.plan, near.plan, ratio)
    return None if plan is None else (f"secant from {far.case.label} and {near.case.label}", plan)


def _verified_log(log_dir: Path, case: Case, scenario: scn.Scenario, verify_on: str) -> tuple[Path, dict] | None:
    """The newest verified log of this case, of this very scenario (a log of the same label
    from another scenario file or other overrides does not count), re-simulated on the
    elastic line too if verify_on asks for it."""
    expected = runlog.json_safe(scenario.to_dict())
    for log in sorted(log_dir.glob(f"*_{case_id(case)}.mcap"), reverse=True):
        try:
            read = runlog.read(log, {"/summary", "/run/identity"})
        except runlog.NotAnMcapFile:
            continue
        logged, ident = read.first("/summary"), read.first("/run/identity")
        try:
            summary = None if logged is None else RunSummary.from_dict(logged)
        except ValueError:  # a summary of another version: the case is solved again
            continue
        elastic_done = verify_on != "elastic" or summary is not None and summary.elastic is not None
        if summary and summary.verified and elastic_done and ident and ident["scenario"] == expected:
            return log, summary
    return None


CSV_DIGITS = 12  # the CSV keeps J to compare runs; the Markdown table is for reading
COLUMNS = ["case", "status", "verified", "J", "J_mesh_error_rel", "intervals_per_phase", "event_times", "final_time",
           "iterations", "wall_s", "miss_m", "min_clearance_m", "peak_tension_N", "min_tension_N", "max_deflection_m",
           "capture_speed_mps", "impulse_ignored_Ns", "impulse_tow_point_Ns", "energy_dissipated_J",
           "elastic_peak_tension_N", "elastic_peak_time_s", "elastic_slack_links", "orbit_radius_m", "orbit_bank_deg",
           "tip_orbit_radius_m", "tip_orbit_speed_mps", "attempts"]


def results_rows(outcomes: list[Outcome]) -> list[dict]:
    """A row of COLUMNS per case."""
    return [_results_row(outcome) for outcome in outcomes]


def _results_row(outcome: Outcome) -> dict:
    attempts = "skipped (resumed)" if outcome.skipped else "; ".join(outcome.attempts)
    sm = outcome.summary
    if sm is None:
        return {**dict.fromkeys(COLUMNS), "case": outcome.case.label, "status": "not run", "verified": False,
                "event_times": [], **_capture_columns(()), **_elastic_columns(None), **_orbit_columns(None),
                "attempts": attempts}
    times = list(sm.event_times)
    return {"case": outcome.case.label, "status": sm.status.value, "verified": outcome.verified, "J": sm.J,
            "J_mesh_error_rel": sm.J_mesh_error_rel, "intervals_per_phase": list(sm.intervals_per_phase),
            "event_times": times, "final_time": times[-1] if times else None, "iterations": sm.iterations,
            "wall_s": sm.wall_s, "miss_m": list(sm.miss_m), "min_clearance_m": sm.min_clearance_m,
            "peak_tension_N": sm.peak_tension_N, "min_tension_N": sm.min_tension_N,
            "max_deflection_m": sm.max_deflection_m, **_capture_columns(sm.captures),
            **_elastic_columns(sm.elastic), **_orbit_columns(sm.orbit), "attempts": attempts}


def _orbit_columns(orbit) -> dict:
    """The steady orbit a plan starts from: the aircraft's circle and the tip's."""
    return {"orbit_radius_m": orbit and orbit.radius_m, "orbit_bank_deg": orbit and orbit.bank_deg,
            "tip_orbit_radius_m": orbit and orbit.tip_radius_m, "tip_orbit_speed_mps": orbit and orbit.tip_speed_mps}


def _capture_columns(captures: tuple[Capture, ...]) -> dict:
    """Per capture of a payload: the tip's speed, and the impulse of its model (the paper's,
    carried by nothing, or the tow point's) and the energy it dissipates."""
    taken = [c for c in captures if c.payload_mass_kg > 0]

    def each(field):
        return [getattr(c, field) for c in taken] if taken else None

    return {"capture_speed_mps": each("tip_ground_speed_mps"), "impulse_ignored_Ns": each("impulse_ignored_Ns"),
            "impulse_tow_point_Ns": each("tow_point_impulse_Ns"), "energy_dissipated_J": each("energy_dissipated_J")}


def _elastic_columns(elastic: ElasticRun | None) -> dict:
    """The plan on the elastic line: its peak tension, when, and the links that went slack."""
    if elastic is None:
        return dict.fromkeys(("elastic_peak_tension_N", "elastic_peak_time_s", "elastic_slack_links"))
    return {"elastic_peak_tension_N": elastic.peak_tension_N, "elastic_peak_time_s": elastic.peak_time_s,
            "elastic_slack_links": list(elastic.slack_links)}


def _cell(v, digits: int = 4) -> str:
    """A table cell: floats to `digits` significant digits, lists space-separated."""
    if isinstance(v, float):
        return f"{v:.{digits}g}"
    if isinstance(v, list):
        return " ".join(_cell(x, digits) for x in v)
    return "" if v is None else str(v)


def timing_text(outcomes: list[Outcome], wall_s: float, where: str) -> str:
    """A study's timing line for REPRODUCTION.md and the terminal: the cases solved, retried
    and resumed, the rate, the IPOPT time their logs hold and the verdicts; where: the
    machine's tasks ran on (towcable.base.cluster.where)."""
    solved = [outcome for outcome in outcomes if not outcome.skipped]
    retried = sum(len(outcome.attempts) > 1 for outcome in solved)
    logged = sum(outcome.summary.wall_s for outcome in outcomes
                 if outcome.summary and math.isfinite(outcome.summary.wall_s))
    rate = f"{60 * len(solved) / wall_s:.1f} cases per minute" if solved and wall_s > 0 else "no case solved"
    return (f"Measured on this machine ({os.cpu_count()} cores, {where}): this run solved "
            f"{len(solved)} cases in {wall_s:.0f} s ({rate}), {retried} needed a retry, "
            f"{len(outcomes) - len(solved)} resumed from existing logs; the cases' IPOPT solves took "
            f"{logged:.0f} s in all (from their logs); "
            f"{sum(outcome.verified for outcome in outcomes)}/{len(outcomes)} verified.\n")


def write_tables(outcomes: list[Outcome], out: Path, name: str) -> tuple[Path, Path]:
    """The results as CSV (every column) and Markdown (the columns some case fills), a row
    per case in the order of the swept values, not of the chains they were solved along."""
    rows = results_rows(sorted(outcomes, key=lambda o: o.case.coords))
    csv_path, md_path = out / f"{name}_results.csv", out / f"{name}_results.md"
    with open(csv_path, "w", newline="") as f:
        w = csv.DictWriter(f, COLUMNS)
        w.writeheader()
        for r in rows:
            w.writerow({k: _cell(r[k], CSV_DIGITS) for k in COLUMNS})
    shown = [k for k in COLUMNS if any(_cell(r[k]) for r in rows)]
    lines = ["| " + " | ".join(shown) + " |", "|" + "---|" * len(shown)]
    lines += ["| " + " | ".join(_cell(r[k]) for k in shown) + " |" for r in rows]
    md_path.write_text(f"# Study '{name}'\n\n" + "\n".join(lines) + "\n")
    return csv_path, md_path
