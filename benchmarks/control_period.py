"""How tight is max_control_period? The predicted limit of each gain set beside
the simulated period at which its task stops converging (final error > 1e-2 rad after the
run, or diverged), found by bisection on the simulations to 1 %.

    python benchmarks/control_period.py

Tasks: planar2 Method 4 and planar6 Method 1 (eq. 29) on the paper's set points from rest
at 0; ur5 Method 4 on the set point (0.5, -1.0, 1.2, 0, 0.5, 0) and on a task
ending at the box's worst posture (a start 0.1 rad away on every joint). planar6's eq. 29
loop takes minutes to converge even in continuous time, so it "converges" when the sampled
run stays within 1e-3 rad of the continuous one over 20 ms.
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from pdg_pin import PdgWarning, SimulationDiverged, evaluate, load_robot, simulate, tune
from pdg_pin.drives.control_rate import max_control_period, worst_posture

STEPS_PER_PERIOD = 20
CONVERGED = 1e-2


def _converges(robot, gains, period, *, qd, q0, duration, reference=None):
    steps = STEPS_PER_PERIOD if reference is None else 10
    try:
        run = simulate(
            robot,
            gains,
            qd=qd,
            q0=q0,
            duration=duration,
            dt=period / steps,
            control_period=period,
            check_stability=False,
        )
    except SimulationDiverged:
        return False
    if reference is not None:
        continuous = simulate(robot, gains, qd=qd, q0=q0, duration=duration, dt=period / steps)
        return bool(np.abs(run.x[-1] - continuous.x[-1]).max() < 1e-3)
    return evaluate(run).final_error < CONVERGED


def threshold(robot, gains, low, high, **task):
    """The period where the task stops converging, bisected in [low, high] to 1 %."""
    assert _converges(robot, gains, low, **task) and not _converges(robot, gains, high, **task)
    while high - low > 0.01 * high:
        middle = math.sqrt(low * high)
        low, high = (middle, high) if _converges(robot, gains, middle, **task) else (low, middle)
    return low, high


def main():
    warnings.simplefilter("ignore", PdgWarning)
    rows = []
    planar2 = load_robot("planar2")
    g = tune(planar2, 4)
    limit = max_control_period(planar2, g)
    task = {"qd": (math.pi / 3, math.pi / 4), "q0": (0.0, 0.0), "duration": 10.0}
    rows.append(
        (
            "planar2 M4, Table 3's task",
            limit,
            max_control_period(planar2, g, at=task["qd"]),
            threshold(planar2, g, 0.9 * limit, 4 * limit, **task),
        )
    )
    ur5 = load_robot("ur5")
    g = tune(ur5, 4)
    limit, worst = worst_posture(ur5, g)
    task = {"qd": (0.5, -1.0, 1.2, 0.0, 0.5, 0.0), "q0": None, "duration": 10.0}
    rows.append(
        (
            "ur5 M4, the reference task",
            limit,
            max_control_period(ur5, g, at=task["qd"]),
            threshold(ur5, g, 0.9 * limit, 4 * limit, **task),
        )
    )
    task = {"qd": worst, "q0": worst - 0.1, "duration": 10.0}
    rows.append(
        ("ur5 M4, ending at the worst posture", limit, limit, threshold(ur5, g, 0.9 * limit, 4 * limit, **task))
    )
    planar6 = load_robot("planar6")
    g = tune(planar6, 1, kp=[450, 300, 200, 100, 50, 25])
    limit = max_control_period(planar6, g)
    task = {
        "qd": (math.pi / 4, math.pi / 6, math.pi / 2, 0.0, math.pi / 3, math.pi / 3),
        "q0": None,
        "duration": 0.02,
        "reference": True,
    }
    rows.append(
        (
            "planar6 M1 (eq. 29), the paper's task",
            limit,
            max_control_period(planar6, g, at=task["qd"]),
            threshold(planar6, g, 0.9 * limit, 4 * limit, **task),
        )
    )
    print(f"{'gains, task':40s} {'max_control_period':>19s} {'limit at qd':>12s} {'stops converging in':>24s}")
    for name, limit, at_qd, (low, high) in rows:
        print(
            f"{name:40s} {limit * 1e3:16.4g} ms {at_qd * 1e3:9.4g} ms   [{low * 1e3:.4g}, {high * 1e3:.4g}] ms "
            f"({high / limit:.2f}x)"
        )


if __name__ == "__main__":
    main()
