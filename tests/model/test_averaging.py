"""Gamma_bar: corrected closed form vs quadrature, and the seed's erratum (SPEC section 4)."""

import numpy as np
import pytest

import robustmag as rm
from robustmag.model.averaging import gamma_bar_quadrature


def test_closed_form_matches_quadrature_random(rng):
    # 40 random weight triples (log-uniform over 4 decades) and inclinations: the closed form and
    # adaptive quadrature (epsabs 1e-13) must agree to 1e-9.
    for _ in range(40):
        q = 10 ** rng.uniform(-2, 2, size=3)
        xi = rng.uniform(1.0, 179.0)
        cf = rm.gamma_bar(q, xi, "corrected")
        qu = gamma_bar_quadrature(q, xi)
        assert np.max(np.abs(cf - qu)) < 1e-9, (q, xi)


def test_quadrature_off_diagonal_vanishes_and_eta_irrelevant(rng):
    q, xi = (13.0, 1.0, 1.0), 96.0
    G = gamma_bar_quadrature(q, xi)
    assert np.max(np.abs(G - np.diag(np.diag(G)))) < 1e-10
    assert np.allclose(gamma_bar_quadrature(q, xi, eta_deg=37.0), G, atol=1e-10)


def test_beta_zero_limit_is_continuous():
    # beta = (4/q3 - 1/q1) s^2 = 0 at q3 = 4 q1: the closed form takes the limit
    at = rm.gamma_bar((1.0, 1.0, 4.0), 96.0)
    near = rm.gamma_bar((1.0, 1.0, 4.0 * (1 + 1e-7)), 96.0)
    assert np.allclose(at, near, atol=1e-7)
    assert np.allclose(at, gamma_bar_quadrature((1.0, 1.0, 4.0), 96.0), atol=1e-9)


def test_spec_literature_value():
    # SPEC section 4 quotes diag = (0.669, 0.995, 0.336) for q = (1,1,1), xi = 96 deg (3 digits)
    assert np.allclose(np.diag(rm.gamma_bar((1, 1, 1), 96.0)), [0.669, 0.995, 0.336], atol=5e-4)


def test_seed_variant_reproduces_its_formula_and_is_wrong():
    seed = rm.gamma_bar((1, 1, 1), 96.0, variant="seed")
    assert np.allclose(np.diag(seed), [4 / 3, 1.0, -1 / 3])
    # symptoms named in SPEC: a projection's average must have its diagonal in [0, 1] and sum 2,
    # the seed's leaves [0, 1] and ignores the inclination
    assert np.diag(seed).max() > 1 and np.diag(seed).min() < 0
    assert np.allclose(rm.gamma_bar((1, 1, 1), 30.0, "seed"), seed)
    corr = rm.gamma_bar((1, 1, 1), 96.0)
    assert np.all((np.diag(corr) >= 0) & (np.diag(corr) <= 1))
    assert np.trace(corr) == pytest.approx(2.0, abs=1e-12)
    assert not np.allclose(rm.gamma_bar((1, 1, 1), 30.0), corr)


def test_trace_two_over_random_inputs(rng):
    for _ in range(20):
        q = 10 ** rng.uniform(-2, 2, size=3)
        assert np.trace(rm.gamma_bar(q, rng.uniform(1, 179))) == pytest.approx(2.0, abs=1e-12)


@pytest.mark.parametrize("variant", ["exact", "", None, "Seed"])
def test_unknown_variant_rejected(variant):
    with pytest.raises(ValueError, match="variant"):
        rm.gamma_bar((1, 1, 1), 96.0, variant=variant)


def test_seed_singular_point_rejected():
    with pytest.raises(ValueError, match="q3 = 4 q1"):
        rm.gamma_bar((1, 1, 4), 96.0, variant="seed")
