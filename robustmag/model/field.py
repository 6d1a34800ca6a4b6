"""Geomagnetic field models of the loop, in orbit axes (LORF).

* :class:`DipoleField` -- the package's periodic model: a tilted dipole along a circular orbit,
  thesis eq. (2.14) (Introzzi 2010, see docs/references.md); theory: docs/model.md.
* :class:`~robustmag.environment.fields.TiltedDipoleField`,
  :class:`~robustmag.environment.fields.IGRFField` -- IGRF-14 (degree 1, or to degree 13) along
  the mission's real orbit, not periodic; theory: docs/field.md.

:func:`field_for` picks one from the mission's ``[field]`` section, :func:`field_along_orbit`
evaluates it, and :func:`fit_dipole_parameters` fits the periodic model (2.14) to any field over
one orbit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..environment.fields import IGRFField, TabulatedField, TiltedDipoleField
from ..errors import InputError
from ..mission import FIELD_MODELS

__all__ = ["DipoleField", "DipoleFit", "IGRFField", "TabulatedField", "TiltedDipoleField",
           "cross_track_offset", "field_along_orbit", "field_for", "field_orbit", "field_phase",
           "fit_dipole_parameters", "mirror_switched", "mission_field"]

#: Quadrature steps per orbit of :func:`cross_track_offset` (trapezoid rule).
CROSS_TRACK_STEPS = 576
#: The offset is clipped to +-this (a field far from any dipole cannot blow up the gain).
CROSS_TRACK_CLIP = 0.4


def field_phase(b) -> np.ndarray:
    """Phase of a field in orbit axes [rad, in [0, 2 pi)]: ``atan2(b_z / 2, b_x)``.

    In the aligned dipole field (:class:`DipoleField`, ``b = s [sin xi cos th, -cos xi,
    2 sin xi sin th]`` with ``th = w0 t - eta``) it is ``th`` itself for ``0 < xi < 180 deg``: the
    orbit phase from the field's node. A gain scheduled on it (``schedule="field"``) follows the
    phase of the field it measures rather than the clock.

    Parameters
    ----------
    b : array_like (..., 3)
        Field(s) in orbit axes [T].
    """
    b = np.asarray(b, dtype=float)
    return np.mod(np.arctan2(0.5 * b[..., 2], b[..., 0]), 2.0 * np.pi)


def cross_track_offset(field, t, xi0_deg: float, mirror_xi_deg=None) -> np.ndarray:
    """The field's cross-track offset ``sigma(t)`` at times ``t`` [s]: the orbit-averaged
    cross-track ratio minus that of a dipole of inclination ``xi0_deg``.

    ``sigma(t) = int_{t-T}^{t} -b_y ds / int_{t-T}^{t} sqrt(b_x^2 + b_z^2 / 4) ds - cot(xi0)``,
    clipped to ``+-CROSS_TRACK_CLIP``: over the last orbit ``T``, the field's component along
    ``-y`` (the orbit normal) against its in-plane amplitude. In the dipole field of inclination
    ``xi`` (:class:`DipoleField`: ``-b_y = s cos xi``, ``sqrt(b_x^2 + b_z^2/4) = s sin xi``) it
    is ``cot xi - cot xi0`` at every time (computed in closed form); along a real field it
    measures the effective inclination of the orbits just flown, a slowly varying signal
    (trapezoid rule on a grid of ``T / CROSS_TRACK_STEPS`` from the field's epoch, the end
    points interpolated). A gain corrected by it (``Design.cross_track_gains``) is the phase
    gain in the mission's dipole, where ``sigma = 0``.

    Parameters
    ----------
    field : field model
        ``period_s`` and ``__call__(t) -> (..., 3)`` [T] in orbit axes.
    t : float or array_like
        Times [s] of the field's clock.
    xi0_deg : float
        The reference inclination [deg], in (0, 180).
    mirror_xi_deg : float, optional
        The offset read by a gain with the half-orbit mirror switch at this inclination
        (``Design.mirror_xi_deg``): where the switch is on (the ratio ``r`` above
        ``cot(mirror_xi_deg)``) the gain acts as in the mirror image of the field, whose ratio
        is ``-r`` (the dipole of ``180 - xi``: ``cot(180 - xi) = -cot xi``), so the offset there
        is ``-r - cot(xi0)``. With the switch at 90 deg and ``xi0`` above 90 deg the offset is
        ``|cot xi0| - |r|``: largest in the orbits near 90 deg, 0 at ``xi0`` and at its mirror
        ``180 - xi0``, the same on both sides of the switch.
    """
    if mirror_xi_deg is not None:
        # r - cot(xi0) = s where the switch is off (exactly: 0 in the dipole of xi0), and
        # -r - cot(xi0) = -s - 2 cot(xi0) where it is on
        s = cross_track_offset(field, t, xi0_deg)
        s = np.where(mirror_switched(field, t, mirror_xi_deg),
                     -s - 2.0 / math.tan(math.radians(xi0_deg)), s)
        return np.clip(s, -CROSS_TRACK_CLIP, CROSS_TRACK_CLIP)
    t = np.asarray(t, dtype=float)
    c0 = 1.0 / math.tan(math.radians(xi0_deg))
    if isinstance(field, DipoleField):
        s = 1.0 / math.tan(math.radians(field.xi_deg)) - c0
        return np.full(t.shape, float(np.clip(s, -CROSS_TRACK_CLIP, CROSS_TRACK_CLIP)))
    if t.size == 0:
        return np.zeros(t.shape)
    T = float(field.period_s)
    h = T / CROSS_TRACK_STEPS
    k0 = math.floor((float(np.min(t)) - T) / h) - 1
    k1 = math.ceil(float(np.max(t)) / h) + 1
    g = np.arange(k0, k1 + 1) * h
    b = np.asarray(field(g), dtype=float).reshape(g.size, 3)
    num, den = -b[:, 1], np.sqrt(b[:, 0] ** 2 + 0.25 * b[:, 2] ** 2)
    cn = np.concatenate([[0.0], np.cumsum(0.5 * h * (num[1:] + num[:-1]))])
    cd = np.concatenate([[0.0], np.cumsum(0.5 * h * (den[1:] + den[:-1]))])
    # the integrands are linear between grid points in the trapezoid rule: cumulative sums are
    # interpolated exactly (quadratically) at the end points
    a = _cumulative_at(t, g, num, cn) - _cumulative_at(t - T, g, num, cn)
    d = _cumulative_at(t, g, den, cd) - _cumulative_at(t - T, g, den, cd)
    return np.clip(a / d - c0, -CROSS_TRACK_CLIP, CROSS_TRACK_CLIP)


def mirror_switched(field, t, mirror_xi_deg: float) -> np.ndarray:
    """Whether the half-orbit mirror switch at ``mirror_xi_deg`` is on at times ``t`` (bool
    array): the field's effective inclination below it, :func:`cross_track_offset` against it
    > 0 (``Design.mirror_xi_deg``, :meth:`~robustmag.model.loop.PeriodicLoop.mirrored`)."""
    return np.asarray(cross_track_offset(field, t, mirror_xi_deg)) > 0.0


def _cumulative_at(t, g, f, cf):
    """Integral from ``g[0]`` to ``t`` of the piecewise linear interpolant of ``f`` on ``g``."""
    h = g[1] - g[0]
    i = np.clip(np.floor((t - g[0]) / h).astype(int), 0, g.size - 2)
    u = t - g[i]
    slope = (f[i + 1] - f[i]) / h
    return cf[i] + f[i] * u + 0.5 * slope * u * u


def field_orbit(t, rate_rad_s: float, strength_T: float, xi_deg: float, eta_deg: float = 0.0) -> np.ndarray:
    """Field vector b(t) in orbit axes (LORF: x along track, y opposite the orbit normal, z nadir).

    Parameters
    ----------
    t : float or array_like
        Time since the ascending node [s].
    rate_rad_s : float
        Orbit rate omega0 [rad/s].
    strength_T : float
        mu_m / a0^3 [T].
    xi_deg, eta_deg : float
        Inclination to the geomagnetic equator and node offset [deg].

    Returns
    -------
    ndarray, shape t.shape + (3,)
        b(t) [T].

    Notes
    -----
    Thesis eq. (2.14): ``b = (mu_m/a0^3) [sin xi cos(w0 t - eta), -cos xi, 2 sin xi sin(w0 t - eta)]``
    (the thesis's (2.15) has a typo in the third component, see docs/model.md).
    """
    t = np.asarray(t, dtype=float)
    xi = np.deg2rad(xi_deg)
    arg = rate_rad_s * t - np.deg2rad(eta_deg)
    out = np.empty(t.shape + (3,))
    out[..., 0] = np.sin(xi) * np.cos(arg)
    out[..., 1] = -np.cos(xi)
    out[..., 2] = 2.0 * np.sin(xi) * np.sin(arg)
    return strength_T * out


def mission_field(mission, t) -> np.ndarray:
    """b(t) in orbit axes [T] for a :class:`~robustmag.mission.Mission`."""
    o = mission.orbit
    return field_orbit(t, o.rate_rad_s, o.field_strength_T, o.xi_deg, o.eta_deg)


class DipoleField:
    """The package's periodic field model: a tilted dipole along a circular orbit, in orbit axes.

    Any object with the same interface -- ``period_s`` [s] and ``__call__(t) -> (..., 3)`` [T]
    in orbit axes at times ``t`` [s] from the ascending node -- can stand in for it in a
    :class:`~robustmag.model.loop.PeriodicLoop` (a field must be periodic with ``period_s`` for
    the Floquet certificates to apply).

    Parameters
    ----------
    rate_rad_s : float
        Orbit rate omega0 [rad/s]; the field's period is ``2 pi / rate_rad_s``.
    strength_T : float
        mu_m / a0^3 [T].
    xi_deg, eta_deg : float
        Inclination to the geomagnetic equator and node offset [deg].
    """

    name = "dipole"
    periodic = True

    def __init__(self, rate_rad_s: float, strength_T: float, xi_deg: float, eta_deg: float = 0.0):
        self.rate_rad_s = float(rate_rad_s)
        self.strength_T = float(strength_T)
        self.xi_deg = float(xi_deg)
        self.eta_deg = float(eta_deg)

    @classmethod
    def from_mission(cls, mission) -> "DipoleField":
        o = mission.orbit
        return cls(o.rate_rad_s, o.field_strength_T, o.xi_deg, o.eta_deg)

    @property
    def period_s(self) -> float:
        return 2 * np.pi / self.rate_rad_s

    def __call__(self, t) -> np.ndarray:
        return field_orbit(t, self.rate_rad_s, self.strength_T, self.xi_deg, self.eta_deg)

    @property
    def phase_origin_s(self) -> float:
        """The time [s] in ``[0, T)`` at which :func:`field_phase` of this field is 0 (``eta / w0``);
        the field phase grows at the orbit rate from there."""
        return float(np.mod(np.deg2rad(self.eta_deg), 2 * np.pi) / self.rate_rad_s)

    def harmonics(self, t):
        """The field near times ``t`` as ``b(t + tau) = b_c + cos(w tau) u + sin(w tau) v``.

        Exact for this field (it is affine in the cosine and sine of the orbit phase), which makes
        the zero-order-hold step maps of the sampled loop closed-form (see
        :meth:`robustmag.model.loop.PeriodicLoop.zoh_factors`).

        Returns
        -------
        w : float
            The rate [rad/s].
        b_c : ndarray (3,)
            Constant part [T].
        u, v : ndarray (..., 3)
            Cosine and sine coefficients at each t [T].
        """
        t = np.asarray(t, dtype=float)
        xi = np.deg2rad(self.xi_deg)
        th = self.rate_rad_s * t - np.deg2rad(self.eta_deg)
        s = self.strength_T
        b_c = s * np.array([0.0, -np.cos(xi), 0.0])
        u = np.zeros(t.shape + (3,))
        v = np.zeros(t.shape + (3,))
        u[..., 0], u[..., 2] = s * np.sin(xi) * np.cos(th), 2 * s * np.sin(xi) * np.sin(th)
        v[..., 0], v[..., 2] = -s * np.sin(xi) * np.sin(th), 2 * s * np.sin(xi) * np.cos(th)
        return self.rate_rad_s, b_c, u, v

    def to_dict(self) -> dict:
        return {"model": self.name, "rate_rad_s": self.rate_rad_s, "strength_T": self.strength_T,
                "xi_deg": self.xi_deg, "eta_deg": self.eta_deg}

    def __repr__(self) -> str:
        return (f"DipoleField(xi_deg={self.xi_deg:g}, eta_deg={self.eta_deg:g}, "
                f"strength_T={self.strength_T:.4g}, period_s={self.period_s:.6g})")


# --------------------------------------------------------------------------- the mission's field

def field_for(mission, model: str | None = None):
    """The field object of a mission, per its ``[field]`` section (or ``model``).

    Parameters
    ----------
    mission : Mission
        The mission.
    model : {"dipole", "tilted-dipole", "igrf"}, optional
        Overrides ``mission.field.model``.

    Returns
    -------
    DipoleField or TiltedDipoleField or IGRFField
        ``"dipole"``: the periodic model (2.14) of ``[orbit]`` (time from an ascending node);
        ``"tilted-dipole"``: IGRF-14's dipole along the real orbit; ``"igrf"``: IGRF-14 to
        ``mission.field.degree`` along the real orbit (times from the mission's epoch).
    """
    if not (hasattr(mission, "orbit") and hasattr(mission, "field")):
        raise InputError(f"mission: expected a robustmag Mission, got {type(mission).__name__}",
                         "mission")
    m = mission.field.model if model is None else model
    if not isinstance(m, str) or m not in FIELD_MODELS:
        raise InputError(f"model: expected one of {FIELD_MODELS} or None (the mission's), got "
                         f"{m!r}", "model")
    if m == "dipole":
        return DipoleField.from_mission(mission)
    if m == "tilted-dipole":
        return TiltedDipoleField(mission)
    return IGRFField(mission, degree=mission.field.degree)


def field_along_orbit(mission, t, *, model: str | None = None) -> np.ndarray:
    """The mission's field along its orbit, in orbit axes [T].

    Parameters
    ----------
    mission : Mission
        The mission; its ``[field]`` section picks the model (see :func:`field_for`).
    t : float or array_like
        Times [s] from the mission's epoch (flattened).
    model : {"dipole", "tilted-dipole", "igrf"}, optional
        Overrides the mission's model.

    Returns
    -------
    ndarray (n, 3)
        b(t) [T], orbit axes (x along track, y opposite the orbit normal, z nadir).

    Notes
    -----
    The periodic model (2.14) counts time from an ascending node; it is shifted here by the
    epoch's argument of latitude (``t + u0 / omega0``), so that all models share the time axis.
    """
    tt = np.atleast_1d(np.asarray(t, dtype=float)).ravel()
    if not np.all(np.isfinite(tt)):
        raise InputError("t: expected finite times [s from the epoch], got NaN or inf", "t")
    fld = field_for(mission, model)
    if isinstance(fld, DipoleField):
        tt = tt + math.radians(mission.orbit.arg_latitude_deg) / mission.orbit.rate_rad_s
    return np.asarray(fld(tt)).reshape(-1, 3)


@dataclass(frozen=True)
class DipoleFit:
    """Least-squares fit of the periodic dipole model (2.14) to a field over one orbit.

    Attributes
    ----------
    xi_deg, eta_deg : float
        Effective inclination to the geomagnetic equator [deg] in [0, 180] and node offset
        [deg] in (-180, 180].
    strength_T : float
        Effective ``mu_m / a0^3`` [T].
    rate_rad_s : float
        ``2 pi / period_s`` [rad/s].
    t0_s, period_s : float
        Start [s, the field's time] and length [s] of the fitted orbit.
    rms_residual_T : float
        RMS over the samples of ``|b - b_fit|`` [T].
    relative_residual : float
        ``rms_residual_T`` over the RMS of ``|b|``.
    samples : int
        Number of samples.
    """

    xi_deg: float
    eta_deg: float
    strength_T: float
    rate_rad_s: float
    t0_s: float
    period_s: float
    rms_residual_T: float
    relative_residual: float
    samples: int

    def field(self) -> DipoleField:
        """The fitted model as a :class:`DipoleField` on the fitted field's time axis."""
        return DipoleField(self.rate_rad_s, self.strength_T, self.xi_deg, self.eta_deg)

    def to_dict(self) -> dict:
        return {k: getattr(self, k) for k in self.__dataclass_fields__}


def fit_dipole_parameters(field, t0: float, period: float, *, samples: int = 360) -> DipoleFit:
    """Fit the periodic dipole model (2.14) to a field over one orbit (least squares).

    Parameters
    ----------
    field : callable
        A field object: ``field(t) -> (..., 3)`` [T] in orbit axes at times ``t`` [s].
    t0 : float
        Start of the orbit [s, on the field's time axis].
    period : float
        Orbit period [s]; the model's rate is ``2 pi / period``.
    samples : int
        Equally spaced samples over ``[t0, t0 + period)`` (default 360, at least 8).

    Returns
    -------
    DipoleFit
        Effective ``xi_deg``, ``eta_deg``, ``strength_T`` and the residual.

    Notes
    -----
    With ``A = s sin(xi) cos(eta)``, ``B = s sin(xi) sin(eta)`` and ``C = -s cos(xi)`` the model
    ``b = [A cos wt + B sin wt, C, 2 (A sin wt - B cos wt)]`` is linear, so the least-squares
    problem over ``(s, xi, eta)`` is solved exactly by linear least squares in ``(A, B, C)``
    (the map is one-to-one for s > 0, xi in (0, 180)): ``s sin xi = hypot(A, B)``,
    ``eta = atan2(B, A)``, ``s = hypot(A, B, C)``, ``xi = atan2(hypot(A, B), -C)``. The time
    ``t`` is the field's own (for the mission's fields: seconds from the epoch), so ``eta``
    includes the orbit's phase at ``t = 0``.
    """
    for name, v in (("t0", t0), ("period", period)):
        if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)) \
                or not math.isfinite(v):
            raise InputError(f"{name}: expected a finite number [s], got {v!r}", name)
    if period <= 0:
        raise InputError(f"period: expected a positive orbit period [s], got {period!r}", "period")
    if isinstance(samples, bool) or not isinstance(samples, (int, np.integer)) or samples < 8:
        raise InputError(f"samples: expected an integer >= 8, got {samples!r}", "samples")
    if not callable(field):
        raise InputError(f"field: expected a field object b(t) -> (..., 3), got "
                         f"{type(field).__name__}", "field")
    t = float(t0) + float(period) * np.arange(int(samples)) / int(samples)
    b = np.asarray(field(t), dtype=float).reshape(-1, 3)
    if b.shape != (t.size, 3) or not np.all(np.isfinite(b)):
        raise InputError(f"field: expected finite values of shape ({t.size}, 3) [T], got shape "
                         f"{b.shape}", "field")
    w = 2 * math.pi / float(period)
    c, s = np.cos(w * t), np.sin(w * t)
    z = np.zeros_like(t)
    design = np.concatenate([np.stack([c, s, z], axis=1), np.stack([z, z, z + 1.0], axis=1),
                             np.stack([2 * s, -2 * c, z], axis=1)])
    (A, B, C), *_ = np.linalg.lstsq(design, np.concatenate([b[:, 0], b[:, 1], b[:, 2]]), rcond=None)
    S = math.hypot(A, B)
    strength = math.hypot(S, C)
    xi = math.degrees(math.atan2(S, -C))
    eta = math.degrees(math.atan2(B, A))
    fit = field_orbit(t, w, strength, xi, eta)
    rms = float(np.sqrt(np.mean(np.sum((b - fit) ** 2, axis=1))))
    ref = float(np.sqrt(np.mean(np.sum(b ** 2, axis=1))))
    return DipoleFit(xi_deg=xi, eta_deg=eta, strength_T=strength, rate_rad_s=w, t0_s=float(t0),
                     period_s=float(period), rms_residual_T=rms,
                     relative_residual=rms / ref if ref > 0 else math.inf, samples=int(samples))
