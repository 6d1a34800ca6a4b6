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


def _corrected(d, xi0=96.0, scale=0.3, seed=3):
    """``d`` with random cross-track corrections (``scale`` of each column's mean gain)."""
    rng = np.random.default_rng(seed)
    L = scale * rng.standard_normal(d.gains.shape) * np.abs(d.gains).mean(axis=(0, 1))
    return replace(d, cross_track_gains=L, cross_track_xi_deg=xi0)


@pytest.mark.parametrize("xi", [84.0, 86.0, 88.0, 89.0, 90.0, 91.0, 93.0, 96.0, 101.5])
def test_switched_corrections_read_the_mirrored_offset(goce, xi):
    """In the dipole of ``xi`` a gain switched at 90 deg reads ``-|cot xi| - cot xi0`` (the
    offset of the field it acts in, ``xi`` or its mirror ``180 - xi``): ``|cot 96| - |cot xi|``,
    0 at 96 and 84, largest at 90."""
    f = _dipole(goce, xi)
    s = cross_track_offset(f, 0.0, 96.0, 90.0)
    c = 1.0 / np.tan(np.radians([96.0, xi]))
    assert float(s) == pytest.approx(abs(c[0]) - abs(c[1]), abs=1e-15)
    if xi > 90.0:           # off: the plain offset, bit for bit (0 in the reference dipole)
        assert float(s) == float(cross_track_offset(f, 0.0, 96.0))


def test_corrected_switched_loop_matches_the_mirror_field(goce, shipped):
    """With corrections the switched loop at 88 deg is the plain corrected loop at 92 deg
    (continuous and 1 s sampled-data radii, linear response); corrections read with the plain
    offset (cot 88 - cot 96, twice the mirrored one) would give another loop."""
    d = _corrected(replace(shipped, schedule="orbit"))
    dm = replace(d, mirror_xi_deg=90.0)
    V = goce.spacecraft.inertia_box.vertices()[[0, 5, 17]]
    a = rm.PeriodicLoop(goce, dm, field=_dipole(goce, 88.0), inertias=V)
    b = rm.PeriodicLoop(goce, d, field=_dipole(goce, 92.0), inertias=V)
    np.testing.assert_allclose(a.cross_track(0.0), b.cross_track(0.0), rtol=1e-12)
    np.testing.assert_allclose(a.spectral_radius(), b.spectral_radius(), rtol=1e-6)
    np.testing.assert_allclose(a.spectral_radius(sample_time_s=1.0),
                               b.spectral_radius(sample_time_s=1.0), rtol=1e-6)
    # the same corrections read with the plain offset (cot 88 - cot 96 = 2 x the mirrored
    # one, as 2 L with the mirrored offset) act otherwise
    wrong = replace(dm, cross_track_gains=2.0 * d.cross_track_gains)
    T = goce.orbit.period_s
    kw = dict(orbits=1.0, residual_dipole_Am2=0.0, inertia=V[1], steps_per_orbit=960,
              output_per_orbit=96)
    ra = simulate_linear(goce, dm, field=_dipole(goce, 88.0), **kw)
    rb = simulate_linear(goce, d, field=_dipole(goce, 92.0), t0_s=T / 2, **kw)
    np.testing.assert_allclose(ra.x, rb.x, rtol=0, atol=1e-9 * np.max(np.abs(rb.x)))
    rw = simulate_linear(goce, wrong, field=_dipole(goce, 88.0), **kw)
    assert np.max(np.abs(rw.x - rb.x)) > 1e-3 * np.max(np.abs(rb.x))


def test_real_field_corrections_with_the_switch(shipped):
    """Along IGRF-14 the switched gain's offset is ``-|r| - cot xi0`` with ``r`` the field's
    cross-track ratio (the offset against 90 deg): the same on both sides of the switch, so
    the corrected gain does not jump where the switch does."""
    m = rm.load_mission("goce", field="igrf")
    fld = field_for(m)
    d = replace(_corrected(shipped), mirror_xi_deg=90.0)
    lp = rm.PeriodicLoop(m, d, field=fld)
    t = np.arange(0.0, 86400.0, 300.0)
    r = cross_track_offset(fld, t, 90.0)
    s = lp.cross_track(t)
    np.testing.assert_allclose(s, -np.abs(r) + abs(1.0 / np.tan(np.radians(96.0))),
                               rtol=0, atol=1e-12)
    k = lp.phase_index(t)
    np.testing.assert_allclose(lp.gain(t), d.gains[k] + s[:, None, None] * d.cross_track_gains[k],
                               rtol=1e-14, atol=0)
    assert 0 < lp.mirrored(t).sum() < t.size
