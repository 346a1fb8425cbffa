"""The C model's equations against an independent Cartesian implementation, and
conservation laws it must obey."""

import numpy as np
import pytest
from fmpy import simulate_fmu

import reference as ref
from cable_states import WIND, random_state

@pytest.mark.parametrize("n", [1, 2, 6])
def test_angular_accelerations_match_independent_mass_matrix_and_forces(cable, n):
    fmu = cable(n, WIND)
    p = ref.params(n=n, wind_speed=3.0, pulse=(-6.0, -900.0, 700.0),
                   table=(np.array([-800.0, -100.0, 400.0]), np.array([2.0, -4.0, 1.0])))
    rng = np.random.default_rng(n)
    for _ in range(5):
        x = random_state(rng, n, fmu.x0)
        u = rng.uniform(-2, 2, 3)
        M, B = ref.mass_matrix_and_forces(p, x, u)
        theta_dd = fmu.derivatives(x, u)[4 + n:4 + 2 * n]
        expected = np.linalg.solve(M, B)
        assert np.linalg.norm(theta_dd - expected) <= 1e-10 * np.linalg.norm(expected)
        assert np.linalg.norm(M @ theta_dd - B) <= 1e-10 * np.linalg.norm(B)
        tension = fmu.get(["tension"])[0]
        assert tension == pytest.approx(ref.tow_tension(p, x, u, theta_dd), rel=1e-10)


@pytest.mark.parametrize("n", [1, 2, 6])
def test_every_link_tension_matches_newton_on_the_masses_outboard(cable, n):
    fmu = cable(n, WIND)
    p = ref.params(n=n, wind_speed=3.0, pulse=(-6.0, -900.0, 700.0),
                   table=(np.array([-800.0, -100.0, 400.0]), np.array([2.0, -4.0, 1.0])))
    rng = np.random.default_rng(10 + n)
    names = [f"tension_link[{j}]" for j in range(1, n + 1)]
    for _ in range(4):
        x = random_state(rng, n, fmu.x0)
        u = rng.uniform(-2, 2, 3)
        theta_dd = fmu.derivatives(x, u)[4 + n:4 + 2 * n]
        tensions = fmu.get(names + ["tension"])
        force = ref.link_forces(p, x, u, theta_dd)
        along = np.sum(force * ref.link_directions(p, x), axis=1)
        across = force[:, 0] * ref.link_directions(p, x)[:, 1] - force[:, 1] * ref.link_directions(p, x)[:, 0]
        assert np.all(np.abs(across) <= 1e-8 * np.abs(along).max())  # a rigid massless link carries force along itself
        assert tensions[:n] == pytest.approx(along, rel=1e-10, abs=1e-9 * np.abs(along).max())
        assert tensions[n] == tensions[0]


def test_tip_and_mass_positions_match_kinematics(cable):
    fmu = cable(6)
    rng = np.random.default_rng(3)
    x = random_state(rng, 6, fmu.x0)
    out = fmu.outputs_at(x, np.zeros(3), ["x_tip", "h_tip"] + [f"x[{j}]" for j in range(1, 7)])
    r = ref.positions(ref.params(), x[0], x[1], x[4:10], x[16])
    assert out[:2] == pytest.approx(r[-1], abs=1e-9)
    assert out[2:] == pytest.approx(r[1:, 0], abs=1e-9)


def test_energy_is_conserved_in_vacuum(fmu_path):
    n = 6
    p = ref.params(n=n, rho_air=0.0)
    start = {"theta[1]": 0.3, "theta[2]": 0.2, "theta[3]": -0.1, "theta[4]": 0.25, "theta[5]": -0.2, "theta[6]": 0.1,
             "omega[1]": 0.05, "omega[3]": -0.1, "omega[6]": 0.08, "l1": 80.0}
    result = simulate_fmu(str(fmu_path(n)), fmi_type="ModelExchange", solver="CVode",
                          start_values={"rho_air": 0.0, "start_at_equilibrium": False, **start},
                          stop_time=60.0, relative_tolerance=1e-11, output_interval=0.1,
                          output=[f"theta[{j}]" for j in range(1, n + 1)] + [f"omega[{j}]" for j in range(1, n + 1)])
    x = np.zeros(2 * n + 6)
    x[1], x[2], x[4 + 2 * n] = 550.0, 45.0, 80.0
    energies = []
    for row in result:
        x[4:4 + n] = [row[f"theta[{j}]"] for j in range(1, n + 1)]
        x[4 + n:4 + 2 * n] = [row[f"omega[{j}]"] for j in range(1, n + 1)]
        energies.append(ref.energy(p, x))
    energies = np.array(energies)
    swing = np.ptp([row["theta[1]"] for row in result])
    assert swing > 0.1  # it did move
    assert np.max(np.abs(energies - energies[0])) <= 1e-6 * abs(energies[0])


def test_single_link_swings_with_pendulum_period(fmu_path):
    l1, g = 50.0, 9.81
    result = simulate_fmu(str(fmu_path(1)), fmi_type="ModelExchange", solver="CVode",
                          start_values={"rho_air": 0.0, "start_at_equilibrium": False, "theta[1]": 0.01, "l1": l1},
                          stop_time=60.0, relative_tolerance=1e-11, output_interval=0.01, output=["theta[1]"])
    t, th = result["time"], result["theta[1]"]
    down = np.flatnonzero((th[:-1] > 0) & (th[1:] <= 0))
    crossings = t[down] + (t[down + 1] - t[down]) * th[down] / (th[down] - th[down + 1])
    period = np.mean(np.diff(crossings))
    assert period == pytest.approx(2 * np.pi * np.sqrt(l1 / g), rel=1e-4)
