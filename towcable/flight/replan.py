"""The re-plans of a guided flight: how one ended (ReplanOutcome), its record (Replan), and
the re-planner that makes the flight's plans by the loop's rules (towcable.flight.guidance says
them): from the estimate, aimed for the tip's offset, in the fitted wind, the hard
problem first and the closest plan after."""

from __future__ import annotations

import gc
import math
import time
from contextlib import contextmanager
from dataclasses import dataclass, fields, replace
from enum import StrEnum
from typing import Callable, Iterator

import numpy as np

from towcable.flight.abort import Abort, GoAround, go_around
from towcable.flight.estimate import WindFit
from towcable.fmi import FMUError
from towcable.fmi.integrator import ControlTable
from towcable.flight.guidance_options import GuidanceOptions
from towcable.optimizer.plan import PhasePlan, Plan
from towcable.optimizer.ocp_solver import OCPResult
from towcable.flight.planner import Planner
from towcable.problem.scenario import Scenario, ScenarioError
from towcable.problem.terrain import ground_height
from towcable.planning.standalone import reel_table
from towcable.flight.truth_plant import Measurement, Readout

MIN_PHASE_LEFT_S = 0.2
# Of an end-game re-plan's wall-time budget (the latency), the hard attempt's; the fallback has the rest.
# Before the end game the hard attempt has it all (the fallback only what an infeasible one leaves):
# there the hard conditions can be met, and a re-plan stopped short carries its progress over.
HARD_SHARE = 0.7
END_GAME_S = 6.0  # this close to the flown plan's capture a re-plan solves the current phase alone
# The end game's wind is held this long after its capture, s: the snatch rings the elastic line and the
# filter reads it as wind (in a campaign flight its uniform wind ran from +2.5 to +9.6 m/s in 1.5 s).
WIND_HOLD_AFTER_CAPTURE_S = 4.0
FEASIBLE_INF_PR = 1e-4  # IPOPT's (scaled) constraint violation at most, for a stopped solve's plan to be flown
CLEARANCE_LOOKAHEAD_S = 0.5  # see Replanner._start_clearance
CLEARANCE_MARGIN_M = 0.05
OFFSET_HORIZON_S = 2.0  # the tip offset's rate is trusted this far ahead
SWALLOWED = (ScenarioError, FMUError, ValueError)  # what ends an attempt, not the flight
REJOIN_LEAD_S = 2.0  # a rejoin plans from the estimate this far ahead, the go-around flown meanwhile
REJOIN_MIN_LEAD_S = 4.0  # nor for a capture less than this after where it would plan from: too late to aim there
TIME_EPS_S = 1e-9  # node times closer than this are one
UNSAFE_HORIZON_S = 2.0  # how far ahead a flown plan that strikes the ground is given up for (see _go_around_due)


class FirstPlanError(ValueError):
    """No plan from the start could be made: the flight cannot begin (said in a line)."""


class ReplanOutcome(StrEnum):
    """How a re-plan ended, as its logs and JSON say it."""

    OPTIMAL = "optimal"  # the terminal conditions met, converged
    FEASIBLE = "feasible"  # the terminal conditions met, stopped by its budget at a feasible point
    FALLBACK = "fallback"  # the closest plan (the current phase's terminal conditions as penalties)
    FAILED = "failed"  # no plan: the flown one goes on
    COMMITTED = "committed"  # none made, the tip being too near its capture (not recorded)
    ABORTED = "aborted"  # the pickup given up: its plan the go-around (towcable.flight.abort), `abort` says why
    REJOINED = "rejoined"  # during a go-around, a plan for the pickups from the next one on


@dataclass(frozen=True)
class Replan:
    """One re-plan: when it was asked for, when its plan took over (None: it did not), its
    wall time (s), IPOPT iterations over both attempts, how it ended, and the errors that
    stopped any of its attempts (or its aiming), each with its message."""

    t_s: float
    takes_over_s: float | None
    wall_s: float
    iterations: int
    outcome: ReplanOutcome
    J: float = math.nan
    plan: Plan | None = None
    message: str = ""  # IPOPT's last word
    wind_estimate_mps: float = 0.0  # the uniform wind the planner assumed
    tip_path: tuple = ()  # ((x, h), ...) m, in 3-D ((x, y, h), ...): the tip the plan expects at its nodes
    errors: tuple[str, ...] = ()
    wind_sigma_mps: float | None = None  # the estimator's 1-sigma of that wind (None: a fit, without one)
    abort: Abort | None = None  # why the pickup was given up (outcome ABORTED alone)
    tip_mass_kg: float | None = None  # the tip's mass the plan was made for, the estimator's (None: the belief)

    def to_dict(self) -> dict:
        apart = ("plan", "tip_path", "errors", "abort")
        d = {f.name: getattr(self, f.name) for f in fields(self) if f.name not in apart
             and not (f.name in ("wind_sigma_mps", "tip_mass_kg") and getattr(self, f.name) is None)}
        return {**d, "outcome": self.outcome.value, "plan": None if self.plan is None else self.plan.to_dict(),
                "tip_path": [list(p) for p in self.tip_path], "errors": list(self.errors),
                **({} if self.abort is None else {"abort": self.abort.to_dict()})}

    @classmethod
    def from_dict(cls, d: dict) -> "Replan":
        return cls(**{**d, "outcome": ReplanOutcome(d["outcome"]),
                      "abort": None if d.get("abort") is None else Abort.from_dict(d["abort"]),
                      "plan": None if d.get("plan") is None else Plan.from_dict(d["plan"]),
                      "tip_path": tuple(tuple(p) for p in d.get("tip_path", ())),
                      "errors": tuple(d.get("errors", ()))})


@dataclass(frozen=True)
class _Attempts:
    """What a re-plan's attempts came to: the solve to fly (None: none) and how it ended,
    IPOPT's iterations over all and its last word, and the errors that stopped any."""

    result: OCPResult | None
    outcome: ReplanOutcome
    iterations: int
    message: str
    errors: tuple[str, ...]


@dataclass(frozen=True)
class _GoAroundPath:
    """A go-around, the truth's tip path it expects (x, h; m) and that path's lowest height above the terrain, m."""

    go: GoAround
    tip_path: tuple[tuple[float, ...], ...]
    lowest_m: float


class Replanner:
    """Makes a flight's plans on the planner: the first, and each re-plan at the readout's
    time. It knows the truth by the readout alone, and the tip's mass by its own belief
    (the planning scenario's). It holds what one re-plan hands the next: the wind fit (of
    an estimator that finds no wind), and the iterate of a solve stopped short (carried).
    measure: the estimate (default: the readout's measured state)."""

    def __init__(self, scenario: Scenario, options: GuidanceOptions, planner: Planner, readout: Readout,
                 measure: Callable[[], Measurement] | None = None):
        self.scenario, self.options, self.planner, self.readout = scenario, options, planner, readout
        self.measure = readout.measure if measure is None else measure
        self.ground = ground_height(scenario.terrain, scenario.cable.dims)  # (x, y) -> m
        self.axes = 3 if scenario.cable.dims == 3 else 2  # the tip's position components: x, h or x, y, h
        self.wind = WindFit(planner) if measure is None else None
        self.wind_mps, self.wind_sigma_mps = 0.0, None  # the estimated wind, and its 1-sigma (m/s)
        # The wind the re-planned problems assume and its 1-sigma: the estimate's, or the end game's held one.
        self.plan_wind_mps, self.plan_wind_sigma_mps = 0.0, None
        self.held_wind: tuple[float, float | None] | None = None  # the end game's wind, m/s, and 1-sigma
        self.mass_estimate: float | None = None  # the estimator's tip mass, kg (None: it gives none)
        self.carried: Plan | None = None  # a failed re-plan's last iterate, the next one's start
        self.failures = 0  # consecutive failed re-plans
        self.estimate: tuple[float, Measurement] | None = None  # the last re-plan's time (s) and estimate

    def first_plan(self) -> tuple[Plan, np.ndarray]:
        """The plan from the start, and the offset (x, h; m) of the model's tip it aims for;
        one that fails within the winch's limits is refused with what it would need."""
        measured = self.measure()
        self.mass_estimate = measured.tip_mass_kg
        problem, offset = self._aimed(measured, measured.x_hat, 0.0)
        solver = self.scenario.solver
        solved = self.planner.solve(problem, measured.x_hat, None, solver.max_iterations, solver.max_wall_s)
        if not solved.ipopt.converged:
            self._refuse_limits(problem, measured.x_hat)
            raise FirstPlanError(f"the first plan failed: {solved.ipopt.status_message}")
        return solved.plan, offset

    def _refuse_limits(self, problem: Scenario, x: np.ndarray) -> None:
        """Refuses, naming the limit and what the plan would need, a first plan that the
        winch's limits alone keep from being made: the same problem without them is solved,
        and its peak reel acceleration and rate compared with them."""
        solver = self.scenario.solver
        free = problem.replace({"solver.u_reel_max": math.inf, "solver.l1_dot_max": math.inf})
        solved = self.planner.solve(free, x, None, solver.max_iterations, solver.max_wall_s)
        if not solved.ipopt.converged:
            return
        rate = self.planner.state_names.index("l1_dot")
        needs = (("u_reel_max_mps2 (--u-reel-max)", "|u_reel|", "m/s^2", problem.solver.u_reel_max,
                  float(np.max(np.abs(reel_table(solved.plan)[1])))),
                 ("reel_rate_max_mps (--reel-rate-max)", "|reel rate|", "m/s", problem.solver.l1_dot_max,
                  max(float(np.max(np.abs(phase.x[:, rate]))) for phase in solved.plan.phases)))
        over = [f"{name} = {limit:g} {unit}: the plan needs {what} up to {peak:.1f} {unit}"
                for name, what, unit, limit, peak in needs if peak > limit]
        if over:
            raise ValueError(f"the first plan cannot be made within the winch's limits: {'; '.join(over)}")

    def passed_target(self) -> None:
        """The tip passed a target: an iterate carried over no longer fits what remains."""
        self.carried = None

    def replan(self, flown: Plan) -> Replan:
        """A re-plan at the readout's time (see the loop's rules), the cyclic garbage collector
        held off while it runs (see _collector_held)."""
        with _collector_held():
            replan = self._replan(flown)
        if replan.outcome == ReplanOutcome.FAILED:
            self.failures += 1
        elif replan.outcome != ReplanOutcome.COMMITTED:
            self.failures = 0
        return replan

    def abort(self, replan: Replan, flown: Plan) -> Abort | None:
        """Why the pickup should be given up after this re-plan (None: it should not): in the
        end game, too many consecutive failures (options.abort_after_failures); its plan's
        predicted tip clearance above terrain + terrain.clearance, along the current phase,
        less the margin (options.abort_margin_m, plus abort_sigmas times the tip height's
        1-sigma if the estimator gives one) negative; or, after a failure, the last re-plan
        from which a go-around clears the terrain, or a flown plan expected lower than a
        go-around (options.last_safe_go_around, _go_around_due)."""
        options = self.options
        predicted = None if replan.plan is None else self._predicted_clearance(replan)
        margin = None
        if options.abort_margin_m is not None:
            margin = options.abort_margin_m + self._sigma_margin()
        if 0 < options.abort_after_failures <= self.failures and self.in_end_game(flown):
            return Abort("failures", self.failures, predicted, margin)
        if predicted is not None and margin is not None and predicted - margin < 0.0:
            return Abort("clearance", self.failures, predicted, margin)
        if options.last_safe_go_around and replan.outcome == ReplanOutcome.FAILED:
            reason = self._go_around_due(replan, flown)
            if reason is not None:
                return Abort(reason, self.failures, predicted, self._go_around_floor())
        return None

    def _go_around_floor(self) -> float:
        """The lowest tip height above the terrain a go-around may expect, m: the sigma
        margin (a plan flies along terrain + terrain.clearance on purpose, and so does a
        go-around begun there; what it must not do is strike)."""
        return self._sigma_margin()

    def _go_around_due(self, replan: Replan, flown: Plan) -> str | None:
        """Whether to go around after this failed re-plan, and why: "last-safe" if a
        go-around now keeps the tip above the floor (_go_around_floor) and one begun a re-plan
        interval later would not; "unsafe-plan" if neither would and the flown plan is expected
        to bring the tip to the ground (within the sigma margin) within UNSAFE_HORIZON_S and
        lower than the go-around now (else going around buys nothing, and later re-plans may
        still find a plan)."""
        t_go, floor = self._go_around_start(replan, flown), self._go_around_floor()
        every = self.options.cadence(self.in_end_game(flown))[0]
        now = self._go_around_from(t_go, flown).lowest_m
        if now >= floor:
            return "last-safe" if self._go_around_from(t_go + every, flown).lowest_m < floor else None
        soon = self._flown_lowest(flown, t_go, t_go + UNSAFE_HORIZON_S)
        return "unsafe-plan" if soon < min(now, self._sigma_margin()) else None

    def _flown_lowest(self, flown: Plan, t_from: float, t_to: float) -> float:
        """The lowest tip height above the terrain the truth's tip is expected at, at the
        flown plan's current-phase nodes from t_from to t_to (s, and at both), from the last
        estimate, m."""
        t_k, measured = self.estimate
        t_to = min(t_to, float(flown.phases[0].t[-1]))
        inner = [t for t in flown.phases[0].t if t_from + TIME_EPS_S < t < t_to - TIME_EPS_S]
        times = [t_from, *inner, *([t_to] if t_to > t_from + TIME_EPS_S else [])]
        offset = self._offset(measured)
        x, lowest = self._predicted(measured.x_hat, flown, t_k, t_from), math.inf
        for a, b in zip(times, [*times[1:], None]):
            lowest = min(lowest, self.above_ground(self.planner.tip_motion(x, self.mass)[:self.axes] - offset))
            if b is not None:
                x = self._predicted(x, flown, a, b)
        return lowest

    def _sigma_margin(self) -> float:
        """abort_sigmas times the last estimate's tip-height 1-sigma, m (0 without one)."""
        sigma = None if self.estimate is None else self.estimate[1].tip_sigma_h_m
        return 0.0 if sigma is None else self.options.abort_sigmas * sigma

    def go_around(self, replan: Replan, flown: Plan, abort: Abort) -> Replan:
        """The go-around's record after the re-plan that gave up the pickup: it takes over
        when that re-plan's plan would have (the flown plan going on until then); its abort
        with the lowest tip height above the terrain and the peak tension it expects."""
        t_go = self._go_around_start(replan, flown)
        back = self._go_around_from(t_go, flown)
        return Replan(self.estimate[0], t_go, replan.wall_s, 0, ReplanOutcome.ABORTED, plan=back.go.plan,
                      wind_estimate_mps=self.wind_mps, tip_path=back.tip_path, wind_sigma_mps=self.wind_sigma_mps,
                      abort=replace(abort, go_around_clearance_m=back.lowest_m,
                                    go_around_peak_tension_N=back.go.peak_tension_N,
                                    go_around_u_reel_mps2=back.go.u_reel_mps2), tip_mass_kg=self.mass_estimate)

    def _go_around_start(self, replan: Replan, flown: Plan) -> float:
        """When a go-around after this re-plan takes over, s: when its plan would have."""
        latency = self.options.cadence(self.in_end_game(flown))[1]
        return self.estimate[0] + self.options.compute_s(replan.wall_s, latency)

    def _go_around_from(self, t_go: float, flown: Plan) -> "_GoAroundPath":
        """The go-around begun at t_go (s), the flown plan going on until then from the last
        estimate: the reel back to the scenario's initial length at the winch's limits (gentler
        if its predicted tensions leave the scenario's bounds), the truth's tip path it expects
        and that path's lowest height above the terrain (m)."""
        t_k, measured = self.estimate
        x = self._predicted(measured.x_hat, flown, t_k, t_go)
        solver, options = self.scenario.solver, self.options
        limits = (min(solver.u_reel_max, options.u_reel_max_mps2), min(solver.l1_dot_max, options.reel_rate_max_mps))
        bounds = (solver.tension_min, min(solver.tension_max, self.scenario.cable.breaking_load_N))
        back = go_around(self.planner, x, t_go, self.mass, self.wind_mps, self.scenario.cable.l1_initial, limits,
                         bounds)
        path = self.tip_path(back.plan, self._offset(measured))
        return _GoAroundPath(back, path, min(map(self.above_ground, path)))

    def _offset(self, measured: Measurement) -> np.ndarray:
        """The model's tip less the truth's as measured, now (x, h; in 3-D x, y, h; m)."""
        return self.planner.tip_motion(measured.x_hat, self.mass)[:self.axes] - measured.tip[:self.axes]

    def above_ground(self, position) -> float:
        """A tip position's height above the ground under it, m (x, h; in 3-D x, y, h)."""
        return float(position[-1]) - self.ground(position[0], position[1] if self.axes == 3 else 0.0)

    def may_rejoin(self, first: Plan) -> bool:
        """Whether a rejoin may still aim at the next pickup: its capture, as the first plan
        times it (the aircraft flies the same track at the same speed), at least
        REJOIN_MIN_LEAD_S after where the rejoin would plan from."""
        return first.event_times[self.readout.target] - (self.readout.t + REJOIN_LEAD_S) >= REJOIN_MIN_LEAD_S

    def rejoin(self, flown: Plan, first: Plan) -> Replan:
        """During a go-around (the flown plan): a plan for the pickups from the next one on,
        from the estimate predicted REJOIN_LEAD_S ahead along the go-around, warm from the
        go-around's own prediction up to that pickup's capture as the first plan times it,
        then the first plan's later phases (rejoin_start), with the iterations a flight
        computer makes in that lead at the re-plans' rate; FAILED if it does not converge
        (the go-around goes on)."""
        with _collector_held():
            t_k, started = self.readout.t, time.perf_counter()
            measured = self._take_estimate(t_k)
            t_plan = t_k + REJOIN_LEAD_S
            x = self._predicted(measured.x_hat, flown, t_k, t_plan)
            latency = self.options.cadence(False)[1]
            iterations = min(self.scenario.solver.max_iterations,
                             math.floor(REJOIN_LEAD_S / max(latency, 1e-3) * self.options.replan_iterations))
            budget = REJOIN_LEAD_S if self.options.replan_timing == "wall" else self.scenario.solver.max_wall_s
            errors: tuple[str, ...] = ()
            try:
                problem, offset = self._aimed(measured, x, math.inf)
                start = rejoin_start(flown, first, self.readout.target, t_plan)
                solved = self.planner.solve(problem, x, start, iterations, budget)
            except SWALLOWED as e:
                solved, errors = None, (f"rejoin: {type(e).__name__}: {e}",)
        wall = time.perf_counter() - started
        if solved is None or not solved.ipopt.converged:
            self.failures += 1
            return Replan(t_k, None, wall, 0 if solved is None else solved.ipopt.iterations, ReplanOutcome.FAILED,
                          message="" if solved is None else solved.ipopt.status_message,
                          wind_estimate_mps=self.wind_mps, errors=errors, wind_sigma_mps=self.wind_sigma_mps,
                          tip_mass_kg=self.mass_estimate)
        self.failures = 0
        plan = solved.plan.shifted(t_plan)
        return Replan(t_k, t_k + self.options.compute_s(wall, REJOIN_LEAD_S), wall, solved.ipopt.iterations,
                      ReplanOutcome.REJOINED, float(solved.J), plan, solved.ipopt.status_message, self.wind_mps,
                      self.tip_path(plan, offset), (), self.wind_sigma_mps, tip_mass_kg=self.mass_estimate)

    def _predicted_clearance(self, replan: Replan) -> float:
        """The lowest tip clearance above terrain + terrain.clearance along the current phase
        of the re-plan's expected tip path, m."""
        nodes = len(replan.plan.phases[0].x)
        terrain = self.scenario.terrain
        return min(map(self.above_ground, replan.tip_path[:nodes])) - terrain.clearance

    def in_end_game(self, flown: Plan) -> bool:
        """Whether the flown plan's capture is within END_GAME_S."""
        return flown.phases[0].t[-1] - self.readout.t < END_GAME_S

    def tip_path(self, plan: Plan, offset: np.ndarray) -> tuple[tuple[float, ...], ...]:
        """The truth's tip as the plan expects it at its nodes: the model's, less the aim
        offset (x, h; in 3-D x, y, h; m)."""
        path = []
        for phase, mass in zip(plan.phases, self._masses_from(self.readout.target)):
            path += [tuple(map(float, self.planner.tip_motion(x, mass)[:self.axes] - offset)) for x in phase.x]
        return tuple(path)

    def _replan(self, flown: Plan) -> Replan:
        readout = self.readout
        end_game = self.in_end_game(flown)
        latency = self.options.cadence(end_game)[1]
        t_k, t_plan = readout.t, readout.t + latency
        event = flown.phases[0].t[-1]
        if event - t_plan < MIN_PHASE_LEFT_S:
            return Replan(t_k, None, 0.0, 0, ReplanOutcome.COMMITTED)
        started = time.perf_counter()
        measured = self._take_estimate(t_k, end_game)
        x_hat = measured.x_hat
        x = self._predicted(x_hat, flown, t_k, t_plan)
        try:
            problem, offset = self._aimed(measured, x, event - t_k, 1 if end_game else None)
        except ScenarioError as e:
            return Replan(t_k, None, time.perf_counter() - started, 0, ReplanOutcome.FAILED,
                          wind_estimate_mps=self.plan_wind_mps, errors=(f"cannot aim: {e}",),
                          wind_sigma_mps=self.plan_wind_sigma_mps, tip_mass_kg=self.mass_estimate)
        start = self._start(flown, t_plan, end_game)
        self.carried = None
        tried = self._attempts(problem, x, start, t_plan, (latency, end_game), started)
        wall = time.perf_counter() - started
        if tried.result is None:
            return Replan(t_k, None, wall, tried.iterations, ReplanOutcome.FAILED, message=tried.message,
                          wind_estimate_mps=self.plan_wind_mps, errors=tried.errors,
                          wind_sigma_mps=self.plan_wind_sigma_mps, tip_mass_kg=self.mass_estimate)
        plan = tried.result.plan.shifted(t_plan)
        if end_game:
            plan = _spliced(plan, flown)
        return Replan(t_k, t_k + self.options.compute_s(wall, latency), wall, tried.iterations, tried.outcome,
                      float(tried.result.J), plan, tried.message, self.plan_wind_mps, self.tip_path(plan, offset),
                      tried.errors, self.plan_wind_sigma_mps, tip_mass_kg=self.mass_estimate)

    def _take_estimate(self, t: float, end_game: bool = False) -> Measurement:
        """The estimate at time t (s), kept as the last one, and what the planner assumes from
        it: the uniform wind (m/s, on the nominal), the estimator's with its sigma or if it
        finds none the fit to how the estimate moved, and the problems' (_hold_wind); the
        wind preview's table, if it gives one; and the tip's mass, the estimator's if it
        gives one."""
        measured = self.measure()
        self.estimate = (t, measured)
        self.mass_estimate = measured.tip_mass_kg
        if measured.wind_mps is None:
            self.wind.update(t, measured.x_hat, self.readout.target, self.mass)
            self.wind_mps = self.wind.mps
        else:
            self.wind_mps, self.wind_sigma_mps = measured.wind_mps, measured.wind_sigma_mps
        self._hold_wind(end_game)
        if measured.wind_preview:
            self.planner.preview(measured.wind_preview)
        return measured

    def _hold_wind(self, end_game: bool) -> None:
        """The re-planned problems' wind (and its sigma): the one taken on entering an end
        game, held through it and for WIND_HOLD_AFTER_CAPTURE_S after its capture
        (GuidanceOptions.end_game_wind_hold), else the estimate's. Predictions, go-arounds
        and the abort's decisions keep the estimate's."""
        passes = self.readout.passes
        after = bool(passes) and passes[-1].captured and self.readout.t - passes[-1].time_s < WIND_HOLD_AFTER_CAPTURE_S
        if not (self.options.end_game_wind_hold and (end_game or (after and self.held_wind is not None))):
            self.held_wind = None
        elif self.held_wind is None:
            self.held_wind = (self.wind_mps, self.wind_sigma_mps)
        self.plan_wind_mps, self.plan_wind_sigma_mps = self.held_wind or (self.wind_mps, self.wind_sigma_mps)

    def _predicted(self, x_hat: np.ndarray, flown: Plan, t_k: float, t_plan: float) -> np.ndarray:
        """The estimate at t_k predicted to t_plan (s) along the flown plan, in the fitted wind."""
        if t_plan <= t_k:
            return x_hat
        return self.planner.predict(x_hat, _control_between(flown, t_k, t_plan), t_k, t_plan, self.mass,
                                    self.wind_mps)

    def _start(self, flown: Plan, t_plan: float, end_game: bool) -> Plan:
        """A re-plan's start from t_plan (s): the iterate carried over if it still fits
        (its capture after t_plan, its phases the flown plan's, or the end game's one),
        else the flown plan; in the end game its current phase alone."""
        carried = self.carried
        if carried is not None and (carried.event_times[0] <= t_plan or
                                    not (end_game or len(carried.phases) == len(flown.phases))):
            carried = None
        start = (carried or flown).after(t_plan)
        if end_game:
            start = Plan(start.phases[:1], start.control_kind, None, start.controls, start.steps_per_interval)
        return start

    def _attempts(self, problem: Scenario, x: np.ndarray, start: Plan, t_plan: float, cadence: tuple[float, bool],
                  started: float) -> _Attempts:
        """The hard attempt, then (if it gave no plan to fly) the fallback, each within its
        share of the latency; a hard one stopped short with progress is carried over to the
        next re-plan. cadence: the latency (s) and whether in the end game."""
        options, (latency, end_game) = self.options, cadence
        iterations, message, errors = 0, "", []
        shares = ((False, options.replan_iterations, HARD_SHARE if end_game else 1.0),
                  (True, options.fallback_iterations, 1.0))
        for soft, cap, share in shares:
            left = self._time_left(share * latency, started)
            if left is None:
                break
            try:
                trial = self.planner.solve(problem, x, start, cap, left, soft)
            except SWALLOWED as e:
                errors.append(f"{'fallback' if soft else 'hard'} attempt: {type(e).__name__}: {e}")
                continue
            iterations += trial.ipopt.iterations
            message = trial.ipopt.status_message
            if _usable(trial):
                outcome = (ReplanOutcome.FALLBACK if soft else
                           ReplanOutcome.OPTIMAL if trial.ipopt.converged else ReplanOutcome.FEASIBLE)
                return _Attempts(trial, outcome, iterations, message, tuple(errors))
            if not soft and _progressed(trial):
                self.carried = trial.plan.shifted(t_plan)
        return _Attempts(None, ReplanOutcome.FAILED, iterations, message, tuple(errors))

    def _time_left(self, budget_s: float, started: float) -> float | None:
        """An attempt's wall-time cap (s) within budget_s of the re-plan started at
        `started` (perf_counter), or None if too little is left to start one; with latency
        timing, the scenario's cap (the iteration budgets bound it)."""
        if self.options.replan_timing == "latency":
            return self.scenario.solver.max_wall_s
        left = budget_s - (time.perf_counter() - started) - self.planner.setup_s
        return None if left < self.planner.min_solve_s else left

    def _aimed(self, measured: Measurement, x_start: np.ndarray, to_capture_s: float,
               count: int | None = None) -> tuple[Scenario, np.ndarray]:
        """The remaining problem from x_start aimed for the offset between the model's tip
        at the estimate and the truth's as measured, extrapolated at its present rate (the
        tips' velocity difference) to the coming capture, for at most OFFSET_HORIZON_S; its
        clearance no more than the start can keep (see _start_clearance). With it, that
        offset (x, h; in 3-D x, y, h; m)."""
        model = self.planner.tip_motion(measured.x_hat, self.mass)
        offset, k = model - measured.tip, self.axes
        ahead = offset[:k] + offset[k:] * min(max(to_capture_s, 0.0), OFFSET_HORIZON_S)
        problem = self.planner.remaining(self.readout.target, self.mass, ahead, offset[:k], self.plan_wind_mps,
                                         count, self._start_clearance(x_start, offset[:k]))
        return problem, ahead

    def _start_clearance(self, x_start: np.ndarray, offset: np.ndarray) -> float:
        """The clearance the model's tip has at the start above the ground under it (the
        terrain moved by the offset now), less what it loses in CLEARANCE_LOOKAHEAD_S at its
        present sink rate and CLEARANCE_MARGIN_M: a problem that asks more is infeasible from
        its first point (a tip pushed down by wind the planner does not know), so its
        clearance is lowered to this, and kept hard."""
        tip, k = self.planner.tip_motion(x_start, self.mass), self.axes
        moved = tip[:k] - np.append(offset[:k - 1], 0.0)  # the terrain moves across the ground alone
        return self.above_ground(moved) + min(float(tip[-1]), 0.0) * CLEARANCE_LOOKAHEAD_S - CLEARANCE_MARGIN_M

    @property
    def mass(self) -> float:
        """The tip's mass the planner plans with, kg: the estimator's at the last estimate if
        it gives one, else the belief: the planning scenario's body and the payloads of the
        targets captured (never the truth's)."""
        if self.mass_estimate is not None:
            return self.mass_estimate
        m = self.scenario.body.mass
        for passed in self.readout.passes:
            if passed.captured:
                m += self.scenario.pickup[passed.target].payload_mass
        return m

    def _masses_from(self, target: int) -> list[float]:
        """The tip's belief mass in each phase from `target` on, kg."""
        masses, m = [], self.mass
        for pickup in self.scenario.pickup[target:]:
            masses.append(m)
            m += pickup.payload_mass
        return masses


def _control_between(plan: Plan, t0: float, t1: float) -> ControlTable:
    """The plan's u_reel from t0 to t1 (s) exactly: on its own nodes between them, linear
    or constant per interval as the plan's control is."""
    inner = [t for phase in plan.phases for t in phase.t if t0 + TIME_EPS_S < t < t1 - TIME_EPS_S]
    t = np.unique(np.concatenate([[t0, t1], inner]))
    t = t[np.append(True, np.diff(t) > TIME_EPS_S)]  # one node where phases meet
    if plan.control_kind == "linear":
        return ControlTable(("u_reel",), t, np.asarray(plan.control(t)).reshape(len(t), -1))
    middle = 0.5 * (t[:-1] + t[1:])
    return ControlTable(("u_reel",), t, np.asarray(plan.control(middle)).reshape(len(middle), -1), constant=True)


def rejoin_start(go: Plan, first: Plan, target: int, t_from: float) -> Plan:
    """A rejoin's start from t_from (s) for the pickups from `target` on: the go-around's
    prediction up to that pickup's capture as the first plan times it (its state held past the
    go-around's end), in the first plan's control kind, then the first plan's later phases. A
    cold start would hold the reel rate it starts from, and at a go-around's 40 m/s reel the
    cable in to nothing within seconds."""
    phase, like = go.phases[0], first.phases[target].u
    t_to = first.event_times[target]
    inner = phase.t[(phase.t > t_from + TIME_EPS_S) & (phase.t < t_to - TIME_EPS_S)]
    t = np.concatenate([[t_from], inner, [t_to]])
    held = np.minimum(t, phase.t[-1])
    x = np.column_stack([np.interp(held, phase.t, column) for column in phase.x.T])
    at = t if first.control_kind == "linear" else 0.5 * (t[:-1] + t[1:])
    u = np.asarray(go.control(at), dtype=float).reshape((len(at),) + like.shape[1:])
    return Plan((PhasePlan(t, x, u), *first.phases[target + 1:]), first.control_kind, None, first.controls)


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


def _spliced(first: Plan, flown: Plan) -> Plan:
    """A plan of the current phase alone, followed by the flown plan's next phases, moved to
    begin where it ends."""
    rest = flown.from_phase(1)
    if not rest.phases:
        return first
    rest = rest.shifted(first.phases[0].t[-1] - rest.phases[0].t[0])
    return Plan((first.phases[0], *rest.phases), first.control_kind, None, first.controls,
                first.steps_per_interval)  # the steps the next re-plan of the current phase starts from


@contextmanager
def _collector_held() -> Iterator[None]:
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
