"""Cost of one derivative evaluation and one full Jacobian through fmpy, for n = 6 and 20:
fmpy's convenience wrappers against its raw fmi2 functions with preallocated buffers
(FMUInstance's methods), and a derivative evaluation as an integrator's callbacks make it
(FMUInstance.c_function on ctypes pointers, as the truth plant's CVode does).
Prints microseconds per call (best of several repeats)."""

from __future__ import annotations

import ctypes
import time

import numpy as np

from towcable.fmu_build import build_fmu
from towcable.model.cable_fmu import CableFMU


def best_us(fn, number: int, repeat: int = 5) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        times.append((time.perf_counter() - t0) / number)
    return min(times) * 1e6


def callback_derivatives(fmu: CableFMU, x: np.ndarray):
    """set_x and get_dx as CVode's callbacks run them: the states alternate between x and a
    point beside it, so that every call evaluates the model."""
    nx, component = fmu.nx, fmu.component
    set_states, get_derivatives = fmu.c_function("fmi2SetContinuousStates"), fmu.c_function("fmi2GetDerivatives")
    beside = x.copy()
    beside[4] += 1e-9
    points = [p.ctypes.data_as(ctypes.POINTER(ctypes.c_double)) for p in (x, beside)]
    xdot = (ctypes.c_double * nx)()
    turn = [0]

    def call() -> None:
        turn[0] ^= 1
        fmu.check("fmi2SetContinuousStates", set_states(component, points[turn[0]], nx))
        fmu.check("fmi2GetDerivatives", get_derivatives(component, xdot, nx))

    return call


def main() -> None:
    print(f"{'n':>3} {'path':<12} {'derivatives (us)':>17} {'full Jacobian (us)':>19} {'J.v (us)':>9}")
    for n in (6, 20):
        fmu = CableFMU(build_fmu(n))
        x, u = fmu.x0.copy(), np.zeros(fmu.nu)
        x[4 + n] = 0.01
        f = fmu.fmu
        nx = fmu.nx
        buf = (ctypes.c_double * nx)()
        der_vrs = [v.vr for v in fmu.table.derivatives]
        known_vrs = [v.vr for v in fmu.table.states + fmu.table.inputs]

        def wrapper_derivatives():
            f.setContinuousStates((ctypes.c_double * nx)(*x), nx)
            f.setReal([v.vr for v in fmu.table.inputs], list(u))
            f.getDerivatives(buf, nx)

        def wrapper_jacobian():
            f.setContinuousStates((ctypes.c_double * nx)(*x), nx)
            for vr in known_vrs:
                f.getDirectionalDerivative(der_vrs, [vr], [1.0])

        number = 2000 if n == 6 else 500
        w_d = best_us(wrapper_derivatives, number)
        w_j = best_us(wrapper_jacobian, number // 10)
        r_d = best_us(lambda: fmu.derivatives(x, u), number)
        r_j = best_us(lambda: fmu.jacobian(x, u), number // 10)
        dx, du = np.ones(nx), np.ones(fmu.nu)
        r_v = best_us(lambda: fmu.jvp(x, u, dx, du), number)
        c_d = best_us(callback_derivatives(fmu, x), number)
        print(f"{n:>3} {'wrappers':<12} {w_d:>17.1f} {w_j:>19.1f} {'':>9}")
        print(f"{n:>3} {'raw fmi2':<12} {r_d:>17.1f} {r_j:>19.1f} {r_v:>9.1f}")
        print(f"{n:>3} {'c_function':<12} {c_d:>17.1f} {'':>19} {'':>9}")
        fmu.close()


if __name__ == "__main__":
    main()
