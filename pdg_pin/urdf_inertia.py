"""The mass and inertia policy of the URDF intake (:mod:`pdg_pin.urdf_intake`).

Only what can enter M(q) is held to the rules of a rigid body: a link welded to the base
is not checked beyond its numbers and the sign of its mass. ``<mass value="0">`` with a
non-zero ``<inertia>`` (simulators' static bases and flange frames) is taken as massless;
it is refused only where a tuned joint turns the link (:func:`check_zero_mass_links`),
since there the inertia as written would enter M(q) (Pinocchio keeps it).
"""

from __future__ import annotations

import warnings
import xml.etree.ElementTree as ET
from collections.abc import Collection, Mapping

import numpy as np

from .exceptions import ModelError, PdgWarning, UrdfError
from .validation import shown, shown_names

#: The six components of ``<inertia>`` [kg m^2].
_INERTIA_KEYS = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")

#: Relative slack of the inertia checks (positive semi-definite, triangle inequality),
#: as a fraction of the trace: CAD exports round to ~6 significant digits, and a thin
#: rod sits exactly on the triangle inequality (I_x ~ 0, I_y = I_z), so rounding alone
#: can break it by ~1e-5 of the trace. Real errors are of order 1.
_INERTIA_RTOL = 1e-4


def check_inertial(link: ET.Element, what: str, *, moving: bool) -> None:
    """Mass and rotational inertia of a link (see parse_urdf for the policy).

    A link welded to the base (``moving=False``) does not enter M(q): its rotational
    inertia is not checked (no warning about what cannot matter). A zero mass with a
    non-zero inertia is left to :func:`zero_mass_links`.
    """
    inertial = link.find("inertial")
    if inertial is None:
        return  # a massless frame: Pinocchio gives it zero inertia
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
            f"{what}: <inertial> needs <inertia ixx ixy ixz iyy iyz izz> (all six, kg m^2; "
            'all "0" for a point mass)'
        )
    ixx, ixy, ixz, iyy, iyz, izz = (float(inertia.get(k, "0")) for k in _INERTIA_KEYS)
    matrix = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    if mass < 0:
        raise UrdfError(f"{what}: <mass value=\"{mass:g}\"> is negative; masses are in kg and positive")
    if mass == 0 or not moving:
        return
    moments = np.linalg.eigvalsh(matrix)  # principal moments, ascending
    slack = _INERTIA_RTOL * max(float(np.trace(matrix)), 0.0)
    shown = ", ".join(f"{m:.4g}" for m in moments)
    if moments[0] < -slack:
        raise UrdfError(
            f"{what}: <inertia> is not positive semi-definite (principal moments {shown} kg m^2); "
            "M(q) would not be positive definite: check the signs and the units"
        )
    if moments[0] + moments[1] < moments[2] - slack:
        # M(q) stays positive definite, so the bounds are computable, but no rigid body
        # has this inertia: usually a CAD export error. Published models have it
        # (example-robot-data's allegro hands), so it is a warning, not a refusal.
        warnings.warn(
            PdgWarning(
                f"{what}: <inertia> breaks the triangle inequality (principal moments {shown} kg m^2: "
                f"{moments[0]:.4g} + {moments[1]:.4g} < {moments[2]:.4g}); no rigid body has it; "
                "tuning with it as given: check the values (about the centre of mass, in the <inertial> frame)"
            ),
            stacklevel=4,
        )


def zero_mass_links(
    links: dict[str, ET.Element], tree: dict[str, tuple[str, str]], turning: Collection[str]
) -> dict[str, tuple[str, ...]]:
    """Links with ``<mass value="0">`` and a non-zero inertia -> the joints of ``turning``
    (the revolute/continuous ones) between the base and them, from the base down; their
    inertia is set to zero in place (``tree``: child link -> (joint, parent link))."""
    turning = set(turning)
    found = {}
    for name, link in links.items():
        mass = link.find("inertial/mass")
        inertia = link.find("inertial/inertia")
        if mass is None or inertia is None or float(mass.get("value", "0")) != 0:
            continue
        if all(float(inertia.get(k, "0")) == 0 for k in _INERTIA_KEYS):
            continue
        for k in _INERTIA_KEYS:
            inertia.set(k, "0")
        turned_by, child = [], name
        while child in tree:
            joint, child = tree[child]
            if joint in turning:
                turned_by.append(joint)
        found[name] = tuple(reversed(turned_by))
    return found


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


def check_zero_mass_links(zero_mass: Mapping[str, tuple[str, ...]], tuned: Collection[str]) -> None:
    """Refuse or warn once about the links with ``<mass value="0">`` and a non-zero inertia.

    Such a link is taken as massless (a body without mass has no rotational inertia;
    simulators' static bases and flange frames use the convention). That choice matters
    only where the inertia would enter M(q): where some ``tuned`` joint (one left in the
    model, not locked) that *turns* the link (a revolute or continuous joint between the
    base and it) exists. Those links are refused, all in one message; the others (welded
    to the base, behind locked or prismatic joints only) are named in one warning.

    Args:
        zero_mass: ``UrdfDocument.zero_mass_links`` (link -> the joints that turn it).
        tuned: the joints left in the model.

    Raises:
        ModelError: naming every link a tuned joint turns, and the joints.
    """
    if not zero_mass:
        return
    turned = {link: [j for j in joints if j in tuned] for link, joints in zero_mass.items()}
    moving = {link: joints for link, joints in turned.items() if joints}
    if moving:
        listed = shown_names(
            [f"'{shown(link)}' (turned by '{shown(joints[-1])}')" for link, joints in moving.items()], quote=False
        )
        one = len(moving) == 1
        raise ModelError(
            f"link{'' if one else 's'} {listed} {'has' if one else 'have'} <mass value=\"0\"> and a non-zero "
            "<inertia>; a body without mass has no rotational inertia, and this one would enter M(q): give the "
            "link its mass, or zero inertia (or no <inertial>) for a massless frame, or lock the joints that turn it",
            joint=next(iter(moving.values()))[-1],
        )
    one = len(zero_mass) == 1
    warnings.warn(
        PdgWarning(
            f"link{'' if one else 's'} {shown_names(list(zero_mass))} {'has' if one else 'have'} "
            f"<mass value=\"0\"> and a non-zero <inertia>; taken as massless (no tuned joint turns "
            f"{'it' if one else 'them'}, so M(q) does not depend on {'it' if one else 'them'})"
        ),
        stacklevel=3,
    )
