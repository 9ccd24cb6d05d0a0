"""The views rendered in headless Chromium (offline, from disk, see ``browser.py``) and
measured from the pixels: the motion plays, the robot fills the view, the four-bar is
drawn closed, the floor lies under the base, and report.html's panels render and advance
together on one clock.

Renders are small and run two at a time (about thirty, five per robot for the framing):
these tests take a minute or two on two busy cores.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import browser
import numpy as np
import pinocchio as pin
import pytest
import views_pages

from pdg_pin.paper import fourbar as fourbar_paper
from pdg_pin.views import (
    Framing,
    SceneStyle,
    animation_html,
    empty_scene_html,
    frame_camera,
    report_html,
)
from pdg_pin.views import camera as cam
from pdg_pin.views.motion import animation_frames

#: A white background and nothing but the robot: every pixel that is not white was drawn.
PLAIN = SceneStyle(grid=False, axes=False, background=(1.0, 1.0, 1.0), path=False)
#: Colour difference (0-255 per channel) above which two pixels differ: anti-aliasing
#: and dithering change colours by a few units, a drawn object by far more.
PIXEL_TOL = 24
#: Fewest pixels the 2-link arm must cover in a 400x300 render (measured ~15000 px when
#: framed); 1 % rules out a blank or a speck.
MIN_ROBOT_PIXELS = 1200
#: Pixels by which two renders of the same scene may differ (a few anti-aliased edge
#: pixels at most; different postures differ by thousands).
SAME_SCENE_PIXELS = 150
#: A browser window's viewer, width x height [px].
VIEW = (800, 457)
#: Least fraction of the view's width or height the robot's drawing must span; the
#: framing aims at 80 % for the swept outline.
MIN_FILL = 0.6
#: Rows of meshcat's "Open Controls" bar along the top edge of a full-window viewer.
GUI_ROWS = 20
#: Least number of floor pixels below the base's screen position in the ur5 view: the
#: floor in front of the base covers tens of thousands; the grid drawn as a band above
#: the robot left none.
MIN_FLOOR_PIXELS_BELOW = 2000
#: Window of the report.html renders [px]: four panels in one row.
REPORT_WINDOW = (1280, 720)


@pytest.fixture(scope="module")
def chromium():
    path = browser.find_browser()
    if path is None:
        pytest.skip(
            "no headless browser found (tried " + ", ".join(browser.BROWSERS) + "); "
            "install Debian's 'chromium' package (.ci/run does) to test the HTML pages"
        )
    return path


def _render(
    chromium,
    tmp_path: Path,
    pages: dict[str, str],
    window: tuple[int, int] | dict[str, tuple[int, int]],
) -> dict[str, np.ndarray]:
    """Render each named page (HTML text) at ``window`` (or at its own, by name)."""
    jobs = []
    for name, html in pages.items():
        page = tmp_path / f"{name}.html"
        page.write_text(html, encoding="utf-8")
        jobs.append((page, tmp_path / f"{name}.png"))
    windows = [window[name] for name in pages] if isinstance(window, dict) else []
    return dict(
        zip(
            pages,
            browser.render_all(chromium, jobs, window=VIEW, windows=windows)
            if windows
            else browser.render_all(chromium, jobs, window=window),
        )
    )


def _differing(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.any(np.abs(a - b) > PIXEL_TOL, axis=2)


def _drawn(image: np.ndarray) -> np.ndarray:
    """Pixels that are not the white background (nor meshcat's control bar)."""
    mask = _differing(image, np.full_like(image, 255))
    mask[:GUI_ROWS] = False
    return mask


def test_exported_html_draws_and_moves_the_robot_in_a_browser(chromium, planar2, tmp_path):
    """Three exports seen from one viewpoint:

    - the empty scene is one colour: the render works and shows only the background;
    - a still export of the arm covers many pixels more than the empty scene;
    - an animation from rest (its first frame, shown when the page opens) to the end
      posture, screenshot after it ended, matches the still export of the end posture:
      the motion played.
    """
    rest, end = [0.0, 0.0], [math.pi / 2, -math.pi / 2]
    t = np.linspace(0.0, 1.0, 101)
    camera = frame_camera(planar2, [rest, end])
    images = _render(
        chromium,
        tmp_path,
        {
            "empty": empty_scene_html(style=PLAIN),
            "end": animation_html(planar2, [0.0], [end], style=PLAIN, camera=camera),
            "moving": animation_html(planar2, t, np.outer(t, end), style=PLAIN, camera=camera),
        },
        browser.WINDOW,
    )
    assert np.count_nonzero(_drawn(images["empty"])) == 0, "empty scene is not one colour"
    drawn = int(np.count_nonzero(_differing(images["end"], images["empty"])))
    assert drawn >= MIN_ROBOT_PIXELS, f"the robot covers only {drawn} px"
    assert np.count_nonzero(_differing(images["moving"], images["end"])) <= SAME_SCENE_PIXELS, (
        "animation did not reach its end"
    )


#: A motion per robot, (start, target) in tuned coordinates, played in one second: from
#: zero to the paper's target; the four-bar's from the paper's start.
TASKS = {
    "planar2": ([0.0, 0.0], [math.pi / 3, math.pi / 4]),
    "planar6": ([0.0] * 6, [math.pi / 4, math.pi / 6, math.pi / 2, 0.0, math.pi / 3, math.pi / 3]),
    "ur5": ([0.0] * 6, [0.5, -1.0, 1.2, 0.0, 0.5, 0.0]),
    "fourbar": (list(fourbar_paper.Q0), list(fourbar_paper.QD)),
}


def _posture(robot, name: str, s: float) -> np.ndarray:
    """The configuration (nq,) a fraction ``s`` of the way through the task (a closed
    chain assembled there)."""
    start, target = (np.array(v) for v in TASKS[name])
    return robot.configuration(start + s * (target - start))


def _task(robot, name: str) -> tuple[np.ndarray, np.ndarray]:
    t = np.linspace(0.0, 1.0, 51)
    return t, np.array([_posture(robot, name, s) for s in t])


def _screen(framing, points: np.ndarray, view: tuple[int, int] = VIEW) -> np.ndarray:
    """(column, row) [px] of world points (K, 3) in a full-window page of ``view`` seen
    through ``framing``: the page refits the camera distance to its aspect."""
    aspect = view[0] / view[1]
    distance = cam.fit_distance(framing.points - framing.target, framing.direction, aspect=aspect)
    xy = cam.project(points, framing.target, framing.target + framing.direction * distance, aspect=aspect)
    return np.column_stack([(xy[:, 0] + 1) / 2 * view[0], (1 - xy[:, 1]) / 2 * view[1]])


@pytest.fixture(scope="module")
def ur5_renders(chromium, ur5, tmp_path_factory):
    """ur5's task on white, with the tool path, with and without the floor grid."""
    t, q = _task(ur5, "ur5")
    white = (1.0, 1.0, 1.0)
    return _render(
        chromium,
        tmp_path_factory.mktemp("ur5"),
        {
            "floor": animation_html(ur5, t, q, style=SceneStyle(grid=True, axes=False, background=white, path=True)),
            "bare": animation_html(ur5, t, q, style=SceneStyle(grid=False, axes=False, background=white, path=True)),
        },
        VIEW,
    )


#: Fractions of the run at which the robot is rendered still, to outline its swept
#: volume: start, end and evenly between (a link sweeps no farther between two of them on
#: these monotone tasks).
STILL_FRACTIONS = (0.0, 1 / 3, 2 / 3, 1.0)


@dataclass(frozen=True)
class Stills:
    """A task's animation page (robot only, on white) rendered after its end, and the
    robot rendered still at :data:`STILL_FRACTIONS` from the page's own camera."""

    framing: Framing
    page: np.ndarray
    stills: list[np.ndarray]


@pytest.fixture(scope="module")
def stills(chromium, tmp_path_factory):
    """name -> :class:`Stills` of that robot's task (rendered once per module)."""
    made: dict[str, Stills] = {}

    def of(robot, name: str) -> Stills:
        if name not in made:
            page = animation_html(robot, *_task(robot, name), style=PLAIN)
            camera = views_pages.framing(page)
            pages = {
                f"still{k}": animation_html(robot, [0.0], [_posture(robot, name, s)], style=PLAIN, camera=camera)
                for k, s in enumerate(STILL_FRACTIONS)
            }
            images = _render(chromium, tmp_path_factory.mktemp(name), {"page": page, **pages}, VIEW)
            made[name] = Stills(camera, images["page"], [images[key] for key in pages])
        return made[name]

    return of


#: The swept-volume framing on a planar arm, a 6-DOF arm and the closed chain (planar2 is
#: framed as planar6 is: one more page of the same kind costs a browser start).
SWEPT = ("planar6", "ur5", "fourbar")


@pytest.mark.parametrize("name", SWEPT)
def test_the_swept_volume_fills_the_view(name, request, stills):
    """At an 800 x 457 view, the robot itself (no path, no floor) over its
    motion spans >= 60 % of the width or the height, and touches no edge (nothing cut
    off). The robot is rendered still at several times of the run from the animation
    page's own camera (read back from the page); the animation's last picture matches
    the still of the last posture (so these stills are what the page shows) and differs
    from the first (it moved)."""
    shown = stills(request.getfixturevalue(name), name)
    assert np.count_nonzero(_differing(shown.page, shown.stills[-1])) <= SAME_SCENE_PIXELS, "stills not as the page"
    assert np.count_nonzero(_differing(shown.page, shown.stills[0])) >= MIN_ROBOT_PIXELS, f"{name} did not move"
    rows, cols = np.nonzero(np.any([_drawn(image) for image in shown.stills], axis=0))
    width, height = (cols.max() - cols.min() + 1) / VIEW[0], (rows.max() - rows.min() + 1) / VIEW[1]
    assert max(width, height) >= MIN_FILL, f"{name} spans {width:.0%} x {height:.0%} of the view"
    assert cols.min() > 0 and cols.max() < VIEW[0] - 1 and rows.max() < VIEW[1] - 1, f"{name} is cut off"
    assert rows.min() > GUI_ROWS, f"{name} is cut off at the top"


#: Pixels around a point's computed screen position searched for the drawing: the
#: projection is exact to well under a pixel, anti-aliasing blurs an edge by one.
NEAR_PX = 2


@pytest.fixture(scope="module")
def fourbar():
    from pdg_pin import load_robot

    return load_robot("fourbar")


def test_the_fourbar_is_drawn_closed(fourbar, stills):
    """In every still of the four-bar's motion, both branches of the loop end at the cut
    joint (crank 2's tip, where the slider block is pinned: ``<pdg:loop_closure>``) on
    the screen, and the robot is drawn there: the loop is shown closed, not as the open
    tree of its URDF."""
    shown = stills(fourbar, "fourbar")
    (closure,) = fourbar.closures
    model = fourbar.model
    data = model.createData()
    crank, block = model.getFrameId(closure.parent), model.getFrameId(closure.child)
    for s, image in zip(STILL_FRACTIONS, shown.stills):
        pin.framesForwardKinematics(model, data, _posture(fourbar, "fourbar", s))
        ends = np.array([(data.oMf[crank] * closure.placement).translation, data.oMf[block].translation])
        (c1, r1), (c2, r2) = _screen(shown.framing, ends)
        assert math.hypot(c1 - c2, r1 - r2) < 1.0, f"the loop is open at s = {s:.2f}"
        column, row = round(c1), round(r1)
        near = _drawn(image)[row - NEAR_PX : row + NEAR_PX + 1, column - NEAR_PX : column + NEAR_PX + 1]
        assert near.all(), f"nothing drawn at the cut joint ({column}, {row}) at s = {s:.2f}"


def test_the_floor_is_under_the_base_of_ur5(ur5, ur5_renders):
    """The floor's pixels (a render with the grid against one without) lie below the
    base's position on the screen (the floor in front of the arm), reaching the bottom
    of the view, and at the base's height on both sides of it."""
    t, q = _task(ur5, "ur5")
    floor = _differing(ur5_renders["floor"], ur5_renders["bare"])
    # where the base is on the screen: the page refits the camera distance to its aspect
    framing = frame_camera(ur5, animation_frames(ur5, t, q, fps=30, speed=1.0))
    ((x, y),) = _screen(framing, np.zeros((1, 3)))
    column, row = round(x), round(y)
    assert 0 < column < VIEW[0] and 0 < row < VIEW[1]
    below = int(np.count_nonzero(floor[row + 1 :]))
    assert below >= MIN_FLOOR_PIXELS_BELOW, f"only {below} floor pixels below the base (row {row})"
    assert floor[VIEW[1] - 30 :].any(), "the floor does not reach the bottom of the view"
    band = floor[max(row - 15, 0) : row + 15]
    assert band[:, :column].any() and band[:, column:].any(), "no floor beside the base"


def _panels(image: np.ndarray) -> list[tuple[int, int, int, int]]:
    """(top, bottom, left, right) of report.html's panels: the insides of their 1 px
    #bbb borders, found as long vertical runs of that grey."""
    border = np.all(np.abs(image - 187) <= 3, axis=2)
    tall = np.flatnonzero(border.sum(axis=0) > 200)
    lines = [int(c) for c in tall if c - 1 not in tall]  # one column per border line
    rows = np.flatnonzero(border[:, lines[0]])
    top, bottom = int(rows.min()) + 1, int(rows.max())
    return [(top, bottom, left + 1, right) for left, right in zip(lines[::2], lines[1::2])]


def test_report_panels_render_and_advance_together(chromium, planar2, tmp_path):
    """report.html with four runs of different amplitude: opened at t = 0 (paused), the
    four panels show the same start posture; opened plainly, the shared clock plays them
    to the end: every panel differs from its t = 0 picture, and from the others."""
    t = np.linspace(0.0, 1.0, 21)
    runs = {
        f"Method {k}": views_pages.Run(t, np.array([planar2.configuration(0.4 * k * s * np.ones(2)) for s in t]))
        for k in (1, 2, 3, 4)
    }
    html = report_html(
        planar2,
        runs,
        qd=[1.6, 1.6],
        markdown="# four runs\n",
        style=SceneStyle(grid=False, axes=False, background=(1.0, 1.0, 1.0), path=False),
    )
    page = tmp_path / "report.html"
    page.write_text(html, encoding="utf-8")
    start, end = browser.render_all(
        chromium,
        [(page, tmp_path / "start.png"), (page, tmp_path / "end.png")],
        window=REPORT_WINDOW,
        fragments=["t=0", ""],
    )
    panels = _panels(end)
    assert len(panels) == 4, panels
    crops = [(start[a:b, c:d], end[a:b, c:d]) for a, b, c, d in panels]
    first = crops[0][0]
    for k, (at_start, at_end) in enumerate(crops, start=1):
        assert np.count_nonzero(_drawn(at_start)) >= MIN_ROBOT_PIXELS, f"panel {k} shows no robot"
        assert np.count_nonzero(_differing(at_start, first)) <= SAME_SCENE_PIXELS, f"panel {k} starts elsewhere"
        assert np.count_nonzero(_differing(at_start, at_end)) >= MIN_ROBOT_PIXELS, f"panel {k} did not move"
    ends = [at_end for _, at_end in crops]
    for i in range(4):
        for j in range(i + 1, 4):
            assert np.count_nonzero(_differing(ends[i], ends[j])) > SAME_SCENE_PIXELS, (i + 1, j + 1)


#: The moment report.html is opened at [s], and moments before and after it whose
#: pictures must differ from it in every panel (the arms move throughout the first
#: second of this task).
MID_RUN, EARLIER, LATER = 0.5, 0.3, 0.7
#: Top rows of a panel left out of the comparison: its label is drawn over them.
LABEL_ROWS = 28


def _placed(robot, q: np.ndarray) -> list[bytes]:
    """meshcat set_transform commands (msgpack) of every visual of ``robot`` at ``q``."""
    import umsgpack
    from meshcat.commands import SetTransform

    from pdg_pin.views._meshcat import meshcat
    from pdg_pin.views.geometry import visual_model
    from pdg_pin.views.recorder import SceneRecorder
    from pdg_pin.views.scene import load_robot_nodes, node_transforms

    visualizer = load_robot_nodes(
        meshcat().Visualizer(window=SceneRecorder()), robot, visual_model(robot), root="pinocchio"
    )
    return [
        umsgpack.packb(SetTransform(transform, "/meshcat/" + name).lower())
        for name, transform in node_transforms(visualizer, q)
    ]


def test_cli_report_shows_one_moment_in_every_panel(chromium, planar2, tmp_path, capsys):
    """report.html written by ``pdg compare --html`` and opened at ``#t=0.5``: every panel
    shows its run at 0.5 s. Each panel is compared with a still of the same scene (the
    page's own shared scene and that run's path, framed as the page frames it) with the
    robot placed at the posture of that rule's run at 0.5 s, simulated again here
    (``simulate`` of the gains report.json lists, checked against its final posture):
    it matches, and the stills at 0.3 s and 0.7 s do not."""
    from pdg_pin import simulate, tune
    from pdg_pin.cli import main
    from pdg_pin.tuning.rules import Manual

    out = tmp_path / "cmp"
    qd = [1.0472, 0.7854]
    assert (
        main(
            [
                "compare",
                "planar2",
                "--kp",
                "3.5",
                "1",
                "--kd",
                "3",
                "2",
                "--qd",
                *map(str, qd),
                "--duration",
                "1",
                "--samples",
                "256",
                "--out",
                str(out),
                "--html",
                "--json",
                "--quiet",
            ]
        )
        == 0
    )
    runs = json.loads(capsys.readouterr().out)["runs"]
    html = (out / "report.html").read_text(encoding="utf-8")
    (shown,) = browser.render_all(
        chromium, [(out / "report.html", tmp_path / "report.png")], window=REPORT_WINDOW, fragments=[f"t={MID_RUN}"]
    )
    panels = _panels(shown)
    assert len(panels) == len(runs) == 4, panels
    pages, sizes = {}, {}
    for k, run in enumerate(runs):
        trajectory = simulate(planar2, tune(planar2, Manual(kp=run["kp"], kd=run["kd"])), qd=qd, duration=1.0)
        np.testing.assert_allclose(trajectory.x[-1], run["q_final"], atol=1e-12)  # the same run as the CLI's
        for name, moment in (("mid", MID_RUN), ("earlier", EARLIER), ("later", LATER)):
            i = int(np.argmin(np.abs(trajectory.t - moment)))
            pages[f"{name}{k}"] = views_pages.report_still(html, k, _placed(planar2, trajectory.q[i]))
            top, bottom, left, right = panels[k]
            sizes[f"{name}{k}"] = (right - left, bottom - top)  # the panel's own: the grid's columns differ by 1 px
    stills = _render(chromium, tmp_path, pages, sizes)
    for k, (a, b, c, d) in enumerate(panels):
        panel = shown[a:b, c:d][LABEL_ROWS:]
        differ = {
            name: int(np.count_nonzero(_differing(panel, stills[f"{name}{k}"][LABEL_ROWS:])))
            for name in ("mid", "earlier", "later")
        }
        label = runs[k]["label"]
        # measured: 0 px at 0.5 s (a keyframe of the 30 fps animation), 3500-4300 px at 0.3 and 0.7 s
        assert differ["mid"] <= SAME_SCENE_PIXELS, f"{label} at t = {MID_RUN} s differs from its run there: {differ}"
        assert min(differ["earlier"], differ["later"]) >= MIN_ROBOT_PIXELS, f"{label}: {differ}"
