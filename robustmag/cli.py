"""Command-line interface of robustmag: thin orchestration of mission -> design -> certificate -> report.

Subcommands (``robustmag <command> --help`` for each)::

    robustmag missions [--json]
    robustmag design lqr|wood-chen|lmi MISSION [--q1 Q1 | --q Q1 Q2 Q3] ... -o design.json
    robustmag certify MISSION design.json [--samples N] [--seed S] [--sample-time TS] -o DIR
    robustmag simulate MISSION design.json [--nonlinear] [--orbits N] [--residual-dipole X Y Z]
                       [--monte-carlo N [--seed S]] -o DIR
    robustmag study thesis|lqr-vs-lmi|robustness|real-field -o DIR [--quick]

MISSION is a shipped mission name (``robustmag missions``) or the path of a mission TOML file.
``--json`` prints machine-readable results on stdout (human messages otherwise); progress bars go
to stderr (only on a terminal).

The commands compute (design, certify, simulation) and hand the results to the report builders
of :mod:`robustmag.report.builders`; heavy modules are imported inside the command functions.

Exit status: 0 success; 1 a failed check (certificate not "stable" or a computation that failed
numerically, a diverged or tumbled simulation, design solver failure); 2 bad input (invalid
mission or design file, bad option, a run too large for the memory limit). Errors are one line
on stderr, ``robustmag: error: ...``, never a traceback (pass ``--traceback`` to see one).
Report folders are written atomically (a temporary sibling folder replaces the old report).
"""

from __future__ import annotations

import argparse
import contextlib
import dataclasses
import importlib
import math
import sys
import time
import warnings
from pathlib import Path

from .cli_checks import (GAMMA_BAR_CHOICES, _averaged_poles_w0, _finite_float,  # noqa: F401
                         _key_value, _mission_row, _nonneg_float, _nonneg_int, _out, _paths_dict,
                         _positive_float, _positive_int, _q_from_args, _report_message)

PROG = "robustmag"
STUDIES = ("thesis", "lqr-vs-lmi", "robustness", "real-field")
DESIGN_KINDS = ("lqr", "wood-chen", "lmi")


# --------------------------------------------------------------------------- errors

class CLIError(Exception):
    """An error reported as one line on stderr with exit status ``code``."""

    code = 2


class _UsageError(CLIError):
    """Bad command line (raised instead of argparse's usage-and-exit)."""


class _NumericalFailure(CLIError):
    """The computation failed numerically (overflow, non-finite values): a failed check."""

    code = 1


@contextlib.contextmanager
def _computing(what: str):
    """Report a numerical failure inside ``what`` as a failed check (exit 1), not as bad input."""
    import numpy as np

    from .errors import InputError
    try:
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):  # reported by verdicts
            yield
    except InputError:
        raise
    except (ArithmeticError, np.linalg.LinAlgError, ValueError) as exc:
        raise _NumericalFailure(f"{what} failed numerically ({type(exc).__name__}: "
                                f"{_one_line(exc)}); the loop is probably unstable or badly "
                                "conditioned") from exc


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line instead of argparse's usage block
        raise _UsageError(f"{message} (see '{self.prog} --help')")


# --------------------------------------------------------------------------- helpers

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


def _not_a_folder(path, what: str):
    if Path(path).is_dir():
        raise CLIError(f"{what} {str(path)!r} is a directory, not a {what} file")


def _load_mission(name):
    from .mission import load_mission
    _not_a_folder(name, "mission")
    return load_mission(name)


def _load_design(path, mission):
    from .design.files import load_design
    _not_a_folder(path, "design")
    design = load_design(path)
    if design.mission and design.mission != mission.name:
        _warn(f"design {str(path)!r} was made for mission {design.mission!r}, used here on "
              f"{mission.name!r}")
    return design


def _out_dir(path) -> Path:
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise CLIError(f"output folder {str(p)!r} exists and is not a folder (refusing to "
                       "overwrite the file)")
    return p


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

    from .design.lqr import design_lqr, design_wood_chen
    from .workflows.q1 import iterate_q1
    from .cli_checks import is_design_file
    from .report.builders import averaged_poles_text
    from .report.io import atomic_write_text
    from .report.render import dumps

    mission = _load_mission(args.mission)
    q = _q_from_args(args)
    out = Path(args.output)
    if out.exists() and out.is_dir():
        raise CLIError(f"output {str(out)!r} is a folder; expected a design file name such as "
                       "design.json")
    if out.exists() and not is_design_file(out):
        raise CLIError(f"output {str(out)!r} exists and is not a design file; refusing to "
                       "overwrite it (choose a new name such as design.json)")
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
    elif args.kind == "periodic-lqr":
        from .design.periodic_lqr import design_periodic_lqr
        if q is not None and args.gain_input == "dipole":
            raise CLIError("--q1/--q are projection weights of a torque gain; a dipole gain "
                           "(--gain-input dipole) has none: drop them or use --gain-input torque")
        W = None if args.W is None else np.array(args.W)
        R = None if args.R is None else np.array(args.R)
        with _progress(1, "periodic Riccati") as bar:
            design = design_periodic_lqr(mission, W=W, R=R, phases=args.phases,
                                         gain_input=args.gain_input, q=q, schedule=args.schedule,
                                         integral=tuple(args.integral or ()), days=args.days)
            bar.step("done")
    else:
        from .design.lmi import design_lmi
        params = dict(args.param or [])
        for key, value in (("q", q), ("gamma_bar", args.gamma_bar), ("objective", args.objective),
                           ("decay_rate_w0", args.decay_rate),
                           ("max_natural_freq_w0", args.max_natural_freq),
                           ("min_damping", args.min_damping), ("dipole_limit_Am2", args.dipole_limit),
                           ("vertices", args.vertices), ("solver", args.solver)):
            if value is not None:
                params[key] = value
        if args.no_tuning:
            _warn("--no-tuning is deprecated and has no effect: 'design lmi' always writes the plain "
                  "LMI gain; the certified tuned GOCE design ships as the design file 'goce-tuned' "
                  "(robustmag.load_design('goce-tuned'))")
        with _progress(1, "LMI synthesis") as bar:
            try:
                design = design_lmi(mission, **params)
            except TypeError as exc:
                if "argument" in str(exc):
                    raise CLIError(f"design lmi: bad --param ({exc})") from None
                raise
            bar.step("done")
        if args.schedule is not None:
            if not design.periodic:
                raise CLIError("--schedule selects the phase gain of periodic gains; this LMI gain "
                               "is constant (add --param gains=periodic)")
            design = design.with_schedule(args.schedule)
    atomic_write_text(out, dumps(design.to_dict(), indent=2))
    poles = _averaged_poles_w0(mission, design)
    info = {"path": str(out), "design": design.to_dict(), "averaged_poles_w0": poles}
    human = f"{design.label} for mission {mission.name!r} written to {out}"
    if poles is not None:
        human += "\n" + averaged_poles_text(poles)
    if history:
        human += "\n  q1 iteration: " + " -> ".join(f"{h['designed_q1']:g}" for h in history)
    _out(args, human, info)
    return 0


def cmd_certify(args) -> int:
    from .certify.robust import certify
    from .cli_checks import check_certify_size
    from .report import builders
    from .report.render import write_report_folder

    mission = _load_mission(args.mission)
    design = _load_design(args.design, mission)
    folder = _out_dir(args.output)
    check_certify_size(args.samples, mission.spacecraft.inertia_box.n_params,
                       args.sample_time is not None)
    notes = builders.certificate_notes(mission, args.samples, args.sample_time)
    zero_box = builders.zero_width_box_note(mission, args.samples)
    kw = dict(samples=args.samples, seed=args.seed, sample_time_s=args.sample_time,
              design_file=args.design, command=args.command_line)
    t0 = time.perf_counter()
    failure = None
    with _progress(2, "certify") as bar:
        bar.label(f"Floquet: nominal, vertices, {args.samples} samples, worst-case search")
        try:
            with _computing("the Floquet computation"):
                cert = certify(mission, design, samples=args.samples, seed=args.seed,
                               sample_time_s=args.sample_time, progress=sys.stderr.isatty())
        except _NumericalFailure as exc:
            failure = exc
        if failure is None and args.prove:
            from .workflows.prove import prove
            kw["proof"] = prove(mission, design, sample_time_s=args.sample_time, progress=False)
        bar.step("report")
        if failure is None:
            paths = write_report_folder(folder, lambda tmp: builders.certificate_report(
                cert, mission, design, tmp, elapsed_s=time.perf_counter() - t0, **kw))
        else:
            cause = f"{type(failure.__cause__).__name__}: {_one_line(failure.__cause__)}"
            paths = write_report_folder(folder, lambda tmp: builders.certificate_failure_report(
                cause, mission, design, **kw))
        bar.step("done")
    if failure is not None:
        _out(args, f"certificate: undecided ({failure})\n" + _report_message(paths),
             {"verdict": "undecided", "stable": False, "error": str(failure), "notes": notes,
              "report": _paths_dict(paths)})
        return 1
    verdict = str(cert.verdict)
    worst = "worst rho (nominal and box centre)" if zero_box else "worst rho over the box"
    if not math.isfinite(cert.worst_rho):
        notes.append("the Floquet computation overflowed (rho = inf/nan): the loop is violently "
                     "unstable or too ill-conditioned to evaluate; nothing is certified")
    _out(args, "".join(f"note: {t}\n" for t in notes)
         + f"certificate: {verdict} for the {builders.loop_description(cert)} (nominal rho = "
           f"{cert.nominal_rho:.6g}, {worst} = {cert.worst_rho:.6g})\n"
         + builders.proof_line(kw.get("proof")) + _report_message(paths),
         {"verdict": verdict, "stable": verdict == "stable", "loop": cert.loop,
          "nominal_rho": cert.nominal_rho, "worst_rho": cert.worst_rho, "worst_rho_label": worst,
          "worst_inertia_kgm2": cert.worst_inertia, "notes": notes,
          "report": _paths_dict(paths)})
    return 0 if verdict == "stable" else 1


def _residual_dipole_arg(args, mission):
    """``--residual-dipole``: absent -> the mission's, one number -> every axis, or three."""
    from .model.loop import residual_dipole
    value = args.residual_dipole
    if value is not None and len(value) not in (1, 3):
        raise CLIError(f"--residual-dipole: expected one number (every axis) or three, got "
                       f"{len(value)}")
    return residual_dipole(mission, None if value is None else
                           (value[0] if len(value) == 1 else value))


def _simulation_size(args, mission, model, **kw):
    from .cli_checks import check_simulation_size
    check_simulation_size(args.orbits, mission.orbit.period_s, args.sample_time
                          or mission.controller.sample_time_s, model, args.engine,
                          asked_runs=args.monte_carlo, **kw)


def cmd_simulate(args) -> int:
    import numpy as np

    from .report import builders
    from .report.render import write_report_folder
    from .simulation.api import simulate

    mission = _load_mission(args.mission)
    design = _load_design(args.design, mission)
    folder = _out_dir(args.output)
    rd = _residual_dipole_arg(args, mission)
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
    _simulation_size(args, mission, model)
    runs = {}
    with _progress(3 if args.nonlinear else 2, "simulate") as bar, _computing("the simulation"):
        bar.label(f"{model}, {args.orbits:g} orbits")
        if args.nonlinear:
            runs["nonlinear"] = simulate(mission, design, orbits=args.orbits, residual_dipole_Am2=rd,
                                         model="nonlinear", **opts)
            bar.step("linear reference")
        runs["linear"] = simulate(mission, design, orbits=args.orbits, residual_dipole_Am2=rd,
                                  model="linear")
        outcomes = {}
        for name, r in runs.items():
            rho = None
            if name == "linear" and np.all(np.isfinite(r.x)) and \
                    np.max(np.abs(r.x[:, :3])) > np.pi / 2:   # is the loop itself unstable?
                from .model.loop import PeriodicLoop
                rho = float(PeriodicLoop(mission, design).multipliers().spectral_radius)
            outcomes[name] = builders.run_outcome(r, name, rho)
        bar.step("report")
        paths = write_report_folder(folder, lambda tmp: builders.simulation_report(
            runs, model, mission, design, tmp, orbits=args.orbits, residual_dipole_Am2=rd,
            sample_time_s=args.sample_time, engine=args.engine if args.nonlinear else None,
            design_file=args.design, command=args.command_line, outcomes=outcomes))
        bar.step("done")
    s = runs[model]
    status, text = outcomes[model]
    failed = status in builders.FAILED_OUTCOMES
    human = (f"{model} simulation, {args.orbits:g} orbits: steady roll/pitch/yaw "
             f"{', '.join(f'{a:.3g}' for a in s.steady_amplitude_deg)} deg, settling "
             f"{float(s.settling_orbits):.3g} orbits, peak dipole "
             f"{float(np.max(s.peak_dipole_Am2)):.3g} A m²"
             + (f"\n  {text}" if text else "") + "\n" + _report_message(paths))
    _out(args, human, {"model": model, "diverged": failed, "outcome": status,
                       "outcome_text": text, "summary": s.summary(),
                       "report": _paths_dict(paths)})
    return 1 if failed else 0


def _monte_carlo(args, mission, design, folder, rd, model, opts) -> int:
    """``simulate --monte-carlo N``: batched runs over the inertia box (thesis fig. 5.11)."""
    import numpy as np

    from .report.builders import monte_carlo_report
    from .report.render import write_report_folder
    from .simulation.montecarlo import DEFAULT_CHUNK, monte_carlo

    seed = 0 if args.seed is None else args.seed
    runs = 1 + 2 ** mission.spacecraft.inertia_box.n_params + args.monte_carlo
    _simulation_size(args, mission, model, runs=runs, chunk=min(runs, DEFAULT_CHUNK))
    t0 = time.perf_counter()
    with _computing("the Monte Carlo simulation"):
        mc = monte_carlo(mission, design, samples=args.monte_carlo, orbits=args.orbits, seed=seed,
                         model=model, residual_dipole_Am2=rd, progress=sys.stderr.isatty(), **opts)
    paths = write_report_folder(folder, lambda tmp: monte_carlo_report(
        mc, mission, design, tmp, design_file=args.design, command=args.command_line,
        elapsed_s=time.perf_counter() - t0))
    from .report.builders import monte_carlo_counts
    summ = mc.summary
    counts = monte_carlo_counts(mc)
    worst_amp = np.asarray(summ["steady_amplitude_deg"]["worst"], dtype=float)
    _out(args, f"Monte Carlo, {mc.n_runs} {model} runs of {args.orbits:g} orbits: "
               f"{counts['text']}; worst steady roll/pitch/yaw "
               f"{', '.join(f'{a:.3g}' for a in worst_amp)} deg ({mc.worst_label})\n"
               + _report_message(paths),
         {"model": model, "n_runs": mc.n_runs, "n_diverged": counts["n_diverged"],
          "n_tumbled": counts["n_tumbled"], "n_beyond_90deg": counts["n_beyond_90deg"],
          "failed": counts["failed"], "worst_label": mc.worst_label, "summary": summ,
          "report": _paths_dict(paths)})
    return 1 if counts["failed"] else 0


def cmd_study(args) -> int:
    from .serialize import atomic_folder

    mod = importlib.import_module(f"robustmag.studies.{args.name.replace('-', '_')}")
    folder = _out_dir(args.output)
    t0 = time.perf_counter()
    with atomic_folder(folder) as tmp:   # the folder is the old report or the new one, never a mix
        result = Path(mod.run(tmp, quick=args.quick, progress=sys.stderr.isatty()))
        path = folder / result.relative_to(tmp) if result.is_relative_to(tmp) else result
        if result.is_dir() and (result / "report.md").is_file():
            path = path / "report.md"
    elapsed = time.perf_counter() - t0
    _out(args, f"study {args.name} done in {elapsed:.1f} s\nreport: {path}",
         {"study": args.name, "quick": args.quick, "report": str(path), "elapsed_s": elapsed})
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

    d = dsub.add_parser("lqr", help="averaged LQR (thesis ch. 4.3)",
                        description="Averaged LQR on the orbit-averaged model (the thesis (Introzzi "
                                    "2010, see docs/references.md) ch. 4.3).")
    add_design_common(d)
    d.add_argument("--gamma-bar", choices=GAMMA_BAR_CHOICES, default="corrected",
                   help="orbit average of the projection: the corrected closed form (default), "
                        "quadrature, or the thesis's incorrect formula (4.8) to reproduce it")
    d.add_argument("--W", type=_nonneg_float, nargs=6, metavar="W",
                   help="diagonal state weights (default: the mission's controller.lqr_W)")
    d.add_argument("--R", type=_positive_float, nargs=3, metavar="R",
                   help="diagonal input weights (default: the mission's controller.lqr_R)")
    d.add_argument("--backend", choices=("scipy", "control"), default="scipy",
                   help="Riccati solver (default scipy)")
    d.add_argument("--iterate", action="store_true",
                   help="choose q1 by the thesis's iteration (ch. 5.2.1) instead of --q1/--q")
    d.set_defaults(func=cmd_design)

    d = dsub.add_parser("wood-chen", help="Wood-Chen pole placement baseline (thesis ch. 4.2)",
                        description="Pole placement on the ideal-torque model, applied through the "
                                    "weighted projection (thesis ch. 4.2).")
    add_design_common(d)
    d.add_argument("--bandwidth", type=_positive_float, default=2.0,
                   help="natural frequency of the poles in units of the orbit rate (default 2)")
    d.add_argument("--damping", type=_positive_float, default=0.7,
                   help="damping ratio of the poles, in (0, 1) (default 0.7)")
    d.set_defaults(func=cmd_design)

    d = dsub.add_parser("periodic-lqr", help="periodic LQR of the true periodic loop",
                        description="Periodic Riccati solution on the true periodic model (dipole "
                                    "or projected-torque input), piecewise constant over N phases "
                                    "scheduled on the orbit or on the measured field phase.")
    add_design_common(d)
    d.add_argument("--gain-input", choices=("dipole", "torque"), default="dipole",
                   help="the design model's input: the dipole (default) or the ideal torque "
                        "through the weighted projection")
    d.add_argument("--phases", type=_positive_int, default=96, metavar="N",
                   help="gain phases per orbit (default 96)")
    d.add_argument("--schedule", choices=("orbit", "field"), default="orbit",
                   help="what selects the phase gain: the orbit phase (default) or the phase of "
                        "the measured field, atan2(b_z/2, b_x)")
    d.add_argument("--integral", nargs="+", choices=("roll", "pitch", "yaw"), metavar="ANGLE",
                   help="feed back the integrals of these angles (roll, pitch, yaw)")
    d.add_argument("--days", type=_positive_float, default=None, metavar="D",
                   help="mission field not periodic (IGRF): span of the gain table [days]")
    d.add_argument("--W", type=_nonneg_float, nargs=6, metavar="W",
                   help="diagonal state weights (default: Bryson's rule from the mission)")
    d.add_argument("--R", type=_positive_float, nargs=3, metavar="R",
                   help="diagonal input weights (default: Bryson's rule, torque-equivalent for a "
                        "dipole input)")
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
                   help="deprecated, no effect: 'design lmi' always gives the plain LMI gain (the "
                        "certified tuned GOCE design ships as robustmag.load_design('goce-tuned'))")
    d.add_argument("--solver", metavar="{CLARABEL,SCS}", default=None, help="conic solver")
    d.add_argument("--schedule", choices=("orbit", "field"), default=None,
                   help="periodic gains (--param gains=periodic): select the phase gain by the "
                        "orbit phase (default) or by the measured field phase")
    d.add_argument("--param", type=_key_value, action="append", metavar="KEY=VALUE",
                   help="any other keyword of robustmag.design_lmi (VALUE parsed as JSON if "
                        "possible); repeatable, e.g. --param 'angle_weights=[1,1,2]'")
    d.set_defaults(func=cmd_design)

    sp = sub.add_parser("certify", help="Floquet certificate of the periodic loop over the box",
                        description="Floquet certificate of the true periodic closed loop: the "
                                    "nominal inertia, every vertex of the inertia box, random "
                                    "samples and a worst-case search; the continuous loop, or "
                                    "the sampled-data loop with --sample-time (the report says "
                                    "which). Exit status 1 unless the verdict is 'stable' (an "
                                    "unstable loop or a failed computation is a failed check).")
    add_mission(sp)
    sp.add_argument("design", metavar="DESIGN",
                    help="design file (from 'robustmag design') or a shipped design name "
                         "(e.g. goce-tuned)")
    sp.add_argument("--samples", type=_nonneg_int, default=500,
                    help="random interior inertias (default 500, as the thesis)")
    sp.add_argument("--seed", type=_nonneg_int, default=0, help="random seed (default 0)")
    sp.add_argument("--sample-time", type=_positive_float, default=None, metavar="TS",
                    help="certify the sampled-data loop with this sample time [s] (zero-order hold "
                         "of the dipole) instead of the continuous loop; N = round(T/TS) samples "
                         "per orbit of period T (the effective T/N is printed and reported)")
    sp.add_argument("--prove", action="store_true",
                    help="also prove the sampled-data loop (at TS, default the mission's) stable "
                         "over the whole box (rigorous; proof.json in the report folder)")
    sp.add_argument("-o", "--output", required=True, metavar="DIR", help="report folder")
    add_json(sp)
    sp.set_defaults(func=cmd_certify)

    sp = sub.add_parser("simulate", help="simulate a design and write a report with figures",
                        description="Simulate the periodic closed loop (linear by default, or the "
                                    "nonlinear model) and write a report with attitude, dipole and "
                                    "torque figures; with --monte-carlo, a batch over the inertia "
                                    "box. Exit status 1 if a run diverges (non-finite state, "
                                    "an unbounded linear response) or the nonlinear run tumbles; "
                                    "a linear run that only leaves the small-angle range is "
                                    "reported, not failed.")
    add_mission(sp)
    sp.add_argument("design", metavar="DESIGN",
                    help="design file (from 'robustmag design') or a shipped design name "
                         "(e.g. goce-tuned)")
    sp.add_argument("--nonlinear", action="store_true",
                    help="nonlinear model (the linear run is overlaid for reference)")
    sp.add_argument("--orbits", type=_positive_float, default=10.0,
                    help="duration in orbits (default 10)")
    sp.add_argument("--residual-dipole", type=_finite_float, nargs="+", metavar="M",
                    help="residual dipole [A m^2]: three numbers X Y Z, or one for every axis "
                         "(default: the mission's; 0 switches it off)")
    sp.add_argument("--sample-time", type=_positive_float, default=None, metavar="TS",
                    help="controller sample time [s] of the nonlinear model (default: the mission's)")
    sp.add_argument("--engine", choices=("auto", "numba", "numpy"), default="auto",
                    help="nonlinear integrator kernel: numba (compiled on first use, then cached), "
                         "numpy, or auto (numba when installed)")
    sp.add_argument("--monte-carlo", type=_nonneg_int, default=None, metavar="N",
                    help="Monte Carlo over the inertia box instead of one run: the nominal inertia, "
                         "every vertex and N uniform samples (thesis fig. 5.11, which used 500)")
    sp.add_argument("--seed", type=_nonneg_int, default=None,
                    help="seed of the Monte Carlo samples (default 0)")
    sp.add_argument("-o", "--output", required=True, metavar="DIR", help="report folder")
    add_json(sp)
    sp.set_defaults(func=cmd_simulate)

    sp = sub.add_parser("study", help="run a study and write its report",
                        description="Run one of the packaged studies and write its report folder.")
    sp.add_argument("name", choices=STUDIES, metavar="{" + ",".join(STUDIES) + "}",
                    help="thesis (reproduce the thesis's figures), lqr-vs-lmi, robustness, "
                         "real-field (the designs in IGRF-14)")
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
        what = (f"{exc.strerror}: {exc.filename}" if exc.strerror and exc.filename
                else exc.strerror or _one_line(exc))
        print(f"{PROG}: error: {_one_line(what)}", file=sys.stderr)
        return 2
    except (ArithmeticError, MemoryError) as exc:   # FloatingPointError, overflow: a failed check
        if args.traceback:
            raise
        print(f"{PROG}: error: the computation failed ({type(exc).__name__}: {_one_line(exc)})",
              file=sys.stderr)
        return 1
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
