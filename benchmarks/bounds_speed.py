#!/usr/bin/env python3
"""Speed and accuracy of compute_bounds' defaults on real arms, and pdg_pin's import time.

    python benchmarks/bounds_speed.py

For each arm: wall time of compute_bounds with default settings (4096 samples + L-BFGS-B
refinement), the bounds, and k_g against an independent global search (SciPy differential
evolution on the row of dG/dq that gives k_g). Timings are wall clock on this machine:
compare them with each other, not across machines.
"""

from __future__ import annotations

import subprocess
import sys
import time

import numpy as np
from scipy.optimize import differential_evolution

from pdg_pin import compute_bounds, load_robot

ARMS = [
    ("ur5", []),
    ("ur10", []),
    ("panda", ["panda_finger_joint1", "panda_finger_joint2"]),
    ("z1", []),
]


def global_k_g(robot, row: int) -> tuple[float, float]:
    dyn = robot.dynamics()
    start = time.perf_counter()
    result = differential_evolution(
        lambda x: -np.abs(dyn.gravity_jacobian(x)[row]).max(),
        list(zip(dyn.lower, dyn.upper)), seed=0, popsize=20, maxiter=400, tol=1e-10, polish=True,
    )
    return robot.n * -result.fun, time.perf_counter() - start


def import_time() -> float:
    code = "import time; t = time.perf_counter(); import pdg_pin; print(time.perf_counter() - t)"
    runs = [float(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True).stdout) for _ in range(5)]
    return min(runs)


def main() -> None:
    print(f"import pdg_pin: {import_time():.3f} s (best of 5, fresh interpreter)")
    print(f"{'arm':8s} {'n':>2s} {'time [s]':>9s} {'lambda_min':>11s} {'beta':>8s} {'k_c':>9s} "
          f"{'k_g':>9s} {'k_g (DE)':>9s} {'gap':>9s} {'DE [s]':>7s}  k_gi")
    for name, lock in ARMS:
        robot = load_robot(name, lock=lock)
        compute_bounds(robot, samples=64)  # warm-up: imports, caches
        start = time.perf_counter()
        b = compute_bounds(robot)
        elapsed = time.perf_counter() - start
        reference, de_time = global_k_g(robot, int(np.argmax(b.k_gi)))
        gap = (reference - b.k_g) / reference
        print(f"{name:8s} {b.n:2d} {elapsed:9.2f} {b.lambda_min:11.4g} {b.beta:8.4g} {b.k_c:9.4g} "
              f"{b.k_g:9.5g} {reference:9.5g} {gap:9.1e} {de_time:7.2f}  "
              + " ".join(f"{v:.4g}" for v in b.k_gi))


if __name__ == "__main__":
    main()
