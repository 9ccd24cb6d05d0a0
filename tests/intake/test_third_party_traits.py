"""Traits of URDF files that other packages ship, each from a small file in tests/corpus:
a link and a fixed joint sharing a name under ``lock``/``tune``, ``tune`` holding a joint
whose range excludes 0, and pybullet's panda (zero-mass links with a placeholder inertia)
whose k_g is that of the same file with those inertias zeroed."""

from __future__ import annotations

import json
import re
import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from pdg_pin import ModelError, PdgWarning, load_robot
from pdg_pin.cli import main

CORPUS = Path(__file__).parents[1] / "corpus"
SAME_NAME = CORPUS / "ok_link_and_fixed_joint_same_name.urdf"
SINGULAR = CORPUS / "singular_mass_on_axis.urdf"
ZERO_OUTSIDE = CORPUS / "ok_tune_zero_outside_limits.urdf"
PANDA = CORPUS / "ok_pybullet_panda_inertials.urdf"
#: Few samples: the comparisons are between two files, not about the bounds' accuracy.
FEW_SAMPLES = ["--samples", "16", "--no-refine"]
RNG = np.random.default_rng(21)


def _pdg_warnings(caught) -> list[str]:
    return [str(w.message) for w in caught if issubclass(w.category, PdgWarning)]


def _assert_same_dynamics(model: pin.Model, reference: pin.Model) -> None:
    data, ref = model.createData(), reference.createData()
    for _ in range(5):
        q = RNG.uniform(-1, 1, model.nq)
        np.testing.assert_allclose(pin.crba(model, data, q), pin.crba(reference, ref, q), atol=1e-12)
        np.testing.assert_allclose(
            pin.computeGeneralizedGravity(model, data, q), pin.computeGeneralizedGravity(reference, ref, q), atol=1e-12
        )


def _bounds_json(capsys, path: Path, *extra: str) -> tuple[dict, str]:
    code = main(["bounds", str(path), *FEW_SAMPLES, "--json", *extra])
    out, err = capsys.readouterr()
    assert code == 0, err
    assert "internal error" not in err and "Traceback" not in err
    return json.loads(out), err


# ----------------------------------------------------------------------------- shared names

#: The same file with a moving joint named like its child link too (a convention of some
#: exporters): joint1 -> link1.
MOVING_SAME_NAME = SAME_NAME.read_text().replace('<joint name="joint1"', '<joint name="link1"')


@pytest.mark.parametrize(
    "text, how, tuned",
    [
        (None, {"lock": ["joint1=0.3"]}, ("joint2",)),
        (None, {"tune": ["joint2"]}, ("joint2",)),
        (None, {"tune": ["joint1"]}, ("joint1",)),
        (MOVING_SAME_NAME, {"lock": ["link1=0.3"]}, ("joint2",)),
        (MOVING_SAME_NAME, {"tune": ["link1"]}, ("link1",)),
    ],
)
def test_a_joint_and_a_link_of_one_name_lock_and_tune(text, how, tuned, tmp_path):
    """Joints and links are named apart in URDF; Pinocchio's reduction looked frames up by
    name alone. Locked, the model is the one of the file with the names made distinct."""
    path = SAME_NAME
    if text is not None:
        path = tmp_path / "arm.urdf"
        path.write_text(text)
    robot = load_robot(path, **how)
    assert robot.joint_names == tuned
    names = [(frame.name, frame.type) for frame in robot.model.frames]
    assert ("link2", pin.FrameType.BODY) in names and ("link2", pin.FrameType.FIXED_JOINT) in names
    assert not any("\x00" in name for name, _ in names) and not any("\x00" in n for n in robot.model.names)
    distinct = path.read_text().replace('<joint name="link2"', '<joint name="tool_weld"')
    distinct = distinct.replace('<joint name="link1"', '<joint name="joint1"')
    reference_path = tmp_path / "distinct.urdf"
    reference_path.write_text(distinct)
    renamed = {k: [v.replace("link1", "joint1") for v in values] for k, values in how.items()}
    _assert_same_dynamics(robot.model, load_robot(reference_path, **renamed).model)


@pytest.mark.parametrize("extra", [["--lock", "joint1"], ["--tune", "joint2"]])
def test_cli_lock_and_tune_with_a_joint_named_like_a_link(extra, capsys):
    data, err = _bounds_json(capsys, SAME_NAME, *extra)
    assert data["n"] == 1 and err == ""


# ----------------------------------------------------------------------------- M(q) singular

#: SINGULAR with a third joint on the same axis as joint2 and another point mass on it: two
#: joints that move no inertia, so one lock is not enough.
TWO_ON_AXIS = SINGULAR.read_text().replace(
    "</robot>",
    """
  <joint name="joint3" type="revolute">
    <parent link="link2"/><child link="link3"/><origin xyz="0 0.1 0"/><axis xyz="0 1 0"/>
    <limit lower="-3.14" upper="3.14" effort="100.0" velocity="20.0"/>
  </joint>
  <link name="link3"><inertial><origin xyz="0 0.05 0"/><mass value="0.2"/>
    <inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>
</robot>""",
)


@pytest.mark.parametrize("text, locks", [(None, ["joint2"]), (TWO_ON_AXIS, ["joint2", "joint3"])])
def test_a_singular_mass_matrix_is_refused_naming_the_locks_that_work(text, locks, tmp_path):
    path = SINGULAR
    if text is not None:
        path = tmp_path / "arm.urdf"
        path.write_text(text)
    with pytest.raises(ModelError) as info:
        load_robot(path)
    error = info.value
    assert error.parameter == "lock" and error.joint == locks[0]
    assert "is singular at every configuration tried" in str(error) and f"lock {' '.join(locks)} or" in str(error)
    robot = load_robot(path, lock=locks)  # the fix the message gives works
    assert robot.joint_names == ("joint1",)
    assert np.linalg.eigvalsh(robot.mechanism.mass_matrix(robot.coordinates(robot.neutral)))[0] > 0


# ----------------------------------------------------------------------------- tune's default lock


def test_tune_holds_a_joint_whose_range_excludes_zero_at_the_nearest_limit():
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", PdgWarning)
        robot = load_robot(ZERO_OUTSIDE, tune=["shoulder"])
    assert robot.locked == {"r_elbow": 0.262}
    messages = _pdg_warnings(caught)
    assert len(messages) == 1, messages
    assert "locked 'r_elbow' at 0.262 rad (its range: [0.262, 1.85] rad), the limit nearest 0" in messages[0]
    assert "lock (NAME=VALUE)" in messages[0]
    # a value given is kept, and nothing is said
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", PdgWarning)
        robot = load_robot(ZERO_OUTSIDE, tune=["shoulder"], lock={"r_elbow": 1.0})
    assert robot.locked == {"r_elbow": 1.0} and _pdg_warnings(caught) == []
    # the elbow is held at the limit: the same model as locking it there by hand
    with pytest.warns(PdgWarning, match="the limit nearest 0"):
        held = load_robot(ZERO_OUTSIDE, tune=["shoulder"])
    _assert_same_dynamics(held.model, load_robot(ZERO_OUTSIDE, lock={"r_elbow": 0.262}).model)


def test_cli_tune_with_a_joint_whose_range_excludes_zero(capsys):
    data, err = _bounds_json(capsys, ZERO_OUTSIDE, "--tune", "shoulder")
    assert data["n"] == 1
    assert "'r_elbow' at 0.262 rad" in err and err.startswith("pdg: warning: ")


# ----------------------------------------------------------------------------- pybullet's panda


def _zeroed(text: str, links: list[str]) -> str:
    """``text`` with the inertia of each of ``links`` set to zero (mass 0 already)."""
    for link in links:
        block = re.search(rf'<link name="{link}">.*?</link>', text, re.DOTALL)
        assert block is not None, link
        zeroed = re.sub(r'i(xx|yy|zz)="[^"]*"', r'i\1="0"', block.group(0))
        text = text.replace(block.group(0), zeroed)
    return text


def test_pybullet_panda_loads_as_shipped_with_the_bounds_of_its_inertias_zeroed(tmp_path, capsys):
    """panda_link8 and panda_grasptarget: mass 0, placeholder inertia 0.1, fixed to
    panda_link7 (so turned by every joint). Massless frames: k_g is the zeroed file's."""
    shipped, err = _bounds_json(capsys, PANDA)
    lines = err.strip().splitlines()
    dropped = [line for line in lines if 'mass value="0"' in line]
    assert len(dropped) == 1, lines
    assert (
        "'panda_link8' (ixx=0.1, iyy=0.1, izz=0.1 kg m^2 dropped, turned by 'panda_joint7'), 'panda_grasptarget' "
        "(ixx=0.1, iyy=0.1, izz=0.1 kg m^2 dropped, turned by 'panda_joint7')"
    ) in dropped[0]
    zeroed_path = tmp_path / "panda_zeroed.urdf"
    zeroed_path.write_text(_zeroed(PANDA.read_text(), ["panda_link8", "panda_grasptarget"]))
    zeroed, err = _bounds_json(capsys, zeroed_path)
    assert not any('mass value="0"' in line for line in err.splitlines())
    assert shipped["n"] == zeroed["n"] == 8
    assert shipped["k_g"] == zeroed["k_g"] and shipped["k_gi"] == zeroed["k_gi"]
    assert shipped["lambda_min"] == zeroed["lambda_min"] > 0
