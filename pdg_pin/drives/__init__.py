"""What a real arm's drives and controller rate allow the gains.

:mod:`.actuators`: effort limits, the gravity load, the largest step within the limits
(``drive_limits`` -> ``DriveLimits``); :mod:`.control_rate`: the longest control period at
which the sampled loop stays stable (``max_control_period``).
"""

from .actuators import DriveLimits, GravityLoad, drive_limits, effort_limits, gravity_load, max_step
from .control_rate import max_control_period

__all__ = [
    "DriveLimits",
    "GravityLoad",
    "drive_limits",
    "effort_limits",
    "gravity_load",
    "max_control_period",
    "max_step",
]
