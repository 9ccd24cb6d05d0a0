"""pdg_pin: tune PD + gravity compensation (PD+G) controllers from a robot's dynamics.

The data flows one way: URDF -> :class:`Robot` (:func:`load_robot`) -> its
:class:`Mechanism` -> :class:`DynamicsBounds` (:func:`compute_bounds`) -> :class:`Gains`
(:func:`tune` with a rule of Table 2: :class:`Method1` ... :class:`Method4`,
:class:`Manual`) -> :class:`Trajectory` (:func:`simulate`) -> :class:`Metrics`
(:func:`evaluate`); for a real arm, :func:`effort_limits`, :func:`max_step`,
:func:`shortest_ramp` (set-point ramps within them), :func:`max_control_period` and
:func:`check` (every condition in one report, docs/real-arm.md); :func:`export_html`
and :class:`LiveView` show a trajectory in 3-D (meshcat); :func:`export` writes the gains for MuJoCo, ros2_control, Drake, Isaac Lab or
as JSON (:func:`read_gains` reads them back, :mod:`pdg_pin.exporters` has the formats);
:func:`crosscheck` compares Pinocchio's G and M with MuJoCo's on the same URDF. The
paper's own studies live in :mod:`pdg_pin.paper`; :func:`sweep` runs a grid of
model errors and gains on any executor (:mod:`pdg_pin.sweeps`).
"""

import os as _os

#: Pinocchio's parallel algorithms (simulate_batch) run on OpenMP, whose default *active*
#: waiting spins on cores the thread does not own: on a shared 2-core machine 2 threads
#: were 8x slower than 1 (measured). Passive waiting costs nothing measurable on idle
#: cores. Set before Pinocchio loads OpenMP; a value the user set wins.
_os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

from ._version import __version__ as __version__
from .analysis.comparison import Comparison, RuleRun, compare
from .analysis.crosscheck import CrossCheck, crosscheck
from .analysis.gate import Check, CheckReport, check
from .analysis.metrics import EffortExcess, Metrics, effort_limit_exceeded, evaluate
from .analysis.ramp import RampSearch, shortest_ramp
from .bounds.certify import CertifyOptions
from .bounds.compute import DynamicsBounds, compute_bounds
from .drives.actuators import DriveLimits, GravityLoad, drive_limits, effort_limits, gravity_load, max_step
from .drives.control_rate import max_control_period
from .exceptions import (
    InputError,
    ModelError,
    OutputError,
    PdgError,
    PdgWarning,
    SimulationDiverged,
    TuningError,
    UrdfError,
)
from .exporters import export, read_gains
from .intake.loop_closure import LoopClosure
from .intake.registry import robot_names
from .model.closed_chain import ClosedChain
from .model.closed_chain_mechanism import ClosedChainMechanism
from .model.mechanism import Mechanism, TreeMechanism
from .model.robot import Robot, load_robot
from .simulation.rollouts import simulate_batch
from .simulation.setpoints import MinimumJerk
from .simulation.simulate import simulate
from .simulation.trajectory import Trajectory
from .sweeps import SweepResult, sweep
from .tuning.rules import BandwidthFloor, Condition, Manual, Method1, Method2, Method3, Method4, Rule
from .tuning.tune import Gains, tune
from .views import LiveView, SceneStyle, animation_html, export_html, frame_camera

__all__ = [
    "BandwidthFloor",
    "CertifyOptions",
    "Check",
    "CheckReport",
    "ClosedChain",
    "ClosedChainMechanism",
    "Comparison",
    "Condition",
    "CrossCheck",
    "DriveLimits",
    "DynamicsBounds",
    "EffortExcess",
    "Gains",
    "GravityLoad",
    "InputError",
    "LiveView",
    "LoopClosure",
    "Manual",
    "Mechanism",
    "Method1",
    "Method2",
    "Method3",
    "Method4",
    "Metrics",
    "MinimumJerk",
    "ModelError",
    "OutputError",
    "PdgError",
    "PdgWarning",
    "RampSearch",
    "Robot",
    "Rule",
    "RuleRun",
    "SceneStyle",
    "SimulationDiverged",
    "SweepResult",
    "Trajectory",
    "TreeMechanism",
    "TuningError",
    "UrdfError",
    "animation_html",
    "check",
    "compare",
    "compute_bounds",
    "crosscheck",
    "drive_limits",
    "effort_limit_exceeded",
    "effort_limits",
    "evaluate",
    "export",
    "export_html",
    "frame_camera",
    "gravity_load",
    "load_robot",
    "max_control_period",
    "max_step",
    "read_gains",
    "robot_names",
    "shortest_ramp",
    "simulate",
    "simulate_batch",
    "sweep",
    "tune",
]
