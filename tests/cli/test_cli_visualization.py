"""The 3-D views through the CLI: ``pdg simulate --html/--view``, ``pdg compare/reproduce --html``."""

from __future__ import annotations

import json
import os
from pathlib import Path

from pdg_pin.cli import main

#: A short run and few bound samples keep these tests fast; the views depend on neither.
SHORT = ["--duration", "1", "--samples", "256"]
TASK = ["--qd", "1.0472", "0.7854"]


def _meshcat_servers_of(pid: int) -> list[int]:
    """Live meshcat server processes whose parent is ``pid`` (Linux /proc)."""
    found = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            stat = (entry / "stat").read_text()
            cmdline = (entry / "cmdline").read_bytes().replace(b"\0", b" ")
        except OSError:
            continue
        parent = int(stat.rsplit(")", 1)[1].split()[1])
        state = stat.rsplit(")", 1)[1].split()[0]
        if parent == pid and b"meshcat.servers.zmqserver" in cmdline and state != "Z":
            found.append(int(entry.name))
    return found


def test_simulate_html_writes_an_animation_and_reports_it(tmp_path, capsys):
    out = tmp_path / "run.html"
    code = main(["simulate", "planar2", "--method", "4", *TASK, *SHORT, "--html", str(out), "--json"])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    result = json.loads(captured.out)  # exactly one JSON object on stdout
    assert result["html"] == str(out)
    text = out.read_text(encoding="utf-8")
    assert "MeshCat.Viewer" in text and "handle_command_bytearray" in text


def test_simulate_view_plays_prints_the_url_and_leaves_no_server(capsys):
    code = main(
        [
            "simulate",
            "planar2",
            "--method",
            "4",
            *TASK,
            "--duration",
            "0.5",
            "--samples",
            "256",
            "--view",
            "--speed",
            "8",
            "--json",
        ]
    )
    captured = capsys.readouterr()
    assert code == 0, captured.err
    json.loads(captured.out)  # the URL went to stderr, stdout holds the JSON only
    assert "meshcat: open http://127.0.0.1:" in captured.err
    if Path("/proc").is_dir():
        assert _meshcat_servers_of(os.getpid()) == []


def test_compare_html_writes_one_report_page_with_every_method(tmp_path, capsys):
    """report.html holds report.md's tables, the figures and one animation per method."""
    out = tmp_path / "cmp"
    code = main(
        [
            "compare",
            "planar2",
            "--kp",
            "3.5",
            "1",
            "--kd",
            "3",
            "2",
            *TASK,
            *SHORT,
            "--out",
            str(out),
            "--html",
            "--json",
            "--quiet",
        ]
    )
    captured = capsys.readouterr()
    assert code == 0, captured.err
    result = json.loads(captured.out)
    assert result["html"] == ["report.html"]
    assert sorted(p.name for p in out.iterdir()) == sorted(result["files"] + result["html"])
    html = (out / "report.html").read_text(encoding="utf-8")
    assert html.count("new MeshCat.Viewer(") == 1  # one call, in the loop over the runs
    assert html.count('class="pdg-pane"') == 4 and html.count("<table>") >= 3
    assert html.count('src="data:image/png;base64,') == 4  # positions, l2, tau, torques


def test_bad_speed_is_refused_before_anything_runs(tmp_path, capsys):
    for bad in ("0", "-1", "nan", "fast"):
        code = main(
            [
                "compare",
                "planar2",
                "--kp",
                "3.5",
                "1",
                "--kd",
                "3",
                "2",
                *TASK,
                *SHORT,
                "--out",
                str(tmp_path / "cmp"),
                "--html",
                "--speed",
                bad,
            ]
        )
        err = capsys.readouterr().err
        assert code == 2 and err.startswith("pdg: error: argument --speed:") and err.count("\n") == 1, err
    assert not (tmp_path / "cmp").exists()
