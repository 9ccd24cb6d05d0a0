"""A live meshcat view of a robot: Pinocchio's ``MeshcatVisualizer`` on a meshcat server.

:class:`LiveView` starts a meshcat server subprocess, prints nothing itself (its
:attr:`~LiveView.url` is for the caller to show), plays a motion in real time (or at
``speed``), replays on request, and stops the server on :meth:`LiveView.close` (also at
exit, and when the parent process dies, on Linux). The scene is the one of the HTML
pages (floor, target ghost, camera), drawn through the server instead of the recorder.
"""

from __future__ import annotations

import atexit
import contextlib
import io
import subprocess
import sys
import threading
import time
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from ..exceptions import PdgError
from ._meshcat import meshcat
from .animation import DEFAULT_FPS, scene_extent
from .camera import frame_points, set_camera, view_direction
from .geometry import tool_path, visual_model
from .motion import animation_frames, configurations, path_configurations, playback_rate, rest_configuration
from .scene import (
    DEFAULT_STYLE,
    SceneStyle,
    draw_floor,
    draw_path,
    draw_scene,
    floor_height,
)

if TYPE_CHECKING:
    from ..model.robot import Robot

#: Seconds to wait for a meshcat server to report its URLs before giving up.
_SERVER_START_TIMEOUT = 30.0
#: Milliseconds a request to the meshcat server may take before the server is
#: considered dead (a REQ socket would otherwise block forever).
_SERVER_REQUEST_TIMEOUT_MS = 20_000
#: Seconds to wait for the server to exit after SIGTERM before killing it.
_SERVER_STOP_TIMEOUT = 5.0


def _die_with_parent() -> None:  # pragma: no cover - runs in the child before exec
    """Ask Linux to SIGTERM this (child) process when its parent dies: no orphan server."""
    try:
        import ctypes
        import signal

        libc = ctypes.CDLL("libc.so.6", use_errno=True)
        pr_set_pdeathsig = 1
        libc.prctl(pr_set_pdeathsig, signal.SIGTERM)
    except (OSError, AttributeError):
        pass


def _start_server() -> tuple[subprocess.Popen[bytes], str, str]:
    """Start a meshcat server subprocess; return (process, zmq URL, web URL).

    The server picks free ports itself (zmq from 6000, web from 7000, counting up when
    busy), so parallel servers do not collide. Its output is drained by a thread so that
    a chatty server never blocks on a full pipe.
    """
    meshcat()
    args = [sys.executable, "-u", "-m", "meshcat.servers.zmqserver"]
    preexec = _die_with_parent if sys.platform.startswith("linux") else None
    try:
        proc = subprocess.Popen(
            args,
            stdout=subprocess.PIPE,
            stderr=subprocess.DEVNULL,
            stdin=subprocess.DEVNULL,
            start_new_session=True,
            preexec_fn=preexec,  # only prctl, before exec: no lock it could deadlock on
        )
    except OSError as exc:
        raise PdgError(f"cannot start the meshcat server: {exc.strerror}") from None
    urls: dict[str, str] = {}
    ready = threading.Event()

    def drain() -> None:
        assert proc.stdout is not None
        for raw in proc.stdout:
            line = raw.decode("utf-8", "replace").strip()
            for key in ("zmq_url", "web_url"):
                if line.startswith(key + "="):
                    urls[key] = line.split("=", 1)[1]
            if len(urls) == 2:
                ready.set()
        ready.set()

    threading.Thread(target=drain, name="meshcat-server-output", daemon=True).start()
    if not ready.wait(_SERVER_START_TIMEOUT) or len(urls) != 2:
        _stop_process(proc)
        raise PdgError(
            "the meshcat server did not start (no URL within "
            f"{_SERVER_START_TIMEOUT:.0f} s); check that 'python -m meshcat.servers.zmqserver' runs"
        )
    return proc, urls["zmq_url"], urls["web_url"]


def _stop_process(proc: subprocess.Popen[bytes]) -> None:
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=_SERVER_STOP_TIMEOUT)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    if proc.stdout is not None:
        proc.stdout.close()


class LiveView:
    """A live meshcat view of a robot (Pinocchio's ``MeshcatVisualizer``).

    Starts its own meshcat server subprocess; open :attr:`url` in a browser. Use it as a
    context manager, or call :meth:`close`: the server is stopped then (and at
    interpreter exit; on Linux also when this process dies).

    Example::

        with LiveView(robot, qd=qd) as view:
            print(view.url)
            view.play(traj.t, traj.q, speed=0.5)
    """

    def __init__(self, robot: Robot, *, qd: Any | None = None, style: SceneStyle = DEFAULT_STYLE) -> None:
        mc = meshcat()
        import zmq

        self.robot = robot
        self._style = style
        self._proc: subprocess.Popen[bytes] | None = None
        self._proc, zmq_url, self.url = _start_server()
        atexit.register(self.close)
        try:
            with contextlib.redirect_stdout(io.StringIO()):  # meshcat prints the URL itself
                self.viewer = mc.Visualizer(zmq_url=zmq_url)
            socket = self.viewer.window.zmq_socket
            socket.setsockopt(zmq.RCVTIMEO, _SERVER_REQUEST_TIMEOUT_MS)
            socket.setsockopt(zmq.SNDTIMEO, _SERVER_REQUEST_TIMEOUT_MS)
            socket.setsockopt(zmq.LINGER, 0)
            rest = rest_configuration(robot)
            extent = scene_extent(robot, [rest[None]])
            framing = frame_points(extent, view_direction(robot.model))
            self.viz = draw_scene(
                self.viewer,
                robot,
                visual_model(robot),
                framing=framing,
                style=style,
                floor=floor_height(extent),
                qd=qd,
                rest=rest,
            )
        except BaseException:
            self.close()
            raise

    def _frame(self, q_frames: NDArray[np.float64], q_path: NDArray[np.float64]) -> None:
        """Aim the camera at the volume the robot sweeps over ``q_frames`` (F, nq), the
        floor under it, and draw the tool's path through ``q_path`` (K, nq)."""
        extent = scene_extent(self.robot, [q_frames])
        framing = frame_points(extent, view_direction(self.robot.model))
        set_camera(self.viewer, framing)
        if self._style.grid:
            draw_floor(self.viewer, framing, floor_height(extent))
        if self._style.path:
            draw_path(self.viewer, tool_path(self.robot.model, q_path))

    def display(self, q: Any) -> None:
        """Show one configuration (nq,) or joint coordinates (n,)."""
        _, q_a = configurations(self.robot, [0.0], np.asarray(q, dtype=float).reshape(1, -1))
        self.viz.display(q_a[0])

    def play(self, t: Any, q: Any, *, speed: float = 1.0, fps: float = DEFAULT_FPS, frame: bool = True) -> None:
        """Play a trajectory in the viewer at ``speed`` x real time (blocks until done).

        Args:
            t: times [s], shape (N,).
            q: configurations (N, nq) or joint coordinates (N, n).
            speed: 1 = real time, 2 = twice as fast.
            fps: display updates per second of wall time.
            frame: first aim the camera so that the whole motion is in view (and draw
                the tool's path).
        """
        fps = playback_rate(t, fps=fps, speed=speed, nodes=None)
        frames = animation_frames(self.robot, t, q, fps=fps, speed=speed)
        if frame:
            self._frame(frames, path_configurations(self.robot, t, q))
        start = time.perf_counter()
        for k, qk in enumerate(frames):
            delay = start + k / fps - time.perf_counter()
            if delay > 0:
                time.sleep(delay)
            self.viz.display(qk)

    def jupyter_cell(self, height: int = 400) -> Any:
        """The live view as an IPython HTML iframe, to show inside a notebook (make it
        the last expression of a cell, or pass it to ``IPython.display.display``)."""
        return self.viewer.jupyter_cell(height=height)

    def close(self) -> None:
        """Stop the meshcat server (idempotent)."""
        proc = getattr(self, "_proc", None)
        if proc is None:
            return
        viewer = getattr(self, "viewer", None)
        if viewer is not None:
            with contextlib.suppress(Exception):
                viewer.window.zmq_socket.close(linger=0)
        _stop_process(proc)
        self._proc = None
        atexit.unregister(self.close)

    @property
    def running(self) -> bool:
        """Whether the server subprocess is alive."""
        return self._proc is not None and self._proc.poll() is None

    def __enter__(self) -> LiveView:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def __del__(self) -> None:  # last resort; close() is the way
        with contextlib.suppress(Exception):
            self.close()
