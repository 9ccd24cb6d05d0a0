// pdg_pin: fit a meshcat viewer's camera distance to the view's real aspect.
//
// The same computation as pdg_pin.views.camera.fit_distance: the camera looks at the
// scene origin (the scene is shifted there) along -direction, with world z up; the
// distance is bisected until the kept points' projection spans `fill` of the view's
// width or height, whichever binds. Refitted when the window is resized, until the user
// moves the camera.
"use strict";

function pdgFitDistance(points, direction, aspect, fill, fovDeg, minRadius, nearGap) {
  const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
  const cross = (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
  const unit = (a) => { const n = Math.hypot(a[0], a[1], a[2]); return [a[0] / n, a[1] / n, a[2] / n]; };
  const forward = [-direction[0], -direction[1], -direction[2]];
  let right = cross(forward, [0, 0, 1]);
  right = Math.hypot(right[0], right[1], right[2]) < 1e-9 ? [1, 0, 0] : unit(right);
  const up = cross(right, forward);
  const tanHalf = Math.tan(fovDeg * Math.PI / 360);
  const radius = Math.max(minRadius, ...points.map((p) => Math.hypot(p[0], p[1], p[2])));
  const across = points.map((p) => Math.abs(dot(p, right)));
  const high = points.map((p) => Math.abs(dot(p, up)));
  const ahead = points.map((p) => dot(p, forward));
  const extent = (d) => {
    let worst = 0;
    for (let i = 0; i < points.length; i++) {
      const depth = ahead[i] + d;
      worst = Math.max(worst, across[i] / (depth * tanHalf * aspect), high[i] / (depth * tanHalf));
    }
    return worst;
  };
  let lo = Math.max(0, ...ahead.map((a) => -a)) + nearGap * radius;
  let hi = radius * (1 + 1 / (fill * tanHalf * Math.min(aspect, 1)));
  if (extent(lo) <= fill) return lo;
  for (let k = 0; k < 60; k++) {
    const mid = 0.5 * (lo + hi);
    if (extent(mid) > fill) lo = mid; else hi = mid;
  }
  return hi;
}

function pdgFrame(viewer, framing) {
  if (!framing || framing.points.length === 0) return;
  const pane = viewer.dom_element;
  const aspect = pane.clientWidth / Math.max(1, pane.clientHeight);
  const d = pdgFitDistance(framing.points, framing.direction, aspect, framing.fill, framing.fov, framing.minRadius, framing.nearGap);
  const p = framing.direction.map((c) => c * d);
  // meshcat's camera sits under /Cameras/default/rotated: world (x, y, z) is (x, z, -y)
  viewer.camera.position.set(p[0], p[2], -p[1]);
  viewer.controls.update();
  viewer.set_dirty();
}

function pdgKeepFramed(viewer, framing) {
  let moved = false;
  viewer.controls.addEventListener("start", () => { moved = true; });
  const refit = () => { if (!moved) pdgFrame(viewer, framing); };
  refit();
  window.addEventListener("resize", () => requestAnimationFrame(refit));
}

// meshcat sizes its canvas to the pane's width and the *window's* height: a viewer in a
// panel of a page gets the panel's height instead.
function pdgFitPane(viewer) {
  const resize = viewer.set_3d_pane_size;
  viewer.set_3d_pane_size = function (w, h) {
    resize.call(this, w === undefined ? this.dom_element.clientWidth : w,
                h === undefined ? this.dom_element.clientHeight : h);
  };
  viewer.set_3d_pane_size();
}

function pdgApply(viewer, commands) {
  for (const c of commands) {
    viewer.handle_command_bytearray(Uint8Array.from(atob(c), (ch) => ch.charCodeAt(0)));
  }
}
