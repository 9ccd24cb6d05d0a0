"""simulate_batch's thread count: one thread, two fixed threads, and the measured choice.

    python benchmarks/batch_threads.py [--repeats 3] [--steps 3000]

64 ur5 rollouts (Method 4 gains), stepped with abaInParallel on 1 thread, on 2 threads
always, and with simulate_batch's default (it measures 2 against 1 while it runs and
steps with the faster, see pdg_pin.simulation._ThreadChoice). Each is timed on the
machine as it is, then again with one busy process started beside it (a Python
``while True`` loop, holding a core as another job would). Times are the best of
``--repeats`` interleaved runs; the script prints them and asserts nothing.
"""

from __future__ import annotations

import argparse
import contextlib
import subprocess
import sys
import time

import numpy as np

import pdg_pin.simulation as simulation
from _common import best_of, ur5_method4
from pdg_pin import simulate_batch

BATCH = 64
SEED = 0


class _Fixed:
    """A stand-in for simulate_batch's thread choice that always uses every thread."""

    def __init__(self, threads: int) -> None:
        self.threads = threads

    def next(self) -> tuple[int, int]:
        return self.threads, simulation.CHECK_EVERY

    def record(self, threads: int, steps: int, seconds: float) -> None:
        pass


@contextlib.contextmanager
def fixed_threads():
    original = simulation._ThreadChoice
    simulation._ThreadChoice = _Fixed
    try:
        yield
    finally:
        simulation._ThreadChoice = original


@contextlib.contextmanager
def busy_process():
    hog = subprocess.Popen([sys.executable, "-c", "while True: pass"])
    time.sleep(0.5)  # let it take its core
    try:
        yield
    finally:
        hog.kill()
        hog.wait()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--steps", type=int, default=3000)
    args = parser.parse_args()

    robot, gains = ur5_method4()
    rng = np.random.default_rng(SEED)
    qd, starts = rng.uniform(-1.0, 1.0, robot.n), rng.uniform(-1.0, 1.0, (BATCH, robot.n))
    duration = args.steps * simulation.DEFAULT_DT

    def run(threads: int, fixed: bool):
        def once():
            with fixed_threads() if fixed else contextlib.nullcontext():
                simulate_batch(robot, gains, qd=qd, q0=starts, duration=duration, num_threads=threads,
                               check_stability=False)
        return once

    cases = {"1 thread": (1, True), "2 threads, fixed": (2, True), "2 threads, measured choice (default)": (2, False)}
    print(f"{BATCH} ur5 rollouts x {args.steps} steps, best of {args.repeats}")
    for condition in ("as the machine is", "one busy process beside it"):
        with busy_process() if condition.startswith("one") else contextlib.nullcontext():
            times, _ = best_of(args.repeats, *(run(threads, fixed) for threads, fixed in cases.values()))
            best = dict(zip(cases, times))
        print(f"\n{condition}:")
        for name, seconds in best.items():
            print(f"  {name:38s} {seconds:6.2f} s   {best['1 thread'] / seconds:5.2f}x one thread")


if __name__ == "__main__":
    main()
