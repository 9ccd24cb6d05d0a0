"""An output path that the file system's encoding cannot hold (a non-ASCII name under an
ASCII locale) is refused as such, not as "contains a NUL character"."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


def test_an_unencodable_output_path_says_so(tmp_path):
    env = {
        **os.environ,
        "LC_ALL": "C",
        "LANG": "C",
        "PYTHONUTF8": "0",
        "PYTHONCOERCECLOCALE": "0",
        "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]),
    }
    encoding = subprocess.run(
        [sys.executable, "-c", "import sys; print(sys.getfilesystemencoding())"],
        env=env,
        capture_output=True,
        text=True,
    ).stdout.strip()
    if encoding != "ascii":
        pytest.skip(f"this Python keeps a {encoding} file system encoding under LC_ALL=C")
    plot = os.fsencode(str(tmp_path)) + b"/\xc3\xb6.png"
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "pdg_pin",
            "simulate",
            "planar2",
            "--method",
            "4",
            "--qd",
            "0.5",
            "0.5",
            "--duration",
            "0.2",
            "--quiet",
            b"--plot",
            plot,
        ],  # type: ignore[list-item]
        env=env,
        capture_output=True,
    )
    err = done.stderr.decode("ascii", "replace")
    assert done.returncode == 2, err
    assert "NUL" not in err and "cannot hold in this system's encoding (ascii)" in err
    assert err.count("\n") == 1
