"""The flight's planner on the scenario's rigid model: the remaining problem aimed for the
tip's offset, in the plane and in space, the terrain moved with it whatever its kind; the
tip's motion on the model of the scenario's dimensions; in space, the estimate of the
truth on that model and the tally of the truth's flight."""

import numpy as np
import pytest

import towcable
from towcable.flight.actual_wind import ActualWind
from towcable.flight.estimate import StateEstimator
from towcable.flight.flight_summary import FlightTally
from towcable.flight.guidance_options import GuidanceOptions
from towcable.flight.planner import FMUPlanner
from towcable.flight.truth_plant import TIP_3D, TruthPlant
from towcable.problem.scenario import Scenario


def _over(terrain: dict, dims: int) -> Scenario:
    """The paper's case in `dims` dimensions over the terrain section given."""
    raw = towcable.load_scenario("paper", {"cable.dims": dims}).to_dict()
    return Scenario.from_dict({**raw, "terrain": {**raw["terrain"], **terrain}})


GRID = {"kind": "grid", "grid_x": [-1000.0, 0.0, 1000.0, 2000.0], "grid_y": [-500.0, 0.0, 500.0],
        "grid_height": [[0.0, 0.0, 0.0, 0.0], [0.0, 0.5, 0.8, 0.0], [0.0, 0.0, 0.0, 0.0]]}
SCATTERED = {"kind": "scattered", "points": [[-1000.0, -500.0, 0.0], [2000.0, -500.0, 0.0], [500.0, 0.0, 0.5],
                                             [-1000.0, 500.0, 0.0], [2000.0, 500.0, 0.0]]}


def test_in_space_the_targets_move_by_the_offset_at_capture_and_the_map_by_the_offset_now():
    scenario = _over(GRID, 3)
    planner = FMUPlanner(scenario, 6)
    try:
        problem = planner.remaining(0, 120.0, np.array([1.0, 2.0, 0.25]), np.array([4.0, 5.0, 0.125]))
    finally:
        planner.close()
    for moved, real in zip(problem.pickup, scenario.pickup):
        assert (moved.x, moved.y, moved.h) == (real.x + 1.0, real.y + 2.0, real.h + 0.25)
    assert problem.terrain.grid_x == tuple(x + 4.0 for x in GRID["grid_x"])
    assert problem.terrain.grid_y == tuple(y + 5.0 for y in GRID["grid_y"])
    assert problem.terrain.clearance == scenario.terrain.clearance + 0.25  # the larger of the two heights
    assert problem.body.mass == 120.0
    # the moved map under a moved point is the real one under the real point
    assert problem.terrain.height_at(504.0, 5.0) == pytest.approx(scenario.terrain.height_at(500.0, 0.0), abs=1e-12)


def test_in_the_plane_a_scattered_map_moves_along_the_track_alone():
    scenario = _over(SCATTERED, 2)
    planner = FMUPlanner(scenario, 6)
    try:
        problem = planner.remaining(0, 100.0, np.array([1.0, 0.0]), np.array([4.0, 0.0]))
    finally:
        planner.close()
    assert [list(p) for p in problem.terrain.points] == [[x + 4.0, y, h] for x, y, h in SCATTERED["points"]]
    assert [(p.x, p.y) for p in problem.pickup] == [(p.x + 1.0, p.y) for p in scenario.pickup]


def test_the_tip_s_motion_is_the_model_s_tip_in_the_scenario_s_dimensions():
    for dims, names in ((2, ["x_tip", "h_tip", "vx_tip", "vh_tip"]),
                        (3, ["x_tip", "y_tip", "h_tip", "vx_tip", "vy_tip", "vh_tip"])):
        planner = FMUPlanner(towcable.load_scenario("paper", {"cable.dims": dims}), 6)
        try:
            x = planner.fmu.x0
            expected = planner.fmu.outputs_at(x, np.zeros(planner.fmu.nu), names)
            assert np.array_equal(planner.tip_motion(x, 100.0), expected) and len(expected) == 2 * dims
        finally:
            planner.close()


def test_in_space_the_estimate_maps_the_truth_onto_the_planner_and_the_tally_measures_in_space():
    raw = _over(GRID, 3).to_dict()
    scenario = Scenario.from_dict({**raw, "wind": {**raw["wind"], "cross_speed": 5.0}})
    links = scenario.cable.n_links
    with TruthPlant(scenario, ActualWind(), links, 30.0) as plant:
        planner = FMUPlanner(scenario, 6)
        try:
            estimator = StateEstimator(scenario, GuidanceOptions(truth_links=links), plant.state_names,
                                       planner.state_names)
            measured = estimator.measure(plant.x)
            tally = FlightTally(scenario, links, plant.state_names)
            row = tally.record(plant, 0.0, True)
            rigid = dict(zip(planner.state_names, planner.fmu.x0))
        finally:
            planner.close()
        tip = plant.outputs(list(TIP_3D))
    assert np.array_equal(measured.tip, tip)  # the last mass is the tip
    estimate = dict(zip(planner.state_names, measured.x_hat))
    # the elastic truth blown aside in its equilibrium, as the rigid planner's own is
    for j in range(1, links + 1):
        assert estimate[f"phi[{j}]"] == pytest.approx(rigid[f"phi[{j}]"], abs=2e-3) and rigid[f"phi[{j}]"] > 0.03
        assert estimate[f"theta[{j}]"] == pytest.approx(rigid[f"theta[{j}]"], abs=2e-3)
    target = scenario.pickup[0]
    assert row["y_tip"] == tip[1] and row["clearance"] == tip[2] - scenario.terrain.height_at(tip[0], tip[1])
    assert tally.closest[0] == pytest.approx(np.linalg.norm(tip[:3] - [target.x, target.y, target.h]), rel=1e-12)
