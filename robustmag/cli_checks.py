"""Up-front checks of the command line: argument types, run-size limits, output paths.

Only the standard library is imported here (``robustmag --help`` stays fast).

A run whose memory estimate exceeds the limit is refused before anything is allocated, with one
line saying what was asked, the estimate and what to do (:class:`~robustmag.errors.InputError`,
exit status 2); a run estimated to take longer than ten minutes gets a warning. The limit is
``ROBUSTMAG_MAX_MEMORY_GB`` if set, else half of the machine's memory, else 8 GB. The estimates
are rough (measured on GOCE: a certificate batches ~0.35 MB per inertia of the continuous loop,
a linear simulation keeps ~0.16 MB per orbit of output), meant to catch absurd counts such as
``--samples 1000000000``, not to budget a run.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import math
import os
import sys
from pathlib import Path

from .errors import InputError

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


def _positive_int(text: str) -> int:
    v = _nonneg_int(text)
    if v == 0:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}")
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


# --------------------------------------------------------------------------- run sizes

MB = 2 ** 20
BASE_B = 200 * MB            # interpreter, numpy, the mission and the design
LONG_RUN_S = 600.0


def memory_limit() -> tuple[float, str]:
    """``(bytes, why)`` a run may use."""
    env = os.environ.get("ROBUSTMAG_MAX_MEMORY_GB")
    if env:
        with contextlib.suppress(ValueError):
            return float(env) * 2 ** 30, "ROBUSTMAG_MAX_MEMORY_GB"
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / 2, \
            "half of this machine's memory"
    except (AttributeError, ValueError, OSError):
        return 8.0 * 2 ** 30, "the default limit"


def size_text(n: float) -> str:
    """``1.5 GB`` and the like."""
    for unit in ("B", "kB", "MB", "GB", "TB"):
        if n < 1024:
            return f"{n:.3g} {unit}"
        n /= 1024
    return f"{n:.3g} PB"


def _duration(seconds: float) -> str:
    if seconds < 2 * 3600:
        return f"{seconds / 60:.0f} min"
    return f"{seconds / 3600:.3g} h" if seconds < 3 * 86400 else f"{seconds / 86400:.3g} days"


def check_run_size(asked: str, per_unit_b: float, units: float, unit: str, seconds: float = 0.0,
                   fixed_b: float = BASE_B):
    """Refuse a run of ``units`` (each ``per_unit_b`` bytes) beyond the memory limit."""
    need = fixed_b + per_unit_b * units
    limit, why = memory_limit()
    if need > limit:
        most = max(0, int((limit - fixed_b) / per_unit_b))
        raise InputError(f"{asked} needs about {size_text(need)} of memory, more than the limit of "
                         f"{size_text(limit)} ({why}); use at most about {most:,} {unit}, or set "
                         "ROBUSTMAG_MAX_MEMORY_GB", asked.split()[0])
    if seconds > LONG_RUN_S:
        print(f"robustmag: warning: {asked} will take about {_duration(seconds)} (rough estimate)",
              file=sys.stderr)


def check_certify_size(samples: int, n_params: int, sampled: bool):
    """``certify --samples``: the random samples are evaluated as one batch."""
    n = max(samples, 2 ** n_params) if n_params else 1
    check_run_size(f"--samples {samples}", 1024.0 if sampled else 0.35 * MB, n, "samples",
                   (0.012 if sampled else 0.005) * n)


def check_simulation_size(orbits: float, period_s: float, sample_time_s: float, model: str,
                          engine: str = "auto", runs: int = 1, chunk: int = 1, asked_runs=None):
    """``simulate --orbits`` (and ``--monte-carlo``: ``runs`` runs, ``chunk`` at a time)."""
    per_orbit = 0.16 * MB + (80.0 * period_s / sample_time_s if model == "nonlinear" else 0.0)
    if model == "nonlinear":
        per_orbit *= 2                                  # the linear reference run
    per_run_orbit_s = (6.5 if engine == "numpy" else 0.05) if model == "nonlinear" else 0.006
    seconds = per_run_orbit_s * orbits * runs
    asked = f"--orbits {orbits:g}" + (f" (with --monte-carlo, {chunk} runs at a time)"
                                      if runs > 1 else "")
    check_run_size(asked, per_orbit * chunk, orbits, "orbits", 0.0 if runs > 1 else seconds)
    if runs > 1:
        check_run_size(f"--monte-carlo {asked_runs}", 1024.0, runs, "runs", seconds,
                       fixed_b=BASE_B + chunk * per_orbit * orbits)


def is_design_file(path: Path) -> bool:
    """Whether ``path`` is a regular file holding a design (a JSON object with a gain K)."""
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, UnicodeDecodeError, ValueError):
        return False
    return isinstance(data, dict) and "K" in data


# --------------------------------------------------------------------------- small helpers of the commands

GAMMA_BAR_CHOICES = ("corrected", "quadrature", "thesis")   # robustmag.model.averaging


def _q_from_args(args):
    if getattr(args, "q", None) is not None:
        return tuple(args.q)
    if getattr(args, "q1", None) is not None:
        return (args.q1, 1.0, 1.0)
    return None


def _averaged_poles_w0(mission, design):
    """Poles of the averaged loop ``A - B Gamma_bar K`` at the nominal inertia [units of w0]; None
    for periodic or dipole gains (their design model is the periodic loop, not the average)."""
    import numpy as np

    if design.periodic or design.gain_input != "torque":
        return None
    from .design.lqr import averaged_model
    variant = {"seed": "thesis"}.get(design.gamma_bar_variant, design.gamma_bar_variant)
    variant = variant if variant in GAMMA_BAR_CHOICES else "corrected"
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


def _out(args, human: str = "", data=None):
    """Print a human message, or the JSON document when ``--json`` was given."""
    if getattr(args, "json", False):
        if data is not None:
            from .report.render import dumps
            print(dumps(data, indent=2))
    elif human:
        print(human)
