"""The FMU on its own: driven by fmpy with nothing but the plan's reel table and the
targets as its parameters, it captures each payload itself at its state event, with the
same jump as the planner's capture map."""

import dataclasses

import numpy as np
import pytest

from towcable.capture import capture_at
from towcable.model.cable_fmu import CableFMU
from towcable.scenario import ScenarioError
from towcable.standalone import CAPTURE_RADIUS_M, fly, reel_table, target_parameters

RTOL = 1e-9  # CVode's; the flight's error shrinks with it (test below)
M_P = 50.0


def _event_rows(flight, k: int = 0) -> tuple[int, int]:
    """The rows just before and just after the capture of target k."""
    after = int(np.argmax(flight.trajectory["captured"] > k))
    assert flight.trajectory["time"][after - 1] == flight.trajectory["time"][after]
    return after - 1, after


def _state(flight, row: int, names: list[str]) -> np.ndarray:
    return np.array([flight.trajectory[name][row] for name in names])


def test_fmu_alone_captures_both_targets_where_the_plan_does(impulsive_run):
    """Each capture at the tip's closest approach, within the capture radius, within a few
    milliseconds of the planned event; a tighter integration brings it closer."""
    run = impulsive_run
    coarse, fine = fly(run.scenario, run.plan, rtol=RTOL), fly(run.scenario, run.plan, rtol=RTOL / 10)
    for flight in (coarse, fine):
        assert flight.all_captured and max(flight.closest_approach_m) < CAPTURE_RADIUS_M
        assert flight.capture_time_s == pytest.approx(run.plan.event_times, abs=2e-3)
        assert flight.trajectory["m_captured"][-1] == M_P
    assert max(fine.closest_approach_m) < 0.5 * max(coarse.closest_approach_m)


def test_fmu_applies_the_planner_s_jump_at_its_capture_event(cable, impulsive_run):
    """The link rates after the FMU's own event are the capture map's at the state before it;
    every other state is held, and the payload rides on the tip."""
    run = impulsive_run
    flight = fly(run.scenario, run.plan, rtol=RTOL)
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
    flight = fly(run.scenario, run.plan, rtol=RTOL)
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
    flight = fly(moved, run.plan, rtol=RTOL)
    assert flight.capture_time_s == (None, None) and flight.trajectory["m_captured"][-1] == 0.0
    assert flight.closest_approach_m[0] == pytest.approx(0.5, abs=0.05)


def test_reel_table_reproduces_the_plan_s_control(paper_run):
    plan = paper_run(0.0).plan
    t, u = reel_table(plan)
    probe = np.linspace(plan.phases[0].t[0], plan.phases[-1].t[-1], 997)
    assert np.interp(probe, t, u) == pytest.approx(plan.control(probe), abs=1e-12)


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
