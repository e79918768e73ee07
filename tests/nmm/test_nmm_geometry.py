"""Simplex integration (:mod:`jaxfsi.nmm.geometry`): a fan quadrature reproduces the exact
moments of a concave polygon."""

import numpy as np
import pytest
from helpers import L_SHAPE

from jaxfsi.nmm import geometry


@pytest.mark.parametrize("degree", [2, 4])
def test_fan_quadrature_reproduces_exact_moments_of_a_concave_polygon(degree):
    x, w = geometry.fan_quadrature(L_SHAPE[[3, 4, 5, 0, 1, 2]], degree)  # fan from the reflex vertex
    basis = np.stack([np.ones(len(x)), x[:, 0], x[:, 1], x[:, 0] ** 2, x[:, 0] * x[:, 1], x[:, 1] ** 2])
    np.testing.assert_allclose(basis @ w, geometry.moments(L_SHAPE), rtol=1e-13, atol=1e-13)
    # The L-shape: area 3, centroid (5/6, 5/6) by hand.
    np.testing.assert_allclose(geometry.moments(L_SHAPE)[:3], [3.0, 2.5, 2.5], rtol=1e-14)
    if degree == 4:  # quartic monomials too
        fine = []
        for tri in ([0, 1, 2, 3], [0, 3, 4, 5]):
            xs, ws = geometry.fan_quadrature(L_SHAPE[tri], 4)
            fine.append(np.sum(ws * xs[:, 0] ** 2 * xs[:, 1] ** 2))
        assert np.sum(w * x[:, 0] ** 2 * x[:, 1] ** 2) == pytest.approx(sum(fine), rel=1e-13)
