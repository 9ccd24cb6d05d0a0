"""``pdg sweep --out``: --force honoured when the files are put in place, and the
directory claimed before any cell runs (two sweeps into one place: the second fails at once)."""

from __future__ import annotations

import pytest

import pdg_pin.cli.sweep
from pdg_pin.cli import main
from pdg_pin.outputs._temporaries import lock_path
from pdg_pin.outputs.writing import check_output_dir

SWEEP = [
    "sweep",
    "planar2",
    "--method",
    "4",
    "--duration",
    "0.2",
    "--workers",
    "1",
    "--quiet",
    "--samples",
    "256",
    "--no-refine",
    "--param",
    "alpha=1.5",
]


def test_force_replaces_a_non_empty_directory(capsys, tmp_path):
    out = tmp_path / "s"
    out.mkdir()
    (out / "sweep.csv").write_text("old\n")
    (out / "notes.txt").write_text("the user's\n")
    code = main([*SWEEP, "--out", str(out), "--force"])
    _, err = capsys.readouterr()
    assert code == 0, err
    assert (out / "sweep.csv").read_text() != "old\n"
    assert (out / "notes.txt").read_text() == "the user's\n"  # --force replaces the sweep's files only


def test_without_force_a_non_empty_directory_is_refused_first(capsys, tmp_path, monkeypatch):
    out = tmp_path / "s"
    out.mkdir()
    (out / "notes.txt").write_text("x")
    monkeypatch.setattr(pdg_pin.cli.sweep, "bounds_of", lambda *a: pytest.fail("computed before refusing"))
    assert main([*SWEEP, "--out", str(out)]) == 2
    assert "pass --force" in capsys.readouterr().err


def test_the_directory_is_claimed_before_the_cells_run(capsys, tmp_path, monkeypatch):
    out = tmp_path / "s"
    seen = []
    real_sweep = pdg_pin.cli.sweep.sweep

    def sweep_while_checking_the_claim(*args, **kwargs):
        seen.append(lock_path(out.resolve()).exists())
        with pytest.raises(Exception, match="another pdg run"):  # a second run into --out fails at once
            check_output_dir(out)
        return real_sweep(*args, **kwargs)

    monkeypatch.setattr(pdg_pin.cli.sweep, "sweep", sweep_while_checking_the_claim)
    code = main([*SWEEP, "--out", str(out)])
    _, err = capsys.readouterr()
    assert code == 0, err
    assert seen == [True]
    assert not lock_path(out.resolve()).exists()  # released afterwards
