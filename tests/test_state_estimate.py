"""The state estimate: the truth cable's positions and velocities mapped onto the planner's
links by chords. Where the truth is the planner's own discretisation, or lies on the
planner's chain at finer material points, the map gives the planner's state back, in the
plane and in space; the flight's estimator adds its measurement noise, reproducibly by its
seed."""

import numpy as np
import pytest

import towcable
from towcable.flight.estimate import StateEstimator, planner_state
from towcable.flight.guidance_options import GuidanceOptions
from towcable.fmu_build import build_cable3d_fmu
from towcable.model.cable3d_fmu import Cable3dFMU

N, L = 6, 100.0


def _masses(fmu, x: np.ndarray, axes: str) -> dict:
    """The rigid cable's masses at x: positions from the FMU, velocities by central
    differences along its motion."""
    u = np.zeros(fmu.nu)
    names = [f"{c}[{j}]" for c in axes for j in range(1, N + 1)]
    f, eps = fmu.derivatives(x, u), 1e-6
    r = fmu.outputs_at(x, u, names)
    v = (fmu.outputs_at(x + eps * f, u, names) - fmu.outputs_at(x - eps * f, u, names)) / (2 * eps)
    return {**dict(zip(names, r)), **{f"v{name}": value for name, value in zip(names, v)}}


def rigid_truth(fmu, x: np.ndarray) -> dict:
    """The rigid cable at x as a truth of point masses."""
    truth = {name: value for name, value in zip(fmu.state_names, x) if not name.startswith(("theta", "omega"))}
    return {**truth, **_masses(fmu, x, "xh")}


def finer(coarse: dict, axes: str) -> tuple[int, float, dict]:
    """A truth of 20 links of 25 m lying on a coarse one's chain of five 100 m links (as
    rigid_truth gives it): its links, their length and its states."""
    links, l_fine = 21, (N - 1) * L / 20
    s_coarse = np.concatenate([[0.0], coarse["l1"] + L * np.arange(N)])
    s_fine = coarse["l1"] + l_fine * np.arange(links)
    components = [*axes, *(f"v{c}" for c in axes)]
    fine = {name: coarse[name] for name in (*(f"{c}_a" for c in components), "l1", "l1_dot")}
    for c in components:
        along = np.concatenate([[coarse[f"{c}_a"]], [coarse[f"{c}[{j}]"] for j in range(1, N + 1)]])
        fine.update({f"{c}[{k + 1}]": v for k, v in enumerate(np.interp(s_fine, s_coarse, along))})
    return links, l_fine, fine


@pytest.fixture
def swinging(cable):
    """A reeling, swinging cable state away from the equilibrium."""
    fmu = cable(N)
    x = fmu.x0.copy()
    names = fmu.state_names
    rng = np.random.default_rng(3)
    for j in range(1, N + 1):
        x[names.index(f"theta[{j}]")] += rng.uniform(-0.2, 0.2)
        x[names.index(f"omega[{j}]")] = rng.uniform(-0.05, 0.05)
    x[names.index("l1_dot")] = 1.5
    return fmu, x


def rigid_truth_3d(fmu, x: np.ndarray) -> dict:
    """The rigid 3-D cable at x as a truth of point masses, the tow point's velocity from
    its ground speed, track and climb rate."""
    state = dict(zip(fmu.state_names, x))
    truth = {name: state[name] for name in ("x_a", "y_a", "h_a", "vh_a", "l1", "l1_dot")}
    truth.update(vx_a=state["V_a"] * np.cos(state["psi_a"]), vy_a=state["V_a"] * np.sin(state["psi_a"]))
    return {**truth, **_masses(fmu, x, "xyh")}


@pytest.fixture(scope="module")
def swinging_in_space():
    """A reeling 3-D cable swinging both ways, out of the vertical plane, the aircraft turned."""
    with Cable3dFMU(build_cable3d_fmu(N), {"wind_cross": 4.0}) as fmu:
        x = fmu.x0.copy()
        names = fmu.state_names
        rng = np.random.default_rng(5)
        for j in range(1, N + 1):
            x[names.index(f"theta[{j}]")] += rng.uniform(-0.2, 0.2)
            x[names.index(f"phi[{j}]")] += rng.uniform(-0.3, 0.3)
            x[names.index(f"omega[{j}]")] = rng.uniform(-0.05, 0.05)
            x[names.index(f"omega_phi[{j}]")] = rng.uniform(-0.05, 0.05)
        x[names.index("l1_dot")], x[names.index("psi_a")], x[names.index("vh_a")] = 1.5, 0.4, -1.0
        yield fmu, x


@pytest.fixture(params=["plane", "space"])
def cable_and_truth(request):
    """A swinging cable state in the plane or in space, and the truth of point masses it is."""
    if request.param == "plane":
        fmu, x = request.getfixturevalue("swinging")
        return fmu, x, rigid_truth(fmu, x), "xh"
    fmu, x = request.getfixturevalue("swinging_in_space")
    return fmu, x, rigid_truth_3d(fmu, x), "xyh"


def test_the_estimate_of_a_truth_that_is_the_planners_discretisation_is_exact(cable_and_truth):
    fmu, x, truth, _ = cable_and_truth
    assert planner_state(truth, N, L, N, L, fmu.state_names) == pytest.approx(x, rel=1e-7, abs=1e-8)


def test_a_finer_truth_lying_on_the_planners_chain_maps_back_to_its_state(cable_and_truth):
    fmu, x, truth, axes = cable_and_truth
    links, l_fine, fine = finer(truth, axes)
    assert planner_state(fine, links, l_fine, N, L, fmu.state_names) == pytest.approx(x, rel=1e-7, abs=1e-8)


def test_a_planner_cable_longer_than_the_truth_is_refused(swinging):
    fmu, x = swinging
    with pytest.raises(ValueError, match="longer than the truth"):
        planner_state(rigid_truth(fmu, x), N, L, N, L + 1.0, fmu.state_names)


def test_the_flight_s_estimator_is_the_map_without_noise_and_its_seed_s_noise_with_it(swinging):
    fmu, x = swinging
    truth = rigid_truth(fmu, x)
    names, values = list(truth), np.array(list(truth.values()))
    measured = values.copy()
    s = towcable.load_scenario("paper")  # its 6 links of 100 m: the truth's

    def estimator(**noise) -> StateEstimator:
        return StateEstimator(s, GuidanceOptions(truth_links=N, **noise), names, fmu.state_names)
    assert estimator().estimate(values) == pytest.approx(x, rel=1e-7, abs=1e-8)
    noisy = [estimator(noise_m=0.5, noise_mps=0.1, noise_seed=seed).estimate(values) for seed in (1, 1, 2)]
    assert np.array_equal(noisy[0], noisy[1]) and not np.array_equal(noisy[0], noisy[2])
    assert not np.allclose(noisy[0], x, atol=1e-4)
    assert np.array_equal(values, measured)  # the truth measured is left as it is
