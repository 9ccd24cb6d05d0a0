"""Reading a gains file back: every field checked, one clear InputError naming the file
and the field (never a ValueError, TypeError, OverflowError or AttributeError of its
content), the message quoting at most a few hundred characters of it."""

from __future__ import annotations

import json
import os
import warnings

import pytest

from pdg_pin import InputError, PdgWarning, export, load_robot, read_gains, tune
from pdg_pin.cli import main


@pytest.fixture(scope="module")
def planar2():
    return load_robot("planar2")


@pytest.fixture(scope="module")
def written(planar2, tmp_path_factory):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PdgWarning)
        gains = tune(planar2, 4)
    path = tmp_path_factory.mktemp("g") / "g.json"
    export(planar2, gains, "json", path, qd=[0.5, 0.5], control_period=0.0015)
    return json.loads(path.read_text())


def _file(tmp_path, document, raw=None):
    path = tmp_path / "bad.json"
    path.write_text(raw if raw is not None else json.dumps(document))
    return path


@pytest.mark.parametrize(
    ("key", "value", "says"),
    [
        ("method", 7, '"method" must be a method number'),
        ("method", "4", '"method" must be a method number'),
        ("floored", 5, '"floored" must be a list'),
        ("floored", ["nope"], '"floored" must be a list'),
        ("conditions", 5, '"conditions" must be a list'),
        ("conditions", [{"name": 1}], '"conditions" must be a list'),
        ("provenance", [1], '"provenance" must be an object'),
        ("provenance", {"locked": {"joint1": 10**400}}, '"provenance.locked" must be a finite number'),
        ("provenance", {"urdf_sha256": 5}, '"provenance.urdf_sha256" must be text'),
        ("options", [1], '"options" must be an object'),
        ("options", {"alpha": "x"}, '"options" do not make a rule'),
        ("alpha", -1, '"alpha" must be > 0'),
        ("format", "pdg_pin.gains/" + "9" * 5000, "not a pdg_pin gains file"),
        ("format", 5, "not a pdg_pin gains file"),
        ("kp", [10**400, 1.0], '"kp" must be a finite number'),
        ("kp", list(range(1_000_000)), "kp has 1000000 value(s)"),
        ("floored", ["x"] * 1_000_000, '"floored" must be a list'),
        ("joint_names", ["x"] * 1_000_000, "and 999990 more"),
        ("conditions", [{"name": "x" * 1_000_000, "holds": 1}], '"conditions" must be a list'),
        ("control_period", -1, '"control_period" must be > 0'),
        ("control_period", "0.001", '"control_period" must be a number'),
        ("effort_limit", [1, "x"], '"effort_limit" must be a number'),
        ("robot", ["x"], '"robot" must be text'),
    ],
)
def test_a_bad_field_is_one_clear_error(planar2, written, tmp_path, key, value, says):
    path = _file(tmp_path, {**written, key: value})
    with pytest.raises(InputError) as caught, warnings.catch_warnings():
        warnings.simplefilter("ignore", PdgWarning)
        read_gains(path, planar2)
    message = str(caught.value)
    assert says in message and "\n" not in message
    assert len(message) < 800, len(message)


@pytest.mark.parametrize("constant", ["NaN", "Infinity", "-Infinity"])
def test_nan_and_infinity_are_not_json(planar2, written, tmp_path, constant):
    raw = json.dumps(written).replace('"method": 4', f'"method": {constant}')
    assert constant in raw
    with pytest.raises(InputError, match=f"holds {constant}, which JSON does not have"):
        read_gains(_file(tmp_path, None, raw), planar2)


def test_a_huge_integer_is_not_a_traceback(planar2, written, tmp_path):
    raw = json.dumps(written).replace('"method": 4', '"method": ' + "9" * 5000)
    with pytest.raises(InputError, match="is not JSON"):
        read_gains(_file(tmp_path, None, raw), planar2)


@pytest.mark.skipif(os.geteuid() == 0, reason="root reads any file")
def test_an_unreadable_file(planar2, written, tmp_path):
    path = _file(tmp_path, written)
    path.chmod(0)
    with pytest.raises(InputError, match=r"cannot read gains file .*check its permissions"):
        read_gains(path, planar2)


def test_a_file_the_system_refuses_to_read(planar2, written, tmp_path, monkeypatch):
    """As root reads any file, the refusal is the system's: read_bytes raises PermissionError."""
    import pathlib

    path = _file(tmp_path, written)

    def refuse(self):
        raise PermissionError(13, "Permission denied", str(self))

    monkeypatch.setattr(pathlib.Path, "read_bytes", refuse)
    with pytest.raises(InputError, match=r"cannot read gains file .*: Permission denied; check its permissions"):
        read_gains(path, planar2)


def test_the_path_must_be_a_file_name(planar2):
    with pytest.raises(InputError, match="gains must be a file name"):
        read_gains(123, planar2)  # type: ignore[arg-type]


def test_the_recorded_period_sets_the_plant_step(written, tmp_path, capsys):
    """A file exported with control_period 0.0015 s is checked at that period without any
    flag (the plant step is then the period / 20, as with --control-period)."""
    from pdg_pin.exporters import recorded_control_period

    path = _file(tmp_path, written)
    assert recorded_control_period(path) == 0.0015
    code = main(
        [
            "check",
            "planar2",
            "--gains",
            str(path),
            "--qd",
            "0.5",
            "0.5",
            "--duration",
            "0.3",
            "--samples",
            "64",
            "--no-refine",
            "--quiet",
            "--json",
        ]
    )
    out, err = capsys.readouterr()
    assert code in (0, 1), err
    assert "--control-period" not in err
    report = json.loads(out)
    period = next(c for c in report["checks"] if c["name"].startswith("control period"))
    assert period["value"] == 0.0015


def test_the_recorded_period_against_a_given_dt_names_the_file(written, tmp_path, capsys):
    path = _file(tmp_path, written)
    code = main(
        [
            "check",
            "planar2",
            "--gains",
            str(path),
            "--qd",
            "0.5",
            "0.5",
            "--dt",
            "0.001",
            "--samples",
            "64",
            "--no-refine",
            "--quiet",
        ]
    )
    err = capsys.readouterr().err
    assert code == 2
    assert "control_period 0.0015 s recorded in" in err and "--dt 0.001 s" in err
    assert err.count("\n") == 1
