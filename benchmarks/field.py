"""Benchmark: IGRF-14 evaluation per point, robustmag's vectorised synthesis vs ppigrf.

Prints one JSON object. Both codes evaluate IGRF-14 to degree 13 at the same random geocentric
points (radius 6400--8000 km, any colatitude and longitude) and the same date, in this process:

* ``robustmag``: :func:`robustmag.environment.igrf.igrf_geocentric` (blocks of points, the
  Legendre recursion over all orders at once, the sums as batched matrix products);
* ``ppigrf``: ``ppigrf.igrf_gc``, the naive baseline (it re-reads the coefficient file and
  rebuilds its Legendre tables at every call; it is run on fewer points, its cost per point being
  flat).

Also timed: the field along GOCE's orbit in orbit axes (``IGRFField`` and ``TiltedDipoleField``,
orbit, GMST, frames included). Best of ``--repeat`` runs; the largest relative difference
between the two IGRF codes is reported.

Usage::

    python benchmarks/field.py                 # 200000 points (ppigrf: 20000)
    python benchmarks/field.py --points 20000  # quick

Never a timed assertion: the numbers depend on the machine (and its load, reported).
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import os
import platform
import time

import numpy as np

import robustmag as rm
from robustmag.environment.fields import IGRFField, TiltedDipoleField
from robustmag.environment.igrf import igrf_coefficients, igrf_geocentric


def _best(fn, repeat):
    """Best wall-clock time [s] of ``repeat`` runs, and the CPU time of that run [s]."""
    best = (np.inf, np.inf)
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        best = min(best, (time.perf_counter() - t0, time.process_time() - c0))
    return best


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--points", type=int, default=200_000)
    ap.add_argument("--ppigrf-points", type=int, default=20_000)
    ap.add_argument("--orbit-points", type=int, default=100_000)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)

    import ppigrf

    rng = np.random.default_rng(args.seed)
    n = args.points
    r = rng.uniform(6400e3, 8000e3, n)
    th = np.degrees(np.arccos(rng.uniform(-1, 1, n)))
    ph = rng.uniform(-180, 180, n)
    date, year = dt.datetime(2025, 1, 1), 2025.0

    t0 = time.perf_counter()
    igrf_coefficients()
    t_load = time.perf_counter() - t0
    ours = _best(lambda: igrf_geocentric(r, th, ph, year), args.repeat)
    years = year + rng.uniform(0, 5, n)
    ours_dates = _best(lambda: igrf_geocentric(r, th, ph, years), args.repeat)

    k = min(args.ppigrf_points, n)
    pp = _best(lambda: ppigrf.igrf_gc(r[:k] / 1e3, th[:k], ph[:k], date), args.repeat)
    Br, Bt, Bp = ppigrf.igrf_gc(r[:k] / 1e3, th[:k], ph[:k], date)
    ref = np.stack([Br[0], Bt[0], Bp[0]], axis=-1) * 1e-9
    b = igrf_geocentric(r[:k], th[:k], ph[:k], year)
    rel = float(np.max(np.linalg.norm(b - ref, axis=-1) / np.linalg.norm(ref, axis=-1)))

    mission = rm.load_mission("goce")
    t = np.linspace(0.0, 86400.0, args.orbit_points)
    along = {}
    for name, cls in (("igrf", IGRFField), ("tilted_dipole", TiltedDipoleField)):
        # a new object per run: its cache of evaluations starts empty
        along[name] = _best(lambda cls=cls: cls(mission)(t), args.repeat)

    def us(pair, count):
        return {"wall": pair[0] / count * 1e6, "cpu": pair[1] / count * 1e6}

    out = {
        "benchmark": "igrf_evaluation",
        "degree": 13,
        "points": n,
        "robustmag_us_per_point": us(ours, n),
        "robustmag_varying_dates_us_per_point": us(ours_dates, n),
        "ppigrf_points": k,
        "ppigrf_us_per_point": us(pp, k),
        "speedup_wall": (pp[0] / k) / (ours[0] / n),
        "max_relative_difference": rel,
        "coefficients_load_s": t_load,
        "orbit_points": int(t.size),
        "along_orbit_us_per_point": {name: us(v, t.size) for name, v in along.items()},
        "machine": {"python": platform.python_version(), "numpy": np.__version__,
                    "cpus": os.cpu_count(), "load_average": list(os.getloadavg())},
    }
    print(json.dumps(out, indent=2))
    return out


if __name__ == "__main__":
    main()
