"""The transcription as a cyipopt problem, with progress reporting and clean interruption."""

from __future__ import annotations

import functools
import signal
import threading
import time
from dataclasses import dataclass, field
from typing import Callable

import cyipopt
import numpy as np

from towcable.optimizer.ipopt_options import IPOPTOptions
from towcable.optimizer.ipopt_status import IPOPTStatus
from towcable.optimizer.ocp import HESSIANS
from towcable.optimizer.transcription import Transcription
from towcable.optimizer.warm_start import WarmStart


@dataclass(frozen=True)
class IterationRecord:
    """What IPOPT reports of one iteration (its intermediate callback), and when it ended (s)."""

    iteration: int
    objective: float
    inf_pr: float
    inf_du: float
    mu: float
    d_norm: float
    regularization: float
    alpha_du: float
    alpha_pr: float
    ls_trials: int
    restoration: bool
    elapsed_s: float
    stage: str = ""  # which IPOPT run of a solve this iteration belongs to (optimizer.ocp_solver.SolveStage)


@dataclass
class SolveResult:
    """How a run of IPOPT ended: its point and multipliers, status and iterations."""

    z: np.ndarray
    status: IPOPTStatus
    status_message: str
    iterations: int
    wall_s: float
    multipliers_g: np.ndarray
    multipliers_lower: np.ndarray
    multipliers_upper: np.ndarray
    history: list[IterationRecord] = field(default_factory=list)

    stalled: bool = False  # stopped because cost and feasibility no longer changed
    timed_out: bool = False  # stopped by the wall-time cap
    slow: bool = False  # stopped as converging only linearly (stop_when_slow)
    hessian: str = "lbfgs"  # the Hessian it ran on, one of HESSIANS
    callbacks_s: float = 0.0  # wall time in the evaluation callbacks (the rest: IPOPT, cyipopt, progress)

    @property
    def converged(self) -> bool:
        """Solved, to IPOPT's tolerances or its acceptable ones, or settled."""
        return IPOPTStatus(self.status).solved or self.stalled

    @property
    def interrupted(self) -> bool:
        """Stopped by the user (Ctrl-C), not by one of the solve's own stops."""
        return self.status == IPOPTStatus.User_Requested_Stop and not (self.stalled or self.timed_out or self.slow)

    @property
    def capped(self) -> bool:
        """Ended by the iteration or wall-time cap, or by the user."""
        return self.interrupted or self.timed_out or self.status == IPOPTStatus.Maximum_Iterations_Exceeded


# A nonsmooth problem (the paper's gust has slope jumps in x) can leave IPOPT's dual
# infeasibility oscillating at a feasible point whose cost no longer moves: after this many
# iterations with the constraint violation below SETTLED_INF_PR and the cost within
# SETTLED_COST_REL, the solve stops as settled (and its plan is still re-simulated).
SETTLED_WINDOW = 20
SETTLED_INF_PR = 1e-4
SETTLED_COST_REL = 1e-6

# A Hessian that leaves out curvature that matters gives linear convergence: once the
# constraint violation is below SLOW_INF_PR and the barrier parameter below SLOW_MU (the
# end game, where Newton-like steps converge fast), a dual infeasibility that shrinks by
# less than SLOW_RATE per iteration on average over SLOW_WINDOW iterations stops a solve
# asked to stop when slow (the caller goes on with another Hessian).
SLOW_INF_PR = 1e-4
SLOW_MU = 1e-3
SLOW_WINDOW = 4
SLOW_RATE = 0.5

# The cost's Hessian leaves the constraints' curvature out, so IPOPT's own steps of the
# multipliers end a solve converging only linearly (the dual infeasibility shrinking by a
# steady factor an iteration while the point no longer moves). Least-squares multipliers at
# the current point (IPOPT's recalc_y, its default on L-BFGS) end it at once, in fewer
# iterations; each costs a factorization more, so they are taken only once the constraint
# violation is below this (at IPOPT's default of 1e-6 most iterations paid for one, and the
# studies took longer). Figures: docs/benchmarks.md, "Optimiser settings".
LSQ_MULTIPLIERS_INF_PR = 1e-9

# 4 rather than 10: the L-BFGS solves (the high hills) end in fewer iterations at the same J,
# their last iterations no longer moving it; the cost's Hessian converges before the count
# matters. Figures: docs/benchmarks.md, "Optimiser settings".
ACCEPTABLE_ITERATIONS = 4

MUMPS_ORDERING = 2  # mumps_pivot_order: AMF (0 AMD, 4 PORD, 6 QAMD, 7 automatic)

# IPOPT asks for the Jacobian only at a trial point it accepts, after the constraints
# there. Once an iteration's first trial point was accepted, the next one's constraints are
# evaluated with their sensitivities (the same values): when it is accepted too, as is
# usual near a solution, the Jacobian is then at hand without a second integration. A trial
# point rejected costs the sensitivities in vain, so this waits for a full step first.
FULL_STEP_TRIALS = 1


def converging_linearly(history: list[IterationRecord]) -> bool:
    """Whether the last SLOW_WINDOW iterations, feasible and in the end game, shrank the dual
    infeasibility by less than SLOW_RATE per iteration on average."""
    last = history[-SLOW_WINDOW - 1:]
    if len(last) <= SLOW_WINDOW or any(r.inf_pr > SLOW_INF_PR or r.mu > SLOW_MU or r.restoration for r in last):
        return False
    return last[-1].inf_du > SLOW_RATE ** SLOW_WINDOW * last[0].inf_du


def _timed(callback):
    """An evaluation callback whose wall time counts to the problem's callbacks_s."""
    @functools.wraps(callback)
    def timed(self, *args):
        t0 = time.perf_counter()
        try:
            return callback(self, *args)
        finally:
            self.callbacks_s += time.perf_counter() - t0
    return timed


class _Callbacks:
    """cyipopt's problem object: the transcription's evaluations, timed, and after every
    iteration the progress report and the checks that stop a solve (interrupted, settled,
    slow, out of time)."""

    def __init__(self, transcription: Transcription, on_iteration: Callable[[IterationRecord], None] | None,
                 deadline: float, stop_when_slow: bool = False):
        self.transcription = transcription
        self.on_iteration = on_iteration
        self.history: list[IterationRecord] = []
        self.t0 = self.last_iteration_at = time.perf_counter()
        self.deadline = deadline
        self.interrupted = False
        self.stalled = False
        self.timed_out = False
        self.stop_when_slow = stop_when_slow
        self.slow = False
        self.trial_with_jacobian = False  # the next constraints with their sensitivities
        self.callbacks_s = 0.0

    def _settled(self) -> bool:
        last = self.history[-SETTLED_WINDOW:]
        if len(last) < SETTLED_WINDOW or any(r.inf_pr > SETTLED_INF_PR or r.restoration for r in last):
            return False
        costs = [r.objective for r in last]
        return max(costs) - min(costs) <= SETTLED_COST_REL * max(abs(costs[-1]), 1e-12)

    @_timed
    def objective(self, z):
        return self.transcription.objective(z)

    @_timed
    def gradient(self, z):
        return self.transcription.gradient(z)

    @_timed
    def constraints(self, z):
        values = self.transcription.constraints(z, derivatives=self.trial_with_jacobian)
        self.trial_with_jacobian = False  # a second trial point in a line search: its values only
        return values

    @_timed
    def jacobian(self, z):
        return self.transcription.jacobian(z)

    def jacobianstructure(self):
        return self.transcription.jacobian_structure()

    def hessianstructure(self):
        return self.transcription.hessian_structure()

    @_timed
    def hessian(self, z, lagrange, obj_factor):
        return obj_factor * self.transcription.cost_hessian(z)

    def intermediate(self, alg_mod, iter_count, obj_value, inf_pr, inf_du, mu, d_norm, regularization_size,
                     alpha_du, alpha_pr, ls_trials):
        record = IterationRecord(int(iter_count), float(obj_value), float(inf_pr), float(inf_du), float(mu),
                                 float(d_norm), float(regularization_size), float(alpha_du), float(alpha_pr),
                                 int(ls_trials), alg_mod == 1, time.perf_counter() - self.t0)
        self.history.append(record)
        self.trial_with_jacobian = record.ls_trials == FULL_STEP_TRIALS and not record.restoration
        if self.on_iteration:
            self.on_iteration(record)
        if self._settled():
            self.stalled = True
        elif self.stop_when_slow and converging_linearly(self.history):
            self.slow = True
        now = time.perf_counter()
        if now + (now - self.last_iteration_at) > self.deadline:  # another iteration as long would pass it
            self.timed_out = True
        self.last_iteration_at = now
        return not (self.interrupted or self.stalled or self.timed_out or self.slow)


def _problem(transcription: Transcription, callbacks: _Callbacks, options: IPOPTOptions,
             warm: WarmStart | None) -> cyipopt.Problem:
    """The cyipopt problem with the project's options, then options.extra."""
    lower, upper, constraint_lower, constraint_upper = transcription.bounds()
    problem = cyipopt.Problem(n=transcription.n, m=transcription.m, problem_obj=callbacks, lb=lower, ub=upper,
                              cl=constraint_lower, cu=constraint_upper)
    variable_scale, constraint_scale = transcription.scaling()
    problem.set_problem_scaling(obj_scaling=1.0, x_scaling=variable_scale, g_scaling=constraint_scale)
    problem.add_option("nlp_scaling_method", "user-scaling")
    if options.hessian == "cost":
        problem.add_option("hessian_approximation", "exact")
        problem.add_option("recalc_y", "yes")
        problem.add_option("recalc_y_feas_tol", LSQ_MULTIPLIERS_INF_PR)
    else:
        problem.add_option("hessian_approximation", "limited-memory")
        problem.add_option("limited_memory_max_history", options.lbfgs_history)
    problem.add_option("tol", options.tolerance)
    problem.add_option("constr_viol_tol", options.constraint_tolerance)
    problem.add_option("max_iter", options.max_iterations)
    problem.add_option("print_level", 0)  # quiet; options.extra may raise it
    problem.add_option("sb", "yes")  # without IPOPT's banner: the API prints nothing
    problem.add_option("mu_strategy", "adaptive")
    # MUMPS's approximate minimum fill ordering of the KKT matrix: less of IPOPT's own time
    # per iteration than MUMPS's automatic choice, the more so with more links, at the same
    # iteration counts and J (AMD and QAMD are as fast or faster, but lead a marginal case
    # astray). Figures: docs/benchmarks.md, "Optimiser settings".
    problem.add_option("mumps_pivot_order", MUMPS_ORDERING)
    # The search direction without IPOPT's check of its residuals: MUMPS solves these KKT
    # systems well enough (the same J and about the same iterations), and each iteration
    # takes less of IPOPT's own time. Figures: docs/benchmarks.md, "Optimiser settings".
    problem.add_option("fast_step_computation", "yes")
    # The limited-memory Hessian converges linearly, and near a degenerate optimum can leave
    # the dual infeasibility stalled for hundreds of iterations: accept after
    # ACCEPTABLE_ITERATIONS iterations that are feasible to 1e-8, optimal to 1e-3 and no
    # longer change the cost (relative 1e-8). The plan is still checked by an independent
    # re-simulation.
    problem.add_option("acceptable_tol", 1e-3)
    problem.add_option("acceptable_iter", ACCEPTABLE_ITERATIONS)
    problem.add_option("acceptable_constr_viol_tol", 1e-8)
    problem.add_option("acceptable_obj_change_tol", 1e-8)
    if warm is not None:
        problem.add_option("warm_start_init_point", "yes")
        problem.add_option("warm_start_bound_push", 1e-9)
        problem.add_option("warm_start_mult_bound_push", 1e-9)
        problem.add_option("mu_init", 1e-6)
    for name, value in options.extra:
        try:
            problem.add_option(name, value)
        except TypeError:
            raise ValueError(f"IPOPT refused the option {name} = {value!r}: not one of its options, or a value of "
                             "another type or outside its range (IPOPT's list of options gives both)") from None
    return problem


def _message(info: dict, callbacks: _Callbacks, options: IPOPTOptions) -> str:
    """IPOPT's message, or why the solve stopped it; unless solved, with where it ended."""
    message = info["status_msg"].decode() if isinstance(info["status_msg"], bytes) else str(info["status_msg"])
    if callbacks.stalled:
        message = (f"settled: cost within {SETTLED_COST_REL:g} and constraint violation below {SETTLED_INF_PR:g} "
                   f"over {SETTLED_WINDOW} iterations")
    elif callbacks.timed_out:
        message = (f"not solved: stopped by the wall-time cap of {options.max_wall_s:g} s (no time for another "
                   "iteration)")
    elif callbacks.slow:
        message = (f"not solved: converging only linearly (dual infeasibility shrinking by less than {SLOW_RATE:g} "
                   f"per iteration over {SLOW_WINDOW} iterations)")
    if not IPOPTStatus(int(info["status"])).solved and not callbacks.stalled and callbacks.history:
        message += (f" (after {len(callbacks.history) - 1} iterations, constraint violation "
                    f"{callbacks.history[-1].inf_pr:.2e})")
    return message


def solve_nlp(transcription: Transcription, z0: np.ndarray, options: IPOPTOptions = IPOPTOptions(hessian="cost"),
          on_iteration: Callable[[IterationRecord], None] | None = None, warm: WarmStart | None = None,
          started: float | None = None, stop_when_slow: bool = False) -> SolveResult:
    """Runs IPOPT from z0 (and warm's multipliers), for at most options.max_iterations and
    until options.max_wall_s after `started` (a time.perf_counter() reading, default now):
    after every iteration it stops if one more as long as the last would end past that cap.
    Ctrl-C (SIGINT) stops it cleanly after the current iteration and the result says so
    (User_Requested_Stop, `interrupted`). options.hessian: "cost" (the cost's exact Hessian)
    or "lbfgs" ("auto" is chosen per solve, by optimizer.ocp_solver); stop_when_slow: stop as
    `slow` on linear convergence (see SLOW_RATE)."""
    if options.hessian not in HESSIANS:
        raise ValueError(f"hessian must be one of {HESSIANS}, not {options.hessian!r}")
    if options.hessian == "cost" and transcription.ocp.cost.curvature is None:
        raise ValueError("hessian 'cost' needs the cost's curvature (IntegralCost.curvature); use 'lbfgs'")
    callbacks = _Callbacks(transcription, on_iteration,
                           (time.perf_counter() if started is None else started) + options.max_wall_s, stop_when_slow)
    problem = _problem(transcription, callbacks, options, warm)
    t0 = time.perf_counter()
    multipliers = {}
    if warm is not None:
        multipliers = dict(lagrange=warm.multipliers_g, zl=warm.multipliers_lower, zu=warm.multipliers_upper)

    def stop(signum, frame):
        callbacks.interrupted = True

    main = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGINT, stop) if main else None
    try:
        z, info = problem.solve(z0, **multipliers)
    finally:
        if main:
            signal.signal(signal.SIGINT, previous)
    history = callbacks.history
    return SolveResult(z=z, status=IPOPTStatus(int(info["status"])), status_message=_message(info, callbacks, options),
                       stalled=callbacks.stalled, timed_out=callbacks.timed_out, slow=callbacks.slow,
                       hessian=options.hessian, callbacks_s=callbacks.callbacks_s,
                       iterations=len(history) - 1 if history else 0, wall_s=time.perf_counter() - t0,
                       multipliers_g=np.asarray(info["mult_g"]), multipliers_lower=np.asarray(info["mult_x_L"]),
                       multipliers_upper=np.asarray(info["mult_x_U"]), history=history)
