"""Generic periodic LQR: the periodic stabilising solution of the Riccati differential equation.

For a ``T``-periodic system ``dx/dt = A(t) x + B(t) u`` with the cost
``∫ x' Q(t) x + u' R u dt`` the optimal control is ``u = -R^-1 B(t)' X(t) x``, where ``X`` is
the periodic, symmetric, positive semidefinite and stabilising solution of the periodic Riccati
differential equation (PRDE)

    -dX/dt = A' X + X A - X B R^-1 B' X + Q,        X(t + T) = X(t)

(the analogue of ``pclqr`` of PeriodicSystems.jl, continuous time). Everything here is
mission-free; the conventions for ``a``, ``b``, ``q`` are those of
:mod:`robustmag.periodic.floquet` (constant arrays or callables of time, vectorised or not), but
the system is not batched: one ``(n, n)`` / ``(n, m)`` matrix per time.

Method
------
Hamiltonian (symplectic) Magnus route. On a grid of the period, the transition matrices
``F_j`` of the Hamiltonian system ``d/dt [x; λ] = H(t) [x; λ]``,
``H = [[A, -B R^-1 B'], [-Q, -A']]``, are fourth-order Magnus exponentials (two Gauss nodes per
step, exactly symplectic); a backward step of the Riccati equation is the exact Möbius map
``X_j = (G21 + G22 X_{j+1}) (G11 + G12 X_{j+1})^-1`` of ``G = F_j^-1``, which is how the PRDE
propagates (``λ = X x``). The map is iterated backward one period at a time from ``X(T) = 0``;
for a stabilisable and detectable periodic pair it converges to the periodic stabilising
solution, the change per period decaying like ``exp(2 Re λ_max T)`` (``λ_max`` the slowest
closed-loop exponent). Iteration stops when ``max |X_p(0) - X_{p-1}(0)| <= tol * max |X_p(0)|``.
The grid is refined (sub-steps doubled, the converged solution reused as the terminal value)
until ``X`` at the phase starts and ``K`` change by at most ``rtol`` (relative to their
largest entries) between two resolutions; the error of the finer one is then about
``rtol / 15`` (fourth order). The tests check ``X`` and ``K`` to 1e-6 relative against
``solve_continuous_are`` / ``control.lqr`` (LTI), a closed-form periodic problem obtained by a
periodic Lyapunov transformation, and the stable invariant subspace of the Hamiltonian
monodromy.

Piecewise-constant gain
-----------------------
The period is split into ``N = phases`` equal phases ``[t_k, t_{k+1})``, ``t_k = k T / N``, and
the gain of phase ``k`` is the **phase average** of the optimal time-varying gain,

    K_k = (1/h) ∫_{t_k}^{t_{k+1}} R^-1 B(t)' X(t) dt,       h = T / N,

computed by Gauss-Legendre quadrature (``quad_nodes`` nodes per phase) at nodes that are points
of the integration grid. It is the least-squares piecewise-constant approximation of the optimal gain and
tends to it as ``N`` grows. The closed loop ``dx/dt = (A(t) - B(t) K_k) x`` with this gain is
checked by :func:`robustmag.periodic.floquet.floquet_multipliers` with ``segments = N``; its
characteristic exponents are returned (they are not those of the optimal time-varying loop).
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field
from typing import Callable

import warnings

import numpy as np
import scipy.linalg

from robustmag.errors import InputError, SolverFailure

from .floquet import _check_int, _check_period, _Sampler, batched_expm, floquet_multipliers

__all__ = ["PeriodicLQRResult", "periodic_lqr"]

_SQ3 = math.sqrt(3.0)


@dataclass(frozen=True)
class PeriodicLQRResult:
    """Periodic LQR of a ``T``-periodic system (:func:`periodic_lqr`).

    Attributes
    ----------
    times : ndarray (N,)
        Phase starts ``t_k = k T / N``.
    X : ndarray (N, n, n)
        The periodic stabilising Riccati solution at ``times`` (symmetric).
    K : ndarray (N, m, n)
        Piecewise-constant gains, ``u = -K_k x`` on ``[t_k, t_{k+1})``: the phase average of
        ``R^-1 B(t)' X(t)``.
    exponents : ndarray complex (n,)
        Characteristic exponents [1/time] of the closed loop ``A(t) - B(t) K(t)`` with the
        piecewise-constant gain, sorted by decreasing real part (imaginary parts modulo
        ``2 pi / T``).
    multipliers : ndarray complex (n,)
        The corresponding Floquet multipliers ``exp(λ T)``.
    spectral_radius : float
        ``max |μ|`` of that closed loop (stable iff < 1).
    period : float
    periods : int
        Backward sweeps over the period, summed over the grid resolutions.
    convergence : float
        ``max |X_p(0) - X_{p-1}(0)| / max |X_p(0)|`` at the last period (scaled variables).
    solution : callable
        ``solution(t) -> (n, n)`` (or ``(len(t), n, n)`` for an array of times): the Riccati
        solution at any time (``t`` taken modulo T): the Möbius map of 8 Magnus steps from the
        next grid point of the final resolution.
    """

    times: np.ndarray
    X: np.ndarray
    K: np.ndarray
    exponents: np.ndarray
    multipliers: np.ndarray
    spectral_radius: float
    period: float
    periods: int
    convergence: float
    solution: Callable = field(repr=False, compare=False)

    @property
    def stable(self) -> bool:
        """Whether the closed loop with the piecewise-constant gain is asymptotically stable."""
        return bool(self.spectral_radius < 1.0)


def _check_tol(value, name, lo=1e-15, hi=1e-2):
    if isinstance(value, bool) or not isinstance(value, numbers.Real) \
            or not math.isfinite(float(value)) or not lo <= float(value) <= hi:
        raise InputError(f"expected {name} to be a real number in [{lo:g}, {hi:g}], got "
                         f"{value!r}", field=name)
    return float(value)


def _check_r(r, m):
    arr = np.asarray(r)
    if callable(r) or arr.dtype.kind not in "biuf":
        raise InputError(f"expected r to be a constant ({m}, {m}) positive definite matrix (or "
                         f"{m} diagonal weights), got {type(r).__name__}", field="r")
    arr = arr.astype(float)
    if arr.shape == (m,):
        arr = np.diag(arr)
    if arr.shape != (m, m):
        raise InputError(f"expected r of shape ({m}, {m}) (or ({m},) diagonal weights) to match "
                         f"the {m} columns of b(t), got shape {arr.shape}", field="r")
    if not np.all(np.isfinite(arr)):
        raise InputError("expected r to be finite, got NaN or inf", field="r")
    if not np.allclose(arr, arr.T, rtol=1e-12, atol=1e-14 * np.max(np.abs(arr))):
        raise InputError("expected r to be symmetric", field="r")
    ev = np.linalg.eigvalsh(arr)
    if ev[0] <= 0:
        raise InputError(f"expected r to be positive definite, got eigenvalues {ev.tolist()}",
                         field="r")
    return 0.5 * (arr + arr.T)


def _unbatched(sampler, field, shape):
    s = sampler.shape
    if len(s) != 2 or (shape is not None and s != shape):
        want = f"({shape[0]}, {shape[1]})" if shape is not None else "(rows, cols)"
        raise InputError(f"expected {field}(t) to be one matrix of shape {want} (periodic_lqr "
                         f"is not batched), got shape {s}", field=field)
    return s


class _Scaled:
    """A sampler whose values are multiplied elementwise by a constant matrix."""

    def __init__(self, sampler, factor):
        self._s, self._f = sampler, factor

    def scalar(self, t):
        return self._s.scalar(t) * self._f

    def __call__(self, t):
        return self._s(t) * self._f


def _scaling(sa, sb, sq, Rinv, t, n):
    """Diagonal D with ``D X D`` of unit diagonal for the CARE of the period-averaged problem
    (``A``, ``B R^-1 B'`` and ``Q`` averaged at the nodes ``t``); ones if that CARE fails."""
    A = np.mean(sa(t), axis=0)
    B = sb(t)
    S = np.mean(B @ Rinv @ np.swapaxes(B, -1, -2), axis=0)
    Q = np.mean(sq(t), axis=0)
    try:
        w, V = np.linalg.eigh(0.5 * (S + S.T))
        L = V * np.sqrt(np.clip(w, 0.0, None))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            Xa = scipy.linalg.solve_continuous_are(A, L, Q, np.eye(n))
        d = np.diag(Xa)
        if not np.all(np.isfinite(d)) or np.any(d <= 0):
            return np.ones(n)
        return d ** -0.5
    except (np.linalg.LinAlgError, ValueError):
        return np.ones(n)


def _grid(phases, h, xg, sub):
    """Grid of the period: each phase split at its Gauss nodes, each gap into ``sub`` steps.

    Returns the grid (length ``phases (g + 1) sub + 1``) and the indices ``(N, g + 1)`` of the
    phase starts and Gauss nodes in it.
    """
    rel = np.concatenate([[0.0], xg, [1.0]])
    gaps = [np.linspace(rel[i], rel[i + 1], sub + 1)[:-1] for i in range(rel.size - 1)]
    one = np.concatenate(gaps)                                      # (g + 1) sub points
    grid = np.concatenate([((k + one) * h) for k in range(phases)] + [[phases * h]])
    per = one.size
    idx = np.arange(phases)[:, None] * per + np.arange(xg.size + 1)[None, :] * sub
    return grid, idx


def _hamiltonian(sa, sb, sq, Rinv, t, n):
    A, B, Q = sa(t), sb(t), sq(t)
    k = t.size
    H = np.empty((k, 2 * n, 2 * n))
    H[:, :n, :n] = A
    H[:, :n, n:] = -(B @ Rinv @ np.swapaxes(B, -1, -2))
    H[:, n:, :n] = -Q
    H[:, n:, n:] = -np.swapaxes(np.broadcast_to(A, (k, n, n)), -1, -2)
    return H


def _backward_factors(sa, sb, sq, Rinv, grid, n):
    """``Φ_H(t_j, t_{j+1})`` (inverse fourth-order Magnus factors) of every grid step."""
    t0, dt = grid[:-1], np.diff(grid)
    c1 = t0 + (0.5 - _SQ3 / 6.0) * dt
    c2 = t0 + (0.5 + _SQ3 / 6.0) * dt
    H = _hamiltonian(sa, sb, sq, Rinv, np.concatenate([c1, c2]), n)
    H1, H2 = H[:dt.size], H[dt.size:]
    d = dt[:, None, None]
    omega = 0.5 * d * (H1 + H2) + (_SQ3 / 12.0) * d ** 2 * (H2 @ H1 - H1 @ H2)
    return batched_expm(-omega)        # exact inverse of exp(omega)


def _mobius(G, X, n):
    num = G[n:, :n] + G[n:, n:] @ X
    den = G[:n, :n] + G[:n, n:] @ X
    Y = np.linalg.solve(den.T, num.T).T
    return 0.5 * (Y + Y.T)


def _iterate(G, X_end, n, tol, max_periods):
    """Backward Riccati sweeps over the period until periodic convergence."""
    steps = G.shape[0]
    Xg = np.empty((steps + 1, n, n))
    X0 = X_end
    change = math.inf
    with np.errstate(all="ignore"):
        for p in range(1, max_periods + 1):
            X = X0
            Xg[steps] = X
            for j in range(steps - 1, -1, -1):
                X = _mobius(G[j], X, n)
                Xg[j] = X
            if not np.all(np.isfinite(X)):
                raise SolverFailure("the backward Riccati iteration diverged: the periodic pair "
                                    "(A, B) is probably not stabilisable", "diverged", "magnus4")
            big = float(np.max(np.abs(X)))
            change = float(np.max(np.abs(X - X0))) / max(big, 1e-300)
            X0 = X
            if p >= 2 and change <= tol:
                return Xg, X, p, change
    raise SolverFailure(f"the backward Riccati iteration did not converge in {max_periods} "
                        f"periods (last relative change {change:.3g}): the closed loop is very "
                        f"slow against the period, or (A, B) is not stabilisable / (A, Q) not "
                        f"detectable; raise max_periods or check the model", "not converged",
                        "magnus4")


def periodic_lqr(a, b, q, r, period, *, phases=1, quad_nodes=5, rtol=1e-8, tol=1e-12,
                 substeps=None, max_substeps=256, max_periods=500, vectorized=None,
                 rtol_floquet=1e-8, closed_loop: bool = True) -> PeriodicLQRResult:
    """Periodic LQR: stabilising periodic Riccati solution and piecewise-constant gains.

    Parameters
    ----------
    a : callable or array_like
        ``A(t)``, ``(n, n)``, ``T``-periodic (constant arrays allowed).
    b : callable or array_like
        ``B(t)``, ``(n, m)``.
    q : callable or array_like
        State weight ``Q(t)``, ``(n, n)``, symmetric positive semidefinite at every time (checked
        at the quadrature nodes of the phases).
    r : array_like
        Constant input weight, ``(m, m)`` symmetric positive definite, or ``(m,)`` diagonal.
    period : float
        Period ``T`` > 0.
    phases : int, optional
        Number ``N`` of equal phases of the piecewise-constant gain (module notes).
    quad_nodes : int, optional
        Gauss-Legendre nodes per phase of the gain average (1: the phase midpoint); the
        average is exact to the order ``2 quad_nodes`` of the quadrature, so raise it when one
        phase spans a large part of the variation of ``B(t)' X(t)`` (e.g. ``phases=1``).
    rtol : float, optional
        Step-size tolerance: relative change of ``X`` (phase starts) and ``K`` between two grid
        resolutions (module notes).
    tol : float, optional
        Periodic-convergence tolerance of the backward iteration (relative to ``max |X(0)|``).
    substeps : int, optional
        First number of Magnus steps between consecutive quadrature nodes (default: enough for
        at least 64 steps per period).
    max_substeps : int, optional
        Cap of the refinement (:class:`SolverFailure` beyond it).
    max_periods : int, optional
        Cap on the backward periods; :class:`SolverFailure` if not converged by then.
    vectorized : bool or None, optional
        Whether the callables accept an array of times (as in :mod:`.floquet`); None detects it.
    rtol_floquet : float, optional
        ``rtol`` of the closed-loop Floquet multipliers.
    closed_loop : bool, optional
        Compute the closed loop's Floquet multipliers (False: ``exponents`` and ``multipliers``
        empty, ``spectral_radius`` NaN -- e.g. when the "period" is a long horizon of a system
        that is not periodic, whose gains alone are wanted).

    Returns
    -------
    PeriodicLQRResult

    Raises
    ------
    InputError
        On bad shapes, non-finite values, a non-symmetric or indefinite weight, bad options.
    SolverFailure
        When the backward iteration diverges or does not converge within ``max_periods`` (the
        pair ``(A, B)`` is then typically not stabilisable, or ``(A, Q)`` not detectable), or
        the integrator fails.
    """
    period = _check_period(period)
    phases = _check_int(phases, "phases")
    quad_nodes = _check_int(quad_nodes, "quad_nodes")
    max_periods = _check_int(max_periods, "max_periods", minimum=2)
    tol = _check_tol(tol, "tol")
    rtol = _check_tol(rtol, "rtol", lo=1e-13)
    max_substeps = _check_int(max_substeps, "max_substeps")
    rtol_floquet = _check_tol(rtol_floquet, "rtol_floquet", lo=1e-14)
    if not isinstance(closed_loop, (bool, np.bool_)):
        raise InputError(f"expected closed_loop to be True or False, got {closed_loop!r}",
                         field="closed_loop")
    sa = _Sampler(a, "a", vectorized if callable(a) else None)
    n = _unbatched(sa, "a", None)[0]
    if sa.shape != (n, n):
        raise InputError(f"expected a(t) to be square, got shape {sa.shape}", field="a")
    sb = _Sampler(b, "b", vectorized if callable(b) else None)
    nb, m = _unbatched(sb, "b", None)
    if nb != n:
        raise InputError(f"expected b(t) of shape ({n}, m) to match a(t) ({n}, {n}), got shape "
                         f"{sb.shape}", field="b")
    sq = _Sampler(q, "q", vectorized if callable(q) else None)
    _unbatched(sq, "q", (n, n))
    R = _check_r(r, m)
    Rinv = np.linalg.inv(R)

    # quadrature nodes of every phase (also where Q is checked)
    h = period / phases
    xg, wg = np.polynomial.legendre.leggauss(quad_nodes)
    xg, wg = 0.5 * (xg + 1.0), 0.5 * wg
    tq = (np.arange(phases)[:, None] + xg[None, :]) * h                       # (N, g)
    Qq = sq(tq.ravel())
    if not np.allclose(Qq, np.swapaxes(Qq, -1, -2), rtol=1e-10,
                       atol=1e-12 * max(float(np.max(np.abs(Qq))), 1e-300)):
        raise InputError("expected q(t) to be symmetric", field="q")
    qmin = float(np.min(np.linalg.eigvalsh(0.5 * (Qq + np.swapaxes(Qq, -1, -2)))[:, 0]))
    qscale = float(np.max(np.abs(Qq)))
    if substeps is None:
        substeps = max(1, -(-64 // (phases * (quad_nodes + 1))))
    substeps = _check_int(substeps, "substeps")
    if substeps > max_substeps:
        raise InputError(f"expected substeps = {substeps} <= max_substeps = {max_substeps}",
                         field="substeps")
    if qmin < -1e-10 * max(qscale, 1e-300):
        raise InputError(f"expected q(t) to be positive semidefinite, got a smallest eigenvalue "
                         f"{qmin:.3g}", field="q")
    if qscale == 0.0:
        raise InputError("expected q(t) to be nonzero (with Q = 0 the solution is X = 0 and the "
                         "gain does not stabilise anything)", field="q")

    # diagonal state scaling x = D z (X_z = D X D): balances the Hamiltonian, whose blocks can
    # differ by many orders of magnitude (angles vs rates), for the matrix exponentials
    D = _scaling(sa, sb, sq, Rinv, tq.ravel(), n)
    Di = 1.0 / D
    sa_, sb_, sq_ = sa, sb, sq
    sa = _Scaled(sa_, Di[:, None] * D[None, :])
    sb = _Scaled(sb_, Di[:, None])
    sq = _Scaled(sq_, D[:, None] * D[None, :])
    sub = substeps
    X_end = np.zeros((n, n))
    periods_total = 0
    prev = None
    while True:
        grid, node_idx = _grid(phases, h, xg, sub)
        G = _backward_factors(sa, sb, sq, Rinv, grid, n)
        Xg, X_end, p, change = _iterate(G, X_end, n, tol, max_periods)
        periods_total += p
        Xs = Xg[node_idx]                                           # (N, g + 1, n, n)
        Bq = sb(tq.ravel())
        Kq = Rinv @ np.swapaxes(Bq, -1, -2) @ Xs[:, 1:].reshape((-1, n, n))
        K = np.einsum("g,kgij->kij", wg, Kq.reshape(phases, quad_nodes, m, n)) * Di
        X = Xs[:, 0] * (Di[:, None] * Di[None, :])
        if prev is not None:
            err = max(float(np.max(np.abs(X - prev[0]))) / max(float(np.max(np.abs(X))), 1e-300),
                      float(np.max(np.abs(K - prev[1]))) / max(float(np.max(np.abs(K))), 1e-300))
            if err <= rtol:
                break
            if sub >= max_substeps:
                raise SolverFailure(f"the periodic Riccati solution did not converge in the step "
                                    f"size: relative change {err:.3g} > rtol = {rtol:g} at "
                                    f"{sub} sub-steps per quadrature interval (max_substeps); "
                                    f"raise max_substeps or rtol", "not converged", "magnus4")
            sub *= 2
        prev = (X, K)
        if prev is not None and sub == substeps:
            sub *= 2

    ssa, ssb, ssq = sa, sb, sq          # the scaled samplers (Xg is the scaled solution)

    def solution(t):
        t = np.asarray(t, dtype=float)
        flat = np.mod(t.ravel(), period)
        out = np.empty((flat.size, n, n))
        for i, ti in enumerate(flat):
            j = min(int(np.searchsorted(grid, ti, side="right")), grid.size - 1)
            loc = np.linspace(ti, grid[j], 9)
            Gl = _backward_factors(ssa, ssb, ssq, Rinv, loc, n)
            Xi = Xg[j] if j < grid.size - 1 else X_end
            for k in range(Gl.shape[0] - 1, -1, -1):
                Xi = _mobius(Gl[k], Xi, n)
            out[i] = Xi * (Di[:, None] * Di[None, :])
        return out[0] if t.ndim == 0 else out.reshape(t.shape + (n, n))

    periods = periods_total
    sa, sb, sq = sa_, sb_, sq_
    times = np.arange(phases) * h

    def closed(t):
        t = np.asarray(t, dtype=float)
        k = np.mod(np.floor(t / h).astype(int), phases)
        Kt = K[k]
        if t.ndim == 0:
            return sa.scalar(t) - sb.scalar(t) @ Kt
        return sa(t) - sb(t) @ Kt

    if not closed_loop:
        return PeriodicLQRResult(times=times, X=X, K=K, exponents=np.empty(0, dtype=complex),
                                 multipliers=np.empty(0, dtype=complex),
                                 spectral_radius=math.nan, period=period, periods=periods,
                                 convergence=change, solution=solution)
    mu, info = floquet_multipliers(closed, period, method="magnus6", segments=phases,
                                   rtol=rtol_floquet, vectorized=True, return_info=True)
    with np.errstate(divide="ignore"):
        exps = np.log(mu.astype(complex)) / period
    order = np.argsort(-exps.real, kind="stable")
    return PeriodicLQRResult(times=times, X=X, K=K, exponents=exps[order], multipliers=mu[order],
                             spectral_radius=float(info.spectral_radius), period=period,
                             periods=periods, convergence=change, solution=solution)
