"""The FMU keeps the Jacobian at the current point: from the first column (a unit seed)
or the second directional derivative asked there, the answers come from every column
computed at once. They are bit for bit the one-evaluation-per-direction values (of the
FMI glue as it was before, around the same equations), a general seed gives J @ seed to
round-off whether asked first (one evaluation) or later, and anything that moves the
point (a state, an input, a tunable parameter, a restored FMU state) forgets them. Built
without directional derivatives, the FMU says so and refuses them."""

import dataclasses
import subprocess
from ctypes import c_double
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description
from fmpy.validation import validate_fmu

from cable_states import WIND, random_state
from towcable import model
from towcable.fmi import FMUError, FMUInstance
from towcable.fmu_build import build_fmu, build_model_fmu
from towcable.fmu_build.build import CABLE_PROBE
from towcable.fmu_build.package import ModelSources, build
from towcable.model import VariableTable
from towcable.model.cable_fmu import CableFMU

N = 6
# The last commit whose FMU evaluates the model once for every directional derivative.
ONE_EVALUATION_PER_DIRECTION = "1a52ca24bd09207f7c0b992ef06d64b7726f39ba"
# today's equations: cable.c and the files it includes
EQUATIONS = ("cable.c", "cable_equations.inc", "cable.h", "cable_loads.h", "damped_newton.h", "dense_lu.h", "dual.h")
SPRING_MASS = Path(__file__).parent / "models" / "spring_mass"


@pytest.fixture(scope="module")
def reference_path(tmp_path_factory):
    """The cable FMU for N links with the FMI glue of ONE_EVALUATION_PER_DIRECTION around
    today's equations (EQUATIONS): what the cache must reproduce."""
    folder = tmp_path_factory.mktemp("one_evaluation_per_direction")
    compiled = ("cable.c", "cable_adapter.c", "fmi2.c")
    included = (*(f for f in EQUATIONS if f not in compiled), "fmi2_adapter.h")
    names = (*compiled, *included, "variables.toml")
    commit = ONE_EVALUATION_PER_DIRECTION
    for name in names:
        if name in EQUATIONS:
            (folder / name).write_bytes((model.SOURCE_DIR / name).read_bytes())
            continue
        r = subprocess.run(["git", "-C", str(model.SOURCE_DIR), "show", f"{commit}:model/{name}"], capture_output=True,
                           check=False)
        if r.returncode:
            pytest.skip(f"the model sources of {commit[:7]} are not at hand: {r.stderr.decode()}")
        older = r.stdout.decode()
        if name == "cable_adapter.c":  # the parameters its table does not know (the capture mass) are 0
            older = older.replace("    p->n = TABLE_N;", "    *p = (CableParams){0};\n    p->n = TABLE_N;", 1)
        if name == "variables.toml":  # today's equations size their arrays by the table's max_n
            older = older.replace("[model]\n", f"[model]\nmax_n = {VariableTable(N).max_n}\n", 1)
        (folder / name).write_text(older)
    sources = ModelSources(c_name="cable", table_path=folder / "variables.toml",
                           c_files=tuple(folder / f for f in compiled), h_files=tuple(folder / f for f in included),
                           n=N, settings=("start_at_equilibrium",))  # that commit's adapter settings
    older = {k: v for k, v in CABLE_PROBE.parameters.items() if k != "m_capture"}  # its table has no capture
    return build(sources, "TowCableOneEvaluationPerDirection", dataclasses.replace(CABLE_PROBE, parameters=older))


def unknowns(fmu):
    return fmu.derivative_names + fmu.output_names


def knowns(fmu):
    return fmu.state_names + fmu.input_names


def columns(fmu, names=None) -> np.ndarray:
    """d(derivatives, outputs)/d(states, inputs) at the current point (of the unknowns
    `names`, default all), one directional derivative per known with a unit seed, as an
    importer builds it."""
    return np.column_stack([fmu.directional(names or unknowns(fmu), [k], np.ones(1)) for k in knowns(fmu)])


def first_calls(fmu, x, u, names=None) -> np.ndarray:
    """The same, each column from the first directional derivative at the point."""
    out = []
    for k in knowns(fmu):
        fmu.set_point(x, u)
        out.append(fmu.directional(names or unknowns(fmu), [k], np.ones(1)))
    return np.column_stack(out)


def points(fmu, count, seed):
    rng = np.random.default_rng(seed)
    return [(random_state(rng, N, fmu.x0), rng.uniform(-1.0, 1.0, fmu.nu)) for _ in range(count)]


def test_cached_columns_are_bit_for_bit_those_of_one_evaluation_per_direction(cable, reference_path):
    fmu = cable(N, WIND)
    with FMUInstance(reference_path) as reference:  # its table is the older one, without the capture outputs
        reference.initialize({**WIND, "start_at_equilibrium": True})
        older = unknowns(reference)
        compared = 0
        for x, u in points(fmu, 5, seed=21):
            fmu.set_point(x, u)
            reference.set_point(x, u)
            cached, expected = columns(fmu, older), columns(reference)
            assert cached.tobytes() == expected.tobytes()
            assert first_calls(fmu, x, u, older).tobytes() == expected.tobytes()
            compared += expected.size
    assert compared == 5 * (2 * N + 6 + 3 * N + 6) * (2 * N + 6 + 3)


def test_with_a_capture_mass_the_columns_are_those_of_one_evaluation_per_direction(cable):
    """The Jacobian's passes at a point share the factors of M and of M+ (the capture's);
    a seed of 2 asked first at a point is one evaluation of its own, exactly twice its column."""
    fmu = cable(N, {**WIND, "m_capture": 50.0})
    captured = [unknowns(fmu).index(name) for name in unknowns(fmu) if name.startswith("omega_captured")]
    for x, u in points(fmu, 2, seed=23):
        fmu.set_point(x, u)
        cached = columns(fmu)
        own = []
        for k in knowns(fmu):
            fmu.set_point(x, u)  # forgets the columns: the next call is the first at the point
            own.append(fmu.directional(unknowns(fmu), [k], np.full(1, 2.0)))
        assert np.column_stack(own).tobytes() == (2.0 * cached).tobytes()
        assert np.count_nonzero(cached[captured]) > len(captured)


@pytest.mark.parametrize("first", [False, True], ids=["after-the-columns", "first-at-the-point"])
def test_a_general_seed_gives_the_jacobian_times_the_seed(cable, first):
    """After the columns (from them), or as the first call at a point (one evaluation)."""
    fmu = cable(N, WIND)
    rng = np.random.default_rng(8)
    names = knowns(fmu)
    for x, u in points(fmu, 3, seed=22):
        fmu.set_point(x, u)
        J = columns(fmu)
        for picked in (names, names[3:9] + names[-2:]):
            seed = rng.normal(size=len(picked))
            full = np.zeros(len(names))
            full[[names.index(k) for k in picked]] = seed
            if first:
                fmu.set_point(x, u)  # forgets the columns: the next call is the first at the point
            got = fmu.directional(unknowns(fmu), picked, seed)
            assert np.all(np.abs(got - J @ full) <= 1e-13 * (np.abs(J) @ np.abs(full)))


def test_a_state_or_input_asked_as_an_unknown_is_its_seed(cable):
    fmu = cable(N, WIND)
    (x, u), = points(fmu, 1, seed=27)
    names = knowns(fmu)
    seed = np.random.default_rng(10).normal(size=len(names))
    for k in (2, len(names) - 1):  # a state and an input, as a column (the first call) and then from the columns
        fmu.set_point(x, u)
        for _ in range(2):
            assert fmu.directional(names, [names[k]], np.ones(1)).tolist() == np.eye(len(names))[k].tolist()
    assert fmu.directional(names, names, seed).tolist() == seed.tolist()
    fmu.set_point(x, u)
    assert fmu.directional(names, names, seed).tolist() == seed.tolist()  # the first call: one evaluation


def test_a_unit_seed_named_among_zero_seeds_still_gives_its_column_exactly(cable):
    fmu = cable(N, WIND)
    (x, u), = points(fmu, 1, seed=23)
    fmu.set_point(x, u)
    J = columns(fmu)
    seed = np.zeros(fmu.nx + fmu.nu)
    seed[7] = 1.0
    assert fmu.directional(unknowns(fmu), knowns(fmu), seed).tobytes() == J[:, 7].tobytes()


@pytest.fixture
def moved(cable):
    """An instance holding the Jacobian at a point, and a check that after a move its
    columns are those of a second instance moved alike, which held none."""
    fmu, other = cable(N, WIND), cable(N, WIND)
    (x, u), = points(fmu, 1, seed=24)
    fmu.set_point(x, u)
    other.set_point(x, u)
    before = columns(fmu)

    def check(move):
        move(fmu)
        move(other)
        after = columns(fmu)
        assert after.tobytes() == columns(other).tobytes()
        assert not np.array_equal(after, before)

    return check, x, u


def test_setting_a_state_forgets_the_jacobian(moved):
    check, x, _ = moved
    x = x.copy()
    x[4 + 2] += 0.05  # theta[3]
    check(lambda fmu: fmu.fmu.setContinuousStates((c_double * fmu.nx)(*x), fmu.nx))


def test_setting_an_input_forgets_the_jacobian(moved):
    check, _, u = moved
    check(lambda fmu: fmu.set_values({"u_reel": u[0] + 0.5}))


def test_changing_a_tunable_parameter_forgets_the_jacobian(moved):
    check, _, _ = moved
    check(lambda fmu: fmu.set_tunable({"m_end": 150.0}))


def test_restoring_an_fmu_state_forgets_the_jacobian(cable):
    fmu = cable(N, WIND)
    (xa, ua), (xb, ub) = points(fmu, 2, seed=25)
    fmu.set_point(xa, ua)
    at_a = columns(fmu)
    state = fmu.get_state()
    fmu.set_point(xb, ub)
    at_b = columns(fmu)
    fmu.set_state(state)
    fmu.free_state(state)
    assert columns(fmu).tobytes() == at_a.tobytes()
    assert not np.array_equal(at_a, at_b)


def test_spring_mass_columns_are_those_of_one_evaluation_per_direction():
    with FMUInstance(build_model_fmu(SPRING_MASS, "SpringMass"), "spring-mass") as fmu:
        fmu.initialize({"k": 2.0})
        x, u = np.array([0.3, -1.2, 0.7, 0.4]), np.array([1.0, -2.0, 9.81])
        fmu.set_point(x, u)
        assert columns(fmu).tobytes() == first_calls(fmu, x, u).tobytes()


@pytest.fixture(scope="module")
def without_directional_derivatives():
    return build_fmu(N, directional_derivatives=False)


def test_fmu_without_directional_derivatives_validates_and_says_so(fmu_path, without_directional_derivatives):
    path = without_directional_derivatives
    assert path != fmu_path(N)
    assert validate_fmu(str(path)) == []
    md, usual = read_model_description(str(path)), read_model_description(str(fmu_path(N)))
    assert not md.modelExchange.providesDirectionalDerivative
    assert usual.modelExchange.providesDirectionalDerivative

    def dependencies(description):
        unknowns = description.derivatives + description.outputs
        return {u.variable.name: [d.name for d in u.dependencies] for u in unknowns}

    assert dependencies(md) == dependencies(usual)


def test_fmu_without_directional_derivatives_refuses_them(cable, without_directional_derivatives):
    usual = cable(N, WIND)
    with CableFMU(without_directional_derivatives, WIND) as fmu:
        (x, u), = points(fmu, 1, seed=26)
        assert fmu.derivatives(x, u).tobytes() == usual.derivatives(x, u).tobytes()
        with pytest.raises(FMUError, match="this FMU does not provide directional derivatives") as e:
            fmu.directional(["der(omega[1])"], ["theta[1]"], np.ones(1))
        assert type(e.value) is FMUError
