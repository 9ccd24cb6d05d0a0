"""Every robot's meshes, as three.js draws them in the page: counted in headless
Chromium (offline, from disk, see ``browser.py``) against the mesh files.

One page per robot that has mesh files (the shipped models and example-robot-data's
fixed-base arms; by default the robots of :data:`DEFAULT_MESH_ROBOTS`, every one with
``PDG_TEST_ALL_MESHES=1``): its still export at the neutral configuration, with the probe of
``page_probe.py`` appended, which wraps three.js's ``WebGLRenderer.renderBufferDirect`` for
one render of the page's camera and records every draw call: the meshcat node drawn, its
material group, the triangles three.js counted for it (``renderer.info``), its colour, how
many of its triangles have two corners at one position, and the box of its corners in
meshcat's world.

Each visual's draws are compared with two readers that share nothing with the page's
path (trimesh in pdg_pin, three.js in the browser):

- ``mesh_files.py`` reads the file's XML (COLLADA) or records (STL, OBJ): the triangles
  of each material colour must be drawn, in that colour (the URDF's where the file has
  none);
- assimp, through coal, read the file for Pinocchio: its triangle count is the file's
  without those with two corners at one position (assimp drops them), and its vertices,
  placed where Pinocchio places the visual, must span the box the drawn corners span.

Rendering is software WebGL, two pages at a time; most of a page's load is the
browser's own start (an empty scene's takes nearly as long): a few minutes for the
robots on two busy cores.
"""

from __future__ import annotations

import os
import re
import warnings
from collections import Counter
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

import browser
import mesh_files
import numpy as np
import page_probe
import pinocchio as pin
import pytest
import views_pages

from pdg_pin import load_robot
from pdg_pin.exceptions import PdgError
from pdg_pin.intake.registry import robot_names
from pdg_pin.views import SceneStyle, animation_html, visual_model
from pdg_pin.views._meshcat import meshcat
from pdg_pin.views.geometry import has_meshes
from pdg_pin.views.recorder import SceneRecorder
from pdg_pin.views.scene import load_robot_nodes, node_transforms

#: Nothing but the robot: no floor, axes, path or target.
PLAIN = SceneStyle(grid=False, axes=False, background=(1.0, 1.0, 1.0), path=False)
#: Largest difference [m] between the box of a visual's drawn corners and that of coal's
#: vertices, placed alike: float32 corners of an arm a metre across round at ~1e-7 m.
BOX_TOL = 1e-5
#: Largest difference of a colour channel (0-255) between the drawn colour and the
#: file's: one step of rounding a channel to 8 bits.
COLOUR_TOL = 1


def _hex(rgb: Any) -> str:
    """Colour components in [0, 1] as the 6 hex digits three.js reports (nearest step)."""
    return "".join(f"{int(255 * min(max(float(c), 0.0), 1.0) + 0.5):02x}" for c in list(rgb)[:3])


def _close_colour(a: str, b: str) -> bool:
    return all(abs(int(a[i : i + 2], 16) - int(b[i : i + 2], 16)) <= COLOUR_TOL for i in (0, 2, 4))


def _by_colour(counts: Counter[str]) -> Counter[str]:
    """``counts`` with colours one rounding step apart merged (onto the first seen)."""
    merged: Counter[str] = Counter()
    for colour, n in counts.items():
        near = next((c for c in merged if _close_colour(c, colour)), colour)
        merged[near] += n
    return merged


def _same(a: Counter[str], b: Counter[str]) -> bool:
    """The same triangles of the same colours (to :data:`COLOUR_TOL`)."""
    return len(a) == len(b) and all(
        any(_close_colour(colour, other) and n == m for other, m in b.items()) for colour, n in a.items()
    )


def _mesh_robots() -> list[str]:
    """Registered robots whose URDF names a mesh file (the rest are drawn from primitives)."""
    from pdg_pin.intake.registry import resolve

    names = []
    for name in robot_names():
        _, path, _ = resolve(name)
        if re.search(r"<mesh\b", Path(path).read_text(encoding="utf-8", errors="replace")):
            names.append(name)
    return names


MESH_ROBOTS = _mesh_robots()
#: The robots the default run pages: every kind of file and fault the drawing has met —
#: COLLADA parts of several materials (ur5; ur3, ur5_gripper and ur5_limited draw the same
#: files), a COLLADA arm of one material per part (panda; z1 and kinova are the same
#: kind), OBJ files (alex_sake_hands), mirrored meshes (tiago_pro) and STL files (xarm7).
#: A page costs a browser start, so every robot is paged only with PDG_TEST_ALL_MESHES=1
#: (as ``benchmarks/mesh_views.py --all`` counts them all).
DEFAULT_MESH_ROBOTS = ("ur5", "panda", "alex_sake_hands", "tiago_pro", "xarm7")
PAGED_ROBOTS = (
    MESH_ROBOTS
    if os.environ.get("PDG_TEST_ALL_MESHES") == "1"
    else [n for n in MESH_ROBOTS if n in DEFAULT_MESH_ROBOTS]
)


@pytest.fixture(scope="module")
def chromium():
    path = browser.find_browser()
    if path is None:
        pytest.skip(
            "no headless browser found (tried " + ", ".join(browser.BROWSERS) + "); "
            "install Debian's 'chromium' package (.ci/run does) to test the HTML pages"
        )
    return path


def _page(name: str, folder: Path) -> tuple[Any, str, Path] | str:
    """(robot, page HTML, probed page file) of a robot, or why it has none."""
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the intake's notes on these files are tested elsewhere
            robot = load_robot(name)
            if not has_meshes(visual_model(robot)):
                return "no visual is a mesh file"
            page = animation_html(robot, [0.0], [robot.neutral], style=PLAIN)
    except PdgError as exc:
        return f"does not load: {str(exc).splitlines()[0]}"
    path = folder / f"{name}.html"
    path.write_text(page_probe.probed(page), encoding="utf-8")
    return robot, page, path


@pytest.fixture(scope="module")
def pages(chromium, request, tmp_path_factory):
    """name -> (robot, page, probe records), or the reason it has no page, of every robot
    of :data:`MESH_ROBOTS` this run tests: each page built in turn while the browser loads
    the previous ones, two at a time."""
    selected = {
        item.callspec.params["name"]
        for item in request.session.items
        if item.module is request.module and hasattr(item, "callspec") and "name" in item.callspec.params
    }
    folder = tmp_path_factory.mktemp("meshes")
    made: dict[str, Any] = {}
    with ThreadPoolExecutor(max_workers=browser.PARALLEL) as pool:
        for name in (n for n in MESH_ROBOTS if n in selected):
            entry = _page(name, folder)  # in this thread: it catches warnings
            made[name] = (
                entry
                if isinstance(entry, str)
                else (*entry[:2], pool.submit(browser.dump_dom, chromium, entry[2], budget_ms=page_probe.BUDGET_MS))
            )
        return {
            name: entry if isinstance(entry, str) else (entry[0], entry[1], page_probe.draws(entry[2].result()))
            for name, entry in made.items()
        }


def _scene_shift(page: str) -> np.ndarray:
    """The 4x4 transform of ``/meshcat`` (the camera's shift of the whole scene)."""
    (shift,) = [c for c in views_pages.commands(page) if c["type"] == "set_transform" and c["path"] == "/meshcat"]
    return np.array(shift["matrix"], dtype=float).reshape(4, 4).T  # meshcat sends it column-major


def _expected(obj: pin.GeometryObject) -> Counter[str]:
    """Colour -> triangles of a visual's file: the file's colours, the URDF's where it has none."""
    urdf = _hex(obj.meshColor)
    counts: Counter[str] = Counter()
    for colour, n in mesh_files.file_triangles(obj.meshPath).items():
        counts[urdf if colour is None else _hex(colour)] += n
    return _by_colour(counts)


def test_every_robot_with_meshes_is_listed():
    """The pages cover ur5, whose COLLADA files hold parts of several materials, and other
    arms drawn from COLLADA files (panda, z1, kinova), not only STL and OBJ files."""
    assert {"ur5", "panda", "z1", "kinova"} <= set(MESH_ROBOTS)
    assert set(DEFAULT_MESH_ROBOTS) <= set(MESH_ROBOTS)  # none of the default pages is skipped silently


@pytest.mark.slow
@pytest.mark.parametrize("name", PAGED_ROBOTS)
def test_the_page_draws_every_triangle_of_every_mesh(name, pages):
    """For each mesh visual of the robot, the draws three.js made under its node:

    - the triangles of each colour are those the file holds in that colour;
    - their count, less those with two corners at one position, is assimp's (coal's);
    - their corners span the box of coal's vertices placed where Pinocchio places the
      visual (the file's ``<unit>`` and ``<up_axis>`` handled as Pinocchio does);

    and no other node of meshcat's scene tree draws a mesh.
    """
    entry = pages[name]
    if isinstance(entry, str):
        pytest.skip(entry)
    robot, page, drawn = entry
    geometry = visual_model(robot)
    visualizer = load_robot_nodes(meshcat().Visualizer(window=SceneRecorder()), robot, geometry, root="pinocchio")
    shift = _scene_shift(page)
    placed = dict(node_transforms(visualizer, robot.neutral))
    claimed: set[int] = set()
    problems = []
    for obj in geometry.geometryObjects:
        node = "/meshcat/" + visualizer.getViewerNodeName(obj, pin.GeometryType.VISUAL)
        mine = [k for k, d in enumerate(drawn) if d["path"] and (d["path"] + "/").startswith(node + "/")]
        claimed.update(mine)
        if not (obj.meshPath and Path(obj.meshPath).suffix):
            continue  # a primitive: meshcat draws it as before
        label = f"{obj.name} ({Path(obj.meshPath).name})"
        raw: Counter[str] = Counter()
        for k in mine:
            raw[drawn[k]["color"]] += drawn[k]["triangles"]
        got, want = _by_colour(raw), _expected(obj)
        if not _same(got, want):
            problems.append(f"{label}: drawn {dict(got)}, the file holds {dict(want)}")
            continue
        kept = sum(drawn[k]["triangles"] - drawn[k]["degenerate"] for k in mine)
        if kept != obj.geometry.num_tris:
            problems.append(f"{label}: {kept} non-degenerate triangles drawn, assimp read {obj.geometry.num_tris}")
        vertices = np.asarray(obj.geometry.vertices(), dtype=float).reshape(-1, 3) / np.asarray(obj.meshScale)
        transform = shift @ placed[visualizer.getViewerNodeName(obj, pin.GeometryType.VISUAL)]
        world = vertices @ transform[:3, :3].T + transform[:3, 3]
        lo = np.min([drawn[k]["min"] for k in mine], axis=0)
        hi = np.max([drawn[k]["max"] for k in mine], axis=0)
        gap = max(np.abs(lo - world.min(axis=0)).max(), np.abs(hi - world.max(axis=0)).max())
        if gap > BOX_TOL:
            problems.append(f"{label}: drawn {gap:.2g} m away from where Pinocchio places its vertices")
    strays = [d for k, d in enumerate(drawn) if k not in claimed and d["path"] is not None]
    assert not strays, f"{name}: drawn outside the robot's visuals: {strays[:3]}"
    assert not problems, f"{name}:\n" + "\n".join(problems)
