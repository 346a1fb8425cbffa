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
from towcable.optimizer.nlp import IterationRecord, SolveResult, solve
from towcable.optimizer.plan import Plan
from towcable.optimizer.problem import HESSIANS, OCP, Discretisation
from towcable.optimizer.transcription import Transcription

# RK4 is stable for |dt lambda| up to about 2.8 on the imaginary axis; the margin covers
# modes that speed up along the path (e.g. a shortened reeled link).
STABLE_DT_LAMBDA = 1.5

# With hessian "auto", a pass on the cost's Hessian that has not converged after this many
# iterations is taken as one where the constraints' curvature matters, and goes on on
# L-BFGS. Warm steps of the terrain study up to h_t = 80 m and re-plans converge within it.
COST_HESSIAN_ITERATIONS = 25


@dataclass(frozen=True)
class IPOPTOptions:
    tolerance: float = 1e-7
    max_iterations: int = 300  # over every refinement pass
    max_wall_s: float = math.inf  # over every refinement pass
    lbfgs_history: int = 6
    hessian: str = "auto"  # "auto" or one of optimizer.problem.HESSIANS; see hessian_for()
    constraint_tolerance: float = 1e-4  # IPOPT's constr_viol_tol: the largest constraint violation, unscaled
    # further IPOPT options by IPOPT's own names, set after the project's (so they win), e.g.
    # (("print_timing_statistics", "yes"), ("output_file", "ipopt.txt"))
    extra: tuple[tuple[str, str | int | float], ...] = ()

    def __post_init__(self):
        if self.hessian not in ("auto", *HESSIANS):
            raise ValueError(f"hessian = {self.hessian!r}: allowed values are {', '.join(('auto', *HESSIANS))}")
        if not isinstance(self.extra, (tuple, list)) or not all(map(_is_ipopt_option, self.extra)):
            raise ValueError(f"extra = {self.extra!r}: give (name, value) pairs, the name a str and the value a "
                             "str, an int or a finite float")
        object.__setattr__(self, "extra", tuple(tuple(o) for o in self.extra))


def _is_ipopt_option(o) -> bool:
    """Whether o is a (name, value) pair IPOPT could take: a str name, a str, int or finite float value."""
    if not (isinstance(o, (tuple, list)) and len(o) == 2 and isinstance(o[0], str)):
        return False
    value = o[1]
    return isinstance(value, str) or (isinstance(value, (int, float)) and not isinstance(value, bool)
                                      and math.isfinite(value))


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
    fastest = float(np.max(np.abs(np.linalg.eigvals(model.jacobian(ocp.x_initial, ocp.input_vector())[1]))))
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


def _integration_error(tr: Transcription, res: SolveResult, disc: Discretisation) -> float:
    """The step-doubling estimate at a solution; infinite where the point cannot be integrated."""
    if not disc.error_signals:
        return 0.0
    if not res.converged:
        return math.nan
    try:
        return tr.integration_error(res.z)
    except FMUDiscard:
        return math.inf


def hessian_for(options: IPOPTOptions, ocp: OCP, start: Plan | None) -> str:
    """The Hessian a solve starts with. "auto": the cost's exact Hessian wherever the cost
    gives its curvature (fewer and cheaper iterations than IPOPT's L-BFGS while the
    constraints' curvature it leaves out is small: the paper's cases up to h_t = 80 m and
    the re-plans; solve_ocp hands over to L-BFGS where it is not), except from a
    plan whose own solve ended on L-BFGS: a neighbour of a problem that needed it."""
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
    return lambda rec: on_iteration(dataclasses.replace(rec, stage=name))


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
    tr = Transcription(ocp, disc, steps)
    hessian = hessian_for(options, ocp, start)
    try:
        z0, warm = tr.point_from(start) if start is not None else (tr.guess(), None)
        iterations, stages = 0, []
        while True:
            if on_pass:
                on_pass(tr)
            name = stage_name(stage, disc, hessian, steps)
            cap = max(1, options.max_iterations - iterations)
            trial = options.hessian == "auto" and hessian == "cost"  # on L-BFGS if it fails or is slow
            if trial:
                cap = min(cap, COST_HESSIAN_ITERATIONS)
            res = solve(tr, z0, options.tolerance, cap, options.lbfgs_history, _staged(on_iteration, name), warm=warm,
                        max_wall_s=options.max_wall_s, started=started, hessian=hessian, stop_when_slow=trial,
                        constraint_tolerance=options.constraint_tolerance, extra_options=options.extra)
            iterations += res.iterations
            stages.append(SolveStage(name, res.iterations))
            if trial and not res.converged and not res.interrupted and not res.timed_out \
                    and iterations < options.max_iterations:
                hessian = "lbfgs"
                if res.history and res.history[-1].inf_pr <= res.history[0].inf_pr:  # went no worse: go on from it
                    z0, warm = res.z, {"lambda": res.multipliers_g, "zl": res.multipliers_lower,
                                       "zu": res.multipliers_upper}
                continue
            error = _integration_error(tr, res, disc)
            if (not res.converged or disc.steps_per_interval or 2 * steps > disc.max_steps
                    or error <= disc.integration_tolerance or iterations >= options.max_iterations):
                break
            steps *= 2
            solved = tr.plan(res.z, res)
            tr.close()
            tr = Transcription(ocp, disc, steps)
            z0, warm = tr.point_from(solved)  # primal and dual, onto the finer internal points
        res.iterations = iterations
        res.wall_s = time.perf_counter() - t0
        return OCPResult(tr.plan(res.z, res), tr.objective(res.z), res, steps, error, tr.n, tr.m, dict(tr.timing),
                         hessian, tuple(stages))
    finally:
        tr.close()
