"""What the benchmark scripts share: the ur5 set-up they time and the best-of timer."""

from __future__ import annotations

import math
import sys
import time
import warnings
from pathlib import Path

#: The checkout these scripts belong to comes first on the path: run as
#: ``python benchmarks/x.py``, Python puts ``benchmarks/`` there, and ``import pdg_pin``
#: would find whichever copy is installed (an editable install of another checkout
#: timed that one's code instead, unnoticed).
CHECKOUT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(CHECKOUT))

from pdg_pin import PdgWarning, compute_bounds, load_robot, tune  # noqa: E402


def ur5_method4():
    """ur5 and its Method 4 gains (default bounds), the arm both simulation benchmarks time."""
    robot = load_robot("ur5")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PdgWarning)  # the bandwidth floor on ur5's wrist
        gains = tune(robot, 4, bounds=compute_bounds(robot))
    return robot, gains


def best_of(repeats, *functions):
    """Best wall time [s] of each function over interleaved repeats, and their last results."""
    best = [math.inf] * len(functions)
    results = [None] * len(functions)
    for _ in range(repeats):
        for i, f in enumerate(functions):
            start = time.perf_counter()
            results[i] = f()
            best[i] = min(best[i], time.perf_counter() - start)
    return best, results
