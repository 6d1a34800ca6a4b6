"""Minimax tuning of periodic gains: its internal model against the package's steady state,
its gradient against finite differences, and what it returns."""

from dataclasses import replace

import numpy as np
import pytest

import robustmag as rm
from robustmag.errors import InputError
from robustmag.simulation.linear import steady_state

pytest.importorskip("jax")
from robustmag.design.minimax import MinimaxProblem  # noqa: E402


@pytest.fixture(scope="module")
def start(goce):
    """The shipped periodic LMI gain (48 phases, torque input), field-phase scheduled."""
    return replace(rm.load_design("goce-periodic-lmi"), schedule="field")


@pytest.fixture(scope="module")
def inertias(goce):
    box = goce.spacecraft.inertia_box
    return np.concatenate([goce.spacecraft.inertia_kgm2[None], box.vertices()[[1, 22]]])


def _problem(goce, design, inertias, **kw):
    args = dict(inertias=inertias, field_xi_deg=[96.0], angle_limit_deg=0.7, dipole_limit_Am2=45.0,
                nominal_limit_deg=0.1, rho_limit=0.5, steps_per_orbit=576, transient_orbits=0)
    args.update(kw)
    return MinimaxProblem(goce, design, **args)


def test_internal_model_matches_the_package_steady_state(goce, start, inertias):
    """Degree-5 Taylor step maps (1152 steps) against steady_state's RK4 (2400 steps), and the
    spectral radius against PeriodicLoop's Floquet kernel."""
    prob = _problem(goce, start, inertias, steps_per_orbit=1152)
    mt = prob.metrics(start.K)
    ss = steady_state(goce, start, inertia=inertias, steps_per_orbit=2400)
    np.testing.assert_allclose(mt["worst_amplitude_deg"], np.max(ss.amplitude_deg, axis=0),
                               rtol=5e-3)
    np.testing.assert_allclose(mt["nominal_amplitude_deg"], ss.amplitude_deg[0], rtol=5e-3)
    np.testing.assert_allclose(mt["peak_dipole_Am2"], np.max(ss.peak_dipole_Am2), rtol=2e-2)
    rho = rm.PeriodicLoop(goce, start, inertias=inertias).spectral_radius()
    np.testing.assert_allclose(mt["worst_rho"], np.max(rho), rtol=2e-3)
    assert mt["nominal_rho"] == pytest.approx(rho[0], rel=2e-3)


def test_gradient_matches_central_differences(goce, start, inertias, directional_derivatives):
    prob = _problem(goce, start, inertias, transient_orbits=1)
    f = prob.value_and_grad(8.0)
    P, gv, fd = directional_derivatives(f, prob.N * 3 * prob.nx, 3)
    assert gv == pytest.approx(fd, rel=1e-5, abs=1e-9)


def test_objective_bounds_the_log_of_the_worst_ratio(goce, start, inertias):
    """The p-norm is >= the max and <= (number of ratios)^(1/p) times it."""
    prob = _problem(goce, start, inertias)
    worst = prob.metrics(start.K)["worst_ratio"]
    P = np.zeros(prob.N * 3 * prob.nx)
    for p in (4.0, 64.0):
        val = float(prob.objective(P, p))
        assert np.log(worst) - 1e-9 <= val <= np.log(worst) + np.log(1e6) / p


def test_tuning_lowers_the_worst_ratio_and_the_package_agrees(goce, start, inertias):
    d = rm.tune_minimax(goce, start, inertias=inertias, transient_orbits=0,
                        stages=((8, 12),), progress=False)
    before, after = d.info["before"], d.info["after"]
    assert after["worst_ratio"] < 0.8 * before["worst_ratio"]
    assert d.kind == "lmi+tuned" and d.info["certified"] is False
    assert d.K.shape == start.K.shape and d.schedule == "field"
    assert d.parameters["tuned_from"]["kind"] == "lmi"
    ss = steady_state(goce, d, inertia=inertias, steps_per_orbit=2400)
    np.testing.assert_allclose(after["worst_amplitude_deg"], np.max(ss.amplitude_deg, axis=0),
                               rtol=2e-2)
    assert d.info["discretisation_change"]["amplitude_deg"] < 0.02
    # the result round-trips through a design file
    assert np.array_equal(rm.Design.from_dict(d.to_dict()).K, d.K)


@pytest.mark.parametrize("kw, match", [
    ({"angle_limit_deg": 0.0}, "angle_limit_deg"),
    ({"dipole_limit_Am2": float("nan")}, "dipole_limit_Am2"),
    ({"stages": ((1, 10),)}, "stages"),
    ({"stages": "fast"}, "stages"),
    ({"steps_per_orbit": 0}, "steps_per_orbit"),
    ({"transient_orbits": -1}, "transient_orbits"),
    ({"inertias": np.eye(3)}, "inertias"),
    ({"field_xi_deg": []}, "field_xi_deg"),
])
def test_bad_input_is_refused_at_the_boundary(goce, start, kw, match):
    with pytest.raises(InputError, match=match):
        rm.tune_minimax(goce, start, progress=False, **kw)


def test_designs_it_cannot_tune_are_refused(goce, start):
    with pytest.raises(InputError, match="periodic design"):
        rm.tune_minimax(goce, rm.load_design("goce-tuned"), progress=False)
    with pytest.raises(InputError, match="field-phase schedule"):
        rm.tune_minimax(goce, replace(start, schedule="orbit"), field_xi_deg=[90, 100],
                        progress=False)


def test_transients_from_several_start_phases_match_the_package(goce, start, inertias):
    # the internal model's peak dipole with the response from x0 at the node and half an orbit
    # later is the largest of the steady state's and of simulate_linear's from those two starts
    from robustmag.simulation.linear import simulate_linear
    one = _problem(goce, start, inertias, steps_per_orbit=1152, transient_orbits=1)
    two = _problem(goce, start, inertias, steps_per_orbit=1152, transient_orbits=1,
                   transient_starts=2)
    p1, p2 = one.metrics(start.K)["peak_dipole_Am2"], two.metrics(start.K)["peak_dipole_Am2"]
    assert p2 >= p1
    T = goce.orbit.period_s
    ss = steady_state(goce, start, inertia=inertias, steps_per_orbit=2400)
    ref = [np.max(ss.peak_dipole_Am2)]
    for t0 in (0.0, T / 2):
        sim = simulate_linear(goce, start, inertia=inertias, orbits=1, t0_s=t0,
                              steps_per_orbit=2400, output_per_orbit=2400)
        ref.append(np.max(sim.peak_dipole_Am2))
    assert p2 == pytest.approx(max(ref), rel=2e-2)
    assert p2 > 1.05 * p1 and max(ref) == pytest.approx(ref[2])   # the half-orbit start binds


def test_x0_dipole_at_every_step_matches_the_loop_control(goce, start, inertias):
    # with x0_dipole_every_step the peak dipole is also the command's at x0 at every step
    # midpoint, from PeriodicLoop.control (an independent route)
    plain = _problem(goce, start, inertias, transient_orbits=1)
    every = _problem(goce, start, inertias, transient_orbits=1, x0_dipole_every_step=True)
    p0, p1 = plain.metrics(start.K)["peak_dipole_Am2"], every.metrics(start.K)["peak_dipole_Am2"]
    tm = (np.arange(every.S) + 0.5) * every.h
    _, m = rm.PeriodicLoop(goce, start).control(tm, np.asarray(goce.x0))
    ref = float(np.abs(m).max())
    assert p1 == pytest.approx(max(p0, ref), rel=1e-9)
    assert ref > 1.05 * p0                       # this gain peaks at x0 away from the node
    with pytest.raises(InputError, match="x0_dipole_every_step"):
        rm.tune_minimax(goce, start, x0_dipole_every_step=1, progress=False)


def test_a_stage_backs_off_a_non_finite_objective():
    import warnings

    import jax.numpy as jnp
    from robustmag.design.minimax import _lbfgs

    def vg(x):             # a quadratic with its minimum at 0, undefined below 0.5
        v = jnp.where(x[0] < 0.5, jnp.nan, x[0] ** 2)
        return v, jnp.array([2.0 * x[0]])
    # the first step (to 0) is out of the finite range: the line search backs off into it
    # and the stage goes on towards its edge instead of stopping there
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        res = _lbfgs(vg, jnp, np.array([1.0]), 20, None, "left the finite range")
    assert 0.5 <= res.x[0] < 0.75 and res.fun == pytest.approx(res.x[0] ** 2)


def test_a_stage_that_ends_on_a_non_finite_objective_warns():
    import jax.numpy as jnp
    from robustmag.design.minimax import _lbfgs

    def vg(x):             # undefined at the start and around it
        return jnp.where(x[0] < 0.5, jnp.nan, x[0] ** 2), jnp.array([2.0 * x[0]])
    with pytest.warns(RuntimeWarning, match="non-finite objective"):
        res = _lbfgs(vg, jnp, np.array([0.2]), 20, None, "left the finite range")
    assert np.isfinite(res.x).all()
