"""What the benchmark scripts share: the ur5 set-up they time and the best-of timer."""

from __future__ import annotations

import math
import time
import warnings

from pdg_pin import PdgWarning, compute_bounds, load_robot, tune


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
