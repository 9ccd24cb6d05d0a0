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
from ..tuning.gains import Gains
from ..tuning.rules import Condition, rule_from_record
from ..validation import positive_vector, shown, shown_names, usable_path
from ._common import ExportJob, finite_or_none, urdf_sha256

#: The schema written, and the one version read.
GAINS_FORMAT = "pdg_pin.gains/1"
_FORMAT = re.compile(r"pdg_pin\.gains/(\d{1,9})\Z")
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
        the :class:`pdg_pin.tuning.gains.Gains` (its conditions as written in the file; its
        ``max_control_period`` computed for ``robot``, with the seed of the file's bounds).

    Raises:
        InputError: the file is missing or not JSON, of another format or a later
            version, for other joints than ``robot``'s, or with malformed gains.

    Warns:
        PdgWarning: the file was tuned on a URDF with another SHA-256, or with other
            locked joint values.
    """

    if isinstance(path, bytes) or not isinstance(path, (str, os.PathLike)):
        raise InputError(
            f"{{parameter}} must be a file name (str or os.PathLike), got {type(path).__name__}",
            parameter="gains",
            got=type(path).__name__,
        )
    source = Path(path)
    data = _load(source)
    where = f"'{shown(str(source))}'"
    declared = data.get("format")
    if declared is None:  # what `pdg tune --json` prints
        if not isinstance(data.get("bounds"), dict) or "kp" not in data:
            raise InputError(
                f"{where} is neither a {GAINS_FORMAT} file nor a tuning record ({{tune_record}}): "
                'it has no "format" key, no "kp" and "bounds"; write the gains with {json_export}',
                parameter="gains",
                expected=GAINS_FORMAT,
                got=None,
                also=("tune_record", "json_export"),
            )
        names = data["bounds"].get("joint_names")
    else:
        match = _FORMAT.match(declared) if isinstance(declared, str) else None
        if match is None:
            raise InputError(
                f"{where} has format {shown(declared if isinstance(declared, str) else repr(declared))}, "
                f"not a pdg_pin gains file ({GAINS_FORMAT})",
                parameter="gains",
                expected=GAINS_FORMAT,
                got=shown(declared),
            )
        if int(match.group(1)) > _VERSION:
            raise InputError(
                f"{where} is {declared}, written by a later pdg_pin; this version reads {GAINS_FORMAT}: "
                "upgrade pdg_pin",
                parameter="gains",
                expected=GAINS_FORMAT,
                got=declared,
            )
        names = data.get("joint_names")
    joints = tuple(robot.actuated_joints)
    if not isinstance(names, list) or tuple(names) != joints:
        listed = shown_names([shown(str(n)) for n in names], quote=False) if isinstance(names, list) else "none listed"
        raise InputError(
            f"{where} holds gains of {shown(str(data.get('robot', 'another robot')))} for joints ({listed}), but "
            f"{shown(robot.name)} tunes ({shown_names(joints)}); give the gains file of this robot (and the same {{lock}})",
            parameter="gains",
            expected=joints,
            got=tuple(names) if isinstance(names, list) else None,
            also=("lock",),
        )
    record = _fields(data, where, joints)
    kp = positive_vector(robot, _numbers(data, "kp", where), "kp")
    kd = positive_vector(robot, _numbers(data, "kd", where), "kd")
    if declared is not None:
        _warn_provenance(source, record["provenance"], robot)
    conditions = tuple(
        Condition(name, holds, detail)
        for name, holds, detail in record["conditions"]
        if not name.startswith(_FLOOR_RECORD)
    )
    noted = data.get("notes")
    notes = tuple(n for n in noted if isinstance(n, str)) if isinstance(noted, list) else ()
    if not notes:  # a file of an earlier version recorded the floor as a condition
        notes = tuple(
            detail for name, holds, detail in record["conditions"] if name.startswith(_FLOOR_RECORD) and not holds
        )
    try:
        rule = rule_from_record(record["method"], record["options"], kp=kp, kd=kd, alpha=record["alpha"])
    except (InputError, TypeError, ValueError, OverflowError) as exc:
        raise _bad(where, "options", f"do not make a rule of method {record['method']} ({shown(str(exc))})") from None
    gains = Gains(
        kp=kp,
        kd=kd,
        rule=rule,
        conditions=conditions,
        joint_names=joints,
        floored=record["floored"],
        notes=notes,
    )
    return gains.with_control_period(max_control_period(robot, gains, seed=_bounds_seed(data)))


#: How files of earlier versions named the bandwidth floor among the conditions (it is a
#: note since: ``Gains.notes``).
_FLOOR_RECORD = "rule gives kp_i >= omega^2 max M_ii"


def recorded_control_period(path: str | os.PathLike[str]) -> float | None:
    """The ``control_period`` [s] a ``pdg_pin.gains/1`` file records (None: none, or a
    tuning record). Read it after :func:`read_gains` has checked the file.

    Raises:
        InputError: as :func:`read_gains`, of the file itself.
    """
    data = _load(Path(path))
    value = data.get("control_period")
    if value is None:
        return None
    return _positive(value, f"'{shown(str(path))}'", "control_period")


def _bad(where: str, key: str, problem: str) -> InputError:
    """One line naming the file, the field and what is wrong with it."""
    return InputError(
        f'{where}: "{key}" {problem}; give a file written by {{json_export}}',
        parameter="gains",
        got=key,
        also=("json_export",),
    )


def _is_number(value: object) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool)


def _finite(value: object, where: str, key: str) -> float:
    """A JSON number that is a finite double."""
    if not _is_number(value):
        raise _bad(where, key, f"must be a number, got {shown(value)}")
    try:
        number = float(value)  # type: ignore[arg-type]
    except OverflowError:
        number = float("inf")
    if not np.isfinite(number):
        raise _bad(where, key, f"must be a finite number, got {shown(value)}")
    return number


def _positive(value: object, where: str, key: str) -> float:
    number = _finite(value, where, key)
    if number <= 0:
        raise _bad(where, key, f"must be > 0, got {number:g}")
    return number


def _optional_text(data: dict[str, Any], key: str, where: str) -> None:
    value = data.get(key)
    if value is not None and not isinstance(value, str):
        raise _bad(where, key, f"must be text or null, got {shown(value)}")


def _fields(data: dict[str, Any], where: str, joints: tuple[str, ...]) -> dict[str, Any]:
    """Every field of a gains file or tuning record but the gains themselves, checked:
    the values :func:`read_gains` uses."""
    for key in ("robot", "equation"):
        _optional_text(data, key, where)
    method = data.get("method")
    if method is not None:
        if not (_is_number(method) and method in (0, 1, 2, 3, 4)):
            raise _bad(
                where, "method", f"must be a method number 1-4 or null (gains given by hand), got {shown(method)}"
            )
        method = int(method)
    alpha = data.get("alpha")
    alpha = None if alpha is None else _positive(alpha, where, "alpha")
    options = data.get("options")
    if options is not None and not isinstance(options, dict):
        raise _bad(where, "options", f"must be an object or null, got {shown(options)}")
    floored = data.get("floored")
    if floored is None:
        floored = []
    if not isinstance(floored, list) or not all(isinstance(j, str) and j in joints for j in floored):
        raise _bad(where, "floored", f"must be a list of the tuned joints' names, got {shown(floored)}")
    conditions = data.get("conditions")
    if conditions is None:
        conditions = []
    if not isinstance(conditions, list) or not all(
        isinstance(c, dict)
        and isinstance(c.get("name", ""), str)
        and isinstance(c.get("holds", False), bool)
        and isinstance(c.get("detail", ""), str)
        for c in conditions
    ):
        raise _bad(
            where,
            "conditions",
            f'must be a list of {{"name": text, "holds": true or false, "detail": text}}, got {shown(conditions)}',
        )
    limits = data.get("effort_limit")
    if limits is not None:
        if not isinstance(limits, list) or len(limits) != len(joints):
            raise _bad(where, "effort_limit", f"must be a list of {len(joints)} numbers or nulls, got {shown(limits)}")
        for value in limits:
            if value is not None and _finite(value, where, "effort_limit") < 0:
                raise _bad(where, "effort_limit", f"must be >= 0 (null: no limit), got {shown(value)}")
    for key in ("control_period", "max_control_period"):
        if data.get(key) is not None:
            _positive(data[key], where, key)
    bounds = data.get("bounds")
    if bounds is not None and not isinstance(bounds, dict):
        raise _bad(where, "bounds", f"must be an object or null, got {shown(bounds)}")
    provenance = data.get("provenance")
    if provenance is None:
        provenance = {}
    if not isinstance(provenance, dict):
        raise _bad(where, "provenance", f"must be an object or null, got {shown(provenance)}")
    for key in ("pdg_pin", "urdf", "urdf_sha256", "effort_limit"):
        if provenance.get(key) is not None and not isinstance(provenance[key], str):
            raise _bad(where, f"provenance.{key}", f"must be text or null, got {shown(provenance[key])}")
    locked = provenance.get("locked")
    if locked is not None:
        if not isinstance(locked, dict):
            raise _bad(where, "provenance.locked", f"must be an object {{joint: value}} or null, got {shown(locked)}")
        for value in locked.values():
            _finite(value, where, "provenance.locked")
    return {
        "method": method,
        "alpha": alpha,
        "options": options,
        "floored": tuple(floored),
        "conditions": [(c.get("name", ""), c.get("holds", False), c.get("detail", "")) for c in conditions],
        "provenance": provenance,
    }


def _bounds_seed(data: dict[str, Any]) -> int:
    """The seed of the bounds the file records (that of its max_control_period), else the default."""
    bounds = data.get("bounds")
    seed = bounds.get("seed") if isinstance(bounds, dict) else None
    return seed if isinstance(seed, int) and not isinstance(seed, bool) and seed >= 0 else DEFAULT_SEED


def _load(source: Path) -> dict[str, Any]:
    source = usable_path(source, "gains")
    if not source.is_file():
        raise InputError(
            f"gains file '{shown(str(source))}' does not exist (or is not a file); check the path",
            parameter="gains",
            got=str(source),
        )
    try:
        size = source.stat().st_size
        text = source.read_bytes()[: _MAX_BYTES + 1] if size <= _MAX_BYTES else b""
    except OSError as exc:
        raise InputError(
            f"cannot read gains file '{shown(str(source))}': {exc.strerror}; check its permissions",
            parameter="gains",
            got=str(source),
        ) from None
    if size > _MAX_BYTES:
        raise InputError(
            f"gains file '{shown(str(source))}' is above {_MAX_BYTES / 1e6:.0f} MB; is it a gains file?",
            parameter="gains",
            got=str(source),
        )
    try:
        data = json.loads(text.decode("utf-8"), parse_constant=_no_constant)
    except _NotJson as exc:
        raise InputError(
            f"gains file '{shown(str(source))}' holds {exc}, which JSON does not have; give a file "
            "written by {json_export}",
            parameter="gains",
            got=str(source),
            also=("json_export",),
        ) from None
    except RecursionError:
        raise InputError(
            f"gains file '{shown(str(source))}' nests its JSON too deeply to be a gains file; give a file "
            "written by {json_export}",
            parameter="gains",
            got=str(source),
            also=("json_export",),
        ) from None
    except ValueError as exc:  # not UTF-8, not JSON, an integer of more digits than Python converts
        raise InputError(
            f"gains file '{shown(str(source))}' is not JSON ({shown(str(exc))}); give a file written by {{json_export}}",
            parameter="gains",
            got=str(source),
            also=("json_export",),
        ) from None
    if not isinstance(data, dict):
        raise InputError(
            f"gains file '{shown(str(source))}' holds a JSON {type(data).__name__}, not an object",
            parameter="gains",
            got=type(data).__name__,
        )
    return data


class _NotJson(ValueError):
    """NaN, Infinity or -Infinity in a file: Python's reader takes them, JSON has none."""


def _no_constant(name: str) -> Any:
    raise _NotJson(name)


def _numbers(data: dict[str, Any], key: str, where: str) -> list[float]:
    values = data.get(key)
    if not isinstance(values, list) or not all(_is_number(v) for v in values):
        raise InputError(
            f'{where}: "{key}" must be a list of numbers, got {shown(values)}', parameter=key, got=shown(values)
        )
    return [_finite(v, where, key) for v in values]


def _warn_provenance(source: Path, provenance: dict[str, Any], robot: Robot) -> None:
    """A warning when the file was tuned on another URDF or other locked values."""
    written = provenance.get("urdf_sha256")
    if isinstance(written, str) and written != urdf_sha256(robot):
        warnings.warn(
            PdgWarning(
                f"'{shown(str(source))}' was tuned on a URDF with SHA-256 {written[:12]}..., but {shown(robot.name)}'s is "
                f"{urdf_sha256(robot)[:12]}...: the model changed since, so re-tune or check that the gains still fit"
            ),
            stacklevel=3,
        )
    locked = provenance.get("locked")
    if isinstance(locked, dict) and not all(
        name in robot.locked and np.isclose(float(value), robot.locked[name], rtol=0, atol=1e-12)
        for name, value in locked.items()
        if isinstance(value, (int, float))
    ):
        warnings.warn(
            PdgWarning(
                f"'{shown(str(source))}' was tuned with locked joints {shown(locked)}, but {shown(robot.name)} has {shown(dict(robot.locked))}: "
                "the gains may not fit"
            ),
            stacklevel=3,
        )
