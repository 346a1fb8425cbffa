"""The safe abort (a go-around): a pickup whose re-plans keep failing, flown into the
terrain by its stale plan without an abort, is given up at the last re-plan from which a
go-around still clears it, and flown clear; failures alone give it up in the end game; the
go-around's reel profile keeps within the winch's limits and never reels out; the
summary and the re-plan's record say so."""

import json
import math
from dataclasses import replace
from types import SimpleNamespace

import jsonschema
import numpy as np
import pytest

import towcable
from towcable.flight.abort import go_around, reel_in_profile
from towcable.flight.actual_wind import ActualWind
from towcable.flight.guidance import GuidanceOptions, fly
from towcable.flight.planner import FMUPlanner
from towcable.flight.replan import END_GAME_S, UNSAFE_HORIZON_S, Replan, Replanner, ReplanOutcome, rejoin_start
from towcable.logs import runlog
from towcable.optimizer.plan import PhasePlan, Plan
from towcable.problem.scenario import Scenario
from towcable.report import flight_text
from stand_in_planner import StoodIn, answer


@pytest.fixture(scope="module")
def paper_one():
    """The paper's first pickup alone on its flat ground (h_t = 0), where open loop strikes in the +10 m/s gust."""
    raw = towcable.load_scenario("paper").to_dict()
    return Scenario.from_dict({**raw, "pickup": raw["pickup"][:1]})


def _failing_flight(scenario: Scenario, options: GuidanceOptions):
    """The flight in the paper's +10 m/s gust with every re-plan failing: the first plan flown on."""
    real = FMUPlanner(scenario, options.replan_intervals, options.u_reel_max_mps2)
    try:
        return fly(scenario, ActualWind(gust=10.0), options,
                   planner=StoodIn(real, lambda call, start, soft: answer(None, converged=False, inf_pr=1.0)))
    finally:
        real.close()


@pytest.mark.parametrize("l1, l1_dot, target", [(130.0, 5.0, 100.0), (130.0, -5.0, 100.0), (100.5, -5.0, 100.0),
                                                (90.0, 2.0, 100.0), (90.0, -2.0, 100.0)])
def test_the_go_around_reels_in_within_the_winch_s_limits_and_never_reels_out(l1, l1_dot, target):
    accel, rate = 10.0, 8.0
    t, u = reel_in_profile(l1, l1_dot, target, accel, rate)
    assert np.all(np.abs(u) <= accel) and np.all(np.diff(t) >= -1e-12)
    length, speed = l1, l1_dot
    for dt, a in zip(np.diff(t), u):
        length += speed * dt + 0.5 * a * dt * dt
        speed += a * dt
        assert abs(speed) <= max(rate, abs(l1_dot)) + 1e-9
    assert speed == pytest.approx(0.0, abs=1e-9)
    assert length <= max(target, l1 + (l1_dot * abs(l1_dot) / (2 * accel) if l1_dot > 0 else 0)) + 1e-9
    if l1 > target and not (l1_dot < 0 and l1 - target < l1_dot ** 2 / (2 * accel)):
        assert length == pytest.approx(target)


@pytest.mark.slow
def test_a_pickup_whose_re_plans_keep_failing_strikes_without_an_abort_and_goes_around_at_the_last_safe_re_plan(
        paper_one):
    options = GuidanceOptions(estimator="truth-map", truth_links=6, replan_timing="latency", abort_after_failures=0)
    unaborted = _failing_flight(paper_one, replace(options, last_safe_go_around=False))
    assert unaborted.summary.ground_strike and unaborted.summary.aborted == (False,)
    flight = _failing_flight(paper_one, options)
    summary = flight.summary
    assert not summary.ground_strike and summary.min_clearance_m > 0.0
    assert summary.aborted == (True,) and summary.captured == (False,)
    aborted = [r for r in flight.replans if r.outcome == ReplanOutcome.ABORTED]
    assert len(aborted) == 1 and aborted[0].abort.reason == "last-safe"
    failed = aborted[0].abort.failures
    outcomes = [r.outcome for r in flight.replans]
    # after it only the rejoins that fail as every solve here does, while the capture is not too near
    assert outcomes[:failed + 1] == [ReplanOutcome.FAILED] * failed + [ReplanOutcome.ABORTED]
    assert set(outcomes[failed + 1:]) <= {ReplanOutcome.FAILED}
    # one re-plan later it would have gone around into the ground; now it clears it
    assert aborted[0].abort.go_around_clearance_m >= aborted[0].abort.margin_m == 0.0
    strike_s = unaborted.summary.ground_strike_s
    assert strike_s - 6.0 < aborted[0].t_s < strike_s  # not long before it was needed
    again = Replan.from_dict(aborted[0].to_dict())
    assert again.abort == aborted[0].abort and again.outcome == ReplanOutcome.ABORTED
    assert type(summary).from_dict(summary.to_dict()) == summary
    text = flight_text(summary)
    assert "1: aborted (go-around)" in text and text.endswith("NOT ALL CAPTURED, ABORTED SAFELY")
    for record, topic in ((aborted[0].to_dict(), "/flight/replan"), (summary.to_dict(), "/flight/summary")):
        jsonschema.validate(runlog.json_safe(record), json.loads(runlog.schema_text(runlog.TOPICS[topic])))


@pytest.mark.slow
def test_failed_re_plans_give_the_pickup_up_only_in_the_end_game(paper_one):
    options = GuidanceOptions(estimator="truth-map", truth_links=6, replan_timing="latency", abort_after_failures=3,
                              last_safe_go_around=False)
    flight = _failing_flight(paper_one, options)
    aborted = [r for r in flight.replans if r.outcome == ReplanOutcome.ABORTED]
    assert len(aborted) == 1 and aborted[0].abort.reason == "failures"
    assert aborted[0].abort.failures > 3  # the failures before the end game did not count toward it
    capture_s = flight.first_plan.event_times[0]
    assert capture_s - END_GAME_S <= aborted[0].t_s < capture_s
    assert flight.replans[-2].outcome == ReplanOutcome.FAILED and flight.replans[-2].t_s >= capture_s - END_GAME_S


def test_a_clearance_margin_out_of_range_is_refused_by_name():
    with pytest.raises(ValueError, match=r"abort_margin_m = 1000: allowed range is \[-100, 100\]"):
        GuidanceOptions(abort_margin_m=1000.0)
    with pytest.raises(ValueError, match=r"abort_after_failures = -1"):
        GuidanceOptions(abort_after_failures=-1)


@pytest.mark.parametrize("estimator", ["truth-map", pytest.param("ekf", marks=pytest.mark.slow)])
def test_a_plan_whose_predicted_clearance_is_within_the_margin_gives_the_pickup_up_once_retried(paper_one, estimator):
    options = GuidanceOptions(truth_links=6, replan_timing="latency", replan_iterations=8, abort_margin_m=50.0,
                              estimator=estimator)
    flight = fly(paper_one, ActualWind(), options)
    outcomes = [r.outcome for r in flight.replans]
    # given up, aimed at again by a rejoin from the go-around (the capture far enough ahead),
    # given up again by the first re-plan after it, and then for good
    first_abort = outcomes.index(ReplanOutcome.ABORTED)
    assert outcomes.count(ReplanOutcome.ABORTED) == 2 and outcomes.count(ReplanOutcome.REJOINED) == 1
    assert first_abort < outcomes.index(ReplanOutcome.REJOINED) < len(outcomes) - 1 - outcomes[::-1].index(
        ReplanOutcome.ABORTED)
    assert flight.summary.aborted == (True,) and flight.summary.rejoined == (True,)
    assert not flight.summary.ground_strike
    abort = flight.replans[first_abort].abort
    assert abort.reason == "clearance" and abort.failures == 0
    assert abort.predicted_clearance_m - abort.margin_m < 0.0
    if estimator == "ekf":  # the filter's tip-height sigma, three times, on top of the fixed margin
        assert abort.margin_m > options.abort_margin_m
    else:
        assert abort.margin_m == options.abort_margin_m


def test_a_rejoin_starts_from_the_go_around_up_to_the_next_capture_then_the_first_plan():
    n, nx = 4, 3
    go = Plan((PhasePlan(np.linspace(10.0, 16.0, n + 1), np.arange((n + 1) * nx, dtype=float).reshape(n + 1, nx),
                         np.array([[-8.0], [-8.0], [0.0], [8.0]])),), "constant", None, ("u_reel",))
    phases = tuple(PhasePlan(np.linspace(a, b, 3), np.full((3, nx), float(a)), np.zeros(3))
                   for a, b in ((0.0, 12.0), (12.0, 20.0), (20.0, 30.0)))
    first = Plan(phases, "linear", None, ("u_reel",))
    start = rejoin_start(go, first, 1, 10.75)  # the second pickup next: its capture at 20 s, past the go-around
    head = start.phases[0]
    assert head.t[0] == 10.75 and head.t[-1] == 20.0 and list(head.t[1:-1]) == [11.5, 13.0, 14.5, 16.0]
    assert np.allclose(head.x[0], go.phases[0].x[0] + 0.5 * (go.phases[0].x[1] - go.phases[0].x[0]))
    assert np.array_equal(head.x[-1], go.phases[0].x[-1])  # held past the go-around's end
    assert start.control_kind == "linear" and head.u.shape == (len(head.t),)
    assert list(head.u) == [-8.0, -8.0, 0.0, 8.0, 8.0, 8.0]  # the go-around's reel acceleration at each node
    assert start.phases[1] is first.phases[2] and len(start.phases) == 2


@pytest.mark.slow
def test_a_flight_that_needs_no_abort_flies_as_it_did_before_aborts(paper_one):
    options = GuidanceOptions(estimator="truth-map", truth_links=6, replan_timing="latency", replan_iterations=8)
    never = GuidanceOptions(**{**options.to_dict(), "abort_after_failures": 0})
    flights = [fly(paper_one, ActualWind(gust=-10.0), o) for o in (options, never)]
    assert flights[0].summary.aborted == (False,) and flights[0].summary.captured == (True,)
    assert flights[0].trajectory == flights[1].trajectory
    assert ReplanOutcome.ABORTED not in [r.outcome for r in flights[0].replans]


@pytest.mark.slow
def test_after_a_go_around_the_flight_rejoins_and_captures_the_next_pickup():
    # Every re-plan for the first pickup fails in the +10 m/s gust (a rejoin's for it too), so
    # it is given up; a rejoin then plans the second warm from the go-around, and its re-plans
    # are the FMU planner's own.
    scenario = towcable.load_scenario("paper")
    options = GuidanceOptions(estimator="truth-map", truth_links=6, replan_timing="latency", replan_iterations=8)
    real = FMUPlanner(scenario, options.replan_intervals, options.u_reel_max_mps2)
    failing = answer(None, converged=False, inf_pr=1.0)
    try:
        first = real.solve(scenario, real.fmu.x0, None, scenario.solver.max_iterations, 60.0).plan
        second_only = first.event_times[0] + 2.0  # a start whose first phase ends after this aims at the second
        planner = StoodIn(real, lambda call, start, soft: failing if start.event_times[0] < second_only else None)
        flight = fly(scenario, ActualWind(gust=10.0), options, planner=planner)
    finally:
        real.close()
    summary, outcomes = flight.summary, [r.outcome for r in flight.replans]
    assert summary.aborted == (True, False) and summary.captured == (False, True)
    assert summary.rejoined == (False, False)
    assert not summary.ground_strike and summary.min_clearance_m > 0.0
    assert outcomes.count(ReplanOutcome.ABORTED) == 1 and outcomes.count(ReplanOutcome.REJOINED) == 1
    aborted, rejoined = outcomes.index(ReplanOutcome.ABORTED), outcomes.index(ReplanOutcome.REJOINED)
    assert aborted < rejoined and ReplanOutcome.OPTIMAL in outcomes[rejoined:]
    rejoin = flight.replans[rejoined]
    assert rejoin.takes_over_s - rejoin.t_s == pytest.approx(2.0)  # it plans from 2 s ahead on the go-around
    assert len(rejoin.plan.phases) == 1
    assert summary.miss_m[1] < options.capture_radius_m
    schema = json.loads(runlog.schema_text(runlog.TOPICS["/flight/replan"]))
    jsonschema.validate(runlog.json_safe(rejoin.to_dict()), schema)


def test_a_go_around_whose_tensions_would_leave_their_bounds_reels_in_gentler():
    scenario = towcable.load_scenario("paper")
    planner = FMUPlanner(scenario, 10, 10.0)
    try:
        x = planner.fmu.x0.copy()
        names = planner.state_names
        x[names.index("l1")], x[names.index("l1_dot")] = 160.0, 4.0  # reeled out 60 m, still reeling out
        free = go_around(planner, x, 0.0, 100.0, 0.0, 100.0, (10.0, 20.0), (-math.inf, math.inf))
        assert free.u_reel_mps2 == 10.0 and free.peak_tension_N > 1000.0
        bound = 0.8 * free.peak_tension_N
        gentle = go_around(planner, x, 0.0, 100.0, 0.0, 100.0, (10.0, 20.0), (-math.inf, bound))
        assert gentle.u_reel_mps2 < 10.0 and gentle.peak_tension_N <= bound
        assert gentle.plan.phases[0].t[-1] > free.plan.phases[0].t[-1]  # slower back
        l1 = names.index("l1")
        assert gentle.plan.phases[0].x[-1, l1] == pytest.approx(100.0, abs=1e-6)
    finally:
        planner.close()


class _Decided(Replanner):
    """A re-planner whose go-arounds and flown plan are expected at the given lowest heights
    above the terrain (m): a go-around taking over now (t = 10 s), one a re-plan later, and
    the flown plan's current phase."""

    def __init__(self, scenario: Scenario, now: float, later: float, flown: float):
        self.scenario, self.options, self.estimate = scenario, GuidanceOptions(estimator="truth-map"), None
        self.heights = {10.0: now, 10.0 + self.options.replan_every_s: later}
        self.flown = flown

    def in_end_game(self, flown) -> bool:
        return False

    def _go_around_start(self, replan, flown) -> float:
        return 10.0

    def _go_around_from(self, t_go, flown):
        return SimpleNamespace(lowest_m=self.heights[t_go])

    def _flown_lowest(self, flown, t_from, t_to) -> float:
        assert t_to == t_from + UNSAFE_HORIZON_S
        return self.flown


@pytest.mark.parametrize("now, later, flown, due", [
    (5.0, 0.5, -1.0, None),  # both go-arounds clear the floor (the ground, without a sigma): not yet
    (5.0, -0.5, 9.0, "last-safe"),  # the last re-plan from which one does
    (-0.5, -0.8, -0.9, "unsafe-plan"),  # too late for a safe one, but the flown plan strikes lower still
    (-0.5, -0.8, 0.1, None),  # too late, and the flown plan clears the ground: going around buys nothing
    (-0.5, -0.6, -0.2, None),  # the flown plan strikes, but a go-around would strike lower
])
def test_a_failed_re_plan_goes_around_at_the_last_safe_moment_or_when_the_flown_plan_is_lower(paper_one, now, later,
                                                                                               flown, due):
    assert _Decided(paper_one, now, later, flown)._go_around_due(None, None) == due
