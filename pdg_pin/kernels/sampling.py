"""Sample, then refine: uniform samples of a joint box, then a local L-BFGS-B descent from
the best few of them. The bounds, the gravity load and the control-period limit all look
for the worst configuration of a box this way.

Periodic coordinates are searched unbounded and wrapped back into [-pi, pi) afterwards
(their box is one turn: a maximum on its edge is an interior point of the circle).
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from ..spatial import wrap_angle

#: L-BFGS-B stops on a relative change of 1e-12 or a gradient of 1e-9 relative to the
#: objective's size at the start (the objective is scaled by it): far below what the
#: bounds, loads and limits it serves resolve.
LBFGSB_OPTIONS: dict[str, Any] = {"maxiter": 200, "ftol": 1e-12, "gtol": 1e-9}


def uniform_samples(
    lower: NDArray[np.float64], upper: NDArray[np.float64], count: int, seed: int
) -> NDArray[np.float64]:
    """``count`` configurations drawn uniformly in the box [lower, upper] (shape (n,)),
    shape (count, n), from NumPy's default generator seeded with ``seed``."""
    rng = np.random.default_rng(seed)
    return lower + (upper - lower) * rng.random((count, len(lower)))


def local_minimum(
    fun: Callable[[NDArray[np.float64]], Any],
    x0: NDArray[np.float64],
    lower: ArrayLike,
    upper: ArrayLike,
    periodic: ArrayLike,
    *,
    jac: bool = False,
    scale: float | None = None,
) -> NDArray[np.float64]:
    """The end point of an L-BFGS-B descent of ``fun`` from ``x0`` in the box, shape (n,).

    ``fun(x)`` is a float, or with ``jac=True`` a (value, gradient) pair; it is divided by
    ``scale`` (default ``|fun(x0)|``, 1 where that is 0) so that the tolerances of
    :data:`LBFGSB_OPTIONS` are relative. Periodic coordinates are unbounded and wrapped.
    """
    from scipy.optimize import minimize  # SciPy's optimiser is slow to import: only when refining

    if scale is None:
        first = fun(x0)
        scale = abs(float(first[0] if jac else first)) or 1.0
    periodic = np.asarray(periodic, dtype=bool)
    box = [
        (None, None) if p else (lo, hi)
        for lo, hi, p in zip(np.asarray(lower, float), np.asarray(upper, float), periodic)
    ]
    if jac:
        result = minimize(
            lambda x: tuple(part / scale for part in fun(x)),
            x0,
            jac=True,
            method="L-BFGS-B",
            bounds=box,
            options=LBFGSB_OPTIONS,
        )
    else:
        result = minimize(lambda x: fun(x) / scale, x0, method="L-BFGS-B", bounds=box, options=LBFGSB_OPTIONS)
    return np.where(periodic, wrap_angle(result.x), result.x)
