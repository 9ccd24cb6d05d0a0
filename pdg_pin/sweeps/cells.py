"""One cell of a sweep, as it travels to a worker and back: :class:`Task`, :func:`run_cell`.

A worker (another process, another machine) receives only numbers and names: the robot's
*spec* (a shipped or example-robot-data name, or an absolute URDF path), its locked
joints, the tuning request with the nominal bounds, the task, and the cell's parameter
values. It loads the robot itself (once per process, :func:`nominal_robot`), tunes,
builds the perturbed plant, simulates and evaluates. Nothing live (a Pinocchio model, a
MuJoCo spec) is pickled, so the same cell runs on a process pool, Dask or anything with
a ``concurrent.futures.Executor``.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import math
import warnings
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..analysis.metrics import evaluate
from ..bounds.compute import DynamicsBounds
from ..exceptions import ModelError, PdgWarning, SimulationDiverged
from ..model.robot import Robot, load_robot
from ..simulation.driver import simulate
from ..tuning.gains import tune
from ..tuning.rules import Rule
from .plant import perturbed_robot, static_error

#: Robots a worker process keeps loaded (a sweep uses one; a notebook may run a few).
_ROBOTS_KEPT = 4


@dataclass(frozen=True)
class Task:
    """What every cell of one sweep shares: picklable, made of numbers and names.

    Attributes:
        robot: the robot's spec for :func:`pdg_pin.load_robot` (a URDF path is absolute).
        urdf_sha256: the SHA-256 of the URDF text the sweep started from (a worker that
            reads another file refuses to run).
        lock: (joint, coordinate) of each locked joint.
        package_dirs: extra directories for ``package://`` mesh URIs.
        allow_mesh_dirs: more directories mesh files may be in (:func:`pdg_pin.load_robot`).
        rule: the rule every cell is tuned by (a frozen dataclass of numbers; a swept
            ``alpha`` replaces Method 4's).
        bounds: the nominal robot's bounds (computed once, before the sweep).
        parameters: the swept parameters, in the order of a cell's values.
        qd, q0: set point and start, joint coordinates [rad or m], shape (n,).
        duration, dt: simulated time and time step [s].
        scheme: the integration scheme of :func:`pdg_pin.simulate`.
        payload_frame: the frame a payload is attached to.
    """

    robot: str
    urdf_sha256: str
    lock: tuple[tuple[str, float], ...]
    package_dirs: tuple[str, ...]
    allow_mesh_dirs: tuple[str, ...]
    rule: Rule
    bounds: DynamicsBounds
    parameters: tuple[str, ...]
    qd: tuple[float, ...]
    q0: tuple[float, ...]
    duration: float
    dt: float
    scheme: str
    payload_frame: str


@dataclass(frozen=True)
class CellResult:
    """What one cell sends back (every array of shape (n,); NaN where undefined).

    Attributes:
        diverged: the simulation left the finite range.
        divergence_time: when [s] (NaN if it did not diverge).
        final_error: qd - x(t_f) per joint [rad or m].
        predicted_error: the static prediction e* (:func:`static_error`).
        l2_error: eq. (44) [rad].
        overshoot: the largest overshoot over the joints [%] (NaN when no joint steps).
        peak_tau: max_t |tau_i| [N m or N].
        kp, kd: the gains the cell ran with.
    """

    diverged: bool
    divergence_time: float
    final_error: NDArray[np.float64]
    predicted_error: NDArray[np.float64]
    l2_error: float
    overshoot: float
    peak_tau: NDArray[np.float64]
    kp: NDArray[np.float64]
    kd: NDArray[np.float64]


def urdf_digest(robot: Robot) -> str:
    """The SHA-256 of the URDF text ``robot`` was built from."""
    return hashlib.sha256(robot.urdf.text.encode("utf-8")).hexdigest()


@functools.lru_cache(maxsize=_ROBOTS_KEPT)
def nominal_robot(
    spec: str,
    lock: tuple[tuple[str, float], ...],
    package_dirs: tuple[str, ...],
    allow_mesh_dirs: tuple[str, ...],
    digest: str,
) -> Robot:
    """The nominal :class:`pdg_pin.Robot`, loaded once per process (its warnings were
    shown where the sweep started).

    Raises:
        ModelError: the URDF read here is not the one of SHA-256 ``digest`` (a worker on
            another machine with another file).
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PdgWarning)
        robot = load_robot(spec, lock=dict(lock), package_dirs=package_dirs, allow_mesh_dirs=allow_mesh_dirs)
    if urdf_digest(robot) != digest:
        raise ModelError(
            f"the URDF of '{spec}' read by this worker differs from the one the sweep started with "
            "(another SHA-256); give every worker the same file",
            got=urdf_digest(robot),
            expected=digest,
        )
    return robot


def run_cell(task: Task, values: tuple[float, ...]) -> CellResult:
    """Run one cell: tune the nominal robot, perturb the plant, simulate, evaluate.

    A divergence is a result (``diverged=True``), not an error. The controller's gravity
    compensation is always the nominal model's; the plant is the nominal robot itself
    when no plant parameter differs from its nominal value (then G cancels exactly).

    Args:
        task: the sweep's shared :class:`Task`.
        values: the cell's value of each of ``task.parameters``.
    """
    nominal = nominal_robot(task.robot, task.lock, task.package_dirs, task.allow_mesh_dirs, task.urdf_sha256)
    cell = dict(zip(task.parameters, values))
    rule = task.rule if "alpha" not in cell else dataclasses.replace(task.rule, alpha=cell["alpha"])  # type: ignore[type-var]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PdgWarning)  # the sweep warned about the tuning; divergence is a result
        gains = tune(nominal, rule, bounds=task.bounds)
        if cell.get("kp_scale", 1.0) != 1.0:
            gains = dataclasses.replace(gains, kp=gains.kp * cell["kp_scale"])
        plant_options = {
            "mass_scale": cell.get("mass_scale", 1.0),
            "payload": cell.get("payload", 0.0),
            "gravity_scale": cell.get("gravity_scale", 1.0),
        }
        if plant_options == {"mass_scale": 1.0, "payload": 0.0, "gravity_scale": 1.0}:
            plant, gravity_model = nominal, None
        else:
            plant = perturbed_robot(nominal, frame=task.payload_frame, **plant_options)
            gravity_model = nominal.model
        n = len(task.qd)
        predicted = (
            np.zeros(n)
            if gravity_model is None
            else static_error(plant.model, nominal.model, gains.kp, nominal.configuration(task.qd))
        )
        try:
            trajectory = simulate(
                plant,
                gains,
                qd=task.qd,
                q0=task.q0,
                duration=task.duration,
                dt=task.dt,
                scheme=task.scheme,
                gravity_model=gravity_model,
            )
        except SimulationDiverged as exc:
            empty = np.full(n, np.nan)
            return CellResult(
                True,
                float(exc.time),
                empty,
                predicted,
                math.nan,
                math.nan,
                empty,
                np.array(gains.kp),
                np.array(gains.kd),
            )
    metrics = evaluate(trajectory)
    steps = [o for o in metrics.overshoot_percent if o is not None]
    return CellResult(
        diverged=False,
        divergence_time=math.nan,
        final_error=np.array(trajectory.error()[-1]),
        predicted_error=predicted,
        l2_error=metrics.l2_error,
        overshoot=max(steps) if steps else math.nan,
        peak_tau=np.array(metrics.peak_tau),
        kp=np.array(gains.kp),
        kd=np.array(gains.kd),
    )
