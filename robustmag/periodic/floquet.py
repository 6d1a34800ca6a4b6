"""Generic periodic linear systems: transition factors, monodromy, Floquet multipliers, lifting.

Everything here works for any periodic ``A(t)`` (``A(t + T) = A(t)``), not only the satellite
loop, and is batched so that a robust check over hundreds of parameter samples costs a handful
of numpy calls (theory: docs/certificates.md).

Conventions
-----------
Matrix functions
    ``a`` (and ``b`` for :func:`lifted_monodromy`) is either a constant array or a callable of
    time. Called with a scalar time ``t`` it returns ``(n, n)`` or ``(*batch, n, n)``. Called with
    a 1-D array of ``m`` times it may return ``(m, n, n)`` or ``(*batch, m, n, n)``: the time axis
    sits just before the two matrix axes. Such *vectorised* callables are detected automatically
    (the array result must have the expected shape and agree with scalar calls at the first and
    last times); a callable that accepts only scalars is evaluated in a per-time loop instead.
    Pass ``vectorized=True`` or ``False`` to skip the detection. Values must be real and finite.
Batch shape
    ``*batch`` is any number of leading axes (typically one: the inertia samples). Every output
    keeps it in front: factors ``(*batch, steps, n, n)``, monodromy ``(*batch, n, n)``,
    multipliers ``(*batch, n)``.
Ordering
    Factors are ordered in time, ``F_k = Φ(t_{k+1}, t_k)``, ``t_k = k T / steps``, and the
    monodromy is ``Φ(T, 0) = F_{N-1} ··· F_1 F_0`` (later factor on the left). SLICOT's
    MB03VD/MB03WD (the ``method="slicot"`` cross-check of :func:`periodic_eigvals`) work on
    ``A_1 A_2 ··· A_p``; they receive ``A_j = F_{N-j}`` (the reversed list), which the tests
    check against the formed product.
Multipliers
    Sorted by decreasing modulus, ties (complex-conjugate pairs) by decreasing angle, so the
    member with positive imaginary part comes first.
Eigenvalues of the product
    ``"periodic_schur"`` is a periodic QR (orthogonal) iteration written here in numpy, batched
    over items: it never forms the product and keeps small multipliers accurate relative to
    themselves. SLICOT's MB03WD (through slycot) was the intended engine but returns wrong small
    eigenvalues for products of more than a few factors with a wide spectrum (a known, open
    defect: SLICOT-Reference issue #3); it is kept as ``method="slicot"`` for cross-checks on
    short products only.

Units: ``period`` and the times passed to ``a`` are in the same (arbitrary) time unit, seconds
for the satellite; exponents are in 1/that unit.
"""

from __future__ import annotations

import functools
import math
import numbers
import warnings
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from robustmag.errors import InputError, SolverFailure

from . import magnus_kernel

__all__ = [
    "FloquetResult", "batched_expm", "factor_product", "floquet_exponents", "floquet_multipliers",
    "lifted_monodromy", "lifted_multipliers", "monodromy", "periodic_eigvals",
    "transition_factors",
]

METHODS = ("magnus4", "magnus6", "rk4", "ode")
"""Integrators of :func:`transition_factors`."""

EIG_METHODS = ("auto", "product", "periodic_schur")
"""Eigenvalue routes of :func:`floquet_multipliers`; :func:`periodic_eigvals` takes the last two
and the ``"slicot"`` cross-check."""

START_STEPS = {"magnus4": 64, "magnus6": 32, "rk4": 128, "ode": 4}
"""First resolution (segments per period) of the adaptive refinement, per method."""

DEFAULT_MAX_STEPS = 4096
DEFAULT_MAX_SUBSTEPS = 1024
START_SUBSTEPS = 2
DEFAULT_ODE_TOL = 1e-12

# Gauss-Legendre nodes on [0, 1].
_GAUSS = {
    "magnus4": np.array([0.5 - math.sqrt(3.0) / 6.0, 0.5 + math.sqrt(3.0) / 6.0]),
    "magnus6": np.array([0.5 - math.sqrt(15.0) / 10.0, 0.5, 0.5 + math.sqrt(15.0) / 10.0]),
}


# ---------------------------------------------------------------------------------------------
# Results
# ---------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class FloquetResult:
    """Floquet multipliers of one periodic system (or a batch) with their error estimate.

    Attributes
    ----------
    multipliers : ndarray, complex, shape (*batch, n)
        Characteristic multipliers (eigenvalues of the monodromy), sorted by decreasing modulus.
        Moduli above ~1e308 overflow to ``inf``; :func:`floquet_exponents` stays exact there.
    spectral_radius : ndarray or float, shape (*batch,)
        ``max |μ|``; the loop is asymptotically stable iff it is < 1.
    error_estimate : ndarray or float, shape (*batch,)
        ``max |μ_coarse - μ_fine|`` over eigenvalues matched by an optimal assignment, between
        the returned (fine) resolution and the one with half as many steps. For fourth-order
        methods this over-estimates the error of the returned multipliers by about 15x. It is
        ``inf`` when multipliers overflow; convergence is then judged on ``log μ`` weighted by
        ``|μ| / max(1, ρ)``, the same criterion without forming ``|μ|``.
    steps : int
        Resolution of the returned multipliers: segments per period (:func:`floquet_multipliers`)
        or Magnus sub-steps per sampling interval (:func:`lifted_multipliers`).
    method : str
        Integrator (one of :data:`METHODS`).
    eig_method : str
        ``"product"``, ``"periodic_schur"`` or, for a batch where ``eig="auto"`` chose both,
        ``"mixed"``.
    rtol : float
        Relative tolerance the refinement aimed at: ``error_estimate <= rtol * max(1, ρ)``.
    converged : bool
        Whether every item of the batch met ``rtol`` (a :class:`RuntimeWarning` is issued when
        not).
    samples : int or None
        Number of sampling intervals per period for a lifted (sampled-data) loop, else None.
    product_condition : ndarray or float, shape (*batch,)
        2-norm condition number of the formed monodromy (``inf`` if singular), the quantity
        ``eig="auto"`` compares with ``auto_cond``.
    """

    multipliers: np.ndarray
    spectral_radius: np.ndarray | float
    error_estimate: np.ndarray | float
    steps: int
    method: str
    eig_method: str
    rtol: float
    converged: bool
    samples: int | None
    product_condition: np.ndarray | float


class _Spectrum(NamedTuple):
    """Sorted eigenvalue data of a (flattened) batch of periodic products, shapes (K, n)."""

    mu: np.ndarray        # multipliers (inf/0 where they overflow/underflow)
    logmod: np.ndarray    # log |μ|, finite even when μ overflows
    angle: np.ndarray     # arg μ in (-π, π]
    schur: np.ndarray     # (K,) bool: periodic Schur route used
    cond: np.ndarray      # (K,) condition number of the formed product


# ---------------------------------------------------------------------------------------------
# Validation helpers
# ---------------------------------------------------------------------------------------------

def _check_choice(value, allowed, field):
    if not isinstance(value, str) or value not in allowed:
        raise InputError(f"expected {field} to be one of {', '.join(map(repr, allowed))}, got "
                         f"{value!r}; pick one of the listed values", field=field)
    return value


def _check_period(period):
    if isinstance(period, bool) or not isinstance(period, numbers.Real) \
            or not math.isfinite(float(period)) or float(period) <= 0.0:
        raise InputError(f"expected period to be a finite positive real number (time units of "
                         f"a(t)), got {period!r}; pass the period T of A(t + T) = A(t)",
                         field="period")
    return float(period)


def _check_int(value, field, minimum=1):
    if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < minimum:
        raise InputError(f"expected {field} to be an integer >= {minimum}, got {value!r}",
                         field=field)
    return int(value)


def _check_positive(value, field, minimum=0.0):
    if isinstance(value, bool) or not isinstance(value, numbers.Real) \
            or not math.isfinite(float(value)) or float(value) <= minimum:
        raise InputError(f"expected {field} to be a finite real number > {minimum:g}, got "
                         f"{value!r}", field=field)
    return float(value)


def _check_vectorized(vectorized):
    if vectorized is not None and not isinstance(vectorized, bool):
        raise InputError(f"expected vectorized to be None (detect), True or False, got "
                         f"{vectorized!r}", field="vectorized")
    return vectorized


def _real_finite_array(value, field, what):
    arr = np.asarray(value)
    if arr.dtype.kind == "c":
        raise InputError(f"expected {what} to be real, got complex values; periodic Schur and "
                         f"the error estimates assume real systems", field=field)
    if arr.dtype.kind not in "biuf":
        raise InputError(f"expected {what} to be a numeric array, got dtype {arr.dtype}",
                         field=field)
    arr = arr.astype(float, copy=False)
    if not np.all(np.isfinite(arr)):
        raise InputError(f"expected {what} to be finite, got NaN or inf at index "
                         f"{tuple(int(i) for i in np.argwhere(~np.isfinite(arr))[0])}; check "
                         f"the model for divisions by zero", field=field)
    return arr


def _check_factors(factors, field="factors"):
    arr = _real_finite_array(factors, field, field)
    if arr.ndim < 3 or arr.shape[-1] != arr.shape[-2] or arr.shape[-1] == 0 \
            or arr.shape[-3] == 0:
        raise InputError(f"expected {field} of shape (*batch, N, n, n) with N, n >= 1, got "
                         f"shape {arr.shape}", field=field)
    return arr


# ---------------------------------------------------------------------------------------------
# Evaluation of a(t), b(t)
# ---------------------------------------------------------------------------------------------

class _Sampler:
    """Evaluate a user matrix function on 1-D arrays of times -> ``(*batch, m, rows, cols)``."""

    def __init__(self, fun, field, vectorized):
        self.field = field
        self._vectorized = _check_vectorized(vectorized)
        if callable(fun):
            self._fun = fun
            self._const = None
            self._shape = None
        else:
            if vectorized is not None:
                raise InputError(f"vectorized applies only to a callable {field}(t); {field} "
                                 f"is a constant array, drop the option", field="vectorized")
            self._fun = None
            self._shape = None
            self._const = self._check(fun, None)

    @property
    def shape(self):
        """``(*batch, rows, cols)`` of one evaluation (probes at t = 0 when still unknown)."""
        if self._shape is None:
            self.scalar(0.0)
        return self._shape

    def _where(self, t):
        return f"{self.field}(t)" if t is None else f"{self.field}(t) at t = {t!r}"

    def _check(self, value, t):
        where = self._where(t)
        arr = np.asarray(value)
        if arr.dtype.kind == "c":
            raise InputError(f"expected {where} to be real, got complex values", field=self.field)
        if arr.dtype.kind not in "biuf":
            raise InputError(f"expected {where} to return a numeric array, got dtype "
                             f"{arr.dtype}", field=self.field)
        arr = arr.astype(float, copy=False)
        if arr.ndim < 2:
            raise InputError(f"expected {where} to return a matrix of shape (rows, cols) or "
                             f"(*batch, rows, cols), got shape {arr.shape}", field=self.field)
        if self._shape is None:
            self._shape = arr.shape
        elif arr.shape != self._shape:
            raise InputError(f"expected {where} to keep the shape {self._shape} it returned "
                             f"before, got {arr.shape}", field=self.field)
        if not np.all(np.isfinite(arr)):
            raise InputError(f"expected {where} to be finite, got NaN or inf; check the model "
                             f"for divisions by zero or an unbounded coefficient",
                             field=self.field)
        return arr

    def scalar(self, t):
        """One evaluation, shape ``(*batch, rows, cols)``."""
        if self._const is not None:
            return self._const
        return self._check(self._fun(float(t)), float(t))

    def __call__(self, times):
        times = np.asarray(times, dtype=float).reshape(-1)
        m = times.size
        if self._const is not None:
            return np.broadcast_to(self._const[..., None, :, :],
                                   self._shape[:-2] + (m,) + self._shape[-2:])
        first = self.scalar(times[0])
        if m == 1:
            return first[..., None, :, :]
        if self._vectorized is not False:
            out = self._vector_call(times, first)
            if out is not None:
                return out
        rest = [self.scalar(t) for t in times[1:]]
        return np.stack([first, *rest], axis=-3)

    def _vector_call(self, times, first):
        """Vectorised evaluation, or None (and remember it) when the callable is scalar-only."""
        expected = self._shape[:-2] + (times.size,) + self._shape[-2:]
        detail = ""
        try:
            raw = np.asarray(self._fun(times))
        except Exception:  # detection: a scalar-only callable may fail on arrays
            if self._vectorized:
                raise
            self._vectorized = False
            return None
        ok = raw.shape == expected and raw.dtype.kind in "biuf"
        if ok:
            out = raw.astype(float, copy=False)
            if self._vectorized is None:  # first time: verify against scalar calls
                last = self.scalar(times[-1])
                scale = max(float(np.max(np.abs(first), initial=0.0)),
                            float(np.max(np.abs(last), initial=0.0)), 1e-300)
                ok = (np.allclose(out[..., 0, :, :], first, rtol=1e-10, atol=1e-12 * scale)
                      and np.allclose(out[..., -1, :, :], last, rtol=1e-10,
                                      atol=1e-12 * scale))
                detail = "" if ok else "; its values disagree with scalar calls"
        else:
            detail = f"; got shape {raw.shape}"
        if not ok:
            if self._vectorized:
                raise InputError(f"vectorized=True but {self.field}(t) with t of shape "
                                 f"({times.size},) did not return shape {expected}{detail}; "
                                 f"pass vectorized=None to fall back to scalar calls",
                                 field=self.field)
            self._vectorized = False
            return None
        self._vectorized = True
        if not np.all(np.isfinite(out)):
            bad = np.argwhere(~np.isfinite(out))[0][-3]
            raise InputError(f"expected {self._where(float(times[bad]))} to be finite, got NaN "
                             f"or inf; check the model for divisions by zero or an unbounded "
                             f"coefficient", field=self.field)
        return out


def _square_sampler(a, vectorized):
    sampler = _Sampler(a, "a", vectorized)
    shape = sampler.shape
    if shape[-1] != shape[-2] or shape[-1] == 0:
        raise InputError(f"expected a(t) to be square, shape (n, n) or (*batch, n, n) with "
                         f"n >= 1, got {shape}; a(t) is the state matrix of dx/dt = A(t) x",
                         field="a")
    return sampler


class _Augmented:
    """Sampler of ``[[A(t), B(t)], [0, 0]]`` (zero-order-hold augmented system)."""

    def __init__(self, sa, sb):
        self.sa, self.sb = sa, sb
        n = sa.shape[-1]
        if sb.shape[-2] != n or sb.shape[-1] == 0:
            raise InputError(f"expected b(t) of shape ({n}, m) or (*batch, {n}, m) to match "
                             f"a(t) with n = {n}, got {sb.shape}", field="b")
        try:
            self.batch = np.broadcast_shapes(sa.shape[:-2], sb.shape[:-2])
        except ValueError:
            raise InputError(f"expected a(t) and b(t) batch shapes to broadcast, got "
                             f"{sa.shape[:-2]} and {sb.shape[:-2]}", field="b") from None
        self.n, self.m = n, sb.shape[-1]
        self.shape = self.batch + (n + self.m, n + self.m)

    def _build(self, amat, bmat, lead):
        out = np.zeros(self.batch + lead + (self.n + self.m,) * 2)
        out[..., :self.n, :self.n] = amat
        out[..., :self.n, self.n:] = bmat
        return out

    def scalar(self, t):
        return self._build(self.sa.scalar(t), self.sb.scalar(t), ())

    def __call__(self, times):
        times = np.asarray(times, dtype=float).reshape(-1)
        return self._build(self.sa(times), self.sb(times), (times.size,))


# ---------------------------------------------------------------------------------------------
# Batched matrix exponential
# ---------------------------------------------------------------------------------------------

# Largest 1-norm θ_m for which the degree-m Taylor remainder satisfies
# e^θ Σ_{k>m} θ^k / k! <= 2^-53 (relative truncation error below the unit round-off).
_TAYLOR = ((4, 1.67e-3, 2), (8, 6.93e-2, 3), (12, 0.326, 4), (18, 1.08, 4))


def _taylor(x, m, q):
    """Degree-m Taylor polynomial of exp at a stack x, Paterson–Stockmeyer with block q."""
    n = x.shape[-1]
    coef = [1.0 / math.factorial(k) for k in range(m + 1)]
    pows = [x]
    for _ in range(2, q + 1):
        pows.append(pows[-1] @ x)                      # x, x^2, ..., x^q
    low = np.stack(pows[:q - 1]).reshape(q - 1, -1)     # x ... x^(q-1), one BLAS pass per block
    diag = np.arange(n)

    def block(j):
        cs = np.array([coef[j * q + i] if j * q + i <= m else 0.0 for i in range(1, q)])
        acc = (cs @ low).reshape(x.shape)
        acc[..., diag, diag] += coef[j * q]
        return acc

    r = m // q
    res = block(r)
    for j in range(r - 1, -1, -1):
        res = res @ pows[q - 1]
        res += block(j)
    return res

# Stacks are processed in chunks of about this many entries (256 kB): the Taylor evaluation is
# memory-bound and runs ~2x faster when each chunk stays in cache.
_EXPM_CHUNK_ELEMENTS = 1 << 15


def _expm_stack(flat):
    """expm of a (K, n, n) stack (no validation)."""
    norm = np.abs(flat).sum(axis=-2).max(axis=-1)
    out = np.empty_like(flat)
    degree = np.full(norm.shape, len(_TAYLOR) - 1)
    for level in range(len(_TAYLOR) - 2, -1, -1):
        degree[norm <= _TAYLOR[level][1]] = level
    for level, (m, theta, q) in enumerate(_TAYLOR):
        idx = np.nonzero(degree == level)[0]
        if idx.size == 0:
            continue
        sub = flat[idx] if idx.size < flat.shape[0] else flat
        if level < len(_TAYLOR) - 1:
            out[idx] = _taylor(sub, m, q)
            continue
        s = np.maximum(0, np.ceil(np.log2(norm[idx] / theta))).astype(int)
        res = _taylor(sub * np.exp2(-s)[:, None, None], m, q)
        for k in range(int(s.max(initial=0))):
            sel = np.nonzero(s > k)[0]
            if sel.size == res.shape[0]:
                res = res @ res
            else:
                res[sel] = res[sel] @ res[sel]
        out[idx] = res
    return out


def batched_expm(x):
    """Matrix exponential of a stack of matrices, fully vectorised.

    Parameters
    ----------
    x : array_like, shape (..., n, n)
        Real or complex, finite.

    Returns
    -------
    ndarray, shape (..., n, n)
        ``expm(x[i])`` for every leading index.

    Notes
    -----
    Scaling and squaring with a truncated Taylor series evaluated by Paterson–Stockmeyer
    (degrees 4, 8, 12, 18, chosen per matrix from its 1-norm so that the truncation error is
    below the unit round-off; larger norms are scaled by 2^-s to θ_18 = 1.08 and squared back).
    It avoids the per-matrix linear solve of Padé approximants: on a stack of 34 048 6x6
    matrices (532 systems x 64 segments) it is about 10x faster than ``scipy.linalg.expm``, with
    which the tests check it agrees to ~1e-13 relative.
    """
    arr = np.asarray(x)
    if arr.dtype.kind not in "biufc":
        raise InputError(f"expected x to be a numeric array, got dtype {arr.dtype}", field="x")
    if arr.ndim < 2 or arr.shape[-1] != arr.shape[-2]:
        raise InputError(f"expected x of shape (..., n, n), got {arr.shape}", field="x")
    if not np.all(np.isfinite(arr)):
        raise InputError("expected x to be finite, got NaN or inf", field="x")
    return _expm(arr.astype(np.result_type(arr.dtype, float), copy=False))


def _expm(arr):
    """expm of a validated (..., n, n) float or complex array, in cache-sized chunks."""
    shape = arr.shape
    flat = arr.reshape((-1,) + shape[-2:])
    out = np.empty_like(flat)
    chunk = max(1, _EXPM_CHUNK_ELEMENTS // (shape[-1] * shape[-1]))
    for lo in range(0, flat.shape[0], chunk):
        out[lo:lo + chunk] = _expm_stack(flat[lo:lo + chunk])
    return out.reshape(shape)


# ---------------------------------------------------------------------------------------------
# Products
# ---------------------------------------------------------------------------------------------

def _tree_product(f, normalize=False):
    """``F_{N-1} ··· F_0`` along axis -3 in O(log N) vectorised levels.

    With ``normalize`` each partial product is divided by its largest entry and the logarithm of
    the scale is returned too: product = exp(logscale) * normalised product.
    """
    logscale = np.zeros(f.shape[:-2])
    while f.shape[-3] > 1:
        if f.shape[-3] % 2:
            pad = np.broadcast_to(np.eye(f.shape[-1]), f.shape[:-3] + (1,) + f.shape[-2:])
            f = np.concatenate([f, pad], axis=-3)
            logscale = np.concatenate([logscale, np.zeros(logscale.shape[:-1] + (1,))], axis=-1)
        f = f[..., 1::2, :, :] @ f[..., 0::2, :, :]
        logscale = logscale[..., 1::2] + logscale[..., 0::2]
        if normalize:
            big = np.max(np.abs(f), axis=(-2, -1))
            big = np.where(big > 0, big, 1.0)
            f = f / big[..., None, None]
            logscale = logscale + np.log(big)
    if normalize:
        return f[..., 0, :, :], logscale[..., 0]
    return f[..., 0, :, :]


def factor_product(factors):
    """Ordered product ``F_{N-1} ··· F_1 F_0`` of transition factors (later on the left).

    Parameters
    ----------
    factors : array_like, shape (*batch, N, n, n)
        Real, finite factors in time order, as returned by :func:`transition_factors` or
        :func:`lifted_monodromy`.

    Returns
    -------
    ndarray, shape (*batch, n, n)
        The monodromy ``Φ(T, 0)`` (or the lifted one-period map).
    """
    return _tree_product(_check_factors(factors))


# ---------------------------------------------------------------------------------------------
# Transition factors
# ---------------------------------------------------------------------------------------------

def _magnus_omega(amat, h, method):
    """Magnus exponent of one segment from A at the Gauss nodes, amat (..., q, n, n)."""
    if method == "magnus4":
        a1, a2 = amat[..., 0, :, :], amat[..., 1, :, :]
        return (0.5 * h) * (a1 + a2) + (math.sqrt(3.0) / 12.0 * h * h) * (a2 @ a1 - a1 @ a2)
    # Sixth-order Magnus with three Gauss–Legendre nodes (Blanes, Casas, Oteo & Ros,
    # "The Magnus expansion and some of its applications", Phys. Rep. 470, 2009).
    a1, a2, a3 = amat[..., 0, :, :], amat[..., 1, :, :], amat[..., 2, :, :]
    al1 = h * a2
    al2 = (math.sqrt(15.0) * h / 3.0) * (a3 - a1)
    al3 = (10.0 * h / 3.0) * (a3 - 2.0 * a2 + a1)
    c1 = al1 @ al2 - al2 @ al1
    x = 2.0 * al3 + c1
    c2 = (-1.0 / 60.0) * (al1 @ x - x @ al1)
    y = -20.0 * al1 - al3 + c1
    z = al2 + c2
    return al1 + al3 / 12.0 + (y @ z - z @ y) / 240.0


def _factors(sampler, period, steps, method, ode_tol):
    """Per-segment transition matrices, shape ``(*batch, steps, n, n)``."""
    h = period / steps
    k = np.arange(steps, dtype=float)
    if method in _GAUSS:
        c = _GAUSS[method]
        amat = sampler(((k[:, None] + c[None, :]) * h).reshape(-1))
        lead, n = amat.shape[:-3], amat.shape[-1]
        flat = amat.reshape((-1, c.size, n, n))               # (batch * steps, q, n, n)
        out = magnus_kernel.magnus_factors(flat, h, method)   # compiled; None: numpy route
        if out is None:
            out = np.empty((flat.shape[0], n, n))
            chunk = max(1, _EXPM_CHUNK_ELEMENTS // (n * n))   # cache-sized: memory-bound work
            for lo in range(0, flat.shape[0], chunk):
                out[lo:lo + chunk] = _expm_stack(_magnus_omega(flat[lo:lo + chunk], h, method))
        return out.reshape(lead + (steps, n, n))
    if method == "rk4":
        amat = sampler(np.arange(2 * steps + 1, dtype=float) * (0.5 * h))
        a0, am, a1 = amat[..., 0:-1:2, :, :], amat[..., 1::2, :, :], amat[..., 2::2, :, :]
        eye = np.eye(amat.shape[-1])
        k1 = a0
        k2 = am @ (eye + (0.5 * h) * k1)
        k3 = am @ (eye + (0.5 * h) * k2)
        k4 = a1 @ (eye + h * k3)
        return eye + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    return _ode_factors(sampler, period, steps, ode_tol)


def _ode_factors(sampler, period, steps, tol):
    """Reference: DOP853 per segment from the identity (slow; batch integrated jointly)."""
    from scipy.integrate import solve_ivp

    shape = sampler.shape
    y0 = np.broadcast_to(np.eye(shape[-1]), shape).reshape(-1).copy()

    def rhs(t, y):
        return (sampler.scalar(t) @ y.reshape(shape)).reshape(-1)

    out = np.empty(shape[:-2] + (steps,) + shape[-2:])
    for k in range(steps):
        t0, t1 = k * period / steps, (k + 1) * period / steps
        sol = solve_ivp(rhs, (t0, t1), y0, method="DOP853", rtol=tol, atol=tol)
        if not sol.success:
            raise SolverFailure(f"solve_ivp failed on segment [{t0}, {t1}]: {sol.message}; "
                                f"loosen ode_tol or use a Magnus method",
                                status=str(sol.message), solver="scipy.integrate.solve_ivp")
        out[..., k, :, :] = sol.y[:, -1].reshape(shape)
    return out


def _check_ode_tol(ode_tol, method):
    if ode_tol is None:
        return DEFAULT_ODE_TOL
    if method != "ode":
        raise InputError(f"ode_tol applies only to method='ode', got method={method!r}; drop "
                         f"ode_tol or use method='ode'", field="ode_tol")
    return _check_positive(ode_tol, "ode_tol")


def transition_factors(a, period, steps=64, method="magnus4", *, vectorized=None, ode_tol=None):
    """Transition matrices ``Φ(t_{k+1}, t_k)`` of ``dx/dt = A(t) x`` on a uniform grid.

    Parameters
    ----------
    a : callable or array_like
        ``a(t)`` -> ``(n, n)`` or ``(*batch, n, n)``; with a 1-D array of times, optionally
        ``(m, n, n)`` / ``(*batch, m, n, n)`` (see the module conventions). A constant array
        means a constant ``A``. Units: 1/time.
    period : float
        Period ``T`` (> 0), same time unit as ``t``.
    steps : int, optional
        Number ``N`` of uniform segments on ``[0, T]``, ``t_k = k T / N``.
    method : {"magnus4", "magnus6", "rk4", "ode"}, optional
        ``"magnus4"``: 4th-order Magnus, 2-point Gauss–Legendre,
        ``Ω = h/2 (A_1 + A_2) + (√3/12) h² [A_2, A_1]``, ``F = expm(Ω)``.
        ``"magnus6"``: 6th-order Magnus, 3-point Gauss–Legendre (Blanes et al. 2009).
        ``"rk4"``: classical Runge–Kutta on ``dΦ/dt = A Φ`` (cheapest; no exact det).
        ``"ode"``: independent reference, DOP853 (``scipy.integrate.solve_ivp``) per segment
        from the identity with ``rtol = atol = ode_tol``; slow, scalar calls of ``a``.
        Magnus factors are exact for constant ``A`` and have ``det F = exp(∫ tr A)`` to the
        accuracy of Gauss quadrature.
    vectorized : bool or None, optional
        Whether ``a`` accepts an array of times; None detects it.
    ode_tol : float, optional
        Tolerance of ``method="ode"`` (default 1e-12); an error for other methods.

    Returns
    -------
    ndarray, shape (*batch, steps, n, n)
        ``F_k = Φ(t_{k+1}, t_k)`` in time order.

    Notes
    -----
    Magnus and RK4 need O(1) calls of a vectorised ``a``: one call with all ``q·N`` nodes
    (``q`` = 2, 3 or 2N+1 grid points for RK4) and one batched :func:`batched_expm`. The Magnus
    factors are formed by a compiled loop when numba is installed
    (:mod:`robustmag.periodic.magnus_kernel`; ``ROBUSTMAG_MAGNUS_ENGINE=numpy`` forces the
    numpy route, equal to rounding).
    """
    period = _check_period(period)
    steps = _check_int(steps, "steps")
    method = _check_choice(method, METHODS, "method")
    ode_tol = _check_ode_tol(ode_tol, method)
    return _factors(_square_sampler(a, vectorized), period, steps, method, ode_tol)


def monodromy(a, period, steps=64, method="magnus4", *, vectorized=None, ode_tol=None):
    """Monodromy ``Φ(T, 0) = F_{N-1} ··· F_0`` of ``dx/dt = A(t) x``.

    Parameters are those of :func:`transition_factors`.

    Returns
    -------
    ndarray, shape (*batch, n, n)
        State transition over one period; its eigenvalues are the Floquet multipliers. For
        multipliers spanning many orders of magnitude prefer :func:`floquet_multipliers`, which
        does not need the formed product.
    """
    return _tree_product(transition_factors(a, period, steps, method, vectorized=vectorized,
                                            ode_tol=ode_tol))


# ---------------------------------------------------------------------------------------------
# Eigenvalues of periodic products
# ---------------------------------------------------------------------------------------------

def _sort_spectrum(mu, logmod, angle):
    order = np.lexsort((-angle, -logmod), axis=-1)
    take = lambda v: np.take_along_axis(v, order, axis=-1)  # noqa: E731
    return take(mu), take(logmod), take(angle)


def _finish(logmod, angle, mu_direct):
    """Multipliers from (log|μ|, arg μ), using the directly computed value where it is usable."""
    with np.errstate(over="ignore", under="ignore", invalid="ignore"):
        mag = np.exp(logmod)
        cos, sin = np.cos(angle), np.sin(angle)
        # avoid inf * 0 = nan for real multipliers beyond the double range
        rebuilt = (np.where(cos == 0, 0.0, mag * cos) + 1j * np.where(sin == 0, 0.0, mag * sin))
    good = np.isfinite(mu_direct) & (mu_direct != 0)
    return np.where(good, mu_direct, rebuilt)


def _spectrum_product(f):
    """Eigenvalues of the formed (normalised) product; f (K, N, n, n)."""
    prod, logscale = _tree_product(f, normalize=True)
    lam = np.linalg.eigvals(prod)
    sv = np.linalg.svd(prod, compute_uv=False)
    with np.errstate(divide="ignore", invalid="ignore"):
        cond = np.where(sv[..., -1] > 0, sv[..., 0] / sv[..., -1], np.inf)
        logmod = logscale[..., None] + np.log(np.abs(lam))
    angle = np.angle(lam)
    with np.errstate(over="ignore", under="ignore", invalid="ignore"):
        direct = lam * np.exp(logscale)[..., None]
    mu = _finish(logmod, angle, direct)
    return mu, logmod, angle, cond


# Periodic Schur iteration: a cut between diagonal positions j-1 and j is accepted once the
# leading j-dimensional subspace moves by less than this over one period (absolute, |W| <= 1);
# the eigenvalues of the blocks between accepted cuts are then accurate to about this, relative.
_CUT_TOL = 1e-13
# A block (cluster) is accepted when its log-moduli span at most this (a factor 1e6), so that its
# formed, normalised product loses at most ~1e6 eps relative accuracy.
_CLUSTER_SPREAD = math.log(1e6)
_MAX_SWEEPS = 64


def _qr_positive(x):
    """Batched QR with a non-negative diagonal of R."""
    q, r = np.linalg.qr(x)
    sign = np.where(np.diagonal(r, axis1=-2, axis2=-1) < 0, -1.0, 1.0)
    return q * sign[..., None, :], r * sign[..., :, None]


def _clusters(cut, ell):
    """Blocks [(lo, hi), ...] between accepted cuts, and whether each spans <= _CLUSTER_SPREAD."""
    n = ell.size
    bounds = [0] + [j for j in range(1, n) if cut[j - 1]] + [n]
    blocks = list(zip(bounds[:-1], bounds[1:]))
    ok = True
    for lo, hi in blocks:
        if hi - lo > 1:
            part = ell[lo:hi]
            if np.all(np.isneginf(part)):
                continue
            spread = float(np.max(part) - np.min(part))
            ok = ok and spread <= _CLUSTER_SPREAD
    return tuple(blocks), ok


def _spectrum_periodic_schur(f):
    """Eigenvalues of F_{N-1} ··· F_0 by periodic QR (orthogonal) iteration; f (K, N, n, n).

    Each sweep computes ``F_k Q_k = Q_{k+1} R_k`` (k = 0 ... N-1, Q_0 from the previous sweep),
    i.e. unshifted QR iteration on the product carried out factor by factor. It converges to the
    periodic Schur form ordered by decreasing modulus, each nested invariant subspace at the
    rate of its modulus gap, so spectra spanning many orders of magnitude (the hard case) need
    two or three sweeps. Positions whose moduli are close (complex pairs, near-equal real
    multipliers) stay coupled and are handled as small blocks: the eigenvalues of a block are
    those of ``W_II · Π_k R_k[I, I]`` with ``W = Q_0' Q_N``, the product normalised as it is
    formed. Moduli come from sums of logarithms of the diagonals, so they never overflow.
    """
    k_items, n_fac, n = f.shape[0], f.shape[1], f.shape[-1]
    mu = np.empty((k_items, n), dtype=complex)
    logmod = np.empty((k_items, n))
    angle = np.empty((k_items, n))
    q0 = np.broadcast_to(np.eye(n), (k_items, n, n)).copy()
    active = np.arange(k_items)
    unresolved = 0
    for sweep in range(_MAX_SWEEPS):
        fa = f[active]
        qa0 = q0[active]
        q = qa0
        r = np.empty(fa.shape)
        for k in range(n_fac):
            q, r[:, k] = _qr_positive(fa[:, k] @ q)
        w = np.swapaxes(qa0, -1, -2) @ q
        with np.errstate(divide="ignore"):
            ell = np.log(np.diagonal(r, axis1=-2, axis2=-1)).sum(axis=1)       # (Ka, n)
        cut = np.stack([np.max(np.abs(w[:, j:, :j]), axis=(-2, -1)) <= _CUT_TOL
                        for j in range(1, n)], axis=-1) if n > 1 else np.zeros((len(active), 0),
                                                                                dtype=bool)
        last = sweep == _MAX_SWEEPS - 1
        groups = {}
        for i in range(len(active)):
            blocks, ok = _clusters(cut[i], ell[i])
            if ok or last:
                groups.setdefault(blocks, []).append(i)
                unresolved += not ok
        for blocks, members in groups.items():
            idx = np.array(members)
            out = active[idx]
            for lo, hi in blocks:
                if hi - lo == 1:
                    wii = w[idx, lo, lo]
                    logmod[out, lo] = ell[idx, lo]
                    angle[out, lo] = np.where(wii < 0, np.pi, 0.0)
                    with np.errstate(over="ignore", under="ignore"):
                        mu[out, lo] = np.sign(wii) * np.exp(ell[idx, lo])
                    continue
                blk, scale = _tree_product(r[idx][:, :, lo:hi, lo:hi], normalize=True)
                lam = np.linalg.eigvals(w[idx, lo:hi, lo:hi] @ blk)
                with np.errstate(divide="ignore"):
                    logmod[out, lo:hi] = scale[:, None] + np.log(np.abs(lam))
                angle[out, lo:hi] = np.angle(lam)
                with np.errstate(over="ignore", under="ignore", invalid="ignore"):
                    mu[out, lo:hi] = lam * np.exp(scale)[:, None]
        done = np.zeros(len(active), dtype=bool)
        for members in groups.values():
            done[members] = True
        q0[active] = q
        active = active[~done]
        if active.size == 0:
            break
    if unresolved:
        warnings.warn(f"periodic Schur iteration left, for {unresolved} item(s), a block of "
                      f"multipliers spanning more than a factor 1e6 after {_MAX_SWEEPS} sweeps; "
                      f"the smallest members of such a block may be inaccurate", RuntimeWarning,
                      stacklevel=4)
    return _finish(logmod, angle, mu), logmod, angle


@functools.lru_cache(maxsize=32)
def _schur_masks(n, p):
    """Masks keeping H_1 upper Hessenberg and H_2 ... H_p upper triangular, shape (n, n, p)."""
    mask = np.broadcast_to(np.triu(np.ones((n, n)))[:, :, None], (n, n, p)).copy()
    mask[:, :, 0] = np.triu(np.ones((n, n)), -1)
    mask.setflags(write=False)
    return mask


def _spectrum_slicot(f):
    """SLICOT MB03VD (periodic Hessenberg) + MB03WD (periodic Schur) through slycot."""
    import slycot
    from slycot.exceptions import SlycotError, SlycotResultWarning

    k_items, p, n = f.shape[0], f.shape[1], f.shape[-1]
    mu = np.empty((k_items, n), dtype=complex)
    for i in range(k_items):
        # SLICOT's product is A_1 A_2 ··· A_p, so A_j = F_{N-j}; Fortran layout (n, n, p).
        h = np.asfortranarray(np.moveaxis(f[i, ::-1], 0, -1))
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("error", SlycotResultWarning)
                hq, _ = slycot.mb03vd(n, 1, n, h)
                hq = np.asfortranarray(hq * _schur_masks(n, p))   # drop the stored reflectors
                _, _, w = slycot.mb03wd("E", "N", n, 1, n, 1, n, hq, np.zeros_like(hq))
        except (SlycotError, SlycotResultWarning) as exc:
            raise SolverFailure(f"SLICOT periodic Schur failed: {exc}; use "
                                f"method='periodic_schur'", status=str(exc),
                                solver="slycot.mb03vd/mb03wd") from exc
        mu[i] = w
    with np.errstate(divide="ignore"):
        logmod = np.log(np.abs(mu))
    return mu, logmod, np.angle(mu)


def _spectrum(f, eig, auto_cond=1e8):
    """Sorted spectrum of f (K, N, n, n) by route eig."""
    k = f.shape[0]
    mu, logmod, angle, cond = _spectrum_product(f)
    if eig == "slicot":
        mu, logmod, angle = _spectrum_slicot(f)
        schur = np.ones(k, dtype=bool)
    else:
        if eig == "periodic_schur":
            schur = np.ones(k, dtype=bool)
        elif eig == "product":
            schur = np.zeros(k, dtype=bool)
        else:
            schur = ~(cond <= auto_cond)
        idx = np.nonzero(schur)[0]
        if idx.size:
            mu[idx], logmod[idx], angle[idx] = _spectrum_periodic_schur(f[idx])
    mu, logmod, angle = _sort_spectrum(mu, logmod, angle)
    return _Spectrum(mu, logmod, angle, schur, cond)


def periodic_eigvals(factors, *, method="periodic_schur"):
    """Eigenvalues of the product ``F_{N-1} ··· F_1 F_0`` without forming it.

    Parameters
    ----------
    factors : array_like, shape (N, n, n) or (*batch, N, n, n)
        Real, finite factors in time order (later factor on the left of the product).
    method : {"periodic_schur", "product", "slicot"}, optional
        ``"periodic_schur"``: periodic QR iteration on the factors (numpy, batched), converging
        to the periodic Schur form ordered by modulus; moduli from sums of logarithms of the
        triangular diagonals, so small multipliers stay accurate relative to themselves and
        nothing overflows. Typically 1–3 sweeps of N batched QR factorisations.
        ``"product"``: forms the product (normalised, O(log N) batched matmuls) and calls
        ``numpy.linalg.eigvals``; eigenvalues below ``~eps * cond`` relative to the largest are
        lost.
        ``"slicot"``: SLICOT MB03VD + MB03WD through slycot, one call per item, kept as a
        cross-check only: MB03WD loses relative accuracy of small eigenvalues as the number of
        factors grows (SLICOT-Reference issue #3; in the tests 1e-3 relative error on an
        ``e^-30`` multiplier already with 2 factors, Z' A Z residuals up to 1e-3 with 256).

    Returns
    -------
    ndarray, complex, shape (n,) or (*batch, n)
        Eigenvalues sorted by decreasing modulus (conjugate pairs: positive imaginary part first).

    Notes
    -----
    Range of validity: the returned complex values overflow to ``inf`` / underflow to 0 outside
    ~[1e-308, 1e308] (the logarithms used by :func:`floquet_exponents` do not).
    """
    method = _check_choice(method, ("periodic_schur", "product", "slicot"), "method")
    f = _check_factors(factors)
    batch, tail = f.shape[:-3], f.shape[-3:]
    spec = _spectrum(f.reshape((-1,) + tail), method)
    return spec.mu.reshape(batch + (tail[-1],))


# ---------------------------------------------------------------------------------------------
# Floquet multipliers with a two-resolution error estimate
# ---------------------------------------------------------------------------------------------

def _wrap(x):
    return (x + np.pi) % (2.0 * np.pi) - np.pi


def _compare(coarse, fine):
    """Per item: max |Δμ| and the same divided by max(1, ρ) (overflow-safe), eigenvalues matched
    by an optimal assignment."""
    from scipy.optimize import linear_sum_assignment

    k = fine.mu.shape[0]
    abs_err = np.empty(k)
    rel_err = np.empty(k)
    for i in range(k):
        mc, mf = coarse.mu[i], fine.mu[i]
        finite = np.all(np.isfinite(mc)) and np.all(np.isfinite(mf))
        if finite:
            cost = np.abs(mc[:, None] - mf[None, :])
        else:
            dl = coarse.logmod[i][:, None] - fine.logmod[i][None, :]
            dl = np.where(np.isnan(dl), 0.0, dl)                 # -inf - -inf: both zero
            cost = np.abs(dl) + np.abs(_wrap(coarse.angle[i][:, None] - fine.angle[i][None, :]))
        row, col = linear_sum_assignment(np.nan_to_num(cost, nan=1e300, posinf=1e300))
        lmax = float(np.max(fine.logmod[i]))
        if finite:
            abs_err[i] = float(np.max(np.abs(mc[row] - mf[col])))
            rel_err[i] = abs_err[i] / max(1.0, float(np.max(np.abs(mf))))
        else:
            # |Δμ| ≈ |μ| |Δ log μ|, weighted by |μ| / max(1, ρ) without forming |μ|.
            dlog = np.abs((coarse.logmod[i][row] - fine.logmod[i][col])
                          + 1j * _wrap(coarse.angle[i][row] - fine.angle[i][col]))
            dlog = np.where(np.isnan(dlog), 0.0, dlog)
            weight = np.exp(fine.logmod[i][col] - max(0.0, lmax))
            rel_err[i] = float(np.max(dlog * weight))
            with np.errstate(over="ignore"):
                scale = max(1.0, float(np.exp(lmax)))
            abs_err[i] = rel_err[i] * scale if rel_err[i] > 0 else 0.0
    return abs_err, rel_err


def _refine(compute, *, given, start, cap, rtol, what, stacklevel):
    """Two-resolution (n, 2n) evaluation, doubling n from start until rel error <= rtol."""
    n = given if given is not None else max(1, min(start, cap // 2))
    coarse = compute(n)
    while True:
        fine = compute(2 * n)
        abs_err, rel_err = _compare(coarse, fine)
        converged = bool(np.all(rel_err <= rtol))
        if given is not None or converged or 4 * n > cap:
            break
        coarse, n = fine, 2 * n
    if not converged:
        worst = float(np.max(rel_err))
        warnings.warn(f"Floquet multipliers not converged to rtol = {rtol:g}: relative "
                      f"two-resolution difference {worst:.3g} at {what} = {2 * n}; raise "
                      f"{'the ' + what + ' cap' if given is None else what} or use a "
                      f"higher-order method", RuntimeWarning, stacklevel=stacklevel)
    return fine, abs_err, 2 * n, converged


def _check_eig_options(eig, rtol, auto_cond):
    eig = _check_choice(eig, EIG_METHODS, "eig")
    rtol = _check_positive(rtol, "rtol")
    if auto_cond is None:
        auto_cond = 1e8
    elif eig != "auto":
        raise InputError(f"auto_cond applies only to eig='auto', got eig={eig!r}; drop "
                         f"auto_cond", field="auto_cond")
    else:
        auto_cond = _check_positive(auto_cond, "auto_cond", minimum=1.0)
    return eig, rtol, auto_cond


def _check_steps_cap(steps, cap, default_cap, names):
    if steps is not None:
        steps = _check_int(steps, names[0])
        if cap is not None:
            raise InputError(f"{names[1]} bounds the adaptive refinement, which a fixed "
                             f"{names[0]} = {steps} switches off; drop one of them",
                             field=names[1])
        return steps, None
    return None, _check_int(cap if cap is not None else default_cap, names[1], minimum=2)


def _result(spec, abs_err, batch, steps, method, rtol, converged, samples):
    n = spec.mu.shape[-1]
    rho = np.max(np.abs(spec.mu), axis=-1)
    if np.all(spec.schur):
        eig_method = "periodic_schur"
    elif not np.any(spec.schur):
        eig_method = "product"
    else:
        eig_method = "mixed"
    shaped = lambda v: v.reshape(batch) if batch else float(v[0])  # noqa: E731
    return FloquetResult(
        multipliers=spec.mu.reshape(batch + (n,)), spectral_radius=shaped(rho),
        error_estimate=shaped(abs_err), steps=int(steps), method=method, eig_method=eig_method,
        rtol=rtol, converged=converged, samples=samples, product_condition=shaped(spec.cond))


def _floquet(a, period, steps, method, eig, rtol, max_steps, auto_cond, vectorized, ode_tol,
             segments=1, min_steps=None):
    period = _check_period(period)
    method = _check_choice(method, METHODS, "method")
    ode_tol = _check_ode_tol(ode_tol, method)
    eig, rtol, auto_cond = _check_eig_options(eig, rtol, auto_cond)
    steps, cap = _check_steps_cap(steps, max_steps, DEFAULT_MAX_STEPS, ("steps", "max_steps"))
    segments = _check_int(segments, "segments")
    start = START_STEPS[method]
    if min_steps is not None:
        if steps is not None:
            raise InputError(f"min_steps starts the adaptive refinement, which a fixed steps = "
                             f"{steps} switches off; drop one of them", field="min_steps")
        start = max(start, _check_int(min_steps, "min_steps"))
        cap = max(cap, 4 * start)
    if segments > 1:
        if steps is not None and steps % segments:
            raise InputError(f"steps: expected a multiple of segments = {segments} (no step may "
                             f"straddle a breakpoint of A), got {steps}", field="steps")
        start = -(-start // segments) * segments
        cap = None if cap is None else max(cap, 4 * start)
    sampler = _square_sampler(a, vectorized)
    batch = sampler.shape[:-2]
    n = sampler.shape[-1]

    def compute(nsteps):
        f = _factors(sampler, period, nsteps, method, ode_tol)
        f = np.broadcast_to(f, batch + f.shape[-3:]).reshape((-1, nsteps, n, n))
        return _spectrum(f, eig, auto_cond)

    spec, abs_err, final, converged = _refine(compute, given=steps, start=start,
                                              cap=cap, rtol=rtol, what="steps", stacklevel=5)
    return spec, _result(spec, abs_err, batch, final, method, rtol, converged, None), batch


def floquet_multipliers(a, period, *, steps=None, method="magnus4", eig="auto", rtol=1e-6,
                        max_steps=None, auto_cond=None, vectorized=None, ode_tol=None,
                        segments=1, min_steps=None, return_info=False):
    """Characteristic (Floquet) multipliers of ``dx/dt = A(t) x`` with an error estimate.

    Parameters
    ----------
    a : callable or array_like
        Periodic state matrix, ``(n, n)`` or ``(*batch, n, n)`` per time (module conventions).
    period : float
        Period ``T`` > 0 (time unit of ``t``).
    steps : int, optional
        Fixed resolution: multipliers are computed with ``steps`` and ``2 * steps`` segments and
        the finer ones are returned. None (default) refines adaptively: start at
        :data:`START_STEPS` [method] (64 for magnus4), double until
        ``error_estimate <= rtol * max(1, ρ)`` for every batch item or ``max_steps`` is reached
        (then a :class:`RuntimeWarning`).
    method : {"magnus4", "magnus6", "rk4", "ode"}, optional
        Integrator, see :func:`transition_factors`.
    eig : {"auto", "product", "periodic_schur"}, optional
        ``"product"``: eigenvalues of the formed (scaled) monodromy, vectorised over the batch.
        ``"periodic_schur"``: periodic QR iteration on the factors without forming the product
        (:func:`periodic_eigvals`; 1-3 sweeps of ``steps`` batched QR factorisations), small
        multipliers accurate relative to themselves. ``"auto"``: per item, the product when its
        2-norm condition number is <= ``auto_cond`` (then every multiplier is accurate to about
        ``cond * eps`` relative to the largest, ample for the stability margin), else periodic
        Schur.
    rtol : float, optional
        Relative tolerance (dimensionless) on the two-resolution difference, relative to
        ``max(1, ρ)``; compare it with the stability margin ``1 - ρ``.
    max_steps : int, optional
        Cap on the finer resolution of the adaptive refinement (default 4096); an error together
        with ``steps``.
    auto_cond : float, optional
        Condition threshold of ``eig="auto"`` (default 1e8); an error with another ``eig``.
    vectorized : bool or None, optional
        Whether ``a`` accepts an array of times; None detects it.
    ode_tol : float, optional
        Tolerance of ``method="ode"`` only.
    segments : int, optional
        ``A`` is smooth on each of ``segments`` equal parts of the period (a piecewise-constant
        periodic gain switches at their ends): every resolution is kept a multiple of it, so no
        integration step straddles a breakpoint and the integrator keeps its order.
    min_steps : int, optional
        First resolution of the adaptive refinement (default :data:`START_STEPS` [method]), e.g.
        from the frozen-time bandwidth of a fast loop (the cap is raised to at least 4x it).
    return_info : bool, optional
        Also return the :class:`FloquetResult`.

    Returns
    -------
    multipliers : ndarray, complex, shape (n,) or (*batch, n)
        Sorted by decreasing modulus (conjugate pairs: positive imaginary part first).
    info : FloquetResult
        Only with ``return_info=True``: spectral radius, ``error_estimate`` (max |μ_N - μ_2N|,
        eigenvalues matched by an optimal assignment), final ``steps``, routes, tolerance.
    """
    if not isinstance(return_info, bool):
        raise InputError(f"expected return_info to be True or False, got {return_info!r}",
                         field="return_info")
    _, info, _ = _floquet(a, period, steps, method, eig, rtol, max_steps, auto_cond,
                          vectorized, ode_tol, segments, min_steps)
    return (info.multipliers, info) if return_info else info.multipliers


def floquet_exponents(a, period, *, steps=None, method="magnus4", eig="auto", rtol=1e-6,
                      max_steps=None, auto_cond=None, vectorized=None, ode_tol=None,
                      return_info=False):
    """Characteristic exponents ``λ = log(μ) / T`` of ``dx/dt = A(t) x``.

    Parameters are those of :func:`floquet_multipliers`.

    Returns
    -------
    exponents : ndarray, complex, shape (n,) or (*batch, n)
        Units 1/time. Real parts are the Lyapunov (growth) rates and are reliable; imaginary parts
        are only defined modulo ``2π / T`` (principal branch, ``arg μ / T`` in ``(-π/T, π/T]``).
        Same order as the multipliers (decreasing real part). A zero multiplier gives ``-inf``.
    info : FloquetResult
        Only with ``return_info=True``; its error estimate refers to the multipliers.

    Notes
    -----
    ``log|μ|`` never goes through ``μ`` itself: the periodic Schur route sums logarithms of the
    diagonals of the triangular factors (coupled blocks: normalised block products), the product
    route renormalises partial products. The exponents are therefore valid far beyond the range of
    double precision multipliers (``|log μ|`` up to ~1e300 in principle; in practice the
    per-segment factors must not overflow, i.e. ``|λ| T / steps`` below ~700). For spreads of
    ``log|μ|`` above ~18 (``cond > auto_cond``) ``eig="auto"`` switches to periodic Schur,
    which keeps the small exponents accurate too.
    """
    if not isinstance(return_info, bool):
        raise InputError(f"expected return_info to be True or False, got {return_info!r}",
                         field="return_info")
    spec, info, batch = _floquet(a, period, steps, method, eig, rtol, max_steps, auto_cond,
                                 vectorized, ode_tol)
    p = _check_period(period)
    exps = ((spec.logmod + 1j * spec.angle) / p).reshape(batch + (spec.mu.shape[-1],))
    return (exps, info) if return_info else exps


# ---------------------------------------------------------------------------------------------
# Sampled-data (lifted) loop
# ---------------------------------------------------------------------------------------------

def _lifted(a, b, gains, period, samples, method, vectorized):
    period = _check_period(period)
    method = _check_choice(method, METHODS, "method")
    _check_vectorized(vectorized)
    if vectorized is not None and not (callable(a) or callable(b)):
        raise InputError("vectorized applies only to callables; a and b are constant arrays, "
                         "drop the option", field="vectorized")
    sa = _square_sampler(a, vectorized if callable(a) else None)
    aug = _Augmented(sa, _Sampler(b, "b", vectorized if callable(b) else None))
    n, m = aug.n, aug.m
    k = _real_finite_array(gains, "gains", "gains")
    if k.ndim < 2 or k.shape[-2:] != (m, n):
        raise InputError(f"expected gains of shape (m, n) = ({m}, {n}) (constant), (N, {m}, "
                         f"{n}) (periodic) or (*batch, N, {m}, {n}), got {k.shape}",
                         field="gains")
    if k.ndim == 2:
        if samples is None:
            raise InputError("a constant gain of shape (m, n) needs samples=N, the number of "
                             "sampling intervals per period (Ts = period / N)", field="samples")
        samples = _check_int(samples, "samples")
        k = np.broadcast_to(k, (samples, m, n))
    else:
        if samples is not None and _check_int(samples, "samples") != k.shape[-3]:
            raise InputError(f"samples = {samples} disagrees with the {k.shape[-3]} gains given; "
                             f"drop samples (it is implied by the gains)", field="samples")
        samples = k.shape[-3]
    try:
        batch = np.broadcast_shapes(aug.batch, k.shape[:-3])
    except ValueError:
        raise InputError(f"expected the gains' batch shape {k.shape[:-3]} to broadcast with "
                         f"that of a(t), b(t) {aug.batch}", field="gains") from None
    return aug, k, samples, batch, period, method


def _lifted_factors(aug, k, samples, batch, period, method, substeps):
    n, m = aug.n, aug.m
    f = _factors(aug, period, samples * substeps, method, DEFAULT_ODE_TOL)
    f = f.reshape(f.shape[:-3] + (samples, substeps) + f.shape[-2:])
    phi = _tree_product(f) if substeps > 1 else f[..., 0, :, :]       # (*B, N, n+m, n+m)
    out = phi[..., :n, :n] - phi[..., :n, n:] @ k
    return np.broadcast_to(out, batch + (samples, n, n))


def lifted_monodromy(a, b, gains, period, *, samples=None, substeps=8, method="magnus4",
                     vectorized=None):
    """Discrete closed-loop factors of a sampled-data loop with zero-order hold.

    ``dx/dt = A(t) x + B(t) u``, ``u(t) = -K_k x(t_k)`` held on ``[t_k, t_{k+1})``,
    ``t_k = k T / N``.

    Parameters
    ----------
    a : callable or array_like
        ``A(t)``, ``(n, n)`` or ``(*batch, n, n)`` per time (module conventions), 1/time.
    b : callable or array_like
        ``B(t)``, ``(n, m)`` or ``(*batch, n, m)`` per time, same time convention.
    gains : array_like
        ``(m, n)``: one constant gain (then ``samples`` is required); ``(N, m, n)``: periodic
        gains ``K_k``, ``N = len(gains)``; ``(*batch, N, m, n)``: per batch item.
    period : float
        Period ``T`` > 0 of ``A``, ``B`` and the gain sequence.
    samples : int, optional
        Number ``N`` of sampling intervals per period (``Ts = T / N``); required with a constant
        gain, implied by periodic gains (an error if it disagrees).
    substeps : int, optional
        Integration steps per sampling interval.
    method : {"magnus4", "magnus6", "rk4", "ode"}, optional
        Integrator of the augmented system, see :func:`transition_factors` (``"ode"`` runs at
        its default tolerance 1e-12).
    vectorized : bool or None, optional
        Whether the callables among ``a`` and ``b`` accept arrays of times; None detects it.

    Returns
    -------
    ndarray, shape (*batch, N, n, n)
        ``F_k = Φ_xx(t_{k+1}, t_k) - Γ_k K_k``; the lifted one-period map is
        :func:`factor_product` of them, its eigenvalues :func:`periodic_eigvals`.

    Notes
    -----
    Each interval integrates ``d/dt [x; u] = [[A, B], [0, 0]] [x; u]``, whose transition matrix is
    ``[[Φ_xx, Γ_k], [0, I]]`` with ``Γ_k = ∫ Φ(t_{k+1}, s) B(s) ds``.
    """
    aug, k, samples, batch, period, method = _lifted(a, b, gains, period, samples, method,
                                                     vectorized)
    substeps = _check_int(substeps, "substeps")
    return _lifted_factors(aug, k, samples, batch, period, method, substeps)


def lifted_multipliers(a, b, gains, period, *, samples=None, substeps=None, method="magnus4",
                       eig="auto", rtol=1e-6, max_substeps=None, auto_cond=None,
                       vectorized=None, return_info=False):
    """Multipliers of the lifted sampled-data loop (eigenvalues of the one-period map).

    Parameters
    ----------
    a, b, gains, period, samples, method, vectorized
        As in :func:`lifted_monodromy`.
    substeps : int, optional
        Fixed resolution: computed with ``substeps`` and ``2 * substeps`` steps per sampling
        interval, the finer returned. None refines adaptively from 2 until
        ``error_estimate <= rtol * max(1, ρ)`` or ``max_substeps`` (default 1024).
    eig, rtol, auto_cond, return_info
        As in :func:`floquet_multipliers`.
    max_substeps : int, optional
        Cap of the adaptive refinement; an error together with ``substeps``.

    Returns
    -------
    multipliers : ndarray, complex, shape (n,) or (*batch, n)
        Sorted by decreasing modulus; the sampled-data loop is stable iff all are < 1 in modulus.
    info : FloquetResult
        Only with ``return_info=True``; ``steps`` is the number of sub-steps per interval and
        ``samples`` the number of intervals.
    """
    if not isinstance(return_info, bool):
        raise InputError(f"expected return_info to be True or False, got {return_info!r}",
                         field="return_info")
    aug, k, samples, batch, period, method = _lifted(a, b, gains, period, samples, method,
                                                     vectorized)
    eig, rtol, auto_cond = _check_eig_options(eig, rtol, auto_cond)
    substeps, cap = _check_steps_cap(substeps, max_substeps, DEFAULT_MAX_SUBSTEPS,
                                     ("substeps", "max_substeps"))
    n = aug.n

    def compute(sub):
        f = _lifted_factors(aug, k, samples, batch, period, method, sub)
        return _spectrum(f.reshape((-1, samples, n, n)), eig, auto_cond)

    spec, abs_err, final, converged = _refine(compute, given=substeps, start=START_SUBSTEPS,
                                              cap=cap, rtol=rtol, what="substeps",
                                              stacklevel=4)
    info = _result(spec, abs_err, batch, final, method, rtol, converged, samples)
    return (info.multipliers, info) if return_info else info.multipliers
