"""Batched Monte Carlo over the inertia uncertainty box and over start epochs (the thesis
(Introzzi 2010, see docs/references.md) fig. 5.11).

The runs are the nominal (design) inertia, the 2^p vertices of the box and ``samples`` inertias
drawn uniformly in the box, each started at every epoch (start offset from the field's epoch;
one epoch, 0, by default); they are simulated in chunks, each chunk as one batched simulation
(nonlinear or linear periodic loop) of one epoch, and only the per-run metrics, the nominal run
and the worst run's histories are kept. Random samples alone miss the box's corners, hence the
vertices. The chunks run in this process or as tasks on a dask.distributed cluster
(:mod:`robustmag.simulation.parallel`), with identical results.
"""

from __future__ import annotations

import dataclasses
import functools
import time
import warnings
from dataclasses import dataclass, field

import numpy as np

from .. import validate
from ..errors import InputError
from ..mission import load_mission
from ..model.loop import PeriodicLoop, residual_dipole
from ..serialize import jsonable
from . import parallel
from .fields import MemoField, TableField, check_field, default_field, describe, is_dipole
from .result import TUMBLE_DEG, SimulationResult, beyond_small_angles, check_tumble_deg

MC_MODELS = ("nonlinear", "linear")
#: How the worst run is chosen (a run that diverged or went beyond 90 deg is always worse than
#: any other).
WORST_BY = ("steady_amplitude", "roll", "settling_orbits", "peak_dipole")
#: Empirical quantiles of the summary; method "higher": the smallest run value with at least
#: p % of the runs at or below it (defined even when some runs diverged, i.e. are +inf).
SUMMARY_PERCENTILES = (50, 95, 99)
DEFAULT_CHUNK = 128
#: ``epochs=k`` spreads k start times evenly over this span [s] (one day).
EPOCH_SPAN_S = 86400.0

_METRICS = ("steady_amplitude_deg", "settling_orbits", "settling_orbits_axis", "peak_dipole_Am2",
            "steady_dipole_Am2", "saturation_fraction", "diverged", "tumbled", "max_angle_deg",
            "orbit_amplitude_deg")
_FLAGS = ("diverged", "tumbled")


@dataclass(frozen=True)
class MonteCarloResult:
    """Result of :func:`monte_carlo`.

    Attributes
    ----------
    inertias_kgm2 : ndarray (n, 3, 3)
        Inertia of every run [kg m^2], body axes, in run order (epoch by epoch: the inertias of
        epoch 0, then those of epoch 1, ...).
    labels : tuple of str
        ``"nominal"``, ``"vertex k"`` or ``"sample k"`` for every run; with several epochs
        followed by ``", epoch e"``.
    metrics : dict of ndarray
        Per-run metrics (leading axis n): ``steady_amplitude_deg`` (n, 3) [deg] (roll, pitch,
        yaw; max |angle| over the last 2 orbits), ``settling_orbits`` (n,) and
        ``settling_orbits_axis`` (n, 3) [orbits], ``peak_dipole_Am2`` and ``steady_dipole_Am2``
        (n, 3) [A m^2], ``saturation_fraction`` (n,), ``diverged`` (n,) bool (the numerical
        solution became non-finite), ``tumbled`` (n,) bool (some |angle| beyond ``tumble_deg``
        at an output time, or diverged), ``max_angle_deg`` (n, 3) [deg] (max |angle| over the
        run) and ``orbit_amplitude_deg`` (n, n_orbits, 3) [deg] (max |angle| over every orbit
        of the run, ``n_orbits = ceil(orbits)``). Definitions in
        :mod:`robustmag.simulation.metrics` and :class:`SimulationResult`.
    summary : dict
        Over the box runs of every epoch (vertices and samples, not the nominal, which need not
        lie in the box): for every metric ``{"worst": ..., "p50": ..., "p95": ..., "p99": ...}``
        (per axis, and per orbit for ``orbit_amplitude_deg``); a run that diverged or went
        beyond 90 deg counts as +inf (its amplitudes mean nothing); plus ``n_runs``,
        ``n_diverged`` and ``n_tumbled`` (a tumbled run keeps its numbers in the quantiles).
    worst_index : int
        Index (into the run order) of the worst box run by ``worst_by``.
    worst_by : str
        Criterion of the worst run (see :data:`WORST_BY`).
    nominal : SimulationResult or None
        Histories of the nominal run.
    worst : SimulationResult
        Histories of the worst run.
    seed : int
        Seed of the inertia samples.
    inputs : dict
        Everything needed to reproduce the study.
    runtime_s : float
        Wall-clock time of the simulations [s] (a local cluster's start-up excluded; it is in
        ``inputs["execution"]``).
    epochs_s : ndarray (n,)
        Start of every run [s] from the field's epoch (an ascending node).
    """

    inertias_kgm2: np.ndarray
    labels: tuple
    metrics: dict
    summary: dict
    worst_index: int
    worst_by: str
    nominal: SimulationResult | None
    worst: SimulationResult
    seed: int
    inputs: dict = field(default_factory=dict)
    runtime_s: float = 0.0
    epochs_s: np.ndarray | None = None

    @property
    def n_runs(self) -> int:
        """Number of runs ((nominal + vertices + samples) x epochs)."""
        return len(self.labels)

    @property
    def tumbled(self) -> int:
        """Number of box runs that tumbled: some |angle| beyond ``inputs["tumble_deg"]`` (default
        30 deg) at an output time, or a non-finite state (``summary["n_tumbled"]``)."""
        return int(np.sum(self.metrics["tumbled"][self.box_mask]))

    @property
    def diverged(self) -> int:
        """Number of box runs whose numerical solution became non-finite
        (``summary["n_diverged"]``)."""
        return int(np.sum(self.metrics["diverged"][self.box_mask]))

    @property
    def orbit_amplitude_deg(self) -> np.ndarray:
        """``max |angle|`` per orbit of every run [deg], (n_runs, n_orbits, 3)."""
        return self.metrics["orbit_amplitude_deg"]

    @property
    def worst_label(self) -> str:
        """Label of the worst run."""
        return self.labels[self.worst_index]

    @property
    def box_mask(self) -> np.ndarray:
        """Boolean mask of the box runs (vertices and samples)."""
        return np.array([lab.split(",")[0] != "nominal" for lab in self.labels], dtype=bool)

    def __repr__(self) -> str:
        s = self.summary
        amp = s.get("steady_amplitude_deg", {}).get("worst")
        amp_txt = "n/a" if amp is None else "/".join("inf" if a is None else f"{a:.3g}" for a in amp)
        n_ep = len(self.inputs.get("epochs_s", [0.0]))
        ep = f" at {n_ep} epochs" if n_ep > 1 else ""
        return (f"MonteCarloResult({self.inputs.get('model', '?')}, {self.n_runs} runs of "
                f"{self.inputs.get('orbits', float('nan')):g} orbits{ep}, {s.get('n_diverged', 0)} "
                f"of {s.get('n_runs', 0)} box runs diverged, {s.get('n_tumbled', 0)} tumbled, "
                f"worst steady roll/pitch/yaw {amp_txt} deg "
                f"({self.worst_label}, by {self.worst_by}), seed {self.seed}, "
                f"{self.runtime_s:.3g} s)")

    def table(self) -> list[dict]:
        """One JSON-serialisable row per run: label, inertia, epoch and metrics (non-finite ->
        None)."""
        rows = []
        ep = np.zeros(self.n_runs) if self.epochs_s is None else self.epochs_s
        for k, lab in enumerate(self.labels):
            row = {"index": k, "label": lab, "inertia_kgm2": jsonable(self.inertias_kgm2[k]),
                   "epoch_s": float(ep[k])}
            for name in _METRICS:
                row[name] = jsonable(self.metrics[name][k])
            rows.append(row)
        return rows

    def to_dict(self, histories: bool = False) -> dict:
        """JSON-serialisable form; non-finite numbers (diverged runs) become None.

        Parameters
        ----------
        histories : bool
            Also include the time histories (time [orbits], angles [deg], dipole [A m^2]) of the
            nominal and the worst run.
        """
        def run(res):
            if res is None:
                return None
            d = jsonable(res.summary())
            if histories:
                d["t_orbits"] = jsonable(res.t_orbits)
                d["angles_deg"] = jsonable(res.angles_deg)
                d["dipole_Am2"] = jsonable(res.dipole_Am2)
            return d
        return {"labels": list(self.labels), "inertias_kgm2": jsonable(self.inertias_kgm2),
                "metrics": {k: jsonable(v) for k, v in self.metrics.items()},
                "summary": jsonable(self.summary), "worst_index": int(self.worst_index),
                "worst_label": self.worst_label, "worst_by": self.worst_by, "seed": self.seed,
                "nominal": run(self.nominal), "worst": run(self.worst),
                "epochs_s": None if self.epochs_s is None else jsonable(self.epochs_s),
                "inputs": jsonable(self.inputs), "runtime_s": float(self.runtime_s)}


def _copy_item(res: SimulationResult, k: int) -> SimulationResult:
    """Run k of a batched result with its own copies of the histories (frees the batch)."""
    it = res.item(k)
    return dataclasses.replace(
        it, x=np.array(it.x), dipole_Am2=np.array(it.dipole_Am2),
        control_torque_Nm=np.array(it.control_torque_Nm),
        disturbance_torque_Nm=np.array(it.disturbance_torque_Nm),
        steady_amplitude_deg=np.array(it.steady_amplitude_deg),
        settling_orbits_axis=np.array(it.settling_orbits_axis),
        peak_dipole_Am2=np.array(it.peak_dipole_Am2), steady_dipole_Am2=np.array(it.steady_dipole_Am2),
        inertia_kgm2=None if it.inertia_kgm2 is None else np.array(it.inertia_kgm2),
        orbit_amplitude_deg=np.array(it.orbit_amplitude_deg), max_angle_deg=np.array(it.max_angle_deg))


def _badness(metrics: dict, worst_by: str) -> np.ndarray:
    if worst_by == "steady_amplitude":
        v = np.max(metrics["steady_amplitude_deg"], axis=-1)
    elif worst_by == "roll":
        v = metrics["steady_amplitude_deg"][:, 0]
    elif worst_by == "settling_orbits":
        v = metrics["settling_orbits"]
    else:
        v = np.max(metrics["peak_dipole_Am2"], axis=-1)
    v = np.where(np.isfinite(v), v, np.inf)
    return np.where(beyond_small_angles(metrics["diverged"], metrics["max_angle_deg"]), np.inf, v)


def _summarise(metrics: dict, mask: np.ndarray) -> dict:
    out = {"n_runs": int(mask.sum()), "n_diverged": int(np.sum(metrics["diverged"][mask])),
           "n_tumbled": int(np.sum(metrics["tumbled"][mask]))}
    div = beyond_small_angles(metrics["diverged"], metrics["max_angle_deg"])[mask]
    for name in _METRICS:
        if name in _FLAGS:
            continue
        v = np.asarray(metrics[name][mask], dtype=float)
        v = np.where(div.reshape(div.shape + (1,) * (v.ndim - 1)) | ~np.isfinite(v), np.inf, v)
        entry = {"worst": np.max(v, axis=0)}
        for p in SUMMARY_PERCENTILES:
            entry[f"p{p}"] = np.percentile(v, p, axis=0, method="higher")
        out[name] = {k: jsonable(val) for k, val in entry.items()}
    return out



def epoch_offsets(epochs) -> np.ndarray:
    """Start offsets [s] from the field's epoch: ``k`` (int) evenly over one day
    (``j * 86400 / k``, ``j = 0 .. k - 1``), or the given offsets (1-D, finite)."""
    if isinstance(epochs, (int, np.integer)) and not isinstance(epochs, bool):
        k = validate.count(epochs, "epochs", 1)
        return np.arange(k) * (EPOCH_SPAN_S / k)
    if isinstance(epochs, (bool, str, bytes)) or epochs is None:
        raise InputError(f"epochs: expected a number of epochs (int >= 1) or an array of start "
                         f"offsets [s], got {epochs!r}", "epochs")
    try:
        E = np.array(epochs, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"epochs: expected a number of epochs (int >= 1) or an array of start "
                         f"offsets [s], got {epochs!r}", "epochs") from None
    if E.ndim != 1 or E.size == 0 or not np.all(np.isfinite(E)):
        raise InputError(f"epochs: expected a non-empty 1-D array of finite start offsets [s], got "
                         f"{epochs!r}", "epochs")
    return E


@dataclass(frozen=True)
class _Job:
    """What every chunk of a Monte Carlo shares (pickled to the dask workers)."""

    model: str
    mission: object
    design: object
    orbits: float
    m0: np.ndarray
    field: object
    tumble_deg: float
    worst_by: str
    options: dict


@dataclass(frozen=True)
class _Task:
    """One chunk: runs ``lo:hi`` (run order), their inertias, the epoch and the box mask."""

    lo: int
    hi: int
    inertia: np.ndarray
    t0_s: float
    box: np.ndarray
    nominal: bool
    field: object = None            # the epoch's table of the field (dask), else the job's


def run_chunk(job: _Job, task: _Task) -> dict:
    """Simulate one chunk; return its metrics, its worst box run and (run 0) the nominal run."""
    if job.model == "nonlinear":
        from .nonlinear import simulate_nonlinear as sim
    else:
        from .linear import simulate_linear as sim
    res = sim(job.mission, job.design, orbits=job.orbits, residual_dipole_Am2=job.m0,
              inertia=task.inertia, field=job.field if task.field is None else task.field,
              t0_s=task.t0_s, tumble_deg=job.tumble_deg,
              **job.options)
    metrics = {name: np.array(getattr(res, name), dtype=bool if name in _FLAGS else float)
               for name in _METRICS}
    bad = np.where(task.box, _badness(metrics, job.worst_by), -np.inf)
    k = int(np.argmax(bad))
    return {"metrics": metrics, "bad": float(bad[k]), "index": task.lo + k,
            "worst": _copy_item(res, k) if task.box[k] else None,
            "nominal": _copy_item(res, 0) if task.nominal else None}


def monte_carlo(mission, design, samples: int = 500, orbits: float = 10.0, seed: int = 0, *,
                model: str = "nonlinear", include_vertices: bool = True, include_nominal: bool = True,
                residual_dipole_Am2=None, worst_by: str = "steady_amplitude", progress: bool = True,
                chunk: int = DEFAULT_CHUNK, epochs=1, field=None, tumble_deg: float = TUMBLE_DEG,
                scheduler=None, n_workers: int | None = None, processes: bool | None = None,
                **options) -> MonteCarloResult:
    """Monte Carlo of a design over the inertia uncertainty box (thesis ch. 5.2.2, fig. 5.11).

    Parameters
    ----------
    mission : Mission or str
        Mission; its ``spacecraft.inertia_box`` is sampled.
    design : Design, PeriodicLoop or array_like (3, 6) / (N, 3, 6)
        The controller (the same for every inertia): constant or periodic gains, torque or dipole
        input, passed to the simulator.
    samples : int
        Number of inertias drawn uniformly in the box (>= 0; the thesis used 500).
    orbits : float
        Duration of every run [orbits] (long horizons, e.g. 16 orbits in a non-periodic field,
        are what ``orbit_amplitude_deg`` is for).
    seed : int
        Seed of the samples (``InertiaBox.sample(samples, seed)``).
    model : {"nonlinear", "linear"}
        :func:`~robustmag.simulation.nonlinear.simulate_nonlinear` (rigid body, sampled saturating
        controller) or :func:`~robustmag.simulation.linear.simulate_linear` (linear periodic loop).
    include_vertices : bool
        Also run the 2^p vertices of the box (labels ``"vertex k"``), which random samples miss.
    include_nominal : bool
        Also run the mission's nominal (design) inertia (label ``"nominal"``, run 0); it is
        reported but left out of the summary and the worst-case search, since it need not lie
        in the box (it does not for the thesis's GOCE).
    residual_dipole_Am2 : None, float or array_like (3,)
        Residual dipole [A m^2], body axes: None (default) -> the mission's
        (``spacecraft.residual_dipole_Am2``, 2 A m^2 per axis for GOCE), a number -> on every
        axis (0 switches it off), or three numbers.
    worst_by : {"steady_amplitude", "roll", "settling_orbits", "peak_dipole"}
        Criterion of the worst run: max steady amplitude over the axes, steady roll amplitude,
        settling time, or max peak dipole over the axes. Runs that diverged or went beyond
        90 deg are the worst.
    progress : bool
        Show a tqdm progress bar over the runs (on stderr).
    chunk : int
        Runs per batched simulation, and per dask task (memory against vectorisation: a chunk
        of 128 runs at 10 orbits and 400 outputs per orbit needs about 0.2 GB).
    epochs : int or array_like
        Start times of the runs [s from the field's epoch, an ascending node]: an int ``k``
        spreads k starts evenly over one day (``j * 86400 s / k``; the default 1 is the single
        start at the epoch), an array gives the offsets. Every inertia runs at every epoch
        (``runs = inertias x epochs``); the offsets are recorded (``epochs_s``, ``inputs``) and
        the worst run and the summary are over all of them. In the periodic dipole field an
        epoch only shifts the orbit phase of the start; in a real (IGRF) field it changes the
        field seen along the orbit.
    field : field object, optional
        The field of every run (see :mod:`robustmag.simulation.fields`); default the design's
        when it is a :class:`~robustmag.model.loop.PeriodicLoop`, else the mission's dipole. A
        field other than the closed-form dipole is evaluated once per epoch (remembered across
        the chunks of this process; each dask task evaluates its own).
    tumble_deg : float
        Tumble threshold [deg] (default 30): a run tumbled when some |angle| exceeded it at an
        output time or its state became non-finite (``metrics["tumbled"]``, ``n_tumbled``).
    scheduler : None, "local", str or distributed.Client
        Where the chunks run (see :mod:`robustmag.simulation.parallel`): None (default) in this
        process, one after the other; ``"local"``: a dask LocalCluster started for the call
        and closed at the end; an address ``"tcp://host:port"``: a running dask scheduler; a
        ``distributed.Client``: used and left open. The results are identical in every case.
    n_workers : int, optional
        Workers of the local cluster (``scheduler="local"`` only; default 2).
    processes : bool, optional
        Worker processes (True, the default) or threads of this process (False) for the local
        cluster (``scheduler="local"`` only).
    **options
        Passed to the simulator (``x0``, ``sample_time_s``, ``output_per_orbit``, ``engine``,
        ``saturation`` ...); unknown options raise. ``t0_s`` is set by ``epochs``.

    Returns
    -------
    MonteCarloResult
    """
    mission = load_mission(mission)
    samples = validate.count(samples, "samples", 0)
    orbits = validate.number(orbits, "orbits", positive=True, unit="orbits")
    seed = validate.count(seed, "seed", 0)
    model = validate.choice(model, MC_MODELS, "model")
    worst_by = validate.choice(worst_by, WORST_BY, "worst_by")
    include_vertices = validate.boolean(include_vertices, "include_vertices")
    include_nominal = validate.boolean(include_nominal, "include_nominal")
    progress = validate.boolean(progress, "progress")
    chunk = validate.count(chunk, "chunk", 1)
    E = epoch_offsets(epochs)
    tumble_deg = check_tumble_deg(tumble_deg)
    scheduler, n_workers, processes = parallel.check_scheduler(scheduler, n_workers, processes)
    reserved = {"inertia", "mission", "design"} & set(options)
    if reserved:
        raise InputError(f"{sorted(reserved)[0]}: set by monte_carlo itself, not an option",
                         sorted(reserved)[0])
    if "t0_s" in options:
        raise InputError("t0_s: monte_carlo sets the start of every run from epochs=; pass "
                         "epochs=[t0_s] for one start", "t0_s")
    m0 = residual_dipole(mission, residual_dipole_Am2)
    with warnings.catch_warnings():          # a bare gain's q warning comes from the simulator
        warnings.simplefilter("ignore")
        loop0 = design if isinstance(design, PeriodicLoop) else PeriodicLoop(mission, design)
        gains, q, gain_input = loop0.gains, loop0.q, loop0.gain_input
    resolved = check_field(default_field(mission, design) if field is None else field, mission)
    field_info = describe(resolved)
    sim_field = field                        # None: the simulator's default (bit-identical)
    if not is_dipole(resolved):
        sim_field = MemoField(resolved)      # one evaluation per epoch for all chunks

    box = mission.spacecraft.inertia_box
    parts, labels0 = [], []
    if include_nominal:
        parts.append(np.asarray(mission.spacecraft.inertia_kgm2, dtype=float)[None])
        labels0.append("nominal")
    if include_vertices:
        V = box.vertices()
        parts.append(V)
        labels0 += [f"vertex {k}" for k in range(len(V))]
    if samples:
        parts.append(box.sample(int(samples), int(seed)))
        labels0 += [f"sample {k}" for k in range(int(samples))]
    box0 = np.array([lab != "nominal" for lab in labels0], dtype=bool)
    if not box0.any():
        raise InputError("monte_carlo: no box runs (samples=0 and include_vertices=False); ask for "
                         "samples or vertices", "samples")
    J0 = np.concatenate(parts, axis=0)
    nJ, nE = J0.shape[0], E.size
    J = np.tile(J0, (nE, 1, 1))
    labels = labels0 if nE == 1 else [f"{lab}, epoch {e}" for e in range(nE) for lab in labels0]
    box_mask = np.tile(box0, nE)
    epochs_s = np.repeat(E, nJ)
    n = nJ * nE

    tables = [None] * nE
    if scheduler is not None and not is_dipole(resolved):
        # the workers get the field's values on the grids of their epoch (one evaluation per
        # epoch here, the same numbers as a serial run; any field object travels so)
        if model == "nonlinear":
            from .nonlinear import field_times
        else:
            from .linear import field_times
        tables = [TableField(resolved, field_times(mission, design, orbits=float(orbits),
                                                   t0_s=float(t0), field=resolved, **options))
                  for t0 in E]
        sim_field = None
    job = _Job(model, mission, design, float(orbits), m0, sim_field, tumble_deg, worst_by,
               dict(options))
    tasks = [_Task(e * nJ + lo, e * nJ + min(nJ, lo + chunk), J0[lo:lo + chunk], float(E[e]),
                   box0[lo:lo + chunk], include_nominal and e == 0 and lo == 0, tables[e])
             for e in range(nE) for lo in range(0, nJ, chunk)]

    from tqdm import tqdm

    t_start = time.perf_counter()
    with parallel.client_for(scheduler, n_workers, processes) as client:
        startup = time.perf_counter() - t_start
        t0 = time.perf_counter()
        with tqdm(total=n, unit="run", desc=f"monte carlo ({model})", disable=not progress,
                  leave=False) as bar:
            outs = parallel.run_tasks(functools.partial(run_chunk, job), tasks, client,
                                      on_done=lambda t, _: bar.update(t.hi - t.lo))
        runtime = time.perf_counter() - t0

    metrics = {name: np.empty((n,) + outs[0]["metrics"][name].shape[1:],
                              dtype=bool if name in _FLAGS else float) for name in _METRICS}
    best = (-np.inf, -1, None)        # (badness, index, result) of the worst box run so far
    nominal = None
    for task, out in zip(tasks, outs):             # in run order: identical to the serial run
        for name in _METRICS:
            metrics[name][task.lo:task.hi] = out["metrics"][name]
        if out["worst"] is not None and (best[2] is None or out["bad"] > best[0]):
            best = (out["bad"], out["index"], out["worst"])
        if out["nominal"] is not None:
            nominal = out["nominal"]

    execution = parallel.describe(scheduler, n_workers, processes)
    if scheduler is not None:
        execution["startup_s"] = startup
    inputs = {"model": model, "samples": int(samples), "seed": int(seed), "orbits": float(orbits),
              "include_vertices": bool(include_vertices), "include_nominal": bool(include_nominal),
              "residual_dipole_Am2": m0.tolist(), "worst_by": worst_by, "chunk": int(chunk),
              "options": jsonable({k: v for k, v in options.items()}),
              "design": getattr(design, "label", "custom"),
              "K": np.asarray(getattr(design, "K", gains)).tolist(), "gain_input": gain_input,
              "gain_phases": int(gains.shape[0]), "q": np.asarray(q).tolist(),
              "integral": list(loop0.integral),
              **loop0.corrections_record(),
              **({} if loop0.mirror_xi_deg is None else {"mirror_xi_deg": loop0.mirror_xi_deg}),
              "mission": mission.name,
              "mission_digest": mission.digest(),
              "inertia_box": {"center_kgm2": box.center_kgm2.tolist(),
                              "halfwidth_kgm2": box.halfwidth_kgm2.tolist()},
              "epochs_s": E.tolist(), "field": field_info, "tumble_deg": tumble_deg,
              "execution": execution}
    return MonteCarloResult(inertias_kgm2=J, labels=tuple(labels), metrics=metrics,
                            summary=_summarise(metrics, box_mask), worst_index=best[1],
                            worst_by=worst_by, nominal=nominal, worst=best[2], seed=int(seed),
                            inputs=inputs, runtime_s=runtime, epochs_s=epochs_s)
