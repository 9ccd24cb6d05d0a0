"""The robot as MJCF with PD + gravity compensation actuators (MuJoCo >= 3.1.4).

The model is written from the Pinocchio model that was tuned (locked joints welded at
their values, their links' inertias merged into the moving body, as Pinocchio's
``buildReducedModel`` does): one ``<body>`` per joint, placed by the joint placement,
with its combined ``<inertial>`` (mass, centre of mass and full inertia at full
precision) and its ``hinge``/``slide`` joint. The URDF's visuals and collisions become
geoms of the body their link is welded to; they never collide (``contype="0"``
``conaffinity="0"``: pdg_pin's simulation has no contacts) and do not enter the inertia
(``inertiafromgeom="false"``).

PD + G: each tuned joint gets ``<position kp kv>`` (an explicit ``kv``, never
``dampratio``, which other MJCF importers ignore), every moving body ``gravcomp="1"``
and every joint ``actuatorgravcomp="true"``, so that MuJoCo adds G(q) through the
actuators and clamps the sum PD + G with the joint's ``actuatorfrcrange`` (the effort
limit: the URDF's, or the one given to the export). The actuators get no ``forcerange``: it would clamp the PD term alone,
before G is added, so that a motor could never reach its limit against gravity.

The integrator is ``implicitfast`` (the ``kv`` damping taken implicitly; explicit Euler
with ``kv`` limit-cycles at 1 ms), the time step the control period. The target is the
``ctrl`` of the keyframe ``target`` (at rest at the target) and of ``start`` (at the
start, when one is given): ``mj_resetDataKeyframe`` loads either.

MuJoCo refuses an inertia whose principal moments break the triangle inequality
(A + B >= C): such a body gets its two smaller moments raised until it holds, with a
:class:`PdgWarning` naming the body and the change (the file's dynamics then differ from
pdg_pin's model by that much). Mesh files are named relative to the written file's folder
(:func:`pdg_pin.export` writes it; :func:`pdg_pin.export_text` knows no folder and names
them absolute), so that the file and the meshes move together. The time step (the control
period) is not held to ``max_control_period``: that limit is a torque held over the period,
while MuJoCo takes the actuators' ``kv`` implicitly, which keeps its step stable far above
it (the tests run 4x above it).

Left out: the URDF ``<dynamics>`` damping and friction (pdg_pin's simulation does not
model them) and meshes MuJoCo cannot read (``.dae``), dropped with a
:class:`PdgWarning`: the dynamics do not use them.
"""

from __future__ import annotations

import os
import warnings
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from ..exceptions import PdgWarning
from ..intake.meshes import resolve_mesh
from ..model.robot import Robot
from ..validation import shown
from ._common import ExportJob, header, number, numbers, refuse_closed_chain

#: Mesh files MuJoCo reads (its own decoders); others (COLLADA ``.dae``) are dropped.
MUJOCO_MESH_SUFFIXES = (".stl", ".obj", ".msh")
#: MuJoCo refuses a moving body whose mass or smallest principal inertia is below
#: mjMINVAL (1e-15): a point mass or a massless link between two joints. Such a model
#: gets these floors [kg, kg m^2] (``boundmass``, ``boundinertia``, written only then),
#: which change M(q) by at most 1e-12 kg m^2 per body, far below any real link (a 1 g
#: bolt 1 mm off its axis has 1e-9 kg m^2). The MJCF has no massless welded bodies
#: (Pinocchio merged them), so bodies above the floors are untouched.
MUJOCO_MINVAL = 1e-15
MASS_FLOOR = 1e-9
INERTIA_FLOOR = 1e-12
#: Relative margin by which a balanced inertia satisfies A + B >= C (MuJoCo checks it in
#: floating point: equality after rounding could still fail).
TRIANGLE_MARGIN = 1e-9
#: Geom groups: MuJoCo's viewer shows groups 0-2 by default, so visuals go in 2 and
#: collision shapes in 3 (hidden until switched on).
_VISUAL_GROUP, _COLLISION_GROUP = "2", "3"
#: Dropped meshes listed by name in the warning (the rest are counted).
_LISTED = 3


def write(job: ExportJob) -> str:
    """The MJCF text of ``job`` (see the module docstring)."""
    refuse_closed_chain(job.robot, "mjcf")
    robot = job.robot
    model: pin.Model = robot.model
    root = ET.Element("mujoco", model=robot.name)
    for line in header(job):
        root.append(ET.Comment(_comment(line)))
    root.append(
        ET.Comment(
            _comment(
                "Each <position> actuator applies kp (ctrl - q) - kv qdot; gravcomp and actuatorgravcomp add "
                f"G(q) through the actuators, clamped with them by the joint's actuatorfrcrange (the effort limit, "
                f"{job.effort_source})."
            )
        )
    )
    compiler = ET.SubElement(root, "compiler", angle="radian", autolimits="true", inertiafromgeom="false")
    if _needs_floors(model):
        compiler.set("boundmass", number(MASS_FLOOR))
        compiler.set("boundinertia", number(INERTIA_FLOOR))
        root.insert(
            list(root).index(compiler),
            ET.Comment(
                _comment(
                    f"boundmass/boundinertia: MuJoCo refuses moving bodies without mass or inertia (point masses); "
                    f"floors of {MASS_FLOOR:g} kg and {INERTIA_FLOOR:g} kg m^2 apply to those bodies only."
                )
            ),
        )
    ET.SubElement(
        root,
        "option",
        timestep=number(job.control_period),
        integrator="implicitfast",
        gravity=numbers(model.gravity.linear),
    )
    asset = ET.SubElement(root, "asset")
    world = ET.SubElement(root, "worldbody")
    bodies = {0: world}
    balanced: list[str] = []
    axes = _joint_axes(model)
    effort = dict(zip(job.joints, job.effort_limit))
    for j in range(1, model.njoints):
        name = model.names[j]
        body = ET.SubElement(
            bodies[model.parents[j]],
            "body",
            {"name": _body_name(model, j), **_pose(model.jointPlacements[j]), "gravcomp": "1"},
        )
        inertia = model.inertias[j]
        inertia_matrix, change = balanced_inertia(np.asarray(inertia.inertia, dtype=float))
        if change:
            balanced.append(f"'{_body_name(model, j)}' ({change})")
        ET.SubElement(
            body,
            "inertial",
            pos=numbers(inertia.lever),
            mass=number(inertia.mass),
            fullinertia=numbers(
                [
                    inertia_matrix[0, 0],
                    inertia_matrix[1, 1],
                    inertia_matrix[2, 2],
                    inertia_matrix[0, 1],
                    inertia_matrix[0, 2],
                    inertia_matrix[1, 2],
                ]
            ),
        )
        kind, axis = axes[j]
        attributes = {"name": name, "type": kind, "axis": numbers(axis), "actuatorgravcomp": "true"}
        index = robot.tree.names.index(name)  # every joint of the tree, tuned or following a master
        if robot.tree.types[index] != "continuous":
            attributes["range"] = numbers([robot.tree.lower[index], robot.tree.upper[index]])
        limit = effort.get(name, np.inf)
        if np.isfinite(limit):
            attributes["actuatorfrcrange"] = numbers([-limit, limit])
        armature = model.armature[model.idx_vs[j]]
        if armature != 0:
            attributes["armature"] = number(armature)
        ET.SubElement(body, "joint", attributes)
        bodies[j] = body
    dropped = _add_geoms(robot, bodies, asset)
    if not len(asset):
        root.remove(asset)
    else:
        _mesh_folder(compiler, asset, job.directory)
    if robot.mimic:  # a mimic joint follows its master: q = offset + multiplier q_master
        equality = ET.SubElement(root, "equality")
        for m in robot.mimic:
            ET.SubElement(
                equality,
                "joint",
                joint1=m.joint,
                joint2=m.master,
                polycoef=numbers([m.offset, m.multiplier, 0.0, 0.0, 0.0]),
            )
    actuators = ET.SubElement(root, "actuator")
    for name, kp, kd in zip(job.joints, job.kp, job.kd):
        ET.SubElement(actuators, "position", name=name, joint=name, kp=number(kp), kv=number(kd))
    keys = ET.SubElement(root, "keyframe")
    ET.SubElement(keys, "key", name="target", qpos=numbers(_tree_position(robot, job.qd)), ctrl=numbers(job.qd))
    if job.q0 is not None:
        ET.SubElement(keys, "key", name="start", qpos=numbers(_tree_position(robot, job.q0)), ctrl=numbers(job.qd))
    if balanced:
        warnings.warn(
            PdgWarning(
                f"MJCF of {shown(robot.name)}: the inertia of {', '.join(balanced[:_LISTED])}"
                f"{f' and {len(balanced) - _LISTED} more' if len(balanced) > _LISTED else ''} breaks the triangle "
                "inequality of principal moments (A + B >= C), which MuJoCo refuses: the two smaller moments were "
                "raised until it holds, so the file's dynamics differ from pdg_pin's by that much; fix the URDF's "
                "<inertia> to remove the difference"
            ),
            stacklevel=3,
        )
    if dropped:
        listed = ", ".join(f"'{Path(m).name}'" for m in dropped[:_LISTED])
        more = f" and {len(dropped) - _LISTED} more" if len(dropped) > _LISTED else ""
        warnings.warn(
            PdgWarning(
                f"MJCF of {shown(robot.name)}: left out mesh(es) {listed}{more}, which MuJoCo cannot read (it reads "
                f"{', '.join(MUJOCO_MESH_SUFFIXES)}); the dynamics do not use them: convert them to .stl or .obj "
                "to see them"
            ),
            stacklevel=3,
        )
    ET.indent(root)
    return '<?xml version="1.0" encoding="utf-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def _tree_position(robot: Robot, x: NDArray[np.float64]) -> NDArray[np.float64]:
    """MuJoCo's qpos (one coordinate per hinge/slide, model order) of tuned coordinates x:
    the tree's coordinates, mimic joints where their masters put them."""
    return np.asarray(robot.tree_coordinates(robot.configuration(x)), dtype=float)


def balanced_inertia(inertia: NDArray[np.float64]) -> tuple[NDArray[np.float64], str]:
    """``inertia`` (3, 3) [kg m^2] as MuJoCo accepts it, and what was changed ("" when
    nothing): when the largest principal moment C exceeds the sum of the two others A + B,
    both are raised by half the excess (and :data:`TRIANGLE_MARGIN`), the axes kept."""
    moments, axes = np.linalg.eigh(inertia)
    a, b, c = moments
    need = c * (1 + TRIANGLE_MARGIN)
    if a + b >= need or c <= MUJOCO_MINVAL:
        return inertia, ""
    raise_by = (need - (a + b)) / 2
    fixed = np.array([a + raise_by, b + raise_by, c])
    matrix = axes @ np.diag(fixed) @ axes.T
    return (matrix + matrix.T) / 2, (
        f"principal moments {a:.4g}, {b:.4g}, {c:.4g} kg m^2 written as {fixed[0]:.4g}, {fixed[1]:.4g}, {c:.4g}"
    )


def _needs_floors(model: pin.Model) -> bool:
    """Whether a moving body's mass or smallest principal inertia is below mjMINVAL."""
    for inertia in model.inertias[1:]:
        if inertia.mass < MUJOCO_MINVAL or np.linalg.eigvalsh(inertia.inertia)[0] < MUJOCO_MINVAL:
            return True
    return False


def _comment(text: str) -> str:
    """Comment text XML accepts (no ``--``), padded."""
    return " " + text.replace("--", "- -") + " "


def _joint_axes(model: pin.Model) -> dict[int, tuple[str, NDArray[np.float64]]]:
    """(MJCF joint type, axis in the joint frame) of every joint, from its motion
    subspace (which a 1-DOF joint's own motion leaves unchanged)."""
    data = model.createData()
    pin.forwardKinematics(model, data, pin.neutral(model))
    axes = {}
    for j in range(1, model.njoints):
        motion = np.asarray(data.joints[j].S, dtype=float).reshape(6)
        linear, angular = motion[:3], motion[3:]
        if np.linalg.norm(angular) > 0:
            axes[j] = ("hinge", angular)
        else:
            axes[j] = ("slide", linear)
    return axes


def _body_name(model: pin.Model, joint: int) -> str:
    """The URDF link a joint moves (its child body frame), else ``<joint>_link``."""
    joint_frame = next(
        (f for f, frame in enumerate(model.frames) if frame.type == pin.FrameType.JOINT and frame.parentJoint == joint),
        None,
    )
    for frame in model.frames:
        if frame.type == pin.FrameType.BODY and frame.parentJoint == joint and frame.parentFrame == joint_frame:
            return frame.name
    return f"{model.names[joint]}_link"


def _pose(placement: pin.SE3) -> dict[str, str]:
    """MJCF ``pos``/``quat`` attributes of a placement (omitted when zero/identity)."""
    attributes = {}
    if np.any(placement.translation != 0):
        attributes["pos"] = numbers(placement.translation)
    if not np.array_equal(placement.rotation, np.eye(3)):
        x, y, z, w = pin.Quaternion(placement.rotation).normalized().coeffs()
        attributes["quat"] = numbers([w, x, y, z])
    return attributes


def _origin(element: ET.Element) -> pin.SE3:
    """The placement of a URDF ``<origin xyz rpy>`` (identity when absent)."""
    origin = element.find("origin")
    if origin is None:
        return pin.SE3.Identity()
    xyz = np.array([float(v) for v in origin.get("xyz", "0 0 0").split()])
    rpy = [float(v) for v in origin.get("rpy", "0 0 0").split()]
    return pin.SE3(pin.rpy.rpyToMatrix(*rpy), xyz)


def _add_geoms(robot: Robot, bodies: dict[int, ET.Element], asset: ET.Element) -> list[str]:
    """The URDF's visuals and collisions as geoms of the bodies their links are welded
    to (meshes by absolute path); returns the mesh files left out (formats MuJoCo cannot read)."""
    model: pin.Model = robot.model
    document = robot.urdf
    base = document.path.parent if document.path is not None else Path.cwd()
    colours = {m.get("name"): m.find("color") for m in document.root.findall("material")}
    meshes: dict[tuple[str, str], str] = {}
    dropped: list[str] = []
    for link in document.root.findall("link"):
        name = link.get("name", "")
        if not model.existFrame(name, pin.FrameType.BODY):
            continue
        frame = model.frames[model.getFrameId(name, pin.FrameType.BODY)]
        body = bodies.get(frame.parentJoint)
        if body is None:
            continue
        for kind, group in (("visual", _VISUAL_GROUP), ("collision", _COLLISION_GROUP)):
            for element in link.findall(kind):
                geometry = element.find("geometry")
                shape = _shape(geometry, base, robot.package_dirs, asset, meshes, dropped)
                if shape is None:
                    continue
                geom = ET.SubElement(
                    body,
                    "geom",
                    {
                        **shape,
                        **_pose(frame.placement * _origin(element)),
                        "group": group,
                        "contype": "0",
                        "conaffinity": "0",
                    },
                )
                if kind == "visual":
                    rgba = _rgba(element, colours)
                    if rgba is not None:
                        geom.set("rgba", rgba)
    return dropped


def _shape(
    geometry: ET.Element | None,
    base: Path,
    package_dirs: Any,
    asset: ET.Element,
    meshes: dict[tuple[str, str], str],
    dropped: list[str],
) -> dict[str, str] | None:
    """MJCF geom attributes of a URDF ``<geometry>``, or None (nothing MuJoCo can show)."""
    if geometry is None or not len(geometry):
        return None
    shape = geometry[0]
    if shape.tag == "box":
        return {"type": "box", "size": numbers(np.array(shape.get("size", "0 0 0").split(), float) / 2)}
    if shape.tag == "sphere":
        return {"type": "sphere", "size": number(float(shape.get("radius", "0")))}
    if shape.tag in ("cylinder", "capsule"):
        return {
            "type": shape.tag,
            "size": numbers([float(shape.get("radius", "0")), float(shape.get("length", "0")) / 2]),
        }
    if shape.tag != "mesh":
        return None
    filename = shape.get("filename", "")
    path = resolve_mesh(filename, base, package_dirs)
    if path is None:
        return None  # the intake already warned and dropped it
    if path.suffix.lower() not in MUJOCO_MESH_SUFFIXES:
        if filename not in dropped:
            dropped.append(filename)
        return None
    scale = shape.get("scale", "1 1 1")
    key = (str(path.resolve()), scale)
    if key not in meshes:
        meshes[key] = f"mesh{len(meshes)}"
        attributes = {"name": meshes[key], "file": key[0]}
        if np.any(np.array(scale.split(), float) != 1):
            attributes["scale"] = numbers(np.array(scale.split(), float))
        ET.SubElement(asset, "mesh", attributes)
    return {"type": "mesh", "mesh": meshes[key]}


def _mesh_folder(compiler: ET.Element, asset: ET.Element, directory: Path | None) -> None:
    """Name the meshes from one folder: ``meshdir`` the folder holding them all (relative
    to ``directory``, the written file's, from which MuJoCo reads it; absolute without
    one or where no relative path exists, another drive), each ``file`` relative to it."""
    files = [Path(mesh.get("file", "")) for mesh in asset.iter("mesh")]
    common = Path(os.path.commonpath([str(f.parent) for f in files]))
    folder = str(common)
    if directory is not None:
        try:
            folder = Path(os.path.relpath(common, directory)).as_posix()
        except ValueError:
            pass
    compiler.set("meshdir", folder)
    for mesh, path in zip(asset.iter("mesh"), files):
        mesh.set("file", path.relative_to(common).as_posix())


def _rgba(visual: ET.Element, colours: dict[str | None, ET.Element | None]) -> str | None:
    """The colour of a visual: its own ``<material><color>``, or the named material's."""
    material = visual.find("material")
    if material is None:
        return None
    colour = material.find("color")
    if colour is None:
        colour = colours.get(material.get("name"))
    if colour is None or colour.get("rgba") is None:
        return None
    return numbers(np.array(colour.get("rgba", "").split(), float))
