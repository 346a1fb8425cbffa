"""Solving an OCP: transcribe, run IPOPT, and refine the shooting integrator until its
step-doubling error estimate meets the discretisation's tolerance."""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass
from typing import Callable

import numpy as np

from towcable.fmi import FMUDiscard
from towcable.optimizer.ipopt_options import IPOPTOptions
from towcable.optimizer.nlp import IterationRecord, SolveResult, solve_nlp
from towcable.optimizer.plan import Plan
from towcable.optimizer.ocp import OCP, Discretisation
from towcable.optimizer.transcription import Transcription
from towcable.optimizer.warm_start import WarmStart

# RK4 is stable for |dt lambda| up to about 2.8 on the imaginary axis; the margin covers
# modes that speed up along the path (e.g. a shortened reeled link).
STABLE_DT_LAMBDA = 1.5

# With hessian "auto", a pass on the cost's Hessian that has not converged after this many
# iterations is taken as one where the constraints' curvature matters, and goes on on
# L-BFGS; warm steps and re-plans where that curvature is small converge within it.
COST_HESSIAN_ITERATIONS = 25


@dataclass(frozen=True)
class SolveStage:
    """One IPOPT run of a solve: what it was (mesh, Hessian, RK4 steps, and the caller's
    purpose such as a mesh estimate) and the iterations it took."""

    name: str
    iterations: int

    def to_dict(self) -> dict:
        return {"name": self.name, "iterations": self.iterations}

    @classmethod
    def from_dict(cls, d: dict) -> "SolveStage":
        return cls(str(d["name"]), int(d["iterations"]))


@dataclass
class OCPResult:
    """The plan found, how IPOPT ended, and the discretisation it ended on."""

    plan: Plan
    J: float
    ipopt: SolveResult  # of the last pass; iterations and wall time are over all passes
    steps_per_interval: int
    integration_error: float  # step-doubling estimate of the error signals, in their units
    n: int  # NLP variables
    m: int  # NLP constraints
    timing: dict  # evaluations, intervals_s, assembly_s of the last pass
    hessian: str  # the Hessian of the last pass ("cost" or "lbfgs")
    stages: tuple[SolveStage, ...] = ()  # every IPOPT run, in order; their iterations add up to ipopt's


def initial_steps(ocp: OCP, disc: Discretisation) -> int:
    """RK4 steps per interval: the discretisation's, or enough for stability at the fastest
    linearised mode at the start, and at most disc.max_step_s long."""
    if disc.steps_per_interval:
        return disc.steps_per_interval
    model = ocp.model
    model.set_tunable(ocp.phases[0].tunables)
    longest = max(ph.duration_guess * disc.fractions(p).max() for p, ph in enumerate(ocp.phases))
    fastest = float(np.max(np.abs(np.linalg.eigvals(model.jacobian(ocp.x_initial, ocp.input_vector()).A))))
    dt = min(disc.max_step_s, STABLE_DT_LAMBDA / fastest) if fastest > 0 else disc.max_step_s
    return max(2, math.ceil(longest / dt))


def starting_steps(ocp: OCP, disc: Discretisation, start: Plan | None) -> int:
    """RK4 steps per interval of a solve's first pass: initial_steps(), or `start`'s where
    they are more and some phase of `start` has this phase's mesh (the rest of a plan: the
    phases after the current one; a neighbour: all). Its path constraints were held at its
    steps' ends and midpoints, and its multipliers with them: on the same steps they sit on
    the same points there, and a re-plan on its plan's steps, even where fewer would do,
    takes fewer iterations than on the stable step count (docs/benchmarks.md, "Optimiser
    settings")."""
    steps = initial_steps(ocp, disc)
    if disc.steps_per_interval or start is None or len(start.phases) != len(disc.intervals):
        return steps
    if any(ph.on_mesh(disc.node_fractions(p)) for p, ph in enumerate(start.phases)):
        return max(steps, min(start.steps_per_interval, disc.max_steps))
    return steps


def _integration_error(transcription: Transcription, result: SolveResult, disc: Discretisation) -> float:
    """The step-doubling estimate at a solution; infinite where the point cannot be integrated."""
    if not disc.error_signals:
        return 0.0
    if not result.converged:
        return math.nan
    try:
        return transcription.integration_error(result.z)
    except FMUDiscard:
        return math.inf


def hessian_for(options: IPOPTOptions, ocp: OCP, start: Plan | None) -> str:
    """The Hessian a solve starts with. "auto": the cost's exact Hessian wherever the cost
    gives its curvature (fewer and cheaper iterations than IPOPT's L-BFGS while the
    constraints' curvature it leaves out is small; solve_ocp hands over to L-BFGS where it
    is not), except from a plan whose own solve ended on L-BFGS: a neighbour of a problem
    that needed it."""
    if options.hessian != "auto":
        return options.hessian
    if start is not None and start.point is not None and start.point.hessian == "lbfgs":
        return "lbfgs"
    return "cost" if ocp.cost.curvature is not None else "lbfgs"


def stage_name(purpose: str, disc: Discretisation, hessian: str, steps: int) -> str:
    """A stage's name: its purpose, mesh, Hessian and RK4 steps per interval."""
    mesh = "+".join(map(str, disc.intervals))
    return f"{purpose + ': ' if purpose else ''}{mesh} intervals, {hessian} Hessian, {steps} RK4 steps"


def _staged(on_iteration: Callable[[IterationRecord], None] | None,
            name: str) -> Callable[[IterationRecord], None] | None:
    """on_iteration, handed each record with its stage's name."""
    if on_iteration is None:
        return None
    return lambda record: on_iteration(dataclasses.replace(record, stage=name))


def _hands_over(trial: bool, result: SolveResult, iterations: int, options: IPOPTOptions) -> bool:
    """Whether a trial pass on the cost's Hessian goes on on L-BFGS: it ended unsolved, not
    stopped by the user or the wall-time cap, with iterations left."""
    return (trial and not result.converged and not result.interrupted and not result.timed_out
            and iterations < options.max_iterations)


def _steps_final(result: SolveResult, disc: Discretisation, steps: int, error: float, iterations: int,
                 options: IPOPTOptions) -> bool:
    """Whether a pass ends the solve: unsolved, on fixed or the most RK4 steps, within the
    integration tolerance, or out of iterations."""
    return bool(not result.converged or disc.steps_per_interval or 2 * steps > disc.max_steps
                or error <= disc.integration_tolerance or iterations >= options.max_iterations)


def solve_ocp(ocp: OCP, disc: Discretisation, options: IPOPTOptions = IPOPTOptions(), start: Plan | None = None,
              on_iteration: Callable[[IterationRecord], None] | None = None,
              on_pass: Callable[[Transcription], None] | None = None, started: float | None = None,
              stage: str = "") -> OCPResult:
    """Solves from `start` (a plan of this or another mesh; None: zero control from x_initial),
    within options.max_wall_s of `started` (a time.perf_counter() reading; default now).
    While the integrator's error estimate exceeds disc.integration_tolerance, doubles the
    RK4 steps (up to disc.max_steps) and solves again from the last solution, primal and
    dual. With options.hessian "auto", a pass on the cost's Hessian that fails, converges
    only linearly or takes more than COST_HESSIAN_ITERATIONS goes on on L-BFGS (from where
    it stopped, or from its start if it ended less feasible). stage: what this solve is for,
    the start of its stages' names (OCPResult.stages, IterationRecord.stage)."""
    t0 = time.perf_counter()
    started = t0 if started is None else started
    steps = starting_steps(ocp, disc, start)
    transcription = Transcription(ocp, disc, steps)
    hessian = hessian_for(options, ocp, start)
    try:
        z0, warm = transcription.point_from(start) if start is not None else (transcription.guess(), None)
        iterations, stages = 0, []
        while True:
            if on_pass:
                on_pass(transcription)
            name = stage_name(stage, disc, hessian, steps)
            cap = max(1, options.max_iterations - iterations)
            trial = options.hessian == "auto" and hessian == "cost"  # on L-BFGS if it fails or is slow
            if trial:
                cap = min(cap, COST_HESSIAN_ITERATIONS)
            result = solve_nlp(transcription, z0, dataclasses.replace(options, max_iterations=cap, hessian=hessian),
                           _staged(on_iteration, name), warm=warm, started=started, stop_when_slow=trial)
            iterations += result.iterations
            stages.append(SolveStage(name, result.iterations))
            if _hands_over(trial, result, iterations, options):
                hessian = "lbfgs"
                if result.history and result.history[-1].inf_pr <= result.history[0].inf_pr:  # no worse: go on from it
                    z0, warm = result.z, WarmStart.of(result)
                continue
            error = _integration_error(transcription, result, disc)
            if _steps_final(result, disc, steps, error, iterations, options):
                break
            steps *= 2
            solved = transcription.plan(result.z, result)
            transcription.close()
            transcription = Transcription(ocp, disc, steps)
            z0, warm = transcription.point_from(solved)  # primal and dual, onto the finer internal points
        result.iterations = iterations
        result.wall_s = time.perf_counter() - t0
        return OCPResult(transcription.plan(result.z, result), transcription.objective(result.z), result, steps, error,
                         transcription.n, transcription.m, dict(transcription.timing), hessian, tuple(stages))
    finally:
        transcription.close()
