"""A sweep of 220 cells in this process, on 1 and 2 pool workers, and on a 2-worker Dask LocalCluster.

    python benchmarks/sweep_scaling.py [--repeats 2] [--duration 10]

planar6 with Method 4 gains, alpha 1..3 (20 values) x mass_scale 0.8..1.2 (11 values),
each cell a 10 s run at dt = 1 ms towards the paper's set point: the robustness sweep of
docs/sweeps.md, denser. Each executor runs the whole sweep, interleaved with the others,
``--repeats`` times; every run's wall time is printed (not the best), with ``uptime``
before and after, since the machine is shared. The times are those of :func:`pdg_pin.sweep`:

- "in this process": the cells one after the other here (no pool; the baseline);
- "pool, N workers": the default executor, its processes started inside the timed call
  (forkserver, ~0.5 s: each worker imports pdg_pin and loads the robot);
- "Dask, 2 workers": ``Client(LocalCluster(n_workers=2, threads_per_worker=1,
  processes=True)).get_executor(pure=False)``, the cluster started before the timing (a
  cluster outlives a sweep); its workers load the robot on their first cell, every run.

It checks that every executor returns the same results (bitwise) and asserts nothing else.
"""

from __future__ import annotations

import argparse
import concurrent.futures
import logging
import math
import subprocess
import time
import warnings

import numpy as np

from pdg_pin import PdgWarning, compute_bounds, load_robot, sweep

QD = (math.pi / 4, math.pi / 6, math.pi / 2, 0.0, math.pi / 3, math.pi / 3)  # the paper's set point
PARAMS = {"alpha": np.linspace(1.0, 3.0, 20).tolist(), "mass_scale": np.linspace(0.8, 1.2, 11).tolist()}


class InProcess(concurrent.futures.Executor):
    """Runs each call when it is submitted, here: the sweep without any pool."""

    def submit(self, fn, /, *args, **kwargs):
        future: concurrent.futures.Future = concurrent.futures.Future()
        future.set_result(fn(*args, **kwargs))
        return future


def uptime() -> str:
    return subprocess.run(["uptime"], check=True, capture_output=True, text=True).stdout.strip()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--duration", type=float, default=10.0, help="simulated time per cell [s]")
    args = parser.parse_args()
    import distributed

    bounds = compute_bounds(load_robot("planar6"))
    cells = math.prod(len(v) for v in PARAMS.values())
    print(f"planar6, Method 4, {cells} cells of {args.duration:g} s at dt = 1 ms; {args.repeats} interleaved repeats")
    print(f"uptime before: {uptime()}")
    cluster = distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None, silence_logs=logging.ERROR
    )
    client = distributed.Client(cluster)
    executors = {
        "in this process": {"executor": InProcess()},
        "pool, 1 worker": {"workers": 1},
        "pool, 2 workers": {"workers": 2},
        "Dask, 2 workers": {"executor": client.get_executor(pure=False)},
    }
    times: dict[str, list[float]] = {name: [] for name in executors}
    reference = None
    same = True
    try:
        for _ in range(args.repeats):
            for name, how in executors.items():
                if name.startswith("Dask"):
                    client.restart()  # fresh workers: each run pays for loading the robot, like the pools
                start = time.perf_counter()
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", PdgWarning)  # alpha = 1 is below Method 4's condition
                    result = sweep("planar6", 4, params=PARAMS, qd=QD, duration=args.duration, bounds=bounds, **how)
                times[name].append(time.perf_counter() - start)
                if reference is None:
                    reference = result
                else:
                    same &= all(
                        np.array_equal(getattr(reference, f), getattr(result, f), equal_nan=True)
                        for f in ("final_error", "predicted_error", "peak_tau", "overshoot", "l2_error")
                    )
    finally:
        client.close()
        cluster.close()
    print(f"uptime after:  {uptime()}")
    base = np.mean(times["in this process"])
    print(f"{'executor':18s}  {'runs [s]':>24s}  {'mean [s]':>9s}  {'cells/s':>8s}  {'speed-up':>8s}")
    for name, runs in times.items():
        mean = float(np.mean(runs))
        print(
            f"{name:18s}  {', '.join(f'{t:.2f}' for t in runs):>24s}  {mean:9.2f}  {cells / mean:8.1f}  "
            f"{base / mean:7.2f}x"
        )
    print(f"same results on every executor: {same}")


if __name__ == "__main__":  # the pool's workers import this module
    main()
