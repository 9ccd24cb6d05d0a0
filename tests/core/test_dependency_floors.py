"""The declared dependency floors are true: no NumPy function newer than the NumPy floor
is called, and SciPy's and Matplotlib's floors run on that NumPy."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

tomllib = pytest.importorskip("tomllib", reason="reads pyproject.toml with Python 3.11's tomllib")

ROOT = Path(__file__).resolve().parents[2]

#: NumPy functions added in 2.x, with the release that added them (NumPy's release notes).
NUMPY_ADDED = {
    "trapezoid": (2, 0),
    "vecdot": (2, 0),
    "matrix_transpose": (2, 0),
    "permute_dims": (2, 0),
    "concat": (2, 0),
    "isdtype": (2, 0),
    "unique_values": (2, 0),
    "unique_counts": (2, 0),
    "unique_inverse": (2, 0),
    "unique_all": (2, 0),
    "bitwise_count": (2, 0),
    "astype": (2, 0),
    "acos": (2, 0),
    "asin": (2, 0),
    "atan": (2, 0),
    "atan2": (2, 0),
    "pow": (2, 0),
    "vector_norm": (2, 0),
    "matrix_norm": (2, 0),
    "svdvals": (2, 0),
    "unstack": (2, 1),
    "cumulative_sum": (2, 1),
    "cumulative_prod": (2, 1),
    "matvec": (2, 2),
    "vecmat": (2, 2),
}
#: The first releases that run on NumPy 2.
ON_NUMPY_2 = {"scipy": (1, 13), "matplotlib": (3, 9)}


def _floors() -> dict[str, tuple[int, ...]]:
    document = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    floors = {}
    for requirement in document["project"]["dependencies"]:
        found = re.match(r"([A-Za-z0-9_.-]+)\s*>=\s*([0-9.]+)", requirement)
        if found:
            floors[found[1].lower()] = tuple(int(p) for p in found[2].split("."))
    return floors


def test_no_numpy_function_newer_than_the_floor():
    floor = _floors()["numpy"]
    used = {}
    for path in (ROOT / "pdg_pin").rglob("*.py"):
        for name in re.findall(r"\bnp\.(?:linalg\.)?([a-z_]+)\(", path.read_text(encoding="utf-8")):
            if name in NUMPY_ADDED and NUMPY_ADDED[name] > floor[:2]:
                used[name] = path.relative_to(ROOT).as_posix()
    assert not used, f"numpy>={'.'.join(map(str, floor))} is declared, but these need more: {used}"


def test_scipy_and_matplotlib_floors_run_on_the_numpy_floor():
    floors = _floors()
    if floors["numpy"] >= (2,):
        for name, first in ON_NUMPY_2.items():
            assert floors[name] >= first, f"{name}>={floors[name]} does not run on NumPy 2"
