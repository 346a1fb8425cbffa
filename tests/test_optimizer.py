"""The multiple-shooting NLP: exact derivatives, known optima, the paper's cases."""

import dataclasses
import math
import tempfile
import time
import types

import numpy as np
import pytest

import towcable
import towcable.fmu_build
from nlp_checks import derivatives_and_differences
from towcable.model.cable_fmu import CableFMU
from towcable.optimizer import nlp
from towcable.optimizer.nlp import IterationRecord, converging_linearly, solve_nlp
from towcable.fmi import FMUDiscard
from towcable.optimizer.parallel import Batch, ProcessIntegrator, ThreadIntegrator
from towcable.optimizer.plan import PhasePlan, Plan
from towcable.optimizer.ocp import OCP, Constraint, Discretisation, Phase, control_effort
from towcable.optimizer.mesh import halve
from towcable.optimizer.ocp_solver import IPOPTOptions, hessian_for, initial_steps, solve_ocp, starting_steps
from towcable.optimizer.transcription import Transcription
from towcable.problem.pickup import discretisation, pickup_ocp
from towcable.studies.sweep import PAPER_PROBLEM
from towcable.planning.verify import resimulate


UNEVEN = (0.5, 0.2, 0.3)  # interval fractions of a phase: a mesh of unequal intervals


def transcription(overrides: dict, steps: int = 4, mesh: tuple = ()) -> Transcription:
    """The paper's problem on a small mesh, with its own FMU instance (closed with tr.ocp.model)."""
    s = towcable.load_scenario("paper", overrides)
    fmu = CableFMU(towcable.fmu_build.build_fmu(s.cable.n_links), s.fmu_parameters(), s.fmu_start())
    return Transcription(pickup_ocp(s, fmu), dataclasses.replace(discretisation(s), mesh=mesh), steps)


def close(tr: Transcription) -> None:
    tr.close()
    tr.ocp.model.close()


@pytest.mark.parametrize("control, mesh, capture", [
    ("linear", (), "paper"), ("constant", (), "paper"), ("linear", (UNEVEN, UNEVEN[::-1]), "paper"),
    ("constant", (UNEVEN, UNEVEN), "paper"), ("linear", (), "impulsive"), ("constant", (UNEVEN, UNEVEN), "impulsive"),
    ("linear", (), "limited")])
def test_nlp_gradient_and_constraint_jacobian_match_finite_differences(control, mesh, capture):
    """With an impulsive capture the first phase's last defect goes through the capture map;
    limited, its speed and impulses are constrained just before it, and the tension throughout."""
    limits = {"pickup.0.max_capture_speed": 40.0, "pickup.0.max_impulse": 1000.0, "solver.tension_max": 9000.0}
    tr = transcription({"cable.n_links": 2, "cable.link_length": 300.0, "cable.l1_initial": 300.0,
                        "solver.intervals_per_phase": 3, "solver.control": control,
                        "pickup.0.capture": "paper" if capture == "paper" else "impulsive",
                        **(limits if capture == "limited" else {}),
                        "terrain.height": 40.0, "solver.workers": 1}, mesh=mesh)
    assert bool(tr.jumps) == (capture != "paper")
    assert len(tr.ocp.phases[0].event) == (3 if capture == "limited" else 0)
    rng = np.random.default_rng(0)
    z = tr.guess()
    controls = tr.layout.control_block
    z[controls] = rng.uniform(-0.5, 0.5, controls.stop - controls.start)
    J, fd, grad, fd_grad = derivatives_and_differences(tr, z)
    for c in range(tr.layout.states, tr.n):  # the initial node is fixed
        assert np.linalg.norm(J[:, c] - fd[:, c]) <= 1e-6 * max(np.linalg.norm(fd[:, c]), 1e-6), f"column {c}"
        assert grad[c] == pytest.approx(fd_grad[c], rel=1e-6, abs=1e-9)
    close(tr)


@pytest.mark.parametrize("control, mesh", [("linear", ()), ("constant", ()), ("linear", (UNEVEN, UNEVEN[::-1]))])
def test_cost_hessian_matches_finite_differences_of_the_gradient(control, mesh):
    tr = transcription({"cable.n_links": 2, "cable.link_length": 300.0, "cable.l1_initial": 300.0,
                        "solver.intervals_per_phase": 3, "solver.control": control, "solver.workers": 1}, mesh=mesh)
    z = tr.guess()
    controls = tr.layout.control_block
    z[controls] = np.random.default_rng(1).uniform(-0.5, 0.5, controls.stop - controls.start)
    rows, cols = tr.hessian_structure()
    assert np.all(rows >= cols)
    H = np.zeros((tr.n, tr.n))
    H[rows, cols] = tr.cost_hessian(z)
    H = H + np.tril(H, -1).T
    fd = np.zeros_like(H)
    for c in range(tr.n):
        h = 1e-6 * max(1.0, abs(z[c]))
        zp, zm = z.copy(), z.copy()
        zp[c] += h
        zm[c] -= h
        fd[:, c] = (tr.gradient(zp) - tr.gradient(zm)) / (2 * h)
    assert np.abs(fd).max() > 0.1  # the controls and durations do curve the cost
    assert H == pytest.approx(fd, abs=1e-6 * np.abs(fd).max())
    close(tr)


@pytest.mark.parametrize("mesh", [(), ((0.1, 0.4, 0.2, 0.3),)])
def test_reel_double_integrator_reaches_the_closed_form_optimum(fmu_path, mesh):
    """l1'' = u: moving l1 by D in fixed time T at rest at both ends costs 12 D^2 / T^3, with
    the linear optimal control u = 6 D / T^2 - 12 D t / T^3, on equal intervals or not."""
    with CableFMU(fmu_path(1)) as fmu:
        x0 = fmu.x0.copy()
        D, T = 20.0, 10.0
        target = x0[-2] + D
        phase = Phase(T, (T, T), {}, [Constraint("l1", ["l1"], lambda y: (y[:, 0] - target, np.ones_like(y))),
                                      Constraint("l1_dot", ["l1_dot"], lambda y: (y[:, 0], np.ones_like(y)))])
        tr = Transcription(OCP(model=fmu, controls=("u_reel",), x_initial=x0, phases=[phase]),
                           Discretisation((4,), mesh=mesh), 2)
        res = solve_nlp(tr, tr.guess(), IPOPTOptions(tolerance=1e-10, hessian="cost"))
        assert res.converged
        assert tr.objective(res.z) == pytest.approx(12 * D ** 2 / T ** 3, rel=1e-7)
        plan = tr.plan(res.z)
        t = plan.phases[0].t
        assert t == pytest.approx(T * np.concatenate([[0.0], np.cumsum(mesh[0] if mesh else [0.25] * 4)]), abs=1e-12)
        assert plan.phases[0].u == pytest.approx(6 * D / T ** 2 - 12 * D / T ** 3 * t, abs=1e-6)


def test_mesh_must_give_positive_fractions_summing_to_one_for_every_interval():
    with pytest.raises(ValueError, match="mesh: \\[2\\] interval lengths per phase for intervals = \\(3,\\)"):
        Discretisation((3,), mesh=((0.5, 0.5),))
    with pytest.raises(ValueError, match="mesh, phase 0: interval fractions must be positive and sum to 1"):
        Discretisation((3,), mesh=((0.5, 0.6, -0.1),))
    assert Discretisation((2,), mesh=((0.25, 0.75),)).fractions(0) == pytest.approx([0.25, 0.75])


@pytest.mark.parametrize("height", [0.0, 40.0])
def test_paper_scenario_converges_and_verifies(paper_run, height):
    run = paper_run(height)
    out = run.summary
    assert run.verified and run.status == "converged"
    assert max(out.miss_m) < 0.1
    assert out.min_clearance_m >= 0.99
    assert len(out.event_times) == 2 and out.event_times[0] < out.event_times[1]
    for key in ("J", "iterations", "wall_s", "peak_tension_N", "max_deflection_m"):
        assert math.isfinite(getattr(out, key))
    if height == 0.0:
        assert out.max_deflection_m == pytest.approx(73.0, abs=3.0)  # paper: about 73 m


def test_piecewise_constant_control_plan_verifies():
    run = towcable.solve(towcable.load_scenario("paper", {"solver.control": "constant"}))
    assert run.verified and max(run.summary.miss_m) < 0.1
    assert all(len(ph.u) == ph.intervals for ph in run.plan.phases)


def test_default_mesh_is_fine_enough(paper_run):
    coarse = paper_run(40.0)
    fine = towcable.solve(towcable.load_scenario("paper", {"terrain.height": 40.0,
                                                           "solver.intervals_per_phase": 40}),
                          warm_start=coarse.plan)
    assert fine.verified
    assert abs(fine.J - coarse.J) <= 0.01 * coarse.J


def test_warm_step_on_the_cost_hessian_reaches_the_l_bfgs_optimum_in_fewer_iterations(paper_run):
    neighbour = paper_run(0.0).plan
    s = towcable.load_scenario("paper", {"terrain.height": 10.0})
    auto = towcable.solve(s, warm_start=neighbour)
    lbfgs = towcable.solve(s.replace({"solver.hessian": "lbfgs"}), warm_start=neighbour)
    assert auto.verified and lbfgs.verified
    assert auto.summary.hessian == "cost" and lbfgs.summary.hessian == "lbfgs"
    assert auto.J == pytest.approx(lbfgs.J, rel=1e-8)
    assert auto.summary.iterations < lbfgs.summary.iterations


@pytest.mark.slow
def test_cost_hessian_that_cannot_converge_hands_over_to_l_bfgs(paper_run):
    """From a guess at h_t = 110 m the cost's Hessian alone never converges (the terrain's
    large multipliers curve the Lagrangian); "auto" hands over to L-BFGS and solves (the
    paper's problem: no breaking load, which this manoeuvre's peak tension exceeds)."""
    s = towcable.load_scenario("paper", {"terrain.height": 110.0, "solver.max_iterations": 120,
                                         "solver.mesh_tolerance": 0.0, **PAPER_PROBLEM})
    cost = towcable.solve(s.replace({"solver.hessian": "cost"}), warm_start=paper_run(0.0).plan)
    auto = towcable.solve(s, warm_start=paper_run(0.0).plan)
    assert not cost.verified and cost.status == "failed"
    assert auto.verified and auto.summary.hessian == "lbfgs"
    assert auto.J == pytest.approx(2118.012546491, rel=1e-6)


def test_auto_hessian_starts_on_l_bfgs_only_from_a_plan_that_ended_on_it(paper_run):
    plan = paper_run(40.0).plan
    ocp = types.SimpleNamespace(cost=control_effort())  # all hessian_for reads of a problem
    on = {h: Plan(plan.phases, plan.control_kind, dataclasses.replace(plan.point, hessian=h), plan.controls)
          for h in ("cost", "lbfgs")}
    assert plan.point.hessian == "cost"
    assert hessian_for(IPOPTOptions(), ocp, None) == "cost"
    assert hessian_for(IPOPTOptions(), ocp, plan.after(5.0)) == "cost"
    assert hessian_for(IPOPTOptions(), ocp, on["cost"]) == "cost"
    assert hessian_for(IPOPTOptions(), ocp, on["lbfgs"]) == "lbfgs"
    assert hessian_for(IPOPTOptions(hessian="cost"), ocp, on["lbfgs"]) == "cost"
    assert Plan.from_dict(on["lbfgs"].to_dict()).point.hessian == "lbfgs"


def _history(inf_du, inf_pr: float = 1e-9, mu: float = 1e-9) -> list[IterationRecord]:
    return [IterationRecord(k, 1.0, inf_pr, d, mu, 0.0, 0.0, 1.0, 1.0, 1, False, 0.0) for k, d in enumerate(inf_du)]


def test_linear_convergence_is_told_from_newton_like_convergence_only_in_the_end_game():
    linear = 0.6 ** np.arange(6)  # the dual infeasibility shrinking by 0.6 an iteration
    fast = 0.1 ** np.arange(6)
    assert converging_linearly(_history(linear))
    assert not converging_linearly(_history(fast))
    assert not converging_linearly(_history(linear, inf_pr=1e-2))  # not yet feasible
    assert not converging_linearly(_history(linear, mu=1e-1))  # the barrier still large
    assert not converging_linearly(_history(linear[:4]))  # too few iterations to tell


def test_a_solve_stops_when_one_more_iteration_as_long_as_the_last_would_pass_its_wall_cap(monkeypatch):
    ends = [3.0, 6.5, 7.0, 9.5]  # four iterations after the callbacks were made at 0: when each ended
    clock = iter([0.0, *(t for end in ends for t in (end, end))])  # an iteration reads the clock twice
    monkeypatch.setattr(nlp.time, "perf_counter", lambda: next(clock))
    callbacks = nlp._Callbacks(None, None, deadline=10.0)
    going = [callbacks.intermediate(0, k, 1.0, 1.0, 1.0, 0.1, 0.0, 0.0, 1.0, 1.0, 0) for k in range(4)]
    assert going == [True, True, True, False]  # 3 + 3 and 6.5 + 3.5 end by 10, 7 + 0.5 too; 9.5 + 2.5 would not
    assert callbacks.timed_out


def _primal_and_duals(plan: Plan) -> Plan:
    """The plan without its NLP point: what a re-plan or another mesh starts from."""
    return Plan(plan.phases, plan.control_kind, None, plan.controls)


@pytest.mark.slow
def test_multipliers_as_functions_of_time_give_back_the_nlp_multipliers_on_the_same_mesh():
    run = towcable.solve(towcable.load_scenario("paper", {"terrain.height": 40.0, "solver.u_reel_max": 3.0,
                                                          "solver.mesh_tolerance": 0.0}))
    s, pt = run.scenario, run.plan.point
    with CableFMU(towcable.fmu_build.build_fmu(s.cable.n_links), s.fmu_parameters(), s.fmu_start()) as fmu:
        tr = Transcription(pickup_ocp(s, fmu), discretisation(s), run.plan.steps_per_interval)
        z, warm = tr.point_from(_primal_and_duals(run.plan))
        tr.close()
    free = np.arange(tr.n) >= tr.layout.states  # node 0 is fixed: IPOPT takes it out of the problem
    bounds = np.abs(pt.multipliers_lower[free]).max(), np.abs(pt.multipliers_upper[free]).max()
    assert np.abs(pt.multipliers_g).max() > 1.0 and min(bounds) > 1e-3  # the reel-acceleration bound is active
    assert np.allclose(z, pt.z, rtol=1e-12, atol=1e-12)
    assert np.allclose(warm.multipliers_g, pt.multipliers_g, rtol=1e-10, atol=1e-10)
    assert np.allclose(warm.multipliers_lower[free], pt.multipliers_lower[free], rtol=1e-10, atol=1e-14)
    assert np.allclose(warm.multipliers_upper[free], pt.multipliers_upper[free], rtol=1e-10, atol=1e-14)


def test_plan_on_unequal_intervals_verifies_and_gives_back_its_multipliers(paper_run):
    """Warm from the equal-interval plan onto a mesh twice as fine in each phase's first
    third: the tip on target on re-simulation, about the same J, and the multipliers of that
    mesh back from the plan's functions of time."""
    run = paper_run(40.0)
    s = run.scenario
    fine_start = (1 / 60,) * 20 + (2 / 30,) * 10
    disc = dataclasses.replace(discretisation(s, 30), mesh=(fine_start, fine_start))
    with CableFMU(towcable.fmu_build.build_fmu(s.cable.n_links), s.fmu_parameters(), s.fmu_start()) as fmu:
        out = solve_ocp(pickup_ocp(s, fmu), disc, start=run.plan)
        tr = Transcription(pickup_ocp(s, fmu), disc, out.steps_per_interval)
        _, warm = tr.point_from(_primal_and_duals(out.plan))
        tr.close()
    assert out.ipopt.converged and np.diff(out.plan.phases[0].t)[0] < 0.4 * np.diff(out.plan.phases[0].t)[-1]
    assert out.J == pytest.approx(run.J, rel=1e-3)
    check = resimulate(s, out.plan)
    assert check.verified and max(check.miss_m) < 0.1
    assert np.allclose(warm.multipliers_g, out.plan.point.multipliers_g, rtol=1e-10, atol=1e-10)


def test_multipliers_carried_to_a_mesh_twice_as_fine_approximate_its_own(paper_run):
    """The path constraints' multipliers are densities: their total over the manoeuvre is
    the same on either mesh; the defects' approximate the costate at the new nodes."""
    run = paper_run(40.0)
    s = run.scenario
    with CableFMU(towcable.fmu_build.build_fmu(s.cable.n_links), s.fmu_parameters(), s.fmu_start()) as fmu:
        fine = solve_ocp(pickup_ocp(s, fmu), discretisation(s, 40), start=run.plan)
        tr = Transcription(pickup_ocp(s, fmu), discretisation(s, 40), fine.steps_per_interval)
        _, warm = tr.point_from(_primal_and_duals(run.plan))
        tr.close()
    own = fine.plan.point.multipliers_g
    defects = tr.constraint_rows.defect_rows.ravel()
    terminal = np.concatenate([np.arange(rows.first_row, rows.first_row + len(ph.terminal))
                               for rows, ph in zip(tr.constraint_rows.terminal, tr.ocp.phases)])
    path = np.setdiff1d(np.arange(tr.m), np.concatenate([defects, terminal]))
    assert abs(own[path].sum()) > 1.0  # the terrain holds the tip up
    assert warm.multipliers_g[path].sum() == pytest.approx(own[path].sum(), rel=1e-3)
    assert np.linalg.norm(warm.multipliers_g[defects] - own[defects]) <= 0.1 * np.linalg.norm(own[defects])
    assert warm.multipliers_g[terminal] == pytest.approx(own[terminal], rel=1e-3)


def test_rest_of_a_plan_keeps_the_multipliers_of_what_is_left(paper_run):
    plan = paper_run(40.0).plan
    first = plan.phases[0]
    t = first.t[5]
    rest = plan.after(t).phases[0].duals
    assert np.array_equal(rest.defect, first.duals.defect[5:])
    assert np.array_equal(rest.state_lower, first.duals.state_lower[5:])
    kept = first.duals.path_t >= t
    assert np.array_equal(rest.path_t, first.duals.path_t[kept]) and np.array_equal(rest.path, first.duals.path[kept])
    assert np.array_equal(plan.after(t).phases[1].duals.path, plan.phases[1].duals.path)


def test_replan_warm_from_the_rest_of_a_plan_with_its_multipliers_takes_fewer_iterations(paper_run):
    """From mid-flight, with the tip's state nudged: the same optimum from the rest of the
    plan with or without its multipliers, fewer iterations with them."""
    run = paper_run(40.0)
    s = run.scenario
    rest = run.plan.after(5.0)
    x = rest.phases[0].x[0].copy()
    x[s.cable.n_links:2 * s.cable.n_links] += 0.002  # link rates, rad/s
    with CableFMU(towcable.fmu_build.build_fmu(s.cable.n_links), s.fmu_parameters(), s.fmu_start()) as fmu:
        ocp = pickup_ocp(s, fmu, x)
        with_duals = solve_ocp(ocp, discretisation(s), start=rest)
        primal = solve_ocp(ocp, discretisation(s), start=Plan(tuple(
            PhasePlan(ph.t, ph.x, ph.u) for ph in rest.phases), rest.control_kind, None, rest.controls,
            rest.steps_per_interval))  # the same NLP: only the multipliers differ
    assert with_duals.ipopt.converged and primal.ipopt.converged
    assert with_duals.J == pytest.approx(primal.J, rel=1e-8)
    assert with_duals.ipopt.iterations < primal.ipopt.iterations


def test_a_replan_keeps_the_rk4_step_length_of_its_plan_so_its_multipliers_sit_on_the_same_points(paper_run):
    """From 5 s on, 3 steps per interval would be stable, but the plan had 4: the re-plan takes
    4, and the second phase's path multipliers (the terrain's, mesh unchanged there) land on
    the very points they were found at. On another mesh no point is the same: the stable count."""
    run = paper_run(40.0)
    s, plan = run.scenario, run.plan
    rest = plan.after(5.0)
    assert rest.steps_per_interval == plan.steps_per_interval == 4
    with CableFMU(towcable.fmu_build.build_fmu(s.cable.n_links), s.fmu_parameters(), s.fmu_start()) as fmu:
        ocp, disc = pickup_ocp(s, fmu, rest.phases[0].x[0]), discretisation(s)
        assert initial_steps(ocp, disc) == 3 and starting_steps(ocp, disc, rest) == 4
        assert starting_steps(ocp, halve(disc), plan) == initial_steps(ocp, halve(disc))
        assert starting_steps(ocp, disc, Plan(rest.phases, rest.control_kind, None, rest.controls)) == 3
        tr = Transcription(ocp, disc, starting_steps(ocp, disc, rest))
        _, warm = tr.point_from(rest)
        full = Transcription(pickup_ocp(s, fmu), disc, plan.steps_per_interval)
        # the first internal row of each of the second phase's intervals
        mine, theirs = [each.constraint_rows.interval_start[each.layout.intervals[0]:] + each.layout.states
                        for each in (tr, full)]
        lam = np.concatenate([warm.multipliers_g[r:r + len(tr.ocp.path) * tr.constraint_rows.internal_points]
                              for r in mine])
        own = np.concatenate([plan.point.multipliers_g[r:r + len(full.ocp.path) * full.constraint_rows.internal_points]
                              for r in theirs])
        tr.close()
        full.close()
    assert np.abs(own).max() > 1.0  # the terrain holds the tip up there
    assert np.allclose(lam, own, rtol=1e-9, atol=1e-9 * np.abs(own).max())


def test_a_replan_on_the_cost_hessian_ends_without_a_linear_tail(paper_run):
    """The cost's Hessian leaves the constraints' curvature out, so IPOPT's own multiplier
    steps shrink the dual infeasibility only linearly; their least-squares estimates, once
    the point is feasible to 1e-9, end the solve within two iterations of that."""
    run = paper_run(40.0)
    s, rest = run.scenario, run.plan.after(5.0)
    x = rest.phases[0].x[0].copy()
    x[s.cable.n_links:2 * s.cable.n_links] += 0.002  # link rates, rad/s
    with CableFMU(towcable.fmu_build.build_fmu(s.cable.n_links), s.fmu_parameters(), s.fmu_start()) as fmu:
        out = solve_ocp(pickup_ocp(s, fmu, x), discretisation(s), start=rest)
    assert out.ipopt.converged and out.hessian == "cost"
    feasible = next(r.iteration for r in out.ipopt.history if r.inf_pr <= 1e-9)
    assert out.ipopt.history[-1].iteration - feasible <= 2


def test_a_plan_keeps_its_rk4_steps_through_its_rest_and_its_log(paper_run):
    plan = paper_run(40.0).plan
    for derived in (plan.after(3.0), plan.after(plan.event_times[0] + 1.0), plan.from_phase(1), plan.shifted(2.0),
                    Plan.from_dict(plan.to_dict()), Plan.from_dict(plan.after(3.0).to_dict())):
        assert derived.steps_per_interval == plan.steps_per_interval


@pytest.mark.parametrize("backend, kind", [("compiled", ThreadIntegrator), ("python", ProcessIntegrator)])
def test_worker_threads_and_processes_give_the_serial_constraints_and_jacobian(backend, kind):
    serial = transcription({"terrain.height": 40.0, "solver.intervals_per_phase": 5, "solver.workers": 1,
                            "solver.backend": backend})
    parallel = transcription({"terrain.height": 40.0, "solver.intervals_per_phase": 5, "solver.workers": 2,
                              "solver.backend": backend})
    assert isinstance(parallel.integrator, kind)
    z = serial.guess()
    controls = serial.layout.control_block
    z[controls] = np.linspace(-1.0, 1.0, controls.stop - controls.start)
    assert np.array_equal(serial.constraints(z), parallel.constraints(z))
    assert np.array_equal(serial.jacobian(z), parallel.jacobian(z))
    close(serial)
    close(parallel)


def test_worker_processes_close_their_fmu_instances(monkeypatch, tmp_path):
    """Each worker process unpacks the FMU into a folder of its own; closing the pool ends
    the workers so that they remove it."""
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path))
    tr = transcription({"terrain.height": 40.0, "solver.intervals_per_phase": 3, "solver.workers": 2,
                        "solver.backend": "python"})
    assert isinstance(tr.integrator, ProcessIntegrator)
    tr.constraints(tr.guess(), derivatives=False)
    assert len(list(tmp_path.glob("towcable-fmu-*"))) == 3  # the main instance's and the two workers'
    close(tr)
    assert list(tmp_path.glob("towcable-fmu-*")) == []


def _solved_counting_integrations(monkeypatch, full_step_trials: int):
    """The paper's case solved cold in one pass, and the integrations it took."""
    monkeypatch.setattr(nlp, "FULL_STEP_TRIALS", full_step_trials)
    s = towcable.load_scenario("paper", {"terrain.height": 40.0, "solver.workers": 1})
    with CableFMU(towcable.fmu_build.build_fmu(s.cable.n_links), s.fmu_parameters(), s.fmu_start()) as fmu:
        out = solve_ocp(pickup_ocp(s, fmu), discretisation(s))
    assert len({r.iteration for r in out.ipopt.history}) == out.ipopt.iterations + 1  # one pass
    return out.ipopt, out.timing["evaluations"]


def test_after_a_full_step_the_next_trial_points_jacobian_comes_with_its_constraints(monkeypatch):
    """The same iterates bit for bit, and one integration fewer for each trial point that
    followed a full step and was accepted (IPOPT then asks for its Jacobian)."""
    fused, fused_integrations = _solved_counting_integrations(monkeypatch, nlp.FULL_STEP_TRIALS)
    plain, plain_integrations = _solved_counting_integrations(monkeypatch, -1)  # never: ls_trials >= 0
    assert plain.converged and np.array_equal(plain.z, fused.z) and plain.iterations == fused.iterations
    h = fused.history
    saved = sum(1 for before, now in zip(h, h[1:]) if before.ls_trials == 1 and not before.restoration
                and now.ls_trials == 1)
    assert saved >= 5
    assert fused_integrations == plain_integrations - saved


class _StubFMU:
    def __init__(self, name: str):
        self.name = name

    def factory(self, name: str):
        return lambda: _StubFMU(name)

    def set_tunable(self, values) -> None:
        pass

    def close(self) -> None:
        pass


class _FailingOrSlow:
    """A shooting interval that fails at once on the main FMU instance and takes 0.3 s on the others."""

    finished: list = []

    def __init__(self, fmu, controls=(), signals=(), steps=1, u=np.zeros(0)):
        self.fmu, self.controls, self.signals, self.steps, self.u = fmu, controls, signals, steps, u

    def integrate_batch(self, x0, u_a, u_b, h, sensitivities=True):
        if self.fmu.name == "main":
            raise FMUDiscard("outside the model's domain")
        time.sleep(0.3)
        self.finished.append(self.fmu.name)


def test_a_failed_block_is_raised_only_once_every_worker_thread_is_idle():
    """The next evaluation gives each FMU instance to a thread again: one still integrating
    the failed evaluation's block would share its instance with another thread."""
    integrator = ThreadIntegrator(_FailingOrSlow(_StubFMU("main")), 2)
    batch = Batch({}, np.zeros((4, 1)), np.zeros((4, 1)), np.zeros((4, 1)), np.ones(4))
    with pytest.raises(FMUDiscard):
        integrator.integrate([batch])
    assert _FailingOrSlow.finished == ["towcable-thread"]
    integrator.close()


def test_step_doubling_refines_until_the_tip_error_meets_the_tolerance():
    s = towcable.load_scenario("paper", {"terrain.height": 40.0, "solver.intervals_per_phase": 10,
                                         "solver.integration_tolerance": 1e-5})
    with CableFMU(towcable.fmu_build.build_fmu(6), s.fmu_parameters(), s.fmu_start()) as fmu:
        passes = []
        out = solve_ocp(pickup_ocp(s, fmu), discretisation(s), start=None,
                        on_pass=lambda tr: passes.append(tr.steps))
    assert out.integration_error <= 1e-5 and len(passes) >= 2
    assert passes == [passes[0] * 2 ** k for k in range(len(passes))]
    assert out.steps_per_interval == passes[-1]
    check = resimulate(s, out.plan)
    assert check.verified


def test_a_constraint_on_an_unknown_signal_is_refused_by_name(fmu_path):
    with CableFMU(fmu_path(1)) as fmu:
        phase = Phase(5.0, (5.0, 5.0), {}, [Constraint("tip", ["z_tip"], lambda y: (y[:, 0], np.ones_like(y)))])
        with pytest.raises(ValueError, match="tip: 'z_tip' is not a state, control or output of the model"):
            OCP(model=fmu, controls=("u_reel",), x_initial=fmu.x0, phases=[phase])
        event = Phase(5.0, (5.0, 5.0), {}, [], {}, {}, [Constraint("speed", ["v_tip"], lambda y: (y[:, 0], y))])
        with pytest.raises(ValueError, match="speed: 'v_tip' is not a state, control or output of the model"):
            OCP(model=fmu, controls=("u_reel",), x_initial=fmu.x0, phases=[event])
        jump = Phase(5.0, (5.0, 5.0), {}, [], {"omega[1]": "omega_after[1]"})
        with pytest.raises(ValueError, match=r"phase 1 jump 'omega\[1\]' -> 'omega_after\[1\]': a jump sets a state"):
            OCP(model=fmu, controls=("u_reel",), x_initial=fmu.x0, phases=[jump])


def test_multipliers_carry_over_only_to_the_same_terminal_and_event_constraints(paper_run):
    """Dropping the zero reel rate at the first capture and limiting its speed keeps the row
    count (3 terminal constraints become 2 and 1 event constraint) but not their meaning: the
    plan's point and multipliers must not be reused there."""
    plan = paper_run(40.0).plan
    same = transcription({"terrain.height": 40.0, "solver.mesh_tolerance": 0.0}, plan.steps_per_interval)
    other = transcription({"terrain.height": 40.0, "solver.mesh_tolerance": 0.0,
                           "pickup.0.reel_rate_at_capture": "free", "pickup.0.max_capture_speed": 40.0},
                          plan.steps_per_interval)
    assert (other.n, other.m) == (same.n, same.m)
    z, warm = same.point_from(plan)
    assert np.array_equal(z, plan.point.z) and warm is not None
    z, warm = other.point_from(plan)
    assert warm is None and not np.array_equal(z, plan.point.z)
    for tr in (same, other):
        close(tr)
