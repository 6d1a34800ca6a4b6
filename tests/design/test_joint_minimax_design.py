"""The shipped GOCE design tuned for both fields (goce-joint-minimax: one field-phase gain tuned
minimax in the package's dipole and along IGRF-14): what its file records is what the package
computes now, on a reduced set (its generator, studies/joint_minimax_design.py, ran the 1596-run
Monte Carlo in each field, the JSR at 32 vertices and the transient from 192 start phases)."""

import numpy as np
import pytest

import robustmag as rm
from robustmag.model.field import field_for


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
    assert len(design.info["runs"]) == 5 and "run_1" in design.info      # runs 2-6 and run 1
    assert design.info["certified"] is True
    c = design.info["checks"]
    # no tumble in either field's 1596 nonlinear box runs, a JSR bound < 1 over IGRF-14's day
    for f in ("dipole", "igrf"):
        assert c[f"monte_carlo_{f}"]["n_runs"] == 1596 and c[f"monte_carlo_{f}"]["tumbled"] == 0
    assert c["joint_spectral_radius_igrf"]["verdict"] == "stable"
    assert c["joint_spectral_radius_igrf"]["lower"] <= c["joint_spectral_radius_igrf"]["upper"] < 1
    # it is not the recommended design: its worst yaw after orbit 3 in IGRF-14 (1.010 deg)
    # misses the goal
    assert rm.load_design("goce").info["shipped_as"] != "goce-joint-minimax"


def test_steady_state_and_certificate_are_what_the_file_records(goce, design, inertias):
    ss = rm.steady_state(goce, design, inertia=inertias, steps_per_orbit=2400)
    assert np.all(ss.stable)
    rec = design.info["checks"]["steady_state"]
    worst = np.max(ss.amplitude_deg, axis=0)
    np.testing.assert_allclose(worst, rec["worst_amplitude_deg"], rtol=1e-6)
    np.testing.assert_allclose(ss.amplitude_deg[0], rec["nominal_amplitude_deg"], rtol=1e-6)
    assert np.max(ss.peak_dipole_Am2) == pytest.approx(rec["peak_dipole_Am2"], rel=1e-6)
    # the tuning's internal model (degree-5 Taylor maps, 576 steps per orbit) against RK4
    np.testing.assert_allclose(worst, design.info["after"]["worst_amplitude_deg"], rtol=1e-2)
    c = rm.certify(goce, design, samples=500, seed=0, search=True)
    assert c.verdict == "stable" and c.worst_rho <= 0.5
    assert c.worst_rho == pytest.approx(
        design.info["checks"]["certificates"]["continuous"]["worst_rho"], rel=1e-6)


def test_igrf_runs_at_the_vertices_stay_within_the_recorded_worst(goce, design, inertias, igrf,
                                                                  igrf_vertex_runs):
    # nominal + 32 vertices at the Monte Carlo's three epochs, 16 orbits, saturation: part of
    # the generator's runs, so within its worst; the tuning's linear model along IGRF-14 agrees
    mc = design.info["checks"]["monte_carlo_igrf"]
    worst, nominal = igrf_vertex_runs(goce, design, inertias, igrf)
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
