"""Nonlinear simulation: rigid body with quaternion attitude and the sampled magnetic controller.

Plant (vectorised over a batch of inertias, seed ch. 2.3-2.6):

* attitude: unit quaternion ``quat = [q0, q1, q2, q3]`` (scalar first, Hamilton product) of the
  BODY frame relative to the orbit frame LORF, with direction cosine matrix (body <- LORF)
  ``C = (q0^2 - |v|^2) I + 2 v v^T - 2 q0 [v x]``; it equals
  :func:`~robustmag.model.dynamics.dcm_orbit_to_body` of the 3-2-1 Euler angles (roll, pitch,
  yaw) reported in the results;
* angular velocity ``omega`` of the body relative to INERTIAL space, body axes [rad/s];
* kinematics ``dquat/dt = 1/2 quat (x) [0, omega_BO]`` with ``omega_BO = omega - C omega_OI`` and
  ``omega_OI = [0, -w0, 0]`` (LORF axes: the orbit frame turns about its -y axis at the orbit rate);
* Euler's equations ``J domega/dt + omega x J omega = T_gg + m_total x b_body + T_aero``;
* gravity gradient ``T_gg = 3 w0^2 R_s x (J R_s)`` with ``R_s = -C e_z`` (seed 2.11);
* field ``b_body = C b_orbit(t)`` with the tilted dipole in orbit axes (seed 2.14) rotated by the
  ACTUAL attitude; magnetic torque of the commanded plus the residual dipole ``(m + m0) x b_body``;
* aerodynamic torque (seed 2.4.2) ``T_aero = r_cp x F`` with ``F = -1/2 rho Cd S v^2 (C e_x)``:
  the drag acts against the velocity, which is along the LORF x axis on a circular orbit (v is
  the circular orbit velocity; the co-rotation of the atmosphere is neglected).

Controller (a real, sampled one): at every sample instant ``t_k = k Ts`` it measures the attitude
(true Euler angles and their rates, optionally with white Gaussian noise) and the field in body
axes, computes the ideal torque ``T_mi = -K x_meas``, its weighted projection
``T_mr = Gamma(q, b_meas) T_mi`` (seed 3.36), the dipole ``m = b_meas x T_mr / |b_meas|^2`` and
saturates it at the magnetorquer limit (mission mode). The DIPOLE is held constant over the
sample interval (zero-order hold); the torque ``m x b_body(t)`` still varies within the interval
with the field and the attitude. Integration: fixed-step classical RK4, ``substeps`` steps per
sample, the quaternion renormalised after every step; outputs on a uniform grid of
``output_per_orbit`` points per orbit come from the RK4 continuous extension (third order) inside
the step that contains them.

Engines: the same scheme runs either as a numba kernel (one compiled loop per satellite, the
batch split over one thread per core, about 11 ms per GOCE run of 10 orbits at Ts = 1 s) or
vectorised in numpy over the batch (state rows of shape (n,), about 6 times slower for a
500-run batch, much slower for a single run); numba is used when installed, and the two agree to
rounding (tested).
"""

from __future__ import annotations

import dataclasses
import math
import os
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from ..errors import InputError
from ..mission import check_inertia, load_mission
from ..model.allocation import saturate
from ..model.field import field_orbit
from .result import SimulationResult

#: Floor on cos(pitch)^2 in the Euler-rate formulas (pitch at +-90 deg is the 3-2-1 singularity):
#: keeps the measured rates finite (the saturated dipole then keeps the plant finite too).
GIMBAL_COS2_FLOOR = 1e-12
#: A dipole component within this relative distance of its limit counts as saturated.
SATURATION_REL_TOL = 1e-9
#: Metrics window (last orbits) -- the same as :meth:`SimulationResult.from_histories`.
WINDOW_ORBITS = 2.0

# C (body <- LORF) as a linear map of the quaternion products
# [q0q0, q1q1, q2q2, q3q3, q0q1, q0q2, q0q3, q1q2, q1q3, q2q3], row-major C11, C12, ..., C33.
_C_OF_PRODUCTS = np.array([
    [1, 1, -1, -1, 0, 0, 0, 0, 0, 0],     # C11
    [0, 0, 0, 0, 0, 0, 2, 2, 0, 0],       # C12 = 2 (q1q2 + q0q3)
    [0, 0, 0, 0, 0, -2, 0, 0, 2, 0],      # C13 = 2 (q1q3 - q0q2)
    [0, 0, 0, 0, 0, 0, -2, 2, 0, 0],      # C21 = 2 (q1q2 - q0q3)
    [1, -1, 1, -1, 0, 0, 0, 0, 0, 0],     # C22
    [0, 0, 0, 0, 2, 0, 0, 0, 0, 2],       # C23 = 2 (q2q3 + q0q1)
    [0, 0, 0, 0, 0, 2, 0, 0, 2, 0],       # C31 = 2 (q1q3 + q0q2)
    [0, 0, 0, 0, -2, 0, 0, 0, 0, 2],      # C32 = 2 (q2q3 - q0q1)
    [1, -1, -1, 1, 0, 0, 0, 0, 0, 0],     # C33
], dtype=float)
_PAIRS = ((0, 0), (1, 1), (2, 2), (3, 3), (0, 1), (0, 2), (0, 3), (1, 2), (1, 3), (2, 3))
# Rows of the plant's attitude map: column 3 of C (R_s = -col3), column 2 (omega_OI = -w0 col2),
# column 1 (velocity direction); the last 3 rows (b_body = C b_orbit) are filled per time.
_COLS = _C_OF_PRODUCTS.reshape(3, 3, 10)            # [i, j] -> C_ij
_W_FIXED = np.concatenate([_COLS[:, 2], _COLS[:, 1], _COLS[:, 0]])   # (9, 10)
_W_FIELD = np.ascontiguousarray(np.moveaxis(_COLS, 1, 0)).reshape(3, 30)  # b_o @ -> (3*10,)

SIM_OUTPUT_DEFAULT = 400


# --------------------------------------------------------------------------- attitude helpers

def quaternion_from_euler(phi, theta, psi) -> np.ndarray:
    """Quaternion (scalar first, body relative to LORF) of the 3-2-1 Euler angles.

    Parameters
    ----------
    phi, theta, psi : float or array_like
        Roll (about x), pitch (about y), yaw (about z) of the 3-2-1 sequence from LORF to body
        [rad].

    Returns
    -------
    ndarray (..., 4)
        ``[q0, q1, q2, q3]`` with ``q0 >= 0`` for angles within +-pi; its DCM equals
        :func:`~robustmag.model.dynamics.dcm_orbit_to_body`.
    """
    cf, sf = np.cos(np.asarray(phi) / 2), np.sin(np.asarray(phi) / 2)
    ct, st = np.cos(np.asarray(theta) / 2), np.sin(np.asarray(theta) / 2)
    cp, sp = np.cos(np.asarray(psi) / 2), np.sin(np.asarray(psi) / 2)
    return np.stack([cf * ct * cp + sf * st * sp,
                     sf * ct * cp - cf * st * sp,
                     cf * st * cp + sf * ct * sp,
                     cf * ct * sp - sf * st * cp], axis=-1)


def dcm_from_quaternion(quat) -> np.ndarray:
    """DCM C (body <- LORF) of quaternions of shape (..., 4) (need not be normalised exactly).

    Returns
    -------
    ndarray (..., 3, 3)
    """
    quat = np.asarray(quat, dtype=float)
    prod = np.stack([quat[..., a] * quat[..., b] for a, b in _PAIRS], axis=-1)
    return (prod @ _C_OF_PRODUCTS.T).reshape(quat.shape[:-1] + (3, 3))


def _euler_state(c, omega, rate_rad_s):
    """Euler angles and rates from DCM entries and body rates (rows: leading axis 3 / 3x3).

    ``c`` is indexable as ``c[i][j]`` (C_ij arrays) and ``omega`` as ``omega[i]``. Returns the six
    rows ``[phi, theta, psi, dphi, dtheta, dpsi]`` (list of arrays).
    """
    c11, c12, c13 = c[0][0], c[0][1], c[0][2]
    c23, c33 = c[1][2], c[2][2]
    theta = -np.arcsin(np.minimum(np.maximum(c13, -1.0), 1.0))
    phi = np.arctan2(c23, c33)
    psi = np.arctan2(c12, c11)
    # omega_BO = omega - C omega_OI = omega + w0 C[:, 1]
    u1 = omega[0] + rate_rad_s * c[0][1]
    u2 = omega[1] + rate_rad_s * c[1][1]
    u3 = omega[2] + rate_rad_s * c[2][1]
    ct2 = np.maximum(c23 * c23 + c33 * c33, GIMBAL_COS2_FLOOR)     # cos(theta)^2
    # inverse of omega_BO = M [dphi, dtheta, dpsi] (seed 2.6) with sin/cos phi = C23, C33 / cos theta
    dpsi = (c23 * u2 + c33 * u3) / ct2
    dtheta = (c33 * u2 - c23 * u3) / np.sqrt(ct2)
    dphi = u1 - c13 * dpsi
    return [phi, theta, psi, dphi, dtheta, dpsi]


def euler_state_from_quaternion(quat, omega, rate_rad_s: float) -> np.ndarray:
    """State ``x = [phi, theta, psi, dphi, dtheta, dpsi]`` from quaternion and inertial body rates.

    Parameters
    ----------
    quat : array_like (..., 4)
        Attitude quaternion of body relative to LORF (scalar first).
    omega : array_like (..., 3)
        Angular velocity of the body relative to inertial space, body axes [rad/s].
    rate_rad_s : float
        Orbit rate w0 [rad/s].

    Returns
    -------
    ndarray (..., 6)
        3-2-1 Euler angles relative to LORF [rad] (roll and yaw in (-pi, pi], pitch in
        [-pi/2, pi/2]) and their time derivatives [rad/s].
    """
    C = dcm_from_quaternion(quat)
    omega = np.asarray(omega, dtype=float)
    c = [[C[..., i, j] for j in range(3)] for i in range(3)]
    return np.stack(_euler_state(c, [omega[..., i] for i in range(3)], rate_rad_s), axis=-1)


def state_from_euler(x, rate_rad_s: float):
    """Quaternion and inertial body rates of an Euler-angle state (inverse of the function above).

    Parameters
    ----------
    x : array_like (..., 6)
        Roll, pitch, yaw [rad] relative to LORF and their derivatives [rad/s].
    rate_rad_s : float
        Orbit rate w0 [rad/s].

    Returns
    -------
    quat : ndarray (..., 4)
    omega : ndarray (..., 3)
        ``omega = M(phi, theta) [dphi, dtheta, dpsi] + C [0, -w0, 0]`` (seed 2.6-2.8), body axes.
    """
    x = np.asarray(x, dtype=float)
    phi, theta, psi = x[..., 0], x[..., 1], x[..., 2]
    dphi, dtheta, dpsi = x[..., 3], x[..., 4], x[..., 5]
    quat = quaternion_from_euler(phi, theta, psi)
    C = dcm_from_quaternion(quat)
    cf, sf, ct, st = np.cos(phi), np.sin(phi), np.cos(theta), np.sin(theta)
    w_bo = np.stack([dphi - st * dpsi, cf * dtheta + sf * ct * dpsi, -sf * dtheta + cf * ct * dpsi],
                    axis=-1)
    return quat, w_bo - rate_rad_s * C[..., :, 1]


# --------------------------------------------------------------------------- plant

class NonlinearPlant:
    """Rigid-body attitude plant on a circular orbit, vectorised over a batch of inertias.

    The state is an array ``S`` of shape (7, n): rows 0-3 the quaternion (body relative to LORF,
    scalar first), rows 4-6 the inertial angular velocity in body axes [rad/s]; the batch is on
    the LAST axis (rows are contiguous, so every operation is a handful of fast array ops).

    Parameters
    ----------
    J : array_like (3, 3) or (n, 3, 3)
        Inertia(s) about the centre of mass, body axes [kg m^2] (validated by the caller).
    rate_rad_s : float
        Orbit rate w0 [rad/s].
    gravity_gradient : bool
        Include ``T_gg = 3 w0^2 R_s x J R_s``. Switch off (with no dipole and no external torque)
        for the torque-free rigid body.
    drag_force_N : float
        Drag force magnitude ``1/2 rho Cd S v^2`` [N]; 0 switches the aerodynamic torque off.
    cp_offset_m : array_like (3,)
        Centre of pressure minus centre of mass, body axes [m].
    """

    def __init__(self, J, rate_rad_s: float, *, gravity_gradient: bool = True,
                 drag_force_N: float = 0.0, cp_offset_m=(0.0, 0.0, 0.0)):
        J = np.asarray(J, dtype=float)
        Jb = J if J.ndim == 3 else J[None]
        self.n = Jb.shape[0]
        self.J = np.ascontiguousarray(np.moveaxis(Jb, 0, -1))               # (3, 3, n)
        self.Jinv = np.ascontiguousarray(np.moveaxis(np.linalg.inv(Jb), 0, -1))
        self.rate = float(rate_rad_s)
        self.gg = 3.0 * self.rate ** 2 if gravity_gradient else 0.0
        r = np.asarray(cp_offset_m, dtype=float)
        # T_aero = r x (-F c1) = F (c1 x r): precomputed as a linear map of c1
        self.aero = float(drag_force_N) != 0.0 and bool(np.any(r != 0))
        self._aero_r = (float(drag_force_N) * r).tolist()
        n = self.n
        self._prod = np.empty((10, n))
        self._W = np.empty((12, 10))
        self._W[:9] = _W_FIXED
        self._tmp3 = np.empty((3, n))
        self._tq = np.empty((3, n))

    def attitude_rows(self, S, b_orbit):
        """Rows ``[C e3 (3), C e2 (3), C e1 (3), C b_orbit (3)]`` of shape (12, n) for state S."""
        p = self._prod
        q = S[:4]
        for k, (a, b) in enumerate(_PAIRS):
            np.multiply(q[a], q[b], out=p[k])
        self._W[9:] = (np.asarray(b_orbit, dtype=float) @ _W_FIELD).reshape(3, 10)
        return self._W @ p

    def rhs(self, S, b_orbit, dipole_Am2=None, torque_Nm=None, out=None):
        """Time derivative of the state.

        Parameters
        ----------
        S : ndarray (7, n)
            State (quaternion, inertial body rates [rad/s]).
        b_orbit : sequence of 3 floats
            Field in orbit axes at this time [T].
        dipole_Am2 : ndarray (3, n) or None
            Total magnetic dipole (commanded plus residual) in body axes [A m^2].
        torque_Nm : ndarray (3, n) or None
            Any further external torque in body axes [N m] (used by tests).
        out : ndarray (7, n), optional
            Output buffer.

        Returns
        -------
        ndarray (7, n)
        """
        if out is None:
            out = np.empty_like(S)
        R = self.attitude_rows(S, b_orbit)
        c3, c2 = R[0:3], R[3:6]
        w = S[4:7]
        w1, w2, w3 = w
        tq = self._tq
        # gyroscopic: -(omega x J omega)
        h = np.einsum("ijn,jn->in", self.J, w)
        tq[0] = w3 * h[1] - w2 * h[2]
        tq[1] = w1 * h[2] - w3 * h[0]
        tq[2] = w2 * h[0] - w1 * h[1]
        if self.gg:
            jc = np.einsum("ijn,jn->in", self.J, c3)
            g = self.gg
            tq[0] += g * (c3[1] * jc[2] - c3[2] * jc[1])
            tq[1] += g * (c3[2] * jc[0] - c3[0] * jc[2])
            tq[2] += g * (c3[0] * jc[1] - c3[1] * jc[0])
        if dipole_Am2 is not None:
            b1, b2, b3 = R[9], R[10], R[11]
            m1, m2, m3 = dipole_Am2
            tq[0] += m2 * b3 - m3 * b2
            tq[1] += m3 * b1 - m1 * b3
            tq[2] += m1 * b2 - m2 * b1
        if self.aero:
            c1 = R[6:9]
            r1, r2, r3 = self._aero_r
            tq[0] += c1[1] * r3 - c1[2] * r2
            tq[1] += c1[2] * r1 - c1[0] * r3
            tq[2] += c1[0] * r2 - c1[1] * r1
        if torque_Nm is not None:
            tq += torque_Nm
        np.einsum("ijn,jn->in", self.Jinv, tq, out=out[4:7])
        # kinematics with omega_BO = omega + w0 C e2
        u = self._tmp3
        np.multiply(c2, self.rate, out=u)
        u += w
        q0, q1, q2, q3 = S[:4]
        u1, u2, u3 = u
        out[0] = -0.5 * (q1 * u1 + q2 * u2 + q3 * u3)
        out[1] = 0.5 * (q0 * u1 + q2 * u3 - q3 * u2)
        out[2] = 0.5 * (q0 * u2 + q3 * u1 - q1 * u3)
        out[3] = 0.5 * (q0 * u3 + q1 * u2 - q2 * u1)
        return out

    def propagate(self, S0, t0_s: float, step_s: float, n_steps: int, *, field=None,
                  dipole_Am2=None, torque_Nm=None):
        """RK4 propagation with a constant dipole and torque (open loop; used by tests).

        Parameters
        ----------
        S0 : ndarray (7, n)
        t0_s, step_s : float
            Start time and step [s].
        n_steps : int
        field : callable or None
            ``field(t) -> b_orbit`` (3 floats) [T]; None means no field.
        dipole_Am2, torque_Nm : ndarray (3, n) or None

        Returns
        -------
        ndarray (n_steps + 1, 7, n)
            States after each step (quaternion renormalised).
        """
        zero = (0.0, 0.0, 0.0)
        bf = (lambda t: zero) if field is None else field
        out = np.empty((n_steps + 1,) + S0.shape)
        S = np.array(S0, dtype=float)
        out[0] = S
        ks = [np.empty_like(S) for _ in range(4)]
        for i in range(n_steps):
            t = t0_s + i * step_s
            b = [bf(t), bf(t + step_s / 2), bf(t + step_s)]
            S = _rk4_step(self, S, step_s, b, dipole_Am2, ks, torque_Nm)
            out[i + 1] = S
        return out


def _rk4_step(plant, S, h, b3, m, ks, torque=None):
    """One classical RK4 step (k1..k4 left in ``ks``); returns the new, renormalised state."""
    k1, k2, k3, k4 = ks
    plant.rhs(S, b3[0], m, torque, out=k1)
    plant.rhs(S + (0.5 * h) * k1, b3[1], m, torque, out=k2)
    plant.rhs(S + (0.5 * h) * k2, b3[1], m, torque, out=k3)
    plant.rhs(S + h * k3, b3[2], m, torque, out=k4)
    Sn = S + (h / 6.0) * (k1 + 2.0 * (k2 + k3) + k4)
    q = Sn[:4]
    q /= np.sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3])
    return Sn


def _dense_weights(th: float):
    """Weights (b1, b23, b4) of the RK4 continuous extension at the step fraction ``th``.

    ``y(t + th h) = y + h (b1 k1 + b23 (k2 + k3) + b4 k4)`` (third order; equals the RK4 step at
    th = 1).
    """
    th2, th3 = th * th, th * th * th
    return th - 1.5 * th2 + 2.0 * th3 / 3.0, th2 - 2.0 * th3 / 3.0, -0.5 * th2 + 2.0 * th3 / 3.0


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

def _controller(R, S, rate, K, q_w, m_max, sat_mode, noise_sd, keys):
    """Sampled controller (numpy engine): measured state -> dipole (3, n) [A m^2].

    ``R`` are the attitude rows of :meth:`NonlinearPlant.attitude_rows` at the sample instant,
    ``sat_mode`` 0 (none), 1 (per axis) or 2 (norm); ``keys`` the per-sample noise keys or None.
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
    t_mi = -(K @ x)
    bq = b / q_w[:, None]
    s = (b[0] * t_mi[0] + b[1] * t_mi[1] + b[2] * t_mi[2]) / (b[0] * bq[0] + b[1] * bq[1] + b[2] * bq[2])
    t_mr = t_mi - bq * s                                          # Gamma(q, b) T_mi (seed 3.36)
    bb = b[0] * b[0] + b[1] * b[1] + b[2] * b[2]
    m = np.stack([b[1] * t_mr[2] - b[2] * t_mr[1], b[2] * t_mr[0] - b[0] * t_mr[2],
                  b[0] * t_mr[1] - b[1] * t_mr[0]]) / bb            # b x T_mr / |b|^2
    if sat_mode == 1:
        m = np.minimum(np.maximum(m, -m_max[:, None]), m_max[:, None])
    elif sat_mode == 2:
        m = saturate(m.T, m_max, "norm").T
    return m


def _run_numpy(p):
    """Closed-loop integration, numpy engine (vectorised over the batch). See :func:`_run_numba`."""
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
    j = 0
    for i in range(n_steps):
        if i % substeps == 0:
            R = plant.attitude_rows(S, bo[2 * i])
            keys = None if noise_keys is None else _splitmix(noise_keys ^ np.uint64(i // substeps))
            m = _controller(R, S, p["w0"], p["K"], p["q"], m_max, p["sat_mode"], p["noise_sd"], keys)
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
    def _nb_control(q0, q1, q2, q3, w1, w2, w3, bx, by, bz, K, qw, mmax, sat_mode, w0,
                    noise_sd, noisy, key):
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
        t1 = -(K[0, 0] * x1 + K[0, 1] * x2 + K[0, 2] * x3 + K[0, 3] * x4 + K[0, 4] * x5 + K[0, 5] * x6)
        t2 = -(K[1, 0] * x1 + K[1, 1] * x2 + K[1, 2] * x3 + K[1, 3] * x4 + K[1, 4] * x5 + K[1, 5] * x6)
        t3 = -(K[2, 0] * x1 + K[2, 1] * x2 + K[2, 2] * x3 + K[2, 3] * x4 + K[2, 4] * x5 + K[2, 5] * x6)
        bq1, bq2, bq3 = b1 / qw[0], b2 / qw[1], b3 / qw[2]
        s = (b1 * t1 + b2 * t2 + b3 * t3) / (b1 * bq1 + b2 * bq2 + b3 * bq3)
        t1 -= bq1 * s                               # Gamma(q, b) T_mi (seed 3.36)
        t2 -= bq2 * s
        t3 -= bq3 * s
        bb = b1 * b1 + b2 * b2 + b3 * b3
        m1 = (b2 * t3 - b3 * t2) / bb               # b x T_mr / |b|^2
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
        return m1, m2, m3

    @_jit(nogil=True)
    def _nb_kernel(J6, Ji6, S0, bo, K, qw, mmax, sat_mode, m0, w0, gg, ar, h, substeps, n_steps,
                   out_step, out_theta, window_step, noise_sd, noisy, keys,
                   out_S, out_m, peak, steady, nsat):
        n = J6.shape[0]
        n_out = out_step.shape[0]
        sat_rel = 1.0 - SATURATION_REL_TOL
        for s in range(n):
            J = (J6[s, 0], J6[s, 1], J6[s, 2], J6[s, 3], J6[s, 4], J6[s, 5])
            Ji = (Ji6[s, 0], Ji6[s, 1], Ji6[s, 2], Ji6[s, 3], Ji6[s, 4], Ji6[s, 5])
            q0, q1, q2, q3 = S0[s, 0], S0[s, 1], S0[s, 2], S0[s, 3]
            w1, w2, w3 = S0[s, 4], S0[s, 5], S0[s, 6]
            m1 = m2 = m3 = 0.0
            j = 0
            for i in range(n_steps):
                if i % substeps == 0:
                    key = _nb_splitmix(keys[s] ^ np.uint64(i // substeps))
                    m1, m2, m3 = _nb_control(q0, q1, q2, q3, w1, w2, w3, bo[2 * i, 0], bo[2 * i, 1],
                                             bo[2 * i, 2], K, qw, mmax, sat_mode, w0, noise_sd,
                                             noisy, key)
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


def _run_numba(p):
    """Closed-loop integration, numba engine (compiled, parallel over the batch).

    Returns ``(states (n, n_out, 7), dipoles (n, n_out, 3), peak (n, 3), steady (n, 3),
    saturated sample counts (n,))``; the same contract as :func:`_run_numpy`. The batch is split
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

    def run(sl):
        _nb_kernel(J6[sl], Ji6[sl], S0[sl], bo, K, qw, m_max, p["sat_mode"], m0, p["w0"],
                   p["gg"], ar, p["h"], p["substeps"], p["n_steps"], p["out_step"], p["out_theta"],
                   p["window_step"], noise_sd, bool(p["noise"]), keys[sl], out_S[sl], out_m[sl],
                   peak[sl], steady[sl], nsat[sl])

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


ENGINES = ("auto", "numba", "numpy")


# --------------------------------------------------------------------------- input checks

def _check_orbits(orbits) -> float:
    if isinstance(orbits, bool) or not isinstance(orbits, (int, float, np.integer, np.floating)) \
            or not np.isfinite(orbits) or orbits <= 0:
        raise InputError(f"orbits: expected a positive number of orbits, got {orbits!r}", "orbits")
    return float(orbits)


def _check_int(v, name, lo):
    if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < lo:
        raise InputError(f"{name}: expected an integer >= {lo}, got {v!r}", name)
    return int(v)


def _check_nonneg(v, name):
    if isinstance(v, bool) or not isinstance(v, (int, float, np.integer, np.floating)) \
            or not np.isfinite(v) or v < 0:
        raise InputError(f"{name}: expected a finite number >= 0, got {v!r}", name)
    return float(v)


def _vector3(v, name):
    try:
        arr = np.asarray(v, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected 3 finite numbers, got {v!r}", name) from None
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise InputError(f"{name}: expected 3 finite numbers, got {v!r}", name)
    return arr


def check_inertia_batch(inertia, default) -> np.ndarray:
    """Validate an inertia (3, 3) or a batch (n, 3, 3) [kg m^2]; None gives ``default``."""
    if inertia is None:
        return np.asarray(default, dtype=float)
    try:
        J = np.asarray(inertia, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"inertia: expected numbers of shape (3, 3) or (n, 3, 3), got {inertia!r}",
                         "inertia") from None
    if J.ndim == 2 and J.shape == (3, 3):
        return np.array(check_inertia(J, "inertia"))
    if J.ndim == 3 and J.shape[1:] == (3, 3) and J.shape[0] >= 1:
        for k in range(J.shape[0]):
            check_inertia(J[k], f"inertia[{k}]")
        return J.copy()
    raise InputError(f"inertia: expected shape (3, 3) or (n, 3, 3) with n >= 1, got {J.shape}",
                     "inertia")


# --------------------------------------------------------------------------- simulation

def simulate_nonlinear(mission, design, *, orbits: float = 10.0, residual_dipole_Am2=None, x0=None,
                       inertia=None, sample_time_s: float | None = None, substeps: int = 1,
                       output_per_orbit: int = SIM_OUTPUT_DEFAULT, aero: bool | None = None,
                       saturation: bool = True, gravity_gradient: bool = True,
                       attitude_noise_rad: float = 0.0, rate_noise_rad_s: float = 0.0,
                       field_noise_T: float = 0.0, noise_seed: int = 0,
                       engine: str = "auto") -> SimulationResult:
    """Simulate the nonlinear rigid body under the sampled, saturating magnetic controller.

    Parameters
    ----------
    mission : Mission or str
        Mission (orbit, field, magnetorquers, drag data, controller sample time, x0).
    design : Design
        Gain ``K`` (3, 6) [N m/rad, N m s/rad] of the ideal torque ``T_mi = -K x`` and the
        projection weights ``q``.
    orbits : float
        Duration [orbits] (> 0); ``orbits * output_per_orbit`` is rounded to an integer.
    residual_dipole_Am2 : array_like (3,), optional
        Residual dipole m0 [A m^2], body axes; default none (as :func:`simulate_linear`).
    x0 : array_like (6,), optional
        Initial roll, pitch, yaw relative to LORF [rad] and their rates [rad/s]; default the
        mission's. The pitch must be within +-90 deg (3-2-1 singularity).
    inertia : array_like (3, 3) or (n, 3, 3), optional
        True inertia(s) of the simulated satellite(s) [kg m^2]; default the mission's nominal
        inertia. A batch is integrated at once and returns batched histories (leading axis n).
    sample_time_s : float, optional
        Controller sample time Ts [s] (zero-order hold of the dipole); default the mission's
        ``controller.sample_time_s``; at most period/20.
    substeps : int
        RK4 steps per sample interval (1 is enough at Ts = 1 s for GOCE: the fastest closed-loop
        mode has a time constant of about 200 s; halving the step changes the angles by less
        than 1e-9 rad, tested).
    output_per_orbit : int
        Stored output samples per orbit (uniform grid, the t = 0 state included).
    aero : bool, optional
        Aerodynamic torque. None (default): on when the mission's air density and
        centre-of-pressure offset give a non-zero torque; True: on (raises if the mission's data
        make it identically zero); False: off.
    saturation : bool
        Saturate the dipole at ``mission.magnetorquers.m_max_Am2`` (mode ``saturation``).
    gravity_gradient : bool
        Include the gravity-gradient torque (switch off only for studies of the model).
    attitude_noise_rad, rate_noise_rad_s, field_noise_T : float
        Standard deviations of white Gaussian measurement noise added at every sample to the
        measured Euler angles [rad], their rates [rad/s] and the body field [T]; default 0
        (the controller measures the true state).
    noise_seed : int
        Seed of the noise generator (used only when some noise is non-zero). The noise of
        satellite k depends only on (seed, k, sample index): the engines give the same numbers.
    engine : {"auto", "numba", "numpy"}
        ``"numba"``: compiled kernel, the batch split over the cores (the first call compiles,
        in about 10 s, then the code is cached on disk); ``"numpy"``: the same scheme vectorised
        over the batch in numpy (about 6 times slower for a 500-run batch, 100 times for a single
        run; the cross-check of the tests); ``"auto"``: numba when installed.

    Returns
    -------
    SimulationResult
        ``x`` (..., n_t, 6): 3-2-1 Euler angles of body relative to LORF [rad] and their rates,
        ``dipole_Am2``: commanded (held, saturated) dipole, ``control_torque_Nm``: ``m x b_body``,
        ``disturbance_torque_Nm``: ``m0 x b_body`` plus the aerodynamic torque. Batched when
        ``inertia`` is. The dipole metrics (``peak_dipole_Am2``, ``steady_dipole_Am2``,
        ``saturation_fraction``) are taken over EVERY controller sample, not only the stored
        outputs; the angle metrics come from the output grid as for the linear model.

    Notes
    -----
    See the module docstring for the model. At small angles the loop reduces to the linear
    periodic loop of :func:`~robustmag.simulation.linear.simulate_linear` (tested), including the
    constant torque that products of inertia cause at the LORF attitude (SPEC section 2).
    """
    mission = load_mission(mission)
    orbits = _check_orbits(orbits)
    if not hasattr(design, "K") or not hasattr(design, "q"):
        raise InputError(f"design: expected a Design with K and q, got {type(design).__name__}",
                         "design")
    if engine not in ENGINES:
        raise InputError(f"engine: expected one of {ENGINES}, got {engine!r}", "engine")
    if engine == "numba" and numba is None:
        raise InputError("engine='numba' but numba is not installed; pip install numba or use "
                         "engine='numpy'", "engine")
    use_numba = numba is not None and engine != "numpy"
    substeps = _check_int(substeps, "substeps", 1)
    output_per_orbit = _check_int(output_per_orbit, "output_per_orbit", 1)
    Ts = mission.controller.sample_time_s if sample_time_s is None else sample_time_s
    if isinstance(Ts, bool) or not isinstance(Ts, (int, float, np.integer, np.floating)) \
            or not np.isfinite(Ts) or Ts <= 0:
        raise InputError(f"sample_time_s: expected a positive sample time [s], got {Ts!r}",
                         "sample_time_s")
    Ts = float(Ts)
    period, w0 = mission.orbit.period_s, mission.orbit.rate_rad_s
    if Ts > period / 20:
        raise InputError(f"sample_time_s: {Ts} s is not small against the orbit period "
                         f"({period:.1f} s); use at most period/20", "sample_time_s")
    m0 = np.zeros(3) if residual_dipole_Am2 is None else _vector3(residual_dipole_Am2,
                                                                   "residual_dipole_Am2")
    x0 = mission.x0 if x0 is None else x0
    try:
        x0 = np.asarray(x0, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"x0: expected 6 finite numbers, got {x0!r}", "x0") from None
    if x0.shape != (6,) or not np.all(np.isfinite(x0)):
        raise InputError(f"x0: expected 6 finite numbers, got {x0!r}", "x0")
    if abs(x0[1]) >= np.pi / 2:
        raise InputError(f"x0: pitch {x0[1]} rad is at or beyond the 3-2-1 singularity (+-pi/2)", "x0")
    J = check_inertia_batch(inertia, mission.spacecraft.inertia_kgm2)
    if not (aero is None or isinstance(aero, (bool, np.bool_))):
        raise InputError(f"aero: expected None, True or False, got {aero!r}", "aero")
    for name, flag in (("saturation", saturation), ("gravity_gradient", gravity_gradient)):
        if not isinstance(flag, (bool, np.bool_)):
            raise InputError(f"{name}: expected True or False, got {flag!r}", name)
    noise_sd = tuple(_check_nonneg(v, n) for v, n in ((attitude_noise_rad, "attitude_noise_rad"),
                                                      (rate_noise_rad_s, "rate_noise_rad_s"),
                                                      (field_noise_T, "field_noise_T")))
    noise_seed = _check_int(noise_seed, "noise_seed", 0)
    sc = mission.spacecraft
    cp = np.asarray(sc.cp_offset_m, dtype=float)
    drag_N = 0.5 * sc.air_density_kgm3 * sc.drag_coefficient * sc.drag_area_m2 \
        * mission.orbit.velocity_m_s ** 2
    aero_possible = drag_N > 0 and bool(np.any(cp != 0))
    if aero is True and not aero_possible:
        raise InputError("aero=True but the mission's aerodynamic torque is identically zero "
                         f"(air_density_kgm3={sc.air_density_kgm3}, cp_offset_m={cp.tolist()}); "
                         "give the mission a density and a centre-of-pressure offset", "aero")
    aero_on = aero_possible if aero is None else bool(aero)
    mt = mission.magnetorquers
    m_max = np.asarray(mt.m_max_Am2, dtype=float)
    sat_mode = 0 if not saturation else {"per_axis": 1, "norm": 2}[mt.saturation]

    # time grids: output j at t = j T / N_out; RK4 step i on [i h, (i + 1) h]
    n_int = max(1, int(round(orbits * output_per_orbit)))
    t_out = np.arange(n_int + 1) * (period / output_per_orbit)
    h = Ts / substeps
    out_step = np.floor(t_out / h + 1e-9).astype(np.int64)
    out_theta = np.clip(t_out / h - out_step, 0.0, 1.0)
    n_steps = int(out_step[-1]) + 1
    window_start = t_out[-1] - WINDOW_ORBITS * period - 1e-9 * period
    quat0, omega0 = state_from_euler(x0, w0)
    n = 1 if J.ndim == 2 else J.shape[0]
    S0 = np.broadcast_to(np.concatenate([quat0, omega0]), (n, 7)).copy()
    params = {
        "J": J, "w0": w0, "gg": 3.0 * w0 ** 2 if gravity_gradient else 0.0,
        "drag_N": drag_N if aero_on else 0.0, "cp": cp, "h": h, "substeps": substeps,
        "n_steps": n_steps, "out_step": out_step, "out_theta": out_theta,
        "bo": field_orbit(np.arange(2 * n_steps + 1) * (h / 2), w0, mission.orbit.field_strength_T,
                          mission.orbit.xi_deg, mission.orbit.eta_deg),
        "m0": m0, "m_max": m_max, "sat_mode": sat_mode, "K": np.asarray(design.K, dtype=float),
        "q": np.asarray(design.q, dtype=float), "S0": S0,
        "window_step": int(np.ceil(window_start / h - 1e-9)),
        "noise": any(noise_sd), "noise_sd": noise_sd, "noise_seed": noise_seed}
    with np.errstate(all="ignore"):
        states, dipoles, peak, steady, n_sat = (_run_numba if use_numba else _run_numpy)(params)
    n_samples = len(range(0, n_steps, substeps))

    # histories (batch first): angles and rates, torques
    with np.errstate(all="ignore"):
        C = dcm_from_quaternion(states[..., :4])                                 # (n, n_t, 3, 3)
        x = np.stack(_euler_state([[C[..., i, j] for j in range(3)] for i in range(3)],
                                  [states[..., 4 + i] for i in range(3)], w0), axis=-1)  # (n, n_t, 6)
        b_orbit = field_orbit(t_out, w0, mission.orbit.field_strength_T, mission.orbit.xi_deg,
                              mission.orbit.eta_deg)
        b_body = np.einsum("ntij,tj->nti", C, b_orbit)
        torque = np.cross(dipoles, b_body)
        dist = np.cross(np.broadcast_to(m0, dipoles.shape), b_body)
        if aero_on:
            dist = dist + drag_N * np.cross(C[..., :, 0], cp)
    inputs = {"model": "nonlinear", "orbits": orbits, "residual_dipole_Am2": m0.tolist(),
              "x0": x0.tolist(), "sample_time_s": Ts, "substeps": substeps,
              "output_per_orbit": output_per_orbit, "aero": aero_on,
              "drag_force_N": drag_N if aero_on else 0.0, "cp_offset_m": cp.tolist(),
              "saturation": bool(saturation), "gravity_gradient": bool(gravity_gradient),
              "noise": {"attitude_rad": noise_sd[0], "rate_rad_s": noise_sd[1],
                        "field_T": noise_sd[2], "seed": noise_seed},
              "integrator": "rk4 (fixed step, dipole zero-order hold)",
              "engine": "numba" if use_numba else "numpy",
              "attitude": "quaternion of body relative to LORF, scalar first",
              "design": getattr(design, "label", "custom"), "mission": mission.name,
              "mission_digest": mission.digest()}
    res = SimulationResult.from_histories(
        t_out, x, dipoles, torque, dist, period_s=period, m_max_Am2=m_max, inputs=inputs,
        inertia_kgm2=J, window_orbits=WINDOW_ORBITS)
    res = dataclasses.replace(res, peak_dipole_Am2=peak, steady_dipole_Am2=steady,
                              saturation_fraction=n_sat / n_samples)
    return res if J.ndim == 3 else res.item(0)
