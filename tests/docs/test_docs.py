"""The README and every docs/*.md run as written.

Convention (stated in the README's "The docs are tested" section):

- every ```python block of a file runs, in order, in one namespace per file (like a session);
- in every ```bash block, each command starting with ``pdg `` runs (in-process, through
  ``pdg_pin.cli.main``) and must exit with 0; a line may chain commands with ``&&``: the
  ``pdg`` ones run, the others (``pip install``, ``pytest``) are the set-up and are left out;
  ``#`` starts a comment;
- a ```text block right after a ```bash block of one ``pdg`` command is what that command
  writes: the first lines of its ``-o`` file, or of what it prints; a line ``...`` in it
  stands for lines left out, and the lines after it follow, as shown, somewhere later;
  in a shown line, ``<version>`` stands for a dependency's version and ``<number>`` for a
  number (what a new release of an engine may change: its version, round-off), the rest is
  compared exactly;
- a block right after the line ``<!-- not run by the tests -->`` is skipped.

Everything runs in a temporary working directory, one per file (a command may read what
an earlier command of the same file wrote), so relative outputs land there.
"""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
SKIP_MARK = "<!-- not run by the tests -->"
_FENCE = re.compile(r"^```(\w*)\n(.*?)^```", re.MULTILINE | re.DOTALL)


def blocks(path: Path) -> list[tuple[int, str, str]]:
    """(line number, language, code) of the runnable blocks of ``path``, in order."""
    text = path.read_text(encoding="utf-8")
    found = []
    for match in _FENCE.finditer(text):
        before = text[: match.start()].rstrip().splitlines()
        if before and before[-1].strip() == SKIP_MARK:
            continue
        found.append((text.count("\n", 0, match.start()) + 1, match.group(1), match.group(2)))
    return found


def _pdg_words(code: str) -> list[list[str]]:
    commands = []
    for line in code.splitlines():
        for part in line.split("&&"):
            words = shlex.split(part, comments=True)
            if words and words[0] == "pdg":
                commands.append(words)
    return commands


def commands() -> list[tuple[str, str, list[str] | None]]:
    """(where, command, the lines it must write or None) of every doc's pdg commands."""
    found = []
    for path in DOCS:
        listed = blocks(path)
        for k, (line_no, language, code) in enumerate(listed):
            if language != "bash":
                continue
            words = _pdg_words(code)
            shown = None
            if len(words) == 1 and k + 1 < len(listed) and listed[k + 1][1] == "text":
                shown = listed[k + 1][2].splitlines()
            for w in words:
                found.append((f"{path.name}:{line_no}", shlex.join(w), shown))
    return found


def test_the_docs_have_runnable_examples():
    readme = blocks(ROOT / "README.md")
    assert any(language == "python" for _, language, _ in readme), "the README has no Python example"
    assert len([c for c in commands() if c[0].startswith("README")]) >= 3, "the README has too few pdg commands"
    # docs/export.md shows the first lines of every format's file, and pdg crosscheck's output
    shown = " ".join(command for where, command, lines in commands() if where.startswith("export") and lines)
    for fmt in ("mjcf", "ros2_control", "drake", "isaaclab", "json"):
        assert f"--format {fmt}" in shown, fmt
    assert "pdg crosscheck" in shown


@pytest.mark.parametrize("path", DOCS, ids=lambda p: p.name)
def test_python_blocks_run(path, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    namespace: dict = {"__name__": "__doc__"}
    for line_no, language, code in blocks(path):
        if language == "python":
            exec(compile(code, f"{path.name}:{line_no}", "exec"), namespace)


@pytest.fixture(scope="module")
def workdirs(tmp_path_factory):
    """One working directory per documentation file, shared by its commands in order."""
    made: dict[str, Path] = {}

    def of(where: str) -> Path:
        name = where.split(":")[0]
        if name not in made:
            made[name] = tmp_path_factory.mktemp(name.replace(".", "_"))
        return made[name]

    return of


@pytest.mark.parametrize(("where", "command", "shown"), commands(), ids=lambda v: v if isinstance(v, str) else "")
def test_pdg_command_runs(where, command, shown, workdirs, monkeypatch, capsys):
    from pdg_pin.cli import main

    words = shlex.split(command)
    tmp_path = workdirs(where)
    monkeypatch.chdir(tmp_path)
    code = main(words[1:])
    out, err = capsys.readouterr()
    assert code == 0, f"{where}: '{command}' exited with {code}: {err[-500:]}"
    if shown is not None:
        target = next((words[i + 1] for i, w in enumerate(words[:-1]) if w in ("-o", "--output")), None)
        written = (tmp_path / target).read_text() if target else out
        assert shows(written.splitlines(), shown), f"{where}: the lines shown are not what it writes"


#: A line of a ```text block standing for lines of the output left out.
ELLIPSIS = "..."


#: Placeholders of a shown line and what they match.
PLACEHOLDERS = {"<version>": r"\d+(?:\.\d+)+", "<number>": r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"}
_PLACEHOLDER = re.compile("|".join(re.escape(p) for p in PLACEHOLDERS))


def _line_pattern(shown: str) -> re.Pattern[str]:
    """``shown`` as a pattern: its text literally, each placeholder as what it stands for."""
    pieces, at = [], 0
    for match in _PLACEHOLDER.finditer(shown):
        pieces += [re.escape(shown[at : match.start()]), PLACEHOLDERS[match.group()]]
        at = match.end()
    return re.compile("".join([*pieces, re.escape(shown[at:])]))


def _same(written: list[str], shown: list[str]) -> bool:
    return len(written) == len(shown) and all(_line_pattern(s).fullmatch(w) for w, s in zip(written, shown))


def shows(written: list[str], shown: list[str]) -> bool:
    """Whether ``shown`` is what was ``written``: its first lines, and after each line
    :data:`ELLIPSIS` the next lines shown, contiguous, later in what was written."""
    parts: list[list[str]] = [[]]
    for line in shown:
        if line == ELLIPSIS:
            parts.append([])
        else:
            parts[-1].append(line)
    if not _same(written[: len(parts[0])], parts[0]):
        return False
    at = len(parts[0])
    for part in parts[1:]:
        found = next(
            (i for i in range(at, len(written) - len(part) + 1) if _same(written[i : i + len(part)], part)), None
        )
        if found is None:
            return False
        at = found + len(part)
    return True


def test_shown_lines_with_an_ellipsis():
    written = ["a", "b", "c", "d", "e"]
    assert shows(written, ["a", "b"]) and shows(written, ["a", "...", "c", "d"]) and shows(written, ["...", "e"])
    assert not shows(written, ["b"])  # the first lines, not any lines
    assert not shows(written, ["a", "...", "c", "e"])  # each part contiguous
    assert not shows(written, ["a", "...", "d", "...", "c"])  # in order
    assert not shows(written, ["a", "...", "f"])


def test_shown_lines_with_placeholders():
    written = ["engine 4.2.0 against 1.10", "largest 8.96e-16, tolerance 1e-06: agree"]
    assert shows(written, ["engine <version> against <version>", "largest <number>, tolerance 1e-06: agree"])
    assert not shows(written, ["engine <version> against 1.9"])  # the rest exactly
    assert not shows(written, ["engine 4.2.0 against 1.10", "largest <number>, tolerance 1e-07: agree"])
    assert not shows(["engine 4.2.0.x"], ["engine <version>"])  # a whole line, not a prefix
    assert not shows(["a(b"], ["a<number>b"])  # a placeholder is not a wildcard
