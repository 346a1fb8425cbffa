"""The FMU's binary against what an importer may hand it: serialized states that are
corrupt or truncated, states that make the model's results overflow, the discrete
variables' start values, several FMUs in one process, and calls after an error."""

import json
import platform
import re
import shutil
import struct
import subprocess
import sys
import textwrap
from ctypes import c_double, c_int, c_size_t, c_uint, c_void_p
from pathlib import Path

import fmpy
import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import fmi2Error, fmi2OK, fmi2Warning

from towcable.fmi import FMUDiscard, FMUError, FMUInstance
import state_fuzz


def _binary(fmu: Path, folder: Path) -> Path:
    return state_fuzz.binary(fmu, folder, fmpy.platform)


# The fuzz's FMI 2.0 calls (state_fuzz.fuzz): an FMU state a few steps into a simulation,
# serialized; each state restored, the model's calls made where it is accepted.
FUZZ = textwrap.dedent(r'''
    import sys
    from ctypes import (CDLL, CFUNCTYPE, Structure, byref, c_char, c_char_p, c_double, c_int, c_size_t,
                        c_uint, c_void_p)
    from fmpy import calloc, free
    from fmpy.fmi2 import fmi2CallbackAllocateMemoryTYPE, fmi2CallbackFreeMemoryTYPE, fmi2StepFinishedTYPE
    from state_fuzz import fuzz

    so, guid = sys.argv[1], sys.argv[2].encode()
    interface, nx, nz, n_reals, known = map(int, sys.argv[3:8])
    lib = CDLL(so)
    # the glue logs each message as the format "%s" and its text
    Logger = CFUNCTYPE(None, c_void_p, c_char_p, c_int, c_char_p, c_char_p, c_char_p)
    messages = []
    logger = Logger(lambda env, name, status, category, fmt, text: messages.append(text))

    class Callbacks(Structure):
        _fields_ = [("logger", Logger), ("allocateMemory", fmi2CallbackAllocateMemoryTYPE),
                    ("freeMemory", fmi2CallbackFreeMemoryTYPE), ("stepFinished", fmi2StepFinishedTYPE),
                    ("componentEnvironment", c_void_p)]

    callbacks = Callbacks(logger, fmi2CallbackAllocateMemoryTYPE(calloc), fmi2CallbackFreeMemoryTYPE(free),
                          fmi2StepFinishedTYPE(), None)
    lib.fmi2Instantiate.restype = c_void_p
    lib.fmi2Instantiate.argtypes = [c_char_p, c_int, c_char_p, c_char_p, c_void_p, c_int, c_int]
    for name, args in {"fmi2FreeInstance": [], "fmi2SetupExperiment": [c_int, c_double, c_double, c_int, c_double],
                       "fmi2EnterInitializationMode": [], "fmi2ExitInitializationMode": [],
                       "fmi2EnterContinuousTimeMode": [], "fmi2NewDiscreteStates": [c_void_p],
                       "fmi2SetTime": [c_double], "fmi2SetContinuousStates": [c_void_p, c_size_t],
                       "fmi2GetDerivatives": [c_void_p, c_size_t],
                       "fmi2GetContinuousStates": [c_void_p, c_size_t], "fmi2GetEventIndicators": [c_void_p, c_size_t],
                       "fmi2GetReal": [c_void_p, c_size_t, c_void_p], "fmi2GetInteger": [c_void_p, c_size_t, c_void_p],
                       "fmi2GetDirectionalDerivative": [c_void_p, c_size_t, c_void_p, c_size_t, c_void_p, c_void_p],
                       "fmi2DoStep": [c_double, c_double, c_int], "fmi2GetFMUstate": [c_void_p],
                       "fmi2SetFMUstate": [c_void_p], "fmi2FreeFMUstate": [c_void_p],
                       "fmi2SerializedFMUstateSize": [c_void_p, c_void_p],
                       "fmi2SerializeFMUstate": [c_void_p, c_void_p, c_size_t],
                       "fmi2DeSerializeFMUstate": [c_void_p, c_size_t, c_void_p]}.items():
        getattr(lib, name).argtypes = [c_void_p, *args]

    def instance():
        c = lib.fmi2Instantiate(b"fuzz", interface, guid, b"", byref(callbacks), 0, 0)
        assert c, "fmi2Instantiate failed"
        return c

    x, dx, z = (c_double * max(nx, 1))(), (c_double * max(nx, 1))(), (c_double * max(nz, 1))()
    event_info = (c_char * 64)()
    every_real = (c_uint * n_reals)(*range(n_reals))
    reals = (c_double * n_reals)()
    seed_vr, one, out = (c_uint * 1)(known), (c_double * 1)(1.0), (c_double * n_reals)()

    c = instance()
    assert lib.fmi2SetupExperiment(c, 0, 0.0, 0.0, 0, 0.0) == 0
    assert lib.fmi2EnterInitializationMode(c) == 0 and lib.fmi2ExitInitializationMode(c) == 0, messages
    if interface == 0:
        assert lib.fmi2NewDiscreteStates(c, event_info) == 0 and lib.fmi2EnterContinuousTimeMode(c) == 0
        for k in range(5):  # explicit Euler steps
            assert lib.fmi2GetDerivatives(c, dx, nx) == 0 and lib.fmi2GetContinuousStates(c, x, nx) == 0, messages
            assert lib.fmi2SetContinuousStates(c, (c_double * nx)(*(x[i] + 1e-3 * dx[i] for i in range(nx))), nx) == 0
            assert lib.fmi2SetTime(c, 1e-3 * (k + 1)) == 0
    else:
        for k in range(5):
            assert lib.fmi2DoStep(c, 1e-2 * k, 1e-2, 1) == 0, messages
    t_saved = 1e-3 * 5 if interface == 0 else 1e-2 * 5

    def exercise(c):
        lib.fmi2GetReal(c, every_real, n_reals, reals)
        lib.fmi2GetInteger(c, (c_uint * 1)(0), 1, (c_int * 1)())
        if interface == 0:
            lib.fmi2GetDerivatives(c, dx, nx)
            lib.fmi2GetEventIndicators(c, z, nz)
            lib.fmi2GetDirectionalDerivative(c, every_real, n_reals, seed_vr, 1, one, out)
            lib.fmi2NewDiscreteStates(c, event_info)
            lib.fmi2GetDerivatives(c, dx, nx)
        else:
            lib.fmi2DoStep(c, t_saved, 1e-3, 1)
            lib.fmi2GetReal(c, every_real, n_reals, reals)

    fuzz(lib, 2, c, messages, instance, exercise)
''')


def _fuzz(fmu: Path, folder: Path, interface: int) -> dict:
    md = read_model_description(str(fmu))
    reals = [v for v in md.modelVariables if v.type == "Real"]
    known = next(v.valueReference for v in reals if v.causality == "local" and v.variability == "continuous"
                 and any(d.variable is v for d in md.derivatives))
    args = [str(_binary(fmu, folder)), md.guid, str(interface), str(len(md.derivatives)),
            str(md.numberOfEventIndicators), str(len(reals)), str(known)]
    return state_fuzz.run(FUZZ, args)


@pytest.mark.parametrize("which, interface", [("rigid", 0), ("rigid", 1), ("elastic", 0)])
def test_a_corrupt_or_truncated_serialized_state_is_accepted_or_refused_never_a_crash(
        fmu_path, tmp_path, which, interface):
    from towcable.fmu_build import build_elastic_fmu
    fmu = fmu_path(6) if which == "rigid" else build_elastic_fmu(2)
    counts = _fuzz(fmu, tmp_path, interface)
    assert counts["unchanged"]
    assert counts["refused"] > 0 and counts["accepted"] > 0  # padding and values inside their ranges pass
    assert counts["truncated_accepted"] == 0
    named = set(counts["fields"])
    assert {"size", "mode", "valid", "n", "type", "not"} <= named  # "not a state of this FMU": the magic
    assert {"cs_tolerance", "m_end"} <= named  # parameters out of their ranges


def _velocities(fmu, magnitude: float) -> np.ndarray:
    x = fmu.x0.copy()
    x[[i for i, name in enumerate(fmu.state_names) if name.startswith("v")]] = magnitude
    return x


def test_outputs_and_directional_derivatives_that_overflow_are_discarded_never_returned(elastic):
    """Finite states can make the model's results overflow; no call returns them as OK."""
    fmu = elastic(2)
    u = np.zeros(fmu.nu)
    fmu.set_point(_velocities(fmu, 1e150), u)
    for call in (lambda: fmu.get(fmu.output_names), lambda: fmu.get(["tension"]),
                 lambda: fmu.directional(fmu.output_names, fmu.state_names, np.ones(fmu.nx)),
                 lambda: fmu.jacobian(_velocities(fmu, 1e150), u, outputs=fmu.output_names)):
        with pytest.raises(FMUDiscard, match=r"= [-+]?(nan|inf): the model's result is not finite"):
            call()
    # at a point where every result is finite, products too large for a double are
    fmu.set_point(fmu.x0, u)
    assert np.isfinite(fmu.get(fmu.output_names)).all()
    for seed in (1e308, np.inf):  # the model's dual numbers overflow
        with pytest.raises(FMUDiscard, match="non-finite result"):
            fmu.directional(fmu.output_names + fmu.derivative_names, fmu.state_names, np.full(fmu.nx, seed))
    fmu.jacobian(fmu.x0, u)  # the columns there are finite: they are given, their products are not
    with pytest.raises(FMUDiscard, match=r"the directional derivative of \S+ = [-+]?inf is not finite"):
        fmu.directional(fmu.derivative_names, ["vx[1]"], np.array([1e308]))


def test_the_payload_already_carried_is_set_at_instantiation_and_rides_on_the_tip(fmu_path):
    """captured and m_captured (initial="exact") take start values in Instantiated and
    Initialization Mode: a payload of 20 kg already carried flies as 20 kg more of m_end."""
    path = str(fmu_path(6))
    md = read_model_description(path)
    m_end = float(next(v.start for v in md.modelVariables if v.name == "m_end"))
    carried, heavier = (fmpy.simulate_fmu(path, start_values=start, stop_time=1.0, output=["tension", "x_tip"],
                                          fmi_type="ModelExchange")
                        for start in ({"m_captured": 20.0, "captured": 1}, {"m_end": m_end + 20.0}))
    assert np.array_equal(carried["tension"], heavier["tension"]) and np.array_equal(carried["x_tip"],
                                                                                     heavier["x_tip"])
    light = fmpy.simulate_fmu(path, stop_time=1.0, output=["tension"], fmi_type="ModelExchange")
    assert not np.array_equal(light["tension"], carried["tension"])


def test_the_discrete_variables_are_set_only_before_running_and_within_their_ranges(cable):
    fmu = cable(6)
    with pytest.raises(FMUError, match=r"captured = 9 is not allowed: captured must be finite and in \[0, 8\]"):
        fmu.initialize({"captured": 9})
    with pytest.raises(FMUError, match=r"m_captured = -1 is not allowed: .* in \[0, inf\) kg"):
        fmu.initialize({"m_captured": -1.0})
    fmu.initialize({"m_captured": 5.0, "captured": 2})
    with pytest.raises(FMUError, match="m_captured cannot be set in the current state of the instance"):
        fmu.set_values({"m_captured": 1.0})


def _exported(binary: Path) -> list[str]:
    nm = subprocess.run(["nm", "-D", "--defined-only", str(binary)], capture_output=True, text=True, check=True)
    return [line.split()[-1] for line in nm.stdout.splitlines() if line.strip()]


@pytest.mark.skipif(not shutil.which("nm"), reason="needs nm")
def test_the_binary_exports_the_fmi2_functions_only(fmu_path, tmp_path):
    from towcable.fmu_build import build_elastic_fmu
    for k, fmu in enumerate((fmu_path(6), build_elastic_fmu(2))):
        names = _exported(_binary(fmu, tmp_path / str(k)))
        assert "fmi2GetReal" in names and "fmi2DoStep" in names
        assert [n for n in names if not n.startswith("fmi2")] == []


# Loads each FMU's binary with RTLD_GLOBAL before fmpy loads it, then simulates each.
GLOBAL = textwrap.dedent(r'''
    import ctypes, json, sys
    import fmpy
    from pathlib import Path
    runs = []
    for folder in sys.argv[1:]:
        ctypes.CDLL(str(next((Path(folder) / "binaries" / fmpy.platform).glob("*" + fmpy.sharedLibraryExtension))),
                    mode=ctypes.RTLD_GLOBAL)
    for folder in sys.argv[1:]:
        r = fmpy.simulate_fmu(folder, stop_time=1.0, output=["tension"], fmi_type="CoSimulation")
        runs.append(r["tension"].tolist())
    print(json.dumps(runs))
''')


def test_fmus_of_different_sizes_loaded_globally_in_one_process_each_simulate_as_alone(fmu_path, tmp_path):
    sizes = (2, 6)
    folders = [str(extract(str(fmu_path(n)), unzipdir=str(tmp_path / f"n{n}"))) for n in sizes]
    result = subprocess.run([sys.executable, "-c", GLOBAL, *folders], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, f"exit {result.returncode}:\n{result.stderr[-2000:]}"
    together = json.loads(result.stdout.strip().splitlines()[-1])
    for n, run in zip(sizes, together):
        alone = fmpy.simulate_fmu(str(fmu_path(n)), stop_time=1.0, output=["tension"], fmi_type="CoSimulation")
        assert np.array_equal(np.array(run), alone["tension"])


def _raw(fmu, name: str, argtypes: list, *args) -> int:
    function = fmu.dll[name]
    function.argtypes, function.restype = [c_void_p, *argtypes], c_int
    return function(fmu.component, *args)


@pytest.mark.parametrize("fmi_type", ["ModelExchange", "CoSimulation"])
def test_an_instance_in_the_error_state_may_be_terminated_and_freed(fmu_path, fmi_type):
    path = str(fmu_path(6))
    messages = []
    fmu = fmpy.instantiate_fmu(extract(path), read_model_description(path), fmi_type=fmi_type,
                               logger=lambda c, i, status, cat, m: messages.append(m.decode()))
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    assert _raw(fmu, "fmi2SetReal", [c_void_p, c_size_t, c_void_p], (c_uint * 1)(10 ** 6), 1,
                (c_double * 1)(0.0)) == fmi2Error
    assert "value reference 1000000 does not exist" in messages[-1]
    assert _raw(fmu, "fmi2Terminate", []) == fmi2OK
    assert _raw(fmu, "fmi2GetReal", [c_void_p, c_size_t, c_void_p], (c_uint * 1)(0), 1, (c_double * 1)()) == fmi2OK
    assert _raw(fmu, "fmi2SetTime", [c_double], 1.0) == fmi2Error  # still in the error state
    fmu.freeInstance()


def test_a_second_input_derivative_is_ignored_with_a_warning(fmu_path):
    path = str(fmu_path(6))
    md = read_model_description(path)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    runs = []
    for orders in ([1], [1, 2]):
        messages = []
        fmu = fmpy.instantiate_fmu(extract(path), md, fmi_type="CoSimulation",
                                   logger=lambda c, i, status, cat, m: messages.append((status, m.decode())))
        fmu.setupExperiment(startTime=0.0)
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        status = _raw(fmu, "fmi2SetRealInputDerivatives", [c_void_p, c_size_t, c_void_p, c_void_p],
                      (c_uint * 2)(vr["u_reel"], vr["u_reel"]), len(orders), (c_int * 2)(*orders),
                      (c_double * 2)(0.5, 3.0))
        assert status == (fmi2OK if orders == [1] else fmi2Warning)
        fmu.doStep(0.0, 0.5)
        runs.append(fmu.getReal([vr["tension"], vr["l1"]]))
        fmu.terminate()
        fmu.freeInstance()
    assert runs[0] == runs[1]
    assert (fmi2Warning, "fmi2SetRealInputDerivatives: the derivative of order 2 of u_reel is ignored: only first "
                         "derivatives are used (the inputs are extrapolated linearly)") in messages


@pytest.mark.skipif(not (shutil.which("objdump") and platform.machine() == "x86_64"
                         and platform.libc_ver()[0] == "glibc"), reason="x86-64 glibc with objdump")
def test_the_binary_needs_no_glibc_newer_than_2_17(fmu_path, tmp_path):
    from towcable.fmu_build import build_elastic_fmu
    for k, fmu in enumerate((fmu_path(6), build_elastic_fmu(2))):
        dump = subprocess.run(["objdump", "-T", str(_binary(fmu, tmp_path / str(k)))], capture_output=True,
                              text=True, check=True).stdout
        needs = {(tuple(int(p) for p in m.group(1).split(".")), m.group(2))
                 for m in re.finditer(r"GLIBC_([0-9.]+)\)?\s+(\S+)$", dump, re.MULTILINE)}
        assert needs and {(version, name) for version, name in needs if version > (2, 17)} == set()


def test_a_restored_state_whose_wind_table_does_not_increase_is_refused_naming_it(fmu_path):
    """The model's own checks of its parameters (here a strictly increasing wind table),
    made at initialization, are made again on a restored state: every value in range, but
    the table out of order."""
    fmu = FMUInstance(fmu_path(2))
    try:
        fmu.initialize({"wind_table_n": 3, "wind_table_x[1]": 1234.5, "wind_table_x[2]": 2345.5,
                        "wind_table_x[3]": 3456.5})
        state = fmu.get_state()
        data = bytes(fmu.fmu.serializeFMUstate(state))
        fmu.free_state(state)
        middle = struct.pack("<d", 2345.5)
        assert data.count(middle) == 1
        fmu.set_state(fmu.fmu.deSerializeFMUstate(data))  # as it was: accepted
        shuffled = data.replace(middle, struct.pack("<d", 9999.5))  # in range, but after 3456.5
        with pytest.raises(Exception):
            fmu.fmu.deSerializeFMUstate(shuffled)
        assert "wind_table_x: must be strictly increasing over its first wind_table_n entries" in fmu.messages[-1]
    finally:
        fmu.close()
