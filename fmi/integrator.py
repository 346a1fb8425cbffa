"""Adaptive integration of an FMU instance in compiled code (native/integrate.c, the
Dormand-Prince 5(4) pair with error control), with some inputs following a table over
node times, linear or constant between the nodes, and the others held fixed."""

from __future__ import annotations

from ctypes import POINTER, Structure, c_char, c_double, c_int, c_long, c_uint, c_void_p
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from towcable.fmi.instance import FMUInstance
from towcable.fmi.compiled import DOPRI5_HEADER, doubles, load, pointer

MAX_STEPS = 1_000_000  # per call: a cap that no sound integration of a manoeuvre reaches
MESSAGE_SIZE = 256


class _Model(Structure):
    _fields_ = [("component", c_void_p), ("set_time", c_void_p), ("set_states", c_void_p), ("set_real", c_void_p),
                ("get_derivatives", c_void_p), ("nx", c_int), ("nu", c_int), ("nc", c_int),
                ("vr_inputs", POINTER(c_uint)), ("control_index", POINTER(c_int)), ("inputs", POINTER(c_double)),
                ("n_nodes", c_int), ("t_nodes", POINTER(c_double)), ("u_nodes", POINTER(c_double)),
                ("constant", c_int)]


SOURCE = Path(__file__).parent / "native" / "integrate.c"
SOURCES = (SOURCE, (DOPRI5_HEADER,))  # the C file, and the headers of its cache key


def _library():
    lib = load(*SOURCES)
    lib.integrate.argtypes = [POINTER(_Model), POINTER(c_double), c_int, POINTER(c_double), c_double,
                              POINTER(c_double), c_long, POINTER(c_double), POINTER(c_long), POINTER(c_char), c_int]
    lib.integrate.restype = c_int
    return lib



@dataclass(frozen=True)
class ControlTable:
    """Inputs over time: values u at node times t, linear in between, or (constant) one
    row per interval between nodes."""

    names: tuple[str, ...]
    t: np.ndarray  # (nodes,), s, increasing
    u: np.ndarray  # (nodes, nc) linear, (nodes - 1, nc) constant
    constant: bool = False


def _check_shapes(fmu: FMUInstance, x0, t_out, table: ControlTable, inputs) -> None:
    """What the compiled code reads must be there: it is checked here, not there."""
    t, rows = np.asarray(table.t), len(table.u)
    problems = [
        (len(x0) != fmu.nx, f"x0 has {len(x0)} values; the FMU has {fmu.nx} states"),
        (len(inputs) != fmu.nu, f"inputs has {len(inputs)} values; the FMU has {fmu.nu} inputs"),
        (len(t_out) < 1 or np.any(np.diff(t_out) < 0), "t_out must hold at least one time, not decreasing"),
        (len(t) < 2 or np.any(np.diff(t) <= 0), "the control table needs at least two increasing node times"),
        (rows != len(t) - (1 if table.constant else 0),
         f"the control table has {rows} rows of values for {len(t)} nodes "
         f"({'one per interval' if table.constant else 'one per node'} expected)"),
        (np.size(table.u) != rows * len(table.names), "the control table needs one value per control in each row"),
    ]
    for bad, message in problems:
        if bad:
            raise ValueError(message)


def integrate(fmu: FMUInstance, x0: np.ndarray, t_out: np.ndarray, table: ControlTable, inputs: np.ndarray,
              rtol: float) -> tuple[np.ndarray, int]:
    """The states at every output time t_out (from t_out[0], where the state is x0), and the
    number of right-hand-side evaluations. Absolute tolerances are rtol times the states'
    nominal values. Raises FMUError (FMUDiscard outside the model's domain) on failure."""
    _check_shapes(fmu, x0, t_out, table, inputs)
    lib = _library()
    vr_inputs = fmu.value_references(fmu.input_names)
    control_index = np.ascontiguousarray([fmu.input_names.index(n) for n in table.names], dtype=np.int32)
    inputs = np.ascontiguousarray(inputs, dtype=float)
    t_nodes = np.ascontiguousarray(table.t, dtype=float)
    u_nodes = np.ascontiguousarray(np.reshape(table.u, (len(table.u), len(table.names))), dtype=float)
    model = _Model(fmu.component, fmu.function_address("fmi2SetTime"), fmu.function_address("fmi2SetContinuousStates"),
                   fmu.function_address("fmi2SetReal"), fmu.function_address("fmi2GetDerivatives"), fmu.nx, fmu.nu,
                   len(table.names), pointer(vr_inputs, c_uint), pointer(control_index, c_int), doubles(inputs),
                   len(t_nodes), doubles(t_nodes), doubles(u_nodes), int(table.constant))
    x0 = np.ascontiguousarray(x0, dtype=float)
    t_out = np.ascontiguousarray(t_out, dtype=float)
    atol = np.ascontiguousarray(rtol * fmu.nominals, dtype=float)
    x_out = np.empty((len(t_out), fmu.nx))
    evaluations = c_long(0)
    message = (c_char * MESSAGE_SIZE)()
    status = lib.integrate(model, doubles(x0), len(t_out), doubles(t_out), rtol, doubles(atol),
                           MAX_STEPS, doubles(x_out), evaluations, message, MESSAGE_SIZE)
    fmu.check(f"the integrator ({message.value.decode()})", status)
    return x_out, evaluations.value
