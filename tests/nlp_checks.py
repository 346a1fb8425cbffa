"""Test helper: a transcription's derivatives beside their central differences."""

import numpy as np


def derivatives_and_differences(tr, z: np.ndarray, step: float = 1e-6):
    """At z: the constraint Jacobian (m, n) and the cost gradient (n,), and their central
    differences, column by column from the second node on (the initial node is fixed)."""
    tr.evaluate(z)
    J = np.zeros((tr.m, tr.n))
    np.add.at(J, (tr.rows, tr.cols), tr.jac)
    grad = tr.gradient(z)
    fd_J, fd_grad = np.zeros_like(J), np.zeros_like(grad)
    for c in range(tr.nx, tr.n):
        h = step * max(1.0, abs(z[c]))
        zp, zm = z.copy(), z.copy()
        zp[c] += h
        zm[c] -= h
        tr.evaluate(zp)
        gp = tr.g.copy()
        tr.evaluate(zm)
        fd_J[:, c] = (gp - tr.g) / (2 * h)
        fd_grad[c] = (tr.objective(zp) - tr.objective(zm)) / (2 * h)
    return J, fd_J, grad, fd_grad
