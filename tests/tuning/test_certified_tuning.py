"""Gains from the certified bounds: ``tune(..., certified=True)``,
``Method3/Method4(certified=True)`` and ``pdg tune --certified`` take kp from k_gi_upper
(k_g_upper with one gain for every joint), so that kp_i > k_gi is proven, and each
condition names the bound it was checked against."""

from __future__ import annotations

import json

import numpy as np
import pytest

from pdg_pin import Method3, Method4, TuningError, compute_bounds, tune
from pdg_pin.cli import main


@pytest.fixture(scope="module")
def certified(planar2):
    """planar2's bounds with the certificate (0.4 s): k_gi_upper a hair above k_gi."""
    bounds = compute_bounds(planar2, samples=256, certify=True)
    assert bounds.k_gi_upper is not None and np.all(bounds.k_gi_upper > bounds.k_gi)  # the two differ
    return bounds


def _condition(gains, bound):
    (c,) = [c for c in gains.conditions if c.name.startswith(f"kp_i > {bound} ")]
    return c


def test_method3_certified_sits_on_the_certified_bound(planar2, certified):
    gains = tune(planar2, Method3(certified=True), bounds=certified)
    assert not gains.floored
    np.testing.assert_array_equal(gains.kp, certified.k_gi_upper)  # kp_i = k_gi_upper exactly (eq. 40)
    assert np.all(gains.kp > certified.k_gi)  # ... so strictly above the best-found estimate
    assert _condition(gains, "k_gi_upper").holds is False  # on its own boundary, and says so
    assert not [c for c in gains.conditions if c.name.startswith("kp_i > k_gi ")]  # not the estimate


def test_method4_certified_is_alpha_times_the_certified_bound(planar2, certified):
    gains = tune(planar2, Method4(alpha=1.2, certified=True), bounds=certified)
    np.testing.assert_allclose(gains.kp, 1.2 * certified.k_gi_upper, rtol=1e-15)
    np.testing.assert_allclose(gains.kd, gains.kp / 4, rtol=1e-15)
    assert np.all(gains.kp >= certified.k_gi_upper)
    assert _condition(gains, "k_gi_upper").holds is True
    plain = tune(planar2, Method4(alpha=1.2), bounds=certified)
    assert np.all(gains.kp > plain.kp) and _condition(plain, "k_gi").holds  # the estimate's gains are lower


def test_uniform_certified_gains_use_k_g_upper(planar2, certified):
    gains = tune(planar2, Method4(sharing="uniform", certified=True), bounds=certified)
    np.testing.assert_allclose(gains.kp, 1.2 * certified.k_g_upper, rtol=1e-15)
    assert _condition(gains, "k_g_upper").holds is True
    three = tune(planar2, Method3(sharing="uniform", certified=True), bounds=certified)
    np.testing.assert_array_equal(three.kp, np.full(2, certified.k_g_upper))


def test_the_int_form_builds_the_certified_rule(planar2, certified):
    gains = tune(planar2, 4, certified=True, bounds=certified)
    assert gains.rule == Method4(certified=True) and gains.rule.options()["certified"] is True
    np.testing.assert_allclose(gains.kp, 1.2 * certified.k_gi_upper, rtol=1e-15)


@pytest.mark.parametrize("rule", [Method3(certified=True), Method4(certified=True)])
def test_bounds_without_the_certificate_are_refused_with_the_fix(planar2, b2, rule):
    with pytest.raises(TuningError) as info:
        tune(planar2, rule, bounds=b2)
    assert info.value.parameter == "certified"
    assert "no k_gi_upper" in str(info.value) and "compute_bounds(robot, certify=True)" in str(info.value)


def test_without_bounds_tune_computes_the_certificate(planar2, certified):
    gains = tune(planar2, Method4(certified=True))
    np.testing.assert_allclose(gains.kp, 1.2 * compute_bounds(planar2, certify=True).k_gi_upper, rtol=1e-15)


def test_cli_tune_certified(capsys):
    code = main(["tune", "planar2", "--method", "4", "--certified", "--json", "--samples", "256", "--quiet"])
    out, err = capsys.readouterr()
    assert code == 0, err
    data = json.loads(out)
    assert data["options"]["certified"] is True and data["bounds"]["k_gi_upper"] is not None
    np.testing.assert_allclose(data["kp"], 1.2 * np.array(data["bounds"]["k_gi_upper"]), rtol=1e-15)
    names = [c["name"] for c in data["conditions"]]
    assert any(n.startswith("kp_i > k_gi_upper ") for n in names)
    code = main(["tune", "planar2", "--method", "4", "--certified", "--uniform", "--samples", "256", "--quiet"])
    out, err = capsys.readouterr()
    assert code == 0, err
    assert "kp_i > k_g_upper" in out
    code = main(["tune", "planar2", "--method", "2", "--kd", "3", "2", "--certified", "--samples", "256", "--quiet"])
    assert code == 0 and "--certified (Methods 3/4 only) does not apply to Method 2" in capsys.readouterr().err
