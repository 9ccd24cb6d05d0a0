"""docs/export.md shows what the commands write: each ```bash block's pdg command runs
(exit 0), and the ```text block after it is the first lines of the file it writes (its
-o), or of what it prints; the ```python blocks run in order in one namespace."""

from __future__ import annotations

import itertools
import re
import shlex
from pathlib import Path

import pytest

DOC = Path(__file__).resolve().parent.parent / "docs" / "export.md"
_FENCE = re.compile(r"^```(\w*)\n(.*?)^```", re.MULTILINE | re.DOTALL)


def _blocks() -> list[tuple[str, str]]:
    return [(m.group(1), m.group(2)) for m in _FENCE.finditer(DOC.read_text(encoding="utf-8"))]


def _examples() -> list[tuple[str, str]]:
    """(pdg command, the text block shown after it)."""
    found, blocks = [], _blocks()
    for (language, code), (next_language, shown) in itertools.pairwise(blocks):
        if language == "bash" and next_language == "text":
            found.append((code.strip(), shown))
    return found


def test_every_format_has_an_example():
    commands = " ".join(command for command, _ in _examples())
    for fmt in ("mjcf", "ros2_control", "drake", "isaaclab", "json"):
        assert f"--format {fmt}" in commands
    assert "pdg crosscheck" in commands


@pytest.mark.parametrize(("command", "shown"), _examples(), ids=lambda v: v.split("\n")[0][:60])
def test_example_output_is_what_the_command_writes(command, shown, tmp_path, monkeypatch, capsys):
    pytest.importorskip("mujoco", reason="the crosscheck example needs MuJoCo")
    from pdg_pin.cli import main

    monkeypatch.chdir(tmp_path)
    words = shlex.split(command)
    assert words[0] == "pdg"
    code = main(words[1:])
    out, err = capsys.readouterr()
    assert code == 0, err
    written = (tmp_path / words[words.index("-o") + 1]).read_text() if "-o" in words else out
    assert written.splitlines()[: len(shown.splitlines())] == shown.splitlines()


def test_python_blocks_run(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    namespace: dict = {"__name__": "__doc__"}
    for language, code in _blocks():
        if language == "python":
            exec(compile(code, str(DOC), "exec"), namespace)
