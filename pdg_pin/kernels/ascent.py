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

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from ..spatial import wrap_angle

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
    progress: Callable[[int], None] | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Maximise from each start: ``evaluate(x, which)`` returns (f, gradient, Hessian),
    shapes (m,), (m, n), (m, n, n), at the points x (m, n) of the starts ``which``.

    ``progress``, if given, is called after every iteration with the starts done so far.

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
        if progress is not None:
            progress(count - int(active.sum()))
    x = np.where(bounded, x, wrap_angle(x))
    return x, f


#: Quasi-Newton ascent: iterations at most, step halvings per iteration, and the Armijo
#: constant of the line search.
MAX_QUASI_NEWTON_ITERATIONS = 300
_HALVINGS = 30
_ARMIJO = 1e-4
#: First step at most this long [rad or m] (the inverse Hessian starts as a scaled identity).
_FIRST_STEP = 0.1
#: Done when a step changes f by less than this relative to |f| (1e-12, as the L-BFGS-B
#: refinement of the other dynamics), or the projected gradient is below _GRADIENT
#: relative to |f| per radian.
_RELATIVE_CHANGE = 1e-12
_GRADIENT = 1e-10

Gradient = Callable[[NDArray[np.float64], NDArray[np.intp]], tuple[NDArray[np.float64], NDArray[np.float64]]]


def quasi_newton_ascent(
    evaluate: Gradient,
    x0: NDArray[np.float64],
    lower: NDArray[np.float64],
    upper: NDArray[np.float64],
    periodic: NDArray[np.bool_],
    progress: Callable[[int], None] | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Maximise from each start with BFGS (one inverse-Hessian estimate per start), where
    only (f, gradient) are available: ``evaluate(x, which)`` returns shapes (m,), (m, n).
    Steps are projected onto the box (coordinates at a bound whose gradient points out are
    held) and shortened until they gain at least the Armijo fraction of their first-order
    gain; every start's line search runs in the same vectorised calls. With coordinates
    held, the step uses the inverse of the Hessian estimate restricted to the free ones
    (the Schur complement ``H_ff - H_fh H_hh^-1 H_hf`` of the inverse estimate H), not the
    restriction of the inverse: the latter crawled along panda's finger travel (its k_c
    refinement took ~490 evaluations, this ~185, to the same maxima).

    ``progress`` as in :func:`newton_ascent`.

    Returns:
        The points reached, shape (B, n), and f there, shape (B,).
    """
    x = np.array(x0, dtype=float)
    count, n = x.shape
    f, g = evaluate(x, np.arange(count))
    bounded = ~np.asarray(periodic, bool)
    eye = np.eye(n)
    inverse = eye * (_FIRST_STEP / (np.abs(g).max(axis=1) + 1e-300))[:, None, None]
    active = np.ones(count, dtype=bool)
    for _ in range(MAX_QUASI_NEWTON_ITERATIONS):
        which = np.flatnonzero(active)
        if not len(which):
            break
        xa, fa, ga = x[which], f[which], g[which]
        held = bounded & (((xa <= lower) & (ga < 0)) | ((xa >= upper) & (ga > 0)))
        free = (~held).astype(float)
        if np.abs(ga * free).max(axis=1).max() <= 0:
            active[which] = False
            break
        restricted = inverse[which]
        if held.any():  # the inverse of the Hessian restricted to the free coordinates (Schur complement)
            rows = np.flatnonzero(held.any(axis=1))
            h = held[rows].astype(float)
            block = restricted[rows]
            pivot = block * (h[:, :, None] * h[:, None, :]) + np.eye(n) * (1.0 - h)[:, :, None]
            coupling = block * ((1.0 - h)[:, :, None] * h[:, None, :])
            restricted = restricted.copy()
            restricted[rows] = block - coupling @ np.linalg.solve(pivot, np.swapaxes(coupling, 1, 2))
        direction = (restricted @ (ga * free)[..., None])[..., 0] * free
        uphill = (direction * ga).sum(axis=1) > 0
        reset = which[~uphill]  # lost the ascent property: restart from the gradient
        inverse[reset] = eye * (_FIRST_STEP / (np.abs(g[reset]).max(axis=1) + 1e-300))[:, None, None]
        direction[~uphill] = (ga * free)[~uphill] * (_FIRST_STEP / (np.abs(ga[~uphill]).max(axis=1) + 1e-300))[:, None]
        step = np.ones(len(which))
        trial_x, trial_f, trial_g = xa.copy(), fa.copy(), ga.copy()
        searching = np.ones(len(which), dtype=bool)
        for _ in range(_HALVINGS):
            s = np.flatnonzero(searching)
            if not len(s):
                break
            moved = xa[s] + step[s, None] * direction[s]
            moved = np.where(bounded, np.clip(moved, lower, upper), moved)
            ft, gt = evaluate(moved, which[s])
            ok = ft >= fa[s] + _ARMIJO * (ga[s] * (moved - xa[s])).sum(axis=1)
            good = s[ok]
            trial_x[good], trial_f[good], trial_g[good] = moved[ok], ft[ok], gt[ok]
            searching[good] = False
            step[s[~ok]] *= 0.5
        accepted = ~searching
        s_vec = trial_x - xa
        y_vec = ga - trial_g  # gradient change of -f
        curvature = (s_vec * y_vec).sum(axis=1)
        update = accepted & (curvature > 1e-12 * np.linalg.norm(s_vec, axis=1) * np.linalg.norm(y_vec, axis=1) + 1e-300)
        if update.any():
            u = np.flatnonzero(update)
            rho = 1.0 / curvature[u]
            sy = eye - rho[:, None, None] * s_vec[u, :, None] * y_vec[u, None, :]
            inverse[which[u]] = (
                sy @ inverse[which[u]] @ np.swapaxes(sy, 1, 2)
                + rho[:, None, None] * s_vec[u, :, None] * s_vec[u, None, :]
            )
        gain = trial_f - fa
        x[which], f[which], g[which] = trial_x, trial_f, trial_g
        small_gradient = np.abs(trial_g * free).max(axis=1) <= _GRADIENT * (np.abs(trial_f) + 1e-300)
        done = ~accepted | (gain <= _RELATIVE_CHANGE * np.abs(trial_f)) | small_gradient
        active[which[done]] = False
        if progress is not None:
            progress(count - int(active.sum()))
    x = np.where(bounded, x, wrap_angle(x))
    return x, f
