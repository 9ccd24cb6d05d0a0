"""pdg_pin.spatial against NumPy's own cross product and the definition of the wrap."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pdg_pin.spatial import cross, skew, wrap_angle

RNG = np.random.default_rng(7)


@pytest.mark.parametrize(
    "shape_a, shape_b", [((3,), (3,)), ((5, 3), (5, 3)), ((4, 1, 3), (1, 6, 3)), ((900, 3), (900, 3)), ((2, 3), (3,))]
)
def test_cross_is_numpys_on_the_last_axis(shape_a, shape_b):
    a, b = RNG.normal(size=shape_a), RNG.normal(size=shape_b)
    assert np.allclose(cross(a, b), np.cross(a, b), rtol=0, atol=1e-15)


@pytest.mark.parametrize("shape", [(3,), (3, 7), (3, 2000)])
def test_cross_component_first(shape):
    a, b = RNG.normal(size=shape), RNG.normal(size=shape)
    assert np.allclose(cross(a, b, axis=0), np.cross(a, b, axis=0), rtol=0, atol=1e-15)


def test_skew_is_the_cross_product_matrix():
    v, w = RNG.normal(size=(6, 3)), RNG.normal(size=(6, 3))
    assert np.allclose(np.einsum("nij,nj->ni", skew(v), w), cross(v, w), rtol=0, atol=1e-15)
    assert np.allclose(skew(v), -np.swapaxes(skew(v), -1, -2))


def test_wrap_angle_is_the_shortest_way_round():
    x = np.array([0.0, math.pi, -math.pi, 3 * math.pi / 2, -7.0, 100.0])
    y = wrap_angle(x)
    assert np.all((y >= -math.pi) & (y < math.pi))
    assert np.allclose(np.cos(y), np.cos(x)) and np.allclose(np.sin(y), np.sin(x))
