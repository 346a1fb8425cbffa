"""The truth plant of a guided flight: the elastic line on CVode, capturing a payload at
the tip's closest approach to its target, the payload joining the tip as the capture model
says, the ground crossing recorded; and the wind it flies through, reproducible."""

import math

import numpy as np
import pytest

import towcable
from towcable.flight.actual_wind import FIELD_POINTS, ActualWind
from towcable.flight.truth_plant import RTOL, TIP, TruthPlant
from towcable.flight.turbulence import one_minus_cosine


@pytest.fixture(scope="module")
def paper40(paper_run):
    run = paper_run(40.0)
    return run.scenario, run.plan


def flown(s, plan, links=6, radius=1.5, wind=ActualWind()):
    plant = TruthPlant(s, wind, links, capture_radius=radius)
    plant.set_control(lambda t: float(plan.control(t)))
    return plant


def test_the_capture_is_at_the_tips_closest_approach(paper40):
    s, plan = paper40
    with flown(s, plan) as plant:
        passed = plant.advance(plan.event_times[-1] + 1.0)
        assert passed is not None and passed.target == 0 and passed.captured
        x, h, vx, vh = plant.outputs(list(TIP))
        assert abs((x - s.pickup[0].x) * vx + (h - s.pickup[0].h) * vh) < 1e-6 * math.hypot(vx, vh)
        assert passed.miss_m == pytest.approx(math.hypot(x - s.pickup[0].x, h - s.pickup[0].h), abs=1e-9)
        assert plant.mass == s.body.mass + s.pickup[0].payload_mass
    # Sampled every millisecond around it, a second flight's tip comes no closer. The two
    # flights stop CVode at different times, so they agree only to its accuracy: a few
    # RTOL of the cable's length (a capture 1 ms off would be 9e-4 m further here).
    accuracy = 10 * RTOL * s.cable.length
    with flown(s, plan) as plant:
        closest = math.inf
        for t in np.arange(passed.time_s - 0.05, passed.time_s + 0.05, 1e-3):
            plant.advance(t)
            x, h = plant.outputs(["x_tip", "h_tip"])
            closest = min(closest, math.hypot(x - s.pickup[0].x, h - s.pickup[0].h))
        assert closest >= passed.miss_m - accuracy


def test_a_target_beyond_the_capture_radius_is_passed_and_not_captured(paper40):
    s, plan = paper40
    with flown(s, plan, radius=0.01) as plant:
        passed = plant.advance(plan.event_times[-1] + 1.0)
        assert passed is not None and not passed.captured
        assert plant.mass == s.body.mass and plant.target == 1


def test_an_impulsive_capture_conserves_the_tip_masss_momentum(paper40):
    s, plan = paper40
    s = s.replace({"pickup.capture": "impulsive"})
    with flown(s, plan) as plant:
        plant.advance(5.0)
        (m_tip,) = plant.outputs(["m_tip"])
        before = plant.x
        plant._capture(s.pickup[0])
        after, names = plant.x, plant.fmu.state_names
        for c in ("vx", "vh"):
            i = names.index(f"{c}[6]")
            assert (m_tip + s.pickup[0].payload_mass) * after[i] == pytest.approx(m_tip * before[i], rel=1e-12)
        moved = [k for k in range(len(names)) if before[k] != after[k]]
        assert sorted(names[k] for k in moved) == ["vh[6]", "vx[6]"]


def test_a_tip_that_goes_into_the_ground_stops_the_truth_where_it_crosses(paper40):
    s, _ = paper40
    with TruthPlant(s, ActualWind(), 6) as plant:
        plant.set_control(lambda t: 2.0)  # paying out without end: the tip sinks into the ground
        plant.advance(25.0)
        strike = plant.ground_strike
        assert strike is not None and plant.t == strike.time_s < 25.0
        x, h, vx, vh = plant.outputs(list(TIP))
        assert (strike.x_m, strike.h_m, strike.speed_mps) == (x, h, math.hypot(vx, vh))
        assert h == pytest.approx(s.terrain.height_at(x), abs=1e-6)
        plant.advance(26.0)
        assert plant.t == strike.time_s  # never integrated on underground


def test_the_same_seed_gives_the_same_turbulence_and_another_seed_another():
    s = towcable.load_scenario("paper")
    a = ActualWind(turbulence="moderate", seed=7).parameters(s, 40.0)
    b = ActualWind(turbulence="moderate", seed=7).parameters(s, 40.0)
    c = ActualWind(turbulence="moderate", seed=8).parameters(s, 40.0)
    u = [f"field_u[{i}]" for i in range(1, FIELD_POINTS + 1)]
    assert [a[k] for k in u] == [b[k] for k in u]
    assert np.std([a[k] - c[k] for k in u]) > 0.5


def test_the_turbulence_fades_in_from_calm_air_at_the_start_and_gusts_add_up():
    s = towcable.load_scenario("paper")
    wind = ActualWind(turbulence="severe", seed=1, cosine=(5.0, 100.0, 600.0))
    x, u, w = wind.field(s, -600.0, 2000.0)
    behind = x <= s.aircraft.x0
    assert np.all(u[behind] == 0.0) and np.all(w[behind] == 0.0)
    calm_u, calm_w = ActualWind(turbulence="severe", seed=1).field(s, -600.0, 2000.0)[1:]
    assert u - calm_u == pytest.approx(one_minus_cosine(x, 5.0, 100.0, 600.0), abs=1e-12)
    ahead = x > s.aircraft.x0 + 200.0  # past the fade-in: the whole turbulence
    assert np.std(calm_u[ahead]) > 0.5 and np.std(calm_w[ahead]) > 0.5


@pytest.mark.parametrize("bad, match", [(dict(turbulence="stormy"), "turbulence = 'stormy'"),
                                        (dict(gust=80.0), "gust = 80 m/s"),
                                        (dict(cosine=(5.0, 0.0, 100.0)), r"length in \(0, inf\) m")])
def test_bad_wind_is_refused_naming_the_field(bad, match):
    with pytest.raises(ValueError, match=match):
        ActualWind(**bad)
