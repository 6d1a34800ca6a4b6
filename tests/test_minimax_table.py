"""Minimax tuning of a time table along IGRF-14: its internal model against the package's linear
simulation, its gradient against finite differences, and what it returns."""

import numpy as np
import pytest

import robustmag as rm
from robustmag.errors import InputError
from robustmag.simulation.linear import simulate_linear

pytest.importorskip("jax")
from robustmag.design.minimax_table import TableMinimaxProblem  # noqa: E402

LIMITS = dict(angle_limit_deg=5.0, early_limit_deg=10.0, dipole_limit_Am2=0.003)


@pytest.fixture(scope="module")
def real():
    return rm.load_mission("cubesat", field="igrf")


@pytest.fixture(scope="module")
def table(real):
    """The LQR along IGRF-14 (torque input, 24 slots per orbit, 0.3 days)."""
    return rm.design_periodic_lqr(real, phases=24, gain_input="torque", days=0.3)


@pytest.fixture(scope="module")
def inertias(real):
    box = real.spacecraft.inertia_box
    return np.concatenate([real.spacecraft.inertia_kgm2[None], box.vertices()[[0, -1]]])


def _problem(real, table, inertias, epochs, **kw):
    args = dict(inertias=inertias, epochs_s=np.asarray(epochs), orbits=3, settle_orbits=1,
                correction="periodic", steps_per_orbit=480, **LIMITS)
    args.update(kw)
    return TableMinimaxProblem(real, table, **args)


def _simulated(real, design, inertias, epochs, orbits=3, settle=1):
    """Worst |angle| after `settle` orbits, before, and the peak dipole, by simulate_linear
    (RK4, 2400 steps per orbit): the package's route."""
    late, early, dip = [], [], []
    for e in epochs:
        s = simulate_linear(real, design, orbits=orbits, inertia=inertias, t0_s=e,
                            steps_per_orbit=2400, output_per_orbit=480)
        oa = s.orbit_amplitude_deg                                 # (n, orbits, 3)
        late.append(oa[:, settle:].max(1))
        early.append(oa[:, :settle].max(axis=(1, 2)))
        dip.append(s.peak_dipole_Am2.max(-1))
    return np.max(late, 0), np.max(early, 0), np.max(dip, 0)


def test_internal_model_matches_the_package_linear_simulation(real, table, inertias):
    """Degree-6 Taylor step maps (480 steps per orbit) along IGRF-14 against simulate_linear's
    RK4 (2400 steps) from x0 at two epochs; the dipole is sampled differently (step ends
    against outputs), hence its looser tolerance."""
    T = real.orbit.period_s
    epochs = [0.0, 0.37 * T]
    mt = _problem(real, table, inertias, epochs).metrics(table.K)
    late, early, dip = _simulated(real, table, inertias, epochs)
    np.testing.assert_allclose(mt["worst_amplitude_deg"], late.max(0), rtol=2e-3)
    np.testing.assert_allclose(mt["nominal_amplitude_deg"], late[0], rtol=2e-3)
    assert mt["worst_early_deg"] == pytest.approx(early.max(), rel=2e-3)
    assert mt["peak_dipole_Am2"] == pytest.approx(dip.max(), rel=2e-2)


def test_gradient_matches_central_differences(real, table, inertias,
                                              directional_derivatives):
    prob = _problem(real, table, inertias, [0.0], orbits=2)
    f = prob.value_and_grad(8.0)
    P, gv, fd = directional_derivatives(f, prob.npar, 5)
    assert gv == pytest.approx(fd, rel=1e-5, abs=1e-9)


def test_periodic_correction_is_the_same_in_every_orbit(real, table, inertias):
    prob = _problem(real, table, inertias, [0.0])
    P = np.random.default_rng(1).standard_normal(prob.npar)
    D = prob.gain(P) - table.K
    n = table.slots_per_orbit
    assert np.abs(D).max() > 0
    np.testing.assert_allclose(D[n:2 * n], D[:n], rtol=1e-12, atol=1e-18)
    full = _problem(real, table, inertias, [0.0], correction="table")
    assert full.npar == table.K.size
    np.testing.assert_allclose(full.gain(np.zeros(full.npar)),
                               table.K, rtol=1e-12, atol=0)


def test_tuning_lowers_the_worst_ratio_and_the_package_agrees(real, table, inertias):
    T = real.orbit.period_s
    epochs = [0.0, 0.5 * T]
    d = rm.tune_minimax_table(real, table, inertias=inertias, epochs=epochs, orbits=2,
                              settle_orbits=1, steps_per_orbit=240, stages=((8, 12),),
                              active=1, rounds=1, progress=False, **LIMITS)
    assert d.schedule == "time" and d.K.shape == table.K.shape
    assert d.kind == "periodic-lqr+tuned" and d.info["certified"] is False
    assert d.info["internal_jsr"] is None and d.parameters["orbit_map_limit"] is None
    before, after = d.info["before"], d.info["after"]
    assert after["worst_ratio"] < 0.9 * before["worst_ratio"]
    # the recorded worst cases are those of the returned table, by the package's simulation
    late, early, dip = _simulated(real, d, inertias, epochs, orbits=2)
    np.testing.assert_allclose(after["worst_amplitude_deg"], late.max(0), rtol=5e-3)
    assert after["peak_dipole_Am2"] == pytest.approx(dip.max(), rel=2e-2)
    # the active set started with the nominal and the worst other inertia
    rounds = d.info["rounds"]
    assert rounds[0]["inertias"][0] == 0 and len(rounds[0]["inertias"]) == 2
    assert d.parameters["epochs_s"] == epochs and d.parameters["field"]["model"] == "igrf"
    assert d.info["discretisation_change"]["amplitude_deg"] < 0.01 * max(late.max(), 1)


def test_bad_input(real, table, inertias):
    periodic = rm.design_periodic_lqr(rm.load_mission("cubesat"), phases=24, gain_input="torque")
    with pytest.raises(InputError, match="time table"):
        rm.tune_minimax_table(real, periodic, progress=False)
    with pytest.raises(InputError, match="tune_minimax_table"):
        rm.tune_minimax(real, table, progress=False)
    with pytest.raises(InputError, match="correction"):
        rm.tune_minimax_table(real, table, correction="slots", progress=False)
    with pytest.raises(InputError, match="settle_orbits"):
        rm.tune_minimax_table(real, table, orbits=3, settle_orbits=3, progress=False)
    with pytest.raises(InputError, match="epochs"):
        rm.tune_minimax_table(real, table, epochs=[-1.0], progress=False)
    with pytest.raises(InputError, match="active"):
        rm.tune_minimax_table(real, table, inertias=inertias, active=[7], progress=False)
    with pytest.raises(InputError, match="inertias"):
        rm.tune_minimax_table(real, table, inertias=np.eye(3), progress=False)
    # a response beyond the table's span is refused (the table has 0.3 days + its tail)
    with pytest.raises(InputError):
        rm.tune_minimax_table(real, table, inertias=inertias, epochs=[0.0], orbits=40,
                              progress=False)


def test_orbit_maps_match_the_joint_spectral_radius_maps(real, table, inertias):
    """The internal one-orbit maps (Taylor steps with the field at the step midpoints, scaled
    states) against the maps of rm.joint_spectral_radius (its own integrator; its resolution
    estimate is ~1e-5 here), two windows: 6e-4 at 480 steps per orbit, and the midpoint rule's
    second order (error / 4 with twice the steps) shows that the difference is the internal
    model's step error, not a wrong map."""
    T = real.orbit.period_s
    j = rm.joint_spectral_radius(real, table, days=2.001 * T / 86400.0, inertias=inertias,
                                 progress=False)
    assert j.map_error.max() < 1e-4
    errs = []
    for steps in (480, 960):
        prob = _problem(real, table, inertias, [0.0], map_orbits=2, map_limit=1.0,
                        steps_per_orbit=steps)
        M = np.asarray(prob.orbit_maps(prob.jnp.asarray(prob.K0)))      # (W, nJ, 6, 6)
        sc = prob.scale
        Mj = np.swapaxes(j.maps, 0, 1) / sc[:, None] * sc[None, :]     # scaled states
        assert M.shape == Mj.shape == (2, len(inertias), 6, 6)
        errs.append(np.max(np.linalg.norm(M - Mj, 2, axis=(-2, -1))
                           / np.linalg.norm(Mj, 2, axis=(-2, -1))))
    assert errs[0] < 1e-3 and 3.5 < errs[0] / errs[1] < 4.5


def test_the_orbit_map_goal_lowers_the_internal_joint_spectral_radius(real, table, inertias):
    """With a tight goal on the one-orbit maps' P-norms the tuning lowers the maps' JSR bound
    (recorded before and after at every inertia), which the package's JSR confirms."""
    T = real.orbit.period_s
    inertias = inertias[:2]                               # the nominal and one vertex
    kw = dict(inertias=inertias, epochs=[0.0], orbits=2, settle_orbits=1, steps_per_orbit=240,
              stages=((8, 8),), active=None, rounds=1, progress=False, **LIMITS)
    d = rm.tune_minimax_table(real, table, orbit_map_limit=0.2, map_days=3.001 * T / 86400.0,
                              **kw)
    rec = d.info["internal_jsr"]
    before_up, after_up = rec["before"]["worst_upper"], rec["after"]["worst_upper"]
    assert rec["orbits"] == 3 and len(rec["after"]["upper"]) == len(inertias)
    assert after_up < 0.9 * before_up
    j = rm.joint_spectral_radius(real, d, days=3.001 * T / 86400.0, inertias=inertias,
                                 progress=False)
    assert j.worst_upper == pytest.approx(after_up, rel=2e-2)


def test_bad_orbit_map_settings(real, table):
    with pytest.raises(InputError, match="orbit_map_limit"):
        rm.tune_minimax_table(real, table, orbit_map_limit=-1.0, progress=False)
    with pytest.raises(InputError, match="map_days"):
        rm.tune_minimax_table(real, table, orbit_map_limit=0.9, map_days=0.01, progress=False)
