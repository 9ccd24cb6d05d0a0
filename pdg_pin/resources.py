"""Resource limits: what pdg_pin refuses (or bounds) up front because it would take too
much memory or time, each with a message that names the limit.

The limits on the input itself (URDF size, joint counts, steps of one simulation,
sample counts) live where that input is checked (:mod:`pdg_pin.intake.urdf`,
:mod:`pdg_pin.validation`); this module holds those on what a run makes from it:

- :func:`check_batch_memory`: the trajectories :func:`pdg_pin.simulation.rollouts.simulate_batch`
  keeps, against :data:`DEFAULT_BATCH_MEMORY` (its ``max_memory`` keyword raises it);
- :func:`animation_rate`, :func:`check_playback`: an HTML animation's length
  (:data:`MAX_PLAYBACK`) and keyframes (:data:`MAX_FRAMES`, :data:`MAX_KEYFRAMES`);
- :func:`check_visuals`, :func:`check_mesh_bytes`: the geometry an animation draws
  (:data:`MAX_VISUALS`, :data:`MAX_MESH_BYTES`).

``docs/errors.md`` lists them all, with what happens at each.
"""

from __future__ import annotations

import os
from collections.abc import Iterable
from typing import Any

from .exceptions import InputError, ModelError
from .validation import count, positive_number

#: Bytes of one stored number (float64).
_FLOAT = 8
#: Default memory budget of :func:`pdg_pin.simulation.rollouts.simulate_batch`'s trajectories [bytes]:
#: 4 GiB, half of a usual 8 GB laptop; 1000 rollouts of 10 s at 1 ms of a 6-joint arm
#: (q, v and tau per step) fit in it.
DEFAULT_BATCH_MEMORY = 4 * 2**30
#: Longest playback of an animation [s]: one hour. ``--speed 1e-5`` would play a 10 s
#: run for 11 days; nobody watches that, and a page of it would not load.
MAX_PLAYBACK = 3600.0
#: Most keyframes of one animation: 100 s of playback at 30 per second. A slower or
#: longer playback gets a lower keyframe rate; three.js interpolates between keyframes,
#: so the motion stays smooth.
MAX_FRAMES = 3000
#: Most (keyframe, visual element) pairs of one animation: each is recorded once and
#: written into the page, so this caps an animation's work and size however many
#: elements the robot has.
MAX_KEYFRAMES = 100_000
#: Most ``<visual>`` elements an animation draws: each is a scene object moved in every
#: keyframe, so the work grows with their number times the keyframes.
MAX_VISUALS = 1000
#: Most bytes of mesh files an animation embeds (byte for byte, base64 in the page):
#: 100 MiB, ten times ur5's meshes.
MAX_MESH_BYTES = 100 * 2**20


def _size(n_bytes: float) -> str:
    for unit, scale in (("GiB", 2**30), ("MiB", 2**20), ("kiB", 2**10)):
        if n_bytes >= scale:
            return f"{n_bytes / scale:.3g} {unit}"
    return f"{n_bytes:.0f} bytes"


def batch_memory(rollouts: int, steps: int, nq: int, nv: int) -> int:
    """Peak bytes of the trajectories of a batch of ``rollouts`` runs of ``steps`` steps:
    q (nq) and qdot (nv) of every sample of every rollout, twice (the batch's arrays and
    each rollout's own copy exist together at the end)."""
    return 2 * _FLOAT * rollouts * (steps + 1) * (nq + nv)


def check_batch_memory(rollouts: int, steps: int, nq: int, nv: int, *, max_memory: object) -> int:
    """Refuse a batch whose trajectories need more than ``max_memory`` bytes; return the
    estimate [bytes].

    Raises:
        InputError: beyond the budget (``parameter="max_memory"``), or a budget that is
            not a positive whole number of bytes.
    """
    if isinstance(max_memory, float) and max_memory.is_integer():
        max_memory = int(max_memory)  # 8e9 bytes, as one writes it
    budget = count(max_memory, "max_memory", high=2**62)
    need = batch_memory(rollouts, steps, nq, nv)
    if need > budget:
        raise InputError(
            f"{rollouts:,} rollouts of {steps:,} steps (q and qdot of {nq} + {nv} coordinates at every step) "
            f"need {_size(need)}, above the budget of {_size(budget)} ({{parameter}}); run fewer rollouts at "
            f"once, a shorter duration or a larger dt, or raise {{parameter}} (bytes) if the machine has the memory",
            parameter="max_memory",
            expected=budget,
            got=need,
        )
    return need


def check_playback(duration: float, speed: object) -> float:
    """``speed`` (> 0) if it plays ``duration`` [s] of motion within :data:`MAX_PLAYBACK`.

    Raises:
        InputError: ``speed`` not a positive number, or too slow (``parameter="speed"``).
    """
    value = positive_number(speed, "speed")
    playback = duration / value
    if not playback <= MAX_PLAYBACK:  # also inf and NaN
        raise InputError(
            f"{{parameter}} {value:g} plays the {duration:g} s run in {playback:.3g} s, beyond the limit of "
            f"{MAX_PLAYBACK:g} s ({MAX_PLAYBACK / 3600:g} h) of an animation; give {{parameter}} >= "
            f"{duration / MAX_PLAYBACK:.3g}",
            parameter="speed",
            expected=MAX_PLAYBACK,
            got=value,
        )
    return value


def animation_rate(t: Any, *, speed: object, fps: object, nodes: int | None) -> float:
    """Keyframes per second of playback for a run sampled at times ``t`` (N,) [s]
    played at ``speed``: ``fps``, lowered when it would make more keyframes than
    :data:`MAX_FRAMES`, than :data:`MAX_KEYFRAMES` / ``nodes`` (the moving visual
    elements; None: no such bound, for a live view) or than the run has samples.

    Raises:
        InputError: ``fps`` or ``speed`` not a positive number, or a playback longer
            than :data:`MAX_PLAYBACK`.
    """
    rate = positive_number(fps, "fps")
    duration = float(t[-1] - t[0]) if len(t) else 0.0
    playback = duration / check_playback(duration, speed)
    if playback == 0.0:
        return rate
    cap = len(t)
    if nodes is not None:
        cap = min(cap, MAX_FRAMES, MAX_KEYFRAMES // max(nodes, 1))
    cap = max(cap, 2)  # the start and the end, whatever the limits
    return min(rate, (cap - 1) / playback)


def visual_elements(robot: Any) -> int:
    """The number of ``<visual>`` elements of ``robot``'s URDF."""
    return sum(1 for _ in robot.urdf.root.iter("visual"))


def check_visuals(robot: Any) -> int:
    """Refuse to draw a robot with more than :data:`MAX_VISUALS` visual elements;
    return their number.

    Raises:
        ModelError: too many elements.
    """
    found = visual_elements(robot)
    if found > MAX_VISUALS:
        raise ModelError(
            f"{robot.name} has {found:,} <visual> elements, above the {MAX_VISUALS:,} an animation draws "
            "(each is moved in every frame); leave out the animation, or merge the URDF's visual geometry",
            expected=MAX_VISUALS,
            got=found,
        )
    return found


def check_mesh_bytes(name: str, paths: Iterable[str]) -> int:
    """Refuse to embed mesh files of more than :data:`MAX_MESH_BYTES` in all; return the total.

    Args:
        name: the robot's name, for the message.
        paths: the mesh files the animation would read (duplicates count once;
            primitives have no file).

    Raises:
        ModelError: more bytes than the limit.
    """
    total = 0
    for path in sorted({p for p in paths if p}):
        try:
            total += os.path.getsize(path)
        except OSError:
            continue  # not a file (a primitive's name, a mesh already left out)
    if total > MAX_MESH_BYTES:
        raise ModelError(
            f"{name}'s mesh files total {_size(total)}, above the {_size(MAX_MESH_BYTES)} an animation embeds; "
            "leave out the animation, or use decimated meshes",
            expected=MAX_MESH_BYTES,
            got=total,
        )
    return total
