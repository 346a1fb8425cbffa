"""Test helper: a transcription's derivatives beside their central differences."""

import numpy as np


def derivatives_and_differences(transcription, z: np.ndarray, step: float = 1e-6):
    """At z: the constraint Jacobian (m, n) and the cost gradient (n,), and their central
    differences, column by column from the second node on (the initial node is fixed)."""
    J = np.zeros((transcription.m, transcription.n))
    np.add.at(J, transcription.jacobian_structure(), transcription.jacobian(z))
    grad = transcription.gradient(z)
    fd_J, fd_grad = np.zeros_like(J), np.zeros_like(grad)
    for c in range(transcription.layout.states, transcription.n):
        h = step * max(1.0, abs(z[c]))
        zp, zm = z.copy(), z.copy()
        zp[c] += h
        zm[c] -= h
        gp = transcription.constraints(zp).copy()
        fd_J[:, c] = (gp - transcription.constraints(zm)) / (2 * h)
        fd_grad[c] = (transcription.objective(zp) - transcription.objective(zm)) / (2 * h)
    return J, fd_J, grad, fd_grad
