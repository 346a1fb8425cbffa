"""Plan a scenario's reel control, verify it independently, and log the run: the
`towcable.solve` of the Python API, which the CLI, the studies and replay go through."""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

import numpy as np

from towcable.logs import record, runlog
from towcable.base.columns import from_columns, to_columns
from towcable.optimizer.mesh import MeshPass, MeshResult, refine
from towcable.optimizer.nlp import IterationRecord
from towcable.optimizer.plan import Plan
from towcable.optimizer.ocp_solver import OCPResult, SolveStage, solve_ocp
from towcable.problem.pickup import discretisation, ipopt_options, mesh_options, pickup_ocp
from towcable.planning.cable_model import model_build_key, model_fmu_path, open_model
from towcable.planning.orbit import SteadyOrbit, steady_orbit
from towcable.planning.run_summary import RunStatus, RunSummary
from towcable.problem.scenario import Scenario
from towcable.planning.elastic_line import ElasticRun, check_line, resimulate_elastic
from towcable.planning.verify import Verification, broken_between_points, resimulate

VERIFY_ON = ("rigid", "elastic")  # the rigid line's re-simulation always; the elastic line's besides
PATH_RESOLVES = 2  # re-plans with the RK4 steps doubled when the re-simulation breaks a path constraint between points


@dataclass(frozen=True)
class RunResult:
    """One solve: the plan, its independent re-simulation and the summary that
    `towcable solve --json` writes."""

    scenario: Scenario
    plan: Plan
    summary: RunSummary
    trajectory: np.ndarray | None = None  # the re-simulated plan, None when it was not re-simulated
    timings: dict = field(default_factory=dict)  # s: build, orbit (settling one), solve, verify, log, total
    log_path: Path | None = None

    J = property(lambda self: self.summary.J, doc="Cost, integral of u_reel^2 (m^2/s^3).")
    verified = property(lambda self: self.summary.verified, doc="On target, clear and within limits, re-simulated.")
    status = property(lambda self: self.summary.status, doc="A RunStatus: converged, settled, interrupted or failed.")
    interrupted = property(lambda self: self.summary.interrupted, doc="Stopped (Ctrl-C) before it finished.")

    def to_dict(self) -> dict:
        traj = None if self.trajectory is None else to_columns(self.trajectory)
        return {"scenario": self.scenario.to_dict(), "plan": self.plan.to_dict(), "summary": self.summary.to_dict(),
                "trajectory": traj, "timings": dict(self.timings),
                "log_path": None if self.log_path is None else str(self.log_path)}

    @classmethod
    def from_dict(cls, d: dict) -> "RunResult":
        traj = from_columns(d["trajectory"]) if d.get("trajectory") else None
        return cls(Scenario.from_dict(d["scenario"]), Plan.from_dict(d["plan"]), RunSummary.from_dict(d["summary"]), traj,
                   dict(d.get("timings", {})), Path(d["log_path"]) if d.get("log_path") else None)


def _status(res) -> RunStatus:
    """converged, settled (cost and feasibility stopped changing), interrupted or failed."""
    if res.converged:
        return RunStatus.SETTLED if res.stalled else RunStatus.CONVERGED
    return RunStatus.INTERRUPTED if res.interrupted else RunStatus.FAILED


def summary(scenario: Scenario, planned: _Planned, elastic: ElasticRun | None = None,
            orbit: SteadyOrbit | None = None) -> RunSummary:
    """The run's summary: how IPOPT ended, the plan's figures and every verdict's."""
    out, mesh, check = planned.out, planned.mesh, planned.check
    res = out.ipopt
    status = RunStatus.INTERRUPTED if mesh and mesh.interrupted else _status(res)
    failed = (*check.failures, *elastic_failures(scenario, elastic))
    return RunSummary(
        scenario=scenario.name, status=status, ipopt_status=int(res.status), ipopt_message=res.status_message,
        verified=bool(res.converged and status is not RunStatus.INTERRUPTED and not failed), failures=failed,
        J=float(out.J), event_times=tuple(out.plan.event_times),
        iterations=sum(st.iterations for st in planned.stages), stages=planned.stages, hessian=out.hessian,
        wall_s=planned.solve_s, miss_m=tuple(check.miss_m), min_clearance_m=check.min_clearance_m,
        peak_tension_N=check.peak_tension_N, min_tension_N=check.min_tension_N,
        max_deflection_m=check.max_deflection_m, intervals_per_phase=tuple(out.plan.intervals),
        rk4_steps_per_interval=out.steps_per_interval, path_resolves=planned.resolves,
        integration_error_m=out.integration_error, J_mesh_error_rel=mesh.error_rel if mesh else math.nan,
        mesh_passes=len(mesh.passes) if mesh else 0, mesh_reason=_mesh_reason(mesh),
        captures=tuple(check.captures), elastic=elastic, orbit=orbit)


def elastic_failures(scenario: Scenario, elastic: ElasticRun | None) -> list[str]:
    """What the elastic line's re-simulation of the plan fails: it could not be run, or a
    link's snatch reaches the line's breaking load."""
    if elastic is None:
        return []
    if elastic.error:
        return [f"the elastic line could not be run: {elastic.error}"]
    if elastic.peak_tension_N >= scenario.cable.breaking_load_N:
        return [f"cable.breaking_load: on the elastic line link {elastic.peak_link} carries "
                f"{elastic.peak_tension_N:.0f} N at t = {elastic.peak_time_s:.2f} s, at or above "
                f"{scenario.cable.breaking_load_N:.0f} N"]
    return []


def _mesh_reason(mesh: MeshResult | None) -> str:
    """Why the refinement stopped, and whether the first solve needed a finer mesh."""
    if mesh is None:
        return "no refinement (solver.mesh_tolerance = 0)"
    return mesh.reason + ("; the first solve failed and was retried on its mesh halved" if mesh.retried_finer else "")


def logged_plan(log: str | Path) -> Plan:
    """The plan a run log holds; a path that is no readable log is refused in a line."""
    try:
        logged = runlog.read(log, {"/solution"})
    except FileNotFoundError:
        raise FileNotFoundError(f"no run log at {log}") from None
    except OSError as e:
        raise ValueError(f"{log}: cannot be read as a run log ({e.strerror or e})") from None
    solution = logged.first("/solution")
    if solution is None:
        raise ValueError(f"{log} holds no solution to warm-start from ({logged.state})")
    return Plan.from_dict(solution)


def _warm_plan(warm_start: Plan | str | Path | None) -> Plan | None:
    if warm_start is None or isinstance(warm_start, Plan):
        return warm_start
    if not isinstance(warm_start, (str, Path)):
        raise TypeError(f"solve: warm_start must be a Plan or the path of a run log, got {type(warm_start).__name__}")
    return logged_plan(warm_start)


def solve(scenario: Scenario, *, warm_start: Plan | str | Path | None = None, log_dir: str | Path | None = None,
          verify: bool = True, on_iteration: Callable[[IterationRecord], None] | None = None,
          on_mesh_pass: Callable[[MeshPass], None] | None = None, log_path: str | Path | None = None,
          given: dict | None = None, verify_on: str = "rigid",
          on_resimulated: Callable[[Plan, np.ndarray], None] | None = None) -> RunResult:
    """Plans the reel acceleration that puts the tip on every target with zero reel rate
    over the terrain, and (verify) re-simulates the plan independently.

    warm_start: a Plan, or the path of a run log holding one. log_dir: write the run's
    MCAP log there (log_path: at that exact path); nothing is written otherwise, and
    nothing is printed. on_iteration: called after every IPOPT iteration; on_mesh_pass:
    after every refinement pass of the control mesh (solver.mesh_tolerance). given: the
    scenario as the user wrote it, for the log (default: the resolved one). verify_on
    "elastic": also re-simulate the plan on the elastic line of cable.EA and
    cable.damping_ratio (summary "elastic": its peak tension, when, slack links).
    on_resimulated: called with a plan and its re-simulated trajectory as soon as the plan
    could be the answer (e.g. to start drawing its figures): with a mesh estimate, a
    converged plan before its estimate is solved; should the estimate refine the mesh, it
    is called again with the new plan. The last call is the answer's, before the log is
    written; the same plan is never handed over twice.
    A solve that fails or is interrupted (Ctrl-C) still returns its result."""
    if not isinstance(scenario, Scenario):
        raise TypeError(f"solve: scenario must be a towcable.Scenario (from towcable.load_scenario), "
                        f"got {type(scenario).__name__}")
    if verify_on not in VERIFY_ON:
        raise ValueError(f"verify_on = {verify_on!r}: allowed values are {', '.join(VERIFY_ON)}")
    if verify_on == "elastic":
        check_line(scenario)
    for name, callback in (("on_iteration", on_iteration), ("on_mesh_pass", on_mesh_pass),
                           ("on_resimulated", on_resimulated)):
        if callback is not None and not callable(callback):
            raise TypeError(f"solve: {name} must be a function or None, got {type(callback).__name__}")
    t0 = time.perf_counter()
    fmu_path = model_fmu_path(scenario)
    start = _warm_plan(warm_start)
    if log_path is None and log_dir is not None:
        log_path = Path(log_dir) / runlog.log_name(scenario)
    log = runlog.RunLogWriter(log_path) if log_path is not None else None
    timings = {"build_s": time.perf_counter() - t0}
    try:
        if log:
            log.write("/run/identity", record.identity(given or scenario.to_dict(), scenario.to_dict(), fmu_path,
                                                       model_build_key(scenario)), flush=True)

        def progress(rec: IterationRecord) -> None:
            if log:
                log.write("/solver/iteration", record.iteration(rec), flush=True)
            if on_iteration:
                on_iteration(rec)

        verifier = _Verifier(scenario, verify, on_resimulated)
        orbit = None
        if scenario.aircraft.path == "orbit":
            t_orbit = time.perf_counter()
            orbit = settled_orbit(scenario, fmu_path)
            timings["orbit_s"] = time.perf_counter() - t_orbit
        planned = _plan_and_verify(scenario, fmu_path, start, progress, on_mesh_pass, verifier,
                                   None if orbit is None else orbit.state)
        out, check, timings["solve_s"] = planned.out, planned.check, planned.solve_s
        timings["verify_s"] = verifier.seconds
        elastic = None
        if verify_on == "elastic" and verify and math.isfinite(out.J):
            t_elastic = time.perf_counter()
            elastic = resimulate_elastic(scenario, out.plan)
            timings["elastic_s"] = time.perf_counter() - t_elastic
        verifier.hand(out.plan, check)
        result_summary = summary(scenario, planned, elastic, orbit)
        t_log = time.perf_counter()
        if log:
            result_summary = dataclasses.replace(result_summary, log=str(log.path))
            _log_results(log, scenario, out.plan, result_summary, check)
        timings["log_s"] = time.perf_counter() - t_log
    finally:
        if log:
            log.close()
    timings["total_s"] = time.perf_counter() - t0
    return RunResult(scenario, out.plan, result_summary, check.trajectory, timings,
                     Path(log_path) if log_path is not None else None)


class _Verifier:
    """Re-simulates plans for a solve, each plan once, and hands each trajectory that could
    be the answer's to on_resimulated, once: with a mesh estimate, a converged plan is
    re-simulated and handed over before its estimate is solved, so that its figures can be
    drawn meanwhile; it is the answer unless the estimate refines the mesh."""

    def __init__(self, scenario: Scenario, verify: bool, on_resimulated: Callable[[Plan, np.ndarray], None] | None):
        self.scenario, self.verify, self.on_resimulated = scenario, verify, on_resimulated
        self.seconds = 0.0  # spent re-simulating
        self._last: tuple[Plan, Verification] | None = None
        self._handed: Plan | None = None

    def check(self, out: OCPResult) -> Verification:
        """The re-simulation of out's plan (none if not verifying or J is not finite)."""
        if not (self.verify and math.isfinite(out.J)):
            return Verification.not_run(len(self.scenario.pickup))
        if self._last is None or self._last[0] is not out.plan:
            t0 = time.perf_counter()
            self._last = (out.plan, resimulate(self.scenario, out.plan))
            self.seconds += time.perf_counter() - t0
        return self._last[1]

    def candidate(self, out: OCPResult) -> None:
        """For refine's on_converged: re-simulated and handed over now, if it keeps its path
        constraints between points (otherwise it is planned again and the later plan handed
        over)."""
        check = self.check(out)
        if not broken_between_points(self.scenario, check):
            self.hand(out.plan, check)

    def hand(self, plan: Plan, check: Verification) -> None:
        """on_resimulated(plan, trajectory), unless that plan was handed over already."""
        if self.on_resimulated and check.trajectory is not None and self._handed is not plan:
            self._handed = plan
            self.on_resimulated(plan, check.trajectory)

    @property
    def early(self) -> Callable[[OCPResult], None] | None:
        """The on_converged for refine: only when someone waits for the trajectory."""
        return self.candidate if self.on_resimulated and self.verify else None


def settled_orbit(scenario: Scenario, fmu_path: Path) -> SteadyOrbit:
    """The steady orbit of the scenario's aircraft, the cable settled into it."""
    with open_model(scenario, fmu_path) as fmu:
        return steady_orbit(fmu, scenario)


def _plan(scenario: Scenario, fmu_path: Path, disc, start: Plan | None, progress, on_mesh_pass, on_converged,
          stage: str, x_initial: np.ndarray | None) -> tuple[OCPResult, MeshResult | None, tuple[SolveStage, ...]]:
    """The optimal plan on this discretisation (refined to the mesh tolerance unless 0) from
    x_initial (default: the towed equilibrium), and every IPOPT run it took."""
    with open_model(scenario, fmu_path) as fmu:
        ocp = pickup_ocp(scenario, fmu, x_initial)
        options = ipopt_options(scenario)
        if scenario.solver.mesh_tolerance > 0.0:
            mesh = refine(ocp, disc, options, mesh_options(scenario), start=start, on_pass=on_mesh_pass,
                          on_iteration=progress, on_converged=on_converged, stage=stage)
            return mesh.result, mesh, mesh.stages
        out = solve_ocp(ocp, disc, options, start=start, on_iteration=progress, stage=stage or "solve")
        return out, None, out.stages


@dataclass(frozen=True)
class _Planned:
    """A plan, its re-simulation and what it took: the seconds planning (less those
    re-simulating), the re-plans for the path constraints and every IPOPT run."""

    out: OCPResult
    mesh: MeshResult | None
    check: Verification
    solve_s: float
    resolves: int
    stages: tuple[SolveStage, ...]


def _plan_and_verify(scenario: Scenario, fmu_path: Path, start: Plan | None, progress, on_mesh_pass,
                     verifier: _Verifier, x_initial: np.ndarray | None = None):
    """Plans and re-simulates; a converged plan whose re-simulation breaks the clearance or
    the tension margin between the path constraints' points is planned again with twice the
    RK4 steps per interval (so twice the points), up to PATH_RESOLVES times."""
    solve_s, resolves, stages = 0.0, 0, ()
    disc = discretisation(scenario)
    while True:
        t0, verified_s = time.perf_counter(), verifier.seconds
        stage = f"re-plan {resolves} for the path constraints (RK4 steps doubled)" if resolves else ""
        out, mesh, more = _plan(scenario, fmu_path, disc, start, progress, on_mesh_pass, verifier.early, stage,
                                x_initial)
        solve_s += time.perf_counter() - t0 - (verifier.seconds - verified_s)
        stages += more
        check = verifier.check(out)
        if not (out.ipopt.converged and broken_between_points(scenario, check)) or resolves == PATH_RESOLVES:
            return _Planned(out, mesh, check, solve_s, resolves, stages)
        disc = dataclasses.replace(disc, steps_per_interval=2 * out.steps_per_interval)
        start = out.plan
        resolves += 1


def _log_results(log: runlog.RunLogWriter, scenario: Scenario, plan: Plan, result_summary: RunSummary,
                 check: Verification) -> None:
    log.write("/solution", plan.to_dict())
    log.write("/summary", result_summary.to_dict(), flush=True)
    if check.trajectory is not None:
        log.write("/scene/static", record.trajectory_scene(check.trajectory, scenario),
                  float(check.trajectory["time"][0]))
        for t, msg, scene in record.samples(check.trajectory, plan, scenario):
            log.write("/trajectory", msg, t)
            log.write("/scene", scene, t)
