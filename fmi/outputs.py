"""Outputs of an FMU instance at many points (state and inputs each) in one compiled call
(native/outputs.c), where calling the FMU point by point from Python costs three calls a point."""

from __future__ import annotations

from ctypes import POINTER, Structure, c_char, c_double, c_int, c_uint, c_void_p
from pathlib import Path

import numpy as np

from towcable.fmi.instance import FMUInstance
from towcable.fmi.compiled import doubles, load, pointer

MESSAGE_SIZE = 256
SOURCE = Path(__file__).parent / "native" / "outputs.c"


class _Model(Structure):
    _fields_ = [("component", c_void_p), ("set_states", c_void_p), ("set_real", c_void_p), ("get_real", c_void_p),
                ("nx", c_int), ("nu", c_int), ("ny", c_int), ("vr_inputs", POINTER(c_uint)),
                ("vr_outputs", POINTER(c_uint))]


def _library():
    lib = load(SOURCE)
    lib.outputs_along.argtypes = [POINTER(_Model), c_int, POINTER(c_double), POINTER(c_double), POINTER(c_double),
                                  POINTER(c_char), c_int]
    lib.outputs_along.restype = c_int
    return lib


def outputs_along(fmu: FMUInstance, x: np.ndarray, u: np.ndarray, names: list[str]) -> np.ndarray:
    """The named Real variables at every point k, the state x[k] (points, nx) and the inputs
    u[k] (points, nu): (points, len(names)), as FMUInstance.outputs_at gives them one by one.
    Raises FMUError (FMUDiscard outside the model's domain) naming the point it stopped at."""
    x = np.ascontiguousarray(x, dtype=float)
    u = np.ascontiguousarray(u, dtype=float)
    if x.ndim != 2 or x.shape[1] != fmu.nx:
        raise ValueError(f"x must be (points, {fmu.nx}): one row of the FMU's {fmu.nx} states a point, got {x.shape}")
    if u.shape != (len(x), fmu.nu):
        raise ValueError(f"u must be ({len(x)}, {fmu.nu}): one row of the FMU's {fmu.nu} inputs a point, "
                         f"got {u.shape}")
    vr_inputs = fmu.value_references(fmu.input_names)
    vr_outputs = fmu.value_references(names)
    model = _Model(fmu.component, fmu.function_address("fmi2SetContinuousStates"), fmu.function_address("fmi2SetReal"),
                   fmu.function_address("fmi2GetReal"), fmu.nx, fmu.nu, len(names), pointer(vr_inputs, c_uint),
                   pointer(vr_outputs, c_uint))
    y = np.empty((len(x), len(names)))
    message = (c_char * MESSAGE_SIZE)()
    status = _library().outputs_along(model, len(x), doubles(x), doubles(u), doubles(y), message, MESSAGE_SIZE)
    fmu.check(f"the outputs ({message.value.decode()})", status)
    return y
