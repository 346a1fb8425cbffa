"""Bad parameters, states and calls give a clear error naming the variable, never a crash."""

import dataclasses
import re
import subprocess
import sys
from ctypes import c_double

import numpy as np
import pytest

import towcable
from towcable import cli
from towcable.base import cluster
from towcable.figures import figure_process
from towcable.logs import runlog
from towcable.problem import scenario
from towcable.flight.actual_wind import ActualWind
from towcable.planning.run import logged_plan
from towcable.fmi import FMUError
from towcable.model.cable_fmu import CableFMU
from towcable.optimizer.mesh import MeshOptions
from towcable.optimizer.ocp import Discretisation
from towcable.optimizer.ocp_solver import IPOPTOptions
from towcable.planning.simulate import SimulationError, simulate


@pytest.mark.parametrize("name, value, allowed", [
    ("d", -0.002, "(0, inf)"), ("l", 0.0, "(0, inf)"), ("m_end", 0.0, "(0, inf)"),
    ("rho_cable", -1.0, "(0, inf)"), ("l1", -5.0, "(0, inf)"), ("rho_air", float("nan"), "[0, inf)"),
    ("wind_table_n", 65, "[0, 64]"),
])
def test_out_of_range_parameter_is_refused_with_its_name_and_range(fmu_path, name, value, allowed):
    with pytest.raises(FMUError) as e:
        CableFMU(fmu_path(6), {name: value})
    assert f"{name} = " in str(e.value) and allowed in str(e.value)


def test_table_that_is_not_increasing_is_refused(fmu_path):
    with pytest.raises(FMUError, match="wind_table_x: must be strictly increasing"):
        CableFMU(fmu_path(6), {"wind_table_n": 2, "wind_table_x[1]": 5.0, "wind_table_x[2]": 5.0})


def test_nonfinite_state_is_refused_with_its_name(cable):
    fmu = cable(6)
    x = fmu.x0.copy()
    x[6] = np.inf
    with pytest.raises(FMUError, match=r"theta\[3\] = inf is not allowed"):
        fmu.derivatives(x, np.zeros(3))


def test_nonpositive_l1_during_evaluation_is_refused(cable):
    fmu = cable(6)
    x = fmu.x0.copy()
    x[16] = 0.0
    with pytest.raises(FMUError, match=r"l1 = 0 is not allowed: l1 must be finite and in \(0, inf\) m"):
        fmu.derivatives(x, np.zeros(3))


def test_reeling_in_the_whole_link_stops_the_simulation_cleanly(fmu_path):
    # l1 = 100 - 2.5 t^2 reaches 0 at t = 6.32 s: the solver stops there with a message.
    with pytest.raises(SimulationError, match=r"simulation stopped: .*t = 6\.3"):
        simulate(fmu_path(6), 6, {}, np.array([0.0, 30.0]), np.array([-5.0, -5.0]), 30.0)


def test_calls_in_the_wrong_mode_are_refused(fmu_path):
    fmu = CableFMU(fmu_path(6))
    try:
        fmu._call("fmi2Reset")
        out = (c_double * fmu.nx)()
        with pytest.raises(FMUError, match="fmi2GetDerivatives: not allowed"):
            fmu._call("fmi2GetDerivatives", out, fmu.nx)
        fmu.initialize()
        with pytest.raises(FMUError, match="computed by the model and cannot be set"):
            fmu.set_values({"x_tip": 1.0})
        fmu.initialize()
        with pytest.raises(FMUError, match="d cannot be set in the current state"):
            fmu.set_values({"d": 0.003})
        fmu.initialize()
        with pytest.raises(FMUError, match="is not a state or an input"):
            fmu.directional(["der(omega[1])"], ["m_end"], np.ones(1))
        fmu.initialize()
        with pytest.raises(FMUError, match="m_end is a parameter, not an unknown"):  # a column asked
            fmu.directional(["der(omega[1])", "m_end"], ["theta[1]"], np.ones(1))
    finally:
        fmu.close()


def test_tunable_mass_can_change_at_an_event(cable):
    fmu = cable(6)
    x = fmu.x0.copy()
    before = fmu.derivatives(x, np.zeros(3))
    fmu.set_tunable({"m_end": 150.0})
    after = fmu.derivatives(x, np.zeros(3))
    assert not np.allclose(before, after)
    with pytest.raises(FMUError, match="m_end = -1"):
        fmu.set_tunable({"m_end": -1.0})


@pytest.mark.parametrize("overrides, message", [
    ({"terrain.heigth": 1.0}, "terrain.heigth: unknown key"),
    ({"cable.n_links": 0}, r"cable.n_links = 0 is out of range: allowed \[1, 30\]"),
    ({"body.mass": "heavy"}, "body.mass: expected float"),
    ({"wind.points": [[0, 1], [0, 2]]}, r"wind.points\[1\]: x must be strictly increasing"),
    ({"terrain.kind": "mountain"}, "terrain.kind = 'mountain': allowed values are none, hill, table, grid, scattered"),
    ({"terrain.kind": "grid", "terrain.grid_x": [0, 100], "terrain.grid_y": [0]},
     "terrain.grid_y: a grid terrain needs at least 2 values, got 1"),
    ({"terrain.kind": "grid", "terrain.grid_x": [0, 100, 50], "terrain.grid_y": [0, 1]},
     "terrain.grid_x: must be strictly increasing"),
    ({"terrain.kind": "grid", "terrain.grid_x": [0, 100, 200], "terrain.grid_y": [0, 1],
      "terrain.grid_height": [[0, 0, 0], [0, 0]]},
     r"terrain.grid_height: expected 2 rows \(one per grid_y\) of 3 heights \(one per grid_x\)"),
    ({"terrain.kind": "grid", "terrain.grid_x": [0, 1], "terrain.grid_y": [0, 1],
      "terrain.grid_height": [[0, 0], [0, 1e5]]},
     r"terrain.grid_height: height 100000.0 m is out of range: allowed \[-500, 9000\] m"),
    ({"terrain.kind": "grid", "terrain.grid_x": [0, 1], "terrain.grid_y": [0, 1],
      "terrain.grid_height": [[0, 0], [0, float("nan")]]}, r"terrain.grid_height\[1\]: expected a list of finite"),
    ({"terrain.kind": "scattered", "terrain.points": [[0, 0, 1], [100, 0, 2]]},
     "terrain.points: a scattered terrain needs at least 3 points"),
    ({"terrain.kind": "scattered", "terrain.points": [[0, 0, 1], [100, 50, 2], [200, 100, 0]]},
     "terrain.points: the scattered points lie on one line"),
    ({"terrain.kind": "scattered", "terrain.points": [[0, 0, 1], [0, 0, 2], [200, 100, 0]]},
     r"terrain.points: two points share one \(x, y\)"),
    ({"terrain.kind": "scattered", "terrain.points": [[0, 0, 1], [1, 2]]}, r"terrain.points\[1\]: expected a list of 3"),
    ({"solver.hessian": "newton"}, "solver.hessian = 'newton': allowed values are auto, cost, lbfgs"),
    ({"pickup.0.max_capture_speed": -5.0}, r"pickup\.0\.max_capture_speed = -5.0 is out of range: allowed \(0, inf\]"),
    ({"pickup.0.max_impulse": 100.0}, r"pickup\.0\.max_impulse: needs pickup\.0\.capture = impulsive"),
    ({"pickup.capture": "elastic"}, r"capture = 'elastic': allowed values are paper, impulsive"),
    ({"solver.tension_max": 500.0, "solver.tension_min": 900.0}, r"solver.tension_max: must be greater than"),
    ({"solver.mesh_tolerance": 1.0}, r"solver.mesh_tolerance = 1.0 is out of range: allowed \[0, 1\)"),
    ({"solver.mesh_tolerance": 1e-3, "solver.max_intervals_per_phase": 30},
     r"solver.max_intervals_per_phase = 30: with a mesh tolerance it must be at least twice"),
])
def test_bad_scenario_names_the_key(overrides, message):
    with pytest.raises(scenario.ScenarioError, match=message):
        scenario.load_scenario(overrides=overrides)


@pytest.mark.parametrize("overrides, message", [
    ({"environment.g": 0.0}, r"environment.g = 0.0 is out of range: allowed \[1, 30\] \(a pickup needs gravity"),
    ({"cable.l1_initial": 1e9}, r"cable.l1_initial = 1000000000.0 is out of range: allowed \(0, 5000\]"),
    ({"aircraft.speed": 400.0}, r"aircraft.speed = 400.0 is out of range: allowed \(0, 150\]"),
    ({"cable.n_links": 30, "cable.link_length": 400.0}, r"the whole cable .* = 11700 m\) must be at most 10000 m"),
    ({"solver.max_wall_s": 0.0}, r"solver.max_wall_s = 0.0 is out of range"),
    ({"terrain.height": float("nan")}, "terrain.height = nan: must be a finite number"),
])
def test_unphysical_values_are_refused_with_the_allowed_range_and_why(overrides, message):
    with pytest.raises(scenario.ScenarioError, match=message):
        scenario.load_scenario(overrides=overrides)


@pytest.mark.parametrize("overrides, message", [
    ({"pickup.0.h": -1.0}, r"pickup\.0\.h = -1 m: the target is below the ground or inside the terrain"),
    ({"terrain.height": 40.0, "terrain.x0": 300.0, "pickup.0.h": 5.0},
     r"pickup\.0\.h = 5 m: the target is below the ground or inside the terrain \(ground 20 m at x = 400 m"),
    ({"pickup.1.x": 300.0}, r"pickup\.1\.x = 300 m: targets must be in flight order"),
    ({"pickup.0.x": -700.0}, r"pickup\.0\.x = -700 m: the target is behind the tip's starting position"),
    ({"aircraft.altitude": 900.0}, r"pickup\.0\.h = 2 m: the cable \(600 m\) cannot reach below 300 m"),
    ({"pickup.0.h": 600.0}, r"pickup\.0\.h = 600 m: the target must be below the aircraft"),
    ({"pickup.2.x": 1.0}, "pickup.2.x: there is no pickup 2"),
])
def test_geometry_that_cannot_be_a_pickup_is_refused_when_read(overrides, message):
    with pytest.raises(scenario.ScenarioError, match=message):
        scenario.load_scenario(overrides=overrides)


def test_target_behind_the_tip_at_equilibrium_is_refused_before_the_solve():
    s = scenario.load_scenario(overrides={"pickup.0.x": -500.0})  # within the cable's reach of x0, behind the tip
    with pytest.raises(scenario.ScenarioError,
                       match=r"pickup\.0\.x = -500 m: the target is behind the tip's starting position \(x = -405.60 m\)"):
        towcable.solve(s)


def test_missing_pickup_field_names_the_key(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text("[[pickup]]\nh = 2.0\n")
    with pytest.raises(scenario.ScenarioError, match=r"pickup\.0\.x: missing"):
        scenario.load_scenario(f)


def test_cli_reports_bad_input_without_a_traceback(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text("[cable]\ndiameter = -1\n[[pickup]]\nx = 400\n")
    r = subprocess.run([sys.executable, "-m", "towcable.cli", "equilibrium", str(f)], capture_output=True, text=True)
    assert r.returncode == 2
    assert "cable.diameter = -1.0 is out of range" in r.stderr
    assert "Traceback" not in r.stderr


def test_bad_optimizer_options_name_the_field_and_the_allowed_values():
    with pytest.raises(ValueError, match="hessian = 'newton': allowed values are auto, cost, lbfgs"):
        IPOPTOptions(hessian="newton")
    with pytest.raises(ValueError, match=r"tolerance = 0.0: allowed \(0, 1\)"):
        MeshOptions(tolerance=0.0)
    with pytest.raises(ValueError, match="max_intervals_per_phase = 1, max_passes = 8: allowed at least 2"):
        MeshOptions(max_intervals_per_phase=1)
    with pytest.raises(ValueError, match="mesh, phase 0: interval fractions must be positive and sum to 1"):
        Discretisation((2,), mesh=((0.5, 0.4),))


@pytest.mark.parametrize("args, message", [
    (["--cosine-gust", "5,100"], "--cosine-gust = '5,100': give 3 numbers"),
    (["--truth-links", "1"], "truth_links = 1: allowed range is [2, 30]"),
    (["--replan-every", "0"], "replan_every_s = 0: allowed range"),
    (["--gust", "90"], "gust = 90 m/s: allowed range is [-50, 50]"),
    (["--monte-carlo", "0"], "flights = 0: allowed range"),
    (["--turbulence", "light", "--seed", "-1"], "seed = -1: allowed range is [0, 2^63)"),
    (["--monte-carlo", "3", "--gust", "5"], "--gust: for one flight; a Monte Carlo"),
    (["--workers", "2"], "--workers: for a Monte Carlo campaign (--monte-carlo N); one flight runs here"),
    (["--monte-carlo", "1", "--workers", "0"], "workers = 0: allowed range is [1, 256]"),
    (["--replan-timing", "cpu"], "argument --replan-timing: invalid choice: 'cpu'"),
    (["--replan-iterations", "0"], "replan_iterations = 0: allowed range is [1, 1000]"),
    (["--gust", "5", "--gust-direction", "90"], "gust_direction_deg = 90: a planar flight's wind blows along"),
    (["--dims", "3"], "estimator = ekf: the filter is planar only; fly in 3-D with estimator truth-map"),
    (["--dims", "3", "--monte-carlo", "2"], "estimator = ekf: the filter is planar only"),
    (["--dims", "3", "--estimator", "truth-map", "--gust-direction", "200"],
     "gust_direction_deg = 200: allowed range is [-180, 180]"),
])
def test_fly_reports_bad_input_without_a_traceback(args, message, tmp_path):
    r = subprocess.run([sys.executable, "-m", "towcable.cli", "fly", "--out", str(tmp_path), "--no-log", *args],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2, r.stderr
    assert message in r.stderr and "Traceback" not in r.stderr


@pytest.mark.parametrize("args, message", [
    (["--co-simulation", "--interval", "0"], r"--interval = 0: allowed \(0, inf\) s"),
    (["--co-simulation", "--duration", "1", "--u-reel", "-2000"],
     r"co-simulation stopped: at t = 0\.3.*fmi2DoStep: stopped at t = 0\.3\d* s short of"),
])
def test_simulate_reports_bad_input_and_a_failed_step_without_a_traceback(args, message, tmp_path):
    r = subprocess.run([sys.executable, "-m", "towcable.cli", "simulate", "--out", str(tmp_path), *args],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2, r.stderr
    assert re.search(message, r.stderr) and "Traceback" not in r.stderr


def _refused(argv: list[str], capsys) -> str:
    """Runs the command in this process and returns its error: one line, exit code 2, nothing
    printed before it."""
    code = cli.main(argv)
    out, err = capsys.readouterr()
    assert code == 2, err
    assert out == "" and err.count("\n") == 1, (out, err)
    return err


@pytest.fixture
def nothing_starts(monkeypatch):
    """Fails the test if a figure process or a cluster is started."""
    def started(*args, **kwargs):
        raise AssertionError("started before the input was checked")

    monkeypatch.delenv(cluster.SCHEDULER_ENV, raising=False)
    monkeypatch.setattr(figure_process, "FigureProcess", started)
    monkeypatch.setattr(cluster, "client", started)


@pytest.mark.parametrize("content, message", [
    (b"\x89\x82\x00garbage\xff", r"not a text file in UTF-8 \(byte 0x89 at position 0\)"),
    ('name = "caf\xe9"\n'.encode("latin-1"), r"not a text file in UTF-8 \(byte 0xe9 at position 11\)"),
    (b"x = " + b"[" * 5000 + b"]" * 5000, "arrays or tables nested too deeply to read"),
])
def test_scenario_file_that_is_no_toml_text_is_named(content, message, tmp_path, capsys):
    f = tmp_path / "s.toml"
    f.write_bytes(content)
    err = _refused(["equilibrium", str(f)], capsys)
    assert re.search(f"{re.escape(str(f))}: {message}", err)


def test_scenario_file_that_cannot_be_read_is_named(tmp_path, monkeypatch, capsys):
    f = tmp_path / "s.toml"
    f.write_text("[[pickup]]\nx = 400\n")

    def denied(path, *args, **kwargs):  # the tests run as root, whom no file mode keeps out
        raise PermissionError(13, "Permission denied", str(path))

    monkeypatch.setattr(scenario, "open", denied, raising=False)
    assert f"{f}: cannot be read (Permission denied)" in _refused(["equilibrium", str(f)], capsys)


@pytest.mark.parametrize("content, message", [
    ("pickup = [1, 2]\n", "pickup.0: expected a table"),
    (f'name = "{"a" * 300}"\n[[pickup]]\nx = 400\n', "name: 300 characters, allowed at most 100"),
    ("name = 5\n[[pickup]]\nx = 400\n", "name: expected a string, got 5"),
    ("[[pickup]]\nx = 400\n[[pickup]]\nx = 800\npayload_mass = -1\n",
     "pickup.1.payload_mass = -1.0 is out of range: allowed [0, 10000]"),
])
def test_bad_scenario_file_is_refused_in_one_line(content, message, tmp_path, capsys):
    f = tmp_path / "s.toml"
    f.write_text(content)
    assert message in _refused(["equilibrium", str(f)], capsys)


def test_the_longest_name_still_names_log_files():
    s = scenario.Scenario.from_dict({**scenario.read_raw(), "name": "a" * scenario.MAX_NAME_LENGTH})
    wind = ActualWind(gust=-12.345, cosine=(-12.345, 123.456, -1234.56), turbulence="moderate", seed=2**63 - 1)
    assert len(runlog.log_name(s)) <= 255 and len(runlog.flight_log_name(s, wind, False)) <= 255


def test_numbers_in_messages_are_written_plainly():
    with pytest.raises(scenario.ScenarioError) as e:
        scenario.load_scenario(overrides={"terrain.height": np.float64(3000.0)})
    assert str(e.value).startswith("terrain.height = 3000.0 is out of range")
    with pytest.raises(scenario.ScenarioError, match=r"^cable.n_links = 40 is out of range"):
        scenario.load_scenario(overrides={"cable.n_links": np.int64(40)})
    assert scenario.load_scenario(overrides={"cable.n_links": np.int64(8)}).cable.n_links == 8


def test_a_warm_start_that_is_no_log_is_refused_in_a_line(tmp_path):
    with pytest.raises(ValueError, match=f"^{re.escape(str(tmp_path))}: cannot be read as a run log"):
        logged_plan(tmp_path)
    with pytest.raises(FileNotFoundError, match="^no run log at "):
        logged_plan(tmp_path / "none.mcap")


def test_build_fmu_links_have_the_range_of_cable_n_links(capsys):
    allowed = {f.name: f for f in dataclasses.fields(scenario.Cable)}["n_links"].metadata["range"]
    for links in ("0", "31"):
        assert f"--links = {links} is out of range: allowed {allowed}" in _refused(["build-fmu", "--links", links],
                                                                                 capsys)


COSINE_RANGES = "allowed amplitude in [-50, 50] m/s, length in (0, inf) m, start in (-inf, inf) m"


@pytest.mark.parametrize("argv, message", [
    (["solve", "--warm-start", "{tmp}"], "--warm-start {tmp}: a folder, not a file"),
    (["solve", "--warm-start", "{tmp}/none.mcap"], "--warm-start {tmp}/none.mcap: no such file"),
    (["simulate", "--profile", "{tmp}/none.csv"], "--profile {tmp}/none.csv: no such file"),
    (["simulate", "--duration", "inf"], "--duration = inf: allowed (0, inf) s"),
    (["simulate", "--duration", "0"], "--duration = 0: allowed (0, inf) s"),
    (["simulate", "--u-reel", "nan"], "--u-reel = nan: must be a finite number"),
    (["study", "custom", "paper", "--sweep", "cable.n_links=inf"],
     "--sweep 'cable.n_links=inf': the values must be start:stop:step with step > 0 and stop >= start, or a "
     "list of numbers, each finite"),
    (["study", "custom", "paper", "--sweep", "terrain.height=0:1e15:1"],
     "--sweep 'terrain.height=0:1e15:1': 1000000000000001 cases, allowed at most 1000 in a custom study"),
    (["study", "custom", "paper", "--sweep", "terrain.height=0:100:1", "--sweep", "wind.speed=0:20:1"],
     "2121 cases, allowed at most 1000 in a custom study"),
    (["study", "custom", "paper", "--sweep", "terrain.height=0:3000:1000"],
     "terrain.height = 3000.0 is out of range: allowed [0, 2000]"),
    (["study", "terrain", "--workers", "0"], "workers = 0: allowed range is [1, 256]"),
    (["fly", "--cosine-gust", "8,150,nan"], f"--cosine-gust = 8,150,nan: {COSINE_RANGES}"),
    (["fly", "--cosine-gust", "8,inf,250"], f"--cosine-gust = 8,inf,250: {COSINE_RANGES}"),
    (["fly", "--cosine-gust", "8,150,inf"], f"--cosine-gust = 8,150,inf: {COSINE_RANGES}"),
    (["fly", "--cosine-gust", "-8,150"], "--cosine-gust = '-8,150': give 3 numbers"),
    (["fly", "--cosine-gust", "-8,150,150", "--monte-carlo", "2"], "--cosine-gust: for one flight"),
    (["fly", "--gust", "5", "--set", "wind.pulse_amplitude=3"], "gust: the scenario already has a wind pulse"),
    (["fly", "--monte-carlo", "2", "--seed", str(2**63 - 1)],
     "seed = 9223372036854775807: allowed range is [0, 2^63 - 2] for 2 flights"),
    (["fly", "--monte-carlo", "2", "--gust-range=-100,100"],
     "--gust-range = -100,100: allowed LO,HI with LO <= HI, both in [-50, 50] m/s"),
    (["fly", "--monte-carlo", "2", "--gust-range", "-100,100"], "--gust-range = -100,100: allowed LO,HI"),
    (["fly", "--monte-carlo", "2", "--gust-x-range", "-inf,100"],
     "--gust-x-range = -inf,100: allowed LO,HI with LO <= HI, both in [-1e+06, 1e+06] m"),
    (["fly", "--monte-carlo", "2", "--gust-range", "1,5", "--set", "wind.pulse_amplitude=3"],
     "--gust-range: the scenario already has a wind pulse"),
    (["fly", "--monte-carlo", "1", "--workers", "0"], "workers = 0: allowed range is [1, 256]"),
    (["fly", "--set", "terrain.points=" + "[" * 3000 + "]" * 3000],
     "--set terrain.points: the value's arrays or tables are nested too deeply"),
])
def test_bad_option_is_refused_by_its_name_before_anything_starts(argv, message, tmp_path, capsys, nothing_starts):
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    out, logs = tmp_path / "out", tmp_path / "logs"
    err = _refused([*argv, "--out", str(out), *(["--log-dir", str(logs)] if argv[0] != "simulate" else [])], capsys)
    assert message.replace("{tmp}", str(tmp_path)) in err
    assert not out.exists() and not logs.exists()


def test_a_reel_profile_that_is_no_text_is_named(tmp_path, capsys):
    f = tmp_path / "profile.csv"
    f.write_bytes(b"\x89\x82\x00garbage\xff")
    assert f"{f}: not a text file in UTF-8" in _refused(["simulate", "--profile", str(f), "--out", str(tmp_path)],
                                                        capsys)


@pytest.mark.parametrize("command", [["solve"], ["fly"], ["study", "terrain"], ["simulate"]])
def test_an_output_folder_that_is_a_file_is_refused_before_the_run(command, tmp_path, capsys, nothing_starts):
    f = tmp_path / "file"
    f.write_text("")
    assert f"--out {f}: a file, not a folder" in _refused([*command, "--out", str(f)], capsys)


@pytest.mark.parametrize("command", ["solve", "fly"])
def test_a_json_path_that_is_a_folder_is_refused_before_the_run(command, tmp_path, capsys, nothing_starts):
    err = _refused([command, "--json", str(tmp_path), "--out", str(tmp_path / "out"), "--no-log"], capsys)
    assert f"--json {tmp_path}: a folder, not a file" in err
