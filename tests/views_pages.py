"""Reading pdg_pin's HTML pages back: the meshcat commands they hold, decoded."""

from __future__ import annotations

import base64
import json
import re
from dataclasses import dataclass
from typing import Any

import numpy as np

from pdg_pin.views import Framing


@dataclass(frozen=True)
class Run:
    """The least a view needs of a run: times (N,) and configurations (N, nq)."""

    t: np.ndarray
    q: np.ndarray


def decode(payload: str) -> dict[str, Any]:
    import umsgpack

    return umsgpack.unpackb(base64.b64decode(payload))


def commands(html: str) -> list[dict[str, Any]]:
    """Every meshcat command of a page (one base64 string per line), in page order."""
    return [decode(p) for p in re.findall(r'^"([A-Za-z0-9+/=]+)",?$', html, re.MULTILINE)]


def report_commands(html: str) -> tuple[list[dict[str, Any]], list[list[dict[str, Any]] | None]]:
    """report.html's shared scene and each run's own commands (None for a note)."""
    base = re.search(r"^const pdgBase = (\[.*?\]);$", html, re.MULTILINE | re.DOTALL)
    runs = re.search(r"^const pdgRuns = (\[.*?\]);$", html, re.MULTILINE | re.DOTALL)
    assert base is not None and runs is not None
    per_run: list[list[dict[str, Any]] | None] = []
    for chunk in re.findall(r"null|\[[^\]]*\]", runs.group(1)[1:-1]):
        per_run.append(None if chunk == "null" else [decode(p) for p in re.findall(r'"([A-Za-z0-9+/=]+)"', chunk)])
    return [decode(p) for p in re.findall(r'"([A-Za-z0-9+/=]+)"', base.group(1))], per_run


def positions(command: dict[str, Any]) -> np.ndarray:
    """The vertex positions (K, 3) of a set_object command's (first) geometry."""
    attributes = command["object"]["geometries"][0]["data"]["attributes"]
    return np.frombuffer(attributes["position"]["array"].data, dtype=np.float32).reshape(-1, 3).astype(float)


def floor_points(page_commands: list[dict[str, Any]]) -> np.ndarray:
    """The vertices (K, 3) of the floor grid's segments."""
    (floor,) = [c for c in page_commands if c["type"] == "set_object" and c["path"] == "/meshcat/floor"]
    assert floor["object"]["object"]["type"] == "LineSegments"
    return positions(floor)


def framing(html: str) -> Framing:
    """The camera of a one-run page (:func:`pdg_pin.views.animation_html`): the scene's
    shift (``/meshcat``'s transform, minus the target) and the points its script refits
    the camera distance to. Passed as ``camera=`` to another page, it shows that page's
    scene from exactly the same viewpoint."""
    found = re.search(r"^pdgKeepFramed\(viewer, (\{.*\})\);$", html, re.MULTILINE)
    assert found is not None, "the page keeps no framing"
    data = json.loads(found.group(1))
    (shift,) = [c for c in commands(html) if c["type"] == "set_transform" and c["path"] == "/meshcat"]
    target = -np.array(shift["matrix"], dtype=float).reshape(4, 4).T[:3, 3]  # meshcat sends it column-major
    points = np.array(data["points"], dtype=float) + target
    return Framing(target=target, position=target + np.array(data["direction"], dtype=float), points=points)


def report_still(report: str, index: int, transforms: list[bytes]) -> str:
    """A full-window page of report.html's panel ``index`` without its clock: the
    shared scene, that run's tool path, and the robot placed by ``transforms`` (meshcat
    ``set_transform`` commands, msgpack) instead of by the run's animation; framed as
    the report frames its panels. Rendered at a panel's size, it shows what the panel
    shows at the moment whose posture ``transforms`` hold."""
    import umsgpack

    from pdg_pin.views.recorder import SceneRecorder, js_commands, scene_page

    base, runs = report_commands(report)
    own = runs[index]
    assert own is not None, f"panel {index} is a note"
    kept = [c for c in [*base, *own] if c["type"] != "set_animation"]
    framing_js = re.search(r"^const pdgFraming = (.*);$", report, re.MULTILINE)
    assert framing_js is not None
    page = scene_page(SceneRecorder(), title=f"panel {index}", framing=None)
    empty, unframed = "pdgApply(viewer, " + js_commands([]) + ");", "pdgKeepFramed(viewer, null);"
    assert page.count(empty) == 1 and page.count(unframed) == 1
    page = page.replace(empty, "pdgApply(viewer, " + js_commands([umsgpack.packb(c) for c in kept] + transforms) + ");")
    return page.replace(unframed, f"pdgKeepFramed(viewer, {framing_js.group(1)});")
