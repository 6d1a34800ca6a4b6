"""Thesis reproduction: the thesis's GOCE experiments for both Gamma_bar variants.

The thesis is Introzzi 2010 (see docs/references.md), chapter 5; the results are discussed in
docs/results/thesis_reproduction.md. For each variant (``"thesis"``: the thesis's wrong closed
form (4.8); ``"corrected"``: the corrected closed form of docs/averaging.md) the study redoes

* fig. 5.3/5.4 -- K designed with q = (1, 1, 1), applied with q1 = 4, 7, 10 x q3 and the reverse
  (no disturbance);
* fig. 5.5 -- q1 iterated (no disturbance): the q = 1 design against the q1 = 7 design;
* fig. 5.6/5.7 -- as 5.3/5.4 with the 2 A m^2 residual dipole and q1 = 7, 13, 20;
* fig. 5.8 -- the final q1 = 13 design with the residual dipole;
* fig. 5.9/5.10 -- control torques and dipoles, q1 = 1 against q1 = 13;
* fig. 5.11 -- 500 random inertias from the uncertainty box (linear periodic loop): nominal
  against the worst sample;
* the thesis's iterative choice of q1, with and without the disturbance;

and writes a report folder (``report.md``, ``report.html``, ``results.json``, PNG figures).
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from ..certify.robust import certify
from ..design.lqr import design_lqr
from ..workflows.q1 import iterate_q1
from ..mission import load_mission
from ..simulation.linear import simulate_linear
from ..simulation.result import beyond_small_angles

VARIANTS = ("thesis", "corrected")
Q1_TABLE = (1.0, 7.0, 13.0)


def _row(variant, q1, sim_free, sim_dist):
    a0, a1 = sim_free.steady_amplitude_deg, sim_dist.steady_amplitude_deg
    return {
        "Gamma_bar": variant, "q1": q1,
        "roll peak [deg] (no dist.)": float(np.max(np.abs(sim_free.angles_deg[:, 0]))),
        "settling [orbits] (no dist.)": float(sim_free.settling_orbits),
        "steady roll [deg]": float(a1[0]), "steady pitch [deg]": float(a1[1]),
        "steady yaw [deg]": float(a1[2]),
        "settling [orbits]": float(sim_dist.settling_orbits),
        "peak dipole [A m^2]": float(np.max(sim_dist.peak_dipole_Am2)),
        "steady roll [deg] (no dist.)": float(a0[0]),
    }


def compute(mission="goce", *, orbits: float = 10.0, samples: int = 500, seed: int = 0,
            quick: bool = False, progress: bool = False) -> dict:
    """Run the experiments; return tables, simulation results (for figures) and inputs."""
    mission = load_mission(mission)
    if quick:
        orbits, samples = min(orbits, 6.0), min(samples, 40)
    dist = mission.spacecraft.residual_dipole_Am2
    t0 = time.perf_counter()
    out = {"table": [], "runs": {}, "iteration": {}, "robustness": {}, "certificates": {}}
    for variant in VARIANTS:
        designs = {q1: design_lqr(mission, q=(q1, 1, 1), gamma_bar=variant) for q1 in Q1_TABLE}
        for q1, d in designs.items():
            free = simulate_linear(mission, d, orbits=orbits, residual_dipole_Am2=0)
            dis = simulate_linear(mission, d, orbits=orbits, residual_dipole_Am2=dist)
            out["table"].append(_row(variant, q1, free, dis))
            out["runs"][(variant, q1, "free")] = free
            out["runs"][(variant, q1, "dist")] = dis
        base = designs[1.0]
        for label, ratios, disturbed in (("5.3", (4, 7, 10), False), ("5.6", (7, 13, 20), True)):
            runs_hi, runs_lo = {"q = (1, 1, 1)": out["runs"][(variant, 1.0, "dist" if disturbed else "free")]}, {}
            runs_lo.update(runs_hi)
            for r in ratios:
                rd = dist if disturbed else 0
                runs_hi[f"q1 = {r} q3"] = simulate_linear(mission, base.with_q((r, 1, 1)), orbits=orbits,
                                                          residual_dipole_Am2=rd)
                runs_lo[f"q3 = {r} q1"] = simulate_linear(mission, base.with_q((1, 1, r)), orbits=orbits,
                                                          residual_dipole_Am2=rd)
            out["runs"][(variant, label, "q1>q3")] = runs_hi
            out["runs"][(variant, label, "q3>q1")] = runs_lo
        # the thesis's iterative choice of q1 (ch. 5.2.1 and 5.2.2)
        cands = (1, 4, 7, 10, 13, 16, 20) if quick else tuple(range(1, 21))
        for case, rd, objective in (("no disturbance", np.zeros(3), "settling"),
                                    ("residual dipole", dist, "roll_yaw")):
            d_it, hist = iterate_q1(mission, candidates=cands, gamma_bar=variant, orbits=orbits,
                                    residual_dipole_Am2=rd, objective=objective)
            out["iteration"][(variant, case)] = {"q1": float(d_it.q[0]), "objective": objective,
                                                 "history": hist}
        # fig. 5.11: random inertias of the box, the q1 = 13 design, residual dipole
        J = mission.spacecraft.inertia_box.sample(samples, seed=seed)
        batch = simulate_linear(mission, designs[13.0], orbits=orbits, residual_dipole_Am2=dist, inertia=J)
        roll = batch.steady_amplitude_deg[:, 0]
        failed = beyond_small_angles(batch.diverged, batch.max_angle_deg)   # non-finite or > 90 deg
        k = int(np.nanargmax(np.where(failed, np.inf, roll)))
        out["robustness"][variant] = {
            "samples": samples, "seed": seed, "worst_index": k,
            "worst_inertia_kgm2": J[k].tolist(),
            "nominal_steady_deg": out["runs"][(variant, 13.0, "dist")].steady_amplitude_deg.tolist(),
            "worst_steady_deg": batch.steady_amplitude_deg[k].tolist(),
            "roll_p50_p95_max_deg": [float(np.percentile(roll, 50)), float(np.percentile(roll, 95)),
                                     float(np.max(roll))],
            "diverged": int(np.sum(failed)),
            "steady_roll_deg": roll.tolist(),
        }
        out["runs"][(variant, "5.11")] = {"nominal inertia": out["runs"][(variant, 13.0, "dist")],
                                          f"worst of {samples} samples": batch.item(k)}
        # the same samples without the products-of-inertia bias torque (the thesis's model (2.17)
        # has no such term; the holding torque of docs/model.md needs it)
        nob = simulate_linear(mission, designs[13.0], orbits=orbits, residual_dipole_Am2=dist,
                              inertia=J, holding_torque=False)
        r0 = nob.steady_amplitude_deg[:, 0]
        out["robustness"][variant]["no_bias_roll_p50_p95_max_deg"] = [
            float(np.percentile(r0, 50)), float(np.percentile(r0, 95)), float(np.max(r0))]
        out["robustness"][variant]["no_bias_worst_steady_deg"] = nob.steady_amplitude_deg[
            int(np.argmax(r0))].tolist()
        # Floquet certificates of the true periodic loop (docs/certificates.md)
        for q1, d in designs.items():
            c = certify(mission, d, samples=samples, seed=seed, progress=progress)
            out["certificates"][(variant, q1)] = c
    out["inputs"] = {"mission": mission.name, "mission_digest": mission.digest(), "orbits": orbits,
                     "samples": samples, "seed": seed, "residual_dipole_Am2": dist.tolist(),
                     "x0": mission.x0.tolist(), "quick": quick}
    out["elapsed_s"] = time.perf_counter() - t0
    return out


def _fmt_table(rows, variant):
    return [r for r in rows if r["Gamma_bar"] == variant]


def run(out_dir="reports/thesis", *, quick: bool = False, orbits: float = 10.0, samples: int = 500,
        seed: int = 0, progress: bool = True) -> Path:
    """Run the thesis reproduction and write its report folder; return the folder."""
    from ..report import plotting
    from ..report.render import Report

    out_dir = Path(out_dir)
    fig = out_dir / "figures"
    fig.mkdir(parents=True, exist_ok=True)
    mission = load_mission("goce")
    res = compute(mission, orbits=orbits, samples=samples, seed=seed, quick=quick, progress=progress)
    inp = res["inputs"]
    rep = Report("GOCE: the thesis's experiments reproduced, with the corrected averaging")
    rep.provenance(mission=mission, inputs=inp, seeds={"inertia_samples": seed, "certificate": seed})
    rep.section("What this is", (
        "The experiments of the thesis (L. Introzzi, MSc thesis, Politecnico di Milano 2010, ch. 5; "
        "see docs/references.md and docs/results/thesis_reproduction.md), run on the linear periodic "
        "loop `dx/dt = A x - B Gamma(q, t) K x + B (m0 x b(t) + T_bias)`, for both orbit averages of "
        "the weighted projection: `thesis` (the thesis's closed form (4.8), which is wrong) and "
        "`corrected` (see docs/averaging.md). Thesis LQR weights W, R of section 5.2.2, q2 = q3 = 1, "
        f"x0 = 1 deg / 0.001 deg/s per axis, {inp['orbits']:g} orbits, residual dipole "
        f"{inp['residual_dipole_Am2']} A m^2. Steady amplitude = max |angle| over the last 2 orbits; "
        "settling = last time the transient exceeds 5 % of the peak (see robustmag.simulation.metrics)."))
    rep.section("Main table: q1 = 1, 7, 13 (gain designed and applied with the same q1)")
    cols = ["Gamma_bar", "q1", "steady roll [deg]", "steady pitch [deg]", "steady yaw [deg]",
            "settling [orbits]", "roll peak [deg] (no dist.)", "settling [orbits] (no dist.)",
            "peak dipole [A m^2]"]
    rows = []
    for r in res["table"]:
        c = res["certificates"][(r["Gamma_bar"], r["q1"])]
        rows.append({**r, "nominal rho": c.nominal_rho, "worst rho (box)": c.worst_rho,
                     "certificate": c.verdict})
    rep.table(rows, columns=cols + ["nominal rho", "worst rho (box)", "certificate"], digits=3,
              key="table", caption="Disturbed columns use the residual dipole; rho = spectral radius "
              "of the monodromy of the true periodic loop (continuous), worst over the 32 vertices, "
              f"{inp['samples']} samples and a pattern search of the inertia box.")
    rep.section("Thesis's reported values and what holds", _verdicts(res))
    rep.section("The thesis's iterative choice of q1")
    rep.table([{"Gamma_bar": v, "case": case, "objective": d["objective"], "q1 found": d["q1"],
                "iterations": len(d["history"]),
                "path": " -> ".join(f"{h['designed_q1']:g}" for h in d["history"]) + f" -> {d['q1']:g}"}
               for (v, case), d in res["iteration"].items()], key="iteration",
              caption="Thesis: q1 = 7 without disturbance (ch. 5.2.1), q1 = 13 with the residual dipole "
              "(ch. 5.2.2). The smallest q1 within 5 % of the best objective is chosen.")
    for v in VARIANTS:
        rep.section(f"Figures, Gamma_bar = {v}", level=2)
        for label, key, title in (("5.3", "q1>q3", "K from q = 1, q1 > q3, no disturbance"),
                                  ("5.3", "q3>q1", "K from q = 1, q3 > q1, no disturbance (fig. 5.4)"),
                                  ("5.6", "q1>q3", "K from q = 1, q1 > q3, residual dipole"),
                                  ("5.6", "q3>q1", "K from q = 1, q3 > q1, residual dipole (fig. 5.7)")):
            name = f"fig{label}_{v}_{key.replace('>', 'gt')}.png"
            rep.figure(plotting.plot_attitude(res["runs"][(v, label, key)], fig / name,
                                              title=f"{title} [{v}]"), f"Thesis fig. {label}: {title}")
        r = res["runs"]
        rep.figure(plotting.plot_attitude({"q1 = 1": r[(v, 1.0, "free")], "q1 = 7": r[(v, 7.0, "free")]},
                                          fig / f"fig5.5_{v}.png", title=f"q1 = 1 vs q1 = 7 designs [{v}]"),
                   "Thesis fig. 5.5: the classical projection (q1 = 1) against q1 = 7, no disturbance")
        rep.figure(plotting.plot_attitude({"q1 = 1": r[(v, 1.0, "dist")], "q1 = 13": r[(v, 13.0, "dist")]},
                                          fig / f"fig5.8_{v}.png", title=f"q1 = 13, residual dipole [{v}]"),
                   "Thesis fig. 5.8: q1 = 13 with the residual dipole (against q1 = 1)")
        for q1 in (1.0, 13.0):
            rep.figure(plotting.plot_dipoles_torques(r[(v, q1, "dist")], fig / f"fig5.9_{v}_q{q1:g}.png",
                                                     title=f"q1 = {q1:g} [{v}]",
                                                     m_max_Am2=mission.magnetorquers.m_max_Am2),
                       f"Thesis fig. 5.9/5.10: dipoles and torques, q1 = {q1:g}")
        rob = res["robustness"][v]
        rep.figure(plotting.plot_attitude(r[(v, "5.11")], fig / f"fig5.11_{v}.png",
                                          title=f"nominal vs worst of {rob['samples']} inertias [{v}]"),
                   "Thesis fig. 5.11: nominal inertia against the worst random inertia (q1 = 13)")
        rep.figure(plotting.plot_histogram(np.array(rob["steady_roll_deg"]), fig / f"hist_roll_{v}.png",
                                           xlabel="steady roll amplitude [deg]",
                                           title=f"{rob['samples']} inertias, q1 = 13 [{v}]"),
                   "Steady roll amplitude over the random inertias")
        c13 = res["certificates"][(v, 13.0)]
        rep.figure(plotting.plot_multipliers({
            "nominal": c13.groups["nominal"]["multipliers"],
            "vertices": c13.groups["vertices"]["multipliers"],
            "samples": c13.groups["samples"]["multipliers"],
            "worst": c13.groups[c13.worst_source.split("[")[0]]["multipliers"][
                int(c13.worst_source.split("[")[1].rstrip("]"))]}, fig / f"multipliers_{v}.png",
            title=f"Floquet multipliers, q1 = 13 [{v}]"), "Floquet multipliers of the true loop")
    rep.section("Robustness over the inertia box (fig. 5.11)")
    rep.table([{"Gamma_bar": v, "nominal roll [deg]": d["nominal_steady_deg"][0],
                "worst roll [deg]": d["worst_steady_deg"][0], "worst yaw [deg]": d["worst_steady_deg"][2],
                "roll p50 / p95 [deg]": f"{d['roll_p50_p95_max_deg'][0]:.2f} / {d['roll_p50_p95_max_deg'][1]:.2f}",
                "worst roll without bias [deg]": d["no_bias_roll_p50_p95_max_deg"][2],
                "diverged": d["diverged"]} for v, d in res["robustness"].items()], key="robustness",
              caption=f"q1 = 13 design, {inp['samples']} uniform inertias of the box (seed {seed}), residual "
              "dipole. 'Without bias': the constant torque caused by the products of inertia removed, "
              "as in the thesis's model. 'diverged': runs with a non-finite state or an angle beyond "
              "90 deg (the linear model is not valid there).")
    rep.section("Certificates (q1 = 13)")
    for v in VARIANTS:
        rep.paragraph(f"**Gamma_bar = {v}**\n\n" + res["certificates"][(v, 13.0)].to_markdown())
    c = res["certificates"][("corrected", 13.0)]
    rep.proven_vs_sampled(c.proven, c.sampled)
    rep.add_results(robustness={v: {k: x for k, x in d.items() if k != "steady_roll_deg"}
                                for v, d in res["robustness"].items()},
                    certificates={f"{v}_q1_{q:g}": c.to_dict() | {"groups": None}
                                  for (v, q), c in res["certificates"].items()},
                    elapsed_s=res["elapsed_s"])
    rep.write(out_dir)
    return out_dir


def _verdicts(res) -> str:
    t = {(r["Gamma_bar"], r["q1"]): r for r in res["table"]}
    s1, s13 = t[("thesis", 1.0)], t[("thesis", 13.0)]
    c1, c13 = t[("corrected", 1.0)], t[("corrected", 13.0)]
    rob = res["robustness"]
    cert = res["certificates"]
    lines = [
        f"- Thesis fig. 5.6-5.8: steady roll about 10 deg at q1 = 1 and about 2 deg at q1 = 13; yaw about "
        f"1.5 deg and about 0.7 deg. **Thesis averaging:** roll {s1['steady roll [deg]']:.2f} -> "
        f"{s13['steady roll [deg]']:.2f} deg, yaw {s1['steady yaw [deg]']:.2f} -> {s13['steady yaw [deg]']:.2f} deg: "
        "the trend and the q1 = 13 values hold; the q1 = 1 roll is larger than the thesis's.",
        f"- **Corrected averaging:** roll {c1['steady roll [deg]']:.2f} -> {c13['steady roll [deg]']:.2f} deg, "
        f"yaw {c1['steady yaw [deg]']:.2f} -> {c13['steady yaw [deg]']:.2f} deg. The classical projection "
        "(q1 = 1) is much better than the thesis says once the averaged model is right, so most of the "
        "thesis's gain from q1 comes from its wrong Gamma_bar; q1 = 13 still improves roll.",
        f"- Settling (thesis: > 5 orbits at q1 = 1, about 2 at q1 = 13): here {s1['settling [orbits]']:.1f} -> "
        f"{s13['settling [orbits]']:.1f} orbits (thesis averaging) and {c1['settling [orbits]']:.1f} -> "
        f"{c13['settling [orbits]']:.1f} (corrected): the q1 = 1 loop settles faster than the thesis reports.",
        f"- Fig. 5.11 (thesis: worst roll < 3 deg over 500 inertias): with the constant torque of the "
        "products of inertia (the holding torque of docs/model.md) the worst roll is "
        f"{rob['corrected']['worst_steady_deg'][0]:.1f} deg "
        f"(corrected) / {rob['thesis']['worst_steady_deg'][0]:.1f} deg (thesis); without it "
        f"{rob['corrected']['no_bias_roll_p50_p95_max_deg'][2]:.1f} / {rob['thesis']['no_bias_roll_p50_p95_max_deg'][2]:.1f} deg. "
        "The thesis's claim does not hold for the box it states.",
        f"- Stability: every q1 = 1, 7, 13 design is stable at the nominal inertia (rho about 0.2-0.25), but "
        f"the worst rho over the box is {cert[('corrected', 13.0)].worst_rho:.3f} (corrected, q1 = 13) and the "
        f"corrected q1 = 1 design is **{cert[('corrected', 1.0)].verdict}** at a corner of the box "
        f"(rho = {cert[('corrected', 1.0)].worst_rho:.3f}) while its random samples reach only "
        f"{np.max(cert[('corrected', 1.0)].groups['samples']['rho']):.3f}: random Monte Carlo misses the corners.",
    ]
    return "\n".join(lines)
