"""The shooting NLP's point to and from a Plan: the plan at a solution (node times,
states, controls and, with IPOPT's result, its NLP point and multipliers on a time axis),
and the initial point and warm start from a plan."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from towcable.optimizer.duals import DualMapping, at_fractions
from towcable.optimizer.layout import Layout
from towcable.optimizer.plan import NLPPoint, PhasePlan, Plan
from towcable.optimizer.ocp import OCP
from towcable.optimizer.warm_start import WarmStart

if TYPE_CHECKING:
    from towcable.optimizer.nlp import SolveResult


class PlanIO:
    """Plans to and from the NLP of an OCP on a layout, with `steps` RK4 steps per interval
    and `constraints` rows."""

    def __init__(self, ocp: OCP, layout: Layout, duals: DualMapping, constraints: int, steps: int):
        self.ocp = ocp
        self.layout = layout
        self.duals = duals
        self.constraints = constraints
        self.steps = steps

    def plan(self, z: np.ndarray, solution: SolveResult | None = None) -> Plan:
        """The plan at z: per phase node times (s), node states and control values; with
        IPOPT's result, also its NLP point (for an exact warm start) and its multipliers
        as functions of time (for a warm start on another mesh or from a later time)."""
        layout = self.layout
        phases, t = [], 0.0
        for p in range(layout.phases):
            duration = z[layout.duration_column(p)]
            times = t + duration * layout.node_fractions[p]
            states = np.array([z[layout.node_columns(node)] for node in layout.phase_nodes(p)])
            u = z[layout.phase_control_slice(p)].reshape(layout.control_values[p], layout.controls)
            duals = self.duals.phase_duals(p, times, solution) if solution is not None else None
            phases.append(PhasePlan(times, states, u[:, 0].copy() if layout.controls == 1 else u.copy(), duals))
            t += duration
        point = None
        if solution is not None:
            point = NLPPoint(solution.z.copy(), solution.multipliers_g, solution.multipliers_lower,
                             solution.multipliers_upper, layout.size, self.constraints, solution.hessian)
        return Plan(tuple(phases), layout.control_kind, point, tuple(self.ocp.controls), self.steps)

    def _same_nlp(self, plan: Plan) -> bool:
        """Whether the plan's NLP point solved an NLP of this shape, mesh and constraints."""
        layout, point = self.layout, plan.point
        return point is not None \
            and (point.n, point.m, plan.intervals, plan.control_kind) == (layout.size, self.constraints,
                                                                          layout.intervals, layout.control_kind) \
            and self.duals.fits(plan) and all(ph.on_mesh(tau) for ph, tau in zip(plan.phases, layout.node_fractions))

    def _check_shape(self, plan: Plan) -> None:
        """Refuses a plan of other phases, states or controls than this problem's."""
        layout = self.layout
        controls = 1 if plan.phases[0].u.ndim == 1 else plan.phases[0].u.shape[1]
        other_controls = plan.controls and tuple(plan.controls) != tuple(self.ocp.controls)
        if len(plan.phases) != layout.phases or plan.phases[0].x.shape[1] != layout.states \
                or controls != layout.controls or other_controls:
            raise ValueError("the plan has other phases, states or controls than this problem: "
                             "cannot warm-start from it")

    def point_from(self, plan: Plan) -> tuple[np.ndarray, WarmStart | None]:
        """Initial point from a plan: exactly, with its multipliers, when it solved an NLP of
        this shape and mesh; otherwise its states, controls and durations interpolated onto this
        mesh, with its multipliers where it has them (a solved plan, or the rest of one)."""
        if self._same_nlp(plan):
            return plan.point.z.copy(), WarmStart.of(plan.point)
        self._check_shape(plan)
        layout = self.layout
        z = np.zeros(layout.size)
        for p, ph in enumerate(plan.phases):
            plan_tau = (ph.t - ph.t[0]) / (ph.t[-1] - ph.t[0])
            z[layout.state_columns(layout.phase_nodes(p))] = at_fractions(ph.x, layout.node_fractions[p], plan_tau)
            u = ph.control(ph.t[0] + layout.control_fractions(p) * ph.duration, plan.control_kind)
            z[layout.phase_control_slice(p)] = np.ravel(u)
            z[layout.duration_column(p)] = ph.duration
        z[layout.node_columns(0)] = self.ocp.x_initial
        return z, self.duals.warm_start(plan) if self.duals.fits(plan) else None
