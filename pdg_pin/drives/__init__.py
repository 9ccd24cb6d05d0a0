"""What a real arm's drives and controller rate allow the gains.

:mod:`.actuators`: effort limits, the gravity load, the largest step within the limits
(``drive_limits`` -> ``DriveLimits``); :mod:`.control_rate`: the longest control period at
which the sampled loop stays stable (``max_control_period``).
"""
