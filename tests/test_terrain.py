"""The ground: hill (eq 67) and table terrains and height maps (a grid, scattered points),
their slopes, and the smooth pieces whose maximum is the terrain, so the clearance
constraint has no corners."""

import numpy as np
import pytest

import towcable

from towcable.problem.scenario import Terrain
from towcable.problem.terrain import profile, smooth_pieces, terrain_function, terrain_surface

HILL = Terrain(kind="hill", height=40.0, x0=500.0, x1=900.0)
TABLE = Terrain(kind="table", points=((0.0, 5.0), (100.0, 25.0), (300.0, 15.0)))


@pytest.mark.parametrize("terrain", [HILL, TABLE])
def test_slopes_are_the_derivatives_of_the_heights(terrain):
    x = np.linspace(-200.0, 1200.0, 1401) + 0.37  # off the corners
    h, slope = terrain_function(terrain)(x)
    step = 1e-4
    fd = (terrain_function(terrain)(x + step)[0] - terrain_function(terrain)(x - step)[0]) / (2 * step)
    assert slope == pytest.approx(fd, abs=1e-6)
    assert np.all(np.isfinite(h))


def test_heights_are_the_papers_hill_and_the_table_held_beyond_its_ends():
    assert profile(HILL, np.array([400.0, 500.0, 700.0, 900.0, 1000.0])) == pytest.approx([0, 0, 40, 0, 0], abs=1e-12)
    assert profile(TABLE, np.array([-50.0, 50.0, 200.0, 400.0])) == pytest.approx([5.0, 15.0, 20.0, 15.0])


def test_smooth_pieces_bound_the_hill_from_below_and_meet_it():
    x = np.linspace(0.0, 1400.0, 2801)
    pieces = np.max([piece(x)[0] for piece in smooth_pieces(HILL)], axis=0)
    assert pieces == pytest.approx(profile(HILL, x), abs=1e-12)


def _grid_of(f, xs, ys) -> Terrain:
    """A grid map of heights f(x, y) at the nodes (rows per y, as the scenario gives them)."""
    heights = f(np.asarray(xs)[None, :], np.asarray(ys)[:, None])
    return Terrain(kind="grid", grid_x=tuple(xs), grid_y=tuple(ys), grid_height=tuple(map(tuple, heights)))


def _mound(x, y):
    return 30.0 * np.exp(-((x - 700.0) / 200.0) ** 2 - ((y - 50.0) / 120.0) ** 2)


MOUND = _grid_of(_mound, np.linspace(0.0, 1500.0, 61), np.linspace(-300.0, 300.0, 25))


def test_a_grid_map_passes_through_its_nodes_and_follows_a_smooth_ground_between():
    xs, ys = np.array(MOUND.grid_x), np.array(MOUND.grid_y)
    gx, gy = np.meshgrid(xs, ys)
    assert profile(MOUND, gx, gy) == pytest.approx(_mound(gx, gy), abs=1e-9)
    rng = np.random.default_rng(0)
    x, y = rng.uniform(0.0, 1500.0, 2000), rng.uniform(-300.0, 300.0, 2000)
    assert np.max(np.abs(profile(MOUND, x, y) - _mound(x, y))) < 0.01  # 25 m cells over a 200 m mound


def test_a_maps_slopes_are_the_derivatives_of_its_heights_across_and_along_the_track():
    rng = np.random.default_rng(1)
    x, y = rng.uniform(10.0, 1490.0, 500), rng.uniform(-290.0, 290.0, 500)
    surface, step = terrain_surface(MOUND), 1e-4
    h, dx, dy = surface(x, y)
    assert dx == pytest.approx((surface(x + step, y)[0] - surface(x - step, y)[0]) / (2 * step), abs=1e-7)
    assert dy == pytest.approx((surface(x, y + step)[0] - surface(x, y - step)[0]) / (2 * step), abs=1e-7)


def test_beyond_a_map_the_edges_height_holds_and_its_slope_outward_is_zero():
    h, dx, dy = terrain_surface(MOUND)(np.array([-100.0, 2000.0, 700.0]), np.array([50.0, 50.0, 900.0]))
    edges = [MOUND.height_at(0.0, 50.0), MOUND.height_at(1500.0, 50.0), MOUND.height_at(700.0, 300.0)]
    assert h == pytest.approx(edges, abs=1e-12)
    assert dx[:2] == pytest.approx([0.0, 0.0], abs=0) and dy[2] == 0.0


def test_a_map_flat_across_the_track_has_no_slope_across_it_at_all():
    """Exactly 0, not round-off: a cable in the vertical plane must stay in it."""
    ridge = _grid_of(lambda x, y: 40.0 * np.sin(np.pi * x / 1500.0) ** 2 + 0.0 * y, np.linspace(0.0, 1500.0, 151),
                     np.array([-600.0, -200.0, 200.0, 600.0]))
    _, _, dy = terrain_surface(ridge)(np.linspace(1.0, 1499.0, 3001), 0.0)
    assert np.all(dy == 0.0)


def test_scattered_heights_of_a_plane_give_that_plane():
    """The thin-plate spline reproduces affine ground exactly; its grid and spline keep it."""
    rng = np.random.default_rng(2)
    pts = np.column_stack([rng.uniform(0.0, 1000.0, 60), rng.uniform(-200.0, 200.0, 60)])
    plane = lambda x, y: 5.0 + 0.02 * x - 0.05 * y  # noqa: E731
    t = Terrain(kind="scattered", points=tuple((x, y, plane(x, y)) for x, y in pts))
    x, y = rng.uniform(pts[:, 0].min(), pts[:, 0].max(), 300), rng.uniform(pts[:, 1].min(), pts[:, 1].max(), 300)
    h, dx, dy = terrain_surface(t)(x, y)
    assert h == pytest.approx(plane(x, y), abs=1e-6)
    assert dx == pytest.approx(np.full_like(x, 0.02), abs=1e-8) and dy == pytest.approx(np.full_like(y, -0.05), abs=1e-8)


def test_scattered_heights_of_a_mound_follow_it_within_their_spacing():
    rng = np.random.default_rng(3)
    pts = np.column_stack([rng.uniform(0.0, 1500.0, 600), rng.uniform(-300.0, 300.0, 600)])
    t = Terrain(kind="scattered", points=tuple((x, y, _mound(x, y)) for x, y in pts))
    x, y = rng.uniform(200.0, 1300.0, 500), rng.uniform(-200.0, 200.0, 500)
    assert np.max(np.abs(profile(t, x, y) - _mound(x, y))) < 1.0  # 600 points, about 40 m apart, on a 30 m mound


def test_a_planar_cable_reads_a_map_along_the_track():
    x = np.linspace(0.0, 1500.0, 301)
    assert terrain_function(MOUND)(x)[0] == pytest.approx(profile(MOUND, x, 0.0), abs=0)


def test_the_packaged_ridge_is_the_grid_map_its_description_gives():
    ridge = towcable.load_scenario("ridge")
    assert ridge.cable.dims == 3 and ridge.terrain.kind == "grid"
    crest = [ridge.terrain.height_at(700.0, y) for y in (-400.0, 0.0, 400.0)]
    assert crest == pytest.approx([15.54, 30.0, 44.46], abs=0.01)  # lower on the right of the track, higher on its left
    assert ridge.terrain.height_at(1000.0, -60.0) < 1.0 < ridge.pickup[1].h  # the second target, off the track
