"""Streams and devices that fail: a full disk under every output, a closed
stdout or stderr, a locale that cannot encode a joint's name.

The full disk is a real one where the platform allows it (a 64 kB tmpfs, filled up,
mounted for the test: needs root on Linux) and /dev/full for stdout; a monkeypatched
ENOSPC covers the same paths everywhere else.
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from pdg_pin import OutputError
from pdg_pin.cli import main
from pdg_pin.outputs.writing import atomic_write, staged_outputs

ROOT = Path(__file__).resolve().parents[2]
ENV = {**os.environ, "PYTHONPATH": str(ROOT)}
FAST = ["--samples", "64", "--no-refine", "--quiet"]
TUNE = ["tune", "planar2", "--method", "4", *FAST]
SIM = ["simulate", "planar2", "--method", "4", "--qd", "1", "1", "--duration", "0.5", *FAST]
COMPARE = ["compare", "planar2", "--kp", "3.5", "1", "--kd", "3", "2", "--qd", "1", "1", "--duration", "0.5", *FAST]
#: Size of the full file system [bytes]: the filler takes all of it.
TMPFS_SIZE = 64 * 1024


def _pdg(args: str, *, env: dict[str, str] | None = None) -> subprocess.CompletedProcess:
    """``pdg ARGS`` through the shell (for redirections such as ``>&-``)."""
    command = f"exec {sys.executable} -m pdg_pin {args}"
    return subprocess.run(
        ["sh", "-c", command], cwd=ROOT, env=env or ENV, capture_output=True, text=True, timeout=300, check=False
    )


def _entries(directory: Path) -> list[str]:
    return sorted(p.name for p in directory.iterdir())


@contextlib.contextmanager
def _tmpfs(where: Path, options: str):
    """A tmpfs mounted at ``where`` for the block (the test skips where it cannot be)."""
    if sys.platform != "linux" or shutil.which("mount") is None:
        pytest.skip("a tmpfs needs Linux and mount(8)")
    where.mkdir()
    done = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(where)], capture_output=True, text=True, check=False
    )
    if done.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here (needs root): {done.stderr.strip()}")
    try:
        yield where
    finally:
        subprocess.run(["umount", str(where)], check=False)


@pytest.fixture
def full_disk(tmp_path):
    """A directory on a file system with no space left (a filled-up tmpfs)."""
    with _tmpfs(tmp_path / "full", f"size={TMPFS_SIZE}") as where:
        fd = os.open(where / "filler", os.O_WRONLY | os.O_CREAT)
        try:
            while os.write(fd, b"\0" * 4096):
                pass
        except OSError as exc:
            assert exc.errno == errno.ENOSPC
        finally:
            os.close(fd)
        yield where


@pytest.fixture
def read_only(tmp_path):
    """A directory on a read-only file system (a tmpfs mounted ro)."""
    with _tmpfs(tmp_path / "ro", f"ro,size={TMPFS_SIZE}") as where:
        yield where


def test_a_read_only_place_is_bad_input_refused_up_front(capsys, read_only):
    """The place chosen, unlike a full device, is the user's: exit 2, before computing."""
    code = main([*SIM, "--plot", str(read_only / "run.png")])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and "cannot write --plot" in err and "Read-only file system" in err


def _assert_disk_full_error(code: int, err: str, named: str) -> None:
    assert code == 1, err
    line = err.strip().splitlines()[-1]
    assert line.startswith("pdg: error: no space left on device writing ") and named in line, err
    assert "internal error" not in err and "Traceback" not in err


@pytest.mark.parametrize(
    ("argv", "named"),
    [
        ([*SIM, "--plot", "{d}/run.png"], "run.png"),
        ([*SIM, "--html", "{d}/run.html"], "run.html"),
        ([*SIM, "--plot", "{d}/a/run.svg", "--html", "{d}/a/run.html"], "run."),
        ([*COMPARE, "--out", "{d}/report"], "report"),
        (["export", "planar2", "--format", "json", "--method", "4", "-o", "{d}/gains.json", *FAST], "gains.json"),
    ],
    ids=["plot", "html", "plot+html", "out", "export"],
)
def test_a_full_disk_is_a_clean_error_and_leaves_nothing(capsys, full_disk, argv, named):
    code = main([a.replace("{d}", str(full_disk)) for a in argv])
    _assert_disk_full_error(code, capsys.readouterr().err, named)
    assert _entries(full_disk) == ["filler"]  # no partial file, no temporary, no lock, no directory


def test_stdout_on_a_full_device():
    if not os.path.exists("/dev/full"):
        pytest.skip("no /dev/full on this platform")
    for args in ("tune planar2 --method 4 --samples 64 --no-refine --json", "tune planar2 --method 4 --samples 64"):
        done = _pdg(f"{args} > /dev/full")
        _assert_disk_full_error(done.returncode, done.stderr, "stdout")
        assert done.stderr.count("\n") == 1  # nothing from the interpreter's last flush


def test_enospc_inside_a_staged_report_names_the_file_and_leaves_nothing(tmp_path, monkeypatch):
    """The same paths without a real full disk: a write of a temporary fails half-way."""
    real = Path.write_text

    def half_then_full(self, text, *args, **kwargs):
        if ".pdg-" in str(self):
            real(self, text[: len(text) // 2], *args, **kwargs)
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real(self, text, *args, **kwargs)

    monkeypatch.setattr(Path, "write_text", half_then_full)
    with (
        pytest.raises(OutputError, match=r"no space left on device writing '.*report/report\.json'") as caught,
        staged_outputs() as stage,
    ):
        atomic_write(stage.directory(tmp_path / "report") / "report.json", "{}" * 100)
    assert caught.value.reason == "no space left on device"
    assert _entries(tmp_path) == []
    with pytest.raises(OutputError, match=r"writing '.*x\.json'"):
        atomic_write(tmp_path / "x.json", "{}" * 100)
    assert _entries(tmp_path) == []


def test_closed_stdout_is_a_quiet_exit_1(tmp_path):
    for args in (f"{' '.join(TUNE)} --json", f"{' '.join(COMPARE)} --out {tmp_path / 'out'}"):
        done = _pdg(f"{args} >&-")
        assert (done.returncode, done.stderr) == (1, "")
    assert _entries(tmp_path) == []  # nothing was started


def test_closed_stderr_keeps_errors_off_stdout():
    bad = _pdg("tune planar2 --method 1 --kp nan 1 --json 2>&-")
    assert (bad.returncode, bad.stdout) == (2, "")  # the error went nowhere, not into stdout
    usage = _pdg("tune planar2 --method 9 --json 2>&-")
    assert (usage.returncode, usage.stdout) == (2, "")
    good = _pdg(f"{' '.join(TUNE)} --json 2>&-")
    assert good.returncode == 0 and json.loads(good.stdout)["method"] == 4


@pytest.fixture
def umlaut_urdf(tmp_path):
    text = (ROOT / "urdf" / "planar2.urdf").read_text(encoding="utf-8").replace("joint1", "jöint1")
    path = tmp_path / "umlaut.urdf"
    path.write_text(text, encoding="utf-8")
    return path


@pytest.mark.parametrize(
    "locale",
    [{"LC_ALL": "C", "PYTHONUTF8": "0", "PYTHONCOERCECLOCALE": "0"}, {"PYTHONIOENCODING": "ascii"}],
    ids=["C-locale", "ascii"],
)
def test_a_name_the_locale_cannot_encode_is_escaped(umlaut_urdf, locale):
    env = {**ENV, **locale}
    env.pop("LANG", None) if "LC_ALL" in locale else None
    done = _pdg(f"tune {umlaut_urdf} --method 4 --samples 64 --no-refine", env=env)
    assert done.returncode == 0, done.stderr
    utf8 = _pdg(f"tune {umlaut_urdf} --method 4 --samples 64 --no-refine", env={**ENV, "PYTHONIOENCODING": "utf-8"})
    assert "jöint1" in utf8.stdout
    assert done.stdout == utf8.stdout.replace("ö", "\\xf6")  # the whole output, only the name escaped
    as_json = _pdg(f"tune {umlaut_urdf} --method 4 --samples 64 --no-refine --json", env=env)
    assert json.loads(as_json.stdout)["joint_names"][0] == "jöint1"  # JSON escapes it itself
    error = _pdg(f"tune {umlaut_urdf} --method 4 --lock jöint9", env=env)
    assert error.returncode == 2 and error.stderr.count("\n") == 1 and error.stderr.startswith("pdg: error: ")


def test_a_non_ascii_name_typed_under_the_c_locale_is_found(umlaut_urdf):
    env = {**ENV, "LC_ALL": "C", "PYTHONUTF8": "0", "PYTHONCOERCECLOCALE": "0"}
    env.pop("LANG", None)
    done = _pdg(f"bounds {umlaut_urdf} --lock jöint1=0.3 --samples 64 --no-refine --json", env=env)
    assert done.returncode == 0, done.stderr
    assert json.loads(done.stdout)["joint_names"] == ["joint2"]
