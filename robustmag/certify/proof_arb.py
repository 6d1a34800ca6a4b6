"""Rigorous numerics of :mod:`robustmag.certify.proof`: error-bounded products, Taylor models.

Three kinds of rigorous computation, each a guaranteed *upper bound* of what it names:

* **floating-point bounds** (numpy, round-to-nearest IEEE-754 double): the standard a-priori
  bound of a computed matrix product, ``|fl(AB) - AB| <= gamma_n |A| |B|`` with
  ``gamma_n = n u / (1 - n u)``, ``u = 2^-53`` (Higham 2002, section 3.5; valid for any order
  of summation, with or without fused multiply-adds), and its Frobenius form
  ``||fl(AB) - AB||_F <= gamma_n ||A||_F ||B||_F``; every computed bound of nonnegative terms is
  inflated by :func:`up` (a relative ``2^-40`` and an absolute ``1e-140``, far above the
  rounding of the few operations that formed it and any underflow);
* **spectral norms**: :func:`norm2_upper` bounds ``||X||_2`` from the Gram matrix and repeated
  squaring (``lambda_max(G)^(2^t) <= min(trace, ||.||_inf)`` of ``G^(2^t)``) with the rounding
  of every squaring tracked;
* **ball arithmetic** (python-flint ``arb``, outward rounding): the Cholesky residuals of the
  Lyapunov matrices (:func:`cholesky_discrepancy`, :func:`lyapunov_margin`), the spectral radius
  of a counterexample (:func:`spectral_radius_lower`) and, in the callers, the step maps
  (:class:`LeafData`).

The **Taylor models** (:class:`TaylorModels`) carry a product of step maps ``T(u)`` over a box
``u = c + r delta``, ``delta in [-1, 1]^p``, as ``T0 + sum_i delta_i T1_i + sum_{i<=l}
delta_i delta_l T2_il + sum_m e_m Te_m + E`` with ``e_m in [-1, 1]`` (bounded unknown parts of
the step maps that are the same at every step, see :class:`LeafData`) and ``||E||_2 <= e``;
composition keeps every term up to second order exactly and bounds the rest by spectral norms
(Berz and Makino's Taylor models), in the metric of a Lyapunov sequence so that the norms do not
grow along the orbit, and a balanced binary tree of compositions forms a lump's product.
Theory: ``docs/proof.md``.
"""

from __future__ import annotations

import itertools
import math

import numpy as np

U_ROUND = 2.0 ** -53
TINY = 1e-140                  # absolute slack of every computed bound (underflow guard)
_REL = 2.0 ** -40              # relative slack of every computed bound
ARB_PREC = 96                  # working precision of the ball arithmetic [bits]
VERTEX_BUDGET = 2048           # matrices per batch below which the box vertices are enumerated


def gamma(n: int) -> float:
    """``gamma_n = n u / (1 - n u)``: the relative error bound of an ``n``-term dot product."""
    return n * U_ROUND / (1.0 - n * U_ROUND)


def up(x):
    """A computed nonnegative bound made safe against its own rounding and underflow."""
    return np.asarray(x, dtype=float) * (1.0 + _REL) + TINY


def fro_upper(X) -> np.ndarray:
    """Upper bounds of the Frobenius norms of the matrices ``X`` (..., a, b)."""
    X = np.asarray(X, dtype=float)
    return up(np.sqrt(np.einsum("...ij,...ij->...", X, X)))


def vec_norm_upper(x, axis=-1) -> np.ndarray:
    """Upper bounds of Euclidean norms along ``axis``."""
    x = np.asarray(x, dtype=float)
    return up(np.sqrt(np.sum(x * x, axis=axis)))


def norm2_upper(X, squarings: int = 6) -> np.ndarray:
    """Rigorous upper bounds of the spectral norms ``||X||_2`` of float matrices (..., m, n).

    ``G = fl(X^T X)`` (symmetrised by averaging with its transpose) differs from ``X^T X`` by
    at most ``gamma_(m+1) ||X||_F^2`` in norm. With ``K_t = G^(2^t)`` (scaled by powers of two),
    formed by ``squarings`` squarings whose rounding is tracked in the infinity norm,
    ``lambda_max(G)^(2^t) <= min(trace(K_t), ||K_t||_inf)`` (an even power of a symmetric matrix
    is positive semidefinite), and inside the squarings ``||K_t||_inf <= n max_i (K_t)_ii``.
    The bound is tight to a factor ``n^(1/2^(t+2))`` or better (exact for a multiple of an
    orthogonal matrix or a rank-one matrix). Non-finite input gives ``inf``.
    """
    X = np.asarray(X, dtype=float)
    m, n = X.shape[-2:]
    shape = X.shape[:-2]
    gn = gamma(n)
    with np.errstate(all="ignore"):
        G = np.swapaxes(X, -1, -2) @ X
        G = (G + np.swapaxes(G, -1, -2)) * 0.5
        eta = gamma(m + 1) * np.einsum("...ij,...ij->...", X, X) * (1 + 1e-10)
        h = np.abs(G).sum(-1).max(-1) * (1 + gn)
        zero = ~(h > 0)
        k = np.where(zero, 0.0, np.round(np.log2(np.where(zero, 1.0, h))))
        H = G * np.exp2(-k)[..., None, None]
        h = h * np.exp2(-k)
        L = k
        e = np.zeros(shape)
        for _ in range(squarings):
            H = H @ H
            e = (e * (2 * h + e) + gn * h * h) * (1 + 1e-10)
            dmax = np.einsum("...ii->...i", H).max(-1)
            s = np.where(dmax > 0, np.round(np.log2(np.where(dmax > 0, dmax, 1.0))), 0.0)
            sc = np.exp2(-s)
            H = H * sc[..., None, None]
            e = e * sc
            h = (n * (dmax * sc + e) + e) * (1 + gn) * (1 + 1e-10)
            L = 2 * L + s
        tr = np.einsum("...ii->...", H) * (1 + gn) + n * e
        tr = np.minimum(tr, np.abs(H).sum(-1).max(-1) * (1 + gn) + e)      # rho <= ||K||_inf
        t2 = 2.0 ** squarings
        lam = np.where(tr > 0, np.exp2((L + np.log2(np.where(tr > 0, tr, 1.0))) / t2), 0.0)
        lam = np.where(zero, 0.0, lam) * (1 + 1e-10)
        out = up(np.sqrt(lam + eta) * (1 + 1e-10))
    finite = np.all(np.isfinite(X), axis=(-2, -1))
    return np.where(finite & np.isfinite(out), out, np.inf)


def product_error_fro(*fro_norms, inner: int) -> np.ndarray:
    """Bound of ``||fl(A_1 ... A_q) - A_1 ... A_q||_F`` from the factors' Frobenius norms (a
    left-to-right product of q factors with inner dimensions at most ``inner``)."""
    q = len(fro_norms)
    out = 1.0
    for f in fro_norms:
        out = out * f
    return up(gamma((q - 1) * inner + q) * out * (1 + 1e-6))


# --------------------------------------------------------------------------- Taylor models

def monomial_pairs(p: int) -> list[tuple[int, int]]:
    """The second-order monomials ``delta_i delta_l`` (i <= l) in a fixed order."""
    return [(i, l) for i in range(p) for l in range(i, p)]


class TaylorModels:
    """A batch of Taylor models of matrix products over one box (see the module notes).

    Attributes
    ----------
    c0 : ndarray (n, d, d)
    c1 : ndarray (n, p, d, d)
        Coefficients of ``delta_i``.
    c2 : ndarray (n, p(p+1)/2, d, d) or None
        Coefficients of ``delta_i delta_l`` (:func:`monomial_pairs` order); None: zero.
    ce : ndarray (n, K, d, d)
        Coefficients of the bounded unknowns ``e_m in [-1, 1]``.
    e : ndarray (n,)
        Bound of the spectral norm of the remainder.
    """

    def __init__(self, c0, c1, c2, ce, e):
        self.c0, self.c1, self.c2, self.ce, self.e = c0, c1, c2, ce, np.asarray(e, dtype=float)

    @property
    def n(self) -> int:
        return self.c0.shape[0]

    def take(self, sl) -> "TaylorModels":
        return TaylorModels(self.c0[sl], self.c1[sl], None if self.c2 is None else self.c2[sl],
                            self.ce[sl], self.e[sl])

    @staticmethod
    def concat(parts) -> "TaylorModels":
        parts = list(parts)
        c2 = None if all(p.c2 is None for p in parts) else np.concatenate(
            [p.c2 if p.c2 is not None else np.zeros(p.c1.shape[:1] + (_npairs(p.c1.shape[1]),)
                                                     + p.c0.shape[1:]) for p in parts])
        return TaylorModels(np.concatenate([p.c0 for p in parts]),
                            np.concatenate([p.c1 for p in parts]), c2,
                            np.concatenate([p.ce for p in parts]),
                            np.concatenate([p.e for p in parts]))

    # ------------------------------------------------------------------ norms
    def norms(self, tight: bool) -> dict:
        """Bounds used by the composition: ``n1 = sup ||sum delta_i c1_i||``, ``n2``, ``ne``,
        ``aff = sup ||c0 + sum delta_i c1_i||``, and the Frobenius sums ``f0, f1, f2, fe``.

        ``tight``: enumerate the box vertices (the affine part's norm is convex, so its
        maximum over the box is at a vertex) and use spectral norms throughout; else the
        triangle inequality and Frobenius norms for the second-order and unknown terms.
        """
        n, p = self.c1.shape[:2]
        nrm = norm2_upper if tight else fro_upper
        out = {"f0": fro_upper(self.c0), "f1": fro_upper(self.c1).sum(-1),
               "f2": np.zeros(n) if self.c2 is None else fro_upper(self.c2).sum(-1),
               "fe": fro_upper(self.ce).sum(-1) if self.ce.shape[1] else np.zeros(n)}
        out["n2"] = np.zeros(n) if self.c2 is None else nrm(self.c2).sum(-1)
        out["ne"] = nrm(self.ce).sum(-1) if self.ce.shape[1] else np.zeros(n)
        if p == 0:
            out["n1"] = np.zeros(n)
            out["aff"] = norm2_upper(self.c0)
        elif tight and p <= 12 and n * 2 ** p <= VERTEX_BUDGET:
            V = vertices(p)
            lin = np.einsum("vi,niab->nvab", V, self.c1)
            out["n1"] = norm2_upper(lin).max(-1)
            out["aff"] = norm2_upper(self.c0[:, None] + lin).max(-1)
        else:
            out["n1"] = norm2_upper(self.c1).sum(-1)
            out["aff"] = up(norm2_upper(self.c0) + out["n1"])
        out["sup"] = up(out["aff"] + out["n2"] + out["ne"])
        return out

    def bound(self) -> np.ndarray:
        """Rigorous bounds of ``sup_box ||T(u)||_2`` (vertex enumeration where affordable)."""
        nm = self.norms(tight=True)
        return up(nm["sup"] + self.e)

    # ------------------------------------------------------------------ algebra
    @staticmethod
    def compose(A: "TaylorModels", B: "TaylorModels", tight: bool) -> "TaylorModels":
        """``A(u) B(u)`` term by term (A the later factor), keeping terms up to second order."""
        n, p = A.c1.shape[:2]
        with np.errstate(all="ignore"):
            c0 = A.c0 @ B.c0
            c1 = A.c1 @ B.c0[:, None] + A.c0[:, None] @ B.c1
            pairs = monomial_pairs(p)
            c2 = np.zeros((n, len(pairs)) + c0.shape[1:])
            if A.c2 is not None:
                c2 += A.c2 @ B.c0[:, None]
            if B.c2 is not None:
                c2 += A.c0[:, None] @ B.c2
            if p:
                X = A.c1[:, :, None] @ B.c1[:, None, :]              # (n, p, p, d, d)
                ii = np.array([i for i, _ in pairs])
                ll = np.array([l for _, l in pairs])
                cross = X[:, ii, ll] + np.where((ii != ll)[None, :, None, None], X[:, ll, ii], 0.0)
                c2 += cross
            ce = A.ce @ B.c0[:, None] + A.c0[:, None] @ B.ce
            na, nb = A.norms(tight), B.norms(tight)
            dropped = (na["n1"] * nb["n2"] + na["n2"] * nb["n1"] + na["n2"] * nb["n2"]
                       + na["ne"] * (nb["n1"] + nb["n2"] + nb["ne"])
                       + (na["n1"] + na["n2"]) * nb["ne"])
            rounding = gamma(c0.shape[-1] + 5) * (
                na["f0"] * (nb["f0"] + nb["f1"] + nb["f2"] + nb["fe"])
                + (na["f1"] + na["f2"] + na["fe"]) * nb["f0"] + na["f1"] * nb["f1"]) * 1.01
            e = dropped + A.e * nb["sup"] + na["sup"] * B.e + A.e * B.e + rounding
            e = np.where(np.isfinite(e), up(e), np.inf)
        return TaylorModels(c0, c1, c2, ce, e)

    @classmethod
    def reduce(cls, tm: "TaylorModels") -> "TaylorModels":
        """The ordered product (later factors at higher indices) as one Taylor model, formed by
        a balanced binary tree of compositions."""
        while tm.n > 1:
            n = tm.n
            m = n // 2
            tight = m * 2 ** tm.c1.shape[1] <= VERTEX_BUDGET // 4
            even, odd = tm.take(slice(0, 2 * m, 2)), tm.take(slice(1, 2 * m, 2))
            out = cls.compose(odd, even, tight)
            if n % 2:
                out = cls.concat([out, tm.take(slice(n - 1, n))])
            tm = out
        return tm

    # ------------------------------------------------------------------ leaves
    @staticmethod
    def leaves(leaf, W, V, k0: int, k1: int, theta, directions) -> "TaylorModels":
        """Taylor models of the step maps ``W_{k+1} F_k(u) W_k^{-1}``, ``k0 <= k < k1``.

        ``leaf`` (:class:`LeafData`) bounds the steps over the box; ``W`` (N+1, d, d) are the
        metric factors, ``V`` their computed inverses with ``theta_k >= ||I - W_k V_k||_2``:
        ``W_k^{-1} = V_k (I + Delta_k)``, ``||Delta_k|| <= theta_k / (1 - theta_k)``. The
        entries ``directions`` of the unknown parts of a factored or split leaf become the
        bounded unknowns ``e_m``; the other entries go into the remainder.
        """
        ks = np.arange(k0, k1)
        Wn, Vk = W[ks + 1], V[ks]
        fW, fV = fro_upper(Wn), fro_upper(Vk)
        n, d = len(ks), Wn.shape[-1]
        c2 = None
        with np.errstate(all="ignore"):
            if leaf.factored:
                if leaf.kind == "split":
                    G0, G1, G2, Y0, Y1, Y2, yerr = leaf.split_parts(ks)
                    c2 = Wn[:, None] @ Y2 @ Vk[:, None]
                else:
                    G0 = leaf.G[ks]
                    Y0 = leaf.Z0 @ G0
                    Y1 = leaf.Z1[None] @ G0[:, None]
                    yerr = up(gamma(G0.shape[1] + 2) * (fro_upper(leaf.Z0)
                                                         + fro_upper(leaf.Z1).sum()) * fro_upper(G0))
                c0 = Wn @ Y0 @ Vk
                c1 = Wn[:, None] @ Y1 @ Vk[:, None]
                fY = fro_upper(Y0) + fro_upper(Y1).sum(-1) + (0 if c2 is None else fro_upper(Y2).sum(-1))
                err = up(fW * fV * (yerr + gamma(2 * d + 2) * fY) * 1.01)
                ce, crude, err = _unknowns(leaf, Wn, Vk, G0, fW, fV, directions, err, ks)
                if leaf.kind == "split":
                    crude = crude + _split_dropped(leaf, G1, G2, fW, fV, ks)
            else:
                F0, F1 = leaf.F0[ks], leaf.F1[ks]
                c0 = Wn @ F0 @ Vk
                c1 = Wn[:, None] @ F1 @ Vk[:, None]
                err = product_error_fro(fW, fro_upper(F0), fV, inner=d) \
                    + product_error_fro(fW, fro_upper(F1).sum(-1), fV, inner=d)
                ce = np.zeros((n, 0, d, d))
                crude = norm2_upper(np.abs(Wn) @ leaf.rad[ks] @ np.abs(Vk)) * (1 + gamma(2 * d))
            e_hat = up(err + crude)
            th = np.asarray(theta, dtype=float)[ks]
            sup_hat = up(fro_upper(c0) + fro_upper(c1).sum(-1)
                         + (0.0 if c2 is None else fro_upper(c2).sum(-1))
                         + (fro_upper(ce).sum(-1) if ce.shape[1] else 0.0) + e_hat)
            inv = np.where(th < 0.5, th / (1 - th), np.inf)
            e = up(e_hat + sup_hat * inv * (1 + 1e-10))
        return TaylorModels(c0, c1, c2, ce, np.where(np.isfinite(e), e, np.inf))


def _unknowns(leaf, Wn, Vk, G0, fW, fV, directions, err, ks):
    """Coefficients of the bounded unknowns of a factored or split leaf, the crude bound of
    the unknown entries that are not kept, and the rounding added to ``err``."""
    n, d = Wn.shape[0], Wn.shape[-1]
    GV = G0 @ Vk                                                  # (n, m, d)
    wcol = vec_norm_upper(Wn, axis=-2)                            # (n, d): ||W[:, a]||
    gvnorm = vec_norm_upper(GV, axis=-1)                          # (n, m)
    gverr = up(gamma(d) * fro_upper(G0) * fV)                     # row error of GV
    zdir = [(a, b) for g, a, b in directions if g == "z"]
    kdir = [(a, b) for g, a, b in directions if g == "k"]
    parts = []
    rest = leaf.q.copy()
    if zdir:
        a_idx = np.array([a for a, _ in zdir])
        b_idx = np.array([b for _, b in zdir])
        qd = leaf.q[a_idx, b_idx]
        parts.append(qd[None, :, None, None] * Wn[:, :, a_idx].transpose(0, 2, 1)[..., None]
                     * GV[:, b_idx, None, :])
        err = err + up((qd[None] * wcol[:, a_idx] * (gverr[:, None] + gamma(3) * gvnorm[:, b_idx])).sum(-1))
        rest[a_idx, b_idx] = 0.0
    crude = up(np.einsum("ab,na,nb->n", rest, wcol, gvnorm + gverr[:, None]))
    if leaf.kind == "split":
        s = leaf.K0.shape[0]
        C = leaf.C[ks]                                            # (n, t s, d)
        WZ = Wn @ leaf.Z0[:, d:]                                  # (n, d, t s)
        CV = C @ Vk                                               # (n, t s, d)
        t = WZ.shape[-1] // s
        fWZ = vec_norm_upper(WZ, axis=-2)                         # (n, t s): column norms
        fCV = vec_norm_upper(CV, axis=-1)                         # (n, t s): row norms
        wzerr = up(gamma(d) * fW[:, None] * vec_norm_upper(leaf.Z0[:, d:], axis=0)[None])
        cverr = up(gamma(d) * vec_norm_upper(C, axis=-1) * fV[:, None])
        kset = set(kdir)
        for a in range(s):
            for b in range(s):
                cols = [tt * s + a for tt in range(t)]
                rows = [tt * s + b for tt in range(t)]
                rab = float(leaf.rho3[a, b])
                wz, cv = fWZ[:, cols], fCV[:, rows]
                if (a, b) in kset:
                    M = np.einsum("nit,ntj->nij", WZ[:, :, cols], CV[:, rows, :])
                    parts.append(rab * M[:, None])
                    err = err + up(rab * (wzerr[:, cols] * (cv + cverr[:, rows])
                                          + wz * cverr[:, rows]
                                          + gamma(t + 3) * wz * cv).sum(-1))
                else:
                    crude = crude + up(rab * ((wz + wzerr[:, cols])
                                              * (cv + cverr[:, rows])).sum(-1))
    ce = np.concatenate(parts, axis=1) if parts else np.zeros((n, 0, d, d))
    return ce, crude, err


def _split_dropped(leaf, G1, G2, fW, fV, ks):
    """Crude bound of the terms of a split leaf left out of its Taylor model: ``Z1 K2``,
    the unknown part of ``Z`` times the variation of ``K``, and ``Z - Z0`` times the
    remainder of ``K``."""
    d = leaf.Z0.shape[0]
    C = leaf.C[ks]
    s = leaf.K0.shape[0]
    t = C.shape[1] // s
    R3C = np.einsum("ab,ntbc->ntac", leaf.rho3, np.abs(C).reshape(len(ks), t, s, -1))
    fR3 = fro_upper(R3C.reshape(len(ks), t * s, -1))
    fG1, fG2 = fro_upper(G1).sum(-1), fro_upper(G2).sum(-1)
    fZ1 = fro_upper(leaf.Z1[:, :, d:]).sum()
    fq = fro_upper(leaf.q[:, d:])
    return up(fW * fV * (fZ1 * fG2 + fq * (fG1 + fG2 + fR3) + fZ1 * fR3) * (1 + 1e-6))


def _npairs(p: int) -> int:
    return p * (p + 1) // 2


_VERTICES: dict[int, np.ndarray] = {}


def vertices(p: int) -> np.ndarray:
    """The 2^p vertices of [-1, 1]^p (cached)."""
    if p not in _VERTICES:
        _VERTICES[p] = np.array(list(itertools.product((-1.0, 1.0), repeat=p))).reshape(-1, p)
    return _VERTICES[p]


class LeafData:
    """Rigorous models of the step maps over one box, ``delta in [-1, 1]^p``.

    * ``"plain"``: ``|F_k(u) - F0_k - sum_i delta_i F1_k,i| <= rad_k`` entrywise;
    * ``"factored"``: ``F_k(u) = Z(u) G_k`` with ``|Z(u) - Z0 - sum_i delta_i Z1_i| <= q``
      entrywise (the unknown part of ``Z`` is the same for every step, which the Taylor models
      exploit through bounded unknowns);
    * ``"split"``: ``F_k(u) = Z(u) [I; (I_t (x) K(u)) C_k]`` with a first-order model of ``Z``
      (bound ``q``) and a second-order model of the small matrix ``K`` (``K0``, ``K1``, ``K2``
      in :func:`monomial_pairs` order, entrywise remainder bound ``rho3``): the satellite's
      step, whose strong dependence on the inertia is through ``K = J^-1`` (exact second-order
      expansion) and whose ``Z`` depends on it only through the weak gyroscopic and
      gravity-gradient terms.
    """

    def __init__(self, *, F0=None, F1=None, rad=None, Z0=None, Z1=None, q=None, G=None,
                 K0=None, K1=None, K2=None, rho3=None, C=None):
        self.kind = "split" if K0 is not None else ("factored" if Z0 is not None else "plain")
        self.factored = self.kind != "plain"
        self.F0, self.F1, self.rad = F0, F1, rad
        self.Z0, self.Z1, self.q, self.G = Z0, Z1, q, G
        self.K0, self.K1, self.K2, self.rho3, self.C = K0, K1, K2, rho3, C

    @property
    def n_params(self) -> int:
        return (self.Z1 if self.factored else self.F1).shape[-3]

    def split_parts(self, ks, upto: int = 2):
        """For a split leaf: ``Gh0`` (n, m, d), ``Gh1`` (n, p, m-d, d), ``Gh2`` (n, P2, m-d, d)
        of ``[I; (I (x) K) C_k]`` and their products with ``Z``: ``Y0, Y1, Y2`` (the steps'
        Taylor coefficients before the metric) and ``err`` (n,): Frobenius bound of the
        rounding of ``Y``."""
        C = self.C[ks]                                        # (n, t s, d)
        n, ts, d = C.shape
        s = self.K0.shape[0]
        C3 = C.reshape(n, ts // s, s, d)

        def kc(K):
            out = np.einsum("...ab,ntbc->n...tac", K, C3)
            return out.reshape(out.shape[:-3] + (ts, d))
        G0 = np.concatenate([np.broadcast_to(np.eye(d), (n, d, d)), kc(self.K0)], axis=1)
        if upto == 0:
            return G0
        G1 = kc(self.K1)
        Zl, Z1l = self.Z0[:, d:], self.Z1[:, :, d:]
        Y1 = self.Z1[None] @ G0[:, None] + Zl @ G1
        if upto == 1:
            return Y1
        G2 = kc(self.K2)
        Y0 = self.Z0 @ G0
        Y2 = Zl @ G2
        pairs = monomial_pairs(self.Z1.shape[0])
        for k, (i, l) in enumerate(pairs):
            Y2[:, k] += Z1l[i] @ G1[:, l] + (Z1l[l] @ G1[:, i] if i != l else 0.0)
        fC = fro_upper(C)
        fK = fro_upper(self.K0) + fro_upper(self.K1).sum() + fro_upper(self.K2).sum()
        fZ = fro_upper(self.Z0) + fro_upper(self.Z1).sum()
        fG = up(math.sqrt(d) + fK * fC * (1 + gamma(s)))
        err = up(gamma(2 * s + 2 * ts + 8) * fZ * fG * 4 + fZ * gamma(s) * fK * fC)
        return G0, G1, G2, Y0, Y1, Y2, err

    def scores(self, W, V) -> np.ndarray:
        """How much each box coordinate moves the steps (sum over steps of the Frobenius norms
        of the first-order terms in the metric): the bisection picks the largest."""
        if self.kind == "split":
            Y = self.split_parts(np.arange(self.C.shape[0]), upto=1)
        elif self.factored:
            Y = np.einsum("iab,kbc->kiac", self.Z1, self.G)
        else:
            Y = self.F1
        T = W[1:, None] @ Y @ V[:-1, None]
        return np.sqrt(np.einsum("kiab,kiab->ki", T, T)).sum(0)

    def _costs(self, W, V):
        """Crude cost of every unknown entry: ``{(group, a, b): cost}``."""
        wcol = np.sqrt(np.sum(W[1:] ** 2, axis=-2))                       # (N, d)
        if self.kind == "split":
            ks = np.arange(self.C.shape[0])
            G0 = self.split_parts(ks, upto=0)
            gvrow = np.sqrt(np.sum((G0 @ V[:-1]) ** 2, axis=-1))          # (N, m)
            out = {("z", a, b): c for (a, b), c in np.ndenumerate(self.q * (wcol.T @ gvrow))}
            d, s = W.shape[-1], self.K0.shape[0]
            WZ = np.sqrt(np.sum((W[1:] @ self.Z0[:, d:]) ** 2, axis=-2))  # (N, t s)
            CV = np.sqrt(np.sum((self.C @ V[:-1]) ** 2, axis=-1))         # (N, t s)
            t = self.C.shape[1] // s
            for a in range(s):
                for b in range(s):
                    cols, rows = [tt * s + a for tt in range(t)], [tt * s + b for tt in range(t)]
                    out[("k", a, b)] = self.rho3[a, b] * float(np.sum(WZ[:, cols] * CV[:, rows]))
            return out
        gvrow = np.sqrt(np.sum((self.G @ V[:-1]) ** 2, axis=-1))
        return {("z", a, b): c for (a, b), c in np.ndenumerate(self.q * (wcol.T @ gvrow))}

    def select_directions(self, W, V, max_directions: int, cover: float = 0.995):
        """Entries of the unknown parts kept as bounded unknowns: the largest by their crude
        cost (``q_ab sum_k ||W_{k+1}[:, a]|| ||(G_k V_k)[b, :]||`` and its analogue for ``K``),
        until ``cover`` of the total is kept (at most ``max_directions``)."""
        if not self.factored or max_directions <= 0:
            return []
        costs = self._costs(W, V)
        total = sum(costs.values())
        out, acc = [], 0.0
        for key, c in sorted(costs.items(), key=lambda kv: -kv[1])[:max_directions]:
            if total <= 0 or acc >= cover * total or c <= 0:
                break
            out.append(key)
            acc += c
        return out


def lump_taylor_model(leaf: LeafData, W, V, theta, k0: int, k1: int, directions,
                      chunk: int = 512) -> TaylorModels:
    """The Taylor model of ``W_k1 F_{k1-1}(u) ... F_k0(u) W_k0^{-1}`` over the box (leaves
    built and reduced in chunks of ``chunk`` steps to bound the memory)."""
    roots = []
    for a in range(k0, k1, chunk):
        b = min(k1, a + chunk)
        roots.append(TaylorModels.reduce(TaylorModels.leaves(leaf, W, V, a, b, theta, directions)))
    tm = TaylorModels.concat(roots) if len(roots) > 1 else roots[0]
    return TaylorModels.reduce(tm)


def inverse_defects(W, V) -> np.ndarray:
    """``theta_k >= ||I - W_k V_k||_2`` for computed inverses ``V_k`` of ``W_k``."""
    d = W.shape[-1]
    with np.errstate(all="ignore"):
        R = np.eye(d) - W @ V
        th = up(fro_upper(R) + gamma(d + 1) * fro_upper(W) * fro_upper(V) * 1.01)
    return np.where(np.isfinite(th), th, np.inf)


# --------------------------------------------------------------------------- ball arithmetic

def _flint():
    import flint
    return flint


def arb_matrix(A, rad=None):
    """An ``arb_mat`` of the float matrix ``A`` (exact), optionally with entrywise radii."""
    fl = _flint()
    A = np.asarray(A, dtype=float)
    if rad is None:
        return fl.arb_mat([[fl.arb(float(x)) for x in row] for row in A])
    R = np.broadcast_to(np.asarray(rad, dtype=float), A.shape)
    return fl.arb_mat([[fl.arb(float(x), float(r)) for x, r in zip(row, rr)]
                       for row, rr in zip(A, R)])


def arb_mid_rad(M):
    """(midpoints, radii) of an ``arb_mat`` as float arrays (radii rounded up)."""
    rows, cols = M.nrows(), M.ncols()
    mid = np.empty((rows, cols))
    rad = np.empty((rows, cols))
    for i in range(rows):
        for j in range(cols):
            x = M[i, j]
            mid[i, j] = float(x.mid())
            rad[i, j] = float(x.rad()) if x.is_finite() else np.inf
    return mid, up(rad)


def arb_abs_upper(M, shift=None):
    """Entrywise upper bounds of ``|M - shift|`` (``M`` an ``arb_mat``, ``shift`` floats)."""
    rows, cols = M.nrows(), M.ncols()
    S = np.zeros((rows, cols)) if shift is None else np.asarray(shift, dtype=float)
    fl = _flint()
    out = np.empty((rows, cols))
    for i in range(rows):
        for j in range(cols):
            x = M[i, j] - fl.arb(float(S[i, j]))
            out[i, j] = float(abs(x).upper()) if x.is_finite() else np.inf
    return out


class precision:
    """Context manager setting the ball arithmetic's working precision [bits]."""

    def __init__(self, bits: int = ARB_PREC):
        self.bits = bits

    def __enter__(self):
        fl = _flint()
        self.old = fl.ctx.prec
        fl.ctx.prec = self.bits
        return self

    def __exit__(self, *exc):
        _flint().ctx.prec = self.old
        return False


def cholesky_discrepancy(P, W) -> dict:
    """Rigorous data of ``P = W^T W + Delta`` for a stored symmetric ``P`` and its computed
    upper-triangular factor ``W``: ``delta >= ||Delta||_2``, ``sigma <= sigma_min(W)``,
    ``omega >= ||W||_2`` (ball arithmetic; Frobenius bounds)."""
    fl = _flint()
    with precision(2 * ARB_PREC + 64):
        Pa, Wa = arb_matrix(P), arb_matrix(W)
        D = Pa - Wa.transpose() * Wa
        delta = _fro_arb(D)
        try:
            Winv = Wa.inv()
            inv_norm = _fro_arb(Winv)
            sigma = float((1 / fl.arb(inv_norm)).lower()) if inv_norm < np.inf else 0.0
        except ZeroDivisionError:
            sigma = 0.0
        omega = _fro_arb(Wa)
    return {"delta": delta, "sigma": max(sigma, 0.0), "omega": omega}


def _fro_arb(M) -> float:
    fl = _flint()
    s = fl.arb(0)
    for i in range(M.nrows()):
        for j in range(M.ncols()):
            s += M[i, j] ** 2
    return float(s.sqrt().upper()) if s.is_finite() else np.inf


def lyapunov_margin(s: float, left: dict, right: dict) -> float:
    """Rigorous lower bound of ``lambda_min(P_j - M^T P_{j+1} M)`` for every ``M`` with
    ``||W_{j+1} M W_j^{-1}||_2 <= s`` (``left``/``right``: :func:`cholesky_discrepancy` of
    ``P_j`` / ``P_{j+1}``): ``(1 - s^2) sigma_j^2 - delta_j - (omega_j s / sigma_{j+1})^2
    delta_{j+1}`` (negative or NaN: not proven)."""
    fl = _flint()
    if not (math.isfinite(s) and right["sigma"] > 0):
        return -math.inf
    with precision():
        sa = fl.arb(s)
        m = (1 - sa * sa) * fl.arb(left["sigma"]) ** 2 - fl.arb(left["delta"]) \
            - (fl.arb(left["omega"]) * sa / fl.arb(right["sigma"])) ** 2 * fl.arb(right["delta"])
        return float(m.lower())


def spectral_radius_lower(T0, e, max_power: int = 4096) -> float:
    """A rigorous lower bound of the spectral radius of every matrix ``T`` with
    ``||T - T0||_2 <= e`` (0 if none is found).

    For any n x n matrix ``|trace(T^k)| <= n rho(T)^k``, so ``rho >= (|trace(T^k)| / n)^(1/k)``;
    the traces of the ball matrix ``T0 +- e`` (which contains every such ``T`` entrywise) are
    enclosed for ``k = 2^j + m`` (``2^j <= max_power``, ``0 <= m < 8``, which avoids the
    cancellations of a complex dominant pair) and the best bound is kept.
    """
    fl = _flint()
    T0 = np.asarray(T0, dtype=float)
    n = T0.shape[0]
    if not (np.all(np.isfinite(T0)) and math.isfinite(e)):
        return 0.0
    best = 0.0
    with precision(128):
        T = arb_matrix(T0, rad=float(e))
        small = [fl.arb_mat(n, n)]
        for i in range(n):
            small[0][i, i] = 1
        for _ in range(7):
            small.append(small[-1] * T)
        B, k2 = T, 1
        while k2 <= max_power:
            for m_, A in enumerate(small):
                tr = (B * A).trace()
                if not tr.is_finite():
                    return best
                lo = fl.arb(abs(tr).lower())
                if lo > 0:
                    k = k2 + m_
                    val = float((((lo.log() - fl.arb(n).log()) / k).exp()).lower())
                    best = max(best, val)
            B, k2 = B * B, 2 * k2
    return best
