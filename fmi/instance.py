"""One Model-Exchange instance of any FMI 2.0 or 3.0 FMU, driven through fmpy's raw fmi2
calls, or an FMI 3.0 FMU's behind the same calls (fmi3_calls.py).

Names, value references, types and nominal values come from the FMU's own
modelDescription.xml (an FMI 3.0 one seen as scalars, scalar_view.py), so nothing here
knows what the model is, nor which FMI version it has. The hot paths
(derivatives, Jacobians) reuse preallocated buffers and call the C functions
directly; every call's status is checked, and a failure raises FMUError (FMUDiscard
for fmi2Discard, after which the instance is still usable) carrying the messages the
FMU logged."""

from __future__ import annotations

import shutil
import tempfile
from ctypes import CDLL, POINTER, Structure, addressof, byref, c_double, c_int, c_uint, c_void_p, cast
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np
from fmpy import calloc, extract, free, read_model_description
from fmpy.fmi2 import (
    FMU2Model,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    fmi2EventInfo,
)
from fmpy.fmi3 import FMU3Model

from towcable.fmi.compiled import NATIVE_DIR, load
from towcable.fmi.fmi3_calls import Fmi3Calls
from towcable.fmi.scalar_view import scalar_view

_STATUS = ["ok", "warning", "discard", "error", "fatal", "pending"]
_DISCARD = 2
FD_STEP = 1e-6  # central-difference step, relative to max(1, |value|), where the FMU has no derivatives


class _Forward(Structure):
    """What an FMI 2.0 instance's componentEnvironment points to: its receiver of the
    messages native/logger.c formats (see there why not one for the process)."""

    _fields_ = [("receive", fmi2CallbackLoggerTYPE)]


@lru_cache(maxsize=None)
def _logger() -> CDLL:
    """The compiled logger (native/logger.c)."""
    return load(NATIVE_DIR / "logger.c")


class FMUError(RuntimeError):
    """An FMI call failed; the message includes what the FMU logged."""


class FMUDiscard(FMUError):
    """The FMU discarded a call (e.g. a state outside the model's domain); the instance
    stays usable, and the caller may retry elsewhere."""


def _doubles(a: np.ndarray):
    return a.ctypes.data_as(POINTER(c_double))


def _uints(a: np.ndarray):
    return a.ctypes.data_as(POINTER(c_uint))


def _vrs(values) -> np.ndarray:
    return np.ascontiguousarray(values, dtype=np.uint32)


def model_description(path: str | Path):
    """The FMU's modelDescription (fmpy's), read once per version of the file: every instance
    of an FMU reads the same one, and nothing here changes it."""
    st = Path(path).stat()
    return _model_description(str(Path(path).resolve()), st.st_mtime_ns, st.st_size)


@lru_cache(maxsize=16)
def _model_description(path: str, mtime_ns: int, size: int):
    return read_model_description(path)


class _LibraryFunctions(dict):
    """An FMU library's C functions by name, taken from fmpy's ctypes library on first use:
    ctypes keeps one object per function, to which fmpy gave its argument and result types."""

    def __init__(self, library: CDLL):
        super().__init__()
        self.library = library

    def __missing__(self, name: str):
        function = self[name] = getattr(self.library, name)
        return function


def ctypes_address(function) -> int:
    return cast(function, c_void_p).value


@dataclass(frozen=True)
class FMUFactory:
    """A picklable recipe for an initialized instance: worker processes rebuild their own
    from it (no ctypes object crosses a process boundary)."""

    path: str
    start_values: dict = field(default_factory=dict)
    instance_name: str = "instance"

    def __call__(self) -> "FMUInstance":
        fmu = FMUInstance(self.path, self.instance_name)
        fmu.initialize(self.start_values)
        return fmu


@dataclass(frozen=True, eq=False)
class Jacobian:
    """FMUInstance.jacobian()'s result at one point (x, u), for nx states, nu inputs (the
    columns asked) and ny outputs (the names asked):
    dx (nx,): the state derivatives f; A (nx, nx) = df/dx; B (nx, nu) = df/du;
    y (ny,): the outputs; C (ny, nx) = dy/dx; D (ny, nu) = dy/du;
    y, C and D are None when no outputs were asked."""

    dx: np.ndarray
    A: np.ndarray
    B: np.ndarray
    y: np.ndarray | None = None
    C: np.ndarray | None = None
    D: np.ndarray | None = None


def _split(dx: np.ndarray, J: np.ndarray, nx: int, y: np.ndarray | None) -> Jacobian:
    """The Jacobian from the stacked one J = d(f, y)/d(x, u), whose first nx rows and columns are f's and x's."""
    A, B = J[:nx, :nx].copy(), J[:nx, nx:].copy()
    if y is None:
        return Jacobian(dx, A, B)
    return Jacobian(dx, A, B, y, J[nx:, :nx].copy(), J[nx:, nx:].copy())


class FMUInstance:
    """A Model-Exchange instance held in continuous-time mode, ready for evaluation.

    States are in the order of the modelDescription's derivatives, inputs in the order
    of its input variables."""

    def __init__(self, path: str | Path, instance_name: str = "instance"):
        self.path = Path(path)
        if not self.path.is_file():
            raise FileNotFoundError(f"no FMU at {self.path}")
        md = model_description(self.path)
        if md.modelExchange is None:
            raise FMUError(f"{self.path} has no Model-Exchange interface")
        self.fmi_version = int(md.fmiVersion.split(".")[0])
        if self.fmi_version == 3:
            md = scalar_view(md, self.path)
        self.model_description = md
        self.guid = md.guid
        self._variables = {v.name: v for v in md.modelVariables}
        self.state_names = [d.variable.derivative.name for d in md.derivatives]
        self.derivative_names = [d.variable.name for d in md.derivatives]
        self.input_names = [v.name for v in md.modelVariables if v.causality == "input"]
        self.output_names = [o.variable.name for o in md.outputs]
        self.nominals = np.array([float(self._variables[s].nominal or 1.0) for s in self.state_names])
        self.provides_directional_derivatives = (md.provides_directional_derivatives if self.fmi_version == 3
                                                 else bool(md.modelExchange.providesDirectionalDerivative))
        self.nx, self.nu = len(self.state_names), len(self.input_names)
        self.messages: list[str] = []
        self._unzipdir = extract(str(self.path), unzipdir=tempfile.mkdtemp(prefix="towcable-fmu-"))
        if self.fmi_version == 3:
            self.fmu = FMU3Model(guid=md.guid, modelIdentifier=md.modelExchange.modelIdentifier,
                                 unzipDirectory=self._unzipdir, instanceName=instance_name)
            self.fmu.instantiate(logMessage=self._log3)
            self._c_functions = Fmi3Calls(self.fmu.dll, self.fmu.component, md)
            self._component = self._c_functions.component
        else:
            self._receiver = fmi2CallbackLoggerTYPE(self._log)  # held as long as the instance
            self._forward = _Forward(self._receiver)
            self._callbacks = fmi2CallbackFunctions()
            self._callbacks.logger = cast(_logger().logger_forward, fmi2CallbackLoggerTYPE)
            self._callbacks.componentEnvironment = addressof(self._forward)
            self._callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
            self._callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
            self.fmu = FMU2Model(guid=md.guid, modelIdentifier=md.modelExchange.modelIdentifier,
                                 unzipDirectory=self._unzipdir, instanceName=instance_name)
            self._c_functions = _LibraryFunctions(self.fmu.dll)
            self.fmu.instantiate(callbacks=self._callbacks)
            self._component = self.fmu.component
        self.start_values: dict = {}
        self._tunables: dict = {}
        self._vr_cache: dict[tuple, np.ndarray] = {}
        self._vr_states = self.value_references(self.state_names)
        self._vr_derivatives = self.value_references(self.derivative_names)
        self._vr_inputs = self.value_references(self.input_names)
        self._vr_knowns = _vrs(np.concatenate([self._vr_states, self._vr_inputs]))
        self._x = np.zeros(self.nx)
        self._u = np.zeros(self.nu)
        self._xdot = np.zeros(self.nx)
        self._seed = np.ones(1)
        self._column = np.zeros(self.nx)
        self._jv_seed = np.zeros(self.nx + self.nu)
        self._one_vr = np.zeros(1, dtype=np.uint32)
        self.x0 = np.zeros(self.nx)

    # ------------------------------------------------------------ lifecycle

    def _log(self, env, instance, status, category, message):
        self.messages.append(f"[{_STATUS[status] if 0 <= status < 6 else status}] {message.decode('utf-8', 'replace')}")

    def _log3(self, env, status, category, message):
        """FMI 3.0's logger: no instance name."""
        self._log(env, None, status, category, message)

    def check(self, function: str, status: int) -> None:
        """Raises for a status worse than warning, with what the FMU logged."""
        if status > 1:
            detail = "; ".join(self.messages[-3:]) or "no message"
            kind = FMUDiscard if status == _DISCARD else FMUError
            raise kind(f"{function} failed ({_STATUS[status] if status < 6 else status}): {detail}")

    def _call(self, function: str, *args) -> None:
        self.check(function, self._c_functions[function](self._component, *args))

    def variable(self, name: str):
        """The modelDescription's variable of that name."""
        try:
            return self._variables[name]
        except KeyError:
            raise KeyError(f"the FMU {self.path.name} has no variable {name!r}") from None

    def set_values(self, values: dict) -> None:
        """Sets variables by name, each through the setter of its type."""
        for name, value in values.items():
            v = self.variable(name)
            vr = (c_uint * 1)(v.valueReference)
            if v.type == "Real":
                self._call("fmi2SetReal", vr, 1, (c_double * 1)(float(value)))
            elif v.type == "Integer":
                self._call("fmi2SetInteger", vr, 1, (c_int * 1)(int(value)))
            elif v.type == "Boolean":
                self._call("fmi2SetBoolean", vr, 1, (c_int * 1)(1 if value else 0))
            else:
                raise FMUError(f"{name}: variables of type {v.type} cannot be set here")

    def initialize(self, start_values: dict | None = None) -> None:
        """(Re)initializes the instance with these start and parameter values (in order),
        through initialization mode and the event iteration into continuous-time mode."""
        self.start_values = dict(start_values or {})
        self._tunables = {}
        self._call("fmi2Reset")
        self.messages.clear()
        if self.fmi_version == 3:  # an array's element is set through its array, which is got from Initialization Mode on
            self._call("fmi2SetupExperiment", 0, 0.0, 0.0, 0, 0.0)
            self._call("fmi2EnterInitializationMode")
            self.set_values(self.start_values)
        else:
            self.set_values(self.start_values)
            self._call("fmi2SetupExperiment", 0, 0.0, 0.0, 0, 0.0)
            self._call("fmi2EnterInitializationMode")
        self._call("fmi2ExitInitializationMode")
        self._enter_continuous()
        self._call("fmi2GetContinuousStates", _doubles(self._x), self.nx)
        self.x0 = self._x.copy()

    @property
    def component(self) -> int:
        """The fmi2Component of the instance, for compiled code that calls the FMU (of an FMI
        3.0 FMU, what its fmi2 calls take)."""
        return self._component.value if hasattr(self._component, "value") else int(self._component)

    def c_function(self, name: str):
        """The FMU's C function of that name (e.g. "fmi2GetDerivatives"), typed by fmpy (of an
        FMI 3.0 FMU, the fmi2 call on it): called as f(component, ...) with ctypes arguments,
        it returns the fmi2Status for check(). For hot loops that pass their own buffers
        (e.g. an integrator's callbacks)."""
        return self._c_functions[name]

    def function_address(self, name: str) -> int:
        """Address of one of the FMU's fmi2 functions, for compiled code that calls it."""
        return ctypes_address(self.c_function(name))

    def factory(self, instance_name: str = "worker") -> FMUFactory:
        """A picklable recipe for an instance initialized as this one is."""
        return FMUFactory(str(self.path), dict(self.start_values), instance_name)

    def _enter_continuous(self) -> None:
        info = fmi2EventInfo()
        info.newDiscreteStatesNeeded = 1
        while info.newDiscreteStatesNeeded:
            self._call("fmi2NewDiscreteStates", byref(info))
        self._call("fmi2EnterContinuousTimeMode")

    def set_tunable(self, values: dict) -> None:
        """Changes tunable parameters through an event; values already in force are not
        set again."""
        changed = {k: v for k, v in values.items() if self._tunables.get(k) != v}
        if not changed:
            return
        self._call("fmi2EnterEventMode")
        self.set_values(changed)
        self._tunables.update(changed)
        self._enter_continuous()

    def get_state(self) -> c_void_p:
        """A snapshot of the whole instance (fmi2GetFMUstate); free it with free_state."""
        state = c_void_p()
        self._call("fmi2GetFMUstate", byref(state))
        return state

    def set_state(self, state: c_void_p) -> None:
        self._call("fmi2SetFMUstate", state)

    def free_state(self, state: c_void_p) -> None:
        self._call("fmi2FreeFMUstate", byref(state))

    def close(self) -> None:
        if getattr(self, "_component", None):
            self.fmu.freeInstance()
            self._component = None
        if getattr(self, "_unzipdir", None):
            shutil.rmtree(self._unzipdir, ignore_errors=True)
            self._unzipdir = None

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __del__(self):
        try:
            self.close()
        except Exception:
            pass

    # ------------------------------------------------------------ evaluation

    def value_references(self, names) -> np.ndarray:
        """Value references by name, looked up once per list."""
        key = tuple(names)
        vrs = self._vr_cache.get(key)
        if vrs is None:
            vrs = self._vr_cache[key] = _vrs([self.variable(name).valueReference for name in key])
        return vrs

    def set_point(self, x: np.ndarray, u: np.ndarray) -> None:
        """Sets the continuous states and the inputs."""
        self._x[:] = x
        self._u[:] = u
        self._call("fmi2SetContinuousStates", _doubles(self._x), self.nx)
        self._call("fmi2SetReal", _uints(self._vr_inputs), self.nu, _doubles(self._u))

    def derivatives(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """State derivatives f(x, u)."""
        self.set_point(x, u)
        self._call("fmi2GetDerivatives", _doubles(self._xdot), self.nx)
        return self._xdot.copy()

    def jvp(self, x: np.ndarray, u: np.ndarray, dx: np.ndarray, du: np.ndarray) -> np.ndarray:
        """Directional derivative (df/dx) dx + (df/du) du, in one FMU call."""
        self.set_point(x, u)
        self._jv_seed[: self.nx] = dx
        self._jv_seed[self.nx:] = du
        self._call("fmi2GetDirectionalDerivative", _uints(self._vr_derivatives), self.nx,
                   _uints(self._vr_knowns), self.nx + self.nu, _doubles(self._jv_seed), _doubles(self._column))
        return self._column.copy()

    def jacobian(self, x: np.ndarray, u: np.ndarray, inputs: list[str] | None = None,
                 outputs: list[str] | tuple = ()) -> Jacobian:
        """f(x, u) with its exact Jacobians, one directional-derivative call per state and
        input. With `inputs`, B has only those columns; with `outputs`, also their values
        and derivatives (see Jacobian)."""
        if not self.provides_directional_derivatives:
            return self._jacobian_by_differences(x, u, inputs, outputs)
        self.set_point(x, u)
        self._call("fmi2GetDerivatives", _doubles(self._xdot), self.nx)
        input_vrs = self._vr_inputs if inputs is None else self.value_references(inputs)
        output_vrs = self.value_references(outputs)
        knowns = np.concatenate([self._vr_states, input_vrs])
        unknowns = _vrs(np.concatenate([self._vr_derivatives, output_vrs]))
        nk, nun = len(knowns), len(unknowns)
        J = np.empty((nk, nun))
        p_unknowns = _uints(unknowns)
        one = _uints(self._one_vr)
        seed = _doubles(self._seed)
        f, component = self._c_functions["fmi2GetDirectionalDerivative"], self._component
        for k, vr in enumerate(knowns):
            self._one_vr[0] = vr
            self.check("fmi2GetDirectionalDerivative", f(component, p_unknowns, nun, one, 1, seed, _doubles(J[k])))
        y = self.get(list(outputs)) if len(outputs) else None
        return _split(self._xdot.copy(), J.T, self.nx, y)

    def _jacobian_by_differences(self, x, u, inputs, outputs) -> Jacobian:
        """jacobian() by central differences, for an FMU without directional derivatives."""
        x, u = np.array(x, dtype=float), np.array(u, dtype=float)
        columns = [self.input_names.index(name) for name in (self.input_names if inputs is None else inputs)]
        f = self.derivatives(x, u)
        y = self.get(list(outputs)) if len(outputs) else np.zeros(0)
        J = np.empty((self.nx + len(y), self.nx + len(columns)))
        for k in range(self.nx + len(columns)):
            value = x[k] if k < self.nx else u[columns[k - self.nx]]
            h = FD_STEP * max(1.0, abs(value))
            ends = []
            for shifted in (value + h, value - h):
                xp, up = x.copy(), u.copy()
                if k < self.nx:
                    xp[k] = shifted
                else:
                    up[columns[k - self.nx]] = shifted
                fk = self.derivatives(xp, up)
                ends.append(np.concatenate([fk, self.get(list(outputs))]) if len(outputs) else fk)
            J[:, k] = (ends[0] - ends[1]) / (2.0 * h)
        self.set_point(x, u)
        return _split(f, J, self.nx, y if len(outputs) else None)

    def directional(self, unknowns: list[str], knowns: list[str], seed: np.ndarray) -> np.ndarray:
        """Directional derivative of the named unknowns along `seed` on the named knowns."""
        vu = self.value_references(unknowns)
        vk = self.value_references(knowns)
        seed = np.ascontiguousarray(seed, dtype=float)
        out = np.zeros(len(unknowns))
        self._call("fmi2GetDirectionalDerivative", _uints(vu), len(vu), _uints(vk), len(vk), _doubles(seed),
                   _doubles(out))
        return out

    def get(self, names: list[str]) -> np.ndarray:
        """Current values of Real variables (outputs are computed at the last set point)."""
        vrs = self.value_references(names)
        out = np.zeros(len(names))
        self._call("fmi2GetReal", _uints(vrs), len(names), _doubles(out))
        return out

    def outputs_at(self, x: np.ndarray, u: np.ndarray, names: list[str]) -> np.ndarray:
        """Values of the named outputs at state x and input u."""
        self.set_point(x, u)
        return self.get(names)
