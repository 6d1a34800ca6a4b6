"""Rigid-body attitude model on a circular orbit: quaternion algebra and the vectorised plant.

Plant (vectorised over a batch of inertias; the thesis (Introzzi 2010, see docs/references.md)
ch. 2.3-2.6):

* attitude: unit quaternion ``quat = [q0, q1, q2, q3]`` (scalar first, Hamilton product) of the
  BODY frame relative to the orbit frame LORF, with direction cosine matrix (body <- LORF)
  ``C = (q0^2 - |v|^2) I + 2 v v^T - 2 q0 [v x]``; it equals
  :func:`~robustmag.model.dynamics.dcm_orbit_to_body` of the 3-2-1 Euler angles (roll, pitch,
  yaw) reported in the results;
* angular velocity ``omega`` of the body relative to INERTIAL space, body axes [rad/s];
* kinematics ``dquat/dt = 1/2 quat (x) [0, omega_BO]`` with ``omega_BO = omega - C omega_OI`` and
  ``omega_OI = [0, -w0, 0]`` (LORF axes: the orbit frame turns about its -y axis at the orbit rate);
* Euler's equations ``J domega/dt + omega x J omega = T_gg + m_total x b_body + T_aero``;
* gravity gradient ``T_gg = 3 w0^2 R_s x (J R_s)`` with ``R_s = -C e_z`` (thesis eq. 2.11);
* field ``b_body = C b_orbit(t)``: the field in orbit axes (the tilted dipole of thesis eq. 2.14
  by default, or any field object, tabulated on the integration nodes) rotated by the ACTUAL
  attitude; magnetic torque of the commanded plus the residual dipole ``(m + m0) x b_body``;
* aerodynamic torque (thesis ch. 2.4.2) ``T_aero = r_cp x F`` with ``F = -1/2 rho Cd S v^2 (C e_x)``:
  the drag acts against the velocity, which is along the LORF x axis on a circular orbit (v is
  the circular orbit velocity; the co-rotation of the atmosphere is neglected).

The closed-loop integration (sampled controller, RK4 engines) is in
:mod:`robustmag.simulation.kernels`, the public entry point
:func:`robustmag.simulation.nonlinear.simulate_nonlinear`.
"""

from __future__ import annotations

import numpy as np

#: Floor on cos(pitch)^2 in the Euler-rate formulas (pitch at +-90 deg is the 3-2-1 singularity):
#: keeps the measured rates finite (the saturated dipole then keeps the plant finite too).
GIMBAL_COS2_FLOOR = 1e-12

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
    # inverse of omega_BO = M [dphi, dtheta, dpsi] (thesis eq. 2.6) with sin/cos phi = C23, C33 / cos theta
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
        ``omega = M(phi, theta) [dphi, dtheta, dpsi] + C [0, -w0, 0]`` (thesis eqs. 2.6-2.8), body axes.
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
