"""Certified tuning on the true loop (issue 4, item 3) and the recorded best GOCE design.

The recorded design is ``rm.design_lmi(rm.load_mission("goce"))``: the periodic LMI gain times the
``gain_factors`` that ``search_design`` / ``tune_gain`` found. Its goal (issue 4): worst-case
rho <= 0.9 over the whole inertia box, nominal steady roll <= 0.5 deg and yaw <= 0.25 deg under
the 2 A m^2 residual dipole, peak dipole <= 400 A m^2.
"""

import dataclasses
import math

import numpy as np
import pytest

import robustmag as rm
from robustmag.certify.satellite import continuous_multipliers
from robustmag.design.lmi import design_lmi, search_design
from robustmag.design.tuning import apply_factors, evaluate_gain, gain_mask, tune_gain
from robustmag.errors import InfeasibleDesign, InputError
from robustmag.simulation.linear import simulate_linear, steady_state


@pytest.fixture(scope="module")
def best(goce):
    return design_lmi(goce)                       # LMI solve + recorded factors, ~4 s


@pytest.fixture(scope="module")
def lqr13(goce):
    return rm.design_lqr(goce, q=(13, 1, 1), gamma_bar="corrected")


# ------------------------------------------------------------------ the recorded design

def test_recorded_design_is_the_tuned_lmi_gain(goce, best):
    assert best.kind == "lmi" and "gain_factors" in best.parameters
    F = np.asarray(best.parameters["gain_factors"])
    K_lmi = np.asarray(best.info["lmi_gain"])
    assert np.allclose(best.K, K_lmi * F, rtol=1e-14)
    assert best.info["gain_factors_source"] == "mission controller.lmi"
    assert best.info["proven"].startswith("for the LMI gain")
    # factors only on the structurally non-zero entries; the rest are exactly 1
    mask = gain_mask(goce, best)
    assert np.all(F[~mask] == 1.0) and np.any(F[mask] != 1.0)
    # reproducible from its parameters, and the untuned LMI gain on request
    again = design_lmi(goce, **best.parameters)
    assert np.allclose(again.K, best.K, rtol=1e-7, atol=1e-12)
    plain = design_lmi(goce, gain_factors="none")
    assert np.allclose(plain.K, K_lmi, rtol=1e-7, atol=1e-12) and "gain_factors" not in plain.parameters


def test_recorded_factors_are_not_applied_to_another_lmi_design(goce):
    other = design_lmi(goce, control_weight=3.0)
    assert "gain_factors" not in other.parameters and "lmi_gain" not in other.info


def test_recorded_design_meets_the_goal_on_the_true_loop(goce, best):
    # robust: continuous-loop certificate (nominal, centre, 32 vertices, 100 samples, search)
    cert = rm.certify(goce, best, samples=100, seed=1)
    assert cert.verdict == "stable" and cert.meets(0.9), cert.to_dict()
    assert cert.worst_rho <= 0.9 and cert.worst_error < 1e-4
    # performance at the nominal inertia: exact periodic steady state under the residual dipole,
    # and the transient from the mission's x0 (10 orbits) for the peak dipole
    ss = steady_state(goce, best, steps_per_orbit=2000)
    roll, _, yaw = ss.amplitude_deg
    assert roll <= 0.5 and yaw <= 0.25
    sim = simulate_linear(goce, best, orbits=10, residual_dipole_Am2=goce.spacecraft.residual_dipole_Am2)
    assert not sim.diverged and np.max(sim.peak_dipole_Am2) <= 400.0


def test_tuning_objective_agrees_with_the_certificate(goce, best):
    # the search's fixed-resolution radius (Magnus-6, 128 steps) against the adaptive refinement
    # of continuous_multipliers at the same inertias: within 1e-3 (measured 2e-5)
    e = evaluate_gain(goce, best)
    J = np.concatenate([goce.spacecraft.inertia_kgm2[None], goce.spacecraft.inertia_box.vertices()])
    r = continuous_multipliers(goce, best, J)
    assert abs(e.rho - float(np.max(r.spectral_radius))) < 1e-3
    assert e.penalty == 0.0 and e.score == pytest.approx(e.roll_deg / 0.5 + e.yaw_deg / 0.25)


# ------------------------------------------------------------------ the tuner

def test_gain_mask_keeps_the_decoupled_structure(goce, lqr13):
    # diagonal design inertia: pitch is decoupled from roll / yaw in the LQR gain
    mask = gain_mask(goce, lqr13)
    expected = np.zeros((3, 6), bool)
    expected[np.ix_([0, 2], [0, 2, 3, 5])] = True
    expected[1, [1, 4]] = True
    assert np.array_equal(mask, expected)
    # products of inertia couple every axis: every non-zero entry is tuned
    coupled = dataclasses.replace(lqr13, inertia_kgm2=goce.spacecraft.inertia_box.center_kgm2)
    assert gain_mask(goce, coupled).sum() == np.count_nonzero(lqr13.K)


def test_penalties_flag_violated_constraints(goce, lqr13):
    kw = {"goal_constraint": False}
    base = evaluate_gain(goce, lqr13, target_rho=0.99, **kw)
    assert base.penalty == 0.0 and 0 < base.rho < 0.99
    strict = evaluate_gain(goce, lqr13, target_rho=0.5, **kw)
    assert strict.penalty == pytest.approx(1e3 * (strict.rho - 0.5))
    assert 0 <= base.settling_excess < 1            # the LQR settles in ~1.6 orbits (< 3)
    slow = evaluate_gain(goce, lqr13, target_rho=0.99, settling_max_orbits=0.5, **kw)
    assert slow.settling_excess > 1
    assert slow.penalty == pytest.approx(10.0 * (slow.settling_excess - 1))
    off = evaluate_gain(goce, lqr13, target_rho=0.99, settling_max_orbits=None, **kw)
    assert off.settling_excess == 0.0 and off.score == pytest.approx(base.score, rel=1e-12)
    # the goal as a constraint: roll 2.3 deg against 0.5, yaw 0.68 against 0.25
    goal = evaluate_gain(goce, lqr13, target_rho=0.99)
    assert goal.penalty == pytest.approx(10.0 * (goal.roll_deg / 0.5 - 1 + goal.yaw_deg / 0.25 - 1))
    hot = dataclasses.replace(lqr13, K=lqr13.K * 50)
    e = evaluate_gain(goce, hot, target_rho=0.99, **kw)
    assert e.bandwidth_rad_s > base.bandwidth_rad_s and e.peak_dipole_Am2 > base.peak_dipole_Am2
    assert e.penalty > 0


def test_short_tuning_improves_and_records_itself(goce, lqr13):
    t = tune_gain(goce, lqr13, target_rho=0.99, max_evaluations=40)
    tr = t.info["tuning"]
    assert tr["evaluations"] == 40 and tr["budget"] == 40
    assert tr["final"]["objective"] <= tr["start"]["objective"]
    F = np.asarray(t.parameters["gain_factors"])
    assert np.allclose(t.K, lqr13.K * F, rtol=1e-14)
    assert t.q.tolist() == lqr13.q.tolist()
    # the recorded final evaluation is the one of the returned gain
    again = evaluate_gain(goce, t, target_rho=0.99)
    assert again.objective == pytest.approx(tr["final"]["objective"], rel=1e-12)
    # tuning on resumes from the tuned design's reference gain
    t2 = tune_gain(goce, t, target_rho=0.99, max_evaluations=5)
    assert t2.info["tuning"]["start"]["objective"] == pytest.approx(tr["final"]["objective"], rel=1e-12)


@pytest.mark.parametrize("kw,field", [
    ({"target_rho": 1.0}, "target_rho"),
    ({"target_rho": -0.1}, "target_rho"),
    ({"goal_deg": (0.5,)}, "goal_deg"),
    ({"max_evaluations": 0}, "max_evaluations"),
    ({"dipole_limit_Am2": 0.0}, "dipole_limit_Am2"),
    ({"bandwidth_max_rad_s": math.nan}, "bandwidth_max_rad_s"),
    ({"residual_dipole_Am2": (1.0, 2.0)}, "residual_dipole_Am2"),
    ({"floquet_steps": 2}, "floquet_steps"),
    ({"steps_per_orbit": 501}, "steps_per_orbit"),
    ({"settling_max_orbits": 0.0}, "settling_max_orbits"),
    ({"simplex_step": 0.0}, "simplex_step"),
    ({"restarts": -1}, "restarts"),
    ({"start_factors": -np.ones((3, 6))}, "gain_factors"),
])
def test_tuning_rejects_bad_input(goce, lqr13, kw, field):
    with pytest.raises(InputError) as err:
        tune_gain(goce, lqr13, **kw)
    assert err.value.field == field


def test_bad_gain_factors_raise(goce):
    with pytest.raises(InputError, match="gain_factors"):
        apply_factors(np.ones((3, 6)), np.ones((2, 6)))
    with pytest.raises(InputError, match="gain_factors"):
        design_lmi(goce, gain_factors="all")
    with pytest.raises(InputError, match="design"):
        tune_gain(goce, np.ones((3, 6)))


def test_search_runs_the_tuning_stage(goce):
    # one cheap averaged LMI design, a 30-evaluation tuning, no full certificate needed
    grid = [{"loop": "averaged", "vertices": "nominal", "objective": "lq", "q": [13.0, 1.0, 1.0],
             "decay_rate_w0": 0.0, "max_natural_freq_w0": math.inf, "dipole_limit_Am2": math.inf}]
    try:
        d = search_design(goce, grid=grid, samples=0, refine_top=0, tune_evaluations=30,
                          sampled_check=False, require_margin=False)
    except InfeasibleDesign as exc:       # no design stable at every vertex and nominal-stable
        table = exc.table
    else:
        table = d.info["search"]
    origins = [r["origin"] for r in table]
    assert origins[0] == "grid[0]" and "grid[0]+tuned" in origins
    row = table[origins.index("grid[0]+tuned")]
    assert row["params"]["gain_factors"] and row["tuning"]["evaluations"] == 30
    assert row["tuning"]["final"]["objective"] <= row["tuning"]["start"]["objective"]
