"""The planner a guided flight re-plans with: what the flight needs of one (Planner), and
the default, the scenario's rigid model (planar or in three dimensions) on its FMU in the
nominal wind (FMUPlanner)."""

from __future__ import annotations

import math
from dataclasses import asdict, replace
from typing import Protocol

import numpy as np

from towcable.fmi.integrator import ControlTable, integrate
from towcable.fmu_build import build_cable3d_fmu, build_fmu
from towcable.optimizer.plan import Plan
from towcable.optimizer.ocp_solver import OCPResult, solve_ocp
from towcable.planning.cable_model import open_model
from towcable.problem.pickup import discretisation, ipopt_options, pickup_ocp
from towcable.problem.scenario import Scenario
from towcable.flight.truth_plant import TIP, TIP_3D

REPLAN_DURATION_MIN_S = 0.05  # a re-plan's phases may be this short
PREDICT_RTOL = 1e-8
MIN_SOLVE_S = 0.05  # an attempt with less time left is not started
SETUP_S = 0.03  # of an attempt, the time outside IPOPT's wall-time cap (stating and transcribing it)


class Planner(Protocol):
    """What a flight needs of its planner: the remaining manoeuvre posed and solved, the
    model's tip and its prediction of the state, and how long a solve takes outside its
    cap. The flight owns none it is given: their closing is the giver's."""

    setup_s: float  # of an attempt, the wall time outside the solve's cap, s
    min_solve_s: float  # an attempt with less wall time left than this is not started, s

    @property
    def state_names(self) -> list[str]:
        """The model's states, in the order of its state vectors."""
        ...

    def remaining(self, target: int, mass: float, at_capture: np.ndarray, now: np.ndarray,
                  wind_mps: float = 0.0, count: int | None = None, clearance_cap: float = math.inf) -> Scenario:
        """The scenario of the pickups from `target` on, aimed for the model's tip offset."""
        ...

    def tip_motion(self, x: np.ndarray, mass: float) -> np.ndarray:
        """The model's tip position and velocity at state x (x, h, vx, vh; in 3-D x, y, h,
        vx, vy, vh; m, m/s)."""
        ...

    def preview(self, points: tuple[tuple[float, float], ...]) -> None:
        """The wind along +x as a table of x ((x m, m/s), ...) on top of the scenario's constant
        wind and the uniform one (in place of a scenario's table: the filter flies scenarios
        without one), in every problem, prediction and tension from now on."""
        ...

    def solve(self, problem: Scenario, x: np.ndarray, start: Plan | None, iterations: int, max_wall_s: float,
              soft: bool = False) -> OCPResult:
        """The problem's manoeuvre from state x, warm from `start`, within the budgets."""
        ...

    def predict(self, x: np.ndarray, table: ControlTable, t0: float, t1: float, mass: float,
                wind: float) -> np.ndarray:
        """The state at t1 from x at t0 under the control table, in a uniform extra wind (m/s)."""
        ...

    def tensions(self, x: np.ndarray, u_reel: float, mass: float, wind: float) -> np.ndarray:
        """Every link's tension (N) at state x under the reel acceleration u_reel (m/s^2), in
        a uniform extra wind (m/s)."""
        ...

    def close(self) -> None:
        """Frees what the planner holds."""
        ...


class FMUPlanner:
    """The scenario's rigid model on its FMU and its solves of the manoeuvre that remains,
    in shooting intervals per phase (0: the scenario's), the reel acceleration at most
    u_reel_max (m/s^2), the reel rate at most l1_dot_max (m/s) and the tip's sink rate at each
    capture at most sink_max (m/s), or the scenario's limits if smaller; on the FMU of FMI
    version fmi_version (2 or 3)."""

    setup_s = SETUP_S
    min_solve_s = MIN_SOLVE_S

    def __init__(self, scenario: Scenario, intervals: int = 0, u_reel_max: float = math.inf,
                 l1_dot_max: float = math.inf, fmi_version: int = 2, sink_max: float = math.inf):
        self.scenario, self.intervals, self.u_reel_max, self.l1_dot_max = scenario, intervals, u_reel_max, l1_dot_max
        self.sink_max = sink_max
        self.spatial = scenario.cable.dims == 3
        build = build_cable3d_fmu if self.spatial else build_fmu
        self.fmu = open_model(scenario, build(scenario.cable.n_links, fmi_version=fmi_version))
        self.tip = TIP_3D if self.spatial else TIP

    @property
    def state_names(self) -> list[str]:
        return self.fmu.state_names

    def remaining(self, target: int, mass: float, at_capture: np.ndarray, now: np.ndarray,
                  wind_mps: float = 0.0, count: int | None = None, clearance_cap: float = math.inf) -> Scenario:
        """The scenario of the pickups from `target` on, the tip carrying `mass`, for a model
        whose tip is offset (x, h; m) from the truth's: `now`, and `at_capture` expected at
        the coming capture (x, h; in 3-D x, y, h). The targets move by the offset at the
        capture, so that the model's tip on a moved target is the truth's on the real one (the
        offset-free correction of a measured output); the terrain by the offset now across
        the ground, and its clearance by the larger of the two heights (as far as the targets
        stay above it). wind_mps: the estimated wind, added to the scenario's; count: how many
        pickups (None: all that remain); clearance_cap: the clearance at most."""
        scenario, solver, terrain = self.scenario, self.scenario.solver, self.scenario.terrain
        pickups = scenario.pickup[target:] if count is None else scenario.pickup[target:target + count]
        dx, dy, dh = _across(at_capture, self.spatial)
        room = min(pickup.h - terrain.height_at(pickup.x, pickup.y) - terrain.clearance for pickup in pickups)
        dh_terrain = min(max(dh, float(now[-1])), dh + room)
        raw = {**scenario.to_dict(),
               "pickup": [{**asdict(pickup), "x": pickup.x + dx, "y": pickup.y + dy, "h": pickup.h + dh,
                           "max_sink_rate": min(pickup.max_sink_rate, self.sink_max)} for pickup in pickups]}
        dx, dy, _ = _across(now, self.spatial)
        raw["body"] = {**raw["body"], "mass": mass}
        raw["wind"] = {**raw["wind"], "speed": scenario.wind.speed + wind_mps}
        raw["solver"] = {**raw["solver"], "phase_duration_min": min(solver.phase_duration_min, REPLAN_DURATION_MIN_S),
                         "intervals_per_phase": self.intervals or solver.intervals_per_phase, "mesh_tolerance": 0.0,
                         "u_reel_max": min(solver.u_reel_max, self.u_reel_max),
                         "l1_dot_max": min(solver.l1_dot_max, self.l1_dot_max)}
        raw["terrain"] = {**_moved(raw["terrain"], dx, dy),
                          "clearance": max(0.0, min(raw["terrain"]["clearance"] + dh_terrain, clearance_cap))}
        return Scenario.from_dict(raw)

    def tip_motion(self, x: np.ndarray, mass: float) -> np.ndarray:
        """The model's tip position and velocity at state x (self.tip: TIP, or TIP_3D)."""
        self.fmu.set_tunable({"m_end": mass})
        return self.fmu.outputs_at(x, np.zeros(self.fmu.nu), list(self.tip))

    def preview(self, points: tuple[tuple[float, float], ...]) -> None:
        """The wind preview's table (points: (x m, m/s), ...) as the scenario's wind table."""
        self.scenario = replace(self.scenario, wind=replace(self.scenario.wind, points=tuple(points)))

    def _set_wind(self, mass: float, wind: float) -> None:
        """The tip's mass (kg) and the scenario's wind plus a uniform one (m/s) into the FMU."""
        self.fmu.set_tunable({"m_end": mass, "wind_speed": self.scenario.wind.speed + wind,
                              **self.scenario.wind_table()})

    def solve(self, problem: Scenario, x: np.ndarray, start: Plan | None, iterations: int, max_wall_s: float,
              soft: bool = False) -> OCPResult:
        """The problem's manoeuvre from state x by IPOPT, warm from `start`, within
        `iterations` and max_wall_s (s); soft: the first phase's terminal conditions as
        penalties (problem.SOFT_WEIGHTS)."""
        options = replace(ipopt_options(problem), max_iterations=iterations, max_wall_s=max_wall_s)
        return solve_ocp(pickup_ocp(problem, self.fmu, x, soft_first=soft), discretisation(problem), options,
                         start=start)

    def predict(self, x: np.ndarray, table: ControlTable, t0: float, t1: float, mass: float,
                wind: float) -> np.ndarray:
        """The state at t1 from x at t0 under the control table, on the planner's model in
        the scenario's wind plus a uniform one (m/s)."""
        if t1 <= t0:
            return x
        self._set_wind(mass, wind)
        return integrate(self.fmu, x, np.array([t0, t1]), table, np.zeros(self.fmu.nu), PREDICT_RTOL)[0][-1]

    def tensions(self, x: np.ndarray, u_reel: float, mass: float, wind: float) -> np.ndarray:
        """Every link's tension (N) at state x under u_reel (m/s^2), on the planner's model in
        the scenario's wind plus a uniform one (m/s)."""
        self._set_wind(mass, wind)
        u = np.zeros(self.fmu.nu)
        u[self.fmu.input_names.index("u_reel")] = u_reel
        return self.fmu.outputs_at(x, u, [f"tension_link[{j + 1}]" for j in range(self.scenario.cable.n_links)])

    def close(self) -> None:
        self.fmu.close()


def _across(offset: np.ndarray, spatial: bool) -> tuple[float, float, float]:
    """An offset (x, h; in 3-D x, y, h; m) as (x, y, h), y 0 in the plane."""
    return float(offset[0]), float(offset[1]) if spatial else 0.0, float(offset[-1])


def _moved(ground: dict, dx: float, dy: float) -> dict:
    """A terrain section (as to_dict gives it) moved by dx along the track and dy across it
    (m): a hill's ends, a table's or scattered map's points and a grid map's axes."""
    points = [[p[0] + dx, p[1]] if len(p) == 2 else [p[0] + dx, p[1] + dy, p[2]] for p in ground["points"]]
    return {**ground, "x0": ground["x0"] + dx, "x1": ground["x1"] + dx, "points": points,
            "grid_x": [x + dx for x in ground["grid_x"]], "grid_y": [y + dy for y in ground["grid_y"]]}
