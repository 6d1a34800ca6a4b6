"""Field objects of the loop: the periodic dipole, IGRF-14 along the real orbit, the dipole fit."""

import dataclasses
import datetime as dt
import json
import math

import numpy as np
import pytest

import robustmag as rm
from robustmag.environment.igrf import dipole_parameters
from robustmag.environment.orbit import CircularOrbit
from robustmag.environment.time import gmst_rad
from robustmag.model.field import (DipoleField, IGRFField, TabulatedField, TiltedDipoleField,
                                   field_along_orbit, field_for, field_orbit, fit_dipole_parameters,
                                   mission_field)


@pytest.fixture(scope="module")
def igrf_goce(goce):
    return IGRFField(goce)


def test_dipole_field_is_unchanged_and_periodic(goce):
    f = DipoleField.from_mission(goce)
    assert f.periodic is True and f.name == "dipole"
    # GOCE's real orbit is inclined 96.6 deg, the thesis's periodic model keeps xi = 96 deg
    assert goce.orbit.inclination_deg == 96.6 and f.xi_deg == 96.0 and f.eta_deg == 0.0
    t = np.linspace(0, 2 * f.period_s, 101)
    w, s, xi = goce.orbit.rate_rad_s, goce.orbit.field_strength_T, math.radians(96.0)
    expected = s * np.stack([np.sin(xi) * np.cos(w * t), np.full_like(t, -np.cos(xi)),
                             2 * np.sin(xi) * np.sin(w * t)], axis=1)
    assert np.allclose(f(t), expected, rtol=0, atol=1e-18)
    assert np.array_equal(f(t), mission_field(goce, t))
    assert np.array_equal(field_for(goce)(t), f(t))


def test_field_for_and_overrides(goce):
    assert isinstance(field_for(goce), DipoleField)
    assert isinstance(field_for(goce, "tilted-dipole"), TiltedDipoleField)
    f = field_for(rm.load_mission("goce", field="igrf"))
    assert isinstance(f, IGRFField) and f.degree == 13
    m8 = goce.replace(field=dataclasses.replace(goce.field, model="igrf", degree=8))
    assert field_for(m8).degree == 8
    for bad in ("wmm", 3, "IGRF"):
        with pytest.raises(rm.InputError, match="model"):
            field_for(goce, bad)
    with pytest.raises(rm.InputError, match="mission"):
        field_for("goce")


def test_field_along_orbit_shapes_and_models(goce):
    for model in ("dipole", "tilted-dipole", "igrf"):
        b = field_along_orbit(goce, np.linspace(0, 600, 7), model=model)
        assert b.shape == (7, 3) and np.all(np.isfinite(b))
        assert 2e-5 < np.linalg.norm(b, axis=1).min() and np.linalg.norm(b, axis=1).max() < 6e-5
    assert field_along_orbit(goce, 0.0).shape == (1, 3)
    with pytest.raises(rm.InputError, match="t"):
        field_along_orbit(goce, [0.0, np.nan])
    # the dipole's time from the node is shifted by the epoch's argument of latitude
    m = goce.replace(orbit=dataclasses.replace(goce.orbit, arg_latitude_deg=90.0))
    quarter = goce.orbit.period_s / 4
    assert np.allclose(field_along_orbit(m, 0.0, model="dipole"),
                       field_along_orbit(goce, quarter, model="dipole"), rtol=1e-12, atol=0)


def test_tilted_dipole_equals_igrf_degree_one(goce):
    t = np.linspace(0, 86400.0, 500)
    a, b = TiltedDipoleField(goce)(t), IGRFField(goce, degree=1)(t)
    assert np.allclose(a, b, rtol=0, atol=1e-13 * np.abs(a).max())


def test_igrf_along_the_orbit_against_ppigrf(goce):
    # Independent route: orbit positions -> ECEF by GMST -> geocentric (r, theta, phi) ->
    # ppigrf.igrf_gc -> ECEF -> ECI -> orbit axes built here from the plane's geometry. The epoch
    # is an IGRF epoch (2025-01-01) so both codes use the same coefficients; over 10 min the
    # secular variation (< 200 nT/yr) moves the field by < 0.004 nT: tolerance 0.01 nT.
    ppigrf = pytest.importorskip("ppigrf")
    m = goce.replace(orbit=dataclasses.replace(goce.orbit, epoch="2025-01-01T00:00:00"))
    orbit = CircularOrbit.from_mission(m)
    t = np.linspace(0.0, 600.0, 11)
    r_eci = orbit.position(t)
    th = gmst_rad(orbit.julian_date(t))
    c, s = np.cos(th), np.sin(th)
    R = np.zeros((t.size, 3, 3))
    R[:, 0, 0], R[:, 0, 1], R[:, 1, 0], R[:, 1, 1], R[:, 2, 2] = c, s, -s, c, 1.0
    r_ecef = np.einsum("nij,nj->ni", R, r_eci)
    r = np.linalg.norm(r_ecef, axis=1)
    colat = np.arccos(r_ecef[:, 2] / r)
    lon = np.arctan2(r_ecef[:, 1], r_ecef[:, 0])
    Br, Bt, Bp = (x[0] * 1e-9 for x in ppigrf.igrf_gc(r / 1e3, np.degrees(colat), np.degrees(lon),
                                                       dt.datetime(2025, 1, 1)))
    e_r = r_ecef / r[:, None]
    e_t = np.stack([np.cos(colat) * np.cos(lon), np.cos(colat) * np.sin(lon), -np.sin(colat)], 1)
    e_p = np.stack([-np.sin(lon), np.cos(lon), np.zeros_like(lon)], 1)
    b_eci = np.einsum("nji,nj->ni", R, Br[:, None] * e_r + Bt[:, None] * e_t + Bp[:, None] * e_p)
    i = math.radians(96.6)
    raan = math.radians(orbit.raan_deg) + orbit.raan_rate_rad_s * t
    normal = np.stack([math.sin(i) * np.sin(raan), -math.sin(i) * np.cos(raan),
                       np.full_like(t, math.cos(i))], 1)
    z = -r_eci / np.linalg.norm(r_eci, axis=1)[:, None]
    y = -normal
    x = np.cross(y, z)
    expected = np.stack([np.sum(x * b_eci, 1), np.sum(y * b_eci, 1), np.sum(z * b_eci, 1)], 1)
    got = IGRFField(m)(t)
    assert np.abs(got - expected).max() < 0.01e-9


def test_field_objects_interface(goce, igrf_goce):
    for f in (igrf_goce, TiltedDipoleField(goce)):
        assert f.periodic is False
        assert f.period_s == pytest.approx(goce.orbit.period_s, rel=1e-14)
        d = f.to_dict()
        assert d["model"] == f.name and json.loads(json.dumps(d)) == d
        assert d["orbit"]["epoch"] == "2026-01-01T00:00:00"
        assert len(repr(f)) < 300
    assert igrf_goce(np.zeros((2, 3))).shape == (2, 3, 3)
    with pytest.raises(rm.InputError, match="degree"):
        IGRFField(goce, degree=14)
    with pytest.raises(rm.InputError, match="source"):
        IGRFField("goce")
    with pytest.raises(TypeError):
        IGRFField(goce, 13, not_an_option=1)
    late = goce.replace(orbit=dataclasses.replace(goce.orbit, epoch="2029-12-31T12:00:00"))
    with pytest.raises(rm.InputError, match="2030"):
        IGRFField(late)(np.array([0.0, 86400.0]))


def test_cached_evaluation_is_exact_and_safe(igrf_goce):
    t = np.linspace(0, 5400, 50)
    first = igrf_goce(t)
    first[:] = 0.0                                     # the caller's copy, not the cache
    again = igrf_goce(t)
    assert np.all(again != 0.0)
    assert np.array_equal(again, igrf_goce(t.copy()))
    assert np.allclose(igrf_goce(t[:10]), again[:10], rtol=1e-15, atol=0)


def test_table_interpolates_the_exact_field(igrf_goce):
    T = igrf_goce.period_s
    tab = igrf_goce.table(np.arange(0.0, T + 10.0, 10.0))
    assert isinstance(tab, TabulatedField) and tab.period_s == igrf_goce.period_s
    t = np.random.default_rng(3).uniform(0, T, 300)
    exact = igrf_goce(t)
    # cubic spline, 10 s step: error ~ (w h)^4 / 384 with the field's fastest orbit harmonics
    assert np.abs(tab(t) - exact).max() < 1e-6 * np.abs(exact).max()
    assert tab.to_dict()["source"]["model"] == "igrf"
    with pytest.raises(rm.InputError, match="within the table"):
        tab([T + 100.0])
    with pytest.raises(rm.InputError, match="t_s"):
        igrf_goce.table([0.0, 10.0, 5.0, 20.0])


@pytest.mark.parametrize("xi,eta,t0", [(96.0, 0.0, 0.0), (70.0, 30.0, 123.0), (150.0, -120.0, -7e3),
                                        (10.0, 179.0, 1e5)])
def test_fit_recovers_a_dipole_field(xi, eta, t0):
    f = DipoleField(1.1e-3, 2.7e-5, xi, eta)
    fit = fit_dipole_parameters(f, t0, f.period_s)
    assert fit.xi_deg == pytest.approx(xi, abs=1e-10)
    assert fit.eta_deg == pytest.approx(eta, abs=1e-10)
    assert fit.strength_T == pytest.approx(2.7e-5, rel=1e-12)
    assert fit.relative_residual < 1e-12
    t = np.linspace(t0, t0 + 3 * f.period_s, 40)
    assert np.allclose(fit.field()(t), f(t), rtol=0, atol=1e-16)
    assert set(fit.to_dict()) >= {"xi_deg", "eta_deg", "strength_T", "rms_residual_T"}


def test_fit_of_the_real_dipole_is_the_tilted_geometry(goce):
    # The IGRF dipole is tilted by ~9.2 deg from the axis: over one orbit the effective xi lies
    # within the tilt of the inclination, and the strength is B0 (a/r)^3 to 1 %.
    f = TiltedDipoleField(goce)
    dip = dipole_parameters(2026.0)
    tilt, b0 = 90.0 - dip["pole_latitude_deg"], dip["B0_T"]
    for k in (0, 5, 11):
        fit = fit_dipole_parameters(f, k * f.period_s, f.period_s)
        assert abs(fit.xi_deg - 96.6) <= tilt + 0.5
        assert fit.strength_T == pytest.approx(b0 * (6371.2e3 / goce.orbit.radius_m) ** 3, rel=0.01)
        assert fit.relative_residual < 0.03                # Earth rotation over one orbit


def test_fit_rejects_bad_arguments():
    f = DipoleField(1e-3, 3e-5, 80.0)
    for kw, match in (({"period": -1.0}, "period"), ({"period": float("nan")}, "period"),
                      ({"samples": 4}, "samples"), ({"t0": "zero"}, "t0")):
        args = {"t0": 0.0, "period": f.period_s, **kw}
        with pytest.raises(rm.InputError, match=match):
            fit_dipole_parameters(f, args.pop("t0"), args.pop("period"), **args)
    with pytest.raises(rm.InputError, match="field"):
        fit_dipole_parameters(np.zeros(3), 0.0, 10.0)
    with pytest.raises(TypeError):
        fit_dipole_parameters(f, 0.0, 10.0, not_an_option=1)
    with pytest.raises(rm.InputError, match="shape"):
        fit_dipole_parameters(lambda t: np.zeros((len(t), 2)), 0.0, 10.0)


def test_the_loop_accepts_the_real_field(goce, lqr, igrf_goce):
    loop = rm.PeriodicLoop(goce, lqr, field=igrf_goce)
    t = np.linspace(0, loop.period_s, 5)
    assert loop.closed_loop(t).shape[-2:] == (6, 6)
    assert loop.describe()["field"]["model"] == "igrf"
    dip = rm.PeriodicLoop(goce, lqr)
    assert not np.allclose(loop.closed_loop(t), dip.closed_loop(t))
    assert np.array_equal(field_orbit(t, goce.orbit.rate_rad_s, goce.orbit.field_strength_T, 96.0),
                          dip.field(t))
