"""A Drake script: the robot's ``MultibodyPlant`` from its URDF under a
``JointStiffnessController``, Drake's PD + G (tau = B^-1 [-tau_g(q) + kp (q_d - q) +
kd (v_d - v)]).

The script holds the gains by joint name and puts them in the plant's own joint order
at run time, after checking that the plant's joints are the tuned ones; locked joints
are removed and welded at their values (``RemoveJoint`` + ``WeldFrames``); every tuned
joint without a URDF ``<transmission>`` gets an actuator, and every actuator of a tuned
joint the effort limit of the export (the URDF's, or the one given). The plant is discrete with the control period as its step. Run it
(``python FILE [DURATION]``) to simulate the step from the start to the target and print
the final state; import it and call ``build(builder)`` to put the robot and its
controller in a diagram of your own.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import numpy as np

from ..exceptions import ModelError
from ..intake.meshes import resolve_mesh
from ..model.robot import Robot
from ..validation import shown, shown_names
from ._common import ExportJob, docstring_text, header, refuse_closed_chain, root_link

#: The script's default simulated time [s] (pdg_pin's default run is 10 s).
DEFAULT_DURATION = 10.0

_TEMPLATE = '''\
"""PD + gravity compensation of {robot} in Drake (JointStiffnessController).

{header}

Run: python <this file> [DURATION]  simulates the step START -> TARGET and prints the final state.
Import: build(builder) -> (plant, controller), the plant with its controller in a diagram.
"""

import sys

import numpy as np
from pydrake.common.eigen_geometry import AngleAxis
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.analysis import Simulator
from pydrake.systems.controllers import JointStiffnessController
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import ConstantVectorSource

URDF = {urdf}
#: The URDF's root link, welded to Drake's world (pdg_pin's robots have a fixed base).
ROOT_LINK = {root_link}
#: Whether the URDF has <mimic> elements. A mimic joint pdg_pin couples to its master is
#: refused by this export; any left here is locked (welded below), or its master is and
#: it was locked with it, so the URDF is parsed without its <mimic> elements: Drake would
#: otherwise couple joints that are welded.
HAS_MIMIC = {has_mimic}
#: package:// name -> directory, as pdg_pin resolved them.
PACKAGES = {packages}
#: The tuned joints, in the order of KP, KD, EFFORT_LIMIT, TARGET and START.
JOINTS = {joints}
KP = {kp}  # [N m/rad or N/m]
KD = {kd}  # [N m s/rad or N s/m]
EFFORT_LIMIT = {effort}  # [N m or N], {effort_source}; inf: none
TARGET = {target}  # q_d [rad or m]
START = {start}  # q(0) [rad or m]
#: Joints pdg_pin locked (welded here at these values [rad or m]).
LOCKED = {locked}
TIME_STEP = {time_step}  # [s], the control period
DURATION = {duration}  # [s]


def _weld(plant, joint, value):
    """Replace a 1-DOF joint by a weld at coordinate ``value``."""
    if joint.type_name() == "revolute":
        pose = RigidTransform(RotationMatrix(AngleAxis(value, joint.revolute_axis())))
    elif joint.type_name() == "prismatic":
        pose = RigidTransform(value * joint.translation_axis())
    else:
        raise RuntimeError(f"cannot lock joint {{joint.name()!r}} of type {{joint.type_name()}}")
    parent, child = joint.frame_on_parent(), joint.frame_on_child()
    plant.RemoveJoint(joint)
    plant.WeldFrames(parent, child, pose)


def _plant_order(plant, values):
    """``values`` (in the order of JOINTS) in the plant's position order."""
    ordered = np.empty(plant.num_positions())
    for name, value in zip(JOINTS, values):
        ordered[plant.GetJointByName(name).position_start()] = value
    return ordered


def build(builder):
    """Add the plant and its JointStiffnessController to ``builder``; connect them."""
    plant = builder.AddSystem(MultibodyPlant(TIME_STEP))
    parser = Parser(plant)
    for package, directory in PACKAGES.items():
        parser.package_map().Add(package, directory)
    if HAS_MIMIC:
        import xml.etree.ElementTree as ET

        root = ET.parse(URDF).getroot()
        for joint in root.iter("joint"):
            for mimic in joint.findall("mimic"):
                joint.remove(mimic)
        parser.AddModelsFromString(ET.tostring(root, encoding="unicode"), "urdf")
    else:
        parser.AddModels(URDF)
    if ROOT_LINK != "world":
        plant.WeldFrames(plant.world_frame(), plant.GetFrameByName(ROOT_LINK))
    actuated = {{plant.get_joint_actuator(index).joint().name(): index
                for index in plant.GetJointActuatorIndices()}}
    for name, value in LOCKED.items():
        if name in actuated:
            plant.RemoveJointActuator(plant.get_joint_actuator(actuated[name]))
        _weld(plant, plant.GetJointByName(name), value)
    moving = sorted(plant.get_joint(index).name() for index in plant.GetJointIndices()
                    if plant.get_joint(index).num_positions() > 0)
    if moving != sorted(JOINTS):
        raise RuntimeError(f"the plant's joints {{moving}} are not the tuned joints {{sorted(JOINTS)}}: "
                           "is URDF the file the gains were tuned on?")
    for name, limit in zip(JOINTS, EFFORT_LIMIT):
        if name in actuated:  # parsed from a <transmission>, with the URDF's limit
            plant.get_joint_actuator(actuated[name]).set_effort_limit(limit)
        else:
            plant.AddJointActuator(name, plant.GetJointByName(name), limit)
    plant.Finalize()
    controller = builder.AddSystem(JointStiffnessController(plant, _plant_order(plant, KP), _plant_order(plant, KD)))
    builder.Connect(plant.get_state_output_port(), controller.get_input_port_estimated_state())
    builder.Connect(controller.get_output_port_actuation(), plant.get_actuation_input_port())
    return plant, controller


def main(duration=DURATION):
    builder = DiagramBuilder()
    plant, controller = build(builder)
    desired = np.concatenate([_plant_order(plant, TARGET), np.zeros(plant.num_velocities())])
    source = builder.AddSystem(ConstantVectorSource(desired))
    builder.Connect(source.get_output_port(), controller.get_input_port_desired_state())
    diagram = builder.Build()
    simulator = Simulator(diagram)
    context = plant.GetMyMutableContextFromRoot(simulator.get_mutable_context())
    plant.SetPositions(context, _plant_order(plant, START))
    simulator.AdvanceTo(duration)
    q = plant.GetPositions(context)
    final = [float(q[plant.GetJointByName(name).position_start()]) for name in JOINTS]
    error = float(np.linalg.norm(np.asarray(TARGET) - final))
    print(f"{{duration:g}} s: final error {{error:.6g}} rad")
    for name, value in zip(JOINTS, final):
        print(f"  {{name}} {{value!r}}")
    return final


if __name__ == "__main__":
    main(float(sys.argv[1]) if len(sys.argv) > 1 else DURATION)
'''


def write(job: ExportJob) -> str:
    """The Drake script of ``job`` (see the module docstring).

    Raises:
        ModelError: a closed chain, or mimic couplings: JointStiffnessController drives every
            moving joint of the plant, and a mimic joint follows its master unactuated.
    """
    if job.robot.mimic:
        followers = shown_names(
            [f"'{shown(m.joint)}' follows '{shown(m.master)}'" for m in job.robot.mimic], quote=False
        )
        names = " ".join(shown(m.joint) for m in job.robot.mimic)
        raise ModelError(
            f"the drake export needs every moving joint actuated (JointStiffnessController), but "
            f"{followers} (mimic); lock the follower(s) ({{lock}} {names}: each master is then tuned "
            "on its own) or their masters (the followers are locked with them), or export as mjcf or "
            "json",
            joint=job.robot.mimic[0].joint,
            also=("lock",),
        )
    return _write(job)


def _write(job: ExportJob) -> str:
    """The Python text of ``job`` (see the module docstring)."""
    refuse_closed_chain(job.robot, "drake")
    robot = job.robot
    path = robot.urdf.path
    if path is None:
        from ..exceptions import ModelError

        raise ModelError(f"{shown(robot.name)} was loaded from URDF text; the drake export needs the URDF file")
    return _TEMPLATE.format(
        robot=docstring_text(robot.name),
        header="\n".join(docstring_text(line) for line in header(job)),
        urdf=repr(str(Path(path).resolve())),
        root_link=repr(root_link(robot)),
        has_mimic=repr(bool(robot.urdf.mimic)),
        packages=repr(_packages(robot)),
        joints=repr(tuple(job.joints)),
        kp=_floats(job.kp),
        kd=_floats(job.kd),
        effort=_floats(job.effort_limit),
        effort_source=job.effort_source,
        target=_floats(job.qd),
        start=_floats(np.zeros(len(job.joints)) if job.q0 is None else job.q0),
        locked=repr(dict(robot.locked)),
        time_step=repr(float(job.control_period)),
        duration=repr(DEFAULT_DURATION),
    )


def _floats(values: Any) -> str:
    """A Python tuple literal of floats at full precision (``float("inf")`` for inf)."""
    items = [repr(float(v)) if np.isfinite(v) else 'float("inf")' for v in np.ravel(values)]
    return "(" + ", ".join(items) + ("," if len(items) == 1 else "") + ")"


def _packages(robot: Robot) -> dict[str, str]:
    """package:// name -> directory, for every package the URDF's meshes name."""
    base = robot.urdf.path.parent if robot.urdf.path is not None else Path.cwd()
    found: dict[str, str] = {}
    for mesh in robot.urdf.root.iter("mesh"):
        filename = mesh.get("filename", "")
        if not filename.startswith("package://"):
            continue
        package, _, rest = filename[len("package://") :].partition("/")
        if package in found:
            continue
        resolved = resolve_mesh(filename, base, robot.package_dirs)
        if resolved is None:
            continue
        directory = resolved
        for _ in Path(rest).parts:
            directory = directory.parent
        found[package] = str(directory)
    return found


del sys  # only the generated script uses it
