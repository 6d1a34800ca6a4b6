"""Compiled Magnus factors ``expm(Omega_k)`` of a stack of segments (numba).

:func:`~robustmag.periodic.floquet.transition_factors` with ``method="magnus4"`` or
``"magnus6"`` builds, for every segment ``k``, the Magnus exponent ``Omega_k`` from ``A`` at the
Gauss–Legendre nodes and takes its exponential. Its numpy route (``floquet._magnus_omega`` and
``floquet._expm_stack``, the reference) spends most of its time in the overhead of batched 6x6
matrix products. The compiled loop here does the same arithmetic on blocks of 64 segments held
side by side (the segment is the innermost, vectorised axis of the workspace):

* the same Magnus formulas: fourth order with two nodes, sixth order with three nodes (Blanes,
  Casas, Oteo & Ros, "The Magnus expansion and some of its applications", Phys. Rep. 470, 2009);
* the same exponential: scaling and squaring, the Taylor degree chosen per matrix from its
  1-norm by the table ``floquet._TAYLOR``, the polynomial evaluated by Paterson–Stockmeyer
  (Paterson & Stockmeyer, SIAM J. Comput. 2, 1973) with the same blocks and order,

so both routes agree to rounding (~1e-15 relative per factor, a little more after many
squarings). A non-finite exponent is neither scaled nor squared: its exponential is NaN or inf,
as in numpy, and the loop always ends.

The route is chosen by :data:`ENGINE`, initialised from the environment variable
``ROBUSTMAG_MAGNUS_ENGINE``: ``"auto"`` (numba when installed), ``"numba"`` or ``"numpy"``. Only
real float64 stacks take the compiled route. numba is imported, and the loop compiled (or loaded
from numba's on-disk cache), on first use; it releases the GIL, so threads sharing a batch run
in parallel.
"""

from __future__ import annotations

import math
import os
import threading

import numpy as np

from ..errors import InputError

__all__ = ["ENGINE", "magnus_factors"]

ENGINE = os.environ.get("ROBUSTMAG_MAGNUS_ENGINE", "auto")
"""Route of the Magnus factors: ``"auto"`` (numba when installed), ``"numba"`` or ``"numpy"``."""

_ENGINES = ("auto", "numba", "numpy")
_ORDER = {"magnus4": 4, "magnus6": 6}
_LANES = 64           # segments processed together (the innermost, vectorised axis)
_WORK = 9             # (n, n, _LANES) scratch matrices


def _matmul(a, b, out, nb):  # pragma: no cover - compiled by numba (numpy twin: floquet)
    """``out = a @ b`` lane by lane for the first ``nb`` lanes of ``(n, n, lanes)`` stacks.

    Each entry is the sum ``a[i, 0] b[0, j] + a[i, 1] b[1, j] + ...`` in that order.
    """
    n = a.shape[0]
    for i in range(n):
        for j in range(n):
            for lane in range(nb):
                out[i, j, lane] = a[i, 0, lane] * b[0, j, lane]
            for k in range(1, n):
                for lane in range(nb):
                    out[i, j, lane] += a[i, k, lane] * b[k, j, lane]


def _omega(amat, k0, nb, h, order, w):  # pragma: no cover - compiled by numba
    """Magnus exponents of segments ``k0 .. k0 + nb - 1`` into ``w[0]``, from A at the Gauss
    nodes ``amat[k]`` (2 for ``order`` 4, 3 for 6).

    Fourth order: ``h (A1 + A2) / 2 + (sqrt(3) h^2 / 12) [A2, A1]``. Sixth order (Blanes et
    al. 2009) from the moments ``α1 = h A2``, ``α2 = sqrt(15) h (A3 - A1) / 3``,
    ``α3 = 10 h (A3 - 2 A2 + A1) / 3``: with ``c1 = [α1, α2]``,
    ``c2 = -[α1, 2 α3 + c1] / 60``, ``Ω = α1 + α3 / 12 + [-20 α1 - α3 + c1, α2 + c2] / 240``.
    The commutators share one call site (slots: 1-3 nodes or moments, 4 c1, 5-6 operands,
    7 commutator, 8 scratch).
    """
    n = amat.shape[2]
    s2 = math.sqrt(15.0) * h / 3.0
    s3 = 10.0 * h / 3.0
    for i in range(n):
        for j in range(n):
            for lane in range(nb):
                if order == 4:
                    w[1, i, j, lane] = amat[k0 + lane, 0, i, j]
                    w[2, i, j, lane] = amat[k0 + lane, 1, i, j]
                else:
                    a1 = amat[k0 + lane, 0, i, j]
                    a2 = amat[k0 + lane, 1, i, j]
                    a3 = amat[k0 + lane, 2, i, j]
                    w[1, i, j, lane] = h * a2
                    w[2, i, j, lane] = s2 * (a3 - a1)
                    w[3, i, j, lane] = s3 * (a3 - 2.0 * a2 + a1)
    f4 = math.sqrt(3.0) / 12.0 * h * h
    for stage in range(1 if order == 4 else 3):
        ia, ib = (2, 1) if order == 4 else ((1, 2), (1, 5), (5, 6))[stage]
        for r in range(2):                                 # w[7] = w[ia] w[ib], w[8] = w[ib] w[ia]
            _matmul(w[ia if r == 0 else ib], w[ib if r == 0 else ia], w[7 + r], nb)
        for i in range(n):
            for j in range(n):
                for lane in range(nb):
                    u = w[7, i, j, lane] - w[8, i, j, lane]
                    if order == 4:
                        w[0, i, j, lane] = (0.5 * h) * (w[1, i, j, lane] + w[2, i, j, lane]) + f4 * u
                    elif stage == 0:                       # c1, then 2 α3 + c1
                        w[4, i, j, lane] = u
                        w[5, i, j, lane] = 2.0 * w[3, i, j, lane] + u
                    elif stage == 1:                       # -20 α1 - α3 + c1 and α2 + c2
                        w[5, i, j, lane] = -20.0 * w[1, i, j, lane] - w[3, i, j, lane] + w[4, i, j, lane]
                        w[6, i, j, lane] = w[2, i, j, lane] + (-1.0 / 60.0) * u
                    else:
                        w[0, i, j, lane] = w[1, i, j, lane] + w[3, i, j, lane] / 12.0 + u / 240.0


def _levels(om, nb, table, level, sq):  # pragma: no cover - compiled by numba
    """Per lane: Taylor level (first row of ``table`` whose threshold bounds the 1-norm, else
    the last) and number of squarings (0 unless the last level's threshold is exceeded; 0 for
    a non-finite norm, so that the loop ends)."""
    n = om.shape[0]
    last = table.shape[0] - 1
    for lane in range(nb):
        norm = 0.0
        for j in range(n):
            col = 0.0
            for i in range(n):
                col += abs(om[i, j, lane])
            if col > norm or col != col:                  # NaN propagates, as in numpy's max
                norm = col
        level[lane] = last
        for lev in range(last):
            if norm <= table[lev, 1]:
                level[lane] = lev
                break
        sq[lane] = 0
        if level[lane] == last and math.isfinite(norm) and norm > table[last, 1]:
            sq[lane] = max(0, int(math.ceil(math.log2(norm / table[last, 1]))))


def _expm_lanes(w, nb, out, k0, table, coef, level, sq, perm, cs):  # pragma: no cover - compiled by numba
    """``out[k0 + lane] = expm(w[0][..., lane])``: the per-matrix path of ``floquet._expm_stack``.

    Lanes are grouped by Taylor level and sorted by decreasing number of squarings, so every
    squaring step works on a prefix of the group. ``table`` rows are ``(degree m, threshold,
    block q)``, ``coef[k] = 1 / k!``.
    """
    n = w.shape[1]
    _levels(w[0], nb, table, level, sq)
    for lane in range(nb):                            # insertion sort: level up, squarings down
        key = level[lane] * 4096 - sq[lane]
        pos = lane
        while pos > 0 and level[perm[pos - 1]] * 4096 - sq[perm[pos - 1]] > key:
            perm[pos] = perm[pos - 1]
            pos -= 1
        perm[pos] = lane
    r0 = 0
    while r0 < nb:
        lev = level[perm[r0]]
        r1 = r0
        while r1 < nb and level[perm[r1]] == lev:
            r1 += 1
        g = r1 - r0
        m, q = int(table[lev, 0]), int(table[lev, 2])
        for gl in range(g):                                # the group's scaled matrices x
            lane = perm[r0 + gl]
            scale = math.ldexp(1.0, -sq[lane])
            for i in range(n):
                for j in range(n):
                    w[1, i, j, gl] = w[0, i, j, lane] * scale
        # one product per step t: the powers x^2 .. x^q (w[2] .. w[q]); the Paterson-Stockmeyer
        # steps res = res x^q + B_j, j = r-1 .. 0, after res = B_r, where
        # B_j = coef[jq] I + sum_{p=1}^{q-1} coef[jq+p] x^p (coefficients beyond m are zero);
        # then the squarings, each on the lanes (a prefix) that still need it
        res, tmp, blk = w[q + 1], w[q + 2], w[q + 3]
        r = m // q
        horner = q - 1 + r
        for t in range(horner + sq[perm[r0]]):
            cnt = g
            if t < q - 1:
                _a, _b, _c = w[t + 1], w[1], w[t + 2]
            elif t < horner:
                _a, _b, _c = res, w[q], tmp
            else:
                cnt = 0
                while cnt < g and sq[perm[r0 + cnt]] > t - horner:
                    cnt += 1
                _a, _b, _c = res, res, tmp
            _matmul(_a, _b, _c, cnt)
            if t < q - 2:
                continue
            if t < horner:
                jb = r - (t - (q - 2))
                for p in range(1, q):
                    cs[p] = coef[jb * q + p] if jb * q + p <= m else 0.0
            for i in range(n):
                for j in range(n):
                    if t >= horner:
                        for gl in range(cnt):
                            res[i, j, gl] = tmp[i, j, gl]
                        continue
                    for gl in range(g):
                        blk[i, j, gl] = cs[1] * w[1, i, j, gl]
                    for p in range(2, q):
                        c = cs[p]
                        for gl in range(g):
                            blk[i, j, gl] += c * w[p, i, j, gl]
                    if i == j:
                        d = coef[jb * q]
                        for gl in range(g):
                            blk[i, j, gl] += d
                    for gl in range(g):
                        res[i, j, gl] = blk[i, j, gl] if jb == r else tmp[i, j, gl] + blk[i, j, gl]
        for gl in range(g):
            lane = perm[r0 + gl]
            for i in range(n):
                for j in range(n):
                    out[k0 + lane, i, j] = res[i, j, gl]
        r0 = r1


def _magnus_loop(amat, h, order, table, coef):  # pragma: no cover - compiled by numba
    """``expm(Omega_k)`` for node matrices ``amat (K, q, n, n)``, ``order`` 4 or 6."""
    count, n = amat.shape[0], amat.shape[2]
    out = np.empty((count, n, n))
    w = np.empty((_WORK, n, n, _LANES))
    level = np.empty(_LANES, dtype=np.int64)
    sq = np.empty(_LANES, dtype=np.int64)
    perm = np.empty(_LANES, dtype=np.int64)
    cs = np.zeros(int(table[:, 2].max()) + 1)
    for k0 in range(0, count, _LANES):
        nb = min(_LANES, count - k0)
        _omega(amat, k0, nb, h, order, w)
        _expm_lanes(w, nb, out, k0, table, coef, level, sq, perm, cs)
    return out


_COMPILED = {}
_LOCK = threading.Lock()


def _numba_magnus():
    """The compiled loop (numba imported and the function compiled on first use), or None."""
    if "f" not in _COMPILED:
        with _LOCK:
            if "f" not in _COMPILED:
                _COMPILED.update(_compile())
    return _COMPILED["f"]


def _compile():
    """Import numba and compile the loop (the helpers are registered as jitable)."""
    try:
        import numba
    except ImportError:  # pragma: no cover - exercised only where numba is missing
        return {"f": None}
    from .floquet import _TAYLOR
    for helper in (_matmul, _omega, _levels, _expm_lanes):
        numba.extending.register_jitable(helper)
    opts = {"nogil": True, "error_model": "numpy"}
    try:
        f = numba.njit(cache=True, **opts)(_magnus_loop)
    except RuntimeError:  # pragma: no cover - no writable cache location
        f = numba.njit(**opts)(_magnus_loop)
    degree = max(int(m) for m, _, _ in _TAYLOR)
    return {"table": np.array(_TAYLOR, dtype=float),     # "f" last: readers test for it
            "coef": np.array([1.0 / math.factorial(k) for k in range(degree + 1)]), "f": f}


def magnus_factors(amat, h, method):
    """Compiled ``expm(Omega_k)`` of a stack of segments, or None for the numpy route.

    Parameters
    ----------
    amat : ndarray (K, q, n, n)
        ``A`` at the ``q`` Gauss–Legendre nodes of each of ``K`` segments of length ``h``
        (``q = 2`` for ``"magnus4"``, 3 for ``"magnus6"``).
    h : float
        Segment length.
    method : {"magnus4", "magnus6"}

    Returns
    -------
    ndarray (K, n, n) or None
        The factors, or None when the numpy route is to be used: :data:`ENGINE` is
        ``"numpy"``, numba is not installed (``"auto"``), or ``amat`` is not real float64.

    Raises
    ------
    InputError
        If :data:`ENGINE` is not ``"auto"``, ``"numba"`` or ``"numpy"``, if it is ``"numba"``
        while numba is not installed, or if ``amat`` does not have the shape above.
    """
    if ENGINE not in _ENGINES:
        raise InputError(f"ROBUSTMAG_MAGNUS_ENGINE (magnus_kernel.ENGINE): expected one of "
                         f"{_ENGINES}, got {ENGINE!r}", "engine")
    if ENGINE == "numpy" or amat.dtype != np.float64 or method not in _ORDER:
        return None
    nodes = 2 if method == "magnus4" else 3
    if amat.ndim != 4 or amat.shape[1] != nodes or amat.shape[2] != amat.shape[3]:
        raise InputError(f"expected node matrices of shape (K, {nodes}, n, n) for {method}, got "
                         f"{amat.shape}", "amat")
    compiled = _numba_magnus()
    if compiled is None:  # pragma: no cover - exercised only where numba is missing
        if ENGINE == "numba":
            raise InputError("engine: numba is not installed; set ROBUSTMAG_MAGNUS_ENGINE=numpy "
                             "(or magnus_kernel.ENGINE = 'numpy')", "engine")
        return None
    return compiled(np.ascontiguousarray(amat), float(h), _ORDER[method],
                    _COMPILED["table"], _COMPILED["coef"])
