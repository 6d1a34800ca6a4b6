"""Long sweeps (run explicitly: python -m pytest -m slow)."""

import numpy as np
import pytest

import robustmag as rm

pytestmark = pytest.mark.slow


@pytest.mark.parametrize("variant", ["seed", "corrected"])
@pytest.mark.parametrize("q1", [1.0, 7.0, 13.0])
def test_full_certificates_of_the_seed_designs(goce, variant, q1):
    d = rm.design_lqr(goce, q=(q1, 1, 1), gamma_bar=variant)
    c = rm.certify(goce, d, samples=500, seed=0)
    assert c.nominal_rho < 0.3
    expected = "unstable" if (variant, q1) == ("corrected", 1.0) else "stable"
    assert c.verdict == expected
    assert c.worst_error < 1e-5


def test_sampled_data_certificate_at_the_mission_sample_time(goce):
    # Ts = 1 s (N = 5370 samples per orbit): the lifted loop is within 1e-3 of the continuous one
    d = rm.design_lqr(goce, q=(13, 1, 1), gamma_bar="corrected")
    cs = rm.certify(goce, d, samples=0, search=False, sample_time_s=1.0)
    cc = rm.certify(goce, d, samples=0, search=False)
    assert cs.verdict == cc.verdict == "stable"
    assert abs(cs.worst_rho - cc.worst_rho) < 1e-3
    assert np.allclose(cs.groups["vertices"]["rho"], cc.groups["vertices"]["rho"], atol=1e-3)
