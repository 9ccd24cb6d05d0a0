"""Exported files whatever the URDF's names: every generated script compiles and its
docstring reads back the name, the ros2_control YAML reads back every joint name with
libyaml and with pure-Python PyYAML; bad arguments of export() and check() are InputErrors."""

from __future__ import annotations

import ast
import warnings

import pytest
import yaml

from pdg_pin import InputError, PdgWarning, check, compute_bounds, load_robot, tune
from pdg_pin.exporters import export, export_text

ROBOT = 'r\\x"""q'
#: Joint names: a backslash escape cut short, quotes, a character outside the BMP,
#: a YAML 1.1 line break (NEL) and a Unicode line separator.
JOINTS = ('j\\x"""1', "j\U0001f600\u00e9", "j\u0085\u2028'2")


def _urdf(robot: str, joints: tuple[str, ...]) -> str:
    def attr(text: str) -> str:
        return "".join(c if c.isalnum() or c in " _-" else f"&#{ord(c)};" for c in text)

    links = ['<link name="base"/>']
    parts = []
    parent = "base"
    for i, name in enumerate(joints):
        child = f"l{i}"
        parts.append(
            f'<joint name="{attr(name)}" type="revolute"><parent link="{parent}"/><child link="{child}"/>'
            '<axis xyz="0 0 1"/><origin xyz="0.3 0 0"/>'
            '<limit lower="-3" upper="3" effort="100" velocity="5"/></joint>'
        )
        links.append(
            f'<link name="{child}"><inertial><origin xyz="0.15 0 0"/><mass value="1"/>'
            '<inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>'
        )
        parent = child
    # the axes vertical but the first tilted, so that gravity loads the joints
    parts[0] = parts[0].replace('<axis xyz="0 0 1"/>', '<axis xyz="0 1 0"/>')
    return f'<?xml version="1.0"?><robot name="{attr(robot)}">{"".join(links + parts)}</robot>'


@pytest.fixture(scope="module")
def named(tmp_path_factory):
    path = tmp_path_factory.mktemp("names") / "named.urdf"
    path.write_text(_urdf(ROBOT, JOINTS), encoding="utf-8")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PdgWarning)
        robot = load_robot(str(path))
        gains = tune(robot, 4, bounds=compute_bounds(robot, samples=64, refine=False))
    assert robot.name == ROBOT and tuple(robot.actuated_joints) == JOINTS
    return robot, gains


@pytest.mark.parametrize("fmt", ["drake", "isaaclab"])
def test_generated_scripts_compile_whatever_the_names(named, fmt):
    robot, gains = named
    text = export_text(robot, gains, fmt, qd=[0.1, 0.1, 0.1])
    tree = compile(text, f"{fmt}_export", "exec", ast.PyCF_ONLY_AST)
    docstring = ast.get_docstring(tree)
    assert docstring is not None and ROBOT in docstring


def test_ros2_control_yaml_reads_back_every_name(named):
    robot, gains = named
    text = export_text(robot, gains, "ros2_control", qd=[0.1, 0.1, 0.1])
    assert "\\ud83d" not in text  # no surrogate escapes
    for loader in (yaml.SafeLoader, getattr(yaml, "CSafeLoader", yaml.SafeLoader)):
        found = set(_strings(yaml.load(text, Loader=loader)))
        assert set(JOINTS) <= found, (loader, found)


def _strings(node):
    """Every string of a YAML document (keys and values)."""
    if isinstance(node, dict):
        for key, value in node.items():
            yield from _strings(key)
            yield from _strings(value)
    elif isinstance(node, list):
        for value in node:
            yield from _strings(value)
    elif isinstance(node, str):
        yield node


def test_export_refuses_bad_arguments_as_input_errors(named, tmp_path):
    robot, gains = named
    for args, says in [
        ((robot, gains, "json", 123), "path must be a file name"),
        ((robot, gains, ["json"], tmp_path / "g.json"), "fmt must be a format name"),
        (("planar2", gains, "json", tmp_path / "g.json"), "robot must be a Robot"),
        ((robot, gains, "json", b"g.json"), "path must be a file name"),
    ]:
        with pytest.raises(InputError, match=says):
            export(*args)


def test_check_names_the_control_period_it_was_given(planar2):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PdgWarning)
        gains = tune(planar2, 4)
    bounds = compute_bounds(planar2, samples=64, refine=False)
    with pytest.raises(InputError, match="control_period must be a number"):
        check(planar2, gains, bounds=bounds, control_period="0.001")  # type: ignore[arg-type]
    with pytest.raises(InputError, match="control_period must be > 0, got -1"):
        check(planar2, gains, bounds=bounds, control_period=-1.0)  # without a task: not "holds"
    with pytest.raises(InputError, match="control_period must be > 0, got -1"):
        check(planar2, gains, bounds=bounds, control_period=-1.0, qd=[0.5, 0.5])
