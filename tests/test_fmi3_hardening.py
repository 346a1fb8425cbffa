"""The FMI 3.0 binaries against what an importer may hand them, as the 2.0 ones are
(test_fmu_hardening.py): every serialized state with a byte flipped or truncated is
refused or accepted, never a crash; they export their fmi3 functions alone and need no
glibc newer than 2.17."""

import json
import platform
import re
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import fmpy
import pytest
from fmpy import extract, read_model_description


def _binary(fmu: Path, folder: Path) -> Path:
    unzipped = Path(extract(str(fmu), unzipdir=str(folder)))
    return next((unzipped / "binaries" / fmpy.platform_tuple).glob(f"*{fmpy.sharedLibraryExtension}"))


# In a subprocess of its own, so that a crash fails the test naming what was being done: an
# FMU state a few steps in, serialized, then every byte flipped and every truncation of it
# restored into a fresh instance, which runs its model where the state is accepted.
FUZZ = textwrap.dedent(r'''
    import json, sys
    from ctypes import CDLL, CFUNCTYPE, byref, c_bool, c_char, c_char_p, c_double, c_int, c_size_t, c_uint, c_void_p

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
    state, size = c_void_p(), c_size_t()
    assert lib.fmi3GetFMUState(c, byref(state)) == 0 and lib.fmi3SerializedFMUStateSize(c, state, byref(size)) == 0
    good = (c_char * size.value)()
    assert lib.fmi3SerializeFMUState(c, state, good, size.value) == 0
    lib.fmi3FreeFMUState(c, byref(state))
    lib.fmi3FreeInstance(c)
    good = bytes(good)
    t_saved = 1e-3 * 5 if interface == 0 else 1e-2 * 5

    def use(data, what):
        """Restores the state into a fresh instance and runs the model there; whether it was accepted."""
        print(what, flush=True)  # the last line before a crash says which
        c = instance()
        restored = c_void_p()
        accepted = (lib.fmi3DeserializeFMUState(c, data, len(data), byref(restored)) == 0
                    and lib.fmi3SetFMUState(c, restored) == 0)
        if accepted:
            for vr in range(1, n_vars):  # each variable alone: a refused one leaves the instance in error
                lib.fmi3GetFloat64(c, (c_uint * 1)(vr), 1, values, 100000)
            if interface == 0:
                lib.fmi3GetContinuousStateDerivatives(c, dx, nx)
                lib.fmi3GetEventIndicators(c, z, nz)
                lib.fmi3GetDirectionalDerivative(c, (c_uint * 1)(unknown), 1, (c_uint * 1)(known), 1, one, 1,
                                                 out, 100000)
                update(c)
                lib.fmi3GetContinuousStateDerivatives(c, dx, nx)
            else:
                lib.fmi3DoStep(c, t_saved, 1e-3, True, *(byref(o) for o in step_out))
        elif messages:
            fields.add(messages[-1].decode().split(": ", 1)[-1].split(" ")[0])
        if restored:
            lib.fmi3FreeFMUState(c, byref(restored))
        lib.fmi3FreeInstance(c)
        return accepted

    fields = set()  # what the refusals named first
    counts = {"size": len(good), "unchanged": use(good, "unchanged"), "accepted": 0, "refused": 0,
              "truncated_accepted": 0}
    for i in range(len(good)):
        flipped = bytearray(good)
        flipped[i] ^= 0xFF
        counts["accepted" if use(bytes(flipped), f"byte {i} flipped") else "refused"] += 1
    for length in range(len(good)):
        counts["truncated_accepted"] += use(good[:length], f"truncated to {length} bytes")
    print(json.dumps({**counts, "fields": sorted(fields)}))
''')


def _fuzz(fmu: Path, folder: Path, interface: int) -> dict:
    md = read_model_description(str(fmu))
    known = next(d.variable.derivative.valueReference for d in md.derivatives if d.variable.dimensions)
    unknown = md.derivatives[0].variable.valueReference
    args = [str(_binary(fmu, folder)), md.guid, str(interface), str(sum(
        int(d.variable.dimensions[0].start) if d.variable.dimensions else 1 for d in md.derivatives)),
        str(md.numberOfEventIndicators), str(len(md.modelVariables)), str(known), str(unknown)]
    result = subprocess.run([sys.executable, "-c", FUZZ, *args], capture_output=True, text=True, timeout=300)
    lines = result.stdout.strip().splitlines()
    assert result.returncode == 0, (f"the FMU crashed (exit {result.returncode}) at: {lines[-1] if lines else ''}"
                                    f"\n{result.stderr[-2000:]}")
    return json.loads(lines[-1])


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
