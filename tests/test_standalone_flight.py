"""The FMU on its own: driven by fmpy with nothing but the plan's reel table and the
targets as its parameters, it captures each payload itself at its state event, with the
same jump as the planner's capture map."""

import dataclasses

import numpy as np
import pytest

from fmpy import extract, instantiate_fmu, read_model_description

from towcable.problem.capture import capture_at
from towcable.fmu_build import build_fmu
from towcable.optimizer.plan import PhasePlan, Plan
from towcable.model.cable_fmu import CableFMU
from towcable.problem.scenario import ScenarioError
from towcable.planning.simulate import SimulationError, simulate
from towcable.planning.standalone import CAPTURE_RADIUS_M, fly_standalone, reel_table, target_parameters, tip_gap

RTOL = 1e-9  # CVode's; the flight's error shrinks with it (test below)
M_P = 50.0


def _event_rows(flight, k: int = 0) -> tuple[int, int]:
    """The rows just before and just after the capture of target k."""
    after = int(np.argmax(flight.trajectory["captured"] > k))
    assert flight.trajectory["time"][after - 1] == flight.trajectory["time"][after]
    return after - 1, after


def _state(flight, row: int, names: list[str]) -> np.ndarray:
    return np.array([flight.trajectory[name][row] for name in names])


@pytest.mark.slow
def test_fmu_alone_captures_both_targets_where_the_plan_does(impulsive_run):
    """Each capture at the tip's closest approach, within the capture radius, within a few
    milliseconds of the planned event; a tighter integration brings it closer."""
    run = impulsive_run
    coarse = fly_standalone(run.scenario, run.plan, rtol=RTOL)
    fine = fly_standalone(run.scenario, run.plan, rtol=RTOL / 10)
    for flight in (coarse, fine):
        assert flight.all_captured and max(flight.closest_approach_m) < CAPTURE_RADIUS_M
        assert flight.capture_time_s == pytest.approx(run.plan.event_times, abs=2e-3)
        assert flight.trajectory["m_captured"][-1] == M_P
    assert max(fine.closest_approach_m) < 0.5 * max(coarse.closest_approach_m)


def test_fmu_applies_the_planner_s_jump_at_its_capture_event(cable, impulsive_run):
    """The link rates after the FMU's own event are the capture map's at the state before it;
    every other state is held, and the payload rides on the tip."""
    run = impulsive_run
    flight = fly_standalone(run.scenario, run.plan, rtol=RTOL)
    pre, post = _event_rows(flight)
    fmu = cable(6, run.scenario.fmu_parameters(), equilibrium=False)
    x_pre, x_post = _state(flight, pre, fmu.state_names), _state(flight, post, fmu.state_names)
    _, jumped = capture_at(fmu, x_pre, M_P, "impulsive")
    omega = [i for i, name in enumerate(fmu.state_names) if name.startswith("omega[")]
    held = [i for i in range(fmu.nx) if i not in omega]
    assert np.max(np.abs(x_post[omega] - x_pre[omega])) > 1e-2  # the rates jump
    assert x_post[omega] == pytest.approx(jumped[omega], rel=1e-12, abs=1e-15)
    assert np.array_equal(x_post[held], x_pre[held])
    assert flight.trajectory["m_captured"][pre] == 0.0 and flight.trajectory["m_captured"][post] == M_P
    tip = np.array([flight.trajectory[k][pre] for k in ("x_tip", "h_tip", "vx_tip", "vh_tip")])
    target = run.scenario.pickup[0]
    assert abs(np.dot(tip[:2] - (target.x, target.h), tip[2:])) < 1e-6 * np.hypot(*tip[2:])  # closest approach


def test_paper_capture_event_adds_the_payload_with_the_states_continuous(paper_run):
    run = paper_run(0.0)
    flight = fly_standalone(run.scenario, run.plan, rtol=RTOL)
    pre, post = _event_rows(flight)
    names = [n for n in flight.trajectory.dtype.names if n.startswith(("theta[", "omega[", "l1"))]
    assert np.array_equal(_state(flight, pre, names), _state(flight, post, names))
    assert flight.trajectory["m_captured"][post] - flight.trajectory["m_captured"][pre] == M_P
    assert flight.all_captured and max(flight.closest_approach_m) < CAPTURE_RADIUS_M


def test_a_target_out_of_reach_is_not_captured_nor_any_after_it(paper_run):
    """Targets are taken in order: a first target 0.5 m above the tip's path is missed, and the
    second then waits for it."""
    run = paper_run(0.0)
    first = run.scenario.pickup[0]
    moved = run.scenario.replace({"pickup.0.h": first.h + 0.5})
    flight = fly_standalone(moved, run.plan, rtol=RTOL)
    assert flight.capture_time_s == (None, None) and flight.trajectory["m_captured"][-1] == 0.0
    assert flight.closest_approach_m[0] == pytest.approx(0.5, abs=0.05)


@pytest.mark.parametrize("kind", ["linear", "constant"])
def test_reel_table_reproduces_the_plan_s_control(kind):
    """fmpy interpolates the table linearly: a constant control's steps sit at repeated times."""
    u0, u1 = (np.array([1.0, -1.0, 2.0]), np.array([5.0, 3.0, 0.0])) if kind == "linear" else (
        np.array([1.0, -1.0]), np.array([5.0, 3.0]))
    x = np.zeros((3, 4))
    plan = Plan((PhasePlan(np.array([0.0, 1.0, 2.0]), x, u0), PhasePlan(np.array([2.0, 3.0, 5.0]), x, u1)), kind)
    t, u = reel_table(plan)
    probe = np.setdiff1d(np.linspace(0.0, 5.0, 997), [1.0, 2.0, 3.0])  # off the steps, where either side is right
    assert np.interp(probe, t, u) == pytest.approx(plan.control(probe), abs=1e-12)


@pytest.mark.parametrize("impulsive", [True, False])
def test_capture_event_tells_the_importer_whether_the_states_jumped(fmu_path, impulsive):
    """Raw FMI calls, as any importer makes them: a target at the tip of the towed cable is
    captured at the event that ends initialization; valuesOfContinuousStatesChanged is
    set exactly when the rates jump."""
    probe = CableFMU(fmu_path(6))
    x_tip, h_tip = probe.outputs_at(probe.x0, np.zeros(3), ["x_tip", "h_tip"])
    probe.close()
    md = read_model_description(str(fmu_path(6)))
    fmu = instantiate_fmu(extract(str(fmu_path(6))), md, fmi_type="ModelExchange")
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.setInteger([vr["target_n"]], [1])
    fmu.setReal([vr["target_x[1]"], vr["target_h[1]"], vr["target_m[1]"]], [x_tip, h_tip, M_P])
    fmu.setBoolean([vr["target_impulsive[1]"]], [impulsive])
    fmu.exitInitializationMode()
    omega = [vr[f"omega[{j}]"] for j in range(1, 7)]
    before = fmu.getReal(omega)
    (_, _, _, states_changed, _, _) = fmu.newDiscreteStates()
    after = fmu.getReal(omega)
    assert fmu.getInteger([vr["captured"]]) == [1] and fmu.getReal([vr["m_captured"]]) == [M_P]
    assert bool(states_changed) == impulsive and (before != after) == impulsive
    fmu.terminate()
    fmu.freeInstance()


def test_target_parameters_name_each_pickup_and_refuse_more_than_the_fmu_holds(paper_run):
    s = paper_run(0.0).scenario
    values = target_parameters(s)
    assert values["target_n"] == 2 and values["target_m[1]"] == M_P and values["target_impulsive[1]"] is False
    assert (values["target_x[2]"], values["target_h[2]"]) == (s.pickup[1].x, s.pickup[1].h)
    many = dataclasses.replace(s, pickup=s.pickup[:1] * 9)
    with pytest.raises(ScenarioError, match="pickup: 9 pickups, but the FMU captures at most 8"):
        target_parameters(many)


def test_fmu_refuses_a_capture_radius_that_is_not_positive(fmu_path):
    with pytest.raises(Exception, match=r"capture_radius = 0 is not allowed: .* \(0, inf\)"):
        CableFMU(fmu_path(6), {"capture_radius": 0.0})


def test_a_plan_of_another_problem_is_refused_naming_it(paper_run):
    three_links = dataclasses.replace(paper_run(0.0).scenario, cable=dataclasses.replace(paper_run(0.0).scenario.cable,
                                                                                         n_links=3))
    with pytest.raises(ValueError, match=r"plan: 2 phases of 18 states do not fit the scenario \(2 pickups, 12 states "
                                         r"for 3 links\)"):
        fly_standalone(three_links, paper_run(0.0).plan)


def test_a_simulation_beyond_its_wall_time_cap_stops_and_says_so(paper_run):
    run = paper_run(0.0)
    t, u = reel_table(run.plan)
    start = {**run.scenario.fmu_parameters(), **run.scenario.fmu_start()}
    with pytest.raises(SimulationError, match=r"stopped at t = .* s of 32.8 s: it took more than 0.05 s of wall time"):
        simulate(build_fmu(6), 6, start, t, u, float(t[-1]), rtol=1e-10, max_wall_s=0.05)


def _tip_series(t, x, h):
    series = np.zeros(len(t), dtype=[("time", float), ("x_tip", float), ("h_tip", float)])
    series["time"], series["x_tip"], series["h_tip"] = t, x, h
    return series


def test_tip_gap_is_the_largest_tip_distance_at_the_flight_s_times_with_event_rows_once():
    t = np.array([0.0, 1.0, 1.0, 2.0, 3.0])  # an event at 1 s: its time twice, before and after it
    reference = _tip_series(t, np.array([0.0, 40.0, 41.0, 81.0, 121.0]), np.full(5, 10.0))
    flight = _tip_series(np.array([0.5, 1.0, 1.0, 2.5]), np.array([20.5, 40.0, 41.0, 104.0]),
                         np.array([10.0, 10.0, 10.0, 14.0]))
    assert tip_gap(flight, reference) == pytest.approx(5.0)  # at 2.5 s: 3 m ahead, 4 m above
    assert tip_gap(flight, reference, before=2.0) == pytest.approx(0.0, abs=1e-12)  # the rows after the event


def test_tip_gap_names_what_its_trajectories_lack():
    t = np.array([0.0, 1.0])
    good = _tip_series(t, t, t)
    with pytest.raises(ValueError, match="the reference has no column h_tip"):
        tip_gap(good, good[["time", "x_tip"]])
    with pytest.raises(ValueError, match="the flight has no rows"):
        tip_gap(good[:0], good)
    with pytest.raises(ValueError, match="the flight has no row at or before -1 s"):
        tip_gap(good, good, before=-1.0)
