"""Closed-loop periodic matrices of the satellite and their Floquet multipliers (SPEC section 6).

Continuous loop: ``dx/dt = (A(J) - B(J) Gamma(q, b(t)) K) x``, period ``T = 2 pi / w0``.

Sampled-data loop: the controller samples x at ``t_k = k T / N`` and holds the commanded
**dipole** ``m_k = b_k x Gamma(q, b_k) (-K_k x_k) / |b_k|^2`` over ``[t_k, t_{k+1})``; the torque
``m_k x b(t) = -[b(t)]x m_k`` then follows the field inside the interval. With the dipole as the
held input, ``dx/dt = A x + B_m(t) m`` with ``B_m(t) = -B(J) [b(t)]x``, and the discrete gain is
``K_d,k = [b_k]x Gamma(q, b_k) K_k / |b_k|^2`` (so ``u = -K_d,k x_k``). The lifted map over one
orbit is the product of the N discrete closed-loop matrices. N = round(T / Ts); the effective
sample time ``T / N`` is reported.

All functions are batched over inertias (leading axis).
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from ..model.allocation import weighted_projection
from ..model.dynamics import linear_matrices
from ..model.field import mission_field
from . import floquet

DEFAULT_RTOL = 1e-6
DEFAULT_METHOD = "magnus6"


def _skew(v):
    z = np.zeros(v.shape[:-1] + (3, 3))
    z[..., 0, 1], z[..., 0, 2] = -v[..., 2], v[..., 1]
    z[..., 1, 0], z[..., 1, 2] = v[..., 2], -v[..., 0]
    z[..., 2, 0], z[..., 2, 1] = -v[..., 1], v[..., 0]
    return z


def _inertias(mission, inertias):
    J = mission.spacecraft.inertia_kgm2 if inertias is None else np.asarray(inertias, dtype=float)
    if J.shape[-2:] != (3, 3) or J.ndim not in (2, 3) or not np.all(np.isfinite(J)):
        raise InputError(f"inertias: expected (3, 3) or (n, 3, 3) finite inertias, got shape {J.shape}",
                         "inertias")
    return J if J.ndim == 3 else J[None]


def closed_loop_matrix(mission, design, inertias=None):
    """Callable ``a(t)`` of the continuous closed loop, batched over inertias.

    Returns a function of a scalar time (-> (n, 6, 6)) or a 1-D array of m times
    (-> (n, m, 6, 6)), the convention of :mod:`robustmag.certify.floquet`.
    """
    J = _inertias(mission, inertias)
    A, B, _ = linear_matrices(J, mission.orbit.rate_rad_s)
    Jinv = B[:, 3:, :]                                                    # B = [0; J^-1]
    K, q = design.K, design.q

    def a(t):
        t = np.asarray(t, dtype=float)
        GK = weighted_projection(q, mission_field(mission, t)) @ K          # (m, 3, 6) or (3, 6)
        if t.ndim == 0:
            return A - B @ GK
        out = np.repeat(A[:, None], t.size, axis=1)                        # (b, m, 6, 6)
        out[..., 3:, :] -= Jinv[:, None] @ GK[None]
        return out

    return a


def continuous_multipliers(mission, design, inertias=None, *, rtol: float = DEFAULT_RTOL,
                           steps=None, method: str = DEFAULT_METHOD, eig: str = "auto"):
    """Floquet multipliers of the continuous true loop for a batch of inertias.

    Returns
    -------
    FloquetResult
        multipliers (n, 6), spectral_radius (n,), error_estimate (n,) ...
    """
    a = closed_loop_matrix(mission, design, inertias)
    _, info = floquet.floquet_multipliers(a, mission.orbit.period_s, steps=steps, method=method,
                                          eig=eig, rtol=rtol, vectorized=True, return_info=True)
    return info


def sample_count(mission, sample_time_s: float) -> int:
    """N = round(T / Ts) samples per orbit (at least 1)."""
    if not (np.isfinite(sample_time_s) and sample_time_s > 0):
        raise InputError(f"sample_time_s: expected a positive sample time [s], got {sample_time_s!r}",
                         "sample_time_s")
    n = int(round(mission.orbit.period_s / sample_time_s))
    if n < 4:
        raise InputError(f"sample_time_s: {sample_time_s} s gives {n} samples per orbit; expected at "
                         "least 4", "sample_time_s")
    return n


def discrete_gains(mission, design, samples: int, periodic_gains=None) -> np.ndarray:
    """Dipole gains ``K_d,k`` (N, 3, 6) of the sampled controller (``m_k = -K_d,k x_k``)."""
    period = mission.orbit.period_s
    tk = np.arange(samples) * period / samples
    b = mission_field(mission, tk)                                      # (N, 3)
    G = weighted_projection(design.q, b)                                # (N, 3, 3)
    if periodic_gains is None:
        K = np.broadcast_to(design.K, (samples, 3, 6))
    else:
        K = np.asarray(periodic_gains, dtype=float)
        if K.shape != (samples, 3, 6) or not np.all(np.isfinite(K)):
            raise InputError(f"periodic_gains: expected {samples} finite (3, 6) gains (one per "
                             f"sample), got shape {K.shape}", "periodic_gains")
    return _skew(b) @ G @ K / np.einsum("ni,ni->n", b, b)[:, None, None]


def sampled_multipliers(mission, design, inertias=None, *, sample_time_s=None, periodic_gains=None,
                        rtol: float = DEFAULT_RTOL, substeps=None, method: str = DEFAULT_METHOD,
                        eig: str = "auto"):
    """Floquet multipliers of the lifted sampled-data loop (zero-order hold of the dipole).

    Parameters
    ----------
    sample_time_s : float, optional
        Controller sample time; default the mission's. N = round(T / Ts).
    periodic_gains : array_like (N, 3, 6), optional
        One ideal-torque gain per sample (a periodic controller); default the design's constant K.
    """
    J = _inertias(mission, inertias)
    ts = mission.controller.sample_time_s if sample_time_s is None else float(sample_time_s)
    n = sample_count(mission, ts)
    A, B, _ = linear_matrices(J, mission.orbit.rate_rad_s)

    def bm(t):
        t = np.asarray(t, dtype=float)
        S = _skew(mission_field(mission, t))                             # (m, 3, 3) or (3, 3)
        if t.ndim == 0:
            return -B @ S
        return -np.einsum("bij,mjk->bmik", B, S)

    def am(t):
        t = np.asarray(t, dtype=float)
        return A if t.ndim == 0 else np.repeat(A[:, None], t.size, axis=1)

    Kd = discrete_gains(mission, design, n, periodic_gains)
    _, info = floquet.lifted_multipliers(am, bm, Kd, mission.orbit.period_s, substeps=substeps,
                                         method=method, eig=eig, rtol=rtol, vectorized=True,
                                         return_info=True)
    return info, n
