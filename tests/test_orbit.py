"""The aircraft circling a target: the orbit as scenario keys, and the cable settled into
it, turning rigidly with the aircraft."""

import math

import numpy as np
import pytest

import towcable
from towcable.planning.cable_model import open_model
from towcable.planning.orbit import steady_orbit
from towcable.problem.scenario import ScenarioError, orbit_bank_deg
from towcable.studies import sweep as study


@pytest.fixture(scope="module")
def orbit():
    scenario = towcable.load_scenario("orbit")
    with open_model(scenario) as fmu:
        settled = steady_orbit(fmu, scenario)
        u = np.zeros(fmu.nu)
        u[fmu.input_names.index("turn_rate")] = scenario.aircraft.speed / scenario.aircraft.orbit_radius
        yield scenario, settled, fmu, u


def test_the_settled_cable_turns_with_the_aircraft_as_one_body(orbit):
    """Steady in the turning frame: the tip's ground speed is its radius times the turn
    rate, its height and its radius do not change over a turn, and it moves at right
    angles to its radius."""
    scenario, settled, fmu, u = orbit
    omega = scenario.aircraft.speed / scenario.aircraft.orbit_radius
    assert settled.tip_speed_mps == pytest.approx(settled.tip_radius_m * omega, rel=1e-4)
    tip = fmu.tip(settled.state, u)
    centre = np.array([scenario.pickup[0].x, scenario.pickup[0].y])
    radial = np.array([tip["x_tip"], tip["y_tip"]]) - centre
    assert np.dot(radial, [tip["vx_tip"], tip["vy_tip"]]) == pytest.approx(0.0, abs=1e-3 * settled.tip_radius_m)
    assert tip["vh_tip"] == pytest.approx(0.0, abs=1e-4)


def test_a_tight_orbit_holds_the_tip_close_under_its_centre_and_a_wide_one_flings_it_out(orbit):
    scenario, settled, _, _ = orbit
    assert settled.bank_deg == pytest.approx(math.degrees(math.atan(35.0 ** 2 / (9.81 * 125.0))))
    assert settled.tip_radius_m < 0.4 * settled.radius_m and settled.tip_speed_mps < 0.4 * scenario.aircraft.speed
    wide = scenario.replace({"aircraft.orbit_radius": 300.0, "aircraft.speed": 41.2})
    with open_model(wide) as fmu:
        flung = steady_orbit(fmu, wide)
    assert flung.tip_radius_m > flung.radius_m and flung.tip_speed_mps > wide.aircraft.speed


@pytest.mark.parametrize("overrides, message", [
    ({"aircraft.orbit_radius": 60.0}, r"aircraft.orbit_radius = 60 m: at aircraft.speed = 35 m/s the orbit banks 64.3 "
                                      r"deg, above aircraft.bank_max = 60 deg \(at least 72.1 m\)"),
    ({"wind.cross_speed": 2.0}, "wind.cross_speed = 2.0: aircraft.path = orbit needs still air"),
    ({"aircraft.heading": 90.0}, "aircraft.heading = 90.0: with aircraft.path = orbit the aircraft starts on its orbit"),
])
def test_an_orbit_that_cannot_be_flown_steadily_is_refused_by_name(overrides, message):
    with pytest.raises(ScenarioError, match=message):
        towcable.load_scenario("orbit", overrides)


def test_an_orbit_circles_one_target():
    raw = towcable.load_scenario("orbit").to_dict()
    raw["pickup"] = raw["pickup"] * 2
    with pytest.raises(ScenarioError, match="pickup: aircraft.path = orbit circles one target, got 2"):
        towcable.Scenario.from_dict(raw)


def test_the_orbit_study_circles_ever_tighter_at_the_orbit_scenario_s_speed():
    cases = study.paper_cases("orbit")
    assert study.study_scenario("orbit") == "orbit" and study.study_scenario("terrain") == "paper"
    scenario = towcable.load_scenario("orbit")
    for case in cases:
        posed = scenario.replace(case.overrides)
        assert orbit_bank_deg(posed) == pytest.approx(case.coords[0], abs=1e-9)
    assert [c.coords[0] for c in cases] == [30.0, 35.0, 40.0, 45.0, 50.0, 55.0, 60.0]
    with pytest.raises(ScenarioError, match="aircraft.path = 'orbit': needs cable.dims = 3"):
        towcable.load_scenario("paper").replace(cases[0].overrides)  # posed on the paper's case, refused by name


@pytest.mark.slow
def test_from_the_settled_orbit_the_reel_alone_puts_the_tip_on_the_target_at_its_centre():
    """Verified (the tip on the target after the independent re-simulation), the aircraft
    on its circle and at its bank all along, the plan starting from the settled orbit."""
    run = towcable.solve(towcable.load_scenario("orbit"))
    assert run.verified and run.summary.orbit is not None
    traj, a, target = run.trajectory, run.scenario.aircraft, run.scenario.pickup[0]
    assert np.hypot(traj["x_a"] - target.x, traj["y_a"] - target.y) == pytest.approx(
        np.full(len(traj), a.orbit_radius), rel=1e-6)
    assert np.degrees(traj["bank"]) == pytest.approx(np.full(len(traj), run.summary.orbit.bank_deg), abs=1e-9)
    tip0 = np.hypot(traj["x_tip"][0] - target.x, traj["y_tip"][0] - target.y)
    assert tip0 == pytest.approx(run.summary.orbit.tip_radius_m, abs=1e-6)
