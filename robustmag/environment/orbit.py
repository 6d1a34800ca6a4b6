"""Orbits in the inertial frame: a circular orbit with J2 nodal drift, or a TLE through SGP4.

Frames (docs/field.md):

* **ECI** -- the true equator and mean equinox of date (TEME, the frame of SGP4 and of the
  Sun's low-precision right ascension); x toward the mean equinox, z along the Earth's axis.
* **ECEF** -- Earth-fixed: ``r_ecef = R3(GMST) r_eci`` (IAU-82 GMST, polar motion ignored).
* **orbit axes (LORF)** -- the package's orbit frame (thesis section 2.2, see
  docs/references.md): z toward the Earth's centre (nadir), y opposite the orbit normal
  ``h = r x v``, x = y x z along track (the velocity direction of a circular orbit).

Times ``t_s`` are seconds from the orbit's epoch (UTC).
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import InputError
from ..mission import check_tle
from .time import SECONDS_PER_DAY, epoch_iso, gmst_rad, julian_date_parts, sun_position

__all__ = ["CircularOrbit", "J2", "J2_RADIUS_M", "SIDEREAL_YEAR_RATE_RAD_S", "TLEOrbit",
           "eci_to_ecef", "orbit_for", "orbit_frame", "raan_from_ltan_deg",
           "sun_synchronous_inclination_deg"]

J2 = 1.08262668e-3
"""Earth's second zonal harmonic (EGM96/WGS84 value), referred to :data:`J2_RADIUS_M`."""

J2_RADIUS_M = 6378137.0
"""Equatorial radius that J2 is referred to [m] (WGS84)."""

SIDEREAL_YEAR_RATE_RAD_S = 2 * math.pi / (365.2421897 * SECONDS_PER_DAY)
"""Mean rate of the Sun's right ascension, 360 deg per tropical year (0.98565 deg/day) [rad/s]."""


def _times(t_s) -> np.ndarray:
    t = np.asarray(t_s, dtype=float)
    if not np.all(np.isfinite(t)):
        raise InputError("t_s: expected finite times [s from the epoch], got NaN or inf", "t_s")
    return t


def _rot3(angle):
    """R3(angle) matrices (..., 3, 3): frame rotation about z, ``v' = R3 v``."""
    c, s = np.cos(angle), np.sin(angle)
    R = np.zeros(np.shape(angle) + (3, 3))
    R[..., 0, 0], R[..., 0, 1] = c, s
    R[..., 1, 0], R[..., 1, 1] = -s, c
    R[..., 2, 2] = 1.0
    return R


def orbit_frame(r_eci, v_eci) -> np.ndarray:
    """Rotation matrices ECI -> orbit axes (LORF) from position and velocity.

    Parameters
    ----------
    r_eci, v_eci : array_like (..., 3)
        Position [m] and velocity [m/s], ECI.

    Returns
    -------
    ndarray (..., 3, 3)
        ``C`` with rows the orbit axes in ECI: ``b_orbit = C @ b_eci``. z = -r/|r| (nadir),
        y = -h/|h| with ``h = r x v`` (opposite the orbit normal), x = y x z (along track).
    """
    r = np.asarray(r_eci, dtype=float)
    v = np.asarray(v_eci, dtype=float)
    z = -r / np.linalg.norm(r, axis=-1, keepdims=True)
    h = np.cross(r, v)
    y = -h / np.linalg.norm(h, axis=-1, keepdims=True)
    x = np.cross(y, z)
    return np.stack([x, y, z], axis=-2)


def eci_to_ecef(jd_ut1) -> np.ndarray:
    """Rotation matrices ECI -> ECEF, ``R3(GMST)`` (..., 3, 3), at Julian dates ``jd_ut1``."""
    return _rot3(gmst_rad(jd_ut1))


def raan_from_ltan_deg(epoch, ltan_h: float) -> float:
    """RAAN [deg, in [0, 360)] of an orbit whose ascending node is at local time ``ltan_h`` at ``epoch``.

    ``RAAN = alpha_sun + (LTAN - 12 h) 15 deg/h`` with the Sun's apparent right ascension
    (:func:`robustmag.environment.time.sun_position`): LTAN is the apparent solar time at the
    node (the mean solar time differs by the equation of time, up to 16 min over the year).
    """
    jd0, fr = julian_date_parts(epoch)
    ra, _ = sun_position(jd0 + fr)
    return float(np.mod(np.rad2deg(ra) + (float(ltan_h) - 12.0) * 15.0, 360.0))


def sun_synchronous_inclination_deg(radius_m: float, mu_m3s2: float = 3.986004418e14) -> float:
    """Inclination [deg] whose J2 nodal drift equals the Sun's mean motion, circular orbit.

    ``cos i = -rho_dot / (1.5 n J2 (R/a)^2)`` with ``rho_dot`` = 360 deg per tropical year and
    ``n = sqrt(mu / a^3)``. Raises :class:`InputError` when no such inclination exists
    (``a`` above about 12350 km).
    """
    n = math.sqrt(mu_m3s2 / radius_m ** 3)
    c = -SIDEREAL_YEAR_RATE_RAD_S / (1.5 * n * J2 * (J2_RADIUS_M / radius_m) ** 2)
    if c < -1.0:
        raise InputError(f"radius_m: no sun-synchronous circular orbit at a = {radius_m:g} m "
                         "(the J2 drift is too slow); expected a below about 12350 km", "radius_m")
    return math.degrees(math.acos(c))


class CircularOrbit:
    """A circular orbit with the secular J2 drift of its node.

    Parameters
    ----------
    radius_m : float
        Orbit radius a [m].
    inclination_deg : float
        Inclination to the equator of date [deg].
    raan_deg : float
        Right ascension of the ascending node at the epoch [deg], ECI.
    epoch : str or datetime.datetime
        Epoch (UTC), the origin of ``t_s``.
    mu_m3s2 : float
        Gravitational parameter [m^3/s^2]; the mean motion is ``n = sqrt(mu / a^3)``.
    arg_latitude_deg : float
        Argument of latitude u at the epoch [deg] (0: the epoch is at an ascending node).
    j2_nodal_drift : bool
        Apply the secular J2 drift of the node (default True).
    j2_argument_rate : bool
        Apply the J2 correction of the argument-of-latitude rate (default False: ``u_dot = n``).

    Notes
    -----
    ``u(t) = u0 + u_dot t`` and ``Omega(t) = Omega0 + Omega_dot t`` with the secular J2 rates of
    a circular orbit (Vallado 2013, chapter 9, with e = 0 and the mean a taken as the radius):

    ``Omega_dot = -1.5 n J2 (R/a)^2 cos i``,
    ``u_dot = n [1 + 0.75 J2 (R/a)^2 (8 cos^2 i - 2)]`` (argument of perigee plus mean anomaly).

    By default ``u_dot = n``: the mission's period ``2 pi / n`` is then the time between
    ascending nodes (the draconitic period), as in the package's periodic model (2.14). The J2
    correction shortens GOCE's rate by 0.14 % (0.5 deg per orbit); a real orbit with the
    mission's nodal period has a mean radius about 6 km smaller, below the accuracy of the
    mission's altitude.
    """

    def __init__(self, radius_m: float, inclination_deg: float, raan_deg: float, epoch,
                 mu_m3s2: float = 3.986004418e14, arg_latitude_deg: float = 0.0, *,
                 j2_nodal_drift: bool = True, j2_argument_rate: bool = False):
        for name, v in (("radius_m", radius_m), ("inclination_deg", inclination_deg),
                        ("raan_deg", raan_deg), ("mu_m3s2", mu_m3s2),
                        ("arg_latitude_deg", arg_latitude_deg)):
            if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)) \
                    or not math.isfinite(v):
                raise InputError(f"{name}: expected a finite number, got {v!r}", name)
        if radius_m <= J2_RADIUS_M * 0.9 or mu_m3s2 <= 0:
            raise InputError(f"radius_m: expected an orbit radius above the Earth's surface [m], "
                             f"got {radius_m!r}", "radius_m")
        if not 0.0 <= inclination_deg <= 180.0:
            raise InputError(f"inclination_deg: expected a value in [0, 180], got {inclination_deg}",
                             "inclination_deg")
        self.radius_m = float(radius_m)
        self.inclination_deg = float(inclination_deg)
        self.raan_deg = float(raan_deg)
        self.epoch = epoch_iso(epoch)
        self.mu_m3s2 = float(mu_m3s2)
        self.arg_latitude_deg = float(arg_latitude_deg)
        self.j2_nodal_drift = bool(j2_nodal_drift)
        self.j2_argument_rate = bool(j2_argument_rate)
        n = math.sqrt(self.mu_m3s2 / self.radius_m ** 3)
        k = J2 * (J2_RADIUS_M / self.radius_m) ** 2
        ci = math.cos(math.radians(self.inclination_deg))
        self.mean_motion_rad_s = n
        self.raan_rate_rad_s = -1.5 * n * k * ci if self.j2_nodal_drift else 0.0
        self.arg_latitude_rate_rad_s = n * (1 + 0.75 * k * (8 * ci * ci - 2)) if self.j2_argument_rate else n
        self._jd = julian_date_parts(self.epoch)

    @classmethod
    def from_mission(cls, mission, *, j2_argument_rate: bool = False) -> "CircularOrbit":
        """The circular orbit of a :class:`~robustmag.mission.Mission`.

        Radius ``a0``, the mission's ``mu``, inclination, epoch, argument of latitude, and the
        RAAN at the epoch from ``raan_deg``, or from ``ltan_h`` (:func:`raan_from_ltan_deg`),
        or 0 when neither is given.
        """
        o = mission.orbit
        if o.raan_deg is not None:
            raan = o.raan_deg
        elif o.ltan_h is not None:
            raan = raan_from_ltan_deg(o.epoch, o.ltan_h)
        else:
            raan = 0.0
        return cls(o.radius_m, o.inclination_deg, raan, o.epoch, o.mu_earth_m3s2,
                   o.arg_latitude_deg, j2_argument_rate=j2_argument_rate)

    @property
    def period_s(self) -> float:
        """Time between ascending nodes ``2 pi / u_dot`` [s]."""
        return 2 * math.pi / self.arg_latitude_rate_rad_s

    def julian_date(self, t_s) -> np.ndarray:
        """Julian dates [day] (UTC) of the times ``t_s`` [s from the epoch]."""
        jd0, fr = self._jd
        return jd0 + (fr + _times(t_s) / SECONDS_PER_DAY)

    def angles(self, t_s):
        """Argument of latitude u and RAAN Omega [rad] at ``t_s`` [s], shaped like ``t_s``."""
        t = _times(t_s)
        u = math.radians(self.arg_latitude_deg) + self.arg_latitude_rate_rad_s * t
        raan = math.radians(self.raan_deg) + self.raan_rate_rad_s * t
        return u, raan

    def state(self, t_s):
        """Position [m] and velocity [m/s] in ECI, each ``t_s.shape + (3,)``.

        The velocity is the time derivative of the position, nodal drift included.
        """
        u, raan = self.angles(t_s)
        i = math.radians(self.inclination_deg)
        cu, su, cO, sO = np.cos(u), np.sin(u), np.cos(raan), np.sin(raan)
        ci, si = math.cos(i), math.sin(i)
        a = self.radius_m
        p = np.stack([cu * cO - su * ci * sO, cu * sO + su * ci * cO, su * si], axis=-1)
        q = np.stack([-su * cO - cu * ci * sO, -su * sO + cu * ci * cO, cu * si], axis=-1)
        r = a * p
        zxr = np.stack([-r[..., 1], r[..., 0], np.zeros_like(u)], axis=-1)
        v = a * self.arg_latitude_rate_rad_s * q + self.raan_rate_rad_s * zxr
        return r, v

    def position(self, t_s) -> np.ndarray:
        """Position [m] in ECI, ``t_s.shape + (3,)``."""
        return self.state(t_s)[0]

    def normal(self, t_s) -> np.ndarray:
        """Unit normal of the orbit plane (direction of ``r x v`` without the drift) in ECI."""
        _, raan = self.angles(t_s)
        i = math.radians(self.inclination_deg)
        return np.stack([math.sin(i) * np.sin(raan), -math.sin(i) * np.cos(raan),
                         np.full(np.shape(raan), math.cos(i))], axis=-1)

    def frame(self, t_s) -> np.ndarray:
        """Rotation matrices ECI -> orbit axes (LORF), ``t_s.shape + (3, 3)``.

        z nadir, y opposite the normal of the orbit plane, x = y x z along track (exactly the
        direction of the in-plane motion; the nodal drift adds 1e-4 of the speed across it).
        """
        r = self.position(t_s)
        z = -r / self.radius_m
        y = -self.normal(t_s)
        return np.stack([np.cross(y, z), y, z], axis=-2)

    def to_dict(self) -> dict:
        return {"kind": "circular", "radius_m": self.radius_m, "inclination_deg": self.inclination_deg,
                "raan_deg": self.raan_deg, "epoch": self.epoch, "mu_m3s2": self.mu_m3s2,
                "arg_latitude_deg": self.arg_latitude_deg, "j2_nodal_drift": self.j2_nodal_drift,
                "j2_argument_rate": self.j2_argument_rate,
                "raan_rate_deg_day": math.degrees(self.raan_rate_rad_s) * SECONDS_PER_DAY}

    def __repr__(self) -> str:
        return (f"CircularOrbit(radius_m={self.radius_m:.6g}, inclination_deg={self.inclination_deg:g}, "
                f"raan_deg={self.raan_deg:.6g}, epoch={self.epoch!r})")


class TLEOrbit:
    """An orbit from a two-line element set, propagated by SGP4 (WGS72 constants, as TLEs are).

    SGP4's TEME frame is taken as the package's ECI (true equator, mean equinox of date).

    Parameters
    ----------
    line1, line2 : str
        The two lines of the element set.
    epoch : str or datetime.datetime
        Origin of ``t_s`` (UTC); not the TLE's own epoch, which only sets the elements.
    """

    def __init__(self, line1: str, line2: str, epoch):
        self._sat = check_tle(line1, line2, "tle")
        self.lines = (line1, line2)
        self.epoch = epoch_iso(epoch)
        self._jd = julian_date_parts(self.epoch)
        self.mean_motion_rad_s = self._sat.no_kozai / 60.0
        self.inclination_deg = math.degrees(self._sat.inclo)

    @classmethod
    def from_mission(cls, mission) -> "TLEOrbit":
        o = mission.orbit
        return cls(o.tle[0], o.tle[1], o.epoch)

    @property
    def period_s(self) -> float:
        """Anomalistic period ``2 pi / n`` of the TLE's mean motion [s]."""
        return 2 * math.pi / self.mean_motion_rad_s

    def julian_date(self, t_s) -> np.ndarray:
        jd0, fr = self._jd
        return jd0 + (fr + _times(t_s) / SECONDS_PER_DAY)

    def state(self, t_s):
        """Position [m] and velocity [m/s] in ECI (TEME), each ``t_s.shape + (3,)``."""
        t = _times(t_s)
        jd0, fr = self._jd
        flat = t.ravel()
        err, r, v = self._sat.sgp4_array(np.full(flat.shape, jd0), fr + flat / SECONDS_PER_DAY)
        if np.any(err != 0):
            k = int(np.flatnonzero(err)[0])
            raise InputError(f"tle: SGP4 failed at t = {flat[k]:g} s (error {int(err[k])}: the "
                             "satellite decayed or the elements are out of their range); use "
                             "times closer to the TLE's epoch", "tle")
        return r.reshape(t.shape + (3,)) * 1e3, v.reshape(t.shape + (3,)) * 1e3

    def position(self, t_s) -> np.ndarray:
        return self.state(t_s)[0]

    def frame(self, t_s) -> np.ndarray:
        """Rotation matrices ECI -> orbit axes (LORF) from SGP4's position and velocity."""
        return orbit_frame(*self.state(t_s))

    def to_dict(self) -> dict:
        return {"kind": "tle", "lines": list(self.lines), "epoch": self.epoch}

    def __repr__(self) -> str:
        return f"TLEOrbit(satnum={self._sat.satnum_str!r}, epoch={self.epoch!r})"


def orbit_for(mission):
    """The orbit of a mission: a :class:`TLEOrbit` when ``[orbit] tle`` is given, else circular."""
    return TLEOrbit.from_mission(mission) if mission.orbit.tle is not None \
        else CircularOrbit.from_mission(mission)

