"""The paper's dynamics bounds over the joint range: :func:`compute_bounds`.

For a robot with n tuned joints, over the box of joint coordinates (joint limits; a full
turn [-pi, pi] for periodic revolute joints):

- ``lambda_min = min_q lambda_min(M(q))`` and ``beta = max_q lambda_max(M(q))`` (eq. 2);
- ``k_c = n^2 max_{i,j,k,q} |c_ijk(q)|`` (eq. 7, Christoffel symbols of the first kind);
- ``k_gi = n max_{j,q} |dG_i/dq_j(q)|`` and ``k_g = max_i k_gi`` (eqs. 7 and 36);
- ``inertia_max_i = max_q M_ii(q)``, the joint's worst-case inertia (used by the
  bandwidth floor of :func:`pdg_pin.tuning.tune`, not by the paper).

Each extremum is first estimated from uniformly random configurations (seeded), then
the best few samples are refined by a local optimiser (SciPy L-BFGS-B). A sampled
extremum can only under-estimate a supremum; the refinement closes most of the gap but
remains a local search, so every bound here is a (tight) *lower estimate* of the true
supremum. The configuration where each extremum was reached is reported.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ._frozen import ReadOnlyArrays
from .mechanism import Dynamics
from .exceptions import InputError, ModelError
from .validation import count, progress_argument, robot_argument

#: Random configurations sampled by default. 4096 samples refined by L-BFGS-B reach the
#: supremum of k_g on UR5, UR10, Z1 and Panda to within 2e-6 of a differential-evolution
#: global search (benchmarks/bounds_speed.py prints the gap).
DEFAULT_SAMPLES = 4096
DEFAULT_SEED = 0
#: Largest sample count accepted: ~2 minutes on a 7-DOF arm; more only adds time.
MAX_SAMPLES = 1_000_000
#: Samples evaluated between two progress reports.
_CHUNK = 256
#: Memory budget of one chunk of evaluated samples [bytes]: a sample holds
#: 2 + n + n^2 + n^3 numbers (the Christoffel symbols dominate), 1 MB at n = 50, so
#: large arms get smaller chunks instead of gigabytes.
_CHUNK_BYTES = 64_000_000
#: Largest number of tuned joints: the cost per sample grows as n^3 (15 ms per sample
#: at n = 48, example-robot-data's tiago); beyond this a default run takes many
#: minutes. Lock the joints that are not tuned instead.
MAX_JOINTS = 50
#: Best samples kept per objective as refinement starts (eigenvalue bounds use all).
_STARTS = 3
#: A Christoffel or gravity-Jacobian entry is refined when its sampled maximum is at
#: least this fraction of the best entry it competes with: entries far below cannot
#: overtake it within a local refinement.
_REFINE_FRACTION = 0.5
#: Entries below this absolute size [N m/rad, kg m^2] are structural zeros (UR5's base
#: joint has k_gi ~ 1e-13): refining them is noise.
_NEGLIGIBLE = 1e-10
#: At most this many Christoffel entries (the largest sampled) are refined: a 7-DOF arm
#: has 343 and k_c only feeds Method 1's eq. 29.
_MAX_CHRISTOFFEL_REFINED = 6
_LBFGSB_OPTIONS = {"maxiter": 200, "ftol": 1e-13, "gtol": 1e-11}


@dataclass(frozen=True, eq=False)
class DynamicsBounds(ReadOnlyArrays):
    """The paper's bounds of one robot (see the module docstring for definitions).

    Attributes:
        robot: name of the robot.
        joint_names: the n joints, in order.
        lambda_min: min over q of the smallest eigenvalue of M(q) [kg m^2].
        beta: max over q of the largest eigenvalue of M(q) [kg m^2].
        k_c: n^2 max |c_ijk| [kg m^2].
        k_gi: n max_j |dG_i/dq_j| per joint i, shape (n,) [N m/rad].
        k_g: max_i k_gi [N m/rad].
        inertia_max: max over q of M_ii(q) per joint, shape (n,) [kg m^2].
        q_lambda_min, q_beta, q_k_c: joint coordinates where those were reached, (n,).
        q_k_gi: joint coordinates where each k_gi was reached, shape (n, n) (row i).
        samples: random configurations evaluated.
        seed: seed of the random generator.
        refined: whether the samples were refined by a local optimiser.
    """

    robot: str
    joint_names: tuple[str, ...]
    lambda_min: float
    beta: float
    k_c: float
    k_gi: NDArray[np.float64]
    k_g: float
    inertia_max: NDArray[np.float64]
    q_lambda_min: NDArray[np.float64]
    q_beta: NDArray[np.float64]
    q_k_c: NDArray[np.float64]
    q_k_gi: NDArray[np.float64]
    samples: int
    seed: int
    refined: bool

    @property
    def n(self) -> int:
        return len(self.joint_names)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict: the keys of ``pdg bounds --json``."""
        return {
            "robot": self.robot,
            "n": self.n,
            "joint_names": list(self.joint_names),
            "lambda_min": self.lambda_min,
            "beta": self.beta,
            "k_c": self.k_c,
            "k_gi": self.k_gi.tolist(),
            "k_g": self.k_g,
            "inertia_max": self.inertia_max.tolist(),
            "samples": self.samples,
            "seed": self.seed,
            "refined": self.refined,
            "where": {
                "lambda_min": self.q_lambda_min.tolist(),
                "beta": self.q_beta.tolist(),
                "k_c": self.q_k_c.tolist(),
                "k_gi": self.q_k_gi.tolist(),
            },
            "note": "suprema estimated by sampling + local refinement: lower estimates",
        }


class _Objectives:
    """All sampled quantities as columns of one 'larger is better' vector per sample.

    Columns: 0: -lambda_min(M); 1: lambda_max(M); then M_ii (n); then |dG_ij| (n^2,
    row-major); then |c_ijk| (n^3, index (i, j, k) row-major).
    """

    def __init__(self, dynamics: Dynamics, n: int) -> None:
        self.dyn = dynamics
        self.n = n
        self.diag = slice(2, 2 + n)
        self.grav = slice(2 + n, 2 + n + n * n)
        self.chris = slice(2 + n + n * n, 2 + n + n * n + n**3)
        self.width = 2 + n + n * n + n**3

    def evaluate(self, xs: NDArray[np.float64]) -> NDArray[np.float64]:
        n = self.n
        masses = np.empty((len(xs), n, n))
        out = np.empty((len(xs), self.width))
        for s, x in enumerate(xs):
            masses[s] = self.dyn.mass_matrix(x)
            out[s, self.grav] = np.abs(self.dyn.gravity_jacobian(x)).reshape(-1)
            # christoffel_column(x, i)[k, j] = c_ijk -> store as [i, j, k]
            cols = [self.dyn.christoffel_column(x, i).T for i in range(n)]
            out[s, self.chris] = np.abs(np.stack(cols)).reshape(-1)
        eig = np.linalg.eigvalsh(masses)
        out[:, 0] = -eig[:, 0]
        out[:, 1] = eig[:, -1]
        out[:, self.diag] = np.diagonal(masses, axis1=1, axis2=2)
        return out

    def scalar(self, column: int) -> Callable[[NDArray[np.float64]], float]:
        """The function to *minimise* to push column ``column`` to its extremum."""
        n, dyn = self.n, self.dyn
        if column == 0:
            return lambda x: float(np.linalg.eigvalsh(dyn.mass_matrix(x))[0])
        if column == 1:
            return lambda x: -float(np.linalg.eigvalsh(dyn.mass_matrix(x))[-1])
        if column < self.grav.start:
            i = column - self.diag.start
            return lambda x: -float(dyn.mass_matrix(x)[i, i])
        if column < self.chris.start:
            i, j = divmod(column - self.grav.start, n)
            return lambda x: -abs(float(dyn.gravity_jacobian(x)[i, j]))
        i, rest = divmod(column - self.chris.start, n * n)
        j, k = divmod(rest, n)
        return lambda x: -abs(float(dyn.christoffel_column(x, i)[k, j]))


def compute_bounds(
    robot,
    *,
    samples: int = DEFAULT_SAMPLES,
    seed: int = DEFAULT_SEED,
    refine: bool = True,
    progress: Callable[[int], None] | None = None,
    dynamics: Dynamics | None = None,
) -> DynamicsBounds:
    """Estimate the paper's bounds of ``robot`` over its joint range.

    Args:
        robot: a :class:`pdg_pin.robot.Robot`.
        samples: number of random configurations (uniform over the box), 1..MAX_SAMPLES.
        seed: seed of NumPy's random generator (>= 0): same seed, same numbers.
        refine: refine the best samples with L-BFGS-B (recommended).
        progress: called with the number of samples just evaluated, for progress bars.
        dynamics: the quantities to bound; defaults to ``robot.dynamics()``.

    Returns:
        The bounds, with the configuration where each was reached.

    Raises:
        InputError: samples outside 1..MAX_SAMPLES or not an integer, a negative seed.
        ModelError: more than MAX_JOINTS joints, or dynamics that are not finite.
    """
    robot_argument(robot)
    progress_argument(progress)
    samples = count(samples, "samples", high=MAX_SAMPLES)
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InputError(f"seed must be a non-negative integer, got {seed!r}")
    dyn = dynamics if dynamics is not None else robot.mechanism
    n = len(dyn.joint_names)
    if n > MAX_JOINTS:
        raise ModelError(
            f"{getattr(robot, 'name', 'the robot')} has {n} joints to tune, above the limit of {MAX_JOINTS} "
            "(the bounds cost grows as n^3); leave out the joints you do not tune with --lock"
        )
    lower, upper = np.asarray(dyn.lower, float), np.asarray(dyn.upper, float)
    rng = np.random.default_rng(seed)
    xs = lower + (upper - lower) * rng.random((samples, n))

    objectives = _Objectives(dyn, n)
    best_val = np.full((0, objectives.width), -np.inf)
    best_idx = np.zeros((0, objectives.width), dtype=int)
    chunk_size = max(1, min(_CHUNK, _CHUNK_BYTES // (8 * objectives.width)))
    for start in range(0, samples, chunk_size):
        chunk = objectives.evaluate(xs[start : start + chunk_size])
        values = np.vstack([best_val, chunk])
        indices = np.vstack(
            [best_idx, np.repeat(np.arange(start, start + len(chunk))[:, None], objectives.width, 1)]
        )
        order = np.argsort(-values, axis=0, kind="stable")[:_STARTS]
        best_val = np.take_along_axis(values, order, axis=0)
        best_idx = np.take_along_axis(indices, order, axis=0)
        if progress is not None:
            progress(len(chunk))

    # Best value and where, per column: start from the samples, improve by refinement.
    value = best_val[0].copy()
    where = xs[best_idx[0]].copy()  # (width, n)
    if refine:
        for column, starts in _columns_to_refine(objectives, best_val):
            fun = objectives.scalar(column)
            for s in starts:
                x, v = _refine(fun, xs[best_idx[s, column]], lower, upper, dyn.periodic)
                if -v > value[column]:
                    value[column], where[column] = -v, x

    if not np.all(np.isfinite(value)):
        raise ModelError(
            f"the dynamics of {getattr(robot, 'name', 'the robot')} are not finite over the joint range "
            "(huge lengths, masses or inertias?); check the URDF's values and units (m, kg, kg m^2)"
        )
    grav = value[objectives.grav].reshape(n, n)
    grav_where = where[objectives.grav].reshape(n, n, n)
    j_star = np.argmax(grav, axis=1)
    k_gi = n * grav[np.arange(n), j_star]
    chris_col = objectives.chris.start + int(np.argmax(value[objectives.chris]))
    return DynamicsBounds(
        robot=getattr(robot, "name", "robot"),
        joint_names=tuple(dyn.joint_names),
        lambda_min=float(-value[0]),
        beta=float(value[1]),
        k_c=float(n**2 * value[chris_col]),
        k_gi=k_gi,
        k_g=float(k_gi.max()),
        inertia_max=value[objectives.diag].copy(),
        q_lambda_min=where[0],
        q_beta=where[1],
        q_k_c=where[chris_col],
        q_k_gi=grav_where[np.arange(n), j_star],
        samples=int(samples),
        seed=int(seed),
        refined=bool(refine),
    )


def _columns_to_refine(objectives: _Objectives, best_val: NDArray[np.float64]):
    """(column, start ranks) pairs worth a local refinement (see _REFINE_FRACTION)."""
    n, k = objectives.n, len(best_val)
    yield 0, range(k)
    yield 1, range(k)
    for column in range(objectives.diag.start, objectives.diag.stop):
        yield column, range(1)
    grav = best_val[0, objectives.grav].reshape(n, n)
    for i in range(n):
        row_max = grav[i].max()
        for j in range(n):
            if row_max > _NEGLIGIBLE and grav[i, j] >= _REFINE_FRACTION * row_max:
                yield objectives.grav.start + i * n + j, range(1)
    chris = best_val[0, objectives.chris]
    if chris.max() > _NEGLIGIBLE:
        candidates = np.flatnonzero(chris >= _REFINE_FRACTION * chris.max())
        for c in candidates[np.argsort(-chris[candidates], kind="stable")][:_MAX_CHRISTOFFEL_REFINED]:
            yield objectives.chris.start + int(c), range(1)


def _refine(
    fun: Callable[[NDArray[np.float64]], float],
    x0: NDArray[np.float64],
    lower: NDArray[np.float64],
    upper: NDArray[np.float64],
    periodic: NDArray[np.bool_],
) -> tuple[NDArray[np.float64], float]:
    """Local minimisation of ``fun`` from ``x0`` in the box (periodic axes unbounded)."""
    from scipy.optimize import minimize

    box = [(None, None) if p else (lo, hi) for lo, hi, p in zip(lower, upper, periodic)]
    result = minimize(fun, x0, method="L-BFGS-B", bounds=box, options=_LBFGSB_OPTIONS)
    x = np.where(periodic, (result.x + math.pi) % (2 * math.pi) - math.pi, result.x)
    value = fun(x)
    start = fun(x0)
    return (x, value) if value <= start else (x0.copy(), start)
