"""Robust Floquet check of the true periodic loop over the inertia box, and the certificate.

``certify(mission, design)`` evaluates the spectral radius rho of the monodromy (continuous loop,
or the lifted sampled-data loop) at

1. the nominal (design) inertia and the box centre,
2. all 2^p vertices of the box,
3. ``samples`` random inertias (uniform in the box, ``seed``),
4. a worst-case search: a bounded pattern search in the box's unit coordinates, maximising rho,
   started from the worst vertices and samples (rho is not convex in J, so the corners and the
   samples can both miss the worst case),

all batched. Verdict (per evaluated inertia ``i``, with its numerical error estimate ``e_i``):

* **unstable** if some ``rho_i - e_i > 1`` (a certain counterexample);
* **stable** if every ``rho_i + e_i < 1`` and ``e_i <= error_ratio * (1 - rho_i)``;
* **undecided** otherwise (the error is not small against the margin; refine ``rtol``).

What is *proven* is the Floquet check of each evaluated loop (up to its error estimate); the
claim over the whole box is *sampled* evidence (vertices, samples and search), not a proof.
"""

from __future__ import annotations

import hashlib
import json
import os
import platform
import time
import warnings
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from importlib import metadata

import numpy as np

from .. import validate
from ..errors import InputError
from ..mission import load_mission
from ..model.loop import _MAX_FAST_STEPS, DEFAULT_METHOD, DEFAULT_RTOL
from ..serialize import jsonable
from .satellite import batched_loop

VERDICTS = ("stable", "unstable", "undecided")
DEFAULT_ERROR_RATIO = 0.1


def package_versions() -> dict:
    """Versions of the packages a result depends on."""
    out = {"python": platform.python_version()}
    for name in ("robustmag", "numpy", "scipy", "slycot", "control", "cvxpy", "clarabel"):
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = None
    return out


@dataclass(frozen=True)
class Certificate:
    """Floquet certificate of a design over the inertia box.

    Attributes
    ----------
    verdict : {"stable", "unstable", "undecided"}
    stable : bool
        ``verdict == "stable"``.
    nominal_rho : float
        Spectral radius of the monodromy at the design (nominal) inertia.
    nominal_error : float
        Its error estimate.
    worst_rho : float
        Largest rho found (vertices, samples, search, nominal and centre).
    worst_inertia : ndarray (3, 3)
        Where it occurs; ``worst_source`` says how it was found.
    groups : dict
        Per group ("nominal", "center", "vertices", "samples", "search"): inertias, rho, error
        estimates, multipliers.
    loop : str
        ``"continuous"`` or ``"sampled"`` (with ``sample_time_s`` and ``samples_per_orbit``).
    tolerances, inputs, versions, timings : dict
    """

    verdict: str
    nominal_rho: float
    nominal_error: float
    worst_rho: float
    worst_error: float
    worst_inertia: np.ndarray
    worst_source: str
    groups: dict
    loop: str
    tolerances: dict
    inputs: dict
    versions: dict
    timings: dict
    proven: list = field(default_factory=list)
    sampled: list = field(default_factory=list)
    notes: list = field(default_factory=list)

    @property
    def stable(self) -> bool:
        return self.verdict == "stable"

    def __repr__(self) -> str:
        n = sum(np.asarray(g["rho"]).size for g in self.groups.values())
        return (f"Certificate(verdict={self.verdict!r}, loop={self.loop!r}, "
                f"nominal_rho={self.nominal_rho:.6f}, worst_rho={self.worst_rho:.6f} "
                f"± {self.worst_error:.1e} at {self.worst_source}, loops={n}, "
                f"design={self.inputs.get('design')!r})")

    @property
    def margin(self) -> float:
        """``1 - worst_rho``."""
        return 1.0 - self.worst_rho

    def meets(self, rho_max: float) -> bool:
        """Whether the certificate is stable with ``worst_rho + worst_error <= rho_max``."""
        return self.stable and self.worst_rho + self.worst_error <= rho_max

    def to_dict(self) -> dict:
        return jsonable({"verdict": self.verdict, "stable": self.stable, "nominal_rho": self.nominal_rho,
                         "nominal_error": self.nominal_error, "worst_rho": self.worst_rho,
                         "worst_error": self.worst_error, "worst_inertia_kgm2": self.worst_inertia,
                         "worst_source": self.worst_source, "loop": self.loop,
                         "proven": self.proven, "sampled": self.sampled, "notes": self.notes,
                         "tolerances": self.tolerances, "inputs": self.inputs,
                         "versions": self.versions, "timings": self.timings,
                         "groups": self.groups}, nonfinite="keep")

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), indent=2)

    def to_markdown(self) -> str:
        """Human-readable summary (the report's certificate section)."""
        J = np.array2string(np.asarray(self.worst_inertia), precision=2, suppress_small=True)
        lines = [
            f"**Verdict: {self.verdict.upper()}** ({self.loop} loop"
            + (f", Ts = {self.inputs.get('sample_time_s'):.4g} s, N = {self.inputs.get('samples_per_orbit')}"
               if self.loop == "sampled" else "") + ")",
            "",
            "| quantity | value |", "|---|---|",
            f"| nominal rho (design inertia) | {self.nominal_rho:.6f} ± {self.nominal_error:.1e} |",
            f"| worst rho over the box | {self.worst_rho:.6f} ± {self.worst_error:.1e} |",
            f"| margin 1 - worst rho | {self.margin:.4g} |",
            f"| worst case found by | {self.worst_source} |",
        ]
        for g, d in self.groups.items():
            r = np.asarray(d["rho"])
            lines.append(f"| {g}: {r.size} loop(s), max rho | {r.max():.6f} |")
        lines += ["", f"Worst inertia [kg m^2]:", "", "```", J, "```", "",
                  "**Proven** (each to its numerical error estimate): " + "; ".join(self.proven), "",
                  "**Sampled** (evidence, not proof): " + "; ".join(self.sampled), "",
                  *(["**Notes**: " + "; ".join(self.notes), ""] if self.notes else []),
                  "Tolerances: " + ", ".join(f"{k} = {v}" for k, v in self.tolerances.items()), "",
                  "Inputs: " + ", ".join(f"{k} = {v}" for k, v in self.inputs.items()
                                          if k not in ("design_K",)), ""]
        return "\n".join(lines)


def _verdict(rho, err, error_ratio):
    rho, err = np.asarray(rho), np.asarray(err)
    with np.errstate(invalid="ignore"):           # inf - inf (a failed evaluation) is never certain
        if np.any(rho - err > 1.0):
            return "unstable"
        if np.all(rho + err < 1.0) and np.all(err <= error_ratio * (1.0 - rho)):
            return "stable"
    return "undecided"


def _inputs_hash(mission, loop, extra) -> str:
    text = json.dumps({"mission": mission.to_dict(), "loop": loop.describe(),
                       "gains": loop.gains.tolist(), **({} if loop.cross_track_gains is None else {
                           "cross_track_gains": loop.cross_track_gains.tolist()}),
                       **({} if loop.cross_track_gains_negative is None else {
                           "cross_track_gains_negative":
                               loop.cross_track_gains_negative.tolist()}), **extra},
                      sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def certify(mission, design, *, samples: int = 500, seed: int = 0, vertices: bool = True,
            search: bool = True, search_starts: int = 3, search_iterations: int = 10,
            sample_time_s=None, periodic_gains=None, rtol: float = DEFAULT_RTOL,
            error_ratio: float = DEFAULT_ERROR_RATIO, method=None,
            progress: bool = False, workers=None) -> Certificate:
    """Certify the true periodic loop of ``design`` over the mission's inertia box.

    Parameters
    ----------
    mission : Mission or str
    design : Design, PeriodicLoop or array_like (3, 6) / (N, 3, 6)
        The gain (constant or periodic, torque or dipole input). A
        :class:`~robustmag.model.loop.PeriodicLoop` also fixes the field, the residual dipole and
        the holding torque (which do not change the multipliers); a bare array is applied through
        the weighted projection with the mission's weights (with a warning).
    samples : int
        Random inertias drawn uniformly in the box (the thesis used 500).
    seed : int
        Seed of the samples.
    vertices : bool
        Check all 2^p vertices.
    search : bool
        Run the worst-case search.
    search_starts, search_iterations : int
        Number of starting points (worst candidates) and pattern-search iterations.
    sample_time_s : float, optional
        If given, certify the lifted **sampled-data** loop with this sample time (zero-order hold of
        the dipole); otherwise the continuous loop.
    periodic_gains : array_like (N, 3, 6), optional
        Deprecated: one ideal-torque gain per sample (requires ``sample_time_s``); give a
        periodic design instead.
    rtol : float
        Relative tolerance of the Floquet refinement (two-resolution difference).
    error_ratio : float
        A stable verdict needs ``error <= error_ratio * (1 - rho)`` at every evaluated inertia.
    method : str, optional
        Integrator of the transition factors (see :mod:`robustmag.periodic.floquet`); default
        ``"magnus6"`` for the continuous loop and the exact zero-order-hold maps
        (``"exact"``) for the sampled-data loop in the dipole field.
    progress : bool
        Show a tqdm progress bar (on stderr) over the stages of the check.
    workers : int, optional
        Threads that share the batches of inertias (numpy releases the GIL in the batched
        kernels); default ``min(4, os.cpu_count())``. Each inertia's numbers do not depend on
        it, except for the few items refined past the batch resolution (their last digits,
        within their error estimates).

    Returns
    -------
    Certificate
    """
    mission = load_mission(mission)
    if isinstance(samples, bool) or not isinstance(samples, (int, np.integer)) or samples < 0:
        raise InputError(f"samples: expected a non-negative integer, got {samples!r}", "samples")
    if not (0 < error_ratio < 1):
        raise InputError(f"error_ratio: expected a number in (0, 1), got {error_ratio!r}", "error_ratio")
    if periodic_gains is not None and sample_time_s is None:
        raise InputError("periodic_gains: a periodic controller is sampled; give sample_time_s too",
                         "periodic_gains")
    base = batched_loop(mission, design, periodic_gains=periodic_gains)
    sampled = sample_time_s is not None
    if method is None:
        method = "exact" if sampled and hasattr(base.field, "harmonics") else DEFAULT_METHOD
    if periodic_gains is not None and base.phases != base.sample_count(sample_time_s):
        raise InputError(f"periodic_gains: expected {base.sample_count(sample_time_s)} (3, 6) gains "
                         f"(one per sample), got shape {np.shape(periodic_gains)}", "periodic_gains")
    box = mission.spacecraft.inertia_box
    timings = {}
    workers = min(4, os.cpu_count() or 1) if workers is None else validate.count(workers, "workers", 1)

    resolution = {}
    notes = []
    base.require_periodic_field("Floquet certificates")
    field_notes = []
    model = getattr(getattr(mission, "field", None), "model", "dipole")
    if model != "dipole" and getattr(base.field, "periodic", True):
        field_notes.append(f"the mission's field is {model!r} (not periodic): this certificate covers "
                     f"the periodic field {base.field!r} only; for the real field see "
                     "rm.field_family and rm.joint_spectral_radius")

    def evaluate(J, eig="product", explore=False):
        # the first (nominal) evaluation refines adaptively; later batches start from the
        # resolution it found (computing it and twice it, so the error estimate is kept) and
        # refine further only the items that need it. Warnings are handled by ``quiet``.
        fixed = resolution.get("steps")
        loop = base.with_inertias(J)
        if explore and fixed is not None and not sampled:
            # the search's trial points: half the resolution, no refinement (only compared with
            # each other); the points it ends on are evaluated in full
            info = loop.multipliers(rtol=rtol, method=method, eig=eig,
                                    steps=max(base.phases, fixed // 2 - (fixed // 2) % base.phases))
            return (np.atleast_1d(info.spectral_radius), np.atleast_1d(info.error_estimate),
                    np.atleast_2d(info.multipliers), info)
        if sampled:
            info = loop.multipliers(sample_time_s, rtol=rtol, method=method, eig=eig)
        elif fixed is None:
            info = loop.multipliers(rtol=rtol, method=method, eig=eig)
        else:
            info = loop.multipliers(rtol=rtol, method=method, eig=eig, steps=fixed)
            rho_f = np.atleast_1d(info.spectral_radius)
            err_f = np.atleast_1d(info.error_estimate)
            bad = np.flatnonzero(~(err_f <= rtol * np.maximum(1.0, rho_f)))
            if bad.size and 2 * fixed < _MAX_FAST_STEPS:   # refine those, from the next resolution
                more = base.with_inertias(J[bad]).multipliers(rtol=rtol, method=method, eig=eig,
                                                              min_steps=2 * fixed)
                mu = np.array(np.atleast_2d(info.multipliers))
                rho_f, err_f = rho_f.copy(), err_f.copy()
                mu[bad] = np.atleast_2d(more.multipliers)
                rho_f[bad] = np.atleast_1d(more.spectral_radius)
                err_f[bad] = np.atleast_1d(more.error_estimate)
                return rho_f, err_f, mu, info
        if not sampled and info.converged:     # an unconverged (e.g. too fast) loop: no reuse
            resolution.setdefault("steps", max(base.phases, info.steps // 2))
        return (np.atleast_1d(info.spectral_radius), np.atleast_1d(info.error_estimate),
                np.atleast_2d(info.multipliers), info)

    def quiet(fn):
        """Run ``fn`` (in this thread; it may start workers) and sort its RuntimeWarnings: a fixed
        resolution that did not converge is refined (dropped); an adaptive refinement that hit
        its cap is said once, in the notes and at the end; anything else is re-issued."""
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", RuntimeWarning)
            out = fn()
        for w in caught:
            msg = str(w.message)
            if "not converged" in msg:
                if "cap" in msg and not notes:
                    notes.append(msg)
            else:
                warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
        return out

    def evaluate_batch(J, explore=False):
        """``evaluate`` of a batch shared by ``workers`` threads (contiguous chunks)."""
        if workers == 1 or len(J) < 16 * workers:
            return quiet(lambda: evaluate(J, explore=explore)[:3])
        chunks = np.array_split(np.arange(len(J)), workers)

        def run():
            with ThreadPoolExecutor(workers) as pool:
                return list(pool.map(lambda idx: evaluate(J[idx], explore=explore)[:3], chunks))
        parts = quiet(run)
        return tuple(np.concatenate([p[i] for p in parts]) for i in range(3))

    from tqdm import tqdm     # plain bars (no notebook widgets needed)

    stages = ["nominal"] + (["vertices"] if vertices and box.n_params else []) \
        + (["samples"] if samples and box.n_params else []) + (["search"] if search and box.n_params else [])
    bar = tqdm(total=len(stages), desc="certify", unit="stage", disable=not progress, leave=False)
    groups = {}
    t0 = time.perf_counter()
    nominal = np.stack([mission.spacecraft.inertia_kgm2, box.center_kgm2])
    rho, err, mu, info_nom = quiet(lambda: evaluate(nominal, eig="auto"))   # periodic Schur where ill-conditioned
    groups["nominal"] = {"inertias": nominal[:1], "rho": rho[:1], "error": err[:1], "multipliers": mu[:1]}
    groups["center"] = {"inertias": nominal[1:], "rho": rho[1:], "error": err[1:], "multipliers": mu[1:]}
    timings["nominal_s"] = time.perf_counter() - t0
    bar.update()
    cand_u, cand_rho = [], []
    unit_points = {}
    if vertices and box.n_params:
        unit_points["vertices"] = box.vertex_coordinates()
    if samples and box.n_params:   # the same draws as InertiaBox.sample(samples, seed)
        unit_points["samples"] = np.random.default_rng(seed).uniform(-1.0, 1.0,
                                                                     size=(int(samples), box.n_params))
    for name, U in unit_points.items():
        t0 = time.perf_counter()
        J = box.from_unit(U)
        r, e, m_ = evaluate_batch(J)
        groups[name] = {"inertias": J, "rho": r, "error": e, "multipliers": m_}
        cand_u.append(U)
        cand_rho.append(r)
        timings[f"{name}_s"] = time.perf_counter() - t0
        bar.update()
    with np.errstate(invalid="ignore"):
        found = np.concatenate([np.asarray(g["rho"]) - np.asarray(g["error"])
                                for g in groups.values()])
    counterexample = bool(np.any(found > 1.0))
    if search and cand_u and not counterexample:
        t0 = time.perf_counter()
        U = np.concatenate(cand_u)
        R = np.concatenate(cand_rho)
        starts = U[np.argsort(-R)[:search_starts]]
        u_best, r_best, e_best, mu_best, n_eval = _pattern_search(
            lambda u, final=False: evaluate_batch(box.from_unit(u), explore=not final), starts,
            np.sort(R)[::-1][:search_starts], search_iterations)
        groups["search"] = {"inertias": box.from_unit(u_best), "rho": r_best, "error": e_best,
                            "multipliers": mu_best, "unit_coordinates": u_best, "evaluations": n_eval}
        timings["search_s"] = time.perf_counter() - t0
        bar.update()
    bar.close()
    all_rho = np.concatenate([np.asarray(g["rho"]) for g in groups.values()])
    all_err = np.concatenate([np.asarray(g["error"]) for g in groups.values()])
    verdict = _verdict(all_rho, all_err, error_ratio)
    best_g, best_k, best_r = None, 0, -np.inf
    for g, d in groups.items():
        k = int(np.argmax(d["rho"]))
        if d["rho"][k] > best_r:
            best_g, best_k, best_r = g, k, float(d["rho"][k])
    worst = groups[best_g]
    n_s = base.sample_count(sample_time_s) if sampled else None
    inputs = {"mission": mission.name, "mission_digest": mission.digest(), "design": base.label,
              "design_K": (base.gains[0] if base.phases == 1 else base.gains).tolist(),
              "q": base.q.tolist(), "gain_input": base.gain_input, "gain_phases": base.phases,
              **base.corrections_record(),
              **({} if base.mirror_xi_deg is None else {"mirror_xi_deg": base.mirror_xi_deg}),
              "samples": int(samples),
              "seed": int(seed), "vertices": bool(vertices), "search": bool(search),
              "search_starts": search_starts, "search_iterations": search_iterations,
              "sample_time_s": None if not sampled else mission.orbit.period_s / n_s,
              "samples_per_orbit": n_s, "periodic_gains": periodic_gains is not None,
              "nominal_in_box": mission.spacecraft.nominal_in_box}
    inputs["inputs_hash"] = _inputs_hash(mission, base, {k: v for k, v in inputs.items()
                                                         if k != "design_K"})
    proven = [f"Floquet multipliers of each evaluated {'sampled-data' if sampled else 'continuous'} "
              f"loop ({all_rho.size} loops), to the stated error estimate (two resolutions)"]
    if not mission.spacecraft.nominal_in_box:
        proven.append("the nominal (design) inertia lies OUTSIDE the uncertainty box (as in the thesis)")
    sampled_txt = []
    if "vertices" in groups:
        sampled_txt.append(f"all {len(groups['vertices']['rho'])} vertices of the box")
    if "samples" in groups:
        sampled_txt.append(f"{samples} uniform random inertias (seed {seed})")
    if "search" in groups:
        sampled_txt.append(f"pattern search for the worst case from {search_starts} starts "
                           f"({groups['search']['evaluations']} evaluations)")
    elif search and counterexample:
        sampled_txt.append("worst-case search skipped: an evaluated loop is already certainly "
                           "unstable (rho - error > 1)")
    sampled_txt.append("rho is not convex in the inertia: no claim for the unchecked points of the box")
    sampled_txt.append(f"field: {type(base.field).__name__} (the periodic field model of the loop); no "
                       "claim for other fields")
    if notes:
        warnings.warn(f"certify: {notes[0]} (the error estimates in the certificate carry it)",
                      RuntimeWarning, stacklevel=2)
    notes = notes + field_notes
    return Certificate(
        verdict=verdict, nominal_rho=float(groups["nominal"]["rho"][0]),
        nominal_error=float(groups["nominal"]["error"][0]), worst_rho=best_r,
        worst_error=float(worst["error"][best_k]), worst_inertia=np.asarray(worst["inertias"][best_k]),
        worst_source=f"{best_g}[{best_k}]", groups=groups,
        loop="sampled" if sampled else "continuous",
        tolerances={"rtol": rtol, "error_ratio": error_ratio, "method": method,
                    "steps": int(info_nom.steps), "workers": workers},
        inputs=inputs, versions=package_versions(), timings=timings, proven=proven,
        sampled=sampled_txt, notes=notes)


def _pattern_search(evaluate, starts, start_rho, iterations, step0=0.5, step_min=1e-3):
    """Bounded compass search in [-1, 1]^p maximising rho from several starts at once (batched).

    ``evaluate(u)`` may be a cheaper estimate for the trial points; the final points are
    evaluated with ``evaluate(u, final=True)``. Returns the final points, their rho, error
    estimates, multipliers and the evaluation count.
    """
    u = np.array(starts, dtype=float)
    r = np.array(start_rho, dtype=float)
    n, p = u.shape
    step = np.full(n, step0)
    n_eval = 0
    dirs = np.concatenate([np.eye(p), -np.eye(p)])
    for _ in range(iterations):
        active = step >= step_min
        if not np.any(active):
            break
        trial = np.clip(u[active, None, :] + step[active, None, None] * dirs[None], -1.0, 1.0)
        rt, _, _ = evaluate(trial.reshape(-1, p))
        n_eval += rt.size
        rt = rt.reshape(-1, 2 * p)
        best = np.argmax(rt, axis=1)
        idx = np.flatnonzero(active)
        for j, i in enumerate(idx):
            if rt[j, best[j]] > r[i] + 1e-12:
                u[i], r[i] = trial[j, best[j]], rt[j, best[j]]
                step[i] *= 1.5
            else:
                step[i] *= 0.5
    rho, err, mu = evaluate(u, final=True)
    n_eval += len(u)
    return u, rho, err, mu, n_eval
