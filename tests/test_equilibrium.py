"""The towed equilibrium: the paper's check and the physics of the configuration."""

import numpy as np
import pytest

from towcable.problem import scenario
from towcable.planning.equilibrium import towed_equilibrium


def test_paper_equilibrium_trail_and_altitude_error(cable):
    s = scenario.load_scenario()
    eq = towed_equilibrium(cable(6, s.fmu_parameters(), s.fmu_start()))
    assert eq.trail == pytest.approx(405.60, abs=0.05)
    assert eq.positions[-1, 1] - s.pickup[0].h == pytest.approx(122.29, abs=0.05)


@pytest.mark.parametrize("params", [{}, {"wind_speed": -10.0}, {"m_end": 20.0, "rho_air": 0.9}])
def test_equilibrium_is_at_rest_and_trails_behind_and_below(cable, params):
    eq = towed_equilibrium(cable(6, params))
    assert eq.residual < 1e-9
    x_a, h_a = eq.x[0], eq.x[1]
    xs = np.concatenate([[x_a], eq.positions[:, 0]])
    hs = np.concatenate([[h_a], eq.positions[:, 1]])
    assert np.all(np.diff(xs) < 0) and np.all(np.diff(hs) < 0)
    assert eq.tension > 0


def test_vacuum_equilibrium_hangs_straight_down(cable):
    eq = towed_equilibrium(cable(6, {"rho_air": 0.0}))
    assert eq.x[4:10] == pytest.approx(0.0, abs=1e-12)
    # the lumped masses carry all the cable but the upper half of link 1, which hangs on the aircraft
    mass = 100.0 + 7850.0 * np.pi * 0.002 ** 2 / 4 * (600.0 - 50.0)
    assert eq.tension == pytest.approx(mass * 9.81, rel=1e-12)


def test_head_wind_lengthens_the_trail(cable):
    calm = towed_equilibrium(cable(6))
    head = towed_equilibrium(cable(6, {"wind_speed": -10.0}))
    assert head.trail > calm.trail + 10.0
