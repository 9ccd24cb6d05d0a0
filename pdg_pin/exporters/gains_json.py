"""The gains as a versioned JSON document, and its reader :func:`read_gains`.

Format ``pdg_pin.gains/1`` (one JSON object; every key always present, ``null`` where a
value does not apply; numbers at full precision, no NaN or inf):

====================  ==========================================================
key                   value
====================  ==========================================================
``format``            ``"pdg_pin.gains/1"``: the schema and its version
``robot``             the robot's name
``joint_names``       the n tuned joints, the order of every per-joint list
``kp``, ``kd``        the gains, n numbers each [N m/rad, N m s/rad; N/m, N s/m]
``method``            the rule of Table 2 (1-4), null for gains given by hand
``options``           the rule's settings (``Rule.options()``)
``equation``          the paper's equation of the rule (``"eq. (41)"``)
``alpha``             Method 4's factor, else null
``floored``           joints whose gains come from the bandwidth floor
``notes``             what the rule did besides its formula (the bandwidth floor's
                      joints and values): notes, not conditions
``conditions``        the rule's stability conditions: ``{name, holds, detail}``
``effort_limit``      the effort limit per joint [N m or N] (null: none): the URDF's,
                      or the one given (``provenance.effort_limit`` says which)
``control_period``    the controller's period [s], or null when none was given
``bounds``            the dynamics bounds (the keys of ``pdg bounds --json``), or null
``provenance``        ``{pdg_pin, urdf, urdf_sha256, method, options, locked,
                      effort_limit}``: the version that wrote it, the URDF's path and
                      SHA-256, the rule, the tuning options, the locked joints
                      {name: value} and where the effort limits come from (``"urdf"``
                      or ``"given"``)
====================  ==========================================================

A reader refuses a file of another format or of a later version, and gains for other
joints; a later minor addition (a new key) keeps the version.
"""

from __future__ import annotations

import json
import os
import re
import warnings
from pathlib import Path
from typing import Any

import numpy as np

from .._version import __version__
from ..bounds.compute import DEFAULT_SEED
from ..drives.control_rate import max_control_period
from ..exceptions import InputError, PdgWarning
from ..model.robot import Robot
from ..outputs.writing import jsonable
from ..tuning.rules import Condition, rule_from_record
from ..tuning.tune import Gains
from ..validation import positive_vector, shown, shown_names, usable_path
from ._common import ExportJob, finite_or_none, urdf_sha256

#: The schema written, and the one version read.
GAINS_FORMAT = "pdg_pin.gains/1"
_FORMAT = re.compile(r"pdg_pin\.gains/(\d+)\Z")
_VERSION = 1
#: Largest gains file read [bytes]: a 50-joint robot's file with its bounds is < 100 kB.
_MAX_BYTES = 10_000_000


def write(job: ExportJob) -> str:
    """The JSON text of ``job`` (see the module docstring)."""

    robot, gains = job.robot, job.gains
    document = {
        "format": GAINS_FORMAT,
        "robot": robot.name,
        "joint_names": list(job.joints),
        "kp": job.kp.tolist(),
        "kd": job.kd.tolist(),
        "method": gains.method,
        "equation": gains.equation,
        "alpha": gains.alpha,
        "options": gains.rule.options(),
        "floored": list(gains.floored),
        "notes": list(gains.notes),
        "conditions": [c.to_dict() for c in gains.conditions],
        "effort_limit": [finite_or_none(v) for v in job.effort_limit],
        "control_period": job.control_period if job.control_period_given else None,
        "bounds": job.bounds.to_dict() if job.bounds is not None else None,
        "provenance": {
            "pdg_pin": __version__,
            "urdf": str(robot.urdf.path) if robot.urdf.path is not None else None,
            "urdf_sha256": urdf_sha256(robot),
            "method": gains.method,
            "options": dict(job.options),
            "locked": dict(robot.locked),
            "effort_limit": "given" if job.effort_limit_given else "urdf",
        },
    }
    return json.dumps(jsonable(document), indent=2, allow_nan=False) + "\n"


def read_gains(path: str | os.PathLike[str], robot: Robot) -> Gains:
    """Read gains for ``robot`` from a ``pdg_pin.gains/1`` file, or from what
    ``pdg tune --json`` prints.

    Args:
        path: the JSON file.
        robot: the :class:`pdg_pin.model.robot.Robot` the gains are for.

    Returns:
        the :class:`pdg_pin.tuning.tune.Gains` (its conditions as written in the file; its
        ``max_control_period`` computed for ``robot``, with the seed of the file's bounds).

    Raises:
        InputError: the file is missing or not JSON, of another format or a later
            version, for other joints than ``robot``'s, or with malformed gains.

    Warns:
        PdgWarning: the file was tuned on a URDF with another SHA-256, or with other
            locked joint values.
    """

    source = Path(path)
    data = _load(source)
    declared = data.get("format")
    if declared is None:  # what `pdg tune --json` prints
        if not isinstance(data.get("bounds"), dict) or "kp" not in data:
            raise InputError(
                f"'{shown(str(source))}' is neither a {GAINS_FORMAT} file nor a tuning record ({{tune_record}}): "
                "it has no \"format\" key, no \"kp\" and \"bounds\"; write the gains with {json_export}",
                parameter="gains", expected=GAINS_FORMAT, got=None, also=("tune_record", "json_export"),
            )
        names = data["bounds"].get("joint_names")
    else:
        match = _FORMAT.match(str(declared))
        if match is None:
            raise InputError(f"'{shown(str(source))}' has format {shown(repr(declared))}, not a pdg_pin gains file ({GAINS_FORMAT})",
                             parameter="gains", expected=GAINS_FORMAT, got=declared)
        if int(match.group(1)) > _VERSION:
            raise InputError(
                f"'{shown(str(source))}' is {declared}, written by a later pdg_pin; this version reads {GAINS_FORMAT}: "
                "upgrade pdg_pin",
                parameter="gains", expected=GAINS_FORMAT, got=declared,
            )
        names = data.get("joint_names")
    joints = tuple(robot.actuated_joints)
    if not isinstance(names, list) or tuple(names) != joints:
        listed = shown_names([shown(str(n)) for n in names], quote=False) if isinstance(names, list) else "none listed"
        raise InputError(
            f"'{shown(str(source))}' holds gains of {shown(str(data.get('robot', 'another robot')))} for joints ({listed}), but "
            f"{robot.name} tunes ({', '.join(joints)}); give the gains file of this robot (and the same {{lock}})",
            parameter="gains", expected=joints, got=tuple(names) if isinstance(names, list) else None,
            also=("lock",),
        )
    kp = positive_vector(robot, _numbers(data, "kp", source), "kp")
    kd = positive_vector(robot, _numbers(data, "kd", source), "kd")
    if declared is not None:
        _warn_provenance(source, data.get("provenance") or {}, robot)
    records = [c for c in data.get("conditions") or [] if isinstance(c, dict)]
    conditions = tuple(Condition(str(c.get("name", "")), bool(c.get("holds")), str(c.get("detail", "")))
                       for c in records if not str(c.get("name", "")).startswith(_FLOOR_RECORD))
    notes = tuple(str(n) for n in data.get("notes") or [] if isinstance(n, str))
    if not notes:  # a file of an earlier version recorded the floor as a condition
        notes = tuple(str(c.get("detail", "")) for c in records
                      if str(c.get("name", "")).startswith(_FLOOR_RECORD) and not c.get("holds"))
    alpha = data.get("alpha")
    method = data.get("method")
    rule = rule_from_record(int(method) if isinstance(method, (int, float)) else None,
                            data.get("options") if isinstance(data.get("options"), dict) else None,
                            kp=kp, kd=kd, alpha=float(alpha) if isinstance(alpha, (int, float)) else None)
    gains = Gains(
        kp=kp,
        kd=kd,
        rule=rule,
        conditions=conditions,
        joint_names=joints,
        floored=tuple(str(j) for j in data.get("floored") or []),
        notes=notes,
    )
    return gains.with_control_period(max_control_period(robot, gains, seed=_bounds_seed(data)))


#: How files of earlier versions named the bandwidth floor among the conditions (it is a
#: note since: ``Gains.notes``).
_FLOOR_RECORD = "rule gives kp_i >= omega^2 max M_ii"


def _bounds_seed(data: dict[str, Any]) -> int:
    """The seed of the bounds the file records (that of its max_control_period), else the default."""
    bounds = data.get("bounds")
    seed = bounds.get("seed") if isinstance(bounds, dict) else None
    return seed if isinstance(seed, int) and not isinstance(seed, bool) and seed >= 0 else DEFAULT_SEED


def _load(source: Path) -> dict[str, Any]:
    source = usable_path(source, "gains")
    if not source.is_file():
        raise InputError(f"gains file '{shown(str(source))}' does not exist (or is not a file); check the path",
                         parameter="gains", got=str(source))
    if source.stat().st_size > _MAX_BYTES:
        raise InputError(f"gains file '{shown(str(source))}' is above {_MAX_BYTES / 1e6:.0f} MB; is it a gains file?",
                         parameter="gains", got=str(source))
    try:
        data = json.loads(source.read_text(encoding="utf-8"))
    except RecursionError:
        raise InputError(f"gains file '{shown(str(source))}' nests its JSON too deeply to be a gains file; give a file "
                         "written by {json_export}", parameter="gains", got=str(source), also=("json_export",)) from None
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise InputError(f"gains file '{shown(str(source))}' is not JSON ({exc}); give a file written by {{json_export}}",
                         parameter="gains", got=str(source), also=("json_export",)) from None
    if not isinstance(data, dict):
        raise InputError(f"gains file '{shown(str(source))}' holds a JSON {type(data).__name__}, not an object",
                         parameter="gains", got=type(data).__name__)
    return data


def _numbers(data: dict[str, Any], key: str, source: Path) -> list[float]:
    values = data.get(key)
    if not isinstance(values, list) or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in values):
        raise InputError(f"'{shown(str(source))}': \"{key}\" must be a list of numbers, got {values!r}",
                         parameter=key, got=values)
    return [float(v) for v in values]


def _warn_provenance(source: Path, provenance: dict[str, Any], robot: Robot) -> None:
    """A warning when the file was tuned on another URDF or other locked values."""
    written = provenance.get("urdf_sha256")
    if isinstance(written, str) and written != urdf_sha256(robot):
        warnings.warn(PdgWarning(
            f"'{shown(str(source))}' was tuned on a URDF with SHA-256 {written[:12]}..., but {robot.name}'s is "
            f"{urdf_sha256(robot)[:12]}...: the model changed since, so re-tune or check that the gains still fit"
        ), stacklevel=3)
    locked = provenance.get("locked")
    if isinstance(locked, dict) and not all(
        name in robot.locked and np.isclose(float(value), robot.locked[name], rtol=0, atol=1e-12)
        for name, value in locked.items() if isinstance(value, (int, float))
    ):
        warnings.warn(PdgWarning(
            f"'{shown(str(source))}' was tuned with locked joints {locked}, but {robot.name} has {dict(robot.locked)}: "
            "the gains may not fit"
        ), stacklevel=3)
