"""The Python API is the contract scripts rely on: README's example runs, plans and
results round-trip through their dicts, and the lower layers stand without the application."""

import dataclasses
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import towcable
import towcable.problem.scenario
from towcable.optimizer.plan import PhaseDuals, PhasePlan, Plan, secant

README = Path(__file__).resolve().parents[1] / "README.md"
SCENARIOS_PAGE = Path(__file__).resolve().parents[1] / "docs" / "scenarios.md"


def readme_example() -> str:
    text = README.read_text()
    section = text[text.index("## Scripting"):]
    section = section[:section.index("\n## ", 1)]
    return "\n".join(re.findall(r"```python\n(.*?)```", section, re.S))


@pytest.mark.slow
def test_readme_scripting_example_runs_and_warm_starts_its_neighbour():
    namespace: dict = {}
    exec(compile(readme_example(), "README.md", "exec"), namespace)
    run, neighbour = namespace["run"], namespace["neighbour"]
    assert run.verified and neighbour.verified
    assert neighbour.scenario.terrain.height == 50.0
    assert neighbour.summary.iterations < run.summary.iterations
    assert neighbour.J > run.J  # a higher hill costs more (Fig. 3)
    on_steel, flight = namespace["on_steel"], namespace["flight"]
    assert on_steel.summary.elastic.peak_tension_N > run.summary.peak_tension_N
    assert flight.all_captured and flight.capture_time_s == pytest.approx(run.plan.event_times, abs=2e-3)
    guided, baseline = namespace["guided"], namespace["baseline"]
    assert guided.all_captured and not guided.summary.ground_strike and not baseline.all_captured
    assert max(guided.summary.miss_m) < 0.5 and min(baseline.summary.miss_m) > 5.0


def two_phase_plan(kind: str) -> Plan:
    u0 = np.array([1.0, -1.0, 2.0]) if kind == "linear" else np.array([1.0, -1.0])
    u1 = np.array([5.0, 3.0, 0.0]) if kind == "linear" else np.array([5.0, 3.0])
    x = np.zeros((3, 4))
    return Plan((PhasePlan(np.array([0.0, 1.0, 2.0]), x, u0), PhasePlan(np.array([2.0, 3.0, 5.0]), x, u1)), kind)


def test_plan_control_is_vectorised_for_linear_and_constant_control():
    linear = two_phase_plan("linear")
    assert linear.control([0.0, 0.5, 2.0, 2.5, 4.0, 5.0]) == pytest.approx([1.0, 0.0, 2.0, 4.0, 1.5, 0.0])
    assert linear.control(2.0) == 2.0  # an event belongs to the phase it ends
    constant = two_phase_plan("constant")
    assert constant.control([0.0, 0.99, 1.0, 2.0, 2.01, 3.5, 5.0]) == pytest.approx([1, 1, -1, -1, 5, 3, 3])
    assert linear.event_times == (2.0, 5.0) and constant.intervals == (2, 2)


def test_plan_rejects_controls_that_do_not_fit_its_mesh():
    with pytest.raises(ValueError, match="phase 0: a linear control over 2 intervals has 3 values, got 2"):
        Plan((two_phase_plan("constant").phases[0],), "linear")


@pytest.mark.parametrize("steps", [-1, 2.5])
def test_plan_rejects_rk4_steps_that_are_not_a_count(steps):
    plan = two_phase_plan("linear")
    with pytest.raises(ValueError, match=r"steps_per_interval = .*: allowed values are whole numbers >= 0"):
        Plan(plan.phases, "linear", None, (), steps)


def test_the_secant_of_two_plans_on_one_nlp_moves_the_later_on_by_the_ratio_of_their_step(paper_run):
    later = paper_run(40.0).plan
    pt = later.point
    rng = np.random.default_rng(3)
    dz, dl = rng.normal(size=pt.z.shape), rng.normal(size=pt.multipliers_g.shape)
    earlier = dataclasses.replace(
        later, point=dataclasses.replace(pt, z=pt.z - dz, multipliers_g=pt.multipliers_g - dl,
                                         multipliers_lower=pt.multipliers_lower + 1.0),
        phases=tuple(dataclasses.replace(ph, t=0.9 * ph.t, x=ph.x - 1.0,
                                         duals=dataclasses.replace(ph.duals, state_upper=ph.duals.state_upper + 2.0))
                     for ph in later.phases))
    ahead = secant(earlier, later, 0.5)
    assert np.allclose(ahead.point.z, pt.z + 0.5 * dz, rtol=0, atol=1e-12)
    assert np.allclose(ahead.point.multipliers_g, pt.multipliers_g + 0.5 * dl, rtol=0, atol=1e-12)
    assert np.allclose(ahead.point.multipliers_lower, np.maximum(pt.multipliers_lower - 0.5, 0.0), rtol=0, atol=1e-12)
    for mine, theirs in zip(ahead.phases, later.phases):
        assert np.allclose(mine.t, 1.05 * theirs.t, rtol=1e-15) and np.allclose(mine.x, theirs.x + 0.5)
        assert np.allclose(mine.duals.state_upper, np.maximum(theirs.duals.state_upper - 1.0, 0.0), rtol=0, atol=1e-12)
        assert np.array_equal(mine.u, theirs.u)
    assert ahead.steps_per_interval == later.steps_per_interval and ahead.point.hessian == pt.hessian


def test_plans_of_other_nlps_have_no_secant(paper_run):
    later = paper_run(40.0).plan
    first = later.phases[0]
    bent = dataclasses.replace(first, t=first.t[0] + (first.t - first.t[0]) ** 1.1 / first.duration ** 0.1)
    assert secant(dataclasses.replace(later, phases=(bent, *later.phases[1:])), later, 1.0) is None  # other mesh
    assert secant(dataclasses.replace(later, point=None), later, 1.0) is None
    assert secant(paper_run(0.0).plan, later, 1.0) is None  # no terrain constraint: other multipliers
    other_m = dataclasses.replace(later.point, m=later.point.m + 1)
    assert secant(dataclasses.replace(later, point=other_m), later, 1.0) is None


@pytest.mark.parametrize("earlier, ratio, message", [
    ("a plan", 1.0, "secant: earlier must be a Plan, got str"),
    (None, float("nan"), "secant: ratio = nan: must be a finite number"),
    (None, "1", "secant: ratio = '1': must be a finite number"),
])
def test_secant_names_what_it_was_given_instead_of_plans_or_a_ratio(paper_run, earlier, ratio, message):
    later = paper_run(40.0).plan
    with pytest.raises((TypeError, ValueError), match=re.escape(message)):
        secant(later if earlier is None else earlier, later, ratio)


def test_plan_and_run_result_round_trip_through_their_dicts(paper_run):
    run = paper_run(40.0)
    plan = Plan.from_dict(run.plan.to_dict())
    t = np.linspace(0.0, run.plan.event_times[-1], 301)
    assert np.array_equal(plan.control(t), run.plan.control(t))
    assert np.array_equal(plan.point.z, run.plan.point.z)
    for mine, theirs in zip(plan.phases, run.plan.phases):
        assert mine.duals.to_dict() == theirs.duals.to_dict()
    again = towcable.RunResult.from_dict(run.to_dict())
    assert again.summary == run.summary and again.scenario == run.scenario
    assert np.array_equal(again.trajectory["x_tip"], run.trajectory["x_tip"])


def test_scenario_round_trips_and_overrides_are_checked():
    s = towcable.load_scenario("paper", {"terrain.height": 40, "pickup.1.payload_mass": 20.0})
    assert s.terrain.height == 40.0 and s.pickup[1].payload_mass == 20.0
    assert towcable.Scenario.from_dict(s.to_dict()) == s
    with pytest.raises(towcable.ScenarioError, match="terrain.height = -5.0 is out of range"):
        s.replace({"terrain.height": -5})
    with pytest.raises(AttributeError):
        s.terrain.height = 3.0  # frozen


def run_python(code: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=cwd)


def test_folders_install_as_towcable_subpackages_only(tmp_path):
    for name in ("model", "optimizer", "fmu_build", "fmi"):
        r = run_python(f"import {name}", tmp_path)
        assert r.returncode != 0 and "No module named" in r.stderr, name
        assert run_python(f"import towcable.{name}", tmp_path).returncode == 0, name


def test_lower_layers_import_without_the_application(tmp_path):
    code = ("import sys, towcable.optimizer.ocp_solver, towcable.fmu_build, towcable.model.cable_fmu; "
            "print(sorted(m for m in sys.modules if m.startswith('towcable.')))")
    r = run_python(code, tmp_path)
    assert r.returncode == 0, r.stderr
    loaded = eval(r.stdout)
    lower = ("towcable.fmi", "towcable.model", "towcable.fmu_build", "towcable.optimizer")
    package = {"towcable.base", "towcable.base.version"}  # what `import towcable` loads: its version alone
    assert all(m.startswith(lower) or m in package for m in loaded), loaded


def test_docs_scenario_reference_is_the_scenario_definition():
    assert towcable.problem.scenario.reference_table() in SCENARIOS_PAGE.read_text()


@pytest.mark.parametrize("kind", ["linear", "constant"])
def test_the_rest_of_a_plan_keeps_its_control_and_states(kind):
    plan = two_phase_plan(kind)
    rest = plan.after(0.5)
    assert rest.event_times == plan.event_times and rest.phases[0].t[0] == 0.5
    t = np.linspace(0.5, 5.0, 46)
    assert rest.control(t) == pytest.approx(plan.control(t))
    later = plan.after(2.5)
    assert len(later.phases) == 1 and later.control(4.0) == plan.control(4.0)


@pytest.mark.parametrize("t", [1.2, 1.8])  # in the first and the second half of an interval
def test_the_rest_of_a_constant_control_keeps_one_bound_multiplier_per_control_value(t):
    """A constant control's rest keeps the interval holding t whole, and with it that
    interval's bound multipliers: one per control value, as the NLP point needs."""
    nodes = np.array([0.0, 1.0, 2.0, 3.0])
    lower, upper = np.array([[10.0], [20.0], [30.0]]), np.array([[1.0], [2.0], [3.0]])
    duals = PhaseDuals(np.zeros((4, 2)), nodes[1:], np.zeros((3, 1)), np.zeros((4, 2)), np.zeros((4, 2)),
                       lower, upper, np.zeros(1), np.zeros(2))
    plan = Plan((PhasePlan(nodes, np.zeros((4, 2)), np.array([1.0, -1.0, 2.0]), duals),), "constant")
    rest = plan.after(t).phases[0]
    assert rest.u.tolist() == [-1.0, 2.0]
    assert rest.duals.control_lower.tolist() == [[20.0], [30.0]] and rest.duals.control_upper.tolist() == [[2.0], [3.0]]


def test_the_rest_of_a_plan_from_an_event_begins_with_the_next_phase():
    rest = two_phase_plan("linear").after(2.0)
    assert len(rest.phases) == 1 and rest.phases[0].t[0] == 2.0 and rest.phases[0].intervals == 2


def test_solve_names_what_it_was_given_instead_of_a_scenario_or_a_plan():
    with pytest.raises(TypeError, match="scenario must be a towcable.Scenario .* got str"):
        towcable.solve("paper")
    with pytest.raises(TypeError, match="warm_start must be a Plan or the path of a run log, got dict"):
        towcable.solve(towcable.load_scenario(), warm_start={})
