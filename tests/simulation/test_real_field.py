"""Simulation in any field object: tabulated fields, start epochs, per-orbit amplitudes, tumbles.

The real (IGRF) fields are stood in for by synthetic field objects with the same interface:
the mission's dipole behind a wrapper that is not a DipoleField (periodic or flagged
non-periodic), and a dipole whose inclination and strength drift with time (not periodic).
"""

from __future__ import annotations

import numpy as np
import pytest

import robustmag as rm
from robustmag.errors import InputError
from robustmag.model.field import DipoleField
from robustmag.model.loop import PeriodicLoop
from robustmag.simulation import fields as simfields
from robustmag.simulation.linear import simulate_linear, steady_state
from robustmag.simulation.metrics import orbit_amplitude
from robustmag.simulation.montecarlo import monte_carlo
from robustmag.simulation.nonlinear import simulate_nonlinear
from robustmag.simulation.result import SimulationResult


class Wrapped:
    """The wrapped field behind an interface that is not a DipoleField."""

    def __init__(self, field, periodic=None):
        self._field = field
        if periodic is not None:
            self.periodic = periodic

    @property
    def period_s(self):
        return self._field.period_s

    def __call__(self, t):
        return self._field(t)


class Drifting:
    """The mission's tilted dipole with an inclination growing by ``dxi_deg`` and a strength by
    the fraction ``ds`` per orbit: a slowly varying, non-periodic field (like the real field seen
    from an orbit whose node drifts)."""

    periodic = False

    def __init__(self, mission, dxi_deg=3.0, ds=0.02):
        self.base = DipoleField.from_mission(mission)
        self.dxi_deg, self.ds = dxi_deg, ds

    @property
    def period_s(self):
        return self.base.period_s

    def __call__(self, t):
        t = np.asarray(t, dtype=float)
        n = t / self.period_s
        xi = np.deg2rad(self.base.xi_deg + self.dxi_deg * n)
        arg = self.base.rate_rad_s * t - np.deg2rad(self.base.eta_deg)
        s = self.base.strength_T * (1 + self.ds * n)
        return s[..., None] * np.stack([np.sin(xi) * np.cos(arg), -np.cos(xi) * np.ones_like(t),
                                        2 * np.sin(xi) * np.sin(arg)], axis=-1)


@pytest.fixture(scope="module")
def dipole(goce):
    return DipoleField.from_mission(goce)


@pytest.fixture(scope="module")
def J3(goce):
    return goce.spacecraft.inertia_box.sample(3, seed=2)


# --------------------------------------------------------------------------- tabulated = closed form

def test_linear_tabulated_routes_equal_the_closed_form_dipole(goce, lqr, dipole, J3):
    """The wrapped dipole takes the tabulated routes (one orbit of maps if periodic, the state
    stepped over the horizon if flagged non-periodic): the same RK4 scheme as the closed-form
    route, so equal to rounding (1e-12 of the amplitude)."""
    ref = simulate_linear(goce, lqr, orbits=1.5, inertia=J3)
    assert ref.inputs["route"].startswith("closed-form")
    for fld, route in ((Wrapped(dipole), "tabulated, maps of one orbit"),
                       (Wrapped(dipole, periodic=False), "tabulated, state steps")):
        res = simulate_linear(goce, lqr, orbits=1.5, inertia=J3, field=fld)
        assert res.inputs["route"] == route and res.inputs["field_periodic"] == (route[11] == "m")
        scale = np.abs(ref.x).max()
        np.testing.assert_allclose(res.x, ref.x, rtol=0, atol=1e-12 * scale)
        for name in ("dipole_Am2", "control_torque_Nm", "disturbance_torque_Nm"):
            a, b = getattr(res, name), getattr(ref, name)
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-10 * np.abs(b).max())


def test_linear_saturated_tabulated_equals_the_closed_form_dipole(goce, lqr, dipole):
    """Saturation on (5 deg initial errors: the yaw dipole hits the 400 A m^2 limit): the
    tabulated state steps against the closed-form route's stepping with loop.control."""
    kw = dict(orbits=0.3, saturation=True, x0=5 * goce.x0, residual_dipole_Am2=20,
              steps_per_orbit=1000, output_per_orbit=100)
    ref = simulate_linear(goce, lqr, **kw)
    res = simulate_linear(goce, lqr, field=Wrapped(dipole), **kw)
    assert ref.saturation_fraction > 0.02 and np.max(ref.peak_dipole_Am2) == 400.0
    np.testing.assert_allclose(res.x, ref.x, rtol=0, atol=1e-12 * np.abs(ref.x).max())
    np.testing.assert_allclose(res.dipole_Am2, ref.dipole_Am2, rtol=0, atol=1e-9)


def test_nonlinear_wrapped_dipole_is_bit_identical(goce, lqr, dipole, J3):
    """The nonlinear engines always read a table; the wrapped dipole's table is the same numbers."""
    ref = simulate_nonlinear(goce, lqr, orbits=0.5, inertia=J3)
    res = simulate_nonlinear(goce, lqr, orbits=0.5, inertia=J3, field=Wrapped(dipole, False))
    for name in ("x", "dipole_Am2", "control_torque_Nm", "disturbance_torque_Nm"):
        np.testing.assert_array_equal(getattr(res, name), getattr(ref, name))
    assert res.inputs["field"]["periodic"] is False and ref.inputs["field"]["model"] == "dipole"


def test_default_field_is_the_loops_field(goce, lqr):
    """A PeriodicLoop built on another field brings its field to both simulators."""
    other = DipoleField(goce.orbit.rate_rad_s, 1.3 * goce.orbit.field_strength_T, 70.0, 20.0)
    loop = PeriodicLoop(goce, lqr, field=other)
    for sim in (simulate_linear, simulate_nonlinear):
        a = sim(goce, loop, orbits=0.3)
        b = sim(goce, lqr, orbits=0.3, field=other)
        np.testing.assert_allclose(a.x, b.x, rtol=0, atol=1e-15)
        assert a.inputs["field"]["xi_deg"] == 70.0


# --------------------------------------------------------------------------- start epochs

def _shifted(dipole, w0, tau):
    """The dipole seen from t0 = tau is the dipole with its node offset reduced by w0 tau."""
    return DipoleField(dipole.rate_rad_s, dipole.strength_T, dipole.xi_deg,
                       dipole.eta_deg - np.rad2deg(w0 * tau))


def test_start_offset_equals_a_shifted_node(goce, lqr, dipole):
    """Constant gain: starting at t0 in the dipole equals starting at 0 in the dipole whose node
    offset eta is smaller by w0 t0 (closed-form route against the tabulated one; nonlinear: two
    tables of the same function)."""
    tau = 1234.5
    shifted = _shifted(dipole, goce.orbit.rate_rad_s, tau)
    for sim, tol in ((simulate_linear, 1e-13), (simulate_nonlinear, 1e-12)):
        a = sim(goce, lqr, orbits=1, t0_s=tau)
        b = sim(goce, lqr, orbits=1, field=shifted)
        assert a.t0_s == tau and a.inputs["t0_s"] == tau and b.t0_s == 0.0
        np.testing.assert_allclose(a.t_s, b.t_s)
        np.testing.assert_allclose(a.x, b.x, rtol=0, atol=tol)
        assert np.abs(a.x - sim(goce, lqr, orbits=1).x).max() > 1e-3     # the start matters


def test_gain_schedule_stays_on_the_orbit_phase_from_the_epoch(goce, lqr, dipole):
    """Periodic gains [K0, K1, K2]: started a third of an orbit after the epoch, the run uses K1
    first. It equals the rotated schedule [K1, K2, K0] started at the epoch of a dipole whose node
    is shifted by a third of an orbit."""
    K = np.stack([lqr.K, 0.6 * lqr.K, 1.4 * lqr.K])
    design = rm.Design(K=K, q=lqr.q)
    rotated = rm.Design(K=K[[1, 2, 0]], q=lqr.q)
    T = goce.orbit.period_s
    shifted = _shifted(dipole, goce.orbit.rate_rad_s, T / 3)
    a = simulate_linear(goce, design, orbits=0.8, t0_s=T / 3, steps_per_orbit=1200)
    b = simulate_linear(goce, rotated, orbits=0.8, field=shifted, steps_per_orbit=1200)
    np.testing.assert_allclose(a.x, b.x, rtol=0, atol=1e-12)
    a = simulate_nonlinear(goce, design, orbits=0.8, t0_s=T / 3)
    b = simulate_nonlinear(goce, rotated, orbits=0.8, field=shifted)
    np.testing.assert_allclose(a.x, b.x, rtol=0, atol=1e-10)
    c = simulate_nonlinear(goce, rotated, orbits=0.8, t0_s=T / 3)       # wrong schedule differs
    assert np.abs(c.x - a.x).max() > 1e-4


# --------------------------------------------------------------------------- a drifting field

@pytest.fixture(scope="module")
def drifting(goce):
    return Drifting(goce)


def test_drifting_field_linear_ode_and_rk4_agree(goce, lqr, drifting):
    """Independent routes in a non-periodic field: the tabulated RK4 and solve_ivp (DOP853,
    calling the field at every stage), from an offset start."""
    kw = dict(orbits=0.5, field=drifting, t0_s=3 * goce.orbit.period_s)
    rk = simulate_linear(goce, lqr, **kw)
    ode = simulate_linear(goce, lqr, method="ode", rtol=1e-10, **kw)
    assert rk.inputs["route"] == "tabulated, state steps"
    np.testing.assert_allclose(rk.x, ode.x, rtol=0, atol=1e-7 * np.abs(ode.x).max())


def test_drifting_field_engines_agree_and_the_field_matters(goce, lqr, drifting, J3):
    kw = dict(orbits=0.4, inertia=J3[:2], field=drifting, t0_s=5 * goce.orbit.period_s)
    nb = simulate_nonlinear(goce, lqr, engine="numba", **kw)
    npy = simulate_nonlinear(goce, lqr, engine="numpy", **kw)
    np.testing.assert_allclose(nb.x, npy.x, rtol=0, atol=1e-11)
    periodic = simulate_nonlinear(goce, lqr, orbits=0.4, inertia=J3[:2], t0_s=5 * goce.orbit.period_s)
    assert np.abs(periodic.x - nb.x).max() > 1e-3


def test_drifting_field_small_angles_match_the_linear_loop(goce, lqr, drifting):
    """As in the periodic field (test_nonlinear): at ~1e-4 rad the nonlinear model with its 1 s
    zero-order hold is the linear loop to ~0.3 % of the peak; tolerance 1 %."""
    x0 = goce.x0 * 1e-3
    kw = dict(orbits=3, x0=x0, residual_dipole_Am2=2e-3, field=drifting, t0_s=2 * goce.orbit.period_s)
    nl = simulate_nonlinear(goce, lqr, **kw)
    lin = simulate_linear(goce, lqr, **kw)
    peak = np.abs(lin.x).max(axis=0)
    assert np.all(np.abs(nl.x - lin.x).max(axis=0) <= 1e-2 * peak)
    np.testing.assert_allclose(nl.orbit_amplitude_deg, lin.orbit_amplitude_deg, rtol=2e-2)


# --------------------------------------------------------------------------- per-orbit amplitudes

def test_orbit_amplitudes_over_a_long_run(goce, lqr):
    """16 orbits: per-orbit max |angle| against a direct loop over the orbits; the last two make
    the steady amplitude and all of them the run's max."""
    res = simulate_linear(goce, lqr, orbits=16, output_per_orbit=100)
    amp = res.orbit_amplitude_deg
    assert amp.shape == (16, 3)
    T = res.period_s
    ang = np.abs(res.angles_deg)
    for j in range(16):
        sel = (res.t_s >= j * T - 1e-6) & (res.t_s < (j + 1) * T - 1e-6)
        if j == 15:
            sel[-1] = True
        np.testing.assert_array_equal(amp[j], ang[sel].max(axis=0))
    np.testing.assert_array_equal(amp[-2:].max(axis=0), res.steady_amplitude_deg)
    np.testing.assert_array_equal(amp.max(axis=0), res.max_angle_deg)
    assert amp[0, 0] > amp[-1, 0]           # the transient decays
    part = orbit_amplitude(np.arange(11) * 0.25 * T, np.arange(11.0)[:, None], T)
    np.testing.assert_array_equal(part[:, 0], [3, 7, 10])    # 2.5 orbits: 3, the last partial


def test_diverged_and_tumbled_are_separate():
    """diverged: a non-finite state; tumbled: beyond tumble_deg at some output, or diverged; a
    run beyond 90 deg has no settling time."""
    t = np.linspace(0, 2.0, 21)
    x = np.zeros((4, 21, 6))
    x[1, 5, 0] = np.deg2rad(40.0)
    x[2, 5, 2] = np.deg2rad(-100.0)
    x[3, 7, 4] = np.inf
    res = SimulationResult.from_histories(t, x, np.zeros(3), np.zeros(3), np.zeros(3),
                                          period_s=1.0, m_max_Am2=np.ones(3))
    np.testing.assert_array_equal(res.diverged, [False, False, False, True])
    np.testing.assert_array_equal(res.tumbled, [False, True, True, True])
    np.testing.assert_array_equal(np.isinf(res.settling_orbits), [False, False, True, True])
    loose = SimulationResult.from_histories(t, x, np.zeros(3), np.zeros(3), np.zeros(3),
                                            period_s=1.0, m_max_Am2=np.ones(3), tumble_deg=45.0)
    np.testing.assert_array_equal(loose.tumbled, [False, False, True, True])
    assert res.item(1).tumbled is True and res.item(0).orbit_amplitude_deg.shape == (2, 3)


# --------------------------------------------------------------------------- Monte Carlo

def test_monte_carlo_over_epochs(goce, lqr):
    """runs = inertias x epochs, epoch by epoch; every run equals its direct simulation."""
    mc = monte_carlo(goce, lqr, samples=2, orbits=1, epochs=3, include_vertices=False,
                     progress=False, chunk=2)
    E = [0.0, 28800.0, 57600.0]
    assert mc.n_runs == 9 and mc.inputs["epochs_s"] == E and mc.summary["n_runs"] == 6
    np.testing.assert_array_equal(mc.epochs_s, np.repeat(E, 3))
    assert mc.labels[:4] == ("nominal, epoch 0", "sample 0, epoch 0", "sample 1, epoch 0",
                             "nominal, epoch 1")
    assert mc.metrics["orbit_amplitude_deg"].shape == (9, 1, 3) and "at 3 epochs" in repr(mc)
    J = mc.inertias_kgm2[:3]
    for e, t0 in enumerate(E):
        direct = simulate_nonlinear(goce, lqr, orbits=1, inertia=J, t0_s=t0)
        np.testing.assert_array_equal(mc.metrics["steady_amplitude_deg"][3 * e:3 * e + 3],
                                      direct.steady_amplitude_deg)
        np.testing.assert_array_equal(mc.orbit_amplitude_deg[3 * e:3 * e + 3],
                                      direct.orbit_amplitude_deg)
    amp = np.where(mc.box_mask, mc.metrics["steady_amplitude_deg"].max(axis=1), -np.inf)
    assert mc.worst_index == int(np.argmax(amp)) and mc.worst.t0_s == mc.epochs_s[mc.worst_index]
    assert mc.nominal.t0_s == 0.0 and mc.table()[4]["epoch_s"] == 28800.0
    one = monte_carlo(goce, lqr, samples=2, orbits=1, epochs=[28800.0], include_vertices=False,
                      progress=False)
    np.testing.assert_array_equal(one.metrics["max_angle_deg"], mc.metrics["max_angle_deg"][3:6])


def test_monte_carlo_in_a_drifting_field(goce, lqr, drifting):
    """The linear model in a non-periodic field, two epochs: equal to the direct runs; the field
    is recorded; the tumble threshold is the caller's."""
    mc = monte_carlo(goce, lqr, samples=1, orbits=0.5, epochs=[0.0, 7200.0], model="linear",
                     include_vertices=False, field=drifting, tumble_deg=15.0, progress=False,
                     steps_per_orbit=500, output_per_orbit=100)
    assert mc.inputs["field"]["periodic"] is False and mc.inputs["tumble_deg"] == 15.0
    J = mc.inertias_kgm2[:2]
    for e, t0 in enumerate((0.0, 7200.0)):
        direct = simulate_linear(goce, lqr, orbits=0.5, inertia=J, field=drifting, t0_s=t0,
                                 steps_per_orbit=500, output_per_orbit=100, tumble_deg=15.0)
        np.testing.assert_array_equal(mc.metrics["max_angle_deg"][2 * e:2 * e + 2],
                                      direct.max_angle_deg)
        np.testing.assert_array_equal(mc.metrics["tumbled"][2 * e:2 * e + 2], direct.tumbled)
    np.testing.assert_array_equal(mc.metrics["tumbled"],
                                  np.any(mc.metrics["max_angle_deg"] > 15.0, axis=1))
    assert mc.tumbled == int(mc.metrics["tumbled"][mc.box_mask].sum()) == mc.summary["n_tumbled"]


# --------------------------------------------------------------------------- bad input

class _BadShape(Wrapped):
    def __call__(self, t):
        return np.zeros(np.shape(t) + (2,))


class _NaNField(Wrapped):
    def __call__(self, t):
        b = self._field(t)
        b[..., 0] = np.nan
        return b


class _OtherOrbit(Wrapped):
    @property
    def period_s(self):
        return 1.001 * self._field.period_s


@pytest.mark.parametrize("kwargs, field", [
    ({"t0_s": np.nan}, "t0_s"), ({"t0_s": "0"}, "t0_s"), ({"tumble_deg": 0.0}, "tumble_deg"),
    ({"tumble_deg": 200.0}, "tumble_deg"), ({"field": object()}, "field"),
    ({"field": "igrf"}, "field"),
])
def test_bad_simulation_input_raises(goce, lqr, kwargs, field):
    for sim in (simulate_linear, simulate_nonlinear):
        with pytest.raises(InputError) as exc:
            sim(goce, lqr, orbits=0.01, **kwargs)
        assert exc.value.field == field


def test_bad_field_objects_raise(goce, lqr, dipole):
    for bad, match in ((_BadShape(dipole), "shape"), (_NaNField(dipole), "finite"),
                       (_OtherOrbit(dipole), "orbit period"), (Wrapped(dipole, periodic="no"),
                                                               "periodic")):
        for sim in (simulate_linear, simulate_nonlinear):
            with pytest.raises(InputError, match=match):
                sim(goce, lqr, orbits=0.01, field=bad)
    loop = PeriodicLoop(goce, lqr, field=Wrapped(dipole, periodic=False))
    with pytest.raises(InputError, match="not periodic"):
        steady_state(goce, loop)
    with pytest.raises(InputError, match="orbit period"):
        monte_carlo(goce, lqr, samples=1, orbits=0.01, field=_OtherOrbit(dipole), progress=False)


@pytest.mark.parametrize("kwargs, field", [
    ({"epochs": 0}, "epochs"), ({"epochs": True}, "epochs"), ({"epochs": []}, "epochs"),
    ({"epochs": "day"}, "epochs"), ({"epochs": [[0.0]]}, "epochs"), ({"epochs": [np.inf]}, "epochs"),
    ({"t0_s": 10.0}, "t0_s"), ({"tumble_deg": -1.0}, "tumble_deg"),
])
def test_bad_monte_carlo_input_raises(goce, lqr, kwargs, field):
    with pytest.raises(InputError) as exc:
        monte_carlo(goce, lqr, samples=1, orbits=0.01, progress=False, **kwargs)
    assert exc.value.field == field


class _Counting(Wrapped):
    calls: list = []

    def __call__(self, t):
        self.calls.append(np.size(t))
        return self._field(t)


def test_memo_field_evaluates_each_grid_once(goce, dipole):
    calls = _Counting.calls
    memo = simfields.MemoField(_Counting(dipole, periodic=False))
    t = np.linspace(0, 100, 11)
    np.testing.assert_array_equal(memo(t), dipole(t))
    memo(t)[0, 0] = 1.0                      # a copy: the memo is not changed by the caller
    np.testing.assert_array_equal(memo(t), dipole(t))
    assert calls == [11] and not simfields.is_dipole(memo) and memo.periodic is False
    import pickle
    assert pickle.loads(pickle.dumps(memo))._memo == {}


def test_a_real_field_mission_is_simulated_in_its_field_and_certified_on_the_periodic_model():
    # rm.load_mission(name, field="igrf"): simulations use that field by default; certificates
    # (which need a periodic field) cover the periodic dipole model and say so; a loop that
    # carries the real field is refused by certify and by the periodic steady state
    real = rm.load_mission("goce", field="igrf")
    d = rm.load_design("goce-tuned")
    sim = rm.simulate(real, d, orbits=0.05, model="nonlinear")
    assert sim.inputs["field"]["model"] == "igrf"
    lin = rm.simulate(real, d, orbits=0.05, model="linear")
    assert lin.inputs["field"]["model"] == "igrf"
    cert = rm.certify(real, d, samples=2, search=False)
    assert any("'igrf'" in n and "periodic field" in n for n in cert.notes)
    loop = rm.PeriodicLoop(real, d, field=rm.field_for(real))
    with pytest.raises(rm.InputError) as exc:
        rm.certify(real, loop, samples=2, search=False)
    assert exc.value.field == "field" and "joint_spectral_radius" in str(exc.value)
    with pytest.raises(rm.InputError):
        rm.steady_state(real, d)
