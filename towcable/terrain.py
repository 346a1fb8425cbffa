"""Ground height along x, with its slope, for the scenario's terrain."""

from __future__ import annotations

import numpy as np


def terrain_function(t: dict):
    """Returns height(x) -> (h m, dh/dx) for a resolved scenario's terrain section."""
    if t["kind"] == "hill" and t["height"] > 0:
        ht, x0, x1 = t["height"], t["x0"], t["x1"]
        k = np.pi / (x1 - x0)

        def hill(x: float) -> tuple[float, float]:
            if x0 <= x <= x1:
                return ht * np.sin(k * (x - x0)), ht * k * np.cos(k * (x - x0))
            return 0.0, 0.0

        return hill
    if t["kind"] == "table":
        px, ph = np.array(t["points"]).T

        def table(x: float) -> tuple[float, float]:
            if x <= px[0] or x >= px[-1]:
                return float(ph[0] if x <= px[0] else ph[-1]), 0.0
            i = int(np.searchsorted(px, x, side="right")) - 1
            s = (ph[i + 1] - ph[i]) / (px[i + 1] - px[i])
            return float(ph[i] + s * (x - px[i])), float(s)

        return table
    return lambda x: (0.0, 0.0)


def profile(t: dict, x: np.ndarray) -> np.ndarray:
    f = terrain_function(t)
    return np.array([f(xi)[0] for xi in x])
