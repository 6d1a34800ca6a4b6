"""Benchmark of the rigorous proof over GOCE's inertia box (``rm.prove``), sampled loop Ts = 1 s.

Prints one JSON object: for each design, the verdict, the proven volume fraction, the number of
sub-boxes (proven / checked / left open), the time per checked sub-box, the weight chosen for
the Lyapunov sequence and the time of the re-check of the saved artefact
(``rm.check_proof``). Default: the 48-phase periodic LMI design (``goce-periodic-lmi``, the
first design proven over the whole box). Other designs: ``goce-joint-minimax`` (the
recommended one, proven too), ``goce-minimax`` and ``goce-tuned`` (open), and ``periodic-lqr``
(``rm.design_periodic_lqr``).

    python benchmarks/proof.py [--design goce-periodic-lmi] [--time-limit 1200] [--max-subboxes 2000]
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time

import numpy as np

import robustmag as rm
from robustmag.serialize import jsonable
from robustmag.workflows.prove import check_proof, prove

DESIGNS = ("goce-periodic-lmi", "goce-joint-minimax", "goce-minimax", "goce-tuned",
           "periodic-lqr")


def design_of(name, mission):
    if name == "periodic-lqr":
        return rm.design_periodic_lqr(mission)
    return rm.load_design(name)


def run(name, mission, time_limit, max_subboxes, recheck=True) -> dict:
    d = design_of(name, mission)
    t0 = time.perf_counter()
    p = prove(mission, d, time_limit_s=time_limit, max_subboxes=max_subboxes)
    wall = time.perf_counter() - t0
    boxes = p.subboxes
    out = {"verdict": p.verdict, "proven_fraction": p.proven_fraction,
           "subboxes_proven": sum(b.status == "proven" for b in boxes),
           "subboxes_checked": p.info.get("checked_subboxes"),
           "subboxes_open": sum(b.status == "open" for b in boxes),
           "seconds": wall, "setup_seconds": p.info.get("setup_seconds"),
           "seconds_per_subbox": p.info.get("seconds_per_subbox"),
           "smallest_proven_radius": (min(float(np.min(b.radius)) for b in boxes
                                          if b.status == "proven")
                                      if any(b.status == "proven" for b in boxes) else None),
           "lumps": p.lumps, "samples_per_lump": p.lump,
           "weight": (p.info.get("sdp") or {}).get("chosen", "identity"),
           "design_rho_max": p.info.get("design_rho_max"),
           "counterexample": p.counterexample}
    if recheck and p.verdict != "open":
        with tempfile.TemporaryDirectory() as tmp:
            path = os.path.join(tmp, "proof.json")
            p.save(path)
            t1 = time.perf_counter()
            c = check_proof(path)
            out["recheck"] = {"verdict": c.verdict, "seconds": time.perf_counter() - t1}
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--design", action="append", choices=DESIGNS,
                    help="design(s) to prove (default goce-periodic-lmi)")
    ap.add_argument("--time-limit", type=float, default=1200.0, help="per design [s]")
    ap.add_argument("--max-subboxes", type=int, default=2000)
    args = ap.parse_args(argv)
    mission = rm.load_mission("goce")
    out = {"benchmark": "rigorous proof of the sampled loop over the inertia box, GOCE",
           "sample_time_s": mission.controller.sample_time_s,
           "box_parameters": mission.spacecraft.inertia_box.n_params,
           "cpu_count": os.cpu_count(), "time_limit_s": args.time_limit, "designs": {}}
    for name in args.design or ["goce-periodic-lmi"]:
        out["designs"][name] = run(name, mission, args.time_limit, args.max_subboxes)
    print(json.dumps(jsonable(out), indent=2))


if __name__ == "__main__":
    main()
