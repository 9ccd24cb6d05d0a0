"""Newton ascent of many smooth functions on a box at once: :func:`newton_ascent`.

The refinement of the gravity bounds maximises one entry |dG_i/dq_j| from each of many
starts. Its exact gradient and Hessian are cheap (:meth:`TreeBatch.gravity_entry_derivatives`),
and evaluating all the starts in one vectorised call costs little more than one: so every
start takes a damped Newton step per iteration, together. The damping (Levenberg-
Marquardt) makes each step an ascent step: the model's matrix -H + mu I is shifted until
positive definite, a step that does not increase f is refused and mu grows, an accepted
one shrinks mu. Coordinates at a bound whose gradient points out of the box are held
there; periodic coordinates are unbounded (and wrapped into [-pi, pi) at the end).
Near a non-degenerate maximum the steps are Newton's (quadratic convergence); along a
flat direction (a manifold of maxima, common when parallel axes follow each other) the
damping keeps them short.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

#: Iterations at most: Newton converges in ~5-15 from a sampled start.
MAX_ITERATIONS = 60
#: A start is done when a step changes f by less than this, relative to |f|, or x by
#: less than _STEP_TOLERANCE [rad or m].
_VALUE_TOLERANCE = 1e-14
_STEP_TOLERANCE = 1e-11
#: Damping: initial (relative to the largest |H_ll|), and its factors on refusal / acceptance.
_MU_START = 1e-6
_MU_UP, _MU_DOWN = 10.0, 0.3
#: A start whose damping exceeds this (relative) makes no progress: it is done.
_MU_GIVE_UP = 1e8

Evaluate = Callable[
    [NDArray[np.float64], NDArray[np.intp]],
    tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]],
]


def newton_ascent(
    evaluate: Evaluate,
    x0: NDArray[np.float64],
    lower: NDArray[np.float64],
    upper: NDArray[np.float64],
    periodic: NDArray[np.bool_],
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Maximise from each start: ``evaluate(x, which)`` returns (f, gradient, Hessian),
    shapes (m,), (m, n), (m, n, n), at the points x (m, n) of the starts ``which``.

    Returns:
        The points reached, shape (B, n), and f there, shape (B,).
    """
    x = np.array(x0, dtype=float)
    count, n = x.shape
    everyone = np.arange(count)
    f, g, H = evaluate(x, everyone)
    scale = np.abs(np.diagonal(H, axis1=1, axis2=2)).max(axis=1) + np.abs(g).max(axis=1) + 1e-300
    mu = _MU_START * scale
    active = np.ones(count, dtype=bool)
    eye = np.eye(n)
    bounded = ~np.asarray(periodic, bool)
    for _ in range(MAX_ITERATIONS):
        which = np.flatnonzero(active)
        if not len(which):
            break
        xa, ga = x[which], g[which]
        held = bounded & (((xa <= lower) & (ga < 0)) | ((xa >= upper) & (ga > 0)))
        free = ~held
        model = -H[which] * (free[:, :, None] & free[:, None, :]) + eye * held[:, :, None]
        smallest = np.linalg.eigvalsh(model)[:, 0]
        shift = np.maximum(mu[which], -smallest + 1e-12 * scale[which])
        step = np.linalg.solve(model + shift[:, None, None] * eye, (ga * free)[..., None])[..., 0]
        trial = np.where(bounded, np.clip(xa + step, lower, upper), xa + step)
        ft, gt, Ht = evaluate(trial, which)
        gain = ft - f[which]
        accept = gain > 0
        moved = np.abs(trial - xa).max(axis=1)
        done = (accept & ((gain <= _VALUE_TOLERANCE * np.abs(ft)) | (moved < _STEP_TOLERANCE))) | (
            ~accept & (moved < _STEP_TOLERANCE)
        )
        good = which[accept]
        x[good], f[good], g[good], H[good] = trial[accept], ft[accept], gt[accept], Ht[accept]
        mu[which] = np.where(accept, mu[which] * _MU_DOWN, mu[which] * _MU_UP)
        done |= mu[which] > _MU_GIVE_UP * scale[which]
        active[which[done]] = False
    x = np.where(bounded, x, (x + math.pi) % (2 * math.pi) - math.pi)
    return x, f
