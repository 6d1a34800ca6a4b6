"""The shipped GOCE design tuned for both fields (goce-joint-minimax: one field-phase gain tuned
minimax in the package's dipole and along IGRF-14), the recommended GOCE design: what its file
records is what the package computes now, on a reduced set (its generator,
studies/joint_minimax_design.py, ran the 1596-run Monte Carlo in each field, the JSR at 32
vertices and the transient from 192 start phases), and it meets the goals of both fields: in the
dipole worst steady angle <= 0.8 deg over the box on every axis, nominal roll and yaw <= 0.1 deg,
dipoles <= 50 A m^2 steady and from x0 at start phases it was not tuned on, certified rho <= 0.5
(continuous and sampled at 1 s); in IGRF-14 no tumble and <= 1 deg after the third orbit in the
nonlinear box runs from the Monte Carlo's three epochs (which its tuning used: from other start
times it does not hold, as its file records), and a joint-spectral-radius bound < 1 over a day."""

import numpy as np
import pytest

import robustmag as rm
from robustmag.model.field import field_for
from robustmag.simulation.linear import simulate_linear
from robustmag.simulation.nonlinear import simulate_nonlinear


@pytest.fixture(scope="module")
def design():
    return rm.load_design("goce-joint-minimax")


@pytest.fixture(scope="module")
def inertias(goce):
    box = goce.spacecraft.inertia_box
    return np.concatenate([goce.spacecraft.inertia_kgm2[None], box.vertices()])


@pytest.fixture(scope="module")
def igrf(goce):
    return field_for(goce, "igrf")


def test_file_says_what_it_is(design):
    assert design.kind == "periodic-lqr+tuned" and design.periodic
    assert design.schedule == "field" and design.gain_input == "torque"
    assert design.K.shape == (48, 3, 6) and design.integral == ()
    along = design.parameters["along"]
    assert along["field"] == "igrf" and along["orbit_map_limit"] == 0.9
    assert len(design.info["runs"]) == 6 and "run_1" in design.info      # runs 2-7 and run 1
    assert design.info["certified"] is True
    c = design.info["checks"]
    # no tumble in either field's 1596 nonlinear box runs, a JSR bound < 1 over IGRF-14's day
    for f in ("dipole", "igrf"):
        assert c[f"monte_carlo_{f}"]["n_runs"] == 1596 and c[f"monte_carlo_{f}"]["tumbled"] == 0
    assert c["joint_spectral_radius_igrf"]["verdict"] == "stable"
    assert c["joint_spectral_radius_igrf"]["lower"] <= c["joint_spectral_radius_igrf"]["upper"] < 1
    # the recorded IGRF-14 Monte Carlo (500 box samples it was not tuned on, the nonlinear
    # plant, saturation) within the goal after the third orbit
    assert max(c["monte_carlo_igrf"]["worst_after_orbit_3_deg"]) <= 1.0
    # the recorded transient from x0 at 192 start phases over the box within the dipole budget
    assert c["transient_from_x0"]["start_phases"] == 192
    assert c["transient_from_x0"]["peak_dipole_Am2"] <= 50


def test_it_is_the_recommended_design(design):
    d = rm.load_design("goce")
    assert d.info["shipped_as"] == "goce-joint-minimax"
    np.testing.assert_array_equal(d.K, design.K)


def test_steady_state_and_certificate_are_what_the_file_records(goce, design, inertias):
    ss = rm.steady_state(goce, design, inertia=inertias, steps_per_orbit=2400)
    assert np.all(ss.stable)
    rec = design.info["checks"]["steady_state"]
    worst = np.max(ss.amplitude_deg, axis=0)
    assert np.all(worst <= 0.8) and np.max(ss.peak_dipole_Am2) <= 50        # the goals
    assert ss.amplitude_deg[0][0] <= 0.1 and ss.amplitude_deg[0][2] <= 0.1
    np.testing.assert_allclose(worst, rec["worst_amplitude_deg"], rtol=1e-6)
    np.testing.assert_allclose(ss.amplitude_deg[0], rec["nominal_amplitude_deg"], rtol=1e-6)
    assert np.max(ss.peak_dipole_Am2) == pytest.approx(rec["peak_dipole_Am2"], rel=1e-6)
    # the tuning's internal model (degree-5 Taylor maps, 576 steps per orbit) against RK4
    np.testing.assert_allclose(worst, design.info["after"]["worst_amplitude_deg"], rtol=1e-2)
    c = rm.certify(goce, design, samples=500, seed=0, search=True)
    assert c.verdict == "stable" and c.worst_rho <= 0.5
    assert c.worst_rho == pytest.approx(
        design.info["checks"]["certificates"]["continuous"]["worst_rho"], rel=1e-6)


@pytest.mark.slow
def test_sampled_data_certificate_is_what_the_file_records(goce, design):
    c = rm.certify(goce, design, samples=500, seed=0, search=True, sample_time_s=1.0)
    assert c.verdict == "stable" and c.worst_rho <= 0.5
    assert c.worst_rho == pytest.approx(
        design.info["checks"]["certificates"]["sampled 1 s"]["worst_rho"], rel=1e-6)


def test_transient_from_x0_at_start_phases_it_was_not_tuned_or_checked_on(goce, design,
                                                                          inertias):
    # tuned from 96 start phases (k T / 96) over two orbits, checked from 192 (k T / 192); here
    # RK4 from starts an eighth into every other gain phase, nominal, and over the box next to
    # the recorded worst start phase
    T = goce.orbit.period_s
    for k in range(0, 48, 2):
        sim = simulate_linear(goce, design, orbits=3, t0_s=(k + 0.125) * T / 48)
        assert np.max(sim.peak_dipole_Am2) <= 50, k
    k = design.info["checks"]["transient_from_x0"]["worst_start_phase"]
    for t0 in ((k - 0.5) * T / 192, (k + 0.5) * T / 192):
        sim = simulate_linear(goce, design, orbits=3, t0_s=t0, inertia=inertias)
        assert np.max(sim.peak_dipole_Am2) <= 50, t0


def test_igrf_runs_at_the_vertices_stay_within_the_recorded_worst(goce, design, inertias, igrf,
                                                                  igrf_vertex_runs):
    # nominal + 32 vertices at the Monte Carlo's three epochs, 16 orbits, saturation: part of
    # the generator's runs, so within its worst; the tuning's linear model along IGRF-14 agrees
    mc = design.info["checks"]["monte_carlo_igrf"]
    worst, nominal = igrf_vertex_runs(goce, design, inertias, igrf)
    assert np.all(worst <= 1.0) and worst.max() > 0.5          # the goal, a real response
    assert np.all(worst <= np.asarray(mc["worst_after_orbit_3_deg"]) + 1e-9)
    np.testing.assert_allclose(nominal, mc["nominal_after_orbit_3_deg"], rtol=1e-9)
    al = design.info["along"]             # the last run was tuned along IGRF-14 at all of them
    internal = al.get("after_all_inertias", al["after"])["worst_amplitude_deg"]
    np.testing.assert_allclose(worst, internal, rtol=0.1)       # linear, unsaturated: 10 %


def test_joint_spectral_radius_at_the_recorded_worst_vertex(goce, design, igrf):
    jsr = design.info["checks"]["joint_spectral_radius_igrf"]
    J = goce.spacecraft.inertia_box.vertices()[[jsr["worst_vertex"]]]
    j = rm.joint_spectral_radius(goce, design, days=1.0, field=igrf, inertias=J)
    assert j.verdict == "stable"
    # the bisection of the Lyapunov bound ends within its tolerance of an SDP feasibility edge
    # that the solver places a little differently for one vertex than for 32 (run 6: 7e-4)
    assert j.worst_lower <= j.worst_upper <= jsr["upper"] * (1 + 1.5e-3)


def test_start_time_check_is_what_the_file_records(goce, design, igrf):
    # the nonlinear runs in IGRF-14 from start times the tuning did not use: at the recorded
    # worst start where none tumbled, nominal + 32 vertices, the recorded worst; the record says
    # where the design does not hold (it is not robust to the start time)
    st = design.info["checks"]["start_times_igrf"]
    assert st["n_runs"] == 32 * len(st["per_start"]) and len(st["per_start"]) == 47
    ok = [p for p in st["per_start"] if p["tumbled"] == 0]
    p = max(ok, key=lambda p: max(p["worst_after_orbit_3_deg"]))
    box = goce.spacecraft.inertia_box
    J = np.concatenate([goce.spacecraft.inertia_kgm2[None], box.vertices()])
    r = simulate_nonlinear(goce, design, orbits=16, inertia=J, field=igrf, t0_s=p["t0_s"])
    assert not np.any(r.tumbled)
    late = r.orbit_amplitude_deg[1:, 3:].max(axis=1).max(axis=0)
    np.testing.assert_allclose(late, p["worst_after_orbit_3_deg"], rtol=1e-9)
    assert max(late) > 1.0                                  # what the docs say: over 1 deg
    assert st["tumbled"] == sum(q["tumbled"] for q in st["per_start"])


def test_fixed_dipoles_below_90_deg_grow(goce, design, inertias):
    # what the docs say of the start-time failures: IGRF-14's orbits sweep effective
    # inclinations of 85.3-107.3 deg in a day; in the fixed dipoles of the family's ends the
    # field-phase gain contracts above 90 deg and grows below (measured 2.62 at 85.3 deg, 0.33 at
    # 107.3, nominal + 32 vertices)
    from robustmag.model.field import DipoleField
    from robustmag.model.loop import PeriodicLoop
    f0 = DipoleField.from_mission(goce)
    rho = {xi: float(np.max(PeriodicLoop(goce, design, inertias=inertias, field=DipoleField(
        f0.rate_rad_s, f0.strength_T, xi, f0.eta_deg)).spectral_radius()))
        for xi in (85.3, 107.3)}
    assert rho[85.3] > 2.0 and rho[107.3] < 0.5
