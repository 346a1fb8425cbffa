"""fmu_build builds any model folder on the generic FMI glue: a planar spring-mass
validates and computes what its equations say; and a variable table that disagrees
with the model's C layout stops the build, naming the mismatch."""

import shutil
import zipfile
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.validation import validate_fmu

from towcable import model
from towcable.fmi import FMUError, FMUInstance
from towcable.fmu_build import BuildError, build_model_fmu
from towcable.model import VariableTable

SPRING_MASS = Path(__file__).parent / "models" / "spring_mass"
OUTPUTS = ["speed", "energy", "vx_kicked"]


@pytest.fixture(scope="module")
def spring_mass():
    return build_model_fmu(SPRING_MASS, "SpringMass")


@pytest.fixture
def instance(spring_mass):
    with FMUInstance(spring_mass, "spring-mass") as fmu:
        fmu.initialize({"k": 2.0, "kick": KICK_S})
        yield fmu


KICK_S = 0.25


def equations(k, x, u):
    """The derivatives, speed, energy and kicked velocity of the model, written out."""
    px, py, vx, vy = x
    ux, uy, a_g = u
    xdot = np.array([vx, vy, -k * px + ux, -k * py + uy - a_g])
    return xdot, np.array([np.hypot(vx, vy), 0.5 * (vx**2 + vy**2) + 0.5 * k * (px**2 + py**2), vx + KICK_S * ux])


def test_spring_mass_fmu_validates_with_its_variables(spring_mass):
    assert validate_fmu(str(spring_mass)) == []
    md = read_model_description(str(spring_mass))
    assert md.modelExchange.modelIdentifier == "SpringMass" and md.modelExchange.providesDirectionalDerivative
    by_causality = {}
    for v in md.modelVariables:
        by_causality.setdefault(v.causality, []).append(v.name)
    assert by_causality == {
        "parameter": ["k", "kick", "cs_tolerance", "cs_max_step"], "input": ["ux", "uy", "a_g"], "output": OUTPUTS,
        "local": ["x", "y", "vx", "vy", "der(x)", "der(y)", "der(vx)", "der(vy)"],
    }
    k = next(v for v in md.modelVariables if v.name == "k")
    assert (k.variability, k.start, k.min, k.max, k.unit) == ("tunable", "0.5", "0.0", "100.0", "1/s2")


def test_derivatives_and_outputs_follow_the_equations(instance):
    rng = np.random.default_rng(3)
    for _ in range(10):
        x, u = rng.uniform(-2.0, 2.0, 4), rng.uniform(-10.0, 10.0, 3)
        xdot, y = equations(2.0, x, u)
        assert instance.derivatives(x, u) == pytest.approx(xdot, rel=1e-15, abs=1e-15)
        assert instance.outputs_at(x, u, OUTPUTS) == pytest.approx(y, rel=1e-15)


def test_directional_derivatives_match_central_differences(instance):
    rng = np.random.default_rng(4)
    h = 1e-6
    for _ in range(5):
        x, u = rng.uniform(-2.0, 2.0, 4), rng.uniform(-10.0, 10.0, 3)
        jac = instance.jacobian(x, u, outputs=OUTPUTS)
        exact = np.hstack([np.vstack([jac.A, jac.C]), np.vstack([jac.B, jac.D])])
        z = np.concatenate([x, u])
        for j in range(len(z)):
            e = np.zeros(len(z))
            e[j] = h
            plus, minus = (np.concatenate(equations(2.0, (z + s * e)[:4], (z + s * e)[4:])) for s in (1, -1))
            assert exact[:, j] == pytest.approx((plus - minus) / (2 * h), rel=1e-7, abs=1e-8)
        dz = rng.normal(size=len(z))
        assert instance.jvp(x, u, dz[:4], dz[4:]) == pytest.approx(exact[:4] @ dz, rel=1e-14, abs=1e-14)


def test_k_is_tunable_within_its_range(instance):
    x, u = np.array([1.0, -1.0, 0.0, 0.0]), np.zeros(3)
    instance.set_tunable({"k": 3.0})
    assert instance.derivatives(x, u)[2:] == pytest.approx([-3.0, 3.0])
    with pytest.raises(FMUError, match=r"k = 101 is not allowed: k must be finite and in \[0, 100\] 1/s2"):
        instance.set_tunable({"k": 101.0})


def test_cvode_reproduces_the_free_oscillator(spring_mass):
    k, g, x0, y0, vx0, vy0 = 4.0, 9.81, 1.0, 0.5, -0.3, 1.0
    r = simulate_fmu(str(spring_mass), fmi_type="ModelExchange", solver="CVode", stop_time=10.0,
                     start_values={"k": k, "x": x0, "y": y0, "vx": vx0, "vy": vy0, "a_g": g},
                     relative_tolerance=1e-10, output_interval=0.01, output=["x", "y", "vy", "energy"])
    t, w = r["time"], np.sqrt(k)
    # y oscillates about the spring's stretch under gravity, -g/k.
    assert r["x"] == pytest.approx(x0 * np.cos(w * t) + vx0 / w * np.sin(w * t), abs=1e-6)
    assert r["y"] == pytest.approx(-g / k + (y0 + g / k) * np.cos(w * t) + vy0 / w * np.sin(w * t), abs=1e-6)
    assert r["vy"] == pytest.approx(-(y0 + g / k) * w * np.sin(w * t) + vy0 * np.cos(w * t), abs=1e-6)
    assert len(t) == 1001 and t[-1] == pytest.approx(10.0)


def _swap_states(table: str, first: str, second: str) -> str:
    """The table text with two [[state]] entries swapped."""
    blocks, block = [], []
    for line in table.splitlines(keepends=True):
        if line.startswith("[") and block:
            blocks.append("".join(block))
            block = []
        block.append(line)
    blocks.append("".join(block))
    index = {b.split('"')[1]: i for i, b in enumerate(blocks) if b.startswith("[[state]]")}
    i, j = index[first], index[second]
    blocks[i], blocks[j] = blocks[j], blocks[i]
    return "".join(blocks)


def _cable_folder(tmp_path: Path) -> Path:
    """A model folder with the cable's own C files (the glue is added by the build)."""
    folder = tmp_path / "cable"
    folder.mkdir()
    for name in (*model.C_SOURCES, *model.C_HEADERS):
        if name not in (*model.GLUE_SOURCES, *model.GLUE_HEADERS):
            shutil.copy(model.SOURCE_DIR / name, folder / name)
    return folder


def test_a_table_with_two_states_swapped_does_not_build(tmp_path):
    folder = _cable_folder(tmp_path)
    (folder / "variables.toml").write_text(_swap_states(model.TABLE_PATH.read_text(), "l1", "l1_dot"))
    with pytest.raises(BuildError) as e:
        build_model_fmu(folder, "Swapped", n=2, settings=model.ADAPTER_SETTINGS)
    message = str(e.value)
    assert "cable.h: CABLE_L1(n) is not 9, the index of state l1 in variables.toml (n = 2)" in message
    assert "cable.h: CABLE_L1_DOT(n) is not 8, the index of state l1_dot in variables.toml (n = 2)" in message


def test_a_model_that_does_not_compile_names_the_file_and_the_compilers_message(tmp_path):
    folder = _cable_folder(tmp_path)
    shutil.copy(model.TABLE_PATH, folder / "variables.toml")
    with (folder / "cable.c").open("a") as f:
        f.write('\n#error "a line that stops the compiler"\n')
    with pytest.raises(BuildError) as e:
        build_model_fmu(folder, "Broken", n=2, settings=model.ADAPTER_SETTINGS)
    message = str(e.value)
    assert message.startswith("compiling the model failed") and "cable.c" in message
    assert "a line that stops the compiler" in message


def test_the_c_models_capacities_are_the_tables(fmu_path):
    """The most links and the wind table's size, written once in variables.toml, size the C
    model's arrays (through the generated towcable_sizes.h) and state its limits."""
    table = VariableTable(2)
    with zipfile.ZipFile(fmu_path(2)) as z:
        sizes = z.read("sources/towcable_sizes.h").decode()
        binary = next(z.read(f) for f in z.namelist() if f.startswith("binaries/"))
    assert f"#define TABLE_MAX_N {table.max_n} " in sizes
    assert f"#define TABLE_SIZE_wind_table_x {table.array_size('wind_table_x')}\n" in sizes
    assert f"n: the number of links must be in [1, {table.max_n}]".encode() in binary
    assert f"wind_table_n: must be in [0, {table.array_size('wind_table_x')}]".encode() in binary
    with pytest.raises(ValueError, match=rf"the number of links must be in \[1, {table.max_n}\]"):
        VariableTable(table.max_n + 1)
    assert VariableTable(2, model.ELASTIC_TABLE_PATH).max_n == table.max_n  # its parameters' table's
