"""The layout of docs/architecture.md holds: the imports inside pdg_pin go one way (no
circle, function-local and TYPE_CHECKING imports included), and the core never imports the
paper's layer or the CLI."""

from __future__ import annotations

import ast
import re
from pathlib import Path

PACKAGE = Path(__file__).resolve().parent.parent / "pdg_pin"


def _edges() -> dict[str, set[str]]:
    """Module -> the pdg_pin modules it imports (anywhere in its text). ``from X import a``
    depends on the module X.a if there is one, else on X itself (a name X defines: from a
    package, its ``__init__``); ``import X.Y`` on X.Y."""
    modules = {
        ".".join(("pdg_pin", *f.relative_to(PACKAGE).with_suffix("").parts)).removesuffix(".__init__"): f
        for f in PACKAGE.rglob("*.py")
    }
    edges: dict[str, set[str]] = {m: set() for m in modules}
    for name, path in modules.items():
        base = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                parts = base.split(".")
                source = (".".join(parts[: len(parts) - node.level + 1] + ([node.module] if node.module else []))
                          if node.level else (node.module or ""))
                targets = [f"{source}.{a.name}" if f"{source}.{a.name}" in modules else source for a in node.names]
            else:
                continue
            edges[name].update(t for t in targets if t in modules and t != name)
    return edges


def test_no_import_circle():
    edges, state, circles = _edges(), {}, []

    def visit(node: str, path: list[str]) -> None:
        state[node] = "open"
        for nxt in sorted(edges[node]):
            if state.get(nxt) == "open":
                circles.append([*path[path.index(nxt):], nxt])
            elif nxt not in state:
                visit(nxt, [*path, nxt])
        state[node] = "done"

    for module in sorted(edges):
        if module not in state:
            visit(module, [module])
    assert circles == [], " / ".join(" -> ".join(c) for c in circles)


def test_the_core_knows_neither_the_paper_nor_the_cli():
    for module, imported in _edges().items():
        if module.startswith(("pdg_pin.paper", "pdg_pin.cli")) or module in ("pdg_pin", "pdg_pin.__main__"):
            continue
        above = sorted(m for m in imported if m.startswith(("pdg_pin.paper", "pdg_pin.cli")))
        assert above == [], f"{module} imports {above}"


_CLI_WORDS = re.compile(
    r"(^|[\s('\"])--[a-z]|['`]pdg |\bpdg (robots|tune|export|bounds|simulate|check|compare|sweep|reproduce|crosscheck)\b"
)


def test_library_messages_speak_of_parameters_not_flags():
    """Outside the CLI no string but a docstring names a flag or a ``pdg`` command: a
    message names a parameter as ``{parameter}`` (or a LIBRARY_TERMS placeholder) and the
    CLI words it."""
    found = []
    for path in sorted(PACKAGE.rglob("*.py")):
        if "cli" in path.relative_to(PACKAGE).parts:
            continue
        tree = ast.parse(path.read_text(encoding="utf-8"))
        docstrings = {
            id(node.body[0].value) for node in ast.walk(tree)
            if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef))
            and node.body and isinstance(node.body[0], ast.Expr) and isinstance(node.body[0].value, ast.Constant)
        }
        found += [f"{path.relative_to(PACKAGE)}:{node.lineno}: {node.value[:80]!r}" for node in ast.walk(tree)
                  if isinstance(node, ast.Constant) and isinstance(node.value, str)
                  and id(node) not in docstrings and _CLI_WORDS.search(node.value)]
    assert found == [], "\n".join(found)
