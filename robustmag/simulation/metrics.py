"""Metrics the thesis reports (Introzzi 2010, see docs/references.md): steady amplitude, settling
time in orbits, peak and steady dipole.

All functions accept batched histories: time along axis -2 (``(..., n_t, 3)``).

Definitions (stated in every report):

* **steady amplitude** per axis [deg]: ``max |angle|`` over the last ``window_orbits`` (default 2)
  simulated orbits;
* **settling time** per axis [orbits]: the last time the *transient* ``|angle(t) - angle_ss(t)|``
  exceeds ``max(0.05 * max |angle|, 0.1 * steady amplitude)``, where the periodic steady state
  ``angle_ss`` is taken as the last simulated orbit repeated by orbit phase (so for an
  undisturbed loop it is the 5 % settling time of the decay to zero, and for a disturbed loop the
  time the response takes to join its periodic regime). A run that has not settled by its last
  orbit reports a settling time near its end: simulate longer. The overall settling time is the
  maximum over the three axes;
* **peak dipole** per axis [A m^2]: ``max |m|`` over the run; **steady dipole**: over the last
  ``window_orbits``;
* **per-orbit amplitude** per axis [deg]: ``max |angle|`` over every orbit of the run (orbit ``j``:
  ``j T <= t < (j + 1) T`` from the start, the final output in the last orbit): how the
  amplitude evolves over a long (multi-orbit, non-periodic field) run.
"""

from __future__ import annotations

import numpy as np

SETTLING_REL_PEAK = 0.05
SETTLING_REL_STEADY = 0.1


def _window(t_s: np.ndarray, period_s: float, window_orbits: float) -> np.ndarray:
    return t_s >= t_s[-1] - window_orbits * period_s - 1e-9 * period_s


def steady_amplitude(t_s, values, period_s, window_orbits: float = 2.0) -> np.ndarray:
    """``max |values|`` over the last ``window_orbits`` orbits, shape (..., 3)."""
    w = _window(np.asarray(t_s), period_s, window_orbits)
    return np.max(np.abs(values[..., w, :]), axis=-2)


def orbit_count(t_s, period_s) -> int:
    """Number of (possibly partial) orbits ``ceil(duration / T)`` covered by the grid ``t_s``."""
    t_s = np.asarray(t_s, dtype=float)
    span = (t_s[-1] - t_s[0]) / period_s if t_s.size else 0.0
    return max(1, int(np.ceil(span - 1e-9)))


def orbit_amplitude(t_s, values, period_s) -> np.ndarray:
    """``max |values|`` over every orbit from the start, shape (..., n_orbits, k).

    Parameters
    ----------
    t_s : array_like (n_t,)
        Increasing times [s] (the first is the start of orbit 0).
    values : ndarray (..., n_t, k)
        Histories (the absolute value is taken; NaN counts as +inf).
    period_s : float
        Orbit period [s].

    Returns
    -------
    ndarray (..., n_orbits, k)
        Orbit ``j`` holds the samples with ``j T <= t - t_0 < (j + 1) T`` (up to 1e-9 T, so a
        sample on an orbit boundary starts the next orbit); the final sample belongs to the
        last orbit, ``n_orbits = ceil(duration / T)`` (:func:`orbit_count`).
    """
    t_s = np.asarray(t_s, dtype=float)
    v = np.abs(np.nan_to_num(np.asarray(values, dtype=float), nan=np.inf))
    n_orb = orbit_count(t_s, period_s)
    k = np.clip(np.floor((t_s - t_s[0]) / period_s + 1e-9).astype(np.int64), 0, n_orb - 1)
    starts = np.searchsorted(k, np.arange(n_orb), side="left")
    return np.maximum.reduceat(v, starts, axis=-2)


def periodic_reference(t_s, values, period_s) -> np.ndarray:
    """The last orbit of ``values`` repeated by orbit phase over the whole time grid (..., n_t, k)."""
    t_s = np.asarray(t_s, dtype=float)
    last = t_s >= t_s[-1] - period_s * (1 + 1e-9)
    t_last = t_s[last]
    phase_last = (t_last - t_last[0]) % period_s
    order = np.argsort(phase_last, kind="stable")
    ph = phase_last[order]
    v_last = values[..., last, :][..., order, :]
    # periodic extension for interpolation
    ph_ext = np.concatenate([ph - period_s, ph, ph + period_s])
    v_ext = np.concatenate([v_last, v_last, v_last], axis=-2)
    query = (t_s - t_last[0]) % period_s
    flat = v_ext.reshape(-1, v_ext.shape[-2], v_ext.shape[-1])
    out = np.empty(flat.shape[:1] + (t_s.size, flat.shape[-1]))
    for i in range(flat.shape[0]):
        for k in range(flat.shape[-1]):
            out[i, :, k] = np.interp(query, ph_ext, flat[i, :, k])
    return out.reshape(values.shape[:-2] + (t_s.size, values.shape[-1]))


def settling_orbits(t_s, angles, period_s, window_orbits: float = 2.0) -> np.ndarray:
    """Per-axis settling time [orbits] (see module docstring), shape (..., 3)."""
    t_s = np.asarray(t_s, dtype=float)
    steady = steady_amplitude(t_s, angles, period_s, window_orbits)
    peak = np.max(np.abs(angles), axis=-2)
    band = np.maximum(SETTLING_REL_PEAK * peak, SETTLING_REL_STEADY * steady)
    transient = np.abs(angles - periodic_reference(t_s, angles, period_s))
    outside = transient > band[..., None, :]
    n = t_s.size
    rev = outside[..., ::-1, :]
    any_out = rev.any(axis=-2)
    last = n - 1 - np.argmax(rev, axis=-2)
    idx = np.minimum(last + 1, n - 1)
    t_settle = np.where(any_out, t_s[idx], t_s[0])
    return t_settle / period_s
