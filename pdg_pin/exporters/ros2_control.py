"""ros2_control controller parameters (YAML) for the tuned gains.

Two controllers:

- ``joint_trajectory_controller`` (default, in every ros2_controllers release): the
  merged JointTrajectoryController with an ``effort`` command interface, whose PID per
  joint (``gains: <joint>: {p, d, i: 0.0, ff_velocity_scale: 0.0}``) is the PD part.
  Gravity compensation is not in it: each trajectory point's ``effort`` is a
  feed-forward, and that is where G(q_d) goes (the file lists G(q_d) at the exported
  target). PD + G(q_d) is the paper's controller with gravity taken at the set point;
  its stability needs kp_i > k_gi too, which Methods 3 and 4 give.
- ``gravity_compensation_pd_controller``: a PD + G(q) controller (``joints``,
  ``p_gains``, ``d_gains``, ``compensate_gravity: true``, ``dynamics_solver.*``)
  proposed to ros2_controllers (pull request #1956) and not yet in a release; its
  dynamics solver takes the chain from ``root`` to ``tip`` links of the URDF.

Both files hold the ``controller_manager`` block with ``update_rate`` [Hz] from the
control period. Numbers are written at full precision, always with a decimal point
(ROS 2 reads ``100`` as an integer parameter and refuses it for a double).
"""

from __future__ import annotations

import math
import re
import warnings
from typing import Any

import numpy as np

from ..exceptions import PdgWarning
from ..validation import shown
from ._common import ExportJob, header, joint_ends, one_line, root_link, update_rate

DEFAULT_CONTROLLER = "joint_trajectory_controller"
PD_G_CONTROLLER = "gravity_compensation_pd_controller"
CONTROLLERS = (DEFAULT_CONTROLLER, PD_G_CONTROLLER)
#: Controller plugin types, as ros2_controllers (and pull request #1956) name them.
_TYPES = {
    DEFAULT_CONTROLLER: "joint_trajectory_controller/JointTrajectoryController",
    PD_G_CONTROLLER: "gravity_compensation_pd_controller/GravityCompensationPDController",
}
#: The KDL inverse-dynamics plugin that pull request #1956's controller loads.
DYNAMICS_SOLVER_PLUGIN = "kdl_inverse_dynamics_solver/InverseDynamicsSolverKDL"
#: A YAML plain scalar that needs no quotes (and reads back as the same string).
_PLAIN = re.compile(r"[A-Za-z_][A-Za-z0-9_./-]*\Z")
_YAML_WORDS = {"y", "n", "yes", "no", "on", "off", "true", "false", "null", "none"}


def write(job: ExportJob) -> str:
    """The YAML text of ``job`` (see the module docstring).

    The YAML carries no effort limits (ros2_control's hardware interface takes them from
    the URDF's ``<ros2_control>`` and ``<limit>``): given ones are left out with a warning.
    """
    if job.effort_limit_given:
        warnings.warn(
            PdgWarning(
                "the ros2_control parameters carry no effort limits (the hardware interface reads them from the "
                "URDF); the effort_limit given is not in the file: set it in the URDF's <limit effort>"
            ),
            stacklevel=3,
        )
    lines = [f"# {line}" for line in header(job)]
    name = job.ros2_controller
    rate = update_rate(job)
    period = "" if job.control_period_given else " (the default 1 ms: give the control period to change it)"
    lines += [
        "",
        "controller_manager:",
        "  ros__parameters:",
        f"    update_rate: {rate}  # [Hz], control period {job.control_period:g} s{period}",
        "",
        "    joint_state_broadcaster:",
        "      type: joint_state_broadcaster/JointStateBroadcaster",
        "",
        f"    {name}:",
        f"      type: {_TYPES[name]}",
        "",
    ]
    lines += _trajectory_controller(job) if name == DEFAULT_CONTROLLER else _pd_g_controller(job)
    return "\n".join(lines) + "\n"


def _trajectory_controller(job: ExportJob) -> list[str]:
    gravity = _gravity_at_target(job)
    lines = [
        "# PD gains of the merged joint_trajectory_controller (effort command interface): per joint",
        "# u = p e + d (v_d - v), i and ff_velocity_scale 0 (no integral, no velocity feed-forward).",
        "# Gravity compensation is not part of it: put G(q_d) in the 'effort' field of each trajectory",
        "# point (its feed-forward). G(q_d) at the exported target q_d, per joint [N m or N]:",
    ]
    lines += [f"#   {one_line(joint)}: {_float(value)}" for joint, value in zip(job.joints, gravity)]
    lines += [
        f"{DEFAULT_CONTROLLER}:",
        "  ros__parameters:",
        "    joints:",
        *[f"      - {_string(joint)}" for joint in job.joints],
        "    command_interfaces:",
        "      - effort",
        "    state_interfaces:",
        "      - position",
        "      - velocity",
        "    gains:",
        *[
            f"      {_string(joint)}: {{p: {_float(kp)}, d: {_float(kd)}, i: 0.0, ff_velocity_scale: 0.0}}"
            for joint, kp, kd in zip(job.joints, job.kp, job.kd)
        ],
    ]
    return lines


def _pd_g_controller(job: ExportJob) -> list[str]:
    root, tip = _chain_ends(job)
    return [
        "# gravity_compensation_pd_controller: a PD + G(q) controller proposed to ros2_controllers",
        "# (pull request #1956); it is not yet in a ros2_controllers release: build it from that",
        "# pull request, and check these parameter names against the version you build.",
        f"{PD_G_CONTROLLER}:",
        "  ros__parameters:",
        "    joints:",
        *[f"      - {_string(joint)}" for joint in job.joints],
        f"    p_gains: [{', '.join(_float(v) for v in job.kp)}]",
        f"    d_gains: [{', '.join(_float(v) for v in job.kd)}]",
        "    compensate_gravity: true",
        "    dynamics_solver:",
        f"      dynamics_solver_plugin: {DYNAMICS_SOLVER_PLUGIN}",
        f"      root: {_string(root)}",
        f"      tip: {_string(tip)}",
    ]


def _gravity_at_target(job: ExportJob) -> np.ndarray:
    """G(q_d) per actuated joint [N m or N] from the tuned model (a closed chain's
    reduced G_a = S^T G on its actuated joints)."""
    return np.asarray(job.robot.dynamics().gravity(job.qd), dtype=float)


def _chain_ends(job: ExportJob) -> tuple[str, str]:
    """The URDF root link and the tip link of the chain through the tuned joints: the
    link of the deepest tuned joint. Warned when the tuned joints are not one chain (a
    KDL chain from root to tip cannot hold two branches, e.g. two fingers)."""
    ends = joint_ends(job.robot)
    parent_of = {child: (joint, parent) for joint, (parent, child) in ends.items()}
    child_of = {joint: child for joint, (_, child) in ends.items()}
    root = root_link(job.robot)

    def path(link: str) -> list[str]:
        joints = []
        while link in parent_of:
            joint, link = parent_of[link]
            joints.append(joint)
        return joints

    tuned = list(job.joints)
    tip = max((child_of[j] for j in tuned), key=lambda link: len(path(link)))
    missing = [j for j in tuned if j not in path(tip)]
    if missing:
        warnings.warn(
            PdgWarning(
                f"the tuned joints of {shown(job.robot.name)} are not one chain: {', '.join(missing)} are not on the chain "
                f"from '{root}' to '{tip}' that the dynamics solver uses; lock them, or configure one controller per chain"
            ),
            stacklevel=4,
        )
    return root, tip


def _float(value: Any) -> str:
    """A double as YAML and ROS 2 read it: full precision, always with a '.' in the
    mantissa (``1e-09`` would be a string to YAML 1.1 readers), ``.inf`` for infinity."""
    number = float(value)
    if math.isnan(number):
        return ".nan"
    if number in (float("inf"), float("-inf")):
        return ".inf" if number > 0 else "-.inf"
    text = repr(number)
    mantissa, e, exponent = text.partition("e")
    if "." not in mantissa:
        mantissa += ".0"
    return mantissa + (e + exponent if e else "")


def _string(text: str) -> str:
    """A YAML scalar reading back as ``text``: plain when safe, else double-quoted with
    every character outside printable ASCII escaped (``\\u00e9``, ``\\U0001f600``: YAML's
    escapes name a code point, where JSON's would split one above the BMP into two
    surrogates that YAML readers refuse or read as two characters)."""
    if _PLAIN.match(text) and text.lower() not in _YAML_WORDS:
        return text
    return '"' + "".join(_yaml_character(c) for c in text) + '"'


def _yaml_character(character: str) -> str:
    """One character inside a YAML double-quoted scalar."""
    if character in ('"', "\\"):
        return "\\" + character
    code = ord(character)
    if 0x20 <= code < 0x7F:
        return character
    if code <= 0xFF:
        return f"\\x{code:02x}"
    return f"\\u{code:04x}" if code <= 0xFFFF else f"\\U{code:08x}"
