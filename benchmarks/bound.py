"""Benchmark: the performance bound over the GOCE box -- run time and convergence in steps.

Prints one JSON object: the wall-clock time of the default ``rm.performance_bound(goce)`` (32
vertices, 64 steps; best of ``--repeat`` runs, with the time per vertex LP), the bound per
number of steps at the worst vertex (doubling from 32 to ``--max-steps``) with the changes
between doublings and the intersample maximum of the optimal trajectory, and the HiGHS
algorithms side by side at the default steps.

Usage::

    python benchmarks/bound.py                  # steps 32 ... 256
    python benchmarks/bound.py --max-steps 512  # slower (about 10 s per LP at 512)

Never a timed assertion: the numbers depend on the machine (and on its load, reported).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time

import numpy as np

import robustmag as rm
from robustmag.design.bound import performance_bound


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--max-steps", type=int, default=256)
    args = ap.parse_args(argv)
    mission = rm.load_mission("goce")

    runs, b = [], None
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        b = performance_bound(mission)
        runs.append(time.perf_counter() - t0)
    worst = b.per_vertex[b.worst_index]

    conv, steps = [], 32
    while steps <= args.max_steps:
        t0 = time.perf_counter()
        v = performance_bound(mission, inertias=worst.inertia_kgm2, steps=steps).per_vertex[0]
        conv.append({"steps": steps, "step_s": mission.orbit.period_s / steps,
                     "bound_deg": v.max_angle_deg, "seconds": time.perf_counter() - t0,
                     "intersample_max_deg": v.intersample_max_deg.tolist()})
        steps *= 2
    for a, c in zip(conv, conv[1:]):
        c["change_from_half_deg"] = c["bound_deg"] - a["bound_deg"]

    methods = {}
    for method in ("highs-ipm", "highs-ds", "highs"):
        t0 = time.perf_counter()
        v = performance_bound(mission, inertias=worst.inertia_kgm2, method=method).per_vertex[0]
        methods[method] = {"bound_deg": v.max_angle_deg, "seconds": time.perf_counter() - t0}

    out = {
        "benchmark": "performance_bound", "mission": mission.name,
        "default_run_s": min(runs), "runs_s": runs, "inertias": len(b.per_vertex),
        "steps": b.inputs["steps"], "per_vertex_lp_s": b.timings["bound_lps_s"] / len(b.per_vertex),
        "timings_s": b.timings, "max_angle_deg": b.max_angle_deg, "worst": worst.label,
        "binding_axis": worst.binding_axis, "dual_share": worst.dual_share.tolist(),
        "per_vertex_deg": [round(v.max_angle_deg, 6) for v in b.per_vertex],
        "convergence_at_worst_vertex": conv, "methods": methods,
        "worst_verification": {k: float(np.asarray(x)) for k, x in worst.verification.items()},
        "machine": {"python": platform.python_version(), "cpus": os.cpu_count(),
                    "load_1min": os.getloadavg()[0] if hasattr(os, "getloadavg") else None},
    }
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
