"""pdg_pin's PD+G simulator against the same closed loop in MuJoCo, side by side.

    python benchmarks/simulation_vs_mujoco.py [--repeats 5] [--batch 64] [--threads 2]

(a) one 10 s rollout of ur5 at 1 kHz: ``pdg_pin.simulate`` against a Python loop over
    ``mujoco.mj_step`` with the PD torque in ``qfrc_applied`` and gravity compensation
    compiled in (body ``gravcomp = 1``), on the same URDF (meshes stripped: MuJoCo cannot
    read them, and no contact is involved). Compared twice: both recording q, qdot and
    the applied torque (PD + gravity compensation) at every step (pdg_pin's timing
    includes reading ``Trajectory.tau``, which computes the trace), and both recording
    states only.
(b) 64 rollouts x 10 000 steps from different starts: ``pdg_pin.simulate_batch`` against
    ``mujoco.rollout`` (PD as position actuators kp, kv; gravcomp as above), both with
    ``--threads`` workers (pdg_pin: processes, each stepping whole rollouts; MuJoCo:
    threads, each stepping whole rollouts, its pool kept between calls). ``mujoco.rollout``
    returns states; the like-for-like ratio is pdg_pin's states-only time. The time with
    the torque traces of all 64 rollouts read as well is printed beside it.

Same physics on both sides: no joint damping, armature, friction, limits, torque clamps or contacts in
MuJoCo (Pinocchio's ABA has none), timestep 1e-3, MuJoCo's Euler integrator (semi-implicit
Euler, like pdg_pin's default scheme except that pdg_pin takes Kd implicitly).
Times are the best of ``--repeats`` interleaved runs (the machine is shared); the load
average is printed before and after each part, and (b) prints the CPU time both sides
used (of every process and thread), which the load changes much less than the wall time. The script prints the ratios; it asserts
nothing.
"""

from __future__ import annotations

import argparse
import os
import re
import resource
import time
from pathlib import Path

import numpy as np
from _common import best_of, ur5_method4

import pdg_pin
from pdg_pin import simulate, simulate_batch

DT = 1e-3  # [s], 1 kHz
DURATION = 10.0  # [s]
STEPS = round(DURATION / DT)
SEED = 0


def mujoco_model(robot, kp=None, kv=None):
    """MuJoCo model of the robot's URDF (meshes stripped), gravity compensated; with
    position actuators (kp, kv) when given."""
    import mujoco

    text = re.sub(r"<(visual|collision)\b.*?</\1>", "", robot.urdf.text, flags=re.S)
    spec = mujoco.MjSpec.from_string(text)
    for body in spec.bodies:
        body.gravcomp = 1.0
    spec.option.timestep = DT
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_EULER
    spec.option.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONSTRAINT  # no limits, no contacts
    if kp is not None:
        for name, p, v in zip(robot.joint_names, kp, kv):
            act = spec.add_actuator()
            act.target = name
            act.trntype = mujoco.mjtTrn.mjTRN_JOINT
            act.gaintype = mujoco.mjtGain.mjGAIN_FIXED
            act.biastype = mujoco.mjtBias.mjBIAS_AFFINE
            act.gainprm[0] = p
            act.biasprm[0], act.biasprm[1], act.biasprm[2] = 0.0, -p, -v
    model = spec.compile()
    model.dof_damping[:] = 0.0
    model.dof_armature[:] = 0.0
    model.dof_frictionloss[:] = 0.0
    model.jnt_actfrclimited[:] = 0  # MuJoCo turns URDF effort limits into actuator clamps; ABA has none
    return model


def mujoco_loop(model, data, kp, kd, qd, q0, *, record_torque=True):
    """The PD+G loop in Python over mj_step; returns (q, qdot, tau) of every step."""
    import mujoco

    mujoco.mj_resetData(model, data)
    data.qpos[:] = q0
    q_rec = np.empty((STEPS + 1, model.nv))
    v_rec = np.empty((STEPS + 1, model.nv))
    tau_rec = np.empty((STEPS + 1, model.nv))
    qpos, qvel, applied, gravcomp = data.qpos, data.qvel, data.qfrc_applied, data.qfrc_gravcomp
    for k in range(STEPS):
        applied[:] = kp * (qd - qpos) - kd * qvel
        q_rec[k], v_rec[k] = qpos, qvel
        mujoco.mj_step(model, data)
        if record_torque:  # mj_step computed the gravity compensation of the state it started from
            np.add(applied, gravcomp, out=tau_rec[k])
    q_rec[STEPS], v_rec[STEPS] = qpos, qvel
    if record_torque:
        mujoco.mj_forward(model, data)
        tau_rec[STEPS] = kp * (qd - qpos) - kd * qvel + gravcomp
    return q_rec, v_rec, tau_rec


def cpu_seconds() -> float:
    """CPU time [s] of this process (all its threads) and of its finished child processes."""
    own, children = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def with_cpu(function, record):
    """``function`` appending (wall time, CPU time) [s] of each call to ``record``."""

    def timed():
        start, start_cpu = time.perf_counter(), cpu_seconds()
        result = function()
        record.append((time.perf_counter() - start, cpu_seconds() - start_cpu))
        return result

    return timed


def load() -> str:
    """The machine's load average over 1, 5 and 15 minutes."""
    return "load average " + ", ".join(f"{x:.2f}" for x in os.getloadavg())


def main() -> None:
    import mujoco
    from mujoco import rollout

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--batch", type=int, default=64)
    parser.add_argument("--threads", type=int, default=2)
    args = parser.parse_args()

    robot, gains = ur5_method4()
    rng = np.random.default_rng(SEED)
    qd = rng.uniform(-1.0, 1.0, robot.n)
    q0 = np.zeros(robot.n)
    print(f"ur5, Method 4 gains kp = {np.round(gains.kp, 3).tolist()}, kd = {np.round(gains.kd, 3).tolist()}")
    print(f"pdg_pin from {Path(pdg_pin.__file__).parent}")
    print(
        f"pin {__import__('pinocchio').__version__}, mujoco {mujoco.__version__}, {args.repeats} repeats, best time;"
        f" {os.cpu_count()} cores, {load()}"
    )

    # (a) one rollout
    model = mujoco_model(robot)
    data = mujoco.MjData(model)

    def run_pdg(with_torque):
        traj = simulate(robot, gains, qd=qd, q0=q0, duration=DURATION, dt=DT)
        if with_torque:
            _ = traj.tau  # computes the trace
        return traj

    (t_pin, t_mj, t_pin_state, t_mj_state), (traj, (q_mj, _, tau_mj), _, _) = best_of(
        args.repeats,
        lambda: run_pdg(True),
        lambda: mujoco_loop(model, data, gains.kp, gains.kd, qd, q0),
        lambda: run_pdg(False),
        lambda: mujoco_loop(model, data, gains.kp, gains.kd, qd, q0, record_torque=False),
    )
    gap = np.abs(traj.q - q_mj).max()
    tau_gap = np.abs(traj.tau - tau_mj).max() / np.abs(tau_mj).max()
    print(f"\n(a) one 10 s rollout at 1 kHz ({STEPS} steps); after it: {load()}")
    print(
        f"  q, qdot, tau:  pdg_pin.simulate {t_pin * 1e3:7.1f} ms   MuJoCo mj_step loop {t_mj * 1e3:7.1f} ms"
        f"   ratio pdg/MuJoCo = {t_pin / t_mj:.2f}"
    )
    print(
        f"  q, qdot only:  pdg_pin.simulate {t_pin_state * 1e3:7.1f} ms   MuJoCo mj_step loop {t_mj_state * 1e3:7.1f} ms"
        f"   ratio pdg/MuJoCo = {t_pin_state / t_mj_state:.2f}"
    )
    print(
        f"  largest |q_pdg - q_mujoco| over the run: {gap:.2e} rad (implicit vs explicit damping);"
        f" largest tau gap {tau_gap:.1e} of max |tau|"
    )

    # (b) batched rollouts
    starts = rng.uniform(-1.0, 1.0, (args.batch, robot.n))
    act_model = mujoco_model(robot, gains.kp, gains.kd)
    datas = [mujoco.MjData(act_model) for _ in range(args.threads)]
    spec_state = mujoco.mjtState.mjSTATE_FULLPHYSICS
    nstate = mujoco.mj_stateSize(act_model, spec_state)
    initial = np.empty((args.batch, nstate))
    for b in range(args.batch):
        mujoco.mj_resetData(act_model, datas[0])
        datas[0].qpos[:] = starts[b]
        mujoco.mj_getState(act_model, datas[0], initial[b], spec_state)
    control = np.tile(qd, (args.batch, 1, 1))
    state_out = np.empty((args.batch, STEPS, nstate))

    def run_mujoco():
        return rollout.rollout(act_model, datas, initial, control, nstep=STEPS, state=state_out, persistent_pool=True)

    def run_batch(with_torque):
        trajs = simulate_batch(
            robot, gains, qd=qd, q0=starts, duration=DURATION, dt=DT, num_threads=args.threads, check_stability=False
        )
        if with_torque:
            for traj in trajs:
                _ = traj.tau  # computes the trace
        return trajs

    cpu_batch, cpu_roll = [], []  # the work done, whatever share of the cores the load left
    (t_batch, t_roll, t_batch_tau), (trajs, _, _) = best_of(
        args.repeats,
        with_cpu(lambda: run_batch(False), cpu_batch),
        with_cpu(run_mujoco, cpu_roll),
        lambda: run_batch(True),
    )
    total = args.batch * STEPS
    gap = max(np.abs(trajs[b].q[1:] - state_out[b, :, 1 : 1 + robot.n]).max() for b in range(args.batch))
    print(
        f"\n(b) {args.batch} rollouts x {STEPS} steps, {args.threads} workers (pdg_pin processes, MuJoCo threads);"
        f" after it: {load()}"
    )
    print(f"  pdg_pin.simulate_batch (states)         {t_batch:6.2f} s   {total / t_batch / 1e6:6.3f} M steps/s")
    print(f"  mujoco.rollout (states)                 {t_roll:6.2f} s   {total / t_roll / 1e6:6.3f} M steps/s")
    print(f"  ratio of steps/s pdg/MuJoCo = {t_roll / t_batch:.2f}   (goal >= 1.2)")
    c_batch, c_roll = min(c for _, c in cpu_batch), min(c for _, c in cpu_roll)
    print(
        f"  CPU time, all processes and threads (least of the repeats): pdg_pin {c_batch:.2f} s,"
        f" MuJoCo {c_roll:.2f} s, ratio MuJoCo/pdg = {c_roll / c_batch:.2f}"
    )
    for name, record in (("pdg_pin", cpu_batch), ("MuJoCo", cpu_roll)):
        print(f"  every repeat, {name:7s} wall/CPU [s]: " + "  ".join(f"{w:.2f}/{c:.2f}" for w, c in record))
    print(
        f"  pdg_pin.simulate_batch + all {args.batch:<3d}.tau    {t_batch_tau:6.2f} s   {total / t_batch_tau / 1e6:6.3f} M steps/s"
        f"   ratio {t_roll / t_batch_tau:.2f} (mujoco.rollout gives no torque trace)"
    )
    print(f"  largest |q_pdg - q_mujoco| over all rollouts: {gap:.2e} rad")


if __name__ == "__main__":
    main()
