"""Periodic LQR (robustmag.periodic.riccati) against independent routes."""

import control
import numpy as np
import pytest
import scipy.linalg

import robustmag as rm
from robustmag.errors import InputError, SolverFailure
from robustmag.periodic.floquet import monodromy
from robustmag.periodic.riccati import periodic_lqr

RNG = np.random.default_rng(7)
N_, M_ = 4, 2
A0 = RNG.normal(size=(N_, N_))
B0 = RNG.normal(size=(N_, M_))
Q0 = np.diag([1.0, 2.0, 0.5, 1.0])
R0 = np.diag([1.0, 2.0])
T = 2.0
W = 2 * np.pi / T


def rel(a, b):
    return float(np.max(np.abs(np.asarray(a) - b)) / np.max(np.abs(b)))


def test_lti_matches_care_and_control_lqr():
    res = periodic_lqr(A0, B0, Q0, R0, T, phases=8)
    X = scipy.linalg.solve_continuous_are(A0, B0, Q0, R0)
    K, _, E = control.lqr(A0, B0, Q0, R0)
    assert res.X.shape == (8, N_, N_) and res.K.shape == (8, M_, N_)
    assert np.allclose(res.times, np.arange(8) * T / 8)
    for k in range(8):
        assert rel(res.X[k], X) < 1e-6
        assert rel(res.K[k], K) < 1e-6
    assert np.allclose(np.sort(res.exponents.real), np.sort(np.asarray(E).real), rtol=1e-6)
    assert res.stable and res.spectral_radius < 1


def _rotation(t):
    """L(t): a rotation of the first two states by W t (T-periodic, orthogonal), vectorised."""
    t = np.asarray(t, dtype=float)
    L = np.broadcast_to(np.eye(N_), t.shape + (N_, N_)).copy()
    c, s = np.cos(W * t), np.sin(W * t)
    L[..., 0, 0], L[..., 0, 1], L[..., 1, 0], L[..., 1, 1] = c, -s, s, c
    return L


def _rotation_dot(t):
    t = np.asarray(t, dtype=float)
    L = np.zeros(t.shape + (N_, N_))
    c, s = np.cos(W * t), np.sin(W * t)
    L[..., 0, 0], L[..., 0, 1], L[..., 1, 0], L[..., 1, 1] = -W * s, -W * c, W * c, -W * s
    return L


# x = L(t) z: dz/dt = L^-1 (A L - dL/dt) z + L^-1 B u, cost z' L' Q L z + u' R u, hence
# X_z(t) = L(t)' X L(t) and the optimal gain K_z(t) = K L(t) (L orthogonal: L^-1 = L').
def _az(t):
    L, Ld = _rotation(t), _rotation_dot(t)
    Lt = np.swapaxes(L, -1, -2)
    return Lt @ (A0 @ L - Ld)


def _bz(t):
    return np.swapaxes(_rotation(t), -1, -2) @ B0


def _qz(t):
    L = _rotation(t)
    return np.swapaxes(L, -1, -2) @ Q0 @ L


@pytest.mark.parametrize("phases, nodes", [(1, 10), (6, 5)])
def test_lyapunov_transformed_problem_closed_form(phases, nodes):
    # one phase spanning the whole rotation needs more Gauss nodes for the gain average
    res = periodic_lqr(_az, _bz, _qz, R0, T, phases=phases, quad_nodes=nodes)
    X = scipy.linalg.solve_continuous_are(A0, B0, Q0, R0)
    K = np.linalg.solve(R0, B0.T @ X)
    h = T / phases
    for k, t in enumerate(res.times):
        L = _rotation(t)
        assert rel(res.X[k], L.T @ X @ L) < 1e-6
        # phase average of K L(t): the rotation block averages in closed form
        a, b = W * t, W * (t + h)
        cbar, sbar = (np.sin(b) - np.sin(a)) / (b - a), (np.cos(a) - np.cos(b)) / (b - a)
        Lbar = np.eye(N_)
        Lbar[:2, :2] = [[cbar, -sbar], [sbar, cbar]]
        assert rel(res.K[k], K @ Lbar) < 1e-6
    # at interior times too (the dense solution)
    for t in (0.3, 1.234, 1.9):
        L = _rotation(t)
        assert rel(res.solution(t), L.T @ X @ L) < 1e-6


def _ap(t):
    t = np.asarray(t, dtype=float)
    out = np.broadcast_to(A0, t.shape + (N_, N_)).copy()
    out[..., 0, 1] += 1.5 * np.sin(W * t)
    out[..., 2, 3] += 0.8 * np.cos(2 * W * t)
    return out


def _bp(t):
    t = np.asarray(t, dtype=float)
    return B0 * (1.0 + 0.6 * np.sin(W * t))[..., None, None]


def test_matches_hamiltonian_stable_subspace():
    """X(0) from the stable invariant subspace of the Hamiltonian monodromy (independent)."""
    res = periodic_lqr(_ap, _bp, Q0, R0, T, phases=4)
    S = lambda t: _bp(t) @ np.linalg.solve(R0, np.swapaxes(_bp(t), -1, -2))  # noqa: E731

    def ham(t):
        t = np.asarray(t, dtype=float)
        a = _ap(t)
        top = np.concatenate([a, -S(t)], axis=-1)
        bot = np.concatenate([-np.broadcast_to(Q0, a.shape), -np.swapaxes(a, -1, -2)], axis=-1)
        return np.concatenate([top, bot], axis=-2)

    M = monodromy(ham, T, steps=512, method="magnus6")
    w, V = np.linalg.eig(M)
    U = V[:, np.argsort(np.abs(w))[:N_]]
    X0 = np.real(U[N_:] @ np.linalg.inv(U[:N_]))
    assert rel(res.X[0], X0) < 1e-6


def test_riccati_residual_small_at_interior_times():
    res = periodic_lqr(_ap, _bp, Q0, R0, T, phases=4)
    d = 1e-4
    for t in (0.17, 0.71, 1.33, 1.87):
        X = res.solution(t)
        dX = (res.solution(t + d) - res.solution(t - d)) / (2 * d)
        A, B = _ap(t), _bp(t)
        rhs = -(A.T @ X + X @ A - X @ B @ np.linalg.solve(R0, B.T) @ X + Q0)
        assert np.max(np.abs(dX - rhs)) < 1e-6 * np.max(np.abs(rhs))
    # periodicity: X(T) = X(0)
    assert rel(res.solution(T - 1e-12), res.X[0]) < 1e-6


def test_closed_loop_with_piecewise_gain_is_stable():
    res = periodic_lqr(_ap, _bp, Q0, R0, T, phases=16)
    assert res.stable and np.all(res.exponents.real < 0)
    # independent check of the multipliers with the returned gains
    K = res.K

    def cl(t):
        t = np.asarray(t, dtype=float)
        k = np.mod(np.floor(t / (T / 16)).astype(int), 16)
        return _ap(t) - _bp(t) @ K[k]

    mu = rm.floquet_multipliers(cl, T, segments=16)
    assert np.isclose(np.max(np.abs(mu)), res.spectral_radius, rtol=1e-6)
    assert np.allclose(np.exp(res.exponents * T), res.multipliers, rtol=1e-8)

    # without the closed-loop multipliers: the same gains, no spectrum
    bare = periodic_lqr(_ap, _bp, Q0, R0, T, phases=16, closed_loop=False)
    assert np.array_equal(bare.K, res.K) and np.array_equal(bare.X, res.X)
    assert np.isnan(bare.spectral_radius) and bare.multipliers.size == 0
    with pytest.raises(InputError, match="closed_loop"):
        periodic_lqr(_ap, _bp, Q0, R0, T, phases=16, closed_loop="no")


def test_bad_inputs_raise_clear_errors():
    with pytest.raises(InputError, match="positive definite"):
        periodic_lqr(A0, B0, Q0, np.diag([1.0, -1.0]), T)
    with pytest.raises(InputError, match="r of shape"):
        periodic_lqr(A0, B0, Q0, np.eye(3), T)
    with pytest.raises(InputError, match="match a"):
        periodic_lqr(A0, np.ones((3, 2)), Q0, R0, T)
    with pytest.raises(InputError, match="semidefinite"):
        periodic_lqr(A0, B0, -np.eye(N_), R0, T)
    with pytest.raises(InputError, match="symmetric"):
        periodic_lqr(A0, B0, np.triu(np.ones((N_, N_))), R0, T)
    with pytest.raises(InputError, match="period"):
        periodic_lqr(A0, B0, Q0, R0, -1.0)
    with pytest.raises(InputError, match="phases"):
        periodic_lqr(A0, B0, Q0, R0, T, phases=0)
    with pytest.raises(InputError, match="not batched"):
        periodic_lqr(np.stack([A0, A0]), B0, Q0, R0, T)
    with pytest.raises(InputError, match="finite"):
        periodic_lqr(lambda t: A0 * np.nan, B0, Q0, R0, T)


def test_unstabilisable_pair_fails():
    A = np.diag([1.0, -1.0])
    B = np.array([[0.0], [1.0]])                     # the unstable mode is not controllable
    with pytest.raises(SolverFailure):
        periodic_lqr(A, B, np.eye(2), np.eye(1), 1.0, max_periods=30)


def test_public_name():
    assert rm.periodic_lqr is periodic_lqr
