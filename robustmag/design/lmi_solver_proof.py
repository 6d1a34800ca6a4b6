"""The SDP of the stability proof: a weight for the periodic Lyapunov sequence (Clarabel).

:func:`robustmag.prove` proves ``P_j - M_j(J)^T P_(j+1) M_j(J) > 0`` over the whole inertia box
with the Lyapunov sequence of the periodic Lyapunov equation ``P_k = F_k^T P_(k+1) F_k + Q`` at
the box centre (a per-step metric whose sequence ``P_k`` is linear in ``Q``; see
:mod:`robustmag.certify.proof`). This module chooses the weight ``Q``: the smallest contraction
``gamma`` such that

``gamma^2 P_j(Q) - M_(v,j)^T P_(j+1)(Q) M_(v,j) >= 0`` at every design point v and lump j,
``Q >= mu I``, ``trace Q = 1``,

by bisection on ``gamma`` over feasibility SDPs assembled directly as Clarabel's conic data
(no cvxpy; the same tolerances as :mod:`robustmag.design.lmi_solver`). The result is a
*suggestion*: it is re-verified in numpy here, and the proof itself never relies on it (the
rigorous check of :mod:`robustmag.certify.proof` decides).
"""

from __future__ import annotations

import math
import time

import numpy as np

from ..errors import InputError

__all__ = ["lyapunov_weight", "symmetric_basis"]

_SETTINGS = {"tol_gap_abs": 1e-7, "tol_gap_rel": 1e-7, "tol_feas": 1e-8, "max_iter": 500}


def symmetric_basis(n: int) -> np.ndarray:
    """The ``n(n+1)/2`` symmetric unit matrices ``E_ii``, ``E_ij + E_ji`` (upper triangle)."""
    out = []
    for i in range(n):
        for j in range(i, n):
            E = np.zeros((n, n))
            E[i, j] = E[j, i] = 1.0
            out.append(E)
    return np.array(out)


def _svec(n):
    rows, cols = np.triu_indices(n)
    order = np.lexsort((rows, cols))
    rows, cols = rows[order], cols[order]
    return rows, cols, np.where(rows == cols, 1.0, math.sqrt(2.0))


def _feasible(blocks, basis, mu, settings):
    """Whether ``sum_b x_b S_b >= 0`` (every block), ``Q(x) >= mu I``, ``tr Q = 1`` is feasible;
    returns ``(x or None, status)``."""
    import clarabel
    import scipy.sparse as sp
    nb = basis.shape[0]
    n = basis.shape[-1]
    rows_i, cols_i, scale = _svec(n)
    A_parts, b_parts, cones = [], [], []
    A_parts.append(np.trace(basis, axis1=1, axis2=2)[None])
    b_parts.append(np.ones(1))
    cones.append(clarabel.ZeroConeT(1))
    A_parts.append(-(basis[:, rows_i, cols_i] * scale).T)
    b_parts.append(-mu * (np.eye(n)[rows_i, cols_i] * scale))
    cones.append(clarabel.PSDTriangleConeT(n))
    for S in blocks:                                             # S: (nb, n, n)
        A_parts.append(-(S[:, rows_i, cols_i] * scale).T)
        b_parts.append(np.zeros(len(rows_i)))
        cones.append(clarabel.PSDTriangleConeT(n))
    A = sp.csc_matrix(np.vstack(A_parts))
    b = np.concatenate(b_parts)
    st = clarabel.DefaultSettings()
    st.verbose = False
    for k, v in settings.items():
        setattr(st, k, v)
    solver = clarabel.DefaultSolver(sp.csc_matrix((nb, nb)), np.zeros(nb), A, b, cones, st)
    res = solver.solve()
    status = str(res.status)
    x = np.asarray(res.x, dtype=float)
    if status != "Solved" or not np.all(np.isfinite(x)):
        return None, status
    return x, status


def lyapunov_weight(P_basis, maps, *, mu: float = 1e-3, bisections: int = 10) -> dict:
    """The weight ``Q`` of the proof's Lyapunov sequence from the design points.

    Parameters
    ----------
    P_basis : ndarray (nb, G+1, n, n)
        ``P_j(E_b)`` at the lump boundaries for the symmetric basis
        (:func:`symmetric_basis`), ``P_G = P_0`` (linear in the weight).
    maps : ndarray (npts, G, n, n)
        The lumped maps ``M_j`` at the design points.
    mu : float
        ``Q >= mu I / n`` (with ``trace Q = 1``): keeps the metric well conditioned.
    bisections : int
        Bisection steps on ``gamma``.

    Returns
    -------
    dict
        ``weight`` (n, n) or None (no feasible ``gamma < 1``), ``gamma``, ``gamma_numpy`` (the
        largest ``||W_(j+1) M W_j^-1||`` at the design points re-computed in numpy),
        ``verified`` (``gamma_numpy < 1``), ``solves``, ``seconds``.
    """
    t0 = time.perf_counter()
    P_basis = np.asarray(P_basis, dtype=float)
    maps = np.asarray(maps, dtype=float)
    nb, G1, n = P_basis.shape[0], P_basis.shape[1], P_basis.shape[-1]
    if maps.ndim != 4 or maps.shape[1] != G1 - 1 or maps.shape[-2:] != (n, n):
        raise InputError(f"maps: expected (points, {G1 - 1}, {n}, {n}), got {maps.shape}", "maps")
    basis = symmetric_basis(n)
    if basis.shape[0] != nb:
        raise InputError(f"P_basis: expected {basis.shape[0]} basis responses, got {nb}", "P_basis")
    G = G1 - 1
    # S_b(gamma) = gamma^2 P_j(E_b) - M^T P_{j+1}(E_b) M, normalised per block
    left = [P_basis[:, j] for j in range(G)]
    right = [np.einsum("vba,kbc,vcd->vkad", maps[:, j], P_basis[:, j + 1], maps[:, j])
             for j in range(G)]
    lam = np.abs(np.linalg.eigvals(_products(maps))).max(-1)
    lo = float(np.max(lam)) ** (1.0 / G) if np.all(np.isfinite(lam)) else 1.0
    hi, best, solves = 1.0, None, 0
    if not lo < 1:
        return {"weight": None, "gamma": None, "gamma_numpy": None, "verified": False,
                "solves": 0, "seconds": time.perf_counter() - t0,
                "status": "a design point is not stable"}

    def blocks(g):
        out = []
        for j in range(G):
            S = g * g * left[j][None] - right[j]                    # (v, nb, n, n)
            S = 0.5 * (S + np.swapaxes(S, -1, -2))
            scale = np.sqrt(np.einsum("vkab,vkab->v", S, S)).max()
            out.extend(S / (scale if scale > 0 else 1.0))
        return out

    for g in [hi - 1e-9] + [None] * bisections:
        if g is None:
            if best is None:
                break
            g = 0.5 * (lo + hi)
        x, status = _feasible(blocks(g), basis, mu / n, _SETTINGS)
        solves += 1
        if x is None:
            lo = g
            if best is None:                                        # not even gamma ~ 1
                break
        else:
            hi, best = g, x
    out = {"weight": None, "gamma": None, "gamma_numpy": None, "verified": False,
           "solves": solves, "seconds": 0.0, "status": "infeasible" if best is None else "solved"}
    if best is not None:
        Q = np.einsum("b,bij->ij", best, basis)
        P = np.einsum("b,bjkl->jkl", best, P_basis)
        with np.errstate(all="ignore"):
            R = np.linalg.cholesky(P).transpose(0, 2, 1)
            T = R[1:][None] @ maps @ np.linalg.inv(R[:-1])[None]
            g_np = float(np.linalg.norm(T, 2, axis=(-2, -1)).max())
        out.update(weight=0.5 * (Q + Q.T), gamma=float(hi), gamma_numpy=g_np,
                   verified=bool(g_np < 1))
    out["seconds"] = time.perf_counter() - t0
    return out


def _products(maps):
    X = np.broadcast_to(np.eye(maps.shape[-1]), (maps.shape[0],) + maps.shape[-2:]).copy()
    for j in range(maps.shape[1]):
        X = maps[:, j] @ X
    return X
