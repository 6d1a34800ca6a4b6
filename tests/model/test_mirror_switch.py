"""The half-orbit mirror switch of a periodic gain (``Design.mirror_xi_deg``).

Independent route: the mirror relation of the dipole field, ``b(180 - xi, t) = -b(xi, t + T/2)``
(checked here on the field model itself), makes the switched loop at ``180 - xi`` the unswitched
loop at ``xi`` shifted by half an orbit, so its Floquet multipliers (continuous and sampled-data)
and its linear response are those of the unswitched loop in the other field."""

from dataclasses import replace

import numpy as np
import pytest

import robustmag as rm
from robustmag.errors import InputError
from robustmag.model.field import cross_track_offset, field_for
from robustmag.simulation.linear import simulate_linear


@pytest.fixture(scope="module")
def goce():
    return rm.load_mission("goce")


@pytest.fixture(scope="module")
def shipped():
    return rm.load_design("goce-joint-minimax")


def _dipole(mission, xi):
    f0 = rm.DipoleField.from_mission(mission)
    return rm.DipoleField(f0.rate_rad_s, f0.strength_T, xi, f0.eta_deg)


def test_field_mirror_relation(goce):
    T = goce.orbit.period_s
    t = np.linspace(0.0, T, 37)
    np.testing.assert_allclose(_dipole(goce, 88.0)(t), -_dipole(goce, 92.0)(t + T / 2),
                               atol=1e-15)


@pytest.mark.parametrize("schedule", ["field", "orbit"])
def test_mirrored_loop_matches_the_mirror_field(goce, shipped, schedule):
    d = replace(shipped, schedule=schedule)
    dm = replace(d, mirror_xi_deg=90.0)
    V = goce.spacecraft.inertia_box.vertices()[[0, 5, 17]]
    lo, hi = _dipole(goce, 88.0), _dipole(goce, 92.0)
    a = rm.PeriodicLoop(goce, dm, field=lo, inertias=V)
    b = rm.PeriodicLoop(goce, d, field=hi, inertias=V)
    plain = rm.PeriodicLoop(goce, d, field=lo, inertias=V)
    assert a.mirrored(0.0) and not b.mirrored(0.0)
    ra, rb, rp = a.spectral_radius(), b.spectral_radius(), plain.spectral_radius()
    np.testing.assert_allclose(ra, rb, rtol=1e-6)
    # the shipped gain grows in the 88 deg dipole unswitched (that is what the switch is for)
    assert np.all(rp > 1.2) and np.all(ra < 0.6)
    sa = a.spectral_radius(sample_time_s=1.0)
    sb = b.spectral_radius(sample_time_s=1.0)
    np.testing.assert_allclose(sa, sb, rtol=1e-6)
    # the averaged feedback sees the mirrored phases too
    np.testing.assert_allclose(a.averaged_feedback(), b.averaged_feedback(), rtol=1e-9, atol=1e-12)


def test_switch_off_above_the_inclination_is_the_plain_loop(goce, shipped):
    dm = replace(shipped, mirror_xi_deg=90.0)
    f = _dipole(goce, 96.0)
    V = goce.spacecraft.inertia_box.vertices()[:2]
    a = rm.PeriodicLoop(goce, dm, field=f, inertias=V)
    b = rm.PeriodicLoop(goce, shipped, field=f, inertias=V)
    t = np.linspace(0.0, 3 * goce.orbit.period_s, 500)
    assert not np.any(a.mirrored(t))
    np.testing.assert_array_equal(a.phase_index(t), b.phase_index(t))
    np.testing.assert_array_equal(a.spectral_radius(), b.spectral_radius())
    # exactly at the switching inclination the offset is 0: not switched
    assert not rm.PeriodicLoop(goce, dm, field=_dipole(goce, 90.0)).mirrored(0.0)


def test_linear_response_in_the_mirror_field(goce, shipped):
    dm = replace(shipped, mirror_xi_deg=90.0, schedule="orbit")
    d = replace(shipped, schedule="orbit")
    T = goce.orbit.period_s
    J = goce.spacecraft.inertia_box.vertices()[3]
    kw = dict(orbits=2.0, residual_dipole_Am2=0.0, inertia=J, steps_per_orbit=960,
              output_per_orbit=96)
    a = simulate_linear(goce, dm, field=_dipole(goce, 87.0), **kw)
    b = simulate_linear(goce, d, field=_dipole(goce, 93.0), t0_s=T / 2, **kw)
    np.testing.assert_allclose(a.x, b.x, rtol=0, atol=1e-9 * np.max(np.abs(b.x)))


def test_real_field_switch_follows_the_cross_track_offset(shipped):
    m = rm.load_mission("goce", field="igrf")
    fld = field_for(m)
    dm = replace(shipped, mirror_xi_deg=90.0)
    a = rm.PeriodicLoop(m, dm, field=fld)
    b = rm.PeriodicLoop(m, shipped, field=fld)
    t = np.arange(0.0, 86400.0, 600.0)
    on = a.mirrored(t)
    np.testing.assert_array_equal(on, cross_track_offset(fld, t, 90.0) > 0)
    assert 0 < on.sum() < on.size          # a day of IGRF-14 crosses 90 deg both ways
    np.testing.assert_array_equal(a.phase_index(t), (b.phase_index(t) + 24 * on) % 48)
    np.testing.assert_array_equal(a.gain(t), shipped.gains[a.phase_index(t)])
    assert "mirror_xi_deg" in a.describe() and "mirror" in repr(a)


def test_serialisation_round_trip(shipped, tmp_path):
    dm = replace(shipped, mirror_xi_deg=90.0)
    back = rm.Design.from_dict(dm.to_dict())
    assert back.mirror_xi_deg == 90.0 and "mirror" in back.label
    path = dm.save(tmp_path / "d.json")
    assert rm.load_design(path).mirror_xi_deg == 90.0
    assert "mirror_xi_deg" not in shipped.to_dict()


@pytest.mark.parametrize("value", [0.0, 180.0, -5.0, "x", True, float("nan")])
def test_bad_inclination(shipped, value):
    with pytest.raises(InputError, match="mirror_xi_deg"):
        replace(shipped, mirror_xi_deg=value)


def test_structures_without_a_mirror(goce, shipped):
    with pytest.raises(InputError, match="even number of phases"):
        replace(shipped, K=shipped.gains[:47], mirror_xi_deg=90.0)
    with pytest.raises(InputError, match="even number of phases"):
        replace(shipped, K=shipped.gains[0], mirror_xi_deg=90.0)
    with pytest.raises(InputError, match="torque gain"):
        replace(shipped, gain_input="dipole", mirror_xi_deg=90.0)
    with pytest.raises(InputError, match="time-scheduled"):
        replace(shipped, schedule="time", slots_per_orbit=48, mirror_xi_deg=90.0)
    # a loop built from a bare gain array has no switch
    assert rm.PeriodicLoop(goce, shipped.gains, q=shipped.q).mirror_xi_deg is None


def test_nonlinear_response_in_the_mirror_field(goce, shipped):
    """The sampled nonlinear controller schedules the mirrored phases (1 s samples)."""
    from robustmag.simulation.nonlinear import simulate_nonlinear
    dm = replace(shipped, mirror_xi_deg=90.0, schedule="orbit")
    d = replace(shipped, schedule="orbit")
    T = goce.orbit.period_s
    J = goce.spacecraft.inertia_box.vertices()[3]
    kw = dict(orbits=1.5, residual_dipole_Am2=0.0, inertia=J, sample_time_s=1.0, aero=False,
              output_per_orbit=96)
    a = simulate_nonlinear(goce, dm, field=_dipole(goce, 87.0), **kw)
    b = simulate_nonlinear(goce, d, field=_dipole(goce, 93.0), t0_s=T / 2, **kw)
    c = simulate_nonlinear(goce, d, field=_dipole(goce, 87.0), **kw)
    np.testing.assert_allclose(a.x, b.x, rtol=0, atol=1e-7 * np.max(np.abs(b.x)))
    assert np.max(np.abs(a.x - c.x)) > 1e-3 * np.max(np.abs(b.x))
