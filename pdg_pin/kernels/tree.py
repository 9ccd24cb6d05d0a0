"""An open chain's dynamics terms at many configurations at once: :class:`TreeBatch`.

The bounds need, at thousands of configurations, the inertia matrix ``M(q)``, its
derivative ``dM/dq`` (for the Christoffel symbols), the gravity Jacobian ``dG/dq`` and,
for the local refinement and the certificate (:mod:`pdg_pin.bounds.certify`), the derivative of
``dG/dq``. Pinocchio evaluates one configuration per call, and its Python bindings have no
second-order gravity derivatives; this module evaluates every term for a batch of joint
coordinates ``x`` (shape (N, n)) in NumPy, from the same model (its joint placements, axes
and inertias), and the tests check every term against Pinocchio (CRBA,
``computeCoriolisMatrix``, ``computeGeneralizedGravityDerivatives``) and against finite
differences.

World-frame quantities per joint a (revolute or prismatic, unit axis ``z_a`` through the
joint origin ``o_a``; ``m_a``, ``h_a`` the mass and first moment of the subtree after a):

- gravity: the potential is ``V = w . sum_k m_k c_k`` with ``w = -gravity``, so
  ``G = dV/dq`` and ``dG/dq`` is the Hessian of V. Rotating joint a turns its subtree
  about its axis, so every derivative of V is a nested cross product. With the *lever*
  ``u_a = z_a x (h_a - m_a o_a)`` (revolute) or ``m_a z_a`` (prismatic) and
  ``g_a = w x z_a`` (revolute; 0 for prismatic, which translates without turning):
  ``G_a = w . u_a``, ``dG_a/dq_b = g_a . u_b`` for a an ancestor of (or equal to) b,
  and ``d3V / dq_a dq_b dq_c = u_c . (g_a x z_b)`` for a <= b <= c on one path (0 when b
  is prismatic or the three are not on one path).
- inertia: the twist of a is ``S_a = (o_a x z_a, z_a)`` (revolute) or ``(z_a, 0)``;
  ``M_ab = S_a . I_b S_b`` for a <= b (``I_b`` the subtree's spatial inertia), and, with
  the motion cross product ``x``: ``dM_ab/dq_k`` is 0 for k <= a,
  ``-(S_k x S_a) . I_b S_b`` for a < k <= b and
  ``-(S_k x S_a) . I_k S_b - (S_k x S_b) . I_k S_a`` for k strictly after b (the
  derivative of a subtree's inertia as it turns with its joint).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from ..exceptions import ModelError
from ..spatial import cross, skew

_AXES = {"X": 0, "Y": 1, "Z": 2}


def _joint_axis(joint: pin.JointModel) -> tuple[bool, NDArray[np.float64]]:
    """(is revolute, unit axis in the joint frame) of a 1-DOF joint: the motion subspace
    (linear; angular) of its joint data, which does not depend on q."""
    short = joint.shortname().removeprefix("JointModel")
    revolute = short.startswith("R")
    if short[-1] in _AXES and not short.endswith("Unaligned"):
        axis = np.zeros(3)
        axis[_AXES[short[-1]]] = 1.0
        return revolute, axis
    data = joint.createData()
    joint.calc(data, _neutral(joint))
    subspace = np.asarray(data.S, dtype=float).reshape(6)
    axis = subspace[3:] if revolute else subspace[:3]
    return revolute, axis / np.linalg.norm(axis)


def _neutral(joint: pin.JointModel) -> NDArray[np.float64]:
    """A valid configuration of a 1-DOF joint: 0 (bounded) or (cos 0, sin 0) (unbounded)."""
    return np.array([1.0, 0.0]) if joint.nq == 2 else np.zeros(1)


@dataclass(frozen=True, eq=False)
class Frames:
    """World-frame kinematics of a batch of N configurations of an n-joint tree.

    Attributes:
        z: joint axes, shape (N, n, 3) (unit).
        o: joint origins [m], shape (N, n, 3).
        h: first moment of each joint's subtree, sum of m_k c_k [kg m], shape (N, n, 3).
        lever: ``u_a`` of the module docstring [kg m or kg], shape (N, n, 3).
        rotation: joint frame orientations, shape (N, n, 3, 3).
        com: centre of mass of each joint's own body [m], shape (N, n, 3).
        spatial: the twists and subtree inertias, computed on first use (:meth:`TreeBatch._spatial`).
    """

    z: NDArray[np.float64]
    o: NDArray[np.float64]
    h: NDArray[np.float64]
    lever: NDArray[np.float64]
    rotation: NDArray[np.float64]
    com: NDArray[np.float64]
    spatial: list[tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]] = field(default_factory=list)


@dataclass(frozen=True, eq=False)
class EntryIndex:
    """Index tables of one entry dG_i/dq_j per configuration (:meth:`TreeBatch.entry_index`):
    the shallower and deeper joint of each pair, whether they are on one path, and the
    sorted (i, j, l) and (i, j, l, m) (l <= m) with their on-path masks."""

    upper: NDArray[np.intp]
    lower: NDArray[np.intp]
    comparable: NDArray[np.float64]
    third: tuple[NDArray[Any], ...]
    fourth: tuple[NDArray[Any], ...]

    def take(self, which: NDArray[np.intp]) -> EntryIndex:
        """The tables of the entries ``which`` only."""
        return EntryIndex(
            upper=self.upper[which],
            lower=self.lower[which],
            comparable=self.comparable[which],
            third=tuple(t[which] for t in self.third),
            fourth=tuple(t[which] for t in self.fourth),
        )


class TreeBatch:
    """The dynamics terms of a Pinocchio tree of 1-DOF joints, vectorised over configurations.

    Args:
        model: a Pinocchio model whose joints are all revolute (bounded or not) or prismatic,
            in the coordinates ``x`` of :mod:`pdg_pin.model.robot` (angles [rad], positions [m]).

    Raises:
        ModelError: a joint with more than one degree of freedom.
    """

    def __init__(self, model: pin.Model) -> None:
        n = model.njoints - 1
        if model.nv != n:
            raise ModelError(f"{model.name or 'the model'} has a joint with more than one degree of freedom")
        self.n = n
        self._model = model
        self._data = model.createData()
        self._neutral = pin.neutral(model)
        self.parent = np.array([model.parents[j] - 1 for j in range(1, n + 1)], dtype=int)
        kinds = [_joint_axis(model.joints[j]) for j in range(1, n + 1)]
        self.revolute = np.array([k[0] for k in kinds], dtype=bool)
        self.axis = np.array([k[1] for k in kinds]).reshape(n, 3)
        self.placement_rotation = np.array([model.jointPlacements[j].rotation for j in range(1, n + 1)]).reshape(
            n, 3, 3
        )
        self.placement_translation = np.array([model.jointPlacements[j].translation for j in range(1, n + 1)]).reshape(
            n, 3
        )
        self.mass = np.array([model.inertias[j].mass for j in range(1, n + 1)], dtype=float)
        self.body_com = np.array([model.inertias[j].lever for j in range(1, n + 1)]).reshape(n, 3)
        self.body_inertia = np.array([model.inertias[j].inertia for j in range(1, n + 1)]).reshape(n, 3, 3)
        self.w = -np.asarray(model.gravity.linear, dtype=float)
        #: ancestor[a, b]: joint a is joint b or one of its ancestors.
        self.ancestor = np.eye(n, dtype=bool)
        for b in range(n):
            a = self.parent[b]
            while a >= 0:
                self.ancestor[a, b] = True
                a = self.parent[a]
        self.comparable = self.ancestor | self.ancestor.T
        self.subtree_mass = self.ancestor.astype(float) @ self.mass
        # Rodrigues: R(axis, t) = I + sin t K + (1 - cos t) K^2, K the cross-product matrix.
        k = np.zeros((n, 3, 3))
        k[:, 0, 1], k[:, 0, 2], k[:, 1, 2] = -self.axis[:, 2], self.axis[:, 1], -self.axis[:, 0]
        self._rodrigues = k - k.transpose(0, 2, 1)
        self._rodrigues2 = self._rodrigues @ self._rodrigues
        self._sorted: dict[int, tuple[NDArray[np.intp], NDArray[np.float64]]] = {}
        self._subtree_sum = self.ancestor.astype(float)
        self._tables: dict[tuple[int, int], tuple[NDArray[Any], ...]] = {}
        self._terms: dict[tuple[Any, ...], tuple[NDArray[Any], ...]] = {}
        self._upper_pairs = np.triu_indices(n)
        self._off_diagonal = ~np.eye(n, dtype=bool)
        strict = self.ancestor & self._off_diagonal
        self._strict = strict
        # dM_ab/dq_k = E[k, a, b] + E[k, b, a] with E = -(S_k x S_a) . I_b S_b where a < k <= b
        # (``middle``) and -(S_k x S_a) . I_k S_b where a, b < k (``after``): masks with the sign.
        self._middle = -(strict.T[:, :, None] & self.ancestor[:, None, :]).astype(float)  # [k, a, b]
        self._after = -(strict.T[:, :, None] & strict.T[:, None, :]).astype(float)
        # the same as column masks of mass_derivative_factors, [k, 1, b]: b < k, and k <= b
        self._before_mask = strict.T[:, None, :].astype(float)
        self._within_mask = self.ancestor[:, None, :].astype(float)

    # ------------------------------------------------------------------ kinematics

    def frames(self, x: NDArray[np.float64]) -> Frames:
        """World-frame kinematics at joint coordinates ``x``, shape (N, n)."""
        x = np.asarray(x, dtype=float).reshape(-1, self.n)
        if len(x) == 1:  # one configuration: Pinocchio's forward kinematics is faster
            rotation, o = self._pinocchio_placements(x[0])
        else:
            rotation, o = self.placements(x)
        z = np.einsum("sjab,jb->sja", rotation, self.axis)  # an axis is fixed by its own motion
        com = o + np.einsum("sjab,jb->sja", rotation, self.body_com)
        h = self._subtree_sum @ (com * self.mass[:, None])
        arm = h - self.subtree_mass[:, None] * o
        lever = np.where(self.revolute[:, None], cross(z, arm), self.subtree_mass[:, None] * z)
        return Frames(z=z, o=o, h=h, lever=lever, rotation=rotation, com=com)

    def placements(self, x: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """Joint frame orientations (N, n, 3, 3) and origins (N, n, 3), joint by joint."""
        count, n = len(x), self.n
        rotation = np.empty((count, n, 3, 3))
        o = np.empty((count, n, 3))
        # every joint's turn at once (elementwise: the same numbers as joint by joint)
        sin, cos = np.sin(x)[:, :, None, None], np.cos(x)[:, :, None, None]
        turns = np.eye(3) + sin * self._rodrigues + (1.0 - cos) * self._rodrigues2
        for j in range(n):
            p = self.parent[j]
            if p < 0:
                base = np.broadcast_to(self.placement_rotation[j], (count, 3, 3))
                o[:, j] = self.placement_translation[j]
            else:
                base = rotation[:, p] @ self.placement_rotation[j]
                o[:, j] = o[:, p] + rotation[:, p] @ self.placement_translation[j]
            if self.revolute[j]:
                rotation[:, j] = base @ turns[:, j]
            else:
                rotation[:, j] = base
                o[:, j] += (base @ self.axis[j]) * x[:, j, None]
        return rotation, o

    def _pinocchio_placements(self, x: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        model, data = self._model, self._data
        pin.forwardKinematics(model, data, pin.integrate(model, self._neutral, x))
        placements = data.oMi.tolist()[1:]
        rotation = np.array([m.rotation for m in placements]).reshape(1, self.n, 3, 3)
        o = np.array([m.translation for m in placements]).reshape(1, self.n, 3)
        return rotation, o

    # ------------------------------------------------------------------ gravity

    def gravity_arm(self, frames: Frames) -> NDArray[np.float64]:
        """``g_a = w x z_a`` per joint (0 for prismatic joints), shape (N, n, 3)."""
        return cross(self.w, frames.z) * self.revolute[:, None]

    def gravity(self, frames: Frames) -> NDArray[np.float64]:
        """G(q) [N m or N], shape (N, n)."""
        return frames.lever @ self.w

    def gravity_jacobian(self, frames: Frames) -> NDArray[np.float64]:
        """dG/dq [N m/rad], shape (N, n, n): entry [s, i, j] = dG_i/dq_j (symmetric)."""
        upper = np.einsum("sak,sbk->sab", self.gravity_arm(frames), frames.lever) * self.ancestor
        return upper + np.swapaxes(upper, 1, 2) * ~np.eye(self.n, dtype=bool)

    def gravity_jacobian_derivative(self, frames: Frames) -> NDArray[np.float64]:
        """d(dG/dq)/dq, shape (N, n, n, n): entry [s, i, j, l] = d2 G_i / dq_j dq_l
        (symmetric in i, j, l)."""
        return self.potential_derivative(frames, 3)

    def potential_derivative(self, frames: Frames, order: int) -> NDArray[np.float64]:
        """The derivative of the potential V of ``order`` >= 2 (2: dG/dq), shape
        (N,) + (n,) * order, symmetric (see :meth:`potential_terms`)."""
        if order not in self._sorted:
            self._sorted[order] = sorted_index(self.ancestor, order)
        index, mask = self._sorted[order]
        return (self.potential_terms(frames, order)[:, index] * mask).reshape((-1,) + (self.n,) * order)

    def potential_terms(self, frames: Frames, order: int) -> NDArray[np.float64]:
        """``((g_a x z_b) x z_c ...) . u_last`` for every index tuple (a, b, ..., last) of
        ``order`` joints, flattened first-major, shape (N, n**order). For a tuple sorted
        root-first on one path it is the derivative of V by those joints (module
        docstring); the other entries are meaningless (see :func:`sorted_index`)."""
        zeta = frames.z * self.revolute[:, None]  # prismatic joints do not turn what follows
        chain = self.gravity_arm(frames)[:, :, None, :]  # (N, n, 1, 3) -> (N, n^k, 1, 3)
        for _ in range(order - 2):
            chain = cross(chain, zeta[:, None, :, :]).reshape(len(zeta), -1, 1, 3)
        return np.einsum("sak,sck->sac", chain[:, :, 0, :], frames.lever).reshape(len(zeta), -1)

    # ------------------------------------------------------------------ inertia

    def _spatial(self, frames: Frames) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """World twists S (N, n, 6), the momentum I_b S_b of each subtree moving with its
        own joint (N, n, 6), and the subtrees' rotational inertias about the world origin
        (N, n, 3, 3); kept in ``frames`` for the next call."""
        if not frames.spatial:
            frames.spatial.append(self._spatial_terms(frames))
        return frames.spatial[0]

    def _spatial_terms(self, frames: Frames) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        z, o = frames.z, frames.o
        rev = self.revolute[:, None]
        twist = np.concatenate([np.where(rev, cross(o, z), z), np.where(rev, z, 0.0)], axis=-1)
        rot = frames.rotation
        body = rot @ self.body_inertia @ np.swapaxes(rot, -1, -2)
        c = frames.com
        body += self.mass[:, None, None] * (
            (c * c).sum(-1)[..., None, None] * np.eye(3) - c[..., :, None] * c[..., None, :]
        )
        inertia = (self._subtree_sum @ body.reshape(len(z), self.n, 9)).reshape(len(z), self.n, 3, 3)
        momentum = self._apply(self.subtree_mass, frames.h, inertia, twist)
        return twist, momentum, inertia

    def _spatial_inertia(self, h: NDArray[np.float64], inertia: NDArray[np.float64]) -> NDArray[np.float64]:
        """The subtrees' spatial inertias about the world origin, (N, n, 6, 6), acting on
        twists (v, w): [[m 1, -[h]x], [[h]x, I]] (so that p = m v + w x h, L = h x v + I w)."""
        count, n = h.shape[:2]
        out = np.zeros((count, n, 6, 6))
        out[..., :3, :3] = self.subtree_mass[:, None, None] * np.eye(3)
        skew = np.zeros((count, n, 3, 3))
        skew[..., 0, 1], skew[..., 0, 2], skew[..., 1, 2] = -h[..., 2], h[..., 1], -h[..., 0]
        skew -= np.swapaxes(skew, -1, -2)
        out[..., :3, 3:] = -skew
        out[..., 3:, :3] = skew
        out[..., 3:, 3:] = inertia
        return out

    def _apply(self, mass, h, inertia, twist):
        """Spatial momentum (p, L) of a rigid subtree (mass, h, inertia about the origin)
        moving with ``twist`` = (v, w): p = m v + w x h, L = h x v + I w."""
        v, omega = twist[..., :3], twist[..., 3:]
        p = mass[..., None] * v + cross(omega, h)
        angular = cross(h, v) + (inertia @ omega[..., None])[..., 0]
        return np.concatenate([p, angular], axis=-1)

    def _symmetric(self, upper: NDArray[np.float64]) -> NDArray[np.float64]:
        upper = upper * self.ancestor
        return upper + np.swapaxes(upper, -1, -2) * self._off_diagonal

    def mass_matrix(self, frames: Frames) -> NDArray[np.float64]:
        """M(q) [kg m^2, kg m, kg], shape (N, n, n), symmetric."""
        twist, momentum, _ = self._spatial(frames)
        return self._symmetric(twist @ np.swapaxes(momentum, 1, 2))

    def mass_matrix_and_derivative(self, frames: Frames) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """M(q), shape (N, n, n), and dM/dq, shape (N, n, n, n): entry [s, k, a, b] = dM_ab/dq_k."""
        twist, momentum, _ = self._spatial(frames)
        M = self._symmetric(twist @ np.swapaxes(momentum, 1, 2))
        left, right = self.mass_derivative_factors(frames)
        half = np.swapaxes(left, 2, 3) @ right  # E of the module docstring
        return M, half + np.swapaxes(half, 2, 3)

    def mass_derivative_factors(self, frames: Frames) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """dM/dq as ``E[k, a, b] + E[k, b, a]`` with ``E[k, a, b] = sum_d L[k, d, a] R[k, d, b]``
        (the module docstring's masks folded in): L, R of shape (N, n, 6, n), L[k, :, a] =
        S_a where a < k (else 0) and R[k, :, b] = -(S_k x)^T F with F = I_k S_b where b < k,
        I_b S_b where k <= b (else 0); (S_k x S_a) . F = S_a . (S_k x)^T F. Linear in the
        a and b columns: a coupling projects them before the products
        (:class:`pdg_pin.kernels.coupled.CoupledBatch`)."""
        twist, momentum, inertia = self._spatial(frames)
        count, n = len(twist), self.n
        # P_k = -(S_k x)^T = [[w x, 0], [v x, w x]] for the twist S_k = (v, w)
        turn = np.zeros((count, n, 6, 6))
        wx, vx = skew(twist[..., 3:]), skew(twist[..., :3])
        turn[..., :3, :3] = wx
        turn[..., 3:, 3:] = wx
        turn[..., 3:, :3] = vx
        columns = np.swapaxes(twist, 1, 2)[:, None]  # (N, 1, 6, n)
        after = (turn @ self._spatial_inertia(frames.h, inertia)) @ columns  # P_k I_k S_b
        within = turn @ np.swapaxes(momentum, 1, 2)[:, None]  # P_k I_b S_b
        after *= self._before_mask
        within *= self._within_mask
        after += within  # the masks do not overlap
        return columns * self._before_mask, after

    def christoffel(self, frames: Frames) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """M(q), shape (N, n, n), and the Christoffel symbols, shape (N, n, n, n):
        ``c[s, i, j, k] = (dM_kj/dq_i + dM_ki/dq_j - dM_ij/dq_k) / 2`` (paper Section II)."""
        M, dM = self.mass_matrix_and_derivative(frames)
        return M, christoffel(dM)

    def mass_derivative_entries(
        self, frames: Frames, k: NDArray[np.intp], a: NDArray[np.intp], b: NDArray[np.intp]
    ) -> NDArray[np.float64]:
        """dM_ab/dq_k for the index arrays (k, a, b) of shape (E,) or (N, E), shape (N, E):
        O(E) after the kinematics."""
        return self._mass_derivative_terms(frames, k, a, b, gradient=False)[0]

    def mass_derivative_entries_gradient(
        self, frames: Frames, k: NDArray[np.intp], a: NDArray[np.intp], b: NDArray[np.intp]
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
        """dM_ab/dq_k for the index arrays (k, a, b), shape (N, E), and its gradient in q,
        shape (N, E, n), O(E n) after the kinematics. Joint l moves what follows it: a
        twist after l turns, dS_a/dq_l = S_l x S_a; a subtree inertia after l turns whole,
        d(I_b v)/dq_l = S_l x* (I_b v) - I_b (S_l x v); one strictly containing l changes
        by that of l's own subtree."""
        return self._mass_derivative_terms(frames, k, a, b, gradient=True)

    def _mass_derivative_terms(self, frames, k, a, b, *, gradient: bool):
        """dM_ab/dq_k = sum of terms coef (S_k x S_first) . I_J S_second over (first,
        second) in ((a, b), (b, a)) and J in (second: ``middle`` mask, k: ``after`` mask),
        all terms evaluated at once. The entries are index arrays of shape (E,) (the same
        at every configuration) or (N, E) (one set per configuration)."""
        twist, _, inertia = self._spatial(frames)
        count = len(twist)
        kk, first, second, joint, coef, gather = self._term_index(count, k, a, b)
        rows = np.arange(count)[:, None]
        mass, h = self.subtree_mass, frames.h
        Sk, S1, S2 = twist[rows, kk], twist[rows, first], twist[rows, second]
        mJ, hJ, IJ = mass[joint], h[rows, joint], inertia[rows, joint]
        sk_s1 = _motion_cross(Sk, S1)  # X = S_k x S_first, (N, T, 6)
        f = self._apply(mJ, hJ, IJ, S2)  # I_J S_second
        terms = coef * (sk_s1 * f).sum(-1)
        values = terms @ gather
        if not gradient:
            return values, None
        # d/dq_l of each term as S_l . (a vector per term) where l moves a twist or J's
        # subtree whole ((A x B) . f = -B . (A x* f)), and -X^T Q_l S_second where l is
        # strictly inside J's subtree, Q_l = (S_l x)^T I_l + I_l (S_l x)
        p = self._apply(mJ, hJ, IJ, sk_s1)  # I_J X
        bent = _force_cross(S2, p)
        vectors = np.stack(
            [
                _force_cross(Sk, _force_cross(S1, f)),
                -_force_cross(S1, _force_cross(Sk, f)),
                -_force_cross(sk_s1, f) - bent,
                bent,
            ]
        )  # (4, N, T, 6)
        turns = self.ancestor.T.astype(float)  # [x, l]: l at or before x
        masks = np.stack([turns[kk], turns[first], turns[joint], turns[second]])  # (4, N, T, n)
        term_gradients = ((vectors @ np.swapaxes(twist, 1, 2)) * masks).sum(0)  # (N, T, n)
        inside = self._strict[joint]  # [t, l]: l strictly after J
        if inside.any():
            spatial = self._spatial_inertia(h, inertia)  # (N, n, 6, 6)
            turn = _motion_matrix(twist)
            q = np.swapaxes(turn, 2, 3) @ spatial
            q += np.swapaxes(q, 2, 3)  # Q_l, symmetric: I_l symmetric
            pushed = (q.reshape(count, -1, 6) @ np.swapaxes(S2, 1, 2)).reshape(count, self.n, 6, -1)  # Q_l S2_t
            term_gradients -= np.einsum("sldt,std->stl", pushed, sk_s1) * inside
        term_gradients *= coef[..., None]
        return values, np.einsum("stl,te->sel", term_gradients, gather)

    def _term_index(self, count: int, k, a, b) -> tuple[NDArray[Any], ...]:
        """The terms of :meth:`_mass_derivative_terms` for ``count`` configurations: per
        term (N, T) its k, first, second, J and coefficient, and the 0/1 matrix (T, E)
        that sums them into the entries; kept for the next call with the same entries (a
        refinement asks for the same few, start by start, at every step)."""
        k, a, b = (np.broadcast_to(np.asarray(v, dtype=np.intp), (count, np.shape(v)[-1])) for v in (k, a, b))
        key = (k.shape, k.tobytes(), a.tobytes(), b.tobytes())
        if key not in self._terms:
            width = k.shape[1]
            entry = np.tile(np.arange(width), 4)
            kk = np.concatenate([k, k, k, k], axis=1)
            first = np.concatenate([a, b, a, b], axis=1)
            second = np.concatenate([b, a, b, a], axis=1)
            joint = np.concatenate([b, a, k, k], axis=1)  # whose subtree inertia
            coef = np.concatenate(
                [self._middle[k, a, b], self._middle[k, b, a], self._after[k, a, b], self._after[k, b, a]], axis=1
            )
            keep = (coef != 0).any(axis=0)
            gather = np.zeros((int(keep.sum()), width))
            gather[np.arange(len(gather)), entry[keep]] = 1.0
            if len(self._terms) >= _KEPT_INDICES:
                self._terms.clear()
            self._terms[key] = (kk[:, keep], first[:, keep], second[:, keep], joint[:, keep], coef[:, keep], gather)
        return self._terms[key]

    def gravity_entry_gradient(self, frames: Frames, i: int, j: int) -> NDArray[np.float64]:
        """d(dG_i/dq_j)/dq, shape (N, n): the third derivatives of V by (i, j, l) for every l."""
        count = len(frames.z)
        index = self.entry_index(np.full(count, i), np.full(count, j))
        return self.gravity_entry_derivatives(frames, index, hessian=False)[1]

    def entry_index(self, i: NDArray[np.intp], j: NDArray[np.intp]) -> EntryIndex:
        """The index tables of :meth:`gravity_entry_derivatives` for entries (i[s], j[s])."""
        tables = [self._entry_tables(int(a), int(b)) for a, b in zip(i, j)]
        i, j = np.asarray(i, dtype=np.intp), np.asarray(j, dtype=np.intp)
        upper = np.where(self.ancestor[i, j], i, j)  # the shallower of the two
        return EntryIndex(
            upper=upper,
            lower=np.where(self.ancestor[i, j], j, i),
            comparable=self.comparable[i, j].astype(float),
            third=tuple(np.stack([t[k] for t in tables]) for k in range(4)),
            fourth=tuple(np.stack([t[k] for t in tables]) for k in range(4, 9)),
        )

    def gravity_entry_derivatives(
        self, frames: Frames, index: EntryIndex, *, hessian: bool = True
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64] | None]:
        """One entry dG_i/dq_j per configuration (``index`` from :meth:`entry_index`): its
        value (N,), gradient (N, n) and Hessian (N, n, n) in q, from the third and fourth
        derivatives of V, O(n^2) per configuration. With (a, b, c, d) the joints sorted
        root-first: d3V = (w x z_a x z_b) . u_c and d4V = (w x z_a x z_b) . (z_c x u_d)."""
        count, n = len(frames.z), self.n
        # the joints' vectors of each configuration by flat index (``take``: a third of
        # the cost of two-array fancy indexing here, the same numbers)
        g = self.gravity_arm(frames).reshape(-1, 3)
        zeta = (frames.z * self.revolute[:, None]).reshape(-1, 3)
        u = frames.lever.reshape(-1, 3)
        offset = np.arange(count) * n

        def at(v, joints):
            return np.take(v, joints + (offset if joints.ndim == 1 else offset[:, None]), axis=0)

        value = (at(g, index.upper) * at(u, index.lower)).sum(-1) * index.comparable
        a, b, c, mask = index.third
        gradient = (cross(at(g, a), at(zeta, b)) * at(u, c)).sum(-1) * mask
        if not hessian:
            return value, gradient, None
        a, b, c, d, mask = index.fourth
        upper = (cross(at(g, a), at(zeta, b)) * cross(at(zeta, c), at(u, d))).sum(-1) * mask
        full = np.zeros((count, n, n))
        full[:, self._upper_pairs[0], self._upper_pairs[1]] = upper
        full[:, self._upper_pairs[1], self._upper_pairs[0]] = upper
        return value, gradient, full

    def _entry_tables(self, i: int, j: int) -> tuple[NDArray[Any], ...]:
        """For the entry (i, j): (i, j, l) sorted root-first for every l, then (i, j, l, m)
        for every l <= m, each with 1.0 where the joints lie on one path."""
        if (i, j) not in self._tables:
            n = self.n
            out: list[NDArray[Any]] = []
            for extra in (np.arange(n)[:, None], np.column_stack(self._upper_pairs)):
                ordered = np.sort(np.column_stack([np.full(len(extra), i), np.full(len(extra), j), extra]), axis=1)
                on_path = np.ones(len(ordered), dtype=bool)
                for k in range(ordered.shape[1] - 1):
                    on_path &= self.ancestor[ordered[:, k], ordered[:, k + 1]]
                out += [ordered[:, k] for k in range(ordered.shape[1])] + [on_path.astype(float)]
            self._tables[i, j] = tuple(out)
        return self._tables[i, j]

    def quadratic_form_gradient(self, frames: Frames, u: NDArray[np.float64]) -> NDArray[np.float64]:
        """d(u^T M(q) u)/dq for fixed vectors u, shape (N, n) -> (N, n), O(n) after the
        kinematics: with W_k = sum_{b before k} u_b S_b and P_k = sum_{b at or after k}
        u_b I_b S_b, it is -2 (S_k x W_k) . (P_k + I_k W_k) (the masks of dM summed)."""
        twist, momentum, inertia = self._spatial(frames)
        u = np.asarray(u, dtype=float).reshape(len(twist), self.n)
        strict = (self.ancestor & self._off_diagonal).astype(float)  # [b, k]: b strict ancestor of k
        weighted = u[:, :, None] * twist  # u_b S_b
        before = np.einsum("bk,sbd->skd", strict, weighted)  # W_k
        after = np.einsum("kb,sbd->skd", self.ancestor.astype(float), u[:, :, None] * momentum)  # P_k
        pushed = self._apply(self.subtree_mass, frames.h, inertia, before)  # I_k W_k
        return -2.0 * (_motion_cross(twist, before) * (after + pushed)).sum(-1)


#: Index tables of dM entries kept between calls (:meth:`TreeBatch._term_index`) at most.
_KEPT_INDICES = 256


def _motion_matrix(twist: NDArray[np.float64]) -> NDArray[np.float64]:
    """The matrices of ``S x`` (motion cross product) of twists S = (v, w) (..., 6):
    [[w x, v x], [0, w x]], shape (..., 6, 6)."""
    out = np.zeros((*twist.shape[:-1], 6, 6))
    wx = skew(twist[..., 3:])
    out[..., :3, :3] = wx
    out[..., 3:, 3:] = wx
    out[..., :3, 3:] = skew(twist[..., :3])
    return out


def _force_cross(s: NDArray[np.float64], f: NDArray[np.float64]) -> NDArray[np.float64]:
    """Force cross product (v, w) x* (f, n) = (w x f, w x n + v x f), last axis 6."""
    v, w, force, moment = s[..., :3], s[..., 3:], f[..., :3], f[..., 3:]
    return np.concatenate([cross(w, force), cross(w, moment) + cross(v, force)], axis=-1)


def _motion_cross(s: NDArray[np.float64], m: NDArray[np.float64]) -> NDArray[np.float64]:
    """Motion cross product (v1, w1) x (v2, w2) = (w1 x v2 + v1 x w2, w1 x w2), last axis 6."""
    v1, w1, v2, w2 = s[..., :3], s[..., 3:], m[..., :3], m[..., 3:]
    return np.concatenate([cross(w1, v2) + cross(v1, w2), cross(w1, w2)], axis=-1)


def christoffel(dM: NDArray[np.float64]) -> NDArray[np.float64]:
    """Christoffel symbols of the first kind from dM/dq ([s, k, a, b] = dM_ab/dq_k,
    symmetric in a, b): ``c[s, i, j, k] = (dM_kj/dq_i + dM_ki/dq_j - dM_ij/dq_k) / 2``."""
    c = dM + np.swapaxes(dM, 1, 2)  # in place after: the same sums, fewer large temporaries
    c -= np.transpose(dM, (0, 2, 3, 1))
    c *= 0.5
    return c


def sorted_index(ancestor: NDArray[np.bool_], order: int) -> tuple[NDArray[np.intp], NDArray[np.float64]]:
    """For every index tuple (i, j, l) of ``order`` joints: the flat index of the same
    joints sorted root-first, and 1.0 where they lie on one root-to-leaf path (0 else).
    Joint indices are a topological order (a parent before its children)."""
    n = len(ancestor)
    grids = np.meshgrid(*([np.arange(n)] * order), indexing="ij")
    stacked = np.stack([g.reshape(-1) for g in grids], axis=1)
    ordered = np.sort(stacked, axis=1)
    flat = np.zeros(len(ordered), dtype=np.intp)
    for column in range(order):
        flat = flat * n + ordered[:, column]
    on_path = np.ones(len(ordered), dtype=bool)
    for first in range(order - 1):
        on_path &= ancestor[ordered[:, first], ordered[:, first + 1]]
    return flat, on_path.astype(float)
