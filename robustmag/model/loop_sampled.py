"""The sampled-data loop of :class:`~robustmag.model.loop.PeriodicLoop`: the controller's samples.

A zero-order hold of the dipole over each sample ``[t_k, t_k + h)`` (``h = T / N_s``): the
dipole gains of the samples (:meth:`SampledDataMixin.discrete_gains`), the exact one-sample maps
of a field with harmonics (the dipole: :meth:`SampledDataMixin.zoh_parts`, one 15x15 matrix
exponential per inertia), and the lifted one-orbit multipliers with their error estimate. Mixed
into :class:`~robustmag.model.loop.PeriodicLoop`; theory: ``docs/certificates.md``.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import InputError
from ..periodic import floquet
from ..periodic.lifted import affine_factor_product
from .allocation import weighted_projection

_MAX_ZOH_BYTES = 200e6          # memory of the exact sampled-data maps per chunk of inertias


def skew(v) -> np.ndarray:
    """Cross-product matrices ``[v]x`` (..., 3, 3) of vectors (..., 3)."""
    v = np.asarray(v, dtype=float)
    z = np.zeros(v.shape[:-1] + (3, 3))
    z[..., 0, 1], z[..., 0, 2] = -v[..., 2], v[..., 1]
    z[..., 1, 0], z[..., 1, 2] = v[..., 2], -v[..., 0]
    z[..., 2, 0], z[..., 2, 1] = -v[..., 1], v[..., 0]
    return z


def _dominant_condition(M) -> np.ndarray:
    """Eigenvalue condition number ``|y| |x| / |y^H x|`` of the largest eigenvalue of each M."""
    lam, V = np.linalg.eig(M)
    k = np.argmax(np.abs(lam), axis=-1)
    with np.errstate(all="ignore"):
        W = np.linalg.inv(V)                                   # rows: left eigenvectors, y^H x = 1
        idx = np.arange(M.shape[0])
        x = V[idx, :, k]
        y = W[idx, k, :]
        kappa = np.linalg.norm(x, axis=-1) * np.linalg.norm(y, axis=-1)
    return np.where(np.isfinite(kappa), kappa, np.inf)


def sample_count(period_s: float, sample_time_s: float) -> int:
    """``N_s = round(T / Ts)`` samples per orbit of period ``period_s`` [s] (at least 4)."""
    ts = sample_time_s
    if isinstance(ts, bool) or not isinstance(ts, (int, float, np.floating, np.integer)) \
            or not (math.isfinite(ts) and ts > 0):
        raise InputError(f"sample_time_s: expected a positive sample time [s], got {ts!r}",
                         "sample_time_s")
    n = int(round(period_s / ts))
    if n < 4:
        raise InputError(f"sample_time_s: {ts} s gives {n} samples per orbit; expected at least 4",
                         "sample_time_s")
    return n



class SampledDataMixin:
    """Sampled-data methods of :class:`~robustmag.model.loop.PeriodicLoop` (see the module notes)."""

    def sample_count(self, sample_time_s: float) -> int:
        """``N_s = round(T / Ts)`` samples per orbit (at least 4)."""
        return sample_count(self.period_s, sample_time_s)

    def discrete_gains(self, samples: int) -> np.ndarray:
        """Dipole gains ``K_d,k`` (N_s, 3, nx) of the sampled controller, ``m_k = -K_d,k x_k``.

        A torque gain gives ``K_d,k = [b_k]x Gamma(q, b_k) K(t_k) / |b_k|^2`` (the dipole that
        realises the projected torque at the sample); a dipole gain is used as it is.
        """
        tk = np.arange(samples) * self.period_s / samples
        K = self.gain(tk)
        if self.gain_input == "dipole":
            return K
        b = self.field(tk)
        return skew(b) @ weighted_projection(self.q, b) @ K / np.einsum("ni,ni->n", b, b)[:, None, None]

    def zoh_parts(self, sample_time_s: float, *, index=slice(None), expm=None):
        """The exact one-sample maps in factored form: ``F_k = Phi + P C_k``.

        Needs a field with ``harmonics(t)`` (``b(t_k + tau) = b_c + cos(w tau) u_k +
        sin(w tau) v_k``, exact for the dipole). Over one sample ``x_{k+1} = Phi x_k +
        Gamma_k m_k`` with ``Phi = e^{A h}`` and
        ``Gamma_k = -(P_0 [b_c]x + P_c [u_k]x + P_s [v_k]x)``, where
        ``P_0 = int_0^h e^{A(h - tau)} B dtau`` and ``P_c``, ``P_s`` are its cosine and sine
        moments, all read from one 15x15 matrix exponential per inertia (the state augmented with
        an oscillator at the rate w, Van Loan's construction). With ``m_k = -K_d,k x_k``:
        ``P = [P_0 P_c P_s]`` and ``C_k = [[b_c]x K_d,k; [u_k]x K_d,k; [v_k]x K_d,k]``.

        Parameters
        ----------
        expm : callable, optional
            Stacked matrix exponential; default the package's batched Taylor
            :func:`~robustmag.periodic.floquet.batched_expm` (the error estimate also uses
            :func:`scipy.linalg.expm`'s Pade).

        Returns
        -------
        Phi : ndarray (n, nx, nx)
        P : ndarray (n, nx, 9)
        C : ndarray (N_s, 9, nx)
        """
        if not hasattr(self.field, "harmonics"):
            raise InputError("field: the exact sampled-data maps need a field with harmonics(t); "
                             "use method='magnus6' for other fields", "field")
        expm = floquet.batched_expm if expm is None else expm
        ns = self.sample_count(sample_time_s)
        h = self.period_s / ns
        tk = np.arange(ns) * h
        w, b_c, u, v = self.field.harmonics(tk)
        A, B = self.A[index], self.B[index]
        nb, nx = A.shape[0], A.shape[1]
        Z = np.zeros((nb, nx + 9, nx + 9))
        Z[:, :nx, :nx] = A
        Z[:, :nx, nx:nx + 3] = B
        Z[:, :nx, nx + 3:nx + 6] = B
        Z[:, nx + 3:nx + 6, nx + 6:] = -w * np.eye(3)
        Z[:, nx + 6:, nx + 3:nx + 6] = w * np.eye(3)
        E = expm(Z * h)
        Phi, P0 = E[:, :nx, :nx], E[:, :nx, nx:nx + 3]
        Pc, Ps = E[:, :nx, nx + 3:nx + 6], -E[:, :nx, nx + 6:]
        key = ("zoh C", ns)
        if key not in self._cache:
            Kd = self.discrete_gains(ns)                                  # (N_s, 3, nx)
            self._cache[key] = np.ascontiguousarray(
                np.concatenate([skew(b_c) @ Kd, skew(u) @ Kd, skew(v) @ Kd], axis=1))  # (N_s, 9, nx)
        C = self._cache[key]
        P = np.concatenate([P0, Pc, Ps], axis=2)                                  # (n, nx, 9)
        return np.ascontiguousarray(Phi), P, C

    def zoh_factors(self, sample_time_s: float, *, index=slice(None), expm=None) -> np.ndarray:
        """Exact one-sample maps ``F_k = e^{A h} - Gamma_k K_d,k`` (n, N_s, nx, nx) of the sampled
        loop (see :meth:`zoh_parts`)."""
        Phi, P, C = self.zoh_parts(sample_time_s, index=index, expm=expm)
        F = P[:, None] @ C[None]                                                  # (n, N_s, nx, nx)
        F += Phi[:, None]
        return F

    def _sampled(self, sample_time_s, rtol, substeps, method, eig):
        n = self.sample_count(sample_time_s)
        if method == "exact":
            return self._sampled_exact(sample_time_s, eig)
        A, B = self.A, self.B

        def bm(t):
            t = np.asarray(t, dtype=float)
            S = skew(self.field(t))                                      # m x b = -[b]x m
            if t.ndim == 0:
                return -B @ S
            return -np.einsum("bij,mjk->bmik", B, S)

        def am(t):
            t = np.asarray(t, dtype=float)
            return A if t.ndim == 0 else np.repeat(A[:, None], t.size, axis=1)

        _, info = floquet.lifted_multipliers(am, bm, self.discrete_gains(n), self.period_s,
                                             substeps=substeps, method=method, eig=eig, rtol=rtol,
                                             vectorized=True, return_info=True)
        return self._squeezed(info)

    def _sampled_exact(self, sample_time_s, eig):
        """Multipliers from the exact ZOH maps.

        The spectral radius comes from the formed, renormalised lifted map (``eig="product"`` or
        ``"auto"``; its small multipliers may be lost, the largest is not), built by
        :func:`~robustmag.periodic.lifted.affine_factor_product` without storing the factors,
        or from the periodic Schur iteration on the stored factors (``eig="periodic_schur"``,
        chunked over inertias). Its error estimate adds two terms: the difference to an
        independent evaluation (the maps from :func:`scipy.linalg.expm`'s Pade instead of the
        package's Taylor exponential), and a rounding bound
        ``16 eps N_s kappa max(1, rho)`` with ``kappa`` the eigenvalue condition number of the
        largest multiplier of the lifted map (large for a strongly non-normal map).
        """
        import scipy.linalg
        ns = self.sample_count(sample_time_s)
        Phi_a, P_a, C = self.zoh_parts(sample_time_s)
        Phi_b, P_b, _ = self.zoh_parts(sample_time_s, expm=scipy.linalg.expm)
        n = self.n
        mu = np.full((n, self.nx), np.inf + 0j)
        err = np.full(n, np.inf)
        schur = np.zeros(n, dtype=bool)
        cond = np.full(n, np.inf)
        with np.errstate(all="ignore"):
            if eig == "periodic_schur":
                chunk = max(1, int(_MAX_ZOH_BYTES // (ns * self.nx ** 2 * 8 * 3)))
                for lo in range(0, n, chunk):
                    sl = slice(lo, min(n, lo + chunk))
                    F = P_a[sl, None] @ C[None]
                    F += Phi_a[sl, None]
                    ok = np.all(np.isfinite(F), axis=(1, 2, 3))
                    if ok.any():
                        sp = floquet._spectrum(F[ok], "periodic_schur")
                        idx = np.arange(lo, sl.stop)[ok]
                        mu[idx], schur[idx], cond[idx] = sp.mu, sp.schur, sp.cond
            else:
                prod, logscale = affine_factor_product(Phi_a, P_a, C)
                ok = np.all(np.isfinite(prod), axis=(1, 2)) & np.isfinite(logscale)
                lam = np.linalg.eigvals(np.where(ok[:, None, None], prod, 0.0))
                order = np.argsort(-np.abs(lam), axis=-1, kind="stable")
                lam = np.take_along_axis(lam, order, axis=-1)
                mu_ok = lam * np.exp(logscale)[:, None]
                mu[ok] = mu_ok[ok]
                sv = np.linalg.svd(np.where(ok[:, None, None], prod, 0.0), compute_uv=False)
                cond[ok] = (sv[:, 0] / sv[:, -1])[ok]
            prod_b, logscale_b = affine_factor_product(Phi_b, P_b, C)
            ok_b = np.all(np.isfinite(prod_b), axis=(1, 2)) & np.isfinite(logscale_b)
            lam_b = np.linalg.eigvals(np.where(ok_b[:, None, None], prod_b, 0.0))
            rb = np.exp(logscale_b + np.log(np.max(np.abs(lam_b), axis=-1)))
            kappa = _dominant_condition(np.where(ok_b[:, None, None], prod_b, np.eye(self.nx)))
            ra = np.max(np.abs(mu), axis=-1)
            good = np.isfinite(ra) & ok_b
            err[good] = (np.abs(ra - rb) + 16 * np.finfo(float).eps * ns * kappa
                         * np.maximum(1.0, ra))[good]
            mu = floquet._sort_spectrum(mu, np.log(np.abs(mu)), np.angle(mu))[0]
            spec = floquet._Spectrum(mu, np.log(np.abs(mu)), np.angle(mu), schur, cond)
        info = floquet._result(spec, err, (n,), 1, "exact", 0.0, True, ns)
        return self._squeezed(info)

