"""PD+G in closed loop: ``simulate`` -> ``Trajectory``, one driver for every mechanism.

:mod:`.controller` is the PD+G law (set point or ramp, effort clamp, zero-order hold),
:mod:`.setpoints` the minimum-jerk ramp, :mod:`.steppers` the integration steps (chosen by
the mechanism's kind), :mod:`.driver` the driver (``simulate``), :mod:`.trajectory` its result and
:mod:`.rollouts` many runs at once (``simulate_batch``).
"""

from .setpoints import MinimumJerk

__all__ = [
    "MinimumJerk",
]
