"""Long sweeps (run explicitly: python -m pytest -m slow)."""

import numpy as np
import pytest

import robustmag as rm
from robustmag.simulation.linear import steady_state

pytestmark = pytest.mark.slow


@pytest.mark.parametrize("variant", ["thesis", "corrected"])
@pytest.mark.parametrize("q1", [1.0, 7.0, 13.0])
def test_full_certificates_of_the_thesis_designs(goce, variant, q1):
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


def test_recorded_best_design_full_certificates(goce):
    # the goal of the LMI design (worst rho <= 0.9 over the box) on the recorded design: the full
    # continuous certificate (500 samples, search) and the sampled-data loop at the mission's 1 s
    # sample time (nominal + 32 vertices)
    d = rm.load_design("goce-tuned")
    c = rm.certify(goce, d, samples=500, seed=0)
    assert c.verdict == "stable" and c.meets(0.9)
    cs = rm.certify(goce, d, samples=0, search=False, sample_time_s=goce.controller.sample_time_s)
    assert cs.verdict == "stable" and cs.meets(0.9)
    # the 1 s sampled loop is within 1e-3 of the continuous one at the vertices
    assert abs(cs.worst_rho - float(np.max(np.asarray(c.groups["vertices"]["rho"])))) < 1e-3


def test_search_design_finds_the_recorded_design(goce):
    # the default grid (12 periodic LMI designs, tuning of the best, certificates) ranked by the
    # nominal amplitudes, as when the recorded design was found: the result is certified and
    # reproduces the recorded design (the Nelder-Mead path is deterministic on one machine;
    # elsewhere rounding may move it, so the check is on the outcome)
    d = rm.search_design(goce, score="nominal")
    assert d.info["certified"] is True
    assert d.info["certificate"]["worst_rho"] <= 0.9
    assert d.info["sampled_certificate"]["worst_rho"] <= 0.9
    row = next(r for r in d.info["search"] if r["status"] == "certified")
    rec = rm.load_design("goce-tuned")
    ss = steady_state(goce, rec)
    score_rec = ss.amplitude_deg[0] / 0.5 + ss.amplitude_deg[2] / 0.25
    assert row["origin"].endswith("+tuned")
    assert row["tuning"]["final"]["score"] <= 1.05 * score_rec
