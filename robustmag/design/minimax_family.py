"""The field family of :func:`~robustmag.tune_minimax` (``family_xi_deg``, ``family_goals``).

Along a real orbit the field is, orbit by orbit, close to a dipole of some effective inclination
(:func:`~robustmag.field_family`); a field-phase gain tuned in the mission's dipole alone can be
unstable in the dipoles of the others (GOCE: inclinations below 90 deg, where the cross-track
field changes sign). The family's fields join the minimax problem with goals of their own: every
spectral radius, optionally every steady |angle|, at every inertia; with cross-track corrections
``K_k + sigma L_k`` the corrections act there (``sigma = cot xi - cot xi0``,
:func:`~robustmag.model.field.cross_track_offset`). Theory: docs/designs.md ("Minimax tuning").
"""

from __future__ import annotations

import math

import numpy as np

from .. import validate
from ..errors import InputError

#: Defaults of ``tune_minimax(family_goals=...)``: the goals in the family's dipole fields.
FAMILY_GOALS = {"rho_limit": 0.8, "angle_limit_deg": None}


def family_settings(design, family_xi_deg, family_goals) -> dict:
    """Checked ``MinimaxProblem`` settings of the family fields (empty without them)."""
    if family_xi_deg is None:
        if family_goals is not None:
            raise InputError("family_goals: given without family_xi_deg (the family's "
                             "inclinations)", "family_goals")
        return {}
    try:
        fx = [float(x) for x in np.atleast_1d(family_xi_deg)]
    except (TypeError, ValueError):
        fx = None
    if not fx or not all(math.isfinite(x) and abs(math.sin(math.radians(x))) >= 0.05
                         for x in fx):
        raise InputError(f"family_xi_deg: expected inclinations [deg] of fields that turn in "
                         f"the orbit plane (|sin xi| >= 0.05), got {family_xi_deg!r}",
                         "family_xi_deg")
    if design.schedule != "field":
        raise InputError("family_xi_deg: several fields need a field-phase schedule (schedule="
                         "'field'): an orbit-phase gain assumes one field", "family_xi_deg")
    g = dict(FAMILY_GOALS)
    if family_goals is not None:
        if not isinstance(family_goals, dict) or set(family_goals) - set(FAMILY_GOALS):
            extra = (sorted(set(family_goals) - set(FAMILY_GOALS))
                     if isinstance(family_goals, dict) else family_goals)
            raise InputError(f"family_goals: expected a dict with keys among "
                             f"{sorted(FAMILY_GOALS)}, got {extra!r}", "family_goals")
        g.update(family_goals)
    lim = {k: (None if g[k] is None
               else validate.number(g[k], f"family_goals[{k!r}]", positive=True))
           for k in FAMILY_GOALS}
    if all(v is None for v in lim.values()):
        raise InputError("family_goals: expected at least one goal (rho_limit or "
                         "angle_limit_deg), got none", "family_goals")
    return {"family_xi_deg": fx, "family_rho_limit": lim["rho_limit"],
            "family_angle_limit_deg": lim["angle_limit_deg"]}


#: ``tune_minimax(cross_track=...)``'s values besides the booleans.
CROSS_TRACK_MODES = (False, True, "two-sided")


def correction_sides(design, cross_track) -> int:
    """Sides of the cross-track corrections to tune: 0 (none), 1 (``L_k``, linear in
    ``sigma``) or 2 (``L_k`` where ``sigma >= 0`` and ``Ln_k`` where ``sigma < 0``:
    ``cross_track="two-sided"``, or a design that has both). A design's corrections keep being
    tuned; one-sided corrections become two-sided, from ``Ln_k = L_k`` (the same gain)."""
    if not (cross_track is False or cross_track is True or cross_track == "two-sided"):
        raise InputError(f"cross_track: expected one of {list(CROSS_TRACK_MODES)}, got "
                         f"{cross_track!r}", "cross_track")
    if cross_track == "two-sided" or design.cross_track_gains_negative is not None:
        return 2
    return int(bool(cross_track) or design.cross_track_gains is not None)


def side_offsets(s, sides: int) -> np.ndarray:
    """The offsets (sides, ...) the corrections multiply: ``sigma`` (one side), or
    ``(max(sigma, 0), min(sigma, 0))``."""
    s = np.asarray(s, dtype=float)
    return s[None] if sides == 1 else np.stack([np.maximum(s, 0.0), np.minimum(s, 0.0)])


def initial_corrections(design, sides: int, shape, scale) -> np.ndarray:
    """The design's corrections (sides, N, 3, nx) on the scaled state (zeros without; the
    side ``sigma < 0`` of one-sided corrections: ``L_k``)."""
    L = design.cross_track_gains
    if L is None:
        return np.zeros((sides, *shape))
    Ln = L if design.cross_track_gains_negative is None else design.cross_track_gains_negative
    return np.stack([L, Ln][:sides]).astype(float) * scale


def corrections_parameters(L, Ln, L0, scale, colscale) -> np.ndarray:
    """Parameters of the corrections ``L`` and ``Ln`` (physical units; None: the start's
    ``L0`` (sides, N, 3, nx), ``Ln`` None with two sides: ``L``) in a problem's scaling."""
    if L is None:
        return np.zeros(L0.size)
    Ls = [L, L if Ln is None else Ln][:L0.shape[0]]
    return ((np.asarray(Ls, dtype=float) * scale - L0) / colscale).ravel()
