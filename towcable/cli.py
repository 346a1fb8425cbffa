"""The `towcable` command."""

from __future__ import annotations

import argparse
import gc
import json
import math
import os
import re
import sys
import tomllib
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # numpy and the scenario are imported by the commands that use them
    from towcable.problem import scenario as scn
    from towcable.flight.actual_wind import ActualWind
    from towcable.flight.monte_carlo import Campaign
    from towcable.optimizer.plan import Plan


def _fmu_for(scenario: scn.Scenario) -> Path:
    from towcable.fmu_build import build_fmu

    return build_fmu(scenario.cable.n_links)


def cmd_build_fmu(args) -> int:
    from fmpy.validation import validate_fmu

    from towcable.problem import scenario as scn
    from towcable.fmu_build import build_cable3d_fmu, build_elastic3d_fmu, build_elastic_fmu, build_fmu

    scn.check_key("cable.n_links", args.links, "--links")  # the links a scenario may have, no other range
    builds = {(2, False): (build_fmu, ""), (2, True): (build_elastic_fmu, "elastic "),
              (3, False): (build_cable3d_fmu, "3-D "), (3, True): (build_elastic3d_fmu, "3-D elastic ")}
    build, kind = builds[args.dims, args.elastic]
    path = build(args.links, out=args.out, force=args.force, fmi_version=args.fmi)
    problems = validate_fmu(str(path))
    if problems:
        print("the FMU does not validate:\n" + "\n".join(problems), file=sys.stderr)
        return 1
    print(f"{kind}FMI {args.fmi}.0 FMU for {args.links} links, Model Exchange and Co-Simulation (validated): {path}")
    return 0


def cmd_equilibrium(args) -> int:
    import numpy as np

    from towcable.problem import paper, scenario as scn
    from towcable.planning.equilibrium import scenario_equilibrium

    scenario = scn.load_scenario(args.scenario or "paper")
    eq = scenario_equilibrium(scenario)
    x_a, h_a = eq.x[0], eq.x[1]
    print(f"Towed equilibrium of '{scenario.name}' ({scenario.cable.n_links} links, "
          f"l1 = {scenario.cable.l1_initial:g} m, {scenario.aircraft.speed:g} m/s)")
    print(f"{'mass':>5} {'x (m)':>10} {'h (m)':>10} {'theta (deg)':>12}")
    for j, (x, h) in enumerate(eq.positions, start=1):
        print(f"{j:>5} {x:>10.3f} {h:>10.3f} {np.degrees(eq.x[3 + j]):>12.3f}")
    target = scenario.pickup[0]
    dx, dh = eq.tip_offset
    print(f"tension at the tow point: {eq.tension:.2f} N")
    print(f"tip relative to the tow point: dx = {dx:.2f} m, dh = {dh:.2f} m")
    print(f"tip trail behind the aircraft: {eq.trail:.2f} m   (paper: {paper.TRAIL_M:.2f} m)")
    print(f"tip relative to the first target: dx = {eq.positions[-1, 0] - target.x:.2f} m, "
          f"altitude error = {eq.positions[-1, 1] - target.h:.2f} m   (paper: {paper.ALTITUDE_ERROR_M:.2f} m)")
    print(f"residual max |theta''| = {eq.residual:.2e} rad/s^2 (tow point at x = {x_a:g} m, h = {h_a:g} m)")
    return 0


SET_HELP = "a scenario key, e.g. solver.mesh_tolerance=0 (a TOML value; repeatable)"


def _input_file(option: str, path: str | None) -> None:
    """Refuses, by its option, a file to read that is missing or a folder, before anything
    starts or is printed."""
    if path is None:
        return
    if Path(path).is_dir():
        raise ValueError(f"{option} {path}: a folder, not a file")
    if not Path(path).is_file():
        raise FileNotFoundError(f"{option} {path}: no such file")


def _output_places(args) -> None:
    """Refuses, by its option, an output folder (--out, --log-dir) that is a file and a --json
    that is a folder: before the run, which would find out at its end."""
    for option, folder in (("--out", args.out), ("--log-dir", getattr(args, "log_dir", None))):
        if folder is not None and Path(folder).exists() and not Path(folder).is_dir():
            raise ValueError(f"{option} {folder}: a file, not a folder")
    if getattr(args, "json", None) is not None and Path(args.json).is_dir():
        raise ValueError(f"--json {args.json}: a folder, not a file")


def _positive(option: str, value: float) -> None:
    """Refuses, by its option, a time that is not a finite number of seconds > 0."""
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"{option} = {value:g}: allowed (0, inf) s, a finite number")


def _settings(items: list[str]) -> dict:
    """--set KEY=VALUE options as scenario overrides, each value read as TOML."""
    out = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise ValueError(f"--set {item!r}: expected section.key=value")
        try:
            out[key.strip()] = tomllib.loads(f"v = {value.strip()}")["v"]
        except tomllib.TOMLDecodeError:
            out[key.strip()] = value.strip()  # a bare word: a string
        except RecursionError:
            raise ValueError(f"--set {key.strip()}: the value's arrays or tables are nested too deeply") from None
    return out


def cmd_simulate(args) -> int:
    import numpy as np

    from towcable.figures import plots
    from towcable.problem import scenario as scn
    from towcable.planning.simulate import co_simulate, reel_profile_from_csv, simulate, write_csv
    from towcable.planning.standalone import target_parameters

    _input_file("--profile", args.profile)
    _output_places(args)
    _positive("--interval", args.interval)
    if args.duration is not None:
        _positive("--duration", args.duration)
    if not math.isfinite(args.u_reel):
        raise ValueError(f"--u-reel = {args.u_reel:g}: must be a finite number (m/s^2)")
    scenario = scn.load_scenario(args.scenario or "paper")
    if args.profile:
        t, u = reel_profile_from_csv(args.profile)
        stop = float(t[-1]) if args.duration is None else args.duration
        if not stop > 0:
            raise ValueError(f"--profile {args.profile}: the profile ends at t = {stop:g} s; give --duration")
    else:
        stop = 30.0 if args.duration is None else args.duration
        t, u = np.array([0.0, stop]), np.array([args.u_reel, args.u_reel])
    n, extra = scenario.cable.n_links, ("captured", "m_captured")
    values = {**scenario.fmu_parameters(), **scenario.fmu_start(), **target_parameters(scenario)}
    if args.co_simulation:
        result = co_simulate(_fmu_for(scenario), n, values, t, u, stop, step_s=args.interval, extra_outputs=extra)
    else:
        result = simulate(_fmu_for(scenario), n, values, t, u, stop, output_interval=args.interval, extra_outputs=extra)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    write_csv(result, out / "simulation.csv")
    tow = np.column_stack([result["x_a"], result["h_a"]])
    masses = np.stack([np.column_stack([result[f"x[{j}]"], result[f"h[{j}]"]]) for j in range(1, n + 1)], axis=1)
    fig = plots.cable_shapes(result["time"], tow, masses, out / "cable_shapes.png",
                             f"Cable shapes every 2 s, '{scenario.name}'",
                             targets=[(p.x, p.h) for p in scenario.pickup])
    print(f"simulated {stop:g} s: tip from ({masses[0, -1, 0]:.2f}, {masses[0, -1, 1]:.2f}) m "
          f"to ({masses[-1, -1, 0]:.2f}, {masses[-1, -1, 1]:.2f}) m, l1 {result['l1'][-1]:.2f} m; "
          f"{int(result['captured'][-1])} of {len(scenario.pickup)} targets captured")
    print(f"wrote {out / 'simulation.csv'} and {fig}")
    return 0


def _terrain_overrides(args) -> dict:
    """The scenario overrides that --terrain-height stands for."""
    from towcable.problem import paper

    return {} if args.terrain_height is None else paper.hill(args.terrain_height)


def _solve_overrides(args) -> dict:
    """The scenario overrides that `solve`'s options stand for."""
    from towcable.problem import paper

    overrides = {}
    if args.gust is not None and args.wind_speed is not None:
        raise ValueError("--gust and --wind-speed both set the wind pulse: give one")
    overrides.update(_terrain_overrides(args))
    if args.gust is not None:
        overrides.update(paper.gust(args.gust))
    if args.wind_speed is not None:
        overrides.update(paper.steady_wind(args.wind_speed))
    if args.max_iterations is not None:
        overrides["solver.max_iterations"] = args.max_iterations
    if args.max_wall_s is not None:
        overrides["solver.max_wall_s"] = args.max_wall_s
    overrides.update(_dims(args))
    overrides.update(_settings(args.set))
    return overrides


def _dims(args) -> dict:
    """--dims as the scenario key it sets (none when not given)."""
    return {} if args.dims is None else {"cable.dims": args.dims}


def cmd_solve(args) -> int:
    from towcable.problem import scenario as scn
    from towcable.figures.figure_process import FigureProcess

    # the options checked before anything starts: the scenario they pose, the warm start's log
    _output_places(args)
    given = scn.read_raw(args.scenario or "paper", _solve_overrides(args))
    scenario = scn.Scenario.from_dict(given)
    start = _warm_start(args.warm_start)
    # then: matplotlib loads there beside this process's imports, and the modules of the
    # plan and the scenario it will be given
    with FigureProcess(preload=("towcable.problem.scenario", "towcable.optimizer.plan")) as figures:
        return _solve(args, given, scenario, start, figures)


def _warm_start(path: str | None) -> Plan | None:
    """The plan logged in --warm-start's log (None without one), refused by the option."""
    if path is None:
        return None
    from towcable.planning.run import logged_plan

    _input_file("--warm-start", path)
    return logged_plan(path)


class _IterationPrinter:
    """Prints each IPOPT iteration as progress, under a heading for each new stage."""

    def __init__(self, line, heading):
        self.line, self.heading, self.stage = line, heading, None

    def __call__(self, rec) -> None:
        if rec.stage != self.stage:
            self.stage = rec.stage
            print(self.heading(rec.stage), flush=True)
        print(self.line(rec), flush=True)


def _solve(args, given: dict, scenario: scn.Scenario, start: Plan | None, figures) -> int:
    from towcable.logs import runlog
    from towcable.report import iteration_text, mesh_pass_text, stage_text, summary_text
    from towcable.planning.run import solve

    print(f"solving '{scenario.name}': {len(scenario.pickup)} phases x {scenario.solver.intervals_per_phase} intervals"
          + (f" (warm start from {args.warm_start})" if args.warm_start else ""), flush=True)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    def draw(plan, traj) -> None:
        if figures.started:  # the figures of a plan that a finer mesh replaced: drawn again
            figures.result()
        figures.start("towcable.figures.plots", "solve_figures", traj, plan, scenario, out)

    result = solve(scenario, warm_start=start, log_dir=None if args.no_log else args.log_dir, given=given,
                   on_iteration=_IterationPrinter(iteration_text, stage_text),
                   on_mesh_pass=lambda p: print(mesh_pass_text(p), flush=True), verify_on=args.verify_on,
                   on_resimulated=draw)
    print(summary_text(result.summary))
    json_path = Path(args.json) if args.json else out / "summary.json"
    json_path.parent.mkdir(parents=True, exist_ok=True)
    json_path.write_text(json.dumps(runlog.json_safe(result.summary.to_dict()), indent=2))
    figs = figures.result() if figures.started else []
    print(f"wrote {', '.join(str(f) for f in [json_path, *figs])}"
          + (f"; log {result.log_path}" if result.log_path else ""))
    return 130 if result.interrupted else 0 if result.verified else 1


def cmd_replay(args) -> int:
    from towcable import replay

    paths = [Path(p) for p in args.logs]
    for p in paths:
        if not p.is_file():
            raise FileNotFoundError(f"no log at {p}")
    if args.compare:
        if len(paths) != 2:
            raise ValueError("--compare needs exactly two logs")
        replay.compare(paths[0], paths[1], Path(args.out) if args.out else replay.OUT / "compare")
        return 0
    if len(paths) != 1:
        raise ValueError("give one log (or two with --compare)")
    log, _ = replay.replay(paths[0], Path(args.out) if args.out else None)
    if args.resimulate:
        return 0 if replay.resimulate_log(paths[0]) < replay.RESIMULATION_MATCH_M else 1
    return 0 if log.state == "complete" else 3


def cmd_logs(args) -> int:
    from towcable import replay

    folder = Path(args.folder)
    if not folder.is_dir():
        raise FileNotFoundError(f"no folder {folder}")
    rows = replay.table(folder)
    width = max([58, *(len(r["log"]) for r in rows)])  # a study's subfolder makes its names longer
    print(f"{'log':<{width}} {'scenario':<10} {'h_t':>5} {'wind':>6} {'J':>10} {'status':<12} {'verified':<8} "
          f"{'wall s':>7}")
    for r in rows:
        num = lambda v, f: "-" if v is None else format(v, f)  # noqa: E731
        print(f"{r['log']:<{width}} {r['scenario']:<10} {num(r['h_t'], '5g'):>5} {num(r['wind'], '+6g'):>6} "
              f"{num(r['J'], '10.3f'):>10} {r['status']:<12} {str(r['verified']):<8} {num(r['wall_s'], '7.1f'):>7}")
    print(f"{len(rows)} run(s) in {folder} and its subfolders")
    return 0


def _cluster_arguments(p: argparse.ArgumentParser, prefix: str = "") -> None:
    p.add_argument("--scheduler", metavar="tcp://HOST:PORT", help=f"{prefix}run the tasks on this Dask scheduler "
                   "(default: $TOWCABLE_SCHEDULER, else a local cluster)")
    p.add_argument("--workers", type=int, help=f"{prefix}worker processes of the local cluster (default: one per core)")


FIGURE_PROCESSES = 2  # a study's figures drawn by this many processes at once (one per core)


def cmd_study(args) -> int:
    from contextlib import ExitStack

    from towcable.figures.figure_process import FigureProcess

    posed = _study_posed(args)
    # then: each loads matplotlib and the modules of the cases it will be given while the
    # cases are solved, on what time they leave idle (the lowest priority)
    preload = ("towcable.studies.case", "towcable.figures.study_figures")
    with ExitStack() as stack:
        figures = [stack.enter_context(FigureProcess(nice=19, preload=preload))
                   for _ in range(min(FIGURE_PROCESSES, os.cpu_count() or 1))]
        return _study(args, posed, figures)


def _study_folder(name: str | None) -> str | None:
    """--name as a folder name of its own (not a path, which would put a study elsewhere)."""
    if name is not None and (not re.fullmatch(r"[A-Za-z0-9_.+-]+", name) or name in (".", "..")):
        raise ValueError(f"--name {name!r}: give a folder name (letters, digits, _ . + -), not a path")
    return name


def _study_posed(args) -> tuple[list, dict, scn.Scenario]:
    """The study's cases, its --set settings and its scenario, with every case's scenario,
    --name and --workers checked: bad input is reported before anything starts (figure
    processes, the cluster) or is written."""
    from towcable.base import cluster
    from towcable.problem import scenario as scn
    from towcable.studies import sweep as study

    _output_places(args)
    if args.name == "custom":
        if not args.scenario or not args.sweep:
            raise ValueError("a custom study needs a SCENARIO and at least one --sweep KEY=SPEC")
        cases = study.custom_cases(args.sweep)
    else:
        if args.sweep:
            raise ValueError(f"--sweep is for custom studies; '{args.name}' has its own cases")
        cases = study.paper_cases(args.name)
    settings = {**_dims(args), **_settings(args.set)}
    args.scenario = args.scenario or study.study_scenario(args.name)
    scenario = scn.load_scenario(args.scenario, settings)
    for case in cases:
        scenario.replace(case.overrides)
    _study_folder(args.study_name)
    if args.workers is not None and not cluster.scheduler_address(args.scheduler):
        cluster.local_workers(args.workers)
    return cases, settings, scenario


def _study(args, posed: tuple[list, dict, scn.Scenario], figures) -> int:
    import time

    from towcable.base import cluster
    from towcable.studies import reproduction, sweep as study
    from towcable.studies.case_data import CaseData

    cases, settings, s = posed
    keys = [study.parse_sweep(x)[0] for x in args.sweep or []]
    name = _study_folder(args.study_name) or study.study_name(args.name, s.name, keys)
    out = Path(args.out) / name
    print(f"study '{args.name}': {len(cases)} cases, results in {out}, logs in {Path(args.log_dir) / name}")
    t0 = time.perf_counter()
    verify_on = args.verify_on or study.VERIFY_ON.get(args.name, "rigid")
    outcomes = study.run_study(cases, out, args.scenario, settings, log_dir=Path(args.log_dir) / name,
                               verify_on=verify_on, scheduler=args.scheduler, workers=args.workers,
                               force=args.force, dashboard=args.dashboard)
    wall = time.perf_counter() - t0
    data = [CaseData(outcome) for outcome in outcomes]
    axes = [study.axis_label(k) for k in keys]
    for k, process in enumerate(figures):
        process.start("towcable.figures.study_figures", "study_figures", args.name, data, out, axes, part=(k, len(figures)))
    tables = study.write_tables(outcomes, out, name)
    timing = study.timing_text(outcomes, wall, cluster.where(args.scheduler, args.workers))
    if args.name in reproduction.SECTIONS:
        text = reproduction.study_section(args.name, data, s)
        repro = reproduction.write_reproduction(Path(args.out), {args.name: text}, {args.name: timing})
        print(f"wrote {repro}")
    print(timing.strip())
    figs = [path for process in figures for path in process.result()]
    print(f"wrote {tables[0]}, {tables[1]} and {len(figs)} figure files in {out}")
    return 0 if all(outcome.verified for outcome in outcomes) else 1


def _pair(text: str | None, name: str, count: int = 2) -> tuple[float, ...] | None:
    if text is None:
        return None
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        values = ()
    if len(values) != count:
        raise ValueError(f"{name} = {text!r}: give {count} numbers separated by commas")
    return values


def _flight_wind(args, scenario: scn.Scenario) -> ActualWind:
    """One flight's wind from its options, each refused by its name."""
    from towcable.flight.actual_wind import ActualWind, check_cosine, check_shear, check_steady

    cosine = _pair(args.cosine_gust, "--cosine-gust", 3)
    if cosine is not None:
        check_cosine(cosine, "--cosine-gust")
    steady = (0.0, 0.0)
    if args.steady_wind is not None:  # U alone: no vertical wind
        text = args.steady_wind if "," in args.steady_wind else f"{args.steady_wind},0"
        steady = _pair(text, "--steady-wind")
        check_steady(steady, "--steady-wind")
    shear = None
    if args.shear is not None:
        law, _, rest = args.shear.partition(",")
        shear = (law, *(_pair(rest, "--shear") or ()))
        check_shear(shear, "--shear")
        if not steady[0]:
            raise ValueError("--shear: shears the steady wind along +x; give it with --steady-wind U (at H_REF)")
    wind = ActualWind(gust=args.gust or 0.0, cosine=cosine, turbulence=args.turbulence or "none", seed=args.seed,
                      steady=steady, shear=shear, gust_direction_deg=args.gust_direction)
    wind.check(scenario)
    return wind


def _truth(args, scenario: scn.Scenario) -> scn.Scenario:
    """The truth's scenario: the planning one with the --truth-set keys, each a physical
    key (refused by its name otherwise)."""
    from towcable.flight.truth_plant import check_truth_key

    settings = _settings(args.truth_set)
    for key in settings:
        check_truth_key(key)
    return scenario.replace(settings) if settings else scenario


def _campaign(args, scenario: scn.Scenario) -> Campaign:
    """The Monte Carlo campaign from its options, each refused by its name, and the cluster's
    options checked: before the cluster starts or the folder is claimed."""
    from towcable.base import cluster
    from towcable.flight import monte_carlo

    named = {"gust_range": "--gust-range", "gust_x_range": "--gust-x-range", "steady_range": "--steady-range"}
    ranges = {field: _pair(getattr(args, field), option) for field, option in named.items()}
    for field, option in named.items():
        monte_carlo.check_range(field, ranges[field], option)
    spread = tuple((key, _spread_fraction(key, value)) for key, value in _settings(args.truth_spread).items())
    monte_carlo.check_spread(spread, "--truth-spread")
    campaign = monte_carlo.Campaign(args.monte_carlo, args.turbulence or "moderate", args.seed, **ranges,
                                    truth_spread=spread)
    campaign.check(scenario, "--gust-range")
    if args.workers is not None and not cluster.scheduler_address(args.scheduler):
        cluster.local_workers(args.workers)
    return campaign


def _spread_fraction(key: str, value) -> float:
    """A --truth-spread fraction, refused by its key if it is not a number."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"--truth-spread {key} = {value!r}: give a fraction of the plan's value, e.g. 0.2")
    return float(value)


def _guidance_defaults() -> dict:
    """GuidanceOptions' defaults by field: the fly command's options default to them."""
    from dataclasses import fields

    from towcable.flight.guidance_options import GuidanceOptions

    return {field.name: field.default for field in fields(GuidanceOptions)}


def cmd_fly(args) -> int:
    from towcable.logs import runlog
    from towcable.problem import scenario as scn
    from towcable.figures.figure_process import FigureProcess
    from towcable.flight.flight_log import FlightLog
    from towcable.flight.guidance import GuidanceOptions, check_flight, fly
    from towcable.report import flight_text

    _output_places(args)
    overrides = {}
    overrides.update(_terrain_overrides(args))
    overrides.update(_dims(args))
    overrides.update(_settings(args.set))
    scenario = scn.load_scenario(args.scenario or "paper", overrides)
    options = GuidanceOptions(replan_every_s=args.replan_every, truth_links=args.truth_links,
                              capture_radius_m=args.capture_radius, open_loop=args.open_loop, noise_m=args.noise_m,
                              noise_mps=args.noise_mps, replan_timing=args.replan_timing,
                              replan_iterations=args.replan_iterations, fallback_iterations=args.replan_iterations,
                              u_reel_max_mps2=args.u_reel_max, reel_rate_max_mps=args.reel_rate_max,
                              capture_sink_max_mps=args.capture_sink_max, estimator=args.estimator, gnss=args.gnss,
                              noise_seed=args.noise_seed,
                              gnss_noise=_pair(args.gnss_noise, "--gnss-noise"),
                              abort_after_failures=args.abort_after, abort_margin_m=args.abort_margin,
                              last_safe_go_around=args.last_safe, wind_preview=args.wind_preview,
                              end_game_wind_hold=args.end_game_wind_hold)
    check_flight(scenario, options)
    truth = _truth(args, scenario)
    out = Path(args.out)
    if args.monte_carlo is not None:
        from towcable.figures import flight_figures  # on Dask, whose import a single flight does without
        from towcable.flight import monte_carlo

        single = [flag for flag, given in (("--gust", args.gust is not None), ("--cosine-gust", args.cosine_gust),
                                           ("--steady-wind", args.steady_wind), ("--shear", args.shear), ("--truth-set", args.truth_set),
                                           ("--open-loop", args.open_loop), ("--json", args.json)) if given]
        if single:
            raise ValueError(f"{', '.join(single)}: for one flight; a Monte Carlo flies open and closed loop, draws "
                             "its gusts with --gust-range and --gust-x-range, its steady wind with --steady-range, "
                             "its truth with --truth-spread and writes OUT/summary.json")
        campaign = _campaign(args, scenario)
        print(f"Monte Carlo: {campaign.flights} flights, open and closed loop, {campaign.turbulence} turbulence; "
              f"results in {out}", flush=True)
        records = monte_carlo.run(scenario, campaign, options, out, lambda line: print(line, flush=True),
                                  scheduler=args.scheduler, workers=args.workers)
        summary, files = monte_carlo.report(records, options, out)
        files += flight_figures.campaign_figures(scenario, records, options.capture_radius_m, out)
        print(json.dumps(summary, indent=2))
        print(f"wrote {', '.join(str(f) for f in files)}")
        return 0
    cluster_flags = [flag for flag, given in (("--scheduler", args.scheduler), ("--workers", args.workers is not None),
                                              ("--gust-range", args.gust_range), ("--gust-x-range", args.gust_x_range),
                                              ("--steady-range", args.steady_range),
                                              ("--truth-spread", args.truth_spread)) if given]
    if cluster_flags:
        raise ValueError(f"{', '.join(cluster_flags)}: for a Monte Carlo campaign (--monte-carlo N); one flight "
                         "runs here")
    wind = _flight_wind(args, scenario)
    log = None
    if not args.no_log:
        log = FlightLog(Path(args.log_dir) / runlog.flight_log_name(scenario, wind, options.open_loop), scenario,
                        wind, options, truth=None if truth is scenario else truth)
    loop = "open loop" if options.open_loop else "guided"
    print(f"flying '{scenario.name}' ({loop}) on a {options.truth_links}-link elastic truth", flush=True)
    with FigureProcess() as figures:  # yielding to the flight, whose re-plans may be timed
        try:
            result = fly(scenario, wind, options, progress=lambda line: print(line, flush=True), observer=log,
                         truth=truth)
        except BaseException:
            if log:
                log.close()  # what was written stays readable
            raise
        out.mkdir(parents=True, exist_ok=True)
        figures.start("towcable.figures.flight_figures", "flight_figures", result, out)
        if log:
            log.finish(result)
        print(flight_text(result.summary))
        json_path = Path(args.json) if args.json else out / "summary.json"
        json_path.parent.mkdir(parents=True, exist_ok=True)
        json_path.write_text(json.dumps(runlog.json_safe(result.summary.to_dict()), indent=2))
        figs = figures.result()
    print(f"wrote {', '.join(str(f) for f in [json_path, *figs])}" + (f"; log {log.path}" if log else ""))
    return 0 if result.all_captured and not result.summary.ground_strike else 1


DESCRIPTION = ("Reel planning for an aircraft-towed flexible cable that snatches payloads, on an FMI 2.0 model. "
               "`towcable COMMAND --help` gives a command's options and their defaults.")


class _HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """Help that ends an option's text with its default, unless it has none worth saying
    (None, a flag's False, an empty list) or the text says it already."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if action.default is None or action.default is False or action.default == [] or "default" in text:
            return text
        return super()._get_help_string(action)


def _command(sub, name: str, summary: str, details: str) -> argparse.ArgumentParser:
    """A subcommand listed with its summary, whose --help opens with the summary and details."""
    return sub.add_parser(name, help=summary, description=f"{summary[0].upper()}{summary[1:]}. {details}",
                          formatter_class=_HelpFormatter)


def build_parser() -> argparse.ArgumentParser:
    from towcable import __version__
    from towcable.studies import STUDIES

    p = argparse.ArgumentParser(prog="towcable", description=DESCRIPTION, formatter_class=_HelpFormatter)
    p.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    sub = p.add_subparsers(dest="command", required=True)

    b = _command(sub, "build-fmu", "build and validate the cable FMU for N links",
                 "Model Exchange and Co-Simulation, validated with fmpy; its path is printed. A build is cached "
                 "($TOWCABLE_CACHE, else $XDG_CACHE_HOME/towcable or ~/.cache/towcable) under a key of everything "
                 "it is made from, so an identical one is not built again.")
    b.add_argument("--links", type=int, default=6, help="number of links n (the range of the scenario key cable.n_links)")
    b.add_argument("--out", help="also copy the FMU to this path or folder (default: the cache only)")
    b.add_argument("--force", action="store_true", help="rebuild even if an identical build is cached")
    b.add_argument("--elastic", action="store_true",
                   help="the elastic variant: each link an axial spring-damper carrying tension only")
    b.add_argument("--fmi", type=int, choices=(2, 3), default=2,
                   help="the FMI version: 2 (default) or 3 (the link arrays as arrays, adjoint derivatives)")
    b.add_argument("--dims", type=int, choices=(2, 3), default=2,
                   help="the cable's dimensions: 2 (default), in the vertical plane of the flight path, or 3, "
                        "each link also free to swing across the track (rigid links only)")
    b.set_defaults(func=cmd_build_fmu)

    e = _command(sub, "equilibrium", "the steady towed configuration of a scenario",
                 "Each mass's position and link angle behind the aircraft, the tow-point tension and the tip's "
                 "offset from the first target.")
    e.add_argument("scenario", nargs="?", help="scenario TOML (default: the paper's case)")
    e.set_defaults(func=cmd_equilibrium)

    s = _command(sub, "simulate", "simulate a reel-acceleration profile from equilibrium",
                 "A constant reel acceleration or a profile from a CSV, through fmpy's CVode or the FMU's own "
                 "Co-Simulation solver; writes OUT/simulation.csv and a figure of the cable's shapes.")
    s.add_argument("scenario", nargs="?", help="scenario TOML (default: the paper's case)")
    g = s.add_mutually_exclusive_group()
    g.add_argument("--u-reel", type=float, default=0.0, help="constant reel acceleration, m/s^2")
    g.add_argument("--profile", help="CSV of time (s), u_reel (m/s^2), linear in between (default: --u-reel)")
    s.add_argument("--duration", type=float, help="s (default: the profile's end, or 30 s)")
    s.add_argument("--interval", type=float, default=0.1,
                   help="output interval, s (with --co-simulation: the communication step)")
    s.add_argument("--co-simulation", action="store_true",
                   help="through the FMU's Co-Simulation interface and its own solver, not fmpy's CVode")
    s.add_argument("--out", default="out/simulate", help="folder for the CSV and the figure")
    s.set_defaults(func=cmd_simulate)

    o = _command(sub, "solve", "plan the reel control of a scenario, verify it, report and draw it",
                 "The reel acceleration that puts the tip on every target with zero reel rate over the terrain, "
                 "re-simulated independently; writes OUT/summary.json, the figures and an MCAP log in LOG_DIR. "
                 "Exits 0 if the plan is verified, 1 if not, 130 if interrupted (Ctrl-C), 2 on bad input.")
    o.add_argument("scenario", nargs="?", help="scenario TOML (default: the paper's case)")
    o.add_argument("--terrain-height", type=float, help="hill height h_t of eq 67, m (default: the scenario's "
                   "terrain)")
    o.add_argument("--gust", type=float, help="gust amplitude of eq 68 between x = 200 and 400 m, m/s (head < 0; "
                   "default: the scenario's wind)")
    o.add_argument("--wind-speed", type=float, help="wind amplitude v_w of eq 69 over 0..800 m, m/s (head < 0; "
                   "default: the scenario's wind)")
    o.add_argument("--max-iterations", type=int, help="IPOPT iterations at most (default: the scenario's "
                   "solver.max_iterations)")
    o.add_argument("--max-wall-s", type=float, help="wall time of the solve at most, s (default: the scenario's "
                   "solver.max_wall_s)")
    o.add_argument("--json", help="path of the summary JSON (default: OUT/summary.json)")
    o.add_argument("--out", default="out/solve", help="folder for the summary and the figures")
    o.add_argument("--log-dir", default="logs", help="folder for the run's MCAP log (default: logs)")
    o.add_argument("--no-log", action="store_true", help="do not write a log")
    o.add_argument("--warm-start", metavar="LOG", help="start IPOPT from the solution logged in LOG (default: from "
                   "the equilibrium guess)")
    o.add_argument("--verify-on", choices=["rigid", "elastic"], default="rigid",
                   help="elastic: also re-simulate the plan on the elastic line (cable.EA, cable.damping_ratio) and "
                        "report its peak snatch tension")
    o.add_argument("--dims", type=int, choices=(2, 3), help="the cable's dimensions (cable.dims): 2, in the "
                   "vertical plane of the flight path, or 3 (default: the scenario's)")
    o.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help=SET_HELP)
    o.set_defaults(func=cmd_solve)

    r = _command(sub, "replay", "a run from its log alone: summary and figures (or re-simulate, compare)",
                 "Prints what the log holds and redraws its figures into OUT; --resimulate re-runs the logged "
                 "control through the verifier and compares it with the logged trajectory (exit 1 if they differ), "
                 "--compare overlays two runs. Exits 3 for a log that is cut off, damaged or of an unknown schema.")
    r.add_argument("logs", nargs="+", metavar="LOG", help="an MCAP run log (two with --compare)")
    r.add_argument("--out", help="folder for the figures (default: out/replay/<the log's name>; with --compare, "
                   "out/replay/compare)")
    r.add_argument("--resimulate", action="store_true",
                   help="re-run the logged control through the verifier and compare with the logged trajectory")
    r.add_argument("--compare", action="store_true", help="overlay two runs")
    r.set_defaults(func=cmd_replay)
    t = _command(sub, "study", "a sweep of solves: the paper's terrain, gust and wind studies, or your own",
                 "Every case logged and verified, solved by continuation on Dask: the paper's studies, the snatch "
                 "study, or a custom sweep of one or two scenario keys (--sweep). The results go to OUT/NAME, the "
                 "logs to LOG_DIR/NAME. Cases already solved (a verified log of the same scenario in LOG_DIR/NAME) "
                 "are reused, not solved again, so an interrupted study resumes; --force solves them again.")
    t.add_argument("name", choices=[*STUDIES, "custom"],
                   help="the study: the paper's terrain, gust or wind study, the snatch study, the 3-D crosswind "
                        "(the reel alone and the flight path free) or offset study, or custom (--sweep)")
    t.add_argument("scenario", nargs="?", help="scenario TOML (default: the paper's case)")
    t.add_argument("--sweep", action="append", metavar="KEY=SPEC",
                   help="custom studies: a scenario key over start:stop:step or v1,v2,... (twice for a grid)")
    t.add_argument("--dims", type=int, choices=(2, 3), help="the cable's dimensions (cable.dims): 2, in the "
                   "vertical plane of the flight path, or 3 (default: the scenario's)")
    t.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help=SET_HELP + ", for every case")
    t.add_argument("--verify-on", choices=["rigid", "elastic"],
                   help="also re-simulate every case on the elastic line (default: elastic for snatch, else rigid)")
    t.add_argument("--out", default="out/study", help="folder for the studies, a subfolder NAME each")
    t.add_argument("--log-dir", default="logs", help="folder for the cases' MCAP logs, a subfolder NAME per study")
    t.add_argument("--name", dest="study_name", metavar="NAME", help="the study's subfolder of OUT and LOG_DIR "
                   "(default: the study's name; a custom study's: its scenario's name and the swept keys)")
    t.add_argument("--force", action="store_true",
                   help="solve every case again, even those whose verified log is in LOG_DIR/NAME")
    t.add_argument("--dashboard", action="store_true", help="serve Dask's dashboard (local cluster: on port 8787, "
                   "or another if it is taken, printed; default: none)")
    _cluster_arguments(t)
    t.set_defaults(func=cmd_study)

    f = _command(sub, "fly", "fly the manoeuvre through wind the planner does not know, on an elastic truth "
                             "cable, re-planning in flight (or open loop)",
                 "The guided flight re-plans from the estimated state every --replan-every seconds; writes "
                 "OUT/summary.json, its figures and an MCAP log in LOG_DIR. With --monte-carlo N, a campaign of "
                 "flights on Dask, open and closed loop. A flight exits 0 if it captures every target without a "
                 "ground strike, else 1.")
    from towcable.flight.guidance_options import ESTIMATORS, GNSS_PRESETS, REPLAN_TIMINGS
    from towcable.problem.paper import GUST_X_M

    guided, (gust_x0, gust_x1) = _guidance_defaults(), GUST_X_M
    f.add_argument("scenario", nargs="?", help="scenario TOML (default: the paper's case)")
    f.add_argument("--terrain-height", type=float, help="hill height h_t of eq 67, m (default: the scenario's "
                   "terrain)")
    f.add_argument("--gust", type=float, help=f"the paper's gust (eq 68) over x = {gust_x0:g}..{gust_x1:g} m, m/s "
                   "(head < 0; default: none)")
    f.add_argument("--gust-direction", type=float, default=0.0, metavar="DEG", help="in 3-D, the direction "
                   "--gust blows toward, degrees from +x toward +y (90: across the track; default: 0, along it)")
    f.add_argument("--dims", type=int, choices=(2, 3), help="the cable's dimensions (cable.dims): 2, in the "
                   "vertical plane, or 3 (with --estimator truth-map)")
    f.add_argument("--cosine-gust", metavar="A,L,X", help="a 1 - cosine gust: amplitude m/s, length m, start m "
                   "(default: none)")
    f.add_argument("--steady-wind", metavar="U[,W]", help="a steady wind the planner does not know: along +x "
                   "(head < 0) and up, m/s; the truth starts from its towed equilibrium in it (default: none)")
    f.add_argument("--shear", metavar="LAW,H_REF,P", help="the steady wind along +x changing with altitude: LAW power "
                   "(P: exponent alpha, e.g. 0.143) or log (P: roughness length z0, m, e.g. 0.03), --steady-wind's U "
                   "at the altitude H_REF (m)")
    f.add_argument("--turbulence", choices=["light", "moderate", "severe"], help="Dryden turbulence (MIL-F-8785C; "
                   "default: none, for a Monte Carlo moderate)")
    f.add_argument("--seed", type=int, default=0, help="the turbulence's seed (Monte Carlo: the first flight's)")
    f.add_argument("--truth-links", type=int, default=guided["truth_links"], help="links of the truth cable (2..30)")
    f.add_argument("--replan-every", type=float, default=guided["replan_every_s"], help="re-plan interval, s")
    f.add_argument("--replan-timing", choices=list(REPLAN_TIMINGS), default=guided["replan_timing"],
                   help="a re-plan's compute time: its wall time on this machine (wall), or the latency exactly, "
                        "the solve capped by --replan-iterations alone (latency: the same flight on any machine)")
    f.add_argument("--replan-iterations", type=int, default=guided["replan_iterations"],
                   help="IPOPT iterations at most per attempt of a re-plan (hard, then fallback)")
    f.add_argument("--capture-radius", type=float, default=guided["capture_radius_m"],
                   help="the tip captures within this distance, m")
    f.add_argument("--noise-m", type=float, default=guided["noise_m"],
                   help="measurement noise of the masses' positions, m")
    f.add_argument("--noise-mps", type=float, default=guided["noise_mps"],
                   help="measurement noise of their velocities, m/s")
    f.add_argument("--noise-seed", type=int, default=guided["noise_seed"],
                   help="the seed of the measurement noise (truth-map) or of the sensors' noise and biases (ekf)")
    f.add_argument("--estimator", choices=list(ESTIMATORS), default=guided["estimator"],
                   help="what the planner is handed: the sensors fused by an extended Kalman filter on its model "
                        "(ekf, the default), or what no flight has, the truth's state with --noise-m/--noise-mps mapped "
                        "onto its model (truth-map)")
    f.add_argument("--gnss", choices=list(GNSS_PRESETS), default=guided["gnss"],
                   help="with --estimator ekf: the tip's GNSS receiver, RTK (the default) or standalone (standard, "
                        "2.5 m CEP)")
    f.add_argument("--gnss-noise", metavar="M,MPS", help="with --estimator ekf: the tip GNSS's 1-sigma, position m "
                   "and velocity m/s on every axis, in place of its preset's (at the preset's rate)")
    f.add_argument("--u-reel-max", type=float, default=guided["u_reel_max_mps2"],
                   help="the winch's reel acceleration at most in every plan, m/s^2")
    f.add_argument("--reel-rate-max", type=float, default=guided["reel_rate_max_mps"],
                   help="the winch's reel rate at most in every plan, m/s (default: none but the scenario's)")
    f.add_argument("--capture-sink-max", type=float, default=guided["capture_sink_max_mps"],
                   help="the tip's sink rate just before each capture at most in every plan, m/s (default: "
                        "%(default)s; the scenario's pickup.max_sink_rate if smaller)")
    f.add_argument("--abort-after", type=int, default=guided["abort_after_failures"],
                   help="give the pickup up (a go-around) after this many failed re-plans in a row in the end game "
                        "(0: never)")
    f.add_argument("--last-safe", action=argparse.BooleanOptionalAction, default=guided["last_safe_go_around"],
                   help="after a failed re-plan, give the pickup up if it is the last re-plan from which a "
                        "go-around keeps the tip above the terrain (default: on)")
    f.add_argument("--wind-preview", action=argparse.BooleanOptionalAction, default=guided["wind_preview"],
                   help="with the filter, plan in the wind the aircraft's air data measured along its track, which "
                        "the cable meets seconds later (default: on)")
    f.add_argument("--end-game-wind-hold", action=argparse.BooleanOptionalAction,
                   default=guided["end_game_wind_hold"],
                   help="in the last seconds before a capture, plan in the wind estimated on entering them rather "
                        "than chase the estimate's swings (default: on)")
    f.add_argument("--abort-margin", type=float, default=guided["abort_margin_m"],
                   help="give the pickup up when the best plan's predicted tip clearance above terrain + clearance, "
                        "less this margin (m; with the filter plus 3 sigma of the tip height), is negative "
                        "(default: no such check)")
    f.add_argument("--truth-set", action="append", default=[], metavar="KEY=VALUE",
                   help="a physical scenario key of the truth alone (cable.CD_basic, body.mass, "
                        "pickup.N.payload_mass, environment.rho_air, ...): the planner keeps the scenario's")
    f.add_argument("--open-loop", action="store_true", help="fly the first plan unchanged (the baseline)")
    f.add_argument("--monte-carlo", type=int, metavar="N", help="N flights over seeds, open and closed loop "
                   "(turbulence moderate unless given); resumes in --out (default: one flight)")
    f.add_argument("--gust-range", metavar="LO,HI", help="Monte Carlo: the paper's gust amplitude drawn in, m/s "
                   "(default: no gust)")
    f.add_argument("--gust-x-range", metavar="LO,HI", help=f"Monte Carlo: where the {gust_x1 - gust_x0:g} m gust "
                   f"starts, drawn in, m (default: at {gust_x0:g} m)")
    f.add_argument("--steady-range", metavar="LO,HI", help="Monte Carlo: a steady wind along +x drawn in, m/s "
                   "(default: none)")
    f.add_argument("--truth-spread", action="append", default=[], metavar="KEY=FRACTION",
                   help="Monte Carlo: the truth's KEY (as --truth-set) drawn within FRACTION of the plan's value, "
                        "apart for each flight (pickup.payload_mass: every pickup's by one factor)")
    f.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help=SET_HELP)
    f.add_argument("--json", help="path of the summary JSON (default: OUT/summary.json)")
    _cluster_arguments(f, "Monte Carlo: ")
    f.add_argument("--out", default="out/fly", help="folder for the summary and the figures")
    f.add_argument("--log-dir", default="logs", help="folder for the flight's MCAP log (default: logs)")
    f.add_argument("--no-log", action="store_true", help="do not write a log")
    f.set_defaults(func=cmd_fly)

    g = _command(sub, "logs", "a table of the runs logged in a folder",
                 "Every MCAP log in the folder and its subfolders (a study's logs are in one of their own): its "
                 "scenario, h_t (of a hill), wind, J, status, verdict and wall time.")
    g.add_argument("folder", nargs="?", default="logs", help="the folder of the logs")
    g.set_defaults(func=cmd_logs)
    return p


def _reported_errors() -> tuple[type[Exception], ...]:
    """The errors a command reports in a line (imported when one is raised: the commands
    import what they need, `solve` after starting its figure process). A ValueError
    includes a ScenarioError, a replay.LogError and a runlog.NotAnMcapFile."""
    from towcable.fmi import FMUError
    from towcable.fmi.compiled import NativeBuildError
    from towcable.fmu_build.build import BuildError
    from towcable.planning.simulate import SimulationError

    return FMUError, BuildError, NativeBuildError, SimulationError, ValueError, FileNotFoundError


NUMBER_LIST_OPTIONS = ("--cosine-gust", "--steady-wind", "--gust-range", "--gust-x-range", "--steady-range")  # values such as -8,150,150
NEGATIVE = re.compile(r"-(\.?\d|inf|nan)", re.IGNORECASE)


def _negative_values_joined(argv: list[str]) -> list[str]:
    """`--cosine-gust -8,150,150` as `--cosine-gust=-8,150,150`: argparse would take a value
    that starts with a minus for an option of its own."""
    out: list[str] = []
    for arg in argv:
        if out and out[-1] in NUMBER_LIST_OPTIONS and NEGATIVE.match(arg):
            out[-1] = f"{out[-1]}={arg}"
        else:
            out.append(arg)
    return out


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(_negative_values_joined(sys.argv[1:] if argv is None else argv))
    try:
        return args.func(args)
    except KeyboardInterrupt:
        print(f"towcable {args.command}: interrupted", file=sys.stderr)
        return 130
    except Exception as e:
        if not isinstance(e, _reported_errors()):
            raise
        print(f"towcable {args.command}: error: {e}", file=sys.stderr)
        return 2


def console() -> None:
    """The `towcable` command: main, then the process's end without the cyclic collector's last
    walk over every object the run made (a noticeable part of a short solve's time:
    docs/benchmarks.md, "Logs and tests"); what a run must close (logs, files, FMU
    instances) it closes itself before."""
    code = main()
    gc.freeze()
    sys.exit(code)


if __name__ == "__main__":
    console()
