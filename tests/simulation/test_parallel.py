"""Monte Carlo chunks as dask.distributed tasks: identical to the serial run."""

from __future__ import annotations

import numpy as np
import pytest

from robustmag.errors import InputError
from robustmag.simulation import parallel
from robustmag.simulation.montecarlo import monte_carlo

TINY = dict(samples=3, orbits=0.3, epochs=2, include_vertices=False, chunk=1, progress=False)


@pytest.fixture(scope="module")
def serial(goce, lqr):
    return monte_carlo(goce, lqr, **TINY)


def _assert_identical(a, b):
    assert a.labels == b.labels and a.worst_index == b.worst_index
    for name, v in a.metrics.items():
        np.testing.assert_array_equal(b.metrics[name], v)
    assert a.summary == b.summary
    np.testing.assert_array_equal(a.epochs_s, b.epochs_s)
    for name in ("x", "dipole_Am2", "control_torque_Nm", "orbit_amplitude_deg"):
        np.testing.assert_array_equal(getattr(a.worst, name), getattr(b.worst, name))
        np.testing.assert_array_equal(getattr(a.nominal, name), getattr(b.nominal, name))


class _Unpicklable:
    """A non-periodic field that cannot be pickled (like a field holding a cache or a handle):
    the workers must get its values, never the object."""

    periodic = False

    def __init__(self, mission):
        from robustmag.model.field import DipoleField
        self.base = DipoleField.from_mission(mission)

    @property
    def period_s(self):
        return self.base.period_s

    def __call__(self, t):
        t = np.asarray(t, dtype=float)
        return self.base(t) * (1 + 0.05 * np.sin(t / 7000.0))[..., None]

    def __getstate__(self):
        raise TypeError("this field cannot be pickled")


@pytest.fixture(scope="module")
def process_client():
    """Two worker processes, started once for the module (start-up, imports and the numba cache
    load take a few seconds)."""
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, processes=True, threads_per_worker=1,
                                  dashboard_address=":0") as cluster, \
            distributed.Client(cluster) as client:
        yield client


def test_process_workers_equal_serial(goce, lqr, serial, process_client):
    """One task per chunk (8 tasks) on two worker processes; the given client stays open."""
    mc = monte_carlo(goce, lqr, scheduler=process_client, **TINY)
    _assert_identical(serial, mc)
    assert process_client.status == "running"
    assert mc.inputs["execution"]["scheduler"] == "dask client"
    assert serial.inputs["execution"] == {"scheduler": "serial"}


def test_a_field_that_cannot_travel_is_sent_as_its_table(goce, lqr, process_client):
    fld = _Unpicklable(goce)
    with pytest.raises(TypeError):
        import pickle
        pickle.dumps(fld)
    for model in ("linear", "nonlinear"):
        kw = dict(TINY, model=model, field=fld, steps_per_orbit=500, output_per_orbit=100) \
            if model == "linear" else dict(TINY, field=fld)
        a = monte_carlo(goce, lqr, **kw)
        b = monte_carlo(goce, lqr, scheduler=process_client, **kw)
        _assert_identical(a, b)
        assert b.worst.inputs["field"] == a.worst.inputs["field"]
        assert a.worst.inputs["field"]["periodic"] is False


def test_local_scheduler_starts_and_closes_its_cluster(goce, lqr, serial, monkeypatch):
    """scheduler="local" with threads (processes=False): two workers, closed at the end."""
    distributed = pytest.importorskip("distributed")
    started = []

    class Recording(distributed.LocalCluster):
        def __init__(self, *a, **kw):
            super().__init__(*a, **kw)
            started.append(self)

    monkeypatch.setattr(distributed, "LocalCluster", Recording)
    mc = monte_carlo(goce, lqr, scheduler="local", processes=False, **TINY)
    _assert_identical(serial, mc)
    ex = mc.inputs["execution"]
    assert ex["scheduler"] == "dask LocalCluster" and ex["n_workers"] == 2 and not ex["processes"]
    assert len(started) == 1 and len(started[0].workers) == 0
    assert started[0].status.name == "closed"


@pytest.mark.slow
def test_local_process_cluster_equals_serial(goce, lqr, serial):
    """The default local cluster: 2 worker processes started and closed by the call (~15 s)."""
    mc = monte_carlo(goce, lqr, scheduler="local", **TINY)
    _assert_identical(serial, mc)
    assert mc.inputs["execution"]["processes"] is True and mc.inputs["execution"]["startup_s"] > 0


def test_scheduler_by_address(goce, lqr, serial):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=1, processes=False, threads_per_worker=2,
                                  dashboard_address=":0") as cluster:
        address = cluster.scheduler_address
        mc = monte_carlo(goce, lqr, scheduler=address, **TINY)
        assert len(cluster.scheduler.clients) <= 1          # our client was closed
    _assert_identical(serial, mc)
    ex = mc.inputs["execution"]
    assert ex["scheduler"] == "dask" and ex["address"] == address


@pytest.mark.parametrize("kwargs, field", [
    ({"scheduler": "nope"}, "scheduler"), ({"scheduler": 3}, "scheduler"),
    ({"scheduler": "local", "n_workers": 0}, "n_workers"),
    ({"scheduler": "local", "n_workers": 1.5}, "n_workers"),
    ({"scheduler": "local", "processes": "yes"}, "processes"),
    ({"n_workers": 2}, "n_workers"), ({"processes": False}, "processes"),
    ({"scheduler": "tcp://127.0.0.1:8786", "n_workers": 2}, "n_workers"),
])
def test_bad_scheduler_values_raise(goce, lqr, kwargs, field):
    with pytest.raises(InputError) as exc:
        monte_carlo(goce, lqr, samples=1, orbits=0.01, progress=False, **kwargs)
    assert exc.value.field == field
    assert "expected" in str(exc.value) or "only with" in str(exc.value)


def test_unreachable_scheduler_says_what_to_do(goce, lqr, monkeypatch):
    monkeypatch.setattr(parallel, "CONNECT_TIMEOUT_S", 0.5)
    with pytest.raises(InputError, match="could not connect.*dask scheduler") as exc:
        monte_carlo(goce, lqr, samples=1, orbits=0.01, progress=False,
                    scheduler="tcp://127.0.0.1:9")
    assert exc.value.field == "scheduler"
