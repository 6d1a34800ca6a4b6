"""Validation of the loop's gains and controller data: gain arrays, integrated angles, time-table
slots and the residual dipole (used by :class:`~robustmag.model.loop.PeriodicLoop` and
:class:`~robustmag.Design`; re-exported by :mod:`robustmag.model.loop`)."""

from __future__ import annotations

import numpy as np

from ..errors import InputError

__all__ = ["ANGLE_NAMES", "GAIN_INPUTS", "GAIN_SCHEDULES", "check_cross_track",
           "check_cross_track_negative", "check_gains", "check_integral", "check_mirror",
           "check_slots", "residual_dipole"]

GAIN_INPUTS = ("torque", "dipole")
GAIN_SCHEDULES = ("orbit", "field", "time")
ANGLE_NAMES = ("roll", "pitch", "yaw")


def check_integral(integral, name: str = "integral") -> tuple:
    """Validate the integrated angles of a controller: a subset of ``("roll", "pitch", "yaw")``
    (names or indices 0-2), returned as names in that canonical order (``()``: none)."""
    if integral is None:
        return ()
    if isinstance(integral, str):
        integral = (integral,)
    try:
        items = list(integral)
    except TypeError:
        raise InputError(f"{name}: expected a subset of {ANGLE_NAMES}, got {integral!r}", name) from None
    idx = set()
    for a in items:
        if isinstance(a, str) and a in ANGLE_NAMES:
            k = ANGLE_NAMES.index(a)
        elif isinstance(a, (int, np.integer)) and not isinstance(a, bool) and 0 <= a < 3:
            k = int(a)
        else:
            raise InputError(f"{name}: expected a subset of {ANGLE_NAMES} (or indices 0-2), got "
                             f"{a!r} in {items!r}", name)
        if k in idx:
            raise InputError(f"{name}: {ANGLE_NAMES[k]!r} appears twice in {items!r}", name)
        idx.add(k)
    return tuple(ANGLE_NAMES[k] for k in sorted(idx))


def check_gains(gains, name: str = "gains", states: int = 6) -> np.ndarray:
    """Validate a constant (3, n) or periodic (N, 3, n) gain, ``n = states`` (6 plus the
    integrated angles); returns (N, 3, n) floats."""
    what = f"a (3, {states}) gain or (N, 3, {states}) periodic gains"
    if isinstance(gains, (str, bytes)) or gains is None:
        raise InputError(f"{name}: expected {what}, got {gains!r}", name)
    try:
        K = np.array(gains, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected {what} of numbers, got {type(gains).__name__}",
                         name) from None
    if K.ndim == 2:
        K = K[None]
    if K.ndim != 3 or K.shape[1:] != (3, states) or K.shape[0] < 1:
        extra = (f" (a gain with {np.shape(gains)[-1] - 6} extra columns needs as many integrated "
                 "angles: integral=...)" if K.ndim == 3 and K.shape[1] == 3
                 and K.shape[2] > 6 and states == 6 else "")
        raise InputError(f"{name}: expected {what}, got shape {np.shape(gains)}{extra}", name)
    if not np.all(np.isfinite(K)):
        bad = np.argwhere(~np.isfinite(K))[0]
        raise InputError(f"{name}: expected finite entries, got {K[tuple(bad)]} at index "
                         f"{tuple(int(i) for i in bad)}", name)
    return K


def check_slots(schedule, rows: int, slots_per_orbit):
    """``slots_per_orbit`` of a time-scheduled gain table of ``rows`` gains (None otherwise)."""
    if schedule != "time":
        return None
    if slots_per_orbit is None or isinstance(slots_per_orbit, bool) or not isinstance(
            slots_per_orbit, (int, np.integer)) or slots_per_orbit < 1:
        raise InputError(f"slots_per_orbit: a time-scheduled gain (schedule='time') needs its "
                         f"slots per orbit, an int >= 1, got {slots_per_orbit!r}", "slots_per_orbit")
    if rows < int(slots_per_orbit):
        raise InputError(f"gains: a time-scheduled gain needs at least one orbit of slots "
                         f"({slots_per_orbit}), got {rows}", "gains")
    return int(slots_per_orbit)


def residual_dipole(mission, value) -> np.ndarray:
    """The residual dipole [A m^2]: ``None`` -> the mission's, a number -> on every axis
    (``0`` switches it off), or three numbers."""
    if value is None:
        return np.asarray(mission.spacecraft.residual_dipole_Am2, dtype=float).copy()
    if isinstance(value, bool):
        raise InputError(f"residual_dipole_Am2: expected None (the mission's), a number or 3 "
                         f"numbers [A m^2], got {value!r}", "residual_dipole_Am2")
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"residual_dipole_Am2: expected None (the mission's), a number or 3 "
                         f"numbers [A m^2], got {value!r}", "residual_dipole_Am2") from None
    if arr.ndim == 0:
        arr = np.full(3, float(arr))
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise InputError(f"residual_dipole_Am2: expected None (the mission's), a number or 3 "
                         f"finite numbers [A m^2], got {value!r}", "residual_dipole_Am2")
    return arr


def _as_float(value) -> float:
    """``float(value)``, or NaN where it is not a number (the callers' range checks refuse it)."""
    try:
        return float(value)
    except (TypeError, ValueError):
        return float("nan")


def check_cross_track(gains, xi0_deg, shape, schedule):
    """``(L (N, 3, nx) or None, xi0 or None)``: cross-track gain corrections of the phase gains
    of shape ``shape`` and their reference inclination [deg] (both or neither)."""
    if gains is None:
        if xi0_deg is not None:
            raise InputError(f"cross_track_xi_deg: given ({xi0_deg!r}) without cross_track_gains",
                             "cross_track_xi_deg")
        return None, None
    if schedule == "time":
        raise InputError("cross_track_gains: a time-scheduled table is made along one field "
                         "already; cross-track corrections are for periodic phase gains",
                         "cross_track_gains")
    L = check_gains(gains, "cross_track_gains", shape[-1])
    if L.shape != tuple(shape):
        raise InputError(f"cross_track_gains: expected one correction per phase gain, shape "
                         f"{tuple(shape)}, got {L.shape}", "cross_track_gains")
    xi0 = _as_float(xi0_deg)
    if not 0.0 < xi0 < 180.0:
        raise InputError(f"cross_track_xi_deg: expected the reference inclination in (0, 180) "
                         f"deg, got {xi0_deg!r}", "cross_track_xi_deg")
    L.setflags(write=False)
    return L, xi0


def check_cross_track_negative(gains, corrections):
    """``Ln (N, 3, nx)`` or None: the corrections of the phase gains where the cross-track
    offset is negative, beside ``corrections`` (``check_cross_track``'s ``L``, needed)."""
    if gains is None:
        return None
    if corrections is None:
        raise InputError("cross_track_gains_negative: given without cross_track_gains (the "
                         "corrections where the offset is positive, and the reference "
                         "inclination cross_track_xi_deg)", "cross_track_gains_negative")
    Ln = check_gains(gains, "cross_track_gains_negative", corrections.shape[-1])
    if Ln.shape != corrections.shape:
        raise InputError(f"cross_track_gains_negative: expected the shape of cross_track_gains "
                         f"{corrections.shape}, got {Ln.shape}", "cross_track_gains_negative")
    Ln.setflags(write=False)
    return Ln


def check_mirror(xi_deg, shape, schedule, gain_input):
    """The inclination [deg] below which a periodic gain of shape ``shape`` runs half an orbit
    shifted (``Design.mirror_xi_deg``), or None: a float in (0, 180) for a torque gain with an
    even number of orbit- or field-phase phases."""
    if xi_deg is None:
        return None
    xi = float("nan") if isinstance(xi_deg, bool) else _as_float(xi_deg)
    if not 0.0 < xi < 180.0:
        raise InputError(f"mirror_xi_deg: expected the switching inclination in (0, 180) deg "
                         f"(or None), got {xi_deg!r}", "mirror_xi_deg")
    if schedule == "time":
        raise InputError("mirror_xi_deg: a time-scheduled table is made along one field "
                         "already; the mirror switch is for periodic phase gains", "mirror_xi_deg")
    N = int(shape[0])
    if N < 2 or N % 2:
        raise InputError(f"mirror_xi_deg: the mirror switch shifts the gain by half an orbit and "
                         f"needs an even number of phases, got {N}", "mirror_xi_deg")
    if gain_input != "torque":
        raise InputError("mirror_xi_deg: the mirror switch is defined for a torque gain (the "
                         "projection is even in the field); a dipole gain would also change "
                         f"sign, got gain_input={gain_input!r}", "mirror_xi_deg")
    return xi
