"""A plan flown by the FMU on its own, as any FMI importer would: the reel-acceleration
table through fmpy's CVode (Model Exchange) or through the FMU's own Co-Simulation
interface, the scenario's targets as the FMU's parameters, so that the FMU captures each
payload itself at its state event (the paper's or the impulsive capture, as the pickup
says) with no phases of the planner."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from towcable.base.columns import from_columns, to_columns
from towcable.fmu_build import build_fmu
from towcable.model import VariableTable
from towcable.optimizer.plan import Plan
from towcable.problem.pickup import check_plan_fits
from towcable.problem.scenario import Scenario, ScenarioError
from towcable.planning.simulate import co_simulate, simulate
from towcable.planning.verify import MISS_LIMIT_M

CAPTURE_RADIUS_M = MISS_LIMIT_M  # a tip this close to a target has it, as the verifier counts a hit
TIP_COLUMNS = ("time", "x_tip", "h_tip")  # what tip_gap compares
AFTER_END_S = 0.1  # flown past the plan's end (its control held) so the last target's closest approach is passed


def target_parameters(scenario: Scenario, capture_radius: float = CAPTURE_RADIUS_M) -> dict:
    """The FMU parameters that make it capture the scenario's pickups itself, in order."""
    most = len(VariableTable(1).array("target_x"))
    if len(scenario.pickup) > most:
        raise ScenarioError(f"pickup: {len(scenario.pickup)} pickups, but the FMU captures at most {most} itself")
    values: dict = {"target_n": len(scenario.pickup), "capture_radius": capture_radius}
    for i, p in enumerate(scenario.pickup, start=1):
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


INTERFACES = ("ModelExchange", "CoSimulation")


def fly_standalone(scenario: Scenario, plan: Plan, fmu_path=None, rtol: float = 1e-10,
                   output_interval: float = 0.02, interface: str = "ModelExchange",
                   input_derivatives: bool = True) -> StandaloneFlight:
    """Flies the plan's reel table from its initial state on the FMU alone: through
    CVode at tolerance rtol, recorded every output_interval (s), or as CoSimulation with
    that communication step, the FMU's solver at rtol, the reel table's slope given as
    the input derivative unless input_derivatives is False."""
    if interface not in INTERFACES:
        raise ValueError(f"interface = {interface!r}: must be one of {', '.join(INTERFACES)}")
    if not (np.isfinite(output_interval) and output_interval > 0):
        raise ValueError(f"output_interval = {float(output_interval)!r}: must be a positive number of seconds")
    t, u = reel_table(plan)
    x0 = plan.phases[0].x[0]
    check_plan_fits(scenario, plan)
    table = VariableTable(scenario.cable.n_links)
    start = {**scenario.fmu_parameters(), **target_parameters(scenario), "start_at_equilibrium": False,
             **dict(zip(table.state_names, map(float, x0)))}
    fmu, stop, extra = fmu_path or build_fmu(scenario.cable.n_links), float(t[-1]) + AFTER_END_S, ("captured",
                                                                                                   "m_captured")
    if interface == "CoSimulation":
        result = co_simulate(fmu, scenario.cable.n_links, start, t, u, stop, step_s=output_interval,
                             input_derivatives=input_derivatives, rtol=rtol, extra_outputs=extra)
    else:
        result = simulate(fmu, scenario.cable.n_links, start, t, u, stop, output_interval=output_interval, rtol=rtol,
                          extra_outputs=extra)
    captured = result["captured"]
    times = tuple(float(result["time"][np.argmax(captured > k)]) if np.any(captured > k) else None
                  for k in range(len(scenario.pickup)))
    closest = tuple(float(np.min(np.hypot(result["x_tip"] - p.x, result["h_tip"] - p.h))) for p in scenario.pickup)
    return StandaloneFlight(result, times, closest)


def tip_gap(flight: np.ndarray, reference: np.ndarray, before: float = np.inf) -> float:
    """Largest distance (m) between the tips of a flight and a reference trajectory at the
    flight's times up to `before` and the reference's end, the reference interpolated; the
    event rows of both (a time repeated, before and after the event) count once."""
    def steps(series, which: str):
        names = getattr(getattr(series, "dtype", None), "names", None) or ()
        missing = [f for f in TIP_COLUMNS if f not in names]
        if missing:
            raise ValueError(f"tip_gap: the {which} has no column {', '.join(missing)} (a trajectory with the "
                             f"columns {', '.join(TIP_COLUMNS)} is needed)")
        if len(series) == 0:
            raise ValueError(f"tip_gap: the {which} has no rows")
        return series[np.concatenate([np.diff(series["time"]) > 0, [True]])]

    a, b = steps(flight, "flight"), steps(reference, "reference")
    a = a[a["time"] <= min(before, b["time"][-1])]
    if len(a) == 0:
        raise ValueError(f"tip_gap: the flight has no row at or before {min(before, b['time'][-1]):g} s "
                         "(before, or the reference's end)")
    return float(np.max(np.hypot(a["x_tip"] - np.interp(a["time"], b["time"], b["x_tip"]),
                                 a["h_tip"] - np.interp(a["time"], b["time"], b["h_tip"]))))
