"""The README's examples run as written.

Convention (stated in the README's "Visualisation and notebooks" section):

- every ```python block runs, in order, in one shared namespace (like a session);
- in every ```bash block, each command starting with ``pdg `` runs (in-process, through
  ``pdg_pin.cli.main``) and must exit with 0; a line may chain commands with ``&&``:
  the ``pdg`` ones run, the others (``pip install``, ``pytest``) are the set-up and are
  left out; ``#`` starts a comment;
- a block right after the line ``<!-- not run by the tests -->`` is skipped.

Everything runs in a temporary working directory, so relative outputs land there.
"""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import pytest

README = Path(__file__).resolve().parent.parent / "README.md"
SKIP_MARK = "<!-- not run by the tests -->"
_FENCE = re.compile(r"^```(\w*)\n(.*?)^```", re.MULTILINE | re.DOTALL)


def blocks(language: str) -> list[tuple[int, str]]:
    """(line number, code) of the README's runnable blocks in ``language``."""
    text = README.read_text(encoding="utf-8")
    found = []
    for match in _FENCE.finditer(text):
        if match.group(1) != language:
            continue
        before = text[: match.start()].rstrip().splitlines()
        if before and before[-1].strip() == SKIP_MARK:
            continue
        found.append((text.count("\n", 0, match.start()) + 1, match.group(2)))
    return found


def pdg_commands() -> list[tuple[int, str]]:
    commands = []
    for line_no, code in blocks("bash"):
        for offset, line in enumerate(code.splitlines(), start=1):
            for part in line.split("&&"):
                words = shlex.split(part, comments=True)
                if words and words[0] == "pdg":
                    commands.append((line_no + offset, shlex.join(words)))
    return commands


def test_readme_has_runnable_examples():
    assert blocks("python"), "the README has no Python example"
    assert len(pdg_commands()) >= 3, "the README has too few pdg commands"


def test_readme_python_blocks_run(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    namespace: dict = {"__name__": "__readme__"}
    for line_no, code in blocks("python"):
        exec(compile(code, f"README.md:{line_no}", "exec"), namespace)


@pytest.mark.parametrize(("line_no", "command"), pdg_commands(), ids=lambda v: str(v))
def test_readme_pdg_command_runs(line_no, command, tmp_path, monkeypatch, capsys):
    from pdg_pin.cli import main

    monkeypatch.chdir(tmp_path)
    code = main(shlex.split(command)[1:])
    err = capsys.readouterr().err
    assert code == 0, f"README.md:{line_no}: '{command}' exited with {code}: {err[-500:]}"
