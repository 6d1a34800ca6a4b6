"""Bounds on the joint spectral radius of a finite set of matrices (no mission, no model).

The joint spectral radius (JSR) of ``{M_1, ..., M_m}`` is
``ρ̂ = lim_k max_{|w| = k} ‖M_{w_k} ··· M_{w_1}‖^{1/k}``; the switched system
``x_{j+1} = M_{σ(j)} x_j`` is stable for **every** switching sequence ``σ`` iff ``ρ̂ < 1``.
:func:`joint_spectral_radius_bounds` brackets it:

* **upper bounds** (each valid on its own, the best is returned and named):

  - ``"cqlf"``: a common quadratic Lyapunov function, ``P ≻ 0`` with ``M_iᵀ P M_i ⪯ γ² P`` for
    all i, found by bisection on ``γ`` with one semidefinite program per trial (cvxpy and
    Clarabel through :mod:`robustmag.design.lmi_solver`); then ``ρ̂ <= max_i ‖M_i‖_P <= γ``;
  - ``"norm_1"``, ``"norm_2"``, ``"norm_inf"``: ``max_i ‖M_i‖`` in an induced norm, also in the
    balanced coordinates (``"..._balanced"``, see Notes);
  - ``"product_norm_k"``: ``max_{|w| = k} ‖M_w‖_2^{1/k}`` over all products of length k
    (balanced coordinates; only where the product search is exhaustive);

* a **lower bound** ``max_w ρ(M_w)^{1/|w|}`` over products of length ``<= lower_length``:
  exhaustive while a length has at most ``max_products`` products, then a beam search (the
  ``max_products`` best products of the previous length, ranked by ``ρ^{1/k}``, each extended by
  every matrix): a valid lower bound, not a maximum over all products.

Verdict: ``"stable"`` if ``upper + upper_error <= 1 - margin``, ``"unstable"`` if
``lower - lower_error >= 1`` (some sequence does not decay), else ``"undecided"``; the errors
carry a given bound on the error of the matrices themselves (``matrix_error``) and rounding.

Only a solve with status ``"optimal"`` can give a CQLF, and only after the numpy
re-verification: ``P`` positive definite (Cholesky), the P-norms ``‖L M_i L^-1‖_2``
(``P = Lᵀ L``) recomputed for **all** matrices, and ``γ² P - M_iᵀ P M_i`` checked by
``eigvalsh`` to be positive beyond a rounding margin relative to ``‖P‖``. Every other status is
recorded and gives no certificate; the trivial norm bounds need no solver. Such a solve moves
the bisection's lower end up (no certificate there), not its proven lower end (products, or an
optimal solve with no margin); when a verified bound later lands at or below that raised end,
the bisection restarts from the proven end (at most twice), so one inaccurate solve high in the
bracket does not leave a loose bound.

References: R. Jungers, *The Joint Spectral Radius: Theory and
Applications*, LNCIS 385, Springer 2009 (Prop. 1.4, the ellipsoidal norm bound
``ρ̂ <= γ_cqlf <= √n ρ̂`` of Ando & Shih, SIAM J. Matrix Anal. Appl. 19, 1998); V. D. Blondel,
J. Theys & A. A. Vladimirov, SIAM J. Matrix Anal. Appl. 24, 2003.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg

from .. import validate
from ..errors import InputError, VerificationError
from ..serialize import jsonable
from . import lmi_solver

__all__ = ["JSRBounds", "SOLVERS", "VERDICTS", "check_options", "joint_spectral_radius_bounds"]

SOLVERS = ("CLARABEL", "SCS")
"""Conic solvers of the CQLF bisection (through cvxpy)."""

VERDICTS = ("stable", "unstable", "undecided")

_EPS = np.finfo(float).eps
_MAX_BISECTIONS = 60
#: Restarts of the bisection below a lower end raised by solves without an answer.
_MAX_RESETS = 2


@dataclass(frozen=True)
class JSRBounds:
    """Bounds on the joint spectral radius of a set of matrices.

    Attributes
    ----------
    upper : float
        Best upper bound (same unit as the matrices' spectral radius); ``upper_source`` says
        which one (``"cqlf"``, ``"norm_2"``, ``"norm_1_balanced"``, ``"product_norm_3"``, ...).
    upper_error : float
        Bound on its error from ``matrix_error`` (0 for exact matrices).
    lower : float
        Lower bound ``ρ(M_w)^{1/|w|}`` of the product ``lower_product`` (matrix indices, first
        factor first).
    lower_error : float
        Bound on its error from ``matrix_error`` and rounding (inf when the dominant eigenvalue
        of the product is defective or too sensitive).
    verdict : {"stable", "unstable", "undecided"}
    cqlf_upper : float or None
        The re-verified CQLF bound (None: no solve was optimal and verified, or none was run).
    P : ndarray (n, n) or None
        Its Lyapunov matrix in the original coordinates (``V(x) = xᵀ P x``).
    bounds : dict
        Every upper bound computed: name -> ``{"value", "error"}``.
    lower_search : {"exhaustive", "beam"}
        How the longest searched length was covered; ``lower_length`` is that length.
    status : str
        ``"optimal"`` if the CQLF came from an optimal, verified solve; else why there is none
        (``"skipped"``, ``"not requested"``, ``"no optimal solve"``, ``"verification failed"``).
    solver : str
        The conic solver.
    statuses : dict
        Count of every solver status met in the bisection.
    solves, solve_time_s, time_s
        Number of SDP solves, their wall time [s] and the total wall time [s].
    n_matrices, n_used
        Matrices given, and those left after ``merge_tol`` (in the SDP and the product search).
    verification : dict
        The numpy re-check of the CQLF: min eigenvalue of ``γ² P - M_iᵀ P M_i`` relative to
        ``‖P‖`` (balanced coordinates), condition numbers of ``P``, the balancing.
    options : dict
        Tolerances and limits used (copied into :meth:`to_dict`).
    """

    upper: float
    upper_error: float
    upper_source: str
    lower: float
    lower_error: float
    lower_product: tuple
    lower_search: str
    lower_length: int
    verdict: str
    cqlf_upper: float | None
    P: np.ndarray | None
    bounds: dict
    status: str
    solver: str
    statuses: dict
    solves: int
    solve_time_s: float
    time_s: float
    n_matrices: int
    n_used: int
    verification: dict = field(repr=False)
    options: dict = field(repr=False)

    @property
    def stable(self) -> bool:
        return self.verdict == "stable"

    @property
    def gap(self) -> float:
        """``upper / lower`` (1: the JSR is known to the bounds' accuracy)."""
        return self.upper / self.lower if self.lower > 0 else math.inf

    def __repr__(self) -> str:
        return (f"JSRBounds(verdict={self.verdict!r}, lower={self.lower:.6g}, upper="
                f"{self.upper:.6g} ({self.upper_source}), matrices={self.n_matrices}, "
                f"status={self.status!r})")

    def to_dict(self) -> dict:
        """JSON-serialisable dictionary (non-finite numbers as null)."""
        keys = ("verdict", "upper", "upper_error", "upper_source", "lower", "lower_error",
                "lower_product", "lower_search", "lower_length", "cqlf_upper", "P", "bounds",
                "status", "solver", "statuses", "solves", "solve_time_s", "time_s",
                "n_matrices", "n_used", "verification", "options")
        return jsonable({k: getattr(self, k) for k in keys})


# ------------------------------------------------------------------------------ validation

def _check_matrices(matrices):
    try:
        A = np.array(matrices, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"matrices: expected real numbers of shape (m, n, n), got "
                         f"{type(matrices).__name__}", "matrices") from None
    if A.ndim == 2:
        A = A[None]
    if A.ndim != 3 or A.shape[0] < 1 or A.shape[1] < 1 or A.shape[1] != A.shape[2]:
        raise InputError(f"matrices: expected a stack of square matrices, shape (m, n, n) with "
                         f"m, n >= 1 (or one (n, n) matrix), got shape {np.shape(matrices)}",
                         "matrices")
    if not np.all(np.isfinite(A)):
        k = int(np.argwhere(~np.isfinite(A))[0][0])
        raise InputError(f"matrices: expected finite entries, got NaN or inf in matrix {k}",
                         "matrices")
    return A


def _check_error(matrix_error, shape):
    """Per-matrix error matrices (array like the matrices) or one 2-norm bound (a number)."""
    if isinstance(matrix_error, (int, float, np.integer, np.floating)) \
            and not isinstance(matrix_error, bool):
        return None, validate.number(matrix_error, "matrix_error", nonnegative=True)
    try:
        E = np.array(matrix_error, dtype=float)
    except (TypeError, ValueError):
        E = None
    if E is not None and E.shape == shape[1:] and shape[0] == 1:
        E = E[None]
    if E is None or E.shape != shape or not np.all(np.isfinite(E)):
        raise InputError(f"matrix_error: expected a number >= 0 (a bound on ‖ΔM_i‖_2) or "
                         f"finite error matrices of the matrices' shape {shape}, got "
                         f"{matrix_error!r:.80}", "matrix_error")
    return E, 0.0


# ------------------------------------------------------------------------------ helpers

def _pow2(x: float) -> float:
    """The power of two nearest to ``x`` > 0 (scaling by it is exact in floating point)."""
    return math.ldexp(1.0, int(round(math.log2(x))))


def _rho(A):
    return np.max(np.abs(np.linalg.eigvals(A)), axis=-1)


def _norms(A):
    return {"norm_1": np.abs(A).sum(axis=-2).max(axis=-1),
            "norm_2": np.linalg.norm(A, 2, axis=(-2, -1)),
            "norm_inf": np.abs(A).sum(axis=-1).max(axis=-1)}


def _merge(B, merge_tol):
    """Indices of the matrices kept for the SDP and the product search: each matrix within
    ``merge_tol * max ‖B‖_2`` (2-norm) of an earlier kept one is left out."""
    if merge_tol <= 0:
        return np.arange(B.shape[0])
    tol = merge_tol * float(np.linalg.norm(B, 2, axis=(1, 2)).max())
    keep = []
    for i in range(B.shape[0]):
        if not keep or np.min(np.linalg.norm(B[keep] - B[i], 2, axis=(1, 2))) > tol:
            keep.append(i)
    return np.array(keep)


def _lower_search(B, lower_length, max_products):
    """Products of length <= lower_length: best ``ρ^{1/k}``, its word, product-norm bounds."""
    m = B.shape[0]
    best = (-math.inf, (0,))
    pnorm = {}
    words = np.arange(m)[:, None]
    prods = B.copy()
    logs = np.zeros(m)                       # product = exp(logs) * prods (renormalised)
    search = "exhaustive"
    for k in range(1, lower_length + 1):
        if k > 1:
            n_new = prods.shape[0] * m
            prods = (B[None, :] @ prods[:, None]).reshape(n_new, *B.shape[1:])
            words = np.concatenate([np.repeat(words, m, axis=0),
                                    np.tile(np.arange(m), words.shape[0])[:, None]], axis=1)
            logs = np.repeat(logs, m)
            big = np.max(np.abs(prods), axis=(1, 2))
            big = np.where(big > 0, big, 1.0)
            prods /= big[:, None, None]
            logs = logs + np.log(big)
        with np.errstate(divide="ignore"):
            r = (np.log(_rho(prods)) + logs) / k
        j = int(np.argmax(r))
        if r[j] > best[0]:
            best = (float(r[j]), tuple(int(x) for x in words[j]))
        if search == "exhaustive" and k > 1:
            with np.errstate(divide="ignore"):
                pn = (np.log(np.linalg.norm(prods, 2, axis=(1, 2))) + logs) / k
            pnorm[k] = float(np.exp(pn.max()))
        if k < lower_length and prods.shape[0] * m > max_products:
            search = "beam"
            keep = np.argsort(-r, kind="stable")[:max(1, max_products // m)]
            prods, words, logs = prods[keep], words[keep], logs[keep]
    return math.exp(best[0]), best[1], search, pnorm


def _lower_guaranteed(B, Eb, delta_b, word):
    """``(ρ(Π), guaranteed lower bound of ρ(Π_true))`` of the product ``Π`` of ``word``.

    The true product differs from the computed one by ``E`` with ``‖E‖_2 <= Π(a_j + δ_j) - Π a_j``
    (``a_j = ‖B_j‖_2``, ``δ_j`` the matrix errors) plus rounding; by Bauer-Fike every eigenvalue
    of ``Π + E`` lies in the discs of radius ``r = κ(V) ‖E‖`` about those of ``Π``, and the
    connected component of the discs that holds the dominant eigenvalue holds as many eigenvalues
    of ``Π + E`` as of ``Π`` (continuity), so ``ρ(Π + E) >= min_{λ in it} |λ| - r``.
    """
    n = B.shape[-1]
    P = np.eye(n)
    a, d = [], []
    for j in word:
        P = B[j] @ P
        a.append(float(np.linalg.norm(B[j], 2)))
        d.append(float(np.linalg.norm(Eb[j], 2)) if Eb is not None else delta_b)
    a, d = np.array(a), np.array(d)
    k = len(word)
    err = float(np.prod(a + d) - np.prod(a)) + 4 * (k + n) * n * _EPS * float(np.prod(a))
    lam, V = np.linalg.eig(P)
    rho = float(np.max(np.abs(lam)))
    with np.errstate(all="ignore"):
        kappa = float(np.linalg.cond(V))
    if not math.isfinite(kappa) or rho == 0:
        return rho, -math.inf
    r = kappa * err
    # connected component of the discs holding the dominant eigenvalue
    comp = {int(np.argmax(np.abs(lam)))}
    grew = True
    while grew:
        grew = False
        for i in range(lam.size):
            if i not in comp and min(abs(lam[i] - lam[c]) for c in comp) <= 2 * r:
                comp.add(i)
                grew = True
    return rho, float(min(abs(lam[i]) for i in comp) - r)


def _verify_cqlf(P, B):
    """Numpy re-check of a candidate ``P`` on every matrix (balanced coordinates).

    Returns ``(gamma, info)`` with ``γ² P - B_iᵀ P B_i`` positive beyond the rounding margin
    ``τ = 32 n eps ‖P‖ max(1, γ², ‖B_i‖²)`` for all i, or ``(None, reason)``.
    """
    n = P.shape[0]
    P = 0.5 * (P + P.T)
    if not np.all(np.isfinite(P)):
        return None, "P not finite"
    ev = np.linalg.eigvalsh(P)
    try:
        L = np.linalg.cholesky(P)                              # P = L Lᵀ
    except np.linalg.LinAlgError:
        return None, "P not positive definite"
    # ‖M‖_P = ‖Lᵀ M L^-ᵀ‖_2
    G = np.swapaxes(L, 0, 1) @ np.swapaxes(np.linalg.solve(L, np.swapaxes(B, 1, 2)), 1, 2)
    g = float(np.linalg.norm(G, 2, axis=(1, 2)).max())
    nb = float(np.linalg.norm(B, 2, axis=(1, 2)).max())
    pn = float(ev[-1])
    for attempt in range(6):
        tau = 32 * n * _EPS * pn * max(1.0, g * g, nb * nb)
        u2 = g * g + 2 ** (attempt + 1) * tau / ev[0]
        S = u2 * P[None] - np.swapaxes(B, 1, 2) @ P[None] @ B
        low = float(np.linalg.eigvalsh(0.5 * (S + np.swapaxes(S, 1, 2)))[:, 0].min())
        if low >= tau and ev[0] > tau:
            return math.sqrt(u2), {"lmi_min_eig_rel": low / pn, "rounding_margin_rel": tau / pn,
                                   "p_norm_bound": g, "inflation_rel": math.sqrt(u2) / g - 1
                                   if g > 0 else math.inf,
                                   "cond_P_balanced": float(ev[-1] / ev[0])}
    return None, f"gamma^2 P - M^T P M not positive beyond rounding (min eig {low:.3g})"


def _cqlf(Bu, B, lo, hi, tol, cond_max, solver):
    """Bisection on γ over the SDP of :func:`lmi_solver.cqlf_problem` (balanced, scaled)."""
    problem, Pv, tv, g2 = lmi_solver.cqlf_problem(Bu, cond_max)
    best, best_P, best_info, statuses, notes = math.inf, None, None, {}, []
    solve_time, solves, failed_verification = 0.0, 0, 0
    lo_known = lo            # below it no certificate exists (products, or an optimal tv <= 0)
    resets = 0
    for _ in range(_MAX_BISECTIONS):
        if hi - lo <= tol * hi:
            if lo <= lo_known or best == math.inf or resets == _MAX_RESETS:
                break
            # the lower end was raised by solves without an answer (e.g. optimal_inaccurate),
            # not by a proof, and a verified bound lies at or below it: search again below
            lo, resets = lo_known, resets + 1
        gamma = 0.5 * (lo + hi)
        g2.value = gamma * gamma
        status, dt, note = lmi_solver.solve_conic(problem, solver)
        solves += 1
        solve_time += dt
        statuses[status] = statuses.get(status, 0) + 1
        if note and note not in notes:
            notes.append(note)
        ok = status == "optimal" and Pv.value is not None and tv.value is not None
        if not ok:
            lo = gamma                   # no certificate at gamma: look higher (conservative)
            continue
        gp, info = _verify_cqlf(np.array(Pv.value, dtype=float), B)
        if gp is None:
            failed_verification += 1
        elif gp < best:
            best, best_P, best_info = gp, np.array(Pv.value, dtype=float), info
        if float(tv.value) > 0:
            hi = min(gamma, best)
        else:
            lo = lo_known = gamma
    return best, best_P, best_info, statuses, solves, solve_time, failed_verification, notes


# ------------------------------------------------------------------------------ public API

def check_options(*, lower_length, tol, margin, cond_max, max_products, merge_tol, cqlf,
                  solver) -> dict:
    """The validated options of :func:`joint_spectral_radius_bounds` (same meaning), as a dict;
    callers that compute the matrices first check them here before the work."""
    return {"lower_length": validate.count(lower_length, "lower_length", 1),
            "tol": validate.number(tol, "tol", lo=0, hi=1, open_lo=True, open_hi=True),
            "margin": validate.number(margin, "margin", lo=0, hi=1, open_hi=True),
            "cond_max": validate.number(cond_max, "cond_max", lo=1, open_lo=True),
            "max_products": validate.count(max_products, "max_products", 1),
            "merge_tol": validate.number(merge_tol, "merge_tol", nonnegative=True),
            "cqlf": validate.boolean(cqlf, "cqlf"),
            "solver": validate.choice(solver.upper() if isinstance(solver, str) else solver,
                                      SOLVERS, "solver")}


def joint_spectral_radius_bounds(matrices, *, lower_length: int = 6, tol: float = 1e-4,
                                 margin: float = 1e-6, cond_max: float = 1e6,
                                 max_products: int = 4096, matrix_error=0.0,
                                 merge_tol: float = 0.0, cqlf: bool = True,
                                 solver: str = "CLARABEL") -> JSRBounds:
    """Upper and lower bounds on the joint spectral radius of ``matrices``, and a verdict.

    Parameters
    ----------
    matrices : array_like, shape (m, n, n) or (n, n)
        The set ``{M_i}`` (real, finite; any unit: the bounds have that of the spectral radius).
    lower_length : int
        Longest product searched for the lower bound (>= 1).
    tol : float
        Relative width ``(hi - lo) / hi`` at which the bisection on ``γ`` stops (dimensionless).
    margin : float
        A ``"stable"`` verdict needs ``upper + upper_error <= 1 - margin`` (dimensionless).
    cond_max : float
        Bound on the condition number of ``P`` in the balanced coordinates (the SDP normalises
        ``trace P = 1``, ``P ⪰ I / cond_max``); a larger value reaches closer to the CQLF
        infimum when it is approached only by ill-conditioned ``P``.
    max_products : int
        Budget of products per length of the lower-bound search (exhaustive up to it, then a
        beam of ``max_products // m`` products).
    matrix_error : float or array_like (m, n, n)
        Error of the matrices themselves: a bound on every ``‖ΔM_i‖_2``, or error matrices (e.g.
        the difference of two resolutions of an integrator), used as ``‖ΔM_i‖`` in each norm.
        Propagated into ``upper_error`` and ``lower_error``.
    merge_tol : float
        Matrices within ``merge_tol * max ‖M_i‖_2`` (2-norm, balanced coordinates) of an
        earlier one are left out of the SDP and of the product search (cheaper for sets of
        nearly equal matrices); they are still in every norm bound and in the numpy
        re-verification of the CQLF, so no bound depends on the merge.
    cqlf : bool
        Run the CQLF bisection (False: trivial and product bounds only, no solver).
    solver : {"CLARABEL", "SCS"}
        Conic solver (through cvxpy).

    Returns
    -------
    JSRBounds

    Raises
    ------
    InputError
        Invalid matrices or option.
    VerificationError
        The guaranteed lower bound exceeds the guaranteed upper bound (an internal
        inconsistency; never expected).

    Notes
    -----
    The matrices are divided by the power of two ``s`` nearest to ``max_i ρ(M_i)`` and balanced
    by a common diagonal similarity ``D`` of powers of two (``scipy.linalg.matrix_balance`` of
    ``Σ |M_i|``): both are exact in floating point, and the JSR, the CQLF bound and the spectral
    radii are invariant under them, so the SDP, the product search and the re-verification run
    on ``D^-1 M_i D / s`` without changing what is proven. ``P`` is reported in the original
    coordinates, ``P = D^-1 P_b D^-1``.

    Bisection: start from ``[lower, max_i ‖M_i‖_2]`` (balanced; ``P = I / n`` attains the top);
    at a trial ``γ`` the SDP maximises ``t`` with ``γ² P - M_iᵀ P M_i ⪰ t I``; ``t > 0`` moves
    the top down, else the bottom up. A non-optimal status moves the bottom up (no certificate
    there). The reported bound is the smallest re-verified ``γ`` over all optimal solves.
    """
    t_start = time.perf_counter()
    A = _check_matrices(matrices)
    m, n = A.shape[0], A.shape[1]
    E, delta = _check_error(matrix_error, A.shape)
    options = check_options(lower_length=lower_length, tol=tol, margin=margin,
                            cond_max=cond_max, max_products=max_products, merge_tol=merge_tol,
                            cqlf=cqlf, solver=solver)
    lower_length, tol, margin, cond_max, max_products, merge_tol, cqlf, solver = (
        options[k] for k in ("lower_length", "tol", "margin", "cond_max", "max_products",
                             "merge_tol", "cqlf", "solver"))
    options["matrix_error"] = "matrices" if E is not None else delta

    rho_i = _rho(A)
    norm2 = float(np.linalg.norm(A, 2, axis=(1, 2)).max())
    if norm2 == 0.0:                                  # all zero: JSR = 0
        z = {"value": 0.0, "error": float(delta if E is None
                                          else np.linalg.norm(E, 2, axis=(1, 2)).max())}
        return JSRBounds(0.0, z["error"], "norm_2", 0.0, 0.0, (0,), "exhaustive", 1,
                         "stable" if z["error"] <= 1 - margin else "undecided", None, None,
                         {"norm_2": z}, "skipped", solver, {}, 0, 0.0,
                         time.perf_counter() - t_start, m, 1, {}, options)
    s = _pow2(float(rho_i.max()) if rho_i.max() > 0 else norm2)
    _, (d, _) = scipy.linalg.matrix_balance(np.abs(A).sum(axis=0) / s, permute=False,
                                            separate=True)
    B = A / s / d[:, None] * d[None, :]                # D^-1 A D / s, exact
    Eb = None if E is None else E / s / d[:, None] * d[None, :]
    cond_d = float(d.max() / d.min())

    # upper bounds without a solver: value and error (in the original unit)
    bounds = {}
    for coords, M, Err, scale in (("", A, E, 1.0), ("_balanced", B, Eb, s)):
        nm = _norms(M)
        ne = _norms(Err) if Err is not None else None
        for name, v in nm.items():
            if ne is not None:
                e = ne[name]
            else:                   # a 2-norm bound: ‖Δ‖_1, ‖Δ‖_inf <= √n ‖Δ‖_2; D costs cond(D)
                e = np.full(m, delta * (1.0 if name == "norm_2" else math.sqrt(n))
                            * (cond_d if coords else 1.0) / (s if coords else 1.0))
            bounds[name + coords] = {"value": float(v.max()) * scale,
                                     "error": float((v + e).max() - v.max()) * scale}

    # lower bound and product-norm bounds
    used = _merge(B, merge_tol)
    Bu = B[used]
    low_s, word, search, pnorm = _lower_search(Bu, lower_length, max_products)
    word = tuple(int(used[j]) for j in word)
    delta_b = delta * cond_d / s
    rho_w, rho_g = _lower_guaranteed(B, Eb, delta_b, word)
    k = len(word)
    lower = low_s * s
    lower_g = (rho_g ** (1.0 / k) * s) if rho_g > 0 else -math.inf
    lower_error = lower - lower_g if math.isfinite(lower_g) else math.inf
    if used.size == m:
        a = float(np.linalg.norm(B, 2, axis=(1, 2)).max())
        dl = float(np.linalg.norm(Eb, 2, axis=(1, 2)).max()) if Eb is not None else delta_b
        for kk, v in pnorm.items():
            e = ((v ** kk + (a + dl) ** kk - a ** kk) ** (1.0 / kk) - v) if dl > 0 else 0.0
            bounds[f"product_norm_{kk}"] = {"value": v * s, "error": e * s}

    # CQLF
    cqlf_upper, P, status, statuses, solves, solve_time = None, None, "not requested", {}, 0, 0.0
    verification = {"balancing": d.tolist(), "scale": s}
    if cqlf:
        lo = low_s
        hi = float(np.linalg.norm(Bu, 2, axis=(1, 2)).max())
        if hi - lo <= tol * hi:
            status = "skipped"
            verification["skipped"] = "trivial bounds already within tol"
        else:
            g, Pb, info, statuses, solves, solve_time, nfail, notes = _cqlf(
                Bu, B, lo, hi, tol, cond_max, solver)
            if Pb is not None:
                status = "optimal"
                cqlf_upper = g * s
                P = Pb / d[:, None] / d[None, :]
                P = 0.5 * (P + P.T)
                verification.update(info)
                ev = np.linalg.eigvalsh(P)
                verification["cond_P"] = float(ev[-1] / ev[0]) if ev[0] > 0 else math.inf
                L = np.linalg.cholesky(0.5 * (Pb + Pb.T))
                if Eb is not None:
                    G = np.swapaxes(L, 0, 1) @ np.swapaxes(
                        np.linalg.solve(L, np.swapaxes(Eb, 1, 2)), 1, 2)
                    e = float(np.linalg.norm(G, 2, axis=(1, 2)).max())
                else:
                    e = delta_b * math.sqrt(verification["cond_P_balanced"])
                bounds["cqlf"] = {"value": cqlf_upper, "error": e * s}
            else:
                status = "verification failed" if nfail else "no optimal solve"
            verification["failed_verifications"] = nfail
            if notes:
                verification["solver_notes"] = notes

    # the smallest guaranteed bound; within rounding of it, the CQLF, then a norm, then a product
    total = {b: v["value"] + v["error"] for b, v in bounds.items()}
    best = min(total.values())
    order = ["cqlf"] + [b for b in bounds if b != "cqlf"]
    name = next(b for b in order if b in total and total[b] <= best * (1 + 1e-12))
    upper, upper_error = bounds[name]["value"], bounds[name]["error"]
    if lower_g > (upper + upper_error) * (1 + 1e-9):
        raise VerificationError(f"joint spectral radius: the guaranteed lower bound {lower_g:.9g} "
                                f"exceeds the upper bound {upper + upper_error:.9g} "
                                f"({name}); please report this set of matrices")
    if upper + upper_error <= 1 - margin:
        verdict = "stable"
    elif lower_g >= 1:
        verdict = "unstable"
    else:
        verdict = "undecided"
    return JSRBounds(upper=upper, upper_error=upper_error, upper_source=name, lower=lower,
                     lower_error=lower_error, lower_product=word, lower_search=search,
                     lower_length=lower_length, verdict=verdict, cqlf_upper=cqlf_upper, P=P,
                     bounds=bounds, status=status, solver=solver, statuses=statuses,
                     solves=solves, solve_time_s=solve_time,
                     time_s=time.perf_counter() - t_start, n_matrices=m, n_used=int(used.size),
                     verification=verification, options=options)
