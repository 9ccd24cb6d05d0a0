"""The top-level API: the names a user types, imported on first use; 0.2's other names
served from their layer with a warning; ``pdg --version`` and ``--help`` without NumPy."""

from __future__ import annotations

import subprocess
import sys
import warnings

import pytest

import pdg_pin
from pdg_pin import Manual, Method1, Method2, Method3, Method4

#: What the top level offers: the chain URDF -> Robot -> bounds -> Gains -> Trajectory ->
#: Metrics, the gate and its neighbours, and the errors.
EXPECTED = {
    "load_robot",
    "Robot",
    "compute_bounds",
    "DynamicsBounds",
    "CertifyOptions",
    "tune",
    "Gains",
    "Rule",
    "Method1",
    "Method2",
    "Method3",
    "Method4",
    "Manual",
    "simulate",
    "simulate_batch",
    "Trajectory",
    "evaluate",
    "Metrics",
    "check",
    "compare",
    "crosscheck",
    "export",
    "read_gains",
    "sweep",
    "InputError",
    "ModelError",
    "OutputError",
    "PdgError",
    "PdgWarning",
    "SimulationDiverged",
    "TuningError",
    "UrdfError",
}


def test_all_is_the_expected_names_sorted_and_each_resolves():
    assert set(pdg_pin.__all__) == EXPECTED and pdg_pin.__all__ == sorted(pdg_pin.__all__)
    for name in pdg_pin.__all__:
        assert getattr(pdg_pin, name) is not None, name
    assert set(pdg_pin.__all__) <= set(dir(pdg_pin))


@pytest.mark.parametrize(
    "name, home",
    [
        ("shortest_ramp", "analysis"),
        ("max_control_period", "drives"),
        ("export_html", "views"),
        ("ClosedChain", "model"),
        ("BandwidthFloor", "tuning"),
    ],
)
def test_a_moved_name_is_served_from_its_layer_with_a_warning(name, home):
    with pytest.warns(DeprecationWarning, match=rf"pdg_pin\.{home}\.{name}"):
        value = getattr(pdg_pin, name)
    assert value is getattr(__import__(f"pdg_pin.{home}", fromlist=[name]), name)


def test_an_unknown_name_is_an_attribute_error_and_layers_load_on_use():
    with pytest.raises(AttributeError, match="no attribute 'nonsense'"):
        pdg_pin.nonsense  # noqa: B018
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert pdg_pin.drives.max_step is not None


def _modules_after(code: str) -> set[str]:
    out = subprocess.run(
        [sys.executable, "-c", code + "\nimport sys; print(' '.join(sys.modules))"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    return set(out.split())


@pytest.mark.parametrize(
    "code",
    [
        "import pdg_pin",
        "from pdg_pin.cli import main; main(['--version'])",
        "from pdg_pin.cli import main\ntry: main(['--help'])\nexcept SystemExit: pass",
    ],
)
def test_import_version_and_help_load_neither_numpy_nor_pinocchio(code):
    loaded = _modules_after(code)
    assert not {"numpy", "pinocchio"} & loaded


def test_the_light_help_is_the_full_parsers_help(capsys):
    from pdg_pin.cli import build_parser, main

    with pytest.raises(SystemExit) as exit_:
        main(["--help"])
    assert exit_.value.code == 0
    assert capsys.readouterr().out == build_parser().format_help()
    assert main(["--version"]) == 0 and capsys.readouterr().out.strip() == pdg_pin.__version__


def test_rules_compare_by_value():
    assert Method1([1.0, 2.0]) == Method1([1, 2]) and hash(Method1([1.0, 2.0])) == hash(Method1([1, 2]))
    assert Method1([1.0, 2.0]) != Method1([1.0, 3.0]) and Method1([1.0], "eq45") != Method1([1.0])
    assert Method2([3.0]) == Method2([3.0]) and Manual([1.0], [2.0]) == Manual([1.0], [2.0])
    assert Manual([1.0], [2.0]) != Method1([1.0]) and Method3() == Method3() and Method4(1.5) != Method4(1.2)
    assert len({Method1([1.0]), Method1([1.0]), Method2([1.0])}) == 2
