"""Make the GOCE design for both fields: one field-phase gain tuned minimax in the dipole and along IGRF-14.

Starts from the periodic LQR with the projected torque as input and its 48 phase gains chosen
by the measured field's phase (``rm.design_periodic_lqr(m, gain_input="torque",
schedule="field", phases=48)``), tunes every gain entry with ``rm.tune_minimax`` for the
package's dipole field (nominal inertia + 32 box vertices: worst steady |angle|, dipoles steady
and from x0, nominal roll/yaw, rho) **and** along IGRF-14 (``along="igrf"``: the linear
responses from x0 at three start epochs over a day, 16 orbits each, |angle| after orbit 3,
before it <= 8 deg, dipole <= 200 A m^2, at the nominal inertia and some vertices, in the last three
runs all of them; from the second run also the day's one-orbit maps), seven runs with the goals
of RUNS (runs 1-2 about 57 min on 2 cores, runs 3-4 22 min, run 5 28 min, run 6 14 min, run 7
23 min, then 3-8 min of checks), then checks it
on what it was not tuned on and records the checks in the file: the certificates (continuous
and sampled at the mission's Ts, 500 samples + search), the package's steady state over the
box, the transient from x0 at 192 start phases over the box (RK4), the nonlinear Monte Carlo
in the dipole and in IGRF-14 (500 random inertias + 32 vertices + nominal, 3 epochs, 16
orbits, saturation), the nonlinear runs in IGRF-14 from 47 start times it was not tuned on
(nominal + 32 vertices; ``start_times_s``) and the joint spectral radius over a day of IGRF-14
orbits at the vertices (``--recheck FILE`` redoes only these). Needs jax
(``pip install "robustmag[minimax]"``). Results: docs/designs.md ("Minimax tuning for both
fields").

    python studies/joint_minimax_design.py [-o robustmag/designs/goce-joint-minimax.json]
        [--resume FILE [--until N | --probe NAME] [--no-checks] | --recheck FILE]

``--probe NAME`` runs the runs of one entry of PROBES (not shipped; e.g. ``cross-track``: the
phase gains and their cross-track corrections tuned from 16 start times along IGRF-14;
``cross-track-continued``: the same continued for 90 more iterations; ``family``: the
cross-track probe's settings with fixed dipoles over the inclinations IGRF-14's orbits sweep in a
day, ``tune_minimax(family_xi_deg=...)``; ``mirror``: the same without corrections and the gain
switched to its half-orbit shift in the orbits below 90 deg, ``Design.mirror_xi_deg``;
``mirror-family``, ``mirror-relaxed``: continued from its file with fixed dipoles at 90-91 deg,
then with the goals along IGRF-14 relaxed; ``mirror-tent`` (then ``mirror-tent-continued``):
from the mirror file with cross-track corrections read with the switch, a gain of their own for
the orbits near 90 deg; ``two-sided``: continued with corrections of their own on each side
of the reference inclination, ``two-sided-family`` the same with the fixed dipoles at 90-91 deg
at rho <= 0.8; ``mirror-tent-starts``: mirror-tent-continued's settings with two more start
times along IGRF-14, ``mirror-tent-scaled`` the same with the corrections' parameters 9.5
times larger, ``tune_minimax(correction_scale=...)``, ``mirror-tent-tails`` with two start
times more at its second run's tails, ``mirror-tent-early`` then the early transient at 4 deg)
from FILE instead of the remaining RUNS; their results are in docs/designs.md, the ``mirror``
and ``mirror-tent`` files in studies/probes/ to resume from.
"""

import argparse
import json
import os
import sys
import time
from dataclasses import replace

import numpy as np

import robustmag as rm
from robustmag.model.field import field_for
from robustmag.simulation.linear import simulate_linear
from robustmag.studies.real_field import amplitude_stats

EPOCHS, ORBITS, SAMPLES, SEED = 3, 16, 500, 0
ALONG = dict(epochs=EPOCHS, orbits=float(ORBITS), settle_orbits=3.0, early_limit_deg=8.0,
             dipole_limit_Am2=200.0)
GROUPS = [1, 5, 9, 13, 17, 21, 25, 29]          # one vertex of each group of four alike
# Each run: the dipole problem (steps per orbit, transient orbits and start phases, goals), the
# responses along IGRF-14 (goals, steps, inertias, goal on the day's one-orbit maps) and the
# smoothing stages. Run 1 from the LQR; run 2 from run 1 (after it, IGRF-14's nonlinear Monte
# Carlo reached 2.5 deg and one orbit map of the day grew by 1.65: the goal on the maps; the
# four inertias worst along IGRF-14 added; the goals set at the targets with a margin)
RUNS = (
    dict(steps_per_orbit=576, transient_orbits=1, transient_starts=8, angle_limit_deg=0.7,
         dipole_limit_Am2=45.0, nominal_limit_deg=0.1, rho_limit=0.5,
         along=dict(ALONG, angle_limit_deg=0.8, steps_per_orbit=288, inertias=GROUPS),
         stages=((16, 60), (32, 60), (64, 60))),
    dict(steps_per_orbit=576, transient_orbits=1, transient_starts=24, angle_limit_deg=0.76,
         dipole_limit_Am2=47.5, nominal_limit_deg=0.095, rho_limit=0.47,
         along=dict(ALONG, angle_limit_deg=0.9, steps_per_orbit=576,
                    inertias=sorted(GROUPS + [3, 4, 6, 7]), orbit_map_limit=0.8),
         stages=((64, 50), (128, 50))),
    # runs 3-5 from run 2's file: the transient from 48 start phases (from 192, run 2's
    # transient reached 106 A m^2), the goals moved towards the targets with the margin given
    # to the dipole's (run 2 balanced every ratio at 1.11), the map goal at 0.9
    dict(steps_per_orbit=576, transient_orbits=1, transient_starts=48, angle_limit_deg=0.76,
         dipole_limit_Am2=47.5, nominal_limit_deg=0.095, rho_limit=0.47,
         along=dict(ALONG, angle_limit_deg=0.9, steps_per_orbit=576,
                    inertias=sorted(GROUPS + [3, 4, 6, 7]), orbit_map_limit=0.8),
         stages=((64, 40), (128, 40))),
    dict(steps_per_orbit=576, transient_orbits=1, transient_starts=48, angle_limit_deg=0.78,
         dipole_limit_Am2=48.5, nominal_limit_deg=0.097, rho_limit=0.47,
         along=dict(ALONG, angle_limit_deg=0.95, steps_per_orbit=576,
                    inertias=sorted(GROUPS + [3, 4, 6, 7]), orbit_map_limit=0.9),
         stages=((64, 40), (128, 40))),
    # run 5: the transient from 96 start phases and the command's dipole at x0 at every step
    # (from 192 start phases run 4's transient reached 64 A m^2, between the 48), along IGRF-14
    # all 33 inertias (run 4 reached 1.02 deg at inertias it was not tuned on)
    dict(steps_per_orbit=576, transient_orbits=1, transient_starts=96, x0_dipole_every_step=True,
         angle_limit_deg=0.775, dipole_limit_Am2=48.0, nominal_limit_deg=0.097, rho_limit=0.47,
         along=dict(ALONG, angle_limit_deg=0.95, steps_per_orbit=576, inertias=None,
                    orbit_map_limit=0.9),
         stages=((64, 40), (128, 40))),
    # run 6: the transient over two orbits (run 5's 53 A m^2 came from one of its 96 start
    # phases: tuned over one orbit, checked over three) and a margin along IGRF-14 for the
    # nonlinear transient
    # (run 5: 0.96 deg linear, 1.04 nonlinear in orbit 4)
    dict(steps_per_orbit=576, transient_orbits=2, transient_starts=96, x0_dipole_every_step=True,
         angle_limit_deg=0.775, dipole_limit_Am2=48.0, nominal_limit_deg=0.097, rho_limit=0.47,
         along=dict(ALONG, angle_limit_deg=0.92, steps_per_orbit=576, inertias=None,
                    orbit_map_limit=0.9),
         stages=((128, 40),)),
    # run 7: run 6 with 0.90 along IGRF-14 (run 6's nonlinear IGRF-14 Monte Carlo reached
    # 1.010 deg yaw after orbit 3 with 0.93 in the linear internal model)
    dict(steps_per_orbit=576, transient_orbits=2, transient_starts=96, x0_dipole_every_step=True,
         angle_limit_deg=0.775, dipole_limit_Am2=48.0, nominal_limit_deg=0.097, rho_limit=0.47,
         along=dict(ALONG, angle_limit_deg=0.90, steps_per_orbit=576, inertias=None,
                    orbit_map_limit=0.9),
         stages=((128, 40),)),
)
# Probes (not shipped): runs from a file (``--resume FILE --probe NAME``; each entry a tuple of
# runs, one after the other), written to --output with the same checks
# the phase gains and their cross-track corrections tuned together (cross_track=True; the
# corrections act along IGRF-14 only, the dipole's goals are the phase gains'), run 7's goals
# along IGRF-14 from 16 start times spread over the day and the orbit phase, 6 orbits each (run
# 7, tuned from the Monte Carlo's three epochs, tumbled from one start time of the check and
# exceeded 1 deg from 17)
CROSS_TRACK = dict(
    steps_per_orbit=576, transient_orbits=2, transient_starts=96, x0_dipole_every_step=True,
    angle_limit_deg=0.775, dipole_limit_Am2=48.0, nominal_limit_deg=0.097, rho_limit=0.47,
    cross_track=True,
    along=dict(ALONG, angle_limit_deg=0.90, steps_per_orbit=576, inertias=None,
               orbit_map_limit=0.9, orbits=6.0, early_limit_deg=5.0,
               epochs=[5400.0 * k + 5370.0 * ((k * 0.41421356) % 1.0) for k in range(16)]),
    stages=((128, 40),))
_XT15 = dict(CROSS_TRACK, stages=((128, 15),))
FAMILY_XI = (85.0, 90.0, 101.5, 107.5)
_XT95 = dict(_XT15, along=dict(CROSS_TRACK["along"], angle_limit_deg=0.95))


def _mirror(iterations):
    """The cross-track probe's settings without corrections, with the mirror switch at 90 deg."""
    return dict(CROSS_TRACK, cross_track=False, mirror_xi_deg=90.0, stages=((128, iterations),))


def _tent(starts_s, *, early_limit_deg=None, **run):
    """mirror-tent-continued's settings (30 iterations, corrections read with the switch, the
    fixed dipoles at 90 and 91 deg at rho <= 1) with more start times along IGRF-14
    (``starts_s`` [s from the field's epoch]) and, optionally, another goal on the early
    transient along IGRF-14; ``run``: further settings of the run (``correction_scale``)."""
    along = dict(CROSS_TRACK["along"], epochs=CROSS_TRACK["along"]["epochs"] + list(starts_s))
    if early_limit_deg is not None:
        along["early_limit_deg"] = early_limit_deg
    return dict(_mirror(30), cross_track=True, family_xi_deg=(90.0, 91.0),
                family_goals=dict(rho_limit=1.0), along=along, **run)


PROBES = {
    "cross-track": (CROSS_TRACK,),
    # continued (it had stopped at its iteration limit): 45 more iterations in runs of 15, then
    # 45 with the goal along IGRF-14 at 0.95 deg (the nonlinear runs from spread start times
    # followed the internal model to a few per cent) to let the dipole's goals take the balance
    "cross-track-continued": (CROSS_TRACK, _XT15, _XT15, _XT15)
    + (_XT95,) * 3,
    # from cross-track-continued's file: the transient along IGRF-14 in orbits 1-3 <= 4 deg
    # (from start times it was not tuned on the continued probe's reached 6-7 deg, where the
    # nonlinear loop leaves the linear model)
    "early-limit": (dict(_XT95, along=dict(_XT95["along"], early_limit_deg=4.0)),),
    # from the shipped file: the cross-track probe's settings and the field family of a day of
    # IGRF-14 (fitted inclinations 85.3-107.3 deg) as fixed dipoles, each with rho <= 0.8 (run 7
    # grows in the fixed dipoles below 90 deg, rho 2.6 at 85.3, where the day's orbits from 11
    # to 18 h are; the corrections act there, sigma = cot xi - cot xi0)
    "family": (dict(CROSS_TRACK, family_xi_deg=FAMILY_XI, family_goals=dict(rho_limit=0.8),
                    stages=((32, 15), (128, 30))),),
    # from the shipped file: the half-orbit mirror switch below 90 deg (Design.mirror_xi_deg;
    # the gain of phase k + N/2 in the orbits whose effective inclination is below 90 deg, the
    # mirror image of the dipole's) and the cross-track probe's settings without corrections,
    # in runs of 30 and 15 iterations
    "mirror": tuple(_mirror(n) for n in (30, 15)),
    # from the mirror probe's file: the fixed dipoles at 90 and 91 deg (where the switched gain
    # grows, rho 1.08 at 90) as a family with rho <= 0.8
    "mirror-family": (dict(_mirror(20), family_xi_deg=(90.0, 91.0),
                           family_goals=dict(rho_limit=0.8)),),
    # from mirror-family's file: the goals along IGRF-14 relaxed (1.1 deg, one-orbit maps 1.0,
    # early 6 deg) to see whether the dipole's goals can be met with the switch
    "mirror-relaxed": (dict(_mirror(25), along=dict(CROSS_TRACK["along"], angle_limit_deg=1.1,
                                                     orbit_map_limit=1.0, early_limit_deg=6.0)),),
    # from the mirror probe's file: cross-track corrections with the switch (the offset the
    # mirrored gain reads, |cot 96| - |cot xi| in the dipoles: largest near 90 deg, 0 at 96 and
    # its mirror 84), so that the orbits near 90 deg get a gain of their own, K_k + 0.105 L_k
    # at 90, tuned with the rest; the fixed dipoles at 90 and 91 deg with rho <= 0.8, 1 deg
    "mirror-tent": (dict(_mirror(30), cross_track=True, family_xi_deg=(90.0, 91.0),
                         family_goals=dict(rho_limit=0.8, angle_limit_deg=1.0)),),
    # from mirror-tent's file: the fixed dipoles' goals loosened to rho <= 1 (mirror-tent ended
    # with its binding ratio there, rho 1.07 at 90 deg, while the day's JSR was 0.84), 30 more
    "mirror-tent-continued": (dict(_mirror(30), cross_track=True, family_xi_deg=(90.0, 91.0),
                                   family_goals=dict(rho_limit=1.0)),),
    # from the continued probe's file: corrections of their own on each side of the reference
    # (Design.cross_track_gains_negative, from Ln = L: the same gain at the start), the same
    # goals and iterations as mirror-tent-continued (the fixed dipoles above 96 deg, where the
    # offset is negative, had rho 0.12-0.30; at 90 deg, positive offset, 1.005)
    "two-sided": (dict(_mirror(30), cross_track="two-sided", family_xi_deg=(90.0, 91.0),
                       family_goals=dict(rho_limit=1.0)),),
    # the same with the fixed dipoles near 90 deg at rho <= 0.8 (the continued probe's worst
    # start time, 13 h, starts where the effective inclination is 90 deg and stays in 85-90
    # deg for 6 h; in the fixed dipole of 90 deg the loop has a real multiplier 1.01)
    "two-sided-family": (dict(_mirror(30), cross_track="two-sided",
                              family_xi_deg=(90.0, 90.5, 91.0),
                              family_goals=dict(rho_limit=0.8)),),
    # mirror-tent-continued's settings with two more start times along IGRF-14, 12.9 and 13.15 h
    # (orbit phases 0.65 and 0.82; not start times of the check): the continued probe's worst
    # starts of the check, 13.0 and 13.05 h (phases 0.71-0.75), meet the upward 90 deg crossing
    # of the effective inclination in orbits 4-6, which no tuned start did at that phase
    "mirror-tent-starts": (_tent([46440.0, 47340.0]),),
    # the same with the corrections' parameters 9.5 times larger (tune_minimax's
    # correction_scale, 1 / 0.105: a unit step of a correction then moves the gain at 90 deg,
    # where the offset is largest, as much as one of a phase gain; mirror-tent's corrections
    # barely moved the 90 deg dipole's radius, 1.077 -> 1.068)
    "mirror-tent-scaled": (_tent([46440.0, 47340.0], correction_scale=9.5),),
    # mirror-tent-scaled's settings with two more start times along IGRF-14 at the peaks of the
    # tails its second run left (14.99 and 22.98 h, orbit phases 0.05 and 0.41; not start times
    # of the check): both are transients from x0 not yet decayed in orbit 3 (pitch 1.36 deg
    # from 14.98-15.06 h, roll 1.16 deg from 22.85-23.2 h), at start times no tuned one is near
    "mirror-tent-tails": (_tent([46440.0, 47340.0, 53964.0, 82740.0], correction_scale=9.5),),
    # from mirror-tent-tails' file: the same with the transient along IGRF-14 in orbits 1-3 at
    # <= 4 deg (was 5; 5.2 after mirror-tent-tails). Its 15 h tail is not in the linear model:
    # from 14.99 h the linear loop has 0.79 deg pitch in orbit 3, the nonlinear 1.87, after a
    # transient of 4.6 vs 6.7 deg in orbit 1 (from x0 scaled by 0.3: 1.8 vs 2.2 deg in orbit 1,
    # within 0.03 deg from orbit 3); a smaller transient is the linear model's lever on it
    "mirror-tent-early": (_tent([46440.0, 47340.0, 53964.0, 82740.0], early_limit_deg=4.0,
                                correction_scale=9.5),),
}
TRANSIENT_STARTS = 192
START_COUNT = 24                        # start times of the check in IGRF-14 (start_times_s)


def start_times_s(T):
    """The start times [s from the epoch] of the start-time check: every whole hour of a day
    (0-23 h; the orbit phase then tied to the hour) and ``START_COUNT`` more, t_k = 3600 k + T
    frac(0.618... k), spread over a day (0-25 h) and, by the golden ratio, over the orbit phase
    (the tuning's and the Monte Carlo's epochs are fixed fractions of a day)."""
    k = np.arange(START_COUNT)
    golden = 3600.0 * k + T * np.mod(k * (np.sqrt(5.0) - 1.0) / 2.0, 1.0)
    return np.unique(np.concatenate([3600.0 * np.arange(24), golden]))


def _start_times(m, d, igrf):
    """The nonlinear runs in IGRF-14 from the start times of :func:`start_times_s`, nominal +
    32 vertices, ``ORBITS`` orbits from x0: start times the tuning did not use. Per start:
    tumbles and the worst |angle| after orbit 3 over the vertices."""
    t1 = time.perf_counter()
    T = m.orbit.period_s
    starts = start_times_s(T)
    mc = rm.monte_carlo(m, d, samples=0, orbits=ORBITS, seed=SEED, model="nonlinear",
                        epochs=starts, field=igrf)
    s = amplitude_stats(mc)
    amp = np.asarray(mc.orbit_amplitude_deg, dtype=float)
    late = np.max(np.where(np.isfinite(amp), amp, np.inf)[:, 3:], axis=1)   # (runs, 3)
    box, ep = np.asarray(mc.box_mask), np.asarray(mc.epochs_s)
    tumbled = np.asarray(mc.metrics["tumbled"], dtype=bool)
    per_start = [{"t0_s": float(e), "hour": float(e / 3600.0), "orbit_phase": float(e / T % 1.0),
                  "tumbled": int(np.sum(tumbled[box & (ep == e)])),
                  "worst_after_orbit_3_deg": np.max(late[box & (ep == e)], axis=0).tolist()}
                 for e in starts]
    return {"starts": f"whole hours 0-23 h and {START_COUNT} t_k = 3600 k + T frac(0.618 k) s "
            f"({len(starts)} in all)", "inertias":
            "nominal + 32 vertices", "orbits": ORBITS, "model": "nonlinear",
            "n_runs": s["n_runs"], "tumbled": s["n_tumbled"],
            "worst_after_orbit_3_deg": np.asarray(s["worst_deg"]).tolist(),
            "starts_over_1_deg": [p["t0_s"] for p in per_start
                                  if max(p["worst_after_orbit_3_deg"]) > 1.0],
            "per_start": per_start, "seconds": time.perf_counter() - t1}


def _checks(m, d):
    """What the design was not tuned on: certificates, steady state, transients, Monte Carlo in
    both fields, runs in IGRF-14 from every hour of a day, the joint spectral radius in
    IGRF-14."""
    igrf = field_for(m, "igrf")
    box = m.spacecraft.inertia_box
    Js = np.concatenate([m.spacecraft.inertia_kgm2[None], box.vertices()])
    out = {}
    t = time.perf_counter()
    cert = {}
    for ts in (None, m.controller.sample_time_s):
        c = rm.certify(m, d, samples=SAMPLES, seed=SEED, search=True, sample_time_s=ts)
        cert["continuous" if ts is None else f"sampled {ts:g} s"] = {
            "verdict": c.verdict, "worst_rho": float(c.worst_rho)}
    out["certificates"] = cert
    ss = rm.steady_state(m, d, inertia=Js, steps_per_orbit=2400)
    out["steady_state"] = {"worst_amplitude_deg": np.max(ss.amplitude_deg, 0).tolist(),
                           "nominal_amplitude_deg": ss.amplitude_deg[0].tolist(),
                           "peak_dipole_Am2": float(np.max(ss.peak_dipole_Am2)),
                           "steps_per_orbit": 2400, "inertias": "nominal + 32 vertices"}
    T = m.orbit.period_s
    pk = [float(np.max(simulate_linear(m, d, orbits=3, t0_s=k * T / TRANSIENT_STARTS,
                                       inertia=Js).peak_dipole_Am2))
          for k in range(TRANSIENT_STARTS)]
    out["transient_from_x0"] = {"start_phases": TRANSIENT_STARTS, "orbits": 3,
                                "inertias": "nominal + 32 vertices", "integrator": "RK4",
                                "peak_dipole_Am2": max(pk), "least_peak_Am2": min(pk),
                                "worst_start_phase": int(np.argmax(pk))}
    for name, fld in (("dipole", None), ("igrf", igrf)):
        t1 = time.perf_counter()
        mc = rm.monte_carlo(m, d, samples=SAMPLES, orbits=ORBITS, seed=SEED, model="nonlinear",
                            epochs=EPOCHS, field=fld)
        s = amplitude_stats(mc)
        out[f"monte_carlo_{name}"] = {
            "samples": SAMPLES, "vertices": 32, "epochs": EPOCHS, "orbits": ORBITS, "seed": SEED,
            "model": "nonlinear", "n_runs": s["n_runs"], "tumbled": s["n_tumbled"],
            "nominal_tumbled": s["nominal_tumbled"],
            "worst_after_orbit_3_deg": np.asarray(s["worst_deg"]).tolist(),
            "p95_after_orbit_3_deg": np.asarray(s["p95_deg"]).tolist(),
            "nominal_after_orbit_3_deg": np.asarray(s["nominal_worst_deg"]).tolist(),
            "peak_dipole_Am2": float(np.max(mc.metrics["peak_dipole_Am2"])),
            "seconds": time.perf_counter() - t1}
        print(json.dumps({name: out[f"monte_carlo_{name}"]}), flush=True)
    out["start_times_igrf"] = _start_times(m, d, igrf)
    print(json.dumps({"start_times_igrf": out["start_times_igrf"]}), flush=True)
    t1 = time.perf_counter()
    j = rm.joint_spectral_radius(m, d, days=1.0, field=igrf)
    out["joint_spectral_radius_igrf"] = {
        "days": 1.0, "inertias": "box vertices", "verdict": str(j.verdict),
        "upper": float(j.worst_upper), "lower": float(j.worst_lower),
        "worst_vertex": int(j.worst_index), "seconds": time.perf_counter() - t1}
    out["fields"] = ("certificates, steady state, transients and the first Monte Carlo: the "
                     "package's dipole; the second Monte Carlo and the joint spectral radius: "
                     "IGRF-14 along the mission's orbit from its epoch")
    out["seconds"] = time.perf_counter() - t
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-o", "--output", default="robustmag/designs/goce-joint-minimax.json")
    ap.add_argument("--resume", help="a design file written by an earlier run: run the "
                    "entries of RUNS after those it records, from it")
    ap.add_argument("--recheck", help="a design file written by an earlier run: redo only its "
                    "checks and write it to --output")
    ap.add_argument("--until", type=int, default=None, help="with --resume: stop after this "
                    "many entries of RUNS (default all)")
    ap.add_argument("--probe", choices=sorted(PROBES), help="with --resume: run this probe "
                    "(PROBES) from the file instead of the remaining RUNS")
    ap.add_argument("--no-checks", action="store_true", help="write the tuned design without "
                    "its checks (an intermediate file to --resume from)")
    args = ap.parse_args(argv)
    if (args.until is not None or args.probe) and not args.resume:
        ap.error("--until, --probe: only with --resume")
    m = rm.load_mission("goce")
    t0 = time.perf_counter()
    run_1 = None
    if args.recheck:
        d = rm.load_design(args.recheck)
        start, runs, run_1 = d.info["start"], d.info["runs"], d.info.get("run_1")
    else:
        if args.resume:
            d = rm.load_design(args.resume)
            runs, run_1 = list(d.info.get("runs", [])), d.info.get("run_1")
            # run 1 of the first shipped file was a probe's, recorded apart (info["run_1"])
            done = len(runs) + (run_1 is not None)
            start, todo = d.info.get("start", d.label), RUNS[done:args.until]
            if args.probe:
                todo = list(PROBES[args.probe])
            if not todo:
                ap.error(f"--resume: {args.resume} records {done} runs; nothing left to run")
        else:
            d = rm.design_periodic_lqr(m, gain_input="torque", schedule="field", phases=48)
            start, runs, todo = d.label, [], RUNS
        for run in todo:
            kw = {k: v for k, v in run.items() if k not in ("along", "mirror_xi_deg")}
            if "mirror_xi_deg" in run:               # the structure changes before the run
                d = replace(d, mirror_xi_deg=run["mirror_xi_deg"])
            d = rm.tune_minimax(m, d, along="igrf", along_goals=run["along"], **kw)
            al = d.info["along"]
            runs.append({**{k: v for k, v in kw.items() if k != "stages"},
                         **({} if d.mirror_xi_deg is None else {"mirror_xi_deg": d.mirror_xi_deg}),
                         "stages": [list(s) for s in run["stages"]],
                         "along": d.parameters["along"], "after": d.info["after"],
                         "along_internal_jsr": al.get("internal_jsr"),
                         "along_after": al.get("after_all_inertias", al["after"]),
                         "discretisation_change": d.info["discretisation_change"],
                         "along_discretisation_change": al["discretisation_change"],
                         "seconds": d.info["seconds"]})
            print(json.dumps({"after": d.info["after"], "along": runs[-1]["along_after"]}),
                  flush=True)
    if args.no_checks:
        checks, certified = None, False
    else:
        checks = _checks(m, d)
        print(json.dumps(checks), flush=True)
        certified = all(v["verdict"] == "stable" for v in checks["certificates"].values())
    extra = {} if run_1 is None else {"run_1": run_1}
    if args.recheck:            # the tuning's total stays; the checks' own time is theirs
        extra["rechecked"] = {"seconds": time.perf_counter() - t0}
    else:
        extra["seconds_total"] = time.perf_counter() - t0
    d = replace(d, info={**d.info, **extra, "start": start, "runs": runs, "checks": checks,
                         "certified": certified,
                         "generator": "studies/joint_minimax_design.py"})
    out = os.path.abspath(args.output)
    d.save(out)                                   # atomic (temporary file, then rename)
    print("wrote", out, f"({time.perf_counter() - t0:.0f} s)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
