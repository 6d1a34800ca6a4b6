"""Closed-loop integration engines of the nonlinear simulation: a numba kernel and its numpy twin.

Controller (a real, sampled one): at every sample instant ``t_k = k Ts`` it measures the attitude
(true Euler angles and their rates, optionally with white Gaussian noise) and the field in body
axes, takes the gain ``K_p`` of the orbit phase ``p = floor(N t_k / T) mod N`` of the design
(``N`` phase gains, piecewise constant from the ascending node; ``N = 1`` for a constant gain)
and commands

* ``gain_input="torque"``: the ideal torque ``T_mi = -K_p x_meas``, its weighted projection
  ``T_mr = Gamma(q, b_meas) T_mi`` (the thesis (Introzzi 2010, see docs/references.md) eq. 3.36)
  and the dipole ``m = b_meas x T_mr / |b_meas|^2``;
* ``gain_input="dipole"``: the dipole ``m = -K_p x_meas`` directly;

A design with integral action also feeds back the integrals ``z`` of the chosen measured angles,
accumulated by the controller at its samples (``z_{k+1} = z_k + Ts angle_k``, ``z_0 = 0``; the
gain's columns 6 on act on ``z_k``). Then the controller
saturates the dipole at the magnetorquer limit (mission mode). The DIPOLE is held constant
over the sample interval (zero-order hold); the torque ``m x b_body(t)`` still varies within the
interval with the field and the attitude. Integration: fixed-step classical RK4, ``substeps``
steps per sample, the quaternion renormalised after every step; outputs on a uniform grid come
from the RK4 continuous extension (third order) inside the step that contains them.

Engines: the same scheme runs either as a numba kernel (one compiled loop per satellite, the
batch split over one thread per core, about 11 ms per GOCE run of 10 orbits at Ts = 1 s) or
vectorised in numpy over the batch (state rows of shape (n,), about 6 times slower for a
500-run batch, much slower for a single run); the two agree to rounding (tested). Both take the
parameter dict built by :func:`robustmag.simulation.nonlinear.simulate_nonlinear`.
"""

from __future__ import annotations

import math
import os
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from ..model.allocation import saturate
from .rigid_body import GIMBAL_COS2_FLOOR, NonlinearPlant, _dense_weights, _euler_state, _rk4_step

#: A dipole component within this relative distance of its limit counts as saturated.
SATURATION_REL_TOL = 1e-9

# --------------------------------------------------------------------------- measurement noise
# Counter-based generator (splitmix64 hash of (seed, satellite, sample, component) + Box-Muller):
# the same numbers in the numpy and the numba engine, independent of threads and batch chunking.

_U64 = np.uint64
_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)
_SH30, _SH27, _SH31, _SH11 = np.uint64(30), np.uint64(27), np.uint64(31), np.uint64(11)
_TWO53 = 2.0 ** -53


def _splitmix(z):
    """splitmix64 finaliser of uint64 ARRAYS (numpy wraps silently) or numba uint64 scalars."""
    z = z + _GOLDEN
    z = (z ^ (z >> _SH30)) * _MIX1
    z = (z ^ (z >> _SH27)) * _MIX2
    return z ^ (z >> _SH31)


def _noise_keys(seed: int, n: int) -> np.ndarray:
    """Per-satellite keys (uint64, shape (n,)) of the noise generator."""
    base = _splitmix(np.array([seed], dtype=np.uint64))
    return _splitmix(base ^ np.arange(n, dtype=np.uint64))


def _gauss_np(key, k: int):
    """Standard normal numbers for uint64 keys (array) and component k (vectorised)."""
    z1 = _splitmix(key ^ np.uint64(2 * k + 1))
    z2 = _splitmix(key ^ np.uint64(2 * k + 2))
    u1 = ((z1 >> _SH11).astype(float) + 0.5) * _TWO53
    u2 = (z2 >> _SH11).astype(float) * _TWO53
    return np.sqrt(-2.0 * np.log(u1)) * np.cos(2.0 * np.pi * u2)


# --------------------------------------------------------------------------- controller

def _controller(R, S, rate, K, q_w, m_max, sat_mode, noise_sd, keys, dipole_input=False,
                z=None, iz=()):
    """Sampled controller (numpy engine): measured state -> dipole (3, n) [A m^2].

    ``R`` are the attitude rows of :meth:`NonlinearPlant.attitude_rows` at the sample instant,
    ``K`` (3, 6 + n_z) the gain of the sample's orbit phase, ``sat_mode`` 0 (none), 1 (per axis)
    or 2 (norm); ``keys`` the per-sample noise keys or None; ``dipole_input``: ``m = -K x``
    directly instead of the ideal torque through the weighted projection; ``z`` (n_z, n) the
    controller's angle integrals, of the angles ``iz`` (indices 0-2). Returns the dipole and the
    measured angles (3, n) (what the integrators accumulate).
    """
    c3, c2, c1 = R[0:3], R[3:6], R[6:9]
    c = [[c1[0], c2[0], c3[0]], [c1[1], c2[1], c3[1]], [c1[2], c2[2], c3[2]]]
    x = np.array(_euler_state(c, S[4:7], rate))                   # (6, n)
    b = R[9:12]
    if keys is not None:
        b = b.copy()
        for k in range(3):
            x[k] += noise_sd[0] * _gauss_np(keys, k)
            x[3 + k] += noise_sd[1] * _gauss_np(keys, 3 + k)
            b[k] += noise_sd[2] * _gauss_np(keys, 6 + k)
    t_mi = -(K[:, :6] @ x)
    if len(iz):
        t_mi -= K[:, 6:] @ z
    if dipole_input:
        return _saturate(t_mi, m_max, sat_mode), x[:3]
    bq = b / q_w[:, None]
    s = (b[0] * t_mi[0] + b[1] * t_mi[1] + b[2] * t_mi[2]) / (b[0] * bq[0] + b[1] * bq[1] + b[2] * bq[2])
    t_mr = t_mi - bq * s                                          # Gamma(q, b) T_mi (thesis eq. 3.36)
    bb = b[0] * b[0] + b[1] * b[1] + b[2] * b[2]
    m = np.stack([b[1] * t_mr[2] - b[2] * t_mr[1], b[2] * t_mr[0] - b[0] * t_mr[2],
                  b[0] * t_mr[1] - b[1] * t_mr[0]]) / bb            # b x T_mr / |b|^2
    return _saturate(m, m_max, sat_mode), x[:3]


def _saturate(m, m_max, sat_mode):
    """Dipoles (3, n) saturated per axis (mode 1), by the norm (mode 2) or not at all (0)."""
    if sat_mode == 1:
        m = np.minimum(np.maximum(m, -m_max[:, None]), m_max[:, None])
    elif sat_mode == 2:
        m = saturate(m.T, m_max, "norm").T
    return m


def run_numpy(p):
    """Closed-loop integration, numpy engine (vectorised over the batch). See :func:`run_numba`."""
    plant = NonlinearPlant(p["J"], p["w0"], gravity_gradient=p["gg"] != 0.0,
                           drag_force_N=p["drag_N"], cp_offset_m=p["cp"])
    n = plant.n
    h, substeps, n_steps = p["h"], p["substeps"], p["n_steps"]
    bo = p["bo"].tolist()
    out_step, out_theta = p["out_step"], p["out_theta"]
    n_out = out_step.size
    m0 = p["m0"][:, None]
    m_max = p["m_max"]
    sat_level = m_max[:, None] * (1 - SATURATION_REL_TOL)
    noise_keys = _noise_keys(p["noise_seed"], n) if p["noise"] else None
    S = np.ascontiguousarray(p["S0"].T)
    out_S = np.empty((n_out, 7, n))
    out_m = np.empty((n_out, 3, n))
    peak, steady, n_sat = np.zeros((3, n)), np.zeros((3, n)), np.zeros(n)
    ks = [np.empty_like(S) for _ in range(4)]
    m = np.zeros((3, n))
    m_tot = m + m0
    iz = p["iz"]
    z = np.zeros((len(iz), n))
    ts = h * substeps
    j = 0
    for i in range(n_steps):
        if i % substeps == 0:
            R = plant.attitude_rows(S, bo[2 * i])
            keys = None if noise_keys is None else _splitmix(noise_keys ^ np.uint64(i // substeps))
            m, angles = _controller(R, S, p["w0"], p["K"][p["phase"][i // substeps]], p["q"],
                                    m_max, p["sat_mode"], p["noise_sd"], keys, p["dipole_input"],
                                    z, iz)
            for r, a in enumerate(iz):
                z[r] += ts * angles[a]
            m_tot = m + m0
            am = np.abs(m)
            np.maximum(peak, am, out=peak)
            if i >= p["window_step"]:
                np.maximum(steady, am, out=steady)
            n_sat += np.any(am >= sat_level, axis=0)
        S_new = _rk4_step(plant, S, h, bo[2 * i:2 * i + 3], m_tot, ks)
        while j < n_out and out_step[j] == i:
            th = out_theta[j]
            if th == 0.0:
                Y = S
            else:
                k1, k2, k3, k4 = ks
                b1, b23, b4 = _dense_weights(th)
                Y = S + h * (b1 * k1 + b23 * (k2 + k3) + b4 * k4)
                Y[:4] /= np.sqrt(np.sum(Y[:4] ** 2, axis=0))
            out_S[j] = Y
            out_m[j] = m
            j += 1
        S = S_new
    return (np.moveaxis(out_S, 2, 0), np.moveaxis(out_m, 2, 0), peak.T.copy(), steady.T.copy(),
            n_sat)


# --------------------------------------------------------------------------- numba engine

try:  # numba is the fast engine; without it the numpy engine runs (engine="auto")
    import numba
except ImportError:  # pragma: no cover - exercised only where numba is missing
    numba = None


def _jit(**kw):
    """``numba.njit`` with the on-disk cache when a cache location is writable, else without."""
    def deco(func):
        try:
            return numba.njit(cache=True, error_model="numpy", **kw)(func)
        except RuntimeError:          # no writable cache locator (read-only install, no HOME)
            return numba.njit(error_model="numpy", **kw)(func)
    return deco


if numba is not None:
    _nb_splitmix = _jit()(_splitmix)

    @_jit()
    def _nb_gauss(key, k):
        z1 = _nb_splitmix(key ^ np.uint64(2 * k + 1))
        z2 = _nb_splitmix(key ^ np.uint64(2 * k + 2))
        u1 = (float(z1 >> _SH11) + 0.5) * _TWO53
        u2 = float(z2 >> _SH11) * _TWO53
        return math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)

    @_jit()
    def _nb_dcm(q0, q1, q2, q3):
        a, b, c, d = q0 * q0, q1 * q1, q2 * q2, q3 * q3
        return (a + b - c - d, 2 * (q1 * q2 + q0 * q3), 2 * (q1 * q3 - q0 * q2),
                2 * (q1 * q2 - q0 * q3), a - b + c - d, 2 * (q2 * q3 + q0 * q1),
                2 * (q1 * q3 + q0 * q2), 2 * (q2 * q3 - q0 * q1), a - b - c + d)

    @_jit()
    def _nb_rhs(q0, q1, q2, q3, w1, w2, w3, bx, by, bz, m1, m2, m3, J, Ji, w0, gg, ar):
        c11, c12, c13, c21, c22, c23, c31, c32, c33 = _nb_dcm(q0, q1, q2, q3)
        j11, j22, j33, j12, j13, j23 = J
        # gyroscopic torque -(omega x J omega)
        h1 = j11 * w1 + j12 * w2 + j13 * w3
        h2 = j12 * w1 + j22 * w2 + j23 * w3
        h3 = j13 * w1 + j23 * w2 + j33 * w3
        t1 = w3 * h2 - w2 * h3
        t2 = w1 * h3 - w3 * h1
        t3 = w2 * h1 - w1 * h2
        # gravity gradient 3 w0^2 c3 x J c3 (R_s = -c3)
        g1 = j11 * c13 + j12 * c23 + j13 * c33
        g2 = j12 * c13 + j22 * c23 + j23 * c33
        g3 = j13 * c13 + j23 * c23 + j33 * c33
        t1 += gg * (c23 * g3 - c33 * g2)
        t2 += gg * (c33 * g1 - c13 * g3)
        t3 += gg * (c13 * g2 - c23 * g1)
        # magnetic torque m x (C b_orbit)
        b1 = c11 * bx + c12 * by + c13 * bz
        b2 = c21 * bx + c22 * by + c23 * bz
        b3 = c31 * bx + c32 * by + c33 * bz
        t1 += m2 * b3 - m3 * b2
        t2 += m3 * b1 - m1 * b3
        t3 += m1 * b2 - m2 * b1
        # aerodynamic torque F (c1 x r_cp), ar = F r_cp
        t1 += c21 * ar[2] - c31 * ar[1]
        t2 += c31 * ar[0] - c11 * ar[2]
        t3 += c11 * ar[1] - c21 * ar[0]
        i11, i22, i33, i12, i13, i23 = Ji
        dw1 = i11 * t1 + i12 * t2 + i13 * t3
        dw2 = i12 * t1 + i22 * t2 + i23 * t3
        dw3 = i13 * t1 + i23 * t2 + i33 * t3
        u1 = w1 + w0 * c12
        u2 = w2 + w0 * c22
        u3 = w3 + w0 * c32
        return (-0.5 * (q1 * u1 + q2 * u2 + q3 * u3), 0.5 * (q0 * u1 + q2 * u3 - q3 * u2),
                0.5 * (q0 * u2 + q3 * u1 - q1 * u3), 0.5 * (q0 * u3 + q1 * u2 - q2 * u1),
                dw1, dw2, dw3)

    @_jit()
    def _nb_control(q0, q1, q2, q3, w1, w2, w3, bx, by, bz, K, ph, dipole_input, qw, mmax,
                    sat_mode, w0, noise_sd, noisy, key, z, iz):
        c11, c12, c13, c21, c22, c23, c31, c32, c33 = _nb_dcm(q0, q1, q2, q3)
        x1 = math.atan2(c23, c33)
        x2 = -math.asin(min(max(c13, -1.0), 1.0))
        x3 = math.atan2(c12, c11)
        u1 = w1 + w0 * c12
        u2 = w2 + w0 * c22
        u3 = w3 + w0 * c32
        ct2 = max(c23 * c23 + c33 * c33, GIMBAL_COS2_FLOOR)
        x6 = (c23 * u2 + c33 * u3) / ct2
        x5 = (c33 * u2 - c23 * u3) / math.sqrt(ct2)
        x4 = u1 - c13 * x6
        b1 = c11 * bx + c12 * by + c13 * bz
        b2 = c21 * bx + c22 * by + c23 * bz
        b3 = c31 * bx + c32 * by + c33 * bz
        if noisy:
            x1 += noise_sd[0] * _nb_gauss(key, 0)
            x2 += noise_sd[0] * _nb_gauss(key, 1)
            x3 += noise_sd[0] * _nb_gauss(key, 2)
            x4 += noise_sd[1] * _nb_gauss(key, 3)
            x5 += noise_sd[1] * _nb_gauss(key, 4)
            x6 += noise_sd[1] * _nb_gauss(key, 5)
            b1 += noise_sd[2] * _nb_gauss(key, 6)
            b2 += noise_sd[2] * _nb_gauss(key, 7)
            b3 += noise_sd[2] * _nb_gauss(key, 8)
        # gain of the sample's orbit phase ph: -K_ph x (ideal torque, or the dipole itself)
        t1 = -(K[ph, 0, 0] * x1 + K[ph, 0, 1] * x2 + K[ph, 0, 2] * x3 + K[ph, 0, 3] * x4
               + K[ph, 0, 4] * x5 + K[ph, 0, 5] * x6)
        t2 = -(K[ph, 1, 0] * x1 + K[ph, 1, 1] * x2 + K[ph, 1, 2] * x3 + K[ph, 1, 3] * x4
               + K[ph, 1, 4] * x5 + K[ph, 1, 5] * x6)
        t3 = -(K[ph, 2, 0] * x1 + K[ph, 2, 1] * x2 + K[ph, 2, 2] * x3 + K[ph, 2, 3] * x4
               + K[ph, 2, 4] * x5 + K[ph, 2, 5] * x6)
        for r in range(iz.shape[0]):             # the angle integrals of integral action
            t1 -= K[ph, 0, 6 + r] * z[r]
            t2 -= K[ph, 1, 6 + r] * z[r]
            t3 -= K[ph, 2, 6 + r] * z[r]
        if dipole_input:
            m1, m2, m3 = t1, t2, t3
        else:
            bq1, bq2, bq3 = b1 / qw[0], b2 / qw[1], b3 / qw[2]
            s = (b1 * t1 + b2 * t2 + b3 * t3) / (b1 * bq1 + b2 * bq2 + b3 * bq3)
            t1 -= bq1 * s                           # Gamma(q, b) T_mi (thesis eq. 3.36)
            t2 -= bq2 * s
            t3 -= bq3 * s
            bb = b1 * b1 + b2 * b2 + b3 * b3
            m1 = (b2 * t3 - b3 * t2) / bb           # b x T_mr / |b|^2
            m2 = (b3 * t1 - b1 * t3) / bb
            m3 = (b1 * t2 - b2 * t1) / bb
        if sat_mode == 1:
            m1 = min(max(m1, -mmax[0]), mmax[0])
            m2 = min(max(m2, -mmax[1]), mmax[1])
            m3 = min(max(m3, -mmax[2]), mmax[2])
        elif sat_mode == 2:
            e = max(abs(m1) / mmax[0], abs(m2) / mmax[1], abs(m3) / mmax[2])
            if e > 1.0:
                m1, m2, m3 = m1 / e, m2 / e, m3 / e
        return m1, m2, m3, x1, x2, x3

    @_jit(nogil=True)
    def _nb_kernel(J6, Ji6, S0, bo, K, phase, dipole_input, qw, mmax, sat_mode, m0, w0, gg, ar, h,
                   substeps, n_steps, out_step, out_theta, window_step, noise_sd, noisy, keys,
                   out_S, out_m, peak, steady, nsat, iz):
        n = J6.shape[0]
        ts = h * substeps
        z = np.zeros(iz.shape[0])
        n_out = out_step.shape[0]
        sat_rel = 1.0 - SATURATION_REL_TOL
        for s in range(n):
            J = (J6[s, 0], J6[s, 1], J6[s, 2], J6[s, 3], J6[s, 4], J6[s, 5])
            Ji = (Ji6[s, 0], Ji6[s, 1], Ji6[s, 2], Ji6[s, 3], Ji6[s, 4], Ji6[s, 5])
            q0, q1, q2, q3 = S0[s, 0], S0[s, 1], S0[s, 2], S0[s, 3]
            w1, w2, w3 = S0[s, 4], S0[s, 5], S0[s, 6]
            m1 = m2 = m3 = 0.0
            z[:] = 0.0
            j = 0
            for i in range(n_steps):
                if i % substeps == 0:
                    key = _nb_splitmix(keys[s] ^ np.uint64(i // substeps))
                    m1, m2, m3, x1, x2, x3 = _nb_control(
                        q0, q1, q2, q3, w1, w2, w3, bo[2 * i, 0], bo[2 * i, 1], bo[2 * i, 2], K,
                        phase[i // substeps], dipole_input, qw, mmax, sat_mode, w0, noise_sd,
                        noisy, key, z, iz)
                    for r in range(iz.shape[0]):
                        a = iz[r]
                        z[r] += ts * (x1 if a == 0 else (x2 if a == 1 else x3))
                    a1, a2, a3 = abs(m1), abs(m2), abs(m3)
                    peak[s, 0] = max(peak[s, 0], a1)
                    peak[s, 1] = max(peak[s, 1], a2)
                    peak[s, 2] = max(peak[s, 2], a3)
                    if i >= window_step:
                        steady[s, 0] = max(steady[s, 0], a1)
                        steady[s, 1] = max(steady[s, 1], a2)
                        steady[s, 2] = max(steady[s, 2], a3)
                    if a1 >= mmax[0] * sat_rel or a2 >= mmax[1] * sat_rel or a3 >= mmax[2] * sat_rel:
                        nsat[s] += 1.0
                t1, t2, t3 = m1 + m0[0], m2 + m0[1], m3 + m0[2]
                bxa, bya, bza = bo[2 * i, 0], bo[2 * i, 1], bo[2 * i, 2]
                bxb, byb, bzb = bo[2 * i + 1, 0], bo[2 * i + 1, 1], bo[2 * i + 1, 2]
                bxc, byc, bzc = bo[2 * i + 2, 0], bo[2 * i + 2, 1], bo[2 * i + 2, 2]
                k1 = _nb_rhs(q0, q1, q2, q3, w1, w2, w3, bxa, bya, bza, t1, t2, t3, J, Ji, w0, gg, ar)
                a = 0.5 * h
                k2 = _nb_rhs(q0 + a * k1[0], q1 + a * k1[1], q2 + a * k1[2], q3 + a * k1[3],
                             w1 + a * k1[4], w2 + a * k1[5], w3 + a * k1[6],
                             bxb, byb, bzb, t1, t2, t3, J, Ji, w0, gg, ar)
                k3 = _nb_rhs(q0 + a * k2[0], q1 + a * k2[1], q2 + a * k2[2], q3 + a * k2[3],
                             w1 + a * k2[4], w2 + a * k2[5], w3 + a * k2[6],
                             bxb, byb, bzb, t1, t2, t3, J, Ji, w0, gg, ar)
                k4 = _nb_rhs(q0 + h * k3[0], q1 + h * k3[1], q2 + h * k3[2], q3 + h * k3[3],
                             w1 + h * k3[4], w2 + h * k3[5], w3 + h * k3[6],
                             bxc, byc, bzc, t1, t2, t3, J, Ji, w0, gg, ar)
                while j < n_out and out_step[j] == i:
                    th = out_theta[j]
                    th2 = th * th
                    th3 = th2 * th
                    c1 = th - 1.5 * th2 + 2.0 * th3 / 3.0
                    c23 = th2 - 2.0 * th3 / 3.0
                    c4 = -0.5 * th2 + 2.0 * th3 / 3.0
                    y0 = q0 + h * (c1 * k1[0] + c23 * (k2[0] + k3[0]) + c4 * k4[0])
                    y1 = q1 + h * (c1 * k1[1] + c23 * (k2[1] + k3[1]) + c4 * k4[1])
                    y2 = q2 + h * (c1 * k1[2] + c23 * (k2[2] + k3[2]) + c4 * k4[2])
                    y3 = q3 + h * (c1 * k1[3] + c23 * (k2[3] + k3[3]) + c4 * k4[3])
                    nq = math.sqrt(y0 * y0 + y1 * y1 + y2 * y2 + y3 * y3)
                    out_S[s, j, 0] = y0 / nq
                    out_S[s, j, 1] = y1 / nq
                    out_S[s, j, 2] = y2 / nq
                    out_S[s, j, 3] = y3 / nq
                    out_S[s, j, 4] = w1 + h * (c1 * k1[4] + c23 * (k2[4] + k3[4]) + c4 * k4[4])
                    out_S[s, j, 5] = w2 + h * (c1 * k1[5] + c23 * (k2[5] + k3[5]) + c4 * k4[5])
                    out_S[s, j, 6] = w3 + h * (c1 * k1[6] + c23 * (k2[6] + k3[6]) + c4 * k4[6])
                    out_m[s, j, 0] = m1
                    out_m[s, j, 1] = m2
                    out_m[s, j, 2] = m3
                    j += 1
                e = h / 6.0
                q0 += e * (k1[0] + 2.0 * (k2[0] + k3[0]) + k4[0])
                q1 += e * (k1[1] + 2.0 * (k2[1] + k3[1]) + k4[1])
                q2 += e * (k1[2] + 2.0 * (k2[2] + k3[2]) + k4[2])
                q3 += e * (k1[3] + 2.0 * (k2[3] + k3[3]) + k4[3])
                w1 += e * (k1[4] + 2.0 * (k2[4] + k3[4]) + k4[4])
                w2 += e * (k1[5] + 2.0 * (k2[5] + k3[5]) + k4[5])
                w3 += e * (k1[6] + 2.0 * (k2[6] + k3[6]) + k4[6])
                nq = math.sqrt(q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3)
                q0, q1, q2, q3 = q0 / nq, q1 / nq, q2 / nq, q3 / nq


def run_numba(p):
    """Closed-loop integration, numba engine (compiled, parallel over the batch).

    Returns ``(states (n, n_out, 7), dipoles (n, n_out, 3), peak (n, 3), steady (n, 3),
    saturated sample counts (n,))``; the same contract as :func:`run_numpy`. The batch is split
    over one thread per core (the kernel runs without the GIL).
    """
    J = p["J"] if p["J"].ndim == 3 else p["J"][None]
    idx = ([0, 1, 2, 0, 0, 1], [0, 1, 2, 1, 2, 2])
    J6 = np.ascontiguousarray(J[:, idx[0], idx[1]])
    Ji6 = np.ascontiguousarray(np.linalg.inv(J)[:, idx[0], idx[1]])
    n = J.shape[0]
    n_out = p["out_step"].size
    out_S = np.empty((n, n_out, 7))
    out_m = np.empty((n, n_out, 3))
    peak, steady, nsat = np.zeros((n, 3)), np.zeros((n, 3)), np.zeros(n)
    ar = p["drag_N"] * np.asarray(p["cp"], dtype=float)
    keys = _noise_keys(p["noise_seed"], n)
    # fresh, writable, C-contiguous arrays: numba compiles one specialisation per array type
    # (read-only mission/design arrays would trigger a second compilation)
    S0, bo, K, qw, m_max, m0, noise_sd = (
        np.array(p[k], dtype=float, order="C") for k in ("S0", "bo", "K", "q", "m_max", "m0", "noise_sd"))
    phase = np.array(p["phase"], dtype=np.int64, order="C")
    iz = np.array(p["iz"], dtype=np.int64, order="C").reshape(-1)

    def run(sl):
        _nb_kernel(J6[sl], Ji6[sl], S0[sl], bo, K, phase, bool(p["dipole_input"]), qw, m_max,
                   p["sat_mode"], m0, p["w0"],
                   p["gg"], ar, p["h"], p["substeps"], p["n_steps"], p["out_step"], p["out_theta"],
                   p["window_step"], noise_sd, bool(p["noise"]), keys[sl], out_S[sl], out_m[sl],
                   peak[sl], steady[sl], nsat[sl], iz)

    # the kernel releases the GIL: one thread per core on disjoint slices of the batch
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    n_threads = max(1, min(cores or 1, n))
    edges = np.linspace(0, n, n_threads + 1).astype(int)
    slices = [slice(a, b) for a, b in zip(edges[:-1], edges[1:])]
    if n_threads == 1:
        run(slices[0])
    else:
        with ThreadPoolExecutor(n_threads) as pool:
            list(pool.map(run, slices))
    return out_S, out_m, peak, steady, nsat
