"""Ground height, with its slopes, for the scenario's terrain (vectorised).

The hill (eq 67) and the table vary along the track alone; a height map (a grid, or
scattered points) varies across it too. A planar cable reads a map along the track, y = 0."""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from scipy.interpolate import RBFInterpolator, RectBivariateSpline

MAP_KINDS = ("grid", "scattered")  # terrains that vary across the track
SCATTERED_GRID_POINTS = 129  # per axis: scattered points are interpolated onto a grid this fine
SLOPE_ROUNDOFF = 1e3 * np.finfo(float).eps  # a spline's slopes below this times height / spacing are round-off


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


def _spline_surface(xs, ys, heights):
    """(x, y) -> (h, dh/dx, dh/dy) of the bicubic interpolating spline (bilinear along an axis
    of fewer than 4 points) through heights[i, j] at (xs[i], ys[j]); beyond the grid, the
    height at its nearest edge.

    Slopes at the spline's round-off are exactly 0: a map flat across the track, or
    symmetric about it, must leave a cable in the vertical plane there, as the track's
    profile does (a slope of 1e-17 across it breaks the symmetry, and IPOPT's multipliers
    of the clearance grow without bound chasing it)."""
    xs, ys, heights = (np.asarray(a, dtype=float) for a in (xs, ys, heights))
    spline = RectBivariateSpline(xs, ys, heights, kx=min(3, len(xs) - 1), ky=min(3, len(ys) - 1), s=0)
    scale = SLOPE_ROUNDOFF * (1.0 + np.max(np.abs(heights)))
    floor_x, floor_y = scale / np.min(np.diff(xs)), scale / np.min(np.diff(ys))

    def height(x, y):
        x, y = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))
        xc, yc = np.clip(x, xs[0], xs[-1]), np.clip(y, ys[0], ys[-1])
        dx, dy = spline.ev(xc, yc, dx=1), spline.ev(xc, yc, dy=1)
        inside_x, inside_y = (x > xs[0]) & (x < xs[-1]), (y > ys[0]) & (y < ys[-1])
        return (spline.ev(xc, yc), np.where(inside_x & (np.abs(dx) > floor_x), dx, 0.0),
                np.where(inside_y & (np.abs(dy) > floor_y), dy, 0.0))

    return height


def _grid(t):
    """The grid map: grid_height[j][i] is the height at (grid_x[i], grid_y[j])."""
    return _spline_surface(t.grid_x, t.grid_y, np.asarray(t.grid_height, dtype=float).T)


def _scattered(t):
    """The scattered heights' thin-plate spline (the smoothest surface through them), taken
    onto a SCATTERED_GRID_POINTS square grid over their extent and splined there."""
    p = np.asarray(t.points, dtype=float)
    xs = np.linspace(p[:, 0].min(), p[:, 0].max(), SCATTERED_GRID_POINTS)
    ys = np.linspace(p[:, 1].min(), p[:, 1].max(), SCATTERED_GRID_POINTS)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    plate = RBFInterpolator(p[:, :2], p[:, 2], kernel="thin_plate_spline")
    heights = plate(np.column_stack([gx.ravel(), gy.ravel()])).reshape(gx.shape)
    return _spline_surface(xs, ys, heights)


@lru_cache(maxsize=16)
def terrain_surface(t):
    """height(x, y) -> (h m, dh/dx, dh/dy) for a scenario's terrain section, x and y numbers
    or arrays: a map's own, or the track's profile, the same across it."""
    if t.kind == "grid":
        return _grid(t)
    if t.kind == "scattered":
        return _scattered(t)
    along = terrain_function(t)

    def height(x, y):
        x = np.broadcast_arrays(np.asarray(x, dtype=float), np.asarray(y, dtype=float))[0]
        h, slope = along(x)
        return h, slope, np.zeros_like(h)

    return height


def terrain_function(t):
    """height(x) -> (h m, dh/dx) for a scenario's terrain section along the track (a map's
    at y = 0), x a number or an array."""
    if t.kind in MAP_KINDS:
        surface = terrain_surface(t)
        return lambda x: surface(x, 0.0)[:2]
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


def ground_height(t, dims: int):
    """height(x, y) -> h (m) at one point, for a flight of `dims` dimensions: in 3-D the
    section's own at (x, y), in the plane the track's at x whatever y is."""
    if dims == 3:
        surface = terrain_surface(t)
        return lambda x, y: float(surface(x, y)[0])
    along = terrain_function(t)
    return lambda x, y: float(along(x)[0])


def profile(t, x: np.ndarray, y: np.ndarray | float = 0.0) -> np.ndarray:
    """Ground height at every (x, y), m (y 0: on the track)."""
    return terrain_surface(t)(x, y)[0]


def ground_under_tip(t, traj: np.ndarray) -> np.ndarray:
    """Ground height under the tip at every sample of a trajectory, m (y 0 for a planar
    one's)."""
    return profile(t, traj["x_tip"], traj["y_tip"] if "y_tip" in traj.dtype.names else 0.0)
