"""What is made of runs: metrics, the deployment gate, comparisons, reports and figures.

:mod:`.metrics` (``evaluate`` -> ``Metrics``), :mod:`.ramp` (the shortest set-point ramp
within the effort limits), :mod:`.gate` (``check`` -> ``CheckReport``, what ``pdg check``
prints), :mod:`.comparison` (every rule on one robot), :mod:`.report` (report.md/.json),
:mod:`.figures` (matplotlib ``Figure`` objects) and :mod:`.crosscheck` (Pinocchio against
MuJoCo on the same URDF).
"""

from .comparison import Comparison, RuleRun
from .crosscheck import CrossCheck
from .gate import Check, CheckReport
from .metrics import EffortExcess, effort_limit_exceeded
from .ramp import RampSearch, shortest_ramp

__all__ = [
    "Check",
    "CheckReport",
    "Comparison",
    "CrossCheck",
    "EffortExcess",
    "RampSearch",
    "RuleRun",
    "effort_limit_exceeded",
    "shortest_ramp",
]
