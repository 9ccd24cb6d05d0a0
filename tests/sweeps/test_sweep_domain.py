"""The plant parameters' domain: a mass scale whose plant has no positive-definite mass
matrix in floating point is refused before any cell runs (it ended in a LinAlgError)."""

from __future__ import annotations

import pytest

from pdg_pin import InputError, load_robot
from pdg_pin.cli import main
from pdg_pin.sweeps.plant import perturbed_model


@pytest.mark.parametrize("value", ["1e-300", "1e-30", "1e300"])
def test_an_absurd_mass_scale_is_one_line(capsys, tmp_path, value):
    code = main(
        [
            "sweep",
            "planar2",
            "--method",
            "4",
            "--param",
            f"mass_scale={value}",
            "--workers",
            "1",
            "--duration",
            "0.2",
            "--samples",
            "64",
            "--no-refine",
            "--quiet",
            "--out",
            str(tmp_path / "s"),
        ]
    )
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1, err
    assert "--param mass_scale must be finite and >= 1e-06 and <= 1e+06" in err
    assert not (tmp_path / "s").exists()


def test_perturbed_model_checks_its_factors():
    model = load_robot("planar2").model
    with pytest.raises(InputError, match="mass_scale must be between 1e-06 and 1e"):
        perturbed_model(model, mass_scale=1e-300)
    with pytest.raises(InputError, match="gravity_scale must be >= 0"):
        perturbed_model(model, gravity_scale=-1.0)
    assert perturbed_model(model, mass_scale=1e-6).inertias[1].mass == pytest.approx(model.inertias[1].mass * 1e-6)
