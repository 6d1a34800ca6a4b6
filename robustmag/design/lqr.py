"""Averaged LQR (seed ch. 4.3), the iterative choice of q1 (ch. 5.2.1) and the Wood-Chen baseline (4.2)."""

from __future__ import annotations

import time
import warnings

import numpy as np
import scipy.linalg
import scipy.signal

from ..errors import InputError, SolverFailure
from ..mission import Mission, check_inertia, check_weights, load_mission
from ..model.averaging import GAMMA_BAR_VARIANTS, gamma_bar as _gamma_bar
from ..model.dynamics import linear_matrices
from .common import Design, weight_matrix as _weights_matrix

LQR_BACKENDS = ("scipy", "control")


def averaged_model(mission: Mission, q, gamma_bar: str = "corrected", inertia=None):
    """Orbit-averaged model ``dx/dt = A x + B Gamma_bar T_mi`` of the design inertia.

    Returns
    -------
    A : ndarray (6, 6)
    B_bar : ndarray (6, 3)
        ``B Gamma_bar`` (seed 4.6).
    G : ndarray (3, 3)
        Gamma_bar.
    """
    q = check_weights(q, "q")
    J = mission.spacecraft.inertia_kgm2 if inertia is None else check_inertia(inertia, "inertia")
    A, B, _ = linear_matrices(J, mission.orbit.rate_rad_s)
    G = _gamma_bar(q, mission.orbit.xi_deg, variant=gamma_bar)
    return A, B @ G, G


def lqr_gain(A, B, W, R, backend: str = "scipy"):
    """Infinite-horizon LQR gain ``K = R^-1 B^T S`` with S from the CARE (seed 4.12-4.15).

    Parameters
    ----------
    backend : {"scipy", "control"}
        ``scipy.linalg.solve_continuous_are`` or python-control's ``lqr`` (independent routes).

    Returns
    -------
    K : ndarray (m, n)
    S : ndarray (n, n)
    """
    if backend == "scipy":
        try:
            S = scipy.linalg.solve_continuous_are(A, B, W, R)
        except (np.linalg.LinAlgError, ValueError) as exc:
            raise SolverFailure(f"CARE has no stabilising solution ({exc}); check that (A, B Gamma_bar) "
                                "is stabilisable and the weights are valid", "failed", "scipy") from None
        K = np.linalg.solve(R, B.T @ S)
    elif backend == "control":
        import control
        try:
            K, S, _ = control.lqr(A, B, W, R)
        except Exception as exc:  # python-control raises several types
            raise SolverFailure(f"python-control lqr failed ({exc})", "failed", "control") from None
        K, S = np.asarray(K), np.asarray(S)
    else:
        raise InputError(f"backend: expected one of {LQR_BACKENDS}, got {backend!r}", "backend")
    if np.max(np.linalg.eigvals(A - B @ K).real) >= 0:
        raise SolverFailure("LQR gain does not stabilise the averaged model", "not stabilising", backend)
    return K, S


def design_lqr(mission, q=None, gamma_bar: str = "corrected", W=None, R=None, *,
               inertia=None, backend: str = "scipy") -> Design:
    """Averaged LQR design (seed ch. 4.3).

    Parameters
    ----------
    mission : Mission or str
        Mission (or shipped name / TOML path).
    q : array_like (3,), optional
        Projection weights; default the mission's ``controller.q`` (GOCE: the seed's (13, 1, 1)).
    gamma_bar : {"corrected", "quadrature", "seed"}
        Which orbit average of the projection the design uses (SPEC section 4).
    W, R : array_like, optional
        State (6) and input (3) weights, diagonal or full; default the mission's
        (GOCE: the seed's values of section 5.2.2).
    inertia : array_like (3, 3), optional
        Design inertia; default the mission's nominal inertia.
    backend : {"scipy", "control"}
        Riccati solver.

    Returns
    -------
    Design
        ``kind="lqr"``, ``K`` (3, 6) with ``T_mi = -K x``.
    """
    mission = load_mission(mission)
    if gamma_bar not in GAMMA_BAR_VARIANTS:
        raise InputError(f"gamma_bar: expected one of {GAMMA_BAR_VARIANTS}, got {gamma_bar!r}",
                         "gamma_bar")
    q = mission.controller.q if q is None else check_weights(q, "q")
    W = _weights_matrix(mission.controller.lqr_W if W is None else W, 6, "W", positive=False)
    R = _weights_matrix(mission.controller.lqr_R if R is None else R, 3, "R", positive=True)
    t0 = time.perf_counter()
    A, Bbar, G = averaged_model(mission, q, gamma_bar, inertia)
    K, S = lqr_gain(A, Bbar, W, R, backend)
    dt = time.perf_counter() - t0
    poles = np.linalg.eigvals(A - Bbar @ K)
    J = mission.spacecraft.inertia_kgm2 if inertia is None else np.asarray(inertia, dtype=float)
    return Design(K=K, q=q, kind="lqr", gamma_bar=G, gamma_bar_variant=gamma_bar, inertia_kgm2=J,
                  parameters={"W": W, "R": R, "backend": backend},
                  info={"synthesis_time_s": dt, "averaged_poles_re": poles.real.tolist(), "averaged_poles_im": poles.imag.tolist()},
                  mission=mission.name)


def design_wood_chen(mission, q=None, poles=None, *, bandwidth: float = 2.0, damping: float = 0.7,
                     inertia=None) -> Design:
    """Wood-Chen baseline (seed ch. 4.2): pole placement on the ideal-torque model (A, B).

    The gain is placed on the time-invariant model with the *ideal* torque as input, then applied
    through the weighted projection Gamma(q, t) -- the weights play no part in the synthesis, which
    is the weakness the seed points out.

    Parameters
    ----------
    q : array_like (3,), optional
        Projection weights used with the gain; default the mission's.
    poles : array_like (6,), optional
        Closed-loop poles [rad/s]; default three pairs with natural frequencies
        ``bandwidth * w0 * (1, 1.1, 1.2)`` and damping ``damping``.
    bandwidth : float
        Natural frequency of the default poles in units of the orbit rate w0.
    damping : float
        Damping ratio of the default poles, in (0, 1).
    """
    mission = load_mission(mission)
    q = mission.controller.q if q is None else check_weights(q, "q")
    J = mission.spacecraft.inertia_kgm2 if inertia is None else check_inertia(inertia, "inertia")
    w0 = mission.orbit.rate_rad_s
    if poles is None:
        if not (np.isfinite(bandwidth) and bandwidth > 0):
            raise InputError(f"bandwidth: expected a positive multiple of the orbit rate, got {bandwidth}",
                             "bandwidth")
        if not (0 < damping < 1):
            raise InputError(f"damping: expected a damping ratio in (0, 1), got {damping}", "damping")
        wn = bandwidth * w0 * np.array([1.0, 1.1, 1.2])
        wd = wn * np.sqrt(1 - damping ** 2)
        poles = np.concatenate([-damping * wn + 1j * wd, -damping * wn - 1j * wd])
    poles = np.asarray(poles, dtype=complex)
    if poles.shape != (6,) or not np.all(np.isfinite(poles)) or np.any(poles.real >= 0):
        raise InputError(f"poles: expected 6 finite poles with negative real parts, got {poles.tolist()}",
                         "poles")
    A, B, _ = linear_matrices(J, w0)
    t0 = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        # the YT algorithm warns when its robustness iteration has not converged; the poles are
        # still placed (checked below), so keep the message as a diagnostic
        warnings.simplefilter("always")
        res = scipy.signal.place_poles(A, B, poles, maxiter=100)
    dt = time.perf_counter() - t0
    placed = np.sort_complex(np.linalg.eigvals(A - B @ np.real(res.gain_matrix)))
    if not np.allclose(placed, np.sort_complex(poles), rtol=1e-6, atol=1e-9 * w0):
        raise SolverFailure(f"pole placement failed: placed {placed}, wanted {poles}", "failed",
                            "scipy.signal.place_poles")
    K = np.real_if_close(res.gain_matrix)
    return Design(K=np.real(K), q=q, kind="wood-chen", inertia_kgm2=J,
                  parameters={"poles_re": poles.real.tolist(), "poles_im": poles.imag.tolist(),
                              "bandwidth": bandwidth, "damping": damping},
                  info={"synthesis_time_s": dt, "warnings": [str(w.message) for w in caught]},
                  mission=mission.name)


def iterate_q1(mission, *, candidates=None, gamma_bar: str = "corrected", orbits: float = 8.0,
               residual_dipole_Am2=None, objective: str = "roll_yaw", improvement_tol: float = 0.05,
               q1_start: float = 1.0, max_iter: int = 10, W=None, R=None) -> tuple[Design, list[dict]]:
    """The seed's iterative choice of q1 (ch. 5.2.1), with q2 = q3 = 1.

    Design K with the current q1; simulate the true periodic loop with K and every candidate q1
    in Gamma(q, t); pick the smallest candidate whose objective is within ``improvement_tol``
    (relative) of the best one (the seed: "larger values bring no significant improvement");
    redesign with it; stop when the chosen q1 equals the one the gain was designed with.

    Parameters
    ----------
    candidates : sequence of float, optional
        Values of q1 to try (default 1, 2, ..., 20).
    objective : {"roll_yaw", "roll", "settling"}
        ``"roll_yaw"``: sum of the steady roll and yaw amplitudes [deg]; ``"roll"``: steady roll;
        ``"settling"``: settling time in orbits. A diverging loop scores +inf.
    residual_dipole_Am2 : array_like (3,), optional
        Disturbance of the evaluation runs; default the mission's residual dipole.

    Returns
    -------
    design : Design
        The final design (q1 of the fixed point, or of the last iteration).
    history : list of dict
        One entry per iteration: designed q1, objective per candidate, chosen q1.
    """
    from ..simulation.linear import simulate_linear  # lazy: simulate sits beside design

    mission = load_mission(mission)
    if objective not in ("roll_yaw", "roll", "settling"):
        raise InputError(f"objective: expected 'roll_yaw', 'roll' or 'settling', got {objective!r}",
                         "objective")
    cands = np.arange(1.0, 21.0) if candidates is None else np.asarray(candidates, dtype=float)
    if cands.ndim != 1 or cands.size == 0 or np.any(~np.isfinite(cands)) or np.any(cands <= 0):
        raise InputError("candidates: expected a non-empty list of positive q1 values", "candidates")
    rd = mission.spacecraft.residual_dipole_Am2 if residual_dipole_Am2 is None else residual_dipole_Am2

    def score(sim):
        if sim.diverged:
            return np.inf
        a = sim.steady_amplitude_deg
        if objective == "roll_yaw":
            return float(a[0] + a[2])
        if objective == "roll":
            return float(a[0])
        return float(sim.settling_orbits)

    q1 = float(q1_start)
    history = []
    design = None
    for _ in range(max_iter):
        design = design_lqr(mission, q=(q1, 1.0, 1.0), gamma_bar=gamma_bar, W=W, R=R)
        scores = []
        for c in cands:
            sim = simulate_linear(mission, design.with_q((c, 1.0, 1.0)), orbits=orbits,
                                  residual_dipole_Am2=rd)
            scores.append(score(sim))
        scores = np.array(scores)
        best = np.min(scores)
        ok = scores <= best * (1 + improvement_tol) if np.isfinite(best) else np.isfinite(scores)
        chosen = float(cands[np.argmax(ok)]) if np.any(ok) else q1
        history.append({"designed_q1": q1, "candidates": cands.tolist(), "scores": scores.tolist(),
                        "chosen_q1": chosen})
        if chosen == q1:
            break
        q1 = chosen
    return design, history
