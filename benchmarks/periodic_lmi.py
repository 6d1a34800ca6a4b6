"""Benchmark of the robust periodic LMI (docs/designs.md): direct Clarabel assembly vs cvxpy.

Prints one JSON object. The full synthesis ``rm.design_lmi(goce, gains="periodic", ...)`` (box
vertices + nominal, ``--phases`` phases) is timed with its assembly ("compile") and Clarabel
solve times reported separately. The naive baseline is the same program through cvxpy's
canonicalisation: its compile time (``get_problem_data``) is measured in the same run on a
reduced problem (``--naive-points`` design inertias) and extrapolated per LMI block to the full
problem, against the direct assembly of the full problem; both routes are solved on the reduced
problem and their optima compared. (The solve itself is Clarabel's in both routes.)

    python benchmarks/periodic_lmi.py [--phases 48] [--objective gain] [--naive-points 2]
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np

import robustmag as rm
from robustmag.design.lmi_solver import build_periodic_gains_cvxpy
from robustmag.design.periodic_lmi import DEFAULTS, periodic_gain_problem


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--phases", type=int, default=48)
    ap.add_argument("--objective", default="gain", choices=("gain", "hinf"))
    ap.add_argument("--naive-points", type=int, default=2)
    args = ap.parse_args(argv)
    m = rm.load_mission("goce")
    t0 = time.perf_counter()
    d = rm.design_lmi(m, gains="periodic", phases=args.phases, objective=args.objective)
    total = time.perf_counter() - t0
    V = np.concatenate([m.spacecraft.inertia_kgm2[None], m.spacecraft.inertia_box.vertices()])
    small = V[:args.naive_points]
    opts = dict(DEFAULTS, phases=args.phases, objective=args.objective, vertices=small)
    prob = periodic_gain_problem(m, **opts)
    t1 = time.perf_counter()
    direct = prob.solve(route="clarabel")
    t2 = time.perf_counter()
    naive = prob.solve(route="cvxpy")
    t3 = time.perf_counter()
    problem, _ = build_periodic_gains_cvxpy(prob)
    problem.get_problem_data("CLARABEL")
    t4 = time.perf_counter()
    full = periodic_gain_problem(m, **dict(opts, vertices="box+nominal"))
    blocks_full = len(full.lmis())
    blocks_small = len(prob.lmis())
    print(json.dumps({
        "benchmark": "periodic_lmi", "phases": args.phases, "objective": args.objective,
        "design_points": len(V), "cpu_count": os.cpu_count(),
        "synthesis_s": total, "assembly_s": d.info["compile_time_s"],
        "clarabel_solve_s": d.info["solve_time_s"],
        "floquet_rho_worst_design_points": d.info["verification"]["floquet_rho_worst"],
        "reduced": {"design_points": len(small), "lmi_blocks": blocks_small,
                    "direct_s": t2 - t1, "cvxpy_s": t3 - t2, "cvxpy_compile_s": t4 - t3,
                    "optimum_direct": direct["g"], "optimum_cvxpy": naive["g"],
                    "relative_difference": abs(direct["g"] - naive["g"]) / abs(naive["g"])},
        "lmi_blocks_full": blocks_full,
        "cvxpy_compile_extrapolated_full_s": (t4 - t3) * blocks_full / blocks_small,
        "direct_assembly_full_s": d.info["compile_time_s"],
    }, indent=2))


if __name__ == "__main__":
    main()
