"""The compiled shooting kernel against the Python path: the same defects, path
constraints and Jacobian to round-off, on the cable FMU and on the same FMU built
without directional derivatives (central differences through the same FMU calls)."""


import numpy as np
import pytest

import towcable
import towcable.fmi
from towcable.fmu_build import build_fmu
from towcable.model.cable_fmu import CableFMU
from towcable.fmi.compiled import built
from towcable.optimizer.compiled_interval import SOURCES, CompiledInterval
from towcable.optimizer.ocp_solver import initial_steps
from towcable.optimizer.transcription import Transcription
from towcable.problem.pickup import discretisation, pickup_ocp



def transcription(backend: str, differences: bool = False) -> Transcription:
    s = towcable.load_scenario("paper", {"terrain.height": 40.0, "solver.intervals_per_phase": 4,
                                         "solver.workers": 1, "solver.backend": backend})
    fmu = CableFMU(build_fmu(6, directional_derivatives=not differences), s.fmu_parameters(), s.fmu_start())
    assert fmu.provides_directional_derivatives is not differences
    ocp, disc = pickup_ocp(s, fmu), discretisation(s)
    return Transcription(ocp, disc, initial_steps(ocp, disc))


def evaluated(tr: Transcription, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    g, jac = tr.constraints(z).copy(), tr.jacobian(z).copy()
    tr.close()
    tr.ocp.model.close()
    return g, jac


def perturbed_guess(tr: Transcription) -> np.ndarray:
    z = tr.guess()
    rng = np.random.default_rng(3)
    controls = tr.layout.control_block
    z[controls] = rng.uniform(-1.0, 1.0, controls.stop - controls.start)
    z[tr.layout.states:controls.start] *= 1.0 + 1e-3 * rng.standard_normal(controls.start - tr.layout.states)
    return z


@pytest.mark.parametrize("differences", [False, pytest.param(True, marks=pytest.mark.slow)])
def test_compiled_and_python_paths_give_the_same_nlp(differences):
    python = transcription("python", differences)
    compiled = transcription("compiled", differences)
    assert isinstance(compiled.interval, CompiledInterval) and not isinstance(python.interval, CompiledInterval)
    z = perturbed_guess(python)
    g_py, jac_py = evaluated(python, z)
    g_c, jac_c = evaluated(compiled, z)
    assert np.all(np.isfinite(g_c))
    assert np.max(np.abs(g_c - g_py)) <= 1e-9 * max(1.0, np.max(np.abs(g_py)))
    assert np.max(np.abs(jac_c - jac_py)) <= 1e-9 * np.max(np.abs(jac_py))


def test_differences_approximate_the_exact_jacobian():
    z = perturbed_guess(transcription("compiled"))
    _, exact = evaluated(transcription("compiled"), z)
    _, approx = evaluated(transcription("compiled", differences=True), z)
    assert np.max(np.abs(approx - exact)) <= 1e-5 * np.max(np.abs(exact))


def test_compiled_kernel_reports_a_point_outside_the_domain(fmu_path):
    with CableFMU(fmu_path(2)) as fmu:
        interval = CompiledInterval(fmu, ("u_reel",), [], 2)
        x = fmu.x0.copy()
        x[-2] = 0.5  # l1 = 0.5 m, reeled in at 10 m/s for a second: l1 goes negative
        x[-1] = -10.0
        with pytest.raises(towcable.fmi.FMUDiscard, match="shooting kernel"):
            interval.integrate(x, np.zeros(1), np.zeros(1), 1.0)
        assert interval.ends(fmu.x0[None], np.zeros((1, 1)), np.zeros((1, 1)), 1.0, 2)[0].shape == (1, fmu.nx)


@pytest.mark.parametrize("backend", ["compiled", "python"])
def test_constraint_values_without_sensitivities_are_those_computed_with_them(backend):
    tr = transcription(backend)
    z = perturbed_guess(tr)
    values_only = tr.constraints(z, derivatives=False).copy()
    assert not tr.evaluation.jacobian.any()
    assert np.array_equal(tr.constraints(z), values_only) and tr.jacobian(z).any()
    tr.close()
    tr.ocp.model.close()


@pytest.mark.vector_clones
def test_kernel_sensitivities_are_compiled_for_avx2_and_for_any_cpu():
    binary = built(*SOURCES).read_bytes()
    assert b"propagate_sensitivity.avx2\0" in binary and b"propagate_sensitivity.default\0" in binary
