"""The layout of docs/architecture.md holds: the imports inside pdg_pin go one way (no
circle, function-local and TYPE_CHECKING imports included), down the ordered list of layers."""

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
                source = (
                    ".".join(parts[: len(parts) - node.level + 1] + ([node.module] if node.module else []))
                    if node.level
                    else (node.module or "")
                )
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
                circles.append([*path[path.index(nxt) :], nxt])
            elif nxt not in state:
                visit(nxt, [*path, nxt])
        state[node] = "done"

    for module in sorted(edges):
        if module not in state:
            visit(module, [module])
    assert circles == [], " / ".join(" -> ".join(c) for c in circles)


#: The layers, from the bottom up (docs/architecture.md): a module may import its own layer
#: and the layers before it, never one after it. A module belongs to the layer of the
#: longest prefix it starts with; every module of the package must belong to one.
LAYERS: tuple[tuple[str, tuple[str, ...]], ...] = (
    (
        "core",
        (
            "pdg_pin._version",
            "pdg_pin._frozen",
            "pdg_pin.exceptions",
            "pdg_pin.validation",
            "pdg_pin.spatial",
            "pdg_pin.resources",
        ),
    ),
    ("outputs", ("pdg_pin.outputs",)),
    ("intake", ("pdg_pin.intake",)),
    ("kernels", ("pdg_pin.kernels",)),
    ("model", ("pdg_pin.model",)),
    ("bounds", ("pdg_pin.bounds",)),
    ("tuning", ("pdg_pin.tuning",)),
    ("drives", ("pdg_pin.drives",)),
    ("simulation", ("pdg_pin.simulation",)),
    ("analysis", ("pdg_pin.analysis",)),
    ("products", ("pdg_pin.views", "pdg_pin.exporters", "pdg_pin.sweeps")),
    ("paper", ("pdg_pin.paper",)),
    ("cli", ("pdg_pin.cli", "pdg_pin.__main__")),
    ("api", ("pdg_pin",)),
)

#: Imports that still go up, each with the reason it is left (empty when the order holds).
KNOWN_UPWARD: dict[tuple[str, str], str] = {}


def layer_of(module: str) -> int | None:
    """Index in :data:`LAYERS` of the layer ``module`` belongs to (longest prefix)."""
    best: tuple[int, int] | None = None
    for index, (_, prefixes) in enumerate(LAYERS):
        for prefix in prefixes:
            if (module == prefix or module.startswith(prefix + ".")) and (best is None or len(prefix) > best[1]):
                best = (index, len(prefix))
    return None if best is None else best[0]


def upward_imports(edges: dict[str, set[str]]) -> list[str]:
    return sorted(
        f"{module} ({LAYERS[layer_of(module)][0]}) imports {target} ({LAYERS[layer_of(target)][0]})"
        for module, imported in edges.items()
        for target in imported
        if layer_of(target) > layer_of(module) and (module, target) not in KNOWN_UPWARD
    )


def test_every_module_belongs_to_a_layer():
    assert [m for m in _edges() if layer_of(m) is None] == []


def test_no_import_goes_up_the_layers():
    assert upward_imports(_edges()) == []


def test_the_layer_check_sees_an_upward_import():
    """The check itself can fail: the model importing the simulation (what 0.2 did, for
    Mechanism.stepper) and an intake module importing the Robot are caught; a downward
    import is not."""
    edges = {
        "pdg_pin.model.mechanism": {"pdg_pin.simulation.steppers"},
        "pdg_pin.intake.locking": {"pdg_pin.model.robot", "pdg_pin.exceptions"},
        "pdg_pin.cli.tune": {"pdg_pin.tuning.gains"},
    }
    assert upward_imports(edges) == [
        "pdg_pin.intake.locking (intake) imports pdg_pin.model.robot (model)",
        "pdg_pin.model.mechanism (model) imports pdg_pin.simulation.steppers (simulation)",
    ]


def test_the_known_upward_imports_still_exist():
    """An exemption outlives its import only by mistake: each must still be an edge."""
    edges = _edges()
    assert [pair for pair in KNOWN_UPWARD if pair[1] not in edges.get(pair[0], set())] == []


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
            id(node.body[0].value)
            for node in ast.walk(tree)
            if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef))
            and node.body
            and isinstance(node.body[0], ast.Expr)
            and isinstance(node.body[0].value, ast.Constant)
        }
        found += [
            f"{path.relative_to(PACKAGE)}:{node.lineno}: {node.value[:80]!r}"
            for node in ast.walk(tree)
            if isinstance(node, ast.Constant)
            and isinstance(node.value, str)
            and id(node) not in docstrings
            and _CLI_WORDS.search(node.value)
        ]
    assert found == [], "\n".join(found)


def test_no_test_module_imports_another():
    """Shared test data lives in the helpers of tests/ (``_reference``, ``random_chains``, ...):
    a test module imported by another only resolves when pytest happened to collect its
    folder first, so such a test fails when run on its own."""
    tests = Path(__file__).resolve().parent
    offenders = []
    for path in tests.rglob("test_*.py"):
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            names = (
                [a.name for a in node.names]
                if isinstance(node, ast.Import)
                else [node.module or ""]
                if isinstance(node, ast.ImportFrom) and not node.level
                else []
            )
            offenders += [
                f"{path.relative_to(tests)} imports {n}" for n in names if n.split(".")[0].startswith("test_")
            ]
    assert offenders == []
