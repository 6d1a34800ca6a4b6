"""The linear loop in a tabulated field: RK4 maps and RK4 steps from field values on the nodes.

Used by :func:`~robustmag.simulation.linear.simulate_linear` for every field other than the
closed-form dipole from its epoch (an IGRF field along a real orbit, a drifting dipole, the
dipole from another start time). The field is evaluated once, vectorised, on the RK4 nodes
``t0 + k h / 2`` (``k = 0 .. 2 S``, ``S`` steps): step ``i`` on ``[t0 + i h, t0 + (i + 1) h]``
uses the nodes ``2i, 2i + 1, 2i + 2`` and, at all its stages, the gain of the orbit phase of its
midpoint ``t0 + (i + 1/2) h`` (the schedule is on the orbit phase from the field's epoch).
The control torque is the one of :meth:`~robustmag.model.loop.PeriodicLoop.feedback` and
:meth:`~robustmag.model.loop.PeriodicLoop.control` with the tabulated field in place of
``loop.field(t)``.
"""

from __future__ import annotations

import numpy as np

from ..model.allocation import dipole_command, saturate, weighted_projection
from ..model.loop import skew

#: Memory of one block of per-step feedback matrices in :func:`rk4_steps` [bytes].
_MAX_BLOCK_BYTES = 50e6


def feedback(loop, b, K) -> np.ndarray:
    """``F`` (..., 3, nx) of ``T_c = -F x`` for fields ``b`` (..., 3) [T] and gains ``K``
    (..., 3, nx): ``Gamma(q, b) K`` (torque gain) or ``-[b]x K`` (dipole gain)."""
    if loop.gain_input == "torque":
        return weighted_projection(loop.q, b) @ K
    return -skew(b) @ K


def tabulated_maps(loop, b, K, h: float, index=slice(None)) -> np.ndarray:
    """RK4 steps as affine maps of ``z = [x; 1]``, (n, S, nx + 1, nx + 1), from a field table.

    Parameters
    ----------
    loop : PeriodicLoop
    b : ndarray (2 S + 1, 3)
        Field [T], orbit axes, on the nodes of the S steps.
    K : ndarray (S, 3, nx)
        Gain of every step (``loop.gain`` at its midpoint).
    h : float
        Step [s].
    index : slice
        Inertias of the batch.

    Notes
    -----
    The same composition as :meth:`~robustmag.model.loop.PeriodicLoop.rk4_maps`
    (``K1 = Z(t)``, ``K2 = Z(t + h/2) (I + h/2 K1)``, ...), with the field read from the table.
    """
    S = K.shape[0]
    nodes = []
    for s in (0, 1, 2):
        bb = b[s:s + 2 * S:2]                                               # nodes 2i + s
        nodes.append((feedback(loop, bb, K), bb))                           # (S, 3, 6), (S, 3)
    return loop.rk4_affine_steps(nodes, h, index)


def _cross(a, b) -> np.ndarray:
    """``a x b`` for rows (n, 3) and / or vectors (3,) (np.cross's overhead dominates here)."""
    a1, a2, a3 = a[..., 0], a[..., 1], a[..., 2]
    b1, b2, b3 = b[..., 0], b[..., 1], b[..., 2]
    return np.stack([a2 * b3 - a3 * b2, a3 * b1 - a1 * b3, a1 * b2 - a2 * b1], axis=-1)


def _stage(loop, X, F, b, K, w, sat):
    """dx/dt (batch, 6) at one RK4 stage: field b (3,), feedback F (3, 6), gain K (3, 6),
    disturbance w (batch, 3) [N m]; ``sat`` None or ``(m_max_Am2, mode)``."""
    tc = -(X @ F.T)
    if sat is not None:
        m = -(X @ K.T) if loop.gain_input == "dipole" else _cross(b, tc) / (b @ b)
        tc = _cross(saturate(m, sat[0], sat[1]), b)
    u = tc + w
    return np.einsum("bij,bj->bi", loop.A, X) + np.einsum("bij,bj->bi", loop.B, u)


def rk4_steps(loop, X, b, K_steps, h: float, n_steps: int, every: int, sat=None) -> np.ndarray:
    """Fixed-step RK4 on the state, the field from a table over the whole horizon.

    Parameters
    ----------
    loop : PeriodicLoop
    X : ndarray (batch, 6)
        Initial state.
    b : ndarray (2 n_steps + 1, 3)
        Field [T] on the nodes.
    K_steps : ndarray (n_steps, 3, nx)
        Gain of every step (``loop.gain`` at its midpoint).
    h : float
        Step [s].
    n_steps, every : int
        Steps, and steps between stored outputs.
    sat : None or (m_max_Am2, mode)
        Saturate the commanded dipole (``m`` from the projected torque, or ``-K x`` for a dipole
        gain), the torque then ``m x b``.

    Returns
    -------
    ndarray (batch, n_steps // every + 1, 6)
    """
    w_m0 = np.cross(loop.residual_dipole_Am2, b)                              # (2 n + 1, 3)
    c = loop._disturbance_const
    n_out = n_steps // every + 1
    xs = np.empty((n_out,) + X.shape)
    xs[0] = X
    k_out = 1
    block = max(1, int(_MAX_BLOCK_BYTES // (3 * 18 * 8 + 18 * 8)))
    with np.errstate(all="ignore"):
        for lo in range(0, n_steps, block):
            hi = min(n_steps, lo + block)
            K = K_steps[lo:hi]
            F0, Fh, F1 = (feedback(loop, b[2 * lo + s:2 * hi + s:2], K) for s in (0, 1, 2))
            for i in range(lo, hi):
                j, n0 = i - lo, 2 * i
                wa, wb, wc = w_m0[n0] + c, w_m0[n0 + 1] + c, w_m0[n0 + 2] + c
                k1 = _stage(loop, X, F0[j], b[n0], K[j], wa, sat)
                k2 = _stage(loop, X + h / 2 * k1, Fh[j], b[n0 + 1], K[j], wb, sat)
                k3 = _stage(loop, X + h / 2 * k2, Fh[j], b[n0 + 1], K[j], wb, sat)
                k4 = _stage(loop, X + h * k3, F1[j], b[n0 + 2], K[j], wc, sat)
                X = X + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
                if (i + 1) % every == 0:
                    xs[k_out] = X
                    k_out += 1
    return np.moveaxis(xs, 0, 1)


def control_histories(loop, b, K, xs, sat=None):
    """Control torque, dipole and residual-dipole torque along histories, from tabulated fields.

    ``b`` (n_t, 3) [T] and ``K`` (n_t, 3, nx) at the output times, ``xs`` (batch, n_t, nx).
    Returns ``(t_mr, m, t_d)`` of shapes (batch, n_t, 3), (batch, n_t, 3), (n_t, 3).
    """
    u = -np.einsum("tij,btj->bti", K, xs)
    if loop.gain_input == "torque":
        t_mr = np.einsum("tij,btj->bti", weighted_projection(loop.q, b), u)
        m = dipole_command(t_mr, b)
    else:
        t_mr, m = np.cross(u, b), u
    if sat is not None:
        m = saturate(m, sat[0], sat[1])
        t_mr = np.cross(m, b)
    return t_mr, m, np.cross(loop.residual_dipole_Am2, b)
