"""3-D views of a robot's motion with meshcat.

- :func:`animation_html` / :func:`export_html`: one self-contained HTML animation of a run
  (meshcat's viewer inlined: it opens from disk, offline).
- :func:`report_html` / :func:`write_report_html`: several runs side by side on one clock,
  with a report's tables and figures (``pdg compare`` / ``pdg reproduce --html`` write it
  as ``DIR/report.html``).
- :class:`LiveView`: a live view on a meshcat server subprocess.
- :func:`frame_camera` / :class:`Framing`: one viewpoint for several views;
  :class:`SceneStyle`: floor grid, axes, background, tool path.
- :func:`visual_model`: the robot's visual geometry, built once per Robot.

meshcat is imported only when a view is made: ``import pdg_pin`` starts nothing.
See ``docs/views.md``.
"""

from .animation import DEFAULT_FPS, animation_html, empty_scene_html, export_html
from .camera import Framing, frame_camera
from .geometry import visual_model
from .live import LiveView
from .report_page import report_html, write_report_html
from .scene import GHOST_RGBA, SceneStyle

__all__ = [
    "DEFAULT_FPS",
    "GHOST_RGBA",
    "Framing",
    "LiveView",
    "SceneStyle",
    "animation_html",
    "empty_scene_html",
    "export_html",
    "frame_camera",
    "report_html",
    "visual_model",
    "write_report_html",
]
