"""What every export format shares: the checked request (:class:`ExportJob`), number
formatting at full precision, the provenance header and the URDF's SHA-256."""

from __future__ import annotations

import hashlib
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .._frozen import ReadOnlyArrays
from .._version import __version__
from ..bounds.compute import DynamicsBounds
from ..drives.actuators import effort_limits
from ..exceptions import ModelError
from ..model.robot import Robot
from ..tuning.gains import Gains
from ..validation import shown

#: The control period [s] written when none is given: pdg_pin's own simulation step
#: (``pdg_pin.simulation.driver.DEFAULT_DT``, 1 kHz, a usual joint-control rate).
DEFAULT_CONTROL_PERIOD = 1e-3
#: Shortest controller period accepted [s]: a 1 MHz loop, beyond any joint controller (and
#: ros2_control's integer update_rate of 1/period stays a sane number).
MIN_CONTROL_PERIOD = 1e-6


@dataclass(frozen=True, eq=False)
class ExportJob(ReadOnlyArrays):
    """One export request, checked: what every format writer reads.

    Attributes:
        robot: the :class:`pdg_pin.model.robot.Robot` the gains were tuned for.
        gains: the :class:`pdg_pin.tuning.gains.Gains`.
        kp, kd: the gains per actuated joint, shape (n,) [N m/rad, N m s/rad or N/m, N s/m].
        qd: the target, joint coordinates of the actuated joints, shape (n,) [rad or m].
        q0: a start, shape (n,), or None.
        control_period: the controller's period [s] (``DEFAULT_CONTROL_PERIOD`` when
            none was given; ``control_period_given`` tells which).
        control_period_given: whether the caller gave the period.
        ros2_controller: the ros2_control controller to configure.
        effort_limit: the effort limit of each actuated joint [N m or N], shape (n,): the
            URDF's ``<limit effort>`` or the one given (``effort_limit_given`` tells
            which); inf where there is none.
        effort_limit_given: whether the caller gave the limits.
        bounds: the :class:`pdg_pin.bounds.compute.DynamicsBounds` the gains came from, or None.
        options: the tuning options, as given (for the provenance).
        directory: the folder the file is written in (absolute), or None (text only):
            where the files it names (MJCF meshes) are found from.
    """

    robot: Robot
    gains: Gains
    kp: NDArray[np.float64]
    kd: NDArray[np.float64]
    qd: NDArray[np.float64]
    q0: NDArray[np.float64] | None
    control_period: float
    control_period_given: bool
    ros2_controller: str
    effort_limit: NDArray[np.float64]
    effort_limit_given: bool = False
    bounds: DynamicsBounds | None = None
    options: Mapping[str, Any] = field(default_factory=dict)
    directory: Path | None = None

    @property
    def joints(self) -> tuple[str, ...]:
        """The actuated (tuned) joints, in model order."""
        return tuple(self.robot.actuated_joints)

    @property
    def effort_source(self) -> str:
        """Where the effort limits come from, for the files' comments."""
        return "given at export, in place of the URDF's" if self.effort_limit_given else "the URDF's <limit effort>"


#: Pinocchio stores "no limit" as the largest double; anything above this [N m] is none.
_HUGE = 1e300


def actuator_limits(robot: Robot, effort_limit: Any = None) -> NDArray[np.float64]:
    """The effort limit of each actuated joint [N m or N], shape (n,), inf where there is
    none: :func:`pdg_pin.drives.actuators.effort_limits` (None: the URDF's; 0: none), with
    Pinocchio's "no limit" (the largest double) read as none.

    Raises:
        InputError: ``effort_limit`` is not one number >= 0 per tuned joint.
    """
    limits = effort_limits(robot, effort_limit)  # per tuned joint: the actuated ones, in their order
    return np.where(limits < _HUGE, limits, np.inf)


def refuse_closed_chain(robot: Robot, fmt: str) -> None:
    """The formats that rebuild the mechanism from its tree cannot carry loop closures.

    Raises:
        ModelError: ``robot`` is a closed chain.
    """
    if robot.is_closed_chain:
        raise ModelError(
            f"{shown(robot.name)} is a closed chain; the {fmt} export writes open chains only (the loop closures "
            "would be lost): export its gains as json or ros2_control"
        )


def number(value: float) -> str:
    """A float at full precision: the shortest text that reads back to the same double."""
    return repr(float(value))


def numbers(values: Any) -> str:
    """Space-separated :func:`number` of each value (MJCF vectors)."""
    return " ".join(number(v) for v in np.ravel(values))


def urdf_sha256(robot: Robot) -> str:
    """SHA-256 (hex) of the URDF the robot was loaded from: the file's bytes, or the
    text's UTF-8 encoding when the robot came from text."""
    path = robot.urdf.path
    data = path.read_bytes() if path is not None and path.is_file() else robot.urdf.text.encode("utf-8")
    return hashlib.sha256(data).hexdigest()


#: Characters that would end or break a one-line comment in some format: the C0 and C1
#: controls (YAML 1.1 reads NEL, U+0085, as a line break) and the Unicode line and
#: paragraph separators.
_UNSAFE = re.compile(r"[\x00-\x1f\x7f-\x9f\u2028\u2029]")


def one_line(text: object) -> str:
    """``text`` with control characters (line breaks) replaced by spaces, for comments
    holding names from a URDF."""
    return _UNSAFE.sub(" ", str(text))


def docstring_text(text: object) -> str:
    """``text`` (names from a URDF) on one line, written to read back as itself inside a
    generated Python script's triple-quoted docstring: backslashes and double quotes
    escaped (a name like ``r\\x\"\"\"q`` neither ends the docstring nor makes a bad escape)."""
    return one_line(text).replace("\\", "\\\\").replace('"', '\\"')


def describe_gains(job: ExportJob) -> str:
    """One line: the rule the gains come from (``Method 4 (eq. (41), alpha = 1.2)``)."""
    gains = job.gains
    if gains.method is None:
        return "gains given by hand"
    alpha = f", alpha = {gains.alpha:g}" if gains.alpha is not None else ""
    return f"Method {gains.method} ({gains.equation}{alpha})"


def header(job: ExportJob) -> list[str]:
    """The provenance lines every text format starts with (without comment markers)."""

    robot = job.robot
    locked = ", ".join(f"{name} = {value:g}" for name, value in robot.locked.items()) or "none"
    lines = [
        f"Written by pdg_pin {__version__} for {one_line(robot.name)}: {describe_gains(job)}.",
        f"URDF SHA-256 {urdf_sha256(robot)}; locked joints: {one_line(locked)}.",
        "Gains tuned for PD + gravity compensation: tau = Kp (q_d - q) - Kd qdot + G(q).",
    ]
    if job.gains.floored:
        lines.append(f"Joints with the bandwidth floor: {one_line(', '.join(job.gains.floored))}.")
    return lines


def update_rate(job: ExportJob) -> int:
    """The controller's rate [Hz] from the control period (rounded to a whole number)."""
    return max(1, round(1.0 / job.control_period))


def finite_or_none(value: float) -> float | None:
    """``value``, or None where it is not finite (JSON has no inf)."""
    return float(value) if math.isfinite(value) else None


def joint_ends(robot: Robot) -> dict[str, tuple[str, str]]:
    """Joint name -> (parent link, child link) of the robot's URDF (every joint has both:
    the intake checked it)."""
    ends = {}
    for joint in robot.urdf.root.findall("joint"):
        parent, child = joint.find("parent"), joint.find("child")
        assert parent is not None and child is not None  # the intake refuses a joint without them
        ends[str(joint.get("name"))] = (str(parent.get("link")), str(child.get("link")))
    return ends


def root_link(robot: Robot) -> str:
    """The URDF's root link (the one no joint has as child)."""
    children = {child for _, child in joint_ends(robot).values()}
    links = [str(link.get("name")) for link in robot.urdf.root.findall("link")]
    return next((link for link in links if link not in children), "")
