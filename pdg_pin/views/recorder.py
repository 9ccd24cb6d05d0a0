"""Recording a meshcat scene in-process, and the self-contained pages that replay it.

:class:`SceneRecorder` stands in for meshcat's ``ViewerWindow``: it stores every command
in the tree the meshcat server keeps (``meshcat.servers.tree``, with the server's rules
for each command), and lists them in the order the server replays a scene to a new
browser. A page holds meshcat's viewer JavaScript and those commands, applied one after
the other (the server's ``static_html`` uses one ``fetch()`` per command instead, whose
promises may resolve in any order): no server, no network.
"""

from __future__ import annotations

import base64
import importlib.resources
import json
from collections.abc import Sequence
from typing import Any

from ..exceptions import PdgError
from ._meshcat import meshcat, viewer_script
from .camera import CAMERA_FOV_DEG, FILL, MIN_SCENE_RADIUS, NEAR_GAP, Framing


class SceneRecorder:
    """A meshcat window that keeps the scene in memory, as the meshcat server does."""

    def __init__(self) -> None:
        meshcat()
        from meshcat.servers.tree import SceneTree

        self.tree = SceneTree()

    def send(self, command: Any) -> None:
        """Store one meshcat command (``SetObject``, ``SetTransform``, ...)."""
        import umsgpack
        from meshcat.servers.tree import SceneTree, find_node

        data = command.lower()
        kind = data["type"]
        path = [p for p in data["path"].split("/") if p]
        packed = umsgpack.packb(data)
        if kind == "delete":
            if path:
                find_node(self.tree, path[:-1]).pop(path[-1], None)
            else:
                self.tree = SceneTree()
            return
        node = find_node(self.tree, path)
        if kind == "set_transform":
            node.transform = packed
        elif kind == "set_object":
            node.object = packed
            node.properties = []
        elif kind == "set_property":
            node.properties.append(packed)
        elif kind == "set_animation":
            node.animation = packed
        else:  # pragma: no cover - meshcat has no other scene command
            raise PdgError(f"unexpected meshcat command '{kind}'")

    def commands(self) -> list[bytes]:
        """The recorded commands (msgpack), in the order the meshcat server replays them."""
        from meshcat.servers.tree import walk

        out: list[bytes] = []
        for node in walk(self.tree):
            if node.object is not None:
                out.append(node.object)
            out.extend(node.properties)
            if node.transform is not None:
                out.append(node.transform)
            if node.animation is not None:
                out.append(node.animation)
        return out


def js_commands(commands: Sequence[bytes]) -> str:
    """A JavaScript array literal of the commands, base64, one per line."""
    return "[\n" + ",\n".join('"' + base64.b64encode(c).decode("ascii") + '"' for c in commands) + "\n]"


def js_framing(framing: Framing | None) -> str:
    """The framing as the JSON object ``pdgFrame`` reads: the kept points relative to
    the target (the scene is shifted there), the direction, the fill and the field of
    view. ``null`` when there is nothing to refit (a camera placed by hand)."""
    if framing is None or len(framing.points) == 0:
        return "null"
    data = {
        "points": (framing.points - framing.target).round(5).tolist(),
        "direction": framing.direction.tolist(),
        "fill": FILL,
        "fov": CAMERA_FOV_DEG,
        "minRadius": MIN_SCENE_RADIUS,
        "nearGap": NEAR_GAP,
    }
    return json.dumps(data, separators=(",", ":"))


def asset(name: str) -> str:
    """The text of a file of ``pdg_pin/views/js`` (the pages' own scripts and styles)."""
    return (importlib.resources.files("pdg_pin.views") / "js" / name).read_text(encoding="utf-8")


def html_escape(text: str) -> str:
    return text.replace("&", "&amp;").replace("<", "&lt;").replace(">", "&gt;").replace('"', "&quot;")


_PAGE = """<!DOCTYPE html>
<html>
<head><meta charset="utf-8"><title>{title}</title>
<style>body {{ margin: 0; }} #meshcat-pane {{ width: 100vw; height: 100vh; overflow: hidden; }}</style>
</head>
<body>
<div id="meshcat-pane"></div>
<script>
{script}
</script>
<script>
{fit}
</script>
<script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
pdgApply(viewer, {commands});
pdgKeepFramed(viewer, {framing});
</script>
</body>
</html>
"""


def scene_page(recorder: SceneRecorder, *, title: str, framing: Framing | None) -> str:
    """One self-contained HTML page showing the recorded scene in a full-window viewer,
    its camera refitted to the window (when ``framing`` keeps points)."""
    return _PAGE.format(
        title=html_escape(title),
        script=viewer_script(),
        fit=asset("fit.js"),
        commands=js_commands(recorder.commands()),
        framing=js_framing(framing),
    )
