"""The performance bound: the LP floor under every controller's steady max angle."""

import json

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import robustmag as rm
from robustmag.design import bound as bd
from robustmag.design.bound import performance_bound, zoh_maps
from robustmag.errors import InputError, SolverFailure, VerificationError
from robustmag.model.loop import PeriodicLoop


@pytest.fixture(scope="module")
def vertices(goce):
    return goce.spacecraft.inertia_box.vertices()


@pytest.fixture(scope="module")
def worst(vertices):
    # vertex 2 of the GOCE box: J11 = 137, J22 = 2705, J33 = 2637, J12 = -38.4, J13 = -10.5
    return vertices[2]


@pytest.fixture(scope="module")
def box_bound(goce):
    return performance_bound(goce)


def _one(goce, J, **kw):
    return performance_bound(goce, inertias=J, **kw).per_vertex[0].max_angle_deg


# --------------------------------------------------------------------------- the GOCE number

def test_goce_bound_is_about_053_deg(box_bound, vertices):
    # the probe that motivated the module found 0.526 deg (worst of the 32 vertices). 0.005 deg
    # covers its three digits and the discretisation at the default 64 steps (0.0013 deg below
    # the value at 256 steps, see test_bound_converges_as_steps_double)
    assert abs(box_bound.max_angle_deg - 0.526) < 0.005
    assert len(box_bound.per_vertex) == 32
    w = box_bound.per_vertex[box_bound.worst_index]
    np.testing.assert_array_equal(w.inertia_kgm2, vertices[2])
    # the lower J12 (-38.4 kg m^2) gives the larger yaw holding torque -J12 w0^2: yaw binds
    assert w.inertia_kgm2[0, 1] == -38.4 and w.binding_axis == "yaw"
    assert abs(w.dual_share.sum() - 1) < 1e-9
    for v in box_bound.per_vertex:
        assert v.verification["lp_state_gap_deg"] < 1e-8
        assert np.all(v.peak_dipole_Am2 <= 400 * (1 + 1e-9))
        assert np.all(v.intersample_max_deg >= v.axis_max_deg - 1e-12)
        assert np.max(v.axis_max_deg) == pytest.approx(v.max_angle_deg, abs=1e-8)
    assert box_bound.max_angle_deg == max(v.max_angle_deg for v in box_bound.per_vertex)


def test_no_shipped_design_beats_the_bound(goce, box_bound, vertices, lqr):
    bound = np.array([v.max_angle_deg for v in box_bound.per_vertex])
    from robustmag.design.files import designs_for
    shipped = list(designs_for("goce").values())
    assert len(shipped) >= 2                      # every shipped GOCE design, constant and periodic
    for design in (*shipped, lqr):
        ss = rm.steady_state(goce, design, inertia=vertices, steps_per_orbit=480)
        assert np.all(ss.stable)
        # the comparison holds only for designs within the LP's dipole limit
        assert np.all(ss.peak_dipole_Am2 <= 400)
        assert np.all(np.max(ss.amplitude_deg, axis=1) >= bound), design.label


def test_the_tuned_design_is_beaten_also_with_its_own_dipole_budget(goce, vertices):
    tuned = rm.load_design("goce-tuned")
    J = vertices[[2, 8]]
    ss = rm.steady_state(goce, tuned, inertia=J, steps_per_orbit=400)
    budget = np.max(ss.peak_dipole_Am2, axis=0)                      # ~[7, 48, 10] A m^2
    b = performance_bound(goce, dipole_limit_Am2=budget, inertias=J)
    assert np.all(np.max(ss.amplitude_deg, axis=1) >= [v.max_angle_deg for v in b.per_vertex])


# --------------------------------------------------------------------------- independent routes

def test_step_maps_match_solve_ivp(goce, worst):
    loop = PeriodicLoop(goce, np.zeros((3, 6)), q=np.ones(3), gain_input="dipole", inertias=worst)
    S = 40
    h = loop.period_s / S
    rng = np.random.default_rng(7)
    A, B = loop.A[0], loop.B[0]
    for k, frac in ((0, 1.0), (13, 1.0), (29, 0.37)):
        Phi, G, d = zoh_maps(loop, S, frac)
        x0 = np.r_[rng.normal(0, 0.01, 3), rng.normal(0, 1e-5, 3)]
        m = rng.uniform(-400, 400, 3)

        def rhs(t, x):
            torque = np.cross(m, loop.field(t)) + loop.disturbance_torque(t)[0]
            return A @ x + B @ torque

        t0 = k * h
        sol = solve_ivp(rhs, (t0, t0 + frac * h), x0, method="DOP853", rtol=1e-13, atol=1e-16)
        x1 = Phi[0] @ x0 + G[0, k] @ m + d[0, k]
        scale = np.r_[np.full(3, 1.0), np.full(3, 1.0 / goce.orbit.rate_rad_s)]
        np.testing.assert_allclose(x1 * scale, sol.y[:, -1] * scale, rtol=0,
                                   atol=1e-8 * np.max(np.abs(sol.y[:, -1] * scale)))


def _open_loop_periodic_max_deg(goce, J, S):
    """Open-loop periodic response by solve_ivp: monodromy, forced response, (Phi - I) x0 = -c."""
    loop = PeriodicLoop(goce, np.zeros((3, 6)), q=np.ones(3), gain_input="dipole", inertias=J)
    A, B, T = loop.A[0], loop.B[0], loop.period_s

    def rhs(t, y):
        X = y[:36].reshape(6, 6)
        return np.r_[(A @ X).ravel(), A @ y[36:] + B @ loop.disturbance_torque(t)[0]]

    y = solve_ivp(rhs, (0, T), np.r_[np.eye(6).ravel(), np.zeros(6)], method="DOP853",
                  rtol=1e-12, atol=1e-18).y[:, -1]
    Phi, c = y[:36].reshape(6, 6), y[36:]
    mu = np.linalg.eigvals(Phi)
    x0 = np.linalg.solve(Phi - np.eye(6), -c)
    t = np.arange(S + 1) * T / S
    sol = solve_ivp(lambda tt, x: A @ x + B @ loop.disturbance_torque(tt)[0], (0, T), x0,
                    method="DOP853", t_eval=t, rtol=1e-12, atol=1e-18)
    return np.rad2deg(np.max(np.abs(sol.y[:3]))), mu, sol.y[:, -1] - x0, x0


def test_no_dipole_gives_the_open_loop_periodic_response(goce, worst):
    # GOCE's open loop is not stable (pitch multiplier ~3.5e4), but no Floquet multiplier is 1:
    # a unique periodic solution exists, so with a zero limit the LP is feasible and its value is
    # that solution's max angle (not "infeasible")
    ref, mu, _, _ = _open_loop_periodic_max_deg(goce, worst, 64)
    assert np.max(np.abs(mu)) > 1e4 and np.min(np.abs(mu - 1)) > 0.1
    b = performance_bound(goce, dipole_limit_Am2=0.0, inertias=worst)
    assert b.per_vertex[0].max_angle_deg == pytest.approx(ref, rel=1e-6)
    assert np.all(b.dipole_Am2 == 0)
    assert ref > 40                      # the open loop is near a roll/yaw resonance (0.98 w0)
    tiny = _one(goce, worst, dipole_limit_Am2=1e-3)
    assert ref * (1 - 1e-3) < tiny <= ref * (1 + 1e-9)


def test_bound_decreases_as_the_dipole_limit_grows(goce, worst):
    limits = [0.0, 1.0, 10.0, 100.0, 400.0, 4e3, 4e4]
    vals = [_one(goce, worst, dipole_limit_Am2=L) for L in limits]
    assert np.all(np.diff(vals) <= 1e-7), vals
    assert vals[0] > 40 > 1 > vals[4]
    # beyond a few tens of A m^2 the bound hardly moves: the holding torque's component along the
    # field is what no dipole can cancel at the instant
    assert vals[-1] > 0.9 * vals[4]


def test_residual_dipole_only_shifts_the_dipole_range(goce, worst):
    # m x b + m0 x b = (m + m0) x b: with m0 = 2 A m^2 per axis the reachable m + m0 lies between
    # the boxes of half-width 398 and 402 around zero
    with_m0 = _one(goce, worst)
    assert _one(goce, worst, dipole_limit_Am2=402.0, residual_dipole_Am2=0.0) <= with_m0 + 1e-7
    assert with_m0 <= _one(goce, worst, dipole_limit_Am2=398.0, residual_dipole_Am2=0.0) + 1e-7


def test_without_the_holding_torque_the_residual_dipole_is_cancelled(goce, worst):
    # the only other disturbance is m0 x b, cancelled exactly by m = -m0: the bound is 0; the
    # nominal (diagonal) inertia has no holding torque at all
    assert _one(goce, worst, holding_torque=False) < 1e-7
    assert _one(goce, goce.spacecraft.inertia_kgm2) < 1e-7
    J, labels, spec = bd._inertias(goce, "vertices+nominal")
    assert J.shape == (33, 3, 3) and labels[-1] == "nominal" and spec == "vertices+nominal"
    np.testing.assert_array_equal(J[-1], goce.spacecraft.inertia_kgm2)


def test_bound_converges_as_steps_double(goce, worst):
    vals = [_one(goce, worst, steps=s, intersample_points=1) for s in (64, 128, 256)]
    # measured: 0.52480, 0.52591, 0.52606 deg (differences 1.1e-3 and 1.5e-4 deg)
    assert abs(vals[1] - vals[0]) < 0.005 and abs(vals[2] - vals[1]) < 0.001
    assert abs(vals[2] - vals[1]) < abs(vals[1] - vals[0])


def test_interior_point_and_dual_simplex_agree(goce, worst):
    a = _one(goce, worst, method="highs-ipm")
    assert _one(goce, worst, method="highs-ds") == pytest.approx(a, abs=1e-7)
    assert _one(goce, worst, method="highs") == pytest.approx(a, abs=1e-7)


# --------------------------------------------------------------------------- trade-offs

def test_trade_offs(goce, worst):
    b = performance_bound(goce, inertias=worst, trade_offs=[("roll", {}), (("pitch", "yaw"), {}),
                                                              (("roll", "pitch", "yaw"), {})])
    roll_free, pitch_yaw, all3 = b.trade_offs
    s = b.max_angle_deg
    assert all3.bound_deg == pytest.approx(s, abs=1e-7)
    # at the grid points any one axis -- even any two -- can be held at zero if the rest is free
    assert roll_free.bound_deg < 1e-7 and pitch_yaw.bound_deg < 1e-7
    # limits on both other axes: the roll bound grows as they tighten and is s at the limits s
    rolls = [b.trade_off("roll", {"pitch": s, "yaw": Y}).bound_deg for Y in (2 * s, 1.2 * s, s)]
    assert np.all(np.diff(rolls) >= -1e-7) and rolls[-1] == pytest.approx(s, abs=1e-6)
    t = b.trade_off("roll", {"pitch": s, "yaw": 0.9 * s})
    assert t.bound_deg > s and t.feasible[0]
    assert "roll" in repr(t) and len(repr(t)) < 200


def test_an_infeasible_trade_off_is_confirmed(goce, worst):
    # with 1 A m^2 the pitch cannot be held below p_min > 0: half of it is infeasible by a factor 2
    b = performance_bound(goce, dipole_limit_Am2=1.0, inertias=worst, steps=32)
    p_min = b.trade_off("pitch").bound_deg
    assert p_min > 0.05                       # 0.096 deg at 32 steps
    t = b.trade_off("roll", {"pitch": p_min / 2})
    assert not t.feasible[0] and t.bound_deg == np.inf
    assert t.limit_factor[0] == pytest.approx(2.0, rel=1e-5)
    assert json.loads(json.dumps(t.to_dict()))["limit_factor"] == pytest.approx([2.0], rel=1e-5)


# --------------------------------------------------------------------------- solver and checks

def test_a_wrong_lp_answer_is_caught(goce, worst, monkeypatch):
    real = bd._solve

    def corrupted(*args):
        status, x, m, s, share = real(*args)
        return status, x, m * 0.9, s, share

    monkeypatch.setattr(bd, "_solve", corrupted)
    with pytest.raises(VerificationError, match="re-simulation"):
        performance_bound(goce, inertias=worst)


def test_a_non_optimal_status_raises(goce, worst, monkeypatch):
    class Res:
        status, message, x = 4, "numerical difficulties", None

    monkeypatch.setattr(bd, "linprog", lambda *a, **k: Res())
    with pytest.raises(SolverFailure) as exc:
        performance_bound(goce, inertias=worst)
    assert exc.value.status == "4" and "highs-ipm" in exc.value.solver


def test_result_is_json_ready_with_its_inputs(goce, worst):
    b = performance_bound(goce, inertias=worst, steps=16, trade_offs=[("roll", {"pitch": 0.3})])
    d = json.loads(json.dumps(b.to_dict()))
    inp = d["inputs"]
    assert inp["steps"] == 16 and inp["dipole_limit_Am2"] == [400.0] * 3
    assert inp["solver"]["method"] == "highs-ipm" and inp["inertias_kgm2"] == [worst.tolist()]
    assert inp["residual_dipole_Am2"] == [2.0] * 3 and inp["holding_torque"] is True
    assert d["trade_offs"][0]["limits_deg"] == {"pitch": 0.3}
    h = b.to_dict(histories=True)
    assert np.shape(h["x"]) == (1, 17, 6) and np.shape(h["dipole_Am2"]) == (1, 16, 3)
    assert len(repr(b)) < 400 and "yaw binds" in repr(b)
    assert "| inertia 0 |" in b.to_markdown()
    one = performance_bound(goce, inertias=worst, steps=16, intersample_points=1).per_vertex[0]
    np.testing.assert_array_equal(one.intersample_max_deg, one.axis_max_deg)


@pytest.mark.parametrize("kw, match", [
    ({"dipole_limit_Am2": -1.0}, "dipole_limit_Am2"),
    ({"dipole_limit_Am2": [1.0, 2.0]}, "dipole_limit_Am2"),
    ({"dipole_limit_Am2": np.inf}, "large finite"),
    ({"dipole_limit_Am2": "400"}, "dipole_limit_Am2"),
    ({"dipole_limit_Am2": True}, "dipole_limit_Am2"),
    ({"inertias": "corners"}, "vertices"),
    ({"inertias": np.eye(2)}, "shape"),
    ({"inertias": -np.eye(3)}, "inertias"),
    ({"inertias": np.zeros((0, 3, 3))}, "shape"),
    ({"steps": 4}, "steps"),
    ({"steps": 64.0}, "steps"),
    ({"steps": True}, "steps"),
    ({"method": "simplex"}, "method"),
    ({"verify_tol_deg": 0.0}, "verify_tol_deg"),
    ({"intersample_points": 0}, "intersample_points"),
    ({"holding_torque": 1}, "holding_torque"),
    ({"residual_dipole_Am2": [1, 2]}, "residual_dipole_Am2"),
    ({"trade_offs": {"roll": {"pitch": 0.3}}}, "trade_offs"),
    ({"trade_offs": [("roll",)]}, "trade_offs"),
    ({"trade_offs": [("roll", {"roll": 0.3})]}, "limits_deg"),
    ({"trade_offs": [("twist", {})]}, "minimise"),
    ({"trade_offs": [("roll", {"pitch": -0.1})]}, "limits_deg"),
    ({"trade_offs": [("roll", [0.3])]}, "limits_deg"),
])
def test_bad_inputs_say_what_was_expected(goce, kw, match):
    with pytest.raises(InputError, match=match):
        performance_bound(goce, **kw)


def test_unknown_keywords_are_rejected(goce):
    with pytest.raises(TypeError, match="not_an_option"):
        performance_bound(goce, not_an_option=1)
    b = performance_bound(goce, inertias=goce.spacecraft.inertia_kgm2, steps=8)
    with pytest.raises(TypeError, match="not_an_option"):
        b.trade_off("roll", not_an_option=1)
    with pytest.raises(InputError, match="minimise"):
        b.trade_off(("roll", "roll"))


def test_a_non_periodic_field_is_refused(goce):
    import dataclasses
    if not hasattr(goce, "field"):
        pytest.skip("missions without a [field] section use the periodic dipole only")
    igrf = dataclasses.replace(goce, field=dataclasses.replace(goce.field, model="igrf"))
    with pytest.raises(InputError, match="periodic dipole field"):
        performance_bound(igrf, inertias=goce.spacecraft.inertia_kgm2, steps=8)
    b = performance_bound(goce, inertias=goce.spacecraft.inertia_kgm2, steps=8)
    assert b.inputs["field"]["model"] == "dipole" and b.inputs["field"]["xi_deg"] == 96.0
