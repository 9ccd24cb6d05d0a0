"""The shared validators (pdg_pin/validation.py) that every command calls."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from pdg_pin import InputError, PdgWarning, load_robot
from pdg_pin.validation import (
    MAX_STEPS,
    count,
    finite_number,
    joint_target,
    positive_number,
    positive_vector,
    time_grid,
)


@pytest.mark.parametrize(
    "dt, duration, steps",
    [(1e-3, 10.0, 10_000), (0.1, 1.0, 10), (0.3, 1.0, 3), (0.4, 1.0, 2), (np.float32(0.5), np.int64(2), 4)],
)
def test_time_grid_counts_steps(dt, duration, steps):
    assert time_grid(dt, duration) == steps


@pytest.mark.parametrize(
    "dt, duration, fragment",
    [
        (0.0, 10.0, "--dt must be > 0"),
        (-1e-3, 10.0, "--dt must be > 0"),
        (float("nan"), 10.0, "--dt must be a finite number"),
        (1e-3, float("inf"), "--duration must be a finite number"),
        (1e-3, 0.0, "--duration must be > 0"),
        (10.0, 10.0, "must be smaller than --duration"),
        (20.0, 10.0, "must be smaller than --duration"),
        ("fast", 10.0, "--dt must be a number"),
        ("0.5", 10.0, "--dt must be a number, got 0.5 (str)"),  # text is not a number, even when it parses
        (None, 10.0, "--dt must be a number"),
        (True, 10.0, "--dt must be a number"),
        (1e-3, 10**400, "--duration must be a finite number"),
        (5e-324, 10.0, "steps, above the limit"),
        (1e-3, 1e308, "steps, above the limit"),
        (1e-9, 10.0, "steps, above the limit"),
    ],
)
def test_time_grid_refuses(dt, duration, fragment):
    """The message names the library's parameters; a front end shows its own names (the
    CLI's flags) in their place."""
    with pytest.raises(InputError) as caught:
        time_grid(dt, duration)
    assert fragment in caught.value.render(lambda p: "--" + p)
    assert fragment.replace("--", "") in str(caught.value) and "--" not in str(caught.value)


def test_time_grid_names_library_arguments():
    with pytest.raises(InputError, match=r"^dt \(1 s\) must be smaller than duration") as caught:
        time_grid(1.0, 0.5)
    assert caught.value.parameter == "dt" and caught.value.also == ("duration",)


def test_time_grid_limit_is_inclusive():
    assert time_grid(1e-3, MAX_STEPS * 1e-3) == MAX_STEPS
    with pytest.raises(InputError):
        time_grid(1e-3, MAX_STEPS * 1e-3 * 1.01)


def test_scalars():
    assert finite_number(np.float32(1.5), "x") == 1.5 and finite_number(np.array(2.5), "x") == 2.5
    # text is refused even when it parses, as count() refuses "5": a number given as text is a slip
    for bad in (True, np.bool_(False), "abc", "2.5", None, 1 + 0j, [1.0], float("inf"), 10**400):
        with pytest.raises(InputError, match="x must be"):
            finite_number(bad, "x")
    with pytest.raises(InputError, match="> 0"):
        positive_number(0, "--kd")
    assert count(np.int64(5), "--samples", high=10) == 5
    for bad in (0, 11, 2.0, "5", True):
        with pytest.raises(InputError, match="--samples must be"):
            count(bad, "--samples", high=10)


def test_positive_vector_names_the_joint(planar2):
    assert positive_vector(planar2, [1, 2], "--kp").tolist() == [1.0, 2.0]
    with pytest.raises(InputError, match="joint2 got -1"):
        positive_vector(planar2, [1, -1], "--kp")
    with pytest.raises(InputError, match="2 joints"):
        positive_vector(planar2, [1, 2, 3], "--kp")


def test_joint_target_warns_outside_limits():
    z1 = load_robot("z1")  # limits narrower than a full turn: not periodic
    inside = 0.5 * (z1.lower + z1.upper)
    with warnings.catch_warnings():
        warnings.simplefilter("error", PdgWarning)
        assert np.array_equal(joint_target(z1, inside), inside)
    outside = inside.copy()
    outside[1] = z1.upper[1] + 1.0
    with pytest.warns(PdgWarning, match=rf"{z1.joint_names[1]} = .* not in"):
        joint_target(z1, outside, "--q0")


def test_joint_target_periodic_joints_never_warn(planar2):
    # planar2's joints span exactly [-pi, pi]: periodic, any angle is a valid target
    assert planar2.periodic.all()
    with warnings.catch_warnings():
        warnings.simplefilter("error", PdgWarning)
        joint_target(planar2, [4 * math.pi, -7.0])


def test_joint_target_refuses_bad_vectors(planar2):
    with pytest.raises(InputError, match="NaN"):
        joint_target(planar2, [0.0, float("nan")])
    with pytest.raises(InputError, match="must be numbers"):
        joint_target(planar2, ["a", "b"])
