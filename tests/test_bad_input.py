"""Bad parameters, states and calls give a clear error naming the variable, never a crash."""

import subprocess
import sys
from ctypes import c_double

import numpy as np
import pytest

from towcable import scenario
from towcable.fmi import FMUError
from towcable.model.cable_fmu import CableFMU
from towcable.simulate import SimulationError, simulate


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
    ({"terrain.kind": "mountain"}, "terrain.kind = 'mountain': allowed values are none, hill, table"),
])
def test_bad_scenario_names_the_key(overrides, message):
    with pytest.raises(scenario.ScenarioError, match=message):
        scenario.load(overrides=overrides)


def test_missing_pickup_field_names_the_key(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text("[[pickup]]\nh = 2.0\n")
    with pytest.raises(scenario.ScenarioError, match=r"pickup\[0\].x: missing"):
        scenario.load(f)


def test_cli_reports_bad_input_without_a_traceback(tmp_path):
    f = tmp_path / "s.toml"
    f.write_text("[cable]\ndiameter = -1\n[[pickup]]\nx = 400\n")
    r = subprocess.run([sys.executable, "-m", "towcable.cli", "equilibrium", str(f)], capture_output=True, text=True)
    assert r.returncode == 2
    assert "cable.diameter = -1.0 is out of range" in r.stderr
    assert "Traceback" not in r.stderr
