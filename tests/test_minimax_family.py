"""Minimax tuning over a field family (``tune_minimax(family_xi_deg=...)``): more dipole fields,
of other inclinations, with goals of their own (spectral radius, steady |angle|), where the
cross-track corrections act (``sigma = cot xi - cot xi0``). The family's internal model against
the package's periodic loop and steady state in those fields, its gradient, what it returns."""

from dataclasses import replace

import numpy as np
import pytest

import robustmag as rm
from robustmag.errors import InputError
from robustmag.model.field import DipoleField
from robustmag.model.loop import PeriodicLoop
from robustmag.simulation.linear import steady_state

pytest.importorskip("jax")
from robustmag.design.minimax import MinimaxProblem, _along_problem, _along_settings  # noqa: E402
from robustmag.design.minimax import _joint_value_and_grad  # noqa: E402

DIPOLE = dict(angle_limit_deg=5.0, dipole_limit_Am2=0.003, nominal_limit_deg=2.0, rho_limit=0.5)
GOALS = dict(epochs=[0.0, 4000.0], orbits=2.0, settle_orbits=1.0, angle_limit_deg=5.0,
             early_limit_deg=10.0, dipole_limit_Am2=0.003, steps_per_orbit=240)


@pytest.fixture(scope="module")
def cubesat():
    return rm.load_mission("cubesat")


@pytest.fixture(scope="module")
def start(cubesat):
    return rm.design_periodic_lqr(cubesat, phases=24, gain_input="torque", schedule="field")


@pytest.fixture(scope="module")
def inertias(cubesat):
    box = cubesat.spacecraft.inertia_box
    return np.concatenate([cubesat.spacecraft.inertia_kgm2[None], box.vertices()[[0, -1]]])


@pytest.fixture(scope="module")
def corrected(cubesat, start):
    """The start design with random cross-track corrections (30 % of the gains)."""
    L = 0.3 * start.K * np.random.default_rng(1).standard_normal(start.K.shape)
    return replace(start, cross_track_gains=L, cross_track_xi_deg=cubesat.orbit.xi_deg)


def _family(cubesat):
    return [cubesat.orbit.xi_deg - 8.0, cubesat.orbit.xi_deg + 9.0]


def _problem(cubesat, design, inertias, steps=960, **kw):
    return MinimaxProblem(cubesat, design, inertias=inertias,
                          field_xi_deg=[cubesat.orbit.xi_deg], steps_per_orbit=steps,
                          transient_orbits=1, family_xi_deg=_family(cubesat),
                          family_rho_limit=0.8, family_angle_limit_deg=3.0, **DIPOLE, **kw)


def test_family_fields_match_the_package_loop_and_steady_state(cubesat, corrected, start,
                                                               inertias):
    """Taylor steps (960 per orbit) against the package's Floquet multipliers and exact
    steady state (2400 steps) in the same dipole fields, the corrections applied by the loop
    (measured: rho to 1e-3 relative, amplitudes to 2e-3)."""
    prob = _problem(cubesat, corrected, inertias, cross_track_xi_deg=cubesat.orbit.xi_deg)
    fam = prob.metrics(corrected.K, corrected.cross_track_gains)["family"]
    f0 = DipoleField.from_mission(cubesat)
    for xi, rho, amp, sig in zip(fam["xi_deg"], fam["worst_rho"], fam["worst_amplitude_deg"],
                                 fam["sigma"]):
        assert sig == pytest.approx(1 / np.tan(np.radians(xi))
                                    - 1 / np.tan(np.radians(cubesat.orbit.xi_deg)), rel=1e-12)
        fld = DipoleField(f0.rate_rad_s, f0.strength_T, xi, f0.eta_deg)
        lp = PeriodicLoop(cubesat, corrected, inertias=inertias, field=fld)
        assert rho == pytest.approx(float(np.max(lp.spectral_radius())), rel=3e-3)
        plain = PeriodicLoop(cubesat, start, inertias=inertias, field=fld)
        assert abs(rho - float(np.max(plain.spectral_radius()))) > 0.05 * rho
        m = replace(cubesat, orbit=replace(cubesat.orbit, xi_deg=xi))
        ss = steady_state(m, corrected, inertia=inertias, steps_per_orbit=2400)
        np.testing.assert_allclose(amp, np.max(ss.amplitude_deg, axis=0), rtol=5e-3)


def test_family_with_two_sided_corrections_reads_each_side(cubesat, corrected, inertias):
    """Corrections of their own where sigma < 0 (the family field 9 deg above the reference):
    the family's radii against the loop's Floquet multipliers (3e-3) on both sides; the field
    below the reference (sigma > 0) is the one-sided design's."""
    Ln = 0.3 * corrected.K * np.random.default_rng(2).standard_normal(corrected.K.shape)
    d = replace(corrected, cross_track_gains_negative=Ln)
    xi0 = cubesat.orbit.xi_deg
    prob = _problem(cubesat, d, inertias, cross_track_xi_deg=xi0, cross_track_sides=2)
    assert prob.npar == 3 * prob.ng
    fam = prob.metrics(d.K, d.cross_track_gains, Ln)["family"]
    one = _problem(cubesat, corrected, inertias, cross_track_xi_deg=xi0).metrics(
        corrected.K, corrected.cross_track_gains)["family"]
    f0 = DipoleField.from_mission(cubesat)
    for i, (xi, rho, sig) in enumerate(zip(fam["xi_deg"], fam["worst_rho"], fam["sigma"])):
        lp = PeriodicLoop(cubesat, d, inertias=inertias,
                          field=DipoleField(f0.rate_rad_s, f0.strength_T, xi, f0.eta_deg))
        assert rho == pytest.approx(float(np.max(lp.spectral_radius())), rel=3e-3)
        if sig > 0:
            assert rho == pytest.approx(one["worst_rho"][i], rel=1e-12)
        else:
            assert abs(rho - one["worst_rho"][i]) > 0.02 * rho
    assert min(fam["sigma"]) < 0 < max(fam["sigma"])


def test_family_of_a_switched_gain_reads_the_mirrored_offset(cubesat, corrected, inertias):
    """With the half-orbit mirror switch at 90 deg the family fields below 90 deg act through
    the shifted gains and the mirrored offset ``|cot xi0| - |cot xi|`` (the package loop's):
    radii against the loop's Floquet multipliers as above (3e-3)."""
    d = replace(corrected, mirror_xi_deg=90.0)
    xi0 = cubesat.orbit.xi_deg
    prob = MinimaxProblem(cubesat, d, inertias=inertias, field_xi_deg=[xi0], steps_per_orbit=960,
                          transient_orbits=1, family_xi_deg=[88.0, 180.0 - xi0 + 4.0],
                          family_rho_limit=0.8, cross_track_xi_deg=xi0, **DIPOLE)
    fam = prob.metrics(d.K, d.cross_track_gains)["family"]
    f0 = DipoleField.from_mission(cubesat)
    for xi, rho, sig in zip(fam["xi_deg"], fam["worst_rho"], fam["sigma"]):
        c = 1 / np.tan(np.radians([xi0, xi]))
        assert sig == pytest.approx(abs(c[0]) - abs(c[1]), abs=1e-14)
        lp = PeriodicLoop(cubesat, d, inertias=inertias,
                          field=DipoleField(f0.rate_rad_s, f0.strength_T, xi, f0.eta_deg))
        assert lp.mirrored(0.0)
        assert rho == pytest.approx(float(np.max(lp.spectral_radius())), rel=3e-3)


def test_family_leaves_the_main_fields_goals_alone(cubesat, start, inertias):
    """The main field's worst cases are those of the problem without the family, bit for bit;
    the family's own worst ratio counts in ``worst_ratio``."""
    base = MinimaxProblem(cubesat, start, inertias=inertias,
                          field_xi_deg=[cubesat.orbit.xi_deg], steps_per_orbit=480,
                          transient_orbits=1, **DIPOLE).metrics(start.K)
    with_fam = _problem(cubesat, start, inertias, steps=480).metrics(start.K)
    for k in ("worst_amplitude_deg", "nominal_amplitude_deg", "peak_dipole_Am2", "worst_rho"):
        assert with_fam[k] == base[k]
    fam = with_fam["family"]
    ratio = max(max(fam["worst_rho"]) / 0.8, np.max(fam["worst_amplitude_deg"]) / 3.0)
    assert with_fam["worst_ratio"] == pytest.approx(max(base["worst_ratio"], ratio), rel=1e-12)


def test_family_joint_gradient_matches_central_differences(cubesat, corrected, inertias,
                                                           directional_derivatives):
    prob = MinimaxProblem(cubesat, corrected, inertias=inertias[:2],
                          field_xi_deg=[cubesat.orbit.xi_deg], steps_per_orbit=120,
                          transient_orbits=1, family_xi_deg=_family(cubesat),
                          family_rho_limit=0.8, family_angle_limit_deg=3.0,
                          cross_track_xi_deg=cubesat.orbit.xi_deg, **DIPOLE)
    al = _along_settings(cubesat, corrected, inertias[:2], "igrf", dict(GOALS,
                                                                      steps_per_orbit=120))
    al["cross_track"] = True
    fp = _along_problem(cubesat, corrected, inertias[:2], al)
    assert prob.npar == fp.npar
    f = _joint_value_and_grad(prob, fp, 8.0, prob.npar)
    P, gv, fd = directional_derivatives(f, prob.npar, 5)
    assert gv == pytest.approx(fd, rel=1e-5, abs=1e-9)
    # the corrections change the dipole problem's objective (they act in the family)
    g = np.asarray(f(P)[1])
    assert np.any(g[prob.ng:] != 0)
    only_main = _joint_value_and_grad(
        MinimaxProblem(cubesat, corrected, inertias=inertias[:2],
                       field_xi_deg=[cubesat.orbit.xi_deg], steps_per_orbit=120,
                       transient_orbits=1, **DIPOLE), fp, 8.0)
    assert float(f(P)[0]) != float(only_main(P)[0])


def test_tuning_over_the_family_lowers_its_ratio_and_records_it(cubesat, start, inertias):
    kw = dict(inertias=inertias, transient_orbits=0, steps_per_orbit=240, stages=((8, 10),),
              along="igrf", along_goals=dict(GOALS, steps_per_orbit=480), progress=False,
              cross_track=True, family_xi_deg=_family(cubesat),
              family_goals=dict(rho_limit=0.001, angle_limit_deg=None), **DIPOLE)
    d = rm.tune_minimax(cubesat, start, **kw)
    before, after = d.info["before"]["family"], d.info["after"]["family"]
    assert max(after["worst_rho"]) < max(before["worst_rho"])
    assert d.parameters["family_xi_deg"] == _family(cubesat)
    assert d.parameters["family_rho_limit"] == 0.001
    assert "family_rho" in d.info["discretisation_change"]
    # the recorded family radii are the corrected design's, by the package's loop
    f0 = DipoleField.from_mission(cubesat)
    for xi, rho in zip(after["xi_deg"], after["worst_rho"]):
        lp = PeriodicLoop(cubesat, d, inertias=inertias,
                          field=DipoleField(f0.rate_rad_s, f0.strength_T, xi, f0.eta_deg))
        assert rho == pytest.approx(float(np.max(lp.spectral_radius())), rel=2e-2)
    assert np.any(d.cross_track_gains != 0)


@pytest.mark.parametrize("kw, match", [
    (dict(family_goals=dict(rho_limit=0.5)), "family_goals: given without family_xi_deg"),
    (dict(family_xi_deg=[0.5]), "family_xi_deg: expected inclinations"),
    (dict(family_xi_deg="x"), "family_xi_deg: expected inclinations"),
    (dict(family_xi_deg=[80.0], family_goals=dict(rho=0.5)), "family_goals: expected a dict"),
    (dict(family_xi_deg=[80.0], family_goals=dict(rho_limit=None)), "at least one goal"),
    (dict(family_xi_deg=[80.0], family_goals=dict(rho_limit=-1.0)), "rho_limit"),
])
def test_family_input_errors(cubesat, start, kw, match):
    with pytest.raises(InputError, match=match):
        rm.tune_minimax(cubesat, start, progress=False, **kw)


def test_family_needs_a_field_phase_schedule(cubesat, start):
    with pytest.raises(InputError, match="field-phase schedule"):
        rm.tune_minimax(cubesat, replace(start, schedule="orbit"), family_xi_deg=[80.0],
                        progress=False)
