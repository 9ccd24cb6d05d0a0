"""Take tuned gains elsewhere: :func:`export` writes them for another engine or stack.

========================  ==============================================  ========
format                    what is written                                 suffix
========================  ==============================================  ========
``mjcf``                  the robot as MJCF, PD + G actuators             ``.xml``
``ros2_control``          controller parameters (YAML)                    ``.yaml``
``drake``                 a Python script: MultibodyPlant + PD + G        ``.py``
``isaaclab``              a Python snippet of ImplicitActuatorCfg         ``.py``
``json``                  gains, bounds, conditions, provenance           ``.json``
========================  ==============================================  ========

:func:`export` (also ``pdg_pin.export``) writes a file atomically; :func:`export_text`
returns the text. :func:`read_gains` reads a ``json`` export (or what ``pdg tune --json``
prints) back into :class:`pdg_pin.tuning.gains.Gains`. One module per format.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..bounds.compute import DynamicsBounds
from ..exceptions import InputError
from ..model.robot import Robot, robot_argument
from ..outputs.writing import atomic_write
from ..tuning.gains import Gains, gain_vectors
from ..validation import default_coordinates, joint_target, positive_number, shown
from . import drake, gains_json, isaaclab, mjcf, ros2_control
from ._common import DEFAULT_CONTROL_PERIOD, MIN_CONTROL_PERIOD, ExportJob, actuator_limits
from .gains_json import GAINS_FORMAT, read_gains, recorded_control_period

#: format name -> (writer, accepted file suffixes).
FORMATS: dict[str, tuple[Callable[[ExportJob], str], tuple[str, ...]]] = {
    "mjcf": (mjcf.write, (".xml", ".mjcf")),
    "ros2_control": (ros2_control.write, (".yaml", ".yml")),
    "drake": (drake.write, (".py",)),
    "isaaclab": (isaaclab.write, (".py",)),
    "json": (gains_json.write, (".json",)),
}

#: The end of the warning about a default target outside the joint limits.
_DEFAULT_TARGET_ADVICE = (
    "the file's target cannot be reached (MuJoCo and Drake hold the joint at its stop) and the "
    "gains' guarantees do not cover it: give a target inside the limits"
)

__all__ = [
    "DEFAULT_CONTROL_PERIOD",
    "FORMATS",
    "GAINS_FORMAT",
    "ExportJob",
    "export",
    "export_text",
    "read_gains",
    "recorded_control_period",
]


def export_text(
    robot: Robot,
    gains: Gains,
    fmt: str,
    *,
    qd: Sequence[float] | NDArray[np.float64] | None = None,
    q0: Sequence[float] | NDArray[np.float64] | None = None,
    control_period: float | None = None,
    ros2_controller: str = ros2_control.DEFAULT_CONTROLLER,
    effort_limit: Sequence[float] | NDArray[np.float64] | None = None,
    bounds: DynamicsBounds | None = None,
    options: Mapping[str, Any] | None = None,
) -> str:
    """The text :func:`export` writes (arguments as there)."""
    return _writer(fmt)(
        _job(
            robot,
            gains,
            fmt,
            qd=qd,
            q0=q0,
            control_period=control_period,
            ros2_controller=ros2_controller,
            effort_limit=effort_limit,
            bounds=bounds,
            options=options,
        )
    )


def export(
    robot: Robot,
    gains: Gains,
    fmt: str,
    path: str | os.PathLike[str],
    *,
    qd: Sequence[float] | NDArray[np.float64] | None = None,
    q0: Sequence[float] | NDArray[np.float64] | None = None,
    control_period: float | None = None,
    ros2_controller: str = ros2_control.DEFAULT_CONTROLLER,
    effort_limit: Sequence[float] | NDArray[np.float64] | None = None,
    bounds: DynamicsBounds | None = None,
    options: Mapping[str, Any] | None = None,
) -> Path:
    """Write ``gains`` of ``robot`` in format ``fmt`` to ``path`` (atomically: the file
    appears whole or not at all).

    Args:
        robot: the :class:`pdg_pin.model.robot.Robot` the gains were tuned for.
        gains: its :class:`pdg_pin.tuning.gains.Gains`.
        fmt: ``mjcf``, ``ros2_control``, ``drake``, ``isaaclab`` or ``json``.
        path: the file; its suffix must suit the format (see the module docstring).
        qd: the target, joint coordinates of the actuated joints [rad or m], shape (n,);
            zeros by default. MJCF: the keyframes' ``ctrl``; Drake: the desired state;
            ros2_control: where G(q_d) is given in a comment; Isaac Lab: the joint targets.
        q0: a start, shape (n,) (MJCF: a keyframe ``start``; Drake: the initial state).
        control_period: the controller's period [s]: MJCF's time step, ros2_control's
            ``update_rate``, Drake's and Isaac Lab's step; ``DEFAULT_CONTROL_PERIOD``
            (1 ms) when None.
        ros2_controller: ``joint_trajectory_controller`` (default) or
            ``gravity_compensation_pd_controller`` (ros2_control only).
        effort_limit: the actuator limit per tuned joint [N m or N], shape (n,), as
            :func:`pdg_pin.drives.actuators.effort_limits` takes it (None: the URDF's
            ``<limit effort>``; 0: none): MJCF's ``actuatorfrcrange``, Drake's actuator
            limits, Isaac Lab's ``effort_limit``, the json ``effort_limit``.
        bounds: the :class:`pdg_pin.bounds.compute.DynamicsBounds` the gains came from (json).
        options: the tuning options used, for the provenance (json).

    Returns:
        the path written.

    Raises:
        InputError: a robot that is not a Robot, a path that is not a file name, an
            unknown format or controller, a suffix that does not suit the
            format, gains of other joints, a target of the wrong length, a period <= 0,
            effort limits not one number >= 0 per joint.
        ModelError: a closed chain in a format that rebuilds the mechanism (mjcf,
            drake, isaaclab).
    """
    robot_argument(robot)
    _writer(fmt)
    if isinstance(path, bytes) or not isinstance(path, (str, os.PathLike)):
        raise InputError(
            f"{{parameter}} must be a file name (str or os.PathLike), got {type(path).__name__}",
            parameter="path",
            got=type(path).__name__,
        )
    writer, suffixes = FORMATS[fmt]
    target = Path(path)
    if writer is not None and target.suffix.lower() not in suffixes:
        raise InputError(
            f"{{parameter}} '{target}' must end in {', '.join(suffixes)} for the {fmt} format, got "
            f"{target.suffix or 'no suffix'}; rename it",
            parameter="path",
            expected=suffixes,
            got=target.suffix,
        )
    job = _job(
        robot,
        gains,
        fmt,
        qd=qd,
        q0=q0,
        control_period=control_period,
        ros2_controller=ros2_controller,
        effort_limit=effort_limit,
        bounds=bounds,
        options=options,
        directory=Path(os.path.abspath(target)).parent,
    )
    return atomic_write(target, writer(job))


def _writer(fmt: str) -> Callable[[ExportJob], str]:
    if not isinstance(fmt, str):
        raise InputError(
            f"{{parameter}} must be a format name ({', '.join(FORMATS)}), got {type(fmt).__name__}",
            parameter="fmt",
            expected=tuple(FORMATS),
            got=type(fmt).__name__,
        )
    if fmt not in FORMATS:
        raise InputError(
            f"unknown export format '{shown(fmt)}'; choose one of {', '.join(FORMATS)}",
            parameter="fmt",
            expected=tuple(FORMATS),
            got=shown(fmt),
        )
    return FORMATS[fmt][0]


def _job(
    robot: Robot,
    gains: Gains,
    fmt: str,
    *,
    qd: Any,
    q0: Any,
    control_period: float | None,
    ros2_controller: str,
    effort_limit: Any,
    bounds: DynamicsBounds | None,
    options: Mapping[str, Any] | None,
    directory: Path | None = None,
) -> ExportJob:
    """The request checked: gains for the robot's joints, target and start, period, controller,
    effort limits."""
    robot_argument(robot)
    _writer(fmt)
    kp, kd = gain_vectors(robot, gains)
    if qd is None:
        x_d = default_coordinates(robot, "qd", meaning="target", given="none given", advice=_DEFAULT_TARGET_ADVICE)
    else:
        x_d = joint_target(robot, qd, "qd")
    x_0 = None if q0 is None else joint_target(robot, q0, "q0")
    period = DEFAULT_CONTROL_PERIOD if control_period is None else positive_number(control_period, "control_period")
    if period < MIN_CONTROL_PERIOD:
        raise InputError(
            f"{{parameter}} {period:g} s is below {MIN_CONTROL_PERIOD:g} s (a {1 / MIN_CONTROL_PERIOD:g} Hz "
            "loop, faster than any joint controller); give the controller's period in seconds",
            parameter="control_period",
            got=period,
            expected=MIN_CONTROL_PERIOD,
        )
    if not isinstance(ros2_controller, str) or ros2_controller not in ros2_control.CONTROLLERS:
        raise InputError(
            f"unknown ros2_control controller '{shown(ros2_controller)}'; choose one of {', '.join(ros2_control.CONTROLLERS)}",
            parameter="ros2_controller",
            expected=tuple(ros2_control.CONTROLLERS),
            got=ros2_controller,
        )
    limits = actuator_limits(robot, effort_limit)
    return ExportJob(
        robot=robot,
        gains=gains,
        kp=kp,
        kd=kd,
        qd=x_d,
        q0=x_0,
        control_period=period,
        control_period_given=control_period is not None,
        ros2_controller=ros2_controller,
        effort_limit=limits,
        effort_limit_given=effort_limit is not None,
        bounds=bounds,
        options=dict(options or {}),
        directory=directory,
    )
