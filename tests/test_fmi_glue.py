"""The generic FMI glue tells a point outside the model's domain (fmi2Discard: the
instance stays usable, the importer may retry) from misuse (fmi2Error: the instance
goes to the error state); the runtime around it evaluates many points in one call and
reads a model description once per version of its FMU."""

import shutil
import subprocess
import sys
from ctypes import c_double, c_uint

import numpy as np
import pytest

from towcable.fmi import FMUDiscard, FMUError, model_description
from towcable.fmi.outputs import outputs_along
from towcable.model.cable_fmu import CableFMU


def _state(fmu, x, name, value):
    x = x.copy()
    x[fmu.state_names.index(name)] = value
    return x


@pytest.mark.parametrize("l1, message", [
    (-1.0, r"at t = 0: l1 = -1 is not allowed: l1 must be finite and in \(0, inf\) m"),
    (1e-200, r"at t = 0: the mass matrix is not positive definite \(l1 = 1e-200 m\)"),
])
def test_an_evaluation_outside_the_domain_is_discarded_and_the_instance_stays_usable(cable, l1, message):
    fmu = cable(6)
    x, u = fmu.x0.copy(), np.zeros(3)
    before = fmu.derivatives(x, u)
    with pytest.raises(FMUDiscard, match=message):
        fmu.derivatives(_state(fmu, x, "l1", l1), u)
    assert fmu.messages[-1].startswith("[discard]")
    assert fmu.derivatives(x, u).tobytes() == before.tobytes()
    assert np.all(np.isfinite(fmu.jvp(x, u, np.ones(fmu.nx), np.ones(3))))


def test_a_refused_state_leaves_the_instance_as_it_was(cable):
    fmu = cable(6)
    x = fmu.x0.copy()
    with pytest.raises(FMUDiscard, match=r"theta\[2\] = nan is not allowed"):
        fmu.set_point(_state(fmu, x, "theta[2]", np.nan), np.zeros(3))
    assert fmu.get(fmu.state_names).tobytes() == x.tobytes()


def test_a_nonfinite_input_is_discarded(cable):
    fmu = cable(6)
    with pytest.raises(FMUDiscard, match="u_reel = inf is not allowed"):
        fmu.derivatives(fmu.x0, np.array([np.inf, 0.0, 0.0]))
    assert np.all(np.isfinite(fmu.derivatives(fmu.x0, np.zeros(3))))


def test_directional_derivatives_are_discarded_outside_the_domain(cable):
    fmu = cable(6)
    x, u = fmu.x0.copy(), np.zeros(3)
    fmu.set_point(_state(fmu, x, "l1", 1e-200), u)
    with pytest.raises(FMUDiscard, match="mass matrix is not positive definite"):
        fmu.directional(["der(omega[1])"], ["theta[1]"], np.ones(1))
    assert np.all(np.isfinite(fmu.jvp(x, u, np.ones(fmu.nx), np.zeros(3))))


@pytest.mark.parametrize("values, message", [
    ({"d": -0.002}, r"d = -0.002 is not allowed"),
    ({"l1": -5.0}, r"l1 = -5 is not allowed"),
    ({"wind_table_n": 2, "wind_table_x[1]": 1.0, "wind_table_x[2]": 0.0}, "wind_table_x: must be strictly increasing"),
])
def test_unusable_parameters_or_start_values_are_an_error(fmu_path, values, message):
    with pytest.raises(FMUError, match=message) as e:
        CableFMU(fmu_path(6), values)
    assert type(e.value) is FMUError


def _call(fmu, function: str, *args) -> None:
    """One fmi2 function called on the instance through the public route, its status checked."""
    fmu.check(function, fmu.c_function(function)(fmu.component, *args))


def test_misuse_is_an_error_and_puts_the_instance_in_the_error_state(cable):
    fmu = cable(6)
    with pytest.raises(FMUError, match="value reference 99999 does not exist") as e:
        _call(fmu, "fmi2GetReal", (c_uint * 1)(99999), 1, (c_double * 1)())
    assert type(e.value) is FMUError
    with pytest.raises(FMUError, match="fmi2SetContinuousStates: not allowed when the instance is in the error state"):
        fmu.derivatives(fmu.x0, np.zeros(3))
    fmu.initialize()
    with pytest.raises(FMUError, match="expected 18 derivatives, got 17") as e:
        _call(fmu, "fmi2GetDerivatives", (c_double * 17)(), 17)
    assert type(e.value) is FMUError


def test_the_c_functions_are_typed_and_act_on_the_instance(cable):
    """c_function gives the FMU's functions with fmpy's argument types (a Python float is
    a time), acting on the instance its methods act on."""
    fmu = cable(6)
    x, u = fmu.x0.copy(), np.array([0.5, 0.0, 0.0])
    expected = fmu.derivatives(x, u)
    _call(fmu, "fmi2SetTime", 1.5)
    xdot = (c_double * fmu.nx)()
    _call(fmu, "fmi2GetDerivatives", xdot, fmu.nx)
    assert np.array_equal(np.array(xdot), expected)


def test_outputs_along_points_are_the_pointwise_outputs_and_a_refused_point_is_named(cable):
    """One compiled call for many points gives what outputs_at gives point by point, bit for
    bit; a point outside the domain is discarded with its index, and bad shapes are refused."""
    fmu = cable(6)
    rng = np.random.default_rng(3)
    x = fmu.x0 + 1e-3 * rng.standard_normal((50, fmu.nx)) * np.abs(fmu.x0).clip(1.0)
    u = rng.standard_normal((50, fmu.nu))
    names = list(fmu.output_names)
    one_by_one = np.array([fmu.outputs_at(xk, uk, names) for xk, uk in zip(x, u)])
    assert np.array_equal(outputs_along(fmu, x, u, names), one_by_one)
    bad = x.copy()
    bad[17] = _state(fmu, x[17], "l1", -1.0)
    with pytest.raises(FMUDiscard, match="point 17 of 50"):
        outputs_along(fmu, bad, u, names)
    assert np.array_equal(outputs_along(fmu, x[:3], u[:3], names), one_by_one[:3])  # still usable
    with pytest.raises(ValueError, match=r"x must be \(points, 18\)"):
        outputs_along(fmu, x[:, :5], u, names)
    with pytest.raises(ValueError, match=r"u must be \(50, 3\)"):
        outputs_along(fmu, x, u[:, :2], names)


def test_a_model_description_is_read_again_once_its_fmu_changes(fmu_path, tmp_path):
    path = tmp_path / "cable.fmu"
    shutil.copyfile(fmu_path(6), path)
    six = model_description(path)
    assert model_description(path) is six  # read once
    shutil.copyfile(fmu_path(2), path)
    two = model_description(path)
    assert two.guid == model_description(fmu_path(2)).guid != six.guid


def test_an_instance_s_messages_reach_it_alone_once_a_later_one_is_gone(fmu_path):
    """Each instance's log reaches its own receiver (through its componentEnvironment), not
    that of the instance made last: which, freed, a process-wide receiver would call into
    (a crash, so in a subprocess)."""
    script = f"""
import gc, numpy as np
from towcable.fmi import FMUDiscard, FMUInstance
first = FMUInstance({str(fmu_path(2))!r}); first.initialize({{}})
later = FMUInstance({str(fmu_path(2))!r}); later.initialize({{}})
later.close(); del later; gc.collect()
x = first.x0.copy(); x[first.state_names.index("l1")] = -1.0
try:
    first.derivatives(x, np.zeros(first.nu))
except FMUDiscard:
    pass
print(first.messages[-1])
"""
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-2000:]
    assert "l1 = -1 is not allowed" in done.stdout
