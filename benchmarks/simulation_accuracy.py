"""Accuracy and cost of the simulator's schemes on the paper's 8 runs, against DOP853.

    python benchmarks/simulation_accuracy.py [--dt 1e-3]

For planar2 and planar6 under Methods 1-4 (Tables 3 and 5, q0 = 0, 10 s), prints the
relative error of L2[q~], ||tau|| RMS and ||tau|| mean of each scheme against scipy's
DOP853 at rtol 1e-10 (the reference of tests/simulation/test_simulation.py), and the wall time.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))

from _reference import reference_trajectory

from pdg_pin import compute_bounds, evaluate, load_robot, simulate, tune
from pdg_pin.paper import EXPERIMENTS
from pdg_pin.simulation.steppers import SCHEMES

REF_RTOL, REF_ATOL = 1e-10, 1e-12


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--dt", type=float, default=1e-3)
    args = parser.parse_args()
    print(f"dt = {args.dt:g} s; relative error against DOP853 (rtol {REF_RTOL:g}) in %")
    print(f"{'run':12s} {'scheme':14s} {'L2[q~]':>9s} {'tau RMS':>9s} {'tau mean':>9s} {'time [ms]':>10s}")
    worst = {s: 0.0 for s in SCHEMES}
    for exp in (EXPERIMENTS["planar2"], EXPERIMENTS["planar6"]):  # the DOP853 twin integrates open chains only
        robot = load_robot(exp.robot)
        bounds = compute_bounds(robot)
        for setup in exp.methods:
            gains = tune(robot, setup.rule, bounds=bounds)
            ref = evaluate(
                reference_trajectory(
                    robot, gains, qd=exp.qd, q0=exp.q0, duration=exp.duration, dt=args.dt, rtol=REF_RTOL, atol=REF_ATOL
                )
            )
            for scheme in SCHEMES:
                start = time.perf_counter()
                traj = simulate(robot, gains, qd=exp.qd, q0=exp.q0, duration=exp.duration, dt=args.dt, scheme=scheme)
                elapsed = time.perf_counter() - start
                m = evaluate(traj)
                errors = [abs(getattr(m, k) / getattr(ref, k) - 1) * 100 for k in ("l2_error", "tau_rms", "tau_mean")]
                worst[scheme] = max(worst[scheme], *errors)
                print(
                    f"{exp.name + ' M' + str(setup.method):12s} {scheme:14s} "
                    + " ".join(f"{e:9.4f}" for e in errors)
                    + f" {elapsed * 1e3:10.1f}"
                )
    for scheme, value in worst.items():
        print(f"worst relative error, {scheme}: {value:.4f} %")


if __name__ == "__main__":
    main()
