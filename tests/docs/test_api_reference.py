"""The API reference (mkdocs + mkdocstrings, from the docstrings) builds without a warning
and documents every top-level name."""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import pytest

import pdg_pin

ROOT = Path(__file__).resolve().parents[2]


def test_every_top_level_name_is_in_the_reference():
    text = (ROOT / "docs" / "api" / "index.md").read_text()
    documented = {m.rsplit(".", 1)[1] for m in re.findall(r"^::: (\S+)$", text, re.M)}
    errors = {n for n in pdg_pin.__all__ if n.endswith(("Error", "Warning", "Diverged"))}
    assert set(pdg_pin.__all__) - errors <= documented
    assert "::: pdg_pin.exceptions" in text  # the errors, as one module


def test_the_reference_builds_strictly(tmp_path):
    pytest.importorskip("mkdocstrings", reason="the API reference needs the [docs] extra (mkdocs, mkdocstrings)")
    run = subprocess.run(
        [sys.executable, "-m", "mkdocs", "build", "--strict", "--site-dir", str(tmp_path / "site")],
        cwd=ROOT,
        capture_output=True,
        text=True,
    )
    assert run.returncode == 0, run.stderr[-3000:]
    page = (tmp_path / "site" / "api" / "index.html").read_text()
    for anchor in (
        "bounds.compute.compute_bounds",
        "bounds.compute.DynamicsBounds",
        "tuning.rules.Method4",
        "simulation.rollouts.simulate_batch",
        "exporters.read_gains",
    ):
        assert f'id="pdg_pin.{anchor}"' in page, anchor
