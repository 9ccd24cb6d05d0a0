"""Every check of a set of gains in one report: :func:`check` -> :class:`CheckReport`.

The paper's conditions are alternative *sufficient* sets for the stability of PD+G:

- eqs. 27-28 (with eq. 21) prove it through the strict Lyapunov function V2 (Section III-B);
- eqs. 33-35 with eq. 38 (and eq. 21) through La Salle's invariance principle (Section
  III-C): ``kp_i > k_gi`` per joint and Kd below Kp.

Stability is *shown* when one whole set holds; :attr:`CheckReport.stability_shown_by`
names the first that does, in the order of :data:`STABILITY_SETS`:

1. ``"eqs. 33-35 + 38 (certified k_gi)"``: against the certified upper bounds k_gi_upper
   (``compute_bounds(robot, certify=True)``): a proof;
2. ``"eqs. 27-28"``: with k_c and beta as estimated (sampled + refined);
3. ``"eqs. 33-35 + 38 (best-found k_gi)"``: against the best-found k_gi, a lower estimate
   of the supremum. It counts only when the certified bounds were not computed: where
   they were, they supersede the estimate (a kp_i between the two is exactly the
   silent failure the certificate is there to catch).

The task checks say whether the gains fit the drives on a given task: the torque margin
(the simulated peak ``|tau_i|`` over the effort limit, at most 1; with the task's ramp and
control period; the run simulated as far as it can change the largest ratio, the rest
bounded by the loop's energy: :mod:`pdg_pin.analysis.peaks`) and the control period against :func:`pdg_pin.drives.control_rate.max_control_period`.
A check that cannot be computed has ``holds`` None ("not computed"); when what is missing
is an input, :attr:`Check.needs` names the parameter that would compute it (``qd`` for the
torque margin, ``control_period`` for the period). :attr:`CheckReport.passed` is True when
stability is shown *and every task check holds*: a task check not computed fails the report
(a deployment gate must not pass on what it did not check). A joint without an effort limit
is unlimited: its margin holds (its ratio is 0), and a robot with no limit at all passes
the torque check on a run that does not diverge. The certified check of eqs. 33-35 not
computed (no certificate) only takes its set out of the sufficient ones.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, cast

import numpy as np
from numpy.typing import NDArray

from ..bounds.compute import DynamicsBounds
from ..drives.actuators import effort_limits
from ..drives.control_rate import max_control_period
from ..exceptions import InputError, SimulationDiverged
from ..model.robot import Robot
from ..simulation.driver import DEFAULT_DT, DEFAULT_DURATION, DEFAULT_STEPS_PER_PERIOD, period_step
from ..simulation.steppers import DEFAULT_SCHEME
from ..tuning.gains import Gains, gain_vectors
from ..validation import joint_target, positive_number
from .peaks import peak_run, task_key
from .ramp import RampSearch

__all__ = ["STABILITY_SETS", "Check", "CheckReport", "check"]

#: Relative slack of a non-strict inequality met by construction (eq. 28 for Method 2's
#: kp = kd^2 / 2): rounding must not turn it false. The strict kp_i > k_gi has none.
_RTOL = 1e-12

#: The checks' names (the ``name`` of each :class:`Check`, in report order).
EQ21 = "eq. 21: Kp > 0 and Kd > 0"
EQ27 = "eq. 27: min(kd) >= sqrt(min(kp)) (1/2 + k_c + 3 beta)"
EQ28 = "eq. 28: min(kp) >= min(kd)^2 / 2"
EQ33_BEST = "eqs. 33-35: kp_i > k_gi (best-found)"
EQ33_CERTIFIED = "eqs. 33-35: kp_i > k_gi_upper (certified)"
EQ38 = "eq. 38: min(kd) <= min(kp) and max(kd) <= max(kp)"
TORQUE = "torque margin: max_i peak |tau_i| / effort_limit_i <= 1"
PERIOD = "control period <= max_control_period"
TASK_CHECKS = (TORQUE, PERIOD)

#: The sufficient sets of conditions, in the order they are tried (module docstring).
STABILITY_SETS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("eqs. 33-35 + 38 (certified k_gi)", (EQ21, EQ33_CERTIFIED, EQ38)),
    ("eqs. 27-28", (EQ21, EQ27, EQ28)),
    ("eqs. 33-35 + 38 (best-found k_gi)", (EQ21, EQ33_BEST, EQ38)),
)


@dataclass(frozen=True)
class Check:
    """One check: ``holds`` is whether ``value`` meets ``limit`` (None: not computed).

    Attributes:
        name: the inequality (see the module's constants, e.g. :data:`EQ21`).
        value: the left-hand side (units of the check), None when not computed.
        limit: the right-hand side, None when not computed.
        holds: True, False, or None when it could not be computed.
        detail: the numbers behind it, or why it was not computed.
        needs: the parameter of :func:`check` that would compute it (``"qd"``,
            ``"control_period"``), when it was not computed for want of it; else None.
    """

    name: str
    value: float | None
    limit: float | None
    holds: bool | None
    detail: str
    needs: str | None = None

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "value": self.value,
            "limit": self.limit,
            "holds": self.holds,
            "detail": self.detail,
            "needs": self.needs,
        }


@dataclass(frozen=True)
class CheckReport:
    """The report of :func:`check`.

    Attributes:
        robot: the robot's name.
        joint_names: the n tuned joints.
        checks: every check, in the order of the module's constants.
        stability_shown_by: the first sufficient set that holds wholly (module
            docstring), None when none does.
        passed: stability shown and every task check holding (computed).
    """

    robot: str
    joint_names: tuple[str, ...]
    checks: tuple[Check, ...]
    stability_shown_by: str | None
    passed: bool

    def __getitem__(self, name: str) -> Check:
        """The check named ``name``."""
        for c in self.checks:
            if c.name == name:
                return c
        raise KeyError(name)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: the keys of ``pdg check --json``."""
        return {
            "robot": self.robot,
            "joint_names": list(self.joint_names),
            "checks": [c.to_dict() for c in self.checks],
            "stability_sets": {name: list(members) for name, members in STABILITY_SETS},
            "stability_shown_by": self.stability_shown_by,
            "passed": self.passed,
        }


def check(
    robot: Robot,
    gains: Gains,
    *,
    bounds: DynamicsBounds,
    qd: Sequence[float] | NDArray[np.float64] | None = None,
    q0: Sequence[float] | NDArray[np.float64] | None = None,
    control_period: float | None = None,
    effort_limit: Sequence[float] | NDArray[np.float64] | None = None,
    ramp: float | RampSearch | None = None,
    duration: float = DEFAULT_DURATION,
    dt: float | None = None,
    scheme: str = DEFAULT_SCHEME,
    period_limit: float | None = None,
) -> CheckReport:
    """Check ``gains`` on ``robot``: the paper's conditions and the task's (module docstring).

    Args:
        robot: a :class:`pdg_pin.model.robot.Robot`.
        gains: its :class:`pdg_pin.tuning.gains.Gains` (tuned, or read back with
            :func:`pdg_pin.read_gains`); a zero or negative gain fails eq. 21 (and the
            task checks are then not computed).
        bounds: the robot's :class:`pdg_pin.bounds.compute.DynamicsBounds`; with certified upper
            bounds (``k_gi_upper``) when computed with ``certify=True``.
        qd, q0: the task (tuned coordinates (n,)); without qd the torque check is not
            computed, and the report does not pass.
        control_period: the controller's period [s]; without it the period check is not
            computed, and the report does not pass.
        effort_limit: as :func:`pdg_pin.drives.actuators.effort_limits` (None: the URDF's).
        ramp: the task's set-point ramp [s] (None: a step), or the
            :class:`pdg_pin.analysis.ramp.RampSearch` that found it: its run is the torque
            margin's when it was made for the same gains, task and numerics.
        duration, dt, scheme: the task's simulation (dt default: 1e-3 s, or the control
            period / DEFAULT_STEPS_PER_PERIOD with a control period).
        period_limit: :func:`pdg_pin.drives.control_rate.max_control_period` of the gains if
            already computed (else the gains' recorded ``max_control_period``, or computed
            with the seed of ``bounds`` when a control period is given).

    Raises:
        InputError: bounds or gains of other joints, a control period, dt or period limit
            that is not a number > 0, and whatever simulate refuses.
    """
    kp, kd = gain_vectors(robot, gains, positive=False)
    # checked here, under the caller's names (a bad period is not the simulation's dt)
    control_period = None if control_period is None else positive_number(control_period, "control_period")
    dt = None if dt is None else positive_number(dt, "dt")
    period_limit = None if period_limit is None else positive_number(period_limit, "period_limit")
    if dt is None and control_period is not None and qd is not None:
        period_step(control_period, duration)  # the step it sets, refused under the period's name
    if tuple(bounds.joint_names) != tuple(robot.joint_names):
        raise InputError(
            f"the {{parameter}} are for joints ({', '.join(bounds.joint_names)}), not "
            f"{robot.name}'s ({', '.join(robot.joint_names)})",
            parameter="bounds",
        )
    names = robot.joint_names
    upper = bounds.k_gi_upper
    checks = [
        Check(
            EQ21,
            float(min(kp.min(), kd.min())),
            0.0,
            bool(kp.min() > 0 and kd.min() > 0),
            f"min(kp) = {kp.min():.6g}, min(kd) = {kd.min():.6g} (value: the smaller)",
        ),
        *_lyapunov_v2(kp, kd, bounds),
        _gravity_margin(EQ33_BEST, kp, np.asarray(bounds.k_gi, dtype=float), "k_gi", names),
        (
            _gravity_margin(EQ33_CERTIFIED, kp, np.asarray(upper, dtype=float), "k_gi_upper", names)
            if upper is not None
            else Check(
                EQ33_CERTIFIED,
                None,
                None,
                None,
                "not computed: the bounds have no certified k_gi_upper (compute_bounds(robot, certify=True))",
            )
        ),
        _damping_below_stiffness(kp, kd),
    ]
    limits = effort_limits(robot, effort_limit)
    step = dt if dt is not None else (control_period / DEFAULT_STEPS_PER_PERIOD if control_period else DEFAULT_DT)
    if checks[0].holds:
        checks.append(
            _torque_margin(robot, gains, limits, qd, q0, ramp, control_period, duration, step, scheme, bounds)
        )
        checks.append(_period(robot, gains, control_period, period_limit, qd, bounds.seed))
    else:  # a loop with a zero or negative gain is not a PD+G controller: nothing to simulate
        why = "not computed: the gains are not all positive (eq. 21)"
        checks += [Check(TORQUE, None, None, None, why), Check(PERIOD, None, None, None, why)]
    by_name = {c.name: c for c in checks}
    shown_by = None
    for label, members in STABILITY_SETS:
        if members[1] == EQ33_BEST and upper is not None:
            continue  # the certificate supersedes the estimate
        if all(by_name[m].holds is True for m in members):
            shown_by = label
            break
    passed = shown_by is not None and all(by_name[name].holds is True for name in TASK_CHECKS)
    return CheckReport(robot.name, tuple(names), tuple(checks), shown_by, passed)


def _missing(name: str, what: str, parameter: str) -> Check:
    """A task check not computed for want of ``parameter``: it fails the report."""
    return Check(name, None, None, None, f"not computed: {what}; give {parameter}", needs=parameter)


def _lyapunov_v2(kp: NDArray[np.float64], kd: NDArray[np.float64], bounds: DynamicsBounds) -> list[Check]:
    if bounds.k_c is None or bounds.beta is None:
        why = "not computed: the bounds have no k_c or beta"
        return [Check(EQ27, None, None, None, why), Check(EQ28, None, None, None, why)]
    factor = 0.5 + bounds.k_c + 3.0 * bounds.beta
    need = math.sqrt(kp.min()) * factor
    return [
        Check(
            EQ27,
            float(kd.min()),
            float(need),
            bool(kd.min() >= need * (1 - _RTOL)),
            f"min(kd) = {kd.min():.6g}, sqrt(min(kp)) (1/2 + k_c + 3 beta) = {need:.6g} "
            f"(k_c = {bounds.k_c:.6g}, beta = {bounds.beta:.6g})",
        ),
        Check(
            EQ28,
            float(kp.min()),
            float(kd.min() ** 2 / 2),
            bool(kp.min() >= kd.min() ** 2 / 2 * (1 - _RTOL)),
            f"min(kp) = {kp.min():.6g}, min(kd)^2 / 2 = {kd.min() ** 2 / 2:.6g}",
        ),
    ]


def _gravity_margin(
    name: str, kp: NDArray[np.float64], kg: NDArray[np.float64], bound: str, joints: Sequence[str]
) -> Check:
    """kp_i > kg_i on every joint: value the smallest kp_i - kg_i [N m/rad], limit 0 (strict)."""
    margin = kp - kg
    worst = int(np.argmin(margin))
    return Check(
        name,
        float(margin[worst]),
        0.0,
        bool(np.all(margin > 0)),
        f"smallest kp_i - {bound} = {margin[worst]:.6g} on {joints[worst]} "
        f"(kp = {kp[worst]:.6g}, {bound} = {kg[worst]:.6g})",
    )


def _damping_below_stiffness(kp: NDArray[np.float64], kd: NDArray[np.float64]) -> Check:
    """Eq. 38's two inequalities as one: value max(min kd - min kp, max kd - max kp) <= 0."""
    value = max(kd.min() - kp.min(), kd.max() - kp.max())
    return Check(
        EQ38,
        float(value),
        0.0,
        bool(value <= 0),
        f"kd in [{kd.min():.6g}, {kd.max():.6g}], kp in [{kp.min():.6g}, {kp.max():.6g}] "
        "(value: the larger of min(kd) - min(kp) and max(kd) - max(kp))",
    )


def _torque_margin(
    robot: Robot,
    gains: Gains,
    limits: NDArray[np.float64],
    qd: Any,
    q0: Any,
    ramp: float | RampSearch | None,
    control_period: float | None,
    duration: float,
    dt: float,
    scheme: str,
    bounds: DynamicsBounds,
) -> Check:
    if qd is None:
        return _missing(TORQUE, "no task", "qd")
    search = ramp if isinstance(ramp, RampSearch) else None
    length: float | None = (search.duration or None) if search is not None else cast("float | None", ramp)
    x_d = joint_target(robot, qd, "qd")
    x_0 = np.zeros(robot.n) if q0 is None else joint_target(robot, q0, "q0")
    key = task_key(gains, x_d, x_0, length, duration, dt, scheme, control_period, limits)
    try:
        if search is not None and search.run is not None and search.run.task == key:
            run = search.run  # the search's own run of this ramp: the same run
        else:
            run = peak_run(
                robot,
                gains,
                qd=x_d,
                q0=x_0,
                ramp=length,
                duration=duration,
                dt=dt,
                scheme=scheme,
                control_period=control_period,
                effort_limit=limits,
                bounds=bounds,
            )
    except SimulationDiverged as exc:
        return Check(TORQUE, None, 1.0, False, f"the task's run diverged at t = {exc.time:.4g} s")
    peak = run.peak_tau
    ratio = peak / limits  # 0 where unlimited
    how = ("step from q0 to qd" if length is None else f"{length:g} s ramp to qd") + (
        f", control period {control_period:g} s" if control_period is not None else ""
    )
    span = (
        f"{run.duration:g} s"
        if not run.cut
        else f"{run.duration:g} s: simulated to {run.simulated:.3g} s, the rest bounded by the energy V1"
    )
    if not np.isfinite(limits).any():
        return Check(
            TORQUE,
            0.0,
            1.0,
            True,
            f"no joint of {robot.name} has an effort limit: every joint is "
            f"unlimited (largest peak {peak.max():.4g}; {how}, {span})",
        )
    worst = int(np.argmax(ratio))
    return Check(
        TORQUE,
        float(ratio[worst]),
        1.0,
        bool(ratio[worst] <= 1.0),
        f"{robot.joint_names[worst]} peaks at {peak[worst]:.4g} against {limits[worst]:.4g} ({how}, {span})",
    )


def _period(robot: Robot, gains: Gains, control_period: float | None, limit: float | None, qd: Any, seed: int) -> Check:
    if control_period is None:
        return _missing(PERIOD, "no control period", "control_period")
    if limit is None:
        limit = gains.max_control_period  # recorded by read_gains
    if limit is None:
        limit = max_control_period(robot, gains, seed=seed)
    at_qd = "" if qd is None else f"; linearised at qd: {max_control_period(robot, gains, at=qd):.4g} s"
    return Check(
        PERIOD,
        float(control_period),
        float(limit),
        bool(control_period <= limit),
        f"the sampled loop linearised at the worst-case inertia of the joint box is stable up to {limit:.4g} s{at_qd}",
    )
