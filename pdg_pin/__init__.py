"""pdg_pin: tune PD + gravity compensation (PD+G) controllers from a robot's dynamics.

The data flows one way: URDF -> :class:`Robot` (:func:`load_robot`) ->
:class:`DynamicsBounds` (:func:`compute_bounds`) -> :class:`Gains` (:func:`tune`)
-> :class:`Trajectory` (:func:`simulate`) -> :class:`Metrics` (:func:`evaluate`).
"""

from .bounds import DynamicsBounds, compute_bounds
from .closed_chain import ClosedChain, ClosedChainDynamics, LoopClosure
from .exceptions import (
    InputError,
    ModelError,
    PdgError,
    PdgWarning,
    SimulationDiverged,
    TuningError,
    UrdfError,
)
from .metrics import Metrics, evaluate
from .robot import Robot, load_robot
from .simulation import Trajectory, simulate, simulate_batch
from .tuning import Condition, Gains, tune

__version__ = "0.1.0"

__all__ = [
    "ClosedChain",
    "ClosedChainDynamics",
    "Condition",
    "DynamicsBounds",
    "Gains",
    "InputError",
    "LoopClosure",
    "Metrics",
    "ModelError",
    "PdgError",
    "PdgWarning",
    "Robot",
    "SimulationDiverged",
    "Trajectory",
    "TuningError",
    "UrdfError",
    "compute_bounds",
    "evaluate",
    "load_robot",
    "simulate",
    "simulate_batch",
    "tune",
]
