"""Cross-track corrections of the phase gains, ``K_k + sigma(t) L_k`` (Design.cross_track_gains)."""

import math
from dataclasses import replace

import numpy as np
import pytest
from scipy.integrate import quad

import robustmag as rm
from _gains import modulated_gain  # tests/model/_gains.py
from robustmag.errors import InputError
from robustmag.model.field import CROSS_TRACK_CLIP, DipoleField, cross_track_offset, field_for
from robustmag.simulation.linear import simulate_linear
from robustmag.simulation.nonlinear import simulate_nonlinear


class _Plain:
    """A field object that is not a DipoleField (the quadrature route)."""

    def __init__(self, field):
        self.field, self.period_s = field, field.period_s

    def __call__(self, t):
        return self.field(t)


@pytest.fixture(scope="module")
def periodic(goce, lqr):
    return modulated_gain(lqr, 8, 0.4).with_schedule("field")


@pytest.fixture(scope="module")
def corrected(goce, periodic):
    """The same phase gains with corrections 0.5 K_k (an offset of 0.2 changes the gain 10 %)."""
    return replace(periodic, cross_track_gains=0.5 * periodic.gains,
                   cross_track_xi_deg=goce.orbit.xi_deg)


def _deg(r):
    return np.degrees(r.x[..., :3])


def _dipole(goce, xi, eta=0.0):
    o = goce.orbit
    return DipoleField(o.rate_rad_s, o.field_strength_T, xi, eta)


@pytest.mark.parametrize("xi", [85.0, 96.0, 110.0])
def test_offset_of_a_dipole_closed_form_and_quadrature(goce, xi):
    f = _dipole(goce, xi, 23.0)
    t = np.linspace(0.0, 3 * f.period_s, 97) + 11.3
    exact = cross_track_offset(f, t, goce.orbit.xi_deg)
    want = 1 / math.tan(math.radians(xi)) - 1 / math.tan(math.radians(goce.orbit.xi_deg))
    assert np.all(exact == exact[0]) and abs(exact[0] - want) < 1e-15
    # the trapezoid rule over whole periods of a periodic field is exact to rounding
    assert np.max(np.abs(cross_track_offset(_Plain(f), t, goce.orbit.xi_deg) - exact)) < 1e-12


def test_offset_along_igrf_against_adaptive_quadrature(goce):
    f = field_for(goce, "igrf")
    T = f.period_s
    t = np.array([0.3 * T, 5000.0, 14 * 3600.0 + 17.0, 50000.5])
    got = cross_track_offset(f, t, goce.orbit.xi_deg)
    c0 = 1 / math.tan(math.radians(goce.orbit.xi_deg))
    for ti, g in zip(t, got):
        num = quad(lambda s: -f(np.array([s]))[0, 1], ti - T, ti, limit=400, epsabs=0)[0]
        den = quad(lambda s: float(np.sqrt(f(np.array([s]))[0, 0] ** 2
                                           + f(np.array([s]))[0, 2] ** 2 / 4)),
                   ti - T, ti, limit=400, epsabs=0)[0]
        # trapezoid on T/576 of a field smooth on the orbit scale: measured 3.5e-7
        assert abs(g - (num / den - c0)) < 1e-6
    assert np.all(np.abs(got) < CROSS_TRACK_CLIP)


def test_design_round_trip_and_label(goce, corrected, tmp_path):
    assert "cross-track" in corrected.label
    d = rm.load_design(corrected.save(tmp_path / "d.json"))
    assert np.array_equal(d.cross_track_gains, corrected.cross_track_gains)
    assert d.cross_track_xi_deg == goce.orbit.xi_deg
    loop = rm.PeriodicLoop(goce, d)
    assert loop.describe()["cross_track_xi_deg"] == goce.orbit.xi_deg
    assert "cross-track" in repr(loop)
    # a loop built from a loop (with_inertias) keeps them
    assert np.array_equal(loop.with_inertias(goce.spacecraft.inertia_box.vertices()[:2])
                          .cross_track_gains, d.cross_track_gains)


def test_bad_corrections_are_refused(goce, periodic):
    with pytest.raises(InputError, match="cross_track_gains: expected one correction per phase"):
        replace(periodic, cross_track_gains=periodic.gains[:4], cross_track_xi_deg=96.0)
    with pytest.raises(InputError, match="cross_track_xi_deg: expected the reference"):
        replace(periodic, cross_track_gains=periodic.gains, cross_track_xi_deg=None)
    with pytest.raises(InputError, match="cross_track_xi_deg: given"):
        replace(periodic, cross_track_xi_deg=96.0)
    with pytest.raises(InputError, match="time-scheduled"):
        rm.Design(K=periodic.gains, q=periodic.q, schedule="time", slots_per_orbit=8,
                  cross_track_gains=periodic.gains, cross_track_xi_deg=96.0)


def test_in_the_reference_dipole_the_corrections_do_nothing(goce, periodic, corrected):
    a = rm.PeriodicLoop(goce, periodic).spectral_radius()
    b = rm.PeriodicLoop(goce, corrected).spectral_radius()
    assert float(a) == float(b)
    ra = simulate_nonlinear(goce, periodic, orbits=1)
    rb = simulate_nonlinear(goce, corrected, orbits=1)
    assert np.array_equal(_deg(ra), _deg(rb))


def test_in_another_dipole_the_loop_is_that_of_the_corrected_gains(goce, periodic, corrected):
    """In a dipole of inclination 88 deg the offset is a constant s: the loop is the plain one
    of the phase gains K_k + s L_k (Floquet multipliers)."""
    f = _dipole(goce, 88.0)
    s = float(cross_track_offset(f, 0.0, goce.orbit.xi_deg))
    assert 0.13 < s < 0.15          # cot 88 - cot 96
    plain = replace(periodic, K=periodic.gains + s * corrected.cross_track_gains)
    ra = rm.PeriodicLoop(goce, corrected, field=f).multipliers()
    rb = rm.PeriodicLoop(goce, plain, field=f).multipliers()
    assert np.allclose(np.sort(np.abs(ra.multipliers)), np.sort(np.abs(rb.multipliers)),
                       rtol=1e-12, atol=0)
    ref = rm.PeriodicLoop(goce, periodic, field=f).spectral_radius()
    assert abs(float(ref) - float(ra.spectral_radius)) > 2e-4      # the corrections act
    # the nonlinear controller applies each sample's corrected gain
    na = simulate_nonlinear(goce, corrected, field=f, orbits=1)
    nb = simulate_nonlinear(goce, plain, field=f, orbits=1)
    nc = simulate_nonlinear(goce, periodic, field=f, orbits=1)
    assert np.array_equal(_deg(na), _deg(nb))
    assert np.max(np.abs(_deg(na) - _deg(nc))) > 1e-3


def test_along_igrf_two_integrators_and_the_nonlinear_plant_agree(goce, corrected):
    """Along IGRF-14 from orbit 9 (13.4 h, low effective inclination): the RK4 route (the gain at
    each step's midpoint) against DOP853 (the gain at every time), on the orbit schedule whose
    switches fall on step ends (a field-phase switch inside a step is a first-order local
    error of its own, the same with or without corrections)."""
    d = replace(corrected, schedule="orbit")
    f = field_for(goce, "igrf")
    x0 = 0.1 * np.asarray(goce.x0)
    t0 = 9 * goce.orbit.period_s
    kw = dict(orbits=2, field=f, t0_s=t0, x0=x0, output_per_orbit=200)
    a = simulate_linear(goce, d, **kw)
    b = simulate_linear(goce, d, method="ode", rtol=1e-10, **kw)
    scale = np.max(np.abs(_deg(a)))
    # measured 2.5e-8 deg at 2000 steps per orbit (9e-9 at 8000: the ODE's rtol)
    assert np.max(np.abs(_deg(a) - _deg(b))) < 1e-6 * scale
    plain = simulate_linear(goce, replace(d, cross_track_gains=None, cross_track_xi_deg=None),
                            **kw)
    assert np.max(np.abs(_deg(plain) - _deg(a))) > 1e-3 * scale   # they act here


def test_the_proof_refuses_corrections_that_act(goce, corrected):
    from robustmag.workflows.prove import SatelliteFamily
    other = replace(corrected, cross_track_xi_deg=100.0)
    with pytest.raises(InputError, match="cross-track corrections act in this field"):
        SatelliteFamily(goce, other, goce.controller.sample_time_s)
