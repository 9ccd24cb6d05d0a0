"""pdg_pin: tune PD + gravity compensation (PD+G) controllers from a robot's dynamics.

The data flows one way: URDF -> :class:`Robot` (:func:`load_robot`) ->
:class:`DynamicsBounds` (:func:`compute_bounds`) -> :class:`Gains` (:func:`tune`)
-> :class:`Trajectory` (:func:`simulate`) -> :class:`Metrics` (:func:`evaluate`);
:func:`export_html` and :class:`LiveView` show a trajectory in 3-D (meshcat);
:func:`sweep` runs a grid of model errors and gains on any executor (:mod:`pdg_pin.sweeps`).
"""

import os as _os

#: Pinocchio's parallel algorithms (simulate_batch) run on OpenMP, whose default *active*
#: waiting spins on cores the thread does not own: on a shared 2-core machine 2 threads
#: were 8x slower than 1 (measured). Passive waiting costs nothing measurable on idle
#: cores. Set before Pinocchio loads OpenMP; a value the user set wins.
_os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

from .bounds import DynamicsBounds, compute_bounds  # noqa: E402
from .closed_chain import ClosedChain, ClosedChainDynamics, LoopClosure  # noqa: E402
from .exceptions import (
    InputError,
    ModelError,
    PdgError,
    PdgWarning,
    SimulationDiverged,
    TuningError,
    UrdfError,
)
from .metrics import EffortExcess, Metrics, effort_limit_exceeded, evaluate
from .robot import Robot, load_robot
from .simulation import Trajectory, simulate, simulate_batch
from .sweeps import SweepResult, sweep
from .tuning import Condition, Gains, check_tuning, tune
from .visualization import LiveView, SceneStyle, animation_html, export_html, frame_camera

__version__ = "0.1.0"

__all__ = [
    "ClosedChain",
    "ClosedChainDynamics",
    "Condition",
    "DynamicsBounds",
    "EffortExcess",
    "Gains",
    "InputError",
    "LiveView",
    "LoopClosure",
    "Metrics",
    "ModelError",
    "PdgError",
    "PdgWarning",
    "Robot",
    "SceneStyle",
    "SimulationDiverged",
    "SweepResult",
    "Trajectory",
    "TuningError",
    "UrdfError",
    "animation_html",
    "compute_bounds",
    "effort_limit_exceeded",
    "evaluate",
    "export_html",
    "frame_camera",
    "load_robot",
    "simulate",
    "simulate_batch",
    "sweep",
    "check_tuning",
    "tune",
]
