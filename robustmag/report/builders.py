"""Report builders: certificate, simulation and Monte Carlo reports, the real-field study.

Each builder takes the computed results (a :class:`~robustmag.certify.robust.Certificate`,
:class:`~robustmag.simulation.result.SimulationResult` runs, a
:class:`~robustmag.simulation.montecarlo.MonteCarloResult`), writes the figures into the report
folder and returns the :class:`~robustmag.report.render.Report` (the caller writes it with
:meth:`Report.write <robustmag.report.render.Report.write>`). No computation happens here.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from . import plotting
from .render import Report

__all__ = ["FAILED_OUTCOMES", "VERDICT_TEXT", "averaged_poles_text", "certificate_failure_report",
           "certificate_notes", "certificate_plots",
           "certificate_report", "loop_description", "monte_carlo_counts", "monte_carlo_report",
           "real_field_report", "run_outcome",
           "simulation_report", "zero_width_box_note"]

#: One sentence per certificate verdict.
VERDICT_TEXT = {
    "stable": "every evaluated loop has all its characteristic multipliers inside the unit circle, "
              "with the numerical error small against the margin.",
    "unstable": "an evaluated inertia has a multiplier outside the unit circle beyond the error "
                "estimate: a certain counterexample.",
    "undecided": "the margin is not large against the numerical error estimate at some evaluated "
                 "inertia; refine the tolerance or investigate.",
}


# --------------------------------------------------------------------------- certificate

def certificate_plots(cert, folder) -> list[tuple[Path, str]]:
    """Figures of a certificate: multipliers in the unit disc and the sorted spectral radii.

    Reads ``cert.groups`` (per group ``"nominal"``, ``"vertices"``, ``"samples"``, ``"search"``
    ...: ``rho`` and ``multipliers``). Returns ``(path, caption)`` pairs.
    """
    folder = Path(folder)
    figs = []
    mu, rho = {}, {}
    worst = (-np.inf, None)
    for name, g in cert.groups.items():
        r = np.atleast_1d(np.asarray(g.get("rho", []), dtype=float))
        m = g.get("multipliers")
        if m is not None and np.size(m):
            m = np.asarray(m, dtype=complex).reshape(r.size, -1) if r.size else np.asarray(m)
            if name in ("nominal", "vertices", "samples"):
                mu[name] = m
            if r.size and np.nanmax(r) > worst[0]:
                worst = (float(np.nanmax(r)), m[int(np.nanargmax(r))])
        if name in ("vertices", "samples", "search") and r.size:
            rho[name] = r
    if worst[1] is not None:
        mu["worst"] = worst[1]
    if mu:
        figs.append((plotting.plot_multipliers(mu, folder / "multipliers.png",
                                               title="Floquet multipliers of the periodic loop"),
                     "Characteristic multipliers at the nominal inertia, the box vertices, the random "
                     "samples and the worst case found; the loop is stable iff all lie inside the "
                     "unit circle."))
    if rho:
        for key in ("nominal_rho", "worst_rho"):
            v = getattr(cert, key)
            if math.isfinite(v):
                rho[key.split("_")[0]] = float(v)
        figs.append((plotting.plot_rho(rho, folder / "rho.png",
                                       title="Spectral radius over the inertia box"),
                     "Spectral radius ρ = max |μ| per vertex, random sample and search point, "
                     "sorted (worst first), against the stability limit ρ = 1."))
    return figs


def loop_description(cert) -> str:
    """Which loop a certificate is about: the continuous loop or the sampled-data one (Ts, N)."""
    if getattr(cert, "loop", "continuous") == "sampled":
        inp = getattr(cert, "inputs", {}) or {}
        ts, n = inp.get("sample_time_s"), inp.get("samples_per_orbit")
        detail = f", Ts = {ts:.6g} s, {n} samples per orbit" if ts and n else ""
        return f"sampled-data loop (zero-order hold of the dipole{detail})"
    return "continuous loop (dipole updated continuously)"


def averaged_poles_text(poles_w0) -> str:
    """What the poles of the averaged loop (units of the orbit rate w0) say, and what they do not."""
    poles_w0 = np.asarray(poles_w0)
    slow = float(np.max(poles_w0.real))
    decay = (f"decays at {-slow:.3g} times the orbit rate w0" if slow < 0 else
             "does not decay: the averaged loop is not asymptotically stable")
    return (f"  averaged closed-loop poles (nominal inertia): slowest Re = {slow:.3g} w0, largest "
            f"|lambda| = {float(np.max(np.abs(poles_w0))):.3g} w0\n"
            f"  (the slowest pole of the orbit-averaged loop {decay}; the averaged model is "
            "trustworthy only for loops slow against the orbit rate, and the certificate of the "
            "true periodic loop decides: robustmag certify)")


def certificate_notes(mission, samples: int, sample_time_s=None) -> list[str]:
    """One-line notes for the command line: an adjusted sample time, a box without parameters."""
    notes = []
    if sample_time_s is not None:
        from ..model.loop import sample_count
        period = mission.orbit.period_s
        n_s = sample_count(period, sample_time_s)
        if abs(period / n_s - sample_time_s) > 1e-9 * sample_time_s:
            notes.append(f"sample time {sample_time_s:g} s -> {n_s} samples per orbit, effective "
                         f"Ts = {period / n_s:.5g} s (N = round(T/Ts), T = {period:.6g} s)")
    if not mission.spacecraft.inertia_box.n_params:
        notes.append("the inertia box has no free parameters (zero half-widths): "
                     f"{'the samples, ' if samples else ''}vertices and worst-case search were "
                     "skipped")
    return notes


def zero_width_box_note(mission, samples: int = 0) -> str | None:
    """The sentence saying that a box without free parameters skips samples, vertices and search."""
    box = mission.spacecraft.inertia_box
    if box.n_params:
        return None
    asked = f"the {samples} requested random samples, " if samples else ""
    return ("The inertia box has **no free parameters** (every half-width is zero): it is the "
            f"single inertia at its centre, so {asked}the vertices and the worst-case search were "
            "skipped; the worst rho is that of the nominal (design) inertia and the box centre, "
            "not a search over a box.")


def proof_line(proof) -> str:
    """One line on the rigorous proof over the box (empty without a proof)."""
    if proof is None:
        return ""
    what = {"proven": "stable for every inertia of the box",
            "refuted": "a rigorous counterexample in the box (unstable)",
            "open": f"{proof.proven_fraction:.1%} of the box proven, the rest open"}
    return (f"proof over the box (sampled-data loop): {proof.verdict} -- "
            f"{what.get(proof.verdict, '')} ({len(proof.subboxes)} sub-boxes, "
            f"{proof.seconds:.0f} s; proof.json)\n")


def certificate_report(cert, mission, design, folder, *, samples: int, seed: int,
                       sample_time_s=None, design_file=None, command=None,
                       elapsed_s: float | None = None, proof=None) -> Report:
    """Report of a Floquet certificate (figures written into ``folder``); with ``proof`` (a
    :class:`~robustmag.certify.proof.Proof` of the sampled-data loop over the box) also its
    verdict, which decides what the report claims for the whole box, and ``proof.json``."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    figs = certificate_plots(cert, folder)
    verdict = str(cert.verdict)
    rep = Report(f"Certificate: {design.label} on {mission.name}", command=command)
    rep.section("Verdict", f"**{verdict.upper()}** — {loop_description(cert)}: "
                + VERDICT_TEXT.get(verdict, "see the details."))
    if not math.isfinite(cert.worst_rho):
        rep.paragraph("The Floquet computation **overflowed** (rho = ∞ or NaN at some evaluated "
                      "inertia): the loop is violently unstable, or too ill-conditioned to "
                      "evaluate. Nothing is certified: the check failed.")
    note = zero_width_box_note(mission, samples)
    if note:
        centre = cert.groups.get("center", {}).get("rho")
        centre_txt = (f" Box centre (the whole box): rho = {float(np.max(centre)):.6f}; nominal "
                      f"inertia: rho = {cert.nominal_rho:.6f}." if centre is not None
                      and np.size(centre) else "")
        rep.paragraph(note + centre_txt)
    rep.section("Certificate details", cert.to_markdown())
    if figs:
        rep.section("Figures")
        for path, caption in figs:
            rep.figure(path, caption)
    proven, sampled = list(cert.proven), list(cert.sampled)
    if proof is not None:
        proof.save(folder / "proof.json")
        rep.section("Proof over the whole box", proof_line(proof).strip() + ". The proof is of "
                    "the sampled-data loop at the mission's sample time (or the one given), in "
                    "the package's periodic dipole field only (not the field family, not the real "
                    "field); re-check it with `rm.check_proof('proof.json')` (no SDP is solved). "
                    "Method: docs/proof.md.")
        if proof.verdict == "proven":
            proven.append("stability of the sampled-data loop for every inertia of the box "
                          "(rigorous: periodic Lyapunov function checked in ball arithmetic over "
                          f"{len(proof.subboxes)} sub-boxes covering the box; proof.json)")
            sampled = [t + " (for the sampled-data loop the proof above covers the whole box)"
                       if "box" in t else t for t in sampled]
    rep.proven_vs_sampled(proven, sampled)
    if proof is not None:
        rep.add_results(proof={"verdict": proof.verdict, "proven_fraction": proof.proven_fraction,
                               "subboxes": len(proof.subboxes), "seconds": proof.seconds,
                               "file": "proof.json"})
    rep.add_results(verdict=verdict, nominal_rho=cert.nominal_rho, worst_rho=cert.worst_rho,
                    worst_rho_label="worst rho (nominal inertia and box centre; the box has no free "
                                    "parameters)" if note else "worst rho over the box",
                    box_free_parameters=int(mission.spacecraft.inertia_box.n_params),
                    skipped=["samples", "vertices", "search"] if note else [],
                    loop=cert.loop, loop_description=loop_description(cert),
                    certificate=cert.to_dict(), design=design.to_dict(), elapsed_s=elapsed_s)
    rep.provenance(mission=mission, seeds={"samples": seed},
                   inputs={"design_file": None if design_file is None else str(design_file),
                           "samples": samples, "sample_time_s": sample_time_s,
                           "design": design.label},
                   extra={"tolerances": cert.tolerances})
    return rep


def certificate_failure_report(error: str, mission, design, *, samples: int, seed: int,
                               sample_time_s=None, design_file=None, command=None) -> Report:
    """Report of a certificate whose computation failed numerically (verdict "undecided").

    A loop so unstable that its monodromy overflows is the usual cause: nothing is certified.
    """
    loop = ("sampled-data loop (zero-order hold, Ts = " f"{sample_time_s:g} s)" if sample_time_s
            else "continuous loop")
    rep = Report(f"Certificate: {design.label} on {mission.name}", command=command)
    rep.section("Verdict", f"**UNDECIDED** — {loop}: the Floquet computation failed numerically "
                           f"(`{error}`), most likely because the loop is violently unstable "
                           "(the monodromy overflows). Nothing is certified: the check failed.")
    rep.proven_vs_sampled([], [], note="The computation did not finish; no loop was evaluated.")
    rep.add_results(verdict="undecided", nominal_rho=float("nan"), worst_rho=float("nan"),
                    error=error, design=design.to_dict())
    rep.provenance(mission=mission, seeds={"samples": seed},
                   inputs={"design_file": None if design_file is None else str(design_file),
                           "samples": samples, "sample_time_s": sample_time_s,
                           "design": design.label})
    return rep


# --------------------------------------------------------------------------- simulation

#: Outcomes of a run that are failed checks (exit status 1 of ``robustmag simulate``).
FAILED_OUTCOMES = ("diverged", "unstable", "tumbled")


def run_outcome(run, model: str, loop_rho: float | None = None) -> tuple[str, str]:
    """``(outcome, sentence)`` of one simulation run.

    Outcomes: ``"ok"``; ``"diverged"`` (non-finite state); for the linear model ``"unstable"``
    (beyond 90 deg and the loop's Floquet ``loop_rho`` > 1: the response grows without bound) or
    ``"left small-angle range"`` (beyond 90 deg with a stable or unknown loop: the linear model
    is not valid there); for the nonlinear model ``"tumbled"`` (beyond 90 deg).
    """
    x = np.asarray(run.x, dtype=float)
    if not np.all(np.isfinite(x)):
        return "diverged", ("DIVERGED: the state became non-finite (overflow): the loop is "
                            "unstable")
    peak = float(np.rad2deg(np.max(np.abs(x[..., :3])))) if x.size else 0.0
    if peak <= 90.0:
        return "ok", ""
    if model == "nonlinear":
        return "tumbled", (f"TUMBLED: the attitude went beyond 90 deg (max |angle| = {peak:.3g} "
                           "deg): the controller lost the attitude")
    if loop_rho is not None and loop_rho > 1:
        return "unstable", (f"DIVERGED: the response grows without bound (max |angle| = "
                            f"{peak:.3g} deg): the loop is unstable (Floquet rho = "
                            f"{loop_rho:.4g} > 1 at the simulated inertia)")
    stable = (f"; the loop itself is stable (Floquet rho = {loop_rho:.4g})"
              if loop_rho is not None else "")
    return "left small-angle range", (
        f"left the small-angle range (|angle| > 90 deg, max {peak:.3g} deg): the linear model is "
        f"not valid there{stable}; run with --nonlinear to see the true motion")


def simulation_report(runs: dict, model: str, mission, design, folder, *, orbits: float,
                      residual_dipole_Am2, sample_time_s=None, engine=None, design_file=None,
                      command=None, outcomes: dict | None = None) -> Report:
    """Report of one simulation (``runs``: ``{"nonlinear": ..., "linear": ...}`` or one model).

    The run of ``model`` is the main one; a second run is overlaid on the attitude figure.
    ``outcomes`` maps run names to :func:`run_outcome` pairs (default: computed without the
    loop's Floquet radius).
    """
    outcomes = dict(outcomes or {})
    for name, r in runs.items():
        outcomes.setdefault(name, run_outcome(r, name if name in ("linear", "nonlinear") else model))
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    rd = np.round(np.asarray(residual_dipole_Am2, dtype=float), 6).tolist()
    main_run = runs[model]
    title = f"{design.label} on {mission.name}, residual dipole {rd} A m²"
    f_att = plotting.plot_attitude(runs if len(runs) > 1 else {design.label: main_run},
                                   folder / "attitude.png", title=title)
    f_mt = plotting.plot_dipoles_torques(main_run, folder / "dipoles_torques.png",
                                         title=f"{model} model",
                                         m_max_Am2=mission.magnetorquers.m_max_Am2)
    rep = Report(f"Simulation: {design.label} on {mission.name} ({model} model)", command=command)
    rep.section("Setup", f"{model.capitalize()} model of the periodic closed loop over "
                         f"{orbits:g} orbits (period {mission.orbit.period_s:.1f} s), residual "
                         f"dipole {rd} A m², projection weights q = {design.q.tolist()}.")
    metrics = []
    for name, r in runs.items():
        for k, axis in enumerate(plotting.AXES):
            metrics.append({"model": name, "axis": axis,
                            "steady amplitude [deg]": float(r.steady_amplitude_deg[k]),
                            "settling [orbits]": float(r.settling_orbits_axis[k]),
                            "peak dipole [A m²]": float(r.peak_dipole_Am2[k]),
                            "steady dipole [A m²]": float(r.steady_dipole_Am2[k])})
    rep.section("Metrics",
                "Steady amplitude: max |angle| over the last 2 orbits; settling: last time the "
                "transient leaves its band (see `robustmag.simulation.metrics`); peak dipole: "
                "max |m| over the run.")
    rep.table(metrics, caption="Per-axis metrics")
    diverged = {name: outcomes[name][0] in FAILED_OUTCOMES for name in runs}
    notes = [f"- **{name}**: {text}" for name, (status, text) in outcomes.items()
             if name in runs and status != "ok"]
    if notes:
        rep.paragraph("Outcome:\n" + "\n".join(notes))
    rep.section("Figures")
    rep.figure(f_att, "Roll, pitch and yaw against time.")
    rep.figure(f_mt, "Commanded dipole, control torque and disturbance torque.")
    rep.proven_vs_sampled(
        [], [f"One {model} simulation of the nominal design inertia (a simulation is one sample "
             "of the behaviour, not a stability proof; use `robustmag certify`)."])
    rep.add_results(model=model, summary={n: r.summary() for n, r in runs.items()},
                    diverged=diverged, outcome={n: outcomes[n][0] for n in runs},
                    outcome_text={n: outcomes[n][1] for n in runs}, design=design.to_dict())
    rep.provenance(mission=mission, inputs={"design_file": None if design_file is None
                                            else str(design_file), "orbits": orbits,
                                            "residual_dipole_Am2": np.asarray(residual_dipole_Am2,
                                                                              dtype=float).tolist(),
                                            "model": model, "design": design.label,
                                            "sample_time_s": sample_time_s, "engine": engine})
    return rep


# --------------------------------------------------------------------------- Monte Carlo

def monte_carlo_counts(mc) -> dict:
    """How many box runs of a Monte Carlo failed, and how.

    Parameters
    ----------
    mc : MonteCarloResult
        The Monte Carlo (its ``metrics`` and ``summary``).

    Returns
    -------
    dict
        ``n_runs`` (box runs); ``n_diverged`` (non-finite state); ``n_beyond_90deg`` (diverged
        or some |angle| beyond 90 deg: the linear model's small-angle range left, the runs the
        summary counts as +inf); ``n_tumbled`` (diverged or some |angle| beyond
        ``tumble_deg``); ``tumble_deg`` [deg]; ``failed`` (some run tumbled, diverged or went
        beyond 90 deg: the failed check of ``robustmag simulate --monte-carlo``); ``text``, one
        sentence with the counts.
    """
    from ..simulation.result import beyond_small_angles

    box = np.asarray(mc.box_mask)
    beyond = beyond_small_angles(mc.metrics["diverged"], mc.metrics["max_angle_deg"])[box]
    summ = mc.summary
    n_div, n_tum = int(summ["n_diverged"]), int(summ["n_tumbled"])
    tumble = float(mc.inputs.get("tumble_deg", 30.0))
    n_beyond = int(np.sum(beyond))
    text = (f"{n_tum} of {int(summ['n_runs'])} box runs tumbled (|angle| > {tumble:g} deg or a "
            f"non-finite state), {n_beyond} went beyond 90 deg, {n_div} diverged (non-finite "
            "state)")
    return {"n_runs": int(summ["n_runs"]), "n_diverged": n_div, "n_tumbled": n_tum,
            "n_beyond_90deg": n_beyond, "tumble_deg": tumble,
            "failed": bool(n_tum or n_beyond or n_div), "text": text}


def monte_carlo_report(mc, mission, design, folder, *, design_file=None, command=None,
                       elapsed_s: float | None = None) -> Report:
    """Report of a Monte Carlo over the inertia box (thesis (Introzzi 2010, see
    docs/references.md) fig. 5.11); the setup is read from ``mc.inputs``."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    inp = mc.inputs
    model, orbits, samples, seed = inp["model"], inp["orbits"], inp["samples"], mc.seed
    rd = np.round(np.asarray(inp["residual_dipole_Am2"], dtype=float), 6).tolist()
    box = np.asarray(mc.box_mask)
    amp = np.asarray(mc.metrics["steady_amplitude_deg"], dtype=float)
    is_vertex = np.array([lab.startswith("vertex") for lab in mc.labels])
    runs = {}
    if mc.nominal is not None:
        runs["nominal inertia"] = mc.nominal
    runs[f"worst: {mc.worst_label}"] = mc.worst
    title = f"{design.label} on {mission.name}, {model} model"
    nominal_line = ({"nominal": float(mc.nominal.steady_amplitude_deg[0])}
                    if mc.nominal is not None and not mc.nominal.diverged else None)
    figs = [
        (plotting.plot_attitude(runs, folder / "attitude_nominal_worst.png", title=title),
         f"Nominal inertia against the worst run of the box ({mc.worst_label}, by {mc.worst_by})."),
        (plotting.plot_histogram({"vertices": amp[box & is_vertex, 0],
                                  "samples": amp[box & ~is_vertex, 0]},
                                 folder / "steady_roll_histogram.png",
                                 xlabel="steady roll amplitude [deg]",
                                 title=f"{design.label}: {int(box.sum())} {model} runs over "
                                       "the inertia box",
                                 vlines=nominal_line),
         "Steady roll amplitude over the box runs (vertices and uniform samples); runs that "
         "diverged or went beyond 90 deg are counted as non-finite."),
        (plotting.plot_dipoles_torques(mc.worst, folder / "dipoles_torques_worst.png",
                                       title=f"{design.label}: worst run ({mc.worst_label})",
                                       m_max_Am2=mission.magnetorquers.m_max_Am2),
         "Dipole, control and disturbance torques of the worst run."),
    ]
    summ = mc.summary
    rows = []
    for key, name in (("steady_amplitude_deg", "steady amplitude [deg]"),
                      ("settling_orbits_axis", "settling [orbits]"),
                      ("peak_dipole_Am2", "peak dipole [A m²]")):
        for stat in ("p50", "p95", "worst"):
            vals = np.atleast_1d(np.asarray(summ[key][stat], dtype=float))
            rows.append({"metric": name, "statistic": stat,
                         **{axis: float(v) for axis, v in zip(plotting.AXES, vals)}})
    rep = Report(f"Monte Carlo: {design.label} on {mission.name} ({model} model)", command=command)
    rep.section("Setup", f"{mc.n_runs} runs of {orbits:g} orbits: the nominal (design) inertia, "
                         f"the {int(is_vertex.sum())} vertices of the inertia box and {samples} "
                         f"uniform samples (seed {seed}); residual dipole {rd} A m². "
                         "The statistics are over the box runs (the nominal inertia need not lie in "
                         "the box).")
    counts = monte_carlo_counts(mc)
    rep.section("Summary", f"{counts['text']}; worst run: {mc.worst_label} (by {mc.worst_by}).")
    rep.table([{"box runs": counts["n_runs"], "diverged (non-finite)": counts["n_diverged"],
                "beyond 90 deg (or diverged)": counts["n_beyond_90deg"],
                f"tumbled (> {counts['tumble_deg']:g} deg or diverged)": counts["n_tumbled"]}],
              key="counts", caption="Failed runs: 'diverged' means the numerical solution became "
              "non-finite; beyond 90 deg the linear model is not valid; 'tumbled' runs lost the "
              "attitude (a diverged run is also tumbled).")
    rep.table(rows, caption="Quantiles over the box runs (runs that diverged or went beyond 90 deg "
                            "count as +inf)")
    rep.section("Figures")
    for path, caption in figs:
        rep.figure(path, caption)
    rep.proven_vs_sampled([], [f"{int(box.sum())} {model} simulations over the inertia box (all "
                               f"vertices and {samples} random inertias): evidence of the "
                               "behaviour, not a stability proof (use `robustmag certify`)."])
    rep.add_results(monte_carlo=mc.to_dict(), design=design.to_dict(), elapsed_s=elapsed_s)
    rep.provenance(mission=mission, seeds={"inertia_samples": seed},
                   inputs={"design_file": None if design_file is None else str(design_file),
                           "orbits": orbits, "model": model, "samples": samples,
                           "residual_dipole_Am2": np.asarray(inp["residual_dipole_Am2"]).tolist(),
                           "design": design.label, **inp.get("options", {})})
    return rep


# --------------------------------------------------------------------------- real-field study

#: Table cell of a quantity that does not apply to a design.
NA = "n/a"


def _rpy(prefix: str, values, unit: str = "deg") -> dict:
    """``{"<prefix> roll [deg]": ..., pitch, yaw}`` from a 3-vector."""
    return {f"{prefix} {axis} [{unit}]": float(v) for axis, v in zip(plotting.AXES, values)}


def real_field_report(res: dict, mission, folder, *, command=None) -> Report:
    """Report of the real-field study (:func:`robustmag.studies.real_field.compute` results).

    Parameters
    ----------
    res : dict
        The study's results: field error, family, certificates, joint spectral radius, Monte
        Carlo statistics, performance bound, timings and inputs.
    mission : Mission
        The mission of the study.
    folder : str or Path
        Folder of the figures (the report is written there by the caller).
    command : str or sequence of str, optional
        Command line recorded in the provenance.

    Returns
    -------
    Report
    """
    folder = Path(folder)
    fig_dir = folder / "figures"
    fig_dir.mkdir(parents=True, exist_ok=True)
    inp, mc_in = res["inputs"], res["inputs"]["monte_carlo"]
    fe, fam, bound = res["field_error"], res["family"], res["bound"]
    skip, n_mem = mc_in["skip_orbits"], inp["certificates"]["family_members"]
    b_deg = float(bound.max_angle_deg)
    n_orb = len(fe["orbit_start_s"])
    title = f"{mission.name.upper()} in the real field: the designs in IGRF-14"
    rep = Report(title + (" (quick settings: a smoke test, not a result)" if inp["quick"] else ""),
                 command=command)
    rep.section("What this is", (
        "The package's designs, certificates and results use the periodic dipole model (2.14) "
        f"(xi = {mission.orbit.xi_deg:g} deg, eta = {mission.orbit.eta_deg:g} deg). Here they meet "
        f"IGRF-14 (degree {inp['igrf_degree']}) along the real orbit from {inp['epoch_utc']} UTC "
        "(docs/field.md): the field error of the dipole orbit by orbit; a nonlinear Monte Carlo "
        f"(nominal, {mc_in['vertices']} vertices and {mc_in['samples']} uniform samples of the "
        f"inertia box, seed {mc_in['seed']}, each from {mc_in['epochs']} start epochs over a day, "
        f"{mc_in['orbits']:g} orbits from the mission's x0, residual dipole "
        f"{mc_in['residual_dipole_Am2']} A m^2) in IGRF-14 and in the dipole; Floquet "
        "certificates in the dipole and in the periodic dipoles fitted to the IGRF-14 orbits "
        "(the field family); bounds on the joint spectral radius of the one-orbit maps of the "
        "IGRF-14 orbits; and the LP floor under every controller's steady error."))
    rows = []
    for name, status in res["design_status"].items():
        if status != "ok":
            rows.append({"design": name, "status": status})
            continue
        c, j = res["certificates"][name], res["jsr"][name]
        mi, md = res["monte_carlo"][name]["igrf"], res["monte_carlo"][name]["dipole"]
        rows.append({
            "design": name,
            "rho, dipole (vertices)": NA if c is None else c["dipole"]["worst_vertex_rho"],
            f"worst rho, {n_mem} family fields": NA if c is None else c["worst_rho"],
            "family verdict": NA if c is None else c["verdict"],
            "JSR upper (IGRF-14)": j["upper"], "JSR lower (IGRF-14)": j["lower"],
            "JSR verdict": j["verdict"],
            "tumbled, IGRF-14": f"{mi['n_tumbled']}/{mi['n_runs']}",
            "tumbled, dipole": NA if md is None else f"{md['n_tumbled']}/{md['n_runs']}",
            "worst [deg], IGRF-14": float(np.max(mi["worst_deg"])),
            "worst [deg], dipole": NA if md is None else float(np.max(md["worst_deg"])),
            "above the LP floor [deg], dipole": (NA if md is None
                                                 else float(np.max(md["worst_deg"])) - b_deg)})
    rep.section("Summary")
    rep.table(rows, key="summary", digits=4, caption=(
        f"rho: largest Floquet spectral radius of the continuous loop over the {mc_in['vertices']}"
        " vertices (in the package's dipole; worst over the family members). JSR: bounds on the "
        "joint spectral radius of the one-orbit maps of the IGRF-14 orbits (worst vertex). "
        f"Worst: max |angle| after the first {skip} orbits, largest over the box runs and the "
        f"axes. LP floor: {b_deg:.4g} deg (dipole field), no controller does better."))

    # ---- the field
    ratio_ref = np.ones(n_orb)
    orbit = np.arange(n_orb)
    f_field = plotting.plot_field_error(orbit, {
        "RMS |b| ratio": {"dipole / IGRF-14": fe["magnitude_ratio"], "reference": ratio_ref},
        "direction error [deg]": {"RMS over the orbit": fe["direction_rms_deg"],
                                  "max over the orbit": fe["direction_max_deg"]},
        "relative vector error": {"RMS |b_dip - b_IGRF| / RMS |b_IGRF|": fe["relative_error"]},
        "fitted xi [deg]": {"fitted periodic dipole": fam.xi_deg,
                            "reference": np.full(n_orb, mission.orbit.xi_deg)}},
        fig_dir / "field_error.png", title=f"package dipole against IGRF-14, {n_orb} orbits")
    rep.section("The field: package dipole against IGRF-14")
    rep.table([{"orbit": k, "start [h]": float(fe["orbit_start_s"][k] / 3600.0),
                "RMS |b| ratio": float(fe["magnitude_ratio"][k]),
                "direction RMS [deg]": float(fe["direction_rms_deg"][k]),
                "direction max [deg]": float(fe["direction_max_deg"][k]),
                "relative vector error": float(fe["relative_error"][k]),
                "fitted xi [deg]": float(fam.xi_deg[k]), "fitted eta [deg]": float(fam.eta_deg[k]),
                "fitted strength [uT]": float(fam.strength_T[k] * 1e6),
                "fit residual": float(fam.residual_rms[k])} for k in range(n_orb)],
              key="field_error", digits=4, caption=(
                  f"Per orbit from the epoch, {inp['field_samples_per_orbit']} samples per orbit, "
                  "orbit axes. Ratio: RMS |b| of the dipole over that of IGRF-14; direction: the "
                  "angle between the two field vectors; fitted: the periodic dipole (2.14) fitted "
                  f"to the IGRF-14 orbit (package dipole: xi = {mission.orbit.xi_deg:g} deg, "
                  f"eta = {mission.orbit.eta_deg:g} deg, "
                  f"{inp['dipole']['strength_T'] * 1e6:.4g} uT)."))
    rep.figure(f_field, "The package's dipole against IGRF-14, orbit by orbit over the day.")

    # ---- Monte Carlo
    mc_rows = []
    for name, by_field in res["monte_carlo"].items():
        for key in ("igrf", "dipole"):
            st = by_field[key]
            if st is None:                   # made along IGRF-14 only: no dipole run
                continue
            mc_rows.append({"design": name, "field": "IGRF-14" if key == "igrf" else "dipole",
                            "box runs": st["n_runs"], "tumbled": st["n_tumbled"],
                            "diverged": st["n_diverged"], **_rpy("worst", st["worst_deg"]),
                            **_rpy("p95", st["p95_deg"]),
                            "nominal tumbled": f"{st['nominal_tumbled']}/{st['n_nominal']}",
                            "runtime [s]": st["runtime_s"]})
    mc_rows.append({"design": "LP floor (any controller, max over the axes)", "field": "dipole",
                    "worst roll [deg]": b_deg, "worst pitch [deg]": b_deg, "worst yaw [deg]": b_deg})
    f_orb = plotting.plot_orbit_amplitudes(
        {name: {label: by[key]["per_orbit_p95_deg"]
                for key, label in (("igrf", "IGRF-14"), ("dipole", "dipole"))
                if by[key] is not None}
         for name, by in res["monte_carlo"].items()}, fig_dir / "orbit_amplitudes.png",
        skip_orbits=skip, title="nonlinear Monte Carlo: IGRF-14 (solid) against the dipole (dashed)")
    rep.section("Nonlinear Monte Carlo in IGRF-14 and in the dipole")
    rep.table(mc_rows, key="monte_carlo", digits=4, caption=(
        f"Box runs: ({mc_in['vertices']} vertices + {mc_in['samples']} samples) x "
        f"{mc_in['epochs']} epochs (starts {', '.join(f'{e / 3600:g} h' for e in mc_in['epochs_s'])}"
        f" after the epoch); the nominal inertia (outside the box) runs once per epoch, apart. "
        f"Tumbled: some |angle| > {mc_in['tumble_deg']:g} deg (or a non-finite state); diverged: "
        f"non-finite. Worst and p95: of the max |angle| per run after the first {skip} orbits, "
        "over the box runs (tumbled runs included). LP floor: the performance bound (dipole "
        "field, linear model, max over the axes at its worst vertex)."))
    rep.figure(f_orb, f"p95 over the box runs of the max |angle| in every orbit, per axis; the "
                      f"first {skip} orbits (shaded) hold the transient from x0.")

    # ---- certificates
    cert_rows = []
    for name, c in res["certificates"].items():
        j = res["jsr"][name]
        if c is None:                        # made along IGRF-14 only: its JSR alone
            cert_rows.append({"design": name, "dipole verdict": NA,
                              "rho, dipole (vertices)": NA, "family verdict": NA,
                              f"worst rho, {n_mem} family fields": NA,
                              "worst member (xi, eta [deg], uT)": NA,
                              "JSR upper": j["upper"], "JSR lower": j["lower"],
                              "JSR verdict": j["verdict"],
                              "growth per orbit, actual IGRF-14 sequence": j["sequence_growth"],
                              "JSR runtime [s]": j.get("runtime_s")})
            continue
        worst = res["family_members"][c["worst_member"]]
        cert_rows.append({
            "design": name, "dipole verdict": c["dipole"]["verdict"],
            "rho, dipole (vertices)": c["dipole"]["worst_vertex_rho"],
            "family verdict": c["verdict"], f"worst rho, {n_mem} family fields": c["worst_rho"],
            "worst member (xi, eta [deg], uT)": f"{worst.xi_deg:.2f}, {worst.eta_deg:.2f}, "
                                                f"{worst.strength_T * 1e6:.3f}",
            "JSR upper": j["upper"], "JSR lower": j["lower"], "JSR verdict": j["verdict"],
            "growth per orbit, actual IGRF-14 sequence": j["sequence_growth"],
            "JSR runtime [s]": j.get("runtime_s")})
    jsr_in = inp["jsr"]
    rep.section("Certificates: which field each one covers")
    rep.table(cert_rows, key="certificates", digits=4, caption=(
        "Continuous loop. Dipole: the Floquet certificate at the nominal inertia, the box centre "
        f"and the {mc_in['vertices']} vertices in the package's dipole. Family: the same in each of "
        f"the {n_mem} periodic dipoles FieldFamily.fields('extremes') fitted to the IGRF-14 orbits "
        "(centre and ends of the xi, eta and strength ranges); the verdict is the worst. JSR: "
        f"upper and lower bounds (worst over the {jsr_in['inertias']}) on the joint spectral "
        f"radius of the one-orbit maps of the {jsr_in['days']:g} day(s) of IGRF-14 orbits from "
        f"the epoch; growth: ||Phi(N T, 0)||^(1/N) of the actual orbit sequence (evidence)."))
    fam_r = fam.ranges
    rep.bullets([
        f"**Dipole certificate** — the package's periodic dipole (xi = {mission.orbit.xi_deg:g} "
        "deg) only: it says nothing about the real field.",
        f"**Family certificates** — each of the {n_mem} periodic dipole fields (xi "
        f"{fam_r['xi_deg'][0]:.2f} … {fam_r['xi_deg'][1]:.2f} deg, eta {fam_r['eta_deg'][0]:.2f} … "
        f"{fam_r['eta_deg'][1]:.2f} deg, strength {fam_r['strength_T'][0] * 1e6:.3f} … "
        f"{fam_r['strength_T'][1] * 1e6:.3f} uT, fitted to the {n_orb} IGRF-14 orbits of the "
        "day) as if it lasted forever: the loop frozen in one orbit's fit, not the real field "
        "(whose orbits differ from their fits by the fit residual).",
        f"**JSR certificate** — the real IGRF-14 field: an upper bound below 1 proves decay for "
        f"any sequence of the {jsr_in['days']:g} day(s) of orbit maps at each evaluated inertia; "
        "a lower bound at or above 1 proves that some sequence of them does not decay (not "
        "necessarily the real one).",
        "**Monte Carlo** — IGRF-14 and the dipole, nonlinear plant: samples, not certificates."]
        + [f"**{name}** — a gain table over time along IGRF-14 (not periodic: no Floquet "
           "certificate of its own). Its dipole and family columns certify the same recipe along "
           "each periodic field (the controller computes its gain along the field it predicts), "
           "and its dipole Monte Carlo flies that twin; its JSR and IGRF-14 Monte Carlo are of "
           "the table itself." for name, opts in inp["designs"].items() if "twin" in opts]
        + [f"**{name}** — a gain table over time tuned along IGRF-14 from the mission's epoch "
           f"({opts['call']}): it has no periodic twin, so no dipole or family certificate and "
           "no dipole Monte Carlo (n/a); its JSR and IGRF-14 Monte Carlo are of the table itself."
           for name, opts in inp["designs"].items() if "only_along" in opts])

    # ---- the bound
    bound_rows = []
    for name, by in res["monte_carlo"].items():
        wi = float(np.max(by["igrf"]["worst_deg"]))
        wd = NA if by["dipole"] is None else float(np.max(by["dipole"]["worst_deg"]))
        bound_rows.append({"design": name, "LP floor [deg]": b_deg, "worst, dipole [deg]": wd,
                           "above the floor, dipole [deg]": NA if wd == NA else wd - b_deg,
                           "worst, IGRF-14 [deg]": wi,
                           "above the floor, IGRF-14 [deg]": wi - b_deg})
    rep.section("How far from the best any controller could do")
    rep.paragraph(
        f"`rm.performance_bound(mission).max_angle_deg` = **{b_deg:.4g} deg** (dipole field, linear "
        f"model, {bound.inputs.get('steps', '?')} steps per orbit, worst at vertex "
        f"{bound.worst_index}): no controller within the magnetorquer limits holds a periodic "
        "steady state with a smaller largest angle at every vertex. A design whose worst case is "
        "W is at most W − floor worse than the best possible controller. The IGRF-14 column "
        "compares with the dipole's floor (the floor is not computed in IGRF-14).")
    rep.table(bound_rows, key="bound", digits=4, caption=(
        f"Worst: max |angle| after the first {skip} orbits over the box runs and the axes "
        "(nonlinear Monte Carlo)."))
    rep.proven_vs_sampled(
        ["the Floquet multipliers of every evaluated periodic loop (package dipole and each "
         "family member, at the nominal inertia, the box centre and every vertex), to their "
         "two-resolution error estimates",
         "per evaluated inertia: the joint-spectral-radius bounds of the IGRF-14 one-orbit maps "
         "(the integration error carried in the bounds)",
         "the LP floor at every vertex (an optimum of a linear programme, re-simulated in numpy)"],
        ["stability over the inertia box: the vertices only (rho and the JSR are not convex in J)",
         f"the field family: {n_mem} members, not the whole parameter box nor the real field",
         "amplitudes and tumbles: the Monte Carlo runs (inertias and start epochs)"])
    rep.add_results(
        family=fam.to_dict(),
        family_members=[f.to_dict() for f in res["family_members"]],
        certificates_full=res["certificates"], jsr_full=res["jsr"],
        monte_carlo_full=res["monte_carlo"], performance_bound=bound.to_dict(),
        designs={n: d.to_dict() for n, d in res["designs"].items()},
        design_status=res["design_status"], timings_s=res["timings"])
    rep.provenance(mission=mission, inputs=inp, seeds={"inertia_samples": mc_in["seed"]},
                   extra={"timings_s": res["timings"]})
    return rep
