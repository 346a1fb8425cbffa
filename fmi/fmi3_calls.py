"""An FMI 3.0 Model-Exchange instance behind the FMI 2.0 calls of the runtime and of its
compiled callers (native/fmi3_calls.c): the calls keep their fmi2 names and signatures,
the component is the Calls struct that holds the instance and its fmi3 functions, and
value references are the scalar view's (scalar_view.py)."""

from __future__ import annotations

from ctypes import CDLL, POINTER, Structure, addressof, c_double, c_int, c_size_t, c_uint, c_void_p, cast
from pathlib import Path

from towcable.fmi.compiled import FMI_HEADER_DIR, load
from towcable.fmi.scalar_view import ScalarView

SOURCE = Path(__file__).parent / "native" / "fmi3_calls.c"
HEADERS = (FMI_HEADER_DIR / "fmi3FunctionTypes.h", FMI_HEADER_DIR / "fmi3PlatformTypes.h")

# the fmi3 functions the Calls struct holds, in its order
FMI3_FUNCTIONS = ("Reset", "EnterInitializationMode", "ExitInitializationMode", "UpdateDiscreteStates",
                  "EnterContinuousTimeMode", "EnterEventMode", "GetFMUState", "SetFMUState", "FreeFMUState",
                  "GetFloat64", "SetFloat64", "GetInt32", "SetInt32", "GetBoolean", "SetBoolean", "SetTime",
                  "SetContinuousStates", "GetContinuousStates", "GetContinuousStateDerivatives",
                  "GetEventIndicators", "GetDirectionalDerivative")
P, S = c_void_p, c_size_t
# the fmi2 calls provided, by name, with their arguments after the component
FMI2_CALLS = {
    "fmi2Reset": [], "fmi2SetupExperiment": [c_int, c_double, c_double, c_int, c_double],
    "fmi2EnterInitializationMode": [], "fmi2ExitInitializationMode": [], "fmi2NewDiscreteStates": [P],
    "fmi2EnterContinuousTimeMode": [], "fmi2EnterEventMode": [], "fmi2GetFMUstate": [P], "fmi2SetFMUstate": [P],
    "fmi2FreeFMUstate": [P], "fmi2SetTime": [c_double], "fmi2SetContinuousStates": [P, S],
    "fmi2GetContinuousStates": [P, S], "fmi2GetDerivatives": [P, S], "fmi2GetEventIndicators": [P, S],
    "fmi2GetReal": [P, S, P], "fmi2SetReal": [P, S, P], "fmi2GetInteger": [P, S, P], "fmi2SetInteger": [P, S, P],
    "fmi2GetBoolean": [P, S, P], "fmi2SetBoolean": [P, S, P], "fmi2GetDirectionalDerivative": [P, S, P, S, P, P],
}


class _ScalarRef(Structure):
    _fields_ = [("vr", c_uint), ("element", c_uint), ("size", c_uint)]


class _Calls(Structure):
    _fields_ = [("instance", c_void_p), *((name, c_void_p) for name in FMI3_FUNCTIONS),
                ("reals", POINTER(_ScalarRef)), ("integers", POINTER(_ScalarRef)), ("booleans", POINTER(_ScalarRef)),
                ("n_reals", c_size_t), ("n_integers", c_size_t), ("n_booleans", c_size_t),
                ("buffer", POINTER(c_double)), ("tolerance_defined", c_int), ("tolerance", c_double),
                ("start_time", c_double)]


def _library() -> CDLL:
    lib = load(SOURCE, HEADERS)
    for name, args in FMI2_CALLS.items():
        function = getattr(lib, name.removeprefix("fmi2"))
        function.argtypes, function.restype = [c_void_p, *args], c_int
    return lib


class Fmi3Calls(dict):
    """The fmi2 calls on one FMI 3.0 instance, by their fmi2 names; `component` is what
    each takes first. Keeps alive everything the struct points to."""

    def __init__(self, dll: CDLL, instance: int, view: ScalarView):
        super().__init__()
        lib = _library()
        by_type = {kind: [v for v in view.modelVariables if v.type == kind] for kind in ("Real", "Integer", "Boolean")}
        self._refs = {kind: (_ScalarRef * max(1, len(vs)))(*((v.declared, v.element, v.size) for v in vs))
                      for kind, vs in by_type.items()}
        self._buffer = (c_double * (4 * max(1, len(by_type["Real"]))))()
        addresses = [cast(getattr(dll, f"fmi3{name}"), c_void_p).value for name in FMI3_FUNCTIONS]
        self._calls = _Calls(instance, *addresses, self._refs["Real"], self._refs["Integer"], self._refs["Boolean"],
                             len(by_type["Real"]), len(by_type["Integer"]), len(by_type["Boolean"]), self._buffer,
                             0, 0.0, 0.0)
        self.component = c_void_p(addressof(self._calls))
        for name in FMI2_CALLS:
            self[name] = getattr(lib, name.removeprefix("fmi2"))

    def __missing__(self, name: str):
        raise KeyError(f"{name}: not one of the FMI 2.0 calls an FMI 3.0 FMU is run by here")
