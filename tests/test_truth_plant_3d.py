"""The truth plant in three dimensions: the elastic line free in space, its tow point flying
straight and level, in a wind that may blow across the track. In the vertical plane it
flies as the planar truth does; a wind across the track blows it aside, by symmetry the
other way when the wind does; it captures and strikes the ground in space."""

import numpy as np
import pytest

import towcable
from towcable.flight.actual_wind import ActualWind
from towcable.problem.scenario import Scenario
from towcable.flight.truth_plant import RTOL, TIP, TIP_3D, TruthPlant

LINKS = 6


def _reel(t: float) -> float:
    """Reel out, then in, then hold: enough to move every link."""
    return 3.0 if t < 2.0 else -3.0 if t < 4.0 else 0.0


def _flown(scenario, wind, until_s, names, control=_reel, rtol=RTOL):
    """The plant's outputs `names` every 0.5 s up to until_s, and the plant (closed)."""
    with TruthPlant(scenario, wind, LINKS, duration_s=30.0, rtol=rtol) as plant:
        plant.set_control(control)
        rows = []
        for t in np.arange(0.5, until_s + 1e-9, 0.5):
            plant.advance(float(t))
            rows.append(plant.outputs(list(names)))
        return np.array(rows), plant


@pytest.fixture(scope="module")
def flat():
    """The paper's cable over flat ground, planar and in space."""
    planar = towcable.load_scenario("paper", {"terrain.kind": "none"})
    return planar, planar.replace({"cable.dims": 3})


def test_the_3d_truth_in_the_vertical_plane_flies_as_the_planar_truth(flat):
    planar, spatial = flat
    wind = ActualWind(gust=10.0, gust_x=(-300.0, -200.0), steady=(2.0, -0.5))  # a gust on the tip in 3 s
    # the two integrations step differently: at this tolerance they agree to a micrometre
    flat_rows, _ = _flown(planar, wind, 6.0, (*TIP, "tension"), rtol=1e-10)
    space_rows, _ = _flown(spatial, wind, 6.0, (*TIP_3D, "tension"), rtol=1e-10)
    assert np.max(np.abs(space_rows[:, [1, 4]])) < 1e-9  # never leaves the plane
    assert space_rows[:, [0, 2, 3, 5]] == pytest.approx(flat_rows[:, :4], rel=0.0, abs=2e-6)
    assert space_rows[:, 6] == pytest.approx(flat_rows[:, 4], rel=1e-7)


def test_a_gust_across_the_track_blows_the_tip_aside_and_its_mirror_the_other_way(flat):
    _, spatial = flat
    rows = {side: _flown(spatial, ActualWind(gust=10.0, gust_x=(-300.0, -200.0), gust_direction_deg=side), 6.0,
                         TIP_3D, rtol=1e-10)[0] for side in (90.0, -90.0)}
    left, right = rows[90.0], rows[-90.0]
    assert left[-1, 1] > 0.5  # toward +y, as the gust blows
    # mirrored to a micrometre (the integrations see other signs, and step differently)
    assert right[:, :3] * [1.0, -1.0, 1.0] == pytest.approx(left[:, :3], rel=0.0, abs=2e-6)


def test_a_steady_wind_across_the_track_starts_the_truth_from_its_towed_equilibrium_blown_aside(flat):
    _, spatial = flat
    rows, _ = _flown(spatial, ActualWind(cross=5.0), 2.0, TIP_3D, control=lambda t: 0.0)
    assert rows[0, 1] > 20.0  # the cable trails downwind of the tow point's track
    assert np.ptp(rows[:, 1]) < 0.05 and np.ptp(rows[:, 2]) < 0.05  # and stays there


def test_the_3d_truth_captures_a_target_off_the_track_and_strikes_the_ground_beside_it(flat):
    _, spatial = flat
    wind = ActualWind(cross=5.0)
    rows, _ = _flown(spatial, wind, 2.0, TIP_3D)
    x, y, h = rows[-1, :3]  # where the tip is at 2 s
    raw = spatial.to_dict()
    aimed = Scenario.from_dict({**raw, "pickup": [{**raw["pickup"][0], "x": x, "y": y, "h": h}]})
    # the same flight to 2 s, then reeled out into the ground
    _, plant = _flown(aimed, wind, 12.0, TIP_3D, control=lambda t: _reel(t) if t < 2.0 else 4.0)
    (passed,) = plant.captures
    assert passed.captured and passed.time_s == pytest.approx(2.0, abs=1e-3) and passed.miss_m < 1e-3
    assert plant.mass == pytest.approx(spatial.body.mass + aimed.pickup[0].payload_mass)
    strike = plant.ground_strike
    assert strike is not None and strike.h_m == pytest.approx(0.0, abs=1e-6) and strike.y_m > 20.0


def test_a_planar_flight_refuses_a_wind_across_the_track_by_name(flat):
    planar, _ = flat
    for wind, name in ((ActualWind(cross=3.0), "cross = 3"), (ActualWind(gust=5.0, gust_direction_deg=90.0),
                                                                "gust_direction_deg = 90")):
        with pytest.raises(ValueError, match=name + ": a planar flight's wind blows along the track"):
            wind.parameters(planar, 30.0)
