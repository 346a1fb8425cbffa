"""The end game's wind hold: within END_GAME_S of a capture the planner keeps the wind it
entered the end game with (its 1-sigma too) and lets it go when the end game ends or the
target changes; on a campaign flight whose filtered wind swings as the tip leaves a gust at
its target, the hold turns a ground strike into two captures."""

from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest

import towcable
from towcable.flight.guidance import GuidanceOptions, fly
from towcable.flight.monte_carlo import Campaign
from towcable.flight.replan import Replanner
from towcable.flight.truth_plant import Measurement


def _replanner(scenario, hold: bool, winds: list[tuple[float, float]]) -> Replanner:
    """A re-planner whose estimates give the winds (m/s, 1-sigma) in turn."""
    estimates = iter(Measurement(np.zeros(3), np.zeros(4), wind, sigma) for wind, sigma in winds)
    readout = SimpleNamespace(target=0, t=0.0)
    return Replanner(scenario, GuidanceOptions(end_game_wind_hold=hold), SimpleNamespace(), readout,
                     measure=lambda: next(estimates))


def test_the_end_game_plans_in_the_wind_it_entered_with_and_lets_it_go_after_the_capture():
    scenario = towcable.load_scenario("paper")
    winds = [(3.0, 1.0), (4.0, 1.2), (-2.0, 1.5), (16.0, 2.0), (6.0, 1.1), (1.0, 0.9)]
    replanner = _replanner(scenario, True, winds)
    seen = []
    for end_game, target in [(False, 0), (True, 0), (True, 0), (True, 0), (True, 1), (False, 1)]:
        replanner.readout.target = target
        replanner._take_estimate(0.0, end_game)
        seen.append((replanner.wind_mps, replanner.wind_sigma_mps))
    assert seen == [(3.0, 1.0), (4.0, 1.2), (4.0, 1.2), (4.0, 1.2), (6.0, 1.1), (1.0, 0.9)]


def test_without_the_hold_the_end_game_follows_every_estimate():
    winds = [(4.0, 1.2), (-2.0, 1.5), (16.0, 2.0)]
    replanner = _replanner(towcable.load_scenario("paper"), False, winds)
    seen = []
    for _ in winds:
        replanner._take_estimate(0.0, True)
        seen.append((replanner.wind_mps, replanner.wind_sigma_mps))
    assert seen == winds


@pytest.mark.slow
def test_the_hold_keeps_a_campaign_flight_off_the_ground_where_chasing_the_wind_struck_it():
    """Campaign draw 4 of docs/benchmarks.md's: a -11 m/s gust ending at the first target, the
    truth's drag, payload, air and body drawn off the plan's. Chasing the filter's wind, the
    end game's re-plans stop short, the tip meets the payload sinking at 3 m/s and strikes."""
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
    assert not held.ground_strike and all(held.captured) and max(held.miss_m) <= 0.5
