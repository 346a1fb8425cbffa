"""The FMI 3.0 binaries against what an importer may hand them, as the 2.0 ones are
(test_fmu_hardening.py): every serialized state with a byte flipped or truncated is
refused or accepted, never a crash; they export their fmi3 functions alone and need no
glibc newer than 2.17."""

import platform
import re
import shutil
import subprocess
import textwrap
from pathlib import Path

import fmpy
import pytest
from fmpy import read_model_description

import state_fuzz


def _binary(fmu: Path, folder: Path) -> Path:
    return state_fuzz.binary(fmu, folder, fmpy.platform_tuple)


# The fuzz's FMI 3.0 calls (state_fuzz.fuzz): an FMU state a few steps in, serialized; each
# state restored, the model's calls made where it is accepted.
FUZZ = textwrap.dedent(r'''
    import sys
    from ctypes import CDLL, CFUNCTYPE, byref, c_bool, c_char_p, c_double, c_int, c_size_t, c_uint, c_void_p
    from state_fuzz import fuzz

    so, token = sys.argv[1], sys.argv[2].encode()
    interface, nx, nz, n_vars, known, unknown = map(int, sys.argv[3:9])
    lib = CDLL(so)
    Logger = CFUNCTYPE(None, c_void_p, c_int, c_char_p, c_char_p)
    messages = []
    logger = Logger(lambda env, status, category, text: messages.append(text))
    lib.fmi3InstantiateModelExchange.restype = c_void_p
    lib.fmi3InstantiateModelExchange.argtypes = [c_char_p, c_char_p, c_char_p, c_bool, c_bool, c_void_p, Logger]
    lib.fmi3InstantiateCoSimulation.restype = c_void_p
    lib.fmi3InstantiateCoSimulation.argtypes = [c_char_p, c_char_p, c_char_p, c_bool, c_bool, c_bool, c_bool,
                                                c_void_p, c_size_t, c_void_p, Logger, c_void_p]
    for name, args in {"fmi3FreeInstance": [], "fmi3EnterInitializationMode": [c_bool, c_double, c_double, c_bool,
                                                                                c_double],
                       "fmi3ExitInitializationMode": [], "fmi3EnterContinuousTimeMode": [],
                       "fmi3UpdateDiscreteStates": [c_void_p] * 6, "fmi3SetTime": [c_double],
                       "fmi3SetContinuousStates": [c_void_p, c_size_t], "fmi3GetContinuousStateDerivatives":
                       [c_void_p, c_size_t], "fmi3GetContinuousStates": [c_void_p, c_size_t],
                       "fmi3GetEventIndicators": [c_void_p, c_size_t],
                       "fmi3GetFloat64": [c_void_p, c_size_t, c_void_p, c_size_t],
                       "fmi3GetDirectionalDerivative": [c_void_p, c_size_t, c_void_p, c_size_t, c_void_p, c_size_t,
                                                        c_void_p, c_size_t],
                       "fmi3GetAdjointDerivative": [c_void_p, c_size_t, c_void_p, c_size_t, c_void_p, c_size_t,
                                                    c_void_p, c_size_t],
                       "fmi3DoStep": [c_double, c_double, c_bool, c_void_p, c_void_p, c_void_p, c_void_p],
                       "fmi3GetFMUState": [c_void_p], "fmi3SetFMUState": [c_void_p], "fmi3FreeFMUState": [c_void_p],
                       "fmi3SerializedFMUStateSize": [c_void_p, c_void_p],
                       "fmi3SerializeFMUState": [c_void_p, c_void_p, c_size_t],
                       "fmi3DeserializeFMUState": [c_void_p, c_size_t, c_void_p]}.items():
        getattr(lib, name).argtypes = [c_void_p, *args]

    def instance():
        if interface == 0:
            c = lib.fmi3InstantiateModelExchange(b"fuzz", token, b"", False, False, None, logger)
        else:
            c = lib.fmi3InstantiateCoSimulation(b"fuzz", token, b"", False, False, False, False, None, 0, None,
                                                logger, None)
        assert c, "instantiation failed"
        return c

    x, dx, z = (c_double * max(nx, 1))(), (c_double * max(nx, 1))(), (c_double * max(nz, 1))()
    flags, next_time = (c_bool * 6)(), c_double()
    every = (c_uint * n_vars)(*range(1, n_vars))
    values = (c_double * 100000)()
    one, out = (c_double * 1)(1.0), (c_double * 100000)()
    step_out = [c_bool(), c_bool(), c_bool(), c_double()]

    def update(c):
        return lib.fmi3UpdateDiscreteStates(c, *(byref(flags, k) for k in range(5)), byref(next_time))

    c = instance()
    assert lib.fmi3EnterInitializationMode(c, False, 0.0, 0.0, False, 0.0) == 0
    assert lib.fmi3ExitInitializationMode(c) == 0, messages
    if interface == 0:
        assert update(c) == 0 and lib.fmi3EnterContinuousTimeMode(c) == 0
        for k in range(5):  # explicit Euler steps
            assert lib.fmi3GetContinuousStateDerivatives(c, dx, nx) == 0 and lib.fmi3GetContinuousStates(c, x, nx) == 0
            assert lib.fmi3SetContinuousStates(c, (c_double * nx)(*(x[i] + 1e-3 * dx[i] for i in range(nx))), nx) == 0
            assert lib.fmi3SetTime(c, 1e-3 * (k + 1)) == 0
    else:
        for k in range(5):
            assert lib.fmi3DoStep(c, 1e-2 * k, 1e-2, True, *(byref(o) for o in step_out)) == 0, messages
    t_saved = 1e-3 * 5 if interface == 0 else 1e-2 * 5

    def exercise(c):
        for vr in range(1, n_vars):  # each variable alone: a refused one leaves the instance in error
            lib.fmi3GetFloat64(c, (c_uint * 1)(vr), 1, values, 100000)
        if interface == 0:
            lib.fmi3GetContinuousStateDerivatives(c, dx, nx)
            lib.fmi3GetEventIndicators(c, z, nz)
            lib.fmi3GetDirectionalDerivative(c, (c_uint * 1)(unknown), 1, (c_uint * 1)(known), 1, one, 1, out, 100000)
            update(c)
            lib.fmi3GetContinuousStateDerivatives(c, dx, nx)
        else:
            lib.fmi3DoStep(c, t_saved, 1e-3, True, *(byref(o) for o in step_out))

    fuzz(lib, 3, c, messages, instance, exercise)
''')


def _fuzz(fmu: Path, folder: Path, interface: int) -> dict:
    md = read_model_description(str(fmu))
    known = next(d.variable.derivative.valueReference for d in md.derivatives if d.variable.dimensions)
    unknown = md.derivatives[0].variable.valueReference
    args = [str(_binary(fmu, folder)), md.guid, str(interface), str(sum(
        int(d.variable.dimensions[0].start) if d.variable.dimensions else 1 for d in md.derivatives)),
        str(md.numberOfEventIndicators), str(len(md.modelVariables)), str(known), str(unknown)]
    return state_fuzz.run(FUZZ, args)


@pytest.mark.slow
@pytest.mark.parametrize("which, interface", [("rigid", 0), ("rigid", 1), ("elastic", 0)])
def test_a_corrupt_or_truncated_fmi3_serialized_state_is_accepted_or_refused_never_a_crash(
        fmi_pair, tmp_path, which, interface):
    _, fmu = fmi_pair(which, 2)
    counts = _fuzz(fmu, tmp_path, interface)
    assert counts["unchanged"]
    assert counts["refused"] > 0 and counts["accepted"] > 0  # padding and values inside their ranges pass
    assert counts["truncated_accepted"] == 0
    named = set(counts["fields"])
    assert {"size", "mode", "valid", "n", "type", "not"} <= named  # "not a state of this FMU": the magic
    assert {"cs_tolerance", "m_end"} <= named  # parameters out of their ranges


def _exported(binary: Path) -> list[str]:
    nm = subprocess.run(["nm", "-D", "--defined-only", str(binary)], capture_output=True, text=True, check=True)
    return [line.split()[-1] for line in nm.stdout.splitlines() if line.strip()]


@pytest.mark.skipif(not shutil.which("nm"), reason="needs nm")
def test_the_fmi3_binary_exports_the_fmi3_functions_only(fmi_pair, tmp_path):
    for k, which in enumerate(("rigid", "elastic")):
        names = _exported(_binary(fmi_pair(which, 2)[1], tmp_path / str(k)))
        assert {"fmi3GetFloat64", "fmi3DoStep", "fmi3GetAdjointDerivative", "fmi3DeserializeFMUState"} <= set(names)
        assert [n for n in names if not n.startswith("fmi3")] == []


@pytest.mark.skipif(not (shutil.which("objdump") and platform.machine() == "x86_64"
                         and platform.libc_ver()[0] == "glibc"), reason="x86-64 glibc with objdump")
def test_the_fmi3_binary_needs_no_glibc_newer_than_2_17(fmi_pair, tmp_path):
    for k, which in enumerate(("rigid", "elastic")):
        dump = subprocess.run(["objdump", "-T", str(_binary(fmi_pair(which, 2)[1], tmp_path / str(k)))],
                              capture_output=True, text=True, check=True).stdout
        needs = {(tuple(int(p) for p in m.group(1).split(".")), m.group(2))
                 for m in re.finditer(r"GLIBC_([0-9.]+)\)?\s+(\S+)$", dump, re.MULTILINE)}
        assert needs and {(version, name) for version, name in needs if version > (2, 17)} == set()
