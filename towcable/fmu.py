"""Python handle on one instance of the cable FMU, through fmpy's raw fmi2 calls.

The hot paths (derivatives, Jacobians) reuse preallocated buffers and call the
FMU's C functions directly; every call's status is checked and a failure raises
FMUError carrying the messages the FMU logged."""

from __future__ import annotations

import shutil
import tempfile
from ctypes import POINTER, byref, c_double, c_int, c_uint
from pathlib import Path

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import (
    FMU2Model,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    fmi2EventInfo,
)
from fmpy import calloc, free
from fmpy.logging import addLoggerProxy

from model import VariableTable

_STATUS = ["ok", "warning", "discard", "error", "fatal", "pending"]


class FMUError(RuntimeError):
    """An FMI call failed; the message includes what the FMU logged."""


def _doubles(a: np.ndarray):
    return a.ctypes.data_as(POINTER(c_double))


def _vrs(values) -> np.ndarray:
    return np.ascontiguousarray(values, dtype=np.uint32)


class CableFMU:
    """A cable FMU instance held in continuous-time mode, ready for evaluation.

    parameters: values by FMI name (e.g. {"m_end": 150.0, "wind_speed": -5.0}).
    start: start values of states by name (before the equilibrium solve).
    equilibrium: solve for the towed equilibrium angles at initialization."""

    def __init__(self, fmu_path: str | Path, parameters: dict | None = None, start: dict | None = None,
                 equilibrium: bool = True, instance_name: str = "towcable"):
        self.path = Path(fmu_path)
        if not self.path.is_file():
            raise FileNotFoundError(f"no FMU at {self.path}")
        self.model_description = md = read_model_description(str(self.path))
        self.n = sum(1 for v in md.modelVariables if v.name.startswith("theta["))
        self.table = table = VariableTable(self.n)
        by_name = {v.name: v for v in md.modelVariables}
        for v in table.variables:
            if v.name not in by_name or by_name[v.name].valueReference != v.vr:
                raise FMUError(f"{self.path} does not match the model table (variable {v.name})")
        self.guid = md.guid
        self.nx, self.nu = 2 * self.n + 6, len(table.inputs)
        self.state_names = table.state_names
        self.messages: list[str] = []
        self._unzipdir = extract(str(self.path), unzipdir=tempfile.mkdtemp(prefix="towcable-fmu-"))
        self._callbacks = fmi2CallbackFunctions()
        self._callbacks.logger = fmi2CallbackLoggerTYPE(self._log)
        self._callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        self._callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        addLoggerProxy(byref(self._callbacks))
        self.fmu = FMU2Model(guid=md.guid, modelIdentifier=md.modelExchange.modelIdentifier,
                             unzipDirectory=self._unzipdir, instanceName=instance_name)
        self._raw = self.fmu._functions
        self.fmu.instantiate(callbacks=self._callbacks)
        self._c = self.fmu.component

        self._vr_states = _vrs([v.vr for v in table.states])
        self._vr_derivatives = _vrs([v.vr for v in table.derivatives])
        self._vr_inputs = _vrs([v.vr for v in table.inputs])
        self._vr_knowns = _vrs(np.concatenate([self._vr_states, self._vr_inputs]))
        self._x = np.zeros(self.nx)
        self._u = np.zeros(self.nu)
        self._xdot = np.zeros(self.nx)
        self._seed = np.zeros(1)
        self._column = np.zeros(self.nx)
        self._jv_seed = np.zeros(self.nx + self.nu)
        self._one_vr = np.zeros(1, dtype=np.uint32)
        self._vr_cache: dict[tuple, np.ndarray] = {}
        self.initialize(parameters, start, equilibrium)

    # ------------------------------------------------------------ lifecycle

    def _log(self, env, instance, status, category, message):
        self.messages.append(f"[{_STATUS[status] if 0 <= status < 6 else status}] {message.decode('utf-8', 'replace')}")

    def _check(self, function: str, status: int) -> None:
        if status > 1:
            detail = "; ".join(self.messages[-3:]) or "no message"
            raise FMUError(f"{function} failed ({_STATUS[status] if status < 6 else status}): {detail}")

    def _call(self, function: str, *args) -> None:
        self._check(function, self._raw[function](self._c, *args))

    def set_values(self, values: dict) -> None:
        """Sets variables by FMI name, each through the setter of its type."""
        for name, value in values.items():
            v = self.table[name]
            vr = (c_uint * 1)(v.vr)
            if v.type == "Real":
                self._call("fmi2SetReal", vr, 1, (c_double * 1)(float(value)))
            elif v.type == "Integer":
                self._call("fmi2SetInteger", vr, 1, (c_int * 1)(int(value)))
            else:
                self._call("fmi2SetBoolean", vr, 1, (c_int * 1)(1 if value else 0))

    def initialize(self, parameters: dict | None = None, start: dict | None = None, equilibrium: bool = True) -> None:
        """(Re)initializes the instance with these parameters and start values."""
        self.init_args = (dict(parameters or {}), dict(start or {}), equilibrium)
        self._tunables: dict = {}
        self._call("fmi2Reset")
        self.messages.clear()
        self.set_values(dict(parameters or {}))
        self.set_values(dict(start or {}))
        self.set_values({"start_at_equilibrium": equilibrium})
        self._call("fmi2SetupExperiment", 0, 0.0, 0.0, 0, 0.0)
        self._call("fmi2EnterInitializationMode")
        self._call("fmi2ExitInitializationMode")
        self._enter_continuous()
        self._call("fmi2GetContinuousStates", _doubles(self._x), self.nx)
        self.x0 = self._x.copy()

    def _enter_continuous(self) -> None:
        info = fmi2EventInfo()
        info.newDiscreteStatesNeeded = 1
        while info.newDiscreteStatesNeeded:
            self._call("fmi2NewDiscreteStates", byref(info))
        self._call("fmi2EnterContinuousTimeMode")

    def set_tunable(self, values: dict) -> None:
        """Changes tunable parameters (m_end at a pickup) through an event; values already
        in force are not set again."""
        changed = {k: v for k, v in values.items() if self._tunables.get(k) != v}
        if not changed:
            return
        self._call("fmi2EnterEventMode")
        self.set_values(changed)
        self._tunables.update(changed)
        self._enter_continuous()

    def close(self) -> None:
        if getattr(self, "_c", None):
            self.fmu.freeInstance()
            self._c = None
        if getattr(self, "_unzipdir", None):
            shutil.rmtree(self._unzipdir, ignore_errors=True)
            self._unzipdir = None

    def __enter__(self) -> "CableFMU":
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
        """Value references of Real variables by name, looked up once per list."""
        key = tuple(names)
        vrs = self._vr_cache.get(key)
        if vrs is None:
            vrs = self._vr_cache[key] = _vrs([self.table[name].vr for name in key])
        return vrs

    def set_point(self, x: np.ndarray, u: np.ndarray) -> None:
        """Sets the continuous states and the inputs."""
        self._x[:] = x
        self._u[:] = u
        self._call("fmi2SetContinuousStates", _doubles(self._x), self.nx)
        self._call("fmi2SetReal", self._vr_inputs.ctypes.data_as(POINTER(c_uint)), self.nu, _doubles(self._u))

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
        self._call("fmi2GetDirectionalDerivative",
                   self._vr_derivatives.ctypes.data_as(POINTER(c_uint)), self.nx,
                   self._vr_knowns.ctypes.data_as(POINTER(c_uint)), self.nx + self.nu,
                   _doubles(self._jv_seed), _doubles(self._column))
        return self._column.copy()

    def jacobian(self, x: np.ndarray, u: np.ndarray, inputs: list[str] | None = None,
                 outputs: list[str] | tuple = ()) -> tuple[np.ndarray, ...]:
        """f(x, u) with its exact Jacobians A = df/dx (nx, nx) and B = df/du (nx, nu), one
        directional-derivative call per state and input. With `inputs`, B has only those
        columns; with `outputs`, also returns their values y, C = dy/dx and D = dy/du."""
        self.set_point(x, u)
        self._call("fmi2GetDerivatives", _doubles(self._xdot), self.nx)
        input_vrs = self._vr_inputs if inputs is None else self.value_references(inputs)
        output_vrs = self.value_references(outputs)
        knowns = np.concatenate([self._vr_states, input_vrs])
        unknowns = _vrs(np.concatenate([self._vr_derivatives, output_vrs]))
        nk, nun = len(knowns), len(unknowns)
        J = np.empty((nk, nun))
        p_unknowns = unknowns.ctypes.data_as(POINTER(c_uint))
        one = self._one_vr.ctypes.data_as(POINTER(c_uint))
        seed = _doubles(self._seed)
        self._seed[0] = 1.0
        f = self._raw["fmi2GetDirectionalDerivative"]
        for k, vr in enumerate(knowns):
            self._one_vr[0] = vr
            self._check("fmi2GetDirectionalDerivative", f(self._c, p_unknowns, nun, one, 1, seed, _doubles(J[k])))
        JT = J.T
        A, B = JT[: self.nx, : self.nx].copy(), JT[: self.nx, self.nx:].copy()
        if not len(outputs):
            return self._xdot.copy(), A, B
        y = self.get(list(outputs))
        return self._xdot.copy(), A, B, y, JT[self.nx:, : self.nx].copy(), JT[self.nx:, self.nx:].copy()

    def directional(self, unknowns: list[str], knowns: list[str], seed: np.ndarray) -> np.ndarray:
        """Directional derivative of the named unknowns along `seed` on the named knowns."""
        vu = self.value_references(unknowns)
        vk = self.value_references(knowns)
        seed = np.ascontiguousarray(seed, dtype=float)
        out = np.zeros(len(unknowns))
        self._call("fmi2GetDirectionalDerivative", vu.ctypes.data_as(POINTER(c_uint)), len(vu),
                   vk.ctypes.data_as(POINTER(c_uint)), len(vk), _doubles(seed), _doubles(out))
        return out

    def get(self, names: list[str]) -> np.ndarray:
        """Current values of Real variables (outputs are computed at the last set point)."""
        vrs = self.value_references(names)
        out = np.zeros(len(names))
        self._call("fmi2GetReal", vrs.ctypes.data_as(POINTER(c_uint)), len(names), _doubles(out))
        return out

    def outputs_at(self, x: np.ndarray, u: np.ndarray, names: list[str]) -> np.ndarray:
        """Values of the named outputs at state x and input u."""
        self.set_point(x, u)
        return self.get(names)
