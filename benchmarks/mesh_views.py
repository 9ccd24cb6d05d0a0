"""Size and load time of a robot's HTML view, and the triangles three.js draws in it.

For each robot: its still page (``animation_html`` at the neutral configuration, no
floor, axes or path) is built ``--repeats`` times (the first build reads the mesh files,
the others find them read) and loaded as many times
in headless Chromium with the probe of ``tests/page_probe.py`` (load time: the browser's
wall time from start to the probe's result, ``--virtual-time-budget`` 1 s; an empty
scene's load is printed as the browser's own share). The triangles drawn under the
robot's nodes are printed beside those its mesh files hold (``tests/mesh_files.py``) and
those assimp read for Pinocchio (coal).

``--code DIR`` times the pdg_pin of another checkout (e.g. an export of main) with this
checkout's probe: the before/after rows of docs/benchmarks.md come from two such runs.

    python benchmarks/mesh_views.py ur5 panda --repeats 5
    python benchmarks/mesh_views.py --all --repeats 1        # every robot with meshes
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
import warnings
from pathlib import Path

CHECKOUT = Path(__file__).resolve().parent.parent


def _stats(values: list[float]) -> str:
    if len(values) == 1:
        return f"{values[0]:.2f}"
    return f"{statistics.median(values):.2f} ({min(values):.2f}-{max(values):.2f})"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("robots", nargs="*", default=["ur5", "panda"])
    parser.add_argument("--all", action="store_true", help="every registered robot whose URDF names a mesh")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--code", type=Path, default=CHECKOUT, help="checkout whose pdg_pin is timed")
    args = parser.parse_args()
    sys.path[:0] = [str(args.code.resolve()), str(CHECKOUT / "tests")]

    import browser
    import mesh_files
    import page_probe

    from pdg_pin import load_robot
    from pdg_pin.intake.registry import resolve, robot_names
    from pdg_pin.views import SceneStyle, animation_html, empty_scene_html, visual_model

    chromium = browser.find_browser()
    if chromium is None:
        sys.exit("no headless browser found (tried " + ", ".join(browser.BROWSERS) + ")")
    plain = SceneStyle(grid=False, axes=False, background=(1.0, 1.0, 1.0), path=False)
    names = args.robots
    if args.all:
        names = [n for n in robot_names() if "<mesh" in Path(resolve(n)[1]).read_text(errors="replace")]
    print(
        f"pdg_pin from {args.code.resolve()}; {args.repeats} repeats; load at start "
        + " ".join(f"{x:.2f}" for x in os.getloadavg())
    )
    with tempfile.TemporaryDirectory(prefix="pdg-meshview-") as tmp:
        empty = Path(tmp, "empty.html")
        empty.write_text(page_probe.probed(empty_scene_html(style=plain)), encoding="utf-8")
        loads = []
        for _ in range(args.repeats):
            start = time.perf_counter()
            browser.dump_dom(chromium, empty, budget_ms=page_probe.BUDGET_MS)
            loads.append(time.perf_counter() - start)
        print(f"empty scene: load [s] {_stats(loads)}")
        print("| robot | page [MB] | first build [s] | build again [s] | load [s] | drawn | file | assimp |")
        print("|---|---|---|---|---|---|---|---|")
        for name in names:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                try:
                    robot = load_robot(name)
                except Exception as exc:  # a refusal of the intake: not a view's matter
                    print(f"| {name} | does not load: {str(exc).splitlines()[0][:60]} |")
                    continue
                geometry = visual_model(robot)
                builds = []
                for _ in range(args.repeats):
                    start = time.perf_counter()
                    page = animation_html(robot, [0.0], [robot.neutral], style=plain)
                    builds.append(time.perf_counter() - start)
            meshes = [o for o in geometry.geometryObjects if o.meshPath and Path(o.meshPath).suffix]
            file_count = sum(sum(mesh_files.file_triangles(o.meshPath).values()) for o in meshes)
            assimp = sum(o.geometry.num_tris for o in meshes)
            nodes = {f"/meshcat/pinocchio/visuals/{o.name}" for o in meshes}  # Pinocchio's node names
            path = Path(tmp, f"{name}.html")
            path.write_text(page_probe.probed(page), encoding="utf-8")
            loads, drawn = [], 0
            for _ in range(args.repeats):
                start = time.perf_counter()
                dom = browser.dump_dom(chromium, path, budget_ms=page_probe.BUDGET_MS)
                loads.append(time.perf_counter() - start)
                drawn = sum(
                    d["triangles"]
                    for d in page_probe.draws(dom)
                    if any((d["path"] or "").startswith(node + "/") for node in nodes)
                )
            again = _stats(builds[1:]) if len(builds) > 1 else "-"
            print(
                f"| {name} | {len(page.encode()) / 1e6:.2f} | {builds[0]:.2f} | {again} | {_stats(loads)} | {drawn} "
                f"| {file_count} | {assimp} |",
                flush=True,
            )
    print("load at end " + " ".join(f"{x:.2f}" for x in os.getloadavg()))


if __name__ == "__main__":
    main()
