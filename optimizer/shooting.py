"""One shooting interval: fixed-step RK4 with its exact forward sensitivities.

The interval runs for h = T / N seconds (T the phase duration, N its intervals) with
the control linear from u_a to u_b. The variational equations are integrated by the
same RK4 stages, so the sensitivities are the exact derivatives of the numerical
map x_end(x0, u_a, u_b, T): the Jacobian handed to the NLP solver matches its
constraints to round-off. Signals (FMU outputs or states) are also returned at every
step end, with their derivatives, for path constraints."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np


@dataclass
class IntervalResult:
    x_end: np.ndarray  # (nx,)
    dx_end: np.ndarray  # (nx, nx + 3): d x_end / d (x0, u_a, u_b, T)
    signals: np.ndarray  # (steps + 1, ns): signals at every step end, the interval's ends included
    dsignals: np.ndarray  # (steps + 1, ns, nx + 3)


class Interval:
    """Integrates intervals of a model given as an FMU handle with `jacobian`.

    control: name of the FMU input that is the control; inputs: every input's value (the
    control's is overwritten); signals: names of outputs whose values are needed at
    internal step ends."""

    def __init__(self, fmu, control: str, signals: list[str], steps: int, intervals_per_phase: int,
                 inputs: np.ndarray | None = None):
        self.fmu = fmu
        self.nx = fmu.nx
        self.signals = list(signals)
        self.steps = steps
        self.N = intervals_per_phase
        self.control_index = fmu.input_names.index(control)
        self.control = control
        self.u = np.zeros(fmu.nu) if inputs is None else np.array(inputs, dtype=float)
        self.fmu_seconds = 0.0  # time spent in FMU calls, for profiling

    def _eval(self, x: np.ndarray, uc: float, need_signals: bool):
        self.u[self.control_index] = uc
        t0 = time.perf_counter()
        try:
            if need_signals:
                f, A, B, y, C, D = self.fmu.jacobian(x, self.u, inputs=[self.control], outputs=self.signals)
                return f, A, B[:, 0], y, C, D[:, 0]
            f, A, B = self.fmu.jacobian(x, self.u, inputs=[self.control])
            return f, A, B[:, 0], None, None, None
        finally:
            self.fmu_seconds += time.perf_counter() - t0

    def integrate(self, x0: np.ndarray, u_a: float, u_b: float, T: float) -> IntervalResult:
        nx, M = self.nx, self.steps
        nz = nx + 3
        dt = T / (self.N * M)
        ddt = np.zeros(nz)
        ddt[nx + 2] = dt / T
        x = np.array(x0, dtype=float)
        X = np.zeros((nx, nz))
        X[:, :nx] = np.eye(nx)
        ns = len(self.signals)
        sig = np.zeros((M + 1, ns))
        dsig = np.zeros((M + 1, ns, nz))

        def du(tau: float) -> np.ndarray:
            d = np.zeros(nz)
            d[nx], d[nx + 1] = 1.0 - tau, tau
            return d

        for j in range(M):
            tau0 = j / M
            taus = (tau0, tau0 + 0.5 / M, tau0 + 0.5 / M, tau0 + 1.0 / M)
            weights = (1.0, 2.0, 2.0, 1.0)
            cs = (0.0, 0.5, 0.5, 1.0)
            k_prev, dk_prev = None, None
            ksum = np.zeros(nx)
            dksum = np.zeros((nx, nz))
            for s in range(4):
                tau = taus[s]
                uc = u_a * (1.0 - tau) + u_b * tau
                if s == 0:
                    xs, dXs = x, X
                else:
                    xs = x + cs[s] * dt * k_prev
                    dXs = X + cs[s] * (dt * dk_prev + np.outer(k_prev, ddt))
                want = s == 0 and ns > 0
                f, A, b, y, C, d = self._eval(xs, uc, want)
                if want:
                    sig[j] = y
                    dsig[j] = C @ dXs + np.outer(d, du(tau))
                dk = A @ dXs + np.outer(b, du(tau))
                ksum += weights[s] * f
                dksum += weights[s] * dk
                k_prev, dk_prev = f, dk
            x = x + dt / 6.0 * ksum
            X = X + dt / 6.0 * dksum + np.outer(ksum / 6.0, ddt)
        if ns:
            _, _, _, y, C, d = self._eval(x, u_b, True)
            sig[M] = y
            dsig[M] = C @ X + np.outer(d, du(1.0))
        return IntervalResult(x, X, sig, dsig)

    def propagate(self, x0: np.ndarray, u_a: float, u_b: float, T: float, steps: int | None = None) -> np.ndarray:
        """x_end only, without sensitivities (for guesses and accuracy checks)."""
        nx, M = self.nx, steps or self.steps
        dt = T / (self.N * M)
        x = np.array(x0, dtype=float)
        for j in range(M):
            tau0 = j / M
            k1 = self._f(x, u_a, u_b, tau0)
            k2 = self._f(x + 0.5 * dt * k1, u_a, u_b, tau0 + 0.5 / M)
            k3 = self._f(x + 0.5 * dt * k2, u_a, u_b, tau0 + 0.5 / M)
            k4 = self._f(x + dt * k3, u_a, u_b, tau0 + 1.0 / M)
            x = x + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        assert x.shape == (nx,)
        return x

    def _f(self, x, u_a, u_b, tau):
        self.u[self.control_index] = u_a * (1.0 - tau) + u_b * tau
        return self.fmu.derivatives(x, self.u)
