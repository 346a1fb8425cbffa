"""Ground height along x, with its slope, for the scenario's terrain (vectorised over x)."""

from __future__ import annotations

import numpy as np


def _sine(ht: float, x0: float, x1: float, lo: float, hi: float):
    """ht sin(pi (x - x0) / (x1 - x0)) on [lo, hi], 0 elsewhere, with its slope."""
    k = np.pi / (x1 - x0)

    def height(x):
        x = np.asarray(x, dtype=float)
        inside = (x >= lo) & (x <= hi)
        return (np.where(inside, ht * np.sin(k * (x - x0)), 0.0),
                np.where(inside, ht * k * np.cos(k * (x - x0)), 0.0))

    return height


def _flat(x):
    x = np.asarray(x, dtype=float)
    return np.zeros_like(x), np.zeros_like(x)


def _table(points):
    px, ph = np.array(points).T
    slopes = np.diff(ph) / np.diff(px)

    def height(x):
        x = np.asarray(x, dtype=float)
        i = np.clip(np.searchsorted(px, x, side="right") - 1, 0, len(px) - 2)
        inside = (x > px[0]) & (x < px[-1])
        h = np.where(inside, ph[i] + slopes[i] * (x - px[i]), np.where(x <= px[0], ph[0], ph[-1]))
        return h, np.where(inside, slopes[i], 0.0)

    return height


def terrain_function(t):
    """height(x) -> (h m, dh/dx) for a scenario's terrain section (its kind, height, x0,
    x1 and points), x a number or an array."""
    if t.kind == "hill" and t.height > 0:
        return _sine(t.height, t.x0, t.x1, t.x0, t.x1)
    if t.kind == "table":
        return _table(t.points)
    return _flat


def smooth_pieces(t):
    """Functions whose maximum is the terrain height, each smooth where the tip can meet it.

    The hill of eq 67 has corners where it meets the ground; it equals max(0, hill(x))
    with the sine continued one hill-width beyond each end (its negative lobes), so
    "above the terrain" is exactly "above the ground and above the continued hill", two
    constraints without corners near the hill. Other terrains are returned whole."""
    if t.kind == "hill" and t.height > 0:
        width = t.x1 - t.x0
        return [_flat, _sine(t.height, t.x0, t.x1, t.x0 - width, t.x1 + width)]
    return [terrain_function(t)]


def profile(t, x: np.ndarray) -> np.ndarray:
    """Ground height at every x, m."""
    return terrain_function(t)(x)[0]
