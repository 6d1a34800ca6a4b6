"""Mission specs: loading, and a clear ValueError naming the field for every bad value."""

import dataclasses
import json
import tomllib
from pathlib import Path

import numpy as np
import pytest

import robustmag as rm
from robustmag.mission import MISSIONS_DIR, mission_from_dict


def goce_dict():
    return tomllib.loads((MISSIONS_DIR / "goce.toml").read_text())


def test_goce_values(goce):
    assert rm.shipped_missions() == ["cubesat", "goce"]
    assert goce.orbit.radius_m == pytest.approx(6628e3)
    assert np.allclose(goce.spacecraft.inertia_kgm2, np.diag([152.0, 2690.0, 2652.0]))
    box = goce.spacecraft.inertia_box
    assert box.n_params == 5 and box.vertices().shape == (32, 3, 3)
    assert box.center_kgm2[0, 1] == -23.4 and box.halfwidth_kgm2[0, 2] == 5.0
    # the thesis's diagonal design inertia lies outside its own uncertainty box
    # (docs/results/thesis_reproduction.md)
    assert not goce.spacecraft.nominal_in_box
    assert np.allclose(goce.x0, [0.01745] * 3 + [1.745e-5] * 3)
    assert np.all(goce.magnetorquers.m_max_Am2 == 400.0)


def test_load_by_path_and_errors(tmp_path):
    p = Path(MISSIONS_DIR / "goce.toml")
    assert rm.load_mission(p).digest() == rm.load_mission("goce").digest()
    with pytest.raises(rm.MissionError, match="no such file"):
        rm.load_mission("mars-orbiter")
    bad = tmp_path / "bad.toml"
    bad.write_text("[orbit\n")
    with pytest.raises(rm.MissionError, match="invalid TOML"):
        rm.load_mission(bad)


def test_samples_are_in_box_and_reproducible(goce):
    box = goce.spacecraft.inertia_box
    s1, s2 = box.sample(50, seed=7), box.sample(50, seed=7)
    assert np.array_equal(s1, s2)
    assert all(box.contains(J) for J in s1)
    assert all(np.allclose(J, J.T) for J in s1)


def _set(d, path, value):
    sec, key = path.split(".")
    d[sec][key] = value
    return d


BAD = [
    ("spacecraft.inertia_kgm2", [[152, 10, 0], [0, 2690, 0], [0, 0, 2652]], "symmetric"),
    ("spacecraft.inertia_kgm2", [[-152, 0, 0], [0, 2690, 0], [0, 0, 2652]], "positive definite"),
    ("spacecraft.inertia_kgm2", [[152, 0, 0], [0, 2690, 0], [0, 0, float("nan")]], "finite"),
    ("spacecraft.inertia_kgm2", [[1, 0, 0], [0, 1, 0], [0, 0, 5]], "triangle"),
    ("spacecraft.inertia_kgm2", [[1, 0], [0, 1]], "shape"),
    ("spacecraft.inertia_halfwidth_kgm2", [[200, 0, 0], [0, 0, 0], [0, 0, 0]], "vertex"),
    ("spacecraft.inertia_halfwidth_kgm2", [[-1, 0, 0], [0, 0, 0], [0, 0, 0]], "non-negative"),
    ("orbit.altitude_km", -250.0, "positive"),
    ("orbit.altitude_km", float("nan"), "finite"),
    ("orbit.inclination_deg", 200.0, r"\[0.0, 180.0\]"),
    ("orbit.field_dipole_Wbm", 0.0, "positive"),
    ("controller.q", [0.0, 1.0, 1.0], "positive"),
    ("controller.q", [-13.0, 1.0, 1.0], "positive"),
    ("controller.q", [13.0, 1.0], "shape"),
    ("controller.lqr_R", [0.1, 0.0, 1.0], "positive"),
    ("controller.lqr_W", [1.0, 1.0, 1.0, 1.0, 1.0, -1.0], "non-negative"),
    ("controller.attitude_goal_deg", 0.0, "positive"),
    ("controller.attitude_goal_deg", 120.0, "small attitude goal"),
    ("controller.lqr_bandwidth_w0", -3.0, "positive"),
    ("controller.q_source", "inertia rule", "unknown field"),
    ("controller.sample_time_s", 0.0, "positive"),
    ("magnetorquers.m_max_Am2", [400.0, -1.0, 400.0], "positive"),
    ("magnetorquers.saturation", "clip", "saturation"),
    ("spacecraft.residual_dipole_Am2", [2.0, "x", 2.0], "numbers"),
    ("orbit.colour", "red", "unknown field"),
]


@pytest.mark.parametrize("path,value,message", BAD, ids=[f"{p}={v}" for p, v, _ in BAD])
def test_invalid_mission_raises_naming_the_field(path, value, message):
    d = _set(goce_dict(), path, value)
    with pytest.raises(rm.MissionError, match=message) as exc:
        mission_from_dict(d)
    assert isinstance(exc.value, ValueError)
    assert exc.value.field.split(".")[0] == path.split(".")[0]
    assert path.split(".")[1] in str(exc.value) or path.split(".")[1] in exc.value.field


def test_radius_instead_of_altitude():
    d = goce_dict()
    del d["orbit"]["altitude_km"]
    d["orbit"]["radius_km"] = 6628.0
    assert mission_from_dict(d).orbit.radius_m == pytest.approx(6628e3)
    d["orbit"]["altitude_km"] = 250.0
    with pytest.raises(rm.MissionError, match="not both"):
        mission_from_dict(d)


def test_missing_section():
    d = goce_dict()
    del d["magnetorquers"]
    with pytest.raises(rm.MissionError, match="magnetorquers"):
        mission_from_dict(d)


def test_goce_keeps_its_explicit_weights(goce):
    c = goce.controller
    assert c.q_source == "mission" and np.allclose(c.q, [13, 1, 1])
    assert np.allclose(c.lqr_W, [3.1e-8, 1e-2, 1.2e-5, 1e-2, 1e-2, 1e-2])
    assert np.allclose(c.lqr_R, [0.1, 1, 1])
    assert c.attitude_goal_deg == 1.0 and c.lqr_bandwidth_w0 == 3.0          # defaults, unused


def test_weights_are_optional_and_q_follows_the_inertia():
    d = goce_dict()
    for key in ("q", "lqr_W", "lqr_R", "lmi"):
        del d["controller"][key]
    m = mission_from_dict(d)
    c = m.controller
    assert c.lqr_W is None and c.lqr_R is None
    # the inertia rule q_i = max_j J_jj / J_ii: the small roll inertia gets the large weight
    assert c.q_source == "inertia rule" and np.allclose(c.q, [2690 / 152, 1.0, 2690 / 2652])
    # replacing the spacecraft re-applies the rule; an explicit q is kept as given
    sc = dataclasses.replace(m.spacecraft, inertia_kgm2=np.diag([200.0, 300.0, 400.0]))
    assert np.allclose(m.replace(spacecraft=sc).controller.q, [2.0, 4 / 3, 1.0])
    d["controller"]["q"] = [5.0, 1.0, 1.0]
    m2 = mission_from_dict(d)
    assert m2.controller.q_source == "mission" and np.allclose(m2.controller.q, [5, 1, 1])
    assert np.allclose(m2.replace(spacecraft=sc).controller.q, [5, 1, 1])
    # the Python API: a ControllerSpec without weights gets the same defaults
    m3 = rm.Mission(name="x", orbit=m.orbit, spacecraft=m.spacecraft,
                    magnetorquers=m.magnetorquers, controller=rm.ControllerSpec())
    assert m3.controller.q_source == "inertia rule" and np.allclose(m3.controller.q, c.q)


def test_inertia_rule_q():
    from robustmag.mission import inertia_rule_q
    assert np.allclose(inertia_rule_q(np.diag([0.03, 0.035, 0.01])), [0.035 / 0.03, 1.0, 3.5])
    assert np.allclose(inertia_rule_q(np.eye(3)), [1.0, 1.0, 1.0])


# --------------------------------------------------------------------------- real orbit and field

# A published element set (the ISS, from sgp4's documentation) with valid checksums
ISS_TLE = ["1 25544U 98067A   19343.69339541  .00001764  00000-0  38792-4 0  9991",
           "2 25544  51.6439 211.2001 0007417  17.6667  85.6398 15.50103472202482"]


def test_goce_real_orbit_and_thesis_dipole(goce):
    o = goce.orbit
    assert o.inclination_deg == 96.6 and o.ltan_h == 18.0 and o.raan_deg is None
    assert o.epoch == "2026-01-01T00:00:00" and o.arg_latitude_deg == 0.0 and o.tle is None
    # the periodic model (2.14) keeps the thesis's xi = 96 deg, eta = 0 (not the inclination)
    assert o.xi_deg == 96.0 and o.eta_deg == 0.0
    assert goce.field == rm.mission.FieldSpec("dipole", 13)
    assert rm.DipoleField.from_mission(goce).xi_deg == 96.0


def test_cubesat_is_sun_synchronous_at_10_30():
    from robustmag.environment.orbit import sun_synchronous_inclination_deg
    c = rm.load_mission("cubesat")
    # 10:30 descending node = 22:30 ascending node
    assert c.orbit.ltan_h == 22.5 and c.orbit.xi_deg == c.orbit.inclination_deg
    i_ss = sun_synchronous_inclination_deg(c.orbit.radius_m, c.orbit.mu_earth_m3s2)
    assert c.orbit.inclination_deg == pytest.approx(i_ss, abs=0.05)


BAD_REAL = [
    ("orbit.epoch", "2026-02-30T00:00:00", "ISO-8601"),
    ("orbit.epoch", 2026, "ISO-8601"),
    ("orbit.epoch", "1650-01-01T00:00:00", "year"),
    ("orbit.ltan_h", 25.0, r"\[0.0, 24.0\]"),
    ("orbit.ltan_h", 24.0, r"\[0, 24\)"),
    ("orbit.ltan_h", "dusk", "number"),
    ("orbit.arg_latitude_deg", float("inf"), "finite"),
    ("orbit.tle", ["1 25544U", "2 25544"], "two-line"),
    ("orbit.tle", "1 25544U 98067A", "two lines"),
    ("orbit.tle", [1, 2], "strings"),
    ("field.model", "wmm", "expected one of"),
    ("field.degree", 14, r"\[1, 13\]"),
    ("field.degree", 2.5, "integer"),
    ("field.degree", True, "integer"),
    ("field.colour", "red", "unknown field"),
]


@pytest.mark.parametrize("path,value,message", BAD_REAL, ids=[f"{p}={v}" for p, v, _ in BAD_REAL])
def test_invalid_real_orbit_or_field_raises_naming_the_field(path, value, message):
    d = goce_dict()
    if path == "orbit.tle":
        del d["orbit"]["ltan_h"]
    d = _set(d, path, value)
    with pytest.raises(rm.MissionError, match=message) as exc:
        mission_from_dict(d)
    assert exc.value.field.split(".")[0] == path.split(".")[0]
    assert path.split(".")[1] in str(exc.value) or path.split(".")[1] in exc.value.field


def test_node_given_twice_or_with_a_tle_raises():
    d = goce_dict()
    d["orbit"]["raan_deg"] = 10.0
    with pytest.raises(rm.MissionError, match="not both") as exc:
        mission_from_dict(d)
    assert exc.value.field == "orbit.ltan_h"
    d = goce_dict()
    d["orbit"]["tle"] = ISS_TLE
    with pytest.raises(rm.MissionError, match="ltan_h") as exc:
        mission_from_dict(d)
    assert exc.value.field == "orbit.tle"
    del d["orbit"]["ltan_h"]
    d["orbit"]["arg_latitude_deg"] = 30.0
    with pytest.raises(rm.MissionError, match="arg_latitude_deg"):
        mission_from_dict(d)


def test_tle_and_raan_missions_load():
    d = goce_dict()
    del d["orbit"]["ltan_h"]
    d["orbit"]["tle"] = ISS_TLE
    m = mission_from_dict(d)
    assert m.orbit.tle == tuple(ISS_TLE)
    assert json.loads(json.dumps(m.to_dict()))["orbit"]["tle"] == ISS_TLE
    bad = list(ISS_TLE)
    bad[1] = bad[1][:-1] + "0"                                   # wrong checksum
    d["orbit"]["tle"] = bad
    with pytest.raises(rm.MissionError, match="checksum"):
        mission_from_dict(d)
    d = goce_dict()
    del d["orbit"]["ltan_h"]
    d["orbit"]["raan_deg"] = 100.0
    assert mission_from_dict(d).orbit.raan_deg == 100.0


def test_epoch_forms_are_canonical(tmp_path):
    d = goce_dict()
    d["orbit"]["epoch"] = "2026-01-01T01:00:00+01:00"
    assert mission_from_dict(d).orbit.epoch == "2026-01-01T00:00:00"
    text = (MISSIONS_DIR / "goce.toml").read_text().replace('epoch = "2026-01-01T00:00:00"',
                                                            "epoch = 2026-01-01T00:00:00Z")
    p = tmp_path / "g.toml"
    p.write_text(text)                                           # a TOML date-time value
    assert rm.load_mission(p).orbit.epoch == "2026-01-01T00:00:00"
    assert rm.load_mission(p).orbit == rm.load_mission("goce").orbit
    d = goce_dict()
    for key in ("epoch", "ltan_h", "arg_latitude_deg"):
        del d["orbit"][key]
    del d["field"]
    m = mission_from_dict(d)                                     # the defaults
    assert (m.orbit.epoch, m.orbit.ltan_h, m.orbit.raan_deg) == ("2026-01-01T00:00:00", None, None)
    assert m.field.model == "dipole" and m.field.degree == 13


def test_load_mission_field_override(goce):
    m = rm.load_mission("goce", field="igrf")
    assert m.field.model == "igrf" and m.field.degree == 13
    assert m.orbit == goce.orbit and m.digest() != goce.digest()
    assert rm.load_mission(m, field="tilted-dipole").field.model == "tilted-dipole"
    assert rm.load_mission(goce) is goce
    for bad in ("IGRF", 13, "wmm"):
        with pytest.raises(rm.MissionError, match="field") as exc:
            rm.load_mission("goce", field=bad)
        assert exc.value.field == "field.model"
    with pytest.raises(TypeError):
        rm.load_mission("goce", not_an_option=1)


def test_to_dict_and_digest_include_the_new_fields(goce):
    d = goce.to_dict()
    assert d["field"] == {"model": "dipole", "degree": 13}
    assert d["orbit"]["ltan_h"] == 18.0 and d["orbit"]["epoch"] == "2026-01-01T00:00:00"
    json.dumps(d)
    later = goce.replace(orbit=dataclasses.replace(goce.orbit, epoch="2026-06-01T00:00:00"))
    assert later.digest() != goce.digest()
    with pytest.raises(rm.MissionError, match="FieldSpec"):
        goce.replace(field={"model": "igrf"})
