"""In-flight guidance: the truth plant (towcable.flight.truth_plant) flown under the planner's
reel control, re-planned (towcable.flight.replan) every replan_every_s from the estimated state
(towcable.flight.estimate) on the planner (towcable.flight.planner: by default its rigid model in the
nominal wind, which knows nothing of the actual one), and measured (towcable.flight.flight_summary).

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
  if both fail, the flown plan goes on and the re-plan counts as failed. An error that ends
  an attempt (or the aiming) ends it alone, its message kept in the re-plan's record.
- Aiming: the targets and the terrain move by the offset of the model's tip from the
  truth's, extrapolated to the capture; the planner's wind is the nominal one plus a
  uniform wind fitted to how the estimate moved; the clearance asked is no more than the
  start can keep; the reel acceleration is bounded by the winch's limit.
- End game: within END_GAME_S (towcable.flight.replan) of the flown plan's capture, a re-plan
  solves the current phase alone, every end_game_every_s; none starts within
  MIN_PHASE_LEFT_S of it (the tip is committed).
- When the tip passes a target (captured or not), the flown plan's next phases move to
  begin there, and a re-plan follows at once. When it strikes the ground, the flight ends.
- Abort: after abort_after_failures consecutive failed re-plans in the end game, a plan
  whose predicted tip clearance less the margin is negative, or a failed re-plan after which
  a go-around would come too late (Replanner.abort), the pickup is given up: the
  go-around (towcable.flight.abort) takes over when that re-plan's plan would have, and no
  re-plan follows while it flies.
- Rejoin: while a go-around flies, from when it takes over, a rejoin (Replanner.rejoin)
  plans the pickups from the next one on, the one given up included while the tip has not
  passed it; each attempt is due when the last one would have ended. The first that
  converges takes over and ends the go-around, the pickup it aims at no longer given up
  (but a pickup given up again after a rejoin stays given up). A pickup whose capture comes
  too soon for a rejoin (Replanner.may_rejoin) is given up, and the rejoins go on for the
  next once the tip has passed it.
- Truth and belief: the truth plant is built from the truth's scenario, the planner and
  every re-plan from the planning one; the guidance knows the truth through its readout
  alone (the measured state, or with options.estimator "ekf" the signals its sensors sample
  for the filter (towcable.flight.filter_estimate), and the targets passed), the tip's mass
  by its own belief."""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Callable, Protocol

import numpy as np

from towcable.flight.abort import Abort
from towcable.flight.actual_wind import ActualWind
from towcable.flight.estimate import StateEstimator
from towcable.flight.filter_estimate import FilterEstimator, TipTrack
from towcable.flight.wind_preview import WindTrack
from towcable.flight.flight_summary import FlightSummary, FlightTally, summarise
from towcable.flight.guidance_options import GuidanceOptions
from towcable.optimizer.plan import Plan
from towcable.flight.planner import FMUPlanner, Planner
from towcable.flight.replan import REJOIN_LEAD_S, Replan, Replanner, ReplanOutcome
from towcable.problem.scenario import Scenario
from towcable.planning.standalone import reel_table
from towcable.flight.truth_plant import TargetPass, TruthPlant, check_truth

# The snatch's peak tension is sampled this finely: a third of the period of the 20-link line's
# fastest axial mode, so a peak may be under-read.
TENSION_SAMPLE_S = 0.005
LOG_SAMPLE_S = 0.05  # the truth trajectory as logged: 20 Hz
AFTER_LAST_S = 5.0  # a target not passed this long after the flown plan's end is missed


def field_duration_s(scenario: Scenario) -> float:
    """How long a flight of the scenario may last, for the extent of its wind field: the
    tip's way to the last target at the aircraft's speed, and a margin."""
    aircraft = scenario.aircraft
    return (scenario.pickup[-1].x - aircraft.x0 + scenario.cable.length) / aircraft.speed + AFTER_LAST_S + 10.0


@dataclass(frozen=True)
class FlightResult:
    """A guided (or open-loop) flight: its summary (None: the flight did not end, as read
    from a log cut short), the truth trajectory at 20 Hz, every re-plan, and the truth's
    scenario where it differs from the planning one (None: it does not), the filter's tip
    against the truth's (None: no filter flew) and the wind preview's table against the
    truth's wind (None: no preview)."""

    scenario: Scenario
    wind: ActualWind
    options: GuidanceOptions
    summary: FlightSummary | None
    trajectory: dict  # column name -> values at LOG_SAMPLE_S
    replans: tuple[Replan, ...] = ()
    first_plan: Plan | None = None
    truth: Scenario | None = None
    estimate: TipTrack | None = None  # the filter's tip against the truth's
    preview: WindTrack | None = None  # the wind preview's table against the truth's wind

    @property
    def all_captured(self) -> bool:
        return self.summary is not None and self.summary.all_captured

    def to_dict(self) -> dict:
        return {"scenario": self.scenario.to_dict(), "wind": self.wind.to_dict(), "options": self.options.to_dict(),
                "summary": None if self.summary is None else self.summary.to_dict(),
                "trajectory": dict(self.trajectory), "replans": [r.to_dict() for r in self.replans],
                "first_plan": None if self.first_plan is None else self.first_plan.to_dict(),
                "truth": None if self.truth is None else self.truth.to_dict(),
                "estimate": None if self.estimate is None else self.estimate.to_dict(),
                "preview": None if self.preview is None else self.preview.to_dict()}

    @classmethod
    def from_dict(cls, d: dict) -> "FlightResult":
        summary = None if d.get("summary") is None else FlightSummary.from_dict(d["summary"])
        return cls(Scenario.from_dict(d["scenario"]), ActualWind.from_dict(d["wind"]),
                   GuidanceOptions.from_dict(d["options"]), summary, dict(d["trajectory"]),
                   tuple(Replan.from_dict(r) for r in d["replans"]),
                   None if d.get("first_plan") is None else Plan.from_dict(d["first_plan"]),
                   None if d.get("truth") is None else Scenario.from_dict(d["truth"]),
                   None if d.get("estimate") is None else TipTrack.from_dict(d["estimate"]),
                   None if d.get("preview") is None else WindTrack.from_dict(d["preview"]))


class FlightObserver(Protocol):
    """What a flight tells as it goes (a log writer, a display)."""

    def first_plan(self, plan: Plan, tip_path: tuple) -> None: ...

    def sample(self, row: dict) -> None: ...

    def replan(self, replan: Replan) -> None: ...


@dataclass(frozen=True)
class _Setup:
    """A flight's fixed setup: what is planned and what is truly flown, through which wind,
    how, and whom it tells."""

    scenario: Scenario
    truth: Scenario
    wind: ActualWind
    options: GuidanceOptions
    progress: Callable[[str], None] | None = None
    observer: FlightObserver | None = None

    def tell(self, line: str) -> None:
        """A line of progress, to whoever listens."""
        if self.progress:
            self.progress(line)


@dataclass
class _Plans:
    """A flight's plans as it goes: the first, the one flown, one made that takes over at
    its time (s), when the next re-plan is due (s), the re-plans recorded, the targets given up
    and whether a go-around is flown (no re-plan is made then)."""

    first: Plan
    flown: Plan
    next_replan_s: float
    pending: tuple[float, Plan] | None = None
    replans: list[Replan] = field(default_factory=list)
    aborted: set[int] = field(default_factory=set)
    rejoined: set[int] = field(default_factory=set)  # pickups a rejoin aimed at again after they were given up
    going_around: bool = False
    rejoining: bool = False  # the pending plan is a rejoin's: the go-around ends when it takes over


class _Flight:
    """One flight: its fixed setup, the truth plant (of the truth's scenario), what the
    guidance reads of it (readout) and the re-planner (of the planning scenario), and its
    evolving state in parts of their own: what has been measured (tally), the plans (see fly)."""

    def __init__(self, setup: _Setup, planner: Planner):
        scenario, truth, options = setup.scenario, setup.truth, setup.options
        self.setup = setup
        self.plant = TruthPlant(truth, setup.wind, options.truth_links, field_duration_s(scenario),
                                options.capture_radius_m)
        self.filter: FilterEstimator | None = None
        if options.estimator == "ekf":
            self.readout = self.plant.readout()
            self.filter = FilterEstimator(scenario, options, self.readout)
            self.replanner = Replanner(scenario, options, planner, self.readout, self.filter.measure)
        else:
            estimator = StateEstimator(scenario, options, self.plant.fmu.state_names, planner.state_names)
            self.readout = self.plant.readout(estimator.measure)
            self.replanner = Replanner(scenario, options, planner, self.readout)
        self.tally = FlightTally(truth, options.truth_links, self.plant.fmu.state_names)

    def close(self) -> None:
        """Frees the truth plant and the filter's instances."""
        self.plant.close()
        if self.filter is not None:
            self.filter.close()

    def fly(self) -> _Plans:
        """Flies until every target is passed (or AFTER_LAST_S past the flown plan's end, and
        past the first plan's on a go-around that may rejoin), or the tip strikes the ground;
        returns its plans."""
        plant, targets = self.plant, len(self.setup.scenario.pickup)
        first = self._first_plan()
        plans = _Plans(first, first, self.setup.options.replan_every_s)
        self._record(log=True)
        step, per_log = 0, round(LOG_SAMPLE_S / TENSION_SAMPLE_S)  # tension samples so far, and per logged row
        while self.readout.target < targets and plant.t < self._flight_end(plans):
            t_next = (step + 1) * TENSION_SAMPLE_S
            if plans.pending is not None:
                t_next = min(t_next, plans.pending[0])
            passed = plant.advance(t_next)
            if plant.ground_strike is not None:
                self.setup.tell(f"t = {plant.t:6.2f} s: GROUND STRIKE at x = {plant.ground_strike.x_m:.1f} m, "
                                f"{plant.ground_strike.speed_mps:.1f} m/s: the flight ends")
                break
            if passed is not None:
                self._passed(plans, passed)
            if plans.pending is not None and plant.t >= plans.pending[0] - 1e-12:
                self._take_over(plans, plans.pending[1])
            if plant.t >= t_next - 1e-12:
                step += 1
                self._record(log=step % per_log == 0)
            if self._replan_due(plans):
                self._replan(plans)
            elif self._rejoin_due(plans):
                self._rejoin(plans)
        self._record(log=True)
        return plans

    def _flight_end(self, plans: _Plans) -> float:
        """When the flight ends if a target is still ahead, s: AFTER_LAST_S past the flown plan,
        or on a go-around that may rejoin (a pickup left after the one given up), past the
        first plan's end, as the aircraft flies there."""
        end = plans.flown.event_times[-1]
        if plans.going_around and set(range(self.readout.target, len(self.setup.scenario.pickup))) - plans.aborted:
            end = max(end, plans.first.event_times[-1])
        return end + AFTER_LAST_S

    def _first_plan(self) -> Plan:
        """The first plan, told to the observer with the tip path it expects, and flown."""
        plan, offset = self.replanner.first_plan()
        if self.setup.observer:
            self.setup.observer.first_plan(plan, self.replanner.tip_path(plan, offset))
        self.plant.set_control(_control(plan))
        return plan

    def _record(self, log: bool) -> None:
        """The control flown now, to the tally and the wind fit (or the filter, with the
        truth's signals for its sensors); a logged row to the observer."""
        u = float(self.plant.control(self.plant.t))
        row = self.tally.record(self.plant, u, log)
        if self.filter is None:
            self.replanner.wind.flown(self.plant.t, u)
        else:
            self.filter.record(self.plant.t, u)
        if row is not None and self.setup.observer:
            self.setup.observer.sample(row)

    def _passed(self, plans: _Plans, passed: TargetPass) -> None:
        """The tip passed a target: the flown plan's next phases begin now, a plan made for
        the last one is dropped (a go-around is not), and a re-plan (or on a go-around, a
        rejoin) is due at once."""
        plans.next_replan_s = self.plant.t
        if not plans.going_around:
            plans.pending = None
        self.replanner.passed_target()
        if self.filter is not None and passed.captured:
            self.filter.captured(passed.time_s, self.setup.scenario.pickup[passed.target].payload_mass)
        self._take_over(plans, _after_pass(plans.flown, passed))
        self.setup.tell(f"t = {self.plant.t:6.2f} s: target {passed.target + 1} "
                        f"{'captured' if passed.captured else 'missed'}, {passed.miss_m:.3f} m")

    def _rejoin_due(self, plans: _Plans) -> bool:
        """Guided, on a go-around that has taken over (no rejoin pending), the next pickup one a
        rejoin may aim at, and the rejoin's time come."""
        target = self.readout.target
        return (not self.setup.options.open_loop and plans.going_around and plans.pending is None
                and target < len(self.setup.scenario.pickup)
                and not (target in plans.aborted and target in plans.rejoined)
                and self.readout.t >= plans.next_replan_s - 1e-12)

    def _rejoin(self, plans: _Plans) -> None:
        """A rejoin for the pickups from the next one on: its plan pending (it ends the
        go-around when it takes over), or if it fails the next attempt due when this one would
        have ended; the next pickup given up if its capture is too near to aim at."""
        target = self.readout.target
        if not self.replanner.may_rejoin(plans.first):
            plans.aborted.add(target)
            plans.next_replan_s = math.inf  # until the tip has passed it (_passed)
            self.setup.tell(f"t = {self.readout.t:6.2f} s: target {target + 1} given up: too near for a rejoin")
            return
        replan = self.replanner.rejoin(plans.flown, plans.first)
        self._record_replan(plans, replan)
        if replan.outcome == ReplanOutcome.REJOINED:
            plans.pending, plans.rejoining = (replan.takes_over_s, replan.plan), True
            plans.next_replan_s = replan.takes_over_s
            if target in plans.aborted:
                plans.aborted.discard(target)
                plans.rejoined.add(target)
        else:
            plans.next_replan_s = replan.t_s + self.setup.options.compute_s(replan.wall_s, REJOIN_LEAD_S)

    def _take_over(self, plans: _Plans, plan: Plan) -> None:
        """The plan flown from now on, in place of any pending (a rejoin's ends the go-around)."""
        if plans.rejoining and plans.pending is not None and plan is plans.pending[1]:
            plans.going_around = plans.rejoining = False
        plans.flown, plans.pending = plan, None
        self.plant.set_control(_control(plan))

    def _replan_due(self, plans: _Plans) -> bool:
        """Guided, not aborted, no plan pending, a target left and the re-plan's time come."""
        return (not self.setup.options.open_loop and not plans.going_around and plans.pending is None
                and self.readout.target < len(self.setup.scenario.pickup)
                and self.readout.t >= plans.next_replan_s - 1e-12)

    def _replan(self, plans: _Plans) -> None:
        """A re-plan now: recorded (unless committed), its plan (or the go-around, if it gives
        the pickup up) pending until it takes over, and the next one due after as many
        intervals as it took."""
        replan = self.replanner.replan(plans.flown)
        if replan.outcome == ReplanOutcome.COMMITTED:
            self._next_replan(plans, replan)
            return
        self._record_replan(plans, replan)
        abort = self.replanner.abort(replan, plans.flown)
        if abort is not None:
            replan = self.replanner.go_around(replan, plans.flown, abort)
            self._record_replan(plans, replan)
            plans.aborted.add(self.readout.target)
            plans.going_around = True
        if replan.takes_over_s is not None:
            plans.pending = (replan.takes_over_s, replan.plan)
        self._next_replan(plans, replan)

    def _next_replan(self, plans: _Plans, replan: Replan) -> None:
        """The next re-plan due after as many intervals as this one took."""
        options = self.setup.options
        every, latency = options.cadence(self.replanner.in_end_game(plans.flown))
        taken = math.ceil(options.compute_s(replan.wall_s, latency) / every - 1e-9)  # intervals, rounded up
        plans.next_replan_s = replan.t_s + every * max(1, taken)

    def _record_replan(self, plans: _Plans, replan: Replan) -> None:
        """A re-plan made: recorded, told to the observer, and a line of progress (with IPOPT's
        last word and the errors unless it was optimal)."""
        plans.replans.append(replan)
        if self.setup.observer:
            self.setup.observer.replan(replan)
        detail = "; ".join(filter(None, (replan.message, *replan.errors)))
        self.setup.tell(f"t = {replan.t_s:6.2f} s: re-plan {replan.outcome}, {replan.iterations} iterations, "
                        f"{replan.wall_s:.3f} s, wind {replan.wind_estimate_mps:+.2f} m/s"
                        + ("" if replan.outcome == ReplanOutcome.OPTIMAL or not detail else f" ({detail})")
                        + ("" if replan.abort is None else f": PICKUP ABORTED ({_abort_text(replan.abort)})"))


def _abort_text(abort: Abort) -> str:
    """Why a pickup was given up, in figures."""
    figures = [f"{abort.failures} failed re-plans in a row"]
    if abort.predicted_clearance_m is not None:
        figures.append(f"predicted clearance {abort.predicted_clearance_m:+.2f} m")
    if abort.margin_m is not None:
        figures.append(f"margin {abort.margin_m:.2f} m")
    figures.append(f"the go-around expects the tip {abort.go_around_clearance_m:.1f} m above the terrain at least")
    return f"{abort.reason}: " + ", ".join(figures)


def _after_pass(flown: Plan, capture: TargetPass) -> Plan:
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


def check_flight(scenario: Scenario, options: GuidanceOptions) -> None:
    """Refuses, by name, what the guidance does not fly: a 3-D flight on the filter (it is
    planar), or with the aircraft's path anything but fixed (straight and level)."""
    if scenario.cable.dims == 3 and options.estimator == "ekf":
        raise ValueError("estimator = ekf: the filter is planar only; fly in 3-D with estimator truth-map "
                         "(--estimator truth-map)")
    if scenario.cable.dims == 3 and scenario.aircraft.path != "fixed":
        raise ValueError(f"aircraft.path = {scenario.aircraft.path}: in guided flight the aircraft flies straight "
                         "and level (fixed)")


def fly(scenario: Scenario, wind: ActualWind = ActualWind(), options: GuidanceOptions = GuidanceOptions(),
        progress: Callable[[str], None] | None = None, observer: FlightObserver | None = None, *,
        planner: Planner | None = None, truth: Scenario | None = None) -> FlightResult:
    """Flies the scenario's manoeuvre through the actual wind on the truth plant, guided
    (or open loop), and measures it; progress gets a line per event and re-plan, the
    observer every logged sample and re-plan as they happen. planner: what re-plans
    (default: an FMUPlanner of the scenario, closed at the end; one given stays open,
    its giver's to close). truth: the scenario the truth plant is built from (default: the
    planning one), apart from it in the physical keys alone (truth_plant.TRUTH_KEYS)."""
    truth = scenario if truth is None else truth
    given = (("scenario", scenario, Scenario), ("wind", wind, ActualWind), ("options", options, GuidanceOptions),
             ("truth", truth, Scenario))
    for name, value, kind in given:
        if not isinstance(value, kind):
            raise TypeError(f"fly: {name} must be a towcable.{kind.__name__}, got {type(value).__name__}")
    check_flight(scenario, options)
    if wind.cross:
        raise ValueError(f"cross = {wind.cross:g} m/s: a steady wind across the track blows the truth aside before "
                         "the flight starts, and the planner, whose model has none and whose flight path is fixed, "
                         "cannot steer its tip there; the guided flight meets wind across the track as a gust "
                         "(gust_direction_deg)")
    check_truth(scenario, truth)
    started = time.perf_counter()
    own = (FMUPlanner(scenario, options.replan_intervals, options.u_reel_max_mps2, options.reel_rate_max_mps,
                      sink_max=options.capture_sink_max_mps)
           if planner is None else None)
    try:
        flight = _Flight(_Setup(scenario, truth, wind, options, progress, observer),
                         own if planner is None else planner)
        try:
            plans = flight.fly()
            track = None if flight.filter is None else flight.filter.tip_track()
            preview = None if flight.filter is None else flight.filter.wind_track()
        finally:
            flight.close()
    finally:
        if own is not None:
            own.close()
    summary = summarise(scenario, options, flight.tally, flight.plant.captures, flight.plant.ground_strike,
                        plans.replans, time.perf_counter() - started, track, plans.aborted, plans.rejoined)
    return FlightResult(scenario, wind, options, summary, flight.tally.trajectory(), tuple(plans.replans), plans.first,
                        None if truth == scenario else truth, track, preview)
