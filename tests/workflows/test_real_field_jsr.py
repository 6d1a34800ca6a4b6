"""Joint-spectral-radius certificate of the loop over many orbits of a (non-)periodic field
(robustmag.workflows.real_field; named apart from tests/simulation/test_real_field.py)."""

import json
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import robustmag as rm
from robustmag.errors import InputError
from robustmag.model import field as field_module
from robustmag.model.field import DipoleField, field_orbit
from robustmag.periodic import floquet
from robustmag.workflows import real_field
from robustmag.workflows.real_field import RealFieldJSR, joint_spectral_radius


class DriftingDipole:
    """The tilted dipole (2.14) with an inclination drifting linearly in time: not periodic."""

    def __init__(self, mission, drift_deg_per_day):
        self.base = DipoleField.from_mission(mission)
        self.drift = drift_deg_per_day
        self.period_s = self.base.period_s

    def __call__(self, t):
        t = np.asarray(t, dtype=float)
        xi = self.base.xi_deg + self.drift * t / 86400.0
        b = self.base
        return field_orbit(t, b.rate_rad_s, b.strength_T, xi, b.eta_deg)

    def to_dict(self):
        return {"model": "drifting dipole", "drift_deg_per_day": self.drift}


@pytest.fixture(scope="module")
def goce():
    return rm.load_mission("goce")


@pytest.fixture(scope="module")
def tuned():
    return rm.load_design("goce-tuned")


@pytest.fixture(scope="module")
def two_vertices(goce):
    # vertex 14 is the worst of the box for the shipped designs; vertex 2 another
    return goce.spacecraft.inertia_box.vertices()[[2, 14]]


def _days(mission, orbits):
    return (orbits + 0.5) * mission.orbit.period_s / 86400.0


def _scaled(M, w0):
    d = np.array([1, 1, 1, w0, w0, w0])
    return M / d[:, None] * d[None, :]


@pytest.fixture(scope="module")
def dipole_result(goce, tuned, two_vertices):
    return joint_spectral_radius(goce, tuned, days=_days(goce, 3), inertias=two_vertices,
                                 field=DipoleField.from_mission(goce))


def test_periodic_field_maps_are_the_monodromy(goce, tuned, two_vertices, dipole_result):
    r = dipole_result
    assert r.maps.shape == (2, 3, 6, 6) and r.inputs["windows"] == 3
    T = goce.orbit.period_s
    assert np.allclose(r.starts_s, [0, T, 2 * T])
    loop = rm.PeriodicLoop(goce, tuned, inertias=two_vertices)
    K = r.inputs["steps_per_orbit"]
    mono = floquet.monodromy(loop.closed_loop, T, K, "magnus6", vectorized=True)
    for i in range(2):
        scale = np.linalg.norm(mono[i], 2)
        assert np.abs(r.maps[i] - mono[i]).max() <= 1e-10 * scale
    assert all(b.n_used == 1 for b in r.bounds)        # equal maps enter the SDP once


def test_periodic_field_bounds_bracket_the_floquet_radius(goce, tuned, two_vertices,
                                                         dipole_result):
    r = dipole_result
    info = rm.PeriodicLoop(goce, tuned, inertias=two_vertices).multipliers()
    rho, err = info.spectral_radius, info.error_estimate
    assert np.all(r.lower - r.lower_error - err <= rho)
    assert np.all(rho <= r.upper + r.upper_error + err)
    assert np.allclose(r.lower, rho, rtol=1e-6)       # one matrix: lower = its ρ
    assert np.all(r.upper <= rho * (1 + 2e-4))        # the CQLF of one matrix reaches its ρ
    assert r.verdict == "stable" and r.stable
    assert set(r.upper_source) == {"cqlf"}
    assert r.worst_index == int(np.argmax(r.upper + r.upper_error))
    assert r.worst_lower == pytest.approx(r.lower.max())
    # the actual sequence of the 3 orbits: M^3 (scaled states)
    w0 = goce.orbit.rate_rad_s
    for i in range(2):
        M3 = np.linalg.matrix_power(_scaled(r.maps[i, 0], w0), 3)
        assert r.sequence_growth[i] == pytest.approx(np.linalg.norm(M3, 2) ** (1 / 3), rel=1e-10)


def test_drifting_field_maps_are_distinct_and_match_solve_ivp(goce, tuned, two_vertices):
    fld = DriftingDipole(goce, drift_deg_per_day=20.0)
    r = joint_spectral_radius(goce, tuned, days=_days(goce, 3), inertias=two_vertices[:1],
                              field=fld, steps=2048)
    w0 = goce.orbit.rate_rad_s
    M = r.maps[0]
    change = np.linalg.norm(_scaled(M[2] - M[0], w0), 2) / np.linalg.norm(_scaled(M[0], w0), 2)
    assert change > 1e-3
    assert r.bounds[0].n_used == 3
    assert r.inputs["field"] == fld.to_dict()
    rho = np.abs(np.linalg.eigvals(M)).max(axis=1)
    assert np.all(rho <= r.upper[0] + r.upper_error[0])
    assert r.lower[0] >= rho.max() * (1 - 1e-12)
    # window 2 starts at 2 T, not a period of the field: an independent adaptive integration
    loop = rm.PeriodicLoop(goce, tuned, field=fld, inertias=two_vertices[:1])
    t0, T = r.starts_s[2], loop.period_s
    sol = solve_ivp(lambda t, y: (loop.closed_loop(t)[0] @ y.reshape(6, 6)).ravel(),
                    (t0, t0 + T), np.eye(6).ravel(), method="DOP853", rtol=1e-12, atol=1e-12)
    ref = sol.y[:, -1].reshape(6, 6)
    assert np.linalg.norm(M[2] - ref, 2) <= 1e-8 * np.linalg.norm(ref, 2)
    assert (np.linalg.norm(_scaled(M[2] - ref, w0), 2)
            <= 1e-8 * np.linalg.norm(_scaled(ref, w0), 2))
    assert r.map_error[0, 2] <= 1e-8 * np.linalg.norm(ref, 2)


def test_start_phases_give_similar_maps(goce, tuned, two_vertices):
    r = joint_spectral_radius(goce, tuned, days=_days(goce, 1), inertias=two_vertices[:1],
                              field=DipoleField.from_mission(goce), starts_per_orbit=2,
                              steps=512)
    assert r.maps.shape == (1, 2, 6, 6)
    assert r.starts_s[1] == pytest.approx(goce.orbit.period_s / 2)
    M0, M1 = r.maps[0]
    assert np.linalg.norm(M1 - M0, 2) > 1e-3 * np.linalg.norm(M0, 2)   # other matrices ...
    ev0 = np.sort_complex(np.linalg.eigvals(M0))
    ev1 = np.sort_complex(np.linalg.eigvals(M1))
    assert np.abs(ev0 - ev1).max() <= 1e-7                             # ... same spectrum
    assert r.upper[0] + r.upper_error[0] >= np.abs(ev0).max()


def test_sampled_loop_matches_the_exact_zoh_maps(goce, tuned, two_vertices):
    r = joint_spectral_radius(goce, tuned, days=_days(goce, 2), inertias=two_vertices,
                              field=DipoleField.from_mission(goce), sample_time_s=1.0)
    assert r.loop == "sampled" and r.inputs["samples_per_orbit"] == 5370
    loop = rm.PeriodicLoop(goce, tuned, inertias=two_vertices)
    exact = floquet.factor_product(loop.zoh_factors(1.0))
    for i in range(2):
        scale = np.linalg.norm(exact[i], 2)
        assert np.abs(r.maps[i, 0] - exact[i]).max() <= 1e-11 * scale
        assert np.abs(r.maps[i, 1] - exact[i]).max() <= 1e-11 * scale
    info = loop.multipliers(1.0)
    assert np.all(r.lower - r.lower_error - info.error_estimate <= info.spectral_radius)
    assert np.all(info.spectral_radius <= r.upper + r.upper_error + info.error_estimate)
    assert r.verdict == "stable"


def test_default_field_is_the_missions(goce, tuned, two_vertices, monkeypatch):
    other = DipoleField(goce.orbit.rate_rad_s, goce.orbit.field_strength_T, 80.0)
    monkeypatch.setattr(field_module, "field_for", lambda mission: other, raising=False)
    assert real_field.default_field(goce) is other
    monkeypatch.delattr(field_module, "field_for", raising=False)
    assert isinstance(real_field.default_field(goce), DipoleField)
    assert real_field.default_field(goce).xi_deg == goce.orbit.xi_deg
    # a PeriodicLoop's field is kept when no field is given
    loop = rm.PeriodicLoop(goce, tuned, field=other)
    r = joint_spectral_radius(goce, loop, days=_days(goce, 1), inertias=two_vertices[:1],
                              steps=256)
    assert r.inputs["field"]["xi_deg"] == 80.0


def test_result_is_json_and_has_a_short_repr(dipole_result):
    d = json.loads(json.dumps(dipole_result.to_dict()))
    assert d["verdict"] == "stable" and len(d["bounds"]) == 2
    assert d["inputs"]["field"]["model"] == "dipole" and d["inputs"]["orbits"] == 3
    assert isinstance(dipole_result, RealFieldJSR) and len(repr(dipole_result)) < 300


@pytest.mark.parametrize("kw, field", [
    ({"days": 0.01}, "days"), ({"days": -1}, "days"), ({"inertias": "corners"}, "inertias"),
    ({"inertias": np.eye(2)}, "inertias"), ({"starts_per_orbit": 0}, "starts_per_orbit"),
    ({"sample_time_s": 1.0, "starts_per_orbit": 7}, "starts_per_orbit"),
    ({"steps": 100, "starts_per_orbit": 3}, "steps"), ({"sample_time_s": 1.0, "steps": 64}, "steps"),
    ({"rtol": 0.0}, "rtol"), ({"progress": "yes"}, "progress"), ({"solver": "MOSEK"}, "solver"),
])
def test_bad_options(goce, tuned, kw, field):
    with pytest.raises(InputError) as exc:
        joint_spectral_radius(goce, tuned, **{"inertias": "nominal", **kw})
    assert exc.value.field == field


def test_unknown_keyword_is_rejected(goce, tuned):
    with pytest.raises(TypeError, match="not_an_option"):
        joint_spectral_radius(goce, tuned, not_an_option=1)


def test_field_without_a_period_is_refused(goce, tuned):
    class NoPeriod:
        def __call__(self, t):
            return DipoleField.from_mission(goce)(t)
    with pytest.raises(InputError, match="period_s"):
        joint_spectral_radius(goce, tuned, field=NoPeriod(), inertias="nominal")
    assert math.isfinite(goce.orbit.period_s)


def test_integration_in_blocks_agrees(goce, tuned, two_vertices, monkeypatch):
    # long spans are integrated in blocks of windows: a tiny memory budget forces one window
    # (and one inertia) per block; the global time grid makes the results agree to rounding
    kw = dict(days=_days(goce, 2), inertias=two_vertices, field=DriftingDipole(goce, 20.0))
    whole = joint_spectral_radius(goce, tuned, starts_per_orbit=2, steps=256, **kw)
    whole_s = joint_spectral_radius(goce, tuned, sample_time_s=2.0, **kw)
    monkeypatch.setattr(real_field, "_MEMORY_BYTES", 1.0)
    parts = joint_spectral_radius(goce, tuned, starts_per_orbit=2, steps=256, **kw)
    parts_s = joint_spectral_radius(goce, tuned, sample_time_s=2.0, **kw)
    for a, b in ((whole.maps, parts.maps), (whole_s.maps, parts_s.maps)):
        assert np.abs(a - b).max() <= 1e-11 * np.abs(a).max()


def test_overflowing_loop_is_refused_not_certified(goce, tuned):
    # a gain of the wrong sign, 100 times too large: the state leaves the double range within an
    # orbit; no bound is claimed
    wild = rm.Design(K=-100 * np.asarray(tuned.K), q=tuned.q, kind="custom")
    with pytest.raises(rm.SolverFailure, match="overflow"):
        joint_spectral_radius(goce, wild, days=_days(goce, 1), inertias="nominal",
                              max_steps=1024)
