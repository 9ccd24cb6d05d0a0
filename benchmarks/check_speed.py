"""``pdg check`` with a task, ``--ramp auto`` and ``--control-period`` on 7-joint arms: this
checkout's code beside an earlier revision's (default ``main``), in one run.

The earlier revision is exported with ``git archive`` into a temporary directory and run
from there (its ``pdg_pin`` first on ``PYTHONPATH``); the two are run interleaved, each
command in a fresh process (imports included, as a user runs it), ``--quiet``. Each run is
listed with the load average of the minute before it and its CPU time (user + system, less
sensitive than the wall time to the other tenants of a shared machine); the summary gives
the median and the spread (min-max) of the wall times, the median CPU time, and the verdict lines of both (the torque margin and the
ramp), which must agree. The arms: panda (as example-robot-data ships it, its fingers locked:
7 joints) and, with ``--pybullet-data DIR`` (pybullet's ``pybullet_data`` folder), kuka_iiwa.

Run: ``nice -n 10 python benchmarks/check_speed.py [--repeats 3] [--old main]
[--pybullet-data DIR]`` (a few minutes: the earlier code takes tens of seconds a run).
"""

from __future__ import annotations

import argparse
import os
import re
import resource
import statistics
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

CHECKOUT = Path(__file__).resolve().parent.parent

PANDA = [
    "panda",
    "--lock",
    "panda_finger_joint1",
    "--method",
    "4",
    "--q0",
    "0",
    "0",
    "0",
    "-1.5",
    "0",
    "1.5",
    "0",
    "--qd",
    "0.5",
    "-0.5",
    "0.3",
    "-2.0",
    "0.2",
    "2.0",
    "0.5",
    "--ramp",
    "auto",
    "--control-period",
    "0.00048",
]
IIWA = [
    "{data}/kuka_iiwa/model.urdf",
    "--method",
    "4",
    "--qd",
    "0.5",
    "1.0",
    "0.5",
    "-1.0",
    "0.3",
    "0.5",
    "0",
    "--ramp",
    "auto",
    "--control-period",
    "0.0008",
]


def export_revision(revision: str, into: Path) -> Path:
    """The tree of ``revision`` (its pdg_pin package) extracted into ``into``."""
    archive = into / "old.tar"
    with archive.open("wb") as out:
        subprocess.run(["git", "-C", str(CHECKOUT), "archive", revision, "pdg_pin"], stdout=out, check=True)
    with tarfile.open(archive) as tar:
        tar.extractall(into, filter="data")
    return into


def run(source: Path, arguments: list[str]) -> tuple[float, float, float, str]:
    """(wall time [s], CPU time of the process [s], the load average before, the report's
    torque and ramp lines)."""
    env = {**os.environ, "PYTHONPATH": str(source)}
    load = os.getloadavg()[0]
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    start = time.perf_counter()
    done = subprocess.run(
        [sys.executable, "-m", "pdg_pin", "check", *arguments, "--quiet"],
        env=env,
        capture_output=True,
        text=True,
        cwd=source,
    )
    seconds = time.perf_counter() - start
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    if done.returncode not in (0, 1):
        raise RuntimeError(f"pdg check failed ({done.returncode}): {done.stderr[-500:]}")
    lines = [line.strip() for line in done.stdout.splitlines() if "torque margin" in line or "task ramp" in line]
    return seconds, cpu, load, " | ".join(lines)


def _verdict(line: str) -> str:
    """The torque margin's value and joint, and the ramp, from a report's lines."""
    value = re.search(r"torque margin: .*?\(value ([0-9.e+-]+)", line)
    joint = re.search(r"\): (\S+) peaks at", line)
    ramp = re.search(r"task ramp: ([0-9.e+-]+) s", line)
    return (
        f"margin {value.group(1) if value else '?'} on {joint.group(1) if joint else '?'}, "
        f"ramp {ramp.group(1) if ramp else '-'} s"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--old", default="main", help="the earlier revision (default main)")
    parser.add_argument("--pybullet-data", metavar="DIR", help="pybullet's pybullet_data folder (kuka_iiwa)")
    args = parser.parse_args()
    arms = [("panda", PANDA)]
    if args.pybullet_data:
        arms.append(("kuka_iiwa", [a.format(data=args.pybullet_data) for a in IIWA]))
    with tempfile.TemporaryDirectory() as tmp:
        old = export_revision(args.old, Path(tmp))
        sources = [(f"{args.old} ({_commit(args.old)})", old), (f"this checkout ({_commit('HEAD')})", CHECKOUT)]
        print(f"python {sys.version.split()[0]}, {os.cpu_count()} cores")
        rows = []
        for arm, arguments in arms:
            times: dict[str, list[tuple[float, float, float]]] = {label: [] for label, _ in sources}
            verdicts: dict[str, str] = {}
            for repeat in range(args.repeats):
                for label, source in sources:
                    seconds, cpu, load, line = run(source, arguments)
                    times[label].append((seconds, cpu, load))
                    verdicts[label] = _verdict(line)
                    print(
                        f"  {arm} run {repeat + 1} {label}: {seconds:.2f} s wall, {cpu:.2f} s CPU (load {load:.2f}); "
                        f"{verdicts[label]}",
                        flush=True,
                    )
            for label, _ in sources:
                walls = [s for s, _, _ in times[label]]
                cpus = [c for _, c, _ in times[label]]
                loads = [f"{load:.1f}" for _, _, load in times[label]]
                rows.append(
                    (
                        arm,
                        label,
                        statistics.median(walls),
                        min(walls),
                        max(walls),
                        statistics.median(cpus),
                        ", ".join(loads),
                        verdicts[label],
                    )
                )
        command = "pdg check " + " ".join(PANDA) + " --quiet"
        print(f"\ncommand (panda): {command}")
        if args.pybullet_data:
            print(
                "command (kuka_iiwa): pdg check PYBULLET_DATA/kuka_iiwa/model.urdf " + " ".join(IIWA[1:]) + " --quiet"
            )
        print("\n| arm | code | median wall [s] | spread [s] | median CPU [s] | load (1 min) per run | verdict |")
        print("|---|---|---|---|---|---|---|")
        for arm, label, median, low, high, cpu, loads, verdict in rows:
            print(f"| {arm} | {label} | {median:.2f} | {low:.2f}-{high:.2f} | {cpu:.2f} | {loads} | {verdict} |")


def _commit(revision: str) -> str:
    return subprocess.run(
        ["git", "-C", str(CHECKOUT), "rev-parse", "--short", revision], capture_output=True, text=True, check=True
    ).stdout.strip()


if __name__ == "__main__":
    main()
