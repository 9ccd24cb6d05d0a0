"""Closed kinematic chains: loop closures, assembly, and the reduced actuated dynamics.

A closed chain (the paper's four-bar, Section V) is written as a URDF *spanning tree*
plus one cut joint per loop, declared with pdg_pin's extension element, which
Pinocchio's URDF parser and other URDF tools ignore::

    <robot name="..." xmlns:pdg="urn:pdg_pin:urdf-extensions:1">
      ...
      <pdg:loop_closure name="slider_pin" type="revolute">
        <pdg:parent link="crank2"/>          <!-- link carrying the cut joint frame -->
        <pdg:child link="slider_block"/>     <!-- its origin is pinned to that frame -->
        <pdg:origin xyz="0 0.24 0" rpy="0 0 0"/>  <!-- joint frame in the parent link -->
        <pdg:axis xyz="1 0 0"/>              <!-- revolute axis, in the joint frame -->
      </pdg:loop_closure>
      <transmission name="...">             <!-- standard URDF: an actuated joint -->
        <joint name="crank1_joint"/> ...
      </transmission>

``type`` is ``revolute`` (the child's origin on the joint frame's origin and its axis
aligned with the joint axis: 3 + 3 residual rows, rank 5 in space) or ``spherical``
(the point only: 3 rows). The actuated joints of a closed chain are the joints named by
the URDF's ``<transmission>`` elements; the other tree joints are passive.

Coordinates. The actuated joints' coordinates ``x_a`` (shape (n_a,)) are the
generalised coordinates of the mechanism; the passive ones follow from the closure
``r(q) = 0``. The over-constrained directions of a 3-D cut joint on a planar loop (the
out-of-plane translation and the axis-alignment rows, identically zero there) are
detected on sampled assemblies and dropped: the planar (2-D) form of the constraint.
Any remaining redundancy is solved in the **least-squares** sense (normal equations
``J_p^T J_p x = J_p^T rhs``, unique while the passive columns ``J_p`` of the closure
Jacobian keep full column rank); a rank loss of ``J_p`` is a closure singularity and is
reported. The full residual (all rows) is what :meth:`ClosedChain.closure_error` measures.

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
``constraintDynamics``) is built by :meth:`ClosedChain.constraint_models` and used as
an independent reference in the tests: there the over-constrained direction is handled
by the proximal regularisation (``mu > 0``; ``mu = 0`` gives NaN on a planar loop).

:class:`ClosedChainDynamics` is the ``Dynamics`` of :mod:`pdg_pin.bounds` on the
actuated joints (``Robot.dynamics()`` of a closed chain), and
:func:`simulate_closed_chain` runs PD+G on the actuated joints (reduced coordinates, a
Newton projection of the passive joints every step); :func:`pdg_pin.simulation.simulate`
dispatches closed chains to it.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from .dynamics import mass_matrix
from .exceptions import InputError, ModelError, SimulationDiverged, UrdfError
from .simulation import CHECK_EVERY, EXPLODING_VELOCITY, SCHEMES, Trajectory
from .validation import gain_vectors, time_grid

#: XML namespace of pdg_pin's URDF extension elements.
PDG_NAMESPACE = "urn:pdg_pin:urdf-extensions:1"
_TAG = f"{{{PDG_NAMESPACE}}}"
CLOSURE_TYPES = ("revolute", "spherical")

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
#: Central finite-difference step on the actuated coordinates [rad] for dG_a/dx_a and
#: dM_a/dx_a: truncation ~h^2 ~ 1e-8 relative, round-off ~eps/h ~ 1e-11.
FD_STEP = 1e-4
#: Rows of the closure residual whose value and Jacobian stay below this at every
#: sampled assembly are structural zeros (exactly 0.0 on the four-bar).
STRUCTURAL_ZERO = 1e-12
#: Random assemblies (plus the reference) on which the structural zeros are detected.
_STRUCTURE_SAMPLES = 6
#: Assembled states kept by ClosedChainDynamics: a sample and its 2 n_a neighbours.
_STATE_CACHE = 8
#: Random restarts of the bounded least-squares search for a reference assembly.
_REFERENCE_STARTS = 16
_REFERENCE_SEED = 0


def _skew(u: NDArray[np.float64]) -> NDArray[np.float64]:
    return np.array([[0.0, -u[2], u[1]], [u[2], 0.0, -u[0]], [-u[1], u[0], 0.0]])


def _cross(a: NDArray[np.float64], b: NDArray[np.float64]) -> NDArray[np.float64]:
    """a x b of 3-vectors (numpy.cross costs ~30x more on 3-vectors)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


# ----------------------------------------------------------------------------- URDF extension


@dataclass(frozen=True, eq=False)
class LoopClosure:
    """One cut joint closing a kinematic loop (``<pdg:loop_closure>``).

    Attributes:
        name: the element's name.
        kind: ``revolute`` or ``spherical``.
        parent: link carrying the cut joint's frame.
        child: link whose origin is pinned to that frame.
        placement: the joint frame in the parent link's frame (``<origin>``).
        axis: unit axis of a revolute cut joint, in the joint frame, shape (3,).
    """

    name: str
    kind: str
    parent: str
    child: str
    placement: pin.SE3
    axis: NDArray[np.float64]

    @property
    def rows(self) -> int:
        """Residual rows: 3 (point) + 3 (axis alignment, revolute only)."""
        return 6 if self.kind == "revolute" else 3


def _floats(text: str | None, count: int, what: str, default: str) -> NDArray[np.float64]:
    tokens = (text if text is not None else default).split()
    try:
        values = np.array([float(t) for t in tokens])
    except ValueError:
        raise UrdfError(f"{what} must be {count} numbers, got '{text}'") from None
    if values.size != count or not np.all(np.isfinite(values)):
        raise UrdfError(f"{what} must be {count} finite numbers, got '{text}'")
    return values


def parse_loop_closures(root: ET.Element) -> tuple[LoopClosure, ...]:
    """The ``<pdg:loop_closure>`` elements of a parsed ``<robot>`` element.

    Raises:
        UrdfError: a closure without name, with an unknown type, a missing or unknown
            link, or malformed numbers.
    """
    links = {link.get("name") for link in root.findall("link")}
    closures = []
    for element in root.findall(f"{_TAG}loop_closure"):
        name = element.get("name")
        if not name:
            raise UrdfError("a <pdg:loop_closure> has no name attribute; name it")
        kind = element.get("type", "revolute")
        if kind not in CLOSURE_TYPES:
            raise UrdfError(f"loop closure '{name}' has type '{kind}'; use one of {list(CLOSURE_TYPES)}")
        ends = {}
        for end in ("parent", "child"):
            sub = element.find(f"{_TAG}{end}")
            link = sub.get("link") if sub is not None else None
            if link is None:
                raise UrdfError(f"loop closure '{name}' has no <pdg:{end} link=...>")
            if link not in links:
                raise UrdfError(f"loop closure '{name}' refers to {end} link '{link}', which does not exist")
            ends[end] = link
        if ends["parent"] == ends["child"]:
            raise UrdfError(f"loop closure '{name}' joins link '{ends['parent']}' to itself")
        origin = element.find(f"{_TAG}origin")
        xyz = _floats(origin.get("xyz") if origin is not None else None, 3, f"loop closure '{name}' xyz", "0 0 0")
        rpy = _floats(origin.get("rpy") if origin is not None else None, 3, f"loop closure '{name}' rpy", "0 0 0")
        axis_el = element.find(f"{_TAG}axis")
        axis = _floats(axis_el.get("xyz") if axis_el is not None else None, 3, f"loop closure '{name}' axis", "1 0 0")
        norm = float(np.linalg.norm(axis))
        if norm < 1e-12:
            raise UrdfError(f"loop closure '{name}' has a zero axis; give <pdg:axis xyz='1 0 0'> or similar")
        placement = pin.SE3(pin.rpy.rpyToMatrix(*rpy), xyz)
        closures.append(LoopClosure(name, kind, ends["parent"], ends["child"], placement, axis / norm))
    return tuple(closures)


def transmission_joints(root: ET.Element) -> tuple[str, ...]:
    """Joint names of the URDF's ``<transmission>`` elements, in file order, unique."""
    names: list[str] = []
    for transmission in root.findall("transmission"):
        for joint in transmission.findall("joint"):
            name = joint.get("name")
            if name and name not in names:
                names.append(name)
    return tuple(names)


def read_closed_chain(
    root: ET.Element, model: pin.Model, robot_name: str
) -> tuple[tuple[LoopClosure, ...], tuple[str, ...]]:
    """Loop closures and actuated joints of a URDF whose tree gave ``model``.

    Returns ``((), ())`` for an open chain (no ``<pdg:loop_closure>``).

    Raises:
        ModelError: a closed chain without transmissions, or whose transmissions name
            joints that are not in the model.
    """
    closures = parse_loop_closures(root)
    if not closures:
        return (), ()
    names = list(model.names[1:])
    actuated = tuple(name for name in transmission_joints(root))
    if not actuated:
        raise ModelError(
            f"'{robot_name}' is a closed chain but declares no actuated joint; add a "
            "<transmission> with <joint name=...> for each actuated joint"
        )
    missing = [name for name in actuated if name not in names]
    if missing:
        raise ModelError(
            f"'{robot_name}': transmission joint(s) {', '.join(missing)} are not movable joints "
            f"of the model ({', '.join(names)}); fix the <transmission> or do not lock them"
        )
    for closure in closures:
        for link in (closure.parent, closure.child):
            if not model.existFrame(link):
                raise ModelError(f"loop closure '{closure.name}': link '{link}' is not in the model")
    # actuated joints in model order
    return closures, tuple(name for name in names if name in actuated)


# ----------------------------------------------------------------------------- kinematics


class ClosedChain:
    """Kinematics and reduced dynamics of a closed-chain :class:`pdg_pin.robot.Robot`.

    Args:
        robot: a robot with ``closures`` and ``actuated_joints``.

    Raises:
        ModelError: no assembled configuration can be found in the actuated joints'
            range, or the closure's mobility differs from the number of actuated joints.
    """

    def __init__(self, robot) -> None:
        if not robot.closures:
            raise ModelError(f"'{robot.name}' has no loop closure; it is an open chain")
        self.robot = robot
        self.closures: tuple[LoopClosure, ...] = tuple(robot.closures)
        model = pin.Model(robot.model)  # a copy: the closure frames are ours only
        self._frames: list[tuple[int, int]] = []
        for c in self.closures:
            parent = model.frames[model.getFrameId(c.parent)]
            child = model.frames[model.getFrameId(c.child)]
            fp = model.addFrame(
                pin.Frame(f"{c.name}_parent", parent.parentJoint, parent.placement * c.placement, pin.FrameType.OP_FRAME)
            )
            fc = model.addFrame(
                pin.Frame(f"{c.name}_child", child.parentJoint, child.placement, pin.FrameType.OP_FRAME)
            )
            self._frames.append((fp, fc))
        self.model = model
        self.data = model.createData()
        self.nv = model.nv
        self.m = sum(c.rows for c in self.closures)
        self._rows = np.arange(self.m)  # active residual rows (see _drop_structural_zeros)
        self._axis = [c.kind == "revolute" for c in self.closures]
        index = {name: i for i, name in enumerate(robot.joint_names)}
        self.actuated_joints: tuple[str, ...] = tuple(robot.actuated_joints)
        self.passive_joints: tuple[str, ...] = tuple(n for n in robot.joint_names if n not in self.actuated_joints)
        self.ia = np.array([index[n] for n in self.actuated_joints], dtype=int)
        self.ip = np.array([index[n] for n in self.passive_joints], dtype=int)
        self.na = len(self.ia)
        self._lower_p = robot.lower[self.ip]
        self._upper_p = robot.upper[self.ip]
        self._zero_v = np.zeros(self.nv)
        self.reference_x, self.reference_q = self._find_reference()
        self._drop_structural_zeros()
        rank = self._rank(self.reference_q)
        if self.nv - rank != self.na:
            raise ModelError(
                f"'{robot.name}': the loop closures leave {self.nv - rank} degree(s) of freedom but "
                f"{self.na} joint(s) are actuated ({', '.join(self.actuated_joints)}); declare one "
                "<transmission> per degree of freedom"
            )

    # -- coordinates

    @property
    def lower(self) -> NDArray[np.float64]:
        """Lower corner of the actuated box (joint limits; -pi for periodic), (n_a,)."""
        return self.robot.sample_lower[self.ia]

    @property
    def upper(self) -> NDArray[np.float64]:
        """Upper corner of the actuated box, (n_a,)."""
        return self.robot.sample_upper[self.ia]

    @property
    def periodic(self) -> NDArray[np.bool_]:
        return self.robot.periodic[self.ia]

    def actuated(self, q: NDArray[np.float64]) -> NDArray[np.float64]:
        """Actuated coordinates x_a (n_a,) of a configuration q (nq,)."""
        return self.robot.coordinates(q)[self.ia]

    # -- closure residual and Jacobian

    def residual(self, q: NDArray[np.float64], *, kinematics: bool = True) -> NDArray[np.float64]:
        """Closure residual r(q) on the active rows (see :meth:`full_residual`)."""
        return self.full_residual(q, kinematics=kinematics)[self._rows]

    def full_residual(self, q: NDArray[np.float64], *, kinematics: bool = True) -> NDArray[np.float64]:
        """Closure residual, shape (m,): per closure the child origin minus the joint
        frame origin [m] (world axes), then for revolute closures ``a_parent x a_child``
        (world axes, dimensionless)."""
        if kinematics:
            pin.framesForwardKinematics(self.model, self.data, q)
        out = np.zeros(self.m)
        row = 0
        for c, (fp, fc), axis in zip(self.closures, self._frames, self._axis):
            op, oc = self.data.oMf[fp], self.data.oMf[fc]
            out[row : row + 3] = oc.translation - op.translation
            if c.kind == "revolute":
                out[row + 3 : row + 6] = _cross(op.rotation @ c.axis, oc.rotation @ c.axis)
            row += c.rows
        return out

    def closure_error(self, q: NDArray[np.float64], *, kinematics: bool = True) -> float:
        """Largest point-closure violation at q [m] (max over closures of the distance);
        ``kinematics=False`` reuses the frame placements already computed at q."""
        r = self.full_residual(q, kinematics=kinematics)
        row, worst = 0, 0.0
        for c in self.closures:
            worst = max(worst, float(np.linalg.norm(r[row : row + 3])))
            row += c.rows
        return worst

    def jacobian(self, q: NDArray[np.float64]) -> NDArray[np.float64]:
        """Closure Jacobian dr/dv, shape (m, nv) (also updates frame placements)."""
        pin.computeJointJacobians(self.model, self.data, q)
        pin.updateFramePlacements(self.model, self.data)
        out = np.zeros((self.m, self.nv))
        row = 0
        world = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        for c, (fp, fc), axis in zip(self.closures, self._frames, self._axis):
            jp = pin.getFrameJacobian(self.model, self.data, fp, world)
            jc = pin.getFrameJacobian(self.model, self.data, fc, world)
            out[row : row + 3] = jc[:3] - jp[:3]
            if axis:
                u = self.data.oMf[fp].rotation @ c.axis
                w = self.data.oMf[fc].rotation @ c.axis
                su, sw = _skew(u), _skew(w)
                out[row + 3 : row + 6] = sw @ su @ jp[3:] - su @ sw @ jc[3:]
            row += c.rows
        return out[self._rows]

    def drift(self, q: NDArray[np.float64], v: NDArray[np.float64]) -> NDArray[np.float64]:
        """``Jdot(q, v) v``, shape (m,): the residual's second derivative at zero acceleration."""
        pin.forwardKinematics(self.model, self.data, q, v, self._zero_v)
        pin.updateFramePlacements(self.model, self.data)
        world = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
        out = np.zeros(self.m)
        row = 0
        for c, (fp, fc), axis in zip(self.closures, self._frames, self._axis):
            ap = pin.getFrameClassicalAcceleration(self.model, self.data, fp, world)
            ac = pin.getFrameClassicalAcceleration(self.model, self.data, fc, world)
            out[row : row + 3] = ac.linear - ap.linear
            if axis:
                wp = pin.getFrameVelocity(self.model, self.data, fp, world).angular
                wc = pin.getFrameVelocity(self.model, self.data, fc, world).angular
                u = self.data.oMf[fp].rotation @ c.axis
                w = self.data.oMf[fc].rotation @ c.axis
                du, dw = _cross(wp, u), _cross(wc, w)
                ddu = _cross(ap.angular, u) + _cross(wp, du)
                ddw = _cross(ac.angular, w) + _cross(wc, dw)
                out[row + 3 : row + 6] = _cross(ddu, w) + 2 * _cross(du, dw) + _cross(u, ddw)
            row += c.rows
        return out[self._rows]

    def _solve_passive(self, jp: NDArray[np.float64], rhs: NDArray[np.float64], q=None) -> NDArray[np.float64]:
        """Least-squares ``J_p^+ rhs`` (rhs (m,) or (m, k)) by the normal equations
        ``J_p^T J_p x = J_p^T rhs``: redundant rows (a planar loop's zero out-of-plane
        rows) drop out, and the solution is unique while J_p has full column rank.

        Raises:
            ModelError: J_p loses column rank (a closure singularity).
        """
        if jp.shape[0] == jp.shape[1]:
            try:
                return np.linalg.solve(jp, rhs)
            except np.linalg.LinAlgError:
                pass  # singular: reported below
        normal = jp.T @ jp
        try:
            chol = np.linalg.cholesky(normal)
        except np.linalg.LinAlgError:
            chol = None
        diag = np.abs(np.diagonal(chol)) if chol is not None else np.zeros(1)
        if chol is None or diag.min() < SINGULAR_RTOL * diag.max():
            where = f" at {self._fmt(self.actuated(q))}" if q is not None else ""
            raise ModelError(
                f"'{self.robot.name}': the loop closure is singular{where} (passive joints not "
                "determined); stay inside the declared working range"
            )
        return np.linalg.solve(normal, jp.T @ rhs)

    def _rank(self, q: NDArray[np.float64]) -> int:
        s = np.linalg.svd(self.jacobian(q), compute_uv=False)
        return int(np.sum(s > RANK_RTOL * s[0])) if s.size and s[0] > 0 else 0

    # -- assembly

    def _project(self, q: NDArray[np.float64]) -> tuple[NDArray[np.float64], float, NDArray[np.float64]]:
        """Gauss-Newton on the passive coordinates from q: (q, |r|, closure Jacobian at q)."""
        dq = np.zeros(self.nv)
        for _ in range(MAX_NEWTON):
            jac = self.jacobian(q)
            r = self.residual(q, kinematics=False)
            err = float(np.linalg.norm(r))
            if err < ASSEMBLY_TOL:
                return q, err, jac
            try:
                step = self._solve_passive(jac[:, self.ip], r)
            except ModelError:
                return q, err, jac
            dq[:] = 0.0
            dq[self.ip] = -step
            q = pin.integrate(self.model, q, dq)
        jac = self.jacobian(q)
        return q, float(np.linalg.norm(self.residual(q, kinematics=False))), jac

    def _with_actuated(self, q: NDArray[np.float64], x_a: NDArray[np.float64]) -> NDArray[np.float64]:
        delta = np.zeros(self.nv)
        delta[self.ia] = x_a - self.actuated(q)
        return pin.integrate(self.model, q, delta)

    def assemble(self, x_a: Sequence[float] | NDArray[np.float64], *, guess: NDArray[np.float64] | None = None) -> NDArray[np.float64]:
        """Configuration q (nq,) of the assembled mechanism at actuated coordinates x_a.

        Args:
            x_a: actuated joint coordinates [rad or m], shape (n_a,).
            guess: a nearby assembled configuration (nq,) to start Newton from; without
                it, continuation from the reference assembly along a straight path.

        Raises:
            ModelError: the loop does not close at x_a, or only outside the passive
                joints' limits (another branch), or the closure is singular on the way.
        """
        x_a = np.asarray(x_a, dtype=float)
        start_x, q = self.reference_x, self.reference_q
        if guess is not None:
            guess_x = self.actuated(guess)
            if np.max(np.abs(x_a - guess_x), initial=0.0) <= CONTINUATION_STEP:
                q, err, _ = self._project(self._with_actuated(guess, x_a))
                if err < ASSEMBLY_FAIL and self._within_limits(q):
                    return q
            else:
                start_x, q = guess_x, guess  # continuation from the guess
        q = self._continue(start_x, q, x_a)
        if not self._within_limits(q):
            raise ModelError(
                f"'{self.robot.name}' assembles at {self._fmt(x_a)} only with passive joints "
                f"outside their limits ({self._fmt_passive(q)}); choose actuated coordinates "
                "inside the working range"
            )
        return q

    def _continue(self, start_x: NDArray[np.float64], q: NDArray[np.float64], x_a: NDArray[np.float64]) -> NDArray[np.float64]:
        """Newton along the straight path from an assembly (start_x, q) to x_a."""
        span = float(np.max(np.abs(x_a - start_x))) if x_a.size else 0.0
        steps = max(1, math.ceil(span / CONTINUATION_STEP))
        err = 0.0
        for k in range(1, steps + 1):
            q, err, _ = self._project(self._with_actuated(q, start_x + (x_a - start_x) * (k / steps)))
            if err > ASSEMBLY_FAIL:
                break
        if err > ASSEMBLY_FAIL:
            raise ModelError(
                f"'{self.robot.name}' cannot be assembled at {self._fmt(x_a)}: the loop does not "
                f"close there (residual {err:.2g} m); choose actuated coordinates inside the "
                "working range"
            )
        return q

    def _fmt(self, x_a: NDArray[np.float64]) -> str:
        return ", ".join(f"{n} = {v:.6g}" for n, v in zip(self.actuated_joints, x_a))

    def _fmt_passive(self, q: NDArray[np.float64]) -> str:
        x = self.robot.coordinates(q)[self.ip]
        return ", ".join(
            f"{n} = {v:.4g} in [{lo:.4g}, {hi:.4g}]"
            for n, v, lo, hi in zip(self.passive_joints, x, self._lower_p, self._upper_p)
        )

    def _within_limits(self, q: NDArray[np.float64]) -> bool:
        x = self.robot.coordinates(q)[self.ip]
        return bool(np.all(x >= self._lower_p - LIMIT_SLACK) and np.all(x <= self._upper_p + LIMIT_SLACK))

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
                return self.residual(self.robot.configuration(x))

            result = least_squares(fun, start, bounds=(lo, hi), xtol=1e-10, ftol=1e-10, gtol=1e-10)
            x[self.ip] = result.x
            q, err, _ = self._project(self.robot.configuration(x))
            if err < ASSEMBLY_FAIL and self._within_limits(q):
                return x_a, q
        raise ModelError(
            f"'{self.robot.name}': no assembled configuration found at the centre of the actuated "
            f"range ({self._fmt(x_a)}) within the passive joints' limits; check the loop closure's "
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
        active = size > STRUCTURAL_ZERO
        row = 0
        for index, c in enumerate(self.closures):
            if c.kind == "revolute" and not active[row + 3 : row + 6].any():
                self._axis[index] = False
            row += c.rows
        self._rows = np.flatnonzero(active)

    # -- velocity level

    def basis(self, q: NDArray[np.float64], jacobian: NDArray[np.float64] | None = None) -> NDArray[np.float64]:
        """Null-space basis S = dq/dx_a at an assembled q, shape (nv, n_a): S_a = I,
        S_p = -J_p^+ J_a (least squares: redundant closure rows drop out)."""
        jac = self.jacobian(q) if jacobian is None else jacobian
        s = np.zeros((self.nv, self.na))
        s[self.ia, np.arange(self.na)] = 1.0
        s[self.ip] = -self._solve_passive(jac[:, self.ip], jac[:, self.ia], q)
        return s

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

    def acceleration(self, q: NDArray[np.float64], v_a: NDArray[np.float64], tau_a: NDArray[np.float64]) -> NDArray[np.float64]:
        """Actuated accelerations xdd_a (n_a,) under actuated torques tau_a (n_a,) at an
        assembled q with actuated velocities v_a (reduced Lagrange equations)."""
        _, m_a, b_a = self.bias(q, v_a)
        return np.linalg.solve(m_a, tau_a - b_a)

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


# ----------------------------------------------------------------------------- bounds protocol


def central_difference(fun, x: NDArray[np.float64], i: int, step: float) -> NDArray[np.float64]:
    """``d fun / d x_i`` at x (shape (n,)) by the central difference with ``step``:
    ``(fun(x + h e_i) - fun(x - h e_i)) / (2 h)``, shaped like ``fun(x)``."""
    e = np.zeros(x.size)
    e[i] = step
    return (fun(x + e) - fun(x - e)) / (2 * step)


class ClosedChainDynamics:
    """Reduced dynamics of a closed chain on its actuated joints (the ``Dynamics``
    protocol of :mod:`pdg_pin.dynamics`), as functions of x_a (n_a,).

    ``mass_matrix`` is M_a = S^T M S; ``gravity_jacobian`` is dG_a/dx_a by central
    finite differences of G_a = S^T G along the manifold (step :data:`FD_STEP`);
    ``christoffel_column`` is c_ijk of M_a from central differences of M_a. The box is
    the actuated joints' limits (the declared working range), where the mechanism must
    assemble.
    """

    def __init__(self, robot, chain: ClosedChain | None = None) -> None:
        self.chain = chain if chain is not None else robot.closed_chain
        self.joint_names: tuple[str, ...] = self.chain.actuated_joints
        self.lower = self.chain.lower
        self.upper = self.chain.upper
        self.periodic = self.chain.periodic
        self._last_q: NDArray[np.float64] | None = None
        self._last_x: NDArray[np.float64] | None = None
        self._last_s: NDArray[np.float64] | None = None
        self._cache: dict[bytes, tuple[NDArray[np.float64], NDArray[np.float64]]] = {}
        self._dm_x: NDArray[np.float64] | None = None  # christoffel_column(x, i) for all i
        self._dm: NDArray[np.float64] | None = None  # reuses dM_a/dx at the same x

    @property
    def n(self) -> int:
        return self.chain.na

    def configuration(self, x_a: NDArray[np.float64]) -> NDArray[np.float64]:
        """Assembled q (nq,) at x_a, from the last call's assembly: first-order prediction
        q (+) S dx when close (Newton then needs ~2 iterations), continuation otherwise."""
        return self._state(x_a)[0]

    def _state(self, x_a: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """(q, S) at x_a; the last few are cached (the finite differences of M_a and G_a
        visit the same points x +- h e_j)."""
        x_a = np.asarray(x_a, dtype=float)
        key = x_a.tobytes()
        if key in self._cache:
            return self._cache[key]
        guess = self._last_q
        if guess is not None and np.max(np.abs(x_a - self._last_x)) <= CONTINUATION_STEP:
            guess = pin.integrate(self.chain.model, guess, self._last_s @ (x_a - self._last_x))
        q = self.chain.assemble(x_a, guess=guess)
        s = self.chain.basis(q)
        self._last_x, self._last_q, self._last_s = x_a.copy(), q, s
        if len(self._cache) >= _STATE_CACHE:
            self._cache.pop(next(iter(self._cache)))
        self._cache[key] = (q, s)
        return q, s

    def mass_matrix(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """M_a(x_a), shape (n_a, n_a) [kg m^2], symmetric."""
        q, s = self._state(x)
        m = self.chain.mass_matrix(q, basis=s)
        return (m + m.T) / 2

    def gravity(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """G_a(x_a), shape (n_a,) [N m]."""
        q, s = self._state(x)
        return self.chain.gravity(q, basis=s)

    def _central(self, fun, x: NDArray[np.float64], i: int):
        return central_difference(fun, x, i, FD_STEP)

    def gravity_jacobian(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """dG_a/dx_a, shape (n_a, n_a): entry [i, j] = dG_a,i/dx_j (central differences)."""
        x = np.asarray(x, dtype=float)
        return np.stack([self._central(self.gravity, x, j) for j in range(self.n)], axis=1)

    def mass_derivatives(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """dM_a/dx_i, shape (n_a, n_a, n_a): entry [i] = dM_a/dx_i (central differences)."""
        x = np.asarray(x, dtype=float)
        return np.stack([self._central(self.mass_matrix, x, i) for i in range(self.n)])

    def christoffel_column(self, x: NDArray[np.float64], i: int) -> NDArray[np.float64]:
        """C_a(x, e_i), shape (n_a, n_a): entry [k, j] = c_ijk of M_a,
        c_ijk = (dM_kj/dx_i + dM_ki/dx_j - dM_ij/dx_k) / 2."""
        x = np.asarray(x, dtype=float)
        if self._dm_x is None or not np.array_equal(x, self._dm_x):
            self._dm, self._dm_x = self.mass_derivatives(x), x.copy()
        return self._christoffel_column(self._dm, i)

    @staticmethod
    def _christoffel_column(d: NDArray[np.float64], i: int) -> NDArray[np.float64]:
        # d[i][k, j] = dM_kj/dx_i; d[:, :, i].T[k, j] = dM_ki/dx_j; d[:, i, :][k, j] = dM_ij/dx_k
        return 0.5 * (d[i] + d[:, :, i].T - d[:, i, :])

    def christoffel(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        """All Christoffel symbols of M_a, shape (n, n, n): entry [i, j, k] = c_ijk."""
        d = self.mass_derivatives(x)
        return np.stack([self._christoffel_column(d, i).T for i in range(self.n)])


# ----------------------------------------------------------------------------- simulation

#: A closure violation above this [m] after a step's projection means the mechanism
#: left the range where it assembles: the run is stopped as diverged.
PROJECTION_FAIL = 1e-9


class _ReducedPlant:
    """PD+G on the actuated joints of a closed chain, in reduced coordinates.

    Every step: the reduced Lagrange equations at the assembled q (see
    :meth:`ClosedChain.bias`), then the new actuated coordinates, then a Newton
    projection of the passive coordinates onto the closure (warm-started from the
    first-order prediction q (+) dt S v). ``semi-implicit``: Euler with the velocity
    first and the damping implicit, ``(M_a + dt Kd) dv = dt (Kp e - Kd v + G_c - b_a)``
    with ``b_a`` the bias, which includes the plant's gravity G_a (see
    :meth:`ClosedChain.bias`; unconditionally stable in the damping); ``rk4``: classical RK4 on (x_a, xd_a),
    with the closure projected at each stage. The controller's gravity G_c is the
    plant's G_a unless ``free`` (no control, no gravity compensation: a free motion).
    """

    def __init__(self, chain: ClosedChain, kp, kd, qd, dt: float, scheme: str, *, free: bool = False) -> None:
        self.c = chain
        self.kp, self.kd, self.qd = kp, kd, qd
        self.dt, self.scheme, self.free = dt, scheme, free

    def _project(self, q_guess, x_a, t: float):
        q, err, jac = self.c._project(self.c._with_actuated(q_guess, x_a))
        if not err < PROJECTION_FAIL:
            raise SimulationDiverged(
                f"the closed chain left the range where it assembles at t = {t:.4g} s (closure "
                f"residual {err:.2g} m at {self.c._fmt(x_a)}); lower the gains or the step",
                time=t,
                suggested_dt=self.dt / 2,
            )
        return q, jac

    def _terms(self, q, jac, v_a):
        """(S, M_a, b_a (with gravity), G_a) at the assembled q."""
        s, m_a, b_a = self.c.bias(q, v_a, jacobian=jac)
        g_a = s.T @ pin.computeGeneralizedGravity(self.c.model, self.c.data, q)
        return s, m_a, b_a, g_a

    def _torque(self, x_a, v_a, g_a):
        if self.free:
            return np.zeros_like(x_a)
        return self.kp * (self.qd - x_a) - self.kd * v_a + g_a

    def run(self, q, x_a, v_a, steps: int, out: dict[str, NDArray], progress=None) -> None:
        """Integrate ``steps`` steps from (q, x_a, v_a), writing every state into ``out``.

        The terms (S, M_a, b_a, G_a) and the torque at the current state are computed
        once per step and reused by the next step (the semi-implicit solve, RK4's first
        stage); the frame placements after a projection serve the recorded closure error.
        """
        c, dt = self.c, self.dt
        damping = 0.0 if self.free else dt * np.diag(self.kd)
        q, jac = self._project(q, x_a, 0.0)
        s, m_a, b_a, g_a = self._terms(q, jac, v_a)
        tau = self._torque(x_a, v_a, g_a)
        self._record(out, 0, q, s, x_a, v_a, tau, c)
        for k in range(1, steps + 1):
            t = k * dt
            if self.scheme == "rk4":
                a1 = np.linalg.solve(m_a, tau - b_a)
                q, jac, x_a, v_a = self._rk4(q, s, a1, x_a, v_a, t)
            else:
                dv = np.linalg.solve(m_a + damping, dt * (tau - b_a))
                v_a = v_a + dv
                x_a = x_a + dt * v_a
                q, jac = self._project(pin.integrate(c.model, q, dt * (s @ v_a)), x_a, t)
            s, m_a, b_a, g_a = self._terms(q, jac, v_a)
            if not (np.all(np.isfinite(v_a)) and np.max(np.abs(v_a)) < EXPLODING_VELOCITY):
                raise SimulationDiverged(
                    f"the closed-chain simulation diverged at t = {t:.4g} s; try --dt {dt / 4:g}",
                    time=t,
                    suggested_dt=dt / 4,
                )
            tau = self._torque(x_a, v_a, g_a)
            self._record(out, k, q, s, x_a, v_a, tau, c)
            if progress is not None and k % CHECK_EVERY == 0:
                progress(CHECK_EVERY)
        if progress is not None and steps % CHECK_EVERY:
            progress(steps % CHECK_EVERY)

    def _accel(self, q_guess, x_a, v_a, t):
        q, jac = self._project(q_guess, x_a, t)
        s, m_a, b_a, g_a = self._terms(q, jac, v_a)
        return q, np.linalg.solve(m_a, self._torque(x_a, v_a, g_a) - b_a)

    def _rk4(self, q, s, a1, x, v, t):
        """One RK4 step from the assembled q with basis s and first-stage acceleration
        a1 (both computed by :meth:`run` at this state): three more reduced-dynamics
        evaluations, then the projection of the result."""
        dt, h, model = self.dt, self.dt / 2, self.c.model
        v2 = v + h * a1
        _, a2 = self._accel(pin.integrate(model, q, h * (s @ v)), x + h * v, v2, t)
        v3 = v + h * a2
        _, a3 = self._accel(pin.integrate(model, q, h * (s @ v2)), x + h * v2, v3, t)
        v4 = v + dt * a3
        q4, a4 = self._accel(pin.integrate(model, q, dt * (s @ v3)), x + dt * v3, v4, t)
        x_new = x + dt / 6 * (v + 2 * v2 + 2 * v3 + v4)
        v_new = v + dt / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
        q_new, jac_new = self._project(q4, x_new, t)
        return q_new, jac_new, x_new, v_new

    @staticmethod
    def _record(out, k, q, s, x_a, v_a, tau, c) -> None:
        """Row k of ``out``; the frame placements are those of q (set by the projection
        and left at q by the terms' evaluation), so the closure error needs no new
        forward kinematics."""
        out["q"][k] = q
        out["qdot"][k] = s @ v_a
        out["x"][k] = x_a
        out["tau"][k] = tau
        out["closure_error"][k] = c.closure_error(q, kinematics=False)


def simulate_closed_chain(
    robot,
    gains,
    *,
    qd: Sequence[float] | NDArray[np.float64],
    q0: Sequence[float] | NDArray[np.float64],
    qdot0: Sequence[float] | NDArray[np.float64] | None = None,
    duration: float = 10.0,
    dt: float = 1e-3,
    scheme: str = "semi-implicit",
    free: bool = False,
    chain: ClosedChain | None = None,
    progress=None,
) -> Trajectory:
    """Simulate PD+G on the actuated joints of a closed chain (reduced coordinates plus
    a Newton projection on the closure every step; see :class:`_ReducedPlant`).

    Args:
        robot: a closed-chain :class:`pdg_pin.robot.Robot`.
        gains: a :class:`pdg_pin.tuning.Gains` for the actuated joints (kp, kd (n_a,)).
        qd, q0: set point and start, actuated coordinates [rad or m], shape (n_a,).
        qdot0: initial actuated velocities (default zero).
        duration, dt: simulated time and step [s].
        scheme: ``"semi-implicit"`` (default) or ``"rk4"``.
        free: no controller at all (tau = 0): the free, undamped motion.
        chain: a :class:`ClosedChain` of ``robot`` (default: ``robot.closed_chain``).
        progress: called with the number of steps done since the previous call.

    Returns:
        a :class:`pdg_pin.simulation.Trajectory` of the actuated joints: ``x``, ``tau``,
        ``qd``, ``q0`` have n_a columns, ``q`` (N, nq) and ``qdot`` (N, nv) are the full
        assembled configurations and velocities ``S(q) xd_a``, ``closure_error`` (N,)
        the closure violation after each step [m].

    Raises:
        InputError: bad vectors, dt or duration (see :func:`pdg_pin.validation.time_grid`);
        ModelError: q0 does not assemble;
        SimulationDiverged: the state exploded or left the assembly range.
    """
    if scheme not in SCHEMES:
        raise InputError(f"unknown scheme '{scheme}'; choose one of {', '.join(SCHEMES)}")
    steps = time_grid(dt, duration, names=("dt", "duration"))
    chain = chain if chain is not None else robot.closed_chain
    x_d, x_0 = robot.vector(qd, "qd"), robot.vector(q0, "q0")
    v_0 = np.zeros(chain.na) if qdot0 is None else robot.vector(qdot0, "qdot0")
    kp, kd = gain_vectors(robot, gains)
    q_start = chain.assemble(x_0)
    out = {
        "q": np.empty((steps + 1, chain.model.nq)),
        "qdot": np.empty((steps + 1, chain.nv)),
        "x": np.empty((steps + 1, chain.na)),
        "tau": np.empty((steps + 1, chain.na)),
        "closure_error": np.empty(steps + 1),
    }
    plant = _ReducedPlant(chain, kp, kd, x_d, dt, scheme, free=free)
    plant.run(q_start, x_0.copy(), v_0.copy(), steps, out, progress)
    return Trajectory(
        t=np.arange(steps + 1) * dt,
        q=out["q"],
        qdot=out["qdot"],
        tau=out["tau"],
        x=out["x"],
        qd=x_d,
        q0=x_0,
        continuous=np.array([robot.joint_types[i] == "continuous" for i in chain.ia]),
        joint_names=chain.actuated_joints,
        robot=robot.name,
        dt=float(dt),
        scheme=scheme,
        closure_error=out["closure_error"],
    )


def closure_summary(robot, trajectory) -> dict[str, Any]:
    """``q_final_full`` (every joint's final coordinate) and ``closure_error_max`` (the
    largest closure violation [m] over the recorded configurations: the max of the
    trajectory's recorded ``closure_error``, recomputed from ``q`` only when the
    trajectory has none) of a closed chain's :class:`pdg_pin.simulation.Trajectory`."""
    errors = trajectory.closure_error
    if errors is None:
        errors = [robot.closed_chain.closure_error(q) for q in trajectory.q]
    return {
        "q_final_full": robot.coordinates(trajectory.q[-1]).tolist(),
        "joint_names_full": list(robot.joint_names),
        "closure_error_max": float(np.max(errors)),
    }
