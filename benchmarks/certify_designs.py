"""Benchmark of the continuous Floquet certificate per design: compiled vs numpy Magnus factors.

Prints one JSON object. For every shipped design (``rm.shipped_designs()``) and the corrected
q1 = 13 LQR on GOCE, ``rm.certify(mission, design, samples=500, seed=0)`` is timed (best of
``--repeat``, after a warm-up certify with ``samples=20``) with the Magnus factors formed by the
compiled kernel (:mod:`robustmag.periodic.magnus_kernel`) and with the numpy route forced
(``magnus_kernel.ENGINE = "numpy"``, the baseline), the two alternating so that both see the
same machine load. The agreement is the largest multiplier difference (eigenvalues matched by an
optimal assignment) between the two routes over the nominal, vertex and sample inertias, which
both routes evaluate identically.

    python benchmarks/certify_designs.py [--repeat 3]
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np
from scipy.optimize import linear_sum_assignment

import robustmag as rm
from robustmag.periodic import magnus_kernel

ROUTES = ("numba", "numpy")


def matched_diff(a, b):
    cost = np.abs(a[:, None] - b[None, :])
    r, c = linear_sum_assignment(cost)
    return float(cost[r, c].max())


def certify_with(route, mission, design, **kw):
    previous = magnus_kernel.ENGINE
    magnus_kernel.ENGINE = "auto" if route == "numba" else "numpy"
    try:
        t0 = time.perf_counter()
        cert = rm.certify(mission, design, **kw)
        return time.perf_counter() - t0, cert
    finally:
        magnus_kernel.ENGINE = previous


def bench(mission, design, repeat):
    for route in ROUTES:
        certify_with(route, mission, design, samples=20, seed=0)            # warm-up
    times = {route: [] for route in ROUTES}
    certs = {}
    for _ in range(repeat):
        for route in ROUTES:
            dt, certs[route] = certify_with(route, mission, design, samples=500, seed=0)
            times[route].append(dt)
    fast, slow = certs["numba"], certs["numpy"]
    diff = max(matched_diff(x, y) for g in ("nominal", "vertices", "samples") if g in fast.groups
               for x, y in zip(fast.groups[g]["multipliers"], slow.groups[g]["multipliers"]))
    best = {route: min(t) for route, t in times.items()}
    return {
        "numba_seconds_best": best["numba"], "numba_seconds_all": times["numba"],
        "numpy_seconds_best": best["numpy"], "numpy_seconds_all": times["numpy"],
        "speedup": best["numpy"] / best["numba"], "max_multiplier_difference": diff,
        "worst_rho": {route: certs[route].worst_rho for route in ROUTES},
        "verdict": {route: certs[route].verdict for route in ROUTES},
        "timings_last_numba": fast.timings,
    }


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--repeat", type=int, default=3, help="timed certificates per route (best kept)")
    args = p.parse_args(argv)
    mission = rm.load_mission("goce")
    designs = {name: rm.load_design(name) for name in rm.shipped_designs()}
    designs["lqr-q13-corrected"] = rm.design_lqr(mission, q=(13, 1, 1), gamma_bar="corrected")
    t0 = time.perf_counter()
    magnus_kernel.magnus_factors(np.zeros((1, 3, 6, 6)), 1.0, "magnus6")   # compile or load
    compile_s = time.perf_counter() - t0
    results = {name: bench(mission, d, args.repeat) for name, d in designs.items()}
    print(json.dumps({
        "benchmark": "continuous Floquet certificate (samples=500, seed=0), GOCE, per design: "
                     "compiled vs numpy Magnus factors",
        "designs": results,
        "kernel_compile_or_load_seconds": compile_s,
        "cpu_count": os.cpu_count(), "load_average_after": os.getloadavg(),
        "targets": {"seconds_max": 3.0, "seconds_goal": 2.0, "agreement_max": 1e-12},
    }, indent=2))


if __name__ == "__main__":
    main()
