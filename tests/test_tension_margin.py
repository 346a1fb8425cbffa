"""The links' tension bounds: one smooth bound of their extreme per point that is
conservative by a known amount, and its exact derivatives."""

import math

import numpy as np
import pytest

from towcable.problem.pickup import KS_RHO, _soft_extreme


@pytest.mark.parametrize("sign", [-1.0, 1.0])
def test_the_soft_extreme_bounds_every_link_and_is_conservative_by_at_most_ln_n_over_rho(sign):
    rng = np.random.default_rng(4)
    y = rng.uniform(-200.0, 3000.0, (50, 6))
    y[0] = 500.0  # all links equal: the bound's furthest from the extreme
    value, _ = _soft_extreme(sign)(y)
    extreme = np.max(y, axis=1) if sign > 0 else np.min(y, axis=1)
    beyond = sign * (value - extreme)
    assert np.all(beyond >= 0.0)  # holding the bound holds every link
    assert np.all(beyond <= math.log(6) / KS_RHO * (1 + 1e-12))
    assert beyond[0] == pytest.approx(math.log(6) / KS_RHO, rel=1e-12)


@pytest.mark.parametrize("sign", [-1.0, 1.0])
def test_the_soft_extremes_derivatives_match_finite_differences(sign):
    rng = np.random.default_rng(5)
    y = rng.uniform(800.0, 830.0, (4, 5))  # close tensions: every weight matters
    value, grad = _soft_extreme(sign)(y)
    h = 1e-5
    for j in range(5):
        step = np.zeros_like(y)
        step[:, j] = h
        fd = (_soft_extreme(sign)(y + step)[0] - _soft_extreme(sign)(y - step)[0]) / (2 * h)
        assert grad[:, j] == pytest.approx(fd, rel=1e-6, abs=1e-9)
    assert np.sum(grad, axis=1) == pytest.approx(np.ones(4))
