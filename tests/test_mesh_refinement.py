"""Mesh refinement: the error estimate of J bounds the true error where the optimum is
known in closed form, the refined J converges at the expected order, and a smooth case
of the paper meets the default tolerance in one pass."""

import numpy as np
import pytest

import towcable
from towcable.model.cable_fmu import CableFMU
from towcable.optimizer.mesh import MeshOptions, control_difference, refine, split
from towcable.optimizer.problem import OCP, Constraint, Discretisation, Phase
from towcable.optimizer.solve import IPOPTOptions
from towcable.problem import discretisation, pickup_ocp

D, T = 20.0, 10.0  # the reel double integrator l1'' = u: move l1 by D in T s, at rest at both ends


def reel_double_integrator(fmu) -> OCP:
    x0 = fmu.x0.copy()
    target = x0[-2] + D
    phase = Phase(T, (T, T), {}, [Constraint("l1", ["l1"], lambda y: (y[:, 0] - target, np.ones_like(y))),
                                  Constraint("l1_dot", ["l1_dot"], lambda y: (y[:, 0], np.ones_like(y)))])
    return OCP(model=fmu, controls=("u_reel",), x_initial=x0, phases=[phase])


def test_error_estimate_bounds_the_true_error_and_j_converges_at_second_order(fmu_path):
    """With a piecewise-constant control on N equal intervals the optimum is
    J_N = (12 D^2 / T^3) N^2 / (N^2 - 1): a relative error of 1 / (N^2 - 1)."""
    exact = 12 * D ** 2 / T ** 3
    with CableFMU(fmu_path(1)) as fmu:
        out = refine(reel_double_integrator(fmu), Discretisation((4,), control_kind="constant", steps_per_interval=2),
                     IPOPTOptions(tolerance=1e-12), MeshOptions(tolerance=1e-3))
    assert out.converged and out.error_rel <= 1e-3
    errors = []
    for p in out.passes:
        n = p.intervals[0]
        assert p.J == pytest.approx(exact * n ** 2 / (n ** 2 - 1), rel=1e-9)
        assert p.error_rel >= abs(p.J_fine - exact) / exact  # the estimate bounds the finer J's error
        errors.append(p.J / exact - 1)
    assert len(errors) >= 3
    assert np.log2(np.array(errors[:-1]) / errors[1:]) == pytest.approx(2.0, abs=0.1)
    assert abs(out.result.J - exact) / exact <= out.error_rel


def test_split_halves_the_marked_intervals_only():
    disc = Discretisation((3, 2), mesh=((0.5, 0.25, 0.25), (0.5, 0.5)))
    finer = split(disc, [np.array([True, False, True]), np.array([False, False])])
    assert finer.intervals == (5, 2)
    assert finer.fractions(0) == pytest.approx([0.25, 0.25, 0.25, 0.125, 0.125])
    assert finer.fractions(1) == pytest.approx([0.5, 0.5])


def test_smooth_paper_case_meets_the_default_tolerance_in_one_pass(paper_run):
    run = paper_run(0.0)
    s = run.scenario
    with CableFMU(towcable.fmu_build.build_fmu(s.cable.n_links), s.fmu_parameters(), s.fmu_start()) as fmu:
        out = refine(pickup_ocp(s, fmu), discretisation(s), start=run.plan)
    assert out.converged and len(out.passes) == 1 and out.disc.intervals == (40, 40)
    assert out.error_rel < 1e-3 and out.passes[0].J == pytest.approx(run.J, rel=1e-8)
    assert np.all(control_difference(run.plan, run.plan)[0] < 1e-12)  # a plan against itself


def test_solve_with_a_mesh_tolerance_reports_the_estimate_and_the_final_mesh(paper_run, tmp_path):
    s = towcable.load_scenario("paper", {"solver.mesh_tolerance": 1e-3})
    run = towcable.solve(s, warm_start=paper_run(0.0).plan, log_dir=tmp_path)
    out = run.summary
    assert run.verified and out["mesh_passes"] == 1 and out["intervals_per_phase"] == [40, 40]
    assert 0.0 < out["J_mesh_error_rel"] < 1e-3
    assert abs(run.J - paper_run(0.0).J) <= out["J_mesh_error_rel"] * run.J
    logged = towcable.runlog.read(run.log_path, {"/summary"}).first("/summary")
    assert logged["J_mesh_error_rel"] == out["J_mesh_error_rel"]
    plain = paper_run(0.0).summary
    assert plain["mesh_passes"] == 0 and np.isnan(plain["J_mesh_error_rel"])
