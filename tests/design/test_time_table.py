"""Time-table gains: the LQR along a field that is not periodic (``schedule="time"``).

Independent routes: in a periodic field the Riccati equation over a long horizon has the periodic
solution as its unique stabilising solution, so the time table must be the periodic design's
gains repeated; the loop, simulations and joint spectral radius of that repeated table must equal
the periodic design's. Along a field that drifts, the gains in the span must not depend on the
tail (the terminal value's influence decays).
"""

import math

import numpy as np
import pytest

import robustmag as rm
from robustmag.design.common import Design
from robustmag.errors import InputError
from robustmag.model.field import DipoleField
from robustmag.model.loop import PeriodicLoop
from robustmag.simulation.nonlinear import simulate_nonlinear

PHASES = 24


class NotPeriodic:
    """A field object that says it is not periodic; ``drift_deg`` tilts it over a day."""

    def __init__(self, mission, drift_deg=0.0):
        self.base = DipoleField.from_mission(mission)
        self.period_s = self.base.period_s
        self.periodic = False
        self.drift = math.radians(drift_deg)
        self.xi = math.radians(self.base.xi_deg)

    def __call__(self, t):
        t = np.asarray(t, dtype=float)
        if self.drift == 0.0:
            return self.base(t)
        xi = self.xi + self.drift * np.sin(2 * np.pi * t / 86400.0)
        th = 2 * np.pi * t / self.period_s
        s = self.base.strength_T
        return s * np.stack([np.sin(xi) * np.cos(th), -np.cos(xi), 2 * np.sin(xi) * np.sin(th)],
                            axis=-1)


@pytest.fixture(scope="module")
def cubesat():
    return rm.load_mission("cubesat")


@pytest.fixture(scope="module")
def periodic(cubesat):
    return rm.design_periodic_lqr(cubesat, phases=PHASES, gain_input="torque")


@pytest.fixture(scope="module")
def table(cubesat):
    return rm.design_periodic_lqr(cubesat, phases=PHASES, gain_input="torque",
                                  field=NotPeriodic(cubesat), days=0.2)


def test_table_in_a_periodic_field_is_the_periodic_gain_repeated(periodic, table, cubesat):
    orbits = math.ceil(0.2 * 86400 / cubesat.orbit.period_s)
    assert table.schedule == "time" and table.slots_per_orbit == PHASES
    assert table.gains.shape == (orbits * PHASES, 3, 6) and table.time_span_orbits == orbits
    tiled = np.tile(periodic.gains, (orbits, 1, 1))
    # both Riccati solves converge to rtol = 1e-6 (step size) and 1e-9 (periodicity)
    assert np.max(np.abs(table.gains - tiled)) <= 1e-5 * np.max(np.abs(tiled))


def test_table_loop_simulations_and_jsr_equal_the_periodic_design(periodic, table, cubesat):
    exact = Design(K=np.tile(periodic.gains, (int(table.time_span_orbits), 1, 1)), q=periodic.q,
                   gain_input="torque", schedule="time", slots_per_orbit=PHASES)
    t = np.linspace(0, 3 * cubesat.orbit.period_s, 301)
    assert np.array_equal(PeriodicLoop(cubesat, exact).gain(t), PeriodicLoop(cubesat, periodic).gain(t))
    J = cubesat.spacecraft.inertia_box.vertices()[:3]
    for engine, orbits in (("numba", 2.0), ("numpy", 0.25)):
        a = simulate_nonlinear(cubesat, exact, orbits=orbits, inertia=J, engine=engine, t0_s=1000.0)
        b = simulate_nonlinear(cubesat, periodic, orbits=orbits, inertia=J, engine=engine,
                               t0_s=1000.0)
        assert np.array_equal(a.x, b.x)
    la = rm.simulate(cubesat, exact, orbits=2, model="linear")
    lb = rm.simulate(cubesat, periodic, orbits=2, model="linear")
    assert np.allclose(la.x, lb.x, rtol=0, atol=1e-12)
    ja = rm.joint_spectral_radius(cubesat, exact, days=0.1, inertias="nominal", steps=240)
    rho = rm.certify(cubesat, periodic, samples=0, search=False).nominal_rho
    assert ja.verdict == "stable"
    # the one-orbit maps are all the monodromy: the bounds bracket the Floquet radius
    assert ja.worst_lower <= rho * (1 + 1e-4) and ja.worst_upper >= rho * (1 - 1e-4)
    assert ja.worst_upper <= rho * 1.01


def test_table_gains_do_not_depend_on_the_tail(cubesat):
    f = NotPeriodic(cubesat, drift_deg=8.0)
    short = rm.design_periodic_lqr(cubesat, phases=PHASES, gain_input="torque", field=f, days=0.1)
    long = rm.design_periodic_lqr(cubesat, phases=PHASES, gain_input="torque", field=f, days=0.3)
    n = short.gains.shape[0]
    first = slice(0, 2 * PHASES)                 # >= 6 orbits (the tail) before the short end
    assert not np.allclose(short.gains[:PHASES], short.gains[-PHASES:], rtol=1e-3)   # it drifts
    assert np.max(np.abs(short.gains[first] - long.gains[first])) \
        <= 1e-4 * np.max(np.abs(long.gains[:n]))


def test_time_table_refusals_and_boundaries(table, cubesat):
    loop = PeriodicLoop(cubesat, table)
    end = loop.time_span_s()[1]
    assert loop.phase_index(end) == table.gains.shape[0] - 1          # the end point is inside
    assert loop.phase_index(0.0) == 0 and not loop.periodic_loop
    with pytest.raises(InputError, match="outside the time-scheduled gain's table"):
        loop.phase_index(end * 1.001)
    with pytest.raises(InputError, match="table over time"):
        rm.certify(cubesat, table, samples=0)
    with pytest.raises(InputError, match="table over time"):
        rm.steady_state(cubesat, table)
    with pytest.raises(InputError, match="table over time"):
        rm.prove(cubesat, table)
    with pytest.raises(InputError, match="outside"):
        simulate_nonlinear(cubesat, table, orbits=1, t0_s=end)
    with pytest.raises(InputError, match="days"):
        rm.design_periodic_lqr(cubesat, phases=PHASES, days=1.0)          # periodic field
    with pytest.raises(InputError, match="schedule"):
        rm.design_periodic_lqr(cubesat, phases=PHASES, field=NotPeriodic(cubesat),
                               schedule="field")


def test_time_table_design_file_and_validation(table, tmp_path):
    back = Design.load(table.save(tmp_path / "t.json"))
    assert back.schedule == "time" and back.slots_per_orbit == PHASES
    assert np.array_equal(back.gains, table.gains)
    assert "time table" in back.label
    with pytest.raises(InputError, match="slots_per_orbit"):
        Design(K=np.zeros((48, 3, 6)), q=np.ones(3), schedule="time")
    with pytest.raises(InputError, match="slots_per_orbit"):
        Design(K=np.zeros((48, 3, 6)), q=np.ones(3), slots_per_orbit=24)
    with pytest.raises(InputError, match="at least one orbit"):
        Design(K=np.zeros((12, 3, 6)), q=np.ones(3), schedule="time", slots_per_orbit=24)


def test_time_table_along_igrf(cubesat):
    # the real path: a mission whose field is IGRF-14 gets a time table by default; it flies in
    # that field (nonlinear, a box vertex) and its one-orbit maps contract
    real = rm.load_mission("cubesat", field="igrf")
    d = rm.design_periodic_lqr(real, phases=PHASES, gain_input="torque", days=0.15)
    assert d.schedule == "time" and d.parameters["field"]["model"].lower().startswith("igrf")
    J = real.spacecraft.inertia_box.vertices()[[0, -1]]
    r = simulate_nonlinear(real, d, orbits=2, inertia=J)
    assert r.inputs["field_periodic"] is False and not np.any(r.tumbled)
    j = rm.joint_spectral_radius(real, d, days=0.1, inertias=J, steps=240)
    assert j.verdict == "stable" and j.worst_upper < 1
