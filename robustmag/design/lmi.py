"""LMI robust state feedback over the inertia polytope: :func:`design_lmi`.

The synthesis is split by concern (theory: docs/designs.md):

* :mod:`robustmag.design.lmi_options` -- the parameter schema and its resolution against the
  mission's ``[controller.lmi]`` record (done once, in one place);
* :mod:`robustmag.design.lmi_formulations` -- the scaled data and the LMIs: the averaged
  descriptor LMIs affine in J, and the periodic-loop LMI;
* :mod:`robustmag.design.lmi_solver` -- the cvxpy problem, the solve and the status mapping (the
  only module of robustmag that imports cvxpy);
* :mod:`robustmag.design.lmi_verify` -- the independent numpy re-verification.

:func:`design_lmi` is a pure LMI synthesis. A gain tuned afterwards on the true loop is another
design (``kind="lmi+tuned"``): made by :func:`robustmag.tune_gain`, shipped as a file and read by
:func:`robustmag.load_design` (e.g. ``rm.load_design("goce-tuned")``).

What is proven and what is not
------------------------------
*Averaged* (LMI solved, then re-verified in numpy at every vertex with a margin): for every
inertia of the convex hull of the design inertias, the averaged closed loop
``A(J) - B(J) Gamma_bar K`` has its poles in the requested region (decay rate, disk, sector), the
performance bound holds (at the nominal inertia, or everywhere with ``performance_at="all"``)
and the ideal torque stays within the dipole budget on the invariant ellipsoid. Nothing about the
**true periodic loop** ``A(J) - B(J) Gamma(q, b(t)) K``: averaging only holds for loops slow
against the orbit rate (docs/averaging.md), and on GOCE the averaged designs are in fact unstable
on the true loop unless they are heavily regularised.

*Periodic*: for each design inertia, a periodic quadratic Lyapunov function meets the decay and
L2-gain LMI at the sampled phases (not between them: the verification adds the Floquet
multipliers of those loops). No claim for inertias outside the design set.

Over the whole inertia box the true loop is only ever checked by :mod:`robustmag.certify`
(vertices, samples, worst-case search), which :func:`robustmag.workflows.search.search_design`
runs on every candidate.
"""

from __future__ import annotations

import dataclasses
import math
import time
import warnings

from ..errors import InfeasibleDesign, InputError, SolverFailure, VerificationError  # noqa: F401
from .. import validate
from ..mission import load_mission
from .common import Design
from .periodic_lmi import design_periodic_lmi
from .lmi_formulations import (FIELD_SAMPLES_PER_ORBIT, LMIProblem, LMISolution,  # noqa: F401
                               build_problem, field_bounds, fluctuation_matrix, lmi_problem)
from .lmi_options import (A_REF_RAD, AVERAGED_ONLY, DEFAULTS, LOOPS, OBJECTIVES,  # noqa: F401
                          PERFORMANCE_AT, PERIODIC_ONLY, SCHEMA, SOLVERS, VERTEX_SETS,
                          resolve_options)

__all__ = ["AVERAGED_ONLY", "DEFAULTS", "LMIProblem", "LMISolution", "LOOPS", "OBJECTIVES",
           "PERFORMANCE_AT", "PERIODIC_ONLY", "SOLVERS", "VERTEX_SETS", "design_lmi",
           "field_bounds", "fluctuation_matrix", "lmi_problem"]


GAIN_STRUCTURES = ("constant", "periodic")
"""``gains=`` of :func:`design_lmi`: one constant gain, or N orbit-phase-scheduled gains."""

_RELAX_HINTS = {
    "gain": "the dipole budget (raise dipole_limit_Am2 or shrink excursion, or pass "
            "dipole_limit_Am2=inf)",
    "disk": "the bandwidth bound (raise max_natural_freq_w0, or inf)",
    "sector": "the damping sector (lower min_damping, or 0)",
    "decay": "the decay rate (lower decay_rate_w0)",
}


def _diagnose(prob: LMIProblem) -> str:
    groups = prob.active_groups()
    found = []
    for g in ("gain", "disk", "sector", "decay"):
        if g not in groups:
            continue
        trial = [x for x in groups if x != g]
        if g == "decay":
            trial_prob = dataclasses.replace(prob, alpha=0.0)
            trial = groups
        else:
            trial_prob = prob
        try:
            trial_prob.solve(groups=trial, objective=False)
        except SolverFailure:
            continue
        found.append(g)
    if found:
        return ("relax " + " or ".join(_RELAX_HINTS[g] for g in found)
                + (": dropping it alone makes the LMIs feasible" if len(found) == 1 else
                   ": dropping any one of them alone makes the LMIs feasible"))
    return ("no single relaxation (gain bound, bandwidth disk, damping sector, decay rate -> 0) "
            "restores feasibility; use fewer vertices (vertices='nominal') to test whether the "
            "robustness over the box is the obstacle, or other projection weights q")


def design_lmi(mission, *, q=None, gamma_bar=None, objective=None, decay_rate_w0=None,
               max_natural_freq_w0=None, min_damping=None, dipole_limit_Am2=None, excursion=None,
               angle_weights=None, control_weight=None, fluctuation_weight=None, lq_W=None, lq_R=None,
               x0=None, vertices=None, performance_at=None, loop=None, phases=None, dilation=None,
               solver=None, margin=None, gain_factors=None, diagnose: bool = True, gains=None,
               gain_input=None, fields=None) -> Design:
    """Robust state feedback from LMIs over the inertia polytope (theory: docs/designs.md).

    ``gains="periodic"`` selects the **robust periodic LMI**: orbit-phase-scheduled gains over
    the box vertices and the nominal inertia, one slack per phase
    (:func:`robustmag.design.periodic_lmi.design_periodic_lmi`, which documents its options:
    ``objective`` ("gain" or "hinf"), ``phases``, ``decay_rate_w0``, ``angle_weights``, ``control_weight``, ``vertices``,
    ``gain_input``, ``q``, ``solver``, ``margin``, ``fields``; the mission's ``[controller.lmi]``
    record, which describes the constant-gain synthesis, is not used). The default
    ``gains="constant"`` is the constant-gain synthesis below.

    A pure LMI synthesis: the returned gain is the verified LMI gain (``kind="lmi"``). Every
    keyword left as None takes its value from ``mission.controller.lmi`` (the mission's recorded
    LMI inputs) when present, else from :data:`DEFAULTS` (resolution:
    :func:`robustmag.design.lmi_options.resolve_options`); ``design_lmi(mission, **d.parameters)``
    reproduces a design ``d``. A gain tuned on the true loop is not an LMI design: see
    :func:`robustmag.tune_gain` and :func:`robustmag.load_design` (``rm.load_design("goce-tuned")``
    is the certified tuned GOCE design).

    Parameters
    ----------
    mission : Mission or str
        Mission (or shipped name / TOML path).
    q : array_like (3,), optional
        Projection weights (only ratios matter); default the mission's ``controller.q``.
    gamma_bar : {"corrected", "quadrature", "thesis"}
        Orbit average of the projection the design uses (docs/averaging.md); ``"thesis"`` is the
        closed form (4.8) of the thesis (Introzzi 2010, see docs/references.md), ``"seed"`` a
        deprecated alias of it.
    objective : {"hinf", "h2", "lq"}
        ``"hinf"``: minimise the H-infinity bound gamma from the disturbance torque (normalised by
        ``|m0| max|b|``, the residual-dipole torque scale [N m]) to the weighted attitude angles
        [deg] (and the weighted ideal torque); ``"h2"``: minimise the H2 bound (time in orbit
        radians); ``"lq"``: minimise the guaranteed LQ cost ``int x^T W x + u^T R u dt``, averaged
        over the initial states ``diag(|x0|) s``, ``s`` in {-1, 1}^6 (an upper bound on it for
        every design inertia with a performance LMI). With ``loop="periodic"``: H-infinity (L2
        gain) from the residual dipole ``m0(t) / |m0|`` to the weighted angles [deg] on the true
        loop.
    decay_rate_w0 : float
        Decay rate alpha in units of the orbit rate w0 (>= 0). Averaged loop: poles with
        ``Re(lambda) < -alpha w0``. Periodic loop: the true loop decays at least like
        ``exp(-alpha w0 t)`` at the design inertias (``rho <= exp(-2 pi alpha)``, at the sampled
        phases).
    max_natural_freq_w0 : float
        Pole disk ``|lambda| <= max_natural_freq_w0 * w0`` (units of w0; ``inf`` = no bound). Keeps
        the loop slow against the orbit rate, where averaging holds.
    min_damping : float
        Damping sector ``-Re(lambda) >= min_damping |lambda|`` (0 = none).
    dipole_limit_Am2 : float
        Dipole budget [A m^2]; default the smallest magnetorquer limit; ``inf`` = no gain bound.
        It is translated into the ideal-torque bound ``T_max = m_lim min|b| / max||Gamma(q, b)||``
        (over the orbit), which guarantees ``|m| <= ||Gamma|| |T_mi| / |b| <= m_lim`` for the
        commanded dipole ``m = b x Gamma T_mi / |b|^2``; the LMI imposes ``|K x| <= T_max`` on the
        invariant ellipsoid ``{x^T P x <= 1}`` (P = X^-1 the Lyapunov matrix) that contains the
        excursion box.
    excursion : array_like (6,)
        Half-widths of the expected state box [rad x3, rad/s x3]; default ``|mission.x0|``.
    angle_weights : array_like (3,)
        Weights of roll, pitch, yaw [deg] in the performance output (H-infinity, H2).
    control_weight : float
        Weight of ``u / T_max`` in the performance output (0 = none).
    fluctuation_weight : float
        Weight of the *averaging-error* output ``M^1/2 u`` (see :func:`fluctuation_matrix`): the
        orbit-RMS angular acceleration that the true projection ``Gamma(q, b(t))`` adds to the
        averaged ``Gamma_bar`` (scaled units, deg per orbit-radian^2). It penalises gains that lean
        on torque directions the projection only delivers in bursts, which is what makes averaged
        designs fail on the true loop (docs/designs.md). For ``"lq"`` it adds ``fw^2 M`` to the
        scaled input weight.
    lq_W, lq_R : array_like, optional
        LQ weights (6 / 3 diagonal or full); default the mission's LQR weights.
    x0 : array_like (6,), optional
        Initial state of the LQ cost; default the mission's.
    vertices : {"box", "nominal", "box+nominal"} or array_like (n, 3, 3)
        Design inertias: the 2^p vertices of the uncertainty box, the nominal inertia, both, or
        explicit inertias [kg m^2]. Default ``"box+nominal"`` for the averaged loop (GOCE's
        nominal inertia lies outside its box) and ``"nominal"`` for the periodic loop.
    solver : {"CLARABEL", "SCS"}
        Conic solver (through cvxpy).
    margin : float
        Strictness margin of every LMI (scaled units): ``F <= -margin I``; the numpy re-check
        requires half of it.
    performance_at : {"nominal", "all"}
        Impose the performance LMI at the nominal inertia only (default; added to the design set if
        missing) -- the other design inertias get the stability, region and gain constraints -- or
        at every design inertia (robust performance; one common bound).
    loop : {"averaged", "periodic"}
        ``"averaged"``: LMIs on the orbit-averaged model (all options above).
        ``"periodic"``: LMIs on the **true periodic loop** ``A(J) - B(J) Gamma(q, b(t)) K`` at
        ``phases`` orbit phases (see Notes); supports ``objective="hinf"`` with the residual dipole
        as the disturbance, ``decay_rate_w0`` (true-loop decay), the angle and control weights; the
        averaged-only options (:data:`AVERAGED_ONLY`) do not apply: an error if given in the call,
        and an error in the mission's record if the record itself sets ``loop = "periodic"``
        (otherwise they are the record's defaults for the averaged loop, listed as unused in
        ``info["parameter_sources"]``). Default vertices: ``"nominal"``.
        If ``loop`` is not given, a call that sets an averaged-only option (or
        ``objective="h2"``/``"lq"``) uses ``"averaged"``; otherwise the recorded value, else
        :data:`DEFAULTS` (``"periodic"``).
    phases : int
        Phase nodes per orbit of the periodic LMI (8..720).
    dilation : float
        Fixed scalar lambda > 0 of the dilated periodic LMI (a line-search parameter).
    gain_factors : None
        Removed: ``design_lmi`` no longer applies tuning factors (any value but None raises
        :class:`InputError`; ``"none"``, which used to disable the mission's recorded factors, is
        accepted with a DeprecationWarning). Tune with :func:`robustmag.tune_gain`, load a shipped
        tuned design with :func:`robustmag.load_design`, or apply factors to an LMI gain with
        :func:`robustmag.workflows.tuning.apply_factors`.
    diagnose : bool
        On infeasibility, re-solve with each constraint group dropped to say which to relax.

    Returns
    -------
    Design
        ``kind="lmi"``, ``parameters`` = the resolved keywords (JSON), ``info`` = synthesis time,
        solver status, bounds in physical units, the verification report.

    Raises
    ------
    InputError
        Invalid parameter.
    InfeasibleDesign
        The LMIs are infeasible; the message says which constraint to relax.
    SolverFailure
        Any solver status other than ``"optimal"``.
    VerificationError
        The solution fails the numpy re-check (see :meth:`LMIProblem.verify`).

    Notes
    -----
    Descriptor form at each vertex (scaled units, docs/designs.md):
    ``E dx/dt = A_t x + B_t Gamma_bar u + B_t w``, ``u = -K x``. Decision variables, common to all
    vertices: ``X = X^T > 0`` (6x6), ``Y = K X`` (3x6), and one free Finsler multiplier per LMI
    group; ``Z(J) = A_t(J) X - B_t Gamma_bar Y`` is affine in J. With ``A_cl X = E^-1 Z``, every
    classical dual LMI (written with ``A_cl X``) is ``T^T Psi T < 0`` where ``T`` substitutes
    ``u = E^-1 y``; by Finsler's lemma it is equivalent (for one J) to
    ``Psi + sym(U [E, -I]) < 0`` with U free -- affine in (E, A_t). The groups:

    * decay:   ``2 alpha X + A_cl X + X A_cl^T < 0``
    * disk:    ``[[-r X, A_cl X], [X A_cl^T, -r X]] < 0``
    * sector:  ``[[s (A_cl X + X A_cl^T), c (A_cl X - X A_cl^T)], [., s (...)]] < 0``,
      ``s = sin(acos zeta)``, ``c = zeta``
    * H-inf (bounded real lemma): ``[[A_cl X + X A_cl^T, B_w, X C^T - Y^T D^T], [., -gamma I, 0],
      [., 0, -gamma I]] < 0``; H2: ``[[A_cl X + X A_cl^T, B_w], [., -I]] < 0``,
      ``[[Xi, C X - D Y], [., X]] > 0``, min trace Xi; LQ: ``[[A_cl X + X A_cl^T, X W^1/2, Y^T R^1/2],
      [., -I, 0], [., 0, -I]] < 0``, ``[[Xi, D], [D, X]] >= 0`` with ``D = diag(|x0|)``, min
      trace Xi (so ``x^T X^-1 x`` bounds the cost from every x, and trace Xi its mean over the
      corners of the box ``diag(|x0|)``); the weights are normalised by the nominal Riccati
      solution for conditioning, and the costs are reported in physical units;
    * gain: ``[[1, x_c^T], [x_c, X]] >= 0`` at the 64 corners x_c of the excursion box and
      ``[[X, Y^T / T_max], [Y / T_max, I]] >= 0`` (i.e. ``|K x| <= T_max`` on the ellipsoid).

    Only the common X makes the groups conservative (as for every multi-objective LMI design).

    Periodic loop (``loop="periodic"``): for the true loop ``E x' = (A_t - B_t Gamma(t) K) x +
    B_w(t) w`` with ``B_w(t) = -B_t [b(t)]x |m0|`` (residual dipole torque ``m0 x b``), a periodic
    ``P(t) > 0`` with ``P' + 2 alpha P + A_cl^T P + P A_cl + C^T C / gamma + P B B^T P / gamma < 0``
    proves decay rate alpha and L2 gain gamma. By Finsler's lemma with the multiplier
    ``[lambda F; F; 0]`` and the congruence ``diag(G, G, I)``, ``G = F^-T``, this becomes, with
    ``P~ = G^T P G``, ``L = K G`` (so ``K = L G^-1``, G common to all phases and inertias)::

        [[P~' + 2 alpha P~ + lambda sym(A_t G - B_t Gamma L), *, *, *],
         [P~ + A_t G - B_t Gamma L - lambda G^T E, -sym(E G), *, *],
         [lambda B_w^T, B_w^T, -gamma I, *],
         [C G - D L, 0, 0, -gamma I]] < 0

    at every phase node (P~ piecewise linear, both one-sided derivatives), with one P~ per design
    inertia. Affine in (E, A_t, Gamma(t), B_w(t)). Sampled phases are not a proof between the nodes;
    the verification therefore also computes the Floquet multipliers of the true loop at the
    design inertias and rejects an unstable one.
    """
    t0 = time.perf_counter()
    _reject_gain_factors(gain_factors)
    gains = "constant" if gains is None else validate.choice(gains, GAIN_STRUCTURES, "gains")
    if gains == "periodic":
        constant_only = {"gamma_bar": gamma_bar,
                         "max_natural_freq_w0": max_natural_freq_w0, "min_damping": min_damping,
                         "dipole_limit_Am2": dipole_limit_Am2, "excursion": excursion,
                         "fluctuation_weight": fluctuation_weight, "lq_W": lq_W, "lq_R": lq_R,
                         "x0": x0, "performance_at": performance_at, "loop": loop,
                         "dilation": dilation}
        bad = sorted(k for k, v in constant_only.items() if v is not None)
        if bad:
            raise InputError(f"{bad[0]}: an option of the constant-gain LMI; gains='periodic' takes "
                             "objective, phases, decay_rate_w0, angle_weights, control_weight, "
                             "vertices, gain_input, q, solver, margin, fields", bad[0])
        return design_periodic_lmi(mission, objective=objective, phases=phases, decay_rate_w0=decay_rate_w0,
                                   angle_weights=angle_weights, control_weight=control_weight,
                                   vertices=vertices, gain_input=gain_input, q=q, solver=solver,
                                   margin=margin, fields=fields)
    for name, value in (("gain_input", gain_input), ("fields", fields)):
        if value is not None:
            raise InputError(f"{name}: only for gains='periodic' (the constant-gain LMI commands "
                             "the torque through the projection in the mission's field)", name)
    mission = load_mission(mission)
    options = resolve_options(mission, {
        "q": q, "gamma_bar": gamma_bar, "objective": objective, "decay_rate_w0": decay_rate_w0,
        "max_natural_freq_w0": max_natural_freq_w0, "min_damping": min_damping,
        "dipole_limit_Am2": dipole_limit_Am2, "excursion": excursion, "angle_weights": angle_weights,
        "control_weight": control_weight, "fluctuation_weight": fluctuation_weight, "lq_W": lq_W,
        "lq_R": lq_R, "x0": x0, "vertices": vertices, "performance_at": performance_at,
        "loop": loop, "phases": phases, "dilation": dilation, "solver": solver, "margin": margin})
    diagnose = validate.boolean(diagnose, "diagnose")
    prob = build_problem(options)
    try:
        sol = prob.solve()
    except InfeasibleDesign as exc:
        p = prob.params
        if prob.loop == "periodic":
            raise InfeasibleDesign(
                f"periodic LMI design infeasible ({exc.status}, {exc.solver}) at {len(prob.inertias)} "
                f"inertia(s) with decay_rate_w0={p['decay_rate_w0']}, dilation={p['dilation']}, "
                f"phases={p['phases']}: lower decay_rate_w0 (the true-loop decay asked for), try another "
                "dilation (e.g. 3 or 30) or other projection weights q, or drop the hardest inertias "
                "from vertices", exc.status, exc.solver) from None
        head = (f"LMI design infeasible ({exc.status}, {exc.solver}) at {len(prob.inertias)} design "
                f"inertia(s) "
                f"with decay_rate_w0={p['decay_rate_w0']}, max_natural_freq_w0="
                f"{p['max_natural_freq_w0']}, min_damping={p['min_damping']}, dipole_limit_Am2="
                f"{p['dipole_limit_Am2']} (ideal torque <= {prob.torque_limit_Nm:.3g} N m on the "
                "ellipsoid containing the excursion box)")
        hint = _diagnose(prob) if diagnose else "re-run with diagnose=True to find the constraint to relax"
        raise InfeasibleDesign(f"{head}; {hint}", exc.status, exc.solver) from None
    report = prob.verify(sol)
    K = prob.gain_physical(sol.K_hat)
    dt = time.perf_counter() - t0
    info = {"synthesis_time_s": dt, "solve_time_s": sol.solve_time_s, "solver": sol.solver,
            "status": sol.status, "n_vertices": len(prob.inertias),
            "torque_limit_Nm": prob.torque_limit_Nm, "field_min_T": prob.field_min_T,
            "gamma_norm_max": prob.gamma_norm_max, "disturbance_scale_Nm": prob.disturbance_scale_Nm,
            "verification": report,
            "proven": "averaged model only: poles in the region, performance bound and torque bound "
                      "for every inertia in the convex hull of the design vertices",
            "not_proven": "stability of the true periodic loop (run robustmag.certify)"}
    if prob.loop == "periodic":
        info.pop("torque_limit_Nm")
        info.pop("disturbance_scale_Nm")
        info["disturbance_scale_Am2"] = prob.disturbance_scale_Nm
        info["proven"] = (
            f"true periodic loop at each design inertia, at the {prob.phases} sampled orbit phases: a "
            "periodic quadratic Lyapunov function (piecewise linear between the nodes) meets the "
            f"dissipation LMI, i.e. decay rate {prob.alpha} w0 "
            f"(rho <= {math.exp(-2 * math.pi * prob.alpha):.4f}) "
            "and L2 gain hinf_gamma from the residual dipole m0(t)/|m0| to the weighted angles [deg]")
        info["not_proven"] = ("the loop between the phase nodes (checked by the Floquet multipliers in "
                              "verification.floquet_rho) and the inertias not in the design set (run "
                              "robustmag.certify)")
        info["hinf_gamma"] = sol.scalars["gamma"]
        info["hinf_gamma_deg_per_Am2"] = sol.scalars["gamma"] / prob.disturbance_scale_Nm
    elif prob.objective == "hinf":
        info["hinf_gamma"] = sol.scalars["gamma"]
        info["hinf_gamma_rad_per_Nm"] = sol.scalars["gamma"] * A_REF_RAD / prob.disturbance_scale_Nm
    elif prob.objective == "h2":
        info["h2_bound_sq"] = sol.scalars["nu"]
    else:
        info["lq_cost_bound"] = report["lq_cost_bound"]
        info["lq_x0_cost_bound"] = report["lq_x0_cost_bound"]
    info["parameter_sources"] = {k: v for k, v in options.sources.items()
                                 if v not in ("default", "unused")}
    return Design(K=K, q=prob.q, kind="lmi", gamma_bar=prob.Gb,
                  gamma_bar_variant=prob.params["gamma_bar"],
                  inertia_kgm2=prob.mission.spacecraft.inertia_kgm2, parameters=dict(prob.params),
                  info=info, mission=prob.mission.name)


def _reject_gain_factors(gain_factors):
    if gain_factors is None:
        return
    if isinstance(gain_factors, str) and gain_factors == "none":
        warnings.warn("design_lmi(gain_factors='none') is deprecated: design_lmi never applies "
                      "tuning factors now (it is a pure LMI synthesis); drop the argument",
                      DeprecationWarning, stacklevel=3)
        return
    raise InputError("gain_factors: design_lmi is a pure LMI synthesis and no longer applies "
                     "tuning factors; tune the LMI gain with rm.tune_gain, load a shipped tuned "
                     "design with rm.load_design (e.g. 'goce-tuned'), or apply factors to an LMI "
                     "gain with robustmag.workflows.tuning.apply_factors(design.K, factors)",
                     "gain_factors")
