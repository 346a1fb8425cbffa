"""Independent check of a plan: re-simulate its control with an adaptive integrator at
tight tolerance (Dormand-Prince 5(4) in compiled code, stepping to every control node),
phase by phase with the payload captured between phases (towcable.problem.capture), and measure
the miss at each target, the clearance over the terrain along the whole path, what each
capture carries and whether the scenario's limits on them and on every link's tension hold
(a cable carries no compression; its breaking load bounds the peak)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from towcable.problem.capture import Capture, capture_at
from towcable.problem.pickup import held_inputs
from towcable.fmi import FMUError
from towcable.fmi.integrator import ControlTable, integrate
from towcable.fmi.outputs import outputs_along
from towcable.model.model_fmu import ModelFMU
from towcable.optimizer.plan import Plan
from towcable.planning.cable_model import open_model
from towcable.problem.scenario import Scenario
from towcable.problem.terrain import ground_under_tip

SAMPLE_S = 0.02  # the trajectory's output interval
MISS_LIMIT_M = 0.1
CLEARANCE_SLACK_M = 0.01
LIMIT_SLACK = 1e-3  # relative, on the tension and capture limits
RTOL = 1e-10  # relative tolerance; the absolute one is RTOL times each state's nominal value


@dataclass(frozen=True)
class Verification:
    """What the re-simulation found; trajectory is None when it could not be run."""

    trajectory: np.ndarray | None
    miss_m: list = field(default_factory=list)  # per target, m
    min_clearance_m: float = math.nan
    verified: bool = False
    peak_tension_N: float = math.nan  # of any link
    min_tension_N: float = math.nan  # of any link
    max_deflection_m: float = math.nan
    error: str | None = None  # why the re-simulation failed
    captures: list = field(default_factory=list)  # a Capture at the end of each phase, one per target
    failures: tuple[str, ...] = ()  # every check failed, each with its figures

    @classmethod
    def not_run(cls, targets: int, error: str | None = None) -> "Verification":
        return cls(None, [math.nan] * targets, error=error, failures=(error or "the plan was not re-simulated",))


def _samples(fmu: ModelFMU, t: np.ndarray, x: np.ndarray, plan: Plan, phase: int, held: np.ndarray) -> np.ndarray:
    """Every state and output at the sample times, as a structured array with "time"; the
    inputs the plan's controls and those it holds (held)."""
    states = fmu.table.state_names
    outputs = [v.name for v in fmu.table.outputs]
    out = np.zeros(len(t), dtype=[("time", float)] + [(name, float) for name in states + outputs])
    out["time"] = t
    for name, column in zip(states, np.asarray(x).T):
        out[name] = column
    u = np.tile(held, (len(t), 1))
    u[:, [fmu.input_names.index(c) for c in plan.controls]] = np.asarray(
        plan.phases[phase].control(t, plan.control_kind)).reshape(len(t), -1)
    y = outputs_along(fmu, x, u, outputs)
    for name, column in zip(outputs, y.T):
        out[name] = column
    return out


def _phases(fmu: ModelFMU, scenario: Scenario, plan: Plan) -> tuple[list[np.ndarray], list[Capture]]:
    """The samples of every phase and the capture at its end (which sets the next phase's start)."""
    x = plan.phases[0].x[0].copy()
    mass, pieces, captures = scenario.body.mass, [], []
    for p, (ph, pk) in enumerate(zip(plan.phases, scenario.pickup)):
        fmu.set_tunable({"m_end": mass})
        t = np.append(np.arange(ph.t[0], ph.t[-1], SAMPLE_S), ph.t[-1])
        table = ControlTable(tuple(plan.controls), ph.t, ph.u, plan.control_kind == "constant")
        held = held_inputs(scenario, fmu)
        states, _ = integrate(fmu, x, t, table, held, RTOL)
        pieces.append(_samples(fmu, t, states, plan, p, held))
        capture, x = capture_at(fmu, states[-1], pk.payload_mass, pk.capture)
        captures.append(capture)
        mass += pk.payload_mass
    return pieces, captures


def limits_broken(scenario: Scenario, traj: np.ndarray, captures: list[Capture]) -> list[str]:
    """What the re-simulated plan breaks of the scenario's limits on the link tensions, the
    line's breaking load and the captures, by more than LIMIT_SLACK (relative), each said
    with its figures: the constraints hold only at the points where the plan enforced them."""
    tensions = link_tensions(traj)
    broken = []
    low = np.unravel_index(np.argmin(tensions), tensions.shape)
    if below_tension_margin(scenario, float(tensions[low])):
        broken.append(f"solver.tension_min: link {low[1] + 1} carries {tensions[low]:.1f} N at "
                      f"t = {traj['time'][low[0]]:.2f} s, below {scenario.solver.tension_min:g} N"
                      + (" (it pushes: a cable cannot)" if tensions[low] < 0.0 else ""))
    high = np.unravel_index(np.argmax(tensions), tensions.shape)
    for key, limit in (("solver.tension_max", scenario.solver.tension_max), ("cable.breaking_load",
                                                                             scenario.cable.breaking_load_N)):
        if tensions[high] > limit * (1 + LIMIT_SLACK):
            broken.append(f"{key}: link {high[1] + 1} carries {tensions[high]:.0f} N at "
                          f"t = {traj['time'][high[0]]:.2f} s, above {limit:.0f} N")
    for i, (pk, c) in enumerate(zip(scenario.pickup, captures)):
        if c.tip_ground_speed_mps > pk.max_capture_speed * (1 + LIMIT_SLACK):
            broken.append(f"pickup.{i}.max_capture_speed: the tip meets target {i} at {c.tip_ground_speed_mps:.2f} "
                          f"m/s, above {pk.max_capture_speed:g} m/s")
        sink = -c.tip_ground_velocity_mps[-1]
        if sink > pk.max_sink_rate * (1 + LIMIT_SLACK):
            broken.append(f"pickup.{i}.max_sink_rate: the tip meets target {i} sinking at {sink:.2f} m/s, above "
                          f"{pk.max_sink_rate:g} m/s")
        if c.impulse_links_Ns and c.largest_link_impulse_Ns > pk.max_impulse * (1 + LIMIT_SLACK):
            broken.append(f"pickup.{i}.max_impulse: a link takes {c.largest_link_impulse_Ns:.1f} N s at target {i}, "
                          f"above {pk.max_impulse:g} N s")
    return broken


def link_tensions(traj: np.ndarray) -> np.ndarray:
    """Every link's tension at every sample, (samples, links), N."""
    names = [name for name in traj.dtype.names if name.startswith("tension_link[")]
    return np.column_stack([traj[name] for name in names])


def below_clearance(scenario: Scenario, min_clearance_m: float) -> bool:
    """Whether a re-simulated tip this close to the terrain is below the clearance (by more
    than the slack); NaN, of a re-simulation not run, is not."""
    return min_clearance_m < scenario.terrain.clearance - CLEARANCE_SLACK_M


def below_tension_margin(scenario: Scenario, min_tension_N: float) -> bool:
    """Whether a re-simulated plan's lowest link tension is below solver.tension_min (by more
    than the slack); NaN, of a re-simulation not run, is not."""
    return min_tension_N < scenario.solver.tension_min - LIMIT_SLACK * max(abs(scenario.solver.tension_min), 1.0)


def broken_between_points(scenario: Scenario, check: Verification) -> bool:
    """Whether the re-simulated plan breaks a path constraint that the planner holds only at
    its points: the clearance or the links' tension margin."""
    return below_clearance(scenario, check.min_clearance_m) or below_tension_margin(scenario, check.min_tension_N)


def failures(scenario: Scenario, traj: np.ndarray, misses: list[float], captures: list[Capture]) -> list[str]:
    """Every check the re-simulated plan fails, each naming what and by how much."""
    out = [f"pickup.{i}: the tip misses the target by {m:.3f} m (at most {MISS_LIMIT_M:g} m)"
           for i, m in enumerate(misses) if not m < MISS_LIMIT_M]
    clearance = traj["h_tip"] - ground_under_tip(scenario.terrain, traj)
    k = int(np.argmin(clearance))
    if below_clearance(scenario, float(clearance[k])):
        side = "above" if clearance[k] >= 0.0 else "below"
        out.append(f"terrain.clearance: the tip passes {abs(clearance[k]):.3f} m {side} the terrain at "
                   f"x = {traj['x_tip'][k]:.1f} m, t = {traj['time'][k]:.2f} s "
                   f"(at least {scenario.terrain.clearance:g} m above)")
    return out + limits_broken(scenario, traj, captures)


def _tip_at_end(samples: np.ndarray) -> np.ndarray:
    """The tip's position (x, y, h) at a phase's last sample; y 0 for a planar cable."""
    y = samples["y_tip"][-1] if "y_tip" in samples.dtype.names else 0.0
    return np.array([samples["x_tip"][-1], y, samples["h_tip"][-1]])


def resimulate(scenario: Scenario, plan: Plan) -> Verification:
    """Re-runs the plan's control from its initial state on an instance of its own; a
    failed simulation is reported, not raised."""
    with open_model(scenario, equilibrium=False) as fmu:
        try:
            pieces, captures = _phases(fmu, scenario, plan)
        except FMUError as e:
            return Verification.not_run(len(scenario.pickup), f"the re-simulation failed: {e}")
    misses = [float(np.linalg.norm(_tip_at_end(p) - (pickup.x, pickup.y, pickup.h)))
              for p, pickup in zip(pieces, scenario.pickup)]
    traj = np.concatenate(pieces)
    min_clear = float(np.min(traj["h_tip"] - ground_under_tip(scenario.terrain, traj)))
    failed = tuple(failures(scenario, traj, misses, captures))
    tensions = link_tensions(traj)
    return Verification(traj, misses, min_clear, not failed, float(np.max(tensions)), float(np.min(tensions)),
                        float(np.max(traj["deflection_max"])), captures=captures, failures=failed)
