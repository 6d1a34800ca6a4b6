"""Robustness over the inertia box: Floquet certificates and nonlinear Monte Carlo.

Results: docs/results/robustness.md; certificates: docs/certificates.md. For the final design of
the thesis (Introzzi 2010, see docs/references.md: averaged LQR, q1 = 13, both Gamma_bar
variants) and the mission's shipped design files (GOCE: the tuned LMI design ``goce-tuned``):

* the Floquet certificate of the continuous true loop (nominal, 32 vertices, samples, search);
* the certificate of the sampled-data loop at the mission's sample time (vertices);
* a nonlinear Monte Carlo (quaternion plant, sampled saturating controller, residual dipole) over
  the vertices and the random samples, and the same with the linear periodic loop;

with the thesis's fig. 5.11 (nominal against the worst sample) and histograms of the steady roll.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from ..certify.robust import certify
from ..design.files import designs_for
from ..design.lqr import design_lqr
from ..mission import load_mission
from ..simulation.montecarlo import monte_carlo


def designs_to_study(mission) -> dict:
    """The designs of the study: the thesis's q1 = 13 LQR (both variants) and the mission's shipped designs."""
    out = {f"LQR q1=13 ({v})": design_lqr(mission, q=(13, 1, 1), gamma_bar=v) for v in ("thesis", "corrected")}
    for name, d in designs_for(mission.name).items():
        out[f"shipped design {name}"] = d
    return out


def run(out_dir="reports/robustness", *, quick: bool = False, samples: int = 500, orbits: float = 10.0,
        seed: int = 0, progress: bool = True) -> Path:
    """Run the robustness study and write its report folder; return the folder."""
    from ..report import plotting
    from ..report.render import Report

    mission = load_mission("goce")
    if quick:
        samples, orbits = min(samples, 8), min(orbits, 2.0)
    out_dir = Path(out_dir)
    fig = out_dir / "figures"
    fig.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    designs = designs_to_study(mission)
    rep = Report("GOCE: robustness of the designs over the inertia box")
    rep.provenance(mission=mission, inputs={"samples": samples, "orbits": orbits, "quick": quick,
                                            "residual_dipole_Am2": mission.spacecraft.residual_dipole_Am2.tolist(),
                                            "sample_time_s": mission.controller.sample_time_s},
                   seeds={"inertia_samples": seed})
    rep.section("What this is", (
        "Each design is certified on the true periodic loop (Floquet multipliers at the design "
        "inertia, the box centre, all 32 vertices, random samples"
        + (" (quick settings: no worst-case search)" if quick else " and a worst-case search")
        + "), on "
        f"the sampled-data loop at Ts = {mission.controller.sample_time_s:g} s (vertices), and "
        f"simulated over the box: {samples} random inertias plus the 32 vertices, {orbits:g} orbits, "
        "residual dipole 2 A m^2, nonlinear model (quaternion attitude, field rotated by the actual "
        "attitude, saturation at 400 A m^2, dipole held for each sample) and linear periodic model. "
        "The nominal (design) inertia lies outside the box, as in the thesis."))
    rows, cert_rows, pending = [], [], []
    for name, d in designs.items():
        c = certify(mission, d, samples=samples, seed=seed, search=not quick, progress=progress)
        cs = certify(mission, d, samples=0, search=False, vertices=not quick,
                     sample_time_s=mission.controller.sample_time_s)
        cert_rows.append({"design": name, "nominal rho": c.nominal_rho, "worst rho (continuous)": c.worst_rho,
                          "found by": c.worst_source, "verdict": c.verdict,
                          f"worst rho, sampled Ts = {mission.controller.sample_time_s:g} s"
                          + (" (nominal, centre)" if quick else " (vertices)"): cs.worst_rho,
                          "sampled verdict": cs.verdict})
        slug = name.replace(" ", "_").replace("(", "").replace(")", "").replace("=", "")
        worst_group = c.worst_source.split("[")[0]
        worst_k = int(c.worst_source.split("[")[1].rstrip("]"))
        rep_figs = [
            (plotting.plot_multipliers({"nominal": c.groups["nominal"]["multipliers"],
                                        "vertices": c.groups["vertices"]["multipliers"],
                                        "samples": c.groups.get("samples", {}).get("multipliers", []),
                                        "worst": c.groups[worst_group]["multipliers"][worst_k]},
                                       fig / f"multipliers_{slug}.png", title=f"Floquet multipliers: {name}"),
             f"Floquet multipliers of the true loop: {name}"),
            (plotting.plot_rho({g: c.groups[g]["rho"] for g in ("vertices", "samples", "search")
                                if g in c.groups}, fig / f"rho_{slug}.png", margin=0.9,
                               title=f"spectral radius over the box: {name}"),
             f"Spectral radius per inertia, sorted: {name}"),
        ]
        mcs = {}
        for model in ("nonlinear", "linear"):
            mcs[model] = monte_carlo(mission, d, samples=samples, orbits=orbits, seed=seed, model=model,
                                     progress=progress)
        mc = mcs["nonlinear"]
        for model, m in mcs.items():
            sm = m.summary
            rows.append({"design": name, "model": model,
                         "nominal roll [deg]": float(m.nominal.steady_amplitude_deg[0]) if m.nominal else None,
                         "nominal yaw [deg]": float(m.nominal.steady_amplitude_deg[2]) if m.nominal else None,
                         "worst roll [deg]": sm["steady_amplitude_deg"]["worst"][0],
                         "p95 roll [deg]": sm["steady_amplitude_deg"]["p95"][0],
                         "worst yaw [deg]": sm["steady_amplitude_deg"]["worst"][2],
                         "worst case": m.worst_label, "diverged": sm["n_diverged"],
                         "tumbled (> 30 deg)": sm.get("n_tumbled"),
                         "worst peak dipole [A m^2]": max(sm["peak_dipole_Am2"]["worst"]),
                         "runtime [s]": m.runtime_s})
        rep_figs.append((plotting.plot_attitude({"nominal inertia": mc.nominal, f"worst ({mc.worst_label})": mc.worst},
                                                fig / f"fig5.11_{slug}.png", title=f"nonlinear: nominal vs worst, {name}"),
                         f"Thesis fig. 5.11 (nonlinear model): nominal against the worst inertia of the box, {name}"))
        roll = {model: np.asarray(m.metrics["steady_amplitude_deg"])[m.box_mask, 0] for model, m in mcs.items()}
        rep_figs.append((plotting.plot_histogram({k: v[np.isfinite(v)] for k, v in roll.items()},
                                                 fig / f"hist_roll_{slug}.png", xlabel="steady roll amplitude [deg]",
                                                 title=f"steady roll over the box: {name}"),
                         f"Steady roll over the vertices and samples: {name}"))
        pending.append((name, rep_figs))
    rep.section("Floquet certificates")
    rep.table(cert_rows, key="certificates", digits=4,
              caption="rho: spectral radius of the monodromy (continuous loop) or of the lifted one-orbit map "
              "(sampled-data loop, zero-order hold of the dipole).")
    rep.section("Monte Carlo over the box (vertices and samples)")
    rep.table(rows, key="monte_carlo", digits=3,
              caption="Steady amplitude = max |angle| over the last 2 orbits. The worst case and the "
              "percentiles are over the box runs (the nominal inertia is outside the box).")
    for name, figs in pending:
        rep.section(name, level=3)
        for path, caption in figs:
            rep.figure(path, caption)
    rep.proven_vs_sampled(
        ["the Floquet multipliers of every evaluated loop, to their two-resolution error estimates"],
        ["stability over the box: vertices, random samples and a pattern search (rho is not convex in J)",
         "amplitudes over the box: the Monte Carlo runs"])
    rep.add_results(elapsed_s=time.perf_counter() - t0)
    rep.write(out_dir)
    return out_dir
