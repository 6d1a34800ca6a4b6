"""Periodic LQR of GOCE's true loop with the dipole as input."""

import numpy as np
import pytest

import robustmag as rm


@pytest.fixture(scope="module")
def periodic_design():
    return rm.design_periodic_lqr(rm.load_mission("goce"))


def test_design_shape_and_kind(periodic_design):
    d = periodic_design
    assert d.kind == "periodic-lqr" and d.gain_input == "dipole"
    assert d.K.shape == (96, 3, 6) and d.periodic and np.allclose(d.q, 1.0)
    assert d.info["rho_nominal"] < 1 and max(d.info["exponents_re_w0"]) < 0
    assert d.parameters["W_source"] == "bryson"


def test_goce_certified_at_nominal_and_vertices(periodic_design):
    goce = rm.load_mission("goce")
    c = rm.certify(goce, periodic_design, samples=4, search=False)
    assert c.verdict == "stable"
    assert c.nominal_rho < 0.6 and c.worst_rho < 0.65          # measured 0.556 / 0.589


def test_gain_matches_loop_multipliers(periodic_design):
    """The kernel's closed-loop radius equals the PeriodicLoop's (dipole input, same gains)."""
    goce = rm.load_mission("goce")
    rho = float(np.max(rm.PeriodicLoop(goce, periodic_design).multipliers().spectral_radius))
    assert np.isclose(rho, periodic_design.info["rho_nominal"], rtol=1e-5)


def test_bad_phases():
    with pytest.raises(rm.InputError, match="phases"):
        rm.design_periodic_lqr("goce", phases=0)


@pytest.fixture(scope="module")
def torque_design():
    return rm.design_periodic_lqr(rm.load_mission("goce"), gain_input="torque", q=(2, 1, 1),
                                  phases=24, schedule="field")


def test_torque_input_design(torque_design):
    """Torque input through the projection: the kernel's closed loop (input B Gamma(q, b(t)),
    phase-averaged gain) equals the PeriodicLoop's torque loop with the same gains and q."""
    d = torque_design
    assert d.gain_input == "torque" and d.schedule == "field" and d.K.shape == (24, 3, 6)
    assert np.allclose(d.q, (2, 1, 1)) and d.parameters["R_source"] == "bryson torque (R_T)"
    goce = rm.load_mission("goce")
    rho = float(rm.PeriodicLoop(goce, d).multipliers().spectral_radius)
    assert np.isclose(rho, d.info["rho_nominal"], rtol=1e-5) and rho < 1
    # the realised torque is perpendicular to the measured field (the projection): b' F(t) = 0
    loop = rm.PeriodicLoop(goce, d)
    t = np.linspace(0.0, loop.period_s, 37)
    F, b = loop.feedback(t), loop.field(t)
    assert np.max(np.abs(np.einsum("ti,tij->tj", b / np.linalg.norm(b, axis=1)[:, None], F))) \
        < 1e-12 * np.abs(F).max()


def test_periodic_lqr_bad_options():
    with pytest.raises(rm.InputError, match="gain_input"):
        rm.design_periodic_lqr("goce", gain_input="current")
    with pytest.raises(rm.InputError, match="schedule"):
        rm.design_periodic_lqr("goce", schedule="clock")
    with pytest.raises(rm.InputError, match="q"):
        rm.design_periodic_lqr("goce", gain_input="torque", q=(1, -1, 1))
