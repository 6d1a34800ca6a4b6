"""Linear periodic simulation of the true loop and its metrics."""

import numpy as np
import pytest

import robustmag as rm
from robustmag.simulation.linear import simulate_linear
from robustmag.simulation.metrics import settling_orbits


@pytest.fixture(scope="module")
def thesis13(goce):
    return rm.design_lqr(goce, q=(13, 1, 1), gamma_bar="thesis")


def test_rk4_matches_solve_ivp(goce, thesis13):
    # fixed-step RK4 (2000 steps/orbit, precomputed affine maps) vs adaptive DOP853 (rtol 1e-10):
    # two independent integrators of the same periodic ODE
    a = simulate_linear(goce, thesis13, orbits=2, residual_dipole_Am2=(2, 2, 2))
    b = simulate_linear(goce, thesis13, orbits=2, residual_dipole_Am2=(2, 2, 2), method="ode", rtol=1e-10)
    assert np.max(np.abs(a.x - b.x)) < 1e-8 * np.max(np.abs(a.x))
    assert np.allclose(a.dipole_Am2, b.dipole_Am2, rtol=1e-6, atol=1e-6)


def test_saturating_path_equals_affine_path_when_unsaturated(goce, thesis13):
    a = simulate_linear(goce, thesis13, orbits=1, residual_dipole_Am2=(2, 2, 2))
    b = simulate_linear(goce, thesis13, orbits=1, residual_dipole_Am2=(2, 2, 2), saturation=True)
    assert np.max(a.peak_dipole_Am2) < 400
    assert np.allclose(a.x, b.x, rtol=1e-10, atol=1e-14)


def test_batch_equals_single(goce, thesis13):
    J = goce.spacecraft.inertia_box.sample(3, seed=1)
    batch = simulate_linear(goce, thesis13, orbits=1, inertia=J)
    one = simulate_linear(goce, thesis13, orbits=1, inertia=J[2])
    assert np.allclose(batch.item(2).x, one.x, rtol=1e-12, atol=1e-16)
    assert batch.steady_amplitude_deg.shape == (3, 3)


def test_thesis_disturbed_case_is_reproduced(goce, thesis13):
    # thesis fig. 5.8: with q1 = 13 and the 2 A m^2 residual dipole, steady roll "slightly below 2
    # deg" and yaw "about 0.7 deg". The thesis reads amplitudes off plots (one digit), and its simulator
    # details are unknown, so the check is loose: roll within [1.5, 3] deg, yaw within [0.5, 0.9].
    s = rm.simulate(goce, thesis13, orbits=10, residual_dipole_Am2=(2, 2, 2))
    roll, pitch, yaw = s.steady_amplitude_deg
    assert 1.5 < roll < 3.0 and 0.5 < yaw < 0.9 and pitch < 0.5
    assert not s.diverged and s.settling_orbits < 5


def test_products_of_inertia_give_a_static_offset(goce, thesis13):
    Jc = goce.spacecraft.inertia_box.center_kgm2
    s = simulate_linear(goce, thesis13, orbits=12, inertia=Jc, holding_torque=True, x0=np.zeros(6),
                        residual_dipole_Am2=0)
    s0 = simulate_linear(goce, thesis13, orbits=12, inertia=Jc, holding_torque=False, x0=np.zeros(6),
                         residual_dipole_Am2=0)
    assert np.max(np.abs(s0.x)) == 0.0
    assert np.max(s.steady_amplitude_deg) > 1e-3


def test_settling_definition_on_a_decay():
    T = 100.0
    t = np.linspace(0, 10 * T, 2001)
    ang = np.stack([np.exp(-t / T)] * 3, axis=-1)     # 5 % at t = 3 T
    assert settling_orbits(t, ang, T)[0] == pytest.approx(3.0, abs=0.01)


@pytest.mark.parametrize("kw,match", [
    ({"orbits": 0}, "orbits"), ({"orbits": -1}, "orbits"), ({"residual_dipole_Am2": (1, 2)}, "residual"),
    ({"inertia": np.eye(2)}, "inertia"), ({"method": "euler"}, "method"), ({"model": "exact"}, "model"),
    ({"x0": np.zeros(5)}, "x0"), ({"steps_per_orbit": 2001}, "output_per_orbit"),
])
def test_bad_simulation_input(goce, thesis13, kw, match):
    with pytest.raises(ValueError, match=match):
        rm.simulate(goce, thesis13, **kw)


# --------------------------------------------------------------------------- periodic steady state

def test_steady_state_is_the_limit_of_the_simulation(goce, thesis13):
    # independent route: a 30-orbit transient simulation (rho ~ 0.23 per orbit, so the transient
    # from x0 has decayed by 0.23^28 ~ 1e-18 in the last 2 orbits) against the direct solve
    # x*(0) = (I - Phi)^-1 c of the same RK4 maps
    from robustmag.simulation.linear import steady_state
    ss = steady_state(goce, thesis13, residual_dipole_Am2=(2, 2, 2), steps_per_orbit=2000)
    sim = simulate_linear(goce, thesis13, orbits=30, residual_dipole_Am2=(2, 2, 2), output_per_orbit=2000)
    assert ss.stable and 0 < ss.rho < 1
    assert np.allclose(ss.amplitude_deg, sim.steady_amplitude_deg, rtol=1e-6, atol=1e-12)
    assert np.allclose(ss.peak_dipole_Am2, sim.steady_dipole_Am2, rtol=1e-6)
    # periodic: x*(T) = x*(0)
    assert np.allclose(ss.x[-1], ss.x[0], rtol=1e-9, atol=1e-14)
    # and the last simulated orbit follows it (sampled at the same phases)
    last = sim.x[-2001:]
    assert np.allclose(last, ss.x, rtol=1e-6, atol=1e-12 + 1e-6 * np.abs(ss.x).max())


def test_steady_state_batch_and_resolution(goce, thesis13):
    from robustmag.simulation.linear import steady_state
    J = goce.spacecraft.inertia_box.sample(3, seed=2)
    b = steady_state(goce, thesis13, inertia=J, steps_per_orbit=500)
    one = steady_state(goce, thesis13, inertia=J[1], steps_per_orbit=500)
    assert b.amplitude_deg.shape == (3, 3) and b.rho.shape == (3,)
    assert np.allclose(b.amplitude_deg[1], one.amplitude_deg, rtol=1e-12)
    fine = steady_state(goce, thesis13, inertia=J, steps_per_orbit=2000)
    # RK4 is 4th order: 500 steps (a 10.7 s step against modes ~100x slower) agree to ~1e-4
    assert np.allclose(b.amplitude_deg, fine.amplitude_deg, rtol=1e-3)
    # the default residual dipole is the mission's
    d = steady_state(goce, thesis13)
    e = steady_state(goce, thesis13, residual_dipole_Am2=goce.spacecraft.residual_dipole_Am2)
    assert np.array_equal(d.amplitude_deg, e.amplitude_deg)


def test_steady_state_of_an_unstable_loop_is_flagged(goce):
    from robustmag.simulation.linear import steady_state
    wc = rm.design_wood_chen(goce)          # unstable on the true loop (nominal rho ~ 1.5)
    ss = steady_state(goce, wc)
    assert not ss.stable and ss.rho > 1
    assert np.all(np.isinf(ss.amplitude_deg)) and np.all(np.isnan(ss.x))


def test_steady_state_rejects_bad_input(goce, thesis13):
    from robustmag.simulation.linear import steady_state
    with pytest.raises(rm.InputError, match="steps_per_orbit"):
        steady_state(goce, thesis13, steps_per_orbit=5)
    with pytest.raises(rm.InputError, match="residual_dipole_Am2"):
        steady_state(goce, thesis13, residual_dipole_Am2=(1, 2))
    with pytest.raises(rm.InputError, match="inertia"):
        steady_state(goce, thesis13, inertia=np.ones((2, 2)))


def test_steady_state_chunks_agree(goce, thesis13, monkeypatch):
    import robustmag.simulation.linear as lin
    J = goce.spacecraft.inertia_box.sample(5, seed=3)
    whole = lin.steady_state(goce, thesis13, inertia=J, steps_per_orbit=100)
    monkeypatch.setattr(lin, "_MAX_MAP_BYTES", 2 * 100 * 49 * 8 * 3)     # 2 inertias per chunk
    parts = lin.steady_state(goce, thesis13, inertia=J, steps_per_orbit=100)
    assert np.array_equal(whole.amplitude_deg, parts.amplitude_deg)
    assert np.array_equal(whole.rho, parts.rho)


def test_steady_state_raises_the_steps_of_a_fast_gain(goce):
    # the minimax design's fastest frozen-time eigenvalue is ~0.35 rad/s: at 500 RK4 steps per
    # orbit (10.7 s) RK4 itself would be unstable (|h lambda| = 3.7 > 2.78) and the loop would
    # look unstable. steady_state raises the steps so that h * bandwidth <= 0.5 and says so.
    from robustmag.model.loop import PeriodicLoop
    from robustmag.simulation.linear import MAX_STEP_BANDWIDTH, steady_state
    d = rm.load_design("goce-minimax")
    J = goce.spacecraft.inertia_box.vertices()[[2, 18]]
    loop = PeriodicLoop(goce, d, inertias=J)
    coarse = steady_state(goce, d, inertia=J, steps_per_orbit=500)
    n = coarse.inputs["steps_per_orbit"]
    assert n >= loop.period_s * loop.bandwidth_rad_s() / MAX_STEP_BANDWIDTH and n % 48 == 0
    assert np.all(coarse.stable)
    fine = steady_state(goce, d, inertia=J, steps_per_orbit=4 * n)
    np.testing.assert_allclose(coarse.amplitude_deg, fine.amplitude_deg, rtol=1e-3)
    np.testing.assert_allclose(coarse.rho, loop.spectral_radius(), rtol=1e-3)
    # a slow gain keeps the steps it was given
    slow = steady_state(goce, rm.load_design("goce-periodic-lmi"), steps_per_orbit=480)
    assert slow.inputs["steps_per_orbit"] == 480
