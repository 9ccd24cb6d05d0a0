"""A script appended to one of pdg_pin's pages that records what three.js draws: one
render of the page's own camera, every draw call of a mesh (see :data:`PROBE`), read back
from the document that headless Chromium dumps (``browser.dump_dom``)."""

from __future__ import annotations

import html
import json
import re
from typing import Any

#: Virtual time [ms] a probed page runs: its commands are applied at once, the probe
#: runs at 500 ms.
BUDGET_MS = 1000

#: Appended to a page: after its commands are applied, one render of the page's own
#: camera with every draw call of a mesh recorded (the meshcat node drawn, its material
#: group, the triangles three.js counted for it in ``renderer.info``, its colour, how
#: many of its triangles have two corners at one position, the box of its corners in
#: meshcat's world), written as JSON into <pre id="pdg-probe">.
PROBE = """
setTimeout(function () {
  const renderer = viewer.renderer, camera = viewer.camera;
  const paths = new Map();
  (function walk(node, path) {
    paths.set(node.object, path);
    for (const name of Object.keys(node.children)) walk(node.children[name], path + "/" + name);
  })(viewer.scene_tree, "");
  viewer.scene.traverse(function (o) { o.frustumCulled = false; });  // count what is off screen too
  viewer.scene.updateMatrixWorld(true);
  // corners in the frame of meshcat's scene (three.js's world turned to z up)
  const toScene = viewer.scene.matrixWorld.clone().invert();
  const drawn = [];
  const original = renderer.renderBufferDirect;
  renderer.renderBufferDirect = function (cam, scene, geometry, material, object, group) {
    const before = renderer.info.render.triangles;
    original.apply(this, arguments);
    if (cam !== camera || !object.isMesh) return;  // a shadow pass, lines
    const index = geometry.index, position = geometry.attributes.position;
    let start = geometry.drawRange.start;
    let end = Math.min(index ? index.count : position.count, start + geometry.drawRange.count);
    if (group) { start = Math.max(start, group.start); end = Math.min(end, group.start + group.count); }
    const lo = [Infinity, Infinity, Infinity], hi = [-Infinity, -Infinity, -Infinity];
    const p = [0, 1, 2].map(function () { return new object.position.constructor(); });
    let degenerate = 0;
    for (let k = start; k + 2 < end; k += 3) {
      for (let c = 0; c < 3; c++) p[c].fromBufferAttribute(position, index ? index.getX(k + c) : k + c);
      if (p[0].equals(p[1]) || p[1].equals(p[2]) || p[0].equals(p[2])) degenerate++;
      for (let c = 0; c < 3; c++) {
        const w = p[c].clone().applyMatrix4(object.matrixWorld).applyMatrix4(toScene).toArray();
        for (let i = 0; i < 3; i++) { lo[i] = Math.min(lo[i], w[i]); hi[i] = Math.max(hi[i], w[i]); }
      }
    }
    let node = object, path = paths.get(object);
    while (path === undefined && node.parent) { node = node.parent; path = paths.get(node); }
    drawn.push({path: path === undefined ? null : path, group: group ? geometry.groups.indexOf(group) : null,
                triangles: renderer.info.render.triangles - before, degenerate: degenerate,
                color: material.color ? material.color.getHexString() : null, min: lo, max: hi});
  };
  try { viewer.render(); } finally { renderer.renderBufferDirect = original; }
  const out = document.createElement("pre");
  out.id = "pdg-probe";
  out.textContent = JSON.stringify(drawn);
  document.body.appendChild(out);
}, 500);
"""


def probed(page: str) -> str:
    """``page`` (an HTML view) with :data:`PROBE` run after its own scripts."""
    assert page.count("</body>") == 1
    return page.replace("</body>", f"<script>\n{PROBE}\n</script>\n</body>")


def draws(dom: str) -> list[dict[str, Any]]:
    """The probe's records, read back from the document Chromium dumped."""
    found = re.search(r'<pre id="pdg-probe">(.*?)</pre>', dom, re.DOTALL)
    assert found is not None, "the probe wrote nothing: the page's script failed"
    return json.loads(html.unescape(found.group(1)))
