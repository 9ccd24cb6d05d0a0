"""The paper's reproduction: the only part of pdg_pin that knows the paper's robots,
tables and claims by name.

- :mod:`.experiments`: the set-ups of Sections IV and V (:data:`EXPERIMENTS`);
- :mod:`.claims`: what the paper says about its results, checked on a comparison;
- :mod:`.fourbar`: the four-bar's eq. (47), its printed G(q) and Table 6;
- :mod:`.errata`: the paper's typos and the numbers that reproduce its tables (the
  tests' oracles);
- :mod:`.studies`: a study run and checked (:func:`reproduce`), and its report.
"""

from . import errata
from .claims import BIG_OVERSHOOT, VISIBLE_OVERSHOOT, Claim, ClaimResult, check_claims
from .experiments import EXPERIMENTS, Experiment, MethodSetup
from .fourbar import PaperGravityDynamics, Table6, printed_gravity, table6, table6_gains
from .studies import GRAVITIES, Reproduction, experiment, reproduce, study_bounds, write_reproduction

__all__ = [
    "BIG_OVERSHOOT",
    "EXPERIMENTS",
    "GRAVITIES",
    "VISIBLE_OVERSHOOT",
    "Claim",
    "ClaimResult",
    "Experiment",
    "MethodSetup",
    "PaperGravityDynamics",
    "Reproduction",
    "Table6",
    "check_claims",
    "errata",
    "experiment",
    "printed_gravity",
    "reproduce",
    "study_bounds",
    "table6",
    "table6_gains",
    "write_reproduction",
]
