"""PeriodicLoop: the one builder of the true periodic loop, checked by independent routes."""

import warnings

import control
import numpy as np
import pytest

import robustmag as rm
from _gains import modulated_gain  # tests/model/_gains.py
from robustmag.certify import satellite
from robustmag.model.allocation import weighted_projection
from robustmag.model.averaging import gamma_bar_closed_form
from robustmag.model.dynamics import linear_matrices
from robustmag.model.loop import skew
from robustmag.simulation.linear import simulate_linear, steady_state

N_PHASES = 8


@pytest.fixture(scope="module")
def periodic(goce, lqr):
    """An orbit-phase-scheduled gain: the LQR gain modulated by +-30 % over 8 phases."""
    return modulated_gain(lqr, N_PHASES, 0.3)


def test_closed_loop_matrix_is_the_formula(goce, lqr):
    J = goce.spacecraft.inertia_box.vertices()[:3]
    loop = rm.PeriodicLoop(goce, lqr, inertias=J)
    t = np.array([0.0, 1234.5, 4000.0])
    A, B, _ = linear_matrices(J, goce.orbit.rate_rad_s)
    b = rm.field_orbit(t, goce.orbit.rate_rad_s, goce.orbit.field_strength_T, goce.orbit.xi_deg)
    ref = A[:, None] - B[:, None] @ (weighted_projection(lqr.q, b) @ lqr.K)[None]
    assert np.allclose(loop.closed_loop(t), ref, rtol=0, atol=1e-15 * np.abs(ref).max())
    assert np.allclose(loop.closed_loop(1234.5), ref[:, 1], rtol=0, atol=1e-15 * np.abs(ref).max())


def test_periodic_gain_certify_simulate_steady_state_agree(goce, periodic):
    # the same periodic gain through the Floquet route, the RK4 one-orbit map, the certificate,
    # the steady state and a long simulation
    loop = rm.PeriodicLoop(goce, periodic)
    assert loop.periodic and loop.phases == N_PHASES
    info = loop.multipliers(rtol=1e-10)
    assert info.steps % N_PHASES == 0                       # no step straddles a gain switch
    Phi, _ = loop.one_orbit_map(1000)
    rho_rk4 = np.max(np.abs(np.linalg.eigvals(Phi)))[()]
    assert abs(info.spectral_radius - rho_rk4) <= 1e-6 * info.spectral_radius
    # the modulation matters: the constant gain has another radius
    const = rm.PeriodicLoop(goce, periodic.gains[0], q=periodic.q).spectral_radius()
    assert abs(const - info.spectral_radius) > 1e-3
    cert = rm.certify(goce, periodic, samples=0, vertices=False, search=False)
    assert abs(cert.nominal_rho - info.spectral_radius) <= 1e-6
    assert cert.inputs["gain_phases"] == N_PHASES
    ss = steady_state(goce, periodic, steps_per_orbit=1000)
    assert abs(ss.rho - rho_rk4) <= 1e-12
    sim = simulate_linear(goce, periodic, orbits=20, steps_per_orbit=1000, output_per_orbit=1000)
    last = sim.x[-1001:]                                    # the 20th orbit, phases 0 .. T
    assert np.max(np.abs(last - ss.x)) <= 1e-9 * np.max(np.abs(ss.x))


def test_periodic_gain_against_an_ode_reference(goce, periodic):
    loop = rm.PeriodicLoop(goce, periodic)
    rho = loop.spectral_radius(rtol=1e-10)
    sol = rm.floquet_multipliers(loop.closed_loop, loop.period_s, steps=8 * N_PHASES, method="ode",
                                 segments=N_PHASES)
    assert abs(np.max(np.abs(sol)) - rho) <= 1e-8
    with pytest.raises(ValueError, match="multiple of segments"):
        rm.floquet_multipliers(loop.closed_loop, loop.period_s, steps=12, segments=N_PHASES)


def test_sampled_loop_with_periodic_gain(goce, periodic):
    loop = rm.PeriodicLoop(goce, periodic)
    n = loop.sample_count(100.0)
    # the sampled controller reads the phase at each sample: equal to a per-sample gain list
    per_sample = rm.Design(K=periodic.gains[loop.phase_index(np.arange(n) * loop.period_s / n)],
                           q=periodic.q)
    a = loop.multipliers(100.0)
    b = rm.PeriodicLoop(goce, per_sample).multipliers(100.0)
    assert np.allclose(a.multipliers, b.multipliers, atol=1e-12)
    # a fine sample time approaches the continuous loop
    fine = loop.spectral_radius(5.0)
    assert abs(fine - loop.spectral_radius()) < 5e-3


def test_dipole_input(goce, lqr):
    # a dipole gain equal to the torque gain's sampled dipole gain at t: same torque at t
    loop_t = rm.PeriodicLoop(goce, lqr)
    t = 777.0
    b = loop_t.field(t)
    Kd = skew(b) @ weighted_projection(lqr.q, b) @ lqr.K / (b @ b)
    loop_d = rm.PeriodicLoop(goce, Kd, gain_input="dipole")
    x = np.array([0.01, -0.02, 0.03, 1e-4, -2e-4, 3e-4])
    Tt, mt = loop_t.control(t, x)
    Td, md = loop_d.control(t, x)
    assert np.allclose(md, mt, rtol=1e-12) and np.allclose(Td, Tt, rtol=1e-10, atol=1e-16)
    assert np.allclose(np.cross(md, b), Td, rtol=1e-12)
    assert np.allclose(loop_d.closed_loop(t), loop_t.closed_loop(t), rtol=1e-10, atol=1e-18)


def test_averaged_model_is_the_corrected_average(goce, lqr):
    loop = rm.PeriodicLoop(goce, lqr)
    sys = loop.averaged()
    assert isinstance(sys, control.StateSpace) and sys.nstates == 6
    A, B, _ = linear_matrices(goce.spacecraft.inertia_kgm2, goce.orbit.rate_rad_s)
    ref = A - B @ gamma_bar_closed_form(lqr.q, goce.orbit.xi_deg) @ lqr.K
    assert np.allclose(sys.A, ref, rtol=1e-10, atol=1e-12 * np.abs(ref).max())
    assert np.allclose(np.sort_complex(control.poles(sys)), np.sort_complex(np.linalg.eigvals(ref)))


def test_residual_dipole_has_one_meaning(goce, lqr):
    assert np.array_equal(rm.PeriodicLoop(goce, lqr).residual_dipole_Am2,
                          goce.spacecraft.residual_dipole_Am2)
    assert np.array_equal(rm.PeriodicLoop(goce, lqr, residual_dipole_Am2=0).residual_dipole_Am2,
                          np.zeros(3))
    a = simulate_linear(goce, lqr, orbits=1)
    b = simulate_linear(goce, lqr, orbits=1, residual_dipole_Am2=goce.spacecraft.residual_dipole_Am2)
    c = steady_state(goce, lqr)
    assert np.array_equal(a.x, b.x)
    assert a.inputs["residual_dipole_Am2"] == c.inputs["residual_dipole_Am2"] == [2.0, 2.0, 2.0]
    with pytest.raises(ValueError, match="residual_dipole_Am2"):
        rm.PeriodicLoop(goce, lqr, residual_dipole_Am2=(1, 2))


def test_bare_gains_and_clear_errors(goce, lqr):
    with pytest.warns(UserWarning, match="mission's weights q"):
        loop = rm.PeriodicLoop(goce, lqr.K)
    assert np.array_equal(loop.q, goce.controller.q)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        loop = rm.PeriodicLoop(goce, lqr.K, q=lqr.q)
        c = rm.certify(goce, loop, samples=0, vertices=False, search=False)
    assert abs(c.nominal_rho - rm.certify(goce, lqr, samples=0, vertices=False,
                                          search=False).nominal_rho) < 1e-12
    static = control.ss([], [], [], -lqr.K)                # python-control static gain u = D x
    assert np.array_equal(rm.PeriodicLoop(goce, static, q=lqr.q).gains[0], lqr.K)
    bad_K = lqr.K.copy()
    bad_K[1, 2] = np.nan
    with pytest.raises(ValueError, match="finite"):
        rm.PeriodicLoop(goce, bad_K, q=lqr.q)
    with pytest.raises(ValueError, match=r"\(3, 6\)"):
        rm.PeriodicLoop(goce, np.ones((3, 5)), q=lqr.q)
    with pytest.raises(ValueError, match="expected a robustmag Design"):
        rm.PeriodicLoop(goce, {"K": 1})
    with pytest.raises(ValueError, match="gain_input"):
        rm.PeriodicLoop(goce, lqr, gain_input="current")
    with pytest.raises(ValueError, match="positive definite"):
        rm.PeriodicLoop(goce, lqr, inertias=-np.eye(3))
    with pytest.raises(ValueError, match="design"):
        rm.certify(goce, "lqr.json")


def test_batched_functions_match_the_loop(goce, lqr):
    V = goce.spacecraft.inertia_box.vertices()[:4]
    a = satellite.continuous_multipliers(goce, lqr, V, steps=128)
    b = rm.PeriodicLoop(goce, lqr, inertias=V).multipliers(steps=128)
    assert np.array_equal(a.multipliers, b.multipliers)
    assert "PeriodicLoop(mission='goce'" in repr(rm.PeriodicLoop(goce, lqr)) and len(repr(b)) < 2000


def test_exact_zoh_maps_equal_the_integrated_ones(goce, periodic):
    # closed-form one-sample maps (one 15x15 exponential per inertia) against the generic lifted
    # integrator (Magnus-6, fine sub-steps) of the same sampled loop
    from robustmag.periodic import floquet
    J = goce.spacecraft.inertia_box.vertices()[[0, 14]]
    loop = rm.PeriodicLoop(goce, periodic, inertias=J)
    F = loop.zoh_factors(300.0)
    n = loop.sample_count(300.0)
    A, B = loop.A, loop.B

    def bm(t):
        t = np.asarray(t, dtype=float)
        S = skew(loop.field(t))
        return -B @ S if t.ndim == 0 else -np.einsum("bij,mjk->bmik", B, S)

    def am(t):
        return A if np.ndim(t) == 0 else np.repeat(A[:, None], np.size(t), axis=1)

    ref = floquet.lifted_monodromy(am, bm,
                                   loop.discrete_gains(n), loop.period_s, substeps=64,
                                   method="magnus6", vectorized=True)
    assert np.max(np.abs(F - ref)) <= 1e-11 * np.max(np.abs(ref))


def test_exact_sampled_multipliers(goce, periodic, lqr):
    J = goce.spacecraft.inertia_box.vertices()[[0, 5, 14]]
    for design in (lqr, periodic):
        loop = rm.PeriodicLoop(goce, design, inertias=J)
        exact = loop.multipliers(60.0)
        assert exact.method == "exact" and exact.samples == loop.sample_count(60.0)
        quad = loop.multipliers(60.0, method="magnus6", rtol=1e-10)
        assert np.max(np.abs(exact.spectral_radius - quad.spectral_radius)) <= 1e-9
        assert np.all(exact.error_estimate < 1e-6)
        schur = loop.multipliers(60.0, eig="periodic_schur")
        assert np.allclose(schur.spectral_radius, exact.spectral_radius, rtol=1e-10)
    with pytest.raises(ValueError, match="steps"):
        loop.multipliers(60.0, steps=4)


def test_affine_factor_product_engines_agree(rng):
    from robustmag.periodic import floquet
    from robustmag.periodic.lifted import affine_factor_product
    Phi = np.eye(4) + 0.01 * rng.standard_normal((3, 4, 4))
    P = 0.1 * rng.standard_normal((3, 4, 2))
    C = 0.1 * rng.standard_normal((37, 2, 4))
    F = Phi[:, None] + P[:, None] @ C[None]
    ref = floquet.factor_product(F)
    for engine in ("numpy", "auto"):
        prod, logscale = affine_factor_product(Phi, P, C, engine=engine)
        assert np.allclose(prod * np.exp(logscale)[:, None, None], ref, rtol=1e-12,
                           atol=1e-14 * np.abs(ref).max())
    with pytest.raises(ValueError, match="expected Phi"):
        affine_factor_product(Phi, P, C[:, :, :3])
