"""The three-dimensional cable FMU (model/cable3d behind the FMI glue), its tow point flown
by an aircraft's flight path (V_a, psi_a, vh_a; inputs a_speed, turn_rate, a_climb): it
validates for FMI 2.0 and 3.0 with the 3-D states; its towed equilibrium is the planar
FMU's in still air and the core's in a cross wind; its derivatives are the core's at the
Cartesian point the flight path maps to, and its directional derivatives central
differences of them; fmpy (Model Exchange and Co-Simulation) and OSP's libcosim fly it, and
it captures a target off the track, impulsively (both angles' rates jump by the core's
capture map) or by the paper's model; a constant turn flies a circle at the coordinated
bank angle, the speed and climb rate integrate their controls, and with every aircraft
input 0 it flies the planar FMU's flight; `towcable build-fmu --dims 3` builds it."""

import math
import re
import subprocess
import sys
import textwrap
import zipfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.validation import validate_fmu

import cable3d_core as core
from libcosim_master import libcosim_flight
from cable3d_core import Layout
from towcable.cli import main
from towcable.fmi import FMUError
from towcable.fmu_build import build_cable3d_fmu, build_fmu
from towcable.model import CABLE3D_TABLE_PATH, VariableTable
from towcable.model.cable3d_fmu import TIP_OUTPUTS, Cable3dFMU
from towcable.model.cable_fmu import CableFMU

pytestmark = pytest.mark.slow  # each build of the 3-D FMU takes ~15 s; its core is checked in the default suite

N = 6  # links: every build here is of this one size (its time does not depend on it), as other tests' planar FMU
M_P = 50.0  # kg, the paper's payload
CROSS_WIND = 5.0  # m/s along +y
FLIGHT_S = 2.0  # s flown by the reel plan
STEP_S = 0.01  # s between output points and Co-Simulation communication points
U_REEL = 3.0  # m/s^2, the reel plan's acceleration
VERSIONS = [2, 3]  # FMI versions


class _Builds(dict):
    """The FMUs built so far; the FMI 3.0 one on first use (the slow tests alone use it)."""

    def __missing__(self, key):
        if key != 3:
            raise KeyError(key)
        self[3] = build_cable3d_fmu(N, fmi_version=3)
        return self[3]


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    """The 3-D FMU for FMI 2.0 (3.0 on demand, reusing its probe), beside it the planar FMU
    and the cores compiled on their own (cable3d_core)."""
    with ThreadPoolExecutor(2) as pool:
        planar = pool.submit(build_fmu, N)
        cores = pool.submit(core.build, tmp_path_factory.mktemp("cable3d-core"))
        return _Builds({2: build_cable3d_fmu(N), "planar": planar.result(), "core": cores.result()[0]})


@pytest.fixture
def instance(built):
    """A fresh instance of the 3-D FMU (FMI 2.0 or 3.0) with these parameters; closed after the test."""
    made = []

    def make(parameters=None, start=None, equilibrium=True, fmi_version=2):
        fmu = Cable3dFMU(built[fmi_version], parameters, start, equilibrium)
        made.append(fmu)
        return fmu

    yield make
    for fmu in made:
        fmu.close()


def table() -> VariableTable:
    return VariableTable(N, CABLE3D_TABLE_PATH)


# the FMU's state layout (aircraft_cable3d.h), the per-link entries n long
STATE_BASES = ["x_a", "y_a", "h_a", "V_a", "psi_a", "vh_a", "theta", "phi", "omega", "omega_phi", "l1", "l1_dot"]
PER_LINK = {"theta", "phi", "omega", "omega_phi"}
PATH = slice(3, 6)  # the flight path (V_a, psi_a, vh_a) in the FMU's state
CONTROLS = slice(1, 4)  # its rates (a_speed, turn_rate, a_climb) in the FMU's input


def cartesian(x, u) -> tuple[np.ndarray, np.ndarray]:
    """The core's state and input (cable3d.h's Cartesian tow point) of the FMU's, by
    aircraft.h's map, in its operations and the C library's cos and sin:
    (vx, vy) = R(psi) (V, 0), (ax, ay) = R(psi) (a_speed, V turn_rate)."""
    xc, uc = np.array(x, dtype=float), np.array(u, dtype=float)
    V, psi, vh = xc[PATH]
    a, r, a_climb = uc[CONTROLS]
    c, s = math.cos(psi), math.sin(psi)
    xc[PATH] = [c * V - s * 0.0, s * V + c * 0.0, vh]
    uc[CONTROLS] = [c * a - s * (V * r), s * a + c * (V * r), a_climb]
    return xc, uc


# ------------------------------------------------------------------ the FMUs


@pytest.mark.parametrize("version", VERSIONS)
def test_the_fmu_validates_and_lists_the_3d_states_and_their_derivatives(built, version):
    assert validate_fmu(str(built[version])) == []
    md = read_model_description(str(built[version]))
    assert md.fmiVersion == f"{version}.0" and md.modelExchange and md.coSimulation
    assert md.modelExchange.modelIdentifier == f"TowCable3D_n{N}" and md.numberOfEventIndicators == 1
    if version == 2:
        states = [d.variable.derivative.name for d in md.derivatives]
        assert states == [f"{b}[{j}]" if b in PER_LINK else b for b in STATE_BASES
                          for j in (range(1, N + 1) if b in PER_LINK else [0])]
        assert [d.variable.name for d in md.derivatives] == [f"der({s})" for s in states]
    else:  # the link arrays as arrays of n
        states = [d.variable.derivative for d in md.derivatives]
        assert [s.name for s in states] == STATE_BASES
        assert [[int(d.start) for d in s.dimensions] for s in states if s.name in PER_LINK] == [[N]] * len(PER_LINK)
    names = {v.name for v in md.modelVariables}
    assert {"target_y", "captured", "m_captured", "y_tip", "vy_tip", "tension_link"} <= {n.split("[")[0] for n in names}
    with zipfile.ZipFile(built[version]) as z:  # the sources alone rebuild it: every file they include is there
        sources = {Path(f).name: z.read(f).decode() for f in z.namelist() if f.startswith("sources/")}
    assert {"cable3d.c", "cable3d_adapter.c", "cable3d_equations.inc"} <= set(sources)
    for name, text in sources.items():
        for included in re.findall(r'^\s*#\s*include\s+"([^"]+)"', text, re.MULTILINE):
            assert included in sources, f"{name} includes {included}, which the FMU does not carry"


def test_in_still_air_the_towed_equilibrium_is_the_planar_fmus(built, instance):
    fmu, s = instance(), Layout(N)
    with CableFMU(built["planar"]) as planar:
        flat = planar.outputs_at(planar.x0, np.zeros(3), ["x_tip", "h_tip"])
        theta = planar.x0[4:4 + N]
    assert np.all(fmu.x0[s.phi] == 0.0) and fmu.x0[1] == 0.0
    assert np.max(np.abs(fmu.x0[s.theta] - theta)) < 1e-12
    tip = fmu.tip(fmu.x0, np.zeros(4))
    assert abs(tip["x_tip"] - flat[0]) < 1e-9 and abs(tip["h_tip"] - flat[1]) < 1e-9 and tip["y_tip"] == 0.0


def test_a_cross_wind_moves_the_tip_toward_plus_y_to_the_cores_equilibrium(built, instance):
    params = {"wind_cross": CROSS_WIND}
    guess = instance(params, equilibrium=False).x0  # the start values the FMU's Newton starts from
    fmu = instance(params)
    core_params = {**core.default_params(N), **params}
    want, _, residual = built["core"].equilibrium(core_params, *cartesian(guess, np.zeros(4)))
    assert residual < 1e-9
    assert np.max(np.abs(cartesian(fmu.x0, np.zeros(4))[0] - want)) < 1e-9
    tip, core_tip = fmu.tip(fmu.x0, np.zeros(4)), built["core"].eval(core_params, want, np.zeros(4))
    assert tip["y_tip"] > 1.0  # m: downwind, toward +y
    assert max(abs(tip[name] - core_tip[name]) for name in ("x_tip", "y_tip", "h_tip")) < 1e-9


def test_without_a_towed_equilibrium_initialization_is_refused_saying_so(instance):
    """A cross wind ten times the tow speed, beyond any scenario's (plan_range): Newton finds
    no equilibrium from any of its first guesses."""
    with pytest.raises(FMUError, match=r"no towed equilibrium found \(max \|theta''\|, \|phi''\| = .* rad/s\^2"):
        instance({"wind_cross": 500.0})


# ------------------------------------------------------------------ derivatives

WIND_3D = {"wind_speed": -3.0, "wind_cross": 2.5, "wind_vertical": -0.7, "m_capture": M_P}


def random_point(rng, fmu) -> tuple[np.ndarray, np.ndarray]:
    """A state out of the vertical plane: both angles off their equilibrium, swinging both
    ways, reeling, the aircraft off the track's direction and climbing or sinking; random
    inputs, the aircraft speeding up or slowing, turning and pitching."""
    s = Layout(N)
    x = fmu.x0.copy()
    x[0:2] += rng.uniform(-200.0, 200.0, 2)
    x[PATH] += [rng.uniform(-5.0, 5.0), rng.uniform(-0.8, 0.8), rng.uniform(-5.0, 5.0)]
    x[s.theta] += rng.uniform(-0.3, 0.3, N)
    x[s.phi] = rng.uniform(-0.6, 0.6, N)
    x[s.omega] = rng.uniform(-0.2, 0.2, N)
    x[s.omega_phi] = rng.uniform(-0.2, 0.2, N)
    x[s.l1], x[s.l1_dot] = rng.uniform(60.0, 140.0), rng.uniform(-3.0, 3.0)
    return x, rng.uniform(-1.0, 1.0, 4)


@pytest.mark.parametrize("version", VERSIONS)
def test_the_fmus_derivatives_and_outputs_are_the_cores_at_the_mapped_point(built, instance, version):
    """At a random state with random aircraft inputs: the cable's derivatives and outputs are
    the core's at the Cartesian point the flight path maps to, bit for bit; the tow point's
    derivatives are that point's velocity and the flight path's controls."""
    fmu = instance(WIND_3D, fmi_version=version)
    x, u = random_point(np.random.default_rng(3), fmu)
    xc, uc = cartesian(x, u)
    want = built["core"].eval({**core.default_params(N), **WIND_3D}, xc, uc)
    xdot = fmu.derivatives(x, u)
    assert np.array_equal(xdot[6:], want["xdot"][6:])  # the cable's states
    assert np.array_equal(xdot[:3], xc[PATH]) and np.array_equal(xdot[PATH], u[CONTROLS])
    for name in ("y", "omega_captured", "omega_phi_captured"):
        assert np.array_equal(fmu.get([f"{name}[{j + 1}]" for j in range(N)]), want[name]), name
    assert fmu.tip(x, u) == {name: want[name] for name in TIP_OUTPUTS}
    assert np.array_equal(fmu.tensions(x, u), want["tension_link"])


@pytest.mark.parametrize("version", VERSIONS)
def test_the_fmus_directional_derivatives_are_central_differences_of_its_derivatives(instance, version):
    fmu = instance(WIND_3D, fmi_version=version)
    rng = np.random.default_rng(4)
    x, u = random_point(rng, fmu)
    jac = fmu.jacobian(x, u)  # unit seeds: the multi-tangent passes
    f, J = jac.dx, np.hstack([jac.A, jac.B])
    z = np.concatenate([x, u])
    for k in range(len(z)):
        h = 1e-6 * max(1.0, abs(z[k]))
        zp, zm = z.copy(), z.copy()
        zp[k] += h
        zm[k] -= h
        fd = (fmu.derivatives(zp[:fmu.nx], zp[fmu.nx:]) - fmu.derivatives(zm[:fmu.nx], zm[fmu.nx:])) / (2 * h)
        scale = max(np.linalg.norm(fd), 1e-3 * np.linalg.norm(f))
        assert np.linalg.norm(J[:, k] - fd) <= 1e-6 * scale, f"direction {k}"
    dx, du = rng.normal(size=fmu.nx), rng.normal(size=fmu.nu)  # any direction: one evaluation along it
    along = fmu.jvp(x, u, dx, du)
    assert np.linalg.norm(along - J @ np.concatenate([dx, du])) <= 1e-12 * np.linalg.norm(along)


# ------------------------------------------------------------------ the aircraft's flight path

TURN_RATE = 0.2  # rad/s: a circle of 225 m radius at 45 m/s in 31.4 s, banked 42.5 degrees
G = VariableTable(N, CABLE3D_TABLE_PATH)["g"].start  # m/s^2, the model's gravity


def test_the_tow_points_derivatives_and_outputs_are_its_flight_paths(built, instance):
    """x_a' = V cos psi, y_a' = V sin psi, h_a' = vh; the flight path's rates its controls;
    bank = atan(V r / g) and the ground velocity V (cos psi, sin psi), at a random point;
    the model description says what each of these outputs depends on, the input turn_rate
    among them."""
    outputs = {o.variable.name: sorted(d.name for d in o.dependencies)
               for o in read_model_description(str(built[2])).outputs}
    assert outputs["bank"] == ["V_a", "turn_rate"]
    assert outputs["vx_a"] == outputs["vy_a"] == ["V_a", "psi_a"]
    fmu = instance(WIND_3D)
    x, u = random_point(np.random.default_rng(5), fmu)
    V, psi, vh = x[PATH]
    xdot = fmu.derivatives(x, u)
    ground = V * np.array([np.cos(psi), np.sin(psi)])
    assert np.max(np.abs(xdot[:2] - ground)) <= 1e-15 * V and xdot[2] == vh
    assert np.array_equal(xdot[PATH], u[CONTROLS])
    flight = fmu.aircraft(x, u)
    assert abs(flight["bank"] - math.atan(V * u[2] / G)) <= 1e-15
    assert np.array_equal([flight["vx_a"], flight["vy_a"]], xdot[:2])


AIRCRAFT_KNOWNS = ["V_a", "psi_a", "a_speed", "turn_rate", "a_climb"]
WATCHED = ["bank", "vx_a", "vy_a", *TIP_OUTPUTS, "tension", "deflection_max"]


def test_the_directional_derivatives_along_the_flight_path_are_central_differences(instance):
    """Along seeds in V_a, psi_a and the aircraft's controls, and a random one: the
    derivatives and the outputs' directional derivatives are central differences of them."""
    fmu = instance(WIND_3D)
    rng = np.random.default_rng(6)
    x, u = random_point(rng, fmu)
    unknowns = [*(v.name for v in fmu.table.derivatives), *WATCHED]
    knowns = [*fmu.state_names, *(v.name for v in fmu.table.inputs)]
    z = np.concatenate([x, u])

    def values(at):
        fmu.set_point(at[:fmu.nx], at[fmu.nx:])
        return np.concatenate([fmu.derivatives(at[:fmu.nx], at[fmu.nx:]), fmu.get(WATCHED)])

    seeds = [np.eye(len(z))[knowns.index(name)] for name in AIRCRAFT_KNOWNS] + [rng.normal(size=len(z))]
    for name, seed in zip([*AIRCRAFT_KNOWNS, "random"], seeds):
        seed = seed / np.linalg.norm(seed)
        # steps past the rounding noise of the tensions (sums of loads far larger than they):
        # 1e-4 of the known a unit seed moves, 1e-4 along the random unit seed
        h = 1e-4 * (max(1.0, abs(z @ seed)) if name != "random" else 1.0)
        fd = (values(z + h * seed) - values(z - h * seed)) / (2 * h)
        fmu.set_point(x, u)
        exact = fmu.directional(unknowns, knowns, seed)
        assert np.linalg.norm(exact - fd) <= 1e-6 * np.linalg.norm(fd), name


def fly_inputs(path, stop: float, inputs: dict, output: list[str], **options) -> np.ndarray:
    """fmpy's Model Exchange flight in still air, the inputs held at these values."""
    return simulate_fmu(str(path), fmi_type="ModelExchange", stop_time=stop, start_values=inputs, output=output,
                        **options)


def test_a_constant_turn_flies_a_circle_of_radius_v_over_r_at_the_coordinated_bank(built):
    """Reel held, speed V, turn rate r: over a full circle the tow point stays V/r from the
    centre V/r to its left and returns to its start; the bank is atan(V r / g) throughout."""
    V = VariableTable(N, CABLE3D_TABLE_PATH)["V_a"].start
    radius, period = V / TURN_RATE, 2 * np.pi / TURN_RATE
    flown = fly_inputs(built[2], period, {"turn_rate": TURN_RATE}, ["x_a", "y_a", "psi_a", "bank", "y_tip"],
                       relative_tolerance=1e-12, output_interval=period / 200)
    off_centre = np.hypot(flown["x_a"], flown["y_a"] - radius)  # the centre (0, V/r): +y is to the left
    assert np.max(np.abs(off_centre - radius)) <= 1e-6 * radius
    assert np.hypot(flown["x_a"][-1], flown["y_a"][-1]) <= 1e-6 * radius
    assert abs(flown["psi_a"][-1] - 2 * np.pi) <= 1e-9
    assert np.max(np.abs(flown["bank"] - math.atan(V * TURN_RATE / G))) <= 1e-15
    assert np.ptp(flown["y_tip"]) > radius  # the cable follows the aircraft round


def test_the_speed_and_climb_rate_integrate_their_controls(built):
    """a_speed and a_climb held: V_a = V0 + a t, h_a = h0 + a_climb t^2 / 2, along +x."""
    table = VariableTable(N, CABLE3D_TABLE_PATH)
    V0, h0 = table["V_a"].start, table["h_a"].start
    a, a_climb = 0.5, 0.4  # m/s^2
    flown = fly_inputs(built[2], 5.0, {"a_speed": a, "a_climb": a_climb}, ["V_a", "vh_a", "h_a", "x_a", "y_a"],
                       relative_tolerance=1e-12, output_interval=0.05)
    t = flown["time"]
    assert np.max(np.abs(flown["V_a"] - (V0 + a * t))) <= 1e-9
    assert np.max(np.abs(flown["vh_a"] - a_climb * t)) <= 1e-9
    assert np.max(np.abs(flown["h_a"] - (h0 + a_climb * t ** 2 / 2))) <= 1e-9
    assert np.max(np.abs(flown["x_a"] - (V0 * t + a * t ** 2 / 2))) <= 1e-9
    assert np.all(flown["y_a"] == 0.0)


def test_with_every_aircraft_input_zero_it_flies_the_planar_fmus_flight(built):
    """Straight and level at constant speed along +x, reeling out: 5 s of fmpy's flight of
    the 3-D FMU give the planar FMU's tip trajectory."""
    common = dict(stop=5.0, inputs={"u_reel": U_REEL}, relative_tolerance=1e-12, output_interval=0.05)
    flat = fly_inputs(built["planar"], output=["x_tip", "h_tip"], **common)
    spatial = fly_inputs(built[2], output=["x_tip", "y_tip", "h_tip"], **common)
    assert np.array_equal(flat["time"], spatial["time"])
    assert np.all(spatial["y_tip"] == 0.0)
    for name in ("x_tip", "h_tip"):
        assert np.max(np.abs(spatial[name] - flat[name])) <= 1e-9, name


# ------------------------------------------------------------------ flights and captures


def reel_plan() -> np.ndarray:
    """Reel out at a steady U_REEL m/s^2 from rest, the aircraft flying straight and level
    (every aircraft input zero): the same inputs to Model Exchange, which interpolates a
    table, and Co-Simulation, which holds it over each step."""
    plan = np.zeros(2, dtype=[("time", float), ("u_reel", float), ("a_speed", float), ("turn_rate", float),
                              ("a_climb", float)])
    plan["time"], plan["u_reel"] = [0.0, FLIGHT_S], U_REEL
    return plan


STATES = table().state_names
RECORDED = [*TIP_OUTPUTS, *STATES, "captured", "m_captured"]


def fly(path, fmi_type: str, **targets) -> np.ndarray:
    """fmpy's flight of the reel plan in the cross wind, with these target parameters."""
    return simulate_fmu(str(path), fmi_type=fmi_type, stop_time=FLIGHT_S, output_interval=STEP_S,
                        start_values={"wind_cross": CROSS_WIND, **targets}, input=reel_plan(), output=RECORDED)


@pytest.fixture(scope="module")
def free_flight(built):
    """The flight without targets, and a point the tip passes off the track: its position at 1.5 s."""
    flown = fly(built[2], "CoSimulation")
    at = int(np.argmin(np.abs(flown["time"] - 1.5)))
    target = {name: float(flown[f"{name}_tip"][at]) for name in ("x", "y", "h")}
    return flown, target


def targets_at(point: dict, impulsive: bool) -> dict:
    return {"target_n": 1, "target_x[1]": point["x"], "target_y[1]": point["y"], "target_h[1]": point["h"],
            "target_m[1]": M_P, "target_impulsive[1]": impulsive}


def states_of(row) -> np.ndarray:
    return np.array([row[name] for name in STATES])


def around_capture(flown) -> tuple[np.ndarray, np.ndarray]:
    """The states just before and just after the capture (fmpy records both at an event)."""
    k = int(np.argmax(flown["captured"] >= 1))
    assert flown["time"][k] == flown["time"][k - 1]
    return states_of(flown[k - 1]), states_of(flown[k])


def test_the_free_flight_passes_a_point_off_the_track(free_flight):
    flown, target = free_flight
    assert target["y"] > 1.0 and np.all(flown["captured"] == 0)
    assert np.ptp(flown["l1"]) > 1.0  # m: the plan reels


@pytest.mark.parametrize("impulsive", [True, False])
def test_model_exchange_captures_the_target_off_the_track(built, free_flight, impulsive):
    _, target = free_flight
    flown = fly(built[2], "ModelExchange", **targets_at(target, impulsive))
    assert flown["captured"][-1] == 1 and flown["m_captured"][-1] == M_P
    before, after = around_capture(flown)
    s = Layout(N)
    if impulsive:  # the core's capture map at the state before: both angles' rates jump to it
        params = {**core.default_params(N), "wind_cross": CROSS_WIND, "m_capture": M_P}
        jump = built["core"].eval(params, *cartesian(before, [U_REEL, 0.0, 0.0, 0.0]))
        assert np.max(np.abs(after[s.omega_phi] - before[s.omega_phi])) > 1e-3
        assert np.array_equal(after[s.omega], jump["omega_captured"])
        assert np.array_equal(after[s.omega_phi], jump["omega_phi_captured"])
        rest = np.r_[0:s.omega.start, s.l1:s.nx]
        assert np.array_equal(after[rest], before[rest])
    else:  # the paper's: the mass added, the states continuous
        assert np.array_equal(after, before)


@pytest.mark.slow
@pytest.mark.parametrize("impulsive", [True, False])
def test_co_simulation_captures_the_target_off_the_track_as_model_exchange(built, free_flight, impulsive):
    """The embedded solver steps through the capture: after it, the flight is Model Exchange's
    (with the jump of the rates, for an impulsive one), to the two solvers' tolerance."""
    _, target = free_flight
    co = fly(built[2], "CoSimulation", **targets_at(target, impulsive))
    me = fly(built[2], "ModelExchange", **targets_at(target, impulsive))
    assert co["captured"][-1] == 1 and co["m_captured"][-1] == M_P
    before, after = around_capture(me)
    jump = np.max(np.abs(after[Layout(N).omega_phi] - before[Layout(N).omega_phi]))
    assert jump > 1e-3 if impulsive else jump == 0.0
    later = co["time"] > me["time"][me["captured"] >= 1][0]
    for name in STATES:
        assert np.max(np.abs(co[name][later] - np.interp(co["time"][later], me["time"], me[name]))) < 1e-6, name


SMALL_STACK = 256 * 1024  # bytes: less than half the equations' working values at 64 links' capacity


@pytest.mark.slow
def test_a_thread_with_a_small_stack_initializes_evaluates_and_steps_the_fmu(built, free_flight):
    """Co-simulation masters run FMUs on threads of their own, whose stacks may be small: none
    of the model's large working values are on the stack (a process of its own, so that an
    overflow fails this test alone)."""
    _, target = free_flight
    code = textwrap.dedent(f"""
        import threading
        import numpy as np
        from fmpy import simulate_fmu
        from towcable.model.cable3d_fmu import Cable3dFMU

        def run():
            with Cable3dFMU({str(built[2])!r}, {{"wind_cross": {CROSS_WIND}}}) as fmu:  # the equilibrium solve
                fmu.jacobian(fmu.x0, np.zeros(4))
            flown = simulate_fmu({str(built[2])!r}, fmi_type="CoSimulation", stop_time={FLIGHT_S},
                                 output_interval={STEP_S}, start_values={{"wind_cross": {CROSS_WIND},
                                 "u_reel": {U_REEL}, **{targets_at(target, True)!r}}}, output=["captured"])
            print("captured", flown["captured"][-1])

        threading.stack_size({SMALL_STACK})
        worker = threading.Thread(target=run)
        worker.start()
        worker.join()
    """)
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.splitlines()[-1] == "captured 1"


# ------------------------------------------------------------------ the command


@pytest.mark.parametrize("version", VERSIONS)
def test_build_fmu_dims_3_writes_the_3d_fmu(built, tmp_path, capsys, version):
    out = tmp_path / f"cable3d_fmi{version}.fmu"
    assert main(["build-fmu", "--dims", "3", "--links", str(N), "--fmi", str(version), "--out", str(out)]) == 0
    assert f"3-D FMI {version}.0 FMU for {N} links" in capsys.readouterr().out
    assert read_model_description(str(out)).modelExchange.modelIdentifier == f"TowCable3D_n{N}"
    with Cable3dFMU(out, {"wind_cross": CROSS_WIND}) as fmu:
        assert fmu.n == N and fmu.state_names == table().state_names
        assert fmu.tip(fmu.x0, np.zeros(4))["y_tip"] > 1.0


# ------------------------------------------------------------------ OSP's libcosim


@pytest.mark.slow
def test_libcosim_flies_the_3d_fmu_as_fmpy_does(built):
    """Reeling out in a cross wind while the aircraft turns left off the track: libcosim's and
    fmpy's masters step the same embedded solver over the same steps."""
    pytest.importorskip("libcosimpy", reason="OSP's libcosim ships wheels for Linux x86-64 only")
    inputs = {"u_reel": U_REEL, "turn_rate": 0.05}
    rows = libcosim_flight(built[2], {"wind_cross": CROSS_WIND}, inputs, FLIGHT_S, STEP_S, TIP_OUTPUTS)
    ref = simulate_fmu(str(built[2]), fmi_type="CoSimulation", stop_time=FLIGHT_S, output_interval=STEP_S,
                       start_values={"wind_cross": CROSS_WIND, **inputs}, output=list(TIP_OUTPUTS))
    assert np.ptp(rows[:, 2]) > 0.1  # m: the tip follows the tow point across the track
    for i, name in enumerate(TIP_OUTPUTS):
        assert np.max(np.abs(rows[:, 1 + i] - np.interp(rows[:, 0], ref["time"], ref[name]))) < 1e-9, name
