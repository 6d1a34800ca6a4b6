"""Gain schedules: the orbit phase vs the phase of the measured field (``schedule="field"``)."""

import numpy as np
import pytest

import robustmag as rm
from _gains import modulated_gain  # tests/model/_gains.py
from robustmag.errors import InputError
from robustmag.model.field import DipoleField, field_phase
from robustmag.simulation.linear import simulate_linear

N_PHASES = 8


@pytest.fixture(scope="module")
def periodic(goce, lqr):
    """An orbit-phase-scheduled gain: the LQR gain modulated by +-40 % over 8 phases."""
    return modulated_gain(lqr, N_PHASES, 0.4)


def _field(goce, eta_deg, xi_deg=None):
    o = goce.orbit
    return DipoleField(o.rate_rad_s, o.field_strength_T, o.xi_deg if xi_deg is None else xi_deg,
                       eta_deg)


@pytest.mark.parametrize("xi", [20.0, 96.0, 150.0])
@pytest.mark.parametrize("eta", [0.0, 17.0, -40.0])
def test_field_phase_of_the_dipole_is_its_orbit_phase(goce, xi, eta):
    f = _field(goce, eta, xi)
    t = np.linspace(0.0, 3 * f.period_s, 1001)
    theta = np.mod(goce.orbit.rate_rad_s * t - np.deg2rad(eta), 2 * np.pi)
    d = np.angle(np.exp(1j * (field_phase(f(t)) - theta)))
    assert np.max(np.abs(d)) < 1e-12
    assert np.all((field_phase(f(t)) >= 0) & (field_phase(f(t)) < 2 * np.pi))
    # the phase origin is where the field phase is zero
    assert abs(np.angle(np.exp(1j * field_phase(f(f.phase_origin_s))))) < 1e-12


def test_field_schedule_equals_orbit_schedule_in_the_aligned_dipole(goce, periodic):
    J = goce.spacecraft.inertia_box.vertices()[:3]
    a = rm.PeriodicLoop(goce, periodic, inertias=J)
    b = rm.PeriodicLoop(goce, periodic.with_schedule("field"), inertias=J)
    assert b.schedule == "field" and b.field_scheduled and not a.field_scheduled
    t = np.arange(5370) * a.period_s / 5370
    assert np.array_equal(a.phase_index(t), b.phase_index(t))
    assert np.array_equal(a.phase_index(t, right=True), b.phase_index(t, right=True))
    ca, cb = a.multipliers(), b.multipliers()
    assert np.array_equal(ca.multipliers, cb.multipliers)
    sa, sb = a.multipliers(60.0), b.multipliers(60.0)
    assert np.array_equal(sa.multipliers, sb.multipliers)


def test_field_schedule_follows_a_shifted_field(goce, periodic):
    # with a node offset eta the whole field-scheduled loop is the eta = 0 loop shifted in time:
    # the same Floquet multipliers (continuous: started at the phase origin; sampled: the shift
    # is a whole number of samples). The orbit schedule is not: its gains no longer match the
    # field they were made for.
    J = goce.spacecraft.inertia_box.vertices()[:4]
    ns = 96
    eta = 360.0 * 5 / ns                                   # five samples
    base = rm.PeriodicLoop(goce, periodic.with_schedule("field"), inertias=J)
    shifted = rm.PeriodicLoop(goce, periodic.with_schedule("field"), inertias=J,
                              field=_field(goce, eta))
    orbit = rm.PeriodicLoop(goce, periodic, inertias=J, field=_field(goce, eta))
    r0, r1 = base.multipliers(), shifted.multipliers()
    assert np.allclose(r1.spectral_radius, r0.spectral_radius, rtol=1e-8)
    assert np.max(np.abs(orbit.multipliers().spectral_radius - r0.spectral_radius)) > 1e-3
    ts = base.period_s / ns
    s0, s1 = base.multipliers(ts), shifted.multipliers(ts)
    assert np.allclose(s1.spectral_radius, s0.spectral_radius, rtol=1e-9)
    # and a linear simulation of the shifted loop started at the shift is the base one
    kw = dict(orbits=2.0, steps_per_orbit=384, output_per_orbit=96, inertia=J[0])
    y0 = simulate_linear(goce, base, **kw)
    y1 = simulate_linear(goce, shifted, t0_s=eta / 360.0 * base.period_s, **kw)
    assert np.allclose(y1.x, y0.x, rtol=1e-7, atol=1e-12 * np.abs(y0.x).max())


def test_schedule_round_trip_and_errors(goce, periodic, tmp_path):
    d = periodic.with_schedule("field")
    assert "field-phase" in d.label and d.info["schedule_design"] == "orbit"
    assert d.with_schedule("field") is d
    p = d.save(tmp_path / "d.json")
    e = rm.load_design(p)
    assert e.schedule == "field" and np.array_equal(e.gains, d.gains)
    assert rm.Design.from_dict({k: v for k, v in periodic.to_dict().items() if k != "schedule"}).schedule == "orbit"
    with pytest.raises(InputError, match="schedule"):
        rm.Design(K=periodic.K, q=periodic.q, schedule="clock")
    with pytest.raises(InputError, match="schedule"):
        rm.PeriodicLoop(goce, periodic, schedule="sun")
    with pytest.raises(InputError, match="turns in the orbit plane"):
        rm.PeriodicLoop(goce, d, field=_field(goce, 0.0, xi_deg=0.5))

    class Wobbly:                    # a periodic field without a uniform phase
        period_s = goce.orbit.period_s
        periodic = True

        def __call__(self, t):
            return _field(goce, 0.0)(t) * (1 + 0.1 * np.cos(goce.orbit.rate_rad_s * np.asarray(t)))[..., None]

    loop = rm.PeriodicLoop(goce, d, field=Wobbly())
    with pytest.raises(InputError, match="sampled-data"):
        loop.multipliers()
    assert np.isfinite(loop.multipliers(60.0, method="magnus6").spectral_radius)


@pytest.mark.parametrize("gain_input", ["torque", "dipole"])
def test_mirrored_inclination_is_the_half_orbit_shifted_loop(goce, periodic, gain_input):
    # field(180 - xi, th) = -field(xi, th + pi): at the mirrored inclination the field-phase loop
    # with the gains shifted by half an orbit (and negated for a dipole input, whose torque
    # m x b is odd in b; the projected torque is even) is the loop at xi shifted by half an
    # orbit, so it has the same multipliers and, without the holding torque (the residual
    # dipole's torque is odd in b), the same steady amplitudes. Without the shift it is a
    # different loop.
    K = periodic.K if gain_input == "torque" else periodic.K * 2e4
    sign = 1.0 if gain_input == "torque" else -1.0
    d = rm.Design(K=K, q=periodic.q, gain_input=gain_input, schedule="field")
    shifted = rm.Design(K=sign * np.roll(K, -N_PHASES // 2, axis=0), q=periodic.q,
                        gain_input=gain_input, schedule="field")
    f, g = _field(goce, 0.0, 96.0), _field(goce, 0.0, 84.0)
    t = np.linspace(0.0, f.period_s, 257)
    assert np.allclose(g(t), -f(t + 0.5 * f.period_s), rtol=0, atol=1e-12 * f.strength_T)
    J = goce.spacecraft.inertia_box.vertices()[:3]
    a = rm.PeriodicLoop(goce, d, inertias=J, field=f, holding_torque=False)
    b = rm.PeriodicLoop(goce, shifted, inertias=J, field=g, holding_torque=False)
    c = rm.PeriodicLoop(goce, d, inertias=J, field=g, holding_torque=False)
    ma, mb, mc = (np.sort_complex(x.multipliers().multipliers) for x in (a, b, c))
    assert np.allclose(mb, ma, rtol=0, atol=1e-8 * np.abs(ma).max())
    assert not np.allclose(mc, ma, rtol=0, atol=1e-3 * np.abs(ma).max())
    if gain_input == "torque":
        sa, sb = (rm.steady_state(goce, x, steps_per_orbit=96 * N_PHASES) for x in (a, b))
        assert np.all(np.isfinite(sa.amplitude_deg))
        assert np.allclose(sb.amplitude_deg, sa.amplitude_deg, rtol=1e-8)
        assert np.allclose(sb.peak_dipole_Am2, sa.peak_dipole_Am2, rtol=1e-8)
