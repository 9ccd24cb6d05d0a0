"""An Isaac Lab snippet: one ``ImplicitActuatorCfg`` per tuned joint.

Isaac Lab's implicit actuator is the physics engine's joint drive, a PD
(``stiffness`` = kp, ``damping`` = kd, ``effort_limit``) with no gravity term: the
snippet says so, and that gravity must be disabled on the links (the spawn's
``RigidBodyPropertiesCfg(disable_gravity=True)``) or compensated elsewhere (an effort
G(q) added to each command) for the gains to mean what they were tuned for. Written
for Isaac Lab 2.x (``isaaclab.actuators``); ``joint_names_expr`` are regular
expressions, so the names are escaped.

The limit's key is ``effort_limit``, as the issue asks. Isaac Lab 2.x's configuration
also has ``effort_limit_sim``, which its documentation (``ActuatorBaseCfg``, 2.0-2.3)
calls equivalent for implicit actuators and suggests using; the snippet says so in a
comment and keeps ``effort_limit``. (Isaac Lab 3.0 renamed the limits again,
``actuator_effort_limit``; its handling of the older names was not checked here.)
"""

from __future__ import annotations

import re

import numpy as np

from ._common import ExportJob, docstring_text, header, refuse_closed_chain

_TEMPLATE = '''\
"""Isaac Lab actuators of {robot}: PD gains tuned by pdg_pin.

{header}

Isaac Lab's implicit actuator (the physics engine's joint drive) has NO gravity term: disable
gravity on the robot's links, e.g. spawn=sim_utils.UsdFileCfg(...,
rigid_props=sim_utils.RigidBodyPropertiesCfg(disable_gravity=True)), or add G(q) to each joint's
effort command elsewhere; otherwise the arm sags by about Kp^-1 G(q).
Use: ArticulationCfg(..., actuators=ACTUATORS, init_state=ArticulationCfg.InitialStateCfg(joint_pos=JOINT_TARGETS)).
"""

from isaaclab.actuators import ImplicitActuatorCfg

#: One actuator group per joint: stiffness = kp [N m/rad or N/m], damping = kd
#: [N m s/rad or N s/m], effort_limit [N m or N] = {effort_source} (None: the USD's).
#: Isaac Lab 2.x also names this limit effort_limit_sim: for an implicit actuator the two
#: are the same limit (its docs suggest effort_limit_sim); give one, or equal values.
ACTUATORS = {{
{actuators}
}}

#: The target q_d per joint [rad or m].
JOINT_TARGETS = {{
{targets}
}}
'''


def write(job: ExportJob) -> str:
    """The Python text of ``job`` (see the module docstring)."""
    refuse_closed_chain(job.robot, "isaaclab")
    actuators = []
    for name, kp, kd, limit in zip(job.joints, job.kp, job.kd, job.effort_limit):
        effort = repr(float(limit)) if np.isfinite(limit) else "None"
        actuators.append(
            f"    {name!r}: ImplicitActuatorCfg(\n"
            f"        joint_names_expr=[{re.escape(name)!r}],\n"
            f"        stiffness={float(kp)!r},\n"
            f"        damping={float(kd)!r},\n"
            f"        effort_limit={effort},\n"
            "    ),"
        )
    targets = [f"    {name!r}: {float(value)!r}," for name, value in zip(job.joints, job.qd)]
    return _TEMPLATE.format(
        robot=docstring_text(job.robot.name),
        header="\n".join(docstring_text(line) for line in header(job)),
        actuators="\n".join(actuators),
        effort_source=job.effort_source,
        targets="\n".join(targets),
    )
