"""What the URDF intake accepts from the ecosystem, each trait from a small URDF
of our own, checked against Pinocchio on a hand-edited reference file; mimic couplings;
``tune``; lock ranges; names vs paths; bounded quoting."""

from __future__ import annotations

import re
import shutil
import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from pdg_pin import InputError, ModelError, PdgWarning, UrdfError, load_robot
from pdg_pin.cli import main
from pdg_pin.intake.inertia import INERTIA_NOISE_FLOOR
from pdg_pin.intake.locking import MAX_LOCKED_MAGNITUDE
from pdg_pin.intake.registry import shipped_models
from pdg_pin.intake.urdf import Mimic, parse_urdf, read_urdf
from pdg_pin.intake.xml import (
    MAX_UNDECLARED_PREFIXES,
    MAX_XML_DEPTH,
    UNDECLARED_NAMESPACE,
)
from pdg_pin.model.robot import moving_joint_names
from pdg_pin.validation import QUOTE_LIMIT, shown

CORPUS = Path(__file__).parents[1] / "corpus"
#: Seeded configurations at which two models are compared.
RNG = np.random.default_rng(12)
#: Two Pinocchio models of the same text agree to rounding.
SAME = 1e-12


def _link(name: str, mass: float | None = 0.5, inertia: str = "1e-09 0 0 1e-09 0 1e-09", com: str = "0 0.2 0") -> str:
    if mass is None:
        return f'<link name="{name}"/>'
    ixx, ixy, ixz, iyy, iyz, izz = inertia.split()
    return (
        f'<link name="{name}"><inertial><origin xyz="{com}"/><mass value="{mass}"/>'
        f'<inertia ixx="{ixx}" ixy="{ixy}" ixz="{ixz}" iyy="{iyy}" iyz="{iyz}" izz="{izz}"/></inertial></link>'
    )


def _joint(name: str, parent: str, child: str, kind: str = "revolute", extra: str = "", axis: str = "1 0 0") -> str:
    limit = '<limit lower="-1" upper="1" effort="10" velocity="1"/>' if kind in ("revolute", "prismatic") else ""
    moving = f'<axis xyz="{axis}"/>{limit}' if kind != "fixed" else ""
    return (
        f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
        f'<origin xyz="0 0.2 0"/>{moving}{extra}</joint>'
    )


def _robot(*parts: str, head: str = "") -> str:
    return f'<?xml version="1.0"?>\n<robot name="t"{head}>' + "".join(parts) + "</robot>"


def _write(tmp_path: Path, text: str, name: str = "arm.urdf") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def _pdg_warnings(caught) -> list[str]:
    return [str(w.message) for w in caught if issubclass(w.category, PdgWarning)]


def _assert_same_dynamics(model: pin.Model, reference: pin.Model, samples: int = 5) -> None:
    """M(q) and G(q) of two models at seeded random configurations."""
    assert model.nv == reference.nv and list(model.names) == list(reference.names)
    data, ref_data = model.createData(), reference.createData()
    for _ in range(samples):
        q = RNG.uniform(-1, 1, model.nq)
        np.testing.assert_allclose(pin.crba(model, data, q), pin.crba(reference, ref_data, q), atol=SAME)
        np.testing.assert_allclose(
            pin.computeGeneralizedGravity(model, data, q),
            pin.computeGeneralizedGravity(reference, ref_data, q),
            atol=SAME,
        )


# ----------------------------------------------------------------------------- zero mass with inertia

#: A static base and link1 with <mass value="0"> and a non-zero inertia (0.3), then a point mass.
ZERO_MASS_ARM = _robot(
    _link("base", 0, "0.3 0 0 0.3 0 0.3"),
    _joint("joint1", "base", "link1"),
    _link("link1", 0, "0.3 0 0 0.3 0 0.3"),
    _joint("joint2", "link1", "link2"),
    _link("link2"),
)
#: ... and a flange-like link3 of the same kind, then a tool with mass.
ZERO_MASS_TOOL = (
    ZERO_MASS_ARM.replace("</robot>", "")
    + "".join(
        [
            _joint("joint3", "link2", "link3"),
            _link("link3", 0, "0.3 0 0 0.3 0 0.3"),
            _joint("weld", "link3", "tool", kind="fixed"),
            _link("tool"),
        ]
    )
    + "</robot>"
)


#: What the warning says each link of ZERO_MASS_TOOL lost.
DROPPED = "ixx=0.3, iyy=0.3, izz=0.3 kg m^2 dropped"


def _without_zero_mass_inertials(text: str, links: list[str]) -> str:
    """``text`` with the <inertial> of each of ``links`` (mass 0, inertia 0.3) removed."""
    for name in links:
        text = text.replace(_link(name, 0, "0.3 0 0 0.3 0 0.3"), _link(name, None))
    return text


def test_zero_mass_links_a_tuned_joint_turns_are_massless_frames_in_one_warning(tmp_path):
    """A body without mass has no rotational inertia: even where a tuned joint turns it
    (pybullet's panda_link8), the inertia is dropped, once, saying what and where."""
    path = _write(tmp_path, ZERO_MASS_TOOL)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", PdgWarning)
        robot = load_robot(path)
    messages = _pdg_warnings(caught)
    assert len(messages) == 1, messages
    # every such link in one message, with what was dropped and the nearest tuned joint turning it
    assert (
        f"links 'base' ({DROPPED}), 'link1' ({DROPPED}, turned by 'joint1'), 'link3' ({DROPPED}, turned by "
        "'joint3') have <mass value=\"0\">"
    ) in messages[0]
    assert "taken as massless" in messages[0]
    reference = pin.buildModelFromXML(_without_zero_mass_inertials(ZERO_MASS_TOOL, ["base", "link1", "link3"]))
    _assert_same_dynamics(robot.model, reference)
    # locking joint3 welds link3 to link2, which joint2 turns: named with it
    with pytest.warns(PdgWarning, match=re.escape(f"'link3' ({DROPPED}, turned by 'joint2')")):
        load_robot(path, lock=["joint3"])


@pytest.mark.parametrize("how", [{"lock": ["joint1"]}, {"tune": ["joint2"]}])
def test_zero_mass_link_no_tuned_joint_turns_is_massless_with_one_warning(how, tmp_path):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", PdgWarning)
        robot = load_robot(_write(tmp_path, ZERO_MASS_ARM), **how)
    messages = _pdg_warnings(caught)
    assert len(messages) == 1
    assert f"links 'base' ({DROPPED}), 'link1' ({DROPPED}) have <mass value=\"0\">" in messages[0]
    assert "massless" in messages[0]
    assert robot.urdf.zero_mass_links == {"base": (), "link1": ("joint1",)}
    assert robot.joint_names == ("joint2",)
    # reference: the same file with the two <inertial> removed (massless frames), locked alike
    massless = ZERO_MASS_ARM.replace(_link("base", 0, "0.3 0 0 0.3 0 0.3"), _link("base", None))
    massless = massless.replace(_link("link1", 0, "0.3 0 0 0.3 0 0.3"), _link("link1", None))
    reference = pin.buildReducedModel(pin.buildModelFromXML(massless), [1], np.zeros(2))
    _assert_same_dynamics(robot.model, reference)
    assert robot.model.inertias[1].mass == pytest.approx(0.5)  # link2 alone


#: A slider on the base carrying a massless carriage (mass 0, inertia 0.3) and a payload,
#: then a revolute joint on the payload.
SLIDER = _robot(
    _link("base", None),
    _joint("slide", "base", "carriage", kind="prismatic", axis="0 0 1"),
    _link("carriage", 0, "0.3 0 0 0.3 0 0.3"),
    _joint("weld", "carriage", "payload", kind="fixed"),
    _link("payload"),
    _joint("joint1", "payload", "link1"),
    _link("link1", 0, "0.3 0 0 0.3 0 0.3"),
    _joint("joint2", "link1", "link2"),
    _link("link2"),
)


def test_zero_mass_links_behind_a_slider_and_a_revolute_joint_are_massless_frames(tmp_path):
    path = _write(tmp_path, SLIDER)
    assert parse_urdf(SLIDER).zero_mass_links == {"carriage": (), "link1": ("joint1",)}
    # the slider only translates the carriage; joint1 turns link1: both massless frames
    with pytest.warns(
        PdgWarning, match=re.escape(f"links 'carriage' ({DROPPED}), 'link1' ({DROPPED}, turned by 'joint1')")
    ):
        robot = load_robot(path)
    assert robot.joint_names == ("slide", "joint1", "joint2")
    _assert_same_dynamics(
        robot.model, pin.buildModelFromXML(_without_zero_mass_inertials(SLIDER, ["carriage", "link1"]))
    )
    with pytest.warns(PdgWarning, match=re.escape(f"'link1' ({DROPPED}) have")):  # welded by the lock: no joint named
        robot = load_robot(path, lock=["joint1"])
    assert robot.joint_names == ("slide", "joint2")


# ----------------------------------------------------------------------------- inertias that enter M(q)

#: l1 with an inertia that is not positive semi-definite, l2 with one that breaks the triangle
#: inequality, each turned by the joint above it; then a point mass.
BAD_INERTIA = _robot(
    _link("base", None),
    _joint("j1", "base", "l1"),
    _link("l1", 1.0, "-0.01 0 0 1 0 1"),
    _joint("j2", "l1", "l2"),
    _link("l2", 1.0, "1 0 0 1 0 3"),
    _joint("j3", "l2", "l3"),
    _link("l3"),
)


@pytest.mark.parametrize(
    "how, refused, warned",
    [
        ({}, "'l1'.*turned by 'j1'", None),
        ({"lock": ["j2"]}, "'l1'.*turned by 'j1'", None),  # l1 still turns with j1
        ({"tune": ["j1"]}, "'l1'.*turned by 'j1'", None),
        ({"lock": ["j1"]}, None, "link 'l2' .*triangle"),  # l1 welded; l2 still turned by j2
        ({"tune": ["j2", "j3"]}, None, "link 'l2' .*triangle"),
        ({"lock": ["j1", "j2"]}, None, None),  # both welded to the base
        ({"tune": ["j3"]}, None, None),  # a joint below them turns neither
    ],
)
def test_inertia_checks_follow_the_tuned_joints(how, refused, warned, tmp_path):
    path = _write(tmp_path, BAD_INERTIA)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", PdgWarning)
        if refused:
            with pytest.raises(UrdfError, match=f"{refused}.*not positive semi-definite") as info:
                load_robot(path, **how)
            assert info.value.joint == "j1" and "'l2'" not in str(info.value)
            return
        robot = load_robot(path, **how)
    messages = _pdg_warnings(caught)
    if warned is None:
        assert messages == []
    else:
        assert len(messages) == 1 and re.search(warned, messages[0]) and "'l1'" not in messages[0]
    # what was not checked cannot matter: M(q) and G(q) as with rigid-body inertias there
    fixed = BAD_INERTIA.replace("-0.01 0 0 1 0 1", "1 0 0 1 0 1")
    if warned is None:
        fixed = fixed.replace(
            'ixx="1" ixy="0" ixz="0" iyy="1" iyz="0" izz="3"', 'ixx="2" ixy="0" ixz="0" iyy="2" iyz="0" izz="2"'
        )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PdgWarning)  # l2's triangle inequality, said above
        reference = load_robot(_write(tmp_path, fixed, "fixed.urdf"), **how)
    _assert_same_dynamics(robot.model, reference.model)


def test_inertia_a_prismatic_joint_only_translates_is_not_checked(tmp_path):
    text = SLIDER.replace(_link("carriage", 0, "0.3 0 0 0.3 0 0.3"), _link("carriage", 1.0, "-0.01 0 0 1 0 1"))
    path = _write(tmp_path, text)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", PdgWarning)
        robot = load_robot(path, lock=["joint1"])  # link1's zero-mass inertia aside: the slider alone
    assert robot.joint_names == ("slide", "joint2")
    messages = _pdg_warnings(caught)
    assert (
        len(messages) == 1 and f"link 'link1' ({DROPPED}) has <mass value=\"0\">" in messages[0]
    )  # nothing on the carriage
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PdgWarning)
        reference = load_robot(
            _write(tmp_path, text.replace("-0.01 0 0 1 0 1", "0 0 0 0 0 0"), "ref.urdf"), lock=["joint1"]
        )
    _assert_same_dynamics(robot.model, reference.model)  # the carriage never rotates


def _noisy(ixz: float) -> str:
    """A link with a real inertia (trace 0.03 kg m^2), then one whose tensor is zero but for
    ixz: principal moments -ixz, 0, ixz (iCub's 'head' has ixz = 2.4e-35)."""
    return _robot(
        _link("base", None),
        _joint("j1", "base", "l1"),
        _link("l1", 1.0, "0.01 0 0 0.01 0 0.01"),
        _joint("j2", "l1", "l2"),
        _link("l2", 0.5, f"0 0 {ixz!r} 0 0 0"),
    )


#: The floor of that file [kg m^2]: its largest trace is 0.03.
NOISE_FLOOR = INERTIA_NOISE_FLOOR * 0.03


@pytest.mark.parametrize(
    "ixz, refused",
    [
        (2.4e-35, False),  # iCub's rounding noise
        (0.5 * NOISE_FLOOR, False),
        (2 * NOISE_FLOOR, True),  # the floor is the boundary
        (1e-3, True),  # a real error on a link whose trace is 0
    ],
)
def test_rounding_noise_on_a_zero_inertia_passes_and_a_real_negative_moment_is_refused(ixz, refused, tmp_path):
    path = _write(tmp_path, _noisy(ixz))
    if refused:
        with pytest.raises(UrdfError, match=r"link 'l2' \(principal moments -.*turned by 'j2'\).*not positive semi"):
            load_robot(path)
        return
    with warnings.catch_warnings():
        warnings.simplefilter("error", PdgWarning)
        robot = load_robot(path)
    assert robot.n == 2


# ----------------------------------------------------------------------------- undeclared prefixes

#: Foreign attributes and elements, prefixes never declared; and the same file without them.
FOREIGN = _robot(
    _link("base", None),
    _joint("joint1", "base", "link1", extra='<drake:gear_ratio value="100"/>').replace(
        '<joint name="joint1"', '<joint drake:rotor_inertia="0.5" name="joint1"'
    ),
    _link("link1").replace("<inertial>", '<inertial gz:foo="1">'),
    _joint("joint2", "link1", "link2"),
    _link("link2"),
    "<gz:plugin><gz:nested>x</gz:nested></gz:plugin>",
    head=' drake:version="1"',
)
PLAIN = re.sub(r'\s(?:drake|gz):\w+="[^"]*"', "", FOREIGN)
PLAIN = re.sub(r"<drake:gear_ratio[^>]*/>|<gz:plugin>.*?</gz:plugin>", "", PLAIN)


def test_undeclared_prefixes_are_ignored_like_declared_extensions():
    assert "drake" not in PLAIN and "gz" not in PLAIN
    with warnings.catch_warnings():
        warnings.simplefilter("error", PdgWarning)
        document = parse_urdf(FOREIGN)
    assert document.text == FOREIGN  # nothing to rewrite: Pinocchio reads the file as it is
    foreign_tags = {e.tag for e in document.root.iter() if str(e.tag).startswith("{")}
    assert foreign_tags == {
        f"{{{UNDECLARED_NAMESPACE}drake}}gear_ratio",
        f"{{{UNDECLARED_NAMESPACE}gz}}plugin",
        f"{{{UNDECLARED_NAMESPACE}gz}}nested",
    }
    _assert_same_dynamics(pin.buildModelFromXML(document.text), pin.buildModelFromXML(PLAIN))


@pytest.mark.parametrize(
    "text",
    [
        # non-ASCII text before the tag on its line (expat's column), a start tag over two lines
        _robot(_link("a", None), '<!-- é日本 --><link name="b" ab:c="1"\n  cd:e="2"/>', _joint("j", "a", "b", "fixed")),
        # a prolog of BOM, XML declaration, comment and processing instruction; the prefix on the root
        '\ufeff<?xml version="1.0"?>\n<!-- c -->\n<?pi x?>\n<robot name="r" q:z="1"><link name="a"/></robot>',
    ],
    ids=["non-ascii-line", "prolog"],
)
def test_undeclared_prefix_found_wherever_it_is(text):
    assert parse_urdf(text).root.tag == "robot"


def test_undeclared_prefix_keeps_every_safety_check(tmp_path):
    doctype = FOREIGN.replace("<robot", '<!DOCTYPE robot [<!ENTITY s SYSTEM "file:///etc/passwd">]>\n<robot', 1)
    with pytest.raises(UrdfError, match="DTD or entities"):
        parse_urdf(doctype)
    with pytest.raises(UrdfError, match=r"link 'link1'.*negative"):
        parse_urdf(FOREIGN.replace('<mass value="0.5"/>', '<mass value="-0.5"/>', 1))
    prefixes = "".join(f"<p{i}:x/>" for i in range(MAX_UNDECLARED_PREFIXES + 1))
    with pytest.raises(UrdfError, match=r"not well-formed XML .*unbound prefix"):
        parse_urdf(_robot(_link("base"), prefixes))


@pytest.mark.parametrize(
    "text, truncated",
    [
        (FOREIGN[: FOREIGN.index("<gz:plugin>") + 5], True),  # cut inside a tag
        (FOREIGN[: FOREIGN.index("<gz:plugin>")], True),  # cut between elements: <robot> open
        (FOREIGN.replace("</gz:nested>", "</gz:nestd>"), False),  # a wrong end tag
        (FOREIGN.replace('name="joint2"', 'name="joint2" name="again"'), False),  # duplicate attribute
        (FOREIGN + "<robot/>", False),  # junk after the document
    ],
)
def test_truncated_is_said_only_when_the_text_ends_early(text, truncated):
    with pytest.raises(UrdfError) as info:
        parse_urdf(text)
    message = str(info.value)
    assert ("truncated" in message) is truncated, message
    assert ("ends early" in message) is truncated and ("not well-formed XML" in message) is not truncated


# ----------------------------------------------------------------------------- implicit world


def test_parent_world_without_a_world_link_becomes_the_fixed_base():
    implicit = _robot(
        _joint("mount", "world", "base", kind="fixed"),
        _link("base", None),
        _joint("joint1", "base", "link1"),
        _link("link1"),
    )
    explicit = implicit.replace('<robot name="t">', '<robot name="t"><link name="world"/>')
    document = parse_urdf(implicit)
    _assert_same_dynamics(pin.buildModelFromXML(document.text), pin.buildModelFromXML(explicit))
    # the implicit world can carry a moving joint too
    moving = _robot(_joint("joint1", "world", "link1"), _link("link1"))
    assert pin.buildModelFromXML(parse_urdf(moving).text).nv == 1
    # a declared world link is left alone (the text is not rewritten)
    assert parse_urdf(explicit).text == explicit


# ----------------------------------------------------------------------------- mimic

MIMIC = _robot(
    _link("base", None),
    _joint("joint1", "base", "link1"),
    _link("link1"),
    _joint("joint2", "link1", "link2", extra='<mimic joint="joint1" multiplier="-0.5" offset="0.1"/>'),
    _link("link2"),
    _joint("joint3", "link2", "link3", extra='<mimic joint="joint1"/>'),
    _link("link3"),
    _joint("weld", "link3", "tool", kind="fixed", extra='<mimic joint="joint1"/>'),
    _link("tool", None),
)


def test_mimic_couplings_are_recorded_and_the_warning_names_each_master(tmp_path):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", PdgWarning)
        robot = load_robot(_write(tmp_path, MIMIC))
    assert robot.urdf.mimic == {
        "joint2": Mimic(joint="joint2", master="joint1", multiplier=-0.5, offset=0.1),
        "joint3": Mimic(joint="joint3", master="joint1", multiplier=1.0, offset=0.0),
    }  # the fixed joint's <mimic> means nothing
    assert robot.mimic == tuple(robot.urdf.mimic.values())
    messages = _pdg_warnings(caught)
    assert len(messages) == 1, messages
    assert "joint 'joint2' mimics 'joint1' (multiplier -0.5, offset 0.1): it follows its master" in messages[0]
    assert "joint 'joint3' mimics 'joint1'" in messages[0]
    assert robot.n == 1 and robot.joint_names == ("joint1",)  # the master is tuned once


def test_mimic_of_a_locked_master_is_locked_with_it(tmp_path):
    path = _write(tmp_path, MIMIC)
    # every joint follows joint1: locking it locks them all (joint2 at -0.5 * 0.4 + 0.1)
    with pytest.raises(ModelError, match=r"no actuated joint to tune after locking 'joint1', .*'joint2'"):
        load_robot(path, lock={"joint1": 0.4, "joint3": 0.4})
    with pytest.warns(PdgWarning, match="follows its master"):
        robot = load_robot(path, tune=["joint1"])  # the followers of a tuned master are not locked
    assert robot.joint_names == ("joint1",) and {m.joint for m in robot.mimic} == {"joint2", "joint3"}


#: An arm joint, then a gripper whose finger f2 mimics f1.
GRIPPER = _robot(
    _link("base", None),
    _joint("j1", "base", "palm"),
    _link("palm"),
    _joint("f1", "palm", "finger1", kind="prismatic", axis="0 0 1"),
    _link("finger1"),
    _joint("f2", "palm", "finger2", kind="prismatic", axis="0 0 1", extra='<mimic joint="f1" multiplier="-1"/>'),
    _link("finger2"),
)


def test_tune_refuses_a_mimic_joint_without_its_master(tmp_path, capsys):
    path = _write(tmp_path, GRIPPER)
    with pytest.raises(InputError, match=r"tune names joint 'f2', which mimics 'f1'.*tune its master 'f1'") as info:
        load_robot(path, tune=["j1", "f2"])
    assert (info.value.parameter, info.value.joint) == ("tune", "f2")
    code, out, err = _cli(capsys, ["bounds", str(path), "--tune", "j1", "f2", "--samples", "16", "--no-refine"])
    assert code == 2 and out == "" and "--tune names joint 'f2'" in err and "tune its master 'f1'" in err
    with pytest.warns(PdgWarning, match="'f2' mimics 'f1'.*follows its master"):
        robot = load_robot(path, tune=["j1", "f1"])  # the master: f2 follows it
    assert robot.joint_names == ("j1", "f1") and [m.joint for m in robot.mimic] == ["f2"]


def test_pinocchio_mimic_support_is_as_documented():
    """docs/urdf.md's findings on Pinocchio 4.1 with ``mimic=True``, against the full model
    with the coupling q = offset + S x applied by hand (S constant)."""
    mimic = pin.buildModelFromXML(MIMIC, mimic=True)
    full = pin.buildModelFromXML(MIMIC)
    assert (mimic.nq, mimic.nv, full.nv) == (1, 1, 3)
    assert [j.shortname() for j in mimic.joints][1:] == ["JointModelRX", "JointModelMimic", "JointModelMimic"]
    s = np.array([[1.0], [-0.5], [1.0]])
    offset = np.array([0.0, 0.1, 0.0])
    data, full_data = mimic.createData(), full.createData()
    x, xdot, xddot = np.array([0.3]), np.array([0.7]), np.array([-0.2])
    q, v, a = offset + s @ x, s @ xdot, s @ xddot
    m_full = pin.crba(full, full_data, q)
    m_full = np.triu(m_full) + np.triu(m_full, 1).T
    np.testing.assert_allclose(pin.crba(mimic, data, x), s.T @ m_full @ s, atol=SAME)
    np.testing.assert_allclose(
        pin.rnea(mimic, data, x, xdot, xddot), s.T @ pin.rnea(full, full_data, q, v, a), atol=SAME
    )
    np.testing.assert_allclose(
        pin.computeGeneralizedGravity(mimic, data, x),
        s.T @ pin.computeGeneralizedGravity(full, full_data, q),
        atol=SAME,
    )
    # computeCoriolisMatrix runs but is not S^T C S (for n = 1 the Christoffel form is unique)
    c_reduced = s.T @ pin.computeCoriolisMatrix(full, full_data, q, v) @ s
    assert not np.allclose(pin.computeCoriolisMatrix(mimic, data, x, xdot), c_reduced, rtol=1e-3)
    for algorithm in (
        lambda: pin.aba(mimic, data, x, xdot, xddot),
        lambda: pin.computeMinverse(mimic, data, x),
        lambda: pin.computeGeneralizedGravityDerivatives(mimic, data, x),
        lambda: pin.computeRNEADerivatives(mimic, data, x, xdot, xddot),
        lambda: pin.computeJointKinematicHessians(mimic, data, x),
    ):
        with pytest.raises(RuntimeError, match="does not support Joint Mimic"):
            algorithm()
    with pytest.raises(ValueError, match="Mimic joint index"):
        pin.buildReducedModel(mimic, [1], pin.neutral(mimic))


# ----------------------------------------------------------------------------- tune


def test_tune_locks_every_other_joint_at_its_lock_value_or_zero(planar6):
    robot = load_robot("planar6", tune=["joint2", "joint5"], lock={"joint1": 0.3})
    assert robot.joint_names == ("joint2", "joint5")
    assert robot.locked == {"joint1": 0.3, "joint3": 0.0, "joint4": 0.0, "joint6": 0.0}
    reference = load_robot("planar6", lock={"joint1": 0.3, "joint3": 0, "joint4": 0, "joint6": 0})
    _assert_same_dynamics(robot.model, reference.model)
    assert load_robot("planar6", tune="joint6").joint_names == ("joint6",)


@pytest.mark.parametrize(
    "tune, lock, error, fragment",
    [
        (["joint2", "jiont5"], {}, ModelError, "cannot tune 'jiont5'.*did you mean joint5"),
        (["joint5", "joint2"], {}, InputError, "another order than the model's \\(joint2, joint5\\)"),
        (["joint2"], {"joint2": 0.1}, InputError, "'joint2' are both tuned and locked"),
        ([], {}, InputError, "names no joint"),
        (["joint2"], {"joint9": 0.1}, ModelError, "cannot lock 'joint9'"),
    ],
)
def test_tune_errors(tune, lock, error, fragment):
    with pytest.raises(error, match=fragment):
        load_robot("planar6", tune=tune, lock=lock)


def test_tune_leaves_the_gripper_out_of_a_mimic_arm():
    arm = [f"panda_joint{i}" for i in range(1, 8)]
    with warnings.catch_warnings():
        warnings.simplefilter("error", PdgWarning)  # fingers locked: no mimic warning
        robot = load_robot("panda", tune=arm)
    assert robot.joint_names == tuple(arm) and set(robot.locked) == {"panda_finger_joint1", "panda_finger_joint2"}
    assert moving_joint_names("panda")[-2:] == ("panda_finger_joint1", "panda_finger_joint2")


def _cli(capsys, argv):
    code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err


def test_cli_tune_locks_the_others_at_their_q0(capsys):
    q0 = ["0.1", "0.2", "0.3", "0.4", "-0.5", "0.6"]
    task = ["--method", "4", "--qd", "0.5", "-0.2", "--duration", "0.2", "--samples", "16", "--no-refine", "--json"]
    code, out, err = _cli(capsys, ["simulate", "planar6", "--tune", "joint2", "joint5", "--q0", *q0, *task])
    assert code == 0, err
    import json

    tuned = json.loads(out)
    assert tuned["q0"] == [0.2, -0.5]
    locks = ["--lock", "joint1=0.1", "joint3=0.3", "joint4=0.4", "joint6=0.6"]
    code, out, err = _cli(capsys, ["simulate", "planar6", *locks, "--q0", "0.2", "-0.5", *task])
    assert code == 0, err
    assert json.loads(out)["metrics"] == tuned["metrics"]  # the same run, locks spelled out
    # a start for the tuned joints only: the others at 0
    code, out, err = _cli(capsys, ["simulate", "planar6", "--tune", "joint2", "joint5", "--q0", "0.2", "-0.5", *task])
    assert code == 0 and json.loads(out)["q0"] == [0.2, -0.5]


@pytest.mark.parametrize(
    "extra, fragment",
    [
        (["--tune", "joint2", "joint7", "--q0", "0", "0"], "cannot tune 'joint7'"),
        (
            ["--tune", "joint2", "joint5", "--q0", "0", "0", "0"],
            "--q0 has 3 value(s); with --tune give one per tuned joint (2)",
        ),
        (
            ["--tune", "joint2", "joint5", "--lock", "joint1=0.5", "--q0", "0", "0", "0", "0", "0", "0"],
            "joint 'joint1' is locked at 0.5 by --lock but at 0 by --q0",
        ),
        (["--tune", "joint2", "--lock", "joint2"], "both tuned and locked"),
    ],
)
def test_cli_tune_errors(extra, fragment, capsys):
    argv = [
        "simulate",
        "planar6",
        "--method",
        "4",
        "--qd",
        "0.5",
        "-0.2",
        *extra,
        "--samples",
        "8",
        "--no-refine",
        "--json",
    ]
    code, out, err = _cli(capsys, argv)
    assert code == 2 and out == ""
    assert fragment in err and len(err.strip().splitlines()) == 1, err


# ----------------------------------------------------------------------------- lock values


@pytest.mark.parametrize(
    "robot, lock, fragment",
    [
        (
            "planar6",
            {"joint6": 1e308},
            "cannot lock 'joint6' at 1e\\+308 rad: outside its limits \\[-3.14159, 3.14159\\]",
        ),
        ("planar6", {"joint6": -3.2}, "outside its limits"),
        ("panda", {"panda_finger_joint1": 1e308}, "at 1e\\+308 m: outside its limits \\[0, 0.04\\] m"),
        ("kinova", {"j2s6s200_joint_1": 1e308}, "a continuous joint without limits is locked within \\+-1000 rad"),
        ("kinova", {"j2s6s200_joint_2": 0.0}, "at 0 rad: outside its limits \\[0.820305, 5.46288\\]"),
        ("double_pendulum", {"joint2": 3.5}, "outside its limits \\[-3.14159, 3.14159\\]"),  # zero range: a full turn
    ],
)
def test_lock_values_are_range_checked(robot, lock, fragment):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PdgWarning)
        with pytest.raises(InputError, match=fragment) as info:
            load_robot(robot, lock=lock)
    assert info.value.parameter == "lock" and info.value.joint == next(iter(lock))


def test_lock_values_within_range_are_accepted():
    assert load_robot("planar6", lock={"joint6": -np.pi}).n == 5
    assert load_robot("kinova", lock={"j2s6s200_joint_1": MAX_LOCKED_MAGNITUDE}).n == 5
    with pytest.raises(InputError, match="give a number"):
        load_robot("planar6", lock={"joint6": True})  # a bool is not a coordinate


def test_cli_lock_1e308_is_a_clean_error(capsys):
    code, out, err = _cli(capsys, ["bounds", "panda", "--lock", "panda_finger_joint1=1e308", "--json"])
    assert code == 2 and out == "" and err.startswith("pdg: error: cannot lock 'panda_finger_joint1' at 1e+308 m")


# ----------------------------------------------------------------------------- names and paths


def test_a_bare_name_is_a_registered_robot_and_a_file_shadowing_it_is_refused(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    shutil.copy(shipped_models()["planar6"], tmp_path / "planar2")
    with pytest.raises(ModelError, match=r"'planar2' is both a registered robot and a file .*write \./planar2"):
        load_robot("planar2")
    assert load_robot("./planar2").n == 6  # the file, by its path
    assert load_robot(Path("planar2")).n == 6  # a Path is a path
    (tmp_path / "planar2").unlink()
    (tmp_path / "planar2").mkdir()  # a directory cannot be meant as a URDF
    assert load_robot("planar2").n == 2
    shutil.copy(shipped_models()["planar6"], tmp_path / "myarm")
    with pytest.raises(ModelError, match=r"unknown robot 'myarm'; a bare name is a registered robot.*write \./myarm"):
        load_robot("myarm")
    shutil.copy(shipped_models()["planar6"], tmp_path / "arm.urdf")
    assert load_robot("arm.urdf").n == 6  # a .urdf name is a path


def test_cli_refuses_an_ambiguous_name(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    shutil.copy(shipped_models()["planar6"], tmp_path / "planar2")
    code, out, err = _cli(capsys, ["bounds", "planar2", "--json"])
    assert code == 2 and out == "" and "both a registered robot and a file" in err


# ----------------------------------------------------------------------------- quoting


def test_shown_cuts_long_values():
    assert shown("joint1") == "joint1"
    long = shown("x" * 10_000_000)
    assert len(long) < QUOTE_LIMIT + 40 and long.endswith("... (10,000,000 characters)")


#: Longest error line a huge input may produce: the message's own words plus a few
#: quoted values of at most QUOTE_LIMIT characters each.
MAX_LINE = 6 * QUOTE_LIMIT


def test_huge_names_make_short_messages(tmp_path, capsys):
    huge = "r" * 10_000_000
    code, out, err = _cli(capsys, ["bounds", huge, "--json"])
    assert code == 2 and out == "" and "unknown robot" in err and len(err) < MAX_LINE
    for call in (
        lambda: load_robot("planar6", lock=[huge]),
        lambda: load_robot("planar6", tune=[huge]),
        lambda: load_robot("planar6", lock={"joint6": huge}),
        lambda: parse_urdf(_robot(_link(huge, -1.0))),
        lambda: parse_urdf(_robot(_link("a"), _joint("j", "a", huge))),
        lambda: parse_urdf(
            _robot(_link("a"), f"<{huge}/>").replace("<robot", f"<{huge}", 1).replace("</robot>", f"</{huge}>")
        ),
    ):
        with pytest.raises((InputError, ModelError, UrdfError)) as info:
            call()
        assert len(str(info.value)) < MAX_LINE, str(info.value)[:300]
    code, out, err = _cli(capsys, ["tune", "planar2", "--method", "1", "--kp", "1", huge, "--json"])
    assert code == 2 and out == "" and len(err) < MAX_LINE


# ----------------------------------------------------------------------------- deep nesting


def test_deep_nesting_with_a_missing_mesh_is_refused_before_any_rewrite(tmp_path):
    depth = 100_000
    text = shipped_models()["planar2"].read_text()
    visual = '<visual><geometry><mesh filename="missing.stl"/></geometry></visual>'
    text = text.replace("</inertial>", "</inertial>" + visual, 1)
    with pytest.raises(UrdfError, match=f"nesting is too deep \\(more than {MAX_XML_DEPTH} levels"):
        read_urdf(_write(tmp_path, text.replace("</robot>", "<x>" * depth + "</x>" * depth + "</robot>")))
    # just within the cap, the missing mesh is dropped and the tree re-serialized
    inner = MAX_XML_DEPTH - 1
    with pytest.warns(PdgWarning, match="missing.stl"):
        document = read_urdf(_write(tmp_path, text.replace("</robot>", "<x>" * inner + "</x>" * inner + "</robot>")))
    assert "missing.stl" not in document.text and document.text.count("<x") == inner
