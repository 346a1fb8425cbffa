"""One shooting interval: fixed-step RK4 with its exact forward sensitivities.

The interval runs for h seconds with the controls linear from u_a to u_b. The
variational equations are integrated by the same RK4 stages, so the sensitivities are
the exact derivatives of the numerical map x_end(x0, u_a, u_b, h): the Jacobian handed
to the NLP solver matches its constraints to round-off. Signals (FMU outputs or states)
are also returned at every step end, with their derivatives, for path constraints."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from towcable.fmi.instance import Jacobian


@dataclass(frozen=True, eq=False)
class IntervalResult:
    """One interval's end state, signals at every step end, and their sensitivities."""

    x_end: np.ndarray  # (nx,)
    dx_end: np.ndarray  # (nx, nx + 2 nc + 1): d x_end / d (x0, u_a, u_b, h)
    signals: np.ndarray  # (steps + 1, ns): signals at every step end, the interval's ends included
    dsignals: np.ndarray  # (steps + 1, ns, nx + 2 nc + 1)


@dataclass(frozen=True, eq=False)
class IntervalBatch:
    """Many intervals' results, stacked along a first axis; the sensitivities are None
    when they were not asked for."""

    x_end: np.ndarray  # (n, nx)
    dx_end: np.ndarray | None  # (n, nx, nz)
    signals: np.ndarray  # (n, steps + 1, ns)
    dsignals: np.ndarray | None  # (n, steps + 1, ns, nz)

    @classmethod
    def concatenate(cls, parts: list["IntervalBatch"]) -> "IntervalBatch":
        def stacked(name):
            arrays = [getattr(part, name) for part in parts]
            return None if arrays[0] is None else np.concatenate(arrays)

        return cls(stacked("x_end"), stacked("dx_end"), stacked("signals"), stacked("dsignals"))


RK4_WEIGHTS = (1.0, 2.0, 2.0, 1.0)  # of the four stages' slopes, over 6
RK4_NODES = (0.0, 0.5, 0.5, 1.0)  # where in the step each stage is evaluated, over the step


class Interval:
    """Integrates intervals of a model given as an FMU handle with `jacobian`.

    controls: names of the FMU inputs that are controlled; inputs: every input's value
    (the controls' are overwritten); signals: names of outputs whose values are needed
    at internal step ends."""

    def __init__(self, fmu, controls: tuple[str, ...], signals: list[str], steps: int,
                 inputs: np.ndarray | None = None):
        self.fmu = fmu
        self.nx = fmu.nx
        self.nc = len(controls)
        self.signals = list(signals)
        self.steps = steps
        self.controls = list(controls)
        self.control_index = [fmu.input_names.index(c) for c in controls]
        self.u = np.zeros(fmu.nu) if inputs is None else np.array(inputs, dtype=float)

    def _jacobian(self, x: np.ndarray, uc: np.ndarray, with_signals: bool) -> Jacobian:
        """The model's derivatives at x with the controls at uc, and their Jacobians wrt x
        and the controls; with_signals: also the signals' values and Jacobians."""
        self.u[self.control_index] = uc
        if with_signals:
            return self.fmu.jacobian(x, self.u, inputs=self.controls, outputs=self.signals)
        return self.fmu.jacobian(x, self.u, inputs=self.controls)

    def _control_seed(self, tau: float) -> np.ndarray:
        """d u(tau) / d (x0, u_a, u_b, h): (nc, nz)."""
        nx, nc = self.nx, self.nc
        d = np.zeros((nc, nx + 2 * nc + 1))
        d[:, nx:nx + nc] = (1.0 - tau) * np.eye(nc)
        d[:, nx + nc:nx + 2 * nc] = tau * np.eye(nc)
        return d

    def integrate(self, x0: np.ndarray, u_a: np.ndarray, u_b: np.ndarray, h: float) -> IntervalResult:
        nx, M = self.nx, self.steps
        nz = nx + 2 * self.nc + 1
        u_a, u_b = np.atleast_1d(u_a), np.atleast_1d(u_b)
        dt = h / M
        ddt = np.zeros(nz)
        ddt[nz - 1] = dt / h
        x = np.array(x0, dtype=float)
        X = np.zeros((nx, nz))
        X[:, :nx] = np.eye(nx)
        ns = len(self.signals)
        signals = np.zeros((M + 1, ns))
        dsignals = np.zeros((M + 1, ns, nz))
        for j in range(M):
            tau0 = j / M
            taus = (tau0, tau0 + 0.5 / M, tau0 + 0.5 / M, tau0 + 1.0 / M)
            k_prev, dk_prev = None, None
            ksum = np.zeros(nx)
            dksum = np.zeros((nx, nz))
            for stage in range(4):
                tau = taus[stage]
                uc = u_a * (1.0 - tau) + u_b * tau
                if stage == 0:
                    x_stage, dx_stage = x, X
                else:
                    x_stage = x + RK4_NODES[stage] * dt * k_prev
                    dx_stage = X + RK4_NODES[stage] * (dt * dk_prev + np.outer(k_prev, ddt))
                want = stage == 0 and ns > 0
                jacobian = self._jacobian(x_stage, uc, want)
                seed = self._control_seed(tau)
                if want:
                    signals[j] = jacobian.y
                    dsignals[j] = jacobian.C @ dx_stage + jacobian.D @ seed
                dk = jacobian.A @ dx_stage + jacobian.B @ seed
                ksum += RK4_WEIGHTS[stage] * jacobian.dx
                dksum += RK4_WEIGHTS[stage] * dk
                k_prev, dk_prev = jacobian.dx, dk
            x = x + dt / 6.0 * ksum
            X = X + dt / 6.0 * dksum + np.outer(ksum / 6.0, ddt)
        if ns:
            jacobian = self._jacobian(x, u_b, True)
            signals[M] = jacobian.y
            dsignals[M] = jacobian.C @ X + jacobian.D @ self._control_seed(1.0)
        return IntervalResult(x, X, signals, dsignals)

    def integrate_batch(self, x0: np.ndarray, u_a: np.ndarray, u_b: np.ndarray, h: np.ndarray,
                        sensitivities: bool = True) -> IntervalBatch:
        """Intervals i from x0[i] with controls from u_a[i] to u_b[i] (rows), for h[i]."""
        parts = [self.integrate(x, a, b, t) for x, a, b, t in zip(x0, u_a, u_b, h)]
        return IntervalBatch(np.array([r.x_end for r in parts]),
                             np.array([r.dx_end for r in parts]) if sensitivities else None,
                             np.array([r.signals for r in parts]),
                             np.array([r.dsignals for r in parts]) if sensitivities else None)

    def signals_batch(self, x: np.ndarray, uc: np.ndarray, derivatives: bool = True):
        """signals_at for every row of x (n, nx) and uc (n, nc): y (n, ns) and, when
        derivatives, C (n, ns, nx) and D (n, ns, nc) (else None)."""
        parts = [self.signals_at(xi, ui) for xi, ui in zip(x, uc)]
        y = np.array([p[0] for p in parts]).reshape(len(x), len(self.signals))
        if not derivatives:
            return y, None, None
        return (y, np.array([p[1] for p in parts]).reshape(len(x), len(self.signals), self.nx),
                np.array([p[2] for p in parts]).reshape(len(x), len(self.signals), self.nc))

    def signals_at(self, x: np.ndarray, uc: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The signals at state x with controls uc, and their Jacobians wrt x and the controls."""
        if not self.signals:
            return np.zeros(0), np.zeros((0, self.nx)), np.zeros((0, self.nc))
        jacobian = self._jacobian(x, np.atleast_1d(uc), True)
        return jacobian.y, jacobian.C, jacobian.D

    def ends(self, x0: np.ndarray, u_a: np.ndarray, u_b: np.ndarray, h: np.ndarray,
             steps: int) -> tuple[np.ndarray, np.ndarray]:
        """Intervals as integrate_batch, with `steps` RK4 steps and no sensitivities (for
        accuracy checks): the end states (n, nx) and the signals there (n, ns)."""
        x_end = np.array([self._propagate(x, a, b, t, steps) for x, a, b, t in zip(x0, u_a, u_b, h)])
        return x_end, self.signals_batch(x_end, u_b, derivatives=False)[0]

    def _propagate(self, x0: np.ndarray, u_a: np.ndarray, u_b: np.ndarray, h: float, M: int) -> np.ndarray:
        u_a, u_b = np.atleast_1d(u_a), np.atleast_1d(u_b)
        dt = h / M
        x = np.array(x0, dtype=float)
        for j in range(M):
            tau0 = j / M
            k1 = self._f(x, u_a, u_b, tau0)
            k2 = self._f(x + 0.5 * dt * k1, u_a, u_b, tau0 + 0.5 / M)
            k3 = self._f(x + 0.5 * dt * k2, u_a, u_b, tau0 + 0.5 / M)
            k4 = self._f(x + dt * k3, u_a, u_b, tau0 + 1.0 / M)
            x = x + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        return x

    def _f(self, x, u_a, u_b, tau):
        self.u[self.control_index] = u_a * (1.0 - tau) + u_b * tau
        return self.fmu.derivatives(x, self.u)
