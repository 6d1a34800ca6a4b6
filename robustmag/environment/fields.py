"""Field objects along a real orbit, in orbit axes: IGRF-14 and its tilted dipole.

Each object has the interface of the attitude loop's field (see
:class:`robustmag.model.field.DipoleField`): ``period_s`` (the orbit period [s]),
``__call__(t) -> (..., 3)`` the field [T] in orbit axes (LORF: x along track, y opposite the
orbit normal, z nadir) at ``t`` [s] from the mission's epoch, ``name``, ``to_dict()`` and
``periodic``. Unlike the package's dipole model these fields are **not periodic**: the Earth
turns under the orbit and the node drifts, so a Floquet certificate of a loop built on one of
them covers its first orbit only (docs/field.md).

Chain of frames at each time: orbit position (ECI) -> ECEF by GMST -> field in ECEF (IGRF-14 at
the date) -> back to ECI -> orbit axes.
"""

from __future__ import annotations

import collections

import numpy as np

from ..errors import InputError
from .igrf import IGRF_MAX_DEGREE, _check_degree, dipole_ecef, igrf_coefficients, igrf_ecef
from .orbit import CircularOrbit, TLEOrbit, eci_to_ecef, orbit_for
from .time import decimal_year

__all__ = ["IGRFField", "TabulatedField", "TiltedDipoleField"]

_CACHE_SIZE = 8                  # evaluations kept per field object
_CACHE_MAX_TIMES = 200_000       # larger time grids are evaluated but not kept


def _orbit_of(source):
    if isinstance(source, (CircularOrbit, TLEOrbit)):
        return source
    if hasattr(source, "orbit") and hasattr(source, "spacecraft"):
        return orbit_for(source)
    raise InputError(f"source: expected a Mission or an orbit (CircularOrbit, TLEOrbit), got "
                     f"{type(source).__name__}", "source")


class _OrbitField:
    """Common part: the frame chain along the orbit and a small cache of evaluations."""

    name = "orbit-field"
    periodic = False

    def __init__(self, source, coefficients=None):
        self.orbit = _orbit_of(source)
        self.coefficients = igrf_coefficients() if coefficients is None else coefficients
        self._cache: collections.OrderedDict = collections.OrderedDict()

    @property
    def period_s(self) -> float:
        """The orbit period [s] (time between ascending nodes of the circular orbit)."""
        return float(self.orbit.period_s)

    def _b_ecef(self, r_ecef_m, year):           # pragma: no cover - defined by subclasses
        raise NotImplementedError

    def _evaluate(self, t):
        flat = t.ravel()
        jd = self.orbit.julian_date(flat)
        r_eci, v_eci = self.orbit.state(flat)
        R = eci_to_ecef(jd)                                               # ECI -> ECEF
        r_ecef = np.einsum("nij,nj->ni", R, r_eci)
        b_ecef = self._b_ecef(r_ecef, decimal_year(jd))
        b_eci = np.einsum("nji,nj->ni", R, b_ecef)
        b_orbit = np.einsum("nij,nj->ni", self.orbit.frame(flat), b_eci)
        return b_orbit.reshape(t.shape + (3,))

    def __call__(self, t) -> np.ndarray:
        """The field [T] in orbit axes at ``t`` [s from the epoch], shape ``t.shape + (3,)``.

        Exact (no interpolation). The last few evaluations (of up to 200 000 times) are cached
        by the bytes of ``t``, so that repeated calls on the same time grid cost one evaluation.
        """
        t = np.asarray(t, dtype=float)
        if not np.all(np.isfinite(t)):
            raise InputError("t: expected finite times [s from the epoch], got NaN or inf", "t")
        if t.size > _CACHE_MAX_TIMES:
            return self._evaluate(t)
        key = (t.shape, t.tobytes())
        hit = self._cache.get(key)
        if hit is None:
            hit = self._evaluate(t)
            hit.setflags(write=False)
            self._cache[key] = hit
            if len(self._cache) > _CACHE_SIZE:
                self._cache.popitem(last=False)
        else:
            self._cache.move_to_end(key)
        return hit.copy()

    def b_ecef(self, t) -> np.ndarray:
        """The field [T] in ECEF components at the orbit's positions at ``t`` [s]."""
        t = np.asarray(t, dtype=float)
        jd = self.orbit.julian_date(t.ravel())
        r_ecef = np.einsum("nij,nj->ni", eci_to_ecef(jd), self.orbit.position(t.ravel()))
        return self._b_ecef(r_ecef, decimal_year(jd)).reshape(t.shape + (3,))

    def table(self, t_s) -> "TabulatedField":
        """The field tabulated on the grid ``t_s`` [s] and interpolated by a cubic spline.

        Parameters
        ----------
        t_s : array_like (n,)
            Increasing times [s from the epoch], n >= 4. A step of 10 s keeps the spline's
            relative error near 1e-6 for IGRF to degree 13 in LEO.

        Returns
        -------
        TabulatedField
            A field object with the same interface, defined on ``[t_s[0], t_s[-1]]``.
        """
        return TabulatedField(t_s, self(t_s), self.period_s, source=self.to_dict())

    def _dict(self, **extra) -> dict:
        return {"model": self.name, **extra, "orbit": self.orbit.to_dict(),
                "coefficients": f"IGRF-14 ({self.coefficients.source})", "periodic": False,
                "period_s": self.period_s}


class IGRFField(_OrbitField):
    """IGRF-14 to a chosen degree along a real orbit, in orbit axes.

    Parameters
    ----------
    source : Mission or CircularOrbit or TLEOrbit
        A mission (its orbit: :func:`robustmag.environment.orbit.orbit_for`) or an orbit.
    degree : int
        Largest spherical-harmonic degree, 1..13 (default 13).
    coefficients : IGRFCoefficients, optional
        Default: IGRF-14, loaded once per process.

    Notes
    -----
    The coefficients are interpolated linearly in the decimal year of each time (exactly, by
    the decomposition ``B = B(g_k) + (y - y_k) B(g_dot_k)`` of the linear model); the field is
    evaluated by :func:`robustmag.environment.igrf.igrf_ecef`.
    """

    name = "igrf"

    def __init__(self, source, degree: int = IGRF_MAX_DEGREE, *, coefficients=None):
        super().__init__(source, coefficients)
        self.degree = _check_degree(degree)

    def _b_ecef(self, r_ecef_m, year):
        return igrf_ecef(r_ecef_m, year, degree=self.degree, coefficients=self.coefficients)

    def to_dict(self) -> dict:
        return self._dict(degree=self.degree)

    def __repr__(self) -> str:
        return f"IGRFField(degree={self.degree}, orbit={self.orbit!r}, period_s={self.period_s:.6g})"


class TiltedDipoleField(_OrbitField):
    """IGRF-14's degree-1 field -- a tilted dipole at the Earth's centre, turning with the Earth.

    Evaluated in closed form (:func:`robustmag.environment.igrf.dipole_ecef`) from g10, g11, h11
    at each date. Its strength (``B0 a^3`` = 7.69e15 Wb m in 2025) is IGRF's, not the mission's
    ``field_dipole_Wbm``.

    Parameters
    ----------
    source : Mission or CircularOrbit or TLEOrbit
        A mission or an orbit.
    coefficients : IGRFCoefficients, optional
        Default: IGRF-14.
    """

    name = "tilted-dipole"

    def __init__(self, source, *, coefficients=None):
        super().__init__(source, coefficients)

    def _b_ecef(self, r_ecef_m, year):
        return dipole_ecef(r_ecef_m, year, coefficients=self.coefficients)

    def to_dict(self) -> dict:
        return self._dict(degree=1)

    def __repr__(self) -> str:
        return f"TiltedDipoleField(orbit={self.orbit!r}, period_s={self.period_s:.6g})"


class TabulatedField:
    """A field tabulated along the orbit and interpolated by a cubic spline (same interface).

    Parameters
    ----------
    t_s : array_like (n,)
        Increasing times [s], n >= 4.
    b_T : array_like (n, 3)
        The field at ``t_s`` [T], orbit axes.
    period_s : float
        Orbit period [s] reported as the field's period.
    source : dict, optional
        ``to_dict()`` of the tabulated field (recorded in :meth:`to_dict`).
    """

    periodic = False

    def __init__(self, t_s, b_T, period_s: float, source: dict | None = None):
        from scipy.interpolate import CubicSpline

        t = np.asarray(t_s, dtype=float)
        b = np.asarray(b_T, dtype=float)
        if t.ndim != 1 or t.size < 4 or not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
            raise InputError(f"t_s: expected at least 4 increasing finite times [s], got shape "
                             f"{t.shape}", "t_s")
        if b.shape != t.shape + (3,) or not np.all(np.isfinite(b)):
            raise InputError(f"b_T: expected finite values of shape {t.shape + (3,)} [T], got "
                             f"shape {b.shape}", "b_T")
        self.t_s = t
        self.source = dict(source or {})
        self.name = f"{self.source.get('model', 'field')}-table"
        self._period_s = float(period_s)
        self._spline = CubicSpline(t, b, axis=0)

    @property
    def period_s(self) -> float:
        return self._period_s

    def __call__(self, t) -> np.ndarray:
        """The interpolated field [T] in orbit axes, ``t.shape + (3,)``; t within the table."""
        t = np.asarray(t, dtype=float)
        lo, hi = self.t_s[0], self.t_s[-1]
        if not np.all(np.isfinite(t)) or (t.size and (t.min() < lo or t.max() > hi)):
            raise InputError(f"t: expected times within the table [{lo:g}, {hi:g}] s, got "
                             f"[{np.nanmin(t):g}, {np.nanmax(t):g}]; tabulate a longer span",
                             "t")
        return self._spline(t)

    def to_dict(self) -> dict:
        h = np.diff(self.t_s)
        return {"model": self.name, "source": self.source, "t_start_s": float(self.t_s[0]),
                "t_end_s": float(self.t_s[-1]), "points": int(self.t_s.size),
                "max_step_s": float(h.max()), "interpolation": "cubic spline",
                "periodic": False, "period_s": self.period_s}

    def __repr__(self) -> str:
        return (f"TabulatedField({self.name!r}, {self.t_s.size} points over "
                f"[{self.t_s[0]:g}, {self.t_s[-1]:g}] s)")
