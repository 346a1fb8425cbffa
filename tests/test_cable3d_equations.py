"""The three-dimensional rigid-link cable core (model/cable3d), compiled on its own and
called by ctypes (cable3d_core): against the planar model in the vertical plane, the
paper's towed equilibrium, conservation of energy, an independent static force balance
in a cross wind, central differences, and the laws of an impulsive capture."""

import numpy as np
import pytest

import cable3d_core as core
from cable3d_core import Layout
from cable_states import WIND, random_state
from towcable.problem import scenario

M_P = 50.0  # kg, the paper's payload
PAPER_SPEED = 45.0  # m/s, the paper's tow speed


@pytest.fixture(scope="session")
def cable3d(native_cores):
    return native_cores[0]


@pytest.fixture(scope="session")
def planar(native_cores):
    return native_cores[1]


def with_wind(params: dict) -> dict:
    """The parameters with cable_states.WIND's along-track profiles (constant, pulse, table)."""
    p = dict(params, **{k: WIND[k] for k in ("wind_speed", "wind_pulse_A", "wind_pulse_x0", "wind_pulse_x1",
                                             "wind_table_n")})
    m = WIND["wind_table_n"]
    p["wind_table_x"] = np.array([WIND[f"wind_table_x[{i}]"] for i in range(1, m + 1)])
    p["wind_table_v"] = np.array([WIND[f"wind_table_v[{i}]"] for i in range(1, m + 1)])
    return p


def with_3d_wind(params: dict) -> dict:
    """WIND's along-track profiles plus a cross-track and a vertical wind, constant and tabulated."""
    return dict(with_wind(params), wind_cross=2.5, wind_vertical=-0.7,
                wind_table_cross=np.array([1.0, -3.0, 0.5]), wind_table_vertical=np.array([-0.4, 0.8, 0.2]))


def planar_state(rng, n: int) -> np.ndarray:
    """A random planar state (cable_states.random_state) about the table's start values."""
    x0 = np.zeros(2 * n + 6)
    x0[1], x0[2], x0[4 + 2 * n] = 550.0, 45.0, 100.0
    return random_state(rng, n, x0)


def state_3d(rng, n: int) -> np.ndarray:
    """A random state out of the vertical plane: angles both ways, rates, reeling, the tow
    point moving in space."""
    x2 = planar_state(rng, n)
    x, _ = core.planar_to_3d(x2, np.zeros(3), n, y_a=rng.uniform(-100, 100))
    s = Layout(n)
    x[4] = rng.uniform(-5, 5)  # vy_a
    x[s.phi] = rng.uniform(-0.6, 0.6, n)
    x[s.omega_phi] = rng.uniform(-0.2, 0.2, n)
    return x


def relative_error(got, want) -> float:
    got, want = np.atleast_1d(got), np.atleast_1d(want)
    return float(np.max(np.abs(got - want)) / max(np.max(np.abs(want)), 1e-300))


# ------------------------------------------------------------------ the planar model in the plane


@pytest.mark.parametrize("n", [1, 2, 6])
def test_in_the_vertical_plane_the_3d_model_is_the_planar_model(cable3d, planar, n):
    params = dict(with_wind(core.default_params(n)), m_capture=M_P)
    s = Layout(n)
    rng = np.random.default_rng(100 + n)
    for _ in range(5):
        x2 = planar_state(rng, n)
        u2 = rng.uniform(-2, 2, 3)
        x, u = core.planar_to_3d(x2, u2, n, y_a=rng.uniform(-100, 100))
        want, got = planar.eval(params, x2, u2), cable3d.eval(params, x, u)
        xdot = got["xdot"]
        assert np.all(xdot[s.omega_phi] == 0.0)  # phi'' exactly 0
        assert np.all(xdot[[1, 4]] == 0.0) and np.all(xdot[s.phi] == 0.0)
        planar_xdot = np.concatenate([xdot[[0, 2, 3, 5]], xdot[s.theta], xdot[s.omega], xdot[[s.l1, s.l1_dot]]])
        assert relative_error(planar_xdot, want["xdot"]) <= 1e-9
        assert relative_error(xdot[s.omega], want["xdot"][4 + n:4 + 2 * n]) <= 1e-9
        for name in ["x_tip", "h_tip", "vx_tip", "vh_tip", "x", "h", "tension", "tension_link", "deflection_max",
                     "alpha", "omega_captured", "impulse_link", "capture_energy_loss"]:
            assert relative_error(got[name], want[name]) <= 1e-9, name
        # the winch's and the tow point's impulses are small differences of the payload's momentum
        momentum = M_P * np.hypot(want["vx_tip"], want["vh_tip"])
        for name in ["impulse_winch", "impulse_tow_x", "impulse_tow_h"]:
            assert abs(got[name] - want[name]) <= 1e-9 * momentum, name
        assert np.all(got["y"] == x[1]) and got["y_tip"] == x[1] and got["vy_tip"] == 0.0
        assert np.all(got["omega_phi_captured"] == 0.0) and got["impulse_tow_y"] == 0.0


# ------------------------------------------------------------------ equilibria


def paper_params_and_state(n: int = 6) -> tuple[dict, np.ndarray]:
    """The paper's case (towcable's scenario paper.toml) as the 3-D core's parameters and state."""
    sc = scenario.load_scenario()
    params = core.default_params(n)
    params.update({k: v for k, v in sc.fmu_parameters().items() if k in core.PARAMETERS})
    start = sc.fmu_start()
    s = Layout(n)
    x = np.zeros(s.nx)
    x[0], x[2], x[3], x[5] = start["x_a"], start["h_a"], start["vx_a"], start["vh_a"]
    x[s.l1], x[s.l1_dot] = start["l1"], start["l1_dot"]
    return params, x


def test_paper_towed_equilibrium_trails_405_60_m_behind_and_122_29_m_above_the_pickup(cable3d):
    """The paper's check, as the planar model's (test_equilibrium.py): the tip 405.60 m
    behind the tow point and 122.29 m above the first pickup's altitude; no cross wind keeps
    the cable in the vertical plane."""
    n = 6
    params, x = paper_params_and_state(n)
    s = Layout(n)
    x, _, residual = cable3d.equilibrium(params, x, np.zeros(4))
    y = cable3d.eval(params, x, np.zeros(4))
    assert residual < 1e-9
    assert x[0] - y["x_tip"] == pytest.approx(405.60, abs=0.05)
    assert y["h_tip"] - scenario.load_scenario().pickup[0].h == pytest.approx(122.29, abs=0.05)
    assert np.all(x[s.phi] == 0.0) and np.all(y["y"] == 0.0)


def test_cross_wind_equilibrium_matches_an_independent_static_force_balance(cable3d):
    """5 m/s along +y at the paper's tow speed blows the cable toward +y (phi > 0); the mass
    positions agree with the force balance of the masses below each link, solved from the tip up."""
    n = 6
    params, x = paper_params_and_state(n)
    params["wind_cross"] = 5.0
    s = Layout(n)
    x, _, residual = cable3d.equilibrium(params, x, np.zeros(4))
    y = cable3d.eval(params, x, np.zeros(4))
    assert residual < 1e-9
    got = np.column_stack([y["x"], y["y"], y["h"]]) - x[0:3]
    want = core.static_towed_cable(params, x[s.l1], air_velocity=[PAPER_SPEED, -5.0, 0.0])
    assert np.max(np.abs(got - want)) <= 1e-6
    assert np.all(x[s.phi] > 0.01) and np.all(got[:, 1] > 0.0)


# ------------------------------------------------------------------ energy


def rk4(f, x, dt: float, steps: int):
    """Classical Runge-Kutta, every state kept."""
    out = [x]
    for _ in range(steps):
        k1 = f(x)
        k2 = f(x + 0.5 * dt * k1)
        k3 = f(x + 0.5 * dt * k2)
        k4 = f(x + dt * k3)
        x = x + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        out.append(x)
    return np.array(out)


def test_energy_is_conserved_in_a_vacuum_swing_out_of_the_plane(cable3d):
    """rho_air = 0, no reeling, the tow point at constant velocity: kinetic plus potential
    energy in the tow point's frame (cable3d_core.energy, independent of the C code) stays
    constant to 1e-8 of the kinetic energy that swings in and out of it."""
    n = 3
    params = dict(core.default_params(n), rho_air=0.0)
    s = Layout(n)
    x = np.zeros(s.nx)
    x[2], x[3], x[s.l1] = 550.0, 45.0, 80.0
    x[s.theta] = [0.3, -0.2, 0.25]
    x[s.phi] = [0.2, -0.3, 0.1]
    x[s.omega] = [0.05, 0.0, -0.1]
    x[s.omega_phi] = [-0.1, 0.15, 0.05]
    u = np.zeros(4)
    path = rk4(lambda z: cable3d.eval(params, z, u)["xdot"], x, dt=1e-3, steps=4000)  # 4 s
    energies = np.array([core.energy(params, z) for z in path])
    kinetic = [core.energy(dict(params, g=0.0), z) for z in path]
    assert np.ptp(path[:, s.phi]) > 0.1  # it swung out of the plane
    assert np.max(np.abs(energies - energies[0])) <= 1e-8 * np.max(kinetic)


# ------------------------------------------------------------------ derivatives


def test_directional_derivatives_match_central_differences_out_of_the_plane(cable3d):
    """Against the five-point central difference along (dx, du): the capture impulses are small
    differences of momenta thousands of times larger, whose round-off a two-point difference
    at a step small enough for its truncation error would amplify past the tolerance."""
    n = 4
    params = dict(with_3d_wind(core.default_params(n)), m_capture=M_P)
    rng = np.random.default_rng(7)
    nominal = np.concatenate([[100, 100, 100, 10, 10, 10], np.full(2 * n, 0.1), np.full(2 * n, 0.01), [10, 1]])
    for _ in range(3):
        x, u = state_3d(rng, n), rng.uniform(-2, 2, 4)
        dx, du = nominal * rng.uniform(-1, 1, len(nominal)), rng.uniform(-1, 1, 4)
        status, _, dy = cable3d.eval_raw(params, x, u, dx, du)
        assert status == 0
        h = 1e-3

        def along(t):
            return cable3d.eval_raw(params, x + t * dx, u + t * du)[1]

        fd = (along(-2 * h) - 8 * along(-h) + 8 * along(h) - along(2 * h)) / (12 * h)
        got, want = core.unpack(dy, n), core.unpack(fd, n)
        for name in got:
            scale = max(np.max(np.abs(want[name])), 1e-6)
            assert np.max(np.abs(np.atleast_1d(got[name]) - want[name])) <= 1e-6 * scale, name


def test_multi_tangent_jacobian_passes_equal_single_tangent_evaluations_bit_for_bit(cable3d):
    n = 4
    params = dict(with_3d_wind(core.default_params(n)), m_capture=M_P)
    rng = np.random.default_rng(8)
    x, u = state_3d(rng, n), rng.uniform(-2, 2, 4)
    columns = cable3d.jacobian_columns(params, x, u)
    knowns = np.eye(len(x) + len(u))
    for k, seed in enumerate(knowns):
        status, _, dy = cable3d.eval_raw(params, x, u, seed[:len(x)], seed[len(x):])
        assert status == 0
        assert np.array_equal(columns[k], dy), f"known {k}"


def test_mass_matrix_is_the_kinetic_energy_metric_of_the_rates_and_positive_definite(cable3d):
    """M q' . q' / 2 is the kinetic energy of the masses relative to the tow point without
    reeling: M = J^T diag(m) J, J the mass velocities by the rates (cable3d_core.kinematics)."""
    n = 4
    params = core.default_params(n)
    s = Layout(n)
    rng = np.random.default_rng(9)
    for _ in range(3):
        x = state_3d(rng, n)
        M = cable3d.mass_matrix(params, x, np.zeros(4))
        still = x.copy()
        still[3:6], still[s.l1_dot] = 0.0, 0.0
        m = core.lumped_masses(params, core.link_lengths(params, x[s.l1]))
        J = np.stack([core.kinematics(params, still, rates=unit)[1][1:] for unit in np.eye(2 * n)], axis=-1)
        want = np.einsum("i,iar,ias->rs", m, J, J)
        assert np.max(np.abs(M - want)) <= 1e-12 * np.max(np.abs(want))
        assert np.array_equal(M, M.T) and np.min(np.linalg.eigvalsh(M)) > 0.0


# ------------------------------------------------------------------ impulsive capture


def capture_momenta(params, x, rates, payload_mass):
    """The generalised momenta of the rates (theta', phi'), the payload joined to the tip:
    sum_{i>=k} m_i v_i . (-L_k d_a e_k), payload at the tip's velocity."""
    n = int(params["n"])
    s = Layout(n)
    L = core.link_lengths(params, x[s.l1])
    m = core.lumped_masses(params, L)
    m[-1] += payload_mass
    _, et, ep = core.directions(x[s.theta], x[s.phi])
    _, v = core.kinematics(params, x, rates)
    outboard = np.cumsum((m[:, None] * v[1:])[::-1], axis=0)[::-1]  # sum_{i>=k} m_i v_i
    return np.concatenate([-L * np.sum(outboard * et, axis=1), -L * np.sum(outboard * ep, axis=1)])


def test_capture_conserves_generalised_momentum_and_dissipates_the_kinetic_energy_of_the_jumps(cable3d):
    """A payload at rest joining the tip: the momenta conjugate to both angles are conserved
    (the payload's was 0), each link's impulse is along it, and the energy lost is that of
    the velocity jumps, payload's included (Carnot's theorem): never negative."""
    n = 4
    params = dict(with_3d_wind(core.default_params(n)), m_capture=M_P)
    s = Layout(n)
    rng = np.random.default_rng(11)
    for _ in range(4):
        x = state_3d(rng, n)
        y = cable3d.eval(params, x, np.zeros(4))
        after = np.concatenate([y["omega_captured"], y["omega_phi_captured"]])
        before_p = capture_momenta(params, x, None, 0.0)
        after_p = capture_momenta(params, x, after, M_P)
        assert np.max(np.abs(after_p - before_p)) <= 1e-10 * np.max(np.abs(before_p))
        _, v0 = core.kinematics(params, x)
        _, v1 = core.kinematics(params, x, after)
        m = core.lumped_masses(params, core.link_lengths(params, x[s.l1]))
        dv = v1[1:] - v0[1:]
        impulse = np.cumsum((m[:, None] * dv)[::-1], axis=0)[::-1] + M_P * v1[-1]  # momentum change outboard
        e, _, _ = core.directions(x[s.theta], x[s.phi])
        along = np.sum(impulse * e, axis=1)
        assert np.max(np.linalg.norm(impulse - along[:, None] * e, axis=1)) <= 1e-9 * np.max(np.abs(along))
        assert relative_error(y["impulse_link"], along) <= 1e-10
        assert relative_error([y["impulse_tow_x"], y["impulse_tow_y"], y["impulse_tow_h"]], impulse[0]) <= 1e-10
        carnot = 0.5 * np.sum(m * np.sum(dv ** 2, axis=1)) + 0.5 * M_P * np.sum(v1[-1] ** 2)
        assert y["capture_energy_loss"] == pytest.approx(carnot, rel=1e-10) and y["capture_energy_loss"] > 0.0


# ------------------------------------------------------------------ bad input


def test_non_finite_states_or_inputs_and_non_positive_l1_are_bad_input(cable3d):
    n = 2
    params = core.default_params(n)
    s = Layout(n)
    x, u = state_3d(np.random.default_rng(12), n), np.zeros(4)
    bad = []
    for k in [0, 1, 4, s.phi.start, s.omega_phi.start + 1, s.l1_dot]:
        for value in (np.nan, np.inf):
            z = x.copy()
            z[k] = value
            bad.append((z, u))
    for value in (0.0, -5.0, np.nan):
        z = x.copy()
        z[s.l1] = value
        bad.append((z, u))
    for k in range(4):
        w = u.copy()
        w[k] = np.nan
        bad.append((x, w))
    for z, w in bad:
        status, y, dy = cable3d.eval_raw(params, z, w, np.ones(len(z)), np.ones(4))
        assert status == core.BAD_INPUT
        assert not np.any(y) and not np.any(dy)  # cable3d_eval wrote nothing


def test_a_link_along_the_cross_track_axis_is_singular_or_finite_never_nan(cable3d):
    """phi = 90 degrees is the coordinates' one singularity (cable3d.h): the model refuses it
    or, where round-off leaves cos phi a tiny positive number, answers finite numbers."""
    n = 2
    params = core.default_params(n)
    s = Layout(n)
    x = state_3d(np.random.default_rng(13), n)
    x[s.phi.start] = np.pi / 2
    status, y, _ = cable3d.eval_raw(params, x, np.zeros(4))
    assert status in (0, core.SINGULAR)
    assert np.all(np.isfinite(y))


def test_parameter_problems_name_the_parameter(cable3d):
    params = core.default_params(3)
    assert cable3d.problem(params) is None
    assert cable3d.problem(dict(params, n=0)).startswith("n:")
    table = dict(params, wind_table_n=2, wind_table_x=np.array([0.0, 10.0]))
    assert cable3d.problem(table) is None
    assert cable3d.problem(dict(table, wind_table_cross=np.array([0.0, np.nan]))).startswith("wind_table_cross:")
    assert cable3d.problem(dict(params, wind_vertical=np.inf)).startswith("wind_vertical:")
