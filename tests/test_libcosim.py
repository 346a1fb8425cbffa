"""A second FMI importer: OSP's libcosim runs the cable FMU's Co-Simulation interface as
any co-simulation would, the paper's plan as the reel input, and the FMU captures both
targets where the plan puts them, with the tip fmpy's master gives."""

import numpy as np
import pytest
from fmpy import read_model_description

pytest.importorskip("libcosimpy", reason="OSP's libcosim ships wheels for Linux x86-64 only")
from libcosimpy.CosimExecution import CosimExecution  # noqa: E402
from libcosimpy.CosimLogging import CosimLogLevel, log_output_level  # noqa: E402
from libcosimpy.CosimManipulator import CosimManipulator  # noqa: E402
from libcosimpy.CosimObserver import CosimObserver  # noqa: E402
from libcosimpy.CosimSlave import CosimLocalSlave  # noqa: E402

from towcable.planning.simulate import co_simulate  # noqa: E402
from towcable.planning.standalone import reel_table, target_parameters  # noqa: E402

STEP_S = 0.01  # libcosim's communication step
SETTERS = {"Real": "real_initial_value", "Integer": "integer_initial_value", "Boolean": "boolean_initial_value"}


def libcosim_flight(fmu_path, values: dict, t: np.ndarray, u: np.ndarray, stop: float) -> np.ndarray:
    """(time, x_tip, h_tip, captured) at every communication point: the start values set
    by libcosim, u_reel overridden before each step by its value at the step's middle
    (libcosim's master gives no input derivatives)."""
    log_output_level(CosimLogLevel.ERROR)
    variables = {v.name: v for v in read_model_description(str(fmu_path)).modelVariables}
    execution = CosimExecution.from_step_size(step_size=round(STEP_S * 1e9))  # ns
    slave = execution.add_local_slave(CosimLocalSlave(fmu_path=str(fmu_path), instance_name="cable"))
    for name, value in values.items():
        v = variables[name]
        assert getattr(execution, SETTERS[v.type])(slave, v.valueReference, value), name
    override, observer = CosimManipulator.create_override(), CosimObserver.create_last_value()
    execution.add_manipulator(override)
    execution.add_observer(observer)
    tip = [variables[n].valueReference for n in ("x_tip", "h_tip")]
    rows, reel = [], variables["u_reel"].valueReference
    for tc in np.arange(0.0, stop - 0.5 * STEP_S, STEP_S):
        override.slave_real_values(slave, [reel], [float(np.interp(tc + STEP_S / 2, t, u))])
        assert execution.step(), f"libcosim's step from t = {tc:.2f} s failed"
        captured = observer.last_integer_values(slave, [variables["captured"].valueReference])[0]
        rows.append([tc + STEP_S, *observer.last_real_values(slave, tip), captured])
    return np.array(rows)


@pytest.fixture(scope="module")
def flown(paper_run, fmu_path):
    run = paper_run(0.0)
    t, u = reel_table(run.plan)
    values = {**run.scenario.fmu_parameters(), **run.scenario.fmu_start(), **target_parameters(run.scenario)}
    stop = run.plan.event_times[-1] + 0.5
    return run, values, t, u, stop, libcosim_flight(fmu_path(6), values, t, u, stop)


def test_libcosim_flies_the_plan_and_the_fmu_captures_both_targets_within_a_step(flown):
    run, *_, rows = flown
    times, captured = rows[:, 0], rows[:, 3]
    assert captured[-1] == 2
    captures = [times[np.argmax(captured >= k)] for k in (1, 2)]
    assert np.all(np.abs(np.array(captures) - np.array(run.plan.event_times)) <= STEP_S)


def test_libcosim_and_fmpy_masters_fly_the_same_tip_to_the_first_capture(flown, fmu_path):
    """fmpy's master with the input's exact slope (input derivatives) against libcosim's
    midpoint values: the same tip to within the midpoint rule's error."""
    run, values, t, u, stop, rows = flown
    ref = co_simulate(fmu_path(6), 6, values, t, u, stop, step_s=STEP_S)
    before = rows[:, 0] < run.plan.event_times[0] - STEP_S
    x, h = (np.interp(rows[before, 0], ref["time"], ref[name]) for name in ("x_tip", "h_tip"))
    assert np.max(np.hypot(rows[before, 1] - x, rows[before, 2] - h)) < 1e-3
