"""Mesh refinement: the error estimate of J bounds the true error where the optimum is
known in closed form, the refined J converges at the expected order, a solve too coarse to
be feasible is retried finer, and a smooth case of the paper meets the default tolerance
in one pass."""

import numpy as np
import pytest

import towcable
from towcable.model.cable_fmu import CableFMU
from towcable.optimizer.mesh import MeshOptions, control_difference, refine, split
from towcable.optimizer.ocp import OCP, Constraint, Discretisation, Phase
from towcable.optimizer.ocp_solver import IPOPTOptions, solve_ocp
from towcable.report import mesh_pass_text, summary_text
from towcable.problem.paper import WIND_X_M

D, T = 20.0, 10.0  # the reel double integrator l1'' = u: move l1 by D in T s, at rest at both ends


def reel_double_integrator(fmu, u_max: float = np.inf) -> OCP:
    x0 = fmu.x0.copy()
    target = x0[-2] + D
    phase = Phase(T, (T, T), {}, [Constraint("l1", ["l1"], lambda y: (y[:, 0] - target, np.ones_like(y))),
                                  Constraint("l1_dot", ["l1_dot"], lambda y: (y[:, 0], np.ones_like(y)))])
    return OCP(model=fmu, controls=("u_reel",), x_initial=x0, phases=[phase],
               control_bounds={"u_reel": (-u_max, u_max)})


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
        assert p.error_rel >= abs(p.J - exact) / exact  # the estimate bounds the error of J on the pass's mesh
        errors.append(p.J / exact - 1)
    assert len(errors) >= 3
    assert np.log2(np.array(errors[:-1]) / errors[1:]) == pytest.approx(2.0, abs=0.1)
    assert abs(out.result.J - exact) / exact <= out.error_rel


def test_with_a_saturated_control_the_mesh_closes_in_on_its_kinks_and_the_estimate_bounds_the_error(fmu_path):
    """|u| <= a < 6 D / T^2: the optimum is u = clip(k (T/2 - t), -a, a), kinks at T/2 -+ s
    with s^2 = 3 (T^2/4 - D/a), and J* = a^2 (T - 4 s / 3)."""
    a = 1.0
    s = np.sqrt(3.0 * (T ** 2 / 4 - D / a))
    exact = a ** 2 * (T - 4 * s / 3)
    with CableFMU(fmu_path(1)) as fmu:
        out = refine(reel_double_integrator(fmu, a), Discretisation((4,), steps_per_interval=2),
                     IPOPTOptions(tolerance=1e-12), MeshOptions(tolerance=1e-6, max_intervals_per_phase=400))
    assert out.converged and len(out.passes) >= 3
    for p in out.passes:
        assert p.J >= exact * (1 - 1e-12)  # a discrete control is feasible for the continuous problem
        assert p.error_rel >= (p.J - exact) / exact
    assert (out.result.J - exact) / exact <= out.error_rel <= 1e-6
    t = out.result.plan.phases[0].t
    h = np.diff(t)
    for kink in (T / 2 - s, T / 2 + s):
        k = np.searchsorted(t, kink) - 1
        assert h[k] == h.min() <= h.max() / 8  # the interval holding each kink is among the finest


def test_a_cap_during_the_estimate_keeps_the_converged_solution(fmu_path):
    """The iteration cap is over every solve: when it cuts the estimate's solve short, the
    solution already converged stands, unestimated, and says why."""
    disc = Discretisation((4,), steps_per_interval=2)
    with CableFMU(fmu_path(1)) as fmu:
        ocp = reel_double_integrator(fmu, 1.0)
        alone = solve_ocp(ocp, disc, IPOPTOptions(tolerance=1e-10))
        out = refine(ocp, disc, IPOPTOptions(tolerance=1e-10, max_iterations=alone.ipopt.iterations + 1))
    assert alone.ipopt.converged and out.result.ipopt.converged and not out.converged
    assert out.result.J == pytest.approx(alone.J, rel=1e-9) and np.isnan(out.error_rel) and not out.interrupted
    assert "a cap ended it" in out.reason and out.iterations == alone.ipopt.iterations + 1


def test_split_halves_the_marked_intervals_only():
    disc = Discretisation((3, 2), mesh=((0.5, 0.25, 0.25), (0.5, 0.5)))
    finer = split(disc, [np.array([True, False, True]), np.array([False, False])])
    assert finer.intervals == (5, 2)
    assert finer.fractions(0) == pytest.approx([0.25, 0.25, 0.25, 0.125, 0.125])
    assert finer.fractions(1) == pytest.approx([0.5, 0.5])


@pytest.fixture(scope="module")
def fixed_mesh_run(paper_run):
    """The paper's h_t = 0 m case on the starting mesh alone (no refinement, no estimate), cold."""
    return towcable.solve(paper_run(0.0).scenario.replace({"solver.mesh_tolerance": 0.0}), verify=False)


def test_smooth_paper_case_meets_the_default_tolerance_in_one_pass_and_keeps_its_plan(paper_run, fixed_mesh_run):
    run = paper_run(0.0)  # the default mesh tolerance, 1e-3
    out = run.summary
    assert run.verified and out.mesh_passes == 1 and out.intervals_per_phase == (20, 20)
    assert 0.0 < out.J_mesh_error_rel < 1e-4
    assert run.J == pytest.approx(fixed_mesh_run.J, rel=1e-9)  # the estimate only measured
    assert np.all(control_difference(run.plan, run.plan)[0] < 1e-12)  # a plan against itself


def test_solve_with_a_mesh_tolerance_reports_the_estimate_and_the_final_mesh(paper_run, fixed_mesh_run):
    run = paper_run(0.0)
    out = run.summary
    logged = towcable.logs.runlog.read(run.log_path, {"/summary", "/solution"})
    assert logged.first("/summary")["J_mesh_error_rel"] == out.J_mesh_error_rel
    assert [len(p["t"]) for p in logged.first("/solution")["phases"]] == [21, 21]
    assert "control mesh: 20 and 20 intervals after 1 refinement pass(es), J error estimate" in summary_text(out)
    assert "the error estimate meets the tolerance" in summary_text(out)
    plain = fixed_mesh_run.summary
    assert plain.mesh_passes == 0 and np.isnan(plain.J_mesh_error_rel)
    assert "control mesh" not in summary_text(plain)


def test_every_refinement_pass_is_reported_as_it_ends(paper_run):
    passes = []
    run = towcable.solve(paper_run(0.0).scenario, warm_start=paper_run(0.0).plan, verify=False,
                         on_mesh_pass=passes.append)
    assert len(passes) == run.summary.mesh_passes == 1
    assert passes[0].error_rel == run.summary.J_mesh_error_rel and passes[0].J == run.J
    assert mesh_pass_text(passes[0]).startswith("  mesh pass: 20 and 20 intervals, J ")


def test_a_solve_that_fails_on_a_too_coarse_mesh_is_retried_on_it_halved(fmu_path):
    """One constant control cannot both move l1 and stop it: infeasible on one interval,
    feasible on two."""
    exact = 12 * D ** 2 / T ** 3
    with CableFMU(fmu_path(1)) as fmu:
        out = refine(reel_double_integrator(fmu), Discretisation((1,), control_kind="constant", steps_per_interval=2),
                     IPOPTOptions(tolerance=1e-12), MeshOptions(tolerance=1e-2))
    assert out.converged and out.passes[0].intervals == (2,)
    assert out.passes[0].J == pytest.approx(exact * 4 / 3, rel=1e-9)


@pytest.fixture(scope="module")
def strong_wind():
    """The strong-wind case on the starting mesh alone, then refined from that plan (the
    default mesh tolerance, 1e-3), with the plans handed to on_resimulated on the way."""
    s = towcable.load_scenario("paper", {"terrain.kind": "hill", "terrain.height": 0.0, "wind.pulse_amplitude": 15.0,
                                         "wind.pulse_x0": WIND_X_M[0], "wind.pulse_x1": WIND_X_M[1]})
    today = towcable.solve(s.replace({"solver.mesh_tolerance": 0.0}), verify=False)
    handed = []
    refined = towcable.solve(s, warm_start=today.plan, on_resimulated=lambda plan, traj: handed.append((plan, traj)))
    return today, refined, handed


def test_each_plan_that_could_be_the_answer_is_handed_over_once_and_the_answer_last(strong_wind):
    _, refined, handed = strong_wind
    assert refined.summary.mesh_passes >= 2  # the first mesh's plan was replaced
    assert len(handed) == refined.summary.mesh_passes  # one plan per mesh estimated
    assert len({id(plan) for plan, _ in handed}) == len(handed)
    assert handed[-1][0] is refined.plan and handed[-1][1] is refined.trajectory
    assert [len(p.t) for p in handed[0][0].phases] == [21, 21]


def test_each_converged_mesh_is_handed_over_before_its_estimate(fmu_path):
    events = []
    with CableFMU(fmu_path(1)) as fmu:
        out = refine(reel_double_integrator(fmu), Discretisation((4,), control_kind="constant", steps_per_interval=2),
                     IPOPTOptions(tolerance=1e-12), MeshOptions(tolerance=1e-3),
                     on_converged=lambda r: events.append(("converged", r)),
                     on_pass=lambda p: events.append(("pass", p)))
    assert [kind for kind, _ in events] == ["converged", "pass"] * len(out.passes)
    for (_, result), (_, p) in zip(events[::2], events[1::2]):
        assert result.ipopt.converged and result.J == p.J
    assert events[-2][1] is out.result


@pytest.mark.parametrize("name", ["on_pass", "on_iteration", "on_converged"])
def test_a_callback_that_is_not_a_function_is_refused_by_name_before_any_solve(fmu_path, name):
    with CableFMU(fmu_path(1)) as fmu:
        with pytest.raises(TypeError, match=f"refine: {name} must be a function or None, got int"):
            refine(reel_double_integrator(fmu), Discretisation((4,)), **{name: 1})


def test_strong_wind_plan_refined_costs_less_with_its_estimate_below_the_tolerance(strong_wind):
    today, refined, _ = strong_wind
    assert refined.verified and refined.summary.mesh_passes >= 1
    assert refined.J < today.J * (1 - 1e-3)  # the 20-interval mesh was too coarse by more than the tolerance
    assert refined.summary.J_mesh_error_rel <= 1e-3
    assert 20 < max(refined.summary.intervals_per_phase) < 40  # split where the control needs it
    h = np.diff(refined.plan.phases[0].t)
    assert h.min() < 0.75 * h.max()  # unequal intervals
