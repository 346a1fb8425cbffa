"""The paper's snatch-pickup problem as an OCP on the cable FMU, built from a scenario.

One phase per pickup, free durations; at each phase end the tip is on the target with
zero reel rate (or a free one); the payload is added to the tip mass at the event (and with
an impulsive capture the link rates jump by the FMU's capture map), within the pickup's
limits on the capture speed and impulse; the tip stays above
terrain + clearance (at nodes, RK4 step ends and step midpoints); l1 >= l1_min; the
cost is the integral of u_reel squared."""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field

import numpy as np

from towcable.problem.capture import impulsive_jump
from towcable.model import CABLE3D_TABLE_PATH, TABLE_PATH, VariableTable
from towcable.model.cable_fmu import CableFMU
from towcable.optimizer.mesh import MeshOptions
from towcable.optimizer.plan import Plan
from towcable.optimizer.ocp import OCP, Constraint, Discretisation, Penalty, Phase, control_effort
from towcable.optimizer.ocp_solver import IPOPTOptions
from towcable.problem.scenario import Scenario, ScenarioError
from towcable.problem.terrain import MAP_KINDS, smooth_pieces, terrain_surface

TIP_SIGNALS = ("x_tip", "h_tip")  # whose integration error the step doubling bounds
# Penalty weights of soft terminal conditions, per unit squared: a 1 cm miss costs 10
# (m^2/s^3), about 5 % of the paper's J; a reel rate of 0.1 m/s at the capture the same.
SOFT_WEIGHTS = {"x_tip": 1e5, "y_tip": 1e5, "h_tip": 1e5, "l1_dot": 1e3}
PLANAR_TOW_INPUTS = ("ax_a", "ah_a")  # the planar FMU's tow point accelerations, held at 0
AIRCRAFT_INPUTS = ("a_speed", "turn_rate", "a_climb")  # the 3-D FMU's flight path rates
KS_RHO = 0.2  # 1/N: the links' tension bounds are conservative by at most ln(n) / KS_RHO (9 N at 6 links)


def _identity(y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return y[:, 0], np.ones_like(y)


def _equal(signal: str, target: float, scale: float) -> Constraint:
    return Constraint(f"{signal} = {target:g}", [signal], lambda y: (y[:, 0] - target, np.ones_like(y)), 0.0, 0.0,
                      scale)


def _above(piece):
    """h_tip - height(x_tip) for the signals (x_tip, h_tip) at many points."""
    def g(y):
        h, slope = piece(y[:, 0])
        return y[:, 1] - h, np.column_stack([-slope, np.ones(len(y))])
    return g


def _above_map(surface):
    """h_tip - height(x_tip, y_tip) for the signals (x_tip, y_tip, h_tip) at many points."""
    def g(y):
        h, dx, dy = surface(y[:, 0], y[:, 1])
        return y[:, 2] - h, np.column_stack([-dx, -dy, np.ones(len(y))])
    return g


def _terrain(scenario: Scenario) -> list[Constraint]:
    """The tip above terrain + clearance: a height map's in 3-D over the tip's (x, y), else
    the track's profile over its x."""
    t = scenario.terrain
    if t.kind in MAP_KINDS and scenario.cable.dims == 3:
        return [Constraint("tip above terrain", ["x_tip", "y_tip", "h_tip"], _above_map(terrain_surface(t)),
                           t.clearance, math.inf, 10.0)]
    return [Constraint(f"tip above terrain ({i + 1})", ["x_tip", "h_tip"], _above(piece), t.clearance, math.inf, 10.0)
            for i, piece in enumerate(smooth_pieces(t))]


def _soft(c: Constraint, weight: float) -> Penalty:
    """An equality constraint as the penalty weight * (g - its value)^2."""
    def r(y):
        v, dv = c.g(y)
        return v - c.lower, dv
    return Penalty(c.name, c.signals, r, weight)


def in_plane(scenario: Scenario, fmu: CableFMU, x0: np.ndarray) -> bool:
    """Whether a 3-D problem keeps the cable in the vertical plane y = 0 of itself: the
    aircraft flying straight along +x (its path fixed), no wind across the track, every
    target and the start in that plane. Nothing then pushes a link out of it (the
    out-of-plane terms vanish at phi = 0, docs/three-d.md), so y_tip = 0 holds of itself."""
    if scenario.cable.dims != 3 or scenario.aircraft.path != "fixed" or scenario.wind.cross_speed != 0.0:
        return False
    state = dict(zip(fmu.state_names, x0))
    out_of_plane = [value for name, value in state.items() if name.startswith(("y_a", "psi_a", "phi[", "omega_phi["))]
    return (not any(out_of_plane) and all(len(point) < 3 or point[2] == 0.0 for point in scenario.wind.points)
            and all(pickup.y == 0.0 for pickup in scenario.pickup))


def _phases(scenario: Scenario, tip_x: float, soft_first: bool, planar_tip: bool) -> list[Phase]:
    """The phases, one per pickup; planar_tip: the tip's y left to itself (see in_plane)."""
    solver = scenario.solver
    phases, mass, prev_x = [], scenario.body.mass, tip_x
    for p, pickup in enumerate(scenario.pickup):
        guess = max((pickup.x - prev_x) / scenario.aircraft.speed, solver.phase_duration_min * 1.5)
        if scenario.aircraft.path == "orbit":  # one turn of the orbit
            guess = 2.0 * math.pi * scenario.aircraft.orbit_radius / scenario.aircraft.speed
        guess = min(guess, solver.phase_duration_max * 0.9)
        terminal = [_equal("x_tip", pickup.x, 10.0), _equal("h_tip", pickup.h, 10.0)]
        if scenario.cable.dims == 3 and not planar_tip:  # in the plane the constraint would be dependent
            terminal.insert(1, _equal("y_tip", pickup.y, 10.0))
        if pickup.reel_rate_at_capture == "zero":
            terminal.append(_equal("l1_dot", 0.0, 1.0))
        penalties = []
        if soft_first and p == 0:
            penalties = [_soft(c, SOFT_WEIGHTS[c.signals[0]]) for c in terminal]
            terminal = []
        jump, jump_tunables = impulsive_jump(scenario.cable.n_links, pickup.payload_mass,
                                             scenario.cable.dims) if _impulsive(pickup) else ({}, {})
        tunables = {"m_end": mass, "wind_speed": scenario.wind.speed, **scenario.wind_table()}
        phases.append(Phase(guess, (solver.phase_duration_min, solver.phase_duration_max), tunables, terminal, jump,
                            jump_tunables, _capture_limits(scenario, pickup), penalties))
        mass += pickup.payload_mass
        prev_x = pickup.x
    return phases


def _speed_squared(y):
    return np.sum(y * y, axis=1), 2.0 * y


def _impulsive(pickup) -> bool:
    """Whether the pickup's capture makes the link rates jump."""
    return pickup.capture == "impulsive" and pickup.payload_mass > 0.0


def _capture_limits(scenario: Scenario, pickup) -> list[Constraint]:
    """Constraints on the state just before a capture: the tip's ground speed and sink
    rate, and in an impulsive capture every link's tension impulse."""
    limits = []
    if math.isfinite(pickup.max_capture_speed):
        velocity = ["vx_tip", "vy_tip", "vh_tip"] if scenario.cable.dims == 3 else ["vx_tip", "vh_tip"]
        limits.append(Constraint("tip ground speed at capture <= max", velocity, _speed_squared,
                                 -math.inf, pickup.max_capture_speed ** 2, 100.0))
    if math.isfinite(pickup.max_sink_rate):
        limits.append(Constraint("tip sink rate at capture <= max", ["vh_tip"], _identity, -pickup.max_sink_rate,
                                 math.inf, 10.0))
    if math.isfinite(pickup.max_impulse) and _impulsive(pickup):
        limits += [Constraint(f"|link {j} impulse| <= max", [f"impulse_link[{j}]"], _identity, -pickup.max_impulse,
                              pickup.max_impulse, 100.0) for j in range(1, scenario.cable.n_links + 1)]
    return limits


def _path(scenario: Scenario) -> list[Constraint]:
    solver = scenario.solver
    path = _terrain(scenario)
    path.append(Constraint("l1 >= l1_min", ["l1"], _identity, solver.l1_min, math.inf, 10.0))
    if math.isfinite(solver.l1_dot_max):
        path.append(Constraint("|l1_dot| <= max", ["l1_dot"], _identity, -solver.l1_dot_max, solver.l1_dot_max, 1.0))
    links = [f"tension_link[{j}]" for j in range(1, scenario.cable.n_links + 1)]
    if math.isfinite(solver.tension_min):
        path.append(Constraint("every link's tension >= min", links, _soft_extreme(-1.0), solver.tension_min, math.inf,
                               100.0))
    if math.isfinite(solver.tension_max):
        path.append(Constraint("every link's tension <= max", links, _soft_extreme(1.0), -math.inf, solver.tension_max,
                               100.0))
    return path


def _soft_extreme(sign: float):
    """The links' tensions at many points to a smooth bound of their extreme: the
    Kreisselmeier-Steinhauser function m + sign ln(sum exp(sign KS_RHO (T_j - m))) / KS_RHO,
    m the extreme itself. It lies beyond the extreme by at most ln(n) / KS_RHO, so bounding
    it bounds every link, in one constraint row per point instead of one per link (many rows
    of inequalities far from their bounds slow IPOPT's adaptive barrier)."""
    def g(y):
        m = np.max(sign * y, axis=1) * sign
        e = np.exp(sign * KS_RHO * (y - m[:, None]))
        total = np.sum(e, axis=1)
        return m + sign * np.log(total) / KS_RHO, e / total[:, None]
    return g


def pickup_ocp(scenario: Scenario, fmu: CableFMU, x_initial: np.ndarray | None = None, soft_first: bool = False) -> OCP:
    """The OCP of scenario s on an initialized cable FMU, from x_initial (default: the
    FMU's start, the towed equilibrium). soft_first: the first pickup's terminal
    conditions as penalties (SOFT_WEIGHTS) instead of constraints, for the plan that comes
    closest when they cannot all be met."""
    x0 = fmu.x0.copy() if x_initial is None else np.asarray(x_initial, dtype=float)
    tip_x = fmu.outputs_at(x0, np.zeros(fmu.nu), ["x_tip"])[0]
    if scenario.pickup[0].x <= tip_x and scenario.aircraft.path != "orbit":
        raise ScenarioError(f"pickup.0.x = {scenario.pickup[0].x:g} m: the target is behind the tip's starting "
                            f"position (x = {tip_x:.2f} m); the tip only moves forward")
    bounds = {"l1": (scenario.solver.l1_min, math.inf)}
    if math.isfinite(scenario.solver.l1_dot_max):
        bounds["l1_dot"] = (-scenario.solver.l1_dot_max, scenario.solver.l1_dot_max)
    path = _flight_path(scenario)
    rates = {"x_tip": "vx_tip", "h_tip": "vh_tip", "l1": "l1_dot", "l1_dot": "u_reel"}
    if scenario.cable.dims == 3:
        rates["y_tip"] = "vy_tip"
    phases = _phases(scenario, tip_x, soft_first, in_plane(scenario, fmu, x0))
    return OCP(model=fmu, controls=path.controls, x_initial=x0, phases=phases,
               cost=control_effort(path.weights), fixed_inputs=path.fixed, path=_path(scenario) + path.path,
               control_bounds={"u_reel": (-scenario.solver.u_reel_max, scenario.solver.u_reel_max),
                               **path.control_bounds}, initial_controls=path.initial, control_rate_bounds=path.rates,
               state_bounds={**bounds, **path.state_bounds}, rates=rates)


@dataclass(frozen=True)
class _FlightPath:
    """How the aircraft flies in the problem: the controls beside the reel and their cost
    weights, the tow point inputs held, and the aircraft's limits as bounds and constraints."""

    controls: tuple[str, ...] = ("u_reel",)
    weights: tuple[float, ...] = (1.0,)
    fixed: dict = field(default_factory=dict)
    control_bounds: dict = field(default_factory=dict)
    state_bounds: dict = field(default_factory=dict)
    path: list = field(default_factory=list)
    initial: dict = field(default_factory=dict)  # the controls' values at the start
    rates: dict = field(default_factory=dict)  # the controls' rate bounds, per s


def orbit_turn_rate(scenario: Scenario) -> float:
    """The turn rate of the scenario's orbit, speed / radius, rad/s (left: positive)."""
    return scenario.aircraft.speed / scenario.aircraft.orbit_radius


def held_inputs(scenario: Scenario, fmu: CableFMU) -> np.ndarray:
    """The model's inputs with those the plan holds, not controls, at their values (the tow
    point's in the plane, the aircraft's on a fixed path or an orbit), the rest 0."""
    u = np.zeros(fmu.nu)
    for name, value in _flight_path(scenario).fixed.items():
        u[fmu.input_names.index(name)] = value
    return u


def _flight_path(scenario: Scenario) -> _FlightPath:
    """Planar, or aircraft.path fixed: the reel alone, the tow point straight and level.
    Orbit: the reel alone, the aircraft in its steady turn.
    Free: the 3-D FMU's flight path rates are controls too, bounded by the aircraft's limits
    (speed change, the turn rate of the bank limit at the lowest speed, the climb rate's
    change), its speed band and climb rate bounds at the nodes and the bank angle along the
    path; each weighted in the cost beside u_reel^2 (the turn by its centripetal
    acceleration at the aircraft's speed). The turn starts from the wings level of the
    straight flight the plan starts in and its rate changes at most g bank_rate_max /
    speed_max: the bank's rate, (V / g) cos^2(bank) d(turn rate)/dt for a turn rate
    g tan(bank) / V at constant speed, is then within bank_rate_max everywhere in the band."""
    a = scenario.aircraft
    if scenario.cable.dims == 2:
        return _FlightPath(fixed=dict.fromkeys(PLANAR_TOW_INPUTS, 0.0))
    if a.path == "fixed":
        return _FlightPath(fixed=dict.fromkeys(AIRCRAFT_INPUTS, 0.0))
    if a.path == "orbit":
        return _FlightPath(fixed={**dict.fromkeys(AIRCRAFT_INPUTS, 0.0), "turn_rate": orbit_turn_rate(scenario)})
    bank = math.radians(a.bank_max)
    turn_max = scenario.environment.g * math.tan(bank) / a.speed_min
    turn_accel_max = scenario.environment.g * math.radians(a.bank_rate_max) / a.speed_max  # rad/s^2
    weights = (1.0, a.weight_speed, a.weight_turn * a.speed ** 2, a.weight_climb)
    return _FlightPath(("u_reel", *AIRCRAFT_INPUTS), weights,
                       control_bounds={"a_speed": (-a.accel_max, a.accel_max), "turn_rate": (-turn_max, turn_max),
                                       "a_climb": (-a.climb_accel_max, a.climb_accel_max)},
                       state_bounds={"V_a": (a.speed_min, a.speed_max), "vh_a": (-a.climb_rate_max, a.climb_rate_max)},
                       path=[Constraint("|bank| <= aircraft.bank_max", ["bank"], _identity, -bank, bank, 1.0)],
                       initial={"turn_rate": 0.0}, rates={"turn_rate": (-turn_accel_max, turn_accel_max)})


def discretisation(scenario: Scenario, intervals: int | None = None) -> Discretisation:
    """The scenario's solver options as a discretisation (`intervals` overrides theirs)."""
    solver = scenario.solver
    n = intervals or solver.intervals_per_phase
    return Discretisation(intervals=(n,) * len(scenario.pickup), control_kind=solver.control,
                          steps_per_interval=solver.steps_per_interval,
                          integration_tolerance=solver.integration_tolerance,
                          error_signals=TIP_SIGNALS,
                          workers=solver.workers or default_workers(solver.backend, scenario.cable.n_links,
                                                                    scenario.cable.dims),
                          backend=solver.backend)


def ipopt_options(scenario: Scenario) -> IPOPTOptions:
    """The scenario's IPOPT options."""
    solver = scenario.solver
    return IPOPTOptions(tolerance=solver.tolerance, max_iterations=solver.max_iterations, max_wall_s=solver.max_wall_s,
                        lbfgs_history=solver.lbfgs_history, hessian=solver.hessian)


def mesh_options(scenario: Scenario) -> MeshOptions:
    """The scenario's mesh refinement options (its tolerance must be above 0)."""
    return MeshOptions(scenario.solver.mesh_tolerance, scenario.solver.max_intervals_per_phase)


def default_workers(backend: str, n_links: int, dims: int = 2) -> int:
    """Workers where they pay. The compiled kernel's are threads: two pay from 10 links on
    in the plane and from 6 in 3-D (whose evaluation is the longer), where an evaluation is
    long enough to share, the more so the more links; below, one, where an evaluation is too
    short to share (docs/benchmarks.md, "Where workers pay"). The Python path's are
    processes, one per core up to 4."""
    cores = os.cpu_count() or 1
    if backend == "compiled":
        return min(2, cores) if n_links >= (6 if dims == 3 else 10) else 1
    return min(4, cores)


def check_plan_fits(scenario: Scenario, plan: Plan) -> None:
    """Raises ValueError unless the plan is one of this scenario's problem: a phase per
    pickup, the states of its cable."""
    table = CABLE3D_TABLE_PATH if scenario.cable.dims == 3 else TABLE_PATH
    nx = len(VariableTable(scenario.cable.n_links, table).states)
    if len(plan.phases) != len(scenario.pickup) or any(ph.x.shape[1] != nx for ph in plan.phases):
        raise ValueError(f"plan: {len(plan.phases)} phases of {plan.phases[0].x.shape[1]} states do not fit the "
                         f"scenario ({len(scenario.pickup)} pickups, {nx} states for {scenario.cable.n_links} links)")
