"""Exceptions of robustmag.

Every exception subclasses a builtin so that callers can catch it generically, and carries the
data that explains it (the offending field, the solver status, ...).
"""

from __future__ import annotations


class RobustmagError(Exception):
    """Base class of every robustmag exception."""


class InputError(RobustmagError, ValueError):
    """A value given to a public function is invalid (wrong shape, NaN, out of range).

    Attributes
    ----------
    field : str or None
        Name of the offending argument or field.
    """

    def __init__(self, message: str, field: str | None = None):
        super().__init__(message)
        self.field = field


class MissionError(InputError):
    """A mission description (TOML file or spec object) is invalid; ``field`` names the field."""


class SolverFailure(RobustmagError, RuntimeError):
    """A numerical solver did not return a usable (optimal) solution.

    Attributes
    ----------
    status : str
        Status string reported by the solver.
    solver : str
        Name of the solver.
    """

    def __init__(self, message: str, status: str = "", solver: str = ""):
        super().__init__(message)
        self.status = status
        self.solver = solver


class InfeasibleDesign(SolverFailure):
    """An LMI design problem is infeasible; the message says which constraint to relax."""


class VerificationError(RobustmagError, RuntimeError):
    """A solver's answer failed the independent numpy re-verification."""
