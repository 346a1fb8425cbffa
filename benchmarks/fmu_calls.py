"""Cost of one derivative evaluation and one full Jacobian through fmpy, for n = 6 and 20:
fmpy's convenience wrappers against its raw fmi2 functions with preallocated buffers.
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
        print(f"{n:>3} {'wrappers':<12} {w_d:>17.1f} {w_j:>19.1f} {'':>9}")
        print(f"{n:>3} {'raw fmi2':<12} {r_d:>17.1f} {r_j:>19.1f} {r_v:>9.1f}")
        fmu.close()


if __name__ == "__main__":
    main()
