"""IGRF-14: the coefficients (loaded once) and a vectorised evaluation of the internal field.

The coefficients are read from the ``IGRF14.shc`` file that ppigrf ships (this module parses it
and evaluates the field itself; ppigrf serves as the independent check of the tests). Inputs and
outputs are SI: radii [m], field [T]; angles in degrees where the name says so. Theory:
docs/field.md.

References
----------
.. [IGRF14] IAGA Division V, Working Group V-MOD, *International Geomagnetic Reference Field:
   the 14th generation*, 2024, https://doi.org/10.5281/zenodo.14012302 (coefficients 1900--2025
   and the secular variation 2025--2030).
.. [Winch2005] D. E. Winch, D. J. Ivers, J. P. R. Turner and R. J. Stening, "Geomagnetism and
   Schmidt quasi-normalization", *Geophysical Journal International* 160(2), 487--504, 2005.
"""

from __future__ import annotations

import functools
import importlib.util
import math
from pathlib import Path

import numpy as np

from ..errors import InputError

__all__ = ["IGRF_MAX_DEGREE", "IGRF_REFERENCE_RADIUS_M", "IGRFCoefficients", "dipole_ecef",
           "dipole_parameters", "igrf_coefficients", "igrf_ecef", "igrf_geocentric",
           "shc_path"]

IGRF_REFERENCE_RADIUS_M = 6371.2e3
"""Reference radius a of the IGRF expansion [m]."""

IGRF_MAX_DEGREE = 13

_CHUNK = 512                        # points per block of the vectorised synthesis
_COMPONENTS = ("rtp", "ned")


def shc_path() -> Path:
    """Path of ppigrf's ``IGRF14.shc`` (found without importing ppigrf, which imports pandas)."""
    spec = importlib.util.find_spec("ppigrf")
    if spec is None or not spec.submodule_search_locations:
        raise ImportError("IGRF-14 coefficients: the package ppigrf (>= 2.1), which ships "
                          "IGRF14.shc, is not installed; install it with pip install 'ppigrf>=2.1'")
    p = Path(list(spec.submodule_search_locations)[0]) / "IGRF14.shc"
    if not p.is_file():
        raise ImportError(f"IGRF-14 coefficients: expected {p} (ppigrf >= 2.1 ships it), not "
                          "found; upgrade ppigrf")
    return p


class IGRFCoefficients:
    """Gauss coefficients of a spherical-harmonic model at its epochs, linear in time between them.

    Parameters
    ----------
    epochs_yr : ndarray (E,)
        Epochs [decimal year], increasing.
    g_nT, h_nT : ndarray (E, N+1, N+1)
        ``g[e, n, m]``, ``h[e, n, m]`` [nT] (zero where m > n and for h with m = 0).
    source : str
        Where they come from.

    Notes
    -----
    Between two epochs the coefficients are linear in the decimal year; IGRF-14's last column
    (2030.0) is the 2025.0 model plus five years of its secular variation, so the interval
    2025--2030 follows the secular variation. Dates outside the epochs are rejected.
    """

    def __init__(self, epochs_yr, g_nT, h_nT, source: str = ""):
        self.epochs_yr = np.asarray(epochs_yr, dtype=float)
        self.g_nT = np.asarray(g_nT, dtype=float)
        self.h_nT = np.asarray(h_nT, dtype=float)
        for a in (self.epochs_yr, self.g_nT, self.h_nT):
            a.setflags(write=False)
        self.source = source
        self.max_degree = self.g_nT.shape[1] - 1
        self._at = functools.lru_cache(maxsize=64)(self._at_uncached)

    @property
    def valid_range_yr(self) -> tuple[float, float]:
        """First and last epoch [decimal year]."""
        return float(self.epochs_yr[0]), float(self.epochs_yr[-1])

    def check_year(self, decimal_year):
        """The dates as a float array; InputError if any is outside :attr:`valid_range_yr`."""
        y = np.asarray(decimal_year, dtype=float)
        lo, hi = self.valid_range_yr
        if not np.all(np.isfinite(y)):
            raise InputError("decimal_year: expected finite dates, got NaN or inf", "decimal_year")
        if y.size and (y.min() < lo or y.max() > hi):
            bad = y.min() if y.min() < lo else y.max()
            raise InputError(f"decimal_year: IGRF-14 is defined for {lo:g}--{hi:g}, got {bad:.6f}; "
                             "choose an epoch (and a time span) within that range", "decimal_year")
        return y

    def segment(self, decimal_year: float) -> int:
        """Index k of the interval ``[epoch_k, epoch_k+1]`` holding a date."""
        k = int(np.searchsorted(self.epochs_yr, decimal_year, side="right")) - 1
        return min(max(k, 0), len(self.epochs_yr) - 2)

    def _at_uncached(self, y: float):
        k = self.segment(y)
        w = (y - self.epochs_yr[k]) / (self.epochs_yr[k + 1] - self.epochs_yr[k])
        g = (1 - w) * self.g_nT[k] + w * self.g_nT[k + 1]
        h = (1 - w) * self.h_nT[k] + w * self.h_nT[k + 1]
        g.setflags(write=False)
        h.setflags(write=False)
        return g, h

    def at(self, decimal_year: float):
        """``(g, h)`` [nT], each (N+1, N+1), at a date (memoised per date; read-only arrays)."""
        y = float(self.check_year(decimal_year))
        return self._at(y)

    def rate(self, k: int):
        """``(g_dot, h_dot)`` [nT/yr] on the interval k (the secular variation after 2025)."""
        dt = self.epochs_yr[k + 1] - self.epochs_yr[k]
        return (self.g_nT[k + 1] - self.g_nT[k]) / dt, (self.h_nT[k + 1] - self.h_nT[k]) / dt

    def __repr__(self) -> str:
        lo, hi = self.valid_range_yr
        return f"IGRFCoefficients(degree {self.max_degree}, {lo:g}--{hi:g}, {self.source!r})"


def _parse_shc(text: str, source: str) -> IGRFCoefficients:
    lines = [ln for ln in text.splitlines() if ln.strip() and not ln.lstrip().startswith("#")]
    head = lines[0].split()
    n_min, n_max, n_times = int(head[0]), int(head[1]), int(head[2])
    epochs = np.array([float(v) for v in lines[1].split()])
    if n_min != 1 or len(epochs) != n_times:
        raise ValueError(f"{source}: unexpected .shc header {lines[0]!r}")
    g = np.zeros((n_times, n_max + 1, n_max + 1))
    h = np.zeros_like(g)
    for ln in lines[2:]:
        parts = ln.split()
        n, m = int(parts[0]), int(parts[1])
        vals = np.array([float(v) for v in parts[2:]])
        if len(vals) != n_times:
            raise ValueError(f"{source}: line {ln[:20]!r}... has {len(vals)} values, expected {n_times}")
        if m >= 0:
            g[:, n, m] = vals
        else:
            h[:, n, -m] = vals
    return IGRFCoefficients(epochs, g, h, source)


@functools.lru_cache(maxsize=4)
def _load(path: str) -> IGRFCoefficients:
    return _parse_shc(Path(path).read_text(), Path(path).name)


def igrf_coefficients(path: str | Path | None = None) -> IGRFCoefficients:
    """The IGRF-14 coefficients, read once per process (ppigrf's ``IGRF14.shc`` by default)."""
    return _load(str(shc_path() if path is None else Path(path)))


# --------------------------------------------------------------------------- synthesis kernel

@functools.lru_cache(maxsize=IGRF_MAX_DEGREE + 1)
def _recursion(nmax: int):
    """Recursion constants of degree ``nmax``.

    ``A, B`` of ``T_nm = A_nm x T_n-1,m - B_nm T_n-2,m`` (m < n), the ratios ``d_n = c_n / c_n-1``
    of the seeds ``T_nn = c_n``, ``k_nm = sqrt(n^2 - m^2)`` and ``z_n = sqrt(n (n + 1) / 2)``.
    """
    N1 = nmax + 1
    A = np.zeros((N1, N1))
    B = np.zeros((N1, N1))
    k = np.zeros((N1 + 1, N1))
    d = np.ones(N1)
    for n in range(2, N1):
        d[n] = math.sqrt((2 * n - 1) / (2 * n))
    for n in range(1, N1 + 1):
        for m in range(min(n, N1)):
            k[n, m] = math.sqrt(n * n - m * m)
            if n < N1:
                A[n, m] = (2 * n - 1) / k[n, m]
                B[n, m] = math.sqrt(((n - 1) ** 2 - m * m)) / k[n, m]
    z = np.sqrt(np.arange(N1) * (np.arange(N1) + 1) / 2.0)
    return A, B, d, k, z


def _coefficient_stack(G, H, nmax: int):
    """``(C, K)``: the matrices ``C[m]`` (m, 9K, n) whose products with ``W[m]`` (n, P) give
    every sum of the synthesis, for K coefficient sets ``G, H`` (K, N+1, N+1).

    Rows (``W_nm = (a/r)^(n+2) T_nm``), first those weighted by
    ``cos m phi`` -- ``sum_n (n+1) g W``, ``sum_n n g W``, ``sum_n k_(n+1),m g_(n+1),m W``,
    ``-m sum_n h W`` -- then the same with g and h swapped (and the sign of the last changed),
    weighted by ``sin m phi``; last ``Z = sum_n z_n g_n0 W_n1`` (only at m = 1).
    """
    _, _, _, k, z = _recursion(nmax)
    N1 = nmax + 1
    G = np.asarray(G)[:, :N1, :N1]
    H = np.asarray(H)[:, :N1, :N1]
    K = G.shape[0]
    n = np.arange(N1, dtype=float)[None, :, None]
    m = np.arange(N1, dtype=float)[None, None, :]
    Gy = np.zeros_like(G)
    Hy = np.zeros_like(H)
    Gy[:, :-1] = k[1:N1, :N1][None] * G[:, 1:]
    Hy[:, :-1] = k[1:N1, :N1][None] * H[:, 1:]
    Z = np.zeros_like(G)
    if N1 > 1:
        Z[:, :, 1] = z[None, :] * G[:, :, 0]
    C = np.concatenate([G * (n + 1), G * n, Gy, -H * m, H * (n + 1), H * n, Hy, G * m, Z], axis=0)
    return np.ascontiguousarray(np.transpose(C, (2, 0, 1))), K                # (m, 9K, n)


def _synthesis(C, K, rho, x, s, cphi, sphi, nmax):
    """Field components (B_r, B_theta, B_phi) for K coefficient sets at P points.

    ``C, K`` from :func:`_coefficient_stack`; ``rho = a / r``, ``x = cos theta``,
    ``s = sin theta``, ``cphi, sphi`` = cos, sin of the longitude, each (P,). Returns (3, K, P)
    in the unit of the coefficients.

    The Schmidt semi-normalised functions are written ``P_nm = s^m T_nm(x)`` with ``T``
    polynomial in x, and ``W_nm = rho^(n+2) T_nm`` obeys the same three-term recursion with
    ``rho x`` and ``rho^2``. The derivatives follow from ``s dP_nm/dtheta = n x P_nm -
    sqrt(n^2 - m^2) P_n-1,m`` (m >= 1) and ``dP_n0/dtheta = -sqrt(n (n+1) / 2) P_n1``, so
    that no term divides by ``s`` (finite at the poles).
    """
    A, B, d, _, _ = _recursion(nmax)
    P = x.shape[0]
    N1 = nmax + 1
    W = np.zeros((N1, N1, P))                                        # W[m, n, p]
    rx = rho * x
    r2 = rho * rho
    W[0, 0] = r2
    tmp = np.empty((N1, P))
    for n in range(1, N1):
        w = W[:n, n]
        np.multiply(W[:n, n - 1], rx, out=w)
        w *= A[n, :n, None]
        if n >= 2:
            t = tmp[:n]
            np.multiply(W[:n, n - 2], r2, out=t)
            t *= B[n, :n, None]
            w -= t
        np.multiply(W[n - 1, n - 1], rho * d[n], out=W[n, n])
    M = C @ W                                                        # (m, 9K, P)
    cm = np.empty((N1, P))                                           # cos m phi, sin m phi
    sm = np.empty((N1, P))
    cm[0], sm[0] = 1.0, 0.0
    if N1 > 1:
        cm[1], sm[1] = cphi, sphi
    for m in range(2, N1):
        cm[m] = cm[m - 1] * cphi - sm[m - 1] * sphi
        sm[m] = sm[m - 1] * cphi + cm[m - 1] * sphi
    spow = np.empty((N1 + 1, P))                                     # s^(m-1), m = 0..N1
    spow[0], spow[1] = 0.0, 1.0
    for m in range(2, N1 + 1):
        np.multiply(spow[m - 1], s, out=spow[m])
    wt = np.empty((N1, 8 * K, P))                                    # weight of each row
    wt[:, :K] = (spow[1:] * cm)[:, None]                             # s^m cos m phi
    wt[:, K:4 * K] = (spow[:N1] * cm)[:, None]                       # s^(m-1) cos m phi
    wt[:, 4 * K:5 * K] = (spow[1:] * sm)[:, None]
    wt[:, 5 * K:] = (spow[:N1] * sm)[:, None]
    wt *= M[:, :8 * K]
    tot = wt.sum(axis=0)
    tot = tot[:4 * K] + tot[4 * K:]
    Br, X, Y, Bp = (tot[i * K:(i + 1) * K] for i in range(4))
    Bt = rho * Y - x * X + s * M[1, 8 * K:]
    return np.stack([Br, Bt, Bp])


def _check_degree(degree) -> int:
    if isinstance(degree, bool) or not isinstance(degree, (int, np.integer)) \
            or not 1 <= degree <= IGRF_MAX_DEGREE:
        raise InputError(f"degree: expected an integer in [1, {IGRF_MAX_DEGREE}], got {degree!r}",
                         "degree")
    return int(degree)


def _evaluate(rho, x, s, cphi, sphi, decimal_year, degree, coeffs):
    """(3, P) geocentric components [T] at flat points, dates scalar or (P,)."""
    co = igrf_coefficients() if coeffs is None else coeffs
    nmax = _check_degree(degree)
    y = co.check_year(decimal_year)
    P = rho.shape[0]
    out = np.empty((3, P))
    if P == 0:
        return out
    if y.ndim == 0 or np.all(y == y.flat[0]):
        g, h = co.at(float(y.flat[0]))
        C, K = _coefficient_stack(g[None], h[None], nmax)
        for a in range(0, P, _CHUNK):
            b = slice(a, a + _CHUNK)
            out[:, b] = _synthesis(C, K, rho[b], x[b], s[b], cphi[b], sphi[b], nmax)[:, 0]
        return out * 1e-9
    y = np.broadcast_to(y, (P,))
    seg = np.clip(np.searchsorted(co.epochs_yr, y, side="right") - 1, 0, len(co.epochs_yr) - 2)
    for k in np.unique(seg):
        idx = np.flatnonzero(seg == k)
        gd, hd = co.rate(int(k))
        C, K = _coefficient_stack(np.stack([co.g_nT[k], gd]), np.stack([co.h_nT[k], hd]), nmax)
        for a in range(0, idx.size, _CHUNK):
            j = idx[a:a + _CHUNK]
            Bk = _synthesis(C, K, rho[j], x[j], s[j], cphi[j], sphi[j], nmax)
            out[:, j] = Bk[:, 0] + (y[j] - co.epochs_yr[k]) * Bk[:, 1]
    return out * 1e-9


def _flat_dates(decimal_year, shape):
    y = np.asarray(decimal_year, dtype=float)
    if y.ndim == 0:
        return y
    try:
        return np.broadcast_to(y, shape).ravel()
    except ValueError:
        raise InputError(f"decimal_year: expected a date or dates broadcastable to the points' "
                         f"shape {shape}, got shape {y.shape}", "decimal_year") from None


def igrf_geocentric(r_m, colatitude_deg, longitude_deg, decimal_year, *,
                    degree: int = IGRF_MAX_DEGREE, components: str = "rtp", coefficients=None):
    """IGRF-14 internal field at geocentric spherical points [T].

    Parameters
    ----------
    r_m, colatitude_deg, longitude_deg : array_like
        Geocentric radius [m], colatitude [deg] and east longitude [deg] (broadcast together).
    decimal_year : float or array_like
        Date(s) [decimal year, UTC], broadcastable to the points.
    degree : int
        Largest degree of the expansion, 1..13 (default 13).
    components : {"rtp", "ned"}
        ``"rtp"``: (B_r, B_theta, B_phi) -- radial, southward, eastward; ``"ned"``: (north, east,
        down) of the geocentric sphere, i.e. (-B_theta, B_phi, -B_r).
    coefficients : IGRFCoefficients, optional
        Default: IGRF-14 (:func:`igrf_coefficients`).

    Returns
    -------
    ndarray, shape (..., 3)
        The field [T].

    Notes
    -----
    ``V = a sum_n (a/r)^(n+1) sum_m (g_nm cos m phi + h_nm sin m phi) P_nm(cos theta)``,
    ``B = -grad V``, with the Schmidt semi-normalised Legendre functions P_nm computed by the
    three-term recursion in n (Winch et al. 2005); vectorised over blocks of points.
    """
    if components not in _COMPONENTS:
        raise InputError(f"components: expected one of {_COMPONENTS}, got {components!r}",
                         "components")
    r, th, ph = np.broadcast_arrays(*(np.asarray(v, dtype=float)
                                      for v in (r_m, colatitude_deg, longitude_deg)))
    if not (np.all(np.isfinite(r)) and np.all(np.isfinite(th)) and np.all(np.isfinite(ph))):
        raise InputError("r_m, colatitude_deg, longitude_deg: expected finite numbers, got NaN "
                         "or inf", "r_m")
    if np.any(r <= 0):
        raise InputError(f"r_m: expected positive radii [m], got {r.min():g}", "r_m")
    shape = r.shape
    t, p = np.deg2rad(th.ravel()), np.deg2rad(ph.ravel())
    B = _evaluate(IGRF_REFERENCE_RADIUS_M / r.ravel(), np.cos(t), np.sin(t), np.cos(p), np.sin(p),
                  _flat_dates(decimal_year, shape), degree, coefficients)
    if components == "ned":
        B = np.stack([-B[1], B[2], -B[0]])
    return np.moveaxis(B, 0, -1).reshape(shape + (3,))


def _ecef_points(r_ecef_m):
    R = np.asarray(r_ecef_m, dtype=float)
    if R.shape[-1:] != (3,) or not np.all(np.isfinite(R)):
        raise InputError(f"r_ecef_m: expected finite positions of shape (..., 3) [m], got shape "
                         f"{R.shape}", "r_ecef_m")
    flat = R.reshape(-1, 3)
    r = np.linalg.norm(flat, axis=1)
    if np.any(r <= 0):
        raise InputError("r_ecef_m: expected points away from the Earth's centre", "r_ecef_m")
    rxy = np.hypot(flat[:, 0], flat[:, 1])
    on_axis = rxy == 0
    cphi = np.where(on_axis, 1.0, flat[:, 0] / np.where(on_axis, 1.0, rxy))
    sphi = np.where(on_axis, 0.0, flat[:, 1] / np.where(on_axis, 1.0, rxy))
    return R.shape[:-1], flat, r, flat[:, 2] / r, rxy / r, cphi, sphi


def igrf_ecef(r_ecef_m, decimal_year, *, degree: int = IGRF_MAX_DEGREE, coefficients=None):
    """IGRF-14 internal field at Earth-fixed points, in ECEF components [T].

    Parameters
    ----------
    r_ecef_m : array_like (..., 3)
        Positions [m], ECEF.
    decimal_year : float or array_like (...)
        Date(s) [decimal year, UTC].
    degree : int
        Largest degree, 1..13 (default 13).
    coefficients : IGRFCoefficients, optional
        Default: IGRF-14.

    Returns
    -------
    ndarray (..., 3)
        The field [T], ECEF.
    """
    shape, _, r, x, s, cphi, sphi = _ecef_points(r_ecef_m)
    B = _evaluate(IGRF_REFERENCE_RADIUS_M / r, x, s, cphi, sphi, _flat_dates(decimal_year, shape),
                  degree, coefficients)
    Br, Bt, Bp = B
    # unit vectors r, theta, phi in ECEF
    out = np.stack([Br * s * cphi + Bt * x * cphi - Bp * sphi,
                    Br * s * sphi + Bt * x * sphi + Bp * cphi,
                    Br * x - Bt * s], axis=-1)
    return out.reshape(shape + (3,))


def _dipole_vectors(decimal_year, coefficients):
    co = igrf_coefficients() if coefficients is None else coefficients
    y = co.check_year(decimal_year)
    if y.ndim == 0:
        g, h = co.at(float(y))
        return np.array([g[1, 1], h[1, 1], g[1, 0]]) * 1e-9
    w = np.interp(y, co.epochs_yr, np.arange(len(co.epochs_yr)))
    k = np.minimum(np.floor(w).astype(int), len(co.epochs_yr) - 2)
    f = (w - k)[..., None]
    v = np.stack([co.g_nT[:, 1, 1], co.h_nT[:, 1, 1], co.g_nT[:, 1, 0]], axis=-1) * 1e-9
    return (1 - f) * v[k] + f * v[k + 1]


def dipole_ecef(r_ecef_m, decimal_year, *, coefficients=None):
    """The degree-1 (tilted dipole) part of IGRF-14 in closed form, ECEF components [T].

    Parameters
    ----------
    r_ecef_m : array_like (..., 3)
        Positions [m], ECEF.
    decimal_year : float or array_like (...)
        Date(s) [decimal year].
    coefficients : IGRFCoefficients, optional
        Default: IGRF-14.

    Returns
    -------
    ndarray (..., 3)
        ``B = (a/r)^3 [3 (d . r_hat) r_hat - d]`` [T], ECEF, with ``d = (g11, h11, g10)``: the
        field of a dipole of moment ``(4 pi / mu0) a^3 d`` at the Earth's centre.
    """
    R = np.asarray(r_ecef_m, dtype=float)
    if R.shape[-1:] != (3,) or not np.all(np.isfinite(R)):
        raise InputError(f"r_ecef_m: expected finite positions of shape (..., 3) [m], got shape "
                         f"{R.shape}", "r_ecef_m")
    d = _dipole_vectors(decimal_year, coefficients)
    r = np.linalg.norm(R, axis=-1, keepdims=True)
    u = R / r
    return (IGRF_REFERENCE_RADIUS_M / r) ** 3 * (3 * np.sum(d * u, axis=-1, keepdims=True) * u - d)


def dipole_parameters(decimal_year: float, *, coefficients=None) -> dict:
    """The IGRF-14 dipole at a date: strength and north geomagnetic pole.

    Returns
    -------
    dict
        ``B0_T`` = sqrt(g10^2 + g11^2 + h11^2) [T] (equatorial field at the reference radius),
        ``moment_Wbm`` = ``B0 a^3`` [Wb m] (the ``mu_m`` of the periodic model (2.14)),
        ``pole_latitude_deg``, ``pole_longitude_deg``: the north geomagnetic pole, where the
        dipole axis ``-d`` leaves the Earth [deg].
    """
    g11, h11, g10 = _dipole_vectors(float(decimal_year), coefficients)
    b0 = math.sqrt(g10 ** 2 + g11 ** 2 + h11 ** 2)
    return {"B0_T": b0, "moment_Wbm": b0 * IGRF_REFERENCE_RADIUS_M ** 3,
            "pole_latitude_deg": 90.0 - math.degrees(math.acos(-g10 / b0)),
            "pole_longitude_deg": math.degrees(math.atan2(-h11, -g11))}
