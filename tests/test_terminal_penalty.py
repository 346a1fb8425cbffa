"""Terminal conditions made soft (the guidance's fallback): weight * residual^2 in the cost
at a phase's end node. Its gradient matches central differences, its Hessian is the
Gauss-Newton 2 w dr^T dr, and its optimum comes within the penalty's reach of the hard one."""

import numpy as np
import pytest

import towcable
from nlp_checks import derivatives_and_differences
from towcable.optimizer.ocp import OCP, Penalty, Phase
from towcable.optimizer.ocp_solver import solve_ocp
from towcable.optimizer.transcription import Transcription
from towcable.problem.pickup import discretisation, ipopt_options, pickup_ocp


def dense(tr, values):
    rows, cols = tr.hessian_structure()
    H = np.zeros((tr.n, tr.n))
    np.add.at(H, (rows, cols), values)
    return H + np.tril(H, -1).T


@pytest.fixture
def soft_and_hard(cable, paper_run):
    run = paper_run(0.0)
    fmu = cable(6)
    disc = discretisation(run.scenario, intervals=4)
    trs = [Transcription(pickup_ocp(run.scenario, fmu, soft_first=soft), disc, 4) for soft in (True, False)]
    z, _ = trs[0].point_from(run.plan)
    layout = trs[0].layout
    z[layout.node_columns(int(layout.node_start[1]))] *= 1.0 + 1e-3  # off the solution: the penalties are not zero
    yield (*trs, z)
    for tr in trs:
        tr.close()


def test_the_first_phase_has_penalties_instead_of_terminal_constraints(soft_and_hard):
    soft, hard, _ = soft_and_hard
    assert [p.name for p in soft.ocp.phases[0].penalties] == [c.name for c in hard.ocp.phases[0].terminal]
    names = [[c.name for c in tr.ocp.phases[1].terminal] for tr in (soft, hard)]
    assert not soft.ocp.phases[0].terminal and names[0] == names[1] and not soft.ocp.phases[1].penalties
    assert soft.m == hard.m - len(hard.ocp.phases[0].terminal)


def test_the_penalised_cost_gradient_matches_central_differences(soft_and_hard):
    soft, _, z = soft_and_hard
    penalties = sum(term.weight * term.residual * term.residual for term in soft.cost.penalty_terms(z, False))
    assert penalties > 1.0  # the residuals matter at this point
    _, _, grad, fd_grad = derivatives_and_differences(soft, z)
    free = soft.layout.states  # the initial node is fixed
    assert grad[free:] == pytest.approx(fd_grad[free:], rel=1e-5, abs=1e-5 * np.abs(grad).max())


def test_the_penalties_add_their_gauss_newton_hessian(soft_and_hard):
    soft, hard, z = soft_and_hard
    extra = dense(soft, soft.cost_hessian(z)) - dense(hard, hard.cost_hessian(z))
    zcols = soft.constraint_rows.terminal[0].point.columns
    expected = np.zeros((soft.n, soft.n))
    for k, term in enumerate(soft.cost.penalty_terms(z, False)):
        dr = np.zeros(len(zcols))
        for i, c in enumerate(zcols):
            h = 1e-6 * max(1.0, abs(z[c]))
            zp, zm = z.copy(), z.copy()
            zp[c] += h
            zm[c] -= h
            dr[i] = (soft.cost.penalty_terms(zp, False)[k].residual
                     - soft.cost.penalty_terms(zm, False)[k].residual) / (2 * h)
        expected[np.ix_(zcols, zcols)] += 2 * term.weight * np.outer(dr, dr)
    assert extra == pytest.approx(expected, rel=1e-5, abs=1e-6 * np.abs(expected).max())


def test_the_soft_optimum_comes_within_the_penaltys_reach_of_the_hard_one(cable, paper_run):
    run = paper_run(0.0)
    s, fmu = run.scenario, cable(6)
    soft = solve_ocp(pickup_ocp(s, fmu, soft_first=True), discretisation(s), ipopt_options(s), start=run.plan)
    assert soft.ipopt.converged
    tip = fmu.outputs_at(soft.plan.phases[0].x[-1], np.zeros(fmu.nu), ["x_tip", "h_tip", "l1_dot"])
    miss = np.hypot(tip[0] - s.pickup[0].x, tip[1] - s.pickup[0].h)
    assert miss < 0.01 and abs(tip[2]) < 0.1  # a 1 cm miss would cost 10 m^2/s^3 of the penalty
    hard = solve_ocp(pickup_ocp(s, fmu), discretisation(s), ipopt_options(s), start=run.plan)
    assert soft.J <= hard.J * (1 + 1e-6) and soft.J == pytest.approx(hard.J, rel=0.05)


def test_a_penalty_without_a_positive_weight_is_refused(cable):
    s = towcable.load_scenario("paper")
    ocp = pickup_ocp(s, cable(6))
    bad = Penalty("x_tip", ["x_tip"], lambda y: (y[:, 0], np.ones_like(y)), 0.0)
    phases = [Phase(1.0, (0.5, 2.0), penalties=[bad])]
    with pytest.raises(ValueError, match="weight = 0"):
        OCP(model=ocp.model, controls=ocp.controls, x_initial=ocp.x_initial, phases=phases)
