"""A plan flown by the FMU on its own, as any FMI importer would: the reel-acceleration
table through fmpy's CVode, the scenario's targets as the FMU's parameters, so that the
FMU captures each payload itself at its state event (the paper's or the impulsive
capture, as the pickup says) with no phases of the planner."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from towcable.columns import from_columns, to_columns
from towcable.fmu_build import build_fmu
from towcable.model import VariableTable
from towcable.optimizer.plan import Plan
from towcable.problem import check_plan_fits
from towcable.scenario import Scenario, ScenarioError
from towcable.simulate import simulate
from towcable.verify import MISS_LIMIT_M

CAPTURE_RADIUS_M = MISS_LIMIT_M  # a tip this close to a target has it, as the verifier counts a hit
AFTER_END_S = 0.1  # flown past the plan's end (its control held) so the last target's closest approach is passed


def target_parameters(s: Scenario, capture_radius: float = CAPTURE_RADIUS_M) -> dict:
    """The FMU parameters that make it capture the scenario's pickups itself, in order."""
    most = len(VariableTable(1).array("target_x"))
    if len(s.pickup) > most:
        raise ScenarioError(f"pickup: {len(s.pickup)} pickups, but the FMU captures at most {most} itself")
    values: dict = {"target_n": len(s.pickup), "capture_radius": capture_radius}
    for i, p in enumerate(s.pickup, start=1):
        values.update({f"target_x[{i}]": p.x, f"target_h[{i}]": p.h, f"target_m[{i}]": p.payload_mass,
                       f"target_impulsive[{i}]": p.capture == "impulsive"})
    return values


def reel_table(plan: Plan) -> tuple[np.ndarray, np.ndarray]:
    """The plan's u_reel(t) as (time s, m/s^2) points, linear in between: a constant
    control as steps (each time twice where it jumps)."""
    t, u = [], []
    for ph in plan.phases:
        if plan.control_kind == "linear":
            t.append(ph.t)
            u.append(ph.u)
        else:
            t.append(np.repeat(ph.t, 2)[1:-1])
            u.append(np.repeat(ph.u, 2))
    return np.concatenate(t), np.concatenate(u)


@dataclass(frozen=True)
class StandaloneFlight:
    """What the FMU did on its own: its trajectory (fmpy's result, with the rows just
    before and after every event, each closest approach to the next target among them)
    and, per target, the time it was captured (None: never) and the closest approach
    among the recorded rows."""

    trajectory: np.ndarray
    capture_time_s: tuple[float | None, ...]
    closest_approach_m: tuple[float, ...]

    @property
    def all_captured(self) -> bool:
        return all(t is not None for t in self.capture_time_s)

    def to_dict(self) -> dict:
        return {"trajectory": to_columns(self.trajectory), "capture_time_s": list(self.capture_time_s),
                "closest_approach_m": list(self.closest_approach_m)}

    @classmethod
    def from_dict(cls, d: dict) -> "StandaloneFlight":
        return cls(from_columns(d["trajectory"]), tuple(d["capture_time_s"]), tuple(d["closest_approach_m"]))


def fly_standalone(s: Scenario, plan: Plan, fmu_path=None, rtol: float = 1e-10,
                   output_interval: float = 0.02) -> StandaloneFlight:
    """Flies the plan's reel table from its initial state on the FMU alone."""
    t, u = reel_table(plan)
    x0 = plan.phases[0].x[0]
    check_plan_fits(s, plan)
    table = VariableTable(s.cable.n_links)
    start = {**s.fmu_parameters(), **target_parameters(s), "start_at_equilibrium": False,
             **dict(zip(table.state_names, map(float, x0)))}
    result = simulate(fmu_path or build_fmu(s.cable.n_links), s.cable.n_links, start, t, u, float(t[-1]) + AFTER_END_S,
                      output_interval=output_interval, rtol=rtol, extra_outputs=("captured", "m_captured"))
    captured = result["captured"]
    times = tuple(float(result["time"][np.argmax(captured > k)]) if np.any(captured > k) else None
                  for k in range(len(s.pickup)))
    closest = tuple(float(np.min(np.hypot(result["x_tip"] - p.x, result["h_tip"] - p.h))) for p in s.pickup)
    return StandaloneFlight(result, times, closest)
