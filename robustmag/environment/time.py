"""Time scales for the space environment: epochs, Julian dates, sidereal time, the Sun, decimal years.

Every time is UTC; UT1 is taken equal to UTC (|UT1 - UTC| < 0.9 s, which moves the Earth's
rotation angle by less than 0.004 deg). Theory: docs/field.md.

References
----------
.. [Vallado2013] D. A. Vallado, *Fundamentals of Astrodynamics and Applications*, 4th ed.,
   Microcosm Press, 2013: Julian date (example 3-4), GMST IAU-82 (chapter 3, example 3-5).
.. [AA] *The Astronomical Almanac*, section C, "Low precision formulas for the Sun"
   (precision 0.01 deg between 1950 and 2050).
"""

from __future__ import annotations

import datetime as _dt
import math

import numpy as np

from ..errors import InputError
from ..mission import DEFAULT_EPOCH, epoch_text, parse_epoch_utc

__all__ = ["DEFAULT_EPOCH", "J2000_JD", "SECONDS_PER_DAY", "decimal_year", "epoch_iso",
           "gmst_rad", "julian_date", "julian_date_parts", "parse_epoch", "sun_position"]

J2000_JD = 2451545.0
"""Julian date of J2000.0 (2000-01-01 12:00 TT; used here on the UT1 scale) [day]."""

SECONDS_PER_DAY = 86400.0

_JD_OF_ORDINAL_0 = 1721424.5          # JD of 0001-01-01 00:00 is 1721425.5 and its ordinal is 1


def parse_epoch(epoch) -> _dt.datetime:
    """An epoch as an aware UTC :class:`datetime.datetime`.

    Parameters
    ----------
    epoch : str or datetime.datetime
        ISO-8601 date-time, e.g. ``"2026-01-01T00:00:00"`` (UTC when no offset is given; an offset
        such as ``"+02:00"`` or ``"Z"`` is converted to UTC), or a datetime (naive = UTC).

    Returns
    -------
    datetime.datetime
        The epoch in UTC (tzinfo = UTC).

    Raises
    ------
    InputError
        If the value is not an ISO-8601 date-time or lies outside the years 1800--2200.
    """
    return parse_epoch_utc(epoch, "epoch", error=InputError)


def epoch_iso(epoch) -> str:
    """The canonical ISO-8601 text of an epoch, UTC without offset: ``"2026-01-01T00:00:00"``."""
    return epoch_text(epoch, "epoch", error=InputError)


def julian_date_parts(epoch) -> tuple[float, float]:
    """Julian date of an epoch split as (midnight JD, fraction of the day) [day].

    The split keeps the full resolution of the time of day (as sgp4's ``jd, fr`` arguments).

    Parameters
    ----------
    epoch : str or datetime.datetime
        See :func:`parse_epoch`.

    Returns
    -------
    jd0 : float
        Julian date of 0 h UTC of the epoch's day (ends in .5) [day].
    fr : float
        Fraction of the day elapsed since 0 h UTC, in [0, 1).
    """
    d = parse_epoch(epoch)
    jd0 = d.date().toordinal() + _JD_OF_ORDINAL_0
    fr = (d.hour * 3600 + d.minute * 60 + d.second + d.microsecond * 1e-6) / SECONDS_PER_DAY
    return float(jd0), fr


def julian_date(epoch, t_s=0.0):
    """Julian date [day] (UTC, taken as UT1) of ``epoch + t_s``.

    Parameters
    ----------
    epoch : str or datetime.datetime
        See :func:`parse_epoch`.
    t_s : float or array_like, optional
        Seconds after the epoch.

    Returns
    -------
    float or ndarray
        Julian date [day], shaped like ``t_s``.
    """
    jd0, fr = julian_date_parts(epoch)
    t = np.asarray(t_s, dtype=float)
    out = jd0 + (fr + t / SECONDS_PER_DAY)
    return float(out) if out.ndim == 0 else out


def gmst_rad(jd_ut1):
    """Greenwich mean sidereal time, IAU-82 [rad], in [0, 2 pi).

    Parameters
    ----------
    jd_ut1 : float or array_like
        Julian date on the UT1 scale [day] (UTC is used for UT1 in this package).

    Returns
    -------
    float or ndarray
        GMST [rad], shaped like ``jd_ut1``.

    Notes
    -----
    The IAU-82 expression (Vallado 2013, chapter 3), with ``T`` the Julian centuries of UT1 from J2000:

    ``GMST = 67310.54841 s + (876600 h + 8640184.812866 s) T + 0.093104 s T^2 - 6.2e-6 s T^3``

    (240 s of time per degree). The day's part of ``876600 h T`` is a whole number of turns
    plus the fraction of the day, which is computed separately to keep full precision.
    """
    jd = np.asarray(jd_ut1, dtype=float)
    d = jd - J2000_JD
    T = d / 36525.0
    # 876600 h * T = 86400 s * 36525 * T = 86400 s * d: a multiple of 360 deg plus the day fraction
    frac = d - np.floor(d)
    sec = 67310.54841 + 86400.0 * frac + (8640184.812866 + (0.093104 - 6.2e-6 * T) * T) * T
    out = np.mod(np.deg2rad(sec / 240.0), 2.0 * math.pi)
    return float(out) if out.ndim == 0 else out


def sun_position(jd):
    """Apparent right ascension and declination of the Sun, low precision [rad].

    Parameters
    ----------
    jd : float or array_like
        Julian date [day] (UT; the 70 s difference to TT moves the Sun by 0.001 deg).

    Returns
    -------
    ra_rad : float or ndarray
        Right ascension [rad] in [0, 2 pi), of date (the frame the package calls ECI).
    dec_rad : float or ndarray
        Declination [rad].

    Notes
    -----
    The Astronomical Almanac's low-precision formulas (precision 0.01 deg for 1950--2050), with
    ``n = JD - 2451545.0``: mean longitude ``L = 280.460 + 0.9856474 n``, mean anomaly
    ``g = 357.528 + 0.9856003 n``, ecliptic longitude ``lambda = L + 1.915 sin g + 0.020 sin 2g``,
    obliquity ``epsilon = 23.439 - 0.0000004 n`` [deg];
    ``tan(alpha) = cos(epsilon) tan(lambda)``, ``sin(delta) = sin(epsilon) sin(lambda)``.
    """
    n = np.asarray(jd, dtype=float) - J2000_JD
    L = np.deg2rad(np.mod(280.460 + 0.9856474 * n, 360.0))
    g = np.deg2rad(np.mod(357.528 + 0.9856003 * n, 360.0))
    lam = L + np.deg2rad(1.915) * np.sin(g) + np.deg2rad(0.020) * np.sin(2 * g)
    eps = np.deg2rad(23.439 - 0.0000004 * n)
    ra = np.mod(np.arctan2(np.cos(eps) * np.sin(lam), np.cos(lam)), 2 * math.pi)
    dec = np.arcsin(np.sin(eps) * np.sin(lam))
    if ra.ndim == 0:
        return float(ra), float(dec)
    return ra, dec


def _jd_jan1(year: int) -> float:
    return _dt.date(int(year), 1, 1).toordinal() + _JD_OF_ORDINAL_0


def decimal_year(jd):
    """Decimal year of a Julian date (UTC), as IGRF's time argument.

    Parameters
    ----------
    jd : float or array_like
        Julian date [day] (UTC).

    Returns
    -------
    float or ndarray
        ``year + (JD - JD(1 January 0 h)) / (days in the year)``: 2026-01-01T00:00 is 2026.0,
        2024-07-02T00:00 (day 184 of a leap year) is 2024 + 183/366.
    """
    jd_arr = np.asarray(jd, dtype=float)
    if not np.all(np.isfinite(jd_arr)):
        raise InputError("jd: expected finite Julian dates, got NaN or inf", "jd")
    guess = np.floor(2000.0 + (jd_arr - 2451544.5) / 365.2425).astype(int)
    out = np.empty(jd_arr.shape)
    for y in np.unique(guess):
        for year in (int(y) - 1, int(y), int(y) + 1):
            j0, j1 = _jd_jan1(year), _jd_jan1(year + 1)
            sel = (guess == y) & (jd_arr >= j0) & (jd_arr < j1)
            out[sel] = year + (jd_arr[sel] - j0) / (j1 - j0)
    return float(out) if out.ndim == 0 else out
