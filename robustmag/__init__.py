"""robustmag: magnetic attitude control of LEO satellites with certificates of the true periodic loop.

Data flow: mission -> model (the periodic loop) -> design -> certificate -> report. Theory and
results: the ``docs/`` folder of the repository.

Most public names are loaded on first use (PEP 562), so that ``import robustmag`` -- and the
command line's ``--help`` -- do not import cvxpy, python-control, numba or matplotlib up front.
"""

from __future__ import annotations

import importlib

from .errors import (InfeasibleDesign, InputError, MissionError, RobustmagError,  # noqa: F401
                     SolverFailure, VerificationError)
# imported now: the function ``certify`` shares its name with the subpackage, whose import would
# otherwise bind ``robustmag.certify`` to the module
from .certify.robust import Certificate, certify  # noqa: E402,F401

__version__ = "0.1.0"

_LAZY = {
    # mission
    "ControllerSpec": "mission", "InertiaBox": "mission", "MagnetorquerSpec": "mission",
    "Mission": "mission", "OrbitSpec": "mission", "SpacecraftSpec": "mission",
    "load_mission": "mission", "shipped_missions": "mission", "FieldSpec": "mission",
    # generic periodic kernels
    "floquet_exponents": "periodic.floquet", "floquet_multipliers": "periodic.floquet",
    "periodic_lqr": "periodic.riccati",
    # model
    "dipole_command": "model.allocation", "projection": "model.allocation",
    "saturate": "model.allocation", "weighted_projection": "model.allocation",
    "gamma_bar": "model.averaging", "linearize": "model.dynamics",
    "DipoleField": "model.field", "field_orbit": "model.field", "field_phase": "model.field", "PeriodicLoop": "model.loop",
    "IGRFField": "model.field", "TiltedDipoleField": "model.field", "TabulatedField": "model.field",
    "field_along_orbit": "model.field", "field_for": "model.field",
    "fit_dipole_parameters": "model.field", "DipoleFit": "model.field",
    "field_family": "model.field_family", "FieldFamily": "model.field_family",
    # design
    "Design": "design.common", "load_design": "design.files", "shipped_designs": "design.files",
    "averaged_model": "design.lqr", "design_lqr": "design.lqr", "design_wood_chen": "design.lqr",
    "design_lmi": "design.lmi", "design_periodic_lqr": "design.periodic_lqr",
    "tune_minimax": "design.minimax",
    "tune_minimax_table": "design.minimax_table",
    "joint_spectral_radius_bounds": "design.jsr", "JSRBounds": "design.jsr",
    "performance_bound": "design.bound", "PerformanceBound": "design.bound",
    # certify, simulation
    "simulate": "simulation.api", "SteadyState": "simulation.linear",
    "steady_state": "simulation.linear", "MonteCarloResult": "simulation.montecarlo",
    "monte_carlo": "simulation.montecarlo",
    # workflows
    "iterate_q1": "workflows.q1", "search_design": "workflows.search",
    "evaluate_gain": "workflows.tuning", "tune_gain": "workflows.tuning",
    "joint_spectral_radius": "workflows.real_field", "RealFieldJSR": "workflows.real_field",
    "prove": "workflows.prove", "check_proof": "workflows.prove", "Proof": "certify.proof",
    "prove_periodic_family": "certify.proof", "ProofCheck": "certify.proof",
}

__all__ = sorted([*_LAZY, "Certificate", "certify", "InfeasibleDesign", "InputError", "MissionError", "RobustmagError",
                  "SolverFailure", "VerificationError", "__version__"])


def __getattr__(name: str):
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'robustmag' has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value          # later look-ups skip this function
    return value


def __dir__():
    return sorted(set(globals()) | set(_LAZY))
