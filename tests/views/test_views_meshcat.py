"""What the views rely on in meshcat (pinned in pyproject.toml): these tests fail when a
meshcat release changes it, before a page silently breaks.

- The HTML recorder mirrors the meshcat server's scene tree: a scene sent to both, command
  by command, must come back from the real server (``static_html``) exactly as the
  recorder lists it.
- The pages call into meshcat's bundled viewer: the methods and defaults they use must be
  in its JavaScript as the pages expect them.
"""

from __future__ import annotations

import importlib.metadata
import math
import re
from pathlib import Path

import numpy as np

from pdg_pin.views import camera, scene
from pdg_pin.views._meshcat import MESHCAT_VERSION, meshcat, viewer_script
from pdg_pin.views.animation import add_animation
from pdg_pin.views.geometry import tool_path, visual_model
from pdg_pin.views.live import _start_server, _stop_process
from pdg_pin.views.recorder import SceneRecorder

ROOT = Path(__file__).resolve().parents[2]


def test_the_installed_meshcat_is_the_pinned_one():
    assert importlib.metadata.version("meshcat") == MESHCAT_VERSION
    pinned = re.findall(r'"meshcat([^"]*)"', (ROOT / "pyproject.toml").read_text())
    assert pinned == [f"=={MESHCAT_VERSION}"]


class _Tee:
    """A meshcat window that hands every command to several windows."""

    def __init__(self, *windows):
        self.windows = windows

    def send(self, command):
        for window in self.windows:
            window.send(command)


def test_recorder_lists_the_scene_as_the_meshcat_server_replays_it(planar2):
    """Every kind of command the views send (objects, transforms, properties, an animation,
    and a delete) goes to the recorder and to a real meshcat server; the server's static
    page must hold the recorder's commands, byte for byte, in the same order."""
    mc = meshcat()
    proc, zmq_url, _ = _start_server()
    try:
        server = mc.Visualizer(zmq_url=zmq_url)
        recorder = SceneRecorder()
        viewer = mc.Visualizer(window=_Tee(recorder, server.window))
        t = np.linspace(0.0, 1.0, 11)
        frames = np.array([planar2.configuration(s * np.array([math.pi / 3, math.pi / 4])) for s in t])
        framing = camera.frame_camera(planar2, frames)
        visualizer = scene.draw_scene(
            viewer,
            planar2,
            visual_model(planar2),
            framing=framing,
            style=scene.SceneStyle(background=(1.0, 1.0, 1.0)),
            floor=0.0,
            qd=[math.pi / 3, math.pi / 4],
            rest=frames[0],
        )
        scene.draw_path(viewer, tool_path(planar2.model, frames))
        viewer["scratch"].set_object(mc.geometry.Box([0.1, 0.1, 0.1]))
        viewer["scratch"].delete()
        add_animation(viewer, visualizer, frames, fps=10)
        served = re.findall(r'data:application/octet-binary;base64,([A-Za-z0-9+/=]+)"', server.static_html())
    finally:
        _stop_process(proc)
    import base64

    recorded = [base64.b64encode(c).decode("ascii") for c in recorder.commands()]
    assert len(recorded) > 20 and served == recorded


#: Pieces of meshcat 0.3.2's viewer/dist/main.min.js the pages depend on, and why.
VIEWER_API = {
    "handle_command_bytearray(e){": "pdgApply feeds it the recorded commands",
    "seek(e){this.actions.forEach": "report.html's clock seeks every viewer's animator",
    "play(){this.clock.start()": "the clock schedules the actions with play() then pause()",
    "pause(){this.clock.stop()": "... and pause() must only stop meshcat's own clock",
    "this.animator=new": "viewer.animator",
    "this.controls=new": "viewer.controls (orbit): refit after a resize until the user moves it",
    'this.set_object(["Cameras","default","rotated"],': "the camera under /Cameras/default/rotated",
    'makeRotationX(Math.PI/2),this.set_transform(["Cameras","default","rotated"]': "rotated: z-up world",
    "PerspectiveCamera(75,1,.01,100)": "a perspective camera, whose fov the views set",
    'else this.object[e]="top_color"==e||"bottom_color"==e?t.map((e=>255*e)):t': "set_property('fov') assigns",
    "render(){this.controls.update(),this.camera.updateProjectionMatrix()": "... and each render applies it",
    "void 0===e&&(e=this.dom_element.offsetWidth),void 0===t&&(t=window.innerHeight)": "pdgFitPane: meshcat sizes a pane to the window's height",
    'rotateX(Math.PI/2),this.set_object(["Grid"]': "meshcat's own grid, hidden for the floor of pdg_pin",
    "new THREE.AxesHelper(.5)": "the axes are 0.5 m long (scaled to the scene)",
}


def test_the_viewer_script_has_what_the_pages_call():
    script = viewer_script()
    missing = {piece: why for piece, why in VIEWER_API.items() if piece not in script}
    assert not missing, f"meshcat's viewer changed: {missing}"
