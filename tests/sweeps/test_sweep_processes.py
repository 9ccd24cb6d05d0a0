"""The default pool's processes: bounded by the machine, stopped at once on an interrupt
(no traceback from the pool's own thread), and gone when the sweep's process is killed."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import pytest

from pdg_pin import InputError, compute_bounds, load_robot
from pdg_pin.cli import main
from pdg_pin.sweeps import sweep


def _children(pid: int) -> list[int]:
    found = []
    for task in Path(f"/proc/{pid}/task").glob("*"):
        try:
            found += [int(c) for c in (task / "children").read_text().split()]
        except OSError:
            continue
    return found


def _forkserver_children() -> list[int]:
    from multiprocessing import forkserver

    server = getattr(forkserver._forkserver, "_forkserver_pid", None)
    return _children(server) if server else []


def test_workers_are_bounded_by_the_machine(capsys, tmp_path):
    from pdg_pin.sweeps.runner import check_workers, worker_limit

    limit, why = worker_limit()
    assert 1 <= limit <= 2 * (os.cpu_count() or 1) and "core" in why
    with pytest.raises(InputError, match=f"make room for at most {limit}"):
        check_workers(limit + 1)
    assert check_workers(1) == 1
    code = main(
        [
            "sweep",
            "planar2",
            "--method",
            "4",
            "--param",
            "alpha=1.5",
            "--workers",
            "1000",
            "--quiet",
            "--out",
            str(tmp_path / "s"),
        ]
    )
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "--workers 1000 is more than this machine runs usefully" in err


@pytest.mark.skipif(not Path("/proc/self/task").exists(), reason="reads the process tree from /proc")
def test_an_interrupt_while_the_workers_die_is_no_pool_traceback(monkeypatch):
    """SIGTERM to a sweep's process group kills the workers while the sweep stops: the
    pool's thread must not fail on futures cancelled under it (InvalidStateError)."""
    failures = []
    monkeypatch.setattr(threading, "excepthook", lambda args: failures.append(args.exc_type))
    robot = load_robot("planar2")
    bounds = compute_bounds(robot, samples=64, refine=False)

    def progress(_):
        for pid in _forkserver_children():
            os.kill(pid, signal.SIGTERM)
        raise KeyboardInterrupt

    began = time.monotonic()
    with pytest.raises(KeyboardInterrupt):
        sweep(
            "planar2",
            4,
            params={"alpha": [1.2 + 0.05 * i for i in range(30)]},
            qd=[0.5, 0.5],
            duration=0.5,
            bounds=bounds,
            workers=2,
            progress=progress,
        )
    time.sleep(0.5)  # the pool's thread has seen the dead workers
    assert failures == []
    assert time.monotonic() - began < 30


SCRIPT = textwrap.dedent("""
    import sys, threading, time
    from multiprocessing import forkserver
    from pathlib import Path
    from pdg_pin import compute_bounds, load_robot
    from pdg_pin.sweeps import sweep

    def report():
        while True:
            time.sleep(0.2)
            server = getattr(forkserver._forkserver, "_forkserver_pid", None)
            if server:
                kids = [c for t in Path(f"/proc/{server}/task").glob("*") for c in (t / "children").read_text().split()]
                if kids:
                    print(server, *kids, flush=True)
                    return

    if __name__ == "__main__":
        bounds = compute_bounds(load_robot("planar2"), samples=64, refine=False)
        threading.Thread(target=report, daemon=True).start()
        sweep("planar2", 4, params={"alpha": [1.5, 1.6]}, qd=[0.5, 0.5], duration=60.0, bounds=bounds, workers=2)
""")


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rpartition(")")[2].split()[0]
    except (OSError, IndexError):
        return False
    return state not in ("Z", "X")


@pytest.mark.skipif(not Path("/proc/self/task").exists(), reason="reads the process tree from /proc")
def test_workers_exit_when_the_sweep_is_killed(tmp_path):
    script = tmp_path / "run_sweep.py"
    script.write_text(SCRIPT)
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([str(Path(__file__).resolve().parents[2]), os.environ.get("PYTHONPATH", "")]),
    }
    process = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, text=True, env=env)
    try:
        line = process.stdout.readline()  # type: ignore[union-attr]
        pids = [int(p) for p in line.split()]
        assert len(pids) >= 2, line
        process.kill()
        process.wait(10)
        deadline = time.monotonic() + 10
        while time.monotonic() < deadline and any(_alive(p) for p in pids):
            time.sleep(0.2)
        assert not any(_alive(p) for p in pids), [p for p in pids if _alive(p)]
    finally:
        process.kill()
