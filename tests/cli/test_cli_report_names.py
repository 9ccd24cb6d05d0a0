"""Names from the URDF in ``pdg compare``'s report.md and report.html: Markdown escaped
(no heading, image or link made of a name), and nothing in the page from a remote host."""

from __future__ import annotations

import re

from pdg_pin.cli import main

#: A robot name and a joint name that carry Markdown (newlines written as URDF character references).
ROBOT = "r&#10;![t](http://host/track.png)&#10;# heading"
JOINT = "j*1*&#10;- [x](https://host/link)"


def _pendulum(tmp_path):
    path = tmp_path / "named.urdf"
    path.write_text(f"""<?xml version="1.0"?>
<robot name="{ROBOT}">
  <link name="base"/>
  <joint name="{JOINT}" type="revolute">
    <parent link="base"/><child link="arm"/><axis xyz="1 0 0"/>
    <limit lower="-3.14" upper="3.14" effort="50" velocity="10"/>
  </joint>
  <link name="arm">
    <inertial><origin xyz="0 0.3 0"/><mass value="1"/>
      <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
    <visual><geometry><box size="0.02 0.3 0.02"/></geometry></visual>
  </link>
</robot>
""")
    return path


def test_names_cannot_make_markdown_or_fetch_from_a_host(capsys, tmp_path):
    out = tmp_path / "report"
    code = main(
        [
            "compare",
            str(_pendulum(tmp_path)),
            "--qd",
            "0.5",
            "--duration",
            "0.3",
            "--samples",
            "32",
            "--kp",
            "20",
            "--kd",
            "5",
            "--quiet",
            "--out",
            str(out),
            "--html",
        ]
    )
    _, err = capsys.readouterr()
    assert code == 0, err
    md = (out / "report.md").read_text(encoding="utf-8")
    headings = [line for line in md.splitlines() if line.startswith("#")]
    assert not any("heading" in h and not h.startswith("# r") for h in headings), headings
    assert not re.search(r"(?m)^!\[t\]", md) and not re.search(r"(?m)^- \[x\]", md)
    assert "](http" not in md.replace("\\](http", "")  # every bracket of a name is escaped
    page = (out / "report.html").read_text(encoding="utf-8")
    assert not re.search(r"""(src|href)\s*=\s*["']?(https?:)?//""", page)
    assert "<h2>heading" not in page and "<h1>heading" not in page and "<li><a" not in page
    assert "![t](http://host/track.png)" in page  # the name is shown as written
