"""The three-dimensional elastic cable core (model/elastic3d), compiled on its own and called
by ctypes (elastic3d_core): in the vertical plane it is the planar elastic model to the
bit; its energy changes by the external power less the dampers'; its towed equilibrium in
a cross-wind is the rigid 3-D model's as the cable stiffens; its directional derivatives
are the finite differences'; bad states and fields are refused."""

import math

import numpy as np
import pytest

import cable3d_core
import elastic3d_core as core
from elastic3d_core import Layout3


@pytest.fixture(scope="module")
def cores(native_cores):
    return core.cores(*native_cores)


def _params(n: int, **extra) -> dict:
    """The 3-D table's defaults for n links, the reel's link 120 m, and extra keys."""
    return {**cable3d_core.default_params(n), "l": 120.0, **extra}


def _winds(rng: np.random.Generator, cross: bool) -> dict:
    """An along-track wind with its pulse, table, shear and a field; with `cross` also
    cross-track and vertical parts, constant, tabulated and in the field."""
    x = np.array([-200.0, 100.0, 300.0, 650.0, 900.0])
    table = {"wind_speed": rng.uniform(-5, 5), "wind_pulse_A": rng.uniform(-8, 8), "wind_pulse_x0": 150.0,
             "wind_pulse_x1": 450.0, "wind_table_n": 5, "wind_table_x": x, "wind_table_v": rng.uniform(-3, 3, 5),
             "shear_law": 1, "shear_u_ref": rng.uniform(-4, 4), "shear_h_ref": 100.0,
             "field_x": np.sort(rng.uniform(-300, 1200, 12)), "field_u": rng.uniform(-3, 3, 12),
             "field_w": rng.uniform(-1, 1, 12)}
    if cross:
        table.update({"wind_cross": rng.uniform(-6, 6), "wind_vertical": rng.uniform(-1, 1),
                      "wind_table_cross": rng.uniform(-3, 3, 5), "wind_table_vertical": rng.uniform(-1, 1, 5),
                      "field_v": rng.uniform(-3, 3, 12)})
    return table


def _planar_state(rng: np.random.Generator, n: int, l: float) -> tuple[np.ndarray, np.ndarray]:
    """A planar elastic state: the cable trailing back, each link a little stretched or slack,
    the masses moving near the tow point's speed, reeling; and an input."""
    theta = rng.uniform(0.6, 1.3, n)
    lengths = np.array([rng.uniform(60, 140)] + [l] * (n - 1)) * rng.uniform(0.999, 1.002, n)
    tow = np.array([rng.uniform(-100, 400), 550.0])
    r = tow - np.cumsum(lengths[:, None] * np.column_stack([np.sin(theta), np.cos(theta)]), axis=0)
    v = np.array([45.0, 0.0]) + rng.normal(0, 2.0, (n, 2))
    x = np.concatenate([tow, [45.0 + rng.normal(), rng.normal()], r[:, 0], r[:, 1], v[:, 0], v[:, 1],
                        [lengths[0] / rng.uniform(0.999, 1.002), rng.uniform(-4, 4)]])
    return x, rng.uniform(-3, 3, 3)


def _to_planar(x3: np.ndarray, n: int) -> np.ndarray:
    """A 3-D state vector's planar components (the y blocks dropped), in the planar layout."""
    s = Layout3(n)
    return np.concatenate([x3[[0, 2, 3, 5]], *(x3[s.block(k)] for k in (0, 2, 3, 5)), x3[s.l1:s.l1 + 2]])


@pytest.mark.parametrize("n", [1, 2, 6])
def test_in_the_vertical_plane_the_3d_elastic_line_is_the_planar_one_to_the_bit(cores, n):
    space, planar = cores
    rng = np.random.default_rng(n)
    s = Layout3(n)
    for _ in range(5):
        params = _params(n, **_winds(rng, cross=False))
        x2, u2 = _planar_state(rng, n, params["l"])
        dx2, du2 = rng.normal(size=x2.size), rng.normal(size=3)
        y2, dy2 = planar.eval(params, x2, u2, dx2, du2)
        x3, u3 = core.planar_to_3d(x2, u2, n)
        dx3, du3 = core.planar_to_3d(dx2, du2, n)
        status, y3, dy3 = space.eval_raw(params, x3, u3, dx3, du3)
        assert status == 0
        for planar_out, space_out in ((y2, y3), (dy2, dy3)):
            out = core.unpack(space_out, n)
            assert np.array_equal(_to_planar(out["xdot"], n), planar_out[:4 * n + 6])
            assert not np.any(out["xdot"][[1, 4]]) and not np.any(out["xdot"][s.block(1)])
            assert not np.any(out["xdot"][s.block(4)])
            assert [out["energy"], out["power_external"], out["power_damping"]] == list(planar_out[4 * n + 6:])


def _space_state(rng: np.random.Generator, n: int, l: float) -> tuple[np.ndarray, np.ndarray]:
    """A 3-D elastic state: a planar one swung out of the plane, the masses moving across."""
    x2, u2 = _planar_state(rng, n, l)
    x, u = core.planar_to_3d(x2, u2, n)
    s = Layout3(n)
    x[s.block(1)] = np.cumsum(rng.normal(0, 15.0, n))
    x[s.block(4)] = rng.normal(0, 3.0, n)
    x[4] = rng.normal()
    u[2] = rng.uniform(-2, 2)
    return x, u


@pytest.mark.parametrize("n", [1, 3, 8])
def test_the_energy_changes_by_the_external_power_less_the_dampers(cores, n):
    """dE/dt along the motion (the reel at a fixed length: the lumped masses constant)
    against the model's power_external - power_damping."""
    space, _ = cores
    rng = np.random.default_rng(10 + n)
    s = Layout3(n)
    for _ in range(5):
        params = _params(n, **_winds(rng, cross=True))
        x, u = _space_state(rng, n, params["l"])
        x[s.l1 + 1], u[0] = 0.0, 0.0
        xdot = core.unpack(space.eval_raw(params, x, u)[1], n)["xdot"]
        status, y, dy = space.eval_raw(params, x, u, xdot, np.zeros(4))
        out, rate = core.unpack(y, n), core.unpack(dy, n)
        balance = out["power_external"] - out["power_damping"]
        scale = abs(out["power_external"]) + abs(out["power_damping"])
        assert status == 0 and abs(rate["energy"] - balance) <= 1e-10 * scale


def _rigid_start(n: int, l1: float = 100.0) -> np.ndarray:
    x = np.zeros(4 * n + 8)
    x[[2, 3]] = 550.0, 45.0
    x[6:6 + n] = 1.0
    x[6 + 4 * n] = l1
    return x


def test_the_towed_equilibrium_in_a_cross_wind_is_the_rigid_one_as_the_cable_stiffens(cores):
    """A 5 m/s cross-wind on the paper's cable: the stiff line's masses sit where the rigid
    3-D model's equilibrium puts them; the real steel line's stretch by T L / EA."""
    space, _ = cores
    n = 6
    params = _params(n, l=100.0, wind_cross=5.0)
    rigid, _, residual = space.rigid.equilibrium(params, _rigid_start(n), np.zeros(4))
    assert residual < 1e-8
    lengths = np.array([100.0] + [100.0] * (n - 1))
    start = core.from_rigid(_rigid_start(n), n, lengths)
    s = Layout3(n)
    rigid_masses = core.from_rigid(rigid, n, lengths)
    stiff = {**params, "EA": 1e10}
    stiff_x, _, stiff_residual = space.equilibrium(stiff, start, np.zeros(4))
    stretched = np.sum(space.eval(stiff, stiff_x, np.zeros(4))["stretch"])
    assert stiff_residual < 1e-6 and 0 < stretched < 2e-4
    for k in range(3):
        assert np.max(np.abs(stiff_x[s.block(k)] - rigid_masses[s.block(k)])) < 2 * stretched
    steel, _, steel_residual = space.equilibrium(params, start, np.zeros(4))
    out = space.eval(params, steel, np.zeros(4))
    assert steel_residual < 1e-6 and out["y_tip"] > 40.0
    assert np.allclose(out["stretch"], out["tension_link"] * lengths / core.ELASTIC_DEFAULTS["EA"], rtol=1e-6)


def test_directional_derivatives_are_the_central_differences(cores):
    space, _ = cores
    n = 4
    rng = np.random.default_rng(7)
    params = _params(n, **_winds(rng, cross=True))
    x, u = _space_state(rng, n, params["l"])
    for _ in range(4):
        dx, du = rng.normal(size=x.size), rng.normal(size=4)
        _, _, exact = space.eval_raw(params, x, u, dx, du)
        h = 1e-6
        ahead = space.eval_raw(params, x + h * dx, u + h * du)[1]
        behind = space.eval_raw(params, x - h * dx, u - h * du)[1]
        numeric = (ahead - behind) / (2 * h)
        assert np.max(np.abs(exact - numeric)) <= 1e-6 * np.max(np.abs(numeric)) + 1e-6


def test_a_non_finite_state_or_two_masses_at_one_point_are_refused_and_a_field_out_of_order_named(cores):
    space, _ = cores
    n = 3
    params = _params(n)
    x, u = _space_state(np.random.default_rng(3), n, params["l"])
    bad = x.copy()
    bad[7] = math.nan
    assert space.eval_raw(params, bad, u)[0] == core.BAD_INPUT
    s = Layout3(n)
    same = x.copy()
    for k in range(3):
        same[s.block(k).start + 1] = same[s.block(k).start]
    assert space.eval_raw(params, same, u)[0] == core.SINGULAR
    disordered = {**params, "field_x": [0.0, 10.0, 5.0], "field_u": [1.0, 1.0, 1.0]}
    assert "field_x" in space.problem(disordered)
    assert space.problem(params) is None
