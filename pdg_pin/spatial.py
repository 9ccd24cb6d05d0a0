"""Small 3-D and angle helpers shared by the layers: cross products, cross-product
matrices and the wrap of an angle into [-pi, pi).

Written for NumPy arrays of many vectors at once (NumPy's own ``np.cross`` validates and
reshapes on every call, which dominates on the small arrays the kernels pass).
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

#: The cyclic index pairs of a cross product: (a x b)_k = a_P[k] b_Q[k] - a_Q[k] b_P[k].
_P, _Q = np.array([1, 2, 0]), np.array([2, 0, 1])
#: Below this many elements (a and b together), one fancy-indexed expression is cheapest;
#: above it, three component products written in place.
_SMALL = 4096


def cross(a: NDArray[np.float64], b: NDArray[np.float64], axis: int = -1) -> NDArray[np.float64]:
    """a x b of 3-vectors laid along ``axis`` (length 3; the other axes broadcast).

    ``axis=-1``: vectors (..., 3), as NumPy stores points; ``axis=0``: component-first
    arrays (3, ...). The arithmetic is the textbook one, term for term, so every caller
    gets bitwise the same numbers.
    """
    if a.size + b.size < _SMALL:
        if a.shape == b.shape:
            return a.take(_P, axis) * b.take(_Q, axis) - a.take(_Q, axis) * b.take(_P, axis)
        if axis in (-1, a.ndim - 1) and axis in (-1, b.ndim - 1):
            return a[..., _P] * b[..., _Q] - a[..., _Q] * b[..., _P]
    if axis == 0:
        return np.stack([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])
    if axis not in (-1, a.ndim - 1):
        return np.moveaxis(cross(np.moveaxis(a, axis, -1), np.moveaxis(b, axis, -1)), -1, axis)
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[..., 0] = a1 * b2 - a2 * b1
    out[..., 1] = a2 * b0 - a0 * b2
    out[..., 2] = a0 * b1 - a1 * b0
    return out


def skew(v: NDArray[np.float64]) -> NDArray[np.float64]:
    """The cross-product matrices [v]x of vectors (..., 3), shape (..., 3, 3):
    ``skew(v) @ w == cross(v, w)``."""
    out = np.zeros((*v.shape[:-1], 3, 3))
    out[..., 0, 1], out[..., 0, 2], out[..., 1, 2] = -v[..., 2], v[..., 1], -v[..., 0]
    out[..., 1, 0], out[..., 2, 0], out[..., 2, 1] = v[..., 2], -v[..., 1], v[..., 0]
    return out


def wrap_angle(x: NDArray[np.float64]) -> NDArray[np.float64]:
    """Angles [rad] wrapped into [-pi, pi), any shape (a continuous joint's coordinate or
    error: the shortest way round)."""
    return (x + math.pi) % (2 * math.pi) - math.pi
