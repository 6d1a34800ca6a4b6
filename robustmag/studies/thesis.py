"""Thesis reproduction: the seed's GOCE experiments (SPEC section 7) for both Gamma_bar variants.

For each variant (``"seed"``: the thesis's wrong closed form (4.8); ``"corrected"``: SPEC
section 4) the study redoes

* fig. 5.3/5.4 -- K designed with q = (1, 1, 1), applied with q1 = 4, 7, 10 x q3 and the reverse
  (no disturbance);
* fig. 5.5 -- q1 iterated (no disturbance): the q = 1 design against the q1 = 7 design;
* fig. 5.6/5.7 -- as 5.3/5.4 with the 2 A m^2 residual dipole and q1 = 7, 13, 20;
* fig. 5.8 -- the final q1 = 13 design with the residual dipole;
* fig. 5.9/5.10 -- control torques and dipoles, q1 = 1 against q1 = 13;
* fig. 5.11 -- 500 random inertias from the uncertainty box (linear periodic loop): nominal
  against the worst sample;
* the seed's iterative choice of q1, with and without the disturbance;

and writes a report folder (``report.md``, ``report.html``, ``results.json``, PNG figures).
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from ..design.lqr import design_lqr, iterate_q1
from ..mission import load_mission
from ..simulate.linear import simulate_linear

VARIANTS = ("seed", "corrected")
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
    out = {"table": [], "runs": {}, "iteration": {}, "robustness": {}}
    for variant in VARIANTS:
        designs = {q1: design_lqr(mission, q=(q1, 1, 1), gamma_bar=variant) for q1 in Q1_TABLE}
        for q1, d in designs.items():
            free = simulate_linear(mission, d, orbits=orbits)
            dis = simulate_linear(mission, d, orbits=orbits, residual_dipole_Am2=dist)
            out["table"].append(_row(variant, q1, free, dis))
            out["runs"][(variant, q1, "free")] = free
            out["runs"][(variant, q1, "dist")] = dis
        base = designs[1.0]
        for label, ratios, disturbed in (("5.3", (4, 7, 10), False), ("5.6", (7, 13, 20), True)):
            runs_hi, runs_lo = {"q = (1, 1, 1)": out["runs"][(variant, 1.0, "dist" if disturbed else "free")]}, {}
            runs_lo.update(runs_hi)
            for r in ratios:
                rd = dist if disturbed else None
                runs_hi[f"q1 = {r} q3"] = simulate_linear(mission, base.with_q((r, 1, 1)), orbits=orbits,
                                                          residual_dipole_Am2=rd)
                runs_lo[f"q3 = {r} q1"] = simulate_linear(mission, base.with_q((1, 1, r)), orbits=orbits,
                                                          residual_dipole_Am2=rd)
            out["runs"][(variant, label, "q1>q3")] = runs_hi
            out["runs"][(variant, label, "q3>q1")] = runs_lo
        # the seed's iterative choice of q1 (ch. 5.2.1 and 5.2.2)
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
        k = int(np.nanargmax(np.where(batch.diverged, np.inf, roll)))
        out["robustness"][variant] = {
            "samples": samples, "seed": seed, "worst_index": k,
            "worst_inertia_kgm2": J[k].tolist(),
            "nominal_steady_deg": out["runs"][(variant, 13.0, "dist")].steady_amplitude_deg.tolist(),
            "worst_steady_deg": batch.steady_amplitude_deg[k].tolist(),
            "roll_p50_p95_max_deg": [float(np.percentile(roll, 50)), float(np.percentile(roll, 95)),
                                     float(np.max(roll))],
            "diverged": int(np.sum(batch.diverged)),
            "steady_roll_deg": roll.tolist(),
        }
        out["runs"][(variant, "5.11")] = {"nominal inertia": out["runs"][(variant, 13.0, "dist")],
                                          f"worst of {samples} samples": batch.item(k)}
    out["inputs"] = {"mission": mission.name, "mission_digest": mission.digest(), "orbits": orbits,
                     "samples": samples, "seed": seed, "residual_dipole_Am2": dist.tolist(),
                     "x0": mission.x0.tolist(), "quick": quick}
    out["elapsed_s"] = time.perf_counter() - t0
    return out
