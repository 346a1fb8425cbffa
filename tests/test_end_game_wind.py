"""The end game's wind hold: within END_GAME_S of a capture the planner keeps the wind it
entered the end game with (its 1-sigma too), through the capture and for
WIND_HOLD_AFTER_CAPTURE_S after it, and lets it go then (at once after a target passed
without its payload); on a campaign flight whose filtered wind swings as the tip leaves a
gust at its target, the hold turns a ground strike into a capture and a safe flight on.
Predictions, go-arounds and the abort's decisions take the estimate's wind throughout."""

from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest

import towcable
from towcable.flight.guidance import GuidanceOptions, fly
from towcable.flight.monte_carlo import Campaign
from towcable.flight.replan import WIND_HOLD_AFTER_CAPTURE_S, Replanner
from towcable.flight.truth_plant import Measurement, TargetPass


def _replanner(scenario, hold: bool, winds: list[tuple[float, float]]) -> Replanner:
    """A re-planner whose estimates give the winds (m/s, 1-sigma) in turn."""
    estimates = iter(Measurement(np.zeros(3), np.zeros(4), wind, sigma) for wind, sigma in winds)
    readout = SimpleNamespace(target=0, t=0.0, passes=())
    replanner = Replanner(scenario, GuidanceOptions(end_game_wind_hold=hold), SimpleNamespace(), readout,
                          measure=lambda: next(estimates))
    replanner.winds_given = winds
    return replanner


def _winds_seen(replanner: Replanner, steps) -> list[tuple[float, float]]:
    """The problems' wind after each estimate taken at (t s, in the end game, targets
    passed); the estimate's wind, which predictions and go-arounds take, is each estimate's."""
    seen, estimates = [], []
    for t, end_game, passes in steps:
        replanner.readout.t, replanner.readout.passes, replanner.readout.target = t, passes, len(passes)
        replanner._take_estimate(t, end_game)
        seen.append((replanner.plan_wind_mps, replanner.plan_wind_sigma_mps))
        estimates.append((replanner.wind_mps, replanner.wind_sigma_mps))
    assert estimates == replanner.winds_given
    return seen


def test_the_end_game_plans_in_the_wind_it_entered_with_until_after_its_capture():
    winds = [(3.0, 1.0), (4.0, 1.2), (-2.0, 1.5), (16.0, 2.0), (9.0, 3.0), (1.0, 0.9), (6.0, 1.1), (7.0, 1.3)]
    captured = (TargetPass(0, 10.0, 0.1, True),)
    steps = [(4.0, False, ()), (5.0, True, ()), (7.0, True, ()), (9.9, True, ()),
             (10.0 + WIND_HOLD_AFTER_CAPTURE_S - 0.5, False, captured),  # the snatch rings on: still held
             (10.0 + WIND_HOLD_AFTER_CAPTURE_S + 0.5, False, captured),  # let go
             (20.0, True, captured), (21.0, True, captured)]  # the next end game holds its own
    seen = _winds_seen(_replanner(towcable.load_scenario("paper"), True, winds), steps)
    assert seen == [(3.0, 1.0), (4.0, 1.2), (4.0, 1.2), (4.0, 1.2), (4.0, 1.2), (1.0, 0.9), (6.0, 1.1), (6.0, 1.1)]


def test_a_target_passed_without_its_payload_lets_the_wind_go_at_once():
    missed = (TargetPass(0, 10.0, 3.0, False),)
    steps = [(5.0, True, ()), (10.5, False, missed)]
    seen = _winds_seen(_replanner(towcable.load_scenario("paper"), True, [(4.0, 1.2), (-2.0, 1.5)]), steps)
    assert seen == [(4.0, 1.2), (-2.0, 1.5)]


def test_without_the_hold_the_end_game_follows_every_estimate():
    winds = [(4.0, 1.2), (-2.0, 1.5), (16.0, 2.0)]
    replanner = _replanner(towcable.load_scenario("paper"), False, winds)
    assert _winds_seen(replanner, [(5.0, True, ())] * 3) == winds


@pytest.mark.slow
def test_the_hold_keeps_a_campaign_flight_off_the_ground_where_chasing_the_wind_struck_it():
    """Campaign draw 4 of docs/benchmarks.md's: a gust ending at the first target, the
    truth's drag, payload, air and body drawn off the plan's. Chasing the filter's wind, the
    end game's re-plans stop short, the tip meets the payload sinking at 3 m/s and strikes;
    with the hold it captures the first within 0.5 m and never strikes."""
    scenario = towcable.load_scenario("paper", {"terrain.height": 40.0})
    campaign = Campaign(flights=5, gust_range=(-15.0, 15.0), steady_range=(-5.0, 5.0),
                        truth_spread=(("cable.CD_basic", 0.2), ("cable.CD_f", 0.2), ("body.CD", 0.2),
                                      ("pickup.payload_mass", 0.2), ("environment.rho_air", 0.1),
                                      ("body.mass", 0.1)))
    wind, truth = campaign.wind(4), scenario.replace(campaign.truth(4, scenario))
    options = GuidanceOptions(truth_links=10, replan_iterations=8, fallback_iterations=8, replan_timing="latency",
                              noise_seed=wind.seed)
    chased = fly(scenario, wind, replace(options, end_game_wind_hold=False), truth=truth).summary
    held = fly(scenario, wind, options, truth=truth).summary
    assert chased.ground_strike
    assert not held.ground_strike and held.captured[0] and held.miss_m[0] <= 0.5
    assert held.captured[1] or held.aborted[1]  # the second captured, or given up by a go-around
