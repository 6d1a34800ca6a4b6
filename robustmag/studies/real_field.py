"""The designs in the real geomagnetic field (IGRF-14 along GOCE's orbit).

Every design, certificate and result of the package so far uses the periodic dipole model
(2.14) of the thesis (Introzzi 2010, see docs/references.md); docs/field.md describes the real
field. For the GOCE designs -- the thesis's averaged LQR (q1 = 13), the mission's shipped periodic
designs (``designs_for``: the tuned constant gain ``goce-tuned``, the pure periodic LMI, the one
tuned in the dipole alone ``goce-minimax`` and the recommended one, tuned for both fields,
``goce-joint-minimax``), the periodic LQR (dipole input; and torque input scheduled on the
measured field phase), the robust periodic LMI and the LQR solved along IGRF-14 itself (a time
table of gains, :data:`FIELD_LQR`) -- and the design recommended in IGRF-14 (``load_design("goce",
field="igrf")``, that table minimax-tuned along IGRF-14; IGRF-14 results only) this study reports

* the error of the package's dipole against IGRF-14, orbit by orbit over one day (RMS
  magnitude ratio, direction error) and the periodic dipoles fitted to each orbit
  (:func:`robustmag.model.field_family.field_family`);
* a nonlinear Monte Carlo in IGRF-14 and, for comparison, in the dipole: nominal, the 32
  vertices and ``samples`` inertias of the box, each from ``epochs`` start times over a day,
  ``orbits`` orbits from the mission's x0: tumbles, worst and p95 per-orbit amplitude after the
  first orbits, per axis;
* Floquet certificates (continuous loop) at the box vertices in the package's dipole and in
  every member of the field family (``FieldFamily.fields("extremes")``);
* the joint-spectral-radius bounds of the one-orbit maps of one day of IGRF-14 orbits at the
  vertices (:func:`robustmag.workflows.real_field.joint_spectral_radius`);
* the LP performance bound (:func:`robustmag.design.bound.performance_bound`, dipole field):
  how far each design's worst case is from the floor under every controller.

Results: docs/results/real_field.md. ``run`` writes the report folder atomically.
"""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np

from .. import validate
from ..certify.robust import certify
from ..design.bound import performance_bound
from ..design.files import RECOMMENDED, RECOMMENDED_IN_FIELD, designs_for, load_design
from ..design.lqr import design_lqr
from ..design.periodic_lqr import design_periodic_lqr
from ..errors import InfeasibleDesign, InputError, SolverFailure, VerificationError
from ..mission import load_mission
from ..model.field import field_along_orbit, field_for
from ..model.field_family import field_family
from ..model.loop import PeriodicLoop
from ..simulation.montecarlo import monte_carlo
from ..workflows.real_field import joint_spectral_radius

#: Settings of the robust periodic LMI of the study (``design_lmi(mission, **LMI_SETTINGS)``,
#: box vertices and the nominal inertia: 33 design points).
LMI_SETTINGS = {"gains": "periodic", "objective": "hinf", "phases": 24, "control_weight": 0.002}
#: Orbits at the start of every Monte Carlo run left out of the amplitudes (the transient from x0).
SKIP_ORBITS = 3
#: Field samples per orbit of the field comparison.
FIELD_SAMPLES = 360
#: The reduced settings of ``quick=True`` (a smoke test, not a result).
QUICK = {"samples": 2, "epochs": 1, "orbits": 5.0, "jsr_days": 0.25, "jsr_vertices": 2,
         "family_members": 3, "lmi_vertices": "nominal", "plqr_phases": 24}
#: The LQR along the field the controller predicts (``design_periodic_lqr`` with the study's
#: field): torque input through the weighted projection (q = 1), ``phases`` slots per orbit,
#: the scale-aware Bryson weights with the angle and rate weights of each axis multiplied by
#: ``axis_weights`` and the input weight by ``R_scale``; ``integral``: integrated angles.
FIELD_LQR = {"gain_input": "torque", "phases": 48, "axis_weights": (30.0, 1.0, 1.0),
             "R_scale": 1.0, "integral": ()}
#: Study name of the shipped design recommended in IGRF-14 (``load_design(name, field="igrf")``,
#: for the missions that have one).
RECOMMENDED_IGRF_NAME = "recommended in IGRF-14 (minimax-tuned table)"
#: Appended to the study name of the mission's recommended shipped design (``load_design(name)``).
RECOMMENDED_SUFFIX = " (recommended)"
FIELDS = ("igrf", "dipole")
FIELD_NAMES = {"igrf": "IGRF-14", "dipole": "package dipole"}


# --------------------------------------------------------------------------- pieces

def field_error(mission, days: float = 1.0, samples: int = FIELD_SAMPLES) -> dict:
    """The package's periodic dipole against IGRF-14 along the orbit, orbit by orbit.

    Parameters
    ----------
    mission : Mission
        The mission (its ``[orbit]`` dipole, its real orbit and IGRF degree).
    days : float
        Span [days] from the mission's epoch; every complete orbit is compared.
    samples : int
        Field samples per orbit.

    Returns
    -------
    dict
        Per orbit (arrays of length ``n_orbits``): ``orbit_start_s`` [s from the epoch],
        ``magnitude_ratio`` = RMS ``|b_dipole|`` / RMS ``|b_IGRF|``, ``relative_error`` = RMS
        ``|b_dipole - b_IGRF|`` / RMS ``|b_IGRF|``, ``direction_rms_deg`` and
        ``direction_max_deg`` (the angle between the two field vectors [deg], RMS and max over
        the orbit), ``igrf_rms_T`` [T].
    """
    T = mission.orbit.period_s
    n = int(math.floor(days * 86400.0 / T + 1e-9))
    t = (np.arange(n)[:, None] * T + np.arange(samples)[None, :] * (T / samples)).ravel()
    bi = field_along_orbit(mission, t, model="igrf").reshape(n, samples, 3)
    bd = field_along_orbit(mission, t, model="dipole").reshape(n, samples, 3)
    ni, nd = np.linalg.norm(bi, axis=-1), np.linalg.norm(bd, axis=-1)
    cos = np.clip(np.einsum("nki,nki->nk", bi, bd) / (ni * nd), -1.0, 1.0)
    ang = np.degrees(np.arccos(cos))
    rms_i = np.sqrt(np.mean(ni ** 2, axis=1))
    return {"orbit_start_s": np.arange(n) * T,
            "magnitude_ratio": np.sqrt(np.mean(nd ** 2, axis=1)) / rms_i,
            "relative_error": np.sqrt(np.mean(np.sum((bd - bi) ** 2, axis=-1), axis=1)) / rms_i,
            "direction_rms_deg": np.sqrt(np.mean(ang ** 2, axis=1)),
            "direction_max_deg": np.max(ang, axis=1), "igrf_rms_T": rms_i}


def field_lqr_weights(mission, settings=None) -> tuple:
    """``(W, R)`` of :data:`FIELD_LQR` (or ``settings``) for ``mission``."""
    from ..design.lqr import default_lqr_weights
    st = dict(FIELD_LQR if settings is None else settings)
    w = default_lqr_weights(mission)
    W = np.asarray(w.W, dtype=float)
    W = np.diag(W) if W.ndim == 1 else W
    f = np.tile(np.asarray(st["axis_weights"], dtype=float), 2)
    W = W * np.sqrt(f[:, None] * f[None, :])
    R = np.asarray(w.R, dtype=float) * float(st["R_scale"])
    return W, R


def field_lqr(mission, field=None, days=None, settings=None):
    """The LQR along ``field`` (:data:`FIELD_LQR`): a time table along a real field, the periodic
    design along a periodic one (the same recipe: its twin in the package's dipole)."""
    st = dict(FIELD_LQR if settings is None else settings)
    W, R = field_lqr_weights(mission, st)
    return design_periodic_lqr(mission, W=W, R=R, gain_input=st["gain_input"],
                               phases=st["phases"], integral=tuple(st["integral"]), field=field,
                               days=days)


def table_days(mission, design) -> float:
    """Days from the field's epoch that a time table covers (inf for any other schedule)."""
    if design.schedule != "time":
        return math.inf
    return design.K.shape[0] / design.slots_per_orbit * mission.orbit.period_s / 86400.0


def shipped_to_study(mission) -> dict:
    """``{name: (make, settings)}`` of the mission's shipped periodic designs
    (:func:`~robustmag.design.files.designs_for`), named by their files; the mission's
    recommended one (:data:`~robustmag.design.files.RECOMMENDED`) comes last and gets
    :data:`RECOMMENDED_SUFFIX`."""
    rec = RECOMMENDED.get(mission.name)
    out = {}
    for name in sorted(designs_for(mission.name), key=lambda n: (n == rec, n)):  # recommended last
        label = name + (RECOMMENDED_SUFFIX if name == rec else "")
        out[label] = ((lambda n=name: load_design(n)), {"call": f"load_design({name!r})"})
    return out


def designs_to_study(mission, *, quick: bool = False, field=None, days=None) -> dict:
    """``{name: (make, settings)}``: the designs of the study, built by ``make()``.

    The thesis's LQR (``design_lqr(mission, q=(13, 1, 1))``), the mission's shipped periodic
    designs (:func:`shipped_to_study`), the periodic LQR (``design_periodic_lqr(mission)``; and
    with the projected torque as input, scheduled on the measured field phase) and the robust
    periodic LMI
    (:data:`LMI_SETTINGS`; with ``quick`` at the nominal inertia only, which is fast but not
    robust over the box). With a ``field`` that is not periodic, also the LQR along that field
    (:func:`field_lqr`, a time table over ``days`` from its epoch), whose twin in a periodic
    field is the same recipe along that field, and, for a mission with a design recommended in
    IGRF-14 (:data:`~robustmag.design.files.RECOMMENDED_IN_FIELD`), that shipped design (its
    settings carry ``only_along``: no twin, so no dipole certificate or dipole Monte Carlo).
    """
    from ..design.lmi import design_lmi      # cvxpy: imported when the study runs

    lmi = dict(LMI_SETTINGS)
    if quick:
        lmi["vertices"] = QUICK["lmi_vertices"]
    ph = QUICK["plqr_phases"] if quick else 96
    lmi_name = (f"robust periodic LMI ({lmi['objective']}, {lmi['phases']} phases"
                + (", nominal only" if quick else "") + ")")
    out = {
        "thesis LQR (q1=13)": (lambda: design_lqr(mission, q=(13.0, 1.0, 1.0)),
                               {"call": "design_lqr", "q": [13.0, 1.0, 1.0]}),
        **shipped_to_study(mission),
        "periodic LQR": (lambda: design_periodic_lqr(mission, phases=ph),
                         {"call": "design_periodic_lqr", "phases": ph}),
        "periodic LQR, torque input, field-phase": (
            lambda: design_periodic_lqr(mission, gain_input="torque", schedule="field", phases=ph),
            {"call": "design_periodic_lqr", "gain_input": "torque", "schedule": "field",
             "phases": ph}),
        lmi_name: (lambda: design_lmi(mission, **lmi), {"call": "design_lmi", **lmi}),
    }
    if field is not None:
        st = dict(FIELD_LQR, phases=ph if quick else FIELD_LQR["phases"])
        out["LQR along the field (time table)"] = (
            lambda: field_lqr(mission, field, days, st),
            {"call": "design_periodic_lqr along the field", **st, "days": days,
             "twin": "the same recipe along each periodic field (dipole, family members)"})
        if (mission.name, "igrf") in RECOMMENDED_IN_FIELD:
            out[RECOMMENDED_IGRF_NAME] = (
                lambda: load_design(mission.name, field="igrf"),
                {"call": f"load_design({mission.name!r}, field='igrf')",
                 "only_along": "IGRF-14 from the mission's epoch (a tuned table: no periodic "
                               "twin, no dipole certificate or dipole Monte Carlo)"})
    return out


def amplitude_stats(mc, skip_orbits: int = SKIP_ORBITS) -> dict:
    """Tumbles and per-orbit amplitudes of a Monte Carlo after its first ``skip_orbits`` orbits.

    Parameters
    ----------
    mc : MonteCarloResult
    skip_orbits : int
        Orbits left out at the start of every run.

    Returns
    -------
    dict
        Over the box runs (vertices and samples of every epoch): ``n_runs``, ``n_tumbled``,
        ``n_diverged``; ``worst_deg`` and ``p95_deg`` (3,) [deg] (roll, pitch, yaw) of the max
        |angle| after ``skip_orbits`` (a non-finite run counts as +inf; tumbled runs are
        included); ``per_orbit_p95_deg`` and ``per_orbit_worst_deg`` (n_orbits, 3) [deg];
        for the nominal runs (one per epoch) ``nominal_tumbled`` and ``nominal_worst_deg``.
    """
    amp = np.asarray(mc.orbit_amplitude_deg, dtype=float)
    amp = np.where(np.isfinite(amp), amp, np.inf)
    box = np.asarray(mc.box_mask)
    late = np.max(amp[:, skip_orbits:], axis=1)                     # (runs, 3)
    tumbled = np.asarray(mc.metrics["tumbled"], dtype=bool)
    nominal = ~box
    return {"n_runs": int(box.sum()), "n_tumbled": int(tumbled[box].sum()),
            "n_diverged": int(np.asarray(mc.metrics["diverged"], dtype=bool)[box].sum()),
            "worst_deg": np.max(late[box], axis=0),
            "p95_deg": np.percentile(late[box], 95, axis=0, method="higher"),
            "per_orbit_p95_deg": np.percentile(amp[box], 95, axis=0, method="higher"),
            "per_orbit_worst_deg": np.max(amp[box], axis=0),
            "nominal_tumbled": int(tumbled[nominal].sum()), "n_nominal": int(nominal.sum()),
            "nominal_worst_deg": (np.max(late[nominal], axis=0) if nominal.any()
                                  else np.full(3, np.nan)),
            "runtime_s": float(mc.runtime_s)}


def _vertex_certificate(mission, design, field) -> dict:
    """Continuous Floquet certificate at the nominal inertia, the box centre and the vertices."""
    loop = design if field is None else PeriodicLoop(mission, design, field=field)
    c = certify(mission, loop, samples=0, search=False)
    rho_v = np.asarray(c.groups["vertices"]["rho"], dtype=float)
    return {"verdict": str(c.verdict), "worst_vertex_rho": float(np.max(rho_v)),
            "worst_vertex": int(np.argmax(rho_v)), "worst_rho": float(c.worst_rho),
            "nominal_rho": float(c.nominal_rho), "worst_source": c.worst_source,
            "field": field.to_dict() if field is not None else "mission dipole"}


def _twin(mission, opts):
    """``twin(field)``: the recipe ``opts`` of a time table along a periodic field (None: the
    mission's dipole), made once per field."""
    st = {k: opts[k] for k in FIELD_LQR}
    made = {}

    def twin(F):
        if id(F) not in made:
            made[id(F)] = (F, field_lqr(mission, F, None, st))
        return made[id(F)][1]
    return twin


def _family_row(mission, design, members, twin=None) -> dict:
    """Certificates in the package's dipole and in every family member (worst over members).

    ``twin(field)``: for a time table (not periodic, no Floquet certificate), the same recipe's
    periodic design along each of these fields, certified in it."""
    if twin is not None:
        dip = _vertex_certificate(mission, twin(None), None)
        fam = [_vertex_certificate(mission, twin(F), F) for F in members]
    else:
        dip = _vertex_certificate(mission, design, None)
        fam = [_vertex_certificate(mission, design, F) for F in members]
    k = int(np.argmax([f["worst_vertex_rho"] for f in fam]))
    verdicts = [f["verdict"] for f in fam]
    verdict = ("stable" if all(v == "stable" for v in verdicts)
               else "unstable" if "unstable" in verdicts else "undecided")
    return {"dipole": dip, "members": fam, "worst_member": k,
            "worst_rho": fam[k]["worst_vertex_rho"], "verdict": verdict}


def _jsr_row(mission, design, field, days, inertias, progress) -> dict:
    """Joint-spectral-radius bounds over ``days`` of the field's orbits (a failure recorded)."""
    try:
        j = joint_spectral_radius(mission, design, days=days, field=field, inertias=inertias,
                                  progress=progress)
    except SolverFailure as exc:
        return {"verdict": "failed", "error": " ".join(str(exc).split()), "upper": math.inf,
                "lower": math.nan, "sequence_growth": math.nan}
    return {"verdict": j.verdict, "upper": j.worst_upper, "lower": j.worst_lower,
            "worst_index": j.worst_index, "sequence_growth": float(np.max(j.sequence_growth)),
            "orbits": j.inputs["orbits"], "steps_per_orbit": j.inputs.get("steps_per_orbit"),
            "per_inertia": {"upper": j.upper, "upper_error": j.upper_error, "lower": j.lower,
                            "verdicts": list(j.verdicts)},
            "runtime_s": j.timings["total_s"], "notes": list(j.notes)}


# --------------------------------------------------------------------------- the study

def compute(mission="goce", *, quick: bool = False, samples: int = 500, orbits: float = 16.0,
            epochs: int = 3, days: float = 1.0, seed: int = 0, progress: bool = False) -> dict:
    """Run the study; return its numbers (tables, per-orbit curves, certificates, inputs).

    Parameters
    ----------
    mission : Mission or str
        The mission whose designs are studied (its dipole and its real orbit); the study is
        written for GOCE.
    quick : bool
        Reduced settings (:data:`QUICK`): a smoke test of the code path, not a result.
    samples : int
        Random inertias of the Monte Carlo (uniform in the box, ``seed``).
    orbits : float
        Duration of every Monte Carlo run [orbits].
    epochs : int
        Start times of the Monte Carlo runs, evenly over one day from the mission's epoch.
    days : float
        Span [days] of the field comparison, the field family and the joint spectral radius.
    seed : int
        Seed of the Monte Carlo samples.
    progress : bool
        tqdm progress bars (stderr).

    Returns
    -------
    dict
        ``designs``, ``design_status``, ``field_error``, ``family``, ``certificates``, ``jsr``,
        ``monte_carlo`` (``{design: {"igrf": stats, "dipole": stats}}``, see
        :func:`amplitude_stats`), ``bound``, ``timings`` [s], ``inputs``.
    """
    from tqdm import tqdm

    t_start = time.perf_counter()
    mission = load_mission(mission)
    quick, progress = validate.boolean(quick, "quick"), validate.boolean(progress, "progress")
    samples, seed = validate.count(samples, "samples", 0), validate.count(seed, "seed", 0)
    epochs = validate.count(epochs, "epochs", 1)
    orbits = validate.number(orbits, "orbits", positive=True, unit="orbits")
    if orbits <= SKIP_ORBITS:
        raise InputError(f"orbits: expected more than the {SKIP_ORBITS} orbits of transient left "
                         f"out of the amplitudes, got {orbits:g}; ask for e.g. 16", "orbits")
    days = validate.number(days, "days", lo=0.0, hi=366.0, open_lo=True, unit="days")
    if days * 86400.0 < mission.orbit.period_s * (1 - 1e-9):
        raise InputError(f"days: expected a span of at least one orbit "
                         f"({mission.orbit.period_s / 86400.0:.4g} days), got {days:g}", "days")
    jsr_days, jsr_inertias, n_members = days, "vertices", None
    if quick:
        samples, epochs = min(samples, QUICK["samples"]), min(epochs, QUICK["epochs"])
        orbits, jsr_days = min(orbits, QUICK["orbits"]), min(days, QUICK["jsr_days"])
        jsr_inertias = mission.spacecraft.inertia_box.vertices()[:QUICK["jsr_vertices"]]
        n_members = QUICK["family_members"]
    igrf, dipole = field_for(mission, "igrf"), field_for(mission, "dipole")
    timings = {}
    # a time table must cover every Monte Carlo run (starts over one day) and the JSR windows
    T_day = mission.orbit.period_s / 86400.0
    span = max((epochs - 1) / epochs + orbits * T_day, jsr_days + T_day) + 0.01
    makers = designs_to_study(mission, quick=quick, field=igrf, days=span)
    bar = tqdm(total=1 + 5 * len(makers), desc="real-field study", unit="step",
               disable=not progress, leave=False)

    def step(label, t0):
        timings[label] = time.perf_counter() - t0
        bar.update(1)

    t0 = time.perf_counter()
    bar.set_postfix_str("field error and family", refresh=False)
    ferr = field_error(mission, days)
    fam = field_family(mission, days=days, model="igrf")
    members = fam.fields("extremes")[:n_members]
    bound = performance_bound(mission)
    step("field_and_bound", t0)

    designs, status, settings = {}, {}, {}
    certs, jsr, mcs = {}, {}, {}
    for name, (make, opts) in makers.items():
        t0 = time.perf_counter()
        bar.set_postfix_str(f"{name}: design", refresh=False)
        settings[name] = opts
        try:
            d = make()
        except (SolverFailure, InfeasibleDesign, VerificationError) as exc:
            status[name] = f"{type(exc).__name__}: {' '.join(str(exc).split())}"
            bar.update(5)
            continue
        only_igrf = "only_along" in opts      # no periodic twin: IGRF-14 results only
        covered = table_days(mission, d)
        if only_igrf and covered < span - 0.01 - 1e-9:
            status[name] = (f"not run: the shipped table covers {covered:.4g} days from the "
                            f"epoch, these settings need {span - 0.01:.4g}")
            bar.update(5)
            continue
        designs[name], status[name] = d, "ok"
        step(f"{name}: design", t0)
        t0 = time.perf_counter()
        bar.set_postfix_str(f"{name}: certificates", refresh=False)
        twin = _twin(mission, opts) if d.schedule == "time" and not only_igrf else None
        certs[name] = None if only_igrf else _family_row(mission, d, members, twin)
        step(f"{name}: certificates", t0)
        t0 = time.perf_counter()
        bar.set_postfix_str(f"{name}: joint spectral radius", refresh=False)
        jsr[name] = _jsr_row(mission, d, igrf, jsr_days, jsr_inertias, progress)
        step(f"{name}: joint spectral radius", t0)
        mcs[name] = {}
        for key in FIELDS:
            if only_igrf and key != "igrf":
                mcs[name][key] = None
                bar.update(1)
                continue
            t0 = time.perf_counter()
            bar.set_postfix_str(f"{name}: Monte Carlo ({FIELD_NAMES[key]})", refresh=False)
            # a time table along IGRF-14 flies in IGRF-14; in the dipole its twin (the same
            # recipe along the dipole) flies
            d_mc = twin(None) if (twin is not None and key == "dipole") else d
            mc = monte_carlo(mission, d_mc, samples=samples, orbits=orbits, seed=seed,
                             model="nonlinear", epochs=epochs, scheduler=None,
                             field=igrf if key == "igrf" else dipole, progress=progress)
            mcs[name][key] = amplitude_stats(mc)
            mcs[name][key]["field"] = mc.inputs["field"]
            step(f"{name}: Monte Carlo {key}", t0)
    bar.close()
    timings["total"] = time.perf_counter() - t_start
    box = mission.spacecraft.inertia_box
    inputs = {
        "mission": mission.name, "mission_digest": mission.digest(), "quick": bool(quick),
        "epoch_utc": mission.orbit.epoch, "igrf_degree": int(mission.field.degree),
        "field": igrf.to_dict() if hasattr(igrf, "to_dict") else repr(igrf),
        "dipole": dipole.to_dict(),
        "days": float(days), "field_samples_per_orbit": FIELD_SAMPLES,
        "monte_carlo": {"model": "nonlinear", "samples": int(samples), "seed": int(seed),
                        "orbits": float(orbits), "epochs": int(epochs),
                        "epochs_s": (np.arange(epochs) * 86400.0 / epochs).tolist(),
                        "vertices": int(2 ** box.n_params), "nominal": True,
                        "x0": mission.x0.tolist(), "skip_orbits": SKIP_ORBITS,
                        "residual_dipole_Am2": mission.spacecraft.residual_dipole_Am2.tolist(),
                        "tumble_deg": 30.0, "scheduler": None},
        "certificates": {"loop": "continuous", "inertias": "nominal, box centre, vertices",
                         "family_set": "extremes", "family_members": len(members)},
        "jsr": {"days": float(jsr_days), "field": "igrf",
                "inertias": "vertices" if isinstance(jsr_inertias, str)
                else f"first {len(jsr_inertias)} vertices"},
        "designs": settings,
    }
    return {"designs": designs, "design_status": status, "field_error": ferr, "family": fam,
            "family_members": members, "certificates": certs, "jsr": jsr, "monte_carlo": mcs,
            "bound": bound, "timings": timings, "inputs": inputs}


def run(out_dir="reports/real_field", *, quick: bool = False, samples: int = 500,
        orbits: float = 16.0, epochs: int = 3, days: float = 1.0, seed: int = 0,
        progress: bool = True, command=None) -> Path:
    """Run the real-field study and write its report folder atomically; return the folder.

    Parameters are those of :func:`compute` (for GOCE); ``command`` is the command line
    recorded in the report (default ``sys.argv``).
    """
    from ..report.builders import real_field_report
    from ..report.render import write_report_folder

    out_dir = Path(out_dir)
    mission = load_mission("goce")
    res = compute(mission, quick=quick, samples=samples, orbits=orbits, epochs=epochs, days=days,
                  seed=seed, progress=progress)
    write_report_folder(out_dir, lambda tmp: real_field_report(res, mission, tmp,
                                                               command=command))
    return out_dir
