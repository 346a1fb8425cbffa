"""The compiled shooting kernel (native/shooting.c), driven through ctypes. It calls the
FMU through the FMU's own fmi2 function pointers, so it works on any Model-Exchange FMU,
and on one without directional derivatives by central differences, as the Python path
does."""

from __future__ import annotations

from ctypes import CDLL, POINTER, Structure, c_char, c_double, c_int, c_uint, c_void_p
from pathlib import Path

import numpy as np

from towcable.fmi import FMUInstance
from towcable.fmi.native import doubles, load, pointer
from towcable.optimizer.shooting import Interval, IntervalResult

NATIVE = Path(__file__).parent / "native"
MESSAGE_SIZE = 256


def library() -> CDLL:
    """The kernel, built unless an identical build is cached."""
    lib = load(NATIVE / "shooting.c", (NATIVE / "shooting.h",))
    args = [POINTER(_Model), POINTER(c_double), POINTER(c_double), POINTER(c_double), c_double, c_int, c_int]
    lib.shooting_integrate.argtypes = args + [POINTER(c_double)] * 4 + [POINTER(c_char), c_int]
    lib.shooting_propagate.argtypes = args + [POINTER(c_double), POINTER(c_char), c_int]
    lib.shooting_signals.argtypes = [POINTER(_Model)] + [POINTER(c_double)] * 5 + [POINTER(c_char), c_int]
    lib.shooting_integrate.restype = lib.shooting_propagate.restype = lib.shooting_signals.restype = c_int
    return lib


class _Model(Structure):
    _fields_ = [("component", c_void_p), ("set_states", c_void_p), ("set_real", c_void_p),
                ("get_derivatives", c_void_p), ("get_dd", c_void_p), ("get_real", c_void_p),
                ("nx", c_int), ("nu", c_int), ("nc", c_int), ("ns", c_int), ("fd", c_int),
                ("vr_states", POINTER(c_uint)), ("vr_derivatives", POINTER(c_uint)), ("vr_inputs", POINTER(c_uint)),
                ("vr_signals", POINTER(c_uint)), ("control_index", POINTER(c_int)), ("inputs", POINTER(c_double))]



class CompiledInterval(Interval):
    """An Interval whose RK4 stages and sensitivities run in the compiled kernel."""

    def __init__(self, fmu: FMUInstance, controls: tuple[str, ...], signals: list[str], steps: int,
                 intervals_per_phase: int, inputs: np.ndarray | None = None):
        super().__init__(fmu, controls, signals, steps, intervals_per_phase, inputs)
        self._lib = library()
        self._arrays = {"vr_states": fmu.value_references(fmu.state_names),
                        "vr_derivatives": fmu.value_references(fmu.derivative_names),
                        "vr_inputs": fmu.value_references(fmu.input_names),
                        "vr_signals": fmu.value_references(self.signals),
                        "control_index": np.ascontiguousarray(self.control_index, dtype=np.int32)}
        a = self._arrays
        self._model = _Model(
            fmu.component, fmu.function_address("fmi2SetContinuousStates"), fmu.function_address("fmi2SetReal"),
            fmu.function_address("fmi2GetDerivatives"), fmu.function_address("fmi2GetDirectionalDerivative"),
            fmu.function_address("fmi2GetReal"), fmu.nx, fmu.nu, self.nc, len(self.signals),
            0 if fmu.provides_directional_derivatives else 1,
            pointer(a["vr_states"], c_uint), pointer(a["vr_derivatives"], c_uint), pointer(a["vr_inputs"], c_uint),
            pointer(a["vr_signals"], c_uint), pointer(a["control_index"], c_int), doubles(self.u))
        self._message = (c_char * MESSAGE_SIZE)()

    def _controls(self, u_a, u_b) -> tuple[np.ndarray, np.ndarray]:
        ua = np.ascontiguousarray(np.atleast_1d(u_a), dtype=float)
        ub = np.ascontiguousarray(np.atleast_1d(u_b), dtype=float)
        if len(ua) != self.nc or len(ub) != self.nc:
            raise ValueError(f"expected {self.nc} control values, got {len(ua)} and {len(ub)}")
        return ua, ub

    def _state(self, x: np.ndarray) -> np.ndarray:
        x = np.ascontiguousarray(x, dtype=float)
        if x.shape != (self.nx,):
            raise ValueError(f"expected a state of {self.nx} values, got shape {x.shape}")
        return x

    def _raise(self, status: int) -> None:
        self.fmu.check(f"the shooting kernel ({self._message.value.decode()})", status)

    def integrate(self, x0: np.ndarray, u_a, u_b, T: float) -> IntervalResult:
        nx, M, ns = self.nx, self.steps, len(self.signals)
        nz = nx + 2 * self.nc + 1
        x0 = self._state(x0)
        ua, ub = self._controls(u_a, u_b)
        x, X = np.empty(nx), np.empty((nx, nz))
        sig, dsig = np.zeros((M + 1, ns)), np.zeros((M + 1, ns, nz))
        status = self._lib.shooting_integrate(self._model, doubles(x0), doubles(ua), doubles(ub),
                                              float(T), M, self.N, doubles(x), doubles(X),
                                              doubles(sig), doubles(dsig), self._message, MESSAGE_SIZE)
        self._raise(status)
        return IntervalResult(x, X, sig, dsig)

    def signals_at(self, x: np.ndarray, uc) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        ns = len(self.signals)
        x = self._state(x)
        uc, _ = self._controls(uc, uc)
        y, C, D = np.empty(ns), np.empty((ns, self.nx)), np.empty((ns, self.nc))
        if ns:
            status = self._lib.shooting_signals(self._model, doubles(x), doubles(uc), doubles(y),
                                                doubles(C), doubles(D), self._message, MESSAGE_SIZE)
            self._raise(status)
        return y, C, D

    def propagate(self, x0: np.ndarray, u_a, u_b, T: float, steps: int | None = None) -> np.ndarray:
        x0 = self._state(x0)
        ua, ub = self._controls(u_a, u_b)
        x = np.empty(self.nx)
        status = self._lib.shooting_propagate(self._model, doubles(x0), doubles(ua), doubles(ub),
                                              float(T), steps or self.steps, self.N, doubles(x), self._message,
                                              MESSAGE_SIZE)
        self._raise(status)
        return x
