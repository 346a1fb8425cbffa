"""The multiple-shooting NLP: exact derivatives, a known optimum, the paper's cases."""

import json
import math

import numpy as np
import pytest

from towcable.optimizer.nlp import solve
from towcable.optimizer.transcription import OCP, Constraint, Phase, Transcription
from towcable import scenario
from towcable.pickup import build, phase_grids
from towcable.solve import run
from towcable.verify import resimulate


def small_instance(control="linear"):
    s = scenario.load(overrides={"cable.n_links": 2, "solver.intervals_per_phase": 3, "solver.control": control,
                                 "terrain.height": 40.0, "cable.l1_initial": 100.0, "solver.workers": 1})
    return build(s)


@pytest.mark.parametrize("control", ["linear", "constant"])
def test_nlp_gradient_and_constraint_jacobian_match_finite_differences(control):
    tr, fmu = small_instance(control)
    rng = np.random.default_rng(0)
    z = tr.guess()
    z[tr.n_nodes * tr.nx:tr.T0] = rng.uniform(-0.5, 0.5, tr.T0 - tr.n_nodes * tr.nx)
    tr.evaluate(z)
    J = np.zeros((tr.m, tr.n))
    np.add.at(J, (tr.rows, tr.cols), tr.jac)
    grad = tr.gradient(z)
    for c in range(tr.n):
        if c < tr.nx:
            continue  # the initial node is fixed
        h = 1e-6 * max(1.0, abs(z[c]))
        zp, zm = z.copy(), z.copy()
        zp[c] += h
        zm[c] -= h
        tr.evaluate(zp)
        gp = tr.g.copy()
        tr.evaluate(zm)
        fd = (gp - tr.g) / (2 * h)
        assert np.linalg.norm(J[:, c] - fd) <= 1e-6 * max(np.linalg.norm(fd), 1e-6), f"column {c}"
        assert grad[c] == pytest.approx((tr.objective(zp) - tr.objective(zm)) / (2 * h), rel=1e-6, abs=1e-9)
    fmu.close()


def test_reel_double_integrator_reaches_the_closed_form_optimum(fmu_path):
    """l1'' = u: moving l1 by D in fixed time T at rest at both ends costs 12 D^2 / T^3."""
    from towcable.model.cable_fmu import CableFMU

    fmu = CableFMU(fmu_path(1))
    x0 = fmu.x0.copy()
    D, T = 20.0, 10.0
    target = x0[-2] + D
    phase = Phase(4, T, (T, T), {}, [
        Constraint("l1", ["l1"], lambda y: (y[0] - target, np.ones(1))),
        Constraint("l1_dot", ["l1_dot"], lambda y: (y[0], np.ones(1))),
    ])
    tr = Transcription(OCP(fmu=fmu, control="u_reel", x_initial=x0, phases=[phase], steps_per_interval=2))
    res = solve(tr, tr.guess(), tolerance=1e-10)
    assert res.converged
    assert tr.objective(res.z) == pytest.approx(12 * D ** 2 / T ** 3, rel=1e-7)
    u = res.z[tr.u0[0]:tr.u0[0] + 5]
    assert u == pytest.approx(6 * D / T ** 2 - 12 * D / T ** 3 * np.linspace(0, T, 5), abs=1e-6)
    fmu.close()


@pytest.mark.parametrize("height", [0.0, 40.0])
def test_paper_scenario_converges_and_verifies(tmp_path, height):
    s = scenario.load(overrides={"terrain.height": height})
    code = run(s, tmp_path / "summary.json", tmp_path, quiet=True)
    out = json.loads((tmp_path / "summary.json").read_text())
    assert code == 0 and out["verified"] and out["status"] == "converged"
    assert max(out["miss_m"]) < 0.1
    assert out["min_clearance_m"] >= 0.99
    assert len(out["event_times"]) == 2 and out["event_times"][0] < out["event_times"][1]
    for key in ("J", "iterations", "wall_s", "peak_tension_N", "max_deflection_m"):
        assert math.isfinite(out[key])
    if height == 0.0:
        assert out["max_deflection_m"] == pytest.approx(73.0, abs=3.0)  # paper: about 73 m
    for name in ("controls.png", "tension.png", "cable_shapes.png"):
        assert (tmp_path / name).stat().st_size > 10_000


def test_piecewise_constant_control_plan_verifies(tmp_path):
    s = scenario.load(overrides={"solver.control": "constant"})
    assert run(s, tmp_path / "summary.json", tmp_path, quiet=True) == 0
    out = json.loads((tmp_path / "summary.json").read_text())
    assert out["verified"] and max(out["miss_m"]) < 0.1


def test_default_mesh_is_fine_enough():
    costs = []
    for intervals in (20, 40):
        s = scenario.load(overrides={"terrain.height": 40.0, "solver.intervals_per_phase": intervals})
        tr, fmu = build(s)
        res = solve(tr, tr.guess(), s["solver"]["tolerance"])
        assert res.converged
        check = resimulate(fmu.path, s, phase_grids(tr, res.z), "linear", tr.ocp.x_initial)
        assert check["verified"]
        costs.append(tr.objective(res.z))
        fmu.close()
    assert abs(costs[1] - costs[0]) <= 0.01 * costs[0]


def test_worker_processes_give_the_serial_constraints_and_jacobian():
    s = scenario.load(overrides={"terrain.height": 40.0, "solver.intervals_per_phase": 5, "solver.workers": 1})
    serial, fmu = build(s)
    parallel, fmu2 = build(scenario.load(overrides={"terrain.height": 40.0, "solver.intervals_per_phase": 5,
                                                    "solver.workers": 2}))
    z = serial.guess()
    z[serial.n_nodes * serial.nx:serial.T0] = np.linspace(-1.0, 1.0, serial.T0 - serial.n_nodes * serial.nx)
    serial.evaluate(z)
    parallel.evaluate(z)
    assert np.array_equal(serial.g, parallel.g)
    assert np.array_equal(serial.jac, parallel.jac)
    parallel.close()
    fmu.close()
    fmu2.close()
