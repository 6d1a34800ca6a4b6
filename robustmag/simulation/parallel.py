"""Execution of Monte Carlo chunks: in this process, or as tasks on a dask.distributed cluster.

``scheduler`` of :func:`~robustmag.simulation.montecarlo.monte_carlo`:

* ``None``: the chunks run one after the other in this process (each chunk a batched
  simulation; the numba engine spreads a chunk over the cores with threads);
* ``"local"``: a :class:`distributed.LocalCluster` is started for the call (``n_workers``
  processes, default 2, one thread each; ``processes=False`` for threads in this process) and
  closed at the end;
* an address (``"tcp://host:8786"``, ``"host:8786"``, ``"inproc://..."``): a
  :class:`distributed.Client` connects to
  a running scheduler (``dask scheduler`` and ``dask worker`` started by you) and is closed at
  the end; the cluster stays up;
* a :class:`distributed.Client`: used as it is and left open.

Every chunk is one task; the results are merged in chunk order, so they are identical to the
serial run whatever the number of workers or the order in which the tasks finish.
"""

from __future__ import annotations

import contextlib
import logging
import re

from ..errors import InputError

DEFAULT_WORKERS = 2
#: Seconds to wait for a scheduler given by its address.
CONNECT_TIMEOUT_S = 10.0
_ADDRESS = re.compile(r"^([a-z]+://\S+|[\w.\-\[\]:]+:\d+)$")


def _distributed():
    try:
        import distributed
    except ImportError:  # pragma: no cover - distributed is installed in the dev environment
        raise InputError("scheduler: dask.distributed is not installed; pip install distributed, "
                         "or use scheduler=None (serial)", "scheduler") from None
    return distributed


def check_scheduler(scheduler, n_workers, processes) -> tuple:
    """Validate ``(scheduler, n_workers, processes)``; returns them with the defaults filled in."""
    if n_workers is not None or processes is not None:
        if scheduler != "local":
            which = "n_workers" if n_workers is not None else "processes"
            raise InputError(f"{which}: only with scheduler='local' (it sizes the local cluster "
                             f"started for the call), got scheduler={scheduler!r}", which)
    if scheduler is None:
        return None, None, None
    if isinstance(scheduler, str):
        if scheduler == "local":
            if n_workers is None:
                n_workers = DEFAULT_WORKERS
            if isinstance(n_workers, bool) or not isinstance(n_workers, int) or n_workers < 1:
                raise InputError(f"n_workers: expected a positive integer, got {n_workers!r}",
                                 "n_workers")
            if processes is None:
                processes = True
            if not isinstance(processes, bool):
                raise InputError(f"processes: expected True or False, got {processes!r}",
                                 "processes")
            return "local", n_workers, processes
        if _ADDRESS.match(scheduler):
            return scheduler, None, None
    elif isinstance(scheduler, _distributed().Client):
        return scheduler, None, None
    raise InputError(f"scheduler: expected None (serial), 'local' (a local dask cluster), a "
                     f"scheduler address such as 'tcp://127.0.0.1:8786', or a distributed.Client; "
                     f"got {scheduler!r}", "scheduler")


def describe(scheduler, n_workers, processes) -> dict:
    """JSON-friendly record of the execution (in the Monte Carlo's ``inputs``)."""
    if scheduler is None:
        return {"scheduler": "serial"}
    if scheduler == "local":
        return {"scheduler": "dask LocalCluster", "n_workers": n_workers, "processes": processes}
    if isinstance(scheduler, str):
        return {"scheduler": "dask", "address": scheduler}
    return {"scheduler": "dask client", "address": getattr(scheduler.scheduler, "address", None)
            if getattr(scheduler, "scheduler", None) is not None else None}


@contextlib.contextmanager
def client_for(scheduler, n_workers, processes):
    """A dask client for validated scheduler arguments (None for serial); closes what it opened."""
    if scheduler is None:
        yield None
        return
    if not isinstance(scheduler, str):
        yield scheduler
        return
    distributed = _distributed()
    if scheduler == "local":
        cluster = distributed.LocalCluster(n_workers=n_workers, threads_per_worker=1,
                                           processes=processes, dashboard_address=":0",
                                           silence_logs=logging.ERROR)
        try:
            client = distributed.Client(cluster)
            try:
                yield client
            finally:
                client.close()
        finally:
            cluster.close()
        return
    try:
        client = distributed.Client(scheduler, timeout=f"{CONNECT_TIMEOUT_S}s")
    except (OSError, TimeoutError) as exc:
        raise InputError(f"scheduler: could not connect to a dask scheduler at {scheduler!r} "
                         f"within {CONNECT_TIMEOUT_S:g} s ({type(exc).__name__}: {exc}); start one "
                         "(`dask scheduler`, then `dask worker ADDRESS`), or use "
                         "scheduler='local' or None", "scheduler") from None
    try:
        yield client
    finally:
        client.close()


def run_tasks(fn, tasks, client, on_done=None) -> list:
    """``[fn(t) for t in tasks]``, serially (``client`` None) or as dask tasks, in task order.

    ``on_done(task, result)`` is called as each task finishes (progress).
    """
    if client is None:
        out = []
        for t in tasks:
            out.append(fn(t))
            if on_done is not None:
                on_done(t, out[-1])
        return out
    distributed = _distributed()
    futures = [client.submit(fn, t, pure=False) for t in tasks]
    index = {f.key: k for k, f in enumerate(futures)}
    out = [None] * len(futures)
    try:
        for fut in distributed.as_completed(futures):
            k = index[fut.key]
            out[k] = fut.result()
            if on_done is not None:
                on_done(tasks[k], out[k])
    finally:
        for fut in futures:
            fut.release()
    return out
