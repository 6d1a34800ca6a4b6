import os

import numpy as np
import pytest

os.environ.setdefault("MPLBACKEND", "Agg")

import robustmag as rm  # noqa: E402


@pytest.fixture(scope="session")
def goce():
    return rm.load_mission("goce")


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


@pytest.fixture(scope="session")
def lqr(goce):
    """The thesis's final design (q1 = 13) on the corrected averaged model."""
    return rm.design_lqr(goce, q=(13, 1, 1), gamma_bar="corrected")


@pytest.fixture(scope="session")
def directional_derivatives():
    """``check(f, n, seed) -> (P, g . v, central difference)``: a jitted ``P -> (value,
    gradient)`` at a random point ``P`` (n entries, scale 0.02) along a random unit direction
    ``v`` (step 1e-5) -- the gradient tests of the minimax tunings."""
    def check(f, n, seed):
        r = np.random.default_rng(seed)
        P = 0.02 * r.standard_normal(n)
        v = r.standard_normal(n)
        v /= np.linalg.norm(v)
        _, g = f(P)
        eps = 1e-5
        fd = (float(f(P + eps * v)[0]) - float(f(P - eps * v)[0])) / (2 * eps)
        return P, float(np.dot(np.asarray(g), v)), fd
    return check


@pytest.fixture(scope="session")
def igrf_vertex_runs():
    """``runs(mission, design, inertias, field) -> (worst, nominal)``: the nonlinear runs of
    the real-field Monte Carlo at ``inertias`` (the first the nominal one; its three epochs, 16
    orbits, saturation), asserting none tumbles; the worst max |angle| after orbit 3 over the
    others and the nominal's, per axis [deg]."""
    from robustmag.simulation.nonlinear import simulate_nonlinear

    def runs(mission, design, inertias, field):
        worst, nominal = np.zeros(3), np.zeros(3)
        for e in np.arange(3) * 86400.0 / 3:
            r = simulate_nonlinear(mission, design, orbits=16, inertia=inertias, field=field,
                                   t0_s=e)
            assert not np.any(r.tumbled)
            late = r.orbit_amplitude_deg[:, 3:].max(axis=1)               # after orbit 3
            worst, nominal = np.maximum(worst, late[1:].max(0)), np.maximum(nominal, late[0])
        return worst, nominal
    return runs
