"""Minimax tuning of a field-phase periodic gain for the dipole's goals *and* the responses along a
real field (``tune_minimax(along=...)``): the real-field model of a periodic gain against the
package's linear simulation, the joint gradient against finite differences, what it returns."""

from dataclasses import replace

import numpy as np
import pytest

import robustmag as rm
from robustmag.errors import InputError
from robustmag.model.field import field_for
from robustmag.simulation.linear import simulate_linear, steady_state

pytest.importorskip("jax")
from robustmag.design.minimax import MinimaxProblem, _along_problem, _along_settings  # noqa: E402
from robustmag.design.minimax import _joint_value_and_grad  # noqa: E402

GOALS = dict(epochs=[0.0, 4000.0], orbits=3.0, settle_orbits=1.0, angle_limit_deg=5.0,
             early_limit_deg=10.0, dipole_limit_Am2=0.003, steps_per_orbit=960)
DIPOLE = dict(angle_limit_deg=5.0, dipole_limit_Am2=0.003, nominal_limit_deg=2.0, rho_limit=0.5)


@pytest.fixture(scope="module")
def cubesat():
    return rm.load_mission("cubesat")


@pytest.fixture(scope="module")
def start(cubesat):
    """Periodic LQR, torque input, 24 phases chosen by the measured field's phase."""
    return rm.design_periodic_lqr(cubesat, phases=24, gain_input="torque", schedule="field")


@pytest.fixture(scope="module")
def inertias(cubesat):
    box = cubesat.spacecraft.inertia_box
    return np.concatenate([cubesat.spacecraft.inertia_kgm2[None], box.vertices()[[0, -1]]])


def _simulated(mission, design, inertias, epochs, orbits=3, settle=1):
    """Worst |angle| after `settle` orbits and the peak dipole along IGRF-14 by simulate_linear
    (RK4, 2400 steps per orbit; the field-phase gain chosen from the field at each step)."""
    late, dip = [], []
    real = rm.load_mission(mission.name, field="igrf")
    for e in epochs:
        s = simulate_linear(real, design, orbits=orbits, inertia=inertias, t0_s=e,
                            steps_per_orbit=2400, output_per_orbit=480)
        late.append(s.orbit_amplitude_deg[:, settle:].max(1))
        dip.append(s.peak_dipole_Am2.max(-1))
    return np.max(late, 0), np.max(dip, 0)


def test_periodic_gain_along_igrf_matches_the_package_linear_simulation(cubesat, start,
                                                                       inertias):
    """The field-phase gain switches where the measured phase crosses a boundary, between the
    internal model's steps (first order in the step): 960 steps per orbit against RK4's 2400."""
    al = _along_settings(cubesat, start, inertias, "igrf", GOALS)
    mt = _along_problem(cubesat, start, inertias, al).metrics(start.K)
    late, dip = _simulated(cubesat, start, inertias, GOALS["epochs"])
    np.testing.assert_allclose(mt["worst_amplitude_deg"], late.max(0), rtol=2e-2)
    np.testing.assert_allclose(mt["nominal_amplitude_deg"], late[0], rtol=2e-2)
    assert mt["peak_dipole_Am2"] == pytest.approx(dip.max(), rel=3e-2)


def _small_joint_problems(cubesat, start, inertias, cross_track=False):
    """The dipole problem and the along-IGRF-14 one at two inertias, 120 steps per orbit."""
    prob = MinimaxProblem(cubesat, start, inertias=inertias[:2],
                          field_xi_deg=[cubesat.orbit.xi_deg], steps_per_orbit=120,
                          transient_orbits=0, **DIPOLE)
    al = _along_settings(cubesat, start, inertias[:2], "igrf", dict(GOALS, orbits=2.0,
                                                                      steps_per_orbit=120))
    al["cross_track"] = cross_track
    return prob, _along_problem(cubesat, start, inertias[:2], al)


def test_joint_gradient_matches_central_differences(cubesat, start, inertias,
                                                    directional_derivatives):
    prob, fp = _small_joint_problems(cubesat, start, inertias)
    f = _joint_value_and_grad(prob, fp, 8.0)
    P, gv, fd = directional_derivatives(f, prob.N * 3 * prob.nx, 3)
    assert gv == pytest.approx(fd, rel=1e-5, abs=1e-9)
    # the joint objective bounds the log of the worst ratio of both models
    r = max(prob.metrics(prob.gain(P))["worst_ratio"], fp.metrics(prob.gain(P))["worst_ratio"])
    assert np.log(r) <= float(f(P)[0]) + 1e-9


def test_tuning_along_igrf_lowers_both_worst_ratios_and_the_package_agrees(cubesat, start,
                                                                           inertias):
    # the real field's responses at the nominal inertia and the last vertex (a subset)
    d = rm.tune_minimax(cubesat, start, inertias=inertias, transient_orbits=0,
                        steps_per_orbit=240, stages=((8, 12),), along="igrf",
                        along_goals=dict(GOALS, steps_per_orbit=480, inertias=[2],
                                         orbit_map_limit=5.0, map_days=0.2),
                        progress=False, **DIPOLE)
    al = d.info["along"]
    # the goal on the one-orbit maps along the field: its internal JSR bounds are recorded
    n_maps = int(0.2 * 86400.0 // cubesat.orbit.period_s)
    assert al["internal_jsr"]["orbits"] == n_maps >= 1 and len(al["internal_jsr"]["stages"]) == 1
    assert len(al["after"]["orbit_map_norm_per_inertia"]) == 2
    assert al["internal_jsr"]["after"]["worst_upper"] <= max(
        al["after"]["orbit_map_norm_per_inertia"]) * (1 + 2e-3)   # bisection tolerance 1e-3
    joint = [max(d.info[k]["worst_ratio"], al[k]["worst_ratio"]) for k in ("before", "after")]
    assert joint[1] < 0.9 * joint[0]
    assert d.schedule == "field" and d.K.shape == start.K.shape
    assert d.parameters["along"]["field"] == "igrf" and d.parameters["along"]["inertias"] == [0, 2]
    assert d.parameters["along"]["epochs_s"] == GOALS["epochs"]
    assert len(al["after"]["ratio_per_inertia"]) == 2
    # the recorded worst cases are those of the returned gain, by the package's routes (along
    # IGRF-14 at all three inertias, and the dipole's steady state)
    late, _ = _simulated(cubesat, d, inertias, GOALS["epochs"])
    np.testing.assert_allclose(al["after_all_inertias"]["worst_amplitude_deg"], late.max(0),
                               rtol=3e-2)
    ss = steady_state(cubesat, d, inertia=inertias, steps_per_orbit=2400)
    np.testing.assert_allclose(d.info["after"]["worst_amplitude_deg"],
                               np.max(ss.amplitude_deg, axis=0), rtol=2e-2)
    assert al["discretisation_change"]["amplitude_deg"] < 0.05 * late.max()
    assert np.array_equal(rm.Design.from_dict(d.to_dict()).K, d.K)


def test_along_takes_a_field_object(cubesat, start, inertias):
    fld = field_for(rm.load_mission("cubesat", field="igrf"))
    al = _along_settings(cubesat, start, inertias, fld, None)
    assert al["field_object"] is fld and al["field"] == "igrf"
    assert al["inertias"] == [0, 1, 2] and al["orbit_map_limit"] is None


@pytest.mark.parametrize("kw, match", [
    ({"along": "dipole"}, "real field model"),
    ({"along": 3.0}, "field model name or a field object"),
    ({"along": "igrf", "along_goals": {"orbit": 3}}, "along_goals"),
    ({"along": "igrf", "along_goals": {"orbits": 2, "settle_orbits": 2}}, "settle_orbits"),
    ({"along": "igrf", "along_goals": {"settle_orbits": "three"}}, "settle_orbits"),
    ({"along": "igrf", "along_goals": {"orbit_map_limit": 0.8, "map_days": 0.01}}, "map_days"),
    ({"along": "igrf", "along_goals": {"inertias": [5]}}, "inertias"),
    ({"along": "igrf", "along_goals": {"angle_limit_deg": -1}}, "angle_limit_deg"),
    ({"along": "igrf", "along_goals": {"epochs": [-1.0]}}, "epochs"),
])
def test_bad_along_input_is_refused(cubesat, start, inertias, kw, match):
    with pytest.raises(InputError, match=match):
        rm.tune_minimax(cubesat, start, inertias=inertias, progress=False, **kw)


def test_an_orbit_phase_gain_is_refused_along_a_real_field(cubesat, start):
    with pytest.raises(InputError, match="field-phase schedule"):
        rm.tune_minimax(cubesat, replace(start, schedule="orbit"), along="igrf", progress=False)


def test_cross_track_model_matches_the_package_linear_simulation(cubesat, start, inertias):
    """With corrections L_k = 0.5 K_k the internal model along IGRF-14 (gain K_k + sigma L_k,
    sigma at each step's midpoint) against simulate_linear of the corrected design."""
    d = replace(start, cross_track_gains=0.5 * start.gains, cross_track_xi_deg=cubesat.orbit.xi_deg)
    al = _along_settings(cubesat, d, inertias, "igrf", GOALS)
    fp = _along_problem(cubesat, d, inertias, al)
    assert fp.cross_track and fp.npar == 2 * fp.npar_gain
    mt = fp.metrics(d.K, d.cross_track_gains)
    late, dip = _simulated(cubesat, d, inertias, GOALS["epochs"])
    np.testing.assert_allclose(mt["worst_amplitude_deg"], late.max(0), rtol=2e-2)
    assert mt["peak_dipole_Am2"] == pytest.approx(dip.max(), rel=3e-2)
    # the corrections act along the real field: without them the model differs
    plain = fp.metrics(d.K, np.zeros_like(d.K))
    assert abs(plain["worst_amplitude_deg"][0] - mt["worst_amplitude_deg"][0]) > 1e-3 * max(
        mt["worst_amplitude_deg"])


def test_mirror_switch_model_matches_the_package_linear_simulation(cubesat, start, inertias):
    """With the half-orbit mirror switch at 90 deg (on along the cubesat's IGRF-14 orbit for
    the first 0.75 h, so it switches off within the first epoch's run) the internal model reads
    the switched phases from the loop: against simulate_linear of the switched design, and
    different from the plain design's model."""
    d = replace(start, mirror_xi_deg=90.0)
    al = _along_settings(cubesat, d, inertias, "igrf", GOALS)
    mt = _along_problem(cubesat, d, inertias, al).metrics(d.K)
    late, dip = _simulated(cubesat, d, inertias, GOALS["epochs"])
    np.testing.assert_allclose(mt["worst_amplitude_deg"], late.max(0), rtol=2e-2)
    assert mt["peak_dipole_Am2"] == pytest.approx(dip.max(), rel=3e-2)
    plain = _along_problem(cubesat, start, inertias, al).metrics(start.K)
    assert abs(plain["peak_dipole_Am2"] - mt["peak_dipole_Am2"]) > 0.05 * mt["peak_dipole_Am2"]
    # the tuned design keeps the switch
    t = rm.tune_minimax(cubesat, d, inertias=inertias[:2], transient_orbits=0, steps_per_orbit=240,
                        stages=((8, 1),), along="igrf", progress=False,
                        along_goals=dict(GOALS, steps_per_orbit=240), **DIPOLE)
    assert t.mirror_xi_deg == 90.0 and "mirror" in t.label


def test_switched_corrections_along_igrf_match_the_package_linear_simulation(cubesat, start,
                                                                           inertias):
    """Cross-track corrections with the mirror switch (at 95 deg: on for 46 % of the runs'
    span): the along-field model reads the mirrored offset (``-r - cot xi0`` where on) and
    phases from the loop, against simulate_linear. Measured: amplitudes to 0.03 % (read with
    the plain offset the model is 5 % off); the peak dipole to 5 % (with corrections this large
    the command peaks sharply between the two routes' sample points, 6 % without the switch)."""
    L = 1.0 * start.K * np.random.default_rng(5).standard_normal(start.K.shape)
    d = replace(start, mirror_xi_deg=95.0, cross_track_gains=L,
                cross_track_xi_deg=cubesat.orbit.xi_deg)
    al = _along_settings(cubesat, d, inertias, "igrf", GOALS)
    mt = _along_problem(cubesat, d, inertias, al).metrics(d.K, d.cross_track_gains)
    late, dip = _simulated(cubesat, d, inertias, GOALS["epochs"])
    np.testing.assert_allclose(mt["worst_amplitude_deg"], late.max(0), rtol=1e-2)
    assert mt["peak_dipole_Am2"] == pytest.approx(dip.max(), rel=8e-2)


def test_two_sided_corrections_along_igrf_match_the_package_linear_simulation(cubesat, start,
                                                                              inertias):
    """Corrections of their own where the offset is negative (45 % of the runs' span): the
    along-field model composes ``K_k + sigma L_k`` or ``K_k + sigma Ln_k`` by the offset's sign,
    against simulate_linear of the design (as above, 1e-2 / 8e-2; measured 0.15 % / 6 %); read
    with Ln = L (one side) the model is 6 % off in yaw."""
    rng = np.random.default_rng(11)
    L, Ln = (3.0 * start.K * rng.standard_normal(start.K.shape) for _ in range(2))
    d = replace(start, cross_track_gains=L, cross_track_gains_negative=Ln,
                cross_track_xi_deg=cubesat.orbit.xi_deg)
    al = _along_settings(cubesat, d, inertias, "igrf", GOALS)
    fp = _along_problem(cubesat, d, inertias, al)
    assert fp.sides == 2 and fp.npar == 3 * fp.npar_gain
    mt = fp.metrics(d.K, L, Ln)
    late, dip = _simulated(cubesat, d, inertias, GOALS["epochs"])
    np.testing.assert_allclose(mt["worst_amplitude_deg"], late.max(0), rtol=1e-2)
    assert mt["peak_dipole_Am2"] == pytest.approx(dip.max(), rel=8e-2)
    one = fp.metrics(d.K, L, L)["worst_amplitude_deg"]
    assert np.max(np.abs(np.subtract(one, late.max(0))) / late.max(0)) > 3e-2


def test_two_sided_joint_gradient_matches_central_differences(cubesat, start, inertias,
                                                              directional_derivatives):
    prob, fp = _small_joint_problems(cubesat, start, inertias, cross_track="two-sided")
    n = prob.N * 3 * prob.nx
    assert fp.npar == 3 * n
    f = _joint_value_and_grad(prob, fp, 8.0, n)
    P, gv, fd = directional_derivatives(f, 3 * n, 3)
    assert gv == pytest.approx(fd, rel=1e-5, abs=1e-9)


def test_two_sided_tuning_continues_the_one_sided_design(cubesat, start, inertias):
    """From one-sided corrections the two-sided tuning starts at the same gain (Ln = L: the same
    ratios before), returns corrections of their own on each side, recorded along IGRF-14 as
    the package's simulation gives them; tuning the result again keeps both sides."""
    d1 = replace(start, cross_track_gains=0.5 * start.gains,
                 cross_track_xi_deg=cubesat.orbit.xi_deg)
    kw = dict(inertias=inertias, transient_orbits=0, steps_per_orbit=240, stages=((8, 6),),
              along="igrf", along_goals=dict(GOALS, steps_per_orbit=480), progress=False,
              **DIPOLE)
    one = rm.tune_minimax(cubesat, d1, **dict(kw, stages=((8, 0),)))
    d = rm.tune_minimax(cubesat, d1, cross_track="two-sided", **kw)
    al = d.info["along"]
    assert al["before"]["worst_ratio"] == pytest.approx(
        one.info["along"]["before"]["worst_ratio"], rel=1e-12)
    assert al["after"]["worst_ratio"] < al["before"]["worst_ratio"]
    assert d.parameters["along"]["cross_track"] == "two-sided"
    Ln = d.cross_track_gains_negative
    assert Ln.shape == d.K.shape and np.max(np.abs(Ln - d.cross_track_gains)) > 0
    late, _ = _simulated(cubesat, d, inertias, GOALS["epochs"])
    np.testing.assert_allclose(al["after"]["worst_amplitude_deg"], late.max(0), rtol=3e-2)
    d2 = rm.tune_minimax(cubesat, d, **dict(kw, stages=((8, 1),)))
    assert d2.cross_track_gains_negative is not None
    assert d2.info["along"]["before"]["worst_ratio"] == pytest.approx(al["after"]["worst_ratio"],
                                                                      rel=1e-9)
    with pytest.raises(InputError, match="cross_track: expected one of"):
        rm.tune_minimax(cubesat, d1, cross_track="both", **kw)


def test_cross_track_joint_gradient_matches_central_differences(cubesat, start, inertias,
                                                                directional_derivatives):
    prob, fp = _small_joint_problems(cubesat, start, inertias, cross_track=True)
    n = prob.N * 3 * prob.nx
    f = _joint_value_and_grad(prob, fp, 8.0, n)
    P, gv, fd = directional_derivatives(f, 2 * n, 3)
    assert gv == pytest.approx(fd, rel=1e-5, abs=1e-9)


def test_tuning_with_cross_track_corrections(cubesat, start, inertias):
    kw = dict(inertias=inertias, transient_orbits=0, steps_per_orbit=240, stages=((8, 12),),
              along="igrf", along_goals=dict(GOALS, steps_per_orbit=480), progress=False,
              **DIPOLE)
    d = rm.tune_minimax(cubesat, start, cross_track=True, **kw)
    assert d.cross_track_gains.shape == d.K.shape and np.any(d.cross_track_gains != 0)
    assert d.cross_track_xi_deg == cubesat.orbit.xi_deg
    assert d.parameters["along"]["cross_track"] is True and d.parameters["correction_scale"] == 1
    al = d.info["along"]
    assert al["after"]["worst_ratio"] < al["before"]["worst_ratio"]
    # the recorded responses are the corrected design's, by the package's simulation
    late, _ = _simulated(cubesat, d, inertias, GOALS["epochs"])
    np.testing.assert_allclose(al["after"]["worst_amplitude_deg"], late.max(0), rtol=3e-2)
    # in the dipole the corrections do nothing: the dipole's steady state is K's alone
    ss = steady_state(cubesat, d, inertia=inertias, steps_per_orbit=2400)
    np.testing.assert_allclose(d.info["after"]["worst_amplitude_deg"],
                               np.max(ss.amplitude_deg, axis=0), rtol=2e-2)
    # tuning a corrected design again continues from its corrections
    d2 = rm.tune_minimax(cubesat, d, **dict(kw, stages=((8, 2),)))
    assert d2.info["along"]["before"]["worst_ratio"] == pytest.approx(
        al["after"]["worst_ratio"], rel=1e-9)
    assert np.any(d2.cross_track_gains != d.cross_track_gains)


def test_cross_track_needs_a_real_field_and_the_reference_dipole(cubesat, start):
    with pytest.raises(InputError, match="cross_track: the corrections act only along"):
        rm.tune_minimax(cubesat, start, cross_track=True, progress=False)
    with pytest.raises(InputError, match="reference inclination"):
        rm.tune_minimax(cubesat, start, cross_track=True, along="igrf",
                        field_xi_deg=[80.0, cubesat.orbit.xi_deg], progress=False)


def test_correction_scale_changes_only_the_corrections_parameters(cubesat, start, inertias):
    """``correction_scale`` s: the corrections' parameters in units s times the phase gains',
    the same model of the same (K, L): the value at (P_K, P_L / s) is the value at (P_K, P_L)
    of the unscaled problem, its L-gradient s times that one's (the chain rule)."""
    prob, fp1 = _small_joint_problems(cubesat, start, inertias, cross_track=True)
    al = _along_settings(cubesat, start, inertias[:2], "igrf", dict(GOALS, orbits=2.0,
                                                                      steps_per_orbit=120))
    al["cross_track"] = True
    s = 7.5
    fps = _along_problem(cubesat, start, inertias[:2], al, correction_scale=s)
    n = prob.N * 3 * prob.nx
    P = 0.02 * np.random.default_rng(3).standard_normal(2 * n)
    Ps = np.concatenate([P[:n], P[n:] / s])
    f1 = _joint_value_and_grad(prob, fp1, 8.0, n)
    fs = _joint_value_and_grad(prob, fps, 8.0, n)
    (v1, g1), (vs, gs) = f1(P), fs(Ps)
    assert float(vs) == pytest.approx(float(v1), rel=1e-12)
    np.testing.assert_allclose(np.asarray(gs[:n]), np.asarray(g1[:n]), rtol=1e-9, atol=1e-14)
    np.testing.assert_allclose(np.asarray(gs[n:]), s * np.asarray(g1[n:]), rtol=1e-9,
                               atol=1e-14)
    np.testing.assert_allclose(fps.corrections(Ps), fp1.corrections(P), rtol=1e-12)
    # the dipole problem's corrections (a family field) read the same scale both ways
    xi0 = cubesat.orbit.xi_deg
    fam = MinimaxProblem(cubesat, start, inertias=inertias[:2], field_xi_deg=[xi0],
                         steps_per_orbit=120, transient_orbits=0, family_xi_deg=(xi0 - 6.0,),
                         family_rho_limit=0.8, cross_track_xi_deg=xi0, correction_scale=s,
                         **DIPOLE)
    L = 0.3 * start.gains
    Pf = fam.parameters(start.K, L)
    np.testing.assert_allclose(fam.corrections(Pf), L, rtol=1e-12, atol=1e-15)
    unscaled = MinimaxProblem(cubesat, start, inertias=inertias[:2], field_xi_deg=[xi0],
                              steps_per_orbit=120, transient_orbits=0,
                              family_xi_deg=(xi0 - 6.0,), family_rho_limit=0.8,
                              cross_track_xi_deg=xi0, **DIPOLE)
    np.testing.assert_allclose(Pf[fam.ng:] * s, unscaled.parameters(start.K, L)[fam.ng:],
                               rtol=1e-12, atol=1e-12)
    assert float(fam.objective(fam.jnp.asarray(Pf), 8.0)) == pytest.approx(
        float(unscaled.objective(unscaled.jnp.asarray(unscaled.parameters(start.K, L)), 8.0)),
        rel=1e-12)


def test_tuning_records_the_correction_scale_and_refuses_bad_ones(cubesat, start, inertias):
    kw = dict(inertias=inertias, transient_orbits=0, steps_per_orbit=240, stages=((8, 3),),
              along="igrf", along_goals=dict(GOALS, steps_per_orbit=480), progress=False,
              **DIPOLE)
    d = rm.tune_minimax(cubesat, start, cross_track=True, correction_scale=4.0, **kw)
    assert d.parameters["correction_scale"] == 4.0 and np.any(d.cross_track_gains != 0)
    al = d.info["along"]
    assert al["after"]["worst_ratio"] < al["before"]["worst_ratio"]
    for bad in (0.0, -1.0, float("nan"), "big"):
        with pytest.raises(InputError, match="correction_scale: expected a positive number"):
            rm.tune_minimax(cubesat, start, cross_track=True, correction_scale=bad, **kw)
    with pytest.raises(InputError, match="correction_scale: scales the cross-track"):
        rm.tune_minimax(cubesat, start, correction_scale=4.0, **kw)
