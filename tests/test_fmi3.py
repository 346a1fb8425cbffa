"""The FMI 3.0 FMUs beside the 2.0 ones: built from the same table, they validate, and at
random points they give the same derivatives, outputs, event indicators and directional
derivatives; their adjoint derivatives are the transposed products; a Co-Simulation with a
capture steps through the same event to the same tip; fmpy flies the paper's plan on either
the same; the optimizer solves on either."""

import zipfile
from ctypes import POINTER, c_double, c_size_t, c_uint, c_void_p

import fmpy
import numpy as np
import pytest
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave
from fmpy.validation import validate_fmu
from lxml import etree

from towcable.fmi import FMUInstance
from towcable.fmu_build import build_model_fmu
from towcable.fmu_build.build import build_key
from towcable.model.cable_fmu import CableFMU
from towcable.model.elastic_fmu import ElasticFMU

from test_ocp_spring_mass import MODEL as SPRING_MASS, solve

AGREE = 1e-12
SCHEMA = fmpy.__file__.replace("__init__.py", "schema/fmi3/fmi3BuildDescription.xsd")
CASES = [("rigid", 2), pytest.param("rigid", 6, marks=pytest.mark.slow), ("elastic", 2)]
FACADES = {"rigid": CableFMU, "elastic": ElasticFMU}


@pytest.mark.parametrize("which, n", CASES)
def test_the_fmi3_fmu_and_its_build_description_validate(fmi_pair, which, n):
    _, fmu = fmi_pair(which, n)
    assert validate_fmu(str(fmu)) == []
    md = read_model_description(str(fmu))
    assert md.fmiVersion == "3.0" and md.modelExchange and md.coSimulation
    theta = next(v for v in md.modelVariables if v.name == ("theta" if which == "rigid" else "vx"))
    assert theta.type == "Float64" and [d.start for d in theta.dimensions] == [n]
    with zipfile.ZipFile(fmu) as z:
        build = etree.fromstring(z.read("sources/buildDescription.xml"))
        names = set(z.namelist())
    etree.XMLSchema(etree.parse(SCHEMA)).assertValid(build)
    listed = {f"sources/{e.get('name')}" for e in build.iter("SourceFile")}
    assert "sources/fmi3.c" in listed and listed <= names


def test_each_fmi_version_has_its_own_cache_key():
    assert build_key(2) != build_key(2, fmi_version=3)


def _pair(fmi_pair, which, n):
    old, new = fmi_pair(which, n)
    return FACADES[which](old), FACADES[which](new)


def _points(fmu, count=3, seed=7):
    rng = np.random.default_rng(seed)
    for _ in range(count):
        yield fmu.x0 + 0.05 * fmu.nominals * rng.standard_normal(fmu.nx), rng.uniform(-1.0, 1.0, fmu.nu)


def _event_indicators(fmu) -> np.ndarray:
    nz = fmu.model_description.numberOfEventIndicators
    z = np.zeros(max(nz, 1))
    fmu.check("fmi2GetEventIndicators", fmu.c_function("fmi2GetEventIndicators")(
        fmu.component, z.ctypes.data_as(POINTER(c_double)), nz))
    return z[:nz]


@pytest.mark.parametrize("which, n", CASES)
def test_derivatives_outputs_indicators_and_directional_derivatives_agree_with_fmi2(fmi_pair, which, n):
    old, new = _pair(fmi_pair, which, n)
    assert (old.state_names, old.input_names, old.output_names) == (new.state_names, new.input_names,
                                                                     new.output_names)
    worst = 0.0
    for x, u in _points(old):
        a, b = old.jacobian(x, u, outputs=old.output_names), new.jacobian(x, u, outputs=new.output_names)
        for p, q in ((a.dx, b.dx), (a.A, b.A), (a.B, b.B), (a.y, b.y), (a.C, b.C), (a.D, b.D)):
            worst = max(worst, float(np.max(np.abs(p - q))))
        dx, du = np.sin(np.arange(old.nx)), np.cos(np.arange(old.nu))
        worst = max(worst, float(np.max(np.abs(old.jvp(x, u, dx, du) - new.jvp(x, u, dx, du)))))
        old.set_point(x, u), new.set_point(x, u)
        worst = max(worst, float(np.max(np.abs(_event_indicators(old) - _event_indicators(new)), initial=0.0)))
    assert worst <= AGREE


def _adjoint(fmu, unknowns: list[str], knowns: list[str], seed: np.ndarray) -> np.ndarray:
    """fmi3GetAdjointDerivative on the instance's FMU, by FMI 3.0 variable names."""
    declared = {v.name: v for v in read_model_description(str(fmu.path)).modelVariables}
    unknown_vrs = (c_uint * len(unknowns))(*(declared[u].valueReference for u in unknowns))
    known_vrs = (c_uint * len(knowns))(*(declared[k].valueReference for k in knowns))
    n_out = sum(int(declared[k].dimensions[0].start) if declared[k].dimensions else 1 for k in knowns)
    out = np.zeros(n_out)
    seed = np.ascontiguousarray(seed, dtype=float)
    f = fmu.fmu.dll.fmi3GetAdjointDerivative
    f.argtypes = [c_void_p, c_void_p, c_size_t, c_void_p, c_size_t, c_void_p, c_size_t, c_void_p, c_size_t]
    status = f(fmu.fmu.component, unknown_vrs, len(unknowns), known_vrs, len(knowns),
               seed.ctypes.data, len(seed), out.ctypes.data, n_out)
    fmu.check("fmi3GetAdjointDerivative", status)
    return out


@pytest.mark.parametrize("which", ["rigid", "elastic"])
def test_adjoint_derivatives_are_the_transposed_directional_products(fmi_pair, which):
    _, path = fmi_pair(which, 2)
    fmu = FACADES[which](path)
    md3 = read_model_description(str(path))
    derivatives = [d.variable.name for d in md3.derivatives]
    outputs = [o.variable.name for o in md3.outputs]
    states = [d.variable.derivative.name for d in md3.derivatives]
    inputs = [v.name for v in md3.modelVariables if v.causality == "input"]
    rng = np.random.default_rng(3)
    for x, u in _points(fmu, 2):
        J = fmu.jacobian(x, u, outputs=fmu.output_names)
        full = np.block([[J.A, J.B], [J.C, J.D]])
        v = rng.standard_normal(fmu.nx + len(fmu.output_names))
        fmu.set_point(x, u)
        adjoint = _adjoint(fmu, derivatives + outputs, states + inputs, v)
        assert adjoint == pytest.approx(v @ full, rel=1e-12, abs=1e-12 * np.max(np.abs(v @ full)))
    # and one against central differences of v' f
    x, u = next(_points(fmu, 1, seed=11))
    w = rng.standard_normal(fmu.nx)
    fmu.set_point(x, u)
    adjoint = _adjoint(fmu, derivatives, states + inputs, w)
    k = fmu.nx - 1
    h = 1e-6 * max(1.0, abs(x[k]))
    plus, minus = x.copy(), x.copy()
    plus[k] += h
    minus[k] -= h
    difference = (w @ fmu.derivatives(plus, u) - w @ fmu.derivatives(minus, u)) / (2 * h)
    assert adjoint[k] == pytest.approx(difference, rel=1e-5, abs=1e-7)


# the tip comes within reach of a target placed where the free flight takes it at 2 s
CAPTURE_AT_S, STEP_S, STOP_S, REEL = 2.0, 0.05, 3.0, 0.3


def _slave(path, fmi_version: int, start: dict):
    """A Co-Simulation instance of either version, initialized with these start values
    (an array's as a list: one value per element in FMI 2.0, the array in 3.0)."""
    md = read_model_description(str(path))
    folder = extract(str(path))
    vr = {v.name: v for v in md.modelVariables}
    if fmi_version == 2:
        fmu = FMU2Slave(guid=md.guid, unzipDirectory=folder, modelIdentifier=md.coSimulation.modelIdentifier)
        fmu.instantiate()
        fmu.setupExperiment(startTime=0.0)
        setters = {"Real": fmu.setReal, "Integer": fmu.setInteger, "Boolean": fmu.setBoolean}
        for name, value in start.items():
            for i, x in enumerate(value if isinstance(value, list) else [value]):
                v = vr[f"{name}[{i + 1}]" if isinstance(value, list) else name]
                setters[v.type]([v.valueReference], [x])
        fmu.enterInitializationMode()
    else:
        fmu = FMU3Slave(guid=md.guid, unzipDirectory=folder, modelIdentifier=md.coSimulation.modelIdentifier)
        fmu.instantiate()
        fmu.enterInitializationMode(startTime=0.0)
        setters = {"Float64": fmu.setFloat64, "Int32": fmu.setInt32, "Boolean": fmu.setBoolean}
        for name, value in start.items():
            setters[vr[name].type]([vr[name].valueReference], value if isinstance(value, list) else [value])
    fmu.exitInitializationMode()
    return fmu, vr


def _fly(path, fmi_version: int, target=None):
    """The tip and the capture count at each communication point of a reeling flight."""
    start = {"u_reel": REEL}
    if target is not None:
        start.update({"target_n": 1, "target_x": [float(target[0])] + [0.0] * 7,
                      "target_h": [float(target[1])] + [0.0] * 7,
                      "target_m": [20.0] + [0.0] * 7, "target_impulsive": [True] + [False] * 7})
    fmu, vr = _slave(path, fmi_version, start)
    names = ["x_tip", "h_tip", "vx_tip", "vh_tip"]
    rows, t = [], 0.0
    while t < STOP_S - 1e-9:
        fmu.doStep(t, STEP_S)
        get_real, get_integer = (fmu.getReal, fmu.getInteger) if fmi_version == 2 else (fmu.getFloat64, fmu.getInt32)
        tip = get_real([vr[n].valueReference for n in names])
        captured = get_integer([vr["captured"].valueReference])[0]
        t += STEP_S
        rows.append([t, *tip, captured])
    fmu.terminate()
    fmu.freeInstance()
    return np.array(rows)


def test_a_cosimulation_with_a_capture_steps_through_the_same_event_to_the_same_tip(fmi_pair):
    old, new = fmi_pair("rigid", 2)
    free = _fly(old, 2)
    at = np.argmin(np.abs(free[:, 0] - CAPTURE_AT_S))
    target = (free[at, 1], free[at, 2])
    flights = [_fly(old, 2, target), _fly(new, 3, target)]
    for flight in flights:
        assert flight[-1, -1] == 1 and flight[0, -1] == 0  # captured on the way
    captured_at = [flight[np.argmax(flight[:, -1] == 1), 0] for flight in flights]
    assert captured_at[0] == captured_at[1]
    assert np.max(np.abs(flights[0][:, 1:5] - flights[1][:, 1:5])) <= AGREE
    assert np.max(np.abs(flights[0][:, 1:5] - free[:, 1:5])) > 1e-6  # the capture changed the flight


def test_the_optimizer_solves_on_the_fmi3_fmu_as_on_the_fmi2_one():
    results = []
    for version in (2, 3):
        with FMUInstance(build_model_fmu(SPRING_MASS, "SpringMass", fmi_version=version)) as fmu:
            fmu.initialize()
            results.append(solve(fmu, 8))
    assert all(r.ipopt.converged for r in results)
    assert results[1].J == pytest.approx(results[0].J, rel=1e-10)
    for p, q in zip(results[0].plan.phases, results[1].plan.phases):
        assert np.max(np.abs(p.u - q.u)) <= 1e-8 and np.max(np.abs(p.x - q.x)) <= 1e-8


def _as_arrays(start: dict, fmu2) -> dict:
    """2.0 start values by scalar name ("theta[2]") as 3.0 ones by array ("theta": every
    element, the 2.0 FMU's start where none is given)."""
    defaults = {v.name: (v.start in ("true", "1")) if v.type == "Boolean" else float(v.start)
                for v in read_model_description(str(fmu2)).modelVariables if v.start is not None and "[" in v.name}
    given = {name.split("[")[0] for name in start if "[" in name}
    arrays, scalars = {}, {}
    for name, value in {**{k: v for k, v in defaults.items() if k.split("[")[0] in given}, **start}.items():
        if "[" in name:
            base, index = name[:-1].split("[")
            arrays.setdefault(base, {})[int(index)] = value
        else:
            scalars[name] = value
    return {**scalars, **{base: [elements[i] for i in sorted(elements)] for base, elements in arrays.items()}}


@pytest.mark.slow
@pytest.mark.parametrize("interface", ["CoSimulation", "ModelExchange"])
def test_fmpy_flies_the_paper_s_plan_on_the_fmi3_fmu_as_on_the_fmi2_one(paper_run, interface):
    """The paper's plan (h_t = 40 m) through fmpy's own master, inputs held over each step
    (which the plan's tip, made for inputs linear in time, passes within metres of its
    targets, so the FMU captures within 10 m): the same captures (at least one) at the same
    output times, the tip the same to AGREE, both versions."""
    from towcable.fmu_build import build_fmu
    from towcable.planning.standalone import reel_table, target_parameters

    run = paper_run(40.0)
    s, plan = run.scenario, run.plan
    fmu2, fmu3 = build_fmu(6), build_fmu(6, fmi_version=3)
    names = CableFMU(fmu2, equilibrium=False).state_names
    start = {**s.fmu_parameters(), **target_parameters(s, capture_radius=10.0), "start_at_equilibrium": False,
             **dict(zip(names, plan.phases[0].x[0]))}
    t, u = reel_table(plan)
    zero = np.zeros_like(t)
    signals = np.array(list(zip(t, u, zero, zero)), dtype=[("time", float), ("u_reel", float), ("ax_a", float),
                                                            ("ah_a", float)])
    runs = [fmpy.simulate_fmu(str(path), fmi_type=interface, start_values=values, input=signals,
                              output=["x_tip", "h_tip", "captured"], stop_time=float(t[-1]), output_interval=0.01)
            for path, values in ((fmu2, start), (fmu3, _as_arrays(start, fmu2)))]
    assert runs[0]["captured"][-1] >= 1 and np.array_equal(runs[1]["captured"], runs[0]["captured"])
    for name in ("x_tip", "h_tip"):
        assert np.max(np.abs(runs[1][name] - runs[0][name])) <= AGREE
