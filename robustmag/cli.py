"""Command-line interface of robustmag: thin orchestration of mission -> design -> certificate -> report.

Subcommands (``robustmag <command> --help`` for each)::

    robustmag missions [--json]
    robustmag design lqr|wood-chen|lmi MISSION [--q1 Q1 | --q Q1 Q2 Q3] ... -o design.json
    robustmag certify MISSION design.json [--samples N] [--seed S] [--sample-time TS] -o DIR
    robustmag simulate MISSION design.json [--nonlinear] [--orbits N] [--residual-dipole X Y Z]
                       [--monte-carlo N [--seed S]] -o DIR
    robustmag study thesis|lqr-vs-lmi|robustness -o DIR [--quick]

MISSION is a shipped mission name (``robustmag missions``) or the path of a mission TOML file.
``--json`` prints machine-readable results on stdout (human messages otherwise); progress bars go
to stderr (only on a terminal).

Exit status: 0 success; 1 a failed check (certificate not "stable", diverged simulation, design
solver failure); 2 bad input (invalid mission or design file, bad option, feature not available in
this version). Errors are one line on stderr, ``robustmag: error: ...``, never a traceback (pass
``--traceback`` to see one).
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import importlib
import json
import math
import sys
import time
import warnings
from pathlib import Path

PROG = "robustmag"
STUDIES = ("thesis", "lqr-vs-lmi", "robustness")
DESIGN_KINDS = ("lqr", "wood-chen", "lmi")
GAMMA_BAR_CHOICES = ("corrected", "quadrature", "seed")


# --------------------------------------------------------------------------- errors

class CLIError(Exception):
    """An error reported as one line on stderr with exit status ``code``."""

    code = 2


class FeatureUnavailable(CLIError):
    """A subcommand's feature is not importable in this version of robustmag."""


class _UsageError(CLIError):
    """Bad command line (raised instead of argparse's usage-and-exit)."""


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line instead of argparse's usage block
        raise _UsageError(f"{message} (see '{self.prog} --help')")


def _feature(what: str, candidates: list[tuple[str, str]]):
    """Import the first available ``(module, attribute)`` of ``candidates`` or raise FeatureUnavailable."""
    reasons = []
    for mod_name, attr in candidates:
        try:
            mod = importlib.import_module(mod_name)
        except ImportError as exc:
            reasons.append(f"{mod_name}: {exc}")
            continue
        obj = getattr(mod, attr, None)
        if callable(obj) and not isinstance(obj, type(sys)):
            return obj
        reasons.append(f"{mod_name}.{attr} is not a function")
    raise FeatureUnavailable(f"{what} is not available in this version of robustmag "
                             f"({'; '.join(reasons)})")


def _certify_fn():
    return _feature("certify", [("robustmag", "certify"), ("robustmag.certify", "certify"),
                                ("robustmag.certify.robust", "certify")])


def _design_lmi_fn():
    return _feature("the LMI design", [("robustmag", "design_lmi"),
                                       ("robustmag.design.lmi", "design_lmi")])


# --------------------------------------------------------------------------- argument types

def _positive_float(text: str) -> float:
    v = _finite_float(text, "a positive number")
    if v <= 0:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
    return v


def _finite_float(text: str, what: str = "a finite number") -> float:
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not math.isfinite(v):
        raise argparse.ArgumentTypeError(f"expected {what}, got {text!r}")
    return v


def _nonneg_float(text: str) -> float:
    v = _finite_float(text)
    if v < 0:
        raise argparse.ArgumentTypeError(f"expected a non-negative number, got {text!r}")
    return v


def _nonneg_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if v < 0:
        raise argparse.ArgumentTypeError(f"expected a non-negative integer, got {text!r}")
    return v


def _key_value(text: str):
    if "=" not in text:
        raise argparse.ArgumentTypeError(f"expected KEY=VALUE, got {text!r}")
    key, value = text.split("=", 1)
    key = key.strip().replace("-", "_")
    if not key.isidentifier():
        raise argparse.ArgumentTypeError(f"expected KEY=VALUE with a parameter name, got {text!r}")
    try:
        parsed = json.loads(value)
    except json.JSONDecodeError:
        parsed = value
    return key, parsed


# --------------------------------------------------------------------------- helpers

def _out(args, human: str = "", data=None):
    """Print a human message, or the JSON document when ``--json`` was given."""
    if getattr(args, "json", False):
        if data is not None:
            from .report.render import dumps
            print(dumps(data, indent=2))
    elif human:
        print(human)


def _warn(message: str):
    print(f"{PROG}: warning: {message}", file=sys.stderr)


@contextlib.contextmanager
def _progress(total: int, desc: str):
    """A tqdm bar on stderr (shown on a terminal only) with a ``step(label)`` method."""
    from tqdm import tqdm
    bar = tqdm(total=total, desc=desc, file=sys.stderr, disable=None, leave=False,
               bar_format="{desc}: {n_fmt}/{total_fmt} {postfix} [{elapsed}]")

    class _P:
        @staticmethod
        def step(label: str):
            bar.set_postfix_str(label, refresh=False)
            bar.update(1)

        @staticmethod
        def label(label: str):
            bar.set_postfix_str(label)

    try:
        yield _P
    finally:
        bar.close()


def _load_mission(name):
    from .mission import load_mission
    return load_mission(name)


def _load_design(path, mission):
    from .design.common import Design
    design = Design.load(path)
    if design.mission and design.mission != mission.name:
        _warn(f"design {str(path)!r} was made for mission {design.mission!r}, used here on "
              f"{mission.name!r}")
    return design


def _out_dir(path) -> Path:
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise CLIError(f"output folder {str(p)!r} exists and is not a folder")
    return p


def _q_from_args(args):
    if getattr(args, "q", None) is not None:
        return tuple(args.q)
    if getattr(args, "q1", None) is not None:
        return (args.q1, 1.0, 1.0)
    return None


def _averaged_poles_w0(mission, design):
    """Poles of the averaged loop ``A - B Gamma_bar K`` at the nominal inertia [units of w0]."""
    import numpy as np

    from .design.lqr import averaged_model
    variant = design.gamma_bar_variant if design.gamma_bar_variant in GAMMA_BAR_CHOICES else "corrected"
    try:
        A, Bbar, _ = averaged_model(mission, design.q, variant)
    except ValueError:
        return None
    return np.sort_complex(np.linalg.eigvals(A - Bbar @ design.K)) / mission.orbit.rate_rad_s


def _mission_row(mission) -> dict:
    o = mission.orbit
    return {"name": mission.name, "description": mission.description,
            "altitude_km": o.altitude_km, "inclination_deg": o.inclination_deg,
            "period_s": o.period_s, "digest": mission.digest(), "source": mission.source}


def _report_message(paths) -> str:
    return f"report: {paths.markdown}  (also {paths.html.name}, {paths.json.name})"


def _paths_dict(paths) -> dict:
    return {"markdown": str(paths.markdown), "html": str(paths.html), "json": str(paths.json)}


# --------------------------------------------------------------------------- subcommands

def cmd_missions(args) -> int:
    from .mission import shipped_missions
    rows = [_mission_row(_load_mission(n)) for n in shipped_missions()]
    if args.json:
        _out(args, data=rows)
        return 0
    for r in rows:
        print(f"{r['name']:<12} {r['altitude_km']:g} km, i = {r['inclination_deg']:g} deg, "
              f"T = {r['period_s']:.1f} s, digest {r['digest']}  {r['description']}")
    return 0


def cmd_design(args) -> int:
    import numpy as np

    from .design.lqr import design_lqr, design_wood_chen, iterate_q1
    from .report.io import atomic_write_text
    from .report.render import dumps

    mission = _load_mission(args.mission)
    q = _q_from_args(args)
    out = Path(args.output)
    if out.exists() and out.is_dir():
        raise CLIError(f"output {str(out)!r} is a folder; expected a design file name such as "
                       "design.json")
    history = None
    if args.kind == "lqr":
        W = None if args.W is None else np.array(args.W)
        R = None if args.R is None else np.array(args.R)
        if args.iterate:
            if q is not None:
                raise CLIError("--iterate chooses q1 itself; do not combine it with --q1/--q")
            with _progress(1, "iterating q1") as bar:
                design, history = iterate_q1(mission, gamma_bar=args.gamma_bar, W=W, R=R)
                bar.step("done")
            design = dataclasses.replace(design, info={**design.info, "q1_history": history})
        else:
            design = design_lqr(mission, q=q, gamma_bar=args.gamma_bar, W=W, R=R, backend=args.backend)
    elif args.kind == "wood-chen":
        design = design_wood_chen(mission, q=q, bandwidth=args.bandwidth, damping=args.damping)
    else:
        design_lmi = _design_lmi_fn()
        params = dict(args.param or [])
        for key, value in (("q", q), ("gamma_bar", args.gamma_bar), ("objective", args.objective),
                           ("decay_rate_w0", args.decay_rate),
                           ("max_natural_freq_w0", args.max_natural_freq),
                           ("min_damping", args.min_damping), ("dipole_limit_Am2", args.dipole_limit),
                           ("vertices", args.vertices), ("solver", args.solver)):
            if value is not None:
                params[key] = value
        if args.no_tuning:
            params["gain_factors"] = "none"
        with _progress(1, "LMI synthesis") as bar:
            try:
                design = design_lmi(mission, **params)
            except TypeError as exc:
                if "argument" in str(exc):
                    raise CLIError(f"design lmi: bad --param ({exc})") from None
                raise
            bar.step("done")
    atomic_write_text(out, dumps(design.to_dict(), indent=2))
    poles = _averaged_poles_w0(mission, design)
    info = {"path": str(out), "design": design.to_dict(), "averaged_poles_w0": poles}
    human = f"{design.label} for mission {mission.name!r} written to {out}"
    if poles is not None:
        human += (f"\n  averaged closed-loop poles (nominal inertia): slowest Re = "
                  f"{float(np.max(poles.real)):.3g} w0, largest |lambda| = "
                  f"{float(np.max(np.abs(poles))):.3g} w0")
    if history:
        human += "\n  q1 iteration: " + " -> ".join(f"{h['designed_q1']:g}" for h in history)
    _out(args, human, info)
    return 0


def _certificate_plots(cert, folder: Path):
    """Figures of a certificate: multipliers in the unit disc and the sorted spectral radii.

    Reads ``cert.groups`` (per group ``"nominal"``, ``"vertices"``, ``"samples"``, ``"search"``
    ...: ``rho`` and ``multipliers``) when present.
    """
    import numpy as np

    from .report import plotting
    groups = getattr(cert, "groups", None) or {}
    figs = []
    mu, rho = {}, {}
    worst = (-np.inf, None)
    for name, g in groups.items():
        if not isinstance(g, dict):
            continue
        r = np.atleast_1d(np.asarray(g.get("rho", []), dtype=float))
        m = g.get("multipliers")
        if m is not None and np.size(m):
            m = np.asarray(m, dtype=complex).reshape(r.size, -1) if r.size else np.asarray(m)
            if name in ("nominal", "vertices", "samples"):
                mu[name] = m
            if r.size and np.nanmax(r) > worst[0]:
                worst = (float(np.nanmax(r)), m[int(np.nanargmax(r))])
        if name in ("vertices", "samples", "search") and r.size:
            rho[name] = r
    if worst[1] is not None:
        mu["worst"] = worst[1]
    if mu:
        figs.append((plotting.plot_multipliers(mu, folder / "multipliers.png",
                                               title="Floquet multipliers of the periodic loop"),
                     "Characteristic multipliers at the nominal inertia, the box vertices, the random "
                     "samples and the worst case found; the loop is stable iff all lie inside the "
                     "unit circle."))
    if rho:
        for key in ("nominal_rho", "worst_rho"):
            v = getattr(cert, key, None)
            if isinstance(v, (int, float)) and math.isfinite(v):
                rho[key.split("_")[0]] = float(v)
        figs.append((plotting.plot_rho(rho, folder / "rho.png",
                                       title="Spectral radius over the inertia box"),
                     "Spectral radius ρ = max |μ| per vertex, random sample and search point, "
                     "sorted (worst first), against the stability limit ρ = 1."))
    return figs


def _call_with_supported(fn, *args, **kwargs):
    """Call ``fn`` with only the keyword arguments its signature accepts (optional extras)."""
    import inspect
    try:
        params = inspect.signature(fn).parameters
    except (TypeError, ValueError):
        return fn(*args, **kwargs)
    if any(p.kind is p.VAR_KEYWORD for p in params.values()):
        return fn(*args, **kwargs)
    return fn(*args, **{k: v for k, v in kwargs.items() if k in params})


_VERDICT_TEXT = {
    "stable": "every evaluated loop has all its characteristic multipliers inside the unit circle, "
              "with the numerical error small against the margin.",
    "unstable": "an evaluated inertia has a multiplier outside the unit circle beyond the error "
                "estimate: a certain counterexample.",
    "undecided": "the margin is not large against the numerical error estimate at some evaluated "
                 "inertia; refine the tolerance or investigate.",
}


def cmd_certify(args) -> int:
    from .report.render import Report

    certify = _certify_fn()
    mission = _load_mission(args.mission)
    design = _load_design(args.design, mission)
    folder = _out_dir(args.output)
    t0 = time.perf_counter()
    with _progress(3, "certify") as bar:
        bar.label(f"Floquet: nominal, vertices, {args.samples} samples, worst-case search")
        cert = _call_with_supported(certify, mission, design, samples=args.samples, seed=args.seed,
                                    sample_time_s=args.sample_time, progress=sys.stderr.isatty())
        bar.step("figures")
        folder.mkdir(parents=True, exist_ok=True)
        figs = _certificate_plots(cert, folder)
        bar.step("report")
        verdict = str(cert.verdict)
        nominal_rho = getattr(cert, "nominal_rho", None)
        worst_rho = getattr(cert, "worst_rho", None)
        rep = Report(f"Certificate: {design.label} on {mission.name}", command=args.command_line)
        loop = getattr(cert, "loop", "continuous")
        rep.section("Verdict", f"**{verdict.upper()}** ({loop} loop) — "
                    + _VERDICT_TEXT.get(verdict, "see the details."))
        md = getattr(cert, "to_markdown", None)
        if callable(md):
            rep.section("Certificate details", md())
        else:
            rep.table([{"quantity": "nominal ρ", "value": nominal_rho},
                       {"quantity": "worst ρ", "value": worst_rho}], digits=8)
        if figs:
            rep.section("Figures")
            for path, caption in figs:
                rep.figure(path, caption)
        proven = getattr(cert, "proven", None)
        sampled = getattr(cert, "sampled", None)
        if not proven and not sampled:
            proven = ["Floquet check of each evaluated loop, to its numerical error estimate."]
            sampled = [f"the box vertices, {args.samples} random inertias (seed {args.seed}) and a "
                       "worst-case search; ρ is not convex in the inertia, so this is evidence, not "
                       "proof, for the rest of the box."]
        rep.proven_vs_sampled(list(proven or []), list(sampled or []))
        cert_dict = cert.to_dict() if callable(getattr(cert, "to_dict", None)) else {}
        rep.add_results(verdict=verdict, nominal_rho=nominal_rho, worst_rho=worst_rho,
                        certificate=cert_dict, design=design.to_dict(),
                        elapsed_s=time.perf_counter() - t0)
        rep.provenance(mission=mission, seeds={"samples": args.seed},
                       inputs={"design_file": str(args.design), "samples": args.samples,
                               "sample_time_s": args.sample_time, "design": design.label},
                       extra={"tolerances": getattr(cert, "tolerances", {})})
        paths = rep.write(folder)
        bar.step("done")

    def fmt(v):
        return "n/a" if v is None else f"{v:.6g}"

    _out(args, f"certificate: {verdict} (nominal rho = {fmt(nominal_rho)}, worst rho = "
               f"{fmt(worst_rho)})\n" + _report_message(paths),
         {"verdict": verdict, "stable": verdict == "stable", "nominal_rho": nominal_rho,
          "worst_rho": worst_rho, "worst_inertia_kgm2": getattr(cert, "worst_inertia", None),
          "report": _paths_dict(paths)})
    return 0 if verdict == "stable" else 1


def cmd_simulate(args) -> int:
    import numpy as np

    from .report import plotting
    from .report.render import Report
    from .simulation.api import simulate

    mission = _load_mission(args.mission)
    design = _load_design(args.design, mission)
    folder = _out_dir(args.output)
    rd = (mission.spacecraft.residual_dipole_Am2 if args.residual_dipole is None
          else np.array(args.residual_dipole))
    model = "nonlinear" if args.nonlinear else "linear"
    opts = {}
    if args.nonlinear:
        opts["engine"] = args.engine
        if args.sample_time is not None:
            opts["sample_time_s"] = args.sample_time
    elif args.sample_time is not None or args.engine != "auto":
        raise CLIError("--sample-time and --engine apply to the nonlinear model; add --nonlinear")
    if args.monte_carlo is not None:
        return _monte_carlo(args, mission, design, folder, rd, model, opts)
    if args.seed is not None:
        raise CLIError("--seed applies to --monte-carlo")
    runs = {}
    with _progress(4 if args.nonlinear else 3, "simulate") as bar:
        bar.label(f"{model}, {args.orbits:g} orbits")
        if args.nonlinear:
            runs["nonlinear"] = simulate(mission, design, orbits=args.orbits, residual_dipole_Am2=rd,
                                         model="nonlinear", **opts)
            bar.step("linear reference")
        runs["linear"] = simulate(mission, design, orbits=args.orbits, residual_dipole_Am2=rd,
                                  model="linear")
        bar.step("figures")
        main_run = runs[model]
        folder.mkdir(parents=True, exist_ok=True)
        title = f"{design.label} on {mission.name}, residual dipole {np.round(rd, 6).tolist()} A m²"
        f_att = plotting.plot_attitude(runs if args.nonlinear else {design.label: main_run},
                                       folder / "attitude.png", title=title)
        f_mt = plotting.plot_dipoles_torques(main_run, folder / "dipoles_torques.png",
                                             title=f"{model} model",
                                             m_max_Am2=mission.magnetorquers.m_max_Am2)
        bar.step("report")
        rep = Report(f"Simulation: {design.label} on {mission.name} ({model} model)",
                     command=args.command_line)
        rep.section("Setup", f"{model.capitalize()} model of the periodic closed loop over "
                             f"{args.orbits:g} orbits (period {mission.orbit.period_s:.1f} s), residual "
                             f"dipole {np.round(rd, 6).tolist()} A m², projection weights "
                             f"q = {design.q.tolist()}.")
        metrics = []
        for name, r in runs.items():
            for k, axis in enumerate(plotting.AXES):
                metrics.append({"model": name, "axis": axis,
                                "steady amplitude [deg]": float(r.steady_amplitude_deg[k]),
                                "settling [orbits]": float(r.settling_orbits_axis[k]),
                                "peak dipole [A m²]": float(r.peak_dipole_Am2[k]),
                                "steady dipole [A m²]": float(r.steady_dipole_Am2[k])})
        rep.section("Metrics",
                    "Steady amplitude: max |angle| over the last 2 orbits; settling: last time the "
                    "transient leaves its band (see `robustmag.simulation.metrics`); peak dipole: "
                    "max |m| over the run.")
        rep.table(metrics, caption="Per-axis metrics")
        diverged = {name: bool(r.diverged) for name, r in runs.items()}
        if any(diverged.values()):
            rep.paragraph("**Diverged**: " + ", ".join(n for n, d in diverged.items() if d)
                          + " (an angle beyond 90 degrees or a non-finite state).")
        rep.section("Figures")
        rep.figure(f_att, "Roll, pitch and yaw against time.")
        rep.figure(f_mt, "Commanded dipole, control torque and disturbance torque.")
        rep.proven_vs_sampled(
            [], [f"One {model} simulation of the nominal design inertia (a simulation is one sample "
                 "of the behaviour, not a stability proof; use `robustmag certify`)."])
        rep.add_results(model=model, summary={n: r.summary() for n, r in runs.items()},
                        diverged=diverged, design=design.to_dict())
        rep.provenance(mission=mission, inputs={"design_file": str(args.design), "orbits": args.orbits,
                                                "residual_dipole_Am2": np.asarray(rd).tolist(),
                                                "model": model, "design": design.label,
                                                "sample_time_s": args.sample_time,
                                                "engine": args.engine if args.nonlinear else None})
        paths = rep.write(folder)
        bar.step("done")
    s = main_run
    human = (f"{model} simulation, {args.orbits:g} orbits: steady roll/pitch/yaw "
             f"{', '.join(f'{a:.3g}' for a in s.steady_amplitude_deg)} deg, settling "
             f"{float(s.settling_orbits):.3g} orbits, peak dipole "
             f"{float(np.max(s.peak_dipole_Am2)):.3g} A m²"
             + (" (DIVERGED)" if diverged[model] else "") + "\n" + _report_message(paths))
    _out(args, human, {"model": model, "diverged": diverged[model], "summary": s.summary(),
                       "report": _paths_dict(paths)})
    return 1 if diverged[model] else 0


def _monte_carlo(args, mission, design, folder, rd, model, opts) -> int:
    """``simulate --monte-carlo N``: batched runs over the inertia box (seed fig. 5.11)."""
    import numpy as np

    from .report import plotting
    from .report.render import Report

    monte_carlo = _feature("Monte Carlo", [("robustmag.simulation.montecarlo", "monte_carlo")])
    seed = 0 if args.seed is None else args.seed
    t0 = time.perf_counter()
    mc = monte_carlo(mission, design, samples=args.monte_carlo, orbits=args.orbits, seed=seed,
                     model=model, residual_dipole_Am2=rd, progress=sys.stderr.isatty(), **opts)
    folder.mkdir(parents=True, exist_ok=True)
    box = np.asarray(mc.box_mask)
    diverged = np.asarray(mc.metrics["diverged"], dtype=bool)
    amp = np.asarray(mc.metrics["steady_amplitude_deg"], dtype=float)
    labels = np.array(mc.labels)
    is_vertex = np.array([lab.startswith("vertex") for lab in labels])
    runs = {}
    if mc.nominal is not None:
        runs["nominal inertia"] = mc.nominal
    runs[f"worst: {mc.worst_label}"] = mc.worst
    title = f"{design.label} on {mission.name}, {model} model"
    figs = [
        (plotting.plot_attitude(runs, folder / "attitude_nominal_worst.png", title=title),
         f"Nominal inertia against the worst run of the box ({mc.worst_label}, by {mc.worst_by})."),
        (plotting.plot_histogram({"vertices": amp[box & is_vertex, 0], "samples": amp[box & ~is_vertex, 0]},
                                 folder / "steady_roll_histogram.png", xlabel="steady roll amplitude [deg]",
                                 title=f"{int(box.sum())} runs over the inertia box",
                                 vlines=({"nominal": float(mc.nominal.steady_amplitude_deg[0])}
                                         if mc.nominal is not None and not mc.nominal.diverged else None)),
         "Steady roll amplitude over the box runs (vertices and uniform samples); diverged runs are "
         "counted as non-finite."),
        (plotting.plot_dipoles_torques(mc.worst, folder / "dipoles_torques_worst.png",
                                       title=f"worst run ({mc.worst_label})",
                                       m_max_Am2=mission.magnetorquers.m_max_Am2),
         "Dipole, control and disturbance torques of the worst run."),
    ]
    summ = mc.summary
    rows = []
    for key, name in (("steady_amplitude_deg", "steady amplitude [deg]"),
                      ("settling_orbits_axis", "settling [orbits]"),
                      ("peak_dipole_Am2", "peak dipole [A m²]")):
        for stat in ("p50", "p95", "worst"):
            vals = np.atleast_1d(np.asarray(summ[key][stat], dtype=float))
            rows.append({"metric": name, "statistic": stat,
                         **{axis: float(v) for axis, v in zip(plotting.AXES, vals)}})
    rep = Report(f"Monte Carlo: {design.label} on {mission.name} ({model} model)",
                 command=args.command_line)
    rep.section("Setup", f"{mc.n_runs} runs of {args.orbits:g} orbits: the nominal (design) inertia, "
                         f"the {int(is_vertex.sum())} vertices of the inertia box and {args.monte_carlo} "
                         f"uniform samples (seed {seed}); residual dipole {np.round(rd, 6).tolist()} A m². "
                         "The statistics are over the box runs (the nominal inertia need not lie in "
                         "the box).")
    rep.section("Summary", f"{int(summ['n_diverged'])} of {int(summ['n_runs'])} box runs diverged; "
                           f"worst run: {mc.worst_label} (by {mc.worst_by}).")
    rep.table(rows, caption="Quantiles over the box runs (diverged runs count as +inf)")
    rep.section("Figures")
    for path, caption in figs:
        rep.figure(path, caption)
    rep.proven_vs_sampled([], [f"{int(box.sum())} {model} simulations over the inertia box (all "
                               f"vertices and {args.monte_carlo} random inertias): evidence of the "
                               "behaviour, not a stability proof (use `robustmag certify`)."])
    rep.add_results(monte_carlo=mc.to_dict(), design=design.to_dict(),
                    elapsed_s=time.perf_counter() - t0)
    rep.provenance(mission=mission, seeds={"inertia_samples": seed},
                   inputs={"design_file": str(args.design), "orbits": args.orbits, "model": model,
                           "samples": args.monte_carlo, "residual_dipole_Am2": np.asarray(rd).tolist(),
                           "design": design.label, **{k: v for k, v in opts.items()}})
    paths = rep.write(folder)
    n_div = int(diverged[box].sum())
    worst_amp = np.asarray(summ["steady_amplitude_deg"]["worst"], dtype=float)
    _out(args, f"Monte Carlo, {mc.n_runs} {model} runs of {args.orbits:g} orbits: {n_div} diverged; "
               f"worst steady roll/pitch/yaw {', '.join(f'{a:.3g}' for a in worst_amp)} deg "
               f"({mc.worst_label})\n" + _report_message(paths),
         {"model": model, "n_runs": mc.n_runs, "n_diverged": n_div, "worst_label": mc.worst_label,
          "summary": summ, "report": _paths_dict(paths)})
    return 1 if n_div else 0


def cmd_study(args) -> int:
    mod_name = f"robustmag.studies.{args.name.replace('-', '_')}"
    try:
        mod = importlib.import_module(mod_name)
    except ModuleNotFoundError as exc:
        if exc.name and (mod_name.startswith(exc.name) or exc.name.startswith("robustmag.studies")):
            raise FeatureUnavailable(f"study {args.name!r} is not available in this version of "
                                     f"robustmag ({mod_name} not found)") from None
        raise FeatureUnavailable(f"study {args.name!r} needs a missing dependency ({exc})") from None
    run = getattr(mod, "run", None)
    if not callable(run):
        raise FeatureUnavailable(f"study {args.name!r}: {mod_name}.run is not defined")
    folder = _out_dir(args.output)
    t0 = time.perf_counter()
    result = _call_with_supported(run, folder, quick=args.quick, progress=sys.stderr.isatty())
    path = Path(result) if isinstance(result, (str, Path)) else getattr(result, "markdown", None)
    if path is not None and path.is_dir() and (path / "report.md").is_file():
        path = path / "report.md"
    elapsed = time.perf_counter() - t0
    _out(args, f"study {args.name} done in {elapsed:.1f} s\nreport: {path if path else folder}",
         {"study": args.name, "quick": args.quick, "report": str(path) if path else str(folder),
          "elapsed_s": elapsed})
    return 0


# --------------------------------------------------------------------------- parser

def build_parser() -> argparse.ArgumentParser:
    """The argparse parser of the ``robustmag`` command."""
    from . import __version__

    p = _Parser(prog=PROG, description="Magnetic attitude control of LEO satellites with "
                "certificates of the true periodic loop (GOCE case).",
                epilog="Exit status: 0 ok, 1 failed check, 2 bad input.")
    p.add_argument("--version", action="version", version=f"{PROG} {__version__}")
    p.add_argument("--traceback", action="store_true", help="show the Python traceback of errors")
    sub = p.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)

    def add_json(sp):
        sp.add_argument("--json", action="store_true",
                        help="print machine-readable results (JSON) on stdout")

    def add_mission(sp):
        sp.add_argument("mission", metavar="MISSION",
                        help="shipped mission name (see 'robustmag missions') or path of a TOML file")

    sp = sub.add_parser("missions", help="list the shipped missions",
                        description="List the missions shipped with robustmag.")
    add_json(sp)
    sp.set_defaults(func=cmd_missions)

    sp = sub.add_parser("design", help="design a controller and write it as JSON",
                        description="Design a state-feedback controller (through the weighted "
                                    "projection) and write it to a JSON design file.")
    dsub = sp.add_subparsers(dest="kind", metavar="KIND", parser_class=_Parser, required=True)

    def add_design_common(d):
        add_mission(d)
        g = d.add_mutually_exclusive_group()
        g.add_argument("--q1", type=_positive_float, metavar="Q1",
                       help="projection weight q1 with q2 = q3 = 1 (only ratios matter)")
        g.add_argument("--q", type=_positive_float, nargs=3, metavar=("Q1", "Q2", "Q3"),
                       help="the three projection weights (default: the mission's controller.q)")
        d.add_argument("-o", "--output", required=True, metavar="design.json",
                       help="design file to write")
        add_json(d)

    d = dsub.add_parser("lqr", help="averaged LQR (seed ch. 4.3)",
                        description="Averaged LQR on the orbit-averaged model (seed ch. 4.3).")
    add_design_common(d)
    d.add_argument("--gamma-bar", choices=GAMMA_BAR_CHOICES, default="corrected",
                   help="orbit average of the projection: the corrected closed form (default), "
                        "quadrature, or the seed's wrong formula (4.8) to reproduce the thesis")
    d.add_argument("--W", type=_nonneg_float, nargs=6, metavar="W",
                   help="diagonal state weights (default: the mission's controller.lqr_W)")
    d.add_argument("--R", type=_positive_float, nargs=3, metavar="R",
                   help="diagonal input weights (default: the mission's controller.lqr_R)")
    d.add_argument("--backend", choices=("scipy", "control"), default="scipy",
                   help="Riccati solver (default scipy)")
    d.add_argument("--iterate", action="store_true",
                   help="choose q1 by the seed's iteration (ch. 5.2.1) instead of --q1/--q")
    d.set_defaults(func=cmd_design)

    d = dsub.add_parser("wood-chen", help="Wood-Chen pole placement baseline (seed ch. 4.2)",
                        description="Pole placement on the ideal-torque model, applied through the "
                                    "weighted projection (seed ch. 4.2).")
    add_design_common(d)
    d.add_argument("--bandwidth", type=_positive_float, default=2.0,
                   help="natural frequency of the poles in units of the orbit rate (default 2)")
    d.add_argument("--damping", type=_positive_float, default=0.7,
                   help="damping ratio of the poles, in (0, 1) (default 0.7)")
    d.set_defaults(func=cmd_design)

    d = dsub.add_parser("lmi", help="robust LMI state feedback over the inertia box",
                        description="One gain robust over the inertia polytope, from LMIs at the box "
                                    "vertices (cvxpy + Clarabel), re-verified in numpy.")
    add_design_common(d)
    d.add_argument("--gamma-bar", choices=GAMMA_BAR_CHOICES, default=None,
                   help="orbit average of the projection (default: the mission's or corrected)")
    d.add_argument("--objective", metavar="{hinf,h2,lq}", default=None,
                   help="performance objective: H-infinity or H2 bound from the disturbance torque "
                        "to the attitude, or the guaranteed LQ cost (default hinf)")
    d.add_argument("--decay-rate", type=_nonneg_float, default=None, metavar="ALPHA",
                   help="averaged poles with Re < -ALPHA w0 (units of the orbit rate)")
    d.add_argument("--max-natural-freq", type=_positive_float, default=None, metavar="WN",
                   help="pole disk |lambda| <= WN w0: keeps the loop slow where averaging holds")
    d.add_argument("--min-damping", type=_nonneg_float, default=None, metavar="ZETA",
                   help="damping sector -Re(lambda) >= ZETA |lambda|")
    d.add_argument("--dipole-limit", type=_positive_float, default=None, metavar="M",
                   help="dipole budget [A m^2] (default: the smallest magnetorquer limit)")
    d.add_argument("--vertices", metavar="{box,nominal,box+nominal}", default=None,
                   help="design inertias (default: nominal for the periodic loop, box+nominal for "
                        "the averaged one)")
    d.add_argument("--no-tuning", action="store_true",
                   help="the plain LMI gain, without the mission's recorded gain_factors (the "
                        "certified true-loop tuning of search_design)")
    d.add_argument("--solver", metavar="{CLARABEL,SCS}", default=None, help="conic solver")
    d.add_argument("--param", type=_key_value, action="append", metavar="KEY=VALUE",
                   help="any other keyword of robustmag.design_lmi (VALUE parsed as JSON if "
                        "possible); repeatable, e.g. --param 'angle_weights=[1,1,2]'")
    d.set_defaults(func=cmd_design)

    sp = sub.add_parser("certify", help="Floquet certificate of the periodic loop over the box",
                        description="Floquet certificate of the true periodic closed loop: the "
                                    "nominal inertia, every vertex of the inertia box, random "
                                    "samples and a worst-case search. Exit status 1 unless the "
                                    "verdict is 'stable'.")
    add_mission(sp)
    sp.add_argument("design", metavar="design.json", help="design file (from 'robustmag design')")
    sp.add_argument("--samples", type=_nonneg_int, default=500,
                    help="random interior inertias (default 500, as the seed)")
    sp.add_argument("--seed", type=_nonneg_int, default=0, help="random seed (default 0)")
    sp.add_argument("--sample-time", type=_positive_float, default=None, metavar="TS",
                    help="also check the sampled-data loop with this sample time [s] (zero-order hold)")
    sp.add_argument("-o", "--output", required=True, metavar="DIR", help="report folder")
    add_json(sp)
    sp.set_defaults(func=cmd_certify)

    sp = sub.add_parser("simulate", help="simulate a design and write a report with figures",
                        description="Simulate the periodic closed loop (linear by default, or the "
                                    "nonlinear model) and write a report with attitude, dipole and "
                                    "torque figures; with --monte-carlo, a batch over the inertia "
                                    "box. Exit status 1 if a run diverges.")
    add_mission(sp)
    sp.add_argument("design", metavar="design.json", help="design file (from 'robustmag design')")
    sp.add_argument("--nonlinear", action="store_true",
                    help="nonlinear model (the linear run is overlaid for reference)")
    sp.add_argument("--orbits", type=_positive_float, default=10.0,
                    help="duration in orbits (default 10)")
    sp.add_argument("--residual-dipole", type=_finite_float, nargs=3, metavar=("X", "Y", "Z"),
                    help="residual dipole [A m^2] (default: the mission's; 0 0 0 for none)")
    sp.add_argument("--sample-time", type=_positive_float, default=None, metavar="TS",
                    help="controller sample time [s] of the nonlinear model (default: the mission's)")
    sp.add_argument("--engine", choices=("auto", "numba", "numpy"), default="auto",
                    help="nonlinear integrator kernel: numba (compiled on first use, then cached), "
                         "numpy, or auto (numba when installed)")
    sp.add_argument("--monte-carlo", type=_nonneg_int, default=None, metavar="N",
                    help="Monte Carlo over the inertia box instead of one run: the nominal inertia, "
                         "every vertex and N uniform samples (seed fig. 5.11; the seed used 500)")
    sp.add_argument("--seed", type=_nonneg_int, default=None,
                    help="seed of the Monte Carlo samples (default 0)")
    sp.add_argument("-o", "--output", required=True, metavar="DIR", help="report folder")
    add_json(sp)
    sp.set_defaults(func=cmd_simulate)

    sp = sub.add_parser("study", help="run a study and write its report",
                        description="Run one of the packaged studies and write its report folder.")
    sp.add_argument("name", choices=STUDIES, metavar="{" + ",".join(STUDIES) + "}",
                    help="thesis (reproduce the seed's figures), lqr-vs-lmi, robustness")
    sp.add_argument("-o", "--output", required=True, metavar="DIR", help="report folder")
    sp.add_argument("--quick", action="store_true", help="reduced settings (fast, for tests)")
    add_json(sp)
    sp.set_defaults(func=cmd_study)
    return p


# --------------------------------------------------------------------------- entry point

def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__


def main(argv: list[str] | None = None) -> int:
    """Run the ``robustmag`` command; returns the exit status (0 ok, 1 failed check, 2 bad input)."""
    from .errors import InputError, RobustmagError

    parser = build_parser()
    argv = sys.argv[1:] if argv is None else list(argv)
    try:
        args = parser.parse_args(argv)
    except _UsageError as exc:
        print(f"{PROG}: error: {_one_line(exc)}", file=sys.stderr)
        return 2
    except SystemExit as exc:  # --help, --version
        return exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 2)
    if getattr(args, "func", None) is None:
        parser.print_help(sys.stderr)
        return 2
    args.command_line = [PROG, *argv]

    def showwarning(message, category, filename, lineno, file=None, line=None):
        _warn(f"{category.__name__}: {_one_line(message)}")

    old = warnings.showwarning
    warnings.showwarning = showwarning
    try:
        return args.func(args)
    except CLIError as exc:
        if args.traceback:
            raise
        print(f"{PROG}: error: {_one_line(exc)}", file=sys.stderr)
        return exc.code
    except (InputError, ValueError) as exc:
        if args.traceback:
            raise
        print(f"{PROG}: error: {_one_line(exc)}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # e.g. piped into `head`: stop quietly
        import os
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return 1
    except OSError as exc:
        if args.traceback:
            raise
        what = f"{exc.strerror}: {exc.filename}" if exc.strerror and exc.filename else _one_line(exc)
        print(f"{PROG}: error: {what}", file=sys.stderr)
        return 2
    except RobustmagError as exc:  # SolverFailure, InfeasibleDesign, VerificationError: a failed check
        if args.traceback:
            raise
        print(f"{PROG}: error: {type(exc).__name__}: {_one_line(exc)}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"{PROG}: interrupted", file=sys.stderr)
        return 130
    finally:
        warnings.showwarning = old


if __name__ == "__main__":
    sys.exit(main())
