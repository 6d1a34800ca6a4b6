"""The field family: per-orbit fits of the periodic dipole model along the real field."""

import math

import numpy as np
import pytest

import robustmag as rm
from robustmag.environment.igrf import igrf_coefficients
from robustmag.errors import InputError
from robustmag.model.field_family import field_family


@pytest.fixture(scope="module")
def tilted():
    return field_family("goce", days=1, model="tilted-dipole")


def test_tilted_dipole_family_spans_the_dipole_tilt(goce, tilted):
    # a dipole tilted by delta from the spin axis, seen from an orbit of inclination i (Earth
    # turning under it), gives effective inclinations within about i -/+ delta over a day:
    # delta = atan(hypot(g11, h11) / |g10|) ~ 9.2 deg in 2026 (IGRF-14)
    g, h = igrf_coefficients().at(2026.0)
    delta = math.degrees(math.atan2(math.hypot(g[1, 1], h[1, 1]), abs(g[1, 0])))
    i = goce.orbit.inclination_deg
    lo, hi = tilted.ranges["xi_deg"]
    assert lo == pytest.approx(i - delta, abs=1.0)
    assert hi == pytest.approx(i + delta, abs=1.0)
    # strength of a dipole field at the orbit radius: |m| / r^3 with B0 = sqrt(g10^2+g11^2+h11^2)
    B0 = math.sqrt(g[1, 0] ** 2 + g[1, 1] ** 2 + h[1, 1] ** 2) * 1e-9
    s = B0 * (6371.2e3 / goce.orbit.radius_m) ** 3
    assert np.all(np.abs(tilted.strength_T / s - 1) < 0.02)
    # the tilted dipole is exactly of the fitted form up to the Earth's turn within an orbit
    assert tilted.residual_rms.max() < 0.1
    assert len(tilted.xi_deg) == int(86400 // goce.orbit.period_s)


def test_family_members_are_periodic_dipoles_at_the_range_ends(tilted):
    r = tilted.ranges
    corners = tilted.fields("corners")
    assert len(corners) == 8 and all(isinstance(f, rm.DipoleField) for f in corners)
    assert {f.xi_deg for f in corners} == set(r["xi_deg"])
    assert {f.eta_deg for f in corners} == set(r["eta_deg"])
    assert len(tilted.fields("extremes")) == 7
    fits = tilted.fields("fits")
    assert len(fits) == len(tilted.xi_deg)
    # a member reproduces its fitted orbit of the real field to the fit residual
    real = rm.field_for(rm.load_mission("goce"), "tilted-dipole")
    T = fits[3].period_s
    t = tilted.orbit_starts_s[3] + np.linspace(0, T, 50, endpoint=False)
    err = np.linalg.norm(real(t) - fits[3](t), axis=-1)
    assert np.sqrt(np.mean(err ** 2)) / np.sqrt(np.mean(np.sum(real(t) ** 2, -1))) < 0.1
    assert tuple(tilted.to_dict()["ranges"]["xi_deg"]) == r["xi_deg"]


def test_igrf_family_is_wider_than_its_dipole_part(tilted):
    fam = field_family("goce", days=1)          # the mission's dipole field -> IGRF
    assert fam.model == "igrf"
    lo, hi = fam.ranges["xi_deg"]
    assert lo < tilted.ranges["xi_deg"][0] and hi > tilted.ranges["xi_deg"][1]
    assert fam.inputs["days"] == 1.0 and fam.inputs["model"] == "igrf"


@pytest.mark.parametrize("kw, field", [({"days": 0}, "days"), ({"days": 0.01}, "days"),
                                       ({"model": "dipole"}, "model")])
def test_bad_inputs(kw, field):
    with pytest.raises(InputError) as exc:
        field_family("goce", **kw)
    assert exc.value.field == field


def test_bad_member_set(tilted):
    with pytest.raises(InputError, match="which"):
        tilted.fields("all")
