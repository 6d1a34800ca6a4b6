"""Linearised attitude model derived from the nonlinear one (docs/model.md)."""

import numpy as np
import pytest

import robustmag as rm
from robustmag.model.dynamics import (euler_angle_rhs, holding_torque, linear_matrices, linearize,
                                      thesis_linear_matrix)


def test_orbit_of_goce(goce):
    # docs/results/thesis_reproduction.md: w0 = 1.170e-3 rad/s, period 5370.1 s, V = 7.7548 km/s
    # (thesis table 5.1, Introzzi 2010, given to 5 digits; our value uses mu = 3.986e14 and
    # a0 = 6628 km exactly)
    assert goce.orbit.rate_rad_s == pytest.approx(1.170e-3, rel=5e-4)
    assert goce.orbit.period_s == pytest.approx(5370.1, abs=0.1)
    assert goce.orbit.velocity_m_s == pytest.approx(7754.8, abs=0.5)


def test_reduces_to_thesis_217_for_diagonal_inertia(rng):
    w0 = 1.17e-3
    for J in ([152.0, 2690.0, 2652.0], [10.0, 12.0, 15.0], *(rng.uniform(100, 3000, size=(5, 3)))):
        J = np.sort(np.asarray(J))[::-1] if J[0] + J[1] < J[2] else np.asarray(J)
        lm = linearize(np.diag(J), w0)
        assert np.allclose(lm.A, thesis_linear_matrix(J, w0), rtol=1e-12, atol=1e-18)
        assert np.allclose(lm.B[3:], np.diag(1 / np.asarray(J)), rtol=1e-14)
        assert np.allclose(lm.bias_torque, 0.0, atol=1e-20)


def test_products_of_inertia_bias_matches_closed_form(goce):
    w0 = goce.orbit.rate_rad_s
    for J in goce.spacecraft.inertia_box.vertices()[::7]:
        lm = linearize(J, w0)
        # docs/model.md (the holding torque): holding the LORF attitude needs w0^2 [4 J23, -3 J13, -J12]
        # a zero component is a difference of terms of order w0^2 |J|: its rounding (1e-22 on one
        # machine) is relative to that scale
        scale = w0 ** 2 * np.abs(J).max()
        assert np.allclose(-lm.bias_torque, holding_torque(J, w0), rtol=1e-12, atol=1e-14 * scale)


def test_linearisation_matches_finite_differences(goce):
    # complex step (exact) vs central differences of the nonlinear model at the held equilibrium
    J = goce.spacecraft.inertia_box.center_kgm2
    w0 = goce.orbit.rate_rad_s
    lm = linearize(J, w0)
    hold = -lm.bias_torque
    h = 1e-7
    fd = np.empty((6, 6))
    for k in range(6):
        e = np.zeros(6)
        e[k] = h
        fd[:, k] = (euler_angle_rhs(e, hold, J, w0) - euler_angle_rhs(-e, hold, J, w0)) / (2 * h)
    assert np.allclose(fd, lm.A, atol=1e-12)
    assert np.allclose(euler_angle_rhs(np.zeros(6), hold, J, w0), 0.0, atol=1e-20)


def test_descriptor_form_is_affine_in_inertia(goce):
    w0 = goce.orbit.rate_rad_s
    V = goce.spacecraft.inertia_box.vertices()
    J1, J2 = V[3], V[28]
    mid = linearize((J1 + J2) / 2, w0)
    a1, a2 = linearize(J1, w0), linearize(J2, w0)
    assert np.allclose(mid.A_tilde, (a1.A_tilde + a2.A_tilde) / 2, rtol=1e-10, atol=1e-16)
    assert np.allclose(mid.E @ mid.A, mid.A_tilde)


def test_batched_matrices_match_linearize(goce):
    w0 = goce.orbit.rate_rad_s
    V = goce.spacecraft.inertia_box.sample(6, seed=3)
    A, B, bias = linear_matrices(V, w0)
    for k in range(6):
        lm = linearize(V[k], w0)
        assert np.allclose(A[k], lm.A, rtol=1e-9, atol=1e-16)
        assert np.allclose(B[k], lm.B, rtol=1e-12)
        assert np.allclose(bias[k], lm.bias_torque, rtol=1e-9, atol=1e-22)


def test_goce_pitch_is_open_loop_unstable(goce):
    lm = linearize(goce.spacecraft.inertia_kgm2, goce.orbit.rate_rad_s)
    pitch = lm.A[np.ix_([1, 4], [1, 4])]
    assert np.max(np.linalg.eigvals(pitch).real) > 0


def test_field_model_components(goce):
    o = goce.orbit
    b = rm.field_orbit(np.array([0.0, o.period_s / 4]), o.rate_rad_s, o.field_strength_T, 96.0)
    s, c = np.sin(np.deg2rad(96)), np.cos(np.deg2rad(96))
    B0 = o.field_strength_T
    assert np.allclose(b[0], B0 * np.array([s, -c, 0.0]), atol=1e-15)
    assert np.allclose(b[1], B0 * np.array([0.0, -c, 2 * s]), atol=1e-15)
