"""The control-rate limit of PD+G gains: :func:`max_control_period`.

A real controller computes the torque every ``T`` seconds and holds it until the next
sample (zero-order hold). Linearised about a rest point ``x*`` with the controller's G equal
to the plant's (it cancels at the sampling instants), the error ``e = x - x*`` obeys, on
each period ``[t_k, t_k + T)``,

    M(x*) e'' = -Kp e_k - Kd e'_k         (the torque of the last sample, held).

Between two samples the plant is a double integrator under a constant input, so the loop
is exactly the linear recurrence

    [e_{k+1}; e'_{k+1}] = F(T) [e_k; e'_k],
    F(T) = [[I - T^2/2 A,  T I - T^2/2 B],
            [-T A,         I - T B      ]],     A = M^-1 Kp,  B = M^-1 Kd,

stable iff the spectral radius ``rho(F(T)) < 1``. Its eigenvalues z are the roots of
``det(2 (z - 1)^2 M + 2 T (z - 1) Kd + T^2 (z + 1) Kp) = 0`` (eliminate e' and the input),
and the map ``w = (z - 1) / (z + 1)``, which sends the unit disc onto the left half-plane,
turns it into the pencil

    w^2 (4 M - 2 T Kd) + w (2 T Kd - T^2 Kp) + T^2 Kp,

whose three coefficients are symmetric. When all three are positive definite, every root
has ``Re w < 0`` (for ``P(w) u = 0``, ``u* P(w) u`` is a real quadratic in w with positive
coefficients): the sampled loop is stable. So it is stable for

    T < T_flip = 2 / lambda_max(M^-1 Kd)     (4 M - 2 T Kd > 0)   and
    T < T_d    = 2 min_i kd_i / kp_i          (2 Kd - T Kp > 0),

and at ``T_flip`` an eigenvalue of F reaches z = -1 (the leading coefficient turns
singular): the loop oscillates from one sample to the next and diverges beyond. Where
``T_flip <= T_d`` -- every gain of the paper's rules on the arms tried, since T_d is
0.5 s for Methods 3/4 (kd = kp/4) -- :func:`period_limit` is therefore exactly
``T_flip``; otherwise the loop is stable up to T_d and the first T in ``[T_d, T_flip]`` with
``rho(F(T)) = 1`` is found by a scan and a bracketed root. One joint gives the closed form
``min(2 m / d, 2 d / k)`` (Jury's test on F), which the tests check.

:func:`max_control_period` takes the worst case of :func:`period_limit` over the joint
box (the box of :func:`pdg_pin.compute_bounds`): ``min_x period_limit(M(x))``, i.e. in the
flip regime ``2 / max_x lambda_max(M(x)^-1 Kd)``, estimated from uniform samples and refined
by L-BFGS-B from the worst few (so, like every sampled extremum here, an estimate of the
minimum from above). At every posture of the box the loop
linearised there is then stable at any shorter period. This is a frozen-inertia argument,
not a proof for the nonlinear loop: it neglects what changes within one period (the
gravity torque, held at ``G(x_k)`` while the plant's moves with x: a stiffness ``dG/dx``
on the displacement within the period; the Coriolis torque, quadratic in the velocity),
and M(x) changing along the motion. It is tight where the task ends at the worst posture
(the tests: 0.9x converges, 2x does not, on planar2 Method 4, ur5 Method 4 and planar6
Method 1) and conservative for a task that ends elsewhere; ``at=x_d`` gives the limit of
the loop linearised at the task's final posture, the period beyond which that task's
equilibrium is unstable.
"""

from __future__ import annotations

import weakref
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from ..kernels.sampling import local_minimum, uniform_samples
from ..model.mechanism import TreeMechanism
from ..model.robot import Robot
from ..tuning.gains import Gains
from ..validation import count

__all__ = [
    "DEFAULT_PERIOD_SAMPLES",
    "batch_mass_matrices",
    "max_control_period",
    "period_limit",
    "worst_posture",
    "zoh_matrix",
]

#: Random postures of :func:`max_control_period`: lambda_max(M(x)^-1 Kd) is smooth in x
#: and its maximum broad (a stretched or folded arm); 1024 samples put a start in its
#: basin on planar2, planar6 and ur5, and the refinement reaches it (tests/drives/test_control_rate.py
#: checks the result against a dense search).
DEFAULT_PERIOD_SAMPLES = 1024
#: Worst samples refined by L-BFGS-B.
_STARTS = 3
#: Factor between two periods of the scan for the first unstable period in [T_d, T_flip]:
#: an unstable window narrower than 2 % between two stable periods would be missed.
_SCAN_FACTOR = 1.02
#: Relative accuracy of the bracketed root (rho(F(T)) = 1).
_XTOL = 1e-10
#: Central-difference step of dM/dx on a closed chain [rad or m] (its M comes from finite
#: differences already; this step keeps the two well apart).
_FD_STEP = 1e-5


def zoh_matrix(
    mass: NDArray[np.float64], kp: NDArray[np.float64], kd: NDArray[np.float64], period: float
) -> NDArray[np.float64]:
    """F(T), shape (2n, 2n): the sampled loop's state [e; e'] from one sample to the next
    (module docstring), for an inertia matrix ``mass`` (n, n) and diagonal gains (n,)."""
    n = kp.size
    inverse = np.linalg.inv(mass)
    a, b = inverse * kp, inverse * kd  # M^-1 diag(k): column j scaled by k_j
    eye, t = np.eye(n), float(period)
    return np.block([[eye - t * t / 2 * a, t * eye - t * t / 2 * b], [-t * a, eye - t * b]])


#: Postures per batch of :func:`batch_mass_matrices` (its temporaries grow as N n^2 x 36).
_BATCH = 512


def batch_mass_matrices(mechanism: Any, xs: NDArray[np.float64]) -> NDArray[np.float64]:
    """M(x) at postures ``xs`` (N, n) -> (N, n, n): an open chain's in batches
    (:class:`pdg_pin.kernels.tree.TreeBatch`, equal to Pinocchio's CRBA to rounding,
    the armature added), any other mechanism's one posture at a time."""
    xs = np.asarray(xs, dtype=float).reshape(-1, mechanism.n)
    if isinstance(mechanism, TreeMechanism):
        tree = _tree_batch(mechanism)
        if tree is not None:
            armature = np.diag(np.asarray(mechanism.model.armature, dtype=float))
            return (
                np.concatenate(
                    [tree.mass_matrix(tree.frames(xs[i : i + _BATCH])) + armature for i in range(0, len(xs), _BATCH)]
                )
                if len(xs)
                else np.zeros((0, *armature.shape))
            )
    return np.array([mechanism.mass_matrix(x) for x in xs])


def _tree_batch(mechanism: TreeMechanism) -> Any:
    """The mechanism's :class:`pdg_pin.kernels.tree.TreeBatch` (kept on it), None where it
    has none (a joint it does not model)."""
    from ..exceptions import ModelError
    from ..kernels.tree import TreeBatch

    if mechanism not in _TREES:
        try:
            _TREES[mechanism] = TreeBatch(mechanism.model)
        except ModelError:
            _TREES[mechanism] = None
    return _TREES[mechanism]


#: Each tree mechanism's TreeBatch, made once (and gone with the mechanism).
_TREES: weakref.WeakKeyDictionary[Any, Any] = weakref.WeakKeyDictionary()


def _radius(mass: NDArray[np.float64], kp: NDArray[np.float64], kd: NDArray[np.float64], period: float) -> float:
    return float(np.abs(np.linalg.eigvals(zoh_matrix(mass, kp, kd, period))).max())


def _damping_rates(masses: NDArray[np.float64], kd: NDArray[np.float64]) -> NDArray[np.float64]:
    """lambda_max(M^-1 Kd) [1/s] of inertia matrices (..., n, n): the largest eigenvalue of
    the symmetric Kd^1/2 M^-1 Kd^1/2."""
    root = np.sqrt(kd)
    inverse = np.linalg.inv(masses)
    return np.linalg.eigvalsh(root[:, None] * inverse * root[None, :])[..., -1]


def _rate_and_gradient(
    mech: Any, kd: NDArray[np.float64]
) -> Callable[[NDArray[np.float64]], tuple[float, NDArray[np.float64]]]:
    """x -> (lambda_max(M(x)^-1 Kd), its gradient (n,)). With Kd phi = lambda M phi and
    phi^T M phi = 1, d lambda / dx_j = -lambda phi^T (dM/dx_j) phi; on a tree (dM/dx_j) phi
    is column j of RNEA's derivative at zero velocity and acceleration phi without gravity
    (one call); otherwise central differences of M."""
    from scipy.linalg import eigh

    if isinstance(mech, TreeMechanism):
        model = mech.model.copy()
        model.gravity = pin.Motion.Zero()
        data = model.createData()
        zero = np.zeros(model.nv)

        def directional(x: NDArray[np.float64], phi: NDArray[np.float64]) -> NDArray[np.float64]:
            dq, _, _ = pin.computeRNEADerivatives(model, data, mech.configuration(x), zero, phi)
            return np.asarray(dq)
    else:

        def directional(x: NDArray[np.float64], phi: NDArray[np.float64]) -> NDArray[np.float64]:
            columns = []
            for j in range(x.size):
                step = np.zeros(x.size)
                step[j] = _FD_STEP
                columns.append((mech.mass_matrix(x + step) - mech.mass_matrix(x - step)) @ phi / (2 * _FD_STEP))
            return np.stack(columns, axis=1)

    def value(x: NDArray[np.float64]) -> tuple[float, NDArray[np.float64]]:
        mass = mech.mass_matrix(x)
        eigenvalues, vectors = eigh(np.diag(kd), mass)  # M-orthonormal: phi^T M phi = 1
        rate, phi = float(eigenvalues[-1]), vectors[:, -1]
        return rate, -rate * (phi @ directional(x, phi))

    return value


def period_limit(
    mass: NDArray[np.float64], kp: Sequence[float] | NDArray[np.float64], kd: Sequence[float] | NDArray[np.float64]
) -> float:
    """The longest control period [s] at which the sampled loop with inertia ``mass``
    (n, n) [kg m^2] and gains ``kp``, ``kd`` (n,) is stable: ``T_flip`` where it is at most
    ``T_d``, else the first T with ``rho(F(T)) = 1`` (module docstring)."""
    kp, kd = np.asarray(kp, dtype=float), np.asarray(kd, dtype=float)
    flip = 2.0 / float(_damping_rates(np.asarray(mass, dtype=float), kd))
    return _exact_limit(mass, kp, kd, flip)


def _exact_limit(mass: NDArray[np.float64], kp: NDArray[np.float64], kd: NDArray[np.float64], flip: float) -> float:
    low = 2.0 * float(np.min(kd / kp))  # T_d: stable below (module docstring)
    if low >= flip:
        return flip
    from scipy.optimize import brentq  # only here: the flip regime (the usual one) needs no root

    if _radius(mass, kp, kd, low) >= 1.0:
        return low
    high = low
    while high < flip:
        high = min(flip, low * _SCAN_FACTOR)
        if _radius(mass, kp, kd, high) >= 1.0:
            break
        low = high
    else:
        return flip
    return float(brentq(lambda t: _radius(mass, kp, kd, t) - 1.0, low, high, xtol=_XTOL * low, rtol=_XTOL))


def max_control_period(
    robot: Robot,
    gains: Gains,
    *,
    samples: int = DEFAULT_PERIOD_SAMPLES,
    seed: int = 0,
    refine: bool = True,
    at: Sequence[float] | NDArray[np.float64] | None = None,
) -> float:
    """The longest control period [s] at which the gains' sampled loop, linearised at the
    worst-case inertia over the joint box, is stable (module docstring).

    Args:
        robot: a :class:`pdg_pin.model.robot.Robot` (open or closed chain: M is the mechanism's
            inertia of the tuned coordinates).
        gains: its :class:`pdg_pin.tuning.gains.Gains` (or anything with ``kp``, ``kd`` (n,)).
        samples: random postures of the box (1..1e6).
        seed: seed of the random generator.
        refine: refine the worst samples by L-BFGS-B.
        at: a posture (tuned coordinates (n,)): the limit linearised there only, instead
            of over the box.
    """
    if at is not None:
        kp, kd = np.asarray(gains.kp, dtype=float), np.asarray(gains.kd, dtype=float)
        return period_limit(robot.mechanism.mass_matrix(robot.vector(at, "at")), kp, kd)
    return worst_posture(robot, gains, samples=samples, seed=seed, refine=refine)[0]


def worst_posture(
    robot: Robot, gains: Gains, *, samples: int = DEFAULT_PERIOD_SAMPLES, seed: int = 0, refine: bool = True
) -> tuple[float, NDArray[np.float64]]:
    """(:func:`max_control_period`, the posture of the box where it is reached (n,))."""
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1, user_api="blas"):  # small matrices: BLAS threads only cost time
        return _worst_posture(robot, gains, samples=samples, seed=seed, refine=refine)


def _worst_posture(
    robot: Robot, gains: Gains, *, samples: int, seed: int, refine: bool
) -> tuple[float, NDArray[np.float64]]:
    kp, kd = np.asarray(gains.kp, dtype=float), np.asarray(gains.kd, dtype=float)
    mech = robot.mechanism
    samples = count(samples, "samples", high=1_000_000)
    lower, upper = np.asarray(mech.lower, float), np.asarray(mech.upper, float)
    xs = uniform_samples(lower, upper, samples, seed)
    masses = batch_mass_matrices(mech, xs)
    rates = _damping_rates(masses, kd)  # the flip limit of each sample is 2 / rate
    candidates = [xs[i] for i in np.argsort(-rates)[:_STARTS]]
    if refine:
        objective = _rate_and_gradient(mech, kd)

        def descent(x: NDArray[np.float64]) -> tuple[float, NDArray[np.float64]]:
            rate, gradient = objective(x)
            return -rate, -gradient  # the largest damping rate: the shortest flip limit

        for start in list(candidates):
            candidates.append(local_minimum(descent, start, lower, upper, mech.periodic, jac=True))
    flips = [2.0 / float(_damping_rates(mech.mass_matrix(x), kd)) for x in candidates]
    worst = int(np.argmin(flips))
    if 2.0 * float(np.min(kd / kp)) >= flips[worst]:
        return flips[worst], candidates[worst]  # the flip regime at the worst posture found: exact there
    # Outside the flip regime somewhere: the exact limit per sample (slower, rare)
    every = list(xs) + candidates
    limits = [_exact_limit(m, kp, kd, 2.0 / r) for m, r in zip(masses, rates)]
    limits += [_exact_limit(mech.mass_matrix(x), kp, kd, f) for x, f in zip(candidates, flips)]
    worst = int(np.argmin(limits))
    return float(limits[worst]), every[worst]
