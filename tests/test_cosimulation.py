"""The FMU's Co-Simulation interface, as any FMI 2.0 master uses it: its embedded solver
flies the paper's plan as the Model-Exchange run does, follows input derivatives, takes
tunable parameters between steps, rolls back bit for bit, stops a step it cannot
complete with fmi2Discard and its last successful time, and refuses every call the
standard's state machine does not allow, with a message."""

import re
from ctypes import byref, c_double, c_int, c_size_t, c_uint, c_void_p
from pathlib import Path

import numpy as np
import pytest
from fmpy import extract, instantiate_fmu, read_model_description, simulate_fmu
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (fmi2Discard, fmi2DoStepStatus, fmi2Error, fmi2EventInfo, fmi2LastSuccessfulTime,
                       fmi2PendingStatus, fmi2Terminated)
from fmpy.validation import validate_fmu

from towcable.fmu_build import build_elastic_fmu, build_fmu, build_model_fmu
from towcable.model import VariableTable
from towcable.planning.simulate import co_simulate
from towcable.planning.standalone import fly_standalone, reel_table, target_parameters, tip_gap
from towcable.planning.verify import resimulate

SPRING_MASS = Path(__file__).parent / "models" / "spring_mass"
STEP_S = 0.01  # the communication step of the accuracy target


class Slave:
    """One instance of an FMU through fmpy, for either interface, with what it logged."""

    def __init__(self, fmu_path, fmi_type: str = "CoSimulation"):
        self.md = read_model_description(str(fmu_path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.messages: list[str] = []
        self.dir = extract(str(fmu_path))
        self.fmu = instantiate_fmu(self.dir, self.md, fmi_type=fmi_type, logger=self._log)

    def _log(self, component, instance, status, category, message):
        self.messages.append(message.decode())

    def start(self, values: dict | None = None, tolerance: float | None = None) -> "Slave":
        self.fmu.setupExperiment(tolerance=tolerance, startTime=0.0)
        self.set(values or {})
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()
        return self

    def set(self, values: dict) -> None:
        for name, value in values.items():
            vtype = next(v.type for v in self.md.modelVariables if v.name == name)
            setter = {"Real": self.fmu.setReal, "Integer": self.fmu.setInteger, "Boolean": self.fmu.setBoolean}[vtype]
            setter([self.vr[name]], [value])

    def get(self, *names: str) -> np.ndarray:
        return np.array(self.fmu.getReal([self.vr[n] for n in names]))

    def refused(self, call, *args, match: str, status: int = fmi2Error) -> None:
        """The call fails with that status and logs a message matching `match`."""
        with pytest.raises(FMICallException) as e:
            call(*args)
        assert e.value.status == status
        assert any(re.search(match, m) for m in self.messages), self.messages

    def raw(self, name: str, argtypes: list, *args) -> int:
        """The status of an fmi2 function called straight from the binary, whatever the
        interface fmpy loaded the instance for."""
        function = self.fmu.dll[name]
        function.argtypes, function.restype = [c_void_p, *argtypes], c_int
        return function(self.fmu.component, *args)

    def close(self) -> None:
        self.fmu.freeInstance()


@pytest.fixture
def slave(fmu_path):
    """Makes instances of the 6-link cable FMU (or another FMU); freed after the test."""
    made = []

    def make(fmi_type: str = "CoSimulation", path=None) -> Slave:
        made.append(Slave(path or fmu_path(6), fmi_type))
        return made[-1]

    yield make
    for s in made:
        s.close()


@pytest.fixture(scope="module")
def plan_flights(paper_run):
    """The paper's plan (h_t = 40 m), its Model-Exchange CVode flight at a tight tolerance
    and the planner's independent re-simulation. fmpy gives CVode at most 500 steps per
    output interval, and sets the reel table's input after each step, so the derivatives
    jump between steps: at rtol 1e-11 some plans need more than 500 steps in 0.01 s, so the
    flight is recorded every half communication step."""
    run = paper_run(40.0)
    me = fly_standalone(run.scenario, run.plan, rtol=1e-11, output_interval=STEP_S / 2)
    return run, me.trajectory, resimulate(run.scenario, run.plan).trajectory


def _state_names() -> list[str]:
    return VariableTable(6).state_names


@pytest.mark.slow
def test_cosimulation_with_input_derivatives_flies_the_plan_as_model_exchange_does(plan_flights):
    """At 0.01 s communication steps with the reel table's slope as input derivative, the
    tip follows the planner's independent re-simulation within 1 mm and the Model-Exchange
    CVode run within 1 cm (that run's own error, its reel table lagging by CVode's step,
    is about 7 mm), the FMU captures both targets within a step of the plan's events, and
    l1 (the reel table integrated twice) is the re-simulation's to 0.1 mm up to the first
    pickup."""
    run, me, exact = plan_flights
    cs = fly_standalone(run.scenario, run.plan, output_interval=STEP_S, interface="CoSimulation")
    assert tip_gap(cs.trajectory, exact) < 1e-3
    assert tip_gap(cs.trajectory, me) < 0.01
    assert cs.all_captured
    assert cs.capture_time_s == pytest.approx(run.plan.event_times, abs=STEP_S)
    first = exact["time"] < run.plan.event_times[0]  # its samples are communication points
    l1 = np.interp(exact["time"][first], cs.trajectory["time"], cs.trajectory["l1"])
    assert np.max(np.abs(l1 - exact["l1"][first])) < 1e-4


def test_cosimulation_without_input_derivatives_converges_at_first_order(paper_run):
    """Inputs held over each step: the tip's error up to the first pickup halves with the
    communication step (against the run with derivatives at a 0.005 s step)."""
    run = paper_run(40.0)
    first = run.plan.event_times[0]
    fine = fly_standalone(run.scenario, run.plan, output_interval=0.005, interface="CoSimulation").trajectory
    errors = [tip_gap(fly_standalone(run.scenario, run.plan, output_interval=dt, interface="CoSimulation",
                                      input_derivatives=False).trajectory, fine, before=first)
              for dt in (0.04, 0.02, 0.01)]
    rates = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert errors[-1] > 0.01  # held inputs cost far more than the solver's error
    assert np.all((rates > 0.85) & (rates < 1.2)), (errors, rates)


def test_fmpys_own_master_drives_the_cosimulation_interface(paper_run, fmu_path):
    """fmpy's simulate_fmu (inputs held over each step, a step ended at each jump of the
    reel table) gives the same flight as the project's master without derivatives."""
    run = paper_run(40.0)
    s, plan = run.scenario, run.plan
    t, u = reel_table(plan)
    start = {**s.fmu_parameters(), **target_parameters(s), "start_at_equilibrium": False,
             **dict(zip(_state_names(), plan.phases[0].x[0]))}
    zero = np.zeros_like(t)
    signals = np.array(list(zip(t, u, zero, zero)), dtype=[("time", float), ("u_reel", float), ("ax_a", float),
                                                            ("ah_a", float)])
    stop = float(t[-1])
    ours = co_simulate(fmu_path(6), 6, start, t, u, stop, step_s=STEP_S, input_derivatives=False,
                       extra_outputs=("captured",))
    theirs = simulate_fmu(str(fmu_path(6)), fmi_type="CoSimulation", start_values=start, input=signals,
                          output=["x_tip", "h_tip", "captured"], stop_time=stop, output_interval=STEP_S)
    assert np.array_equal(theirs["captured"], ours["captured"])
    assert tip_gap(theirs, ours) < 1e-6


@pytest.mark.slow
def test_a_master_adds_the_payload_between_steps(plan_flights, slave):
    """With no targets of its own, the FMU flies phase 1, the master sets the tunable m_end
    at the planned pickup, and the tip follows the planner's re-simulation within 1 cm;
    a parameter that is not tunable cannot be set between steps."""
    run, _, exact = plan_flights
    s, plan = run.scenario, run.plan
    cs = slave().start({**s.fmu_parameters(), "start_at_equilibrium": False,
                        **dict(zip(_state_names(), plan.phases[0].x[0]))})
    t_nodes, u_nodes = reel_table(plan)
    times = np.unique(np.concatenate([np.arange(0.0, plan.event_times[-1], STEP_S), [plan.event_times[0]]]))
    tips = []
    for tc, t_next in zip(times[:-1], times[1:]):
        if tc == plan.event_times[0]:
            cs.set({"m_end": s.fmu_parameters()["m_end"] + s.pickup[0].payload_mass})
        i = min(int(np.searchsorted(t_nodes, tc, side="right")) - 1, len(t_nodes) - 2)
        slope = (u_nodes[i + 1] - u_nodes[i]) / (t_nodes[i + 1] - t_nodes[i])
        cs.set({"u_reel": u_nodes[i] + slope * (tc - t_nodes[i])})
        cs.fmu.setRealInputDerivatives([cs.vr["u_reel"]], [1], [slope])
        cs.fmu.doStep(tc, t_next - tc)
        tips.append((t_next, *cs.get("x_tip", "h_tip")))
    flown = np.array(tips, dtype=[("time", float), ("x_tip", float), ("h_tip", float)])
    assert tip_gap(flown, exact) < 0.01
    cs.refused(cs.set, {"d": 0.003}, match="d cannot be set")


def test_rollback_and_serialized_states_repeat_a_step_bit_for_bit(slave):
    """Get the state, step, change inputs and step on, restore, step again: identical; the
    same through a serialized state in a second instance."""
    a = slave().start({"u_reel": 0.5})
    names = ("x_tip", "h_tip", "theta[6]", "omega[3]", "l1", "l1_dot", "tension")
    a.fmu.setRealInputDerivatives([a.vr["u_reel"]], [1], [-0.2])
    a.fmu.doStep(0.0, 1.0)
    saved = a.fmu.getFMUstate()
    blob = a.fmu.serializeFMUstate(saved)
    a.fmu.doStep(1.0, 2.5)
    first = a.get(*names)
    a.set({"u_reel": -3.0})  # inputs, their derivatives and the solver's next step all change
    a.fmu.setRealInputDerivatives([a.vr["u_reel"]], [1], [4.0])
    a.fmu.doStep(3.5, 0.001)
    a.fmu.setFMUstate(saved)
    assert a.fmu.getRealStatus(fmi2LastSuccessfulTime) == 1.0
    a.fmu.doStep(1.0, 2.5)
    assert a.get(*names).tobytes() == first.tobytes()
    b = slave().start()
    b.fmu.setFMUstate(b.fmu.deSerializeFMUstate(blob))
    b.fmu.doStep(1.0, 2.5)
    assert b.get(*names).tobytes() == first.tobytes()
    assert not np.array_equal(b.get(*names), slave().start().get(*names))


def test_a_step_that_cannot_be_completed_is_discarded_at_the_last_point_reached(slave):
    """A reel acceleration that pulls l1 through zero within the step: fmi2Discard, the
    last successful time inside the step, l1 small and positive there, a message; then
    no further step, but the master may roll back and step again."""
    cs = slave().start()
    saved = cs.fmu.getFMUstate()
    cs.set({"u_reel": -1000.0})
    cs.refused(cs.fmu.doStep, 0.0, 1.0, match=r"fmi2DoStep: stopped at t = .* short of 1 s", status=fmi2Discard)
    reached = cs.fmu.getRealStatus(fmi2LastSuccessfulTime)
    assert 0.3 < reached < 0.5  # l1 = 100 m - 500 t^2 m
    assert 0.0 < cs.get("l1")[0] < 100.0 - 500.0 * 0.3**2
    assert cs.fmu.getStatus(fmi2DoStepStatus) == fmi2Discard
    assert cs.fmu.getBooleanStatus(fmi2Terminated) is False
    cs.fmu.setFMUstate(saved)
    cs.set({"u_reel": 0.0})
    cs.fmu.doStep(0.0, 1.0)
    assert cs.fmu.getRealStatus(fmi2LastSuccessfulTime) == 1.0


def test_a_tunable_parameter_that_breaks_the_model_discards_the_step(slave):
    """A wind so strong that the drag overflows: the step is discarded where it starts."""
    cs = slave().start()
    cs.fmu.doStep(0.0, 0.5)
    cs.set({"wind_speed": 1e200})
    cs.refused(cs.fmu.doStep, 0.5, 0.5, match="non-finite", status=fmi2Discard)
    assert cs.fmu.getRealStatus(fmi2LastSuccessfulTime) == 0.5


def test_calls_outside_the_cosimulation_state_machine_are_refused(slave):
    """Each illegal call is an error with a message, following FMI 2.0's section 4.2.4."""
    cs = slave()
    cs.refused(cs.fmu.doStep, 0.0, 0.1, match="fmi2DoStep: not allowed when the instance is instantiated")
    cs = slave()
    cs.refused(cs.fmu.getRealStatus, fmi2LastSuccessfulTime, match="fmi2GetRealStatus: not allowed when")
    cs = slave().start()
    cs.refused(cs.fmu.doStep, 0.5, 0.1, match="currentCommunicationPoint = 0.5 s is not the instance's time, 0 s")
    vr = cs.vr
    for method, args, match in [
        ("doStep", (0.0, 0.0), "communicationStepSize = 0 is not allowed"),
        ("setRealInputDerivatives", ([vr["x_tip"]], [1], [1.0]), "is not a Real input"),
        ("setRealInputDerivatives", ([vr["u_reel"]], [0], [1.0]), "order 0 of u_reel is not allowed"),
        ("getRealOutputDerivatives", ([vr["x_tip"]], [1]), "provides no output derivatives"),
        ("cancelStep", (), "no step is in progress"),
        ("getDirectionalDerivative", ([vr["x_tip"]], [vr["u_reel"]], [1.0]), "not provided in Co-Simulation"),
        ("setReal", ([vr["l1"]], [90.0]), "l1 cannot be set"),
        ("setReal", ([vr["cs_tolerance"]], [2.0]), r"cs_tolerance = 2 is not allowed: .* in \(0, 1\)"),
    ]:
        fresh = slave().start()
        fresh.refused(getattr(fresh.fmu, method), *args, match=match)
    buffer = (c_double * 18)()
    for name, argtypes, args in [
        ("fmi2SetTime", [c_double], (0.0,)), ("fmi2EnterEventMode", [], ()),
        ("fmi2EnterContinuousTimeMode", [], ()), ("fmi2GetDerivatives", [c_void_p, c_size_t], (buffer, 18)),
        ("fmi2SetContinuousStates", [c_void_p, c_size_t], (buffer, 18)),
        ("fmi2GetEventIndicators", [c_void_p, c_size_t], (buffer, 1)),
    ]:
        fresh = slave().start()
        assert fresh.raw(name, argtypes, *args) == fmi2Error
        assert f"{name} is a Model Exchange function; this instance is for Co-Simulation" in fresh.messages
    done = slave().start()
    done.fmu.terminate()
    assert done.get("l1")[0] == 100.0  # values may be read once terminated
    done.refused(done.fmu.doStep, 0.0, 0.1, match="fmi2DoStep: not allowed when the instance is terminated")


def test_a_status_kind_not_provided_is_discarded_and_a_null_value_refused(slave):
    """fmi2DoStep runs synchronously: only the step's status, its last successful time and
    fmi2Terminated are answered; other kinds are fmi2Discard with a message."""
    for name, ctype, kind in [("fmi2GetStatus", c_int, fmi2PendingStatus),
                              ("fmi2GetRealStatus", c_double, fmi2DoStepStatus),
                              ("fmi2GetIntegerStatus", c_int, fmi2DoStepStatus),
                              ("fmi2GetBooleanStatus", c_int, fmi2LastSuccessfulTime),
                              ("fmi2GetStringStatus", c_void_p, fmi2DoStepStatus)]:
        cs = slave().start()
        cs.fmu.doStep(0.0, 0.1)
        value = ctype()
        assert cs.raw(name, [c_int, c_void_p], kind, byref(value)) == fmi2Discard
        assert any(f"{name}: status kind {kind} is not available here" in m for m in cs.messages)
    for name in ("fmi2GetStatus", "fmi2GetRealStatus", "fmi2GetBooleanStatus"):
        cs = slave().start()
        cs.fmu.doStep(0.0, 0.1)
        assert cs.raw(name, [c_int, c_void_p], fmi2DoStepStatus, None) == fmi2Error
        assert f"{name}: null argument" in cs.messages


def test_cosimulation_calls_are_refused_by_a_model_exchange_instance(slave):
    for name, argtypes, args in [
        ("fmi2DoStep", [c_double, c_double, c_int], (0.0, 0.1, 1)), ("fmi2CancelStep", [], ()),
        ("fmi2SetRealInputDerivatives", [c_void_p, c_size_t, c_void_p, c_void_p], (None, 0, None, None)),
        ("fmi2GetRealStatus", [c_int, c_void_p], (fmi2LastSuccessfulTime, None)),
    ]:
        me = slave("ModelExchange").start()
        assert me.raw(name, argtypes, *args) == fmi2Error
        assert f"{name} is a Co-Simulation function; this instance is for Model Exchange" in me.messages


def test_a_state_of_one_interface_is_not_restored_into_the_other(slave):
    cs = slave().start()
    me = slave("ModelExchange").start()
    state = cs.fmu.getFMUstate()
    me.refused(me.fmu.setFMUState, state, match="the state is of a Co-Simulation instance")


def test_the_embedded_solver_meets_its_tolerance_on_a_spring(slave):
    """The spring-mass model (no events) against its closed-form solution: with steps
    limited only by the tolerance, the error falls with it."""
    spring = build_model_fmu(SPRING_MASS, "SpringMass")
    k, a_g, t_end = 2.0, 9.81, 10.0
    w = np.sqrt(k)
    exact_x, exact_y = np.cos(w * t_end), -a_g / k * (1.0 - np.cos(w * t_end))
    errors = []
    for tol in (1e-5, 1e-8, 1e-11):
        cs = slave(path=spring).start({"k": k, "cs_max_step": 100.0}, tolerance=tol)
        cs.fmu.doStep(0.0, t_end)
        x, y = cs.get("x", "y")
        errors.append(np.hypot(x - exact_x, y - exact_y))
    assert errors[0] > errors[1] > errors[2]
    assert errors[2] < 1e-8


def test_the_model_description_carries_both_interfaces_and_validates(fmu_path):
    """One binary for both interfaces; the capabilities declared; the default experiment
    is the paper's manoeuvre; fmpy's checks and the FMI 2.0 schema pass."""
    path = str(fmu_path(6))
    assert validate_fmu(path) == []
    md = read_model_description(path, validate=True)  # against fmpy's copy of the FMI 2.0 XSD
    me, cs = md.modelExchange, md.coSimulation
    assert me.modelIdentifier == cs.modelIdentifier == "TowCable_n6"
    assert cs.canHandleVariableCommunicationStepSize and cs.canInterpolateInputs
    assert cs.maxOutputDerivativeOrder == 0 and not cs.canRunAsynchronuously
    assert cs.canGetAndSetFMUstate and cs.canSerializeFMUstate and not cs.providesDirectionalDerivative
    assert me.providesDirectionalDerivative and me.canGetAndSetFMUstate
    experiment = md.defaultExperiment
    assert tuple(map(float, (experiment.startTime, experiment.stopTime, experiment.tolerance))) == (0.0, 34.0, 1e-10)


FMU_PAGE = Path(__file__).resolve().parents[1] / "docs" / "fmu.md"


def test_docs_fmu_example_runs_both_interfaces():
    """The FMU page's example: l1 = 100 m + u t^2 / 2 both ways, and the plan's pickups
    made through Co-Simulation."""
    text = FMU_PAGE.read_text()
    section = text[text.index("## One FMU, two interfaces"):]
    section = section[:section.index("\n## ", 1)]
    namespace: dict = {}
    exec(compile("\n".join(re.findall(r"```python\n(.*?)```", section, re.S)), "docs/fmu.md", "exec"), namespace)
    assert namespace["by_cvode"]["l1"][-1] == pytest.approx(110.0, abs=1e-6)
    assert namespace["by_itself"]["l1"][-1] == pytest.approx(110.0, abs=1e-9)
    assert namespace["flight"].all_captured


def _calls(s: Slave) -> dict:
    """Each fmi2 function with arguments that would be valid in a state that allows it."""
    vr = (c_uint * 1)(s.vr["u_reel"])
    one, value, flag = (c_int * 1)(1), (c_double * 1)(0.1), c_int()
    states = (c_double * 18)()
    return {
        "fmi2SetupExperiment": ([c_int, c_double, c_double, c_int, c_double], (0, 0.0, 0.0, 0, 0.0)),
        "fmi2EnterInitializationMode": ([], ()), "fmi2ExitInitializationMode": ([], ()),
        "fmi2Terminate": ([], ()),
        "fmi2GetReal": ([c_void_p, c_size_t, c_void_p], (vr, 1, value)),
        "fmi2SetReal": ([c_void_p, c_size_t, c_void_p], (vr, 1, value)),
        "fmi2DoStep": ([c_double, c_double, c_int], (0.0, 0.1, 1)),
        "fmi2SetRealInputDerivatives": ([c_void_p, c_size_t, c_void_p, c_void_p], (vr, 1, one, value)),
        "fmi2GetStatus": ([c_int, c_void_p], (fmi2DoStepStatus, byref(flag))),
        "fmi2EnterEventMode": ([], ()), "fmi2EnterContinuousTimeMode": ([], ()),
        "fmi2NewDiscreteStates": ([c_void_p], (byref(fmi2EventInfo()),)),
        "fmi2SetTime": ([c_double], (0.0,)),
        "fmi2SetContinuousStates": ([c_void_p, c_size_t], (states, 18)),
        "fmi2GetDerivatives": ([c_void_p, c_size_t], (states, 18)),
        "fmi2CompletedIntegratorStep": ([c_int, c_void_p, c_void_p], (1, byref(c_int()), byref(c_int()))),
    }


def _in_state(s: Slave, state: str) -> Slave:
    """Brings an instance into a state of its interface's state machine."""
    if state == "instantiated":
        return s
    s.fmu.setupExperiment(startTime=0.0)
    s.fmu.enterInitializationMode()
    if state == "in initialization mode":
        return s
    s.fmu.exitInitializationMode()
    if state == "in continuous-time mode":
        s.fmu.enterContinuousTimeMode()
    elif state == "at a failed step":
        s.set({"u_reel": -1000.0})
        with pytest.raises(FMICallException):
            s.fmu.doStep(0.0, 1.0)
    elif state == "terminated":
        s.fmu.terminate()
    elif state == "in the error state":
        assert s.raw("fmi2EnterInitializationMode", []) == fmi2Error
    return s


# FMI 2.0 sections 3.2.3 (Model Exchange) and 4.2.4 (Co-Simulation): calls the state does not allow.
ILLEGAL = {
    "CoSimulation": {
        "instantiated": ["fmi2DoStep", "fmi2GetReal", "fmi2GetStatus", "fmi2ExitInitializationMode", "fmi2Terminate"],
        "in initialization mode": ["fmi2DoStep", "fmi2SetupExperiment", "fmi2EnterInitializationMode",
                                   "fmi2Terminate", "fmi2GetStatus"],
        "at a completed step": ["fmi2SetupExperiment", "fmi2EnterInitializationMode", "fmi2ExitInitializationMode"],
        "at a failed step": ["fmi2DoStep", "fmi2SetReal", "fmi2SetRealInputDerivatives", "fmi2ExitInitializationMode"],
        "terminated": ["fmi2DoStep", "fmi2SetReal", "fmi2Terminate", "fmi2SetRealInputDerivatives"],
        "in the error state": ["fmi2DoStep", "fmi2SetReal", "fmi2GetStatus"],
    },
    "ModelExchange": {
        "instantiated": ["fmi2GetReal", "fmi2EnterEventMode", "fmi2SetTime", "fmi2GetDerivatives", "fmi2Terminate",
                         "fmi2EnterContinuousTimeMode"],
        "in initialization mode": ["fmi2EnterContinuousTimeMode", "fmi2NewDiscreteStates", "fmi2SetTime",
                                   "fmi2SetContinuousStates", "fmi2GetDerivatives", "fmi2CompletedIntegratorStep"],
        "in event mode": ["fmi2SetContinuousStates", "fmi2CompletedIntegratorStep", "fmi2SetupExperiment",
                          "fmi2ExitInitializationMode"],
        "in continuous-time mode": ["fmi2NewDiscreteStates", "fmi2EnterContinuousTimeMode",
                                    "fmi2EnterInitializationMode"],
        "terminated": ["fmi2SetTime", "fmi2EnterEventMode", "fmi2SetReal", "fmi2Terminate", "fmi2NewDiscreteStates"],
        "in the error state": ["fmi2SetTime", "fmi2SetReal", "fmi2EnterEventMode"],
    },
}


@pytest.mark.parametrize("interface, state, name", [(i, s, n) for i, states in ILLEGAL.items()
                                                     for s, names in states.items() for n in names])
def test_a_call_the_state_machine_does_not_allow_is_refused_with_a_message(slave, interface, state, name):
    s = _in_state(slave(interface), state)
    argtypes, args = _calls(s)[name]
    assert s.raw(name, argtypes, *args) == fmi2Error
    assert f"{name}: not allowed when the instance is {state}" in s.messages[-1]


@pytest.mark.parametrize("interface", ["CoSimulation", "ModelExchange"])
def test_reset_brings_an_instance_back_from_the_error_state(slave, interface):
    s = _in_state(slave(interface), "in the error state")
    s.fmu.reset()
    s.start({"u_reel": 0.2})
    assert s.get("l1")[0] == 100.0


def test_an_impulsive_capture_inside_a_communication_step_jumps_as_in_model_exchange(slave, fmu_path):
    """A target on the tip's path at t = 2.03 s (inside one of the solver's steps of at
    most 0.1 s), captured impulsively within one 3-s communication step: the payload rides
    on, and the state at 3 s is the Model-Exchange CVode run's, far from the run without
    the capture."""
    free = slave().start()
    free.fmu.doStep(0.0, 2.03)
    x, h = free.get("x_tip", "h_tip")
    target = {"target_n": 1, "target_x[1]": x, "target_h[1]": h, "target_m[1]": 50.0,
              "target_impulsive[1]": True, "capture_radius": 0.5}
    names = ["x_tip", "h_tip", "omega[1]", "omega[6]", "tension"]
    free.fmu.doStep(2.03, 0.97)
    cs = slave().start(target)
    cs.fmu.doStep(0.0, 3.0)
    assert cs.fmu.getInteger([cs.vr["captured"]]) == [1] and cs.get("m_captured")[0] == 50.0
    me = simulate_fmu(str(fmu_path(6)), fmi_type="ModelExchange", start_values=target, stop_time=3.0,
                      relative_tolerance=1e-12, output=names)
    assert cs.get(*names) == pytest.approx([me[n][-1] for n in names], rel=1e-6, abs=1e-6)
    assert np.max(np.abs(cs.get("omega[1]", "omega[6]") - free.get("omega[1]", "omega[6]"))) > 1e-2


def test_the_elastic_fmu_has_the_same_cosimulation_interface():
    """The elastic line (6 links) reeling out for 5 s: Co-Simulation at 0.01 s steps and
    fmpy's CVode agree on the tip and the tension."""
    path = str(build_elastic_fmu(6))
    names = ["x_tip", "h_tip", "tension"]
    runs = [simulate_fmu(path, fmi_type=kind, start_values={"u_reel": 0.3}, stop_time=5.0, output_interval=0.01,
                         relative_tolerance=1e-10, output=names) for kind in ("CoSimulation", "ModelExchange")]
    assert [runs[0][n][-1] for n in names] == pytest.approx([runs[1][n][-1] for n in names], rel=1e-7)


def test_a_state_of_another_fmu_is_not_restored(slave, fmu_path):
    """The same cable built without directional derivatives has the same layout but not the
    same GUID: its instance refuses a serialized state of the other."""
    cable = slave().start()
    blob = cable.fmu.serializeFMUstate(cable.fmu.getFMUstate())
    other = slave(path=build_fmu(6, directional_derivatives=False)).start()
    other.refused(other.fmu.deSerializeFMUstate, blob, match="guid: the state is of another FMU")


@pytest.mark.parametrize("options, message", [
    ({"interface": "CS"}, "interface = 'CS': must be one of ModelExchange, CoSimulation"),
    ({"output_interval": 0.0}, "output_interval = 0.0: must be a positive number of seconds"),
    ({"output_interval": -0.01, "interface": "CoSimulation"}, "output_interval = -0.01: must be a positive"),
])
def test_a_standalone_flight_refuses_bad_options_by_name(paper_run, options, message):
    run = paper_run(40.0)
    with pytest.raises(ValueError, match=re.escape(message)):
        fly_standalone(run.scenario, run.plan, **options)


def test_the_co_simulation_master_refuses_an_unknown_start_value(fmu_path):
    t, u = np.array([0.0, 1.0]), np.zeros(2)
    with pytest.raises(ValueError, match=re.escape("l2: not variables of TowCable_n6.fmu")):
        co_simulate(fmu_path(6), 6, {"l2": 5.0}, t, u, 1.0)
    with pytest.raises(ValueError, match=re.escape("step_s = 0.0: the communication step must be a positive")):
        co_simulate(fmu_path(6), 6, {}, t, u, 1.0, step_s=0.0)
