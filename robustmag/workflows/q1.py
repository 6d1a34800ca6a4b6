"""The thesis's iterative choice of the projection weight q1 (Introzzi 2010, see docs/references.md,
section 5.2.1): LQR designs on the averaged model, judged by simulations of the true loop."""

from __future__ import annotations

import numpy as np

from .. import validate
from ..design.common import Design
from ..design.lqr import design_lqr
from ..errors import InputError
from ..mission import load_mission
from ..model.averaging import GAMMA_BAR_ALIASES, GAMMA_BAR_VARIANTS
from ..simulation.linear import simulate_linear
from ..simulation.result import beyond_small_angles

OBJECTIVES = ("roll_yaw", "roll", "settling")
"""Objectives of :func:`iterate_q1`."""


def iterate_q1(mission, *, candidates=None, gamma_bar: str = "corrected", orbits: float = 8.0,
               residual_dipole_Am2=None, objective: str = "roll_yaw", improvement_tol: float = 0.05,
               q1_start: float = 1.0, max_iter: int = 10, W=None, R=None) -> tuple[Design, list[dict]]:
    """The thesis's iterative choice of q1 (section 5.2.1), with q2 = q3 = 1.

    Design K with the current q1; simulate the true periodic loop with K and every candidate q1
    in Gamma(q, t); pick the smallest candidate whose objective is within ``improvement_tol``
    (relative) of the best one (the thesis: "larger values bring no significant improvement");
    redesign with it; stop when the chosen q1 equals the one the gain was designed with.

    Parameters
    ----------
    candidates : sequence of float, optional
        Values of q1 to try (default 1, 2, ..., 20).
    objective : {"roll_yaw", "roll", "settling"}
        ``"roll_yaw"``: sum of the steady roll and yaw amplitudes [deg]; ``"roll"``: steady roll;
        ``"settling"``: settling time in orbits. A run that diverged (non-finite state) or went
        beyond 90 deg scores +inf.
    residual_dipole_Am2 : array_like (3,), optional
        Disturbance of the evaluation runs; default the mission's residual dipole.

    Returns
    -------
    design : Design
        The final design (q1 of the fixed point, or of the last iteration).
    history : list of dict
        One entry per iteration: designed q1, objective per candidate, chosen q1.
    """
    mission = load_mission(mission)
    objective = validate.choice(objective, OBJECTIVES, "objective")
    gamma_bar = validate.choice(gamma_bar, GAMMA_BAR_VARIANTS, "gamma_bar", aliases=GAMMA_BAR_ALIASES)
    orbits = validate.number(orbits, "orbits", positive=True)
    improvement_tol = validate.number(improvement_tol, "improvement_tol", nonnegative=True)
    q1_start = validate.number(q1_start, "q1_start", positive=True)
    max_iter = validate.count(max_iter, "max_iter", 1)
    cands = np.arange(1.0, 21.0) if candidates is None else np.asarray(candidates, dtype=float)
    if cands.ndim != 1 or cands.size == 0 or np.any(~np.isfinite(cands)) or np.any(cands <= 0):
        raise InputError("candidates: expected a non-empty list of positive q1 values", "candidates")
    rd = mission.spacecraft.residual_dipole_Am2 if residual_dipole_Am2 is None else \
        validate.vector(residual_dipole_Am2, 3, "residual_dipole_Am2")

    def score(sim):
        if beyond_small_angles(sim.diverged, sim.max_angle_deg):   # non-finite or beyond 90 deg
            return np.inf
        a = sim.steady_amplitude_deg
        if objective == "roll_yaw":
            return float(a[0] + a[2])
        if objective == "roll":
            return float(a[0])
        return float(sim.settling_orbits)

    q1 = float(q1_start)
    history = []
    design = None
    for _ in range(max_iter):
        design = design_lqr(mission, q=(q1, 1.0, 1.0), gamma_bar=gamma_bar, W=W, R=R)
        scores = []
        for c in cands:
            sim = simulate_linear(mission, design.with_q((c, 1.0, 1.0)), orbits=orbits,
                                  residual_dipole_Am2=rd)
            scores.append(score(sim))
        scores = np.array(scores)
        best = np.min(scores)
        ok = scores <= best * (1 + improvement_tol) if np.isfinite(best) else np.isfinite(scores)
        chosen = float(cands[np.argmax(ok)]) if np.any(ok) else q1
        history.append({"designed_q1": q1, "candidates": cands.tolist(), "scores": scores.tolist(),
                        "chosen_q1": chosen})
        if chosen == q1:
            break
        q1 = chosen
    return design, history
