"""The FMU is a standard one: it validates, runs in fmpy's own simulator, keeps and
restores its state, and rebuilds from the sources it carries."""

import ctypes
import re
import shutil
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, read_model_description, simulate_fmu
from fmpy.build import build_platform_binary
from fmpy.validation import validate_fmu

from towcable.fmu_build import build_elastic_fmu, build_fmu
from towcable.fmu_build.build import CABLE_PROBE, FIRST_GUESS_THETA, cable_initialization, cable_sources
from towcable.fmu_build.package import FMU_CFLAGS, PROBE_CFLAGS, derived_data
from towcable.model.cable_fmu import CableFMU



@pytest.mark.parametrize("n", [1, 6, pytest.param(30, marks=pytest.mark.slow)])
def test_fmu_validates_and_declares_its_capabilities(fmu_path, n):
    path = fmu_path(n)
    assert validate_fmu(str(path)) == []
    md = read_model_description(str(path))
    me = md.modelExchange
    assert me.providesDirectionalDerivative and me.canGetAndSetFMUstate
    assert not me.canBeInstantiatedOnlyOncePerProcess
    locals_ = [v for v in md.modelVariables if v.causality == "local" and v.derivative is None]
    names = [v.name for v in locals_ if v.variability == "continuous"]
    assert names[:4] == ["x_a", "h_a", "vx_a", "vh_a"] and names[-2:] == ["l1", "l1_dot"]
    assert md.numberOfEventIndicators == 1  # the closest approach to the next target
    assert [(v.name, v.type) for v in locals_ if v.variability == "discrete"] == [("captured", "Integer"),
                                                                                  ("m_captured", "Real")]
    with zipfile.ZipFile(path) as z:
        files = set(z.namelist())
    assert {"sources/cable.c", "sources/fmi2.c", "sources/towcable_variables.h"} <= files
    assert any(f.startswith("binaries/linux64/") for f in files)


@pytest.mark.parametrize("build", [build_fmu, build_elastic_fmu])
def test_the_fmu_carries_every_file_its_sources_include(build):
    """Every file a source in sources/ includes by "name" is there too (FMI's headers among
    them): the sources alone rebuild the FMU."""
    with zipfile.ZipFile(build(2)) as z:
        sources = {Path(f).name: z.read(f).decode() for f in z.namelist() if f.startswith("sources/")}
    for name, text in sources.items():
        for included in re.findall(r'^\s*#\s*include\s+"([^"]+)"', text, re.MULTILINE):
            assert included in sources, f"{name} includes {included}, which the FMU does not carry"


@pytest.mark.parametrize("build", [build_fmu, build_elastic_fmu])
def test_every_variable_has_a_description_of_its_own_and_the_fmu_its_build_time(build):
    from collections import Counter
    from datetime import datetime, timedelta, timezone

    md = read_model_description(str(build(2)))
    shared = [d for d, count in Counter(v.description for v in md.modelVariables).items() if count > 1]
    assert not shared, shared
    built = datetime.strptime(md.generationDateAndTime, "%Y-%m-%dT%H:%M:%SZ").replace(tzinfo=timezone.utc)
    assert timedelta(0) <= datetime.now(timezone.utc) - built < timedelta(days=3650)


def test_build_is_skipped_when_nothing_changed(fmu_path):
    first = fmu_path(6)
    stamp = first.stat().st_mtime_ns
    assert build_fmu(6) == first and first.stat().st_mtime_ns == stamp


def test_fmpy_cvode_simulation_with_an_input_table(fmu_path):
    steps = [(0.0, 0.0), (5.0, 0.0), (5.0, 1.0), (10.0, 1.0), (10.0, -1.0), (15.0, -1.0)]
    signals = np.array(steps, dtype=[("time", float), ("u_reel", float)])
    r = simulate_fmu(str(fmu_path(6)), fmi_type="ModelExchange", solver="CVode", input=signals,
                     stop_time=15.0, output=["l1", "l1_dot", "x_tip", "h_tip"], relative_tolerance=1e-12,
                     output_interval=0.05)
    # u_reel = +1 on (5, 10), -1 on (10, 15): l1_dot peaks at 5 m/s and l1 grows by 25 m.
    for t, expected in [(5.0, 0.0), (10.0, 5.0), (15.0, 0.0)]:
        assert np.interp(t, r["time"], r["l1_dot"]) == pytest.approx(expected, abs=1e-9)
    assert r["l1"][-1] == pytest.approx(125.0, abs=1e-7)
    assert r["h_tip"][0] == pytest.approx(124.29, abs=0.01)
    assert r["h_tip"][-1] < r["h_tip"][0] - 5.0  # more cable out: the tip has sunk


def test_fmu_state_round_trip_restores_the_model(cable):
    fmu = cable(6)
    f = fmu.fmu
    x = fmu.x0.copy()
    before = fmu.derivatives(x, np.zeros(3))
    state = f.getFMUstate()
    blob = f.serializeFMUstate(state)
    f.freeFMUstate(state)
    x[5] += 0.1
    changed = fmu.derivatives(x, np.array([1.0, 0.0, 0.0]))
    assert not np.allclose(before, changed)
    restored = f.deSerializeFMUstate(blob)
    f.setFMUstate(restored)
    f.freeFMUstate(restored)
    out = np.zeros(fmu.nx)
    f.getDerivatives(out.ctypes.data_as(ctypes.POINTER(ctypes.c_double)), fmu.nx)
    assert np.array_equal(out, before)


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("cmake") is None, reason="cmake is needed by fmpy's build")
def test_fmu_rebuilds_from_its_own_sources(fmu_path, tmp_path):
    unzipped = extract(str(fmu_path(2)), unzipdir=str(tmp_path / "fmu"))
    shutil.rmtree(tmp_path / "fmu" / "binaries")
    (tmp_path / "build").mkdir()
    build_platform_binary(unzipped, build_dir=str(tmp_path / "build"))
    rebuilt = tmp_path / "rebuilt.fmu"
    with zipfile.ZipFile(rebuilt, "w") as z:
        for f in sorted((tmp_path / "fmu").rglob("*")):
            if f.is_file():
                z.write(f, f.relative_to(tmp_path / "fmu").as_posix())
    with CableFMU(fmu_path(2)) as original, CableFMU(rebuilt) as copy:
        x = original.x0.copy()
        x[9] = 0.05
        u = np.array([0.3, 0.0, 0.0])
        assert copy.x0 == pytest.approx(original.x0, rel=1e-13)
        assert copy.derivatives(x, u) == pytest.approx(original.derivatives(x, u), rel=1e-13, abs=1e-15)


@pytest.mark.vector_clones
def test_fmu_jacobian_is_compiled_for_avx2_and_for_any_cpu(fmu_path, tmp_path):
    """The loader picks the running CPU's clone; both give the same columns bit for bit
    (test_fmu_jacobian_cache compares them with single-tangent evaluations)."""
    unzipped = Path(extract(str(fmu_path(2)), unzipdir=str(tmp_path / "fmu")))
    binary = next((unzipped / "binaries").rglob("*.so")).read_bytes()
    assert b"cable_jacobian_pass.avx2\0" in binary and b"cable_jacobian_pass.default\0" in binary


@pytest.mark.slow
def test_the_probe_built_for_speed_of_building_gives_the_derived_data_of_a_full_build(tmp_path):
    """The probing FMU is built at -O1 for any CPU alone; its start values (the solved
    equilibrium) and dependencies are those of a probe built as the FMU itself, bit for bit."""
    sources, initialization = cable_sources(2), cable_initialization(2)
    fast, full = (derived_data(tmp_path / name, sources, "TowCable_n2", "{0}", CABLE_PROBE, initialization, flags)
                  for name, flags in (("fast", PROBE_CFLAGS), ("full", FMU_CFLAGS)))
    assert fast == full
    assert fast[0]["theta[1]"] != FIRST_GUESS_THETA and fast[1]


@pytest.mark.parametrize("name", ["x_a", "theta[3]", "der(theta[12])", "a.b[1,2].c", "der(x,2)", "_hidden",
                                  "3x", "x[", "x[]", "x y", "der(x", "x[1]]", "x.", "der()", "x[-1]", "é"])
def test_the_builds_name_rule_is_fmpys_structured_naming_grammar(name):
    """The build checks names by a rule of its own (fmpy's grammar parser dominates a
    build's time): it must accept and refuse exactly what fmpy's check does, quoted names
    aside, which no table writes."""
    from types import SimpleNamespace

    from fmpy.validation import _validate_variable_names

    from towcable.fmu_build.package import STRUCTURED_NAME

    md = SimpleNamespace(variableNamingConvention="structured",
                         modelVariables=[SimpleNamespace(name=name, sourceline=1)])
    assert (STRUCTURED_NAME.fullmatch(name) is not None) == (_validate_variable_names(md) == [])
