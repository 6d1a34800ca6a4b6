"""Batched Monte Carlo over the inertia box."""

from __future__ import annotations

import json

import numpy as np
import pytest

import robustmag as rm
from robustmag.errors import InputError
from robustmag.simulation.montecarlo import MonteCarloResult, monte_carlo
from robustmag.simulation.nonlinear import simulate_nonlinear




@pytest.fixture(scope="module")
def small(goce, lqr):
    return monte_carlo(goce, lqr, samples=6, orbits=3, seed=7, progress=False, chunk=16)


def test_runs_labels_and_inertias(goce, small):
    box = goce.spacecraft.inertia_box
    assert isinstance(small, MonteCarloResult)
    assert small.n_runs == 1 + 32 + 6
    assert small.labels[0] == "nominal" and small.labels[1] == "vertex 0"
    assert small.labels[-1] == "sample 5"
    np.testing.assert_array_equal(small.inertias_kgm2[0], goce.spacecraft.inertia_kgm2)
    np.testing.assert_array_equal(small.inertias_kgm2[1:33], box.vertices())
    np.testing.assert_array_equal(small.inertias_kgm2[33:], box.sample(6, 7))
    assert small.metrics["steady_amplitude_deg"].shape == (39, 3)
    assert small.metrics["diverged"].dtype == bool
    assert small.inputs["residual_dipole_Am2"] == [2.0, 2.0, 2.0]     # the mission's by default
    assert small.seed == 7 and small.inputs["model"] == "nonlinear"


def test_worst_and_summary_are_consistent(small):
    amp = small.metrics["steady_amplitude_deg"].max(axis=1)
    box = small.box_mask
    assert not box[0] and box[1:].all()
    assert small.worst_index == int(np.argmax(np.where(box, amp, -np.inf)))
    np.testing.assert_array_equal(small.worst.steady_amplitude_deg,
                                  small.metrics["steady_amplitude_deg"][small.worst_index])
    s = small.summary["steady_amplitude_deg"]
    np.testing.assert_allclose(s["worst"], small.metrics["steady_amplitude_deg"][box].max(axis=0))
    assert np.all(np.array(s["p50"]) <= np.array(s["p95"])) and np.all(np.array(s["p95"]) <= s["worst"])
    assert small.summary["n_runs"] == 38 and small.summary["n_diverged"] == 0
    assert small.summary["n_tumbled"] == small.tumbled == 0 and small.diverged == 0


def test_kept_histories_match_direct_runs(goce, lqr, small):
    k = small.worst_index
    direct = simulate_nonlinear(goce, lqr, orbits=3, inertia=small.inertias_kgm2[k],
                                residual_dipole_Am2=(2, 2, 2))
    np.testing.assert_array_equal(small.worst.x, direct.x)
    nominal = simulate_nonlinear(goce, lqr, orbits=3, residual_dipole_Am2=(2, 2, 2))
    np.testing.assert_array_equal(small.nominal.x, nominal.x)
    assert small.worst.x.base is None or small.worst.x.base.shape == small.worst.x.shape


def test_to_dict_is_json(small):
    d = small.to_dict()
    text = json.dumps(d, allow_nan=False)
    back = json.loads(text)
    assert back["worst_label"] == small.worst_label and len(back["labels"]) == 39
    assert "angles_deg" not in back["worst"]
    h = small.to_dict(histories=True)
    json.dumps(h, allow_nan=False)
    assert len(h["worst"]["angles_deg"]) == small.worst.x.shape[0]
    rows = small.table()
    assert rows[0]["label"] == "nominal" and len(rows) == 39
    json.dumps(rows, allow_nan=False)


def test_chunking_and_seed_reproducibility(goce, lqr, small):
    again = monte_carlo(goce, lqr, samples=6, orbits=3, seed=7, progress=False, chunk=5)
    for name, v in small.metrics.items():
        np.testing.assert_array_equal(again.metrics[name], v)
    assert again.worst_index == small.worst_index
    other = monte_carlo(goce, lqr, samples=6, orbits=3, seed=8, progress=False,
                        include_vertices=False, include_nominal=False)
    assert other.n_runs == 6 and other.nominal is None
    assert not np.allclose(other.inertias_kgm2, small.inertias_kgm2[33:])


def test_linear_model_and_other_criteria(goce, lqr):
    res = monte_carlo(goce, lqr, samples=4, orbits=3, seed=1, model="linear", include_vertices=False,
                      worst_by="roll", progress=False)
    assert res.inputs["model"] == "linear" and res.n_runs == 5
    roll = res.metrics["steady_amplitude_deg"][1:, 0]
    assert res.worst_index == 1 + int(np.argmax(roll))
    # a run that tumbles beyond 90 deg is the worst whatever its numbers: tumbled, not diverged
    # (its state stays finite), and +inf in the summary
    x0 = np.r_[np.deg2rad([30.0, 30.0, 30.0]), 0, 0, 0]
    bad = monte_carlo(goce, lqr, samples=2, orbits=2, seed=1, include_vertices=False, x0=x0,
                      worst_by="peak_dipole", progress=False)
    assert bad.summary["n_tumbled"] == bad.tumbled == 2 and bad.summary["n_diverged"] == 0
    assert bad.diverged == 0 and not bad.metrics["diverged"].any()
    assert bad.metrics["tumbled"][bad.worst_index]
    assert np.max(bad.metrics["max_angle_deg"][bad.worst_index]) > 90
    assert bad.to_dict()["summary"]["settling_orbits"]["worst"] is None       # +inf -> null


def test_progress_bar_runs(goce, lqr, capsys):
    monte_carlo(goce, lqr, samples=2, orbits=0.5, include_vertices=False, progress=True, chunk=1)
    assert "monte carlo" in capsys.readouterr().err


def test_periodic_and_dipole_designs_pass_through(goce, lqr):
    """monte_carlo hands the design to the simulator: a periodic torque design and a periodic
    dipole design give the same runs as direct simulations; 0 switches the residual dipole off."""
    periodic = rm.Design(K=np.stack([lqr.K, 0.7 * lqr.K, 1.3 * lqr.K]), q=lqr.q)
    Kd = np.stack([f * 1e5 * lqr.K / np.abs(lqr.K).max() for f in (1.0, 0.5)])
    dipole = rm.Design(K=Kd, q=lqr.q, gain_input="dipole")
    for design in (periodic, dipole):
        mc = monte_carlo(goce, design, samples=2, orbits=0.2, seed=3, include_vertices=False,
                         residual_dipole_Am2=0, progress=False)
        assert mc.inputs["residual_dipole_Am2"] == [0.0, 0.0, 0.0]
        assert mc.inputs["gain_input"] == design.gain_input
        assert mc.inputs["gain_phases"] == design.phases
        direct = simulate_nonlinear(goce, design, orbits=0.2, residual_dipole_Am2=0)
        np.testing.assert_array_equal(mc.nominal.x, direct.x)
        k = mc.worst_index
        one = simulate_nonlinear(goce, design, orbits=0.2, residual_dipole_Am2=0,
                                 inertia=mc.inertias_kgm2[k])
        np.testing.assert_array_equal(mc.worst.dipole_Am2, one.dipole_Am2)


def test_short_repr(small):
    text = repr(small)
    assert text.startswith("MonteCarloResult(nonlinear, 39 runs of 3 orbits, 0 of 38 box runs "
                           "diverged, 0 tumbled, worst steady roll/pitch/yaw ")
    assert small.worst_label in text and "\n" not in text and "array" not in text
    assert len(text) < 250


def test_json_conversion_is_the_shared_converter(small):
    """to_dict goes through robustmag.serialize.jsonable: non-finite numbers -> null."""
    from robustmag.serialize import jsonable
    d = small.to_dict()
    assert d["metrics"] == jsonable(small.metrics)
    assert d["summary"] == jsonable(small.summary)
    import robustmag.simulation.montecarlo as mod
    assert not hasattr(mod, "_jsonable")


@pytest.mark.parametrize("kwargs, field", [
    ({"samples": -1}, "samples"), ({"samples": 2.5}, "samples"),
    ({"samples": 0, "include_vertices": False}, "samples"),
    ({"orbits": 0}, "orbits"), ({"seed": -3}, "seed"), ({"model": "nonlinaer"}, "model"),
    ({"worst_by": "yaw"}, "worst_by"), ({"chunk": 0}, "chunk"), ({"progress": "no"}, "progress"),
    ({"include_vertices": 1}, "include_vertices"), ({"residual_dipole_Am2": (1, 2)}, "residual_dipole_Am2"),
    ({"residual_dipole_Am2": True}, "residual_dipole_Am2"),
    ({"inertia": np.eye(3)}, "inertia"), ({"engine": "gpu"}, "engine"),
])
def test_bad_input_raises(goce, lqr, kwargs, field):
    with pytest.raises(InputError) as exc:
        monte_carlo(goce, lqr, **{"samples": 1, "orbits": 0.05, "include_vertices": False,
                                  "progress": False, **kwargs})
    assert exc.value.field == field
