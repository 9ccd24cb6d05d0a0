"""pdg_pin: tune PD + gravity compensation (PD+G) controllers from a robot's dynamics.

The data flows one way: URDF -> :class:`Robot` (:func:`load_robot`) ->
:class:`DynamicsBounds` (:func:`compute_bounds`, its certificate's :class:`CertifyOptions`) -> :class:`Gains` (:func:`tune` with a
rule of Table 2: :class:`Method1` ... :class:`Method4`, :class:`Manual`) ->
:class:`Trajectory` (:func:`simulate`, :func:`simulate_batch`) -> :class:`Metrics`
(:func:`evaluate`). For a real arm, :func:`check` is the deployment gate (every condition
in one report), :func:`export` writes the gains for MuJoCo, ros2_control, Drake, Isaac Lab
or as JSON (:func:`read_gains` reads them back), :func:`compare` runs every rule on one
task, :func:`sweep` a grid of model errors and gains, and :func:`crosscheck` compares
Pinocchio's G and M with MuJoCo's on the same URDF.

Everything else lives in its layer: :mod:`pdg_pin.drives` (effort limits, set-point
steps, the control-period limit), :mod:`pdg_pin.analysis` (ramps, reports, figures),
:mod:`pdg_pin.views` (3-D views), :mod:`pdg_pin.model`, :mod:`pdg_pin.intake`,
:mod:`pdg_pin.paper` (the paper's own studies). The names are imported on first use, so
``import pdg_pin`` loads neither NumPy nor Pinocchio.
"""

from __future__ import annotations

import importlib as _importlib
import os as _os
import warnings as _warnings
from typing import TYPE_CHECKING, Any

#: Pinocchio's parallel algorithms (simulate_batch) run on OpenMP, whose default *active*
#: waiting spins on cores the thread does not own, which slows a shared machine down
#: several times; passive waiting costs nothing on idle cores. Set before Pinocchio loads
#: OpenMP; a value the user set wins.
_os.environ.setdefault("OMP_WAIT_POLICY", "PASSIVE")

from ._version import __version__ as __version__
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

#: Where each public name lives (a module under pdg_pin).
_PUBLIC: dict[str, str] = {
    "load_robot": "model.robot",
    "Robot": "model.robot",
    "compute_bounds": "bounds.compute",
    "DynamicsBounds": "bounds.compute",
    "CertifyOptions": "bounds.certify",
    "tune": "tuning.gains",
    "Gains": "tuning.gains",
    "Rule": "tuning.rules",
    "Method1": "tuning.rules",
    "Method2": "tuning.rules",
    "Method3": "tuning.rules",
    "Method4": "tuning.rules",
    "Manual": "tuning.rules",
    "simulate": "simulation.driver",
    "simulate_batch": "simulation.rollouts",
    "Trajectory": "simulation.trajectory",
    "evaluate": "analysis.metrics",
    "Metrics": "analysis.metrics",
    "check": "analysis.gate",
    "compare": "analysis.comparison",
    "crosscheck": "analysis.crosscheck",
    "export": "exporters",
    "read_gains": "exporters",
    "sweep": "sweeps",
}

#: 0.2's top-level names that now live in their layer's package only: still served, with a
#: DeprecationWarning naming the new home, until 0.4.
_MOVED: dict[str, str] = {
    **dict.fromkeys(
        (
            "Check",
            "CheckReport",
            "Comparison",
            "CrossCheck",
            "EffortExcess",
            "RampSearch",
            "RuleRun",
            "effort_limit_exceeded",
            "shortest_ramp",
        ),
        "analysis",
    ),
    **dict.fromkeys(
        (
            "DriveLimits",
            "GravityLoad",
            "drive_limits",
            "effort_limits",
            "gravity_load",
            "max_step",
            "max_control_period",
        ),
        "drives",
    ),
    **dict.fromkeys(("LoopClosure", "robot_names"), "intake"),
    **dict.fromkeys(("ClosedChain", "ClosedChainMechanism", "Mechanism", "TreeMechanism"), "model"),
    "MinimumJerk": "simulation",
    **dict.fromkeys(("BandwidthFloor", "Condition"), "tuning"),
    "SweepResult": "sweeps",
    **dict.fromkeys(("LiveView", "SceneStyle", "animation_html", "export_html", "frame_camera"), "views"),
}

#: The subpackages, each a layer (docs/architecture.md).
_LAYERS = frozenset(
    (
        "outputs",
        "intake",
        "kernels",
        "model",
        "bounds",
        "tuning",
        "drives",
        "simulation",
        "analysis",
        "views",
        "exporters",
        "sweeps",
        "paper",
        "cli",
    )
)

#: The names a user types; the rest lives in its layer's package.
__all__ = [
    "CertifyOptions",
    "DynamicsBounds",
    "Gains",
    "InputError",
    "Manual",
    "Method1",
    "Method2",
    "Method3",
    "Method4",
    "Metrics",
    "ModelError",
    "OutputError",
    "PdgError",
    "PdgWarning",
    "Robot",
    "Rule",
    "SimulationDiverged",
    "Trajectory",
    "TuningError",
    "UrdfError",
    "check",
    "compare",
    "compute_bounds",
    "crosscheck",
    "evaluate",
    "export",
    "load_robot",
    "read_gains",
    "simulate",
    "simulate_batch",
    "sweep",
    "tune",
]


def __getattr__(name: str) -> Any:
    """Import a public name on first use (and a moved 0.2 name, with a warning)."""
    if name in _PUBLIC:
        value = getattr(_importlib.import_module(f".{_PUBLIC[name]}", __name__), name)
        globals()[name] = value  # once imported, an ordinary attribute
        return value
    if name in _MOVED:
        home = f"{__name__}.{_MOVED[name]}"
        _warnings.warn(
            f"pdg_pin.{name} moved to {home}.{name} in 0.3; the top-level name goes in 0.4",
            DeprecationWarning,
            stacklevel=2,
        )
        return getattr(_importlib.import_module(home), name)
    if name in _LAYERS:  # ``import pdg_pin as pdg; pdg.drives.max_step``
        return _importlib.import_module(f".{name}", __name__)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))


if TYPE_CHECKING:  # what static checkers and editors see: the same names, imported eagerly
    from .analysis.comparison import compare
    from .analysis.crosscheck import crosscheck
    from .analysis.gate import check
    from .analysis.metrics import Metrics, evaluate
    from .bounds.certify import CertifyOptions
    from .bounds.compute import DynamicsBounds, compute_bounds
    from .exporters import export, read_gains
    from .model.robot import Robot, load_robot
    from .simulation.driver import simulate
    from .simulation.rollouts import simulate_batch
    from .simulation.trajectory import Trajectory
    from .sweeps import sweep
    from .tuning.gains import Gains, tune
    from .tuning.rules import Manual, Method1, Method2, Method3, Method4, Rule
