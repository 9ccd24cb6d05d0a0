"""A message never quotes more than a few hundred characters of the input, also when it
passes on another engine's message (MuJoCo's) about a robot with a huge name."""

from __future__ import annotations

import pytest

from pdg_pin.cli import main

NAME = "r" * 300_000


def _point_mass_arm(tmp_path):
    """A moving link without rotational inertia: MuJoCo refuses it (mjMINVAL)."""
    path = tmp_path / "huge_name.urdf"
    path.write_text(f"""<?xml version="1.0"?>
<robot name="{NAME}">
  <link name="base"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><axis xyz="1 0 0"/>
    <limit lower="-3" upper="3" effort="50" velocity="5"/></joint>
  <link name="l1"><inertial><origin xyz="0 0.2 0"/><mass value="1"/>
    <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>
</robot>
""")
    return path


def test_another_engines_message_is_shortened(capsys, tmp_path):
    pytest.importorskip("mujoco")
    code = main(["crosscheck", str(_point_mass_arm(tmp_path)), "--samples", "4"])
    err = capsys.readouterr().err
    assert code != 0
    lines = err.strip().splitlines()
    assert lines and all(len(line) < 1000 for line in lines), max(len(line) for line in lines)
    assert "MuJoCo cannot load the URDF of rrr" in err


def test_a_line_is_cut_in_the_middle_keeping_its_start_and_end():
    from pdg_pin.cli._main import LINE_LIMIT, one_line

    text = "start " + "x" * 10_000 + " the fix"
    line = one_line(text)
    assert len(line) < LINE_LIMIT + 100 and line.startswith("start ") and line.endswith(" the fix")
    assert "characters left out" in line and one_line("short\nline") == "short line"
