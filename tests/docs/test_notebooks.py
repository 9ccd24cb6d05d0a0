"""Every notebook in notebooks/ runs from top to bottom without an error.

Each notebook is executed by nbclient on an ipykernel of *this* interpreter (a
kernelspec written to a temporary JUPYTER_PATH, so that no user-installed kernel of
another Python is picked up), in a temporary working directory, with this checkout's
``pdg_pin`` first on the kernel's path, as a user's headless run (nbclient, CI) would: no
variable switches the notebooks' live view off (it is off unless asked for), and
``PDG_NOTEBOOK_OUT`` names the folder notebook 04 writes into.
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
NOTEBOOKS = sorted((ROOT / "notebooks").glob("*.ipynb"))
KERNEL = "pdg-pin-test"
#: Seconds one cell may run: far above the slowest cell (a few seconds), only there to
#: turn a hang into a failure.
CELL_TIMEOUT_S = 600


@pytest.fixture()
def kernel_env(tmp_path, monkeypatch):
    spec_dir = tmp_path / "jupyter" / "kernels" / KERNEL
    spec_dir.mkdir(parents=True)
    spec = {
        "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
        "display_name": f"Python ({sys.executable})",
        "language": "python",
    }
    (spec_dir / "kernel.json").write_text(json.dumps(spec))
    monkeypatch.setenv("JUPYTER_PATH", str(tmp_path / "jupyter"))
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join(filter(None, [str(ROOT), os.environ.get("PYTHONPATH")])))
    monkeypatch.delenv("PDG_LIVE_VIEW", raising=False)
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.setenv("PDG_NOTEBOOK_OUT", str(work))
    return work


def test_there_are_notebooks():
    assert {p.name for p in NOTEBOOKS} >= {
        "01_planar2_paper.ipynb",
        "02_planar6_paper.ipynb",
        "03_fourbar.ipynb",
        "04_tune_your_arm.ipynb",
        "05_robustness.ipynb",
    }


def test_notebooks_are_committed_without_outputs():
    import nbformat

    for path in NOTEBOOKS:
        nb = nbformat.read(path, as_version=4)
        for cell in nb.cells:
            if cell.cell_type == "code":
                assert not cell.outputs and cell.execution_count is None, f"{path.name} has outputs"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_notebook_runs(path, kernel_env):
    import nbformat
    from nbclient import NotebookClient

    nb = nbformat.read(path, as_version=4)
    client = NotebookClient(
        nb,
        kernel_name=KERNEL,
        timeout=CELL_TIMEOUT_S,
        resources={"metadata": {"path": str(kernel_env)}},
    )
    client.execute()  # raises CellExecutionError, naming the cell, on any error
    errors = [
        output
        for cell in nb.cells
        if cell.cell_type == "code"
        for output in cell.outputs
        if output.output_type == "error"
    ]
    assert not errors
    printed = "".join(o.get("text", "") for c in nb.cells if c.cell_type == "code" for o in c.outputs)
    assert "live view:" not in printed  # a headless run opens no meshcat server
    if path.stem == "04_tune_your_arm":  # its outputs go to the folder it names, and only there
        assert f"outputs go to {kernel_env}" in printed
        assert {p.suffix for p in kernel_env.iterdir()} == {".html", ".json"}


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_notebooks_show_the_figures_of_pdg_pin(path):
    """No notebook draws its own copy of a figure: they show pdg_pin.analysis.figures' Figures."""
    code = "\n".join("".join(c["source"]) for c in json.loads(path.read_text())["cells"] if c["cell_type"] == "code")
    assert "pyplot" not in code and "plt." not in code
