"""docs/real-arm.md runs as written (the README's convention, tests/test_readme.py): every
```python block in order in one namespace; each ``pdg ...`` line of a ```bash block exits
with 0; a block right after ``<!-- not run by the tests -->`` is skipped."""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import pytest

DOC = Path(__file__).resolve().parent.parent / "docs" / "real-arm.md"
SKIP_MARK = "<!-- not run by the tests -->"
_FENCE = re.compile(r"^```(\w*)\n(.*?)^```", re.MULTILINE | re.DOTALL)


def _blocks(language: str) -> list[tuple[int, str]]:
    text = DOC.read_text(encoding="utf-8")
    found = []
    for match in _FENCE.finditer(text):
        before = text[: match.start()].rstrip().splitlines()
        if match.group(1) == language and not (before and before[-1].strip() == SKIP_MARK):
            found.append((text.count("\n", 0, match.start()) + 1, match.group(2)))
    return found


def _commands() -> list[tuple[int, str]]:
    return [(line_no + offset, line.strip()) for line_no, code in _blocks("bash")
            for offset, line in enumerate(code.splitlines(), start=1) if line.strip().startswith("pdg ")]


def test_the_walkthrough_covers_the_issue():
    text = " ".join(command for _, command in _commands())
    for needed in ("--ramp auto", "--control-period", "pdg check", "--saturate", "--gains"):
        assert needed in text
    assert "--certified" in DOC.read_text(encoding="utf-8")  # shown, not run until the certificate lands


@pytest.mark.parametrize(("line_no", "command"), _commands(), ids=lambda v: str(v))
def test_pdg_command_runs(line_no, command, tmp_path_factory, monkeypatch, capsys):
    from pdg_pin.cli import main

    monkeypatch.chdir(tmp_path_factory.getbasetemp())  # one directory: pdg check reads what pdg export wrote
    code = main(shlex.split(command)[1:] + ["--quiet"])
    err = capsys.readouterr().err
    assert code == 0, f"real-arm.md:{line_no}: '{command}' exited with {code}: {err[-500:]}"


def test_python_blocks_run(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    namespace: dict = {"__name__": "__doc__"}
    for line_no, code in _blocks("python"):
        exec(compile(code, f"real-arm.md:{line_no}", "exec"), namespace)
