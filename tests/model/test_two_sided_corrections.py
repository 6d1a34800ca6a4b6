"""Cross-track corrections of their own on each side of the reference inclination
(``Design.cross_track_gains_negative``): the gain ``K_k + sigma L_k`` where ``sigma >= 0`` and
``K_k + sigma Ln_k`` where ``sigma < 0``. In a dipole field the offset is a constant, so the
corrected loop is the plain periodic loop of the composed gains, whose multipliers are known;
along IGRF-14 the gain is composed from the offset; files and records keep both sides."""

from dataclasses import replace

import numpy as np
import pytest

import robustmag as rm
from robustmag.errors import InputError
from robustmag.model.field import DipoleField, cross_track_offset, field_for
from robustmag.model.loop import PeriodicLoop


@pytest.fixture(scope="module")
def cubesat():
    return rm.load_mission("cubesat")


@pytest.fixture(scope="module")
def start(cubesat):
    return rm.design_periodic_lqr(cubesat, phases=12, gain_input="torque", schedule="field")


@pytest.fixture(scope="module")
def two_sided(cubesat, start):
    rng = np.random.default_rng(7)
    L = 0.8 * start.K * rng.standard_normal(start.K.shape)
    Ln = 0.8 * start.K * rng.standard_normal(start.K.shape)
    return replace(start, cross_track_gains=L, cross_track_gains_negative=Ln,
                   cross_track_xi_deg=cubesat.orbit.xi_deg)


def _dipole(mission, xi):
    f0 = DipoleField.from_mission(mission)
    return DipoleField(f0.rate_rad_s, f0.strength_T, xi, f0.eta_deg)


@pytest.mark.parametrize("dxi", [-6.0, 5.0])
def test_each_side_is_the_plain_loop_of_its_composed_gain(cubesat, two_sided, dxi):
    """Inclination above the reference: sigma = cot xi - cot xi0 < 0, the negative side acts;
    below: the positive side. The multipliers equal the plain loop's with K + sigma L(n) (the
    same computation on the same gains: 1e-12), and differ from the other side's (by 9 % and
    more: the cubesat's radii are ~1e-3)."""
    xi0 = cubesat.orbit.xi_deg
    xi = xi0 + dxi
    sig = 1 / np.tan(np.radians(xi)) - 1 / np.tan(np.radians(xi0))
    assert (sig < 0) == (dxi > 0)
    d = two_sided
    loop = PeriodicLoop(cubesat, d, field=_dipole(cubesat, xi))
    own, other = ((d.cross_track_gains_negative, d.cross_track_gains) if sig < 0
                  else (d.cross_track_gains, d.cross_track_gains_negative))
    plain = replace(d, K=d.K + sig * own, cross_track_gains=None, cross_track_gains_negative=None,
                    cross_track_xi_deg=None)
    wrong = replace(plain, K=d.K + sig * other)
    t = np.linspace(0.0, loop.period_s, 37)
    np.testing.assert_allclose(loop.gain(t), PeriodicLoop(cubesat, plain).gains[
        loop.phase_index(t)], rtol=0, atol=1e-15 * np.abs(d.K).max())
    rho = loop.spectral_radius()
    fld = _dipole(cubesat, xi)
    assert rho == pytest.approx(PeriodicLoop(cubesat, plain, field=fld).spectral_radius(),
                                rel=1e-12)
    other_rho = float(np.max(PeriodicLoop(cubesat, wrong, field=fld).spectral_radius()))
    assert abs(float(np.max(rho)) - other_rho) > 0.03 * other_rho


def test_the_gain_is_continuous_at_the_reference_and_one_sided_is_unchanged(cubesat, start,
                                                                           two_sided):
    """At the reference inclination sigma = 0 on both sides: the phase gains; Ln = L is the
    one-sided design bit for bit."""
    loop = PeriodicLoop(cubesat, two_sided)
    t = np.linspace(0.0, loop.period_s, 25)
    np.testing.assert_array_equal(loop.gain(t), start.gains[loop.phase_index(t)])
    one = replace(two_sided, cross_track_gains_negative=None)
    same = replace(one, cross_track_gains_negative=one.cross_track_gains)
    real = field_for(cubesat, "igrf")
    t = np.linspace(0.0, 3 * loop.period_s, 301)
    np.testing.assert_array_equal(PeriodicLoop(cubesat, one, field=real).gain(t),
                                  PeriodicLoop(cubesat, same, field=real).gain(t))


def test_along_igrf_the_gain_reads_the_side_of_its_offset(cubesat, two_sided):
    """Along IGRF-14 (three orbits from the epoch: the offset takes both signs) the gain is
    K_k + sigma(t) L_k or Ln_k by the sign of the package's offset at each time."""
    real = field_for(cubesat, "igrf")
    loop = PeriodicLoop(cubesat, two_sided, field=real)
    t = np.linspace(0.0, 3 * loop.period_s, 601)
    s = cross_track_offset(real, t, cubesat.orbit.xi_deg)
    assert 0.2 < np.mean(s < 0) < 0.8
    k = loop.phase_index(t)
    d = two_sided
    L = np.where((s < 0)[:, None, None], d.cross_track_gains_negative[k], d.cross_track_gains[k])
    np.testing.assert_allclose(loop.gain(t), d.K[k] + s[:, None, None] * L, rtol=1e-14, atol=0)


def test_files_and_records_keep_both_sides(cubesat, two_sided, tmp_path):
    d = two_sided
    back = rm.Design.load(d.save(tmp_path / "d.json"))
    np.testing.assert_array_equal(back.cross_track_gains_negative, d.cross_track_gains_negative)
    np.testing.assert_array_equal(back.cross_track_gains, d.cross_track_gains)
    assert "two-sided" in d.label
    loop = PeriodicLoop(cubesat, d)
    assert loop.describe()["cross_track_sides"] == 2
    assert "each side" in repr(loop)
    rec = loop.corrections_record()
    np.testing.assert_array_equal(rec["cross_track_gains_negative"], d.cross_track_gains_negative)
    assert PeriodicLoop(cubesat, replace(d, cross_track_gains_negative=None)).describe()[
        "cross_track_sides"] == 1


def test_bad_negative_corrections_are_refused(cubesat, start, two_sided):
    with pytest.raises(InputError, match="without cross_track_gains"):
        replace(start, cross_track_gains_negative=start.K)
    with pytest.raises(InputError, match="expected the shape of cross_track_gains"):
        replace(two_sided, cross_track_gains_negative=start.K[:6])
    with pytest.raises(InputError, match="cross_track_gains_negative"):
        replace(two_sided, cross_track_gains_negative=np.full(start.K.shape, np.nan))
