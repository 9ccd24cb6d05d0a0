#!/usr/bin/env python3
"""Speed of the four-bar's bounds: ``compute_bounds(load_robot("fourbar"))`` and ``pdg bounds fourbar``.

    python benchmarks/closed_chain_speed.py                      # this checkout, 3 runs
    python benchmarks/closed_chain_speed.py --baseline fc2f6d5   # side by side with a commit

Each run is a fresh interpreter (imports and Pinocchio caches cold, as for a user) in the
given source tree: the set-up (``import pdg_pin``, ``load_robot`` and the mechanism:
reference assembly, structural zeros), with on their own the imports of pdg_pin and of
``scipy.optimize`` (which the reference assembly and the L-BFGS-B refinement need:
together a floor under the command's time); ``compute_bounds`` without and with the
refinement (default 4096 samples), in wall and CPU seconds, and the bounds it found;
then the wall and CPU time of the command ``python -m pdg_pin bounds fourbar``. The runs of the trees alternate, so that a
change of the machine's load hits both; every run is printed, with ``uptime`` before and
after. ``--blas-threads 1`` sets OPENBLAS_NUM_THREADS (SciPy's L-BFGS-B spends most of
the refinement in multi-threaded BLAS calls on tiny vectors when the cores are busy).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

_CHILD = """
import json, time
wall, cpu = time.perf_counter(), time.process_time()
from pdg_pin import compute_bounds, load_robot
out = {"import": [time.perf_counter() - wall, time.process_time() - cpu]}
w, c = time.perf_counter(), time.process_time()
import scipy.optimize
out["scipy"] = [time.perf_counter() - w, time.process_time() - c]
robot = load_robot("fourbar")
robot.mechanism
out["setup"] = [time.perf_counter() - wall, time.process_time() - cpu]
for name, refine in (("sampling", False), ("bounds", True)):
    robot = load_robot("fourbar")
    robot.mechanism
    wall, cpu = time.perf_counter(), time.process_time()
    b = compute_bounds(robot, refine=refine)
    out[name] = [time.perf_counter() - wall, time.process_time() - cpu]
out["values"] = {"k_g": b.k_g, "k_gi": b.k_gi.tolist(), "lambda_min": b.lambda_min, "beta": b.beta, "k_c": b.k_c}
print(json.dumps(out))
"""


def _uptime() -> str:
    return subprocess.run(["uptime"], capture_output=True, text=True).stdout.strip()


def _checkout(rev: str, into: Path) -> Path:
    """The source tree of git revision ``rev`` of this repository, extracted under ``into``."""
    archive = into / "tree.tar"
    subprocess.run(["git", "-C", str(ROOT), "archive", "-o", str(archive), rev], check=True)
    with tarfile.open(archive) as tar:
        tar.extractall(into / "tree", filter="data")
    return into / "tree"


def _run(tree: Path, env: dict[str, str]) -> dict:
    env = {**env, "PYTHONPATH": str(tree)}
    child = subprocess.run(
        [sys.executable, "-c", _CHILD], cwd=tree, env=env, capture_output=True, text=True, check=True
    )
    result = json.loads(child.stdout.strip().splitlines()[-1])
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    subprocess.run(
        [sys.executable, "-m", "pdg_pin", "bounds", "fourbar"], cwd=tree, env=env, capture_output=True, check=True
    )
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime
    result["cli"] = [time.perf_counter() - start, cpu]
    return result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--baseline", metavar="REV", help="a git revision to time beside this checkout")
    parser.add_argument("--runs", type=int, default=3, help="runs per tree (default 3)")
    parser.add_argument("--blas-threads", metavar="N", help="OPENBLAS_NUM_THREADS for the runs")
    args = parser.parse_args()
    env = dict(os.environ)
    if args.blas_threads:
        env["OPENBLAS_NUM_THREADS"] = args.blas_threads
    with tempfile.TemporaryDirectory() as tmp:
        trees = {"this checkout": ROOT}
        if args.baseline:
            trees = {args.baseline: _checkout(args.baseline, Path(tmp)), **trees}
        print(f"before: {_uptime()}")
        print(
            f"{'tree':14s} {'run':>3s}  {'pdg_pin [s]':>11s}  {'scipy.opt [s]':>13s}  {'set-up [s]':>11s}  "
            f"{'sampling [s]':>13s}  {'bounds [s]':>11s}  {'CLI [s]':>11s}   (wall / CPU; set-up includes both imports)"
        )
        values = {}
        for run in range(1, args.runs + 1):
            for label, tree in trees.items():
                r = _run(tree, env)
                values[label] = r["values"]
                print(
                    f"{label:14s} {run:3d}  {r['import'][0]:5.2f}/{r['import'][1]:5.2f}  "
                    f"{r['scipy'][0]:6.2f}/{r['scipy'][1]:6.2f}  {r['setup'][0]:5.2f}/{r['setup'][1]:5.2f}  "
                    f"{r['sampling'][0]:6.2f}/{r['sampling'][1]:6.2f}  {r['bounds'][0]:5.2f}/{r['bounds'][1]:5.2f}  "
                    f"{r['cli'][0]:5.2f}/{r['cli'][1]:5.2f}",
                    flush=True,
                )
        print(f"after:  {_uptime()}")
        for label, v in values.items():
            print(
                f"{label}: k_g = {v['k_g']:.10g}, k_gi = ({', '.join(f'{k:.10g}' for k in v['k_gi'])}), "
                f"lambda_min = {v['lambda_min']:.10g}, beta = {v['beta']:.10g}, k_c = {v['k_c']:.10g}"
            )


if __name__ == "__main__":
    main()
