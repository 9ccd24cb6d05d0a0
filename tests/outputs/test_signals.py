"""Nothing lost, nothing left behind: SIGINT, SIGTERM and SIGHUP at several
moments of a ``pdg reproduce --html``, SIGKILL's leftovers swept by the next run, and two
concurrent runs into the same new ``--out``.

Each case runs ``pdg`` in a subprocess (signals and races need a real process) and watches
the output's parent directory to send the signal at a known moment: while computing (the
claim's lock is there, no staging yet), while the report is written (the staging
directory is there), while the figures are drawn (files in the staging, report.md not yet)
and while the animations are made (report.md, the report's last file, is there).
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
ENV = {**os.environ, "PYTHONPATH": str(ROOT)}
#: A short ``pdg reproduce planar2 --html`` (~3 s here): few bound samples, coarse steps.
REPRODUCE = ["reproduce", "planar2", "--html", "--samples", "64", "--no-refine", "--dt", "0.004", "--quiet"]
#: Seconds a moment may take to come (a loaded 2-core machine imports pinocchio slowly).
WAIT = 120.0
#: Seconds between two looks at the directory: far shorter than any of the moments.
POLL = 0.002

pytestmark = pytest.mark.skipif(not hasattr(signal, "SIGHUP"), reason="POSIX signals (SIGHUP) are needed")


def _start(argv: list[str]) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "pdg_pin", *argv],
        cwd=ROOT,
        env=ENV,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def _entries(directory: Path) -> list[str]:
    return sorted(p.name for p in directory.iterdir())


def _staging(parent: Path) -> list[Path]:
    return [p for p in parent.iterdir() if p.is_dir() and ".pdg-" in p.name and p.name.endswith(".tmp")]


def _moment(name: str, parent: Path):
    """A test of ``parent`` that is true at the moment ``name`` of a run into parent/out."""

    def contents() -> list[list[str]]:
        return [_entries(d) for d in _staging(parent)]

    def computing() -> bool:  # claimed, nothing written yet
        return (parent / ".out.pdg-lock").exists() and [] in contents()

    def report() -> bool:  # the figures being drawn: some files, report.md not yet
        return any(names and "report.md" not in names for names in contents())

    def animations() -> bool:  # the report written (report.md is its last file), report.html being made
        return any("report.md" in names for names in contents())

    return {"computing": computing, "report": report, "animations": animations}[name]


def _wait_for(test, proc: subprocess.Popen) -> bool:
    """Poll ``test`` until it holds (True) or the process ended (False)."""
    deadline = time.monotonic() + WAIT
    while time.monotonic() < deadline:
        try:
            if test():
                return True
        except FileNotFoundError:  # a staging directory renamed while looked at
            pass
        if proc.poll() is not None:
            return False
        time.sleep(POLL)
    raise AssertionError("the moment never came")


@pytest.mark.parametrize("moment", ["computing", "report", "animations"])
@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGHUP, signal.SIGINT], ids=lambda s: s.name)
def test_a_signal_leaves_nothing_behind(tmp_path, signum, moment):
    proc = _start([*REPRODUCE, "--out", str(tmp_path / "out")])
    reached = _wait_for(_moment(moment, tmp_path), proc)
    if not reached:  # finished before the moment could be seen
        proc.communicate()
        pytest.skip(f"the run ended before the moment '{moment}' was seen (exit {proc.returncode})")
    proc.send_signal(signum)
    _, err = proc.communicate(timeout=WAIT)
    assert "Traceback" not in err and "internal error" not in err, err
    if proc.returncode != 0:
        assert proc.returncode == 128 + signum, err
        last = err.strip().splitlines()[-1]
        assert last in ("pdg: interrupted", f"pdg: terminated ({signal.Signals(signum).name})"), err
    if _entries(tmp_path) == []:  # no report, no staging, no lock, no parent made for it
        assert proc.returncode == 128 + signum
        return
    # the signal came during the final renames, which hold it back: the report is whole
    assert _entries(tmp_path) == ["out"]
    assert {"report.json", "report.md", "report.html", "positions.png"} <= set(_entries(tmp_path / "out"))


def test_a_killed_runs_leftovers_are_swept_by_the_next_run(tmp_path):
    proc = _start([*REPRODUCE, "--out", str(tmp_path / "out")])
    if not _wait_for(_moment("animations", tmp_path), proc):
        proc.communicate()
        pytest.skip("the run ended before its animations were seen")
    proc.kill()  # no handler runs: the staging and the lock stay
    proc.communicate(timeout=WAIT)
    left = _entries(tmp_path)
    assert ".out.pdg-lock" in left and any(".pdg-" in name and name.endswith(".tmp") for name in left)
    again = subprocess.run(
        [sys.executable, "-m", "pdg_pin", *REPRODUCE, "--out", str(tmp_path / "out")],
        cwd=ROOT,
        env=ENV,
        capture_output=True,
        text=True,
        timeout=WAIT,
        check=False,
    )
    assert again.returncode == 0, again.stderr
    assert _entries(tmp_path) == ["out"]  # the dead run's staging and lock are gone
    assert "report.html" in _entries(tmp_path / "out")


def test_two_runs_into_one_new_out_one_wins(tmp_path):
    """Started together; the duration tells whose report is in place."""
    out = tmp_path / "out"
    compare = [
        "compare",
        "planar2",
        "--kp",
        "3.5",
        "1",
        "--kd",
        "3",
        "2",
        "--qd",
        "1",
        "1",
        "--samples",
        "64",
        "--no-refine",
        "--quiet",
        "--out",
        str(out),
    ]
    procs = {seconds: _start([*compare, "--duration", str(seconds)]) for seconds in (1.0, 0.5)}
    results = {seconds: (p.wait(timeout=WAIT), p.communicate()[1]) for seconds, p in procs.items()}
    codes = sorted(code for code, _ in results.values())
    assert codes == [0, 2], results
    winner = next(seconds for seconds, (code, _) in results.items() if code == 0)
    loser_err = next(err for code, err in results.values() if code == 2)
    assert loser_err.count("\n") == 1 and loser_err.startswith("pdg: error: ")
    assert "another pdg run" in loser_err or "not empty" in loser_err
    report = json.loads((out / "report.json").read_text())
    assert report["conditions"]["duration [s]"] == winner  # the loser replaced nothing
    assert _entries(tmp_path) == ["out"]
