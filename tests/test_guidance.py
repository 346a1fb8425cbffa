"""The guidance loop: its rules (a failed re-plan keeps the flown plan and says why, a plan
takes over only after its wall time, the fallback flies the closest plan) with the planner's
solves stood in for by an injected planner, and guided flights through a gust the planner
does not know."""

import gc
import json
import math
import time
from types import SimpleNamespace

import numpy as np
import pytest

import towcable
from towcable.flight.actual_wind import ActualWind
from towcable.fmi import FMUError
from towcable.logs import runlog
from towcable.flight.guidance import FlightResult, GuidanceOptions, fly
from towcable.flight.guidance_options import END_GAME_EVERY_S
from towcable.optimizer.plan import PhasePlan, Plan
from towcable.flight.planner import FMUPlanner
from towcable.flight.replan import END_GAME_S, Replan, ReplanOutcome
from towcable.problem.scenario import Scenario
from stand_in_planner import StoodIn, answer


@pytest.fixture(scope="module")
def one_pickup():
    """The paper's first pickup alone, at h_t = 40 m."""
    s = towcable.load_scenario("paper", {"terrain.height": 40.0})
    raw = s.to_dict()
    return Scenario.from_dict({**raw, "pickup": raw["pickup"][:1]})


def constant(plan: Plan, u: float) -> Plan:
    """The plan with its control replaced by a constant, in its own time from 0."""
    plan = plan.shifted(-plan.phases[0].t[0])
    return Plan(tuple(PhasePlan(ph.t, ph.x, np.full_like(ph.u, u)) for ph in plan.phases), plan.control_kind)


@pytest.fixture
def stood_in(one_pickup):
    """A StoodIn planner of the one-pickup scenario answering by `respond`, closed after the test."""
    made, defaults = [], GuidanceOptions()  # the FMU planner fly makes by default

    def planner(respond) -> StoodIn:
        made.append(StoodIn(FMUPlanner(one_pickup, defaults.replan_intervals, defaults.u_reel_max_mps2), respond))
        return made[-1]
    yield planner
    for p in made:
        p.real.close()


def test_a_re_plan_that_fails_keeps_the_flown_plan_and_says_why(one_pickup, stood_in):
    options = GuidanceOptions(estimator="truth-map", truth_links=6,
                              abort_after_failures=0, last_safe_go_around=False)  # never given up (tests/test_abort.py)
    open_loop = fly(one_pickup, ActualWind(gust=5.0), GuidanceOptions(estimator="truth-map", truth_links=6,
                                                                      open_loop=True))

    def fail(call, start, soft):
        raise FMUError("stood in: the solve fails")
    planner = stood_in(fail)
    guided = fly(one_pickup, ActualWind(gust=5.0), options, planner=planner)
    assert len(planner.calls) > guided.summary.replans  # every re-plan tried its solves
    assert guided.summary.replans > 10 and guided.summary.replan_failures == guided.summary.replans
    assert all(r.takes_over_s is None and r.outcome is ReplanOutcome.FAILED for r in guided.replans)
    assert {r.errors for r in guided.replans} == {("hard attempt: FMUError: stood in: the solve fails",
                                                   "fallback attempt: FMUError: stood in: the solve fails")}
    assert [Replan.from_dict(r.to_dict()) for r in guided.replans] == list(guided.replans)
    assert guided.replans[0].to_dict()["outcome"] == "failed" and type(guided.replans[0].to_dict()["outcome"]) is str
    assert guided.trajectory["u_reel"] == pytest.approx(open_loop.trajectory["u_reel"], abs=1e-12)
    assert guided.summary.miss_m == pytest.approx(open_loop.summary.miss_m, abs=1e-9)
    assert planner.closes == 0  # a planner given to the flight stays its giver's


def test_the_garbage_collector_is_off_while_a_re_plan_solves_and_on_again_after(one_pickup, stood_in):
    """A full collection (tens of ms in a flight's process) never lands in a re-plan's
    measured time."""
    seen = []

    def record(call, start, soft):
        seen.append(gc.isenabled())
        raise FMUError("stood in: the solve fails")
    planner = stood_in(record)
    assert gc.isenabled()
    fly(one_pickup, ActualWind(), GuidanceOptions(estimator="truth-map", truth_links=6,
                                                  abort_after_failures=0, last_safe_go_around=False), planner=planner)
    assert len(seen) > 10 and not any(seen)
    assert gc.isenabled()


def test_a_plan_takes_over_only_after_its_wall_time(one_pickup, stood_in):
    delay = 0.3  # more than the latency allowed (a quarter of a second): the plan comes late

    def slow(call, start, soft):
        if call > 4:
            raise FMUError("stood in: no more plans")
        time.sleep(delay)
        return answer(constant(start, 0.1 * call))
    flight = fly(one_pickup, ActualWind(), GuidanceOptions(estimator="truth-map", truth_links=6,
                                                           abort_after_failures=0, last_safe_go_around=False),
                 planner=stood_in(slow))
    taken = [r for r in flight.replans if r.takes_over_s is not None]
    assert len(taken) == 3
    t, u = np.array(flight.trajectory["time"]), np.array(flight.trajectory["u_reel"])
    first = flight.first_plan
    for k, r in enumerate(taken):
        assert r.wall_s >= delay and r.takes_over_s == pytest.approx(r.t_s + r.wall_s)
        before = (t > r.t_s) & (t < r.takes_over_s)
        expected = first.control(t[before]) if k == 0 else np.full(before.sum(), 0.1 * (k + 1))
        assert before.any() and u[before] == pytest.approx(expected, abs=1e-12)
        until = taken[k + 1].takes_over_s if k + 1 < len(taken) else t[-1] + 1.0
        after = (t >= r.takes_over_s) & (t < until)
        assert after.any() and u[after] == pytest.approx(0.1 * (k + 2), abs=1e-12)


def test_with_latency_timing_a_plan_takes_over_after_the_latency_whatever_its_wall_time(one_pickup, stood_in):
    def slow(call, start, soft):
        if call > 4:
            raise FMUError("stood in: no more plans")
        time.sleep(0.3)  # more than the latency: on this machine the plan would come late
        return answer(constant(start, 0.1 * call))
    flight = fly(one_pickup, ActualWind(),
                 GuidanceOptions(estimator="truth-map", truth_links=6, replan_timing="latency", abort_after_failures=0,
                                 last_safe_go_around=False),
                 planner=stood_in(slow))
    taken = [r for r in flight.replans if r.takes_over_s is not None]
    assert len(taken) == 3 and all(r.wall_s >= 0.3 for r in taken)
    assert [r.takes_over_s - r.t_s for r in taken] == pytest.approx([0.25] * 3, abs=1e-12)
    assert [b.t_s - a.t_s for a, b in zip(flight.replans, flight.replans[1:3])] == pytest.approx([0.5, 0.5])


def test_a_re_plan_stopped_short_starts_the_next_from_where_it_stopped(one_pickup, stood_in):
    progressed = [SimpleNamespace(inf_pr=1.0, restoration=False), SimpleNamespace(inf_pr=0.1, restoration=False)]
    starts = []

    def short(call, start, soft):
        starts.append(np.array(start.phases[0].u, dtype=float))
        if call > 4:
            raise FMUError("stood in: no more plans")
        if soft:
            return answer(None, False, inf_pr=1.0)
        res = answer(constant(start, 0.7), False)
        res.ipopt.history = progressed if call == 2 else progressed[::-1]
        return res
    flight = fly(one_pickup, ActualWind(), GuidanceOptions(estimator="truth-map",
                                                           truth_links=6), planner=stood_in(short))
    assert [r.outcome for r in flight.replans[:2]] == ["failed", "failed"]
    assert not np.allclose(starts[0], 0.7) and starts[2] == pytest.approx(0.7, abs=1e-12)
    assert not np.allclose(starts[4], 0.7)  # the second one went less feasible: the flown plan again


def test_the_end_game_re_plans_at_its_own_cadence(one_pickup, stood_in):
    again = stood_in(lambda call, start, soft: answer(start.shifted(-start.phases[0].t[0])))  # the flown plan
    flight = fly(one_pickup, ActualWind(), GuidanceOptions(estimator="truth-map", truth_links=6,
                                                           replan_timing="latency"), planner=again)
    capture = flight.first_plan.event_times[0]
    t = np.array([r.t_s for r in flight.replans])
    early, late = t[t < capture - END_GAME_S - 0.5], t[t > capture - END_GAME_S + 0.5]
    assert len(late) > 10 and np.diff(early) == pytest.approx(0.5)
    assert np.diff(late) == pytest.approx(END_GAME_EVERY_S)


def test_a_re_plan_that_cannot_meet_the_terminal_conditions_flies_the_closest_plan(one_pickup, stood_in):
    def hard_fails(call, start, soft):
        if call > 3:
            raise FMUError("stood in: no more plans")
        return answer(constant(start, 0.3), True) if soft else answer(None, False, inf_pr=1.0)
    planner = stood_in(hard_fails)
    flight = fly(one_pickup, ActualWind(), GuidanceOptions(estimator="truth-map", truth_links=6), planner=planner)
    assert flight.replans[0].outcome == "fallback" and flight.replans[0].outcome is ReplanOutcome.FALLBACK
    assert planner.calls[1:3] == [False, True]  # the hard problem first, then the penalised one
    r = flight.replans[0]
    t, u = np.array(flight.trajectory["time"]), np.array(flight.trajectory["u_reel"])
    assert u[(t >= r.takes_over_s) & (t < r.takes_over_s + 0.4)] == pytest.approx(0.3, abs=1e-12)


@pytest.mark.slow
def test_a_guided_flight_through_an_unknown_gust_captures_where_open_loop_misses():
    s = towcable.load_scenario("paper", {"terrain.height": 40.0})
    wind = ActualWind(gust=10.0)  # a tail gust: open loop, the tip sinks into the ground short of the target
    options = GuidanceOptions(estimator="truth-map", truth_links=10, replan_timing="latency", replan_iterations=8,
                              fallback_iterations=8)
    guided = fly(s, wind, options)
    open_loop = fly(s, wind, GuidanceOptions(estimator="truth-map", truth_links=10, open_loop=True))
    assert guided.all_captured and not guided.summary.ground_strike
    assert max(guided.summary.miss_m) < 0.5
    assert not open_loop.all_captured and min(open_loop.summary.miss_m) > 5 * max(guided.summary.miss_m)
    again = FlightResult.from_dict(guided.to_dict())
    k = next(k for k, r in enumerate(guided.replans) if r.plan is not None)
    assert again.summary == guided.summary and again.replans[k].plan.event_times == guided.replans[k].plan.event_times
    assert [r.outcome for r in again.replans] == [r.outcome for r in guided.replans]


@pytest.mark.parametrize("bad, match", [(dict(replan_every_s=0.0), "replan_every_s = 0"),
                                        (dict(truth_links=1), "truth_links = 1"),
                                        (dict(latency_s=2.0), "latency_s = 2"),
                                        (dict(end_game_every_s=0.6), r"end_game_every_s = 0.6: allowed range is "
                                                                     r"\[0.05, 0.5\]"),
                                        (dict(replan_timing="cpu"), "replan_timing = 'cpu': allowed are wall, "
                                                                    "latency"),
                                        (dict(reel_rate_max_mps=0.0), r"reel_rate_max_mps = 0: allowed range is "
                                                                      r"\[0.01, inf\]")])
def test_bad_guidance_options_are_refused_naming_the_field(bad, match):
    with pytest.raises(ValueError, match=match):
        GuidanceOptions(**bad)


def test_guidance_options_with_their_unbounded_limits_come_back_from_a_log():
    options = GuidanceOptions(u_reel_max_mps2=math.inf)
    logged = json.loads(json.dumps(runlog.json_safe(options.to_dict())))  # JSON has no infinity: null
    assert logged["reel_rate_max_mps"] is None and GuidanceOptions.from_dict(logged) == options


def test_fly_names_what_it_was_given_instead_of_a_scenario():
    with pytest.raises(TypeError, match="fly: scenario must be a towcable.Scenario, got str"):
        fly("paper")


@pytest.mark.slow
def test_a_planner_on_the_fmi3_fmu_solves_the_plan_of_the_fmi2_one_to_the_bit(one_pickup):
    solved = []
    for version in (2, 3):
        planner = FMUPlanner(one_pickup, 6, 10.0, fmi_version=version)
        try:
            problem = planner.remaining(0, one_pickup.body.mass, np.zeros(2), np.zeros(2))
            solved.append(planner.solve(problem, planner.fmu.x0, None, 100, 60.0))
        finally:
            planner.close()
    assert solved[0].ipopt.converged and solved[1].J == solved[0].J
    assert np.array_equal(solved[1].plan.phases[0].x, solved[0].plan.phases[0].x)


@pytest.mark.slow
def test_a_planner_on_the_fmi3_fmu_flies_the_flight_of_the_fmi2_one(one_pickup):
    """The 3.0 FMU's model is the 2.0 one's to the bit, so the re-plans and the flight are."""
    options = GuidanceOptions(estimator="truth-map", truth_links=6, replan_every_s=2.0, replan_timing="latency",
                              replan_iterations=8,
                              fallback_iterations=8)
    flights = []
    for version in (2, 3):
        planner = FMUPlanner(one_pickup, options.replan_intervals, options.u_reel_max_mps2, fmi_version=version)
        try:
            flights.append(fly(one_pickup, ActualWind(gust=-5.0), options, planner=planner))
        finally:
            planner.close()
    assert flights[0].summary.replans > 5 and flights[0].summary.captured == (True,)
    assert [r.J for r in flights[1].replans] == [r.J for r in flights[0].replans]
    assert flights[1].trajectory == flights[0].trajectory


def test_the_guidance_s_capture_sink_limit_reaches_every_re_planned_pickup_unless_the_scenario_s_is_tighter(
        one_pickup):
    scenario = one_pickup.replace({"pickup.0.max_sink_rate": 3.0})
    for sink_max, expected in ((1.5, 1.5), (5.0, 3.0)):
        planner = FMUPlanner(scenario, 6, 10.0, sink_max=sink_max)
        try:
            problem = planner.remaining(0, scenario.body.mass, np.zeros(2), np.zeros(2))
        finally:
            planner.close()
        assert [p.max_sink_rate for p in problem.pickup] == [expected]
    with pytest.raises(ValueError, match=r"capture_sink_max_mps = 0: allowed range is \[0.01, inf\]"):
        GuidanceOptions(capture_sink_max_mps=0.0)
