"""The mass and inertia policy of the URDF intake (:mod:`pdg_pin.intake.urdf`).

Only what can enter M(q) is held to the rules of a rigid body. A link's rotational inertia
enters M(q) only through its angular velocity, which only the revolute and continuous joints
between the base and it give it: so the checks that concern it apply to the links that a
*tuned* joint (one left in the model after ``lock``/``tune``) *turns*, and run when the
locks are known (:func:`pdg_pin.model.robot.load_robot`), not at parse time. A link welded to the
base, behind locked joints only or only translated by prismatic joints is checked only for
its numbers and the sign of its mass (no warning about what cannot matter).

:func:`check_turned_inertias` applies that rule: an inertia that is not positive
semi-definite is refused; one that breaks the triangle inequality, or whose radius of
gyration is implausible (a unit slip), is warned about. :func:`warn_zero_mass_links` says
what was made of ``<mass value="0">`` with a non-zero ``<inertia>`` (simulators' static bases,
flange frames, pybullet's placeholder ``ixx = iyy = izz = 0.1``): a body without mass has no
rotational inertia, so such a link is a massless frame, its inertia dropped, wherever it is.
"""

from __future__ import annotations

import math
import warnings
import xml.etree.ElementTree as ET
from collections.abc import Collection, Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from ..exceptions import PdgWarning, UrdfError
from ..validation import shown, shown_names

#: The six components of ``<inertia>`` [kg m^2].
_INERTIA_KEYS = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")

#: Relative slack of the inertia checks (positive semi-definite, triangle inequality),
#: as a fraction of the link's own trace: CAD exports round to ~6 significant digits, and a
#: thin rod sits exactly on the triangle inequality (I_x ~ 0, I_y = I_z), so rounding alone
#: can break it by ~1e-5 of the trace. Real errors are of order 1.
INERTIA_RTOL = 1e-4

#: Absolute floor of the same slack, as a fraction of the largest trace among the links that
#: enter M(q) [kg m^2 per kg m^2]. The slack relative to a link's own trace is 0 on a link
#: whose tensor is zero but for rounding noise (iCub's ``head``: ixx = iyy = izz = 0,
#: ixz = 2.4e-35, principal moments +-2.4e-35), so without a floor such noise is refused as
#: "not positive semi-definite". 1e-12 of the largest inertia is ~1e4 times double
#: precision's rounding of M(q) itself (CRBA sums the links' inertias, each carrying ~1e-16
#: of the largest, over tens of links): a moment below it cannot be told from that rounding,
#: and cannot change the sign of an eigenvalue of M(q) that is not already lost in it. Real
#: errors are far above: a sign or unit slip is of the order of the link's own inertia, and
#: the smallest real link inertia (largest principal moment) of each of example-robot-data's
#: 72 models with turning joints is 8.3e-8 (baxter's ``display``) to ~1e-3 (the median) of
#: that file's largest trace, measured.
#: Scaling with the file (not a fixed kg m^2) keeps the rule free of the robot's size.
INERTIA_NOISE_FLOOR = 1e-12

#: Largest plausible radius of gyration sqrt(I_max / m) of a link about its centre of mass [m]:
#: a body's radius of gyration is below its largest distance from the centre of mass, and an
#: arm link is well under a metre long; 2 m is the radius of gyration of a 7 m rod. A larger
#: one is a unit slip (a 7.4 kg link declaring 128 kg m^2: 4.2 m; g cm^2, or a mass in tonnes)
#: or a placeholder (1 kg m^2 on a 10 g finger). docs/urdf.md lists what real files give.
MAX_RADIUS_OF_GYRATION = 2.0


@dataclass(frozen=True)
class LinkInertia:
    """The rotational inertia of a link with a positive mass, as the intake read it.

    Attributes:
        moments: principal moments about the centre of mass [kg m^2], ascending (3 values).
        turned_by: the revolute/continuous joints between the base and the link, base first.
        mass: the link's mass [kg].
    """

    moments: tuple[float, float, float]
    turned_by: tuple[str, ...]
    mass: float


def check_inertial(link: ET.Element, what: str) -> NDArray[np.float64] | None:
    """Mass and rotational inertia of a link, checked as numbers (see parse_urdf).

    Returns:
        the inertia tensor [kg m^2], shape (3, 3), of a link with a positive mass; None for
        a link without ``<inertial>`` or with mass 0 (left to :func:`zero_mass_links`).

    Raises:
        UrdfError: no ``<mass value>``, not all six ``<inertia>`` values, a negative mass.
    """
    inertial = link.find("inertial")
    if inertial is None:
        return None  # a massless frame: Pinocchio gives it zero inertia
    mass_element = inertial.find("mass")
    if mass_element is None or mass_element.get("value") is None:
        raise UrdfError(
            f'{what}: <inertial> has no <mass value="...">; give the mass in kg or remove the '
            "<inertial> of a massless frame"
        )
    mass = float(mass_element.get("value", "0"))
    inertia = inertial.find("inertia")
    if inertia is None or any(inertia.get(k) is None for k in _INERTIA_KEYS):
        raise UrdfError(
            f'{what}: <inertial> needs <inertia ixx ixy ixz iyy iyz izz> (all six, kg m^2; all "0" for a point mass)'
        )
    if mass < 0:
        raise UrdfError(f'{what}: <mass value="{mass:g}"> is negative; masses are in kg and positive')
    if mass == 0:
        return None
    ixx, ixy, ixz, iyy, iyz, izz = (float(inertia.get(k, "0")) for k in _INERTIA_KEYS)
    return np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])


def _turned_by(link: str, tree: Mapping[str, tuple[str, str]], turning: Collection[str]) -> tuple[str, ...]:
    """The joints of ``turning`` between the base and ``link``, base first (``tree``: child
    link -> (joint, parent link))."""
    found, child = [], link
    while child in tree:
        joint, child = tree[child]
        if joint in turning:
            found.append(joint)
    return tuple(reversed(found))


def link_inertias(
    links: Mapping[str, ET.Element], tree: Mapping[str, tuple[str, str]], turning: Collection[str]
) -> dict[str, LinkInertia]:
    """Check every link's ``<inertial>`` as numbers (:func:`check_inertial`) and record the
    principal moments of those with a positive mass, with the joints of ``turning`` (the
    revolute/continuous ones) that turn them."""
    turning = set(turning)
    found = {}
    for name, element in links.items():
        matrix = check_inertial(element, f"link '{shown(name)}'")
        if matrix is not None:
            low, mid, high = (float(m) for m in np.linalg.eigvalsh(matrix))  # ascending
            mass = float(element.find("inertial/mass").get("value", "0"))  # type: ignore[union-attr]
            found[name] = LinkInertia(moments=(low, mid, high), turned_by=_turned_by(name, tree, turning), mass=mass)
    return found


def check_turned_inertias(inertias: Mapping[str, LinkInertia], tuned: Collection[str]) -> None:
    """Refuse or warn about the inertias that enter M(q): those of the links a ``tuned``
    joint (one left in the model) turns (see the module docstring).

    The slack of both checks is the larger of :data:`INERTIA_RTOL` times the link's trace and
    :data:`INERTIA_NOISE_FLOOR` times the largest trace of those links.

    Raises:
        UrdfError: an inertia that is not positive semi-definite (M(q) would not be positive
            definite), naming every such link, its principal moments and the nearest tuned
            joint that turns it, in one message.

    Warns:
        PdgWarning: once, naming every link whose inertia breaks the triangle inequality (M(q)
            stays positive definite, so the bounds are computable, but no rigid body has it:
            usually a CAD export error; example-robot-data's allegro hands have it); once,
            naming every link whose radius of gyration is above
            :data:`MAX_RADIUS_OF_GYRATION` (a unit slip or a placeholder).
    """
    tuned = set(tuned)
    entering = {}
    for link, inertia in inertias.items():
        turned = [j for j in inertia.turned_by if j in tuned]
        if turned:
            entering[link] = (inertia.moments, turned[-1])
    if not entering:
        return
    _warn_radius_of_gyration({link: inertias[link] for link in entering})
    floor = INERTIA_NOISE_FLOOR * max(max(sum(m), 0.0) for m, _ in entering.values())
    indefinite, triangle = [], []
    for link, (moments, joint) in entering.items():
        slack = max(INERTIA_RTOL * max(sum(moments), 0.0), floor)
        listed = ", ".join(f"{m:.4g}" for m in moments)
        if moments[0] < -slack:
            indefinite.append(
                (f"'{shown(link)}' (principal moments {listed} kg m^2, turned by '{shown(joint)}')", joint)
            )
        elif moments[0] + moments[1] < moments[2] - slack:
            triangle.append(
                f"'{shown(link)}' (principal moments {listed} kg m^2: "
                f"{moments[0]:.4g} + {moments[1]:.4g} < {moments[2]:.4g})"
            )
    if indefinite:
        one = len(indefinite) == 1
        raise UrdfError(
            f"link{'' if one else 's'} {shown_names([text for text, _ in indefinite], quote=False)}: "
            f"{'<inertia> is' if one else 'their <inertia> are'} not positive semi-definite; M(q) would not be positive "
            f"definite: check the signs and the units, or lock the joints that turn {'it' if one else 'them'}",
            joint=indefinite[0][1],
        )
    if triangle:
        one = len(triangle) == 1
        warnings.warn(
            PdgWarning(
                f"link{'' if one else 's'} {shown_names(triangle, quote=False)}: "
                f"{'<inertia> breaks' if one else 'their <inertia> break'} the triangle inequality; no rigid body has "
                f"{'it' if one else 'them'}; tuning with {'it' if one else 'them'} as given: check the values "
                "(about the centre of mass, in the <inertial> frame)"
            ),
            stacklevel=3,
        )


def _warn_radius_of_gyration(inertias: Mapping[str, LinkInertia]) -> None:
    """One warning naming every link whose radius of gyration is implausible (see
    :data:`MAX_RADIUS_OF_GYRATION`)."""
    wide = []
    for link, inertia in inertias.items():
        radius = math.sqrt(max(inertia.moments[2], 0.0) / inertia.mass)
        if radius > MAX_RADIUS_OF_GYRATION:
            wide.append(
                f"'{shown(link)}' ({inertia.mass:.4g} kg, largest moment {inertia.moments[2]:.4g} kg m^2: "
                f"radius of gyration {radius:.4g} m)"
            )
    if wide:
        one = len(wide) == 1
        warnings.warn(
            PdgWarning(
                f"link{'' if one else 's'} {shown_names(wide, quote=False)}: a radius of gyration above "
                f"{MAX_RADIUS_OF_GYRATION:g} m puts the mass that far from the centre of mass on average, more than an "
                "arm link spans; URDF inertias are in kg m^2 and masses in kg: a unit slip or a placeholder? "
                "tuning with it as given"
            ),
            stacklevel=4,
        )


def zero_mass_links(
    links: dict[str, ET.Element], tree: dict[str, tuple[str, str]], turning: Collection[str]
) -> tuple[dict[str, tuple[str, ...]], dict[str, dict[str, float]]]:
    """Links with ``<mass value="0">`` and a non-zero inertia: link -> the joints of
    ``turning`` (the revolute/continuous ones) between the base and it, from the base down;
    and link -> the non-zero ``<inertia>`` components dropped [kg m^2]. Their inertia is set
    to zero in place (``tree``: child link -> (joint, parent link))."""
    turning = set(turning)
    found, dropped = {}, {}
    for name, link in links.items():
        mass = link.find("inertial/mass")
        inertia = link.find("inertial/inertia")
        if mass is None or inertia is None or float(mass.get("value", "0")) != 0:
            continue
        values = {k: float(inertia.get(k, "0")) for k in _INERTIA_KEYS}
        if not any(values.values()):
            continue
        for k in _INERTIA_KEYS:
            inertia.set(k, "0")
        found[name] = _turned_by(name, tree, turning)
        dropped[name] = {k: v for k, v in values.items() if v}
    return found, dropped


def massless_joints(
    links: dict[str, ET.Element], tree: dict[str, tuple[str, str]], moving: Collection[str]
) -> tuple[str, ...]:
    """Joints of ``moving`` after which every link is massless (their row of M(q) is zero)."""
    carries = set()  # links whose subtree (themselves included) has mass
    for name, element in links.items():
        value = element.find("inertial/mass")
        link = name
        if value is None or float(value.get("value", "0")) <= 0:
            continue
        while link not in carries:
            carries.add(link)
            if link not in tree:
                break
            link = tree[link][1]
    return tuple(joint for child, (joint, _) in tree.items() if joint in moving and child not in carries)


def warn_zero_mass_links(
    zero_mass: Mapping[str, tuple[str, ...]], dropped: Mapping[str, Mapping[str, float]], tuned: Collection[str]
) -> None:
    """Warn once about the links with ``<mass value="0">`` and a non-zero inertia.

    A body without mass has no rotational inertia: such a link is a massless frame
    (simulators' static bases, flange frames and placeholders such as pybullet's
    ``panda_link8``, ``ixx = iyy = izz = 0.1``), its inertia dropped. One warning names every
    such link and what was dropped, and the tuned joint that turns it where the inertia as
    written would have entered M(q) (Pinocchio alone keeps it there).

    Args:
        zero_mass: ``UrdfDocument.zero_mass_links`` (link -> the joints that turn it).
        dropped: ``UrdfDocument.zero_mass_inertias`` (link -> the components dropped).
        tuned: the joints left in the model.
    """
    if not zero_mass:
        return
    tuned = set(tuned)
    parts = []
    for link, joints in zero_mass.items():
        values = ", ".join(f"{k}={v:g}" for k, v in dropped.get(link, {}).items())
        turned = [j for j in joints if j in tuned]
        where = f", turned by '{shown(turned[-1])}'" if turned else ""
        parts.append(f"'{shown(link)}' ({values} kg m^2 dropped{where})")
    one = len(parts) == 1
    warnings.warn(
        PdgWarning(
            f"link{'' if one else 's'} {shown_names(parts, quote=False)} {'has' if one else 'have'} "
            f'<mass value="0"> and a non-zero <inertia>; a body without mass has no rotational inertia: '
            f"taken as massless (the inertia dropped); give {'the link its' if one else 'a link its'} mass if it has one"
        ),
        stacklevel=3,
    )
