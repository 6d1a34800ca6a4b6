"""Linear periodic simulation of the true loop (seed ch. 5).

``dx/dt = A(J) x + B(J) [Gamma(q, b(t)) (-K x) + m0 x b(t) + T_bias(J)]``

with the residual-dipole torque ``m0 x b`` (seed 2.4.3) and the constant torque ``T_bias`` that
products of inertia cause at the LORF attitude (SPEC section 2). The field is the tilted dipole in
orbit axes (equal to body axes to first order). Batched over inertias: one fixed-step RK4
integration advances every inertia at once; ``method="ode"`` integrates one inertia with
``scipy.integrate.solve_ivp`` (DOP853) as the independent reference.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.integrate import solve_ivp

from ..errors import InputError
from ..mission import check_inertia, load_mission
from ..model.allocation import dipole_command, saturate, weighted_projection
from ..model.dynamics import linear_matrices
from ..model.field import mission_field
from .result import SimulationResult

LINEAR_METHODS = ("rk4", "ode")


def _check_orbits(orbits) -> float:
    if isinstance(orbits, bool) or not isinstance(orbits, (int, float)) or not np.isfinite(orbits) \
            or orbits <= 0:
        raise InputError(f"orbits: expected a positive number of orbits, got {orbits!r}", "orbits")
    return float(orbits)


def _vector3(v, name):
    arr = np.asarray(v, dtype=float)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise InputError(f"{name}: expected 3 finite numbers, got {v!r}", name)
    return arr


def _check_inertia_batch(mission, inertia) -> np.ndarray:
    """The simulated inertia(s): the mission's design inertia, or a validated (3, 3) / (n, 3, 3)."""
    if inertia is None:
        return mission.spacecraft.inertia_kgm2
    J = np.asarray(inertia, dtype=float)
    if J.ndim == 2:
        return check_inertia(J, "inertia")
    if J.ndim == 3 and J.shape[1:] == (3, 3):
        for k in range(J.shape[0]):
            check_inertia(J[k], f"inertia[{k}]")
        return J
    raise InputError(f"inertia: expected (3, 3) or (n, 3, 3), got shape {J.shape}", "inertia")


def simulate_linear(mission, design, *, orbits: float = 10.0, residual_dipole_Am2=None, x0=None,
                    inertia=None, steps_per_orbit: int = 2000, output_per_orbit: int = 400,
                    method: str = "rk4", saturation: bool = False, bias: bool = True,
                    rtol: float = 1e-9) -> SimulationResult:
    """Simulate the linear periodic closed loop.

    Parameters
    ----------
    mission : Mission or str
    design : Design
    orbits : float
        Duration in orbits.
    residual_dipole_Am2 : array_like (3,), optional
        Residual dipole [A m^2]; default ``(0, 0, 0)`` (pass ``mission.spacecraft.residual_dipole_Am2``
        or ``(2, 2, 2)`` for the seed's disturbed case).
    x0 : array_like (6,), optional
        Initial state; default the mission's.
    inertia : array_like (3, 3) or (n, 3, 3), optional
        Inertia of the simulated satellite(s); default the design inertia of the mission. A batch
        returns batched histories (leading axis n).
    steps_per_orbit : int
        RK4 steps per orbit (default 2000, a 2.7 s step for GOCE: the loop's fastest mode is
        about 100 times slower).
    output_per_orbit : int
        Stored samples per orbit (must divide ``steps_per_orbit``).
    method : {"rk4", "ode"}
        Batched fixed-step RK4, or solve_ivp DOP853 (one inertia only, ``rtol``).
    saturation : bool
        Clip the commanded dipole at the magnetorquer limits (the linear loop of the seed has none).
    bias : bool
        Include the constant products-of-inertia torque.
    """
    mission = load_mission(mission)
    orbits = _check_orbits(orbits)
    if method not in LINEAR_METHODS:
        raise InputError(f"method: expected one of {LINEAR_METHODS}, got {method!r}", "method")
    if not isinstance(steps_per_orbit, (int, np.integer)) or steps_per_orbit < 10:
        raise InputError(f"steps_per_orbit: expected an integer >= 10, got {steps_per_orbit!r}",
                         "steps_per_orbit")
    if not isinstance(output_per_orbit, (int, np.integer)) or output_per_orbit < 1 \
            or steps_per_orbit % output_per_orbit:
        raise InputError(f"output_per_orbit: expected a positive divisor of steps_per_orbit "
                         f"({steps_per_orbit}), got {output_per_orbit!r}", "output_per_orbit")
    m0 = np.zeros(3) if residual_dipole_Am2 is None else _vector3(residual_dipole_Am2,
                                                                   "residual_dipole_Am2")
    x0 = mission.x0 if x0 is None else np.asarray(x0, dtype=float)
    if x0.shape != (6,) or not np.all(np.isfinite(x0)):
        raise InputError(f"x0: expected 6 finite numbers, got {x0!r}", "x0")
    J = _check_inertia_batch(mission, inertia)
    batched = J.ndim == 3
    Jb = J if batched else J[None]
    if method == "ode" and batched:
        raise InputError("method='ode' integrates one inertia; pass a (3, 3) inertia or use 'rk4'",
                         "method")
    w0, period = mission.orbit.rate_rad_s, mission.orbit.period_s
    A, B, tb = linear_matrices(Jb, w0)
    if not bias:
        tb = np.zeros_like(tb)
    K, q = design.K, design.q
    mt = mission.magnetorquers

    def control(t, X):
        b = mission_field(mission, t)
        G = weighted_projection(q, b)
        t_mr = -np.einsum("...ij,...j->...i", G, X @ K.T)
        m = dipole_command(t_mr, b)
        if saturation:
            m = saturate(m, mt.m_max_Am2, mt.saturation)
            t_mr = np.cross(m, b)
        return t_mr, m, np.cross(m0, b)

    def rhs(t, X):
        t_mr, _, t_d = control(t, X)
        u = t_mr + t_d + tb
        return np.einsum("bij,bj->bi", A, X) + np.einsum("bij,bj->bi", B, u)

    n_steps = int(round(orbits * steps_per_orbit))
    every = steps_per_orbit // output_per_orbit
    h = period / steps_per_orbit
    t_out = np.arange(0, n_steps + 1, every) * h
    X = np.broadcast_to(x0, (Jb.shape[0], 6)).copy()
    if method == "rk4" and not saturation:
        xs = _rk4_affine(mission, design, A, B, tb, m0, X, h, steps_per_orbit, n_steps, every)
    elif method == "rk4":
        xs = np.empty((len(t_out), Jb.shape[0], 6))
        xs[0] = X
        k_out = 1
        for i in range(n_steps):
            t = i * h
            k1 = rhs(t, X)
            k2 = rhs(t + h / 2, X + h / 2 * k1)
            k3 = rhs(t + h / 2, X + h / 2 * k2)
            k4 = rhs(t + h, X + h * k3)
            X = X + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            if (i + 1) % every == 0:
                xs[k_out] = X
                k_out += 1
        xs = np.moveaxis(xs, 0, 1)  # (batch, n_t, 6)
    else:
        sol = solve_ivp(lambda t, x: rhs(t, x[None])[0], (0.0, t_out[-1]), x0, method="DOP853",
                        t_eval=t_out, rtol=rtol, atol=rtol * 1e-6)
        if not sol.success:
            raise RuntimeError(f"solve_ivp failed: {sol.message}")
        xs = sol.y.T[None]
    with np.errstate(all="ignore"):
        t_mr, m, t_d = control(t_out[None, :], xs)
    inputs = {"model": "linear", "orbits": orbits, "residual_dipole_Am2": m0.tolist(),
              "x0": x0.tolist(), "steps_per_orbit": steps_per_orbit, "method": method,
              "saturation": saturation, "bias": bias, "design": design.label,
              "mission": mission.name, "mission_digest": mission.digest()}
    res = SimulationResult.from_histories(
        t_out, xs, m, t_mr, t_d, period_s=period, m_max_Am2=mt.m_max_Am2, inputs=inputs,
        inertia_kgm2=J)
    return res if batched else res.item(0)


_MAX_MAP_BYTES = 150e6


def _rk4_maps(mission, design, A, B, tb, m0, h, n_per):
    """RK4 steps of one orbit as affine maps of ``z = [x; 1]``: (b, n_per, 7, 7)."""
    t = np.arange(n_per) * h
    maps = []
    for tt in (t, t + h / 2, t + h):
        b = mission_field(mission, tt)                              # (N, 3)
        G = weighted_projection(design.q, b)                        # (N, 3, 3)
        GK = G @ design.K                                           # (N, 3, 6)
        Acl = A[:, None] - np.einsum("bij,njk->bnik", B, GK)        # (b, N, 6, 6)
        f = np.einsum("bij,bnj->bni", B, np.cross(m0, b)[None] + tb[:, None])
        Z = np.zeros(Acl.shape[:2] + (7, 7))
        Z[..., :6, :6] = Acl
        Z[..., :6, 6] = f
        maps.append(Z)
    Z0, Zh, Z1 = maps
    eye = np.eye(7)
    K1 = Z0
    K2 = Zh @ (eye + h / 2 * K1)
    K3 = Zh @ (eye + h / 2 * K2)
    K4 = Z1 @ (eye + h * K3)
    return eye + h / 6 * (K1 + 2 * K2 + 2 * K3 + K4)


def _rk4_affine(mission, design, A, B, tb, m0, X, h, n_per, n_steps, every):
    """RK4 of the linear periodic loop as precomputed affine one-step maps over one orbit.

    The loop is linear in x with T-periodic coefficients, so the RK4 step from phase k is an
    affine map ``z -> M_k z`` of ``z = [x; 1]``; the maps of one orbit are computed at once
    (vectorised) and then applied cyclically. Identical to stepping RK4 on the state.
    """
    nb = A.shape[0]
    out = []
    chunk = max(1, int(_MAX_MAP_BYTES // (n_per * 49 * 8 * 3)))
    for lo in range(0, nb, chunk):
        sl = slice(lo, min(nb, lo + chunk))
        M = _rk4_maps(mission, design, A[sl], B[sl], tb[sl], m0, h, n_per)
        z = np.concatenate([X[sl], np.ones((X[sl].shape[0], 1))], axis=1)
        n_out = n_steps // every + 1
        zs = np.empty((n_out, z.shape[0], 6))
        zs[0] = z[:, :6]
        k_out = 1
        Mt = np.ascontiguousarray(np.moveaxis(M, 1, 0))                # (N, b, 7, 7)
        with np.errstate(all="ignore"):
            for i in range(n_steps):
                z = np.einsum("bij,bj->bi", Mt[i % n_per], z)
                if (i + 1) % every == 0:
                    zs[k_out] = z[:, :6]
                    k_out += 1
        out.append(np.moveaxis(zs, 0, 1))
    return np.concatenate(out, axis=0)


@dataclass(frozen=True)
class SteadyState:
    """The periodic steady state of the linear loop under constant disturbances.

    Attributes
    ----------
    t_s : ndarray (N + 1,)
        Times of one orbit [s].
    x : ndarray (..., N + 1, 6)
        The T-periodic solution ``x*(t)`` (``x*(T) = x*(0)``); NaN where no steady state exists.
    amplitude_deg : ndarray (..., 3)
        ``max |angle|`` over the orbit [deg] (roll, pitch, yaw): what
        :attr:`SimulationResult.steady_amplitude_deg` tends to for long runs.
    dipole_Am2 : ndarray (..., N + 1, 3)
        Commanded dipole along ``x*``.
    peak_dipole_Am2 : ndarray (..., 3)
        ``max |m|`` per axis over the orbit.
    rho : ndarray (...)
        Spectral radius of the RK4 one-orbit map (an estimate of the Floquet radius; use
        :func:`robustmag.certify` for a certificate).
    stable : ndarray (...) of bool
        ``rho < 1`` (a periodic steady state exists and attracts).
    inputs : dict
    """

    t_s: np.ndarray
    x: np.ndarray
    amplitude_deg: np.ndarray
    dipole_Am2: np.ndarray
    peak_dipole_Am2: np.ndarray
    rho: np.ndarray
    stable: np.ndarray
    inputs: dict = field(default_factory=dict)


def steady_state(mission, design, *, residual_dipole_Am2=None, inertia=None,
                 steps_per_orbit: int = 1000, bias: bool = True) -> SteadyState:
    """Periodic steady state of the linear true loop, directly (no transient to wait for).

    The RK4 maps of one orbit (the ones :func:`simulate_linear` steps with) compose into the
    affine monodromy ``x(T) = Phi x(0) + c``; the periodic solution starts at
    ``x*(0) = (I - Phi)^-1 c`` and is propagated over one orbit. Batched over inertias.

    Parameters
    ----------
    mission : Mission or str
    design : Design
    residual_dipole_Am2 : array_like (3,), optional
        Residual dipole [A m^2]; default the mission's (``spacecraft.residual_dipole_Am2``).
    inertia : array_like (3, 3) or (n, 3, 3), optional
        Default the design inertia of the mission.
    steps_per_orbit : int
        RK4 steps per orbit (>= 10).
    bias : bool
        Include the products-of-inertia torque.
    """
    mission = load_mission(mission)
    if isinstance(steps_per_orbit, bool) or not isinstance(steps_per_orbit, (int, np.integer)) \
            or steps_per_orbit < 10:
        raise InputError(f"steps_per_orbit: expected an integer >= 10, got {steps_per_orbit!r}",
                         "steps_per_orbit")
    m0 = (np.asarray(mission.spacecraft.residual_dipole_Am2, dtype=float)
          if residual_dipole_Am2 is None else _vector3(residual_dipole_Am2, "residual_dipole_Am2"))
    J = _check_inertia_batch(mission, inertia)
    batched = J.ndim == 3
    Jb = J if batched else J[None]
    w0, period = mission.orbit.rate_rad_s, mission.orbit.period_s
    A, B, tb = linear_matrices(Jb, w0)
    if not bias:
        tb = np.zeros_like(tb)
    n = int(steps_per_orbit)
    h = period / n
    nb = Jb.shape[0]
    rho = np.full(nb, np.inf)
    xs = np.full((nb, n + 1, 6), np.nan)
    chunk = max(1, int(_MAX_MAP_BYTES // (n * 49 * 8 * 3)))
    with np.errstate(all="ignore"):
        for lo in range(0, nb, chunk):
            sl = slice(lo, min(nb, lo + chunk))
            M = _rk4_maps(mission, design, A[sl], B[sl], tb[sl], m0, h, n)     # (b, n, 7, 7)
            P = np.broadcast_to(np.eye(7), (M.shape[0], 7, 7)).copy()
            for k in range(n):
                P = M[:, k] @ P
            Phi, c = P[:, :6, :6], P[:, :6, 6]
            finite = np.all(np.isfinite(Phi), axis=(1, 2))
            r = np.full(M.shape[0], np.inf)
            if finite.any():
                r[finite] = np.max(np.abs(np.linalg.eigvals(Phi[finite])), axis=-1)
            rho[sl] = r
            s = np.flatnonzero(r < 1)
            if s.size:
                z = np.concatenate([np.linalg.solve(np.eye(6) - Phi[s], c[s][..., None])[..., 0],
                                    np.ones((s.size, 1))], axis=1)
                xc = np.empty((s.size, n + 1, 6))
                xc[:, 0] = z[:, :6]
                for k in range(n):
                    z = np.einsum("bij,bj->bi", M[s, k], z)
                    xc[:, k + 1] = z[:, :6]
                xs[lo + s] = xc
        stable = rho < 1
        t = np.arange(n + 1) * h
        b = mission_field(mission, t)
        G = weighted_projection(design.q, b)
        t_mr = -np.einsum("nij,bnj->bni", G, xs @ design.K.T)
        m = dipole_command(t_mr, b[None])
        amp = np.rad2deg(np.max(np.abs(xs[..., :3]), axis=1))
        peak = np.max(np.abs(m), axis=1)
    amp[~stable] = np.inf
    peak[~stable] = np.inf
    inputs = {"model": "linear periodic steady state", "residual_dipole_Am2": m0.tolist(),
              "steps_per_orbit": n, "bias": bias, "design": design.label, "mission": mission.name,
              "mission_digest": mission.digest()}
    res = SteadyState(t, xs, amp, m, peak, rho, stable, inputs)
    if batched:
        return res
    return SteadyState(t, xs[0], amp[0], m[0], peak[0], float(rho[0]), bool(stable[0]), inputs)
