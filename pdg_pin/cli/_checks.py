"""Checks of a command's task and outputs, made before anything is computed."""

from __future__ import annotations

import argparse
import warnings

from ..analysis.metrics import EffortExcess
from ..exceptions import PdgWarning
from ..model.robot import Robot
from ..validation import default_coordinates, joint_target

#: File name endings accepted for --html.
HTML_SUFFIXES = (".html", ".htm")


def targets(args: argparse.Namespace, robot: Robot) -> tuple[list[float], list[float] | None]:
    """--qd and --q0 (length, finite, magnitude) before the bounds are computed.

    Returns qd and q0, None when --q0 was not given (the runs start at the default zeros).
    The limit warnings about a given qd/q0 come from the simulation itself (once); the
    default start gets its own warning here, which does not blame a --q0 nobody gave.
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PdgWarning)  # the simulation warns about the limits
        qd = joint_target(robot, args.qd, "qd").tolist()
        q0 = None if args.q0 is None else joint_target(robot, args.q0, "q0").tolist()
    if q0 is None:
        default_coordinates(
            robot,
            "q0",
            meaning="start",
            given="no --q0 given",
            advice="the bounds do not cover it: give a start inside the limits with --q0",
        )
    return qd, q0


def plot_and_html(args: argparse.Namespace) -> None:
    """--plot and --html (pdg simulate): suffix, not a directory, a writable place."""
    from ..analysis.figures import PLOT_SUFFIXES
    from ..outputs.writing import check_output_file

    if args.plot is not None:  # "" is refused there, not taken as no plot
        check_output_file(args.plot, what="plot", suffixes=tuple(PLOT_SUFFIXES))
    if args.html is not None:
        check_output_file(args.html, what="html", suffixes=HTML_SUFFIXES)


def animation(args: argparse.Namespace, robot: Robot, duration: float) -> None:
    """--html / --view: the robot's visual geometry and the playback at --speed within
    the limits of an animation (:mod:`pdg_pin.resources`), before anything is computed."""
    from ..resources import check_playback, check_visuals

    if getattr(args, "html", None) or getattr(args, "view", False):
        check_playback(duration, args.speed)
    if getattr(args, "html", None):
        check_visuals(robot)


def warn_effort(
    effort: tuple[EffortExcess, ...], robot: Robot, label: str = "", *, ways_out: tuple[str, ...] = ("ramp", "saturate")
) -> None:
    """A warning naming the joints whose peak |tau| exceeds the effort limit (the URDF's, or
    --effort-limit), and the ways out: the parameters ``ways_out`` (a ramp of the set point,
    the clamp of a real drive; words of the command that has them) and lower gains or step."""
    if not effort:
        return
    units = dict(zip(robot.joint_names, ("N" if kind == "prismatic" else "N m" for kind in robot.joint_types)))
    listed = ", ".join(
        f"{e.joint} (peak {e.peak:.4g} {units.get(e.joint, 'N m')}, limit {e.limit:.4g})" for e in effort
    )
    phrases = {
        "ramp": "ramp the set point ({ramp})",
        "saturate": "clamp the torque at the limits as a drive does ({saturate})",
    }
    ways = [phrases[w] for w in ways_out] + ["lower the gains or the step"]
    warnings.warn(
        PdgWarning(
            f"{label + ': ' if label else ''}peak |tau| exceeds the effort limit on {listed}; "
            f"the actuators cannot follow this run: {', '.join(ways[:-1]) + ', or ' if len(ways) > 1 else ''}{ways[-1]}",
            parameters=ways_out,
        ),
        stacklevel=2,
    )
