"""The real field as an uncertainty: the family of periodic dipole fields fitted orbit by orbit.

The package's certificates and periodic designs need a periodic field. Along a real orbit the
geomagnetic field (IGRF-14, or its tilted dipole, rotating with the Earth) is not periodic, but
over each orbit it is close to the periodic dipole model (2.14) with some effective inclination
``xi``, phase ``eta`` and strength. :func:`field_family` fits those parameters orbit by orbit
(:func:`robustmag.model.field.fit_dipole_parameters`) over ``days`` days and returns their
ranges; the uncertainty set of a mission becomes *inertia box x field family*, which
:func:`robustmag.certify` and the periodic designs cover through :meth:`FieldFamily.fields`.
Theory: docs/field.md.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..mission import load_mission
from .field import DipoleField, field_for, fit_dipole_parameters

FAMILY_SETS = ("corners", "extremes", "fits", "center")


def _unwrap_deg(a):
    """Angles [deg] unwrapped around their circular mean (so a range is an interval)."""
    a = np.asarray(a, dtype=float)
    mean = math.degrees(math.atan2(np.sin(np.radians(a)).mean(), np.cos(np.radians(a)).mean()))
    return mean + (a - mean + 180.0) % 360.0 - 180.0


@dataclass(frozen=True)
class FieldFamily:
    """Ranges of the fitted periodic dipole parameters over a stretch of real orbits.

    Attributes
    ----------
    orbit_starts_s : ndarray (n,)
        Start of every fitted orbit [s from the epoch] (ascending nodes).
    xi_deg, eta_deg, strength_T : ndarray (n,)
        Fitted effective inclination and phase [deg] (phase unwrapped around its mean) and
        strength [T] of each orbit.
    residual_rms : ndarray (n,)
        RMS residual of each fit relative to the RMS field.
    rate_rad_s : float
        Orbit rate of the fitted fields.
    model : str
        The field that was fitted (``"igrf"``, ``"tilted-dipole"``).
    inputs : dict
        Mission, days, model, samples: everything to reproduce it.
    """

    orbit_starts_s: np.ndarray
    xi_deg: np.ndarray
    eta_deg: np.ndarray
    strength_T: np.ndarray
    residual_rms: np.ndarray
    rate_rad_s: float
    model: str
    inputs: dict

    @property
    def ranges(self) -> dict:
        """``{"xi_deg": (lo, hi), "eta_deg": (lo, hi), "strength_T": (lo, hi)}``."""
        return {k: (float(getattr(self, k).min()), float(getattr(self, k).max()))
                for k in ("xi_deg", "eta_deg", "strength_T")}

    def fields(self, which: str = "corners") -> list:
        """Periodic :class:`DipoleField` members of the family.

        ``"corners"``: the 8 corners of the parameter box; ``"extremes"``: the centre and the
        two ends of each range (7 fields); ``"fits"``: the fitted field of every orbit;
        ``"center"``: the mid-range field.
        """
        if which not in FAMILY_SETS:
            raise InputError(f"which: expected one of {FAMILY_SETS}, got {which!r}", "which")
        r = self.ranges
        mid = {k: 0.5 * (lo + hi) for k, (lo, hi) in r.items()}

        def make(xi, eta, s):
            return DipoleField(self.rate_rad_s, s, xi, eta)
        if which == "fits":
            return [make(x, e, s) for x, e, s in zip(self.xi_deg, self.eta_deg, self.strength_T)]
        if which == "center":
            return [make(mid["xi_deg"], mid["eta_deg"], mid["strength_T"])]
        if which == "corners":
            return [make(x, e, s) for x, e, s in itertools.product(r["xi_deg"], r["eta_deg"],
                                                                     r["strength_T"])]
        out = [make(mid["xi_deg"], mid["eta_deg"], mid["strength_T"])]
        for key in ("xi_deg", "eta_deg", "strength_T"):
            for end in r[key]:
                p = dict(mid, **{key: end})
                out.append(make(p["xi_deg"], p["eta_deg"], p["strength_T"]))
        return out

    def to_dict(self) -> dict:
        return {"model": self.model, "rate_rad_s": self.rate_rad_s, "ranges": self.ranges,
                "orbit_starts_s": self.orbit_starts_s.tolist(), "xi_deg": self.xi_deg.tolist(),
                "eta_deg": self.eta_deg.tolist(), "strength_T": self.strength_T.tolist(),
                "residual_rms": self.residual_rms.tolist(), "inputs": dict(self.inputs)}

    def __repr__(self) -> str:
        r = self.ranges
        return (f"FieldFamily({self.model}, {len(self.xi_deg)} orbits: xi {r['xi_deg'][0]:.2f}.."
                f"{r['xi_deg'][1]:.2f} deg, eta {r['eta_deg'][0]:.2f}..{r['eta_deg'][1]:.2f} deg, "
                f"strength {r['strength_T'][0]:.4g}..{r['strength_T'][1]:.4g} T)")


def field_family(mission, days: float = 1.0, *, model: str | None = None,
                 samples: int = 360) -> FieldFamily:
    """Fit the periodic dipole model orbit by orbit along the mission's real field.

    Parameters
    ----------
    mission : Mission or str
    days : float
        Length of the stretch of orbits [days] from the mission's epoch (> 0, <= 366); every
        complete orbit in it is fitted.
    model : {"igrf", "tilted-dipole"}, optional
        The field to fit; default the mission's ``[field] model``, or ``"igrf"`` if that is the
        periodic ``"dipole"`` (whose family is one point).
    samples : int
        Field samples per orbit of the least-squares fit.

    Returns
    -------
    FieldFamily
    """
    mission = load_mission(mission)
    if isinstance(days, bool) or not isinstance(days, (int, float)) or not math.isfinite(days) \
            or not 0 < days <= 366:
        raise InputError(f"days: expected a number of days in (0, 366], got {days!r}", "days")
    if model is None:
        model = mission.field.model if mission.field.model != "dipole" else "igrf"
    if model not in ("igrf", "tilted-dipole"):
        raise InputError(f"model: expected 'igrf' or 'tilted-dipole' (the real fields), got "
                         f"{model!r}", "model")
    fld = field_for(mission, model)
    T = mission.orbit.period_s
    n = int(math.floor(days * 86400.0 / T + 1e-9))
    if n < 1:
        raise InputError(f"days: {days} days hold no complete orbit (T = {T:.1f} s)", "days")
    starts = np.arange(n) * T
    fits = [fit_dipole_parameters(fld, float(t0), T, samples=samples) for t0 in starts]
    xi = np.array([f.xi_deg for f in fits])
    eta = _unwrap_deg([f.eta_deg for f in fits])
    s = np.array([f.strength_T for f in fits])
    res = np.array([f.relative_residual for f in fits])
    return FieldFamily(orbit_starts_s=starts, xi_deg=xi, eta_deg=eta, strength_T=s,
                       residual_rms=res, rate_rad_s=2 * math.pi / T, model=model,
                       inputs={"mission": mission.name, "mission_digest": mission.digest(),
                               "days": float(days), "model": model, "samples": int(samples),
                               "epoch": mission.orbit.epoch})
