"""Which robots load by name: the shipped models and example-robot-data's fixed-base arms.

:func:`resolve` turns what a user wrote (a name, a path) into a URDF path. A bare name is
always a registered robot; a path contains a ``/`` or ends in ``.urdf`` (or is a
:class:`os.PathLike`); a bare name that is also a file in the working directory is refused
as ambiguous (write ``./ur5`` for the file).
"""

from __future__ import annotations

import difflib
import importlib.resources
import os
from pathlib import Path

from ..exceptions import InputError, ModelError
from ..validation import QUOTE_LIMIT, shown, usable_path
from .meshes import is_file


def shipped_models_dir() -> Path:
    """Directory of the shipped URDF models (inside the wheel, or the source checkout)."""
    packaged = importlib.resources.files("pdg_pin") / "urdf"
    if packaged.is_dir():
        return Path(str(packaged))
    return Path(__file__).resolve().parents[2] / "urdf"  # editable install / checkout


def shipped_models() -> dict[str, Path]:
    """Shipped model name -> URDF path."""
    return {p.stem: p for p in sorted(shipped_models_dir().glob("*.urdf"))}


def example_robot_data_arms() -> list[str]:
    """Names of the fixed-base, URDF-described robots of example-robot-data."""
    try:
        import example_robot_data as erd
    except ImportError:  # pragma: no cover - a dependency, but stay usable without it
        return []
    return sorted(name for name, loader in erd.ROBOTS.items() if not loader.free_flyer and loader.urdf_filename)


def robot_names() -> list[str]:
    """The names :func:`pdg_pin.load_robot` knows: the shipped models, then the
    fixed-base arms of example-robot-data (any URDF loads by its path too)."""
    return list(shipped_models()) + example_robot_data_arms()


def _example_robot_data_names() -> set[str]:
    try:
        import example_robot_data as erd
    except ImportError:  # pragma: no cover
        return set()
    return set(erd.ROBOTS)


def _example_robot_data_urdf(name: str) -> tuple[Path, tuple[str, ...]]:
    """URDF path and package directories of an example-robot-data robot, without loading it."""
    import example_robot_data as erd
    from example_robot_data.robots_loader import getModelPath

    loader = erd.ROBOTS[name]
    if loader.free_flyer or not loader.urdf_filename:
        raise ModelError(
            f"'{name}' is a floating-base robot in example-robot-data; pdg_pin tunes fixed-base "
            "arms ({robot_list} lists them)",
            parameter="robot",
            also=("robot_list",),
        )
    relative = os.path.join(loader.path, loader.urdf_subpath, loader.urdf_filename)
    root = getModelPath(relative)
    # the package itself (share/example-robot-data), not all of share/: its package://
    # URIs resolve there, and mesh files may be nowhere else
    return Path(root) / relative, (str(Path(root).parent),)


def resolve(spec: str | os.PathLike[str]) -> tuple[str, Path, tuple[str, ...]]:
    """(name, URDF path, package dirs) of a robot spec (see the module docstring); the name is
    empty for a path."""
    if isinstance(spec, os.PathLike):
        return _urdf_path(os.fspath(spec))
    if not isinstance(spec, str):
        raise InputError(
            f"a robot is a registered name or a path to a .urdf file, got {shown(repr(spec))}", parameter="robot"
        )
    if spec.endswith(".urdf") or "/" in spec or os.sep in spec:
        return _urdf_path(spec)
    shipped = shipped_models()
    arms = example_robot_data_arms()
    registered = spec in shipped or spec in arms or spec in _example_robot_data_names()
    if is_file(Path(spec)):  # a bare name never loads a file, but says so when one is there
        raise ModelError(
            f"'{shown(spec)}' is both a registered robot and a file in the working directory; write "
            f"./{shown(spec)} to load the file, or run from another directory to load the robot"
            if registered
            else f"unknown robot '{shown(spec)}'; a bare name is a registered robot: to load the file "
            f"'{shown(spec)}' of the working directory as a URDF, write ./{shown(spec)}",
            parameter="robot",
        )
    if spec in shipped:
        return spec, shipped[spec], ()
    if registered:
        path, dirs = _example_robot_data_urdf(spec)  # refuses floating-base robots
        return spec, path, dirs
    known = list(shipped) + arms
    close = difflib.get_close_matches(spec, known, n=3, cutoff=0.5) if len(spec) <= QUOTE_LIMIT else []
    hint = f"did you mean {', '.join(close)}? " if close else ""
    raise ModelError(
        f"unknown robot '{shown(spec)}'; {hint}{{robot_list}} lists the names, or give a path to a .urdf file",
        parameter="robot",
        also=("robot_list",),
    )


def _urdf_path(text: str) -> tuple[str, Path, tuple[str, ...]]:
    path = usable_path(Path(text).expanduser(), "robot")
    if path.is_dir():
        raise ModelError(f"'{shown(text)}' is a directory; give the path of a .urdf file", parameter="robot")
    if not is_file(path):
        raise ModelError(
            f"URDF file '{shown(text)}' does not exist (or is not a regular file); check the path", parameter="robot"
        )
    return "", path, (str(path.resolve().parent),)
