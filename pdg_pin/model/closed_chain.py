"""Closed kinematic chains: closure residual, assembly, and the reduced dynamics terms.

A closed chain is a URDF spanning tree plus loop closures (:mod:`pdg_pin.intake.loop_closure`).
Its generalised coordinates are the actuated joints' coordinates ``x_a`` (shape (n_a,));
the passive ones follow from the closure ``r(q) = 0``. The over-constrained directions of a
3-D cut joint on a planar loop (the out-of-plane translation and the axis-alignment rows,
identically zero there) are detected on sampled assemblies and dropped: the planar (2-D)
form of the constraint. Any remaining redundancy is solved in the **least-squares** sense
(normal equations ``J_p^T J_p x = J_p^T rhs``, unique while the passive columns ``J_p`` of
the closure Jacobian keep full column rank); a rank loss of ``J_p`` is a closure
singularity and is reported. The full residual (all rows) is what
:meth:`ClosedChain.closure_error` measures.

- :meth:`ClosedChain.assemble` solves ``r(q) = 0`` for the passive coordinates by
  Gauss-Newton (least-squares steps), by continuation from an assembled reference
  configuration when no guess is given, and refuses configurations outside the passive
  joints' limits (the limits select the branch, e.g. the four-bar's B > 0).
- :meth:`ClosedChain.basis`: ``S = dq/dx_a``, shape (nv, n_a), with ``S_a = I`` and
  ``S_p = -J_p^+ J_a``.
- Reduced dynamics (Lagrange on the manifold): ``M_a = S^T M S``, ``G_a = S^T G`` and
  ``M_a xdd_a + S^T (M a_0 + C(q, v) v) + G_a = tau_a`` with ``v = S xd_a`` and
  ``a_0`` the acceleration at ``xdd_a = 0`` (``J a_0 = -Jdot v``).

Pinocchio's own constraint dynamics (``RigidConstraintModel(CONTACT_3D, ...)``,
``constraintDynamics``) is built by :meth:`ClosedChain.constraint_models` and used as an
independent reference in the tests: there the over-constrained direction is handled by the
proximal regularisation (``mu > 0``; ``mu = 0`` gives NaN on a planar loop).
:class:`pdg_pin.model.closed_chain_mechanism.ClosedChainMechanism` is the mechanism built on it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from ..exceptions import ModelError
from ..intake.joints import JointSet
from ..intake.loop_closure import LoopClosure
from ..kernels.dynamics import mass_matrix
from ..spatial import cross, skew

#: Assembly stops when the closure residual is below this [m]: Newton converges
#: quadratically, so a few iterations reach round-off (~1e-16 m on the four-bar).
ASSEMBLY_TOL = 1e-13
#: A configuration whose residual stays above this [m] after Newton does not assemble.
ASSEMBLY_FAIL = 1e-9
MAX_NEWTON = 30
#: Largest change of the actuated coordinates [rad or m] per continuation step when
#: assembling without a nearby guess: small enough for Newton to stay on the branch (the
#: four-bar's two branches, B > 0 and B < 0, are >= 0.27 m apart over its range).
CONTINUATION_STEP = 0.5
#: Singular values of J_p below this fraction of the largest are numerically zero
#: (rank truncation of the least-squares solves). The four-bar's redundant rows are
#: exactly zero; its smallest genuine singular value over the working range is ~0.1.
RANK_RTOL = 1e-9
#: J_p's smallest kept singular value below this fraction of its largest: singular.
SINGULAR_RTOL = 1e-6
#: Slack on the passive joints' limits [rad or m] when checking an assembly.
LIMIT_SLACK = 1e-9
#: Rows of the closure residual whose value and Jacobian stay below this at every
#: sampled assembly are structural zeros (exactly 0.0 on the four-bar).
STRUCTURAL_ZERO = 1e-12
#: Random assemblies (plus the reference) on which the structural zeros are detected.
_STRUCTURE_SAMPLES = 6
#: Random restarts of the bounded least-squares search for a reference assembly.
_REFERENCE_STARTS = 16
_REFERENCE_SEED = 0


_gesv = None


def _solve_square(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64] | None:
    """``a^-1 b`` by LAPACK's ``gesv`` (numpy's ``solve`` validates and broadcasts, which
    dominates on 2 x 2), None when ``a`` is singular. SciPy's LAPACK is imported on first
    use (scipy.linalg is slow to import)."""
    global _gesv
    if _gesv is None:
        from scipy.linalg.lapack import dgesv

        _gesv = dgesv
    _, _, x, info = _gesv(a, b)
    return x if info == 0 else None


_Rows = slice | NDArray[np.intp]


def _index(indices: NDArray[np.intp]) -> _Rows:
    """``indices`` (increasing) as a slice when evenly spaced (any two are, and any subset
    of 0..2), else as is: slicing costs ~15x less than indexing with an array."""
    indices = np.asarray(indices)
    if indices.size < 2:
        return slice(int(indices[0]), int(indices[0]) + 1) if indices.size else indices
    step = int(indices[1] - indices[0])
    if np.array_equal(indices, np.arange(indices[0], indices[-1] + 1, step)):
        return slice(int(indices[0]), int(indices[-1]) + 1, step)
    return indices


class ClosedChain:
    """Kinematics of a closed chain: its closure residual and Jacobian, assembly, the
    basis S = dq/dx_a, and the reduced dynamics terms at an assembled configuration.

    Args:
        model: the spanning tree's Pinocchio model (copied: the closure frames are added
            to the copy only).
        closures: the loop closures (:func:`pdg_pin.intake.loop_closure.parse_loop_closures`).
        tree: the tree model's joints (:func:`pdg_pin.intake.joints.model_joints`).
        actuated: the actuated joints, in model order.
        name: the robot's name, for messages.

    Raises:
        ModelError: no assembled configuration can be found in the actuated joints'
            range, or the closure's mobility differs from the number of actuated joints.
    """

    def __init__(
        self, model: pin.Model, closures: Sequence[LoopClosure], tree: JointSet, actuated: Sequence[str], name: str
    ) -> None:
        if not closures:
            raise ModelError(f"'{name}' has no loop closure; it is an open chain")
        self.name = name
        self.closures: tuple[LoopClosure, ...] = tuple(closures)
        model = pin.Model(model)  # a copy: the closure frames are ours only
        self._frames: list[tuple[int, int]] = []
        for c in self.closures:
            parent = model.frames[model.getFrameId(c.parent)]
            child = model.frames[model.getFrameId(c.child)]
            fp = model.addFrame(
                pin.Frame(
                    f"{c.name}_parent", parent.parentJoint, parent.placement * c.placement, pin.FrameType.OP_FRAME
                )
            )
            fc = model.addFrame(
                pin.Frame(f"{c.name}_child", child.parentJoint, child.placement, pin.FrameType.OP_FRAME)
            )
            self._frames.append((fp, fc))
        self.model = model
        self.data = model.createData()
        self.neutral = pin.neutral(model)
        self.nv = model.nv
        self.m = sum(c.rows for c in self.closures)
        self._rows = np.arange(self.m)  # active residual rows (see _drop_structural_zeros)
        self._set_active(np.ones(self.m, dtype=bool))
        self.tree = tree
        self.actuated_joints: tuple[str, ...] = tuple(actuated)
        self.passive_joints: tuple[str, ...] = tuple(n for n in tree.names if n not in self.actuated_joints)
        self.ia = tree.index(self.actuated_joints)
        self.ip = tree.index(self.passive_joints)
        self.na = len(self.ia)
        self._ia, self._ip = _index(self.ia), _index(self.ip)  # slices where they can be
        self._lower_p = tree.lower[self.ip]
        self._upper_p = tree.upper[self.ip]
        #: The passive coordinates' limits widened by LIMIT_SLACK: (lower, upper), shapes (np,).
        self.passive_box = (self._lower_p - LIMIT_SLACK, self._upper_p + LIMIT_SLACK)
        self._identity_a = np.zeros((self.nv, self.na))  # S's actuated rows, S_a = I
        self._identity_a[self.ia, np.arange(self.na)] = 1.0
        self._zero_v = np.zeros(self.nv)
        self.reference_x, self.reference_q = self._find_reference()
        self._drop_structural_zeros()
        rank = self._rank(self.reference_q)
        if self.nv - rank != self.na:
            raise ModelError(
                f"'{name}': the loop closures leave {self.nv - rank} degree(s) of freedom but "
                f"{self.na} joint(s) are actuated ({', '.join(self.actuated_joints)}); declare one "
                "<transmission> per degree of freedom"
            )

    # -- coordinates

    @property
    def lower(self) -> NDArray[np.float64]:
        """Lower corner of the actuated box (joint limits; -pi for periodic), (n_a,)."""
        return self.tree.sample_lower[self.ia]

    @property
    def upper(self) -> NDArray[np.float64]:
        """Upper corner of the actuated box, (n_a,)."""
        return self.tree.sample_upper[self.ia]

    @property
    def periodic(self) -> NDArray[np.bool_]:
        return self.tree.periodic[self.ia]

    def tree_coordinates(self, q: NDArray[np.float64]) -> NDArray[np.float64]:
        """Coordinates of every tree joint (nv,) of a configuration q (nq,)."""
        return pin.difference(self.model, self.neutral, q)

    def tree_configuration(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """Configuration q (nq,) of tree joint coordinates x (nv,) (not assembled)."""
        return pin.integrate(self.model, self.neutral, np.asarray(x, dtype=float))

    def actuated(self, q: NDArray[np.float64]) -> NDArray[np.float64]:
        """Actuated coordinates x_a (n_a,) of a configuration q (nq,)."""
        return self.tree_coordinates(q)[self._ia]

    # -- closure residual and Jacobian

    def _set_active(self, active: NDArray[np.bool_]) -> None:
        """Keep the residual rows where ``active`` (m,) is true: per closure, its kept point
        rows and axis rows as slices of 0..2 (every subset of three rows is one), in
        residual order."""
        self._rows = np.flatnonzero(active)
        #: Per closure: (parent frame, child frame, axis, kept point rows, kept axis rows).
        self.layout: list[tuple[int, int, NDArray[np.float64], _Rows | None, _Rows | None]] = []
        row = 0
        for c, (fp, fc) in zip(self.closures, self._frames):
            point = np.flatnonzero(active[row : row + 3])
            axis = np.flatnonzero(active[row + 3 : row + c.rows])  # empty unless revolute
            self.layout.append(
                (
                    fp,
                    fc,
                    np.asarray(c.axis, dtype=float),
                    _index(point) if point.size else None,
                    _index(axis) if axis.size else None,
                )
            )
            row += c.rows

    def residual(self, q: NDArray[np.float64], *, kinematics: bool = True) -> NDArray[np.float64]:
        """Closure residual r(q) on the active rows (see :meth:`full_residual`);
        ``kinematics=False`` reuses the frame placements already computed at q."""
        if kinematics:
            pin.framesForwardKinematics(self.model, self.data, q)
        parts = []
        for fp, fc, axis, point, rows in self.layout:
            op, oc = self.data.oMf[fp], self.data.oMf[fc]
            if point is not None:
                parts.append((oc.translation - op.translation)[point])
            if rows is not None:
                parts.append(cross(op.rotation @ axis, oc.rotation @ axis)[rows])
        if len(parts) == 1:
            return parts[0]
        return np.concatenate(parts) if parts else np.zeros(0)

    def full_residual(self, q: NDArray[np.float64], *, kinematics: bool = True) -> NDArray[np.float64]:
        """Closure residual, shape (m,): per closure the child origin minus the joint
        frame origin [m] (world axes), then for revolute closures ``a_parent x a_child``
        (world axes, dimensionless)."""
        if kinematics:
            pin.framesForwardKinematics(self.model, self.data, q)
        out = np.zeros(self.m)
        row = 0
        for c, (fp, fc) in zip(self.closures, self._frames):
            op, oc = self.data.oMf[fp], self.data.oMf[fc]
            out[row : row + 3] = oc.translation - op.translation
            if c.kind == "revolute":
                out[row + 3 : row + 6] = cross(op.rotation @ c.axis, oc.rotation @ c.axis)
            row += c.rows
        return out

    def closure_error(self, q: NDArray[np.float64], *, kinematics: bool = True) -> float:
        """Largest point-closure violation at q [m] (max over closures of the distance);
        ``kinematics=False`` reuses the frame placements already computed at q."""
        if kinematics:
            pin.framesForwardKinematics(self.model, self.data, q)
        return max(
            float(np.linalg.norm(self.data.oMf[fc].translation - self.data.oMf[fp].translation))
            for fp, fc in self._frames
        )

    def jacobian(self, q: NDArray[np.float64]) -> NDArray[np.float64]:
        """Closure Jacobian dr/dv on the active rows, shape (m_active, nv) (also updates
        frame placements)."""
        pin.computeJointJacobians(self.model, self.data, q)
        pin.updateFramePlacements(self.model, self.data)
        world = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        blocks = []
        for fp, fc, axis, point, rows in self.layout:
            jp = pin.getFrameJacobian(self.model, self.data, fp, world)
            jc = pin.getFrameJacobian(self.model, self.data, fc, world)
            if point is not None:
                blocks.append(jc[point] - jp[point])
            if rows is not None:
                su = skew(self.data.oMf[fp].rotation @ axis)
                sw = skew(self.data.oMf[fc].rotation @ axis)
                blocks.append((sw @ su @ jp[3:] - su @ sw @ jc[3:])[rows])
        if len(blocks) == 1:
            return blocks[0]
        return np.vstack(blocks) if blocks else np.zeros((0, self.nv))

    def drift(self, q: NDArray[np.float64], v: NDArray[np.float64]) -> NDArray[np.float64]:
        """``Jdot(q, v) v`` on the active rows: the residual's second derivative along v at
        zero acceleration, ``H(v, v)`` with H the (symmetric) second derivative of r in the
        joint coordinates."""
        pin.forwardKinematics(self.model, self.data, q, v, self._zero_v)
        pin.updateFramePlacements(self.model, self.data)
        world = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        parts = []
        for fp, fc, axis, point, rows in self.layout:
            ap = pin.getFrameClassicalAcceleration(self.model, self.data, fp, world)
            ac = pin.getFrameClassicalAcceleration(self.model, self.data, fc, world)
            if point is not None:
                parts.append((ac.linear - ap.linear)[point])
            if rows is not None:
                wp = pin.getFrameVelocity(self.model, self.data, fp, world).angular
                wc = pin.getFrameVelocity(self.model, self.data, fc, world).angular
                u = self.data.oMf[fp].rotation @ axis
                w = self.data.oMf[fc].rotation @ axis
                du, dw = cross(wp, u), cross(wc, w)
                ddu = cross(ap.angular, u) + cross(wp, du)
                ddw = cross(ac.angular, w) + cross(wc, dw)
                parts.append((cross(ddu, w) + 2 * cross(du, dw) + cross(u, ddw))[rows])
        if len(parts) == 1:
            return parts[0]
        return np.concatenate(parts) if parts else np.zeros(0)

    def _solve_passive(self, jp: NDArray[np.float64], rhs: NDArray[np.float64], q=None) -> NDArray[np.float64]:
        """Least-squares ``J_p^+ rhs`` (rhs (m,) or (m, k)) by the normal equations
        ``J_p^T J_p x = J_p^T rhs``: redundant rows (a planar loop's zero out-of-plane
        rows) drop out, and the solution is unique while J_p has full column rank. A square
        J_p is solved directly (LAPACK ``gesv``, as :func:`_solve_square`).

        Raises:
            ModelError: J_p loses column rank (a closure singularity).
        """
        if jp.shape[0] == jp.shape[1]:
            x = _solve_square(jp, rhs)
            if x is not None:
                return x
        normal = jp.T @ jp
        try:
            chol = np.linalg.cholesky(normal)
        except np.linalg.LinAlgError:
            chol = None
        diag = np.abs(np.diagonal(chol)) if chol is not None else np.zeros(1)
        if chol is None or diag.min() < SINGULAR_RTOL * diag.max():
            where = f" at {self.describe(self.actuated(q))}" if q is not None else ""
            raise ModelError(
                f"'{self.name}': the loop closure is singular{where} (passive joints not "
                "determined); stay inside the declared working range"
            )
        return np.asarray(np.linalg.solve(normal, jp.T @ rhs), dtype=np.float64)

    def _rank(self, q: NDArray[np.float64]) -> int:
        s = np.linalg.svd(self.jacobian(q), compute_uv=False)
        return int(np.sum(s > RANK_RTOL * s[0])) if s.size and s[0] > 0 else 0

    # -- assembly

    def project(self, q: NDArray[np.float64]) -> tuple[NDArray[np.float64], float, NDArray[np.float64]]:
        """Gauss-Newton on the passive coordinates from q: (q, |r|, closure Jacobian at q)."""
        for _ in range(MAX_NEWTON):
            jac = self.jacobian(q)
            r = self.residual(q, kinematics=False)
            err = math.sqrt(float(r @ r))
            if err < ASSEMBLY_TOL:
                return q, err, jac
            try:
                step = self._solve_passive(jac[:, self._ip], r)
            except ModelError:
                return q, err, jac
            dq = np.zeros(self.nv)
            dq[self._ip] = -step
            q = pin.integrate(self.model, q, dq)
        jac = self.jacobian(q)
        r = self.residual(q, kinematics=False)
        return q, math.sqrt(float(r @ r)), jac

    def with_actuated(self, q: NDArray[np.float64], x_a: NDArray[np.float64]) -> NDArray[np.float64]:
        delta = np.zeros(self.nv)
        delta[self._ia] = x_a - self.actuated(q)
        return pin.integrate(self.model, q, delta)

    def assemble(
        self, x_a: Sequence[float] | NDArray[np.float64], *, guess: NDArray[np.float64] | None = None
    ) -> NDArray[np.float64]:
        """Configuration q (nq,) of the assembled mechanism at actuated coordinates x_a.

        Args:
            x_a: actuated joint coordinates [rad or m], shape (n_a,).
            guess: a nearby assembled configuration (nq,) to start Newton from; without
                it, continuation from the reference assembly along a straight path.

        Raises:
            ModelError: the loop does not close at x_a, or only outside the passive
                joints' limits (another branch), or the closure is singular on the way.
        """
        return self.assemble_with_jacobian(x_a, guess=guess)[0]

    def assemble_with_jacobian(
        self, x_a: Sequence[float] | NDArray[np.float64], *, guess: NDArray[np.float64] | None = None
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """:meth:`assemble` and the closure Jacobian (m_active, nv) at the assembled q."""
        x_a = np.asarray(x_a, dtype=float)
        start_x, q = self.reference_x, self.reference_q
        if guess is not None:
            guess_x = self.actuated(guess)
            if np.abs(x_a - guess_x).max(initial=0.0) <= CONTINUATION_STEP:
                q, err, jac = self.project(self.with_actuated(guess, x_a))
                if err < ASSEMBLY_FAIL and self._within_limits(q):
                    return q, jac
            else:
                start_x, q = guess_x, guess  # continuation from the guess
        q, jac = self._continue(start_x, q, x_a)
        if not self._within_limits(q):
            raise ModelError(
                f"'{self.name}' assembles at {self.describe(x_a)} only with passive joints "
                f"outside their limits ({self._fmt_passive(q)}); choose actuated coordinates "
                "inside the working range"
            )
        return q, jac

    def _continue(
        self, start_x: NDArray[np.float64], q: NDArray[np.float64], x_a: NDArray[np.float64]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Newton along the straight path from an assembly (start_x, q) to x_a: (q, its
        closure Jacobian)."""
        span = float(np.max(np.abs(x_a - start_x))) if x_a.size else 0.0
        steps = max(1, math.ceil(span / CONTINUATION_STEP))
        err, jac = 0.0, np.zeros(0)
        for k in range(1, steps + 1):
            q, err, jac = self.project(self.with_actuated(q, start_x + (x_a - start_x) * (k / steps)))
            if err > ASSEMBLY_FAIL:
                break
        if err > ASSEMBLY_FAIL:
            raise ModelError(
                f"'{self.name}' cannot be assembled at {self.describe(x_a)}: the loop does not "
                f"close there (residual {err:.2g} m); choose actuated coordinates inside the "
                "working range"
            )
        return q, jac

    def describe(self, x_a: NDArray[np.float64]) -> str:
        return ", ".join(f"{n} = {v:.6g}" for n, v in zip(self.actuated_joints, x_a))

    def _fmt_passive(self, q: NDArray[np.float64]) -> str:
        x = self.tree_coordinates(q)[self.ip]
        return ", ".join(
            f"{n} = {v:.4g} in [{lo:.4g}, {hi:.4g}]"
            for n, v, lo, hi in zip(self.passive_joints, x, self._lower_p, self._upper_p)
        )

    def _within_limits(self, q: NDArray[np.float64]) -> bool:
        x = self.tree_coordinates(q)[self._ip]
        return bool(((x >= self.passive_box[0]) & (x <= self.passive_box[1])).all())

    def _find_reference(self) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """An assembled configuration at the centre of the actuated box (bounded least
        squares on the passive coordinates, from seeded starts within their limits)."""
        from scipy.optimize import least_squares

        x_a = np.where(self.periodic, 0.0, (self.lower + self.upper) / 2)
        x_a = np.where(np.isfinite(x_a), x_a, 0.0)
        lo = np.where(np.isfinite(self._lower_p), self._lower_p, -math.pi)
        hi = np.where(np.isfinite(self._upper_p), self._upper_p, math.pi)
        rng = np.random.default_rng(_REFERENCE_SEED)
        starts = [(lo + hi) / 2] + [lo + (hi - lo) * rng.random(lo.size) for _ in range(_REFERENCE_STARTS)]
        x = np.zeros(self.nv)
        x[self.ia] = x_a
        for start in starts:

            def fun(xp: NDArray[np.float64]) -> NDArray[np.float64]:
                x[self.ip] = xp
                return self.residual(self.tree_configuration(x))

            result = least_squares(fun, start, bounds=(lo, hi), xtol=1e-10, ftol=1e-10, gtol=1e-10)
            x[self.ip] = result.x
            q, err, _ = self.project(self.tree_configuration(x))
            if err < ASSEMBLY_FAIL and self._within_limits(q):
                return x_a, q
        raise ModelError(
            f"'{self.name}': no assembled configuration found at the centre of the actuated "
            f"range ({self.describe(x_a)}) within the passive joints' limits; check the loop closure's "
            "origin and the joint limits"
        )

    def _drop_structural_zeros(self) -> None:
        """Remove the residual rows that vanish identically (value and Jacobian zero at
        the reference and at seeded random assemblies over the actuated box): a planar
        loop's out-of-plane translation and its axis-alignment rows. This is the planar
        (2-D) form of the constraint; the full residual is still what
        :meth:`closure_error` and :meth:`assemble` check, so a row dropped wrongly
        could not go unnoticed."""
        rng = np.random.default_rng(_REFERENCE_SEED)
        lo = np.where(self.periodic, -math.pi, self.lower)
        hi = np.where(self.periodic, math.pi, self.upper)
        configurations = [self.reference_q]
        for _ in range(_STRUCTURE_SAMPLES):
            try:
                configurations.append(self.assemble(lo + (hi - lo) * rng.random(self.na)))
            except ModelError:
                continue
        size = np.zeros(self.m)
        for q in configurations:
            size = np.maximum(size, np.abs(self.full_residual(q)))
            size = np.maximum(size, np.abs(self.jacobian(q)).max(axis=1))
        self._set_active(size > STRUCTURAL_ZERO)

    # -- velocity level

    def basis(self, q: NDArray[np.float64], jacobian: NDArray[np.float64] | None = None) -> NDArray[np.float64]:
        """Null-space basis S = dq/dx_a at an assembled q, shape (nv, n_a): S_a = I,
        S_p = -J_p^+ J_a (least squares: redundant closure rows drop out)."""
        jac = self.jacobian(q) if jacobian is None else jacobian
        s = self._identity_a.copy()
        s[self._ip] = -self._solve_passive(jac[:, self._ip], jac[:, self._ia], q)
        return s

    def closure_hessian(self, q: NDArray[np.float64], basis: NDArray[np.float64]) -> NDArray[np.float64]:
        """``H(s_i, s_j)`` for the columns s_i of ``basis`` (nv, k) at q, shape (m_active, k, k):
        the residual's second derivative, by polarisation of :meth:`drift` (``H(v, v)``):
        ``H(u, w) = (H(u + w, u + w) - H(u, u) - H(w, w)) / 2``, k (k + 1) / 2 calls."""
        k = basis.shape[1]
        columns = np.ascontiguousarray(basis.T)
        out = np.empty((len(self._rows), k, k))
        for i in range(k):
            out[:, i, i] = self.drift(q, columns[i])
        for i in range(k):
            for j in range(i + 1, k):
                out[:, i, j] = out[:, j, i] = (self.drift(q, columns[i] + columns[j]) - out[:, i, i] - out[:, j, j]) / 2
        return out

    def basis_derivative(
        self,
        q: NDArray[np.float64],
        basis: NDArray[np.float64] | None = None,
        jacobian: NDArray[np.float64] | None = None,
    ) -> NDArray[np.float64]:
        """dS/dx_a at an assembled q, shape (nv, n_a, n_a): entry [:, i, j] = dS[:, i]/dx_a,j,
        the second derivative of q(x_a), symmetric in (i, j). From ``J(q) S = 0`` along the
        manifold: the actuated rows are 0 and ``J_p dS_p[:, i, j] = -H(s_i, s_j)``
        (:meth:`closure_hessian`; every joint has one coordinate, so the joint coordinates
        are a flat chart and v = dq/dt)."""
        jac = self.jacobian(q) if jacobian is None else jacobian
        s = self.basis(q, jac) if basis is None else basis
        h = self.closure_hessian(q, s)
        out = np.zeros((self.nv, self.na, self.na))
        out[self.ip] = -self._solve_passive(jac[:, self.ip], h.reshape(len(h), -1), q).reshape(
            len(self.ip), self.na, self.na
        )
        return out

    # -- reduced dynamics

    def mass_matrix(self, q: NDArray[np.float64], basis: NDArray[np.float64] | None = None) -> NDArray[np.float64]:
        """M_a = S^T M S at an assembled q, shape (n_a, n_a) [kg m^2]."""
        s = self.basis(q) if basis is None else basis
        return s.T @ mass_matrix(self.model, self.data, q) @ s

    def gravity(self, q: NDArray[np.float64], basis: NDArray[np.float64] | None = None) -> NDArray[np.float64]:
        """G_a = S^T G at an assembled q, shape (n_a,) [N m]: the actuated torques that hold
        the mechanism still (the gradient of the potential along the manifold)."""
        s = self.basis(q) if basis is None else basis
        return s.T @ pin.computeGeneralizedGravity(self.model, self.data, q)

    def potential_energy(self, q: NDArray[np.float64]) -> float:
        """Potential energy [J] at q (Pinocchio)."""
        return float(pin.computePotentialEnergy(self.model, self.data, q))

    def kinetic_energy(self, q: NDArray[np.float64], v: NDArray[np.float64]) -> float:
        """Kinetic energy [J] at q with full joint velocity v (nv,)."""
        return float(pin.computeKineticEnergy(self.model, self.data, q, v))

    def bias(
        self,
        q: NDArray[np.float64],
        v_a: NDArray[np.float64],
        *,
        jacobian: NDArray[np.float64] | None = None,
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """(S, M_a, b_a) at an assembled q with actuated velocities v_a (n_a,), where
        b_a = S^T (M a_0 + C(q, v) v + G), v = S v_a and a_0 the acceleration at
        xdd_a = 0 (J a_0 = -Jdot v)."""
        jac = self.jacobian(q) if jacobian is None else jacobian
        s = self.basis(q, jac)
        jac_p = jac[:, self.ip]
        v = s @ v_a
        a0 = np.zeros(self.nv)
        a0[self.ip] = -self._solve_passive(jac_p, self.drift(q, v), q)
        tau = pin.rnea(self.model, self.data, q, v, a0)
        return s, self.mass_matrix(q, s), s.T @ tau

    def acceleration(
        self, q: NDArray[np.float64], v_a: NDArray[np.float64], tau_a: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """Actuated accelerations xdd_a (n_a,) under actuated torques tau_a (n_a,) at an
        assembled q with actuated velocities v_a (reduced Lagrange equations)."""
        _, m_a, b_a = self.bias(q, v_a)
        return np.asarray(np.linalg.solve(m_a, tau_a - b_a), dtype=np.float64)

    # -- Pinocchio's constraint models (independent reference)

    def constraint_models(self, frame: pin.ReferenceFrame = pin.ReferenceFrame.LOCAL):
        """Pinocchio ``RigidConstraintModel`` (CONTACT_3D: the point closure) per loop, with
        their datas. A revolute cut joint's axis alignment is not enforced by CONTACT_3D:
        the models are exact for loops whose joint axes are all parallel (planar), such as
        the four-bar."""
        models = pin.StdVec_RigidConstraintModel()
        for c in self.closures:
            parent = self.model.frames[self.model.getFrameId(c.parent)]
            child = self.model.frames[self.model.getFrameId(c.child)]
            models.append(
                pin.RigidConstraintModel(
                    pin.ContactType.CONTACT_3D,
                    self.model,
                    parent.parentJoint,
                    parent.placement * c.placement,
                    child.parentJoint,
                    child.placement,
                    frame,
                )
            )
        datas = pin.StdVec_RigidConstraintData()
        for cm in models:
            datas.append(cm.createData())
        pin.initConstraintDynamics(self.model, self.data, models, datas)
        return models, datas
