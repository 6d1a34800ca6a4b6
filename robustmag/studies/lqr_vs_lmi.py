"""Constant, averaged and periodic designs against the best any controller can do
(results: docs/results/lqr_vs_lmi.md).

Side by side, for GOCE with the residual dipole and the products-of-inertia (holding) torque:
the averaged LQR of the thesis (Introzzi 2010, see docs/references.md; both Gamma_bar variants,
docs/averaging.md), the Wood-Chen baseline, a constant-gain LMI (the periodic-loop H-infinity
LMI, untuned) and the shipped constant gain tuned on the true loop, the periodic LQR of the true
periodic model (dipole and projected-torque input), the robust periodic LMI (pure: the LMI's gain,
no tuning step; the shipped design file), the periodic LQR whose gains were tuned for the
worst case over the box (``rm.tune_minimax``; the shipped ``goce-minimax``), and the LP lower bound of ``performance_bound``: no
controller within the magnetorquer limits keeps the largest angle below it at every vertex.

Every design is scored on the **worst case over the inertia box**: Floquet certificate of the
true continuous loop (nominal, centre, 32 vertices, samples, search) and of the sampled-data
loop at the mission's sample time (nominal, vertices, samples), periodic steady-state amplitudes
(:func:`robustmag.simulation.linear.steady_state`) at the nominal inertia and worst over the 32
vertices and the samples, the peak dipole of that steady state and of the transient from the
mission's x0 (linear loop), and how far its worst amplitude lies above the LP bound.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from ..certify.robust import certify
from ..design.bound import performance_bound
from ..design.files import designs_for
from ..design.lqr import design_lqr, design_wood_chen
from ..design.periodic_lqr import design_periodic_lqr
from ..errors import SolverFailure, VerificationError
from ..mission import load_mission
from ..simulation.linear import simulate_linear, steady_state

QUICK = {"samples": 8, "orbits": 4.0, "periodic_lqr_phases": 24, "bound_steps": 32}


def _designs(mission, quick):
    """``{row name: (make, how)}`` in table order."""
    from ..design.lmi import design_lmi     # cvxpy: imported when the study runs

    out = {}
    lqr = [("corrected", 13.0)] if quick else [("thesis", 13.0), ("corrected", 1.0),
                                                ("corrected", 13.0)]
    for v, q1 in lqr:
        out[f"averaged LQR q1={q1:g} ({v} Γ̄)"] = (
            lambda v=v, q1=q1: design_lqr(mission, q=(q1, 1, 1), gamma_bar=v),
            f"rm.design_lqr(m, q=({q1:g}, 1, 1), gamma_bar={v!r})")
    out["Wood-Chen (q1=13)"] = (lambda: design_wood_chen(mission, q=(13, 1, 1)),
                                "rm.design_wood_chen(m, q=(13, 1, 1))")
    if not quick:                       # its synthesis is the slowest step of a quick run
        out["constant-gain LMI (periodic-loop H∞, untuned)"] = (lambda: design_lmi(mission),
                                                               "rm.design_lmi(m)")
    shipped = designs_for(mission.name)
    for name, d in sorted(shipped.items()):
        if d.kind.endswith("+tuned") and not d.periodic:
            out[f"constant gain, LMI + tuning ({name})"] = (lambda d=d: d, f"rm.load_design({name!r})")
    ph = QUICK["periodic_lqr_phases"] if quick else 96
    if not quick:                       # the slowest Riccati solve of a quick run (~20 s)
        out[f"periodic LQR (dipole input, {ph} phases)"] = (
            lambda: design_periodic_lqr(mission, phases=ph), f"rm.design_periodic_lqr(m, phases={ph})")
    out[f"periodic LQR (torque input, {ph} phases)"] = (
        lambda: design_periodic_lqr(mission, phases=ph, gain_input="torque"),
        f"rm.design_periodic_lqr(m, phases={ph}, gain_input='torque')")
    if not quick:
        out[f"periodic LQR (dipole input, {ph} phases, roll + yaw integrals)"] = (
            lambda: design_periodic_lqr(mission, phases=ph, integral=("roll", "yaw")),
            f"rm.design_periodic_lqr(m, phases={ph}, integral=('roll', 'yaw'))")
    for name, d in sorted(shipped.items()):
        if d.kind == "lmi" and d.periodic:
            out[f"robust periodic LMI, pure ({name})"] = (lambda d=d: d, f"rm.load_design({name!r})")
    for name, d in sorted(shipped.items()):
        if d.kind == "periodic-lqr+tuned" and d.periodic:
            out[f"periodic LQR, minimax-tuned ({name})"] = (lambda d=d: d,
                                                            f"rm.load_design({name!r})")
    return out


def _score(mission, d, *, samples, seed, orbits, progress, sampled):
    box = mission.spacecraft.inertia_box
    dist = mission.spacecraft.residual_dipole_Am2
    c = certify(mission, d, samples=samples, seed=seed, progress=progress)
    row = {"nominal rho": c.nominal_rho, "worst rho (box)": c.worst_rho, "certificate": c.verdict}
    if sampled:
        ts = mission.controller.sample_time_s
        cs = certify(mission, d, samples=samples, seed=seed, search=False, sample_time_s=ts,
                     progress=progress)
        row.update({"sampled worst rho": cs.worst_rho, "sampled certificate": cs.verdict})
    ss = steady_state(mission, d, residual_dipole_Am2=dist)
    J_box = np.concatenate([box.vertices(), box.sample(samples, seed=seed)])
    ssb = steady_state(mission, d, residual_dipole_Am2=dist, inertia=J_box, steps_per_orbit=500)
    amp = np.where(np.asarray(ssb.stable)[:, None], ssb.amplitude_deg, np.inf)
    worst = np.max(amp, axis=0)
    sim = simulate_linear(mission, d, orbits=orbits, residual_dipole_Am2=dist)
    row.update({
        "nominal [deg]": np.asarray(ss.amplitude_deg).tolist() if bool(ss.stable) else [np.inf] * 3,
        "worst over the box [deg]": worst.tolist(),
        "worst angle [deg]": float(np.max(worst)),
        "steady peak dipole, box [A m^2]": float(np.max(np.where(
            np.asarray(ssb.stable)[:, None], ssb.peak_dipole_Am2, np.inf))),
        "transient peak dipole [A m^2]": float(np.max(sim.peak_dipole_Am2)),
        "settling [orbits]": float(sim.settling_orbits),
    })
    if not c.nominal_rho < 1:            # the transient grows: no settling, no peak to speak of
        row["settling [orbits]"] = row["transient peak dipole [A m^2]"] = np.inf
    return row


def compute(mission="goce", *, samples: int = 500, orbits: float = 10.0, seed: int = 0,
            quick: bool = False, progress: bool = False) -> dict:
    """Design, certify and score every design; return the table rows, the designs and the bound.

    ``quick``: reduced settings (a smoke test of the path, not a result): QUICK samples and
    orbits, the periodic LQR at fewer phases, the bound on a coarser grid, no sampled-data
    certificates, fewer LQR variants, no constant-gain LMI and no dipole-input periodic LQR.
    """
    mission = load_mission(mission)
    if quick:
        samples, orbits = min(samples, QUICK["samples"]), min(orbits, QUICK["orbits"])
    t0 = time.perf_counter()
    bound = performance_bound(mission, **({"steps": QUICK["bound_steps"]} if quick else {}))
    t_bound = time.perf_counter() - t0
    floor = float(bound.max_angle_deg)
    rows, designs, how = [], {}, {}
    for name, (make, call) in _designs(mission, quick).items():
        how[name] = call
        t0 = time.perf_counter()
        try:
            d = make()
        except (SolverFailure, VerificationError) as exc:
            rows.append({"design": name, "status": f"{type(exc).__name__}: {str(exc)[:120]}"})
            continue
        t_syn = d.info.get("synthesis_time_s", time.perf_counter() - t0)
        designs[name] = d
        row = {"design": name, "status": "ok", "phases": d.phases, "gain input": d.gain_input}
        row.update(_score(mission, d, samples=samples, seed=seed, orbits=orbits,
                          progress=progress, sampled=not quick))
        row["above the LP bound [deg]"] = row["worst angle [deg]"] - floor
        row["synthesis [s]"] = float(t_syn)
        rows.append(row)
    rows.append({"design": "LP lower bound (any controller, dipole <= the magnetorquer limits)",
                 "status": "bound", "worst angle [deg]": floor,
                 "binding": f"{bound.per_vertex[bound.worst_index].binding_axis} at "
                            f"{bound.per_vertex[bound.worst_index].label}",
                 "synthesis [s]": t_bound})
    return {"rows": rows, "designs": designs, "how": how, "bound_deg": floor,
            "bound": bound.to_dict(),
            "inputs": {"mission": mission.name, "mission_digest": mission.digest(),
                       "samples": samples, "orbits": orbits, "seed": seed, "quick": quick,
                       "residual_dipole_Am2": mission.spacecraft.residual_dipole_Am2.tolist(),
                       "sample_time_s": mission.controller.sample_time_s}}


def run(out_dir="reports/lqr_vs_lmi", *, quick: bool = False, samples: int = 500,
        orbits: float = 10.0, seed: int = 0, progress: bool = True) -> Path:
    """Run the comparison and write its report folder (atomically); return the folder."""
    from ..model.loop import PeriodicLoop
    from ..report import plotting
    from ..report.render import Report, write_report_folder

    mission = load_mission("goce")
    t0 = time.perf_counter()
    res = compute(mission, samples=samples, orbits=orbits, seed=seed, quick=quick, progress=progress)
    inp, floor = res["inputs"], res["bound_deg"]
    table = []
    for r in res["rows"]:
        t = {k: v for k, v in r.items() if k not in ("nominal [deg]", "worst over the box [deg]")}
        for key, label in (("nominal [deg]", "nominal"), ("worst over the box [deg]", "worst")):
            if key in r:
                for ax, v in zip(("roll", "pitch", "yaw"), r[key]):
                    t[f"{label} {ax} [deg]"] = v
        table.append(t)

    def build(tmp):
        fig = Path(tmp) / "figures"
        fig.mkdir(parents=True, exist_ok=True)
        rep = Report("GOCE: constant, averaged and periodic designs against the best any "
                     "controller can do")
        rep.provenance(mission=mission, inputs=inp, seeds={"inertia_samples": seed})
        rep.section("What this is", (
            "Every design is scored on the worst case over the inertia box. Certificates: Floquet "
            "multipliers of the true continuous loop at the design inertia, the box centre, the 32 "
            f"vertices, {inp['samples']} samples and a worst-case search"
            + ("" if quick else f"; and of the sampled-data loop (dipole held for Ts = "
               f"{inp['sample_time_s']:g} s, lifted over one orbit) at the nominal inertia, the "
               "vertices and the samples") + ". Amplitudes: the periodic steady state of the "
            "linear loop under the 2 A m^2 residual dipole and the holding torque of the products "
            f"of inertia, at the nominal inertia and worst over the 32 vertices and "
            f"{inp['samples']} samples (an unstable inertia counts as infinite). Transient: the "
            f"linear loop from the mission's x0 over {inp['orbits']:g} orbits. The LP bound: no "
            f"controller within the magnetorquer limits keeps the largest angle below "
            f"{floor:.3f} deg at every vertex (docs/bound.md); 'above the LP bound' is how much "
            "worse than any controller could be each design's worst angle is. All in the "
            "package's periodic dipole field; for the real field see the real-field study."))
        first = ["design", "status", "phases", "gain input", "nominal rho", "worst rho (box)",
                 "certificate", "sampled worst rho", "sampled certificate"]
        first += [f"{w} {a} [deg]" for w in ("nominal", "worst") for a in ("roll", "pitch", "yaw")]
        first += ["worst angle [deg]", "above the LP bound [deg]"]
        present = [c for c in first if any(c in t for t in table)]
        rest = [c for t in table for c in t if c not in present]
        rep.table(table, key="comparison", digits=3,
                  columns=present + list(dict.fromkeys(rest)))
        rep.section("How each design is made",
                    "\n".join(f"- {n}: `{c}`" for n, c in res["how"].items()))
        ok = [r for r in res["rows"] if r.get("status") == "ok"]
        if ok:
            rep.figure(plotting.plot_worst_vs_bound(ok, floor, fig / "worst_vs_bound.png",
                                                    title="worst steady amplitude over the box"),
                       "Worst steady amplitude over the box (roll, pitch, yaw) of each design "
                       "against the LP bound (dashed): no controller does better at every vertex")
        periodic = {n: d.gains for n, d in res["designs"].items() if d.periodic}
        if periodic:
            rep.figure(plotting.plot_gains_over_orbit(periodic, fig / "gains.png"),
                       "The periodic gains over the orbit: the norm of each row of K_k (the "
                       "roll, pitch and yaw channel of the command) against the orbit phase")
        mu = {}
        for n, d in res["designs"].items():
            info = PeriodicLoop(mission, d).multipliers()
            if np.isfinite(info.spectral_radius) and info.spectral_radius < 1:
                mu[n] = info.multipliers
        if mu:
            rep.figure(plotting.plot_multipliers(mu, fig / "multipliers.png",
                                                 title="nominal Floquet multipliers"),
                       "Floquet multipliers of the true continuous loop at the nominal inertia, "
                       "designs stable there")
        rep.proven_vs_sampled(
            ["each LMI solution: its LMIs re-verified in numpy at its design points (for the "
             "LMI's own gain, not for a tuned one)",
             "the Floquet multipliers of every evaluated true loop (continuous and sampled-data), "
             "to their error estimates",
             "the LP bound: a floor under the steady largest angle of every controller at the "
             "inertia where it binds"],
            ["stability of the true periodic loop over the box (vertices, samples, search)",
             "the worst steady amplitudes over the box (vertices and random samples)"])
        rep.add_results(elapsed_s=time.perf_counter() - t0, bound=res["bound"],
                        designs={k: d.to_dict() for k, d in res["designs"].items()})
        return rep

    write_report_folder(Path(out_dir), build)
    return Path(out_dir)
