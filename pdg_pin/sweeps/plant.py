"""The perturbed plant of a sweep cell, and the static error a gravity mismatch leaves.

:func:`perturbed_model` is the robot the controller does not know: its links heavier or
lighter, a payload at the flange, another gravity. :func:`static_error` predicts where
PD+G with the *nominal* gravity compensation comes to rest on that plant: at an
equilibrium q* of eq. (9) with the plant's dynamics (qdot = 0)::

    Kp (qd - q*) + G_model(q*) - G_plant(q*) = 0,   e* = qd (-) q* = Kp^-1 (G_plant(q*) - G_model(q*))

solved for q* by Newton's method from qd (the Jacobian uses Pinocchio's
``computeGeneralizedGravityDerivatives``). Its first iterate is the prediction at the set
point, ``Kp^-1 (G_plant(qd) - G_model(qd))``, which is off by the change of the mismatch
between qd and q* (7 % of e* on planar6 with a 20 % mass error at alpha = 1, 2 % at alpha = 3).
"""

from __future__ import annotations

import dataclasses
from typing import Any

import numpy as np
import pinocchio as pin
from numpy.typing import NDArray

from ..exceptions import InputError
from ..model.robot import Robot
from ..validation import finite_number
from .parameters import MASS_SCALE_RANGE

#: Newton's method for the equilibrium stops when a step moves every coordinate by less
#: than this [rad or m]: ~1e5 times the rounding of a coordinate near pi, and far below
#: any steady-state error worth reporting.
EQUILIBRIUM_TOLERANCE = 1e-12
#: ... and gives up (the prediction is NaN) after this many iterations: it converges
#: quadratically, in 2-4 iterations on the paper's arms, when an equilibrium is near qd.
EQUILIBRIUM_ITERATIONS = 50


def attachment_frame(model: pin.Model, name: str | None = None) -> str:
    """The frame a payload is attached to: ``name``, or the model's last link (its last
    body frame in Pinocchio's order, e.g. ur5's ``tool0``, planar6's ``link6``).

    Raises:
        InputError: ``name`` is not a frame of the model.
    """
    if name is None:
        bodies = [f.name for f in model.frames if f.type == pin.FrameType.BODY]
        return bodies[-1]
    if not model.existFrame(name):
        links = ", ".join(f.name for f in model.frames if f.type == pin.FrameType.BODY)
        raise InputError(
            f"{{parameter}} '{name}' is not a frame of the robot; choose a link: {links}",
            parameter="payload_frame",
            got=name,
        )
    return name


def perturbed_model(
    model: pin.Model,
    *,
    mass_scale: float = 1.0,
    payload: float = 0.0,
    frame: str | None = None,
    gravity_scale: float = 1.0,
) -> pin.Model:
    """A copy of ``model`` with its inertial parameters and gravity changed.

    Args:
        model: the nominal Pinocchio model (left unchanged).
        mass_scale: every body's mass and rotational inertia multiplied by it (a density
            error: the centres of mass stay where they are).
        payload: a point mass [kg] added at the origin of ``frame`` (after the scaling).
        frame: the payload's frame (default: the last link, :func:`attachment_frame`).
        gravity_scale: the gravity vector multiplied by it.

    Raises:
        InputError: ``mass_scale`` outside :data:`pdg_pin.sweeps.parameters.MASS_SCALE_RANGE`,
            ``payload`` or ``gravity_scale`` not a finite number >= 0.
    """
    low, high = MASS_SCALE_RANGE
    if not low <= finite_number(mass_scale, "mass_scale") <= high:
        raise InputError(
            f"{{parameter}} must be between {low:g} and {high:g} (a factor on every link's mass), got {mass_scale:g}",
            parameter="mass_scale",
            expected=MASS_SCALE_RANGE,
            got=mass_scale,
        )
    for value, what in ((payload, "payload"), (gravity_scale, "gravity_scale")):
        if finite_number(value, what) < 0:
            raise InputError(f"{{parameter}} must be >= 0, got {value:g}", parameter=what, got=value)
    plant = model.copy()
    for i in range(1, plant.njoints):
        inertia = plant.inertias[i]
        plant.inertias[i] = pin.Inertia(inertia.mass * mass_scale, inertia.lever, inertia.inertia * mass_scale)
    if payload:
        where = plant.frames[plant.getFrameId(attachment_frame(plant, frame))]
        point = pin.Inertia(payload, where.placement.translation, np.zeros((3, 3)))
        plant.inertias[where.parentJoint] = plant.inertias[where.parentJoint] + point
    plant.gravity = pin.Motion(np.asarray(model.gravity.linear) * gravity_scale, np.zeros(3))
    return plant


def perturbed_robot(robot: Robot, **changes: Any) -> Robot:
    """``robot`` (a :class:`pdg_pin.Robot`) with its model replaced by
    :func:`perturbed_model` ``(robot.model, **changes)``: the plant to simulate, with the
    nominal robot's names, limits and joints (pass ``gravity_model=robot.model`` to
    :func:`pdg_pin.simulate` for a controller that keeps the nominal G)."""
    model = perturbed_model(robot.model, **changes)
    return dataclasses.replace(robot, model=model, data=model.createData())


def static_error(
    plant: pin.Model,
    model: pin.Model,
    kp: NDArray[np.float64],
    qd: NDArray[np.float64],
) -> NDArray[np.float64]:
    """The steady-state error e* = qd (-) q* [rad or m], shape (nv,), of PD+G whose gravity
    compensation comes from ``model`` on the robot ``plant`` (the module docstring's
    equilibrium); NaN where Newton's method finds none near qd.

    Args:
        plant, model: Pinocchio models of the same joints (the simulated robot, the
            controller's), whose joints are revolute, continuous or prismatic (then the
            derivative of ``pin.difference(q, qd)`` with respect to q is exactly -I).
        kp: proportional gains, shape (nv,).
        qd: the set point as a Pinocchio configuration, shape (nq,).
    """
    kp = np.asarray(kp, float)
    qd = np.asarray(qd, float)
    plant_data, model_data = plant.createData(), model.createData()
    q = qd.copy()
    stiffness = np.diag(kp)
    for _ in range(EQUILIBRIUM_ITERATIONS):
        mismatch = pin.computeGeneralizedGravity(model, model_data, q) - pin.computeGeneralizedGravity(
            plant, plant_data, q
        )
        residual = kp * pin.difference(plant, q, qd) + mismatch
        jacobian = (
            pin.computeGeneralizedGravityDerivatives(model, model_data, q)
            - pin.computeGeneralizedGravityDerivatives(plant, plant_data, q)
            - stiffness
        )
        try:
            step = np.linalg.solve(jacobian, -residual)
        except np.linalg.LinAlgError:
            break
        if not np.all(np.isfinite(step)):
            break
        q = pin.integrate(plant, q, step)
        if np.abs(step).max() < EQUILIBRIUM_TOLERANCE:
            return pin.difference(plant, q, qd)
    return np.full(plant.nv, np.nan)
