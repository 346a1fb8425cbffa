"""Planning on the 3-D cable: the third dimension's scenario keys, the planar problem
reproduced by the 3-D planner in the vertical plane, and a cross-wind pickup that only a
free flight path makes."""

import json
import math

import numpy as np
import pytest

import towcable
from towcable.cli import main
from towcable.flight.actual_wind import ActualWind
from towcable.flight.flight_log import read_flight
from towcable.flight.guidance_options import GuidanceOptions
from towcable.logs import runlog
from towcable.optimizer.ocp_solver import solve_ocp
from towcable.planning.cable_model import open_model
from towcable.problem.pickup import discretisation, ipopt_options, pickup_ocp
from towcable.problem.scenario import ScenarioError


@pytest.mark.parametrize("key, value", [("pickup.0.y", 10.0), ("wind.cross_speed", 5.0), ("aircraft.heading", 30.0),
                                        ("aircraft.path", "free"), ("wind.vertical_speed", 1.0)])
def test_a_key_of_the_third_dimension_needs_dims_3_and_says_so(key, value):
    with pytest.raises(ScenarioError, match=rf"{key} = .*: needs cable.dims = 3"):
        towcable.load_scenario("paper", {key: value})
    assert towcable.load_scenario("paper", {key: value, "cable.dims": 3}).cable.dims == 3


def test_a_free_flight_path_needs_its_speed_band_to_hold_the_aircraft_s_speed():
    with pytest.raises(ScenarioError, match=r"aircraft.speed = 45 m/s: with aircraft.path = free it must lie in "
                                            r"\[aircraft.speed_min, aircraft.speed_max\] = \[50, 60\] m/s"):
        towcable.load_scenario("paper", {"cable.dims": 3, "aircraft.path": "free", "aircraft.speed_min": 50.0})


def test_the_3d_fmu_starts_on_the_scenario_s_flight_path():
    s = towcable.load_scenario("paper", {"cable.dims": 3, "aircraft.heading": 90.0, "wind.cross_speed": 5.0})
    start = s.model_start()
    assert start["V_a"] == s.aircraft.speed and start["psi_a"] == pytest.approx(math.pi / 2) and start["vh_a"] == 0.0
    assert s.model_parameters()["wind_cross"] == 5.0
    assert towcable.load_scenario("paper").model_parameters() == towcable.load_scenario("paper").fmu_parameters()


ROWS_3D = [[-1000.0, 0.0, 4.0, -0.5], [2000.0, 0.0, 4.0, -0.5]]  # a table constant across x


def test_a_wind_table_s_3d_rows_set_the_fmu_s_columns_and_the_planar_model_refuses_them():
    params = towcable.load_scenario("paper", {"cable.dims": 3, "wind.points": ROWS_3D}).model_parameters()
    assert [params[f"wind_table_{c}[{i}]"] for i in (1, 2) for c in ("v", "cross", "vertical")] == [0.0, 4.0, -0.5] * 2
    with pytest.raises(ScenarioError, match=r"wind.points = .*across, vertical.*: needs cable.dims = 3"):
        towcable.load_scenario("paper", {"wind.points": ROWS_3D})


@pytest.mark.slow
def test_a_wind_table_s_cross_track_and_vertical_columns_blow_the_3d_model_as_its_constants_do():
    """A table constant across x is the constant wind, on the 3-D FMU."""
    from towcable.planning.cable_model import open_model

    tabled = towcable.load_scenario("paper", {"cable.dims": 3, "wind.points": ROWS_3D})
    constant = towcable.load_scenario("paper", {"cable.dims": 3, "wind.cross_speed": 4.0, "wind.vertical_speed": -0.5})
    with open_model(tabled, equilibrium=False) as a, open_model(constant, equilibrium=False) as b:
        x = a.x0 + np.random.default_rng(2).uniform(-0.01, 0.01, a.nx)
        u = np.zeros(a.nu)
        assert np.allclose(a.derivatives(x, u), b.derivatives(x, u), rtol=1e-13, atol=1e-13)


@pytest.mark.slow
@pytest.mark.parametrize("height", [0.0, 40.0])
def test_the_3d_planner_in_the_vertical_plane_reproduces_the_planar_plan(paper_run, height):
    planar = paper_run(height)
    run = towcable.solve(planar.scenario.replace({"cable.dims": 3}))
    assert run.verified and run.J == pytest.approx(planar.J, rel=1e-6)
    assert np.max(np.abs(run.trajectory["y_tip"])) == 0.0  # no force ever leaves the plane
    assert run.summary.miss_m == pytest.approx(planar.summary.miss_m, abs=1e-4)


@pytest.mark.slow
def test_in_a_cross_wind_the_free_flight_path_puts_the_tip_on_the_track_within_the_aircraft_s_limits(tmp_path):
    scenario = towcable.load_scenario("paper", {"terrain.height": 40.0, "cable.dims": 3, "wind.cross_speed": 5.0,
                                                "aircraft.path": "free"})
    run = towcable.solve(scenario, log_dir=tmp_path)
    assert run.verified  # tip on both targets (y = 0) after the independent re-simulation
    traj, a = run.trajectory, scenario.aircraft
    assert np.max(np.abs(traj["bank"])) <= math.radians(a.bank_max) * (1 + 1e-3)
    assert a.speed_min * (1 - 1e-3) <= np.min(traj["V_a"]) and np.max(traj["V_a"]) <= a.speed_max * (1 + 1e-3)
    assert np.min(traj["y_a"]) < -20.0  # it flies upwind of the track to put the tip on it
    assert traj["bank"][0] == 0.0  # it rolls into the turn from the straight flight it starts in
    log = runlog.read(run.log_path)  # the log holds the third dimension: the state by its names, y, the scene's y
    names, logged = log.first("/run/identity")["state_names"], log.trajectory
    assert all(len(m["state"]) == len(names) for m in log.all("/trajectory"))
    assert logged["y_a"] == pytest.approx(np.interp(logged["time"], traj["time"], traj["y_a"]), abs=1e-9)
    assert logged["y_tip"] == pytest.approx(np.interp(logged["time"], traj["time"], traj["y_tip"]), abs=1e-9)
    assert logged["y[6]"] == pytest.approx(logged["y_tip"]) and np.max(np.abs(logged["y[3]"])) > 1.0
    cable = log.all("/scene")[len(log.all("/scene")) // 2]["entities"][0]["lines"][0]["points"]
    assert len(cable) == 7 and max(abs(p["y"]) for p in cable) > 1.0


def test_a_guided_flight_in_3d_on_the_filter_or_a_free_path_is_refused_by_name_before_anything_is_built():
    scenario = towcable.load_scenario("paper", {"cable.dims": 3})
    with pytest.raises(ValueError, match=r"estimator = ekf: the filter is planar only"):
        towcable.fly(scenario, options=GuidanceOptions(estimator="ekf"))
    with pytest.raises(ValueError, match=r"aircraft.path = free: in guided flight the aircraft flies straight"):
        towcable.fly(scenario.replace({"aircraft.path": "free"}), options=GuidanceOptions(estimator="truth-map"))


def test_the_3d_plan_flown_open_loop_in_a_cross_gust_is_blown_off_its_targets_and_logged_in_space(tmp_path):
    # the paper's gust turned across the track, 2 m/s, over the stretch the tip flies before its first target
    argv = ["fly", "--dims", "3", "--estimator", "truth-map", "--open-loop", "--gust", "2", "--gust-direction", "90",
            "--truth-links", "10", "--out", str(tmp_path / "out"), "--log-dir", str(tmp_path / "logs"), "--json",
            str(tmp_path / "summary.json")]
    assert main(argv) == 1  # not all captured
    (path,) = (tmp_path / "logs").glob("*.mcap")
    _, flight = read_flight(path)
    summary = flight.summary
    assert summary.captured == (False, False) and min(summary.miss_m) > 1.5  # beyond the capture radius
    assert not summary.ground_strike and json.loads((tmp_path / "summary.json").read_text())["miss_m"] == list(
        summary.miss_m)
    y_tip = np.array(flight.trajectory["y_tip"])
    assert y_tip.max() > 0.5 and np.array_equal(y_tip, flight.trajectory["y[10]"])  # blown aside; the tip the last mass
    cables = [m["entities"][0]["lines"][0]["points"] for m in runlog.read(path, {"/scene"}).all("/scene")]
    assert len(cables[-1]) == 11 and cables[-1][-1]["y"] == pytest.approx(y_tip[-1])  # the scene in space
    assert max(abs(p["y"]) for cable in cables for p in cable) > 0.5


def test_a_3d_flight_whose_first_plan_cannot_be_made_says_so_in_a_line(tmp_path, capsys):
    # a target 60 m off the track: the reel alone, the flight path fixed, cannot swing the tip there
    argv = ["fly", "--dims", "3", "--estimator", "truth-map", "--open-loop", "--set", "pickup.0.y=60",
            "--set", "solver.max_iterations=30", "--no-log", "--out", str(tmp_path)]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "towcable fly: error: the first plan failed" in err and "Traceback" not in err


def test_a_steady_wind_across_the_track_is_refused_in_guided_flight_by_name():
    scenario = towcable.load_scenario("paper", {"cable.dims": 3})
    with pytest.raises(ValueError, match=r"cross = 2 m/s: a steady wind across the track blows the truth aside"):
        towcable.fly(scenario, ActualWind(cross=2.0), GuidanceOptions(estimator="truth-map"))


def _grid_map(f, xs, ys) -> dict:
    """Scenario keys of a grid map of f(x, y) (rows per y)."""
    heights = f(np.asarray(xs)[None, :], np.asarray(ys)[:, None])
    return {"terrain.kind": "grid", "terrain.grid_x": list(xs), "terrain.grid_y": list(ys),
            "terrain.grid_height": heights.tolist()}


def _paper_hill(x, y):
    return np.where((x > 500.0) & (x < 900.0), 40.0 * np.sin(np.pi * (x - 500.0) / 400.0), 0.0) + 0.0 * y


@pytest.mark.slow
def test_the_paper_s_hill_as_a_grid_map_gives_the_hill_s_plan_on_the_3d_planner(paper_run):
    """The hill sampled every 10 m, flat across the track: the plan of the hill itself, to
    the spline's error of its corners, and still in the vertical plane."""
    grid = _grid_map(_paper_hill, np.arange(0.0, 2001.0, 10.0), np.array([-600.0, -200.0, 200.0, 600.0]))
    run = towcable.solve(towcable.load_scenario("paper", {"cable.dims": 3, **grid}))
    assert run.verified and run.J == pytest.approx(paper_run(40.0).J, rel=1e-6)
    assert np.max(np.abs(run.trajectory["y_tip"])) == 0.0


@pytest.mark.slow
def test_by_a_mound_off_the_track_the_tip_clears_the_ground_it_passes_and_the_free_path_is_cheaper(tmp_path):
    """A 40 m mound at x = 700 m, its top 60 m left of the track (+y); the clearance
    re-checked on the mound itself (not its grid) along the re-simulated tip path, and the
    free path cheaper than the reel alone (it slows and climbs, J 44 against 144), the
    mound's slope across the track drawing the tip out of the plane."""
    def mound(x, y):
        return 40.0 * np.exp(-((x - 700.0) / 150.0) ** 2 - ((y - 60.0) / 150.0) ** 2)

    keys = {"cable.dims": 3, **_grid_map(mound, np.arange(0.0, 2001.0, 20.0), np.arange(-400.0, 401.0, 20.0))}
    runs = {path: towcable.solve(towcable.load_scenario("paper", {**keys, "aircraft.path": path}), log_dir=tmp_path)
            for path in ("fixed", "free")}
    for run in runs.values():
        traj = run.trajectory
        assert run.verified
        assert np.min(traj["h_tip"] - mound(traj["x_tip"], traj["y_tip"])) > 1.0 - 0.02  # the grid's error, 20 m cells
    assert runs["free"].J < runs["fixed"].J
    assert np.max(np.abs(runs["free"].trajectory["y_tip"])) > 0.1  # the slope across the track moves it out of the plane
    log = runlog.read(runs["free"].log_path)
    terrain = log.first("/scene/static")["entities"][0]["lines"]
    assert len(terrain) > 1 and any(p["y"] != 0.0 for p in terrain[1]["points"])  # the map's profiles across the track


def _terminal_signals(scenario: towcable.Scenario, x0=None) -> list[set[str]]:
    with open_model(scenario) as fmu:
        ocp = pickup_ocp(scenario, fmu, None if x0 is None else x0(fmu))
    return [{s for c in ph.terminal for s in c.signals} for ph in ocp.phases]


def _tilted(fmu) -> np.ndarray:
    x = fmu.x0.copy()
    x[fmu.state_names.index("phi[3]")] = 1e-3
    return x


@pytest.mark.parametrize("overrides, start, held", [
    ({}, None, False), ({"wind.vertical_speed": 1.0}, None, False), ({"pickup.capture": "impulsive"}, None, False),
    ({"wind.points": [[0.0, 0.0, 0.0, 0.0], [500.0, 1.0, 0.0, 0.5]]}, None, False), ({"wind.cross_speed": 2.0}, None, True), ({"pickup.1.y": 5.0}, None, True),
    ({"aircraft.path": "free"}, None, True), ({"aircraft.heading": 10.0}, None, True),
    ({"wind.points": [[0.0, 0.0, 0.0, 0.0], [500.0, 1.0, 1.0, 0.0]]}, None, True), ({}, _tilted, True)])
def test_the_tip_s_cross_track_target_is_held_unless_nothing_can_move_the_tip_off_the_plane(overrides, start, held):
    """In the vertical plane (path fixed, no wind across, targets and start in the plane)
    y_tip = 0 holds of itself; a constraint for it would be dependent on the others."""
    scenario = towcable.load_scenario("paper", {"cable.dims": 3, **overrides})
    for signals in _terminal_signals(scenario, start):
        assert {"x_tip", "h_tip"} <= signals and ("y_tip" in signals) == held


def test_in_the_vertical_plane_a_3d_re_plan_converges_as_the_planar_one_does():
    """Warm from the rest of the plan after a gust along the track: the same iterations
    and the same J as the planar planner (with the dependent constraint IPOPT regularised
    its KKT matrix at every iteration and took about twice as many)."""
    results = []
    for dims in (2, 3):
        s = towcable.load_scenario("paper", {"terrain.height": 40.0, "cable.dims": dims})
        with open_model(s) as fmu:
            nominal = solve_ocp(pickup_ocp(s, fmu), discretisation(s), ipopt_options(s))
            start = nominal.plan.after(2.0)
            x = start.phases[0].x[0].copy()
            x[fmu.state_names.index("omega[6]")] += 0.01  # the tip swinging a little faster than planned
            results.append(solve_ocp(pickup_ocp(s, fmu, x), discretisation(s), ipopt_options(s), start=start))
    planar, spatial = results
    assert planar.ipopt.converged and spatial.ipopt.converged
    assert spatial.ipopt.iterations == planar.ipopt.iterations
    assert spatial.J == pytest.approx(planar.J, rel=1e-9)


@pytest.mark.slow
def test_the_3d_flight_guided_in_calm_air_puts_the_tip_on_both_targets():
    scenario = towcable.load_scenario("paper", {"cable.dims": 3})
    options = GuidanceOptions(estimator="truth-map", truth_links=10, replan_timing="latency", replan_iterations=8)
    summary = towcable.fly(scenario, ActualWind(), options).summary
    assert summary.captured == (True, True) and not summary.ground_strike and summary.aborted == (False, False)
    assert max(summary.miss_m) < 0.05 and summary.min_clearance_m > 0.5
