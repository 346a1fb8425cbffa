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

from towcable.optimizer.problem import HESSIANS
from towcable.optimizer.transcription import Transcription


@dataclass
class IterationRecord:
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
    stage: str = ""  # which IPOPT run of a solve this iteration belongs to (optimizer.solve.SolveStage)


@dataclass
class SolveResult:
    z: np.ndarray
    status: int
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
        return self.status in (0, 1) or self.stalled  # solved, acceptable, or settled

    @property
    def interrupted(self) -> bool:
        return self.status == 5 and not (self.stalled or self.timed_out or self.slow)  # user requested stop

    @property
    def capped(self) -> bool:
        """Ended by the iteration or wall-time cap, or by the user."""
        return self.interrupted or self.timed_out or self.status == IPOPT_ITERATION_CAP


IPOPT_ITERATION_CAP = -1  # IPOPT's status Maximum_Iterations_Exceeded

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
    def __init__(self, tr: Transcription, on_iteration: Callable[[IterationRecord], None] | None,
                 deadline: float, stop_when_slow: bool = False):
        self.tr = tr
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
        return self.tr.objective(z)

    @_timed
    def gradient(self, z):
        return self.tr.gradient(z)

    @_timed
    def constraints(self, z):
        self.tr.evaluate(z, derivatives=self.trial_with_jacobian)
        self.trial_with_jacobian = False  # a second trial point in a line search: its values only
        return self.tr.g

    @_timed
    def jacobian(self, z):
        self.tr.evaluate(z)
        return self.tr.jac

    def jacobianstructure(self):
        return self.tr.rows, self.tr.cols

    def hessianstructure(self):
        return self.tr.hessian_structure()

    @_timed
    def hessian(self, z, lagrange, obj_factor):
        return obj_factor * self.tr.cost_hessian(z)

    def intermediate(self, alg_mod, iter_count, obj_value, inf_pr, inf_du, mu, d_norm, regularization_size,
                     alpha_du, alpha_pr, ls_trials):
        rec = IterationRecord(int(iter_count), float(obj_value), float(inf_pr), float(inf_du), float(mu),
                              float(d_norm), float(regularization_size), float(alpha_du), float(alpha_pr),
                              int(ls_trials), alg_mod == 1, time.perf_counter() - self.t0)
        self.history.append(rec)
        self.trial_with_jacobian = rec.ls_trials == FULL_STEP_TRIALS and not rec.restoration
        if self.on_iteration:
            self.on_iteration(rec)
        if self._settled():
            self.stalled = True
        elif self.stop_when_slow and converging_linearly(self.history):
            self.slow = True
        now = time.perf_counter()
        if now + (now - self.last_iteration_at) > self.deadline:  # another iteration as long would pass it
            self.timed_out = True
        self.last_iteration_at = now
        return not (self.interrupted or self.stalled or self.timed_out or self.slow)


def solve(tr: Transcription, z0: np.ndarray, tolerance: float = 1e-7, max_iterations: int = 300,
          lbfgs_history: int = 6, on_iteration: Callable[[IterationRecord], None] | None = None,
          print_level: int = 0, warm: dict | None = None, max_wall_s: float = float("inf"),
          started: float | None = None, hessian: str = "cost", stop_when_slow: bool = False,
          constraint_tolerance: float = 1e-4, extra_options: tuple = ()) -> SolveResult:
    """Runs IPOPT from z0, for at most max_iterations and until max_wall_s after `started`
    (a time.perf_counter() reading, default now): after every iteration it stops if one
    more as long as the last would end past that cap.
    Ctrl-C (SIGINT) stops it cleanly after the current iteration and the result says so
    (status 5, `interrupted`). hessian: "cost" (the cost's exact Hessian) or "lbfgs";
    stop_when_slow: stop as `slow` on linear convergence (see SLOW_RATE); constraint_tolerance:
    the largest constraint violation of a solution (IPOPT's constr_viol_tol, unscaled);
    extra_options: (name, value) pairs of further IPOPT options, set last."""
    if hessian not in HESSIANS:
        raise ValueError(f"hessian must be one of {HESSIANS}, not {hessian!r}")
    if hessian == "cost" and tr.ocp.cost.curvature is None:
        raise ValueError("hessian 'cost' needs the cost's curvature (IntegralCost.curvature); use 'lbfgs'")
    lb, ub, cl, cu = tr.bounds()
    cb = _Callbacks(tr, on_iteration, (time.perf_counter() if started is None else started) + max_wall_s,
                    stop_when_slow)
    nlp = cyipopt.Problem(n=tr.n, m=tr.m, problem_obj=cb, lb=lb, ub=ub, cl=cl, cu=cu)
    xs, gs = tr.scaling()
    nlp.set_problem_scaling(obj_scaling=1.0, x_scaling=xs, g_scaling=gs)
    nlp.add_option("nlp_scaling_method", "user-scaling")
    if hessian == "cost":
        nlp.add_option("hessian_approximation", "exact")
        nlp.add_option("recalc_y", "yes")
        nlp.add_option("recalc_y_feas_tol", LSQ_MULTIPLIERS_INF_PR)
    else:
        nlp.add_option("hessian_approximation", "limited-memory")
        nlp.add_option("limited_memory_max_history", lbfgs_history)
    nlp.add_option("tol", tolerance)
    nlp.add_option("constr_viol_tol", constraint_tolerance)
    nlp.add_option("max_iter", max_iterations)
    nlp.add_option("print_level", print_level)
    nlp.add_option("sb", "yes")  # without IPOPT's banner: the API prints nothing
    nlp.add_option("mu_strategy", "adaptive")
    # MUMPS's approximate minimum fill ordering of the KKT matrix: less of IPOPT's own time
    # per iteration than MUMPS's automatic choice, the more so with more links, at the same
    # iteration counts and J (AMD and QAMD are as fast or faster, but lead a marginal case
    # astray). Figures: docs/benchmarks.md, "Optimiser settings".
    nlp.add_option("mumps_pivot_order", MUMPS_ORDERING)
    # The search direction without IPOPT's check of its residuals: MUMPS solves these KKT
    # systems well enough (the same J and about the same iterations), and each iteration
    # takes less of IPOPT's own time. Figures: docs/benchmarks.md, "Optimiser settings".
    nlp.add_option("fast_step_computation", "yes")
    # The limited-memory Hessian converges linearly, and near a degenerate optimum can leave
    # the dual infeasibility stalled for hundreds of iterations: accept after
    # ACCEPTABLE_ITERATIONS iterations that are feasible to 1e-8, optimal to 1e-3 and no
    # longer change the cost (relative 1e-8). The plan is still checked by an independent
    # re-simulation.
    nlp.add_option("acceptable_tol", 1e-3)
    nlp.add_option("acceptable_iter", ACCEPTABLE_ITERATIONS)
    nlp.add_option("acceptable_constr_viol_tol", 1e-8)
    nlp.add_option("acceptable_obj_change_tol", 1e-8)
    if warm:
        nlp.add_option("warm_start_init_point", "yes")
        nlp.add_option("warm_start_bound_push", 1e-9)
        nlp.add_option("warm_start_mult_bound_push", 1e-9)
        nlp.add_option("mu_init", 1e-6)
    for name, value in extra_options:
        try:
            nlp.add_option(name, value)
        except TypeError:
            raise ValueError(f"IPOPT refused the option {name} = {value!r}: not one of its options, or a value of "
                             "another type or outside its range (IPOPT's list of options gives both)") from None
    t0 = time.perf_counter()
    kwargs = {}
    if warm:
        kwargs = dict(lagrange=warm["lambda"], zl=warm["zl"], zu=warm["zu"])
    def stop(signum, frame):
        cb.interrupted = True

    main = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGINT, stop) if main else None
    try:
        z, info = nlp.solve(z0, **kwargs)
    finally:
        if main:
            signal.signal(signal.SIGINT, previous)
    message = info["status_msg"].decode() if isinstance(info["status_msg"], bytes) else str(info["status_msg"])
    if cb.stalled:
        message = (f"settled: cost within {SETTLED_COST_REL:g} and constraint violation below {SETTLED_INF_PR:g} "
                   f"over {SETTLED_WINDOW} iterations")
    elif cb.timed_out:
        message = f"not solved: stopped by the wall-time cap of {max_wall_s:g} s (no time for another iteration)"
    elif cb.slow:
        message = (f"not solved: converging only linearly (dual infeasibility shrinking by less than {SLOW_RATE:g} "
                   f"per iteration over {SLOW_WINDOW} iterations)")
    if int(info["status"]) not in (0, 1) and not cb.stalled and cb.history:
        message += f" (after {len(cb.history) - 1} iterations, constraint violation {cb.history[-1].inf_pr:.2e})"
    return SolveResult(z=z, status=int(info["status"]), status_message=message, stalled=cb.stalled,
                       timed_out=cb.timed_out, slow=cb.slow, hessian=hessian, callbacks_s=cb.callbacks_s,
                       iterations=len(cb.history) - 1 if cb.history else 0, wall_s=time.perf_counter() - t0,
                       multipliers_g=np.asarray(info["mult_g"]), multipliers_lower=np.asarray(info["mult_x_L"]),
                       multipliers_upper=np.asarray(info["mult_x_U"]), history=cb.history)
