"""Benchmark: batched nonlinear Monte Carlo against a naive per-sample solve_ivp loop.

Prints one JSON object. The batched route is :func:`robustmag.simulation.montecarlo.monte_carlo`
(nonlinear model, sampled controller at the mission's 1 s, RK4, every run of the batch at once).
The naive route integrates ONE inertia at a time with ``scipy.integrate.solve_ivp`` (RK45) over
each controller interval, the controller evaluated at the sample instants in a Python loop, from
an independent straightforward implementation of the same model (matrix products, np.cross,
np.linalg.solve, robustmag's allocation functions). It is timed on a few inertias and scaled to
the whole batch; the metric differences between the two routes on that subset are reported.

With ``--dask-workers N`` the same Monte Carlo also runs as dask tasks on a local cluster of N
worker processes (``scheduler="local"``); its time (cluster start-up separate) and whether its
results are identical to the serial run are reported.

Usage::

    python benchmarks/monte_carlo.py     # 500 samples + 32 vertices + nominal, 10 orbits; naive: 3 x 1 orbit
    python benchmarks/monte_carlo.py --samples 50 --naive-samples 1 --naive-orbits 1   # quick
    python benchmarks/monte_carlo.py --design goce-tuned --orbits 16 --naive-samples 0 \
        --numpy-engine-orbits 0 --dask-workers 2         # 16 orbits, serial against dask

Never a timed assertion: the numbers depend on the machine (and on its load, reported).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time

import numpy as np
from scipy.integrate import solve_ivp

import robustmag as rm
from robustmag.model.allocation import dipole_command, saturate, weighted_projection
from robustmag.model.field import mission_field
from robustmag.simulation.montecarlo import monte_carlo
from robustmag.simulation.nonlinear import simulate_nonlinear, state_from_euler
from robustmag.simulation.result import SimulationResult


def _dcm(q):
    q0, v = q[0], q[1:]
    vx = np.array([[0, -v[2], v[1]], [v[2], 0, -v[0]], [-v[1], v[0], 0]])
    return (q0 * q0 - v @ v) * np.eye(3) + 2 * np.outer(v, v) - 2 * q0 * vx


def naive_run(mission, design, J, orbits, m0, output_per_orbit=400):
    """One inertia, solve_ivp over every 1 s controller interval (the naive loop)."""
    w0, period = mission.orbit.rate_rad_s, mission.orbit.period_s
    Ts = mission.controller.sample_time_s
    mt = mission.magnetorquers
    Jinv = np.linalg.inv(J)
    q0, om0 = state_from_euler(mission.x0, w0)
    y = np.concatenate([q0, om0])
    n_int = int(round(orbits * output_per_orbit))
    t_out = np.arange(n_int + 1) * (period / output_per_orbit)

    def rhs(t, y, m_tot):
        q, w = y[:4] / np.linalg.norm(y[:4]), y[4:]
        C = _dcm(q)
        r_s = -C[:, 2]
        b = C @ mission_field(mission, t)
        T = 3 * w0 ** 2 * np.cross(r_s, J @ r_s) + np.cross(m_tot, b) - np.cross(w, J @ w)
        u = w - C @ np.array([0.0, -w0, 0.0])                  # omega_BO
        Om = np.array([[0, -u[0], -u[1], -u[2]], [u[0], 0, u[2], -u[1]],
                       [u[1], -u[2], 0, u[0]], [u[2], u[1], -u[0], 0]])
        return np.concatenate([0.5 * Om @ q, Jinv @ T])

    def measure(t, y):
        q, w = y[:4], y[4:]
        C = _dcm(q)
        theta = -np.arcsin(np.clip(C[0, 2], -1, 1))
        phi, psi = np.arctan2(C[1, 2], C[2, 2]), np.arctan2(C[0, 1], C[0, 0])
        M = np.array([[1, 0, -np.sin(theta)], [0, np.cos(phi), np.sin(phi) * np.cos(theta)],
                      [0, -np.sin(phi), np.cos(phi) * np.cos(theta)]])
        rates = np.linalg.solve(M, w - C @ np.array([0.0, -w0, 0.0]))
        return np.r_[phi, theta, psi, rates], C @ mission_field(mission, t)

    xs, ms = np.empty((t_out.size, 6)), np.empty((t_out.size, 3))
    peak = np.zeros(3)
    j = 0
    n_samples = int(np.floor(t_out[-1] / Ts + 1e-9)) + 1
    for k in range(n_samples):
        t0 = k * Ts
        x, b = measure(t0, y)
        m = saturate(dipole_command(weighted_projection(design.q, b) @ (-design.K @ x), b),
                     mt.m_max_Am2, mt.saturation)
        peak = np.maximum(peak, np.abs(m))
        evals = []
        while j + len(evals) < t_out.size and t_out[j + len(evals)] < t0 + Ts - 1e-9:
            evals.append(t_out[j + len(evals)])
        sol = solve_ivp(rhs, (t0, t0 + Ts), y, method="RK45", rtol=1e-10, atol=1e-13,
                        t_eval=evals + [t0 + Ts], args=(m + m0,))
        for i, te in enumerate(evals):
            ys = sol.y[:, i]
            ys[:4] /= np.linalg.norm(ys[:4])
            xs[j], _ = measure(te, ys)
            ms[j] = m
            j += 1
        y = sol.y[:, -1].copy()
        y[:4] /= np.linalg.norm(y[:4])
        if j >= t_out.size:
            break
    res = SimulationResult.from_histories(t_out, xs, ms, np.zeros_like(ms), np.zeros_like(ms),
                                          period_s=period, m_max_Am2=mt.m_max_Am2)
    return res, peak


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=500)
    ap.add_argument("--orbits", type=float, default=10.0)
    ap.add_argument("--no-vertices", action="store_true")
    ap.add_argument("--naive-samples", type=int, default=3)
    ap.add_argument("--naive-orbits", type=float, default=1.0,
                    help="orbits of the naive runs (about 18 s per run and orbit); their time is "
                         "scaled to --orbits, and they are compared with batched runs of the same "
                         "length")
    ap.add_argument("--numpy-engine-orbits", type=float, default=0.2,
                    help="orbits of a timing of the numpy engine on the whole batch (0: skip)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--design", default=None,
                    help="shipped design name (e.g. goce-tuned); default the thesis's LQR q1 = 13")
    ap.add_argument("--epochs", type=int, default=1, help="start epochs spread over one day")
    ap.add_argument("--chunk", type=int, default=128, help="runs per batch (and per dask task)")
    ap.add_argument("--dask-workers", type=int, default=0,
                    help="also run on a dask LocalCluster of this many worker processes (0: skip)")
    args = ap.parse_args(argv)

    mission = rm.load_mission("goce")
    design = (rm.design_lqr(mission, q=(13, 1, 1), gamma_bar="corrected") if args.design is None
              else rm.load_design(args.design))
    m0 = mission.spacecraft.residual_dipole_Am2

    t = time.perf_counter()
    simulate_nonlinear(mission, design, orbits=0.01)
    warmup = time.perf_counter() - t

    t = time.perf_counter()
    mc_kw = dict(samples=args.samples, orbits=args.orbits, seed=args.seed, epochs=args.epochs,
                 include_vertices=not args.no_vertices, progress=False, chunk=args.chunk)
    mc = monte_carlo(mission, design, **mc_kw)
    batched = time.perf_counter() - t
    n_runs = mc.n_runs

    dask_run = None
    if args.dask_workers > 0:
        t = time.perf_counter()
        mcd = monte_carlo(mission, design, scheduler="local", n_workers=args.dask_workers, **mc_kw)
        total = time.perf_counter() - t
        same = (all(np.array_equal(mc.metrics[k], mcd.metrics[k]) for k in mc.metrics)
                and mc.worst_index == mcd.worst_index and np.array_equal(mc.worst.x, mcd.worst.x)
                and mc.summary == mcd.summary)
        dask_run = {"workers": args.dask_workers, "processes": True, "tasks": -(-n_runs // args.chunk),
                    "total_s": round(total, 3), "cluster_startup_s":
                    round(mcd.inputs["execution"]["startup_s"], 3),
                    "simulations_s": round(mcd.runtime_s, 3), "identical_to_serial": bool(same)}

    numpy_engine = None
    if args.numpy_engine_orbits > 0:
        t = time.perf_counter()
        simulate_nonlinear(mission, design, orbits=args.numpy_engine_orbits, inertia=mc.inertias_kgm2,
                           residual_dipole_Am2=m0, engine="numpy")
        dt = time.perf_counter() - t
        numpy_engine = {"orbits_timed": args.numpy_engine_orbits, "time_s": dt,
                        "estimated_total_s": dt * args.orbits / args.numpy_engine_orbits}

    naive_orbits = args.naive_orbits
    idx = [mc.labels.index(f"sample {k}" if args.epochs == 1 else f"sample {k}, epoch 0")
           if args.samples > k else k + 1 for k in range(args.naive_samples)]
    t = time.perf_counter()
    naive = [naive_run(mission, design, mc.inertias_kgm2[k], naive_orbits, m0) for k in idx]
    naive_s = time.perf_counter() - t
    per_run = naive_s / max(1, len(idx)) * (args.orbits / naive_orbits)
    # reference of the comparison: the batched engine on the same subset and duration
    ref = simulate_nonlinear(mission, design, orbits=naive_orbits, inertia=mc.inertias_kgm2[idx],
                             residual_dipole_Am2=m0) if idx else None
    diff = None if not idx else {
        "steady_amplitude_deg": max(float(np.max(np.abs(r.steady_amplitude_deg
                                                        - ref.steady_amplitude_deg[i])))
                                    for i, (r, _) in enumerate(naive)),
        "settling_orbits": max(abs(float(r.settling_orbits) - float(ref.settling_orbits[i]))
                               for i, (r, _) in enumerate(naive)),
        "peak_dipole_Am2": max(float(np.max(np.abs(p - ref.peak_dipole_Am2[i])))
                               for i, (_, p) in enumerate(naive)),
        "angles_max_abs_rad": max(float(np.max(np.abs(r.x[:, :3] - ref.x[i, :, :3])))
                                  for i, (r, _) in enumerate(naive)),
    }
    out = {
        "benchmark": "monte_carlo_nonlinear", "design": getattr(design, "label", "custom"),
        "runs": n_runs, "samples": args.samples, "vertices": 0 if args.no_vertices else 32,
        "epochs": args.epochs, "n_tumbled": mc.summary["n_tumbled"],
        "n_diverged": mc.summary["n_diverged"],
        "nominal": 1, "orbits": args.orbits,
        "sample_time_s": mission.controller.sample_time_s,
        "controller_samples_per_run": int(np.floor(args.orbits * mission.orbit.period_s
                                                   / mission.controller.sample_time_s)) + 1,
        "engine": mc.nominal.inputs["engine"],
        "warmup_compile_or_cache_load_s": round(warmup, 3),
        "batched_s": round(batched, 3),
        "batched_per_run_ms": round(1e3 * batched / n_runs, 3),
        "numpy_engine": numpy_engine,
        "naive_subset_runs": len(idx), "naive_orbits": naive_orbits if idx else None,
        "naive_s": round(naive_s, 3) if idx else None,
        "naive_per_run_s": round(per_run, 3) if idx else None,
        "naive_estimated_total_s": round(per_run * n_runs, 1) if idx else None,
        "speedup": round(per_run * n_runs / batched, 1) if idx else None,
        "dask": dask_run,
        "max_metric_difference_naive_vs_batched": diff,
        "worst": {"label": mc.worst_label,
                  "steady_amplitude_deg": mc.metrics["steady_amplitude_deg"][mc.worst_index].tolist()},
        "summary_steady_amplitude_deg": mc.summary["steady_amplitude_deg"],
        "machine": {"cpu_count": os.cpu_count(), "loadavg_1min": os.getloadavg()[0],
                    "python": platform.python_version(), "numpy": np.__version__},
    }
    print(json.dumps(out, indent=2))
    return out


if __name__ == "__main__":
    main()
