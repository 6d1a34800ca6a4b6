"""The shipped minimax-tuned GOCE design: what its file records is what the package computes now,
and it meets the dipole-field goals over the box (worst steady angle <= 0.8 deg on every axis,
nominal roll and yaw <= 0.1 deg, dipoles <= 50 A m^2 steady and from x0 at start phases it was
not tuned on, certified rho <= 0.5). In IGRF-14 it tumbles: the recommended GOCE design,
rm.load_design("goce"), is goce-joint-minimax (tests/design/test_joint_minimax_design.py)."""

import numpy as np
import pytest

import robustmag as rm
from robustmag.simulation.linear import simulate_linear


@pytest.fixture(scope="module")
def design():
    return rm.load_design("goce-minimax")


@pytest.fixture(scope="module")
def inertias(goce):
    box = goce.spacecraft.inertia_box
    return np.concatenate([goce.spacecraft.inertia_kgm2[None], box.vertices()])


def test_file_says_what_it_is(design):
    assert design.kind == "periodic-lqr+tuned" and design.periodic
    assert design.schedule == "field" and design.gain_input == "torque"
    assert design.K.shape == (48, 3, 6) and design.integral == ()
    assert design.info["certified"] is True
    assert design.parameters["angle_limit_deg"] == 0.7
    assert design.parameters["dipole_limit_Am2"] == 45.0
    assert design.parameters["transient_starts"] == 96
    assert design.parameters["transient_orbits"] == 2


def test_steady_state_over_the_box_meets_the_goals(goce, design, inertias):
    ss = rm.steady_state(goce, design, inertia=inertias, steps_per_orbit=2400)
    assert np.all(ss.stable)
    worst = np.max(ss.amplitude_deg, axis=0)
    assert np.all(worst <= 0.8)
    assert ss.amplitude_deg[0][0] <= 0.1 and ss.amplitude_deg[0][2] <= 0.1
    assert np.max(ss.peak_dipole_Am2) <= 50
    rec = design.info["steady_state"]
    np.testing.assert_allclose(worst, rec["worst_amplitude_deg"], rtol=1e-6)
    np.testing.assert_allclose(ss.amplitude_deg[0], rec["nominal_amplitude_deg"], rtol=1e-6)
    # the tuning's internal model (degree-5 Taylor maps) agrees with the package's RK4
    # (576 steps per orbit in the last run: 0.5 % from RK4 at 2400)
    np.testing.assert_allclose(worst, design.info["after"]["worst_amplitude_deg"], rtol=1e-2)


def test_the_box_samples_and_the_transient_stay_within_the_goals(goce, design, inertias):
    J = goce.spacecraft.inertia_box.sample(100, seed=1)
    ss = rm.steady_state(goce, design, inertia=J, steps_per_orbit=500)
    assert np.all(ss.stable) and np.all(np.max(ss.amplitude_deg, axis=0) <= 0.8)
    # the transient from x0 was tuned from 96 start phases (a gain phase's start and middle) over
    # two orbits; checked here (RK4, not the tuning's model) from the starts a quarter into every
    # other gain phase, which it was not tuned on: nominal, and over the box at the last eighth of
    # the orbit, where the last tuning but one peaked (57 A m^2 before the two-orbit run)
    T = goce.orbit.period_s
    for k in range(0, 48, 2):
        sim = simulate_linear(goce, design, orbits=3, t0_s=(k + 0.25) * T / 48)
        assert np.max(sim.peak_dipole_Am2) <= 50, k
    for k in (42.25, 44.25, 46.25):
        sim = simulate_linear(goce, design, orbits=3, t0_s=k * T / 48, inertia=inertias)
        assert np.max(sim.peak_dipole_Am2) <= 50, k


@pytest.mark.parametrize("ts, key", [(None, "continuous"),
                                     pytest.param(1.0, "sampled 1 s", marks=pytest.mark.slow)])
def test_certificates_are_what_the_file_records(goce, design, ts, key):
    c = rm.certify(goce, design, samples=500, seed=0, search=True, sample_time_s=ts)
    assert c.verdict == "stable" and c.worst_rho <= 0.5
    assert c.worst_rho == pytest.approx(design.info["certificates"][key]["worst_rho"], rel=1e-6)
