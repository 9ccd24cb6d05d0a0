"""One self-contained HTML report of several runs of a robot: their animations side by
side on one clock, then the report's tables and figures.

:func:`report_html` / :func:`write_report_html` make the page ``pdg compare`` and ``pdg
reproduce --html`` write as ``DIR/report.html``. Each run gets a meshcat viewer of its
own; the scene they share (the robot, the floor, the target ghost, the camera, framed on
every run's swept volume) is stored once, and each viewer adds its run's tool path and
animation. One clock (``views/js/report.js``) plays, pauses and scrubs all of them. The
report's Markdown (``report.md``) follows, its figures inlined: the page needs no other
file and no network.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..exceptions import InputError
from ..outputs.writing import atomic_write
from ._markdown import markdown_html, text_of
from ._meshcat import meshcat, viewer_script
from .animation import DEFAULT_FPS, add_animation, scene_extent
from .camera import frame_points, view_direction
from .geometry import tool_path, visual_model
from .motion import animation_frames, path_configurations, playback_rate
from .recorder import SceneRecorder, asset, html_escape, js_commands, js_framing
from .scene import DEFAULT_STYLE, SceneStyle, draw_path, draw_scene, floor_height

if TYPE_CHECKING:
    from ..model.robot import Robot
    from ..simulation.driver import Trajectory

_PAGE = """<!DOCTYPE html>
<html>
<head><meta charset="utf-8"><title>{title}</title>
<style>
{css}
</style>
</head>
<body>
<h1>{heading}</h1>
<div class="pdg-panels">
{panels}
</div>
<div class="pdg-controls">
<button id="pdg-play" type="button">play</button>
<input id="pdg-time" type="range" value="0" aria-label="time">
<span class="pdg-time" id="pdg-clock">t = 0.00 s</span>
</div>
<p class="pdg-legend">{legend}</p>
{report}
<script>
{script}
</script>
<script>
{fit}
{timeline}
</script>
<script>
const pdgBase = {base};
const pdgRuns = {runs};
const pdgFraming = {framing};
const pdgViewers = [];
pdgRuns.forEach((commands, i) => {{
  if (commands === null) return;
  const viewer = new MeshCat.Viewer(document.getElementById("pdg-pane-" + i));
  pdgFitPane(viewer);
  pdgApply(viewer, pdgBase);
  pdgApply(viewer, commands);
  pdgKeepFramed(viewer, pdgFraming);
  pdgViewers.push(viewer);
}});
pdgTimeline(pdgViewers, {{
  duration: {duration}, speed: {speed}, t0: {t0},
  button: document.getElementById("pdg-play"),
  slider: document.getElementById("pdg-time"),
  label: document.getElementById("pdg-clock"),
}});
</script>
</body>
</html>
"""


def _panel(index: int, label: str, note: str | None) -> str:
    inner = (
        f'<div class="pdg-note">{html_escape(note)}</div>'
        if note is not None
        else (f'<div class="pdg-pane" id="pdg-pane-{index}"></div>')
    )
    return f'<div class="pdg-panel"><span class="pdg-label">{html_escape(label)}</span>{inner}</div>'


def report_html(
    robot: Robot,
    runs: Mapping[str, Trajectory | str],
    *,
    qd: Any | None = None,
    markdown: str = "",
    images: Mapping[str, bytes] | None = None,
    title: str | None = None,
    fps: float = DEFAULT_FPS,
    speed: float = 1.0,
    style: SceneStyle = DEFAULT_STYLE,
) -> str:
    """A self-contained HTML page: the runs animated side by side on one clock, then the
    report.

    Args:
        robot: the robot every run moves.
        runs: label -> a trajectory (anything with ``t`` (N,) [s] and ``q`` (N, nq)), or
            a note shown in that run's place (e.g. why it has no motion: it diverged).
        qd: the target posture (joint coordinates (n,)), drawn as a ghost in every panel.
        markdown: the report (``report.md``'s text), rendered below the animations; its
            first ``#`` heading is the page's heading.
        images: file name -> bytes of the images the Markdown shows (inlined).
        title: the page's title and heading when the Markdown has none.
        fps: most frames per second of the animations (lowered for a long or slow
            playback: :func:`~pdg_pin.views.motion.playback_rate`).
        speed: playback speed (1 = real time); the clock shows the runs' own time.
        style: floor grid, axes, background and tool paths of the scenes.

    Raises:
        InputError: no run to show, or a trajectory of the wrong shape.
    """
    if not runs:
        raise InputError("no run to show; give at least one trajectory", parameter="runs")
    moving = {label: run for label, run in runs.items() if not isinstance(run, str)}
    if not moving:
        raise InputError("no run to animate: every run is a note; give at least one trajectory", parameter="runs")
    geometry = visual_model(robot)  # within the limits of what an animation draws
    nodes = len(geometry.geometryObjects) * len(moving)  # every panel's keyframes are in the one page
    fps = min(playback_rate(run.t, fps=fps, speed=speed, nodes=nodes) for run in moving.values())
    frames = {label: animation_frames(robot, run.t, run.q, fps=fps, speed=speed) for label, run in moving.items()}
    extent = scene_extent(robot, list(frames.values()))
    framing = frame_points(extent, view_direction(robot.model))
    base = SceneRecorder()
    mc = meshcat()
    first = next(iter(frames.values()))
    visualizer = draw_scene(
        mc.Visualizer(window=base),
        robot,
        geometry,
        framing=framing,
        style=style,
        floor=floor_height(extent),
        qd=qd,
        rest=first[0],
    )
    per_run: list[list[bytes] | None] = []
    panels = []
    for index, (label, run) in enumerate(runs.items()):
        if isinstance(run, str):
            per_run.append(None)
            panels.append(_panel(index, label, run))
            continue
        recorder = SceneRecorder()
        viewer = mc.Visualizer(window=recorder)
        if style.path:
            draw_path(viewer, tool_path(robot.model, path_configurations(robot, run.t, run.q)))
        add_animation(viewer, visualizer, frames[label], fps=fps, play=False)
        per_run.append(recorder.commands())
        panels.append(_panel(index, label, None))
    heading, body = _split_heading(markdown, title or f"pdg_pin: {robot.name}")
    starts = [float(np.asarray(run.t)[0]) for run in runs.values() if not isinstance(run, str)]
    legend = (
        "The runs play on one clock: the button plays and pauses them, the slider scrubs them. "
        "Green: the target posture. Red line: the tool's path over the run. "
        "Drag in a view to turn it, scroll to zoom."
    )
    return _PAGE.format(
        title=html_escape(heading),
        heading=html_escape(heading),
        css=asset("report.css"),
        panels="\n".join(panels),
        legend=legend,
        report=markdown_html(body, images=images),
        script=viewer_script(),
        fit=asset("fit.js"),
        timeline=asset("report.js"),
        base=js_commands(base.commands()),
        runs="[" + ",\n".join("null" if c is None else js_commands(c) for c in per_run) + "]",
        framing=js_framing(framing),
        duration=json.dumps(max((len(f) - 1) / fps for f in frames.values())),
        speed=json.dumps(float(speed)),
        t0=json.dumps(min(starts)),
    )


def _split_heading(markdown: str, default: str) -> tuple[str, str]:
    """(the Markdown's first-line ``#`` heading or ``default``, the rest)."""
    first, _, rest = markdown.lstrip().partition("\n")
    if first.startswith("# "):
        return text_of(first[2:].strip()), rest
    return default, markdown


def write_report_html(
    path: str | os.PathLike[str], robot: Robot, runs: Mapping[str, Trajectory | str], **options: Any
) -> Path:
    """Write :func:`report_html` to ``path`` (atomically); ``options`` are its keywords.
    Returns the path written."""
    return atomic_write(path, report_html(robot, runs, **options))
