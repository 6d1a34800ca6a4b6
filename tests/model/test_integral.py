"""Integral action: the angle integrals as controller states, through every layer of the loop.

Independent routes: the loop with a zero integral column is the 6-state loop plus a multiplier
at 1; in the periodic steady state an integrated angle has zero orbit mean (z(T) = z(0)); the
nonlinear simulation (a sampled controller accumulating the integral) against the linear loop
(the integral integrated with the plant); the numba engine against the numpy one.
"""

import numpy as np
import pytest

import robustmag as rm
from robustmag.errors import InputError
from robustmag.model.loop import PeriodicLoop, check_integral


@pytest.fixture(scope="module")
def cubesat():
    return rm.load_mission("cubesat")


@pytest.fixture(scope="module")
def design(cubesat):
    return rm.design_periodic_lqr(cubesat, integral=("yaw", "roll"), phases=24,
                                  gain_input="dipole")


def test_check_integral_names_indices_and_errors():
    assert check_integral(None) == ()
    assert check_integral("yaw") == ("yaw",)
    assert check_integral(["yaw", 0]) == ("roll", "yaw")        # canonical order
    for bad in (["yaw", "yaw"], ["heading"], [3], [True], 5):
        with pytest.raises(InputError, match="integral"):
            check_integral(bad)


def test_gain_columns_must_match_the_integrals():
    with pytest.raises(InputError, match=r"\(3, 7\)"):
        rm.Design(K=np.zeros((3, 6)), q=np.ones(3), integral=("yaw",))
    with pytest.raises(InputError, match="integrated angles"):
        rm.Design(K=np.zeros((3, 7)), q=np.ones(3))


def test_design_carries_the_integrals_and_round_trips(design, tmp_path):
    assert design.integral == ("roll", "yaw")
    assert design.gains.shape == (24, 3, 8)
    assert "integral roll/yaw" in design.label
    back = rm.Design.load(design.save(tmp_path / "d.json"))
    assert back.integral == design.integral
    np.testing.assert_array_equal(back.K, design.K)


def test_zero_integral_column_adds_a_multiplier_at_one():
    m = rm.load_mission("goce")
    d = rm.load_design("goce-periodic-lmi")
    K7 = np.concatenate([d.gains, np.zeros((d.phases, 3, 1))], axis=2)
    six = PeriodicLoop(m, d)
    seven = PeriodicLoop(m, K7, gain_input="dipole", integral=("pitch",))
    assert seven.nx == 7
    for ts in (None, 1.0):
        a = np.sort(np.abs(six.multipliers(ts).multipliers))[::-1]
        b = np.sort(np.abs(seven.multipliers(ts).multipliers))[::-1]
        assert b[0] == pytest.approx(1.0, abs=1e-9)
        np.testing.assert_allclose(b[1:4], a[:3], rtol=1e-7)


def test_riccati_gain_is_stabilising_and_matches_sampled_loop(cubesat, design):
    loop = PeriodicLoop(cubesat, design)
    rho_c = loop.spectral_radius()
    assert rho_c == pytest.approx(design.info["rho_nominal"], rel=1e-6)
    assert rho_c < 0.5
    # the 1 s sampled loop is within the O(Ts / T) difference of the continuous one
    assert loop.spectral_radius(1.0) == pytest.approx(rho_c, rel=2e-3)


def test_steady_state_integrated_angles_have_zero_mean(cubesat, design):
    ss = rm.steady_state(cubesat, design, residual_dipole_Am2=[0.002, -0.001, 0.003])
    assert ss.x.shape[-1] == 8
    T = ss.t_s[-1]
    for k in (0, 2):                                      # roll and yaw: integrated
        assert abs(np.trapezoid(ss.x[:, k], ss.t_s) / T) < 1e-9 * np.max(np.abs(ss.x[:, k]))
    # pitch is not integrated: its mean is not forced to zero
    assert abs(np.trapezoid(ss.x[:, 1], ss.t_s) / T) > 1e-6 * np.max(np.abs(ss.x[:, 1]))


def test_nonlinear_sampled_integrator_agrees_with_linear_loop(cubesat, design):
    # a tenth of the mission's residual dipole: a few tenths of a degree, the linear regime
    m0 = np.asarray(cubesat.spacecraft.residual_dipole_Am2) / 10
    lin = rm.simulate(cubesat, design, orbits=6, model="linear", residual_dipole_Am2=m0)
    nl = rm.simulate(cubesat, design, orbits=6, model="nonlinear", residual_dipole_Am2=m0)
    assert nl.inputs["integral"] == ["roll", "yaw"]
    np.testing.assert_allclose(nl.steady_amplitude_deg, lin.steady_amplitude_deg, rtol=0.03)
    a = rm.simulate(cubesat, design, orbits=1, model="nonlinear", engine="numpy")
    b = rm.simulate(cubesat, design, orbits=1, model="nonlinear", engine="numba")
    np.testing.assert_allclose(a.x, b.x, rtol=0, atol=1e-12)


def test_certify_and_monte_carlo_take_integral_designs(cubesat, design):
    c = rm.certify(cubesat, design, samples=5)
    assert c.verdict in ("stable", "unstable")
    mc = rm.monte_carlo(cubesat, design, samples=3, orbits=2, model="linear", progress=False)
    assert mc.inputs["integral"] == ["roll", "yaw"]


def test_proof_refuses_integral_designs(cubesat, design):
    with pytest.raises(InputError, match="integrals"):
        rm.prove(cubesat, design, sample_time_s=1.0)
