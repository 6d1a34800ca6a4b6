"""Tuning of a state-feedback gain on the TRUE periodic loop.

No LMI design of GOCE keeps the true loop's worst-case Floquet radius over the inertia box below
0.9 (see :func:`robustmag.workflows.search.search_design`): the LMIs see either the averaged model
or the true loop at a few design inertias and sampled phases. This module closes the gap with a
direct, derivative-free search on the gain itself, started from an LMI (or any) design, whose
constraints are evaluated on the true periodic loop (:class:`robustmag.model.loop.PeriodicLoop`):

* Floquet spectral radius at the nominal inertia and at every vertex of the inertia box
  ``<= target_rho`` (Magnus-6 monodromy, fixed resolution: ``loop.multipliers(steps=...,
  eig="product")``);
* peak commanded dipole (initial transient from the mission's ``x0`` and steady state under the
  residual dipole) within the magnetorquer limit;
* settling: after ``settling_max_orbits`` (default 3) the transient from the mission's ``x0``
  stays within the settling band (:mod:`robustmag.simulation.metrics`);
* frozen-time bandwidth ``max_t max|eig(A - B Gamma(t) K)|`` at those inertias
  (``loop.bandwidth_rad_s()``) below ``bandwidth_max_rad_s`` (default
  ``0.05 / sample_time_s``): the gain stays slow against the controller's sample rate, so the
  sampled-data controller behaves like the continuous loop the search sees (a faster gain can be
  stable continuously and unstable when sampled);
* optionally (default) the goal itself: roll <= goal_roll and yaw <= goal_yaw;

and whose objective is the score ``roll / goal_roll + yaw / goal_yaw`` of the nominal periodic
steady state (:func:`robustmag.simulation.linear.steady_state`). Constraints enter as penalties
(:data:`PENALTY` times the violation) of a derivative-free Nelder-Mead search.

The free parameters are multiplicative factors ``exp(theta)`` on the entries of the starting gain
that the design model couples (:func:`gain_mask`: the pitch / roll-yaw cross terms of a design on
a diagonal inertia are kept as they are). Signs are kept. The result is **not** a certificate:
run :func:`robustmag.certify` on it (:func:`robustmag.workflows.search.search_design` does, with
the continuous and the sampled-data loop). Theory: docs/designs.md.
"""

from __future__ import annotations

import dataclasses
import math
import time
import warnings

import numpy as np

from .. import validate
from ..design.common import Design
from ..errors import InputError
from ..mission import load_mission
from ..model.dynamics import linear_matrices
from ..model.loop import PeriodicLoop
from ..simulation.linear import simulate_linear, steady_state
from ..simulation.result import beyond_small_angles

GOAL_DEG = (0.5, 0.25)
"""GOCE performance goal: nominal steady roll and yaw amplitudes [deg] under the residual dipole."""

TUNED_KIND = {"lmi": "lmi+tuned", "lqr": "lqr+tuned"}
"""Kind of a tuned design by the kind of its starting design (else ``"custom"``; one of
:data:`robustmag.design.common.DESIGN_KINDS`)."""

PENALTY = {"rho": 1e3, "dipole": 10.0, "bandwidth": 10.0, "settling": 10.0, "goal": 10.0}
"""Penalty weights of the violated constraints (relative violation for dipole and bandwidth)."""


def gain_mask(mission, design) -> np.ndarray:
    """Entries of ``design.K`` that the tuning scales: the couplings of the design model.

    Entry ``K_ij`` (torque axis i, state j) is tuned when state j and the rate ``x_{3+i}`` that
    the torque drives are coupled in the linearised model at the design's inertia (connected
    components of the pattern of ``A(J)``), and ``K_ij != 0``. For a diagonal inertia this is the
    pitch / roll-yaw decoupling; the cross entries (zero for an LQR, solver noise for an LMI) are
    left as they are. With products of inertia every non-zero entry is tuned.
    """
    J = mission.spacecraft.inertia_kgm2 if design.inertia_kgm2 is None else design.inertia_kgm2
    A, _, _ = linear_matrices(np.asarray(J, dtype=float)[None], mission.orbit.rate_rad_s)
    A = np.abs(A[0])
    adj = (A + A.T) > 1e-12 * A.max()
    reach = adj | np.eye(6, dtype=bool)
    for _ in range(6):                                  # transitive closure (6 states)
        reach = reach | ((reach.astype(int) @ reach.astype(int)) > 0)
    mask = reach[3:, :]                                 # torque i drives rate 3 + i
    return mask & (np.asarray(design.K) != 0)


def apply_factors(K, factors) -> np.ndarray:
    """``K * factors`` elementwise, with a validated (3, 6) array of positive factors."""
    F = validate.finite_array(factors, (3, 6), "gain_factors", what="positive factors")
    if np.any(F <= 0):
        raise InputError(f"gain_factors: expected a (3, 6) array of positive finite factors, got "
                         f"{F.tolist()!r}", "gain_factors")
    return np.asarray(K, dtype=float) * F


@dataclasses.dataclass
class TrueLoopEvaluation:
    """Constraint and objective values of one gain on the true loop (see :func:`evaluate_gain`)."""

    rho: float
    roll_deg: float
    pitch_deg: float
    yaw_deg: float
    peak_dipole_Am2: float
    bandwidth_rad_s: float
    settling_excess: float
    score: float
    penalty: float

    @property
    def objective(self) -> float:
        return self.score + self.penalty

    def to_dict(self) -> dict:
        return {**dataclasses.asdict(self), "objective": self.objective}


class _Evaluator:
    """Batched true-loop evaluation of gains for one mission / projection (cached data)."""

    def __init__(self, mission, design, *, target_rho, goal_deg, dipole_limit_Am2,
                 bandwidth_max_rad_s, residual_dipole_Am2, floquet_steps, steps_per_orbit,
                 settling_max_orbits, goal_constraint):
        self.mission, self.design = mission, design
        J = mission.spacecraft.inertia_kgm2
        self.inertias = np.concatenate([J[None], mission.spacecraft.inertia_box.vertices()])
        self.target_rho, self.goal = target_rho, goal_deg
        self.m_lim, self.bw_max = dipole_limit_Am2, bandwidth_max_rad_s
        self.rd = residual_dipole_Am2
        self.steps, self.spo = floquet_steps, steps_per_orbit
        self.settling = settling_max_orbits
        self.goal_constraint = goal_constraint

    def __call__(self, K) -> TrueLoopEvaluation:
        m = self.mission
        d = dataclasses.replace(self.design, K=K)
        inf = TrueLoopEvaluation(*([math.inf] * 9))
        with warnings.catch_warnings(), np.errstate(all="ignore"):
            warnings.simplefilter("ignore", RuntimeWarning)
            try:
                loop = PeriodicLoop(m, d, inertias=self.inertias)
                rho = float(np.max(loop.multipliers(steps=self.steps, eig="product").spectral_radius))
                bw = loop.bandwidth_rad_s()
            except (np.linalg.LinAlgError, FloatingPointError, ValueError):
                return inf
            if not (math.isfinite(rho) and math.isfinite(bw)):
                return inf
            ss = steady_state(m, d, residual_dipole_Am2=self.rd, steps_per_orbit=self.spo)
            if not ss.stable:
                return dataclasses.replace(inf, rho=rho, bandwidth_rad_s=bw)
            every = 5
            n_orb = 2.0 if self.settling is None else max(2.0, math.ceil(self.settling) + 1.0)
            tr = simulate_linear(m, d, orbits=n_orb, residual_dipole_Am2=self.rd,
                                 steps_per_orbit=self.spo, output_per_orbit=self.spo // every)
            excess = 0.0
            if self.settling is not None:
                # transient = response from x0 minus the periodic steady state (same RK4 maps,
                # same phases); after settling_max_orbits it must stay inside the band of
                # robustmag.simulation.metrics: max(5 % of the peak, 10 % of the steady amplitude)
                ang = tr.x[:, :3]
                n_ph = self.spo // every
                ref = ss.x[::every][np.arange(ang.shape[0]) % n_ph, :3]
                band = np.maximum(0.05 * np.max(np.abs(ang), axis=0),
                                  0.1 * np.max(np.abs(ss.x[:, :3]), axis=0))
                late = tr.t_s >= self.settling * m.orbit.period_s - 1e-9
                excess = float(np.max(np.abs(ang[late] - ref[late]) / band))
        peak = float(max(np.max(ss.peak_dipole_Am2), np.max(tr.peak_dipole_Am2)))
        amp = np.asarray(ss.amplitude_deg, dtype=float)
        score = float(amp[0] / self.goal[0] + amp[2] / self.goal[1])
        pen = (PENALTY["rho"] * max(0.0, rho - self.target_rho)
               + PENALTY["dipole"] * max(0.0, peak / self.m_lim - 1.0)
               + PENALTY["bandwidth"] * max(0.0, bw / self.bw_max - 1.0)
               + PENALTY["settling"] * max(0.0, excess - 1.0))
        if self.goal_constraint:
            pen += PENALTY["goal"] * (max(0.0, amp[0] / self.goal[0] - 1.0)
                                      + max(0.0, amp[2] / self.goal[1] - 1.0))
        if not (math.isfinite(peak) and math.isfinite(excess)) or \
                beyond_small_angles(tr.diverged, tr.max_angle_deg):   # non-finite or beyond 90 deg
            pen = math.inf
        return TrueLoopEvaluation(rho, float(amp[0]), float(amp[1]), float(amp[2]), peak, bw, excess,
                                  score, float(pen))


def _positive(value, name):
    return validate.number(value, name, positive=True)


def evaluate_gain(mission, design, *, target_rho: float = 0.88, goal_deg=GOAL_DEG,
                  dipole_limit_Am2=None, bandwidth_max_rad_s=None, residual_dipole_Am2=None,
                  floquet_steps: int = 128, steps_per_orbit: int = 500,
                  settling_max_orbits=3.0, goal_constraint: bool = True) -> TrueLoopEvaluation:
    """The tuning objective of ``design`` (its constraints on the true loop and its score).

    See :func:`tune_gain` for the parameters.
    """
    mission = load_mission(mission)
    ev = _make_evaluator(mission, design, target_rho, goal_deg, dipole_limit_Am2,
                         bandwidth_max_rad_s, residual_dipole_Am2, floquet_steps, steps_per_orbit,
                         settling_max_orbits, goal_constraint)
    return ev(design.K)


def _make_evaluator(mission, design, target_rho, goal_deg, dipole_limit_Am2, bandwidth_max_rad_s,
                    residual_dipole_Am2, floquet_steps, steps_per_orbit, settling_max_orbits,
                    goal_constraint):
    if not isinstance(design, Design):
        raise InputError(f"design: expected a robustmag Design, got {type(design).__name__}", "design")
    target_rho = validate.number(target_rho, "target_rho", lo=0.0, hi=1.0, open_lo=True,
                                 open_hi=True)
    g = validate.vector(goal_deg, 2, "goal_deg", positive=True)
    m_lim = (float(np.min(mission.magnetorquers.m_max_Am2)) if dipole_limit_Am2 is None
             else _positive(dipole_limit_Am2, "dipole_limit_Am2"))
    bw = (0.05 / mission.controller.sample_time_s if bandwidth_max_rad_s is None
          else _positive(bandwidth_max_rad_s, "bandwidth_max_rad_s"))
    rd = (np.asarray(mission.spacecraft.residual_dipole_Am2, dtype=float) if residual_dipole_Am2 is None
          else validate.vector(residual_dipole_Am2, 3, "residual_dipole_Am2"))
    steps = validate.count(floquet_steps, "floquet_steps", 8)
    spo = validate.count(steps_per_orbit, "steps_per_orbit", 50)
    if spo % 5:
        raise InputError(f"steps_per_orbit: expected a multiple of 5, got {spo}", "steps_per_orbit")
    settle = None if settling_max_orbits is None else _positive(settling_max_orbits,
                                                                 "settling_max_orbits")
    return _Evaluator(mission, design, target_rho=target_rho, goal_deg=g, dipole_limit_Am2=m_lim,
                      bandwidth_max_rad_s=bw, residual_dipole_Am2=rd, floquet_steps=steps,
                      steps_per_orbit=spo, settling_max_orbits=settle,
                      goal_constraint=validate.boolean(goal_constraint, "goal_constraint"))


def tune_gain(mission, design, *, target_rho: float = 0.88, goal_deg=GOAL_DEG,
              max_evaluations: int = 4000, dipole_limit_Am2=None, bandwidth_max_rad_s=None,
              residual_dipole_Am2=None, floquet_steps: int = 128, steps_per_orbit: int = 500,
              settling_max_orbits=3.0, goal_constraint: bool = True, start_factors=None,
              simplex_step: float = 0.5,
              restarts: int = 3, progress: bool = False) -> Design:
    """Tune the non-zero entries of ``design.K`` on the true periodic loop (Nelder-Mead).

    Parameters
    ----------
    mission : Mission or str
    design : Design
        Starting design (its ``q`` is kept; its gain is the reference of the factors).
    target_rho : float
        Bound on the Floquet radius at the nominal inertia and the box vertices during the search
        (keep it below the certificate margin: the worst case over the box can lie between the
        vertices).
    goal_deg : (float, float)
        Roll and yaw amplitudes [deg] normalising the score.
    goal_constraint : bool
        Also penalise a roll or yaw amplitude above its goal (so the search aims at meeting each
        goal, not only at a small sum).
    max_evaluations : int
        Budget of true-loop evaluations (about 50 ms each for GOCE).
    dipole_limit_Am2 : float, optional
        Peak dipole bound; default the smallest magnetorquer limit.
    bandwidth_max_rad_s : float, optional
        Frozen-time bandwidth bound [rad/s]; default ``0.05 / mission.controller.sample_time_s``.
    residual_dipole_Am2 : array_like (3,), optional
        Disturbance of the performance run; default the mission's.
    floquet_steps, steps_per_orbit : int
        Resolution of the monodromy (Magnus-6 steps) and of the RK4 performance run.
    settling_max_orbits : float or None
        Settling bound [orbits] at the nominal inertia: from ``settling_max_orbits`` on, the
        transient from the mission's ``x0`` (response minus the periodic steady state) must stay
        within the settling band of :mod:`robustmag.simulation.metrics` (5 % of the peak angle or
        10 % of the steady amplitude, per axis). None = no bound (the score alone then favours
        loops that reach a small steady state after a long, large transient).
    start_factors : array_like (3, 6), optional
        Initial factors (default all ones): resume a previous tuning.
    simplex_step : float
        Edge of the initial Nelder-Mead simplex in log-factor units (0.5: factors of 1.65).
    restarts : int
        Restarts of Nelder-Mead from the best point found, each with half the previous simplex
        edge (within the same evaluation budget): a collapsed simplex is the usual way for
        Nelder-Mead to stall on a penalised objective.
    progress : bool
        tqdm bar over the evaluations.

    Returns
    -------
    Design
        Kind ``"lmi+tuned"`` / ``"lqr+tuned"`` (``"custom"`` for other starts), same ``q``, gain
        ``K_reference * gain_factors``. ``parameters`` are the starting design's plus
        ``"gain_factors"``: without that key they reproduce the reference gain (e.g.
        ``design_lmi(mission, **lmi_parameters)``), and
        ``apply_factors(reference.K, parameters["gain_factors"])`` the tuned one;
        ``info["reference_K"]`` is the reference gain, ``info["tuning"]`` the search record
        (start and final evaluations, budget, time). NOT a certificate: run
        :func:`robustmag.certify`.
    """
    from scipy.optimize import minimize

    mission = load_mission(mission)
    ev = _make_evaluator(mission, design, target_rho, goal_deg, dipole_limit_Am2,
                         bandwidth_max_rad_s, residual_dipole_Am2, floquet_steps, steps_per_orbit,
                         settling_max_orbits, goal_constraint)
    budget = validate.count(max_evaluations, "max_evaluations", 1)
    simplex_step = _positive(simplex_step, "simplex_step")
    restarts = validate.count(restarts, "restarts", 0)
    progress = validate.boolean(progress, "progress")
    if "gain_factors" in design.parameters:
        # a tuned design: tune on from its reference gain
        F_prev = apply_factors(np.ones((3, 6)), design.parameters["gain_factors"])
    else:
        F_prev = np.ones((3, 6))
    K_ref = np.asarray(design.K, dtype=float) / F_prev
    F0 = F_prev if start_factors is None else apply_factors(np.ones((3, 6)), start_factors)
    mask = gain_mask(mission, dataclasses.replace(design, K=K_ref))
    theta0 = np.log(F0[mask])

    def factors(theta):
        F = F0.copy()
        F[mask] = np.exp(theta)
        return F

    best = {"objective": math.inf, "theta": theta0, "eval": None}
    bar = None
    if progress:
        from tqdm import tqdm     # plain bars (no notebook widgets needed)
        bar = tqdm(total=budget, desc="tune gain", unit="eval")
    count = [0]

    def f(theta):
        count[0] += 1
        if bar is not None:
            bar.update(1)
        if count[0] > budget:
            return math.inf
        e = ev(K_ref * factors(theta))
        val = e.objective
        if not math.isfinite(val):
            return 1e6
        if val < best["objective"]:
            best.update(objective=val, theta=np.array(theta), eval=e)
            if bar is not None:
                bar.set_postfix(rho=f"{e.rho:.3f}", roll=f"{e.roll_deg:.3f}", yaw=f"{e.yaw_deg:.3f}")
        return val

    t0 = time.perf_counter()
    start_eval = ev(K_ref * F0)
    step = float(simplex_step)
    runs = []
    try:
        for r in range(restarts + 1):
            left = budget - count[0]
            if left <= len(theta0):
                break
            x0 = best["theta"]
            simplex = np.vstack([x0, x0 + step * np.eye(len(x0))])
            res = minimize(f, x0, method="Nelder-Mead",
                           options={"maxfev": left, "maxiter": left, "xatol": 1e-4, "fatol": 1e-6,
                                    "adaptive": True, "initial_simplex": simplex})
            runs.append({"simplex_step": step, "evaluations": int(res.nfev),
                         "objective": float(best["objective"])})
            step /= 2
    finally:
        if bar is not None:
            bar.close()
    elapsed = time.perf_counter() - t0
    F = factors(best["theta"])
    final = best["eval"] or start_eval
    params = {**design.parameters, "gain_factors": F.tolist()}
    kind = design.kind if design.kind.endswith("+tuned") else TUNED_KIND.get(design.kind, "custom")
    info = {**design.info, "reference_K": K_ref.tolist(), "reference_kind": design.info.get(
                "reference_kind", design.kind),
            "tuning": {"start": start_eval.to_dict(), "final": final.to_dict(),
                       "evaluations": min(count[0], budget), "budget": budget, "time_s": elapsed,
                       "runs": runs,
                       "target_rho": ev.target_rho, "goal_deg": ev.goal.tolist(),
                       "dipole_limit_Am2": ev.m_lim, "bandwidth_max_rad_s": ev.bw_max,
                       "residual_dipole_Am2": ev.rd.tolist(), "floquet_steps": ev.steps,
                       "steps_per_orbit": ev.spo, "settling_max_orbits": ev.settling,
                       "goal_constraint": ev.goal_constraint, "penalty_weights": dict(PENALTY),
                       "tuned_entries": mask.tolist(),
                       "note": "K = K_reference * gain_factors (elementwise), tuned on the true loop; "
                               "any LMI guarantee holds for the reference gain only; not a "
                               "certificate (run robustmag.certify)"}}
    return dataclasses.replace(design, K=K_ref * F, kind=kind, parameters=params, info=info)
