"""The verifier's compiled adaptive integrator: exact on an oscillator with a known
solution, and in agreement with fmpy's CVode (the FMI tool of record) on a paper plan;
what the verifier refuses, and the re-plan where it finds the tip below the clearance."""

import dataclasses
from pathlib import Path

import numpy as np
import pytest

import towcable
from towcable.fmi import FMUError, FMUInstance
from towcable.fmi.integrator import ControlTable, integrate
from towcable.fmu_build import build_fmu, build_model_fmu
from towcable.model import VariableTable
from towcable.model.cable_fmu import CableFMU
from towcable.report import summary_text, verdict_text
from towcable.planning.simulate import simulate
from towcable.planning.verify import below_clearance, limits_broken, resimulate

SPRING_MASS = Path(__file__).parent / "models" / "spring_mass"


def test_oscillator_with_a_linear_control_follows_its_closed_form():
    """x'' = -k x + ux with ux = a + b t (linear between two nodes, a kink at the middle one):
    x(t) = (a + b t) / k + c1 cos(w t) + c2 sin(w t) on each piece."""
    k, a, b = 0.5, 0.3, -0.2
    w = np.sqrt(k)
    with FMUInstance(build_model_fmu(SPRING_MASS, "SpringMass")) as fmu:
        fmu.initialize({"k": k})
        x0 = np.array([1.0, 0.0, 0.0, 0.0])
        t = np.linspace(0.0, 6.0, 31)
        table = ControlTable(("ux", "uy"), np.array([0.0, 6.0, 12.0]), np.array([[a, 0.0], [a + 6 * b, 0.0],
                                                                               [0.0, 0.0]]))
        inputs = np.zeros(fmu.nu)
        inputs[fmu.input_names.index("a_g")] = 0.0
        states, evaluations = integrate(fmu, x0, t, table, inputs, 1e-12)
    c1 = x0[0] - a / k
    c2 = (x0[2] - b / k) / w
    exact = (a + b * t) / k + c1 * np.cos(w * t) + c2 * np.sin(w * t)
    assert states[:, 0] == pytest.approx(exact, abs=1e-9)
    assert states[:, 1] == pytest.approx(0.0, abs=1e-12)
    assert 0 < evaluations < 20_000


def staircase(ph, kind: str, step: float = 0.005) -> tuple[np.ndarray, np.ndarray]:
    """The control as fmpy's input table: steps carrying its mean over each 5 ms (the
    midpoint value, exact for a linear control), times from the phase start."""
    edges = np.linspace(ph.t[0], ph.t[-1], int(np.ceil(ph.duration / step)) + 1)
    mids = ph.control(0.5 * (edges[:-1] + edges[1:]), kind)
    return np.repeat(edges, 2)[1:-1] - ph.t[0], np.repeat(mids, 2)


@pytest.mark.slow
def test_verifier_agrees_with_fmpy_cvode_on_a_paper_plan(paper_run):
    run = paper_run(40.0)
    s, plan, ours = run.scenario, run.plan, run.trajectory
    table = VariableTable(6)
    x = plan.phases[0].x[0]
    mass = s.body.mass
    for p, (ph, pk) in enumerate(zip(plan.phases, s.pickup)):
        values = {**s.fmu_parameters(), "m_end": mass, "start_at_equilibrium": False,
                  **dict(zip(table.state_names, map(float, x)))}
        cvode = simulate(build_fmu(6), 6, values, *staircase(ph, plan.control_kind), ph.duration,
                         output_interval=0.02, rtol=1e-10)
        mine = ours[(ours["time"] >= ph.t[0] - 1e-9) & (ours["time"] <= ph.t[-1] + 1e-9)]
        mine = mine[np.r_[True, np.diff(mine["time"]) > 0]]  # the phase's own samples, once each
        for name in ("x_tip", "h_tip"):
            assert np.max(np.abs(np.interp(cvode["time"] + ph.t[0], mine["time"], mine[name]) - cvode[name])) < 1e-3
        x = np.array([cvode[name][-1] for name in table.state_names])
        mass += pk.payload_mass


def test_a_plan_that_reels_in_the_whole_link_stops_where_the_link_vanishes(fmu_path):
    """l1 = 100 m - 2.5 m/s^2 t^2 reaches 0 at t = sqrt(40) s = 6.3246 s: the integrator
    stops there with a message naming the time, never past it."""
    with CableFMU(fmu_path(2)) as fmu:
        x0 = fmu.x0.copy()
        table = ControlTable(("u_reel",), np.array([0.0, 20.0]), np.array([[-5.0], [-5.0]]))
        with pytest.raises(FMUError, match=r"the integrator \(.* at t = 6\.32"):
            integrate(fmu, x0, np.linspace(0.0, 20.0, 11), table, np.zeros(fmu.nu), 1e-10)


def test_integrator_refuses_tables_that_do_not_fit(fmu_path):
    with CableFMU(fmu_path(2)) as fmu:
        good = ControlTable(("u_reel",), np.array([0.0, 1.0]), np.zeros((2, 1)))
        with pytest.raises(ValueError, match="x0 has 3 values; the FMU has 10 states"):
            integrate(fmu, np.zeros(3), np.array([0.0, 1.0]), good, np.zeros(fmu.nu), 1e-8)
        bad = ControlTable(("u_reel",), np.array([0.0, 1.0]), np.zeros((2, 1)), constant=True)
        with pytest.raises(ValueError, match="2 rows of values for 2 nodes \\(one per interval expected\\)"):
            integrate(fmu, fmu.x0, np.array([0.0, 1.0]), bad, np.zeros(fmu.nu), 1e-8)
        with pytest.raises(ValueError, match="t_out must hold at least one time"):
            integrate(fmu, fmu.x0, np.array([]), good, np.zeros(fmu.nu), 1e-8)


def test_a_plan_that_breaks_a_limit_it_was_not_made_for_is_not_verified(paper_run):
    """The paper's plan at h_t = 0 m crosses the first target at about 42 m/s and peaks at
    about 1.7 kN: checked against tighter limits than it was planned for, it fails them."""
    run = paper_run(0.0)
    check = resimulate(run.scenario, run.plan)
    assert check.verified and not limits_broken(run.scenario, check.trajectory, check.captures)
    tight = run.scenario.replace({"pickup.0.max_capture_speed": 40.0, "solver.tension_max": 1500.0})
    again = resimulate(tight, run.plan)
    assert not again.verified
    broken = limits_broken(tight, again.trajectory, again.captures)
    assert [b.split(":")[0] for b in broken] == ["solver.tension_max", "pickup.0.max_capture_speed"]
    peak = float(np.max(again.trajectory["tension"]))
    assert f"link 1 carries {peak:.0f} N" in broken[0] and "above 1500 N" in broken[0]
    assert list(again.failures) == broken
    unverified = dataclasses.replace(run.summary, verified=False, failures=tuple(broken))
    assert verdict_text(unverified).startswith("NOT VERIFIED: solver.tension_max: link 1 carries")


def test_a_link_below_the_tension_margin_is_named_with_its_tension_and_time(paper_run):
    """The verifier looks at every link along the whole re-simulated plan, not only the
    tow point: a margin above the plan's lowest link tension fails it, naming that link."""
    run = paper_run(0.0)
    check = resimulate(run.scenario, run.plan)
    tensions = np.column_stack([check.trajectory[f"tension_link[{j}]"] for j in range(1, 7)])
    k, link = np.unravel_index(np.argmin(tensions), tensions.shape)
    assert check.min_tension_N == tensions[k, link] > run.scenario.solver.tension_min
    margin = float(tensions[k, link]) + 50.0
    again = resimulate(run.scenario.replace({"solver.tension_min": margin}), run.plan)
    assert not again.verified and len(again.failures) == 1
    assert again.failures[0] == (f"solver.tension_min: link {link + 1} carries {tensions[k, link]:.1f} N at "
                                 f"t = {check.trajectory['time'][k]:.2f} s, below {margin:g} N")


def test_a_tip_below_the_clearance_is_named_with_where_and_by_how_much(paper_run):
    run = paper_run(40.0)
    check = resimulate(run.scenario.replace({"terrain.clearance": 1.5}), run.plan)
    assert not check.verified and len(check.failures) == 1
    assert check.failures[0].startswith(f"terrain.clearance: the tip passes {check.min_clearance_m:.3f} m above the "
                                        "terrain at x = ")
    assert check.failures[0].endswith("(at least 1.5 m above)")


def test_the_breaking_load_is_the_full_sections_unless_given_and_bounds_every_link(paper_run):
    s = paper_run(0.0).scenario
    assert s.cable.breaking_load_N == pytest.approx(1.77e9 * np.pi * 0.002 ** 2 / 4)  # 5.56 kN for 2 mm
    peak = paper_run(0.0).summary.peak_tension_N
    weak = s.replace({"cable.breaking_load": 0.9 * peak})
    check = resimulate(weak, paper_run(0.0).plan)
    assert [f.split(":")[0] for f in check.failures] == ["cable.breaking_load"]
    assert f"carries {peak:.0f} N" in check.failures[0]


@pytest.mark.slow
def test_a_plan_below_the_clearance_between_path_points_is_planned_again_on_more_steps():
    """Twelve intervals of two RK4 steps over the 40 m hill hold the clearance only at their
    points: the re-simulated tip dips below between them (by about 0.12 m), and the solve
    plans again with four steps, which the re-simulation verifies."""
    s = towcable.load_scenario("paper", {"terrain.height": 40.0, "solver.intervals_per_phase": 12,
                                         "solver.steps_per_interval": 2, "solver.mesh_tolerance": 0.0})
    first = towcable.solve(s, verify=False)
    assert below_clearance(s, resimulate(s, first.plan).min_clearance_m)
    run = towcable.solve(s, warm_start=first.plan)
    assert run.verified and run.summary.path_resolves == 1 and run.summary.rk4_steps_per_interval == 4
    assert run.summary.min_clearance_m >= s.terrain.clearance - 0.01
    assert "re-planned 1 time(s) with the RK4 steps doubled" in summary_text(run.summary)
    assert run.summary.stages[-1].name.startswith("re-plan 1 for the path constraints")
