"""Benchmark of the robust periodic LMI (docs/designs.md): one-shot vs active-set solve, and the
direct Clarabel assembly vs cvxpy.

Prints one JSON object. The full synthesis ``design_periodic_lmi(goce, ...)`` (box vertices +
nominal, ``--phases`` phases) is timed twice in the same process: ``solve="one-shot"`` (the
whole program in one Clarabel solve) and ``solve="active-set"`` (constraint generation over the
design points, :mod:`robustmag.design.periodic_lmi_active`), each with its assembly ("compile")
and Clarabel solve times reported separately, and for the active set per iteration (active
points, subset compile/solve, per-point check compile/solve). The naive baseline is the same
program through cvxpy's canonicalisation: its compile time (``get_problem_data``) is measured in
the same run on a reduced problem (``--naive-points`` design inertias) and extrapolated per LMI
block to the full problem, against the direct assembly of the full problem; both routes are
solved on the reduced problem and their optima compared (skip with ``--no-reduced``).

    python benchmarks/periodic_lmi.py [--phases 48] [--objective gain] [--decay-rate-w0 0.3]
        [--naive-points 2]
        [--solve both|one-shot|active-set] [--max-add N] [--no-reduced] [--save-active PATH]
        [--certify]

``--certify`` also certifies the one-shot design (``rm.certify``: nominal, centre, 32 vertices,
500 samples and the worst-case search; continuous and the 1 s sampled-data loop) and reports
its verdicts, worst rho and times, so that one run shows the synthesis time beside the
certificate of what was synthesised.
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np

import robustmag as rm
from robustmag.design.lmi_solver import build_periodic_gains_cvxpy
from robustmag.design.periodic_lmi import DEFAULTS, design_periodic_lmi, periodic_gain_problem
from robustmag.design.periodic_lmi_active import solve_active_set


def _timed(m, args, solve):
    t0 = time.perf_counter()
    if solve == "active-set" and args.max_add is not None:
        prob = periodic_gain_problem(m, **dict(DEFAULTS, phases=args.phases,
                                               objective=args.objective,
                                               decay_rate_w0=args.decay_rate_w0))
        sol = solve_active_set(prob, max_add=args.max_add)
        return None, {"synthesis_s": time.perf_counter() - t0, "objective_g": sol["g"],
                      "compile_s": sol["compile_time_s"], "solve_s": sol["solve_time_s"],
                      "active_set": sol["active_set"], "note": "solve only (no verification)"}
    d = design_periodic_lmi(m, phases=args.phases, objective=args.objective,
                            decay_rate_w0=args.decay_rate_w0, solve=solve)
    info = d.info
    out = {"synthesis_s": time.perf_counter() - t0, "compile_s": info["compile_time_s"],
           "solve_s": info["solve_time_s"],
           "objective_g": (info.get("gain_bound_scaled") or info.get("hinf_gamma")) ** 2,
           "floquet_rho_worst_design_points": info["verification"]["floquet_rho_worst"]}
    if "active_set" in info:
        a = info["active_set"]
        out["iterations"] = a["iterations"]
        out["final_active_points"] = len(a["final_active_points"])
        out["per_iteration"] = [
            {k: r[k] for k in ("n_active", "subset_compile_time_s", "subset_solve_time_s",
                               "subset_iterations", "checks", "checks_compile_time_s",
                               "checks_solve_time_s", "iteration_time_s")}
            | {"n_failing": len(r["failing_points"])} for r in a["per_iteration"]]
    return d, out


def _certified(m, design, sample_time_s):
    t0 = time.perf_counter()
    c = rm.certify(m, design, samples=500, seed=0, sample_time_s=sample_time_s)
    return {"verdict": c.verdict, "worst_rho": c.worst_rho, "samples": 500, "seed": 0,
            "seconds": time.perf_counter() - t0}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--phases", type=int, default=48)
    ap.add_argument("--objective", default="gain", choices=("gain", "hinf"))
    ap.add_argument("--decay-rate-w0", type=float, default=DEFAULTS["decay_rate_w0"])
    ap.add_argument("--naive-points", type=int, default=2)
    ap.add_argument("--solve", default="both", choices=("both", "one-shot", "active-set"))
    ap.add_argument("--max-add", type=int, default=None,
                    help="active set: at most this many points join per iteration (default all)")
    ap.add_argument("--no-reduced", action="store_true", help="skip the cvxpy comparison")
    ap.add_argument("--save-active", default=None, help="save the active-set design (JSON)")
    ap.add_argument("--certify", action="store_true",
                    help="certify the one-shot design (continuous and Ts = 1 s, 500 samples)")
    args = ap.parse_args(argv)
    m = rm.load_mission("goce")
    V = np.concatenate([m.spacecraft.inertia_kgm2[None], m.spacecraft.inertia_box.vertices()])
    out = {"benchmark": "periodic_lmi", "phases": args.phases, "objective": args.objective,
           "decay_rate_w0": args.decay_rate_w0,
           "design_points": len(V), "cpu_count": os.cpu_count(),
           "default_solve": DEFAULTS["solve"]}
    if args.solve in ("both", "one-shot"):
        d1, out["one_shot"] = _timed(m, args, "one-shot")
        if args.certify:
            out["one_shot"]["certificates"] = {
                name: _certified(m, d1, ts) for name, ts in (("continuous", None),
                                                             ("sampled_1s", 1.0))}
        # the keys of earlier versions of this benchmark (the one-shot synthesis)
        out.update(synthesis_s=out["one_shot"]["synthesis_s"],
                   assembly_s=out["one_shot"]["compile_s"],
                   clarabel_solve_s=out["one_shot"]["solve_s"])
    if args.solve in ("both", "active-set"):
        d, out["active_set"] = _timed(m, args, "active-set")
        if args.save_active and d is not None:
            d.save(args.save_active)
    if args.solve == "both":
        a, b = out["active_set"], out["one_shot"]
        out["active_set_speedup"] = b["synthesis_s"] / a["synthesis_s"]   # > 1: faster
        out["objective_relative_difference"] = abs(a["objective_g"] - b["objective_g"]) / b["objective_g"]
    if not args.no_reduced:
        small = V[:args.naive_points]
        opts = dict(DEFAULTS, phases=args.phases, objective=args.objective, vertices=small,
                    decay_rate_w0=args.decay_rate_w0)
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
        blocks_full, blocks_small = len(full.lmis()), len(prob.lmis())
        out["reduced"] = {"design_points": len(small), "lmi_blocks": blocks_small,
                          "direct_s": t2 - t1, "cvxpy_s": t3 - t2, "cvxpy_compile_s": t4 - t3,
                          "optimum_direct": direct["g"], "optimum_cvxpy": naive["g"],
                          "relative_difference": abs(direct["g"] - naive["g"]) / abs(naive["g"])}
        out["lmi_blocks_full"] = blocks_full
        out["cvxpy_compile_extrapolated_full_s"] = (t4 - t3) * blocks_full / blocks_small
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
