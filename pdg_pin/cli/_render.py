"""Text output of the ``pdg`` commands (what ``--json`` replaces)."""

from __future__ import annotations

from ..analysis.metrics import Metrics
from ..bounds.compute import DynamicsBounds
from ..simulation.trajectory import Trajectory
from ..tuning.gains import Gains


def print_bounds(b: DynamicsBounds) -> None:
    """The bounds as text (the CLI computes every quantity: none is None here)."""
    if b.k_gi is None or b.inertia_max is None:
        raise ValueError("print_bounds needs bounds with every quantity")
    print(f"{b.robot}: {b.n} joints, bounds over the joint range")
    print(
        f"  ({b.samples} random configurations, seed {b.seed}"
        f"{', refined' if b.refined else ''}; suprema are lower estimates)"
    )
    print(
        f"  lambda_min = {b.lambda_min:.6g} kg m^2   beta = {b.beta:.6g} kg m^2   "
        f"k_c = {b.k_c:.6g}   k_g = {b.k_g:.6g} N m/rad"
    )
    width = max(len(name) for name in b.joint_names)
    if b.k_gi_upper is None or b.k_gi_gap is None:
        print(f"  {'joint':{width}s}  {'k_gi [N m/rad]':>15s}  {'max M_ii':>10s}")
        for name, kgi, inertia in zip(b.joint_names, b.k_gi, b.inertia_max):
            print(f"  {name:{width}s}  {kgi:15.6g}  {inertia:10.4g}")
        return
    print(
        f"  certified: k_g <= {b.k_g_upper:.6g} N m/rad (branch and bound, {b.certify_seconds:.2f} s, "
        f"{b.certify_cells} cells)"
    )
    options = b.certify_options
    if options is not None:
        slack = options.tolerance * options.floor * (b.k_g or 0.0)
        print(
            f"  tolerance: gap <= {options.tolerance:.3g} per row; rows below {options.floor:g} k_g: "
            f"certified - best <= {slack:.3g} N m/rad"
        )
    if not b.certificate_complete and b.k_gi_open is not None:
        open_rows = ", ".join(
            f"{name} by {amount:.3g} N m/rad" for name, amount in zip(b.joint_names, b.k_gi_open) if amount > 0
        )
        print(f"  cell budget spent before every row's tolerance: open {open_rows} (raise --certify-max-cells)")
    print(f"  {'joint':{width}s}  {'k_gi best':>12s}  {'certified':>12s}  {'gap':>8s}  {'max M_ii':>10s}")
    for name, kgi, upper, gap, inertia in zip(b.joint_names, b.k_gi, b.k_gi_upper, b.k_gi_gap, b.inertia_max):
        print(f"  {name:{width}s}  {kgi:12.6g}  {upper:12.6g}  {gap:8.3%}  {inertia:10.4g}")
    print("  gap = (certified - best) / certified")


def print_gains(g: Gains) -> None:
    alpha = f", alpha = {g.alpha:g}" if g.alpha is not None else ""
    print(f"Method {g.method} ({g.equation}{alpha})")
    width = max(len(name) for name in g.joint_names)
    print(f"  {'joint':{width}s}  {'kp':>12s}  {'kd':>12s}")
    for name, kp, kd in zip(g.joint_names, g.kp, g.kd):
        mark = "  (floored)" if name in g.floored else ""
        print(f"  {name:{width}s}  {kp:12.6g}  {kd:12.6g}{mark}")
    print("Conditions:")
    for c in g.conditions:
        print(f"  [{'ok' if c.holds else 'NO'}] {c.name}: {c.detail}")
    for note in g.notes:
        print(f"  [floor] {note}")


def print_metrics(traj: Trajectory, m: Metrics) -> None:
    names = traj.joint_names
    print(f"Simulated {traj.duration:g} s in {traj.steps} steps of {traj.dt:g} s ({traj.scheme})")
    print(
        f"  L2[q~] = {m.l2_error:.6g} rad   ||tau|| RMS = {m.tau_rms:.6g}   mean = {m.tau_mean:.6g} N m   "
        f"final ||q~|| = {m.final_error:.3g} rad"
    )
    width = max(len(n) for n in names)
    print(f"  {'joint':{width}s}  {'q_final':>10s}  {'overshoot %':>11s}  {'settling s':>10s}  {'peak |tau|':>10s}")
    for i, name in enumerate(names):
        o, s = m.overshoot_percent[i], m.settling_time[i]
        print(
            f"  {name:{width}s}  {traj.x[-1, i]:10.5g}  {'-' if o is None else f'{o:.3g}':>11s}  "
            f"{'-' if s is None else f'{s:.4g}':>10s}  {m.peak_tau[i]:10.4g}"
        )
    if m.saturated_time.any():
        at = "at" if traj.saturated else "at or beyond"
        print(
            f"  time {at} the effort limit [s]: "
            + ", ".join(f"{name} {v:.4g}" for name, v in zip(names, m.saturated_time) if v > 0)
        )
