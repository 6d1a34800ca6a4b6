"""Benchmark: the periodic steady state over the inertia box, directly vs by long simulation.

Prints one JSON object. The direct route is :func:`robustmag.simulation.linear.steady_state`
(the RK4 maps of one orbit composed into the affine monodromy, ``x*(0) = (I - Phi)^-1 c``, one
more orbit to trace ``x*(t)``; batched over inertias). The naive route is what a simulation-only
workflow does: simulate every inertia long enough for the transient to die out
(:func:`robustmag.simulation.linear.simulate_linear`, same RK4 step, ``--orbits`` orbits) and read
the amplitude off the last orbit. Both run in this process, on the same inertias (nominal, the
32 vertices and ``--samples`` random ones); the amplitude difference between the routes and the
slowest loop's remaining transient factor ``rho^(orbits - 1)`` are reported.

Usage::

    python benchmarks/steady_state.py                  # 500 samples, naive 30 orbits
    python benchmarks/steady_state.py --samples 50     # quick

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
from robustmag.simulation.linear import simulate_linear, steady_state


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=500)
    ap.add_argument("--orbits", type=float, default=30.0)
    ap.add_argument("--steps-per-orbit", type=int, default=500)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)

    mission = rm.load_mission("goce")
    design = rm.design_lqr(mission, q=(13, 1, 1), gamma_bar="corrected")
    box = mission.spacecraft.inertia_box
    J = np.concatenate([mission.spacecraft.inertia_kgm2[None], box.vertices(),
                        box.sample(args.samples, seed=args.seed)])
    rd = mission.spacecraft.residual_dipole_Am2
    n = args.steps_per_orbit

    t0 = time.perf_counter()
    ss = steady_state(mission, design, inertia=J, residual_dipole_Am2=rd, steps_per_orbit=n)
    t_direct = time.perf_counter() - t0

    t0 = time.perf_counter()
    sim = simulate_linear(mission, design, orbits=args.orbits, inertia=J, residual_dipole_Am2=rd,
                          steps_per_orbit=n, output_per_orbit=n)
    t_naive = time.perf_counter() - t0
    # the naive amplitude: max |angle| over the last orbit (the steady window of one orbit)
    last = sim.t_s >= sim.t_s[-1] - mission.orbit.period_s * (1 + 1e-9)
    amp_naive = np.rad2deg(np.max(np.abs(sim.x[:, last, :3]), axis=1))
    diff = np.abs(amp_naive - ss.amplitude_deg)
    rho_max = float(np.max(ss.rho))
    needed = float(np.ceil(np.log(1e-3) / np.log(rho_max)) + 1) if rho_max < 1 else float("inf")
    out = {
        "benchmark": "steady_state", "mission": mission.name, "design": design.label,
        "inertias": int(J.shape[0]), "steps_per_orbit": n, "seed": args.seed,
        "direct_s": t_direct, "naive_s": t_naive, "naive_orbits": args.orbits,
        "speedup": t_naive / t_direct,
        "max_amplitude_difference_deg": float(np.max(diff)),
        "worst_case_inertia_index": int(np.argmax(diff.max(axis=1))),
        "slowest_rho": rho_max,
        "naive_remaining_transient_factor": rho_max ** (args.orbits - 1),
        # orbits a simulation needs before the slowest transient is below 1e-3 of its start, and
        # the naive time scaled to that length (linear in the number of orbits)
        "naive_orbits_for_1e-3": needed,
        "naive_s_scaled_to_1e-3": t_naive * needed / args.orbits,
        "speedup_at_1e-3": t_naive * needed / args.orbits / t_direct,
        "worst_roll_deg": {"direct": float(np.max(ss.amplitude_deg[:, 0])),
                           "naive": float(np.max(amp_naive[:, 0]))},
        "machine": {"python": platform.python_version(), "cpus": os.cpu_count(),
                    "load_1min": os.getloadavg()[0] if hasattr(os, "getloadavg") else None},
    }
    print(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
