"""Nonlinear simulation: rigid-body model, sampled controller, agreement with the linear loop."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

import robustmag as rm
from robustmag.design.common import Design
from robustmag.errors import InputError
from robustmag.model.allocation import weighted_projection
from robustmag.model.dynamics import dcm_orbit_to_body, euler_angle_rhs, linear_matrices
from robustmag.model.field import mission_field
from robustmag.model.loop import skew
from robustmag.simulation.linear import simulate_linear
from robustmag.simulation.nonlinear import (NonlinearPlant, dcm_from_quaternion,
                                          euler_state_from_quaternion, quaternion_from_euler,
                                          simulate_nonlinear, state_from_euler)


# numba is a declared dependency: both engines are always tested (no silent skip)
ENGINES = ("numba", "numpy")




def _rng():
    return np.random.default_rng(20100501)


# --------------------------------------------------------------------------- attitude algebra

def test_quaternion_matches_321_dcm_and_roundtrips():
    rng = _rng()
    x = np.column_stack([rng.uniform(-3, 3, 50), rng.uniform(-1.5, 1.5, 50), rng.uniform(-3, 3, 50),
                         rng.normal(0, 1e-2, (50, 3))])
    q = quaternion_from_euler(x[:, 0], x[:, 1], x[:, 2])
    np.testing.assert_allclose(np.linalg.norm(q, axis=-1), 1.0, atol=1e-15)
    C_ref = np.moveaxis(dcm_orbit_to_body(x[:, 0], x[:, 1], x[:, 2]), -1, 0)
    np.testing.assert_allclose(dcm_from_quaternion(q), C_ref, atol=1e-15)
    w0 = 1.17e-3
    quat, omega = state_from_euler(x, w0)
    np.testing.assert_allclose(euler_state_from_quaternion(quat, omega, w0), x, atol=1e-12)


def test_kinematics_keep_the_quaternion_norm(goce):
    """q . dq/dt = 0 exactly for any state (the RK4 drift is removed by the renormalisation)."""
    rng = _rng()
    J = goce.spacecraft.inertia_box.sample(8, seed=1)
    plant = NonlinearPlant(J, goce.orbit.rate_rad_s)
    S = np.vstack([rng.normal(size=(4, 8)), rng.normal(0, 0.05, (3, 8))])
    S[:4] /= np.linalg.norm(S[:4], axis=0)
    dS = plant.rhs(S, mission_field(goce, 100.0), rng.normal(0, 100, (3, 8)))
    np.testing.assert_allclose(np.sum(S[:4] * dS[:4], axis=0), 0.0, atol=1e-17)
    hist = plant.propagate(S, 0.0, 1.0, 200, field=lambda t: mission_field(goce, t),
                           dipole_Am2=np.full((3, 8), 50.0))
    np.testing.assert_allclose(np.linalg.norm(hist[:, :4], axis=1), 1.0, atol=1e-14)


def test_plant_matches_the_euler_angle_model(goce):
    """Cross-method: quaternion RK4 plant vs solve_ivp of the Euler-angle model of the thesis (eqs. 2.3-2.11)
    with gravity gradient, full inertia and a constant body torque, from a 20-30 deg attitude."""
    w0 = goce.orbit.rate_rad_s
    J = goce.spacecraft.inertia_box.vertices()[5]
    x0 = np.array([0.3, -0.4, 0.5, 1e-3, -2e-3, 5e-4])
    T = np.array([1e-4, -2e-4, 3e-4])
    sol = solve_ivp(lambda t, y: euler_angle_rhs(y, T, J, w0), (0, 1000), x0, rtol=1e-12, atol=1e-14)
    q, w = state_from_euler(x0, w0)
    plant = NonlinearPlant(J, w0)
    hist = plant.propagate(np.concatenate([q, w])[:, None], 0.0, 1.0, 1000, torque_Nm=T[:, None])
    x_end = euler_state_from_quaternion(hist[-1, :4, 0], hist[-1, 4:, 0], w0)
    d = x_end - sol.y[:, -1]
    d[:3] = (d[:3] + np.pi) % (2 * np.pi) - np.pi          # angles modulo 2 pi (roll wraps)
    # RK4 at 1 s against rates of ~1e-2 rad/s: global error ~1e-11 rad; solve_ivp rtol 1e-12
    np.testing.assert_allclose(d[:3], 0.0, atol=1e-9)
    np.testing.assert_allclose(d[3:], 0.0, atol=1e-12)


def test_torque_free_body_conserves_energy_and_inertial_momentum(goce):
    """Gravity gradient off, no field, no torque: T = 1/2 w.Jw and the inertial angular momentum
    are invariants. Spin rates of 5e-3 rad/s (nutation up to ~0.1 rad/s on GOCE's small roll
    inertia), RK4 at h = 1 s: the invariants drift by ~1e-12 over 4000 steps; tolerance 1e-10."""
    rng = _rng()
    w0 = goce.orbit.rate_rad_s
    J = goce.spacecraft.inertia_box.vertices()[[0, 7, 31]]
    plant = NonlinearPlant(J, w0, gravity_gradient=False)
    S = np.vstack([rng.normal(size=(4, 3)), rng.normal(0, 5e-3, (3, 3))])
    S[:4] /= np.linalg.norm(S[:4], axis=0)
    h, n_steps = 1.0, 4000
    hist = plant.propagate(S, 0.0, h, n_steps)
    omega = np.moveaxis(hist[:, 4:], -1, 1)                      # (t, n, 3)
    Jw = np.einsum("nij,tnj->tni", J, omega)
    energy = 0.5 * np.sum(omega * Jw, axis=-1)
    np.testing.assert_allclose(energy, np.broadcast_to(energy[0], energy.shape), rtol=1e-10)
    # inertial momentum: H_O = C^T J w in LORF; vectors fixed in inertial space obey
    # dv_O/dt = -w_OI x v_O with w_OI = [0, -w0, 0], so expm(t [w_OI x]) H_O(t) is constant
    C = dcm_from_quaternion(np.moveaxis(hist[:, :4], -1, 1))       # (t, n, 3, 3)
    H_O = np.einsum("tnji,tnj->tni", C, Jw)
    t = np.arange(n_steps + 1) * h
    c, s = np.cos(w0 * t), np.sin(w0 * t)
    # expm(t [w_OI x]) for w_OI = -w0 e_y is the rotation by -w0 t about y
    R = np.zeros((t.size, 3, 3))
    R[:, 0, 0], R[:, 0, 2], R[:, 1, 1], R[:, 2, 0], R[:, 2, 2] = c, -s, 1.0, s, c
    H_I = np.einsum("tij,tnj->tni", R, H_O)
    np.testing.assert_allclose(H_I, np.broadcast_to(H_I[0], H_I.shape),
                               atol=1e-10 * np.abs(H_I[0]).max())


def test_torque_free_closed_loop_path(goce):
    """The same invariants through simulate_nonlinear (zero gain, no gravity gradient, no
    residual dipole): energy from the reported Euler state is constant (both engines)."""
    w0 = goce.orbit.rate_rad_s
    zero = Design(K=np.zeros((3, 6)), q=np.ones(3))
    x0 = np.array([0.2, -0.1, 0.3, 2e-4, -3e-4, 1e-4])
    for engine in ENGINES:
        res = simulate_nonlinear(goce, zero, orbits=0.1, x0=x0, gravity_gradient=False,
                                 residual_dipole_Am2=0, output_per_orbit=100, engine=engine)
        quat, omega = state_from_euler(res.x, w0)
        J = goce.spacecraft.inertia_kgm2
        energy = 0.5 * np.einsum("ti,ij,tj->t", omega, J, omega)
        np.testing.assert_allclose(energy, np.full(energy.shape, energy[0]), rtol=1e-9)
        assert np.all(res.dipole_Am2 == 0)


# --------------------------------------------------------------------------- controller

def test_dipole_realises_the_weighted_projection(goce, lqr):
    """At t = 0 the control torque m x b_body equals Gamma(q, b_body) (-K x0) (thesis eq. 3.36)."""
    x0 = goce.x0
    res = simulate_nonlinear(goce, lqr, orbits=0.01, x0=x0, output_per_orbit=400,
                             saturation=False)
    C = dcm_orbit_to_body(*x0[:3])
    b_body = C @ mission_field(goce, 0.0)
    T_ref = weighted_projection(lqr.q, b_body) @ (-lqr.K @ x0)
    np.testing.assert_allclose(res.control_torque_Nm[0], T_ref, rtol=1e-12, atol=1e-18)
    np.testing.assert_allclose(res.dipole_Am2[0] @ b_body, 0.0, atol=1e-12 * np.abs(res.dipole_Am2[0]).max()
                               * np.abs(b_body).max())


@settings(max_examples=12, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(gain=st.floats(1e1, 1e5), mode=st.sampled_from(["per_axis", "norm"]),
       angle=st.floats(0.0, 0.5), seed=st.integers(0, 2 ** 16))
def test_saturation_is_never_exceeded(goce, lqr, gain, mode, angle, seed):
    rng = np.random.default_rng(seed)
    mission = goce.replace(magnetorquers=dataclasses.replace(goce.magnetorquers, saturation=mode,
                                                             m_max_Am2=np.array([50.0, 60.0, 70.0])))
    big = Design(K=gain * lqr.K, q=lqr.q)
    x0 = np.concatenate([rng.uniform(-angle, angle, 3), rng.normal(0, 1e-4, 3)])
    res = simulate_nonlinear(mission, big, orbits=0.05, x0=x0, output_per_orbit=2000,
                             residual_dipole_Am2=(2.0, 2.0, 2.0))
    m_max = mission.magnetorquers.m_max_Am2
    assert np.all(np.abs(res.dipole_Am2) <= m_max * (1 + 1e-12))
    assert np.all(res.peak_dipole_Am2 <= m_max * (1 + 1e-12))
    assert np.all(np.isfinite(res.x))
    if gain >= 1e3:
        assert res.saturation_fraction > 0


def test_noise_is_seeded_and_engine_independent(goce, lqr):
    J = goce.spacecraft.inertia_box.vertices()[:2]
    kw = dict(orbits=0.05, inertia=J, attitude_noise_rad=1e-3, rate_noise_rad_s=1e-6,
              field_noise_T=1e-7, output_per_orbit=400)
    a = simulate_nonlinear(goce, lqr, noise_seed=3, **kw)
    b = simulate_nonlinear(goce, lqr, noise_seed=3, **kw)
    c = simulate_nonlinear(goce, lqr, noise_seed=4, **kw)
    d = simulate_nonlinear(goce, lqr, noise_seed=3, engine="numpy", **kw)
    clean = simulate_nonlinear(goce, lqr, **{k: v for k, v in kw.items() if "noise" not in k})
    np.testing.assert_array_equal(a.x, b.x)
    assert not np.allclose(a.dipole_Am2, c.dipole_Am2)
    assert not np.allclose(a.dipole_Am2, clean.dipole_Am2)
    np.testing.assert_allclose(a.dipole_Am2, d.dipole_Am2, rtol=1e-9, atol=1e-9)


# --------------------------------------------------------------------------- engines and batching

def test_numba_and_numpy_engines_agree(goce, lqr):
    """The compiled kernel and the vectorised numpy scheme integrate the same equations with the
    same RK4 steps: they agree to rounding (aerodynamic torque and saturation on)."""
    sc = dataclasses.replace(goce.spacecraft, air_density_kgm3=1e-10,
                             cp_offset_m=np.array([0.1, 0.02, -0.05]))
    mission = goce.replace(spacecraft=sc)
    J = goce.spacecraft.inertia_box.vertices()[[0, 9, 30]]
    kw = dict(orbits=0.3, inertia=J, residual_dipole_Am2=(2.0, -1.0, 0.5),
              x0=np.r_[np.deg2rad([3.0, -2.0, 4.0]), 1e-4, 0, 0])
    a = simulate_nonlinear(mission, Design(K=30 * lqr.K, q=lqr.q), engine="numba", **kw)
    b = simulate_nonlinear(mission, Design(K=30 * lqr.K, q=lqr.q), engine="numpy", **kw)
    assert a.inputs["aero"] and a.saturation_fraction.max() > 0
    np.testing.assert_allclose(a.x, b.x, rtol=0, atol=1e-12)
    np.testing.assert_allclose(a.dipole_Am2, b.dipole_Am2, rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(a.peak_dipole_Am2, b.peak_dipole_Am2, rtol=1e-9)
    np.testing.assert_array_equal(a.saturation_fraction, b.saturation_fraction)


def test_batch_equals_single_runs(goce, lqr):
    J = goce.spacecraft.inertia_box.vertices()[[3, 17]]
    batch = simulate_nonlinear(goce, lqr, orbits=0.5, inertia=J, residual_dipole_Am2=(2, 2, 2))
    for k in range(2):
        one = simulate_nonlinear(goce, lqr, orbits=0.5, inertia=J[k], residual_dipole_Am2=(2, 2, 2))
        np.testing.assert_array_equal(batch.x[k], one.x)
        np.testing.assert_array_equal(batch.item(k).steady_amplitude_deg, one.steady_amplitude_deg)
    assert batch.batch_size == 2 and batch.x.shape == (2, 201, 6)


def test_one_rk4_step_per_second_is_converged(goce, lqr):
    a = simulate_nonlinear(goce, lqr, orbits=2, residual_dipole_Am2=(2, 2, 2))
    b = simulate_nonlinear(goce, lqr, orbits=2, residual_dipole_Am2=(2, 2, 2), substeps=2)
    # same ZOH sampling, half the RK4 step: the difference is the RK4 error of the 1 s step
    np.testing.assert_allclose(a.x[:, :3], b.x[:, :3], rtol=0, atol=1e-9)


def test_aerodynamic_torque(goce, lqr):
    sc = dataclasses.replace(goce.spacecraft, air_density_kgm3=2e-10, cp_offset_m=np.array([0.3, 0.0, 0.1]))
    mission = goce.replace(spacecraft=sc)
    res = simulate_nonlinear(mission, lqr, orbits=0.01, residual_dipole_Am2=0)
    x0 = goce.x0
    C = dcm_orbit_to_body(*x0[:3])
    F = 0.5 * sc.air_density_kgm3 * sc.drag_coefficient * sc.drag_area_m2 * goce.orbit.velocity_m_s ** 2
    T_ref = np.cross(sc.cp_offset_m, -F * C[:, 0])        # r_cp x F, F against the velocity
    np.testing.assert_allclose(res.disturbance_torque_Nm[0], T_ref, rtol=1e-12)
    off = simulate_nonlinear(mission, lqr, orbits=0.01, aero=False, residual_dipole_Am2=0)
    assert np.all(off.disturbance_torque_Nm == 0)
    with pytest.raises(InputError) as exc:
        simulate_nonlinear(goce, lqr, orbits=0.01, aero=True)    # GOCE ships density 0
    assert exc.value.field == "aero"


# --------------------------------------------------------------------------- against the linear loop

def test_small_angles_match_the_linear_periodic_loop(goce, lqr):
    """Diagonal inertia, 1e-3 of the mission's x0 (1e-3 deg) and a residual dipole of 2e-3 A m^2:
    the angles are ~1e-4 rad, so the nonlinear terms (relative size ~ angle) are ~1e-4; what is
    left is the zero-order hold of the 1 s controller against the continuous linear loop, a
    delay of Ts/2 = 0.5 s on closed-loop modes of up to 6e-3 rad/s, i.e. ~0.3 % of the peak.
    Tolerance 1 % of the peak of each state."""
    x0 = goce.x0 * 1e-3
    m0 = (2e-3, 2e-3, 2e-3)
    nl = simulate_nonlinear(goce, lqr, orbits=4, x0=x0, residual_dipole_Am2=m0)
    lin = simulate_linear(goce, lqr, orbits=4, x0=x0, residual_dipole_Am2=m0)
    np.testing.assert_allclose(nl.t_s, lin.t_s, rtol=1e-14)
    peak = np.abs(lin.x).max(axis=0)
    assert np.all(np.abs(nl.x - lin.x).max(axis=0) <= 1e-2 * peak)
    np.testing.assert_allclose(nl.steady_amplitude_deg, lin.steady_amplitude_deg, rtol=1e-2)


def test_products_of_inertia_give_the_predicted_offset(goce, lqr):
    """With products of inertia LORF is not an equilibrium: the holding torque
    w0^2 [4 J23, -3 J13, -J12] is missing and the loop settles with an offset. Start exactly at
    x = 0 without disturbances: a diagonal inertia stays there; with one tenth of the box centre's
    products (offset ~0.6 deg) the nonlinear mean attitude over the last orbit matches the linear
    periodic loop within 3 % (nonlinear terms ~ angle ~ 1 %) and the static offset of the
    averaged model -(A - B Gbar K)^-1 B T_bias within 5 % on roll (averaging error); at the box
    centre itself (offset ~6 deg) the nonlinear terms are ~10 %: 15 %."""
    w0 = goce.orbit.rate_rad_s
    Jc = goce.spacecraft.inertia_box.center_kgm2
    D = np.diag(np.diag(Jc))
    J = np.stack([D, D + 0.1 * (Jc - D), Jc])
    nl = simulate_nonlinear(goce, lqr, orbits=5, x0=np.zeros(6), inertia=J, residual_dipole_Am2=0)
    lin = simulate_linear(goce, lqr, orbits=5, x0=np.zeros(6), inertia=J, residual_dipole_Am2=0)
    last = nl.t_s >= nl.t_s[-1] - nl.period_s
    mean_nl = nl.x[:, last, :3].mean(axis=1)
    mean_lin = lin.x[:, last, :3].mean(axis=1)
    assert np.abs(nl.x[0]).max() == 0.0
    A, B, bias = linear_matrices(J[1], w0)
    x_ss = -np.linalg.solve(A - B @ lqr.gamma_bar @ lqr.K, B @ bias)
    np.testing.assert_allclose(mean_nl[1, 0], x_ss[0], rtol=0.05)
    roll = abs(mean_lin[1, 0])
    assert roll > np.deg2rad(0.3)
    np.testing.assert_allclose(mean_nl[1], mean_lin[1], atol=0.03 * roll)
    np.testing.assert_allclose(mean_nl[2], mean_lin[2], atol=0.15 * abs(mean_lin[2, 0]))
    assert not nl.diverged.any()


def test_30_degree_initial_error_is_handled(goce, lqr):
    """30 deg per axis: far outside the linear design's domain (this LQR amplifies roll about 8
    times, 1 deg initial errors peak at 8 deg); the run must stay finite and either converge or
    be reported as tumbled (it tumbles: tumbled, not diverged, since the state stays finite)."""
    x0 = np.r_[np.deg2rad([30.0, 30.0, 30.0]), 0.0, 0.0, 0.0]
    res = simulate_nonlinear(goce, lqr, orbits=10, x0=x0, residual_dipole_Am2=(2, 2, 2))
    assert np.all(np.isfinite(res.x)) and np.all(np.isfinite(res.dipole_Am2))
    converged = np.all(res.steady_amplitude_deg < 30.0) and np.isfinite(res.settling_orbits)
    assert converged or res.tumbled
    assert not res.diverged and res.tumbled and "TUMBLED" in repr(res)
    assert np.all(res.peak_dipole_Am2 <= goce.magnetorquers.m_max_Am2 * (1 + 1e-12))


# --------------------------------------------------------------------------- periodic and dipole gains

def _periodic(lqr, factors=(1.0, 0.6, 1.5, 0.8)):
    """A periodic torque design: the LQR gain scaled differently on each quarter orbit."""
    return Design(K=np.stack([f * lqr.K for f in factors]), q=lqr.q)


def _sample_grid(goce, per_sample=10, output_per_orbit=400):
    """Sample time with the output grid on every ``per_sample``-th sample (theta ~ 0)."""
    return goce.orbit.period_s / (output_per_orbit * per_sample)


@pytest.mark.parametrize("engine", ENGINES)
def test_equal_phase_gains_give_the_constant_design_exactly(goce, lqr, engine):
    J = goce.spacecraft.inertia_box.vertices()[[2, 21]]
    kw = dict(orbits=0.5, inertia=J, residual_dipole_Am2=(2, -1, 0.5), engine=engine,
              x0=np.r_[np.deg2rad([3.0, -2.0, 4.0]), 1e-4, 0, 0])
    const = simulate_nonlinear(goce, lqr, **kw)
    same = simulate_nonlinear(goce, Design(K=np.stack([lqr.K] * 5), q=lqr.q), **kw)
    np.testing.assert_array_equal(same.x, const.x)
    np.testing.assert_array_equal(same.dipole_Am2, const.dipole_Am2)
    assert same.inputs["gain_phases"] == 5 and const.inputs["gain_phases"] == 1


def test_periodic_gains_switch_at_the_samples_and_engines_agree(goce, lqr):
    """Every sample t_k uses the gain of phase floor(N t_k / T) mod N: with the outputs on
    samples, the control torque equals Gamma(q, b_body) (-K_phase x) there (saturation off);
    the numba and numpy engines agree to rounding."""
    design = _periodic(lqr)
    Ts = _sample_grid(goce)
    kw = dict(orbits=1.0, sample_time_s=Ts, output_per_orbit=400, saturation=False,
              residual_dipole_Am2=2.0, x0=np.r_[np.deg2rad([2.0, -1.0, 3.0]), 0, 0, 0])
    a = simulate_nonlinear(goce, design, engine="numba", **kw)
    b = simulate_nonlinear(goce, design, engine="numpy", **kw)
    np.testing.assert_allclose(a.x, b.x, rtol=0, atol=1e-12)
    np.testing.assert_allclose(a.dipole_Am2, b.dipole_Am2, rtol=1e-9, atol=1e-9)
    loop = rm.PeriodicLoop(goce, design)
    phase = loop.phase_index(np.arange(a.t_s.size) * 10 * Ts)
    assert set(phase.tolist()) == {0, 1, 2, 3}
    C = np.moveaxis(dcm_orbit_to_body(*a.x[:, :3].T), -1, 0)
    b_body = np.einsum("tij,tj->ti", C, mission_field(goce, a.t_s))
    ref = np.stack([weighted_projection(design.q, bb) @ (-design.gains[p] @ x)
                    for bb, p, x in zip(b_body, phase, a.x)])
    np.testing.assert_allclose(a.control_torque_Nm, ref, rtol=0, atol=1e-9 * np.abs(ref).max())
    # the constant LQR gain does not match: the schedule matters
    wrong = np.stack([weighted_projection(lqr.q, bb) @ (-lqr.K @ x) for bb, x in zip(b_body, a.x)])
    later = phase != 0                        # phase 0 has the LQR gain itself (factor 1)
    assert np.abs(a.control_torque_Nm - wrong)[later].max() > 0.3 * np.abs(ref[later]).max()


def test_periodic_gains_match_the_linear_periodic_loop_at_small_angles(goce, lqr):
    """The small-angle test of the constant gain, for a periodic design: the linear periodic
    loop switches the gain at the phase boundaries, the sampled controller at the first sample
    after them (a delay below Ts = 1 s): within 1 % of the peak of each state."""
    design = _periodic(lqr)
    x0 = goce.x0 * 1e-3
    m0 = (2e-3, 2e-3, 2e-3)
    nl = simulate_nonlinear(goce, design, orbits=3, x0=x0, residual_dipole_Am2=m0)
    lin = simulate_linear(goce, design, orbits=3, x0=x0, residual_dipole_Am2=m0)
    assert lin.inputs["gain_phases"] == 4
    peak = np.abs(lin.x).max(axis=0)
    assert np.all(np.abs(nl.x - lin.x).max(axis=0) <= 1e-2 * peak)
    const = simulate_nonlinear(goce, lqr, orbits=3, x0=x0, residual_dipole_Am2=m0)
    assert np.abs(const.x - lin.x).max() > 5 * np.abs(nl.x - lin.x).max()


@pytest.mark.parametrize("engine", ENGINES)
def test_dipole_gain_commands_the_dipole_directly(goce, lqr, engine):
    """gain_input="dipole": m = -K_phase x at every sample (outputs on samples, saturation off)."""
    Kd = np.stack([f * 1e5 * lqr.K / np.abs(lqr.K).max() for f in (1.0, -0.5, 2.0)])
    design = Design(K=Kd, q=np.ones(3), gain_input="dipole")
    Ts = _sample_grid(goce)
    res = simulate_nonlinear(goce, design, orbits=0.5, sample_time_s=Ts, output_per_orbit=400,
                             saturation=False, residual_dipole_Am2=0, engine=engine,
                             x0=np.r_[np.deg2rad([1.0, -1.0, 2.0]), 1e-5, 0, 0])
    phase = rm.PeriodicLoop(goce, design).phase_index(np.arange(res.t_s.size) * 10 * Ts)
    ref = -np.einsum("tij,tj->ti", Kd[phase], res.x)
    np.testing.assert_allclose(res.dipole_Am2, ref, rtol=0, atol=1e-9 * np.abs(ref).max())
    assert res.inputs["gain_input"] == "dipole"


def test_dipole_gain_equal_to_the_torque_gain_at_the_samples(goce, lqr):
    """A dipole design whose phase gains are the torque design's dipole gain
    [b]x Gamma(q, b) K / |b|^2 at the field b of each sample (one phase per sample) commands the
    same dipoles as the torque design, up to the rotation of the measured field by the attitude
    (the torque design sees b_body = C b_orbit, the frozen dipole gain b_orbit): at angles of
    ~1e-4 rad the runs agree to ~3e-5 of their peaks (tolerance 2e-4; both engines)."""
    period = goce.orbit.period_s
    N = 400
    Ts = period / N * (1 + 1e-6)                 # sample k sits just inside phase k
    t = np.arange(N) * Ts
    b = mission_field(goce, t)
    Kd = np.stack([skew(bk) @ weighted_projection(lqr.q, bk) @ lqr.K / (bk @ bk) for bk in b])
    dip = Design(K=Kd, q=lqr.q, gain_input="dipole")
    assert np.array_equal(rm.PeriodicLoop(goce, dip).phase_index(t), np.arange(N))
    kw = dict(orbits=0.5, sample_time_s=Ts, x0=goce.x0 * 1e-3, residual_dipole_Am2=2e-3)
    for engine in ENGINES:
        a = simulate_nonlinear(goce, lqr, engine=engine, **kw)
        d = simulate_nonlinear(goce, dip, engine=engine, **kw)
        assert np.abs(a.x[:, :3]).max() < 5e-4
        np.testing.assert_allclose(d.dipole_Am2, a.dipole_Am2, rtol=0,
                                   atol=2e-4 * np.abs(a.dipole_Am2).max())
        np.testing.assert_allclose(d.x, a.x, rtol=0, atol=2e-4 * np.abs(a.x).max())
        assert not np.array_equal(d.dipole_Am2, a.dipole_Am2)


def test_residual_dipole_none_is_the_missions_and_0_switches_it_off(goce, lqr):
    kw = dict(orbits=0.05, output_per_orbit=400)
    default = simulate_nonlinear(goce, lqr, **kw)
    assert default.inputs["residual_dipole_Am2"] == goce.spacecraft.residual_dipole_Am2.tolist()
    explicit = simulate_nonlinear(goce, lqr, residual_dipole_Am2=goce.spacecraft.residual_dipole_Am2,
                                  **kw)
    np.testing.assert_array_equal(default.x, explicit.x)
    off = simulate_nonlinear(goce, lqr, residual_dipole_Am2=0, **kw)
    assert off.inputs["residual_dipole_Am2"] == [0.0, 0.0, 0.0]
    assert np.all(off.disturbance_torque_Nm == 0)
    scalar = simulate_nonlinear(goce, lqr, residual_dipole_Am2=1.5, **kw)
    assert scalar.inputs["residual_dipole_Am2"] == [1.5, 1.5, 1.5]
    routed = rm.simulate(goce, lqr, model="nonlinear", **kw)
    np.testing.assert_array_equal(routed.x, default.x)


def test_short_reprs(goce, lqr):
    one = simulate_nonlinear(goce, lqr, orbits=0.05, output_per_orbit=400)
    text = repr(one)
    assert text.startswith("SimulationResult(nonlinear, 0.05 orbits, 21 samples, steady roll/pitch/yaw")
    assert "\n" not in text and "array" not in text and len(text) < 200
    batch = simulate_nonlinear(goce, lqr, orbits=0.05, inertia=goce.spacecraft.inertia_box.vertices()[:3])
    assert "batch of 3" in repr(batch) and "0 diverged" in repr(batch) and len(repr(batch)) < 200


def test_rm_simulate_routes_to_the_nonlinear_model(goce, lqr):
    res = rm.simulate(goce, lqr, orbits=0.5, model="nonlinear", residual_dipole_Am2=(2, 2, 2))
    assert res.inputs["model"] == "nonlinear" and res.x.shape == (201, 6)
    assert res.inputs["residual_dipole_Am2"] == [2.0, 2.0, 2.0]


# --------------------------------------------------------------------------- input checks

@pytest.mark.parametrize("kwargs, field", [
    ({"orbits": 0}, "orbits"), ({"orbits": -1.0}, "orbits"), ({"orbits": float("nan")}, "orbits"),
    ({"orbits": True}, "orbits"),
    ({"inertia": np.eye(2)}, "inertia"), ({"inertia": np.zeros((2, 3, 4))}, "inertia"),
    ({"inertia": -np.eye(3)}, "inertia"), ({"inertia": np.stack([np.eye(3), -np.eye(3)])}, "inertia[1]"),
    ({"sample_time_s": 0.0}, "sample_time_s"), ({"sample_time_s": 1e4}, "sample_time_s"),
    ({"substeps": 0}, "substeps"), ({"substeps": 1.5}, "substeps"),
    ({"output_per_orbit": 0}, "output_per_orbit"),
    ({"x0": np.zeros(5)}, "x0"), ({"x0": np.r_[0, np.pi / 2, 0, 0, 0, 0]}, "x0"),
    ({"residual_dipole_Am2": (1, 2)}, "residual_dipole_Am2"),
    ({"aero": "yes"}, "aero"), ({"saturation": 1}, "saturation"),
    ({"attitude_noise_rad": -1.0}, "attitude_noise_rad"), ({"noise_seed": -1}, "noise_seed"),
    ({"engine": "cuda"}, "engine"),
])
def test_bad_input_raises(goce, lqr, kwargs, field):
    with pytest.raises(InputError) as exc:
        simulate_nonlinear(goce, lqr, **{"orbits": 0.01, **kwargs})
    assert exc.value.field == field


def test_unknown_model_string_raises(goce, lqr):
    with pytest.raises(InputError) as exc:
        rm.simulate(goce, lqr, orbits=1, model="nonlinar")
    assert exc.value.field == "model"
