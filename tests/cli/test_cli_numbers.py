"""Numbers on the command line are read as URDF numbers are: ``1_0`` is refused, not 10."""

from __future__ import annotations

import pytest

from pdg_pin.cli import main


@pytest.mark.parametrize(
    "argv",
    [
        ["simulate", "planar2", "--method", "4", "--qd", "1_0", "0"],
        ["simulate", "planar2", "--method", "4", "--qd", "1", "0", "--duration", "1_0"],
        ["bounds", "planar2", "--samples", "1_000"],
        ["simulate", "planar2", "--method", "4", "--qd", "1", "0", "--lock", "joint2=0_5"],
        ["sweep", "planar2", "--method", "4", "--param", "mass_scale=1_0", "--out", "never"],
        ["sweep", "planar2", "--method", "4", "--param", "mass_scale=1:2:1_0", "--out", "never"],
    ],
)
def test_an_underscore_in_a_number_is_refused(capsys, argv, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("pdg: error: ") and err.count("\n") == 1, err
    assert "_" in err and not (tmp_path / "never").exists()
