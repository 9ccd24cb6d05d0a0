"""The errata's account (pdg_pin.paper.errata): every erratum is complete, and the
corrected forms are the ones the library implements (the others fail the paper's numbers)."""

import numpy as np
import pytest
from planar_analytic import PLANAR2, PlanarArm

from pdg_pin.paper import errata
from pdg_pin.paper.fourbar import coupler


def test_every_erratum_says_where_what_instead_and_why():
    assert len(errata.ERRATA) >= 8
    for e in errata.ERRATA:
        assert e.where and e.printed and e.used and e.evidence, e


def test_eq42_as_printed_is_indefinite_and_the_correction_gives_the_printed_lambda_min():
    """M11 with 2 m1 l1 l2 c2 (as printed) is not positive definite at q2 = pi."""
    l1, l2, m1, m2 = 0.2, 0.18, 0.5, 0.2

    def m(q2, m_coupling):
        c = np.cos(q2)
        m11 = (m1 + m2) * l1**2 + m2 * l2**2 + 2 * m_coupling * l1 * l2 * c
        m12 = m2 * l2**2 + m2 * l1 * l2 * c
        return np.array([[m11, m12], [m12, m2 * l2**2]])

    assert np.linalg.eigvalsh(m(np.pi, m1))[0] < 0
    lam = min(np.linalg.eigvalsh(m(q2, m2))[0] for q2 in np.linspace(-np.pi, np.pi, 2001))
    assert lam == pytest.approx(errata.PLANAR2_BOUNDS["lambda_min"], rel=2e-4)
    # the hand-derived model of the tests (eq. 42 corrected) agrees
    arm = PlanarArm(PLANAR2["lengths"], PLANAR2["masses"])
    np.testing.assert_allclose(arm.mass_matrix(np.array([0.3, 1.1])), m(1.1, m2), rtol=1e-6)


def test_eq47_in_atan2_form_is_defined_at_the_paper_start():
    a, b = coupler(0.0, np.pi / 2)
    assert np.isfinite(a) and b == pytest.approx(0.24)
