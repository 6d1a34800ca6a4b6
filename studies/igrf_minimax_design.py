"""Make the GOCE design for IGRF-14: the real-field study's LQR time table, minimax-tuned along it.

Starts from the real-field study's LQR along IGRF-14 (torque input, 48 slots per orbit, the
table over the study's span from the mission epoch), tunes a correction periodic in the orbit
with ``rm.tune_minimax_table`` for the worst linear response from x0 at the study's three start
epochs (16 orbits; |angle| after orbit 3 <= 0.8 deg, before <= 8 deg, dipole <= 380 A m^2,
RUNS; the second run also holds the one-orbit maps of a day in their common quadratic Lyapunov
metric: ``orbit_map_limit``) over the nominal inertia and the box vertices (active set started
from one vertex of each group of four that behave alike), then checks it on what it was not
tuned on: the nonlinear Monte Carlo in IGRF-14 (500 random inertias + 32 vertices + nominal,
3 epochs, 16 orbits, saturation) and the joint spectral radius over a day of IGRF-14 orbits at
the vertices; both are recorded in the file. Needs jax (``pip install "robustmag[minimax]"``).
Results: docs/designs.md ("Minimax tuning of a time table").

    python studies/igrf_minimax_design.py [-o robustmag/designs/goce-igrf-minimax.json]
        [--resume FILE | --recheck FILE]
"""

import argparse
import json
import os
import sys
import time

import numpy as np

import robustmag as rm
from robustmag.model.field import field_for
from robustmag.studies.real_field import amplitude_stats, field_lqr

EPOCHS, ORBITS, SAMPLES, SEED = 3, 16, 500, 0
TUNING = dict(epochs=EPOCHS, orbits=ORBITS, settle_orbits=3, angle_limit_deg=0.8,
              early_limit_deg=8.0, correction="periodic", steps_per_orbit=288,
              active=[1, 5, 9, 13, 17, 21, 25, 29])
# (dipole limit [A m^2], rounds, stages, orbit_map_limit). The first run alone: nonlinear Monte
# Carlo 0.98 / 0.97 / 1.02 deg, JSR 0.82. The second, with the goal on the one-orbit maps:
# 0.86 / 0.92 / 0.97 deg, JSR 0.75. Without that goal, more tuning overfitted the three x0
# responses: 40 more iterations gave 0.87 / 0.90 / 0.94 deg but a JSR of 1.49 (a one-orbit map
# of the day growing at every inertia); a run with dipole limit 450, (32, 60), (64, 60), 13
# inertias: 1.04 deg roll and a JSR of 1.29-1.40
RUNS = ((380.0, 1, ((16, 100),), None), (380.0, 2, ((16, 25),), 0.8))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-o", "--output", default="robustmag/designs/goce-igrf-minimax.json")
    ap.add_argument("--resume", help="a design file written by an earlier run: run only the "
                    "last entry of RUNS from it")
    ap.add_argument("--recheck", help="a design file written by an earlier run: redo only its "
                    "checks (Monte Carlo, joint spectral radius) and write it to --output")
    args = ap.parse_args(argv)
    m = rm.load_mission("goce")
    igrf = field_for(m, "igrf")
    T = m.orbit.period_s
    # the real-field study's span: three starts over a day, 16 orbits each, and its JSR day
    span = max((EPOCHS - 1) / EPOCHS + ORBITS * T / 86400.0, 1.0 + T / 86400.0) + 0.01
    t0 = time.perf_counter()
    if args.recheck:
        d = rm.load_design(args.recheck)
        start, t_lqr, runs = d.info["start"], d.info["start_seconds"], d.info["runs"]
    else:
        if args.resume:
            d = rm.load_design(args.resume)
            start, t_lqr, runs, todo = (d.info["start"], d.info["start_seconds"],
                                        list(d.info["runs"]), RUNS[-1:])
        else:
            d = field_lqr(m, igrf, span)
            start, t_lqr, runs, todo = d.label, time.perf_counter() - t0, [], RUNS
        for dip, rounds, stages, map_limit in todo:
            d = rm.tune_minimax_table(m, d, field=igrf, dipole_limit_Am2=dip, rounds=rounds,
                                      stages=stages, orbit_map_limit=map_limit, **TUNING)
            runs.append({"dipole_limit_Am2": dip, "orbit_map_limit": map_limit,
                         "internal_jsr": d.info["internal_jsr"], "rounds": d.info["rounds"],
                         "stages": [list(st) for st in stages], "before": d.info["before"],
                         "after": d.info["after"],
                         "discretisation_change": d.info["discretisation_change"],
                         "seconds": d.info["seconds"]})
            print(json.dumps({"before": d.info["before"], "after": d.info["after"]}), flush=True)
    t1 = time.perf_counter()
    mc = rm.monte_carlo(m, d, samples=SAMPLES, orbits=ORBITS, seed=SEED, model="nonlinear",
                        epochs=EPOCHS, field=igrf)
    s = amplitude_stats(mc)
    t_mc = time.perf_counter() - t1
    t1 = time.perf_counter()
    j = rm.joint_spectral_radius(m, d, days=1.0, field=igrf)
    t_jsr = time.perf_counter() - t1
    checks = {
        "monte_carlo_igrf": {"samples": SAMPLES, "vertices": 32, "epochs": EPOCHS,
                             "orbits": ORBITS, "seed": SEED, "model": "nonlinear",
                             "n_runs": s["n_runs"], "tumbled": s["n_tumbled"],
                             "nominal_tumbled": s["nominal_tumbled"],
                             "worst_after_orbit_3_deg": np.asarray(s["worst_deg"]).tolist(),
                             "p95_after_orbit_3_deg": np.asarray(s["p95_deg"]).tolist(),
                             "nominal_after_orbit_3_deg":
                                 np.asarray(s["nominal_worst_deg"]).tolist(),
                             "peak_dipole_Am2": float(np.max(mc.metrics["peak_dipole_Am2"])),
                             "seconds": t_mc},
        "joint_spectral_radius_igrf": {"days": 1.0, "inertias": "box vertices",
                                       "verdict": str(j.verdict), "upper": float(j.worst_upper),
                                       "lower": float(j.worst_lower),
                                       "worst_vertex": int(j.worst_index),
                                       "worst_vertex_upper": float(j.upper[j.worst_index]),
                                       "seconds": t_jsr},
        "field": "IGRF-14 along the mission's orbit from its epoch (the table's field)",
    }
    print(json.dumps(checks), flush=True)
    d.info.update({"start": start, "start_seconds": t_lqr, "runs": runs, "checks": checks,
                   "generator": "studies/igrf_minimax_design.py"})
    tmp = args.output + ".tmp"
    d.save(tmp)
    os.replace(tmp, args.output)
    print("wrote", args.output, f"({time.perf_counter() - t0:.0f} s)", file=sys.stderr)


if __name__ == "__main__":
    main()
