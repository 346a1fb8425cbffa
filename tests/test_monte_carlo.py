"""Monte Carlo campaigns: every flight's wind from its seed, each flight on file when it
ends, so a killed campaign resumes without flying a finished flight again; a folder of
another campaign is refused; the report's percentiles are those of the flights."""

import json
from contextlib import contextmanager
from dataclasses import replace

import numpy as np
import pytest
from distributed import Client, LocalCluster

import towcable
from towcable.figures import flight_figures
from towcable.flight import monte_carlo
from towcable.flight.flight_summary import FlightSummary
from towcable.flight.guidance import GuidanceOptions
from towcable.problem.paper import GUST_X_M


@contextmanager
def in_process(scheduler=None, workers=None):
    """A cluster of one worker thread in this process, where the stood-in fly() is."""
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None) as lc, \
            Client(lc) as c:
        yield c


@pytest.fixture
def fake_fly(monkeypatch):
    """fly() stood in by a flight whose miss is its seed (m) over 10, closed loop a tenth of
    that, flown on a cluster in this process."""
    state = {"calls": []}

    def fly(s, wind, options, truth=None):
        state["calls"].append((wind.seed, options.open_loop))
        state.setdefault("truths", []).append((wind.seed, options.noise_seed, truth))
        miss = wind.seed / 10.0 * (1.0 if options.open_loop else 0.1)
        summary = FlightSummary(
            scenario=s.name, open_loop=options.open_loop, captured=(miss <= options.capture_radius_m,) * 2,
            miss_m=(miss, miss / 2), capture_time_s=(None, None), min_clearance_m=1.0, ground_strike=False,
            ground_strike_s=None, J_flown=1.0, peak_tension_N=1.0, peak_tension_s=1.0, peak_tension_link=1, replans=0,
            replan_failures=0, replan_fallbacks=0, replan_feasible_only=0, replan_s_median=0.1, replan_s_p95=0.1,
            replan_s_max=0.1, realtime_ok=True, truth_links=options.truth_links, flight_s=1.0, wall_s=0.0)
        return towcable.FlightResult(s, wind, options, summary, {"x_tip": [0.0, 1.0], "h_tip": [5.0, 2.0]})

    monkeypatch.setattr(monte_carlo, "fly", fly)
    monkeypatch.setattr(monte_carlo.cluster, "client", in_process)
    return state


def test_a_killed_campaign_resumes_without_flying_a_finished_flight_again(tmp_path, fake_fly):
    s, campaign = towcable.load_scenario("paper"), monte_carlo.Campaign(3, seed0=10)
    options = GuidanceOptions(capture_radius_m=1.05, truth_links=6)  # open loop, seeds 11 and 12 miss (1.1, 1.2 m)

    def ctrl_c_after_three(line: str) -> None:
        if line.startswith("[3/6]"):
            raise KeyboardInterrupt
    with pytest.raises(KeyboardInterrupt):
        monte_carlo.run(s, campaign, options, tmp_path, ctrl_c_after_three)
    on_file = {(int(f.stem[:5]), f.stem[6:]) for f in (tmp_path / "flights").glob("*.json")}
    assert len(on_file) == 3
    fake_fly["calls"].clear()
    records = monte_carlo.run(s, campaign, options, tmp_path, lambda line: None)
    flown = {(seed - 10, "open" if open_loop else "closed") for seed, open_loop in fake_fly["calls"]}
    assert len(fake_fly["calls"]) == 3 and flown.isdisjoint(on_file)
    assert sorted((r["flight"], r["loop"]) for r in records) == [(k, loop) for k in range(3) for loop in
                                                                  ("closed", "open")]
    summary, files = monte_carlo.report(records, options, tmp_path)
    figures = flight_figures.campaign_figures(s, records, options.capture_radius_m, tmp_path)
    assert all(f.is_file() for f in files + figures)
    closed = np.array([[seed / 100.0, seed / 200.0] for seed in (10, 11, 12)])
    assert summary["closed"]["miss_m_p95"] == pytest.approx(np.percentile(closed, 95))
    assert summary["open"]["miss_m_max"] == pytest.approx(1.2)
    assert summary["open"]["captured_fraction"] == pytest.approx(1 / 3)
    assert summary["closed"]["captured_fraction"] == pytest.approx(1.0)
    assert json.loads((tmp_path / "summary.json").read_text())["closed"]["flights"] == 3


@pytest.mark.slow
def test_a_folder_of_another_campaign_is_refused(tmp_path, fake_fly):
    s, options = towcable.load_scenario("paper"), GuidanceOptions()
    monte_carlo.run(s, monte_carlo.Campaign(1), options, tmp_path, lambda line: None)
    with pytest.raises(ValueError, match="holds the flights of another campaign"):
        monte_carlo.run(s, monte_carlo.Campaign(1, turbulence="severe"), options, tmp_path, lambda line: None)


def test_each_flight_has_its_own_reproducible_wind():
    campaign = monte_carlo.Campaign(5, gust_range=(-10.0, 10.0), gust_x_range=(150.0, 250.0))
    winds = [campaign.wind(k) for k in range(5)]
    assert winds == [campaign.wind(k) for k in range(5)]
    assert len({w.gust for w in winds}) == 5 and all(-10 <= w.gust <= 10 for w in winds)
    span = GUST_X_M[1] - GUST_X_M[0]  # the paper's gust's
    assert all(150 <= w.gust_x[0] <= 250 and w.gust_x[1] - w.gust_x[0] == pytest.approx(span) for w in winds)
    assert [w.seed for w in winds] == [0, 1, 2, 3, 4] and {w.turbulence for w in winds} == {"moderate"}
    assert monte_carlo.Campaign(1, gust_range=(5.0, 5.0)).wind(0).gust_x == GUST_X_M  # where the paper's blows


def test_a_bad_campaign_is_refused_naming_the_field():
    with pytest.raises(ValueError, match="flights = 0"):
        monte_carlo.Campaign(0)
    with pytest.raises(ValueError, match="gust_range"):
        monte_carlo.Campaign(2, gust_range=(5.0, -5.0))


def test_each_flight_has_its_own_reproducible_truth_steady_wind_and_sensor_noise(tmp_path, fake_fly):
    s = towcable.load_scenario("paper")
    spread = (("cable.CD_basic", 0.2), ("body.mass", 0.1), ("pickup.payload_mass", 0.2))
    campaign = monte_carlo.Campaign(4, seed0=3, steady_range=(-5.0, 5.0), truth_spread=spread)
    truths = [campaign.truth(k, s) for k in range(4)]
    assert truths == [campaign.truth(k, s) for k in range(4)] and len({t["body.mass"] for t in truths}) == 4
    for t in truths:
        assert set(t) == {"cable.CD_basic", "body.mass", "pickup.0.payload_mass", "pickup.1.payload_mass"}
        assert abs(t["cable.CD_basic"] / s.cable.CD_basic - 1) <= 0.2 and abs(t["body.mass"] / s.body.mass - 1) <= 0.1
        assert abs(t["pickup.0.payload_mass"] / 50.0 - 1) <= 0.2 and t["pickup.1.payload_mass"] == 0.0
    steady = [campaign.wind(k).steady for k in range(4)]
    assert len({u for u, _ in steady}) == 4 and all(-5 <= u <= 5 and w == 0.0 for u, w in steady)
    assert monte_carlo.Campaign(4, seed0=3).wind(2) == replace(campaign.wind(2), steady=(0.0, 0.0))  # the draws before
    monte_carlo.run(s, campaign, GuidanceOptions(truth_links=6), tmp_path, lambda line: None)
    for seed, noise_seed, truth in fake_fly["truths"]:
        assert noise_seed == seed and truth == s.replace(truths[seed - 3])
    record = json.loads((tmp_path / "flights" / "00001_closed.json").read_text())
    assert record["truth"] == truths[1]


def test_a_bad_truth_spread_is_refused_naming_the_key():
    with pytest.raises(ValueError, match="truth key aircraft.speed: not a physical key"):
        monte_carlo.Campaign(1, truth_spread=(("aircraft.speed", 0.1),))
    with pytest.raises(ValueError, match=r"truth_spread body.mass = 1.5: allowed range is \(0, 0.9\]"):
        monte_carlo.Campaign(1, truth_spread=(("body.mass", 1.5),))
