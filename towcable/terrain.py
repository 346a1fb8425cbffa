"""Ground height along x, with its slope, for the scenario's terrain."""

from __future__ import annotations

import numpy as np


def terrain_function(t):
    """Returns height(x) -> (h m, dh/dx) for a scenario's terrain section (its kind,
    height, x0, x1 and points)."""
    if t.kind == "hill" and t.height > 0:
        ht, x0, x1 = t.height, t.x0, t.x1
        k = np.pi / (x1 - x0)

        def hill(x: float) -> tuple[float, float]:
            if x0 <= x <= x1:
                return ht * np.sin(k * (x - x0)), ht * k * np.cos(k * (x - x0))
            return 0.0, 0.0

        return hill
    if t.kind == "table":
        px, ph = np.array(t.points).T

        def table(x: float) -> tuple[float, float]:
            if x <= px[0] or x >= px[-1]:
                return float(ph[0] if x <= px[0] else ph[-1]), 0.0
            i = int(np.searchsorted(px, x, side="right")) - 1
            s = (ph[i + 1] - ph[i]) / (px[i + 1] - px[i])
            return float(ph[i] + s * (x - px[i])), float(s)

        return table
    return lambda x: (0.0, 0.0)


def smooth_pieces(t):
    """Functions whose maximum is the terrain height, each smooth where the tip can meet it.

    The hill of eq 67 has corners where it meets the ground; it equals max(0, hill(x))
    with the sine continued one hill-width beyond each end (its negative lobes), so
    "above the terrain" is exactly "above the ground and above the continued hill", two
    constraints without corners near the hill. Other terrains are returned whole."""
    if t.kind == "hill" and t.height > 0:
        ht, x0, x1 = t.height, t.x0, t.x1
        width = x1 - x0
        k = np.pi / width

        def continued_hill(x: float) -> tuple[float, float]:
            if x0 - width <= x <= x1 + width:
                return ht * np.sin(k * (x - x0)), ht * k * np.cos(k * (x - x0))
            return 0.0, 0.0

        return [lambda x: (0.0, 0.0), continued_hill]
    return [terrain_function(t)]


def profile(t, x: np.ndarray) -> np.ndarray:
    """Ground height at every x, m."""
    f = terrain_function(t)
    return np.array([f(xi)[0] for xi in x])
