"""Orbits: J2 nodal drift, the orbit frame, ECEF, and the circular model against SGP4."""

import math

import numpy as np
import pytest
from sgp4.api import Satrec
from sgp4.io import compute_checksum

import robustmag as rm
from robustmag.environment.orbit import (J2, J2_RADIUS_M, SIDEREAL_YEAR_RATE_RAD_S, CircularOrbit,
                                         TLEOrbit, eci_to_ecef, orbit_for, orbit_frame,
                                         raan_from_ltan_deg, sun_synchronous_inclination_deg)
from robustmag.environment.time import gmst_rad, julian_date, parse_epoch, sun_position

MU = 3.986004418e14
EPOCH = "2026-01-01T00:00:00"


def make_tle(epoch, inclination_deg, raan_deg, mean_anomaly_deg, n_rev_day, ecc=1e-7):
    """A two-line element set (satellite 99999, no drag) built column by column."""
    d = parse_epoch(epoch)
    doy = d.timetuple().tm_yday + (d.hour * 3600 + d.minute * 60 + d.second) / 86400
    l1 = f"1 99999U 26001A   {d.year % 100:02d}{doy:012.8f}  .00000000  00000-0  00000-0 0  999"
    l2 = (f"2 99999 {inclination_deg:8.4f} {raan_deg % 360:8.4f} {f'{ecc:.7f}'[2:]} "
          f"{0.0:8.4f} {mean_anomaly_deg % 360:8.4f} {n_rev_day:11.8f}    1")
    return l1 + str(compute_checksum(l1)), l2 + str(compute_checksum(l2))


def matching_tle(orbit):
    """A near-circular TLE with the orbit's elements and SGP4's mean rate of u equal to u_dot."""
    n = orbit.arg_latitude_rate_rad_s
    for _ in range(4):
        lines = make_tle(orbit.epoch, orbit.inclination_deg, orbit.raan_deg, orbit.arg_latitude_deg,
                         n * 86400 / (2 * math.pi))
        sat = Satrec.twoline2rv(*lines)
        n *= orbit.arg_latitude_rate_rad_s / ((sat.mdot + sat.argpdot) / 60)
    return lines, sat


@pytest.fixture(scope="module")
def goce_orbit(goce):
    return CircularOrbit.from_mission(goce)


def test_sun_synchronous_inclination_and_drift():
    # Textbook value: a circular sun-synchronous orbit at 800 km has i = 98.6 deg (Wertz, SMAD)
    a = J2_RADIUS_M + 800e3
    i_ss = sun_synchronous_inclination_deg(a, MU)
    assert i_ss == pytest.approx(98.60, abs=0.01)
    # closed form cos i = -rho_dot / (1.5 n J2 (R/a)^2), computed here independently
    n = math.sqrt(MU / a ** 3)
    assert math.cos(math.radians(i_ss)) == pytest.approx(
        -SIDEREAL_YEAR_RATE_RAD_S / (1.5 * n * J2 * (J2_RADIUS_M / a) ** 2), rel=1e-12)
    o = CircularOrbit(a, i_ss, 0.0, EPOCH, MU)
    assert math.degrees(o.raan_rate_rad_s) * 86400 == pytest.approx(0.98565, abs=1e-5)
    # the node of the propagated orbit turns at that rate: normal after 10 days
    h0, h10 = o.normal(0.0), o.normal(10 * 86400.0)
    node0, node10 = (math.degrees(math.atan2(h[0], -h[1])) for h in (h0, h10))
    assert (node10 - node0) % 360 == pytest.approx(9.8565, abs=1e-4)


def test_nodal_drift_agrees_with_sgp4(goce_orbit):
    # SGP4's secular node rate adds J2^2 and J4 terms to the J2 rate (relative size ~1e-3)
    _, sat = matching_tle(goce_orbit)
    assert sat.nodedot / 60 == pytest.approx(goce_orbit.raan_rate_rad_s, rel=1e-3)
    # GOCE at 96.6 deg, a0 = 6628 km: a little faster than sun-synchronous (96.50 deg)
    assert math.degrees(goce_orbit.raan_rate_rad_s) * 86400 == pytest.approx(1.0011, abs=1e-4)
    assert sun_synchronous_inclination_deg(goce_orbit.radius_m, goce_orbit.mu_m3s2) == \
        pytest.approx(96.50, abs=0.01)


def test_j2_argument_rate_option(goce_orbit, goce):
    o = CircularOrbit.from_mission(goce, j2_argument_rate=True)
    k = J2 * (J2_RADIUS_M / o.radius_m) ** 2
    ci2 = math.cos(math.radians(o.inclination_deg)) ** 2
    assert o.arg_latitude_rate_rad_s / o.mean_motion_rad_s == pytest.approx(1 + 0.75 * k * (8 * ci2 - 2))
    assert goce_orbit.arg_latitude_rate_rad_s == goce_orbit.mean_motion_rad_s == goce.orbit.rate_rad_s
    assert goce_orbit.period_s == pytest.approx(goce.orbit.period_s, rel=1e-15)


@pytest.mark.parametrize("inclination_deg", [96.6, 51.6, 30.0])
def test_j2_rates_agree_with_sgp4_secular_rates(inclination_deg):
    # SGP4's secular rates of the node and of u = M + omega (its mdot, argpdot, nodedot) for a
    # near-circular element set, against the closed forms at SGP4's own mean radius and mu: the
    # J2 parts agree to 1 % of themselves (SGP4 adds J2^2 and J4 terms, ~1e-3 of J2)
    sat = Satrec.twoline2rv(*make_tle(EPOCH, inclination_deg, 10.0, 0.0, 16.1))
    mu, a = sat.mu * 1e9, sat.a * sat.radiusearthkm * 1e3
    n = math.sqrt(mu / a ** 3)
    o = CircularOrbit(a, inclination_deg, 10.0, EPOCH, mu, j2_argument_rate=True)
    sgp4_u = (sat.mdot + sat.argpdot) / 60
    assert (o.arg_latitude_rate_rad_s - n) == pytest.approx(sgp4_u - n, rel=0.01)
    assert o.raan_rate_rad_s == pytest.approx(sat.nodedot / 60, rel=0.01)


def _check_frame(C, r, v):
    assert np.allclose(C @ np.swapaxes(C, -1, -2), np.eye(3), atol=1e-12)
    assert np.allclose(np.linalg.det(C), 1.0, atol=1e-12)                  # right-handed
    rhat = r / np.linalg.norm(r, axis=-1, keepdims=True)
    assert np.allclose(C[..., 2, :], -rhat, atol=1e-12)                   # z toward the centre
    h = np.cross(r, v)
    assert np.all(np.sum(C[..., 1, :] * h, axis=-1) < 0)                  # y opposite the normal
    vhat = v / np.linalg.norm(v, axis=-1, keepdims=True)
    return np.sum(C[..., 0, :] * vhat, axis=-1)                           # cos(x, v)


def test_orbit_frame_is_lorf(goce_orbit, rng):
    t = rng.uniform(0, 5 * 86400, 200)
    r, v = goce_orbit.state(t)
    assert np.allclose(np.linalg.norm(r, axis=-1), goce_orbit.radius_m, rtol=1e-14)
    cos_xv = _check_frame(goce_orbit.frame(t), r, v)
    assert np.all(cos_xv > 1 - 1e-7)                # x along track (the drift tilts v by 1e-4)
    # the generic builder from (r, v) gives the same frame up to that tilt
    assert np.allclose(orbit_frame(r, v), goce_orbit.frame(t), atol=2e-4)
    # LORF of the thesis: at the ascending node x has the northward component sin i
    C0 = goce_orbit.frame(0.0)
    assert C0[0, 2] == pytest.approx(math.sin(math.radians(96.6)), abs=1e-12)


def test_velocity_is_the_derivative_of_the_position(goce_orbit, rng):
    t = rng.uniform(0, 86400, 20)
    h = 1e-2
    fd = (goce_orbit.position(t + h) - goce_orbit.position(t - h)) / (2 * h)
    assert np.allclose(goce_orbit.state(t)[1], fd, rtol=0, atol=1e-5)      # [m/s] of 7.8 km/s


def test_ecef_rotation_follows_gmst():
    jd = julian_date(EPOCH, np.array([0.0, 3600.0, 5e4]))
    R = eci_to_ecef(jd)
    assert np.allclose(R @ np.swapaxes(R, 1, 2), np.eye(3), atol=1e-14)
    x_ecef = R @ np.array([1.0, 0.0, 0.0])                  # the equinox direction, Earth-fixed
    assert np.allclose(np.mod(-np.arctan2(x_ecef[:, 1], x_ecef[:, 0]), 2 * np.pi), gmst_rad(jd))


def test_ltan_gives_the_raan_and_a_dawn_dusk_orbit(goce, goce_orbit):
    ra_sun, dec_sun = sun_position(julian_date(EPOCH))
    assert goce_orbit.raan_deg == pytest.approx((math.degrees(ra_sun) + 90.0) % 360, abs=1e-12)
    assert raan_from_ltan_deg(EPOCH, 12.0) == pytest.approx(math.degrees(ra_sun), abs=1e-12)
    sun = np.array([math.cos(dec_sun) * math.cos(ra_sun), math.cos(dec_sun) * math.sin(ra_sun),
                    math.sin(dec_sun)])
    # dawn-dusk (18 h): the orbit normal points at the Sun to within the Sun's declination
    # (-23 deg in January) plus the tilt i - 90 deg of the orbit plane
    ang = math.degrees(math.acos(goce_orbit.normal(0.0) @ sun))
    assert ang < abs(math.degrees(dec_sun)) + (96.6 - 90.0) + 0.5
    # 6 h: against the Sun; 12 h: the normal is nearly perpendicular to the Sun
    for ltan, check in ((6.0, lambda a: a > 180 - 30.5), (12.0, lambda a: abs(a - 90) < 30.5)):
        o = CircularOrbit.from_mission(goce.replace(orbit=_orbit(goce, ltan_h=ltan)))
        assert check(math.degrees(math.acos(o.normal(0.0) @ sun)))


def _orbit(mission, **changes):
    import dataclasses
    return dataclasses.replace(mission.orbit, **changes)


def test_raan_and_phase_from_the_mission(goce):
    o = CircularOrbit.from_mission(goce.replace(orbit=_orbit(goce, ltan_h=None, raan_deg=42.0,
                                                             arg_latitude_deg=90.0)))
    assert o.raan_deg == 42.0
    r = o.position(0.0)                                     # at u = 90 deg: the northernmost point
    assert r[2] == pytest.approx(o.radius_m * math.sin(math.radians(96.6)), rel=1e-14)
    none = CircularOrbit.from_mission(goce.replace(orbit=_orbit(goce, ltan_h=None)))
    assert none.raan_deg == 0.0


def test_sgp4_and_the_circular_model_agree(goce_orbit):
    # Near-circular TLE with the same elements and SGP4's mean rate of u matched to u_dot: over
    # a day the positions differ by SGP4's short-period J2 terms only -- 0.13 deg in direction
    # (bound 0.2) and -10.6..+4.3 km in radius (bound 15 km: J2 (R/a)^2 a ~ 7 km amplitude and
    # the mean-radius offset of SGP4's Brouwer elements).
    lines, _ = matching_tle(goce_orbit)
    tle = TLEOrbit(*lines, goce_orbit.epoch)
    t = np.linspace(0, 86400.0, 1500)
    r1, (r2, v2) = goce_orbit.position(t), tle.state(t)
    cosang = np.sum(r1 * r2, axis=1) / np.linalg.norm(r1, axis=1) / np.linalg.norm(r2, axis=1)
    assert np.degrees(np.arccos(np.clip(cosang, -1, 1))).max() < 0.2
    assert np.abs(np.linalg.norm(r2, axis=1) - goce_orbit.radius_m).max() < 15e3
    C2 = tle.frame(t)
    assert np.all(_check_frame(C2, r2, v2) > 0.999)
    rel = np.einsum("nij,nkj->nik", goce_orbit.frame(t), C2)
    ang = np.degrees(np.arccos(np.clip((np.trace(rel, axis1=1, axis2=2) - 1) / 2, -1, 1)))
    assert ang.max() < 0.2
    assert tle.period_s == pytest.approx(goce_orbit.period_s, rel=5e-3)


def test_orbit_for_a_tle_mission(goce):
    lines, _ = matching_tle(CircularOrbit.from_mission(goce))
    m = goce.replace(orbit=_orbit(goce, ltan_h=None, tle=lines))
    o = orbit_for(m)
    assert isinstance(o, TLEOrbit) and o.inclination_deg == pytest.approx(96.6)
    assert isinstance(orbit_for(goce), CircularOrbit)
    assert o.to_dict()["lines"] == list(lines)


def test_bad_orbits_raise():
    with pytest.raises(rm.InputError, match="radius_m"):
        CircularOrbit(1e3, 96.0, 0.0, EPOCH)
    with pytest.raises(rm.InputError, match="inclination_deg"):
        CircularOrbit(7e6, 200.0, 0.0, EPOCH)
    with pytest.raises(rm.InputError, match="raan_deg"):
        CircularOrbit(7e6, 96.0, float("nan"), EPOCH)
    with pytest.raises(rm.InputError, match="epoch"):
        CircularOrbit(7e6, 96.0, 0.0, "soon")
    with pytest.raises(rm.InputError, match="t_s"):
        CircularOrbit(7e6, 96.0, 0.0, EPOCH).position([0.0, np.inf])
    with pytest.raises(rm.MissionError, match="checksum|valid two-line"):
        l1, l2 = make_tle(EPOCH, 96.6, 10.0, 0.0, 16.0)
        TLEOrbit(l1[:-1] + str((int(l1[-1]) + 1) % 10), l2, EPOCH)
    with pytest.raises(rm.InputError, match="radius_m"):
        sun_synchronous_inclination_deg(20000e3)


def test_the_field_along_a_tle_orbit_matches_the_circular_one(goce):
    # the same IGRF-14 field seen from the two orbits, 0.13 deg and <= 11 km apart: a field
    # difference of about 3 dr / r = 0.5 % plus the horizontal gradient (bound 1 % of |b|)
    from robustmag.environment.fields import IGRFField
    lines, _ = matching_tle(CircularOrbit.from_mission(goce))
    m = goce.replace(orbit=_orbit(goce, ltan_h=None, tle=lines))
    t = np.linspace(0, 86400.0, 400)
    b_tle, b_circ = IGRFField(m)(t), IGRFField(goce)(t)
    rel = np.linalg.norm(b_tle - b_circ, axis=1) / np.linalg.norm(b_circ, axis=1)
    assert rel.max() < 0.01
    assert IGRFField(m).to_dict()["orbit"]["kind"] == "tle"
