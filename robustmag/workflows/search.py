"""Search over the free LMI parameters, keeping the designs whose TRUE periodic loop is certified.

For every candidate an LMI design is made (:func:`robustmag.design.lmi.design_lmi`), screened on
the true loop (:class:`robustmag.model.loop.PeriodicLoop`: Floquet radius at the nominal inertia
and the box vertices; linear simulation for the steady amplitudes and the peak dipole), the best
are tuned on the true loop (:func:`robustmag.workflows.tuning.tune_gain`) and the best survivors
certified (:func:`robustmag.certify`, continuous and sampled-data loop). Theory: docs/designs.md.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import time
import warnings

import numpy as np

from .. import validate
from ..certify.robust import certify
from ..design.lmi import design_lmi
from ..design.lmi_options import design_inertias
from ..errors import InfeasibleDesign, InputError, SolverFailure, VerificationError
from ..mission import load_mission
from ..model.loop import PeriodicLoop
from ..serialize import jsonable
from ..simulation.linear import simulate_linear, steady_state
from ..simulation.result import beyond_small_angles
from .tuning import GOAL_DEG, tune_gain

__all__ = ["DEFAULT_SEARCH_BASE", "DEFAULT_SEARCH_GRID", "SCORES", "search_design"]

SCORES = ("worst", "nominal")
"""What :func:`search_design` ranks by: the worst steady amplitudes over the box, or the nominal."""


DEFAULT_SEARCH_BASE = {"loop": "periodic", "angle_weights": (1.0, 0.2, 2.0), "decay_rate_w0": 0.02,
                       "phases": 24}
"""Fixed parameters of the default :func:`search_design` grid."""

DEFAULT_SEARCH_GRID = {"q": [(1.0, 1.0, 1.0), (4.0, 1.0, 1.0), (13.0, 1.0, 1.0)],
                       "dilation": [3.0, 10.0], "control_weight": [0.0, 3.0]}
"""Default free parameters of :func:`search_design` (12 periodic LMI designs at the nominal
inertia, about 5 s each)."""


def _grid_points(grid):
    if isinstance(grid, dict):
        keys = list(grid)
        for k in keys:
            if not isinstance(grid[k], (list, tuple)) or len(grid[k]) == 0:
                raise InputError(f"grid[{k!r}]: expected a non-empty list of values", "grid")
        return [dict(zip(keys, vals)) for vals in itertools.product(*(grid[k] for k in keys))]
    if isinstance(grid, (list, tuple)) and grid and all(isinstance(g, dict) for g in grid):
        return [dict(g) for g in grid]
    raise InputError("grid: expected a dict of parameter -> list of values, or a list of parameter "
                     "dicts", "grid")


def search_design(mission, *, margin_rho: float = 0.9, grid=None, base=None, samples: int = 100,
                  seed: int = 0, orbits: float = 10.0, residual_dipole_Am2=None, goal_deg=GOAL_DEG,
                  refine_top: int = 2, certify_top: int = 3, tune_top: int = 1,
                  tune_evaluations: int = 4000, tune_target_rho=None, sampled_check: bool = True,
                  require_margin: bool = True, progress: bool = False, score: str = "worst",
                  score_samples: int | None = None) -> Design:
    """Search the free LMI parameters and keep the designs whose TRUE periodic loop is certified.

    For every grid point an LMI design is made (:func:`design_lmi` with ``base`` and the point),
    then screened on the true loop, cheapest first:

    1. Floquet spectral radius at the nominal inertia (``<= margin_rho``);
    2. at all vertices of the inertia box (batched), and a linear simulation of the nominal
       satellite under the residual dipole (steady roll / yaw amplitude, peak dipole, which must
       stay within the magnetorquer limit);
    3. the best ``refine_top`` designs that fail at a vertex are re-designed with that vertex
       added to their design inertias (one round);
    4. **certified tuning**: the best ``tune_top`` nominal-stable designs (by score) are tuned on
       the true loop (:func:`robustmag.workflows.tuning.tune_gain`: factors on the non-zero gain
       entries, Floquet radius at the nominal inertia and the vertices <= ``tune_target_rho``,
       peak dipole and bandwidth bounds) and the tuned designs (``kind="lmi+tuned"``) are
       screened like the others;
    5. the ``certify_top`` best survivors get the full robust certificate
       (:func:`robustmag.certify.robust.certify`: nominal, centre, vertices, ``samples`` random
       inertias, worst-case search) and, with ``sampled_check``, the certificate of the
       **sampled-data** loop at the mission's sample time at the nominal inertia and the vertices;
       a design is kept if every certificate ``meets(margin_rho)``.

    The score (``score="worst"``, default: robust performance) is ``roll / goal_roll +
    yaw / goal_yaw`` with the **worst** periodic steady-state amplitudes [deg] over the box: the
    32 vertices and ``score_samples`` random inertias (exact steady state of the linear loop,
    :func:`robustmag.simulation.linear.steady_state`; +inf if the loop is unstable at one of
    them), computed for the designs stable at every vertex. ``score="nominal"`` ranks by the
    nominal amplitudes of a linear simulation (the earlier behaviour). The tuning step's own
    objective is nominal (:func:`~robustmag.workflows.tuning.tune_gain`); its result is ranked by
    the chosen score like every candidate.

    Parameters
    ----------
    mission : Mission or str
    margin_rho : float
        Largest accepted worst-case spectral radius of the monodromy (in (0, 1)).
    grid : dict or list of dict, optional
        Free parameters: ``{name: [values]}`` (cartesian product) or a list of parameter dicts;
        default :data:`DEFAULT_SEARCH_GRID`.
    base : dict, optional
        Fixed parameters for every point; default :data:`DEFAULT_SEARCH_BASE` (only when ``grid``
        is also the default, else empty).
    samples, seed : int
        Random inertias of the robust certificate.
    orbits : float
        Simulated orbits of the performance run.
    residual_dipole_Am2 : array_like (3,), optional
        Disturbance of the performance run; default the mission's.
    goal_deg : (float, float)
        Roll and yaw amplitudes [deg] that normalise the score.
    refine_top, certify_top : int
        Numbers of designs refined with their worst vertex / fully certified.
    tune_top : int
        Number of designs tuned on the true loop (0 = no tuning: LMI gains only).
    tune_evaluations : int
        Evaluation budget of each tuning (about 0.1 s each for GOCE).
    tune_target_rho : float, optional
        Radius bound at the nominal inertia and the vertices during the tuning; default
        ``margin_rho - 0.02`` (the worst case over the box can lie between the vertices).
    sampled_check : bool
        Also certify the sampled-data loop (zero-order hold at ``mission.controller.sample_time_s``).
    score : {"worst", "nominal"}
        What ranks the candidates (see above).
    score_samples : int, optional
        Random inertias of the worst-case score (default ``samples``; seed ``seed``).
    require_margin : bool
        If True (default) and no design meets ``margin_rho``, raise :class:`InfeasibleDesign`
        (its ``table`` attribute holds the search table). If False, return the best-scoring
        design that is at least stable at every vertex, else the best nominal-stable one, with
        ``info["certified"] = False``.

    Returns
    -------
    Design
        The best certified design. An LMI design (``kind="lmi"``) is reproduced by
        ``design_lmi(mission, **design.parameters)``; a tuned one (``kind="lmi+tuned"``) holds its
        factors in ``parameters["gain_factors"]`` and its LMI gain in ``info["reference_K"]``.
        ``info["search"]`` is the table (one row per candidate), ``info["certificate"]`` the
        summary of its certificate.
    """
    mission = load_mission(mission)
    margin_rho = validate.number(margin_rho, "margin_rho", lo=0.0, hi=1.0, open_lo=True,
                                 open_hi=True)
    for name, val in (("refine_top", refine_top), ("certify_top", certify_top), ("samples", samples),
                      ("tune_top", tune_top), ("tune_evaluations", tune_evaluations),
                      ("seed", seed)):
        validate.count(val, name, 0)
    orbits = validate.number(orbits, "orbits", positive=True)
    sampled_check = validate.boolean(sampled_check, "sampled_check")
    require_margin = validate.boolean(require_margin, "require_margin")
    progress = validate.boolean(progress, "progress")
    goal = validate.vector(goal_deg, 2, "goal_deg", positive=True)
    if score not in SCORES:
        raise InputError(f"score: expected one of {SCORES}, got {score!r}", "score")
    score_samples = samples if score_samples is None else validate.count(score_samples,
                                                                          "score_samples", 0)
    tune_rho = margin_rho - 0.02 if tune_target_rho is None else \
        validate.number(tune_target_rho, "tune_target_rho", lo=0.0, hi=1.0, open_lo=True,
                        open_hi=True)
    default_grid = grid is None
    points = _grid_points(DEFAULT_SEARCH_GRID if default_grid else grid)
    if base is not None and not isinstance(base, dict):
        raise InputError(f"base: expected a dict of LMI parameters, got {type(base).__name__}",
                         "base")
    base = dict(DEFAULT_SEARCH_BASE if default_grid and base is None else (base or {}))
    for pt in [base] + points:
        if "gain_factors" in pt:
            raise InputError("grid: gain_factors are not an LMI parameter (the search tunes the "
                             "gains itself, tune_top)", "grid")
    rd = mission.spacecraft.residual_dipole_Am2 if residual_dipole_Am2 is None else \
        validate.vector(residual_dipole_Am2, 3, "residual_dipole_Am2")
    V = mission.spacecraft.inertia_box.vertices()
    J_score = np.concatenate([V, mission.spacecraft.inertia_box.sample(score_samples, seed=seed)])
    m_max = mission.magnetorquers.m_max_Am2
    t_start = time.perf_counter()
    table, designs = [], []

    def log(msg):
        if progress:
            print(msg, flush=True)

    def evaluate(params, origin):
        row = {"origin": origin, "params": jsonable(params, nonfinite="keep")}
        t0 = time.perf_counter()
        try:
            d = design_lmi(mission, **params, diagnose=False)
        except (SolverFailure, VerificationError, InputError) as exc:
            row.update(status=f"{type(exc).__name__}: {str(exc)[:160]}",
                       design_time_s=time.perf_counter() - t0)
            table.append(row)
            log(f"{origin}: {row['status']}")
            return None
        row["design_time_s"] = time.perf_counter() - t0
        return screen(d, row)

    def screen(d, row):
        origin = row["origin"]
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            try:
                rn = float(PeriodicLoop(mission, d).spectral_radius())
            except (np.linalg.LinAlgError, FloatingPointError, ValueError):
                rn = math.inf
        row["nominal_rho"] = rn
        if not rn <= margin_rho:
            row["status"] = "rejected: nominal rho"
            table.append(row)
            log(f"{origin}: nominal rho {rn:.3f}")
            return None
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            try:
                rv = np.atleast_1d(PeriodicLoop(mission, d, inertias=V).spectral_radius())
            except (np.linalg.LinAlgError, FloatingPointError, ValueError):
                rv = np.full(len(V), math.inf)
        sim = simulate_linear(mission, d, orbits=orbits, residual_dipole_Am2=rd)
        amp = sim.steady_amplitude_deg
        peak = np.asarray(sim.peak_dipole_Am2, dtype=float)
        failed = bool(beyond_small_angles(sim.diverged, sim.max_angle_deg))   # non-finite or > 90 deg
        row.update(vertex_rho_max=float(rv.max()), worst_vertex=int(np.argmax(rv)),
                   roll_deg=float(amp[0]), pitch_deg=float(amp[1]), yaw_deg=float(amp[2]),
                   peak_dipole_Am2=peak.tolist(), diverged=failed,
                   score=float(amp[0] / goal[0] + amp[2] / goal[1]))
        if score == "worst":
            worst = np.full(3, math.inf)
            if rv.max() < 1:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", RuntimeWarning)
                    ss = steady_state(mission, d, residual_dipole_Am2=rd, inertia=J_score,
                                      steps_per_orbit=500)
                if np.all(ss.stable):
                    worst = np.max(ss.amplitude_deg, axis=0)
            row.update(worst_roll_deg=float(worst[0]), worst_pitch_deg=float(worst[1]),
                       worst_yaw_deg=float(worst[2]), nominal_score=row["score"],
                       score=float(worst[0] / goal[0] + worst[2] / goal[1]))
        ok_dipole = bool(np.all(peak <= m_max)) and not failed
        row["status"] = ("screened" if rv.max() <= margin_rho and ok_dipole else
                         "rejected: dipole limit" if not ok_dipole else "rejected: vertex rho")
        table.append(row)
        designs.append((row, d))
        log(f"{origin}: nominal {rn:.3f} vertices {rv.max():.3f} roll {amp[0]:.3f} yaw {amp[2]:.3f} "
            f"peak {peak.max():.0f} -> {row['status']}")
        return d

    for k, pt in enumerate(points):
        evaluate({**base, **pt}, f"grid[{k}]")
    # refinement: add the worst vertex to the design inertias of the best vertex failures
    failed = sorted((r for r, _ in designs if r["status"] == "rejected: vertex rho"),
                    key=lambda r: r["score"])[:refine_top]
    for r in failed:
        d = next(dd for rr, dd in designs if rr is r)
        p = dict(d.parameters)
        cur = p.get("vertices", "nominal")
        cur_arr = design_inertias(mission, cur)[0]
        p["vertices"] = np.concatenate([cur_arr, V[r["worst_vertex"]][None]]).tolist()
        evaluate(p, f"{r['origin']}+vertex{r['worst_vertex']}")
    # certified tuning of the best nominal-stable designs on the true loop
    if tune_top:
        pool = sorted((x for x in designs if math.isfinite(x[0].get("score", math.inf))
                       and x[1].kind == "lmi"), key=lambda x: x[0]["score"])
        for r, d in pool[:tune_top]:
            log(f"{r['origin']}: tuning on the true loop ({tune_evaluations} evaluations)")
            t0 = time.perf_counter()
            tuned = tune_gain(mission, d, target_rho=tune_rho, goal_deg=goal,
                              max_evaluations=tune_evaluations, residual_dipole_Am2=rd,
                              progress=progress)
            row = {"origin": f"{r['origin']}+tuned",
                   "params": jsonable(tuned.parameters, nonfinite="keep"),
                   "design_time_s": time.perf_counter() - t0}
            screen(tuned, row)
            row["tuning"] = tuned.info["tuning"]
    # full certificates of the best survivors
    survivors = sorted((x for x in designs if x[0]["status"] == "screened"), key=lambda x: x[0]["score"])
    best = None
    for row, d in survivors[:certify_top]:
        cert = certify(mission, d, samples=samples, seed=seed)
        row["certificate"] = {"verdict": cert.verdict, "nominal_rho": cert.nominal_rho,
                              "worst_rho": cert.worst_rho, "worst_error": cert.worst_error,
                              "worst_source": cert.worst_source,
                              "worst_inertia_kgm2": np.asarray(cert.worst_inertia).tolist()}
        row["status"] = "certified" if cert.meets(margin_rho) else "rejected: certificate"
        log(f"{row['origin']}: certificate {cert.verdict} worst {cert.worst_rho:.4f} -> {row['status']}")
        if row["status"] == "certified" and sampled_check:
            ts = mission.controller.sample_time_s
            cs = certify(mission, d, samples=0, search=False, sample_time_s=ts)
            row["sampled_certificate"] = {"sample_time_s": ts, "verdict": cs.verdict,
                                          "nominal_rho": cs.nominal_rho, "worst_rho": cs.worst_rho,
                                          "worst_error": cs.worst_error, "worst_source": cs.worst_source}
            if not cs.meets(margin_rho):
                row["status"] = "rejected: sampled-data certificate"
            log(f"{row['origin']}: sampled-data (Ts = {ts:g} s) {cs.verdict} worst {cs.worst_rho:.4f} "
                f"-> {row['status']}")
        if row["status"] == "certified" and best is None:
            best = (row, d)
    elapsed = time.perf_counter() - t_start
    summary = {"margin_rho": margin_rho, "goal_deg": goal.tolist(), "samples": samples, "seed": seed,
               "score": score, "score_inertias": int(len(J_score)) if score == "worst" else 1,
               "elapsed_s": elapsed, "n_candidates": len(table)}
    if best is None:
        stable = [x for x in designs if x[0].get("vertex_rho_max", math.inf) < 1]
        pool = stable or designs
        msg = (f"no LMI design meets worst-case rho <= {margin_rho} over the inertia box "
               f"({len(table)} candidates, {elapsed:.0f} s)")
        if designs:
            rmin = min(designs, key=lambda x: x[0]["vertex_rho_max"])[0]
            sbest = min(designs, key=lambda x: x[0]["score"])[0]
            msg += (f"; smallest vertex rho {rmin['vertex_rho_max']:.3f} ({rmin['origin']}); best {score} "
                    f"score {sbest['score']:.2f} (nominal roll {sbest['roll_deg']:.3f} deg, yaw "
                    f"{sbest['yaw_deg']:.3f} deg) with vertex rho {sbest['vertex_rho_max']:.3f} at "
                    f"vertex {sbest['worst_vertex']}")
        if require_margin or not pool:
            exc = InfeasibleDesign(msg + "; widen the grid or relax margin_rho", "no certified design",
                                   "search")
            exc.table = table
            raise exc
        best = min(pool, key=lambda x: x[0]["score"])
        certified = False
    else:
        certified = True
        msg = "certified"
    row, d = best
    info = {**d.info, "search": table, "search_summary": {**summary, "result": msg},
            "certified": certified, "certificate": row.get("certificate"),
            "sampled_certificate": row.get("sampled_certificate")}
    return dataclasses.replace(d, info=info)
