"""The shipped GOCE design for IGRF-14 (goce-igrf-minimax, the recommended design in that field):
what its file claims, re-computed by the package's own routes on a reduced set (its generator,
studies/igrf_minimax_design.py, ran the full 1596-run Monte Carlo and the JSR at 32 vertices)."""

import numpy as np
import pytest

import robustmag as rm
from robustmag.errors import InputError
from robustmag.model.field import field_for


@pytest.fixture(scope="module")
def design():
    return rm.load_design("goce", field="igrf")


@pytest.fixture(scope="module")
def igrf(goce):
    return field_for(goce, "igrf")


def test_file_says_what_it_is(design):
    assert design.info["shipped_as"] == "goce-igrf-minimax"
    assert design.schedule == "time" and design.kind == "periodic-lqr+tuned"
    assert design.parameters["field"]["model"] == "igrf" and design.info["certified"] is False
    mc = design.info["checks"]["monte_carlo_igrf"]
    assert mc["n_runs"] == 1596 and mc["tumbled"] == 0 and mc["nominal_tumbled"] == 0
    # the goals of the recommended design in IGRF-14: no tumble, <= 1 deg on every axis after
    # orbit 3 over the 1596 box runs (0.86 / 0.92 / 0.97; the start, the LQR table, reached
    # 1.53 deg) and a JSR bound < 1 at every vertex over a day
    assert max(mc["worst_after_orbit_3_deg"]) <= 1.0
    jsr = design.info["checks"]["joint_spectral_radius_igrf"]
    assert jsr["verdict"] == "stable" and jsr["lower"] <= jsr["upper"] < 1
    # its last tuning held the one-orbit maps' norms (internal model) under a goal
    last = design.info["runs"][-1]
    assert last["orbit_map_limit"] is not None
    assert last["internal_jsr"]["after"]["worst_upper"] < 1
    # the mission's recommendation is a periodic design, and a time table is not one of the
    # mission's periodic designs
    assert rm.load_design("goce").schedule != "time"
    from robustmag.design.files import designs_for
    assert "goce-igrf-minimax" not in designs_for("goce")
    assert "goce-igrf-minimax" in designs_for("goce", time_tables=True)


def test_nonlinear_runs_at_the_vertices_stay_within_the_recorded_worst(goce, design, igrf,
                                                                       igrf_vertex_runs):
    # the nominal inertia and the 32 vertices at the Monte Carlo's three epochs, 16 orbits,
    # saturation at 400 A m^2: part of the generator's runs, so within its worst
    mc = design.info["checks"]["monte_carlo_igrf"]
    box = goce.spacecraft.inertia_box
    J = np.concatenate([goce.spacecraft.inertia_kgm2[None], box.vertices()])
    worst, nominal = igrf_vertex_runs(goce, design, J, igrf)
    assert np.all(worst <= np.asarray(mc["worst_after_orbit_3_deg"]) + 1e-9)
    np.testing.assert_allclose(nominal, mc["nominal_after_orbit_3_deg"], rtol=1e-9)
    assert worst.max() > 0.5                               # a real response, not a trivial one


def test_joint_spectral_radius_at_the_recorded_worst_vertex(goce, design, igrf):
    # alone, the recorded worst vertex gets the recorded bound (within the bisection's relative
    # tolerance 1e-4, whatever resolution the batch chose)
    jsr = design.info["checks"]["joint_spectral_radius_igrf"]
    k = jsr["worst_vertex"]
    J = goce.spacecraft.inertia_box.vertices()[[k]]
    j = rm.joint_spectral_radius(goce, design, days=1.0, field=igrf, inertias=J)
    assert j.verdict == "stable"
    assert j.worst_lower <= j.worst_upper <= jsr["upper"] * (1 + 2e-4)


def test_field_recommendation_errors():
    with pytest.raises(InputError, match="field"):
        rm.load_design("goce", field="tilted-dipole")
    with pytest.raises(InputError, match="field"):
        rm.load_design("goce-tuned", field="igrf")
    assert rm.load_design("goce", field="dipole").info["shipped_as"] == "goce-joint-minimax"
