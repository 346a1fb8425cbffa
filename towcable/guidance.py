"""In-flight guidance: the truth plant (towcable.truth_plant) flown under the planner's
reel control, re-planned every replan_every_s from the estimated state (towcable.estimate)
on the planner's rigid model in the nominal wind, which knows nothing of the actual one.

The rules of the loop (docs/guidance.md, "The planner and the loop's rules", says why):
- Latency: a re-plan at t_k plans from the estimate predicted latency_s ahead along the
  flown plan. With replan_timing "wall" its budget is latency_s of wall time and it takes
  over at t_k + max(latency_s, its measured wall time); with "latency" it is capped by its
  iteration budgets alone and takes over at t_k + latency_s. Until then the previous plan
  goes on, and the next re-plan waits for it.
- It solves the remaining manoeuvre warm from the flown plan at that time (or from where
  the last re-plan stopped, if that one ran out of budget having made progress), with the
  hard terminal conditions; if that fails, the same problem with the current phase's
  terminal conditions as penalties (problem.SOFT_WEIGHTS, clearance kept hard), the plan
  that comes closest; a solve stopped by its budget at a feasible point is flown as it is;
  if both fail, the flown plan goes on and the re-plan counts as failed.
- Aiming: the targets and the terrain move by the offset of the model's tip from the
  truth's, extrapolated to the capture; the planner's wind is the nominal one plus a
  uniform wind fitted to how the estimate moved; the clearance asked is no more than the
  start can keep; the reel acceleration is bounded by the winch's limit.
- End game: within END_GAME_S of the flown plan's capture, a re-plan solves the current
  phase alone, every end_game_every_s; none starts within MIN_PHASE_LEFT_S of it (the tip
  is committed).
- When the tip passes a target (captured or not), the flown plan's next phases move to
  begin there, and a re-plan follows at once."""

from __future__ import annotations

import gc
import math
import time
from contextlib import contextmanager
from dataclasses import asdict, dataclass, fields, replace
from typing import Callable, Protocol

import numpy as np

from towcable.actual_wind import ActualWind
from towcable.estimate import planner_state
from towcable.fmi import FMUError
from towcable.fmi.integrator import ControlTable, integrate
from towcable.fmu_build import build_fmu
from towcable.model.cable_fmu import CableFMU
from towcable.optimizer.plan import Plan
from towcable.optimizer.solve import OCPResult, solve_ocp
from towcable.problem import discretisation, ipopt_options, pickup_ocp
from towcable.scenario import Scenario, ScenarioError
from towcable.standalone import reel_table
from towcable.terrain import terrain_function
from towcable.truth_plant import TIP, TargetPass, TruthPlant, truth_parameters

MIN_PHASE_LEFT_S = 0.2
REPLAN_DURATION_MIN_S = 0.05  # a re-plan's phases may be this short
# The snatch's peak tension is sampled this finely: a third of the period of the 20-link line's
# fastest axial mode (about 16 ms for 26 m links of 2 mm steel), so a peak may be under-read.
TENSION_SAMPLE_S = 0.005
LOG_SAMPLE_S = 0.05  # the truth trajectory as logged: 20 Hz
AFTER_LAST_S = 5.0  # a target not passed this long after the flown plan's end is missed
PREDICT_RTOL = 1e-8
# Of an end-game re-plan's wall-time budget (the latency), the hard attempt's; the fallback has the rest.
# Before the end game the hard attempt has it all (the fallback only what an infeasible one leaves):
# there the hard conditions can be met, and a re-plan stopped short carries its progress over.
HARD_SHARE = 0.7
END_GAME_S = 6.0  # this close to the flown plan's capture a re-plan solves the current phase alone
# The end game's default re-plan interval, s: in the paper's head gust faster re-plans catch the tip's
# sink and keep it higher above the ground, but below this more of them fall back to the closest plan
# and the first miss grows again (docs/benchmarks.md, "Guidance").
END_GAME_EVERY_S = 0.15
MIN_SOLVE_S = 0.05  # an attempt with less time left is not started
FEASIBLE_INF_PR = 1e-4  # IPOPT's (scaled) constraint violation at most, for a stopped solve's plan to be flown
SETUP_S = 0.03  # of an attempt, the time outside IPOPT's wall-time cap (stating and transcribing it)
CLEARANCE_LOOKAHEAD_S = 0.5  # see _Flight._start_clearance
CLEARANCE_MARGIN_M = 0.05
OFFSET_HORIZON_S = 2.0  # the tip offset's rate is trusted this far ahead
WIND_STEP_MPS = 1.0  # the wind estimate's finite-difference step
WIND_GAIN = 0.5  # the share of the last interval's wind correction taken
WIND_MAX_MPS = 40.0  # the planner model's range of wind (variables.toml plan_range)
REPLAN_TIMINGS = ("wall", "latency")


def field_duration_s(s: Scenario) -> float:
    """How long a flight of the scenario may last, for the extent of its wind field: the
    tip's way to the last target at the aircraft's speed, and a margin."""
    return (s.pickup[-1].x - s.aircraft.x0 + s.cable.length) / s.aircraft.speed + AFTER_LAST_S + 10.0


@dataclass(frozen=True)
class GuidanceOptions:
    """How the loop runs. latency_s None: half of replan_every_s."""

    replan_every_s: float = 0.5
    # The re-plan interval within END_GAME_S of a capture (None: END_GAME_EVERY_S, or replan_every_s
    # if shorter): there the wind's change shows in the miss and the clearance within a second. Its
    # latency is at most this interval.
    end_game_every_s: float | None = None
    truth_links: int = 20
    capture_radius_m: float = 1.5
    open_loop: bool = False
    latency_s: float | None = None
    replan_intervals: int = 10  # shooting intervals per phase of a re-plan (0: the scenario's)
    # The winch's reel acceleration at most in a re-plan, m/s^2 (or the scenario's solver.u_reel_max if
    # smaller): near a capture, a short phase could otherwise demand any acceleration (the paper's plans
    # stay within 5 m/s^2).
    u_reel_max_mps2: float = 10.0
    replan_iterations: int = 40  # the hard re-plan's IPOPT budget
    fallback_iterations: int = 40  # the fallback's
    noise_m: float = 0.0  # standard deviation of the measured positions of the truth masses, m
    noise_mps: float = 0.0  # and of their velocities, m/s
    noise_seed: int = 0
    # How a re-plan's compute time is counted. "wall": as measured on this machine (the solve is
    # capped by the latency, and its plan takes over after its wall time); "latency": as the latency
    # exactly, the solve capped by the iteration budgets alone (a flight computer that does them in
    # that time): the same flight on any machine, at any load.
    replan_timing: str = "wall"

    def __post_init__(self):
        checks = [("replan_every_s", self.replan_every_s, 0.05, 10.0), ("truth_links", self.truth_links, 2, 30),
                  ("capture_radius_m", self.capture_radius_m, 0.01, 50.0), ("replan_iterations",
                  self.replan_iterations, 1, 1000), ("fallback_iterations", self.fallback_iterations, 1, 1000),
                  ("noise_m", self.noise_m, 0.0, 100.0), ("noise_mps", self.noise_mps, 0.0, 100.0),
                  ("u_reel_max_mps2", self.u_reel_max_mps2, 0.1, math.inf), ("replan_intervals",
                  self.replan_intervals, 0, 1000)]
        if self.replan_timing not in REPLAN_TIMINGS:
            raise ValueError(f"replan_timing = {self.replan_timing!r}: allowed are {', '.join(REPLAN_TIMINGS)}")
        if self.noise_seed < 0:
            raise ValueError(f"noise_seed = {self.noise_seed}: allowed range is [0, 2^63)")
        if self.latency_s is not None:
            checks.append(("latency_s", self.latency_s, 0.0, self.replan_every_s))
        if self.end_game_every_s is not None:
            checks.append(("end_game_every_s", self.end_game_every_s, 0.05, self.replan_every_s))
        for name, value, lo, hi in checks:
            if not (lo <= value <= hi):
                raise ValueError(f"{name} = {value:g}: allowed range is [{lo:g}, {hi:g}]")

    @property
    def latency(self) -> float:
        return 0.5 * self.replan_every_s if self.latency_s is None else self.latency_s

    def cadence(self, end_game: bool) -> tuple[float, float]:
        """The re-plan interval and latency, s, in the end game or before it."""
        if not end_game:
            return self.replan_every_s, self.latency
        every = min(END_GAME_EVERY_S, self.replan_every_s) if self.end_game_every_s is None else self.end_game_every_s
        return every, min(self.latency, every)

    def compute_s(self, wall_s: float, latency: float) -> float:
        """The flight time a re-plan of this wall time took, s (see replan_timing)."""
        return max(latency, wall_s) if self.replan_timing == "wall" else latency


@dataclass(frozen=True)
class Replan:
    """One re-plan: when it was asked for, when its plan took over (None: it did not), its
    wall time, IPOPT iterations over both attempts, and how it ended: with the terminal
    conditions met, "optimal" (converged) or "feasible" (stopped by its budget at a feasible
    point); "fallback" (the closest plan); or "failed". ("committed": none was made, the
    tip being too near its capture; such re-plans are not recorded.)"""

    t_s: float
    takes_over_s: float | None
    wall_s: float
    iterations: int
    outcome: str
    J: float = math.nan
    plan: Plan | None = None
    message: str = ""  # IPOPT's last word
    wind_estimate_mps: float = 0.0  # the uniform wind the planner assumed
    tip_path: tuple = ()  # ((x, h), ...) m: the tip the plan expects at its nodes

    def to_dict(self) -> dict:
        d = {f.name: getattr(self, f.name) for f in fields(self) if f.name not in ("plan", "tip_path")}
        return {**d, "plan": None if self.plan is None else self.plan.to_dict(),
                "tip_path": [list(p) for p in self.tip_path]}

    @classmethod
    def from_dict(cls, d: dict) -> "Replan":
        return cls(**{**d, "plan": None if d.get("plan") is None else Plan.from_dict(d["plan"]),
                      "tip_path": tuple(tuple(p) for p in d.get("tip_path", ()))})


@dataclass(frozen=True)
class FlightResult:
    """A guided (or open-loop) flight: its summary (the keys of `towcable fly --json`), the
    truth trajectory at 20 Hz and every re-plan."""

    scenario: Scenario
    wind: ActualWind
    options: GuidanceOptions
    summary: dict
    trajectory: dict  # column name -> values at LOG_SAMPLE_S
    replans: tuple[Replan, ...] = ()
    first_plan: Plan | None = None

    @property
    def all_captured(self) -> bool:
        return all(self.summary["captured"])

    def to_dict(self) -> dict:
        return {"scenario": self.scenario.to_dict(), "wind": self.wind.to_dict(), "options": asdict(self.options),
                "summary": dict(self.summary), "trajectory": dict(self.trajectory),
                "replans": [r.to_dict() for r in self.replans],
                "first_plan": None if self.first_plan is None else self.first_plan.to_dict()}

    @classmethod
    def from_dict(cls, d: dict) -> "FlightResult":
        return cls(Scenario.from_dict(d["scenario"]), ActualWind.from_dict(d["wind"]), GuidanceOptions(**d["options"]),
                   dict(d["summary"]), dict(d["trajectory"]), tuple(Replan.from_dict(r) for r in d["replans"]),
                   None if d.get("first_plan") is None else Plan.from_dict(d["first_plan"]))


class _Planner:
    """The planner's rigid model and its solves of the manoeuvre that remains."""

    def __init__(self, s: Scenario, intervals: int = 0, u_reel_max: float = math.inf):
        self.s, self.intervals, self.u_reel_max = s, intervals, u_reel_max
        self.fmu = CableFMU(build_fmu(s.cable.n_links), s.fmu_parameters(), s.fmu_start())

    def remaining(self, target: int, mass: float, at_capture: np.ndarray, now: np.ndarray,
                  wind_mps: float = 0.0, count: int | None = None, clearance_cap: float = math.inf) -> Scenario:
        """The scenario of the pickups from `target` on, the tip carrying `mass`, for a model
        whose tip is offset (x, h; m) from the truth's: `now`, and `at_capture` expected at
        the coming capture. The targets move by the offset at the capture, so that the
        model's tip on a moved target is the truth's on the real one (the offset-free
        correction of a measured output); the terrain by the offset now along x, and its
        clearance by the larger of the two heights (as far as the targets stay above it).
        wind_mps: the estimated wind, added to the scenario's; count: how many pickups (None:
        all that remain); clearance_cap: the clearance at most."""
        s = self.s
        pickups = s.pickup[target:] if count is None else s.pickup[target:target + count]
        dx, dh = map(float, at_capture)
        room = min(p.h - s.terrain.height_at(p.x) - s.terrain.clearance for p in pickups)
        dh_terrain = min(max(dh, float(now[1])), dh + room)
        raw = {**s.to_dict(), "pickup": [{**asdict(p), "x": p.x + dx, "h": p.h + dh} for p in pickups]}
        dx, dh = float(now[0]), dh_terrain
        raw["body"] = {**raw["body"], "mass": mass}
        raw["wind"] = {**raw["wind"], "speed": s.wind.speed + wind_mps}
        raw["solver"] = {**raw["solver"], "phase_duration_min": min(s.solver.phase_duration_min, REPLAN_DURATION_MIN_S),
                         "intervals_per_phase": self.intervals or s.solver.intervals_per_phase, "mesh_tolerance": 0.0,
                         "u_reel_max": min(s.solver.u_reel_max, self.u_reel_max)}
        terrain = raw["terrain"]
        raw["terrain"] = {**terrain, "x0": terrain["x0"] + dx, "x1": terrain["x1"] + dx,
                          "points": [[x + dx, h] for x, h in terrain["points"]],
                          "clearance": max(0.0, min(terrain["clearance"] + dh, clearance_cap))}
        return Scenario.from_dict(raw)

    def tip_motion(self, x: np.ndarray, mass: float) -> np.ndarray:
        """The model's tip position and velocity (x, h, vx, vh) at state x."""
        self.fmu.set_tunable({"m_end": mass})
        return self.fmu.outputs_at(x, np.zeros(self.fmu.nu), list(TIP))

    def solve(self, s: Scenario, x: np.ndarray, start: Plan | None, iterations: int, max_wall_s: float,
              soft: bool = False) -> OCPResult:
        options = replace(ipopt_options(s), max_iterations=iterations, max_wall_s=max_wall_s)
        return solve_ocp(pickup_ocp(s, self.fmu, x, soft_first=soft), discretisation(s), options, start=start)

    def predict(self, x: np.ndarray, table: ControlTable, t0: float, t1: float, mass: float,
                wind: float) -> np.ndarray:
        """The state at t1 from x at t0 under the control table, on the planner's model in
        the scenario's wind plus a uniform one (m/s)."""
        if t1 <= t0:
            return x
        self.fmu.set_tunable({"m_end": mass, "wind_speed": self.s.wind.speed + wind})
        return integrate(self.fmu, x, np.array([t0, t1]), table, np.zeros(self.fmu.nu), PREDICT_RTOL)[0][-1]

    def close(self) -> None:
        self.fmu.close()


def _spliced(first: Plan, flown: Plan) -> Plan:
    """A plan of the current phase alone, followed by the flown plan's next phases, moved to
    begin where it ends."""
    rest = flown.from_phase(1)
    if not rest.phases:
        return first
    rest = rest.shifted(first.phases[0].t[-1] - rest.phases[0].t[0])
    return Plan((first.phases[0], *rest.phases), first.control_kind, None, first.controls,
                first.steps_per_interval)  # the steps the next re-plan of the current phase starts from


class _Flight:
    """One flight's state: the plant, the planner, the flown plan and what has been recorded."""

    def __init__(self, s: Scenario, wind: ActualWind, options: GuidanceOptions,
                 progress: Callable[[str], None] | None, observer: "FlightObserver | None" = None):
        self.s, self.wind, self.o, self.progress, self.observer = s, wind, options, progress, observer
        self.aim_offset = np.zeros(2)
        self.planner = _Planner(s, options.replan_intervals, options.u_reel_max_mps2)
        self.plant = TruthPlant(s, wind, options.truth_links, field_duration_s(s), options.capture_radius_m)
        self.truth_l = truth_parameters(s, options.truth_links)["l"]
        self.rng = np.random.default_rng(options.noise_seed)
        self.ground = terrain_function(s.terrain)
        self.replans: list[Replan] = []
        self.pending: tuple[float, Plan] | None = None
        self.carried: Plan | None = None  # a failed re-plan's last iterate, the next one's start (see replan)
        self.samples: list[np.ndarray] = []
        self.peak_tension = (0.0, math.nan, 0)  # N, s, link
        self.closest = [math.inf] * len(s.pickup)
        self.J_flown = 0.0
        self.min_clearance = math.inf
        self.wind_estimate = 0.0  # m/s, on top of the scenario's wind
        self.last_estimate: tuple | None = None  # (t, estimate, target) at the last re-plan
        self.applied: list[tuple[float, float]] = []  # (t, u_reel) flown since then
        self._u_last: tuple[float, float] | None = None
        links = range(1, options.truth_links + 1)
        self._sampled = ["x_tip", "h_tip", "tension", *[f"tension_link[{j}]" for j in links]]  # what _record reads

    # ------------------------------------------------------------ telling

    def tell(self, line: str) -> None:
        if self.progress:
            self.progress(line)

    def record_replan(self, r: Replan) -> None:
        self.replans.append(r)
        if self.observer:
            self.observer.replan(r)
        self.tell(f"t = {r.t_s:6.2f} s: re-plan {r.outcome}, {r.iterations} iterations, {r.wall_s:.3f} s, wind "
                  f"{r.wind_estimate_mps:+.2f} m/s" + ("" if r.outcome == "optimal" else f" ({r.message})"))

    # ------------------------------------------------------------ measuring

    def estimate(self) -> np.ndarray:
        """The planner's state from the truth's, with the measurement noise."""
        names = self.plant.fmu.state_names
        x = self.plant.x
        n = self.o.truth_links
        for prefix, sigma in (("x[", self.o.noise_m), ("h[", self.o.noise_m), ("vx[", self.o.noise_mps),
                              ("vh[", self.o.noise_mps)):
            if sigma > 0:
                idx = [names.index(f"{prefix}{j}]") for j in range(1, n + 1)]
                x[idx] += self.rng.normal(0.0, sigma, n)
        return planner_state(dict(zip(names, x)), n, self.truth_l, self.s.cable.n_links, self.s.cable.link_length,
                             self.planner.fmu.state_names)

    def _record(self, log: bool) -> None:
        """At the plant's time: the flown cost since the last call, the peak tension, the
        closest approach to the next target and (log) a trajectory row."""
        p = self.plant
        u = float(p.control(p.t))
        if self._u_last is not None:
            t0, u0 = self._u_last
            self.J_flown += 0.5 * (u0 * u0 + u * u) * (p.t - t0)
        self._u_last = (p.t, u)
        self.applied.append((p.t, u))
        y = p.outputs(self._sampled)
        link = int(np.argmax(y[3:]))
        if y[3 + link] > self.peak_tension[0]:
            self.peak_tension = (float(y[3 + link]), p.t, link + 1)
        if p.target < len(self.s.pickup):
            pk = self.s.pickup[p.target]
            self.closest[p.target] = min(self.closest[p.target], math.hypot(y[0] - pk.x, y[1] - pk.h))
        clearance = y[1] - float(self.ground(y[0])[0])
        self.min_clearance = min(self.min_clearance, clearance)
        if log:
            self.samples.append(np.concatenate([[p.t, u, clearance, p.mass], y[:3], p.x]))
            if self.observer:
                self.observer.sample(dict(zip(self.columns, map(float, self.samples[-1]))))

    @property
    def columns(self) -> list[str]:
        """The trajectory's columns: time, u_reel, the tip's clearance, the tip's mass (kg)
        with its payloads, its position, the tow-point tension and the truth's states."""
        return ["time", "u_reel", "clearance", "mass", "x_tip", "h_tip", "tension", *self.plant.fmu.state_names]

    # ------------------------------------------------------------ planning

    def _update_wind(self, x_hat: np.ndarray) -> None:
        """The uniform wind that best explains how the estimate moved since the last
        re-plan: the planner's prediction over that interval from the last estimate under
        the control flown, against the estimate now (the model's tips compared, so the
        geometric offset cancels), by least squares in the wind, moved towards by
        WIND_GAIN. Across a capture it is left as it is."""
        p, last, applied = self.plant, self.last_estimate, self.applied
        self.last_estimate, self.applied = (p.t, x_hat, p.target), applied[-1:]
        if last is None or last[2] != p.target or len(applied) < 2 or p.t - last[0] < 1e-6:
            return
        t, u = np.array(applied).T
        table = ControlTable(("u_reel",), t, u[:, None])
        w = self.wind_estimate
        tips = [self.planner.tip_motion(self.planner.predict(last[1], table, last[0], p.t, p.mass, wind), p.mass)
                for wind in (w, w + WIND_STEP_MPS)]
        weight = np.array([1.0, 1.0, p.t - last[0], p.t - last[0]])
        sensitivity = (tips[1] - tips[0]) / WIND_STEP_MPS * weight
        innovation = (self.planner.tip_motion(x_hat, p.mass) - tips[0]) * weight
        dw = float(sensitivity @ innovation / max(sensitivity @ sensitivity, 1e-12))
        self.wind_estimate = float(np.clip(w + WIND_GAIN * dw, -WIND_MAX_MPS, WIND_MAX_MPS))

    def _aimed(self, x_hat: np.ndarray, x_start: np.ndarray, to_capture_s: float,
               count: int | None = None) -> Scenario:
        """The remaining problem from x_start aimed for the offset between the model's tip
        at the estimate and the truth's, extrapolated at its present rate (the tips'
        velocity difference) to the coming capture, for at most OFFSET_HORIZON_S; its
        clearance no more than the start can keep (see _start_clearance)."""
        model = self.planner.tip_motion(x_hat, self.plant.mass)
        offset = model - self.plant.outputs(list(TIP))
        ahead = offset[:2] + offset[2:] * min(max(to_capture_s, 0.0), OFFSET_HORIZON_S)
        self.aim_offset = ahead
        return self.planner.remaining(self.plant.target, self.plant.mass, ahead, offset[:2], self.wind_estimate,
                                      count, self._start_clearance(x_start, offset[0]))

    def _start_clearance(self, x_start: np.ndarray, dx: float) -> float:
        """The clearance the model's tip has at the start, less what it loses in
        CLEARANCE_LOOKAHEAD_S at its present sink rate and CLEARANCE_MARGIN_M: a problem
        that asks more is infeasible from its first point (a tip pushed down by wind the
        planner does not know), so its clearance is lowered to this, and kept hard."""
        x, h, _, vh = self.planner.tip_motion(x_start, self.plant.mass)
        ground = float(self.ground(x - dx)[0])
        return h - ground + min(vh, 0.0) * CLEARANCE_LOOKAHEAD_S - CLEARANCE_MARGIN_M

    def first_plan(self) -> Plan:
        x_hat = self.estimate()
        s = self._aimed(x_hat, x_hat, 0.0)
        res = self.planner.solve(s, x_hat, None, self.s.solver.max_iterations, self.s.solver.max_wall_s)
        if not res.ipopt.converged:
            raise RuntimeError(f"the first plan failed: {res.ipopt.status_message}")
        return res.plan

    def replan(self, flown: Plan) -> Replan:
        """A re-plan at the plant's time (see the module's rules), the cyclic garbage
        collector held off while it runs (see _collector_held)."""
        with _collector_held():
            return self._replan(flown)

    def _replan(self, flown: Plan) -> Replan:
        p, o = self.plant, self.o
        end_game = self.in_end_game(flown)
        latency = o.cadence(end_game)[1]
        t_k, t_plan = p.t, p.t + latency
        event = flown.phases[0].t[-1]
        if event - t_plan < MIN_PHASE_LEFT_S:
            return Replan(t_k, None, 0.0, 0, "committed")
        started = time.perf_counter()
        x_hat = self.estimate()
        self._update_wind(x_hat)
        ahead = np.linspace(t_k, t_plan, 9)
        x = self.planner.predict(x_hat, ControlTable(("u_reel",), ahead, np.asarray(flown.control(ahead))[:, None]),
                                 t_k, t_plan, p.mass, self.wind_estimate)
        try:
            s = self._aimed(x_hat, x, event - t_k, 1 if end_game else None)
        except ScenarioError as e:
            return Replan(t_k, None, time.perf_counter() - started, 0, "failed", message=f"cannot aim: {e}",
                          wind_estimate_mps=self.wind_estimate)
        carried = self.carried
        if carried is not None and (carried.event_times[0] <= t_plan or
                                    not (end_game or len(carried.phases) == len(flown.phases))):
            carried = None
        start = (carried or flown).after(t_plan)
        if end_game:
            start = Plan(start.phases[:1], start.control_kind, None, start.controls, start.steps_per_interval)
        outcome, res, iterations, message, self.carried = "failed", None, 0, "", None
        attempts = [(False, o.replan_iterations, HARD_SHARE if end_game else 1.0), (True, o.fallback_iterations, 1.0)]
        for soft, cap, share in attempts:
            if o.replan_timing == "latency":
                left = self.s.solver.max_wall_s
            else:
                left = share * latency - (time.perf_counter() - started) - SETUP_S
                if left < MIN_SOLVE_S:
                    break
            try:
                trial = self.planner.solve(s, x, start, cap, left, soft)
            except (ScenarioError, FMUError, ValueError):
                continue
            iterations += trial.ipopt.iterations
            message = trial.ipopt.status_message
            if _usable(trial):
                outcome, res = ("fallback" if soft else "optimal" if trial.ipopt.converged else "feasible"), trial
                break
            if not soft and _progressed(trial):
                self.carried = trial.plan.shifted(t_plan)
        wall = time.perf_counter() - started
        if res is None:
            return Replan(t_k, None, wall, iterations, "failed", message=message, wind_estimate_mps=self.wind_estimate)
        plan = res.plan.shifted(t_plan)
        if end_game:
            plan = _spliced(plan, flown)
        return Replan(t_k, t_k + o.compute_s(wall, latency), wall, iterations, outcome, float(res.J), plan, message,
                      self.wind_estimate, self.tip_path(plan))

    def in_end_game(self, flown: Plan) -> bool:
        """Whether the flown plan's capture is within END_GAME_S."""
        return flown.phases[0].t[-1] - self.plant.t < END_GAME_S

    def tip_path(self, plan: Plan) -> tuple[tuple[float, float], ...]:
        """The truth's tip as the plan expects it at its nodes: the model's, less the aim offset."""
        path = []
        for ph, mass in zip(plan.phases, self.masses_from(self.plant.target)):
            self.planner.fmu.set_tunable({"m_end": mass})
            path += [tuple(map(float, self.planner.tip_motion(x, mass)[:2] - self.aim_offset)) for x in ph.x]
        return tuple(path)

    def masses_from(self, target: int) -> list[float]:
        """The tip's mass in each phase from `target` on, kg."""
        masses, m = [], self.plant.mass
        for pk in self.s.pickup[target:]:
            masses.append(m)
            m += pk.payload_mass
        return masses


def _usable(res: OCPResult) -> bool:
    """Converged, or stopped by its budget at a feasible point (a plan that flies, if not
    the best one)."""
    last = res.ipopt.history[-1] if res.ipopt.history else None
    return res.ipopt.converged or (last is not None and not last.restoration and last.inf_pr <= FEASIBLE_INF_PR)


def _progressed(res: OCPResult) -> bool:
    """A solve stopped short that ended no less feasible than it began, outside restoration:
    its iterate is a better start for the next re-plan than the flown plan (the work of a
    re-plan that ran out of time is not lost)."""
    h = res.ipopt.history
    return len(h) > 1 and not h[-1].restoration and h[-1].inf_pr <= h[0].inf_pr


def _passed(flown: Plan, capture: TargetPass) -> Plan:
    """The flown plan after the tip passed its next target: the next phases, moved to begin
    at that time (the last phase's end control held if none is left)."""
    if len(flown.phases) == 1:
        return flown
    rest = flown.from_phase(1)
    return rest.shifted(capture.time_s - rest.phases[0].t[0])


def _control(plan: Plan) -> Callable[[float], float]:
    """u_reel(t) of the plan, fast for one time at a time (the plant asks at every step)."""
    t, u = reel_table(plan)
    return lambda at: float(np.interp(at, t, u))


def _percentile(values: list[float], q: float) -> float:
    return float(np.percentile(values, q)) if values else math.nan


def _summary(f: _Flight, wall_s: float) -> dict:
    s, p = f.s, f.plant
    passed = {c.target: c for c in p.captures}
    attempted = f.replans  # every re-plan recorded was attempted ("committed" ones are not recorded)
    walls = [r.wall_s for r in attempted]
    trajectory = np.array(f.samples)
    return {
        "scenario": s.name,
        "open_loop": f.o.open_loop,
        "captured": [bool(k in passed and passed[k].captured) for k in range(len(s.pickup))],
        "miss_m": [passed[k].miss_m if k in passed else f.closest[k] for k in range(len(s.pickup))],
        "capture_time_s": [passed[k].time_s if k in passed else None for k in range(len(s.pickup))],
        "min_clearance_m": f.min_clearance,
        "ground_strike": p.ground_strike_s is not None,
        "ground_strike_s": p.ground_strike_s,
        "J_flown": f.J_flown,
        "peak_tension_N": f.peak_tension[0],
        "peak_tension_s": f.peak_tension[1],
        "peak_tension_link": f.peak_tension[2],
        "replans": len(attempted),
        "replan_failures": sum(r.outcome == "failed" for r in attempted),
        "replan_fallbacks": sum(r.outcome == "fallback" for r in attempted),
        "replan_feasible_only": sum(r.outcome == "feasible" for r in attempted),
        "replan_s_median": _percentile(walls, 50),
        "replan_s_p95": _percentile(walls, 95),
        "replan_s_max": max(walls, default=math.nan),
        "realtime_ok": all(w <= f.o.replan_every_s for w in walls),
        "truth_links": f.o.truth_links,
        "flight_s": float(trajectory[-1, 0]) if len(trajectory) else 0.0,
        "wall_s": wall_s,
    }


def _fly(f: _Flight) -> Plan:
    """Flies until every target is passed (or AFTER_LAST_S past the flown plan's end);
    returns the first plan."""
    o, p, targets = f.o, f.plant, len(f.s.pickup)
    first = flown = f.first_plan()
    if f.observer:
        f.observer.first_plan(first, f.tip_path(first))
    p.set_control(_control(flown))
    f._record(log=True)
    next_replan, k = o.replan_every_s, 0
    per_log = round(LOG_SAMPLE_S / TENSION_SAMPLE_S)
    while p.target < targets and p.t < flown.event_times[-1] + AFTER_LAST_S:
        t_next = (k + 1) * TENSION_SAMPLE_S
        if f.pending is not None:
            t_next = min(t_next, f.pending[0])
        passed = p.advance(t_next)
        if passed is not None:
            flown, f.pending, f.carried, next_replan = _passed(flown, passed), None, None, p.t
            p.set_control(_control(flown))
            f.tell(f"t = {p.t:6.2f} s: target {passed.target + 1} {'captured' if passed.captured else 'missed'}, "
                   f"{passed.miss_m:.3f} m")
        if f.pending is not None and p.t >= f.pending[0] - 1e-12:
            flown, f.pending = f.pending[1], None
            p.set_control(_control(flown))
        if p.t >= t_next - 1e-12:
            k += 1
            f._record(log=k % per_log == 0)
        if not o.open_loop and f.pending is None and p.target < targets and p.t >= next_replan - 1e-12:
            r = f.replan(flown)
            if r.outcome != "committed":
                f.record_replan(r)
            if r.takes_over_s is not None:
                f.pending = (r.takes_over_s, r.plan)
            every, latency = o.cadence(f.in_end_game(flown))
            next_replan = r.t_s + every * max(1, math.ceil(o.compute_s(r.wall_s, latency) / every - 1e-9))
    f._record(log=True)
    return first


class FlightObserver(Protocol):
    """What a flight tells as it goes (a log writer, a display)."""

    def first_plan(self, plan: Plan, tip_path: tuple) -> None: ...

    def sample(self, row: dict) -> None: ...

    def replan(self, replan: Replan) -> None: ...


@contextmanager
def _collector_held():
    """The cyclic garbage collector off for the block, on again after it (if it was on): a
    full collection in a flight's process, with its many objects, takes a good part of a
    re-plan's budget (docs/benchmarks.md, "Guidance") and would land in the measured time of
    whichever re-plan it fell in. It runs at the next allocation after the block instead,
    outside the re-plans' budgets."""
    was_on = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if was_on:
            gc.enable()


def fly(s: Scenario, wind: ActualWind = ActualWind(), options: GuidanceOptions = GuidanceOptions(),
        progress: Callable[[str], None] | None = None, observer: FlightObserver | None = None) -> FlightResult:
    """Flies the scenario's manoeuvre through the actual wind on the truth plant, guided
    (or open loop), and measures it; progress gets a line per event and re-plan, the
    observer every logged sample and re-plan as they happen."""
    for name, value, kind in (("scenario", s, Scenario), ("wind", wind, ActualWind), ("options", options,
                                                                                      GuidanceOptions)):
        if not isinstance(value, kind):
            raise TypeError(f"fly: {name} must be a towcable.{kind.__name__}, got {type(value).__name__}")
    started = time.perf_counter()
    f = _Flight(s, wind, options, progress, observer)
    try:
        first = _fly(f)
    finally:
        f.plant.close()
        f.planner.close()
    trajectory = np.array(f.samples)
    columns = {name: trajectory[:, i].tolist() for i, name in enumerate(f.columns)}
    return FlightResult(s, wind, options, _summary(f, time.perf_counter() - started), columns, tuple(f.replans),
                        first)
