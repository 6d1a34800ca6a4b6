"""LQR against LMI for GOCE with the residual dipole (issue 4).

Side-by-side: the averaged LQR designs of the seed (q1 = 1, 7, 13; both Gamma_bar variants), the
Wood-Chen baseline, LMI designs with several objectives, and the certified best LMI design (the
parameters recorded in the mission's ``[controller.lmi]``, found by ``search_design``). For each:
nominal rho and worst rho over the box (Floquet certificate of the true continuous loop), steady
roll/pitch/yaw amplitudes at the nominal inertia and worst over the box (linear periodic loop,
2 A m^2 residual dipole, 500 samples + 32 vertices), settling, peak dipole, synthesis time.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from ..certify.robust import certify
from ..design.lqr import design_lqr, design_wood_chen
from ..errors import SolverFailure, VerificationError
from ..mission import load_mission
from ..simulation.linear import simulate_linear
from ..simulation.montecarlo import monte_carlo

LMI_VARIANTS = {
    "LMI H-inf (recorded parameters)": {},
    "LMI guaranteed LQ cost": {"objective": "lq"},
    "LMI H2": {"objective": "h2"},
}


def _designs(mission, quick):
    from ..design.lmi import design_lmi

    out = {}
    for v in ("seed", "corrected"):
        for q1 in ((13.0,) if quick else (1.0, 7.0, 13.0)):
            out[f"LQR q1={q1:g} ({v})"] = lambda v=v, q1=q1: design_lqr(mission, q=(q1, 1, 1), gamma_bar=v)
    out["Wood-Chen (q1=13)"] = lambda: design_wood_chen(mission, q=(13, 1, 1))
    variants = dict(list(LMI_VARIANTS.items())[:1]) if quick else LMI_VARIANTS
    for name, kw in variants.items():
        out[name] = lambda kw=kw: design_lmi(mission, **kw)
    return out


def compute(mission="goce", *, samples: int = 500, orbits: float = 10.0, seed: int = 0,
            quick: bool = False, progress: bool = False) -> dict:
    """Design, certify and simulate every design; return the table rows and the designs."""
    mission = load_mission(mission)
    if quick:
        samples, orbits = min(samples, 16), min(orbits, 4.0)
    dist = mission.spacecraft.residual_dipole_Am2
    m_lim = float(np.min(mission.magnetorquers.m_max_Am2))
    rows, designs = [], {}
    for name, make in _designs(mission, quick).items():
        t0 = time.perf_counter()
        try:
            d = make()
        except (SolverFailure, VerificationError) as exc:
            rows.append({"design": name, "status": f"{type(exc).__name__}: {str(exc)[:120]}"})
            continue
        t_syn = d.info.get("synthesis_time_s", time.perf_counter() - t0)
        designs[name] = d
        c = certify(mission, d, samples=samples, seed=seed, progress=progress)
        sim = simulate_linear(mission, d, orbits=orbits, residual_dipole_Am2=dist)
        mc = monte_carlo(mission, d, samples=samples, orbits=orbits, seed=seed, model="linear",
                         progress=progress)
        worst = mc.summary["steady_amplitude_deg"]["worst"]
        a = sim.steady_amplitude_deg
        rows.append({
            "design": name, "status": "ok", "nominal rho": c.nominal_rho, "worst rho (box)": c.worst_rho,
            "certificate": c.verdict, "meets rho <= 0.9": c.meets(0.9),
            "roll [deg]": a[0], "pitch [deg]": a[1], "yaw [deg]": a[2],
            "worst roll [deg]": worst[0], "worst pitch [deg]": worst[1], "worst yaw [deg]": worst[2],
            "settling [orbits]": float(sim.settling_orbits),
            "peak dipole [A m^2]": float(np.max(sim.peak_dipole_Am2)),
            "within dipole limit": bool(np.max(sim.peak_dipole_Am2) <= m_lim),
            "synthesis [s]": t_syn,
        })
    return {"rows": rows, "designs": designs,
            "inputs": {"mission": mission.name, "mission_digest": mission.digest(), "samples": samples,
                       "orbits": orbits, "seed": seed, "residual_dipole_Am2": dist.tolist(), "quick": quick}}


def run(out_dir="reports/lqr_vs_lmi", *, quick: bool = False, samples: int = 500, orbits: float = 10.0,
        seed: int = 0, progress: bool = True) -> Path:
    """Run the comparison and write its report folder; return the folder."""
    from ..report import plotting
    from ..report.render import Report

    mission = load_mission("goce")
    out_dir = Path(out_dir)
    fig = out_dir / "figures"
    fig.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    res = compute(mission, samples=samples, orbits=orbits, seed=seed, quick=quick, progress=progress)
    inp = res["inputs"]
    rep = Report("GOCE: averaged LQR, Wood-Chen and robust LMI designs, certified on the true loop")
    rep.provenance(mission=mission, inputs=inp, seeds={"inertia_samples": seed})
    rep.section("What this is", (
        "Every design is applied through the weighted projection and certified on the true periodic "
        f"loop (Floquet multipliers at the design inertia, 32 vertices, {inp['samples']} samples and a "
        "worst-case search). Amplitudes: linear periodic loop with the 2 A m^2 residual dipole, "
        f"{inp['orbits']:g} orbits; 'worst' over the vertices and {inp['samples']} random inertias. "
        "Goal of the certified best design: worst rho <= 0.9 over the box, nominal steady roll "
        "<= 0.5 deg and yaw <= 0.25 deg, peak dipole within 400 A m^2."))
    rep.table(res["rows"], key="comparison", digits=3)
    ok = [r for r in res["rows"] if r.get("status") == "ok"]
    if ok:
        rep.figure(plotting.plot_comparison(ok, ["worst rho (box)", "roll [deg]", "yaw [deg]", "worst roll [deg]"],
                                            fig / "comparison.png", label_key="design",
                                            title="LQR vs LMI (residual dipole)"),
                   "Worst rho over the box and steady amplitudes")
        runs = {name: simulate_linear(mission, d, orbits=inp["orbits"], residual_dipole_Am2=mission.spacecraft.residual_dipole_Am2)
                for name, d in res["designs"].items() if "13" in name or "LMI" in name}
        rep.figure(plotting.plot_attitude(runs, fig / "attitude.png", title="nominal inertia, residual dipole"),
                   "Attitude of the q1 = 13 LQR designs and the LMI designs")
    rep.proven_vs_sampled(
        ["each LMI design: its LMIs re-verified in numpy at every vertex of the box (averaged model, "
         "affine in J, so on the whole box)",
         "the Floquet multipliers of every evaluated true loop, to their error estimates"],
        ["stability of the true periodic loop over the box (vertices, samples, search)",
         "the amplitudes over the box (linear Monte Carlo)"])
    rep.add_results(elapsed_s=time.perf_counter() - t0,
                    designs={k: d.to_dict() for k, d in res["designs"].items()})
    rep.write(out_dir)
    return out_dir
