"""Time scales: Julian dates, GMST (IAU-82) and the Sun against published examples."""

import datetime as dt

import numpy as np
import pytest

import robustmag as rm
from robustmag.environment.time import (decimal_year, epoch_iso, gmst_rad, julian_date,
                                        julian_date_parts, parse_epoch, sun_position)

# A float64 Julian date (~2.4e6 days) resolves 4e-10 day, i.e. 1.6e-7 deg of sidereal angle:
# GMST checks are held to 1e-6 deg, below every printed digit that matters here.
GMST_TOL_DEG = 1e-6
# The Astronomical Almanac states 0.01 deg for its low-precision Sun (1950-2050).
SUN_TOL_DEG = 0.01


def test_julian_dates_of_known_epochs():
    assert julian_date("2000-01-01T12:00:00") == 2451545.0              # J2000.0
    # Vallado (2013) example 3-4: 1996 October 26, 14:20 UT -> JD 2450383.09722222
    assert julian_date("1996-10-26T14:20:00") == pytest.approx(2450383.09722222, abs=1e-8)
    jd0, fr = julian_date_parts("2026-01-01T06:00:00")
    assert jd0 == 2461041.5 and fr == 0.25
    t = np.array([0.0, 86400.0, -43200.0])
    assert np.allclose(julian_date("2026-01-01T00:00:00", t), 2461041.5 + t / 86400, rtol=0, atol=1e-9)


def test_gmst_vallado_example():
    # Vallado (2013) example 3-5: 1992 August 20, 12:14 UT1 -> GMST = 152.578787810 deg
    g = np.rad2deg(gmst_rad(julian_date("1992-08-20T12:14:00")))
    assert g == pytest.approx(152.578787810, abs=GMST_TOL_DEG)


def test_gmst_meeus_examples():
    # Meeus, Astronomical Algorithms (2nd ed.), examples 12.a and 12.b (1987 April 10):
    # 0h UT -> 13h10m46.3668s; 19h21m00s UT -> 8h34m57.0896s (printed to 1e-4 s = 4e-7 deg)
    for epoch, (h, m, s) in (("1987-04-10T00:00:00", (13, 10, 46.3668)),
                             ("1987-04-10T19:21:00", (8, 34, 57.0896))):
        expected = 15.0 * (h + m / 60 + s / 3600)
        assert np.rad2deg(gmst_rad(julian_date(epoch))) == pytest.approx(expected, abs=GMST_TOL_DEG)


def test_gmst_advances_one_sidereal_turn_per_sidereal_day():
    jd = julian_date("2026-01-01T00:00:00", np.array([0.0, 86164.0905]))
    g = gmst_rad(jd)
    assert abs(np.rad2deg(g[1] - g[0])) < 1e-4                          # 360 deg later
    # vectorised and scalar agree
    assert gmst_rad(jd[1]) == pytest.approx(g[1], abs=1e-15)


def test_sun_meeus_example():
    # Meeus example 25.a (1992 October 13.0): apparent RA 13h13m31.4s = 198.38083 deg,
    # declination -7 deg 47' 06" = -7.78507 deg (from the full VSOP87 theory)
    ra, dec = sun_position(julian_date("1992-10-13T00:00:00"))
    assert np.rad2deg(ra) == pytest.approx(198.38083, abs=SUN_TOL_DEG)
    assert np.rad2deg(dec) == pytest.approx(-7.78507, abs=SUN_TOL_DEG)


def test_sun_at_the_2026_equinox_and_solstice():
    # USNO: March equinox 2026-03-20 14:46 UTC, June solstice 2026-06-21 08:24 UTC
    ra, dec = sun_position(julian_date("2026-03-20T14:46:00"))
    assert min(np.rad2deg(ra), 360 - np.rad2deg(ra)) < SUN_TOL_DEG and abs(np.rad2deg(dec)) < SUN_TOL_DEG
    ra, dec = sun_position(julian_date("2026-06-21T08:24:00"))
    assert np.rad2deg(ra) == pytest.approx(90.0, abs=SUN_TOL_DEG)
    assert np.rad2deg(dec) == pytest.approx(23.4362, abs=SUN_TOL_DEG)   # the obliquity of 2026


def test_decimal_year():
    assert decimal_year(julian_date("2026-01-01T00:00:00")) == 2026.0
    assert decimal_year(julian_date("2024-07-02T00:00:00")) == pytest.approx(2024 + 183 / 366)
    assert decimal_year(julian_date("2025-07-02T12:00:00")) == pytest.approx(2025 + 182.5 / 365)
    y = decimal_year(julian_date("2025-12-31T23:59:59", np.array([0.0, 1.0, 2.0])))
    assert y[1] == 2026.0 and y[0] < 2026.0 < y[2]


def test_epoch_parsing_and_errors():
    ref = parse_epoch("2026-01-01T00:00:00")
    assert ref.tzinfo is not None and ref.utcoffset() == dt.timedelta(0)
    assert parse_epoch("2026-01-01T02:00:00+02:00") == ref
    assert parse_epoch("2026-01-01T00:00:00Z") == ref
    assert parse_epoch(dt.datetime(2026, 1, 1)) == ref
    assert epoch_iso("2026-01-01T02:00:00+02:00") == "2026-01-01T00:00:00"
    for bad in ("2026-13-01T00:00:00", "yesterday", 2026, "1700-01-01T00:00:00"):
        with pytest.raises(rm.InputError, match="epoch") as exc:
            parse_epoch(bad)
        assert exc.value.field == "epoch"
