"""A plant step set by --control-period alone is refused naming --control-period (the
flag given), not --dt (which was not); the library names control_period the same way."""

from __future__ import annotations

import warnings

import pytest

from pdg_pin import InputError, PdgWarning, check, compute_bounds, load_robot, tune
from pdg_pin.cli import main


@pytest.mark.parametrize("command", ["simulate", "check"])
@pytest.mark.parametrize(
    ("period", "duration", "says"), [("20", "1", "not smaller than --duration 1 s"), ("1e-6", "100", "above the limit")]
)
def test_the_period_given_is_named(capsys, command, period, duration, says):
    code = main(
        [
            command,
            "planar2",
            "--method",
            "4",
            "--qd",
            "0.5",
            "0.5",
            "--control-period",
            period,
            "--duration",
            duration,
            "--samples",
            "64",
            "--no-refine",
            "--quiet",
        ]
    )
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1, err
    assert err.startswith(f"pdg: error: --control-period {float(period):g} s makes the plant step") and says in err


def test_check_names_control_period_in_the_library(planar2):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PdgWarning)
        gains = tune(planar2, 4)
    bounds = compute_bounds(planar2, samples=64, refine=False)
    with pytest.raises(InputError, match="control_period 20 s makes the plant step 1 s") as caught:
        check(planar2, gains, bounds=bounds, qd=[0.5, 0.5], control_period=20.0, duration=1.0)
    assert caught.value.parameter == "control_period"


def test_a_given_dt_is_still_named_dt(capsys):
    code = main(
        [
            "simulate",
            "planar2",
            "--method",
            "4",
            "--qd",
            "0.5",
            "0.5",
            "--dt",
            "1",
            "--duration",
            "1",
            "--samples",
            "64",
            "--no-refine",
            "--quiet",
        ]
    )
    assert code == 2 and "--dt (1 s) must be smaller than --duration" in capsys.readouterr().err


@pytest.fixture(scope="module")
def planar2():
    return load_robot("planar2")
