"""pdg bounds --certify with its options: tolerance, floor and budget as flags, the open
rows of a certificate stopped by its budget, and bad values refused in one line."""

import json

import pytest

from pdg_pin.cli import main


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_a_small_budget_lists_the_open_rows(capsys):
    argv = ["bounds", "ur5", "--samples", "256", "--certify", "--certify-max-cells", "4"]
    code, out, _ = run(capsys, *argv, "--json")
    assert code == 0
    data = json.loads(out)
    assert data["certificate_complete"] is False and data["certify_options"]["max_cells"] == 4
    opened = [name for name, amount in zip(data["joint_names"], data["k_gi_open"]) if amount > 0]
    assert opened
    code, out, _ = run(capsys, *argv)
    assert code == 0
    line = next(line for line in out.splitlines() if "budget spent" in line)
    assert all(name in line for name in opened) and "--certify-max-cells" in line


def test_the_options_reach_the_certificate(capsys):
    code, out, _ = run(
        capsys,
        "bounds",
        "ur5",
        "--samples",
        "256",
        "--certify",
        "--certify-tolerance",
        "0.05",
        "--certify-floor",
        "0.01",
        "--json",
    )
    assert code == 0
    data = json.loads(out)
    assert data["certify_options"] == {"tolerance": 0.05, "floor": 0.01, "max_cells": 400_000}
    assert data["certificate_complete"] is True and all(gap <= 0.05 for gap in data["k_gi_gap"])


@pytest.mark.parametrize(
    "flag, value",
    [
        ("--certify-tolerance", "0"),
        ("--certify-tolerance", "0.5"),
        ("--certify-floor", "1"),
        ("--certify-max-cells", "0"),
    ],
)
def test_bad_options_are_refused_in_one_line(capsys, flag, value):
    code, out, err = run(capsys, "bounds", "planar2", "--samples", "64", "--certify", flag, value)
    assert code != 0 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("pdg: error: ") and flag in lines[0], err
