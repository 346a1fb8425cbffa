"""Mesh refinement: the control mesh's discretisation error of J estimated by a re-solve
on the mesh with every interval halved, and the mesh split where the control needs it
until that estimate meets a tolerance.

Each pass solves on a mesh M and, warm from it, on M halved. Wherever J converges at least
at first order in the interval length, J_M's error is at most ERROR_FACTOR times the
relative change of J between the two: that is the estimate, and the pass returns M's
solution when it meets the tolerance. The halved mesh only measures, so it is solved just
tightly enough for its J (ESTIMATE_SHARE), with half M's RK4 steps per interval (M's step
length, rounded up to whole steps). Where the estimate
exceeds the tolerance, the next M splits the intervals of the old one that need it most (an
indicator of at least SPLIT_SHARE of its largest value): where the two solutions' controls
differ, and where the finer control bends (the jump of its slope, or of its value for a
constant control, over its nodes), which finds a kink of the optimal control, e.g. where a
bound becomes active, that both solutions put at the same node. Every solve starts primal
and dual from the previous one. A first solve that fails is retried on its mesh halved:
the control space may be too coarse for the problem."""

from __future__ import annotations

import dataclasses
import math
import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from towcable.optimizer.ipopt_options import IPOPTOptions
from towcable.optimizer.nlp import IterationRecord
from towcable.optimizer.plan import Plan
from towcable.optimizer.ocp import OCP, Discretisation
from towcable.optimizer.ocp_solver import OCPResult, SolveStage, solve_ocp

SPLIT_SHARE = 0.25  # intervals whose indicator is at least this share of its largest value are split
ERROR_FACTOR = 2.0  # J_M - J* = C h^p gives |J_M - J*| = |J_M - J_M/2| / (1 - 2^-p) <= 2 |J_M - J_M/2| for p >= 1
ESTIMATE_SHARE = 0.1  # the halved mesh's IPOPT tolerance as a share of the mesh tolerance (the solve's, if looser)
ESTIMATE_CONSTRAINT_TOLERANCE = 1e-8  # its constraint violation at most, so its J is that of a feasible plan


@dataclass(frozen=True)
class MeshOptions:
    tolerance: float = 1e-3  # on the relative error estimate of J
    max_intervals_per_phase: int = 160
    max_passes: int = 8

    def __post_init__(self):
        if not 0.0 < self.tolerance < 1.0:
            raise ValueError(f"tolerance = {float(self.tolerance)!r}: allowed (0, 1), a relative error of J")
        if self.max_intervals_per_phase < 2 or self.max_passes < 1:
            raise ValueError(f"max_intervals_per_phase = {self.max_intervals_per_phase}, max_passes = "
                             f"{self.max_passes}: allowed at least 2 and at least 1")


@dataclass(frozen=True)
class MeshPass:
    intervals: tuple[int, ...]  # of the coarse mesh of the pass
    J: float  # on the coarse mesh
    J_fine: float  # on the coarse mesh halved
    error_rel: float  # ERROR_FACTOR |J - J_fine| / |J_fine|: the estimate of J's relative error
    iterations: int  # IPOPT's, both solves
    wall_s: float


@dataclass
class MeshResult:
    """The solve on the final mesh, its error estimate and the passes."""

    result: OCPResult
    disc: Discretisation  # the mesh of `result`
    error_rel: float  # relative discretisation error estimate of result.J (nan: not estimated)
    converged: bool  # the estimate met the tolerance
    reason: str  # why the refinement stopped
    passes: list[MeshPass] = field(default_factory=list)
    iterations: int = 0  # IPOPT's, over every solve
    retried_finer: bool = False  # the first solve failed and was retried on its mesh halved
    interrupted: bool = False  # the user stopped a later solve; `result` is the last converged one
    stages: tuple[SolveStage, ...] = ()  # every IPOPT run of every solve, in order


def split(disc: Discretisation, marks: list[np.ndarray]) -> Discretisation:
    """The mesh with the marked intervals of each phase (bool per interval) halved."""
    mesh = []
    for p, mark in enumerate(marks):
        fractions = disc.fractions(p)
        mesh.append(tuple(float(v) for k, fraction in enumerate(fractions)
                          for v in ((fraction / 2, fraction / 2) if mark[k] else (fraction,))))
    return dataclasses.replace(disc, intervals=tuple(len(m) for m in mesh), mesh=tuple(mesh))


def halve(disc: Discretisation) -> Discretisation:
    """The mesh with every interval halved."""
    return split(disc, [np.ones(n, dtype=bool) for n in disc.intervals])


def control_difference(coarse: Plan, fine: Plan) -> list[np.ndarray]:
    """Per phase and coarse interval, the largest difference between the two plans'
    controls at the fine plan's nodes and interval midpoints inside it."""
    out = []
    for cp, fp in zip(coarse.phases, fine.phases):
        tau_c = (cp.t - cp.t[0]) / cp.duration
        t_f = np.concatenate([fp.t, 0.5 * (fp.t[:-1] + fp.t[1:])])
        tau_f = (t_f - fp.t[0]) / fp.duration
        diff = np.abs(fp.control(t_f, fine.control_kind) - cp.control(cp.t[0] + tau_f * cp.duration,
                                                                       coarse.control_kind))
        diff = diff.reshape(len(t_f), -1).max(axis=1)
        k = np.clip(np.searchsorted(tau_c, tau_f, side="right") - 1, 0, len(tau_c) - 2)
        worst = np.zeros(len(tau_c) - 1)
        np.maximum.at(worst, k, diff)
        out.append(worst)
    return out


def control_kinks(coarse: Plan, fine: Plan) -> list[np.ndarray]:
    """Per phase and coarse interval, the largest bend of the fine plan's control at its
    nodes inside it (or at its ends): the jump of the slope times the nodes' mean spacing
    for a linear control, the jump of the value for a constant one (in the control's units)."""
    out = []
    for cp, fp in zip(coarse.phases, fine.phases):
        u = fp.u.reshape(len(fp.u), -1)
        h = np.diff(fp.t)
        if fine.control_kind == "linear":
            slopes = np.diff(u, axis=0) / h[:, None]
            bend = np.abs(np.diff(slopes, axis=0)).max(axis=1) * 0.5 * (h[:-1] + h[1:])
        else:
            bend = np.abs(np.diff(u, axis=0)).max(axis=1)
        nodes = fp.t[1:-1]
        k = np.clip(np.searchsorted(cp.t, nodes, side="right") - 1, 0, len(cp.t) - 2)
        worst = np.zeros(len(cp.t) - 1)
        np.maximum.at(worst, k, bend)
        on_node = np.isclose(nodes, cp.t[k], rtol=0.0, atol=1e-9 * cp.duration)  # also the interval before
        np.maximum.at(worst, np.clip(k[on_node] - 1, 0, None), bend[on_node])
        out.append(worst)
    return out


def split_marks(coarse: Plan, fine: Plan) -> list[np.ndarray]:
    """The coarse intervals to split: those where the controls differ or the finer one
    bends by at least SPLIT_SHARE of the largest such value."""
    indicators = []
    for measure in (control_difference(coarse, fine), control_kinks(coarse, fine)):
        largest = max(float(m.max()) for m in measure)
        indicators.append([m / largest if largest > 0.0 else np.zeros_like(m) for m in measure])
    return [np.maximum(a, b) >= SPLIT_SHARE for a, b in zip(*indicators)]


def refine(ocp: OCP, disc: Discretisation, options: IPOPTOptions = IPOPTOptions(),
           mesh: MeshOptions = MeshOptions(), start: Plan | None = None,
           on_pass: Callable[[MeshPass], None] | None = None,
           on_iteration: Callable[[IterationRecord], None] | None = None,
           on_converged: Callable[[OCPResult], None] | None = None, stage: str = "") -> MeshResult:
    """Solves on disc, then refines it until the error estimate of J meets mesh.tolerance,
    a halved mesh would exceed mesh.max_intervals_per_phase, mesh.max_passes are done or
    options.max_wall_s has passed (over all the solves). A first solve that fails is
    retried once from `start` on disc halved: a control space too coarse for the problem.
    on_converged: called with each converged solve of a mesh before its estimate, the
    answer unless the estimate refines the mesh (e.g. to start work on it meanwhile).
    stage: what the refinement is for, the start of its stages' names."""
    for name, callback in (("on_pass", on_pass), ("on_iteration", on_iteration), ("on_converged", on_converged)):
        if callback is not None and not callable(callback):
            raise TypeError(f"refine: {name} must be a function or None, got {type(callback).__name__}")
    t0 = time.perf_counter()
    iterations = 0
    stages: list[SolveStage] = []

    def solve(mesh_disc: Discretisation, plan: Plan | None, ipopt: IPOPTOptions = options,
              purpose: str = "solve") -> OCPResult:
        nonlocal iterations
        left = dataclasses.replace(ipopt, max_iterations=max(1, options.max_iterations - iterations))
        out = solve_ocp(ocp, mesh_disc, left, start=plan, on_iteration=on_iteration, started=t0,
                        stage=f"{stage + ', ' if stage else ''}{purpose}")
        iterations += out.ipopt.iterations
        stages.extend(out.stages)
        return out

    measuring = dataclasses.replace(options, tolerance=max(options.tolerance, ESTIMATE_SHARE * mesh.tolerance),
                                    constraint_tolerance=ESTIMATE_CONSTRAINT_TOLERANCE)

    def estimate(coarse: OCPResult, mesh_disc: Discretisation) -> OCPResult:
        """The solve on mesh_disc halved, with half M's RK4 steps per interval, tight enough for its J."""
        steps = max(1, math.ceil(coarse.steps_per_interval / 2))
        return solve(dataclasses.replace(halve(mesh_disc), steps_per_interval=steps), coarse.plan, measuring,
                     "estimate on the mesh halved")

    def fits(mesh_disc: Discretisation) -> bool:
        return max(mesh_disc.intervals) <= mesh.max_intervals_per_phase

    def done(result: OCPResult, mesh_disc: Discretisation, error: float, converged: bool, reason: str,
             interrupted: bool = False) -> MeshResult:
        return MeshResult(result, mesh_disc, error, converged, reason, passes, iterations, retried, interrupted,
                          tuple(stages))

    passes: list[MeshPass] = []
    best: tuple[OCPResult, Discretisation, float] | None = None  # the last converged result, its mesh, estimate

    def stop(failed: OCPResult, mesh_disc: Discretisation) -> MeshResult:
        """After a failed solve: the last converged result if there is one, else the failed one."""
        if best is None:
            return done(failed, mesh_disc, math.nan, False, f"a solve did not converge: {failed.ipopt.status_message}")
        why = ("the user stopped it" if failed.ipopt.interrupted else "a cap ended it" if failed.ipopt.capped
               else "it did not converge")
        return done(*best, False, f"a later solve stopped ({why}: {failed.ipopt.status_message}); the last "
                                  "converged solution stands", interrupted=failed.ipopt.interrupted)

    coarse = solve(disc, start)
    retried = not coarse.ipopt.converged and not coarse.ipopt.capped and fits(halve(disc))
    if retried:
        disc = halve(disc)
        coarse = solve(disc, start, purpose="retry on the mesh halved")
    while True:
        if not coarse.ipopt.converged:
            return stop(coarse, disc)
        best = (coarse, disc, math.nan)
        if on_converged:
            on_converged(coarse)
        if not fits(halve(disc)):
            return done(*best, False, f"not estimated: the mesh halved would exceed {mesh.max_intervals_per_phase} "
                                      f"intervals per phase")
        before = iterations
        fine = estimate(coarse, disc)
        if not fine.ipopt.converged:
            return stop(fine, halve(disc))
        error = ERROR_FACTOR * abs(coarse.J - fine.J) / max(abs(fine.J), 1e-300)
        best = (coarse, disc, error)
        passes.append(MeshPass(disc.intervals, coarse.J, fine.J, error,
                               coarse.ipopt.iterations + iterations - before, time.perf_counter() - t0))
        if on_pass:
            on_pass(passes[-1])
        if error <= mesh.tolerance:
            return done(*best, True, "the error estimate meets the tolerance")
        finer = split(disc, split_marks(coarse.plan, fine.plan))
        if len(passes) >= mesh.max_passes or not fits(halve(finer)):
            return done(*best, False, f"the estimate is above the tolerance after {len(passes)} passes, at most "
                                      f"{mesh.max_passes} passes or {mesh.max_intervals_per_phase} intervals per phase")
        disc = finer
        coarse = solve(disc, fine.plan, purpose="solve on the refined mesh")
