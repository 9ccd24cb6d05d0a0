"""The paper's dynamics bounds over the joint range: :func:`compute_bounds`.

For a robot with n tuned joints, over the box of joint coordinates (joint limits; a full
turn [-pi, pi] for periodic revolute joints):

- ``lambda_min = min_q lambda_min(M(q))`` and ``beta = max_q lambda_max(M(q))`` (eq. 2);
- ``k_c = n^2 max_{i,j,k,q} |c_ijk(q)|`` (eq. 7, Christoffel symbols of the first kind);
- ``k_gi = n max_{j,q} |dG_i/dq_j(q)|`` and ``k_g = max_i k_gi`` (eqs. 7 and 36);
- ``inertia_max_i = max_q M_ii(q)``, the joint's worst-case inertia (used by the
  bandwidth floor of :func:`pdg_pin.tuning.gains.tune`, not by the paper).

**Search.** Each extremum is first estimated from uniformly random configurations
(seeded), then the best samples are refined by a local optimiser (SciPy L-BFGS-B): the
few best for the eigenvalues and for every row of dG/dq (from each start, the entry
largest there), the best one for each M_ii, and the largest sampled Christoffel symbols.
A sampled extremum can only under-estimate a supremum; the refinement closes most of the
gap but remains a local search: these bounds are (tight) *lower estimates*. The
configuration where each was reached is reported.

**Certificate.** ``certify=True`` (or a :class:`pdg_pin.bounds.certify.CertifyOptions`:
tolerance, floor, cell budget) adds ``k_gi_upper`` and ``k_g_upper``, proven upper bounds
of k_gi and k_g over the box (branch and bound, :mod:`pdg_pin.bounds.certify`), each row to
its own tolerance: a gap (upper - best) / upper of at most 0.9 % by default, or, for a row
below 1e-3 k_g, upper - best at most 0.9e-5 k_g. It covers open chains of revolute,
continuous and prismatic joints (up to ``MAX_CERTIFIED_JOINTS`` tuned coordinates, and
``MAX_CERTIFIED_TREE_JOINTS`` joints of the tree), mimic joints included (their constant
coupling makes each reduced entry a fixed combination of the tree's). A closed chain is refused (``ModelError``): its gravity
Jacobian is the reduced one of an assembled loop, which the certificate does not cover;
its k_gi stay estimates.

**Speed.** An open chain is evaluated vectorised over configurations with analytic
gradients (:mod:`pdg_pin.kernels.tree`), and so is one with mimic joints (its constant
coupling S contracts the tree's terms exactly, :mod:`pdg_pin.kernels.coupled`); a closed
chain's sampling is vectorised too (assembly and reduced terms,
:mod:`pdg_pin.model.closed_chain_batch`), its refinement one configuration at a time with
finite-difference gradients; other dynamics (the four-bar's printed gravity, dynamics
passed in) one configuration at a time through the mechanism. The Christoffel symbols, O(n^3) per
configuration, are sampled at ``min(samples, search.CHRISTOFFEL_WORK // n^3)`` configurations
(all of them up to n = 12). BLAS runs single-threaded inside (its threads only cost time
on these small matrices). The times are in docs/benchmarks.md (``bounds_speed.py``).

**Only what is needed.** ``quantities`` names the bounds to compute (the others are
None): ``tune`` Methods 3/4 need ``{"k_g", "inertia_max"}`` (k_gi and the bandwidth
floor's worst-case inertia), Method 2 none, Method 1's eq. 29 ``{"k_c", "beta"}``.

**Progress.** ``progress(phase, done, total)`` is called as each phase advances:
``"sampling"`` (configurations), ``"refining"`` (local refinements), ``"certifying"``
(cells of the certificate, out of its budget).
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._frozen import ReadOnlyArrays
from ..exceptions import InputError, ModelError
from ..model.coupling import CoupledMechanism
from ..model.mechanism import Dynamics
from ..model.robot import Robot, robot_argument
from ..validation import count, progress_argument
from .certify import CertifyOptions, allowed_upper
from .objectives import PointObjectives, TreeObjectives
from .search import Progress, Search

#: Random configurations sampled by default. 4096 samples refined by L-BFGS-B reach the
#: supremum of k_g on UR5, UR10, Z1 and Panda to within 2e-6 of a differential-evolution
#: global search (benchmarks/bounds_speed.py prints the gap).
DEFAULT_SAMPLES = 4096
DEFAULT_SEED = 0
#: Largest sample count accepted: minutes on a 7-DOF arm; more only adds time.
MAX_SAMPLES = 1_000_000
#: Largest number of tuned joints: a default run's time grows with n^3 (docs/benchmarks.md
#: has the 48-joint chain's); lock the joints that are not tuned instead.
MAX_JOINTS = 50
#: Largest number of tuned coordinates the certificate accepts: its cells, in the tuned
#: coordinates, grow as (range / cell)^n (mimic followers move with their master and add
#: no dimension).
MAX_CERTIFIED_JOINTS = 12
#: Largest number of tree joints (followers included) it accepts: its tables of
#: derivatives grow as the tree's n^5.
MAX_CERTIFIED_TREE_JOINTS = 24
#: The quantities :func:`compute_bounds` can compute.
QUANTITIES = ("lambda_min", "beta", "k_c", "k_g", "inertia_max")
#: Certified k_gi below this fraction of k_g_upper count as no load (k_gi_gap = 0).
_GAP_FLOOR = 1e-6


@dataclass(frozen=True, eq=False)
class DynamicsBounds(ReadOnlyArrays):
    """The paper's bounds of one robot (see the module docstring for definitions). A
    quantity not asked for (``quantities``) is None, with its configuration.

    Attributes:
        robot: name of the robot.
        joint_names: the n joints, in order.
        lambda_min: min over q of the smallest eigenvalue of M(q) [kg m^2].
        beta: max over q of the largest eigenvalue of M(q) [kg m^2].
        k_c: n^2 max |c_ijk| [kg m^2].
        k_gi: n max_j |dG_i/dq_j| per joint i, shape (n,) [N m/rad] (best found).
        k_g: max_i k_gi [N m/rad].
        inertia_max: max over q of M_ii(q) per joint, shape (n,) [kg m^2].
        q_lambda_min, q_beta, q_k_c: joint coordinates where those were reached, (n,).
        q_k_gi: joint coordinates where each k_gi was reached, shape (n, n) (row i).
        samples: random configurations evaluated.
        seed: seed of the random generator.
        refined: whether the samples were refined by a local optimiser.
        quantities: the quantities computed.
        k_gi_upper: certified upper bound of each k_gi, shape (n,) [N m/rad], or None.
        k_g_upper: certified upper bound of k_g [N m/rad], or None.
        certify_seconds: wall time of the certificate [s], or None.
        certificate_complete: every k_gi_upper reached its tolerance (False: the cell
            budget ran out first; the bounds still hold, with a larger gap), or None.
        k_gi_open: per joint, how far k_gi_upper is above the largest value its tolerance
            allows (0 where it reached it), shape (n,) [N m/rad], or None.
        certify_options: the certificate's tolerance, floor and budget, or None.
        certify_cells: cells the certificate evaluated, or None.
    """

    robot: str
    joint_names: tuple[str, ...]
    lambda_min: float | None
    beta: float | None
    k_c: float | None
    k_gi: NDArray[np.float64] | None
    k_g: float | None
    inertia_max: NDArray[np.float64] | None
    q_lambda_min: NDArray[np.float64] | None
    q_beta: NDArray[np.float64] | None
    q_k_c: NDArray[np.float64] | None
    q_k_gi: NDArray[np.float64] | None
    samples: int
    seed: int
    refined: bool
    quantities: tuple[str, ...] = QUANTITIES
    k_gi_upper: NDArray[np.float64] | None = None
    k_g_upper: float | None = None
    certify_seconds: float | None = None
    certificate_complete: bool | None = None
    k_gi_open: NDArray[np.float64] | None = None
    certify_options: CertifyOptions | None = None
    certify_cells: int | None = None

    @property
    def n(self) -> int:
        return len(self.joint_names)

    @property
    def k_gi_gap(self) -> NDArray[np.float64] | None:
        """(k_gi_upper - k_gi) / k_gi_upper per joint, or None without a certificate; 0
        where k_gi_upper is below 1e-6 k_g_upper (a joint that carries no gravity load,
        such as a vertical base axis: both are ~0 and their ratio is noise)."""
        if self.k_gi_upper is None or self.k_gi is None:
            return None
        upper = self.k_gi_upper
        load = upper > _GAP_FLOOR * upper.max(initial=0.0)
        return np.where(load, (upper - self.k_gi) / np.where(load, upper, 1.0), 0.0)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict: the keys of ``pdg bounds --json``."""

        def listed(a: NDArray[np.float64] | None) -> list | None:
            return None if a is None else a.tolist()

        certified = self.k_gi_upper is not None
        gap = self.k_gi_gap
        return {
            "robot": self.robot,
            "n": self.n,
            "joint_names": list(self.joint_names),
            "quantities": list(self.quantities),
            "lambda_min": self.lambda_min,
            "beta": self.beta,
            "k_c": self.k_c,
            "k_gi": listed(self.k_gi),
            "k_g": self.k_g,
            "inertia_max": listed(self.inertia_max),
            "k_gi_upper": listed(self.k_gi_upper),
            "k_g_upper": self.k_g_upper,
            "k_gi_gap": listed(gap),
            "certify_seconds": self.certify_seconds,
            "certificate_complete": self.certificate_complete,
            "k_gi_open": listed(self.k_gi_open),
            "certify_options": None
            if self.certify_options is None
            else {
                "tolerance": self.certify_options.tolerance,
                "floor": self.certify_options.floor,
                "max_cells": self.certify_options.max_cells,
            },
            "certify_cells": self.certify_cells,
            "samples": self.samples,
            "seed": self.seed,
            "refined": self.refined,
            "where": {
                "lambda_min": listed(self.q_lambda_min),
                "beta": listed(self.q_beta),
                "k_c": listed(self.q_k_c),
                "k_gi": listed(self.q_k_gi),
            },
            "note": "suprema estimated by sampling + local refinement: lower estimates"
            + ("; k_gi_upper and k_g_upper are proven upper bounds (branch and bound)" if certified else ""),
        }


def compute_bounds(
    robot: Robot,
    *,
    samples: int = DEFAULT_SAMPLES,
    seed: int = DEFAULT_SEED,
    refine: bool = True,
    progress: Progress | None = None,
    dynamics: Dynamics | None = None,
    quantities: Iterable[str] | None = None,
    certify: bool | CertifyOptions = False,
) -> DynamicsBounds:
    """Estimate the paper's bounds of ``robot`` over its joint range.

    Args:
        robot: a :class:`pdg_pin.model.robot.Robot`.
        samples: number of random configurations (uniform over the box), 1..MAX_SAMPLES.
        seed: seed of NumPy's random generator (>= 0): same seed, same numbers.
        refine: refine the best samples with L-BFGS-B (recommended).
        progress: called as ``progress(phase, done, total)`` (module docstring).
        dynamics: the quantities to bound; defaults to the robot's own (an open chain is
            then evaluated vectorised, see the module docstring).
        quantities: names from ``QUANTITIES`` to compute (default: all); ``"k_gi"`` is
            accepted for ``"k_g"``.
        certify: also prove upper bounds of k_gi and k_g (module docstring): True for
            the default :class:`pdg_pin.bounds.certify.CertifyOptions`, or the options.

    Returns:
        The bounds, with the configuration where each was reached.

    Raises:
        InputError: samples outside 1..MAX_SAMPLES or not an integer, a negative seed, an
            unknown quantity, ``certify`` without k_g among the quantities, or neither a
            bool nor CertifyOptions.
        ModelError: more than MAX_JOINTS joints, dynamics that are not finite, or
            ``certify`` on a closed chain, on given dynamics, on more than
            MAX_CERTIFIED_JOINTS tuned coordinates or MAX_CERTIFIED_TREE_JOINTS tree joints.
    """
    from threadpoolctl import threadpool_limits

    robot_argument(robot)
    progress_argument(progress)
    samples = count(samples, "samples", high=MAX_SAMPLES)
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InputError("{parameter} must be a non-negative integer, got " + repr(seed), parameter="seed", got=seed)
    wanted = _quantities(quantities)
    name = robot.name
    # a closed chain, or another reduction of the tree than a mimic coupling: point by point
    closed = robot.is_closed_chain or (not robot.mimic and robot.nv != robot.n)
    own = dynamics is None and not closed
    options = _certify_options(certify)
    if options is not None:
        _check_certifiable(robot, name, wanted, own)
    tree: Any = None
    if own:
        from ..kernels.tree import TreeBatch

        tree = TreeBatch(robot.model)
        mechanism = robot.mechanism
        if isinstance(mechanism, CoupledMechanism):  # q = S x + b, constant S: the same terms contracted
            from ..kernels.coupled import CoupledBatch

            coupling = mechanism.coupling
            tree = CoupledBatch(tree, coupling.s, coupling.b)
        objectives: TreeObjectives | PointObjectives = TreeObjectives(tree)
        joint_names, lower, upper, periodic = robot.joint_names, robot.sample_lower, robot.sample_upper, robot.periodic
    else:
        dyn = dynamics if dynamics is not None else robot.mechanism
        objectives = PointObjectives(dyn)
        joint_names, lower, upper, periodic = dyn.joint_names, dyn.lower, dyn.upper, dyn.periodic
    n = len(joint_names)
    if n > MAX_JOINTS:
        raise ModelError(
            f"{name} has {n} joints to tune, above the limit of {MAX_JOINTS} (the bounds cost grows as "
            "n^3); lock the joints you do not tune ({lock}) or name the ones you do ({tune})",
            expected=MAX_JOINTS,
            got=n,
            also=("lock", "tune"),
        )
    box = np.asarray(lower, float), np.asarray(upper, float), np.asarray(periodic, bool)
    with threadpool_limits(limits=1, user_api="blas"):
        search = Search(objectives, box, wanted, samples, seed, progress)
        search.sample()
        if refine:
            search.refine()
        search.check_finite(name)
        certificate = None
        if options is not None:
            certificate = search.certify(tree, options)
    return _result(search, name, tuple(joint_names), refine, certificate, options)


def _certify_options(certify: object) -> CertifyOptions | None:
    if isinstance(certify, CertifyOptions):
        return certify
    if isinstance(certify, (bool, np.bool_)):
        return CertifyOptions() if certify else None
    raise InputError(
        "{parameter} must be True, False or a CertifyOptions, got " + repr(certify),
        parameter="certify",
        got=repr(certify),
    )


def _quantities(quantities: Iterable[str] | None) -> frozenset[str]:
    if quantities is None:
        return frozenset(QUANTITIES)
    if isinstance(quantities, str):
        quantities = [quantities]
    names = {"k_g" if q == "k_gi" else q for q in quantities}
    unknown = sorted(str(q) for q in names if q not in QUANTITIES)
    if unknown:
        raise InputError(
            "{parameter} has unknown names " + ", ".join(unknown) + "; choose from " + ", ".join(QUANTITIES),
            parameter="quantities",
            expected=list(QUANTITIES),
            got=unknown,
        )
    return frozenset(names)


def _check_certifiable(robot: Robot, name: str, wanted: frozenset[str], own: bool) -> None:
    if "k_g" not in wanted:
        raise InputError("certify bounds k_g: add k_g to {parameter}", parameter="quantities")
    if robot.is_closed_chain:
        raise ModelError(
            f"{name} is a closed chain: its gravity Jacobian is the reduced one of an assembled loop, which "
            "the certificate does not cover (open chains only); use its estimated k_gi (no certify)"
        )
    if not own:
        raise ModelError("the certificate bounds the robot's own dynamics; do not pass dynamics with certify")
    continuous = np.array([t == "continuous" for t in robot.joint_types], dtype=bool)
    turning = continuous & ~robot.periodic
    if turning.any():  # its one-turn box [-pi, pi] misses postures that its followers reach
        joint = robot.joint_names[int(np.flatnonzero(turning)[0])]
        raise ModelError(
            f"{name}: the continuous joint '{joint}' has a mimic follower that does not repeat with it (a "
            "prismatic one, or a multiplier that is not an integer), so no box of it holds every posture; "
            "the certificate does not cover it: lock it or give it limits, or use its estimated k_gi",
            joint=joint,
        )
    tuned = robot.n  # its cells are in the tuned coordinates: mimic followers add none
    if tuned > MAX_CERTIFIED_JOINTS:
        raise ModelError(
            f"{name} has {tuned} tuned coordinates; the certificate handles up to {MAX_CERTIFIED_JOINTS} (its "
            "cost grows exponentially with them); lock the joints you do not tune ({lock}) or name the ones you "
            "do ({tune})",
            expected=MAX_CERTIFIED_JOINTS,
            got=tuned,
            also=("lock", "tune"),
        )
    if robot.nv > MAX_CERTIFIED_TREE_JOINTS:
        raise ModelError(
            f"{name} has {robot.nv} joints in its tree (mimic followers included); the certificate's tables "
            f"handle up to {MAX_CERTIFIED_TREE_JOINTS}; lock the joints you do not tune ({{lock}})",
            expected=MAX_CERTIFIED_TREE_JOINTS,
            got=robot.nv,
            also=("lock",),
        )


def _result(
    search: Search, name: str, joint_names: tuple[str, ...], refined: bool, certificate, options: CertifyOptions | None
) -> DynamicsBounds:
    n, value, where = search.n, search.value, search.where
    fields: dict[str, Any] = dict.fromkeys(
        ["lambda_min", "beta", "k_c", "k_gi", "k_g", "inertia_max", "q_lambda_min", "q_beta", "q_k_c", "q_k_gi"]
    )
    if "lambda_min" in search.wanted:
        fields.update(lambda_min=float(-value["eig"][0]), q_lambda_min=where["eig"][0])
    if "beta" in search.wanted:
        fields.update(beta=float(value["eig"][1]), q_beta=where["eig"][1])
    if "inertia_max" in search.wanted:
        fields["inertia_max"] = value["diag"].copy()
    if "k_c" in search.wanted:
        c = int(np.argmax(value["chris"]))
        fields.update(k_c=float(n**2 * value["chris"][c]), q_k_c=where["chris"][c])
    if "k_g" in search.wanted:
        k_gi = n * value["grav"]
        fields.update(k_gi=k_gi, k_g=float(k_gi.max()), q_k_gi=where["grav"].copy())
    extra: dict[str, Any] = {}
    if certificate is not None:
        upper = np.maximum(certificate.k_gi_upper, fields["k_gi"])
        allowed = allowed_upper(fields["k_gi"], certificate.tolerance, certificate.floor)
        extra = dict(
            k_gi_upper=upper,
            k_g_upper=float(upper.max()),
            certify_seconds=float(certificate.seconds),
            certificate_complete=bool(np.all(upper <= allowed)),
            k_gi_open=np.maximum(upper - allowed, 0.0),
            certify_options=options,
            certify_cells=int(certificate.cells),
        )
    return DynamicsBounds(
        robot=name,
        joint_names=joint_names,
        samples=int(search.samples),
        seed=int(search.seed),
        refined=bool(refined),
        quantities=tuple(q for q in QUANTITIES if q in search.wanted),
        **fields,
        **extra,
    )
