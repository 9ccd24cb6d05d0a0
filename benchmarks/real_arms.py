"""The chain a new user walks, on third-party arm URDFs: load, bound, tune, check, export, look.

    python benchmarks/real_arms.py [--cache DIR] [--only NAME ...] [--out docs/real-arms.md]
                                   [--json FILE] [--before FILE] [--timeout S] [--redo NAME ...]

Builds the corpus first (:mod:`real_arms_corpus`: ``pip download`` of packages that ship
robot descriptions, xacro expanded, cached in ``--cache``), then runs on each arm, in a
fresh process each (a crash or a hang is that arm's verdict, not the run's end):

1. **load** the URDF as shipped (``load_robot(path)``, nothing else given); when it is
   refused with an error that names a joint to lock, the lock is followed once per
   refusal (as a user would) and the row says so;
2. **bounds**: ``compute_bounds(robot, certify=True)``; M(q) must come out positive
   definite (``lambda_min > 0``);
3. **tune**: ``tune(robot, Method4())`` from those bounds;
4. **check**: ``check`` on a task inside the limits (start: 0 brought inside the limits;
   target: 0.3 rad or a quarter of a prismatic range away, inside them), 5 s at a 1 ms
   control period;
5. **mjcf**: ``export(..., "mjcf")`` with that task, loaded in MuJoCo and run 10 s from the
   ``start`` keyframe to the ``target`` one; passed when every tuned joint ends within
   :data:`MJCF_TOLERANCE` of the target;
6. **html**: a 1 s simulation written by ``export_html`` and opened in headless Chromium;
   a probe script in the page counts what the page's scene holds per visual of the URDF
   (meshes, triangles, and triangles whose material three.js can draw). Passed when every
   ``<visual>`` of the file is in the scene with all its triangles drawable.

Only ``pdg_pin``'s public API is used (the top level and ``pdg_pin.views``). The results go to ``--json`` (default:
``real-arms.json`` in the cache) and ``--out``, a Markdown page with one row per arm, the totals and every
refusal with its reason; ``--before FILE`` (an earlier ``--json``) adds the totals of
that run beside this one's.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
import traceback
import warnings
import xml.etree.ElementTree as ET
from pathlib import Path

CHECKOUT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(CHECKOUT))
sys.path.insert(0, str(Path(__file__).resolve().parent))

import real_arms_corpus as corpus  # noqa: E402

STEPS = ("load", "bounds", "tune", "check", "mjcf", "html")
#: Most locks followed from the load's refusals (an arm has at most 9 joints here).
MAX_FOLLOWED_LOCKS = 9
#: Distance of the task's target from its start [rad] on a revolute or continuous joint.
TASK_STEP = 0.3
#: Fraction of a prismatic joint's range between the task's start and target.
TASK_FRACTION = 0.25
#: MuJoCo run to the target [s]; the slowest joints (bandwidth floor pi rad/s, damping
#: ratio 1) settle within a few seconds.
MJCF_SECONDS = 10.0
#: Largest distance from the target after the MuJoCo run [rad or m]: PD+G with MuJoCo's
#: own gravity compensation has no steady-state error, so anything above a hundredth of
#: a radian left after 10 s is a joint that did not go there.
MJCF_TOLERANCE = 1e-2
#: Wall-clock limit of one arm's whole chain [s].
DEFAULT_TIMEOUT = 900
#: Virtual time the page runs in Chromium before its scene is read [ms].
PAGE_BUDGET_MS = 4000
BROWSERS = ("chromium", "chromium-browser", "google-chrome")

#: Put before every other script of the page: records the errors that stop its scripts and
#: the console's warnings of failed steps (three.js's "... failed"), so that a scene that
#: comes out short says why.
_CATCHER = """<script>
window.pdgErrors = [];
window.addEventListener("error", function (e) { window.pdgErrors.push("uncaught: " + e.message); });
(function () {
  var log = console.log, warn = console.warn, error = console.error;
  function keep(args) { var t = Array.prototype.join.call(args, " "); if (/failed|error/i.test(t)) window.pdgErrors.push(t.slice(0, 300)); }
  console.log = function () { keep(arguments); return log.apply(console, arguments); };
  console.warn = function () { keep(arguments); return warn.apply(console, arguments); };
  console.error = function () { keep(arguments); return error.apply(console, arguments); };
})();
</script>"""

_PROBE = """
<script>
setTimeout(function () {
  var out = [];
  function walk(node, path) {
    var object = node.children && node.children["<object>"] ? node.children["<object>"].object : null;
    if (object) {
      var meshes = 0, triangles = 0, drawable = 0;
      object.traverse(function (o) {
        if (!o.isMesh || !o.geometry) return;
        var g = o.geometry;
        var count = (g.index ? g.index.count : (g.attributes.position ? g.attributes.position.count : 0)) / 3;
        meshes += 1; triangles += count;
        if (Array.isArray(o.material)) {
          var total = 3 * count;
          (g.groups || []).forEach(function (grp) {
            var m = o.material[grp.materialIndex];
            var size = Math.max(0, Math.min(grp.start + grp.count, total) - grp.start);
            if (m && m.isMaterial) drawable += size / 3;
          });
        } else if (o.material && o.material.isMaterial) {
          drawable += count;
        }
      });
      out.push({path: path, meshes: meshes, triangles: triangles, drawable: drawable});
    }
    Object.keys(node.children || {}).forEach(function (k) {
      if (k !== "<object>") walk(node.children[k], path ? path + "/" + k : k);
    });
  }
  walk(viewer.scene_tree, "");
  var pre = document.createElement("pre");
  pre.id = "pdg-probe";
  pre.textContent = JSON.stringify({nodes: out, errors: window.pdgErrors || []});
  document.body.appendChild(pre);
}, 1500);
</script>
"""


# ----------------------------------------------------------------------------- one arm


def _message(error: BaseException) -> str:
    return " ".join(str(error).split())


def _outcome(error: BaseException) -> dict:
    from pdg_pin import PdgError

    if isinstance(error, PdgError):
        return {"verdict": "refused", "reason": f"{type(error).__name__}: {_message(error)}"}
    return {
        "verdict": "internal error",
        "reason": f"{type(error).__name__}: {_message(error)}"[:600],
        "traceback": traceback.format_exc()[-1500:],
    }


def _task(robot) -> tuple[list[float], list[float]]:
    """A start and a target inside the limits of every tuned joint."""
    q0, qd = [], []
    for kind, low, high in zip(robot.joint_types, robot.lower, robot.upper):
        low, high = (float(low), float(high)) if kind != "continuous" else (-math.inf, math.inf)
        start = min(max(0.0, low), high)
        step = TASK_STEP if kind != "prismatic" else TASK_FRACTION * (high - low)
        target = start + step if start + step <= high else start - step
        q0.append(start)
        qd.append(min(max(target, low), high))
    return q0, qd


def _mesh_visuals(urdf: Path) -> list[str]:
    """The links' ``<visual>`` elements of the file as shipped, one entry (the link) each."""
    text = re.sub(r"<(/?)[A-Za-z_][\w.-]*:", r"<\1", urdf.read_text(encoding="utf-8-sig"))
    text = re.sub(r"\s[A-Za-z_][\w.-]*:[\w.-]+=\"[^\"]*\"", "", text)
    root = ET.fromstring(text)
    return [
        str(link.get("name"))
        for link in root.findall("link")
        for v in link.findall("visual")
        if v.find("geometry") is not None and len(v.find("geometry")) > 0
    ]


def _browser() -> str | None:
    return next((shutil.which(b) for b in BROWSERS if shutil.which(b)), None)


def _probe_page(html: Path, browser: str) -> dict:
    """What the page's scene holds once it ran in headless Chromium: ``nodes`` (one per scene
    object of the scene: its path, meshes, triangles, drawable triangles) and ``errors`` (what
    stopped a script, or a failed step the console reported)."""
    probed = html.with_name("probed.html")
    text = html.read_text(encoding="utf-8")
    head = re.search(r"<head[^>]*>", text)
    at = head.end() if head else 0
    probed.write_text(text[:at] + _CATCHER + text[at:].replace("</body>", _PROBE + "</body>"), encoding="utf-8")
    with tempfile.TemporaryDirectory(prefix="pdg-chromium-") as profile:
        args = [
            browser,
            "--headless=new",
            "--no-sandbox",
            "--use-angle=swiftshader",
            "--enable-unsafe-swiftshader",
            "--no-first-run",
            "--proxy-server=http://127.0.0.1:9",
            f"--user-data-dir={profile}",
            "--window-size=400,300",
            f"--virtual-time-budget={PAGE_BUDGET_MS}",
            "--dump-dom",
            probed.resolve().as_uri(),
        ]
        done = subprocess.run(args, capture_output=True, timeout=300, start_new_session=True)
    found = re.search(r'<pre id="pdg-probe">(.*?)</pre>', done.stdout.decode(errors="replace"), re.DOTALL)
    if not found:
        raise RuntimeError(
            f"the page's probe did not run (chromium exit {done.returncode}: "
            f"{done.stderr.decode(errors='replace')[-300:]})"
        )
    import html as html_module

    return json.loads(html_module.unescape(found.group(1)))


def run_arm(entry: dict, work: Path) -> dict:
    """Every step of the chain on one arm of INDEX.json; a dict of verdicts and times."""
    import numpy as np

    from pdg_pin import (
        Method4,
        PdgError,
        PdgWarning,
        check,
        compute_bounds,
        export,
        load_robot,
        simulate,
        tune,
    )
    from pdg_pin.views import export_html

    urdf = Path(entry["urdf"])
    row: dict = {
        "name": entry["name"],
        "package": entry["package"],
        "source": entry["source"],
        "moving_joints": entry["moving_joints"],
        "steps": {},
    }
    steps = row["steps"]
    caught: list[str] = []

    def warned(records) -> None:
        for w in records:
            if issubclass(w.category, PdgWarning):
                caught.append(" ".join(str(w.message).split())[:400])

    def timed(name: str, call):
        start = time.perf_counter()
        with warnings.catch_warnings(record=True) as records:
            warnings.simplefilter("always")
            try:
                value = call()
                result = {"verdict": "passed"}
            except _Missed as missed:
                value, result = None, {"verdict": "failed", "reason": str(missed), **missed.detail}
            except Exception as error:
                value, result = None, _outcome(error)
        warned(records)
        result["seconds"] = round(time.perf_counter() - start, 3)
        steps[name] = result
        return value

    # 1. load, following the locks the refusals name
    locks: list[str] = []
    start = time.perf_counter()
    robot = None
    first_refusal = None
    with warnings.catch_warnings(record=True) as records:
        warnings.simplefilter("always")
        for _ in range(MAX_FOLLOWED_LOCKS + 1):
            try:
                robot = load_robot(urdf, lock=list(locks))
                break
            except PdgError as error:
                outcome = _outcome(error)
                first_refusal = first_refusal or outcome
                joint = getattr(error, "joint", None)
                if getattr(error, "parameter", None) == "lock" and joint and joint not in locks:
                    locks.append(str(joint))
                    continue
                steps["load"] = {**outcome, "locks_followed": locks}
                break
            except Exception as error:
                steps["load"] = {**_outcome(error), "locks_followed": locks}
                break
    warned(records)
    row["load_warnings"] = list(dict.fromkeys(caught))
    load = steps.setdefault("load", {})
    load["seconds"] = round(time.perf_counter() - start, 3)
    if robot is not None:
        load.update(
            {
                "verdict": "passed" if not locks else "passed with locks",
                "locks_followed": locks,
                "n": robot.n,
                "joints": list(robot.joint_names),
            }
        )
        if first_refusal:
            load["first_refusal"] = first_refusal["reason"]
        row["missing_meshes"] = list(robot.urdf.missing_meshes)
        row["refused_meshes"] = list(robot.urdf.refused_meshes)
    row["warnings"] = list(dict.fromkeys(caught))
    if robot is None:
        return row

    bounds = timed("bounds", lambda: compute_bounds(robot, certify=True))
    if bounds is not None:
        lam = float(bounds.lambda_min)
        steps["bounds"].update(
            {
                "k_g": float(bounds.k_g),
                "lambda_min": lam,
                "k_g_upper": None if bounds.k_g_upper is None else float(bounds.k_g_upper),
            }
        )
        if not lam > 0:
            steps["bounds"].update(
                {
                    "verdict": "wrong",
                    "reason": f"lambda_min = {lam:.3g}: M(q) is singular "
                    "somewhere, and the bounds say nothing about it",
                }
            )
    gains = timed("tune", lambda: tune(robot, Method4(), bounds=bounds)) if bounds is not None else None
    if gains is None:
        row["warnings"] = list(dict.fromkeys(caught))
        return row
    steps["tune"]["kp"] = [float(k) for k in gains.kp]
    q0, qd = _task(robot)
    row["task"] = {"q0": q0, "qd": qd}

    report = timed("check", lambda: check(robot, gains, bounds=bounds, q0=q0, qd=qd, control_period=1e-3, duration=5.0))
    if report is not None:
        failed = [c for c in report.checks if c.holds is not True]
        if not report.passed:
            shown = (
                f"stability shown by {report.stability_shown_by}"
                if report.stability_shown_by
                else "no sufficient set of conditions holds"
            )
            steps["check"].update(
                {
                    "verdict": "failed",
                    "reason": shown
                    + "; "
                    + "; ".join(
                        f"{c.name} {'fails' if c.holds is False else 'not computed'}: {' '.join(str(c.detail).split())[:200]}"
                        for c in failed
                    )[:900],
                }
            )

    def mjcf() -> dict:
        import mujoco

        path = export(robot, gains, "mjcf", work / f"{entry['name']}.xml", qd=qd, q0=q0)
        try:
            model = mujoco.MjModel.from_xml_path(str(path))
        except ValueError as error:  # MuJoCo's own verdict on the file, not a crash of pdg_pin
            raise _Missed(f"MuJoCo refuses the exported file: {_message(error)}") from None
        data = mujoco.MjData(model)
        mujoco.mj_resetDataKeyframe(model, data, mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, "start"))
        data.ctrl[:] = model.key_ctrl[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_KEY, "target")]
        for _ in range(round(MJCF_SECONDS / model.opt.timestep)):
            mujoco.mj_step(model, data)
        final = [float(data.qpos[model.joint(name).qposadr[0]]) for name in robot.joint_names]
        error = float(np.max(np.abs(np.array(final) - np.array(qd))))
        if not np.isfinite(error) or error > MJCF_TOLERANCE:
            raise _Missed(
                f"after {MJCF_SECONDS:g} s in MuJoCo the joints are {error:.3g} (rad or m) from the "
                f"target (worst joint {robot.joint_names[int(np.argmax(np.abs(np.array(final) - qd)))]})"
            )
        return {"error": error}

    extra = timed("mjcf", mjcf)
    if extra:
        steps["mjcf"].update(extra)

    def html() -> dict:
        browser = _browser()
        if browser is None:
            raise RuntimeError("no chromium on this machine (apt-get install chromium)")
        run = simulate(robot, gains, q0=q0, qd=qd, duration=1.0)
        page = export_html(robot, run.t, run.q, work / f"{entry['name']}.html", qd=qd)
        probe = _probe_page(Path(page), browser)
        nodes, errors = probe["nodes"], list(dict.fromkeys(probe["errors"]))
        visuals = _mesh_visuals(urdf)
        # Pinocchio names a link's k-th visual "<link>_<k>" and puts it under pinocchio/visuals/,
        # but a link name with a "/" (a xacro prefix left empty: "/base_link") lands elsewhere in
        # the scene: match the names, wherever they are (collisions apart)
        seen: dict[str, int] = {}
        leaves = set()
        for link in visuals:
            leaves.add(f"{link}_{seen.get(link, 0)}".rsplit("/", 1)[-1])
            seen[link] = seen.get(link, 0) + 1

        # a visual is its node or, drawn in parts (one plain mesh per colour), the nodes under it
        def visual_of(path: str) -> str | None:
            parts = path.split("/")
            at = next((k for k in range(len(parts) - 1, -1, -1) if parts[k] in leaves), None)
            return None if at is None else "/".join(parts[: at + 1])

        drawn = [
            n for n in nodes if visual_of(n["path"]) and "/collisions/" not in f"/{n['path']}/" and n["meshes"] > 0
        ]
        triangles = sum(n["triangles"] for n in drawn)
        drawable = sum(n["drawable"] for n in drawn)
        result = {
            "visuals": len(visuals),
            "in_scene": len({visual_of(n["path"]) for n in drawn}),
            "triangles": int(triangles),
            "drawable": int(drawable),
            "page_bytes": Path(page).stat().st_size,
            "page_errors": errors[:5],
        }
        if result["in_scene"] < len(visuals) or drawable < triangles:
            lost = len(visuals) - result["in_scene"]
            raise _Missed(
                f"{len(drawn)} of {len(visuals)} visuals in the scene"
                + (f" ({lost} dropped)" if lost > 0 else "")
                + (
                    f"; {int(triangles - drawable)} of {int(triangles)} triangles have no drawable material"
                    if drawable < triangles
                    else ""
                )
                + (f"; the page reported: {' | '.join(errors[:3])}" if errors else ""),
                result,
            )
        return result

    extra = timed("html", html)
    if extra:
        steps["html"].update(extra)
    row["warnings"] = list(dict.fromkeys(caught))
    return row


class _Missed(Exception):
    """A step that ran but did not reach its goal (verdict ``failed``)."""

    def __init__(self, reason: str, detail: dict | None = None) -> None:
        super().__init__(reason)
        self.detail = detail or {}


def worker(name: str, cache: Path) -> None:
    index = json.loads((cache / "INDEX.json").read_text(encoding="utf-8"))
    entry = next(e for e in index["corpus"] if e["name"] == name)
    with tempfile.TemporaryDirectory(prefix="pdg-real-arm-") as work:
        os.chdir(work)  # MuJoCo writes MUJOCO_LOG.TXT into the working directory
        row = run_arm(entry, Path(work))
    print("PDG-ROW " + json.dumps(row))


# ----------------------------------------------------------------------------- the run


def run_all(cache: Path, only: set[str] | None, timeout: float) -> list[dict]:
    entries = corpus.build(cache)
    rows = []
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1"}
    for entry in entries:
        if only and entry.name not in only:
            continue
        start = time.perf_counter()
        try:
            done = subprocess.run(
                [sys.executable, __file__, "--worker", entry.name, "--cache", str(cache)],
                capture_output=True,
                timeout=timeout,
                env=env,
            )
            line = next(
                (ln for ln in done.stdout.decode(errors="replace").splitlines() if ln.startswith("PDG-ROW ")), None
            )
            if line is None:
                row = {
                    "name": entry.name,
                    "package": entry.package,
                    "source": entry.source,
                    "moving_joints": entry.moving_joints,
                    "steps": {
                        "load": {
                            "verdict": "crashed",
                            "reason": f"exit {done.returncode}: " + done.stderr.decode(errors="replace")[-400:],
                        }
                    },
                }
            else:
                row = json.loads(line[len("PDG-ROW ") :])
        except subprocess.TimeoutExpired:
            row = {
                "name": entry.name,
                "package": entry.package,
                "source": entry.source,
                "moving_joints": entry.moving_joints,
                "steps": {"load": {"verdict": "timeout", "reason": f"the chain took more than {timeout:g} s"}},
            }
        row["wall_seconds"] = round(time.perf_counter() - start, 1)
        rows.append(row)
        verdicts = " ".join(f"{s}={row['steps'].get(s, {}).get('verdict', '-')}" for s in STEPS)
        print(f"{entry.name:24s} {verdicts}  ({row['wall_seconds']} s)", flush=True)
    return rows


def totals(rows: list[dict]) -> dict:
    def passed(row: dict, step: str) -> bool:
        return row["steps"].get(step, {}).get("verdict", "").startswith("passed")

    return {
        "arms": len(rows),
        "loaded as shipped": sum(row["steps"].get("load", {}).get("verdict") == "passed" for row in rows),
        "loaded after following the refusal's lock": sum(
            row["steps"].get("load", {}).get("verdict") == "passed with locks" for row in rows
        ),
        **{f"{step} passed": sum(passed(row, step) for row in rows) for step in STEPS[1:]},
        "chain passed end to end": sum(all(passed(row, s) for s in STEPS) for row in rows),
        "internal errors": sum(
            any(row["steps"].get(s, {}).get("verdict") in ("internal error", "crashed") for s in STEPS) for row in rows
        ),
    }


def _cell(step: dict | None) -> str:
    if not step:
        return "-"
    short = {
        "passed": "ok",
        "passed with locks": "ok (locks)",
        "refused": "refused",
        "failed": "failed",
        "wrong": "WRONG",
        "internal error": "INTERNAL",
        "crashed": "CRASH",
        "timeout": "timeout",
    }
    return f"{short.get(step['verdict'], step['verdict'])} {step.get('seconds', 0):.1f}"


def _commit() -> str:
    done = subprocess.run(["git", "-C", str(CHECKOUT), "rev-parse", "--short", "HEAD"], capture_output=True, text=True)
    return done.stdout.strip() or "unknown"


def markdown(rows: list[dict], before: list[dict] | None, cache: Path, run: dict | None = None) -> str:
    lines = [
        "# The chain on third-party arms",
        "",
        "Written by `python benchmarks/real_arms.py` (do not edit by hand): each arm of the corpus",
        "(`benchmarks/real_arms_corpus.py`: URDFs that packages on the package index ship, xacro expanded)",
        "loaded as shipped and taken through `compute_bounds` (with the certificate), `tune` (Method 4),",
        "`check` (a 0.3 rad task inside the limits, 5 s at 1 ms), the MJCF export run in MuJoCo to its",
        f"target ({MJCF_SECONDS:g} s, within {MJCF_TOLERANCE:g}), and the HTML view read back from headless",
        "Chromium (every `<visual>` in the scene, every triangle with a material three.js draws).",
        "Each cell is the verdict and its wall time [s]; `ok (locks)`: loaded after locking the joints",
        "the refusal named, as its message says. Times are wall times on a shared machine: the load",
        "below says how shared.",
        "",
    ]
    if run:
        lines += [
            f"Run of {run['date']} on commit {run['commit']}: `{run['command']}`; load average (1 min) "
            f"{run['load_start']:.1f} at the start, {run['load_end']:.1f} at the end; {run['wall_seconds']:.0f} s "
            "in all" + (f"; {run['redone']}" if run.get("redone") else "") + ".",
            "",
        ]
    if before is not None:
        then = (run or {}).get("before", {})
        lines += [
            "The *before* column is the same script run on the code before the intake fixes of this",
            "page's change"
            + (f" (commit {then['commit']}, {then['date']})" if then.get("commit") else "")
            + ", its `--json` given as `--before`.",
            "",
        ]
    lines += [
        "## Totals",
        "",
    ]
    now = totals(rows)
    if before is not None:
        then = totals(before)
        lines += ["| | before | after |", "|---|---|---|"]
        lines += [f"| {key} | {then.get(key, '-')} | {value} |" for key, value in now.items()]
    else:
        lines += ["| | |", "|---|---|"] + [f"| {key} | {value} |" for key, value in now.items()]
    lines += [
        "",
        "## Per arm",
        "",
        "| arm | package | n | " + " | ".join(STEPS) + " |",
        "|---|---|---|" + "---|" * len(STEPS),
    ]
    for row in rows:
        n = row["steps"].get("load", {}).get("n", row.get("moving_joints"))
        lines.append(
            f"| {row['name']} | {row['package']} | {n} | "
            + " | ".join(_cell(row["steps"].get(s)) for s in STEPS)
            + " |"
        )
    lines += ["", "## Every refusal and failure, with its reason", ""]
    for row in rows:
        for step in STEPS:
            s = row["steps"].get(step)
            if s and not s["verdict"].startswith("passed"):
                why = s.get("reason", "")
                unique = list(dict.fromkeys(row.get("missing_meshes", [])))
                if step == "html" and unique:
                    why += (
                        f"; {len(unique)} mesh file(s) are not where the file names them (the download does not "
                        f"hold them there), e.g. '{unique[0]}'"
                    )
                lines.append(f"- **{row['name']}**, {step} ({s['verdict']}): {why}")
            if step == "load" and s and s.get("first_refusal"):
                lines.append(
                    f"- **{row['name']}**, load as shipped refused, then loaded with "
                    f"`--lock {' '.join(s['locks_followed'])}`: {s['first_refusal']}"
                )
    lines += ["", "## What the intake changed or doubted (warnings of the load)", ""]
    for row in rows:
        for message in row.get("load_warnings", []):
            lines.append(f"- **{row['name']}**: {message}")
    lines += ["", "## Corpus", "", "| arm | package | file |", "|---|---|---|"]
    lines += [f"| {row['name']} | {row['package']} | `{row['source']}` |" for row in rows]
    lines += ["", "Left out (not fixed-base arms of 2-9 joints, or not reachable from here):", ""]
    lines += [f"- {what}: {why}" for what, why in corpus.EXCLUDED]
    # file names in messages as the corpus has them, not as this machine's cache does
    return "\n".join(lines).replace(str(cache.resolve()), "<cache>").replace(str(cache), "<cache>") + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cache", type=Path, default=corpus.DEFAULT_CACHE)
    parser.add_argument("--only", nargs="+")
    parser.add_argument("--out", type=Path, default=CHECKOUT / "docs" / "real-arms.md")
    parser.add_argument("--json", type=Path)
    parser.add_argument("--before", type=Path)
    parser.add_argument("--timeout", type=float, default=DEFAULT_TIMEOUT)
    parser.add_argument(
        "--redo",
        nargs="+",
        metavar="NAME",
        help="run these arms again and replace their rows in --json (the rest is kept)",
    )
    parser.add_argument("--render", action="store_true", help="only write --out again from --json (and --before)")
    parser.add_argument("--worker", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.worker:
        worker(args.worker, args.cache)
        return 0
    out_json = args.json or args.cache / "real-arms.json"  # raw results: beside the corpus, not in git
    # shown without this machine's paths: a path argument by its file name
    command = " ".join(
        [
            "python",
            "benchmarks/real_arms.py",
            *(Path(a).name if os.path.isabs(a) else a for a in (argv if argv is not None else sys.argv[1:])),
        ]
    )
    start, load_start = time.perf_counter(), os.getloadavg()[0]
    if args.render:
        earlier = json.loads(out_json.read_text(encoding="utf-8"))
        rows, run = earlier["rows"], earlier["run"]
    elif args.redo:
        earlier = json.loads(out_json.read_text(encoding="utf-8"))
        again = {row["name"]: row for row in run_all(args.cache, set(args.redo), args.timeout)}
        rows = [again.get(row["name"], row) for row in earlier["rows"]]
        redone = f"{', '.join(sorted(again))} again with `{command}` on commit {_commit()}"
        run = {**earlier["run"], "redone": "; ".join(filter(None, [earlier["run"].get("redone"), redone]))}
    else:
        rows = run_all(args.cache, set(args.only) if args.only else None, args.timeout)
        run = {
            "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
            "commit": _commit(),
            "command": command,
            "load_start": load_start,
            "load_end": os.getloadavg()[0],
            "wall_seconds": time.perf_counter() - start,
        }
    out_json.write_text(
        json.dumps({"rows": rows, "totals": totals(rows), "run": run}, indent=1) + "\n", encoding="utf-8"
    )
    before_run = json.loads(args.before.read_text(encoding="utf-8")) if args.before else None
    before = before_run["rows"] if before_run else None
    if before_run and before_run.get("run"):
        run = {**run, "before": before_run["run"]}
    args.out.write_text(markdown(rows, before, args.cache, run), encoding="utf-8")
    for key, value in totals(rows).items():
        print(f"{key}: {value}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
