"""Hostile and broken input: the corpus in tests/corpus, generated giants,
property-based mutation of the shipped URDFs, and the CLI's error contract.

Every case asserts: no traceback, the exit code, a one-line message naming the
problem, no secret content echoed, no file left behind.
"""

from __future__ import annotations

import json
import math
import os
import re
import subprocess
import sys
import tempfile
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pdg_pin import PdgWarning, UrdfError, load_robot
from pdg_pin.bounds.compute import MAX_JOINTS
from pdg_pin.cli import main
from pdg_pin.intake.registry import shipped_models
from pdg_pin.intake.structure import MAX_LINKS
from pdg_pin.intake.urdf import MAX_CHAIN_JOINTS, MAX_MOVING_JOINTS, MAX_URDF_BYTES, parse_urdf

CORPUS = Path(__file__).parents[1] / "corpus"
ROOT = Path(__file__).resolve().parents[2]
#: Fewest samples that still exercise the whole bounds pipeline: the corpus is about
#: what the intake lets through, not about the bounds' accuracy.
FEW_SAMPLES = ["--samples", "8", "--no-refine"]

# file stem -> (exit code, fragments the one stderr line must contain). Exit 0 cases
# are accepted models; their fragments are those of the expected warning.
EXPECTED: dict[str, tuple[int, tuple[str, ...]]] = {
    # hostile XML: refused before any entity is expanded
    "xxe_file_passwd": (2, ("DTD or entities", "<!DOCTYPE")),
    "xxe_parameter_entity": (2, ("DTD or entities",)),
    "xxe_external_dtd": (2, ("DTD or entities",)),
    "billion_laughs": (2, ("DTD or entities",)),
    "doctype_internal_entity": (2, ("DTD or entities",)),
    # not a URDF at all
    "truncated": (2, ("ends early", "line 15", "truncated")),
    "mismatched_tag": (2, ("not well-formed XML", "mismatched tag")),
    "empty_file": (2, ("is empty",)),
    "not_xml": (2, ("not well-formed XML",)),
    "not_utf8": (2, ("not UTF-8",)),
    "wrong_root_sdf": (2, ("<sdf>", "expected <robot>")),
    "no_links": (2, ("no <link>",)),
    "xacro_unexpanded": (2, ("xacro file", "expand it first")),
    # structure
    "duplicate_link": (2, ("two links named 'link2'",)),
    "duplicate_joint": (2, ("two joints named 'joint1'",)),
    "link_without_name": (2, ("<link> without a name",)),
    "missing_child_link": (2, ("joint 'joint2'", "child link 'link_typo'", "does not exist")),
    "missing_parent_element": (2, ("joint 'joint2'", "<parent link")),
    "cycle": (2, ("link 'link2'", "child of two joints", "tree")),
    "cycle_detached": (2, ("cycle", "loop_a")),
    "loop_back_to_root": (2, ("no root link", "cycle")),
    "self_loop": (2, ("joint 'joint3'", "to itself")),
    "two_roots": (2, ("2 root links", "'orphan'")),
    "unknown_joint_type": (2, ("joint 'joint2'", "unknown type 'hinge'")),
    "joint_without_type": (2, ("joint 'joint2'", "no type")),
    "newline_in_names": (2, ("link 'link2 pdg: error: forged second line '", "negative")),  # still one line
    # inertial
    # a massless link (mass 0, a placeholder inertia) is a massless frame: the
    # joint before it then moves no mass
    "zero_mass": (2, ("joint 'joint2'", "moves no mass", "--lock joint2")),
    "negative_mass": (2, ("link 'link1'", "negative")),
    "mass_not_a_number": (2, ("link 'link1'", "heavy", "not a number")),
    "mass_with_units": (2, ("link 'link1'", "0.5kg", "not a number")),
    "mass_overflow_1e400": (2, ("link 'link1'", "1e400", "not finite")),
    "hex_float": (2, ("link 'link2'", "0x1p-1", "not a number")),
    "nan_mass": (2, ("link 'link1'", "nan", "not finite")),
    "inertial_without_mass": (2, ("link 'link1'", "no <mass")),
    "inertia_missing_attribute": (2, ("link 'link1'", "all six")),
    "inertia_not_positive_definite": (2, ("link 'link1'", "not positive semi-definite")),
    "inertia_offdiagonal_indefinite": (2, ("link 'link1'", "not positive semi-definite")),
    "massless_moving_link": (2, ("joint 'joint2'", "moves no mass", "--lock joint2")),
    "limit_without_effort": (2, ("joint 'r_elbow'", "<limit> without effort or velocity", 'effort="..."')),
    "no_inertial_anywhere": (2, ("no link of 'corpus' has a mass", "kinematics", "<inertial>")),
    "singular_mass_on_axis": (2, ("M(q) of 'corpus' is singular", "joint 'joint2' moves no inertia", "--lock joint2")),
    # numbers, axes, limits
    "inf_origin": (2, ("joint 'joint2'", "<origin xyz", "not finite")),
    "nan_axis": (2, ("joint 'joint1'", "<axis xyz", "not finite")),
    "short_vector": (2, ("joint 'joint2'", "needs 3 number(s), got 2")),
    "zero_axis": (2, ("joint 'joint2'", "zero-length <axis")),
    "limits_reversed": (2, ("joint 'joint2'", "lower limit 1 > upper limit -1")),
    "negative_effort": (2, ("joint 'joint1'", "negative <limit effort")),
    "revolute_without_limit": (2, ("joint 'joint1'", "needs <limit", "continuous")),
    "prismatic_without_limits": (2, ("joint 'joint2'", "prismatic with no range")),
    # what the tool does not tune
    "floating_root": (2, ("joint 'joint1' is floating", "fixed-base", 'type="fixed"')),
    "planar_root": (2, ("joint 'joint1' is planar", "fixed-base")),
    "no_actuated_joint": (2, ("no actuated joint", "fixed")),
    "huge_lengths": (2, ("not finite over the joint range", "units")),
    # caught by Pinocchio's parser (urdfdom), its C-level diagnostic quoted
    "visual_box_without_size": (2, ("Box shape has no size", "Link [link1]")),
    # accepted, with a warning where something is off
    "mimic_joint": (0, ("joint 'joint2' mimics 'joint1'", "follows its master")),
    "ok_mimic_missing_target": (0, ("'no_such_joint', which does not exist",)),
    "ok_missing_mesh": (0, ("does_not_exist.stl", "not found")),
    "ok_inertia_triangle_violated": (0, ("link 'link2'", "triangle inequality")),
    "ok_revolute_zero_range": (0, ("joint 'joint1'", "no range", "full turn")),
    "ok_point_mass_zero_inertia": (0, ()),
    "ok_extension_element": (0, ()),
    "ok_bom_crlf": (0, ()),
    "ok_millimetres": (0, ("joint 'joint2'", "200 m", "millimetres")),
    "ok_xinclude_ignored": (0, ()),  # XInclude is not processed: /etc/passwd is never read
    # what the ecosystem ships: accepted, silently unless something is off
    "ok_zero_mass_static_base": (
        0,
        ("links 'base' (ixx=0.1, iyy=0.1, izz=0.1 kg m^2 dropped), 'stand' (", 'mass value="0"', "taken as massless"),
    ),
    "ok_undeclared_prefix": (0, ()),
    "ok_implicit_world": (0, ()),
    "ok_welded_impossible_inertia": (0, ()),  # no noise about links that cannot matter
    # what third-party packages ship
    "ok_material_texture_only": (0, ("material(s) 'painted', 'decal'", "neutral grey")),
    "ok_zero_mass_placeholder_inertia": (
        0,
        ("link 'flange' (ixx=0.1, iyy=0.1, izz=0.1 kg m^2 dropped, turned by 'joint2')", "taken as massless"),
    ),
    "ok_radius_of_gyration_unit_slip": (0, ("link 'link2' (7.4 kg", "radius of gyration 4.159 m", "unit slip")),
    "ok_link_and_fixed_joint_same_name": (0, ()),  # locked and tuned in test_third_party_traits
    "ok_pybullet_panda_inertials": (
        0,
        ("'panda_link8' (ixx=0.1, iyy=0.1, izz=0.1 kg m^2 dropped, turned by 'panda_joint7')", "taken as massless"),
    ),
    "ok_tune_zero_outside_limits": (0, ()),  # tuned in test_third_party_traits
    # ... while every safety check stays
    "undeclared_prefix_with_doctype": (2, ("DTD or entities",)),
    "undeclared_prefix_mismatched_tag": (2, ("not well-formed XML", "mismatched tag")),
    "undeclared_prefix_truncated": (2, ("ends early", "truncated")),
}

#: Content of files an entity could point to; none of it may ever be printed.
SECRET_MARKERS = ("root:x:0:0", "root:*:", "daemon:")


def test_corpus_is_complete():
    files = {p.stem for p in CORPUS.glob("*.urdf")}
    assert files == set(EXPECTED), "every corpus file needs an expectation and vice versa"
    assert sum(code != 0 for code, _ in EXPECTED.values()) >= 25


def _run(capsys, argv):
    code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err


def _assert_clean_failure(code, out, err, expected_code, fragments=()):
    """One line 'pdg: error: ...', the code, the fragments, no traceback, no stdout."""
    assert code == expected_code, err
    assert "Traceback" not in err and "internal error" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("pdg: error: "), err
    assert out == ""
    for fragment in fragments:
        assert fragment in lines[0], (fragment, lines[0])
    return lines[0]


@pytest.fixture
def sandbox(tmp_path, monkeypatch):
    """A working directory and temporary directory that must stay empty."""
    work, tmp = tmp_path / "work", tmp_path / "tmp"
    work.mkdir()
    tmp.mkdir()
    monkeypatch.chdir(work)
    monkeypatch.setattr(tempfile, "tempdir", str(tmp))
    yield work
    assert list(work.iterdir()) == [], "a file was left in the working directory"
    assert list(tmp.iterdir()) == [], "a temporary file was left behind"


@pytest.mark.parametrize("stem", sorted(EXPECTED))
def test_corpus_case(stem, capsys, sandbox):
    expected_code, fragments = EXPECTED[stem]
    path = CORPUS / f"{stem}.urdf"
    before = path.read_bytes()
    code, out, err = _run(capsys, ["bounds", str(path), *FEW_SAMPLES, "--json"])
    for marker in SECRET_MARKERS:
        assert marker not in out + err
    assert path.read_bytes() == before, "the input file was modified"
    if expected_code:
        _assert_clean_failure(code, out, err, expected_code, fragments)
    else:
        assert code == 0, err
        data = json.loads(out)  # one JSON object: warnings went to stderr
        assert data["n"] >= 1 and all(math.isfinite(v) for v in data["k_gi"])
        assert "Traceback" not in err
        for fragment in fragments:
            assert fragment in err, (fragment, err)
        assert all(line.startswith("pdg: warning: ") for line in err.strip().splitlines())
        if not fragments:
            assert err == ""


# ----------------------------------------------------------------------------- secrets


def _planar2_text() -> str:
    return shipped_models()["planar2"].read_text()


def _with_doctype(text: str, doctype: str, *, name: str) -> str:
    body = text.split("?>", 1)[1]
    return (
        '<?xml version="1.0"?>\n'
        + doctype
        + "\n"
        + re.sub(r'<robot name="[^"]*"', f'<robot name="{name}"', body, count=1)
    )


@pytest.mark.parametrize(
    "doctype, name",
    [
        ('<!DOCTYPE robot [<!ENTITY s SYSTEM "file://{secret}">]>', "&s;"),
        ('<!DOCTYPE robot [<!ENTITY % p SYSTEM "file://{secret}"> %p;]>', "arm"),
        ('<!DOCTYPE robot SYSTEM "file://{secret}">', "arm"),
        ('<!DOCTYPE robot [<!ENTITY s "{token}">]>', "&s;"),
    ],
    ids=["general-entity", "parameter-entity", "external-dtd", "internal-entity"],
)
def test_entity_targets_are_never_read_or_echoed(doctype, name, tmp_path, capsys):
    token = "SECRET-7f3a9c"
    secret = tmp_path / "secret.txt"
    secret.write_text(f"{token}\n")
    urdf = tmp_path / "evil.urdf"
    urdf.write_text(_with_doctype(_planar2_text(), doctype.format(secret=secret, token=token), name=name))
    code, out, err = _run(capsys, ["bounds", str(urdf), *FEW_SAMPLES, "--json"])
    _assert_clean_failure(code, out, err, 2, ("DTD or entities",))
    assert token not in out + err


def test_symlink_to_a_secret_file_is_not_echoed(tmp_path, capsys):
    secret = tmp_path / "credentials"
    secret.write_text("password=SECRET-7f3a9c\n")
    link = tmp_path / "robot.urdf"
    link.symlink_to(secret)
    code, out, err = _run(capsys, ["bounds", str(link), "--json"])
    _assert_clean_failure(code, out, err, 2, ("not well-formed XML",))
    assert "SECRET" not in err


# ----------------------------------------------------------------------------- resource limits


def _chain(n: int, *, star: bool = False) -> str:
    """A planar chain of n revolute joints, each link a 0.1 kg point mass 0.1 m out
    (``star``: n joints all on the base link instead)."""
    parts = ['<robot name="chain"><link name="l0"/>']
    for i in range(1, n + 1):
        parts.append(
            f'<joint name="j{i}" type="revolute"><parent link="l{0 if star else i - 1}"/><child link="l{i}"/>'
            '<origin xyz="0 0.1 0"/><axis xyz="1 0 0"/>'
            '<limit lower="-1" upper="1" effort="10" velocity="1"/></joint>'
            f'<link name="l{i}"><inertial><origin xyz="0 0.1 0"/><mass value="0.1"/>'
            '<inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>'
        )
    return "".join(parts) + "</robot>"


def test_ten_thousand_link_chain_is_refused_before_pinocchio(tmp_path, capsys, sandbox):
    # Pinocchio 4.1's parser segfaults on a 5000-link chain: it must never see this.
    path = tmp_path / "chain.urdf"
    path.write_text(_chain(10_000))
    code, out, err = _run(capsys, ["bounds", str(path), "--json"])
    _assert_clean_failure(code, out, err, 2, ("10001 links", f"limit of {MAX_LINKS}"))


def test_too_deep_chain_is_refused_before_pinocchio(tmp_path, capsys, sandbox):
    # Pinocchio's createData grows as depth^3: a 1999-link chain would take ~20 min
    assert MAX_CHAIN_JOINTS < MAX_MOVING_JOINTS
    path = tmp_path / "chain.urdf"
    path.write_text(_chain(MAX_CHAIN_JOINTS + 1))
    code, out, err = _run(capsys, ["bounds", str(path), "--json"])
    _assert_clean_failure(
        code, out, err, 2, (f"chain of {MAX_CHAIN_JOINTS + 1} moving joints", f"limit of {MAX_CHAIN_JOINTS}")
    )


def test_too_many_joints_are_refused_before_pinocchio(tmp_path, capsys, sandbox):
    # a star of 1998 joints: Pinocchio's createData raised MemoryError on it
    path = tmp_path / "star.urdf"
    path.write_text(_chain(MAX_LINKS - 2, star=True))
    code, out, err = _run(capsys, ["bounds", str(path), "--json"])
    _assert_clean_failure(code, out, err, 2, (f"{MAX_LINKS - 2} moving joints", f"limit of {MAX_MOVING_JOINTS}"))


def test_arm_within_the_chain_limit_is_refused_by_the_bounds_joint_limit(tmp_path, capsys, sandbox):
    path = tmp_path / "chain.urdf"
    path.write_text(_chain(MAX_JOINTS + 1))
    code, out, err = _run(capsys, ["bounds", str(path), "--json"])
    _assert_clean_failure(code, out, err, 2, (f"{MAX_JOINTS + 1} joints", f"limit of {MAX_JOINTS}", "--lock"))


def test_fifty_megabyte_urdf_fails_on_its_size(tmp_path, capsys, sandbox):
    path = tmp_path / "huge.urdf"
    with open(path, "wb") as f:  # sparse: the size is checked before anything is read
        f.truncate(50_000_000)
    code, out, err = _run(capsys, ["bounds", str(path), "--json"])
    _assert_clean_failure(code, out, err, 2, ("50.0 MB", "limit"))
    with pytest.raises(UrdfError, match="MB limit"):
        parse_urdf(" " * (MAX_URDF_BYTES + 1))


def test_deeply_nested_xml_is_refused_with_a_message(tmp_path, capsys, sandbox):
    depth = 100_000  # Python's parser copes; Pinocchio's (tinyxml2) caps the depth
    path = tmp_path / "deep.urdf"
    path.write_text(_planar2_text().replace("</robot>", "<x>" * depth + "</x>" * depth + "</robot>"))
    code, out, err = _run(capsys, ["bounds", str(path), "--json"])
    _assert_clean_failure(code, out, err, 2, ("nesting is too deep",))


@pytest.mark.parametrize(
    "argv, fragments",
    [
        (["bounds", "planar2", "--samples", str(10**9)], ("samples", "1,000,000")),
        (["bounds", "planar2", "--samples", "0"], ("samples",)),
        (["bounds", "planar2", "--samples", "1e9"], ("--samples", "'1e9' is not a whole number")),
        (["bounds", "planar2", "--seed", "-1"], ("seed", "non-negative")),
    ],
)
def test_absurd_sample_counts_fail_fast(argv, fragments, capsys):
    code, out, err = _run(capsys, [*argv, "--json"])
    _assert_clean_failure(code, out, err, 2, fragments)


# ----------------------------------------------------------------------------- arguments


@pytest.mark.parametrize(
    "argv, fragments",
    [
        (["bounds", "ur55"], ("unknown robot 'ur55'", "did you mean", "ur5")),
        (["bounds", "plannar2"], ("did you mean planar2",)),
        (["bounds", "no/such/file.urdf"], ("does not exist",)),
        (["bounds", str(ROOT / "tests")], ("is a directory",)),
        (["bounds", "/dev/zero"], ("not a regular file",)),
        (["tune", "planar2", "--method", "1", "--kp", "1"], ("--kp has 1 value(s)", "2 joints", "joint1, joint2")),
        (["tune", "planar2", "--method", "1", "--kp", "1", "2", "3"], ("--kp has 3 value(s)",)),
        (["tune", "planar2", "--method", "1", "--kp", "1", "nan"], ("--kp", "NaN")),
        (["tune", "planar2", "--method", "1", "--kp", "inf", "1"], ("--kp", "inf")),
        (["tune", "planar2", "--method", "1", "--kp", "1", "abc"], ("--kp", "'abc' is not a number")),
        (["tune", "planar2", "--method", "1", "--kp", "1", "-2"], ("--kp must be positive", "joint2")),
        (["tune", "planar2", "--method", "2", "--kd", "0", "1"], ("--kd must be positive", "joint1")),
        (["tune", "planar2", "--method", "1"], ("needs kp", "--kp")),
        (["tune", "planar2", "--method", "3", "--kp", "1", "1"], ("derives kp",)),
        (["tune", "planar2", "--method", "4", "--alpha", "nan"], ("alpha", "finite")),
        (["tune", "planar2", "--method", "4", "--alpha", "-1"], ("alpha must be > 0",)),
        (["tune", "planar2", "--method", "9"], ("invalid choice",)),
        (["tune", "planar2", "--method", "3", "--min-bandwidth", "-1"], ("--min-bandwidth", ">= 0")),
        (["tune", "planar2", "--method", "3", "--min-bandwidth", "1e200"], ("kp overflows", "joint1")),
        (["tune", "planar2", "--method", "4", "--alpha", "1e308"], ("kp overflows on joint(s) joint1",)),
        (["tune", "planar2", "--method", "2", "--kd", "1e200", "1"], ("kp overflows on joint(s) joint1",)),
        (["bounds", "planar2", "--lock", "elbow"], ("cannot lock 'elbow'",)),
        (["bounds", "planar2", "--lock", "joint1=abc"], ("cannot read locked joint",)),
        (["bounds", "planar2", "--lock", "joint1", "joint2"], ("no actuated joint", "after locking")),
        (["frobnicate"], ("invalid choice",)),
    ],
)
def test_bad_arguments(argv, fragments, capsys, sandbox):
    code, out, err = _run(capsys, [*argv, *FEW_SAMPLES, "--json"] if argv[0] != "frobnicate" else argv)
    _assert_clean_failure(code, out, err, 2, fragments)


def test_alpha_at_most_one_warns_but_tunes(capsys):
    code, out, err = _run(capsys, ["tune", "planar2", "--method", "4", "--alpha", "0.9", *FEW_SAMPLES, "--json"])
    assert code == 0
    data = json.loads(out)
    assert data["alpha"] == 0.9
    assert "pdg: warning: alpha = 0.9 <= 1" in err


def test_debug_shows_the_traceback(capsys):
    with pytest.raises(UrdfError):
        main(["bounds", str(CORPUS / "negative_mass.urdf"), "--debug"])


# ----------------------------------------------------------------------------- subprocess


@pytest.mark.parametrize(
    "argv, fragment",
    [
        (["bounds", str(CORPUS / "xxe_file_passwd.urdf")], "DTD or entities"),
        # urdfdom writes its diagnostics straight to file descriptor 2: they must be
        # captured and quoted in the one line, not leak as raw C++ log lines.
        (["bounds", str(CORPUS / "visual_box_without_size.urdf")], "Box shape has no size"),
        (["tune", "planar2", "--method", "1", "--kp", "nan", "1"], "NaN"),
    ],
)
def test_no_traceback_reaches_stderr_of_the_process(argv, fragment, tmp_path):
    result = subprocess.run(
        [sys.executable, "-m", "pdg_pin", *argv, "--json"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )
    assert result.returncode == 2
    assert result.stdout == ""
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("pdg: error: ") and fragment in lines[0], result.stderr
    assert "Traceback" not in result.stderr


def test_debug_traceback_in_the_process():
    result = subprocess.run(
        [sys.executable, "-m", "pdg_pin", "bounds", str(CORPUS / "negative_mass.urdf"), "--debug"],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=120,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )
    assert result.returncode == 1  # an uncaught exception, as asked for
    assert "Traceback" in result.stderr and "UrdfError" in result.stderr


# ----------------------------------------------------------------------------- mutation

#: Values that are not a valid URDF number in some way.
BAD_VALUES = ["nan", "inf", "-inf", "NaN", "", "abc", "1e400", "0x10", "1_0", "1,5", "0.5kg", "--1", "1e", "."]

_NUMERIC_TAG = re.compile(r"<(origin|axis|mass|inertia|limit)\b[^>]*>")
_ATTRIBUTE = re.compile(r'(\w+)="([^"]*)"')


def _numeric_sites(text: str) -> list[tuple[str, str, int, int]]:
    """(tag, attribute, start, end) of every numeric attribute value in the text."""
    sites = []
    for tag in _NUMERIC_TAG.finditer(text):
        for attribute in _ATTRIBUTE.finditer(tag.group(0)):
            start, end = attribute.span(2)
            sites.append((tag.group(1), attribute.group(1), tag.start() + start, tag.start() + end))
    return sites


@st.composite
def bad_number(draw):
    """A shipped URDF with one numeric attribute replaced by a bad value."""
    name = draw(st.sampled_from(sorted(shipped_models())))
    text = shipped_models()[name].read_text()
    tag, key, start, end = draw(st.sampled_from(_numeric_sites(text)))
    value = draw(st.sampled_from(BAD_VALUES))
    if key in ("xyz", "rpy") and value:
        parts = text[start:end].split()
        parts[draw(st.integers(0, 2))] = value
        value = " ".join(parts)
    return text[:start] + value + text[end:], tag, key


_ELEMENT = re.compile(
    r"<(link|joint|inertial|mass|inertia|limit|origin|axis|parent|child|visual)\b[^>]*/>|"
    r"<(link|joint|inertial|visual)\b.*?</\2>",
    re.DOTALL,
)


@st.composite
def structural_mutation(draw):
    """A shipped URDF with an element deleted or duplicated, a name changed, or the
    text truncated: anything may come out, valid or not."""
    name = draw(st.sampled_from(sorted(shipped_models())))
    text = shipped_models()[name].read_text()
    kind = draw(st.sampled_from(["delete", "duplicate", "rename", "truncate", "retype"]))
    if kind == "truncate":
        return text[: draw(st.integers(0, len(text) - 1))]
    if kind == "rename":
        names = sorted(set(re.findall(r'(?:name|link)="([^"]+)"', text)))
        old = draw(st.sampled_from(names))
        new = draw(st.sampled_from(["", "link1", "joint1", "base", old + "_typo"]))
        occurrences = [m.start() for m in re.finditer(f'"{re.escape(old)}"', text)]
        at = draw(st.sampled_from(occurrences))
        return text[:at] + f'"{new}"' + text[at + len(old) + 2 :]
    if kind == "retype":
        types = [m.span(1) for m in re.finditer(r'type="([a-z]+)"', text)]
        start, end = draw(st.sampled_from(types))
        new = draw(st.sampled_from(["fixed", "continuous", "prismatic", "floating", "planar", "hinge", ""]))
        return text[:start] + new + text[end:]
    site = draw(st.sampled_from(list(_ELEMENT.finditer(text))))
    start, end = site.span()
    if kind == "delete":
        return text[:start] + text[end:]
    return text[:end] + text[start:end] + text[end:]


def _accepted_model_is_physical(text: str, tmp_path: Path) -> None:
    """When the intake accepts a mutant, the model must be one the bounds hold for."""
    path = tmp_path / "mutant.urdf"
    path.write_text(text)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", PdgWarning)
        robot = load_robot(path)
    masses = [robot.model.inertias[i].mass for i in range(1, robot.model.njoints)]
    assert all(math.isfinite(m) and m >= 0 for m in masses)
    dynamics = robot.dynamics()  # a closed chain's is on its actuated joints
    x = 0.5 * (np.asarray(dynamics.lower) + np.asarray(dynamics.upper))
    mass_matrix = dynamics.mass_matrix(x)
    assert np.all(np.isfinite(mass_matrix))
    assert np.linalg.eigvalsh(mass_matrix)[0] > 0


MUTATION_SETTINGS = settings(
    max_examples=40,
    derandomize=True,  # the same examples on every run
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)


@MUTATION_SETTINGS
@given(case=bad_number())
def test_mutated_number_is_refused_naming_the_attribute(case, tmp_path_factory):
    text, tag, key = case
    tmp = tmp_path_factory.mktemp("mutant")
    path = tmp / "mutant.urdf"
    path.write_text(text)
    with pytest.raises(UrdfError) as info:
        load_robot(path)
    message = str(info.value)
    assert "\n" not in message
    assert f"<{tag} {key}=" in message, message
    assert list(tmp.iterdir()) == [path]


@MUTATION_SETTINGS
@given(text=structural_mutation())
def test_structural_mutation_never_crashes(text, tmp_path_factory, capsys):
    tmp = tmp_path_factory.mktemp("mutant")
    path = tmp / "mutant.urdf"
    path.write_text(text)
    code, out, err = _run(capsys, ["bounds", str(path), *FEW_SAMPLES, "--json"])
    assert code in (0, 2), err
    assert "Traceback" not in err and "internal error" not in err
    if code == 2:
        _assert_clean_failure(code, out, err, 2)
    else:
        data = json.loads(out)
        assert all(math.isfinite(v) for v in data["k_gi"]) and data["lambda_min"] > 0
        _accepted_model_is_physical(text, tmp)
    assert sorted(p.name for p in tmp.iterdir()) == ["mutant.urdf"]


# ----------------------------------------------------------------------------- simulate / compare / reproduce

SIM = ["simulate", "planar2", "--method", "3", "--qd", "1.0472", "0.7854", *FEW_SAMPLES]


@pytest.mark.parametrize(
    "extra, fragments",
    [
        (["--dt", "0"], ("--dt must be > 0",)),
        (["--dt", "-0.001"], ("--dt must be > 0",)),
        (["--dt", "nan"], ("--dt must be a finite number",)),
        (["--duration", "inf"], ("--duration must be a finite number",)),
        (["--dt", "20"], ("--dt (20 s) must be smaller than --duration (10 s)",)),
        (["--dt", "1e-9"], ("10,000,000,000 steps", "above the limit")),
        (["--q0", "0"], ("--q0 has 1 value(s)",)),
        (["--q0", "1e300", "0"], ("q0 is absurdly large on joint(s) joint1",)),
        (["--scheme", "euler"], ("invalid choice",)),
    ],
)
def test_simulate_arguments(extra, fragments, capsys, sandbox):
    code, out, err = _run(capsys, [*SIM, *extra, "--json"])
    _assert_clean_failure(code, out, err, 2, fragments)


def test_simulate_target_outside_limits_warns_once(capsys, sandbox):
    qd = ["0", "5", "-1", "0", "0", "0", "-0.5"]  # z1's joint2 is limited to [0, 2.97]
    # (the bandwidth floor stays on: z1's vertical base joint has k_g1 = 0 exactly, so
    # Method 4 alone would give it kp = 0)
    code, out, err = _run(
        capsys, ["simulate", "z1", "--method", "4", "--qd", *qd, "--duration", "0.05", *FEW_SAMPLES, "--json"]
    )
    assert code == 0, err
    assert json.loads(out)["diverged"] is False
    warnings_shown = [line for line in err.splitlines() if "outside the joint limits" in line]
    assert len(warnings_shown) == 1 and "joint2 = 5 not in" in warnings_shown[0]


def test_diverged_run_exits_1_and_leaves_no_figure(capsys, sandbox):
    plot = sandbox / "figs" / "run.png"
    argv = [
        "simulate",
        "planar2",
        "--method",
        "1",
        "--kp",
        "3.5",
        "1",
        "--qd",
        "1.0472",
        "0.7854",
        "--scheme",
        "rk4",
        "--dt",
        "0.05",
        "--plot",
        str(plot),
        *FEW_SAMPLES,
    ]
    code, out, err = _run(capsys, argv)
    _assert_clean_failure(code, out, "\n".join(l for l in err.splitlines() if "warning" not in l), 1, ("diverged",))
    assert not (sandbox / "figs").exists()  # not even the figure's directory


def test_plot_into_a_file_path_is_refused(capsys, sandbox, tmp_path):
    blocker = tmp_path / "not_a_dir"
    blocker.write_text("keep")
    code, _out, err = _run(capsys, [*SIM, "--duration", "0.1", "--plot", str(blocker / "run.png"), "--json"])
    assert code == 2 and "cannot create directory" in err and "Traceback" not in err
    assert blocker.read_text() == "keep"


def test_compare_refuses_a_non_empty_out_without_force(capsys, sandbox, tmp_path):
    out_dir = tmp_path / "report"
    out_dir.mkdir()
    (out_dir / "mine.txt").write_text("precious")
    argv = [
        "compare",
        "planar2",
        "--kp",
        "3.5",
        "1",
        "--kd",
        "3",
        "2",
        "--qd",
        "1",
        "1",
        "--duration",
        "0.1",
        "--out",
        str(out_dir),
        *FEW_SAMPLES,
        "--json",
    ]
    code, out, err = _run(capsys, argv)
    _assert_clean_failure(code, out, err, 2, ("not empty", "--force"))
    assert _entries(out_dir) == ["mine.txt"] and (out_dir / "mine.txt").read_text() == "precious"


def test_reproduce_checks_dt_before_running(capsys, sandbox, tmp_path):
    code, out, err = _run(capsys, ["reproduce", "planar2", "--dt", "0", "--out", str(tmp_path / "r"), "--json"])
    _assert_clean_failure(code, out, err, 2, ("--dt must be > 0",))


def _entries(directory: Path) -> list[str]:
    return sorted(p.name for p in directory.iterdir())
