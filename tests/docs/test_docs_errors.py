"""docs/errors.md's tables say what the code does: the limits' values are the constants',
the exit codes of signals the CLI's (tests/docs/test_docs.py runs its examples)."""

from __future__ import annotations

import signal
from pathlib import Path

import pdg_pin.bounds.compute
import pdg_pin.intake.locking
import pdg_pin.intake.structure
import pdg_pin.intake.urdf
import pdg_pin.intake.xml
import pdg_pin.resources
import pdg_pin.simulation.driver
import pdg_pin.validation

DOC = Path(__file__).resolve().parents[2] / "docs" / "errors.md"


def _rows(heading: str) -> dict[str, list[str]]:
    """The table under ``heading``: first cell -> the other cells."""
    text = DOC.read_text(encoding="utf-8").split(heading, 1)[1]
    rows = {}
    for line in text.splitlines():
        if line.startswith("|") and not line.startswith("|---"):
            cells = [c.strip() for c in line.strip("|").split("|")]
            rows[cells[0]] = cells[1:]
        elif rows and not line.startswith("|"):
            break
    return rows


def test_the_limits_are_the_constants():
    rows = {name: cells[0] for name, cells in _rows("## Resource limits").items()}
    gib = pdg_pin.resources.DEFAULT_BATCH_MEMORY / 2**30
    mib = pdg_pin.resources.MAX_MESH_BYTES / 2**20
    expected = {
        "tuned joints": f"{pdg_pin.bounds.compute.MAX_JOINTS}",
        "steps of one simulation": f"{pdg_pin.validation.MAX_STEPS:,}".replace(",", " "),
        "animation playback (`--speed`)": f"{pdg_pin.resources.MAX_PLAYBACK:g} s",
        "visual elements an animation draws": f"{pdg_pin.resources.MAX_VISUALS}",
        "mesh bytes an animation embeds": f"{mib:g} MiB",
        "check run of a suggested `dt` after a divergence": f"{pdg_pin.simulation.driver.MAX_CHECK_STEPS:,} steps".replace(
            ",", " "
        ),
    }
    for name, value in expected.items():
        assert rows[name] == value, (name, rows[name], value)
    assert rows["random samples of the bounds"] == f"1 .. {pdg_pin.bounds.compute.MAX_SAMPLES:,}".replace(",", " ")
    assert rows["`simulate_batch` memory (q and qdot of every step of every rollout, twice)"] == f"{gib:g} GiB"
    keyframes = f"{pdg_pin.resources.MAX_KEYFRAMES:,}".replace(",", " ")
    assert (
        rows["animation keyframes"]
        == f"{pdg_pin.resources.MAX_FRAMES}, and {keyframes} (keyframe, visual element) pairs"
    )
    intake = pdg_pin.intake.urdf
    assert rows["URDF file size, links, moving joints, chain depth"] == (
        f"{intake.MAX_URDF_BYTES // 10**6} MB, {pdg_pin.intake.structure.MAX_LINKS}, {intake.MAX_MOVING_JOINTS}, "
        f"{intake.MAX_CHAIN_JOINTS}"
    )
    assert float(rows["target or start"].split()[0]) == pdg_pin.validation.MAX_COORDINATE
    assert rows["XML nesting of a URDF"] == f"{pdg_pin.intake.xml.MAX_XML_DEPTH} elements"
    assert f"; {pdg_pin.intake.locking.MAX_LOCKED_MAGNITUDE:g} rad or m" in rows["locked coordinate (`--lock J=V`)"]


def test_the_exit_codes_of_signals():
    codes = _rows("## Error classes and exit codes")["SIGINT (Ctrl-C), SIGHUP, SIGTERM"][1]
    assert codes.startswith(f"{128 + signal.SIGINT}, {128 + signal.SIGHUP}, {128 + signal.SIGTERM}")
