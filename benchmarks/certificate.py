#!/usr/bin/env python3
"""The certificate of k_gi on third-party arms: every row's gap, and its cost against
the default bounds.

    python benchmarks/certificate.py [--repeats 3] [--write]

For each arm (as a user loads it: panda with its mimic fingers; the pybullet arms from
their inertial-only copies in tests/corpus/arms): ``compute_bounds(robot)`` (default
settings, every quantity) and ``compute_bounds(robot, certify=True)`` (the same search,
then the certificate), each ``--repeats`` times, interleaved. Printed per arm: the rows
(n), how many carry load (k_gi >= 1e-3 k_g), k_g best and certified, the largest gap
(upper - best) / upper over the loaded rows and its joint, the largest excess of a row
below the floor (upper - best, against its slack 0.9e-5 k_g), the wall times (median of
the runs), their ratio, the ratio of process (CPU) times (steadier beside other jobs),
the cells and ``certificate_complete``; then every arm's rows. The load average
(``uptime``) before and after and the command are printed too. ``--write`` replaces the
table between the markers in docs/bounds.md.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from pdg_pin import PdgWarning, compute_bounds, load_robot  # noqa: E402
from pdg_pin.bounds.certify import DEFAULT_FLOOR, DEFAULT_TOLERANCE  # noqa: E402

CORPUS = ROOT / "tests" / "corpus" / "arms"
#: (label, what load_robot is given).
ARMS = [
    ("ur5", "ur5"),
    ("panda (as loaded)", "panda"),
    ("pybullet kuka_iiwa", str(CORPUS / "pybullet_kuka_iiwa.urdf")),
    ("pybullet xarm6", str(CORPUS / "pybullet_xarm6.urdf")),
    ("ur3", "ur3"),
    ("ur10", "ur10"),
    ("z1", "z1"),
    ("kinova", "kinova"),
    ("bravo7_no_ee", "bravo7_no_ee"),
    ("xarm7", "xarm7"),
    ("talos_arm", "talos_arm"),
]
LOADED = 1e-3
BEGIN, END = "<!-- certificate table: benchmarks/certificate.py -->", "<!-- end of certificate table -->"


def _timed(function):
    wall, cpu = time.perf_counter(), time.process_time()
    result = function()
    return result, time.perf_counter() - wall, time.process_time() - cpu


def _uptime() -> str:
    try:
        return subprocess.run(["uptime"], capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "load average: " + ", ".join(f"{v:.2f}" for v in os.getloadavg())


def measure(label: str, spec: str, repeats: int) -> dict:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PdgWarning)
        robot = load_robot(spec)
    compute_bounds(robot, samples=64, quantities={"k_g"})  # warm the caches
    default_wall, default_cpu, cert_wall, cert_cpu = [], [], [], []
    certified = None
    for _ in range(repeats):
        _, wall, cpu = _timed(lambda: compute_bounds(robot))
        default_wall.append(wall)
        default_cpu.append(cpu)
        certified, wall, cpu = _timed(lambda: compute_bounds(robot, certify=True))
        cert_wall.append(wall)
        cert_cpu.append(cpu)
    b = certified
    assert b is not None and b.k_gi is not None and b.k_gi_upper is not None and b.k_g is not None
    loaded = b.k_gi >= LOADED * b.k_g
    gap = np.where(b.k_gi_upper > 0, (b.k_gi_upper - b.k_gi) / np.where(b.k_gi_upper > 0, b.k_gi_upper, 1.0), 0.0)
    worst = int(np.flatnonzero(loaded)[np.argmax(gap[loaded])])
    excess = (b.k_gi_upper - b.k_gi)[~loaded]
    return {
        "label": label,
        "n": b.n,
        "loaded": int(loaded.sum()),
        "k_g": b.k_g,
        "k_g_upper": b.k_g_upper,
        "gap": float(gap[worst]),
        "worst": b.joint_names[worst],
        "excess": float(excess.max(initial=0.0)),
        "slack": DEFAULT_TOLERANCE * DEFAULT_FLOOR * b.k_g,
        "default": statistics.median(default_wall),
        "certified": statistics.median(cert_wall),
        "ratio": statistics.median(cert_wall) / statistics.median(default_wall),
        "cpu_ratio": statistics.median(cert_cpu) / statistics.median(default_cpu),
        "cells": b.certify_cells,
        "complete": b.certificate_complete,
        "rows": [
            (name, float(best), float(upper), float(g))
            for name, best, upper, g in zip(b.joint_names, b.k_gi, b.k_gi_upper, gap)
        ],
    }


def table(results: list[dict]) -> str:
    lines = [
        "| arm | rows (loaded) | k_g best | k_g certified | largest gap, loaded rows | below floor: upper - best "
        "(slack) | default [s] | certified [s] | ratio | CPU ratio | cells | complete |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in results:
        lines.append(
            f"| {r['label']} | {r['n']} ({r['loaded']}) | {r['k_g']:.6g} | {r['k_g_upper']:.6g} | "
            f"{100 * r['gap']:.2f} % ({r['worst']}) | {r['excess']:.2g} ({r['slack']:.2g}) | {r['default']:.2f} | "
            f"{r['certified']:.2f} | {r['ratio']:.1f} | {r['cpu_ratio']:.1f} | {r['cells']} | "
            f"{'yes' if r['complete'] else 'no'} |"
        )
    return "\n".join(lines)


def rows(results: list[dict]) -> str:
    out = []
    for r in results:
        out.append(
            f"**{r['label']}**: "
            + "; ".join(f"{name} {best:.6g} / {upper:.6g} ({100 * g:.2f} %)" for name, best, upper, g in r["rows"])
        )
    return "\n\n".join(out)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--write", action="store_true", help="write the table into docs/bounds.md")
    args = parser.parse_args()
    command = "python benchmarks/certificate.py " + " ".join(sys.argv[1:])
    before = _uptime()
    results = []
    for label, spec in ARMS:
        results.append(measure(label, spec, args.repeats))
        print(table(results[-1:]).splitlines()[-1], flush=True)
    after = _uptime()
    text = "\n".join(
        [
            f"`{command.strip()}` (median of {args.repeats} interleaved runs of each; load before: `{before}`; "
            f"after: `{after}`):",
            "",
            table(results),
            "",
            "Every row, k_gi best / certified (gap):",
            "",
            rows(results),
        ]
    )
    print()
    print(text)
    if args.write:
        path = ROOT / "docs" / "bounds.md"
        doc = path.read_text(encoding="utf-8")
        head, rest = doc.split(BEGIN, 1)
        _, tail = rest.split(END, 1)
        path.write_text(head + BEGIN + "\n" + text + "\n" + END + tail, encoding="utf-8")


if __name__ == "__main__":
    main()
