"""pdg_pin.kernels.sampling: the box's samples and the local descent, on functions whose
minimum is known."""

from __future__ import annotations

import math

import numpy as np
import pytest

from pdg_pin.kernels.sampling import local_minimum, uniform_samples


def test_uniform_samples_fill_the_box_reproducibly():
    lower, upper = np.array([-1.0, 0.0, 2.0]), np.array([1.0, 0.5, 2.0])
    xs = uniform_samples(lower, upper, 500, seed=4)
    assert xs.shape == (500, 3) and np.all(xs >= lower) and np.all(xs <= upper)
    assert np.array_equal(xs, uniform_samples(lower, upper, 500, seed=4))
    assert xs[:, 0].min() < -0.9 and xs[:, 0].max() > 0.9  # spread over the whole axis


def test_local_minimum_stays_in_the_box_and_wraps_periodic_axes():
    target = np.array([3.0, 0.25])  # the first axis periodic: its minimum is at 3 rad, inside one turn
    fun = lambda x: (1.0 - math.cos(x[0] - target[0])) + (x[1] - 2.0) ** 2  # noqa: E731  the second wants 2
    x = local_minimum(fun, np.array([-3.0, 0.0]), [-math.pi, 0.0], [math.pi, 0.25], [True, False])
    assert x[0] == pytest.approx(3.0, abs=1e-4) and x[1] == pytest.approx(0.25)  # its bound
    assert -math.pi <= x[0] < math.pi


def test_local_minimum_with_a_gradient():
    fun = lambda x: (float(((x - 0.3) ** 2).sum()), 2.0 * (x - 0.3))  # noqa: E731
    x = local_minimum(fun, np.zeros(4), -np.ones(4), np.ones(4), np.zeros(4, bool), jac=True)
    assert np.allclose(x, 0.3, atol=1e-6)
