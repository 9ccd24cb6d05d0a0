"""A simulated closed-loop run: :class:`Trajectory`."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._frozen import ReadOnlyArrays, readonly
from ..exceptions import InputError
from ..spatial import wrap_angle
from ..validation import MAX_COORDINATE, real_array

#: Trajectory's pickled state says so instead of storing an array twice.
_SAME_AS = "same array as "


class _ComputedOnRead:
    """A dataclass field that may be given as a zero-argument callable: the callable is
    called on the first read and its result kept in place of it (the instance stays
    frozen to its users: assigning the attribute still raises).

    Until then ``vars(instance)`` holds the callable. Threads reading it at once may
    each compute it (equal values). ``required=True``: the field has no default.
    """

    def __init__(self, *, required: bool) -> None:
        self._required = required

    def __set_name__(self, owner: type, name: str) -> None:
        self._name = name

    def __get__(self, obj: Any, objtype: type | None = None) -> Any:
        if obj is None:  # the class attribute: the dataclass default, if any
            if self._required:
                raise AttributeError(self._name)
            return None
        value = obj.__dict__[self._name]
        if callable(value):
            value = readonly(value())
            obj.__dict__[self._name] = value
        return value

    def __set__(self, obj: Any, value: Any) -> None:  # reached only from the dataclass __init__
        obj.__dict__[self._name] = readonly(value)


def _same_memory(a: NDArray[Any], b: NDArray[Any]) -> bool:
    """True when ``a`` and ``b`` view the very same elements (same start, shape, strides)."""
    return (
        a.shape == b.shape
        and a.strides == b.strides
        and a.__array_interface__["data"][0] == b.__array_interface__["data"][0]
    )


@dataclass(frozen=True, eq=False)
class Trajectory(ReadOnlyArrays):
    """A simulated closed-loop run, sampled every ``dt`` from t = 0 to ``duration``.

    Attributes:
        t: sample times [s], shape (N,), N = steps + 1.
        q: Pinocchio configurations of the tree, shape (N, nq).
        qdot: tree joint velocities [rad/s or m/s], shape (N, nv).
        tau: applied torque [N m or N] on the n tuned joints, shape (N, n): the PD+G law
            including the controller's gravity compensation, evaluated at each recorded
            state, i.e. what a controller sampling every dt outputs (clamped at the
            effort limits when ``saturated``; held from the last control instant with a
            ``control_period``). (The semi-implicit
            step takes the damping at qdot_{k+1}; the O(dt) difference is inside the
            accuracy measured against DOP853.) The simulators compute it on the first
            read (one gravity evaluation per sample, 20-45 % of a batch's time), so a
            sweep that reads only states does not pay for it; the constructor takes an
            array or a zero-argument callable returning one.
        x: tuned joint coordinates [rad or m], shape (N, n) (``q`` itself for an open
            chain without continuous joints).
        qd: the set point, tuned coordinates, shape (n,).
        q0: the initial tuned coordinates, shape (n,).
        continuous: per tuned joint, True for a continuous joint (errors wrap).
        joint_names: the n tuned joints.
        robot: name of the robot.
        dt: time step [s].
        scheme: integration scheme.
        xdot: tuned joint velocities, shape (N, n); defaults to ``qdot`` (an open chain).
        closure_error: a closed chain's loop-closure violation at each sample [m], shape
            (N,), computed on first read; None for an open chain.
        effort_limit: the actuators' limits the run is measured against [N m or N],
            shape (n,), inf where unlimited; None when not known (a hand-made run).
        saturated: whether the applied torque was clamped at ``effort_limit``.
        ramp: the duration of the set point's minimum-jerk ramp to ``qd`` [s], or None
            for a step.
        control_period: the period of a sampled controller (zero-order hold) [s], or None
            for a continuous-time one; ``tau`` is then the held torque.
    """

    t: NDArray[np.float64]
    q: NDArray[np.float64]
    qdot: NDArray[np.float64]
    tau: NDArray[np.float64]
    x: NDArray[np.float64]
    qd: NDArray[np.float64]
    q0: NDArray[np.float64]
    continuous: NDArray[np.bool_]
    joint_names: tuple[str, ...]
    robot: str
    dt: float
    scheme: str
    xdot: NDArray[np.float64] | None = None
    closure_error: NDArray[np.float64] | None = None
    effort_limit: NDArray[np.float64] | None = None
    saturated: bool = False
    ramp: float | None = None
    control_period: float | None = None

    def __post_init__(self) -> None:
        if self.xdot is None:
            object.__setattr__(self, "xdot", self.qdot)
        super().__post_init__()

    def __getstate__(self) -> dict[str, Any]:
        """Pickled (and deep-copied) with the lazy fields computed, and ``x``/``xdot``
        stored once when they are ``q``'s/``qdot``'s array."""
        state = {**self.__dict__, "tau": self.tau, "closure_error": self.closure_error}
        for name, base in (("x", "q"), ("xdot", "qdot")):
            if _same_memory(state[name], state[base]):
                state[name] = _SAME_AS + base
        return state

    def __setstate__(self, state: dict[str, Any]) -> None:
        state = dict(state)
        for name in ("x", "xdot"):
            value = state.get(name)
            if isinstance(value, str) and value.startswith(_SAME_AS):
                state[name] = state[value.removeprefix(_SAME_AS)]
        super().__setstate__(state)

    @property
    def steps(self) -> int:
        """Number of integration steps (N - 1)."""
        return int(self.t.size - 1)

    @property
    def duration(self) -> float:
        """Simulated time [s]."""
        return float(self.t[-1])

    def error(self, qd: Sequence[float] | NDArray[np.float64] | None = None) -> NDArray[np.float64]:
        """Position error qd - x(t) [rad or m], shape (N, n), wrapped on continuous joints.

        Raises:
            InputError: ``qd`` is not n finite numbers.
        """
        target = self.qd if qd is None else set_point(qd, self.joint_names)
        e = target - self.x
        wrapped = wrap_angle(e)
        return np.where(self.continuous, wrapped, e)


# Fields that may be given as a zero-argument callable, computed on first read: installed
# after the dataclass is made, so that its __init__ stores through them.
for _name, _required in (("tau", True), ("closure_error", False)):
    _field = _ComputedOnRead(required=_required)
    _field.__set_name__(Trajectory, _name)
    setattr(Trajectory, _name, _field)


def set_point(qd: Any, joint_names: Sequence[str]) -> NDArray[np.float64]:
    """A set point given for an existing run: one finite number per joint of the run."""
    target = real_array(qd, "qd")
    if target.shape != (len(joint_names),):
        raise InputError(
            f"{{parameter}} has shape {target.shape} but the run has {len(joint_names)} joint(s) "
            f"({', '.join(joint_names)}); give one value per joint",
            parameter="qd",
            expected=len(joint_names),
            got=target.shape,
        )
    if not np.all(np.isfinite(target)):
        raise InputError(f"{{parameter}} contains NaN or inf ({target.tolist()}); give finite numbers", parameter="qd")
    if np.any(np.abs(target) > MAX_COORDINATE):
        raise InputError(
            f"{{parameter}} is absurdly large (|x| > {MAX_COORDINATE:g} rad or m); give angles in rad "
            "and positions in m",
            parameter="qd",
        )
    return target
