"""The compiled shooting kernel (native/shooting.c), driven through ctypes. It calls the
FMU through the FMU's own fmi2 function pointers, so it works on any Model-Exchange FMU,
and on one without directional derivatives by central differences, as the Python path
does."""

from __future__ import annotations

from ctypes import CDLL, POINTER, Structure, c_char, c_double, c_int, c_uint, c_void_p
from pathlib import Path

import numpy as np

from towcable.fmi import FMUInstance
from towcable.fmi.compiled import VECTOR_CLONES_HEADER, doubles, load, pointer
from towcable.optimizer.shooting import Interval, IntervalBatch, IntervalResult

NATIVE = Path(__file__).parent / "native"
SOURCES = (NATIVE / "shooting.c", (NATIVE / "shooting.h", VECTOR_CLONES_HEADER))  # the source, the headers it includes
MESSAGE_SIZE = 256


def library() -> CDLL:
    """The kernel, built unless an identical build is cached."""
    kernel = load(*SOURCES)
    doubles_p = POINTER(c_double)
    kernel.shooting_integrate.argtypes = ([POINTER(_Model), c_int, doubles_p, doubles_p, doubles_p, doubles_p, c_int,
                                           c_int] + [doubles_p] * 4 + [POINTER(c_char), c_int])
    kernel.shooting_signals.argtypes = [POINTER(_Model), c_int, doubles_p, doubles_p, c_int, doubles_p, doubles_p,
                                        doubles_p, POINTER(c_char), c_int]
    kernel.shooting_integrate.restype = kernel.shooting_signals.restype = c_int
    return kernel


class _Model(Structure):
    """The model as the kernel calls it (native/shooting.h): the FMU's component, its fmi2
    functions, its sizes and value references, the controls' inputs and every input's value."""

    _fields_ = [("component", c_void_p), ("set_states", c_void_p), ("set_real", c_void_p),
                ("get_derivatives", c_void_p), ("get_dd", c_void_p), ("get_real", c_void_p),
                ("nx", c_int), ("nu", c_int), ("nc", c_int), ("ns", c_int), ("fd", c_int),
                ("vr_states", POINTER(c_uint)), ("vr_derivatives", POINTER(c_uint)), ("vr_inputs", POINTER(c_uint)),
                ("vr_signals", POINTER(c_uint)), ("control_index", POINTER(c_int)), ("inputs", POINTER(c_double))]


class CompiledInterval(Interval):
    """An Interval whose RK4 stages and sensitivities run in the compiled kernel."""

    def __init__(self, fmu: FMUInstance, controls: tuple[str, ...], signals: list[str], steps: int,
                 inputs: np.ndarray | None = None):
        super().__init__(fmu, controls, signals, steps, inputs)
        self._kernel = library()
        self._arrays = {"vr_states": fmu.value_references(fmu.state_names),
                        "vr_derivatives": fmu.value_references(fmu.derivative_names),
                        "vr_inputs": fmu.value_references(fmu.input_names),
                        "vr_signals": fmu.value_references(self.signals),
                        "control_index": np.ascontiguousarray(self.control_index, dtype=np.int32)}
        arrays = self._arrays
        self._model = _Model(
            fmu.component, fmu.function_address("fmi2SetContinuousStates"), fmu.function_address("fmi2SetReal"),
            fmu.function_address("fmi2GetDerivatives"), fmu.function_address("fmi2GetDirectionalDerivative"),
            fmu.function_address("fmi2GetReal"), fmu.nx, fmu.nu, self.nc, len(self.signals),
            0 if fmu.provides_directional_derivatives else 1,
            pointer(arrays["vr_states"], c_uint), pointer(arrays["vr_derivatives"], c_uint),
            pointer(arrays["vr_inputs"], c_uint), pointer(arrays["vr_signals"], c_uint),
            pointer(arrays["control_index"], c_int), doubles(self.u))
        self._message = (c_char * MESSAGE_SIZE)()

    def _rows(self, values, width: int, name: str) -> np.ndarray:
        """values as a C-contiguous (n, width) array of floats, or a clear error."""
        values = np.ascontiguousarray(values, dtype=float)
        if values.ndim != 2 or values.shape[1] != width:
            raise ValueError(f"expected {name} as rows of {width} values, got shape {values.shape}")
        return values

    def _raise(self, status: int) -> None:
        self.fmu.check(f"the shooting kernel ({self._message.value.decode()})", status)

    def _run(self, x0, u_a, u_b, h, steps: int, sensitivities: bool) -> IntervalBatch:
        nx, nc, ns = self.nx, self.nc, len(self.signals)
        x0, ua, ub = self._rows(x0, nx, "states"), self._rows(u_a, nc, "controls"), self._rows(u_b, nc, "controls")
        h = np.ascontiguousarray(np.broadcast_to(np.asarray(h, dtype=float), (len(x0),)))
        if not len(x0) == len(ua) == len(ub):
            raise ValueError(f"{len(x0)} states for {len(ua)} and {len(ub)} control rows")
        n, nz = len(x0), nx + 2 * nc + 1
        x, sig = np.empty((n, nx)), np.empty((n, steps + 1, ns))
        X = np.empty((n, nx, nz)) if sensitivities else None
        dsig = np.empty((n, steps + 1, ns, nz)) if sensitivities else None
        none = POINTER(c_double)()
        status = self._kernel.shooting_integrate(
            self._model, n, doubles(x0), doubles(ua), doubles(ub), doubles(h), steps, int(sensitivities),
            doubles(x), doubles(X) if sensitivities else none, doubles(sig), doubles(dsig) if sensitivities else none,
            self._message, MESSAGE_SIZE)
        self._raise(status)
        return IntervalBatch(x, X, sig, dsig)

    def integrate_batch(self, x0, u_a, u_b, h, sensitivities: bool = True) -> IntervalBatch:
        return self._run(x0, u_a, u_b, h, self.steps, sensitivities)

    def integrate(self, x0: np.ndarray, u_a, u_b, h: float) -> IntervalResult:
        batch = self._run(np.atleast_2d(x0), np.atleast_2d(u_a), np.atleast_2d(u_b), h, self.steps, True)
        return IntervalResult(batch.x_end[0], batch.dx_end[0], batch.signals[0], batch.dsignals[0])

    def ends(self, x0, u_a, u_b, h, steps: int) -> tuple[np.ndarray, np.ndarray]:
        batch = self._run(x0, u_a, u_b, h, steps, False)
        return batch.x_end, batch.signals[:, -1]

    def signals_batch(self, x, uc, derivatives: bool = True):
        nx, nc, ns = self.nx, self.nc, len(self.signals)
        x, uc = self._rows(x, nx, "states"), self._rows(uc, nc, "controls")
        n = len(x)
        y = np.empty((n, ns))
        C, D = (np.empty((n, ns, nx)), np.empty((n, ns, nc))) if derivatives else (None, None)
        if ns and n:
            none = POINTER(c_double)()
            status = self._kernel.shooting_signals(self._model, n, doubles(x), doubles(uc), int(derivatives),
                                                   doubles(y), doubles(C) if derivatives else none,
                                                   doubles(D) if derivatives else none, self._message, MESSAGE_SIZE)
            self._raise(status)
        return y, C, D

    def signals_at(self, x: np.ndarray, uc) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        y, C, D = self.signals_batch(np.atleast_2d(x), np.atleast_2d(uc))
        return y[0], C[0], D[0]
