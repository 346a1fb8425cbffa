"""A plan made on the rigid-link cable re-simulated on the elastic line: the same reel
control from the same towed start (the elastic line's own equilibrium there), each
payload joining the tip mass with the momentum of that mass conserved, and what the
line then carries: its peak snatch tension, when and in which link, and which links
went slack."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from towcable.fmi import FMUError
from towcable.fmi.integrator import ControlTable, integrate
from towcable.fmu_build import build_cable3d_fmu, build_elastic3d_fmu, build_elastic_fmu, build_fmu
from towcable.model.cable3d_fmu import Cable3dFMU
from towcable.model.cable_fmu import CableFMU
from towcable.model.elastic_fmu import Elastic3dFMU, ElasticFMU
from towcable.model.model_fmu import ModelFMU
from towcable.optimizer.plan import PhasePlan, Plan
from towcable.problem.pickup import check_plan_fits
from towcable.problem.scenario import Scenario

SAMPLE_S = 0.002  # output interval: a tenth of the fastest link mode's period on the paper's line
RTOL = 1e-8  # relative tolerance; the absolute one is RTOL times each state's nominal value


@dataclass(frozen=True)
class ElasticRun:
    """What the elastic line did under the plan; error says why it could not be run."""

    EA_N: float
    damping_ratio: float
    peak_tension_N: float = math.nan  # the largest tension of any link at any time
    peak_time_s: float = math.nan
    peak_link: int = 0  # 1-based; 0 when not run
    slack_links: tuple[int, ...] = ()  # 1-based links whose stretch went below zero after the start
    miss_m: tuple[float, ...] = ()  # the tip's distance to each target at the plan's event
    tow_offset_m: float = math.nan  # the tow point's largest distance from the plan's at a phase's end
    error: str | None = None

    def to_dict(self) -> dict:
        d = asdict(self)
        return {**d, "slack_links": list(self.slack_links), "miss_m": list(self.miss_m)}

    @classmethod
    def from_dict(cls, d: dict) -> "ElasticRun":
        return cls(**{**d, "slack_links": tuple(d["slack_links"]), "miss_m": tuple(d["miss_m"])})


AIRCRAFT_CONTROLS = ("a_speed", "turn_rate", "a_climb")  # the 3-D plan's flight-path controls, if free


class _Line:
    """How a rigid plan drives the elastic line of its dimensions: the line's FMU and start,
    the inputs along a phase, and the tip's names."""

    position: tuple[str, ...]  # the tip's position outputs
    velocity: tuple[str, ...]  # the tip mass's velocity states (names without the [n])
    tow: tuple[str, ...]  # the tow point's position states, in the rigid plan's and the line's
    plan_states: list[str]  # the rigid plan's state names, known once open() has run

    def __init__(self, scenario: Scenario):
        self.scenario, self.n = scenario, scenario.cable.n_links

    def open(self, plan: Plan) -> ModelFMU:
        """The elastic line's instance, at its towed equilibrium at the plan's start."""
        raise NotImplementedError

    def inputs(self, plan: Plan, phase: PhasePlan) -> ControlTable:
        """The line's inputs along the phase."""
        return ControlTable(("u_reel",), phase.t, _reel(plan, phase.u), plan.control_kind == "constant")

    def _masses(self, rigid: ModelFMU, x0: np.ndarray, axes: str) -> dict[str, float]:
        """The rigid cable's mass positions at state x0 (the elastic equilibrium's first guess)."""
        names = [f"{c}[{j}]" for c in axes for j in range(1, self.n + 1)]
        return dict(zip(names, map(float, rigid.outputs_at(x0, np.zeros(rigid.nu), names))))


class _PlanarLine(_Line):
    """The planar line: its tow point flies as the plan's, at the aircraft's constant speed."""

    position, velocity, tow = ("x_tip", "h_tip"), ("vx", "vh"), ("x_a", "h_a")

    def open(self, plan: Plan) -> ModelFMU:
        x0, scenario = plan.phases[0].x[0], self.scenario
        with CableFMU(build_fmu(self.n), scenario.fmu_parameters(), equilibrium=False) as rigid:
            self.plan_states = rigid.state_names
            start = {name: float(x0[rigid.state_names.index(name)])
                     for name in ("x_a", "h_a", "vx_a", "vh_a", "l1", "l1_dot")}
            start.update(self._masses(rigid, x0, "xh"))
        return ElasticFMU(build_elastic_fmu(self.n), scenario.elastic_parameters(), start)


class _SpatialLine(_Line):
    """In 3-D the elastic line's tow point is driven by its Cartesian accelerations: those
    of the plan's flight path (aircraft.h's map), exact at samples SAMPLE_S apart and linear
    between (a free flight path's controls are linear: the scenario refuses constant ones)."""

    position, velocity, tow = ("x_tip", "y_tip", "h_tip"), ("vx", "vy", "vh"), ("x_a", "y_a", "h_a")
    path_index: list[int]  # V_a and psi_a among the rigid plan's states, known once open() has run

    def open(self, plan: Plan) -> ModelFMU:
        x0, scenario = plan.phases[0].x[0], self.scenario
        with Cable3dFMU(build_cable3d_fmu(self.n), scenario.model_parameters(), equilibrium=False) as rigid:
            state = dict(zip(rigid.state_names, map(float, x0)))
            start = {name: state[name] for name in ("x_a", "y_a", "h_a", "vh_a", "l1", "l1_dot")}
            start.update(vx_a=state["V_a"] * math.cos(state["psi_a"]), vy_a=state["V_a"] * math.sin(state["psi_a"]))
            start.update(self._masses(rigid, x0, "xyh"))
            self.plan_states = rigid.state_names
            self.path_index = [rigid.state_names.index(name) for name in ("V_a", "psi_a")]
        return Elastic3dFMU(build_elastic3d_fmu(self.n), scenario.elastic_parameters(), start)

    def inputs(self, plan: Plan, phase: PhasePlan) -> ControlTable:
        if not set(AIRCRAFT_CONTROLS) <= set(plan.controls):
            return super().inputs(plan, phase)  # the flight path held: straight, level, at constant speed
        if plan.control_kind != "linear":
            raise ValueError(f"plan: a free flight path's controls are linear, not {plan.control_kind}")
        grid = np.union1d(phase.t, np.arange(phase.t[0], phase.t[-1], SAMPLE_S))
        u = phase.control(grid, "linear")
        controls = {name: u[:, plan.controls.index(name)] for name in ("u_reel", *AIRCRAFT_CONTROLS)}
        speed, track = _flown(phase, plan, grid, self.path_index)
        a, r = controls["a_speed"], controls["turn_rate"]
        c, s = np.cos(track), np.sin(track)
        values = np.column_stack([controls["u_reel"], a * c - speed * r * s, a * s + speed * r * c,
                                  controls["a_climb"]])
        return ControlTable(("u_reel", "ax_a", "ay_a", "ah_a"), grid, values)


def _reel(plan: Plan, u: np.ndarray) -> np.ndarray:
    """The reel acceleration's column of a phase's control values."""
    return u if u.ndim == 1 else u[:, plan.controls.index("u_reel")]


def _flown(phase: PhasePlan, plan: Plan, times: np.ndarray, path_index: list[int]) -> tuple[np.ndarray, np.ndarray]:
    """The flight path's ground speed and track (m/s, rad; the states at path_index) at the
    increasing times from the phase's start, integrated exactly under its linear controls
    (the phase's nodes among the times)."""
    u = phase.control(times, "linear")
    rates = u[:, [plan.controls.index("a_speed"), plan.controls.index("turn_rate")]]
    steps = 0.5 * (rates[:-1] + rates[1:]) * np.diff(times)[:, None]
    path = phase.x[0][path_index] + np.vstack([np.zeros(2), np.cumsum(steps, axis=0)])
    return path[:, 0], path[:, 1]


def momentum_capture(fmu: ModelFMU, x: np.ndarray, payload_mass: float, velocity: tuple[str, ...] = ("vx", "vh")
                     ) -> np.ndarray:
    """The payload at rest joins the tip mass: its velocity (the states `velocity` of mass
    n) drops so that the momentum of the tip mass with the payload is conserved; every
    other state is held."""
    n = fmu.n
    (m_tip,) = fmu.outputs_at(x, np.zeros(fmu.nu), ["m_tip"])
    after = x.copy()
    for name in velocity:
        after[fmu.state_names.index(f"{name}[{n}]")] *= m_tip / (m_tip + payload_mass)
    return after


def _fly(line: _Line, fmu: ModelFMU, plan: Plan) -> tuple[np.ndarray, np.ndarray, list[float], float]:
    """Times, link tensions and stretches at every sample, the miss at each event and the
    tow point's largest offset from the plan's at a phase's end."""
    n, scenario = fmu.n, line.scenario
    names = [f"tension_link[{j}]" for j in range(1, n + 1)] + [f"stretch[{j}]" for j in range(1, n + 1)]
    x, mass = fmu.x0.copy(), scenario.body.mass
    times, values, misses, tow_offset = [], [], [], 0.0
    tow = [fmu.state_names.index(name) for name in line.tow], [line.plan_states.index(name) for name in line.tow]
    for ph, pickup in zip(plan.phases, scenario.pickup):
        fmu.set_tunable({"m_end": mass})
        t = np.append(np.arange(ph.t[0], ph.t[-1], SAMPLE_S), ph.t[-1])
        table = line.inputs(plan, ph)
        u = np.zeros(fmu.nu)
        states, _ = integrate(fmu, x, t, table, u, RTOL)
        columns, inputs = [fmu.input_names.index(name) for name in table.names], _table_values(table, t)
        for k in range(len(t)):
            u[columns] = inputs[k]
            values.append(fmu.outputs_at(states[k], u, names))
        times.append(t)
        tip = fmu.outputs_at(states[-1], u, list(line.position))
        target = (pickup.x, pickup.y, pickup.h) if len(line.position) == 3 else (pickup.x, pickup.h)
        misses.append(float(np.linalg.norm(tip - np.array(target))))
        tow_offset = max(tow_offset, float(np.linalg.norm(states[-1][tow[0]] - ph.x[-1][tow[1]])))
        x = momentum_capture(fmu, states[-1], pickup.payload_mass, line.velocity)
        mass += pickup.payload_mass
    return np.concatenate(times), np.array(values), misses, tow_offset


def _table_values(table: ControlTable, t: np.ndarray) -> np.ndarray:
    """The table's inputs at the times t, a row each (an interval owns its start, the last
    one also its end)."""
    u = np.asarray(table.u, dtype=float).reshape(len(table.u), -1)
    if table.constant:
        return u[np.clip(np.searchsorted(table.t, t, side="right") - 1, 0, len(u) - 1)]
    return np.column_stack([np.interp(t, table.t, column) for column in u.T])


def check_line(scenario: Scenario) -> None:
    """Refuses, by name, a scenario whose plans the elastic line cannot fly: an orbit (the
    line starts towed in straight flight)."""
    if scenario.aircraft.path == "orbit":
        raise ValueError("verify_on = 'elastic': the elastic line starts towed in straight flight; "
                         "aircraft.path = 'orbit' allows rigid")


def resimulate_elastic(scenario: Scenario, plan: Plan) -> ElasticRun:
    """Re-runs the plan on the elastic line of the scenario's cable.EA and damping_ratio, in
    the scenario's dimensions; a failed simulation is reported, not raised (a plan of
    another problem, or of an orbit, is refused)."""
    check_line(scenario)
    check_plan_fits(scenario, plan)
    n = scenario.cable.n_links
    line = _SpatialLine(scenario) if scenario.cable.dims == 3 else _PlanarLine(scenario)
    try:
        with line.open(plan) as fmu:
            t, y, misses, tow_offset = _fly(line, fmu, plan)
    except FMUError as e:
        return ElasticRun(scenario.cable.EA, scenario.cable.damping_ratio, error=str(e))
    tension, stretch = y[:, :n], y[:, n:]
    k, link = np.unravel_index(np.argmax(tension), tension.shape)
    slack = tuple(int(j) + 1 for j in np.flatnonzero(np.any(stretch < 0.0, axis=0)))
    return ElasticRun(scenario.cable.EA, scenario.cable.damping_ratio, float(tension[k, link]), float(t[k]),
                      int(link) + 1, slack, tuple(misses), tow_offset)
