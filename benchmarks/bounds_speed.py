#!/usr/bin/env python3
"""Speed and accuracy of compute_bounds on real arms and long chains, the certificate, and
pdg_pin's import time.

    python benchmarks/bounds_speed.py [--repeats 3]

1. Arms: wall time of compute_bounds with default settings (4096 samples + refinement),
   the bounds, and k_g against an independent global search (SciPy differential evolution
   on the row of dG/dq that gives k_g). ``panda`` has its fingers locked, ``panda+f`` is
   panda as loaded (finger 2 mimics finger 1, n = 8).
2. Certificate: compute_bounds(certify=True) on ur5, ur10, panda and z1: k_g best / certified /
   gap, its time and the ratio to the default run's.
3. Scaling: planar chains of n = 6, 12, 24, 48 joints (random lengths and masses, the
   shipped planar arms' convention, generated here, not shipped), whose k_gi is known in
   closed form (paper eq. 46): wall time and the relative error of k_g.

Every run is listed (not the best of them), with the load average before and after.
Timings are wall clock on this machine: compare them with each other, not across machines.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np
from scipy.optimize import differential_evolution

sys.path.insert(0, str(Path(__file__).resolve().parent.parent))  # tools/ for the planar chains

from pdg_pin import PdgWarning, compute_bounds, load_robot
from tools.generate_models import PlanarArm, planar_arm_urdf

#: (label, robot, joints locked): panda both with its fingers locked and as a user loads it
#: (finger 2 mimics finger 1: n = 8, the coupled vectorised path).
ARMS = [
    ("ur5", "ur5", []),
    ("ur10", "ur10", []),
    ("panda", "panda", ["panda_finger_joint1", "panda_finger_joint2"]),
    ("panda+f", "panda", []),
    ("z1", "z1", []),
]
CHAINS = (6, 12, 24, 48)
G = 9.81


def global_k_g(robot, row: int) -> tuple[float, float]:
    dyn = robot.dynamics()
    start = time.perf_counter()
    result = differential_evolution(
        lambda x: -np.abs(dyn.gravity_jacobian(x)[row]).max(),
        list(zip(dyn.lower, dyn.upper)),
        seed=0,
        popsize=20,
        maxiter=400,
        tol=1e-10,
        polish=True,
    )
    return robot.n * -result.fun, time.perf_counter() - start


def import_time() -> float:
    code = "import time; t = time.perf_counter(); import pdg_pin; print(time.perf_counter() - t)"
    runs = [
        float(subprocess.run([sys.executable, "-c", code], capture_output=True, text=True).stdout) for _ in range(5)
    ]
    return min(runs)


def timed(repeats: int, function):
    """Every wall time of ``repeats`` runs, and every result."""
    times, results = [], []
    for _ in range(repeats):
        start = time.perf_counter()
        results.append(function())
        times.append(time.perf_counter() - start)
    return times, results


def runs(times) -> str:
    return " ".join(f"{t:.2f}" for t in times)


def planar_chain(directory: str, n: int, seed: int = 0):
    """A planar chain of n links and its closed-form k_g (eq. 46: k_g = k_g1)."""
    rng = np.random.default_rng(seed)
    lengths, masses = rng.uniform(0.1, 0.5, n), rng.uniform(0.2, 2.0, n)
    arm = PlanarArm(
        name=f"chain{n}",
        source=f"benchmarks/bounds_speed.py (seed {seed})",
        lengths=tuple(lengths),
        masses=tuple(masses),
    )
    path = Path(directory) / f"chain{n}.urdf"
    path.write_text(planar_arm_urdf(arm))
    k_g = n * G * sum(masses[j:].sum() * lengths[j] for j in range(n))
    return load_robot(str(path)), k_g


def load(uptime: str) -> str:
    return f"{uptime}: load average " + " ".join(f"{v:.2f}" for v in os.getloadavg())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3, help="runs per timing (default 3)")
    repeats = parser.parse_args().repeats
    print(load("start"))
    print(f"import pdg_pin: {import_time():.3f} s (best of 5, fresh interpreter)")

    print("\n1. Arms, default settings; k_g against differential evolution (DE)")
    print(
        f"{'arm':8s} {'n':>2s} {'runs [s]':>16s} {'lambda_min':>11s} {'beta':>8s} {'k_c':>9s} "
        f"{'k_g':>9s} {'k_g (DE)':>9s} {'gap':>9s} {'DE [s]':>7s}  k_gi"
    )
    default_times = {}
    for name, spec, lock in ARMS:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", PdgWarning)  # panda's mimic fingers
            robot = load_robot(spec, lock=lock)
        compute_bounds(robot, samples=64)  # warm-up: imports, caches
        times, results = timed(repeats, lambda robot=robot: compute_bounds(robot))
        b = results[-1]
        default_times[name] = times
        reference, de_time = global_k_g(robot, int(np.argmax(b.k_gi)))
        gap = (reference - b.k_g) / reference
        print(
            f"{name:8s} {b.n:2d} {runs(times):>16s} {b.lambda_min:11.4g} {b.beta:8.4g} {b.k_c:9.4g} "
            f"{b.k_g:9.5g} {reference:9.5g} {gap:9.1e} {de_time:7.2f}  " + " ".join(f"{v:.4g}" for v in b.k_gi)
        )

    print("\n2. Certificate (compute_bounds(certify=True)): k_g best / certified / gap")
    print(
        f"{'arm':8s} {'k_g best':>10s} {'certified':>10s} {'gap':>7s} {'certify runs [s]':>18s} "
        f"{'total runs [s]':>18s} {'x default':>9s}  k_gi gaps"
    )
    for name, spec, lock in ARMS:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", PdgWarning)
            robot = load_robot(spec, lock=lock)
        times, results = timed(repeats, lambda robot=robot: compute_bounds(robot, certify=True))
        b = results[-1]
        certify = [r.certify_seconds for r in results]
        ratio = np.mean(times) / np.mean(default_times[name])
        gap = (b.k_g_upper - b.k_g) / b.k_g_upper
        print(
            f"{name:8s} {b.k_g:10.6g} {b.k_g_upper:10.6g} {gap:7.3%} {runs(certify):>18s} {runs(times):>18s} "
            f"{ratio:9.1f}  " + " ".join(f"{v:.2%}" for v in b.k_gi_gap)
        )

    print("\n3. Scaling: planar chains, default settings; k_g against eq. 46")
    print(f"{'n':>3s} {'runs [s]':>24s} {'k_g':>12s} {'k_g (eq. 46)':>13s} {'error':>9s} {'k_c':>10s}")
    with tempfile.TemporaryDirectory() as directory, warnings.catch_warnings():
        warnings.simplefilter("ignore", PdgWarning)
        for n in CHAINS:
            robot, k_g = planar_chain(directory, n)
            times, results = timed(repeats, lambda robot=robot: compute_bounds(robot))
            b = results[-1]
            print(f"{n:3d} {runs(times):>24s} {b.k_g:12.7g} {k_g:13.7g} {(b.k_g - k_g) / k_g:9.1e} {b.k_c:10.4g}")
    print(load("end"))


if __name__ == "__main__":
    main()
