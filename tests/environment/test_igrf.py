"""IGRF-14: against ppigrf (independent code), published NCEI values and the dipole closed form."""

import datetime as dt

import numpy as np
import pytest

import robustmag as rm
from robustmag.environment import igrf as ig
from robustmag.environment.igrf import (dipole_ecef, dipole_parameters, igrf_coefficients,
                                        igrf_ecef, igrf_geocentric)
from robustmag.environment.time import decimal_year, julian_date

ppigrf = pytest.importorskip("ppigrf")

# ppigrf and robustmag share the coefficient file only: their Legendre recursions (Wertz's
# unnormalised recursion + Schmidt factors vs a normalised three-term recursion in reduced form)
# and their time interpolation are independent. Double rounding leaves ~1e-15 relative.
REL_TOL = 1e-9


def _ppigrf(r_m, theta_deg, phi_deg, date, degree=13):
    Br, Bt, Bp = ppigrf.igrf_gc(np.asarray(r_m) / 1e3, theta_deg, phi_deg, date, max_degree=degree)
    return np.stack([Br[0], Bt[0], Bp[0]], axis=-1) * 1e-9


def _points(rng, n):
    r = rng.uniform(6371.2e3, 8000e3, n)
    th = rng.uniform(0.01, 179.99, n)
    ph = rng.uniform(-180.0, 180.0, n)
    return r, th, ph


def _ppigrf_equivalent_year(date):
    """The decimal year at which robustmag's coefficients equal ppigrf's at ``date``.

    ppigrf interpolates linearly in elapsed days between 1 January of the epochs; robustmag
    linearly in the decimal year. Both are linear between the same epochs, so they coincide at
    the fraction of the interval that ppigrf uses.
    """
    y0 = 5 * (date.year // 5)
    e0, e1 = dt.datetime(y0, 1, 1), dt.datetime(y0 + 5, 1, 1)
    return y0 + 5 * (date - e0) / (e1 - e0)


@pytest.mark.parametrize("year", [1965, 2000, 2020, 2025])
def test_matches_ppigrf_at_epochs(year, rng):
    r, th, ph = _points(rng, 300)
    ref = _ppigrf(r, th, ph, dt.datetime(year, 1, 1))
    got = igrf_geocentric(r, th, ph, float(year))
    assert np.all(np.linalg.norm(got - ref, axis=-1) <= REL_TOL * np.linalg.norm(ref, axis=-1))


def test_matches_ppigrf_at_random_dates_and_degrees(rng):
    for _ in range(6):
        date = dt.datetime(1990, 1, 1) + dt.timedelta(days=float(rng.uniform(0, 39.9 * 365.25)))
        degree = int(rng.integers(1, 14))
        r, th, ph = _points(rng, 100)
        ref = _ppigrf(r, th, ph, date, degree)
        got = igrf_geocentric(r, th, ph, _ppigrf_equivalent_year(date), degree=degree)
        err = np.linalg.norm(got - ref, axis=-1) / np.linalg.norm(ref, axis=-1)
        assert err.max() <= REL_TOL, (date, degree, err.max())
        # the two time conventions differ by less than a day, and the secular variation is
        # below 200 nT/yr everywhere: 200 nT / 365 = 0.55 nT at most
        yr = decimal_year(julian_date(date))
        direct = igrf_geocentric(r, th, ph, yr, degree=degree)
        assert np.abs(direct - ref).max() < 0.55e-9


# NCEI geomagnetic calculator, IGRF 2010-01-01, 5 km above the WGS84 ellipsoid (the grid that
# ppigrf's test suite ships, test/data/dgrf-2010-01-01; the DGRF 2010 is unchanged in IGRF-14):
# (lat, lon) [deg], (north, east, down) [nT] and their secular variation [nT/yr], printed to
# 0.1 nT: held to half that digit (plus 1 pT for floating point).
NCEI_2010 = [
    ((80.0, -179.0), (4095.0, 594.3, 57440.4), (-20.3, -56.0, 19.1)),
    ((45.0, -75.0), (17542.6, -4359.6, 51431.5), (48.8, 6.9, -134.1)),
    ((30.0, 60.0), (31790.1, 1204.1, 33769.1), (-5.0, 30.1, 65.1)),
    ((0.0, 0.0), (27462.3, -2940.1, -15388.1), (3.1, 64.4, -68.2)),
    ((-20.0, -50.0), (19186.3, -6688.2, -10731.1), (-97.4, -14.6, -114.6)),
    ((-45.0, 120.0), (13997.6, -1853.8, -62109.8), (30.7, 15.7, -3.4)),
    ((-80.0, 180.0), (-7808.0, 8945.1, -59986.2), (1.9, 48.8, 66.1)),
]
NCEI_TOL_NT = 0.051

_WGS84_A, _WGS84_F = 6378137.0, 1 / 298.257223563


def _geodetic(lat_deg, lon_deg, h_m):
    """ECEF position and the rows (north, east, down) of the geodetic frame, WGS84."""
    e2 = _WGS84_F * (2 - _WGS84_F)
    la, lo = np.radians(lat_deg), np.radians(lon_deg)
    N = _WGS84_A / np.sqrt(1 - e2 * np.sin(la) ** 2)
    r = np.array([(N + h_m) * np.cos(la) * np.cos(lo), (N + h_m) * np.cos(la) * np.sin(lo),
                  (N * (1 - e2) + h_m) * np.sin(la)])
    ned = np.array([[-np.sin(la) * np.cos(lo), -np.sin(la) * np.sin(lo), np.cos(la)],
                    [-np.sin(lo), np.cos(lo), 0.0],
                    [-np.cos(la) * np.cos(lo), -np.cos(la) * np.sin(lo), -np.sin(la)]])
    return r, ned


@pytest.mark.parametrize("latlon,b_nT,sv_nT_yr", NCEI_2010, ids=[str(p[0]) for p in NCEI_2010])
def test_published_ncei_values(latlon, b_nT, sv_nT_yr):
    r, ned = _geodetic(*latlon, 5e3)
    b = ned @ igrf_ecef(r, 2010.0) * 1e9
    assert np.abs(b - np.array(b_nT)).max() <= NCEI_TOL_NT
    # the secular variation over 2010-2015 (the interval's linear model)
    sv = (ned @ igrf_ecef(r, 2015.0) * 1e9 - b) / 5.0
    assert np.abs(sv - np.array(sv_nT_yr)).max() <= NCEI_TOL_NT


def test_igrf14_coefficients_and_secular_variation():
    co = igrf_coefficients()
    assert co is igrf_coefficients()                                   # loaded once
    assert co.valid_range_yr == (1900.0, 2030.0) and co.max_degree == 13
    # IGRF-14 table: 2025.0 main field and 2025-30 secular variation [nT, nT/yr]
    g, h = co.at(2025.0)
    assert (g[1, 0], g[1, 1], h[1, 1], g[13, 13], h[13, 13]) == (-29350.0, -1410.3, 4545.5, -0.4, -0.5)
    gd, hd = co.rate(co.segment(2026.0))
    assert gd[1, 0] == pytest.approx(12.6) and gd[1, 1] == pytest.approx(10.0)
    assert hd[1, 1] == pytest.approx(-21.5)
    g26, _ = co.at(2026.0)
    assert g26[1, 0] == pytest.approx(-29350.0 + 12.6)
    assert co.at(2026.0)[0] is g26                                     # memoised per date
    assert np.all(h[:, 0] == 0) and np.all(np.triu(g, 1) == 0)


def test_degree_one_is_the_tilted_dipole(rng):
    r, th, ph = _points(rng, 500)
    t, p = np.radians(th), np.radians(ph)
    R = np.stack([r * np.sin(t) * np.cos(p), r * np.sin(t) * np.sin(p), r * np.cos(t)], axis=-1)
    years = rng.uniform(1900.0, 2030.0, 500)
    closed = dipole_ecef(R, years)
    series = igrf_ecef(R, years, degree=1)
    assert np.allclose(series, closed, rtol=0, atol=1e-12 * np.abs(closed).max())
    # closed form written out here: B = (a/r)^3 [3 (d.u) u - d], d = (g11, h11, g10) in 2025
    g, h = igrf_coefficients().at(2025.0)
    d = np.array([g[1, 1], h[1, 1], g[1, 0]]) * 1e-9
    u = R / r[:, None]
    mine = (6371.2e3 / r[:, None]) ** 3 * (3 * (u @ d)[:, None] * u - d)
    assert np.allclose(dipole_ecef(R, 2025.0), mine, rtol=0, atol=1e-14 * np.abs(mine).max())
    p = dipole_parameters(2025.0)
    assert p["moment_Wbm"] == pytest.approx(np.linalg.norm(d) * 6371.2e3 ** 3)
    # north geomagnetic pole 2025 from IGRF-14: about 80.8 N, 72.8 W
    assert p["pole_latitude_deg"] == pytest.approx(80.8, abs=0.05)
    assert p["pole_longitude_deg"] == pytest.approx(-72.8, abs=0.05)


def test_ecef_and_geocentric_components_agree(rng):
    r, th, ph = _points(rng, 200)
    t, p = np.radians(th), np.radians(ph)
    R = np.stack([r * np.sin(t) * np.cos(p), r * np.sin(t) * np.sin(p), r * np.cos(t)], axis=-1)
    rtp = igrf_geocentric(r, th, ph, 2026.3)
    ned = igrf_geocentric(r, th, ph, 2026.3, components="ned")
    assert np.array_equal(ned, np.stack([-rtp[:, 1], rtp[:, 2], -rtp[:, 0]], axis=-1))
    e_r = R / r[:, None]
    e_t = np.stack([np.cos(t) * np.cos(p), np.cos(t) * np.sin(p), -np.sin(t)], axis=-1)
    e_p = np.stack([-np.sin(p), np.cos(p), np.zeros_like(p)], axis=-1)
    ecef = igrf_ecef(R, 2026.3)
    for k, e in enumerate((e_r, e_t, e_p)):
        assert np.allclose(np.sum(ecef * e, axis=-1), rtp[:, k], rtol=0, atol=1e-15)


def test_poles_are_finite_and_continuous():
    b_pole = igrf_ecef([[0.0, 0.0, 7e6], [0.0, 0.0, -7e6]], 2026.0)
    eps = 7e6 * 1e-9
    b_near = igrf_ecef([[eps, 0.0, 7e6], [0.0, eps, -7e6]], 2026.0)
    assert np.all(np.isfinite(b_pole))
    assert np.allclose(b_pole, b_near, rtol=0, atol=1e-8 * np.abs(b_pole).max())


def test_batches_chunks_and_dates_are_consistent(rng, monkeypatch):
    r, th, ph = _points(rng, 1200)
    years = np.where(rng.random(1200) < 0.5, rng.uniform(2021, 2024.9, 1200),
                     rng.uniform(2025, 2030, 1200))                    # two intervals
    batch = igrf_geocentric(r, th, ph, years)
    one = np.array([igrf_geocentric(r[k], th[k], ph[k], years[k]) for k in range(0, 1200, 97)])
    assert np.allclose(batch[::97], one, rtol=1e-13, atol=0)
    monkeypatch.setattr(ig, "_CHUNK", 7)                               # blocks of 7 points
    assert np.allclose(igrf_geocentric(r, th, ph, years), batch, rtol=1e-14, atol=0)
    assert igrf_geocentric(r.reshape(30, 40), th.reshape(30, 40), ph.reshape(30, 40),
                           2026.0).shape == (30, 40, 3)


def test_bad_inputs_raise():
    with pytest.raises(rm.InputError, match="1900--2030"):
        igrf_geocentric(7e6, 90.0, 0.0, 2031.0)
    with pytest.raises(rm.InputError, match="1900--2030"):
        igrf_ecef([7e6, 0.0, 0.0], np.array(1899.5))
    for deg in (0, 14, 2.0, True):
        with pytest.raises(rm.InputError, match="degree"):
            igrf_geocentric(7e6, 90.0, 0.0, 2026.0, degree=deg)
    with pytest.raises(rm.InputError, match="components"):
        igrf_geocentric(7e6, 90.0, 0.0, 2026.0, components="xyz")
    with pytest.raises(rm.InputError, match="r_m"):
        igrf_geocentric(-7e6, 90.0, 0.0, 2026.0)
    with pytest.raises(rm.InputError, match="r_ecef_m"):
        igrf_ecef([7e6, 0.0], 2026.0)
    with pytest.raises(rm.InputError, match="decimal_year"):
        igrf_geocentric(np.full(3, 7e6), 90.0, 0.0, [2026.0, 2026.1])
