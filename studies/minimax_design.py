"""Make the GOCE minimax design: the periodic LQR of the real-field study, tuned for the worst case.

Starts from the real-field study's LQR recipe in the package's dipole field (torque input, 48
phases, field-phase schedule), tunes every gain entry with ``rm.tune_minimax`` over the nominal
inertia and the 32 box vertices (worst steady |angle| <= 0.7 deg, dipole <= 45 A m^2 steady and
over two orbits from x0 at 96 start phases, nominal roll/yaw <= 0.1 deg, rho <= 0.5; seven runs,
about 112 min on 2 cores), then certifies the result (continuous and
sampled at the mission's Ts, 500 samples + search) and records the package's steady state
beside the internal model's numbers. Needs jax (``pip install "robustmag[minimax]"``).
Results: docs/designs.md ("Minimax tuning").

    python studies/minimax_design.py [-o robustmag/designs/goce-minimax.json]
"""

import argparse
import json
import os
import sys
import time
from dataclasses import replace

import numpy as np

import robustmag as rm
from robustmag.studies.real_field import field_lqr

# (steps per orbit, orbits of the transient from x0, its start phases, stages): a coarse run, a
# finer model, the transient's second and third orbits (its dipole peaked early in the second),
# then the transient from 8 start phases (tuned from the node alone, the gain made 220-650 A m^2
# from x0 at other phases, and the nonlinear loop tumbled at one of three epochs), then from 24
# (tuned on 8, it still made 272 A m^2 between them), then from 96, two per gain phase (tuned on
# 24, it made 128 A m^2 from the start phases just before the node), then over two orbits from
# those 96 (tuned on one, its peak was early in the second orbit: 57 A m^2)
RUNS = ((576, 1, 1, ((8, 300), (32, 300))), (1152, 1, 1, ((32, 150), (128, 150))),
        (1152, 3, 1, ((64, 150),)), (576, 2, 8, ((32, 150), (128, 100))),
        (576, 1, 24, ((32, 150), (128, 100))), (576, 1, 96, ((32, 150), (128, 100))),
        (576, 2, 96, ((128, 100),)))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-o", "--output", default="robustmag/designs/goce-minimax.json")
    ap.add_argument("--resume", help="a design file written by an earlier run: run only the "
                    "last stage of RUNS from it")
    args = ap.parse_args(argv)
    m = rm.load_mission("goce")
    t0 = time.perf_counter()
    if args.resume:
        d = rm.load_design(args.resume)
        start_label, runs, todo = d.info.get("start", d.label), list(d.info.get("runs", [])), RUNS[-1:]
    else:
        d = replace(field_lqr(m), schedule="field")
        start_label, runs, todo = d.label, [], RUNS
    for steps, ntr, nst, stages in todo:
        d = rm.tune_minimax(m, d, steps_per_orbit=steps, transient_orbits=ntr,
                            transient_starts=nst, stages=stages)
        runs.append({"steps_per_orbit": steps, "transient_orbits": ntr, "transient_starts": nst,
                     "stages": [list(s) for s in stages],
                     "after": d.info["after"], "discretisation_change": d.info["discretisation_change"],
                     "seconds": d.info["seconds"]})
        print(json.dumps({"steps_per_orbit": steps, **d.info["after"]}), flush=True)
    box = m.spacecraft.inertia_box
    Js = np.concatenate([m.spacecraft.inertia_kgm2[None], box.vertices()])
    ss = rm.steady_state(m, d, inertia=Js, steps_per_orbit=2400)
    cert = {}
    for ts in (None, m.controller.sample_time_s):
        c = rm.certify(m, d, samples=500, seed=0, search=True, sample_time_s=ts)
        cert["continuous" if ts is None else f"sampled {ts:g} s"] = {
            "verdict": c.verdict, "worst_rho": float(c.worst_rho)}
    info = dict(d.info)
    info.update({"runs": runs, "start": start_label, "certificates": cert,
                 "steady_state": {"worst_amplitude_deg": np.max(ss.amplitude_deg, 0).tolist(),
                                  "nominal_amplitude_deg": ss.amplitude_deg[0].tolist(),
                                  "peak_dipole_Am2": float(np.max(ss.peak_dipole_Am2)),
                                  "steps_per_orbit": 2400, "inertias": "nominal + 32 vertices"},
                 "seconds_total": time.perf_counter() - t0, "certified": all(
                     v["verdict"] == "stable" for v in cert.values())})
    d = replace(d, info=info)
    out = os.path.abspath(args.output)
    d.save(out)                                   # atomic (temporary file, then rename)
    print(json.dumps({"certificates": cert, "steady_state": info["steady_state"],
                      "seconds_total": info["seconds_total"], "output": out}))
    return 0


if __name__ == "__main__":
    sys.exit(main())
