"""The ground: hill (eq 67) and table terrains, their slopes, and the smooth pieces whose
maximum is the terrain, so the clearance constraint has no corners."""

import numpy as np
import pytest

from towcable.problem.scenario import Terrain
from towcable.problem.terrain import profile, smooth_pieces, terrain_function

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
