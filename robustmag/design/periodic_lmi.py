"""Robust periodic (orbit-phase-scheduled) state feedback from LMIs over the inertia box.

The constant-gain LMIs of :mod:`robustmag.design.lmi` share one slack (one Lyapunov-dilation
matrix) over the whole orbit, because a constant gain ``K = L G^-1`` forces it; on GOCE that
is infeasible or numerically fragile over the inertia box. A gain scheduled on the orbit phase
has one slack **per phase** and is found by one convex program (theory: docs/designs.md,
"Robust periodic LMI").

Design model (scaled units of :mod:`robustmag.design.lmi_formulations`: ``tau = w0 t``, angles in
degrees, rates in deg per orbit radian, inertia in ``J_ref``): the orbit is cut in ``N`` equal
phases ``[k T / N, (k + 1) T / N)``; on phase k the gain ``K_k`` is constant, the input matrix is
its phase average ``B_k`` (dipole input: ``-[b_k]x``, torque input: ``Gamma(q, b_k)``) and the
one-step (forward Euler, ``h = 2 pi / N``) descriptor model is::

    E(J) x_{k+1} = (E(J) + h (A_t(J) - B_t B_k K_k)) x_k + h B_t B_w,k w_k

with ``E = blkdiag(I3, J_hat)`` and ``A_t`` **affine in the entries of J**. In the coordinates
``x~ = E x`` (angles and angular momenta) and with the change of variables ``Y_k = K_k H_k``,
the dual dilated bounded-real lemma of the periodic system (de Oliveira, Geromel & Bernussou
2002) reads, for every design point j and phase k::

    [[lam^2 P_j,k+1,  F_jk H_k,                  B_w,jk,  0             ],
     [*,              E_j H_k + H_k^T E_j - P_jk, 0,       (C H_k - D Y_k)^T],
     [*,              *,                          I,       0             ],
     [*,              *,                          *,       gamma^2 I     ]]  > 0,

    F_jk H_k = (E_j + h A_t,j) H_k - h B_t B_k Y_k,

affine in J for fixed decision variables ``(P_jk, H_k, Y_k, gamma^2)``: with one ``P`` per design
vertex (a parameter-dependent Lyapunov function) the LMIs at the box vertices hold on the whole
box. It proves, for the design model, a decay ``lam`` per phase (``rho <= lam^N`` per orbit) and
the L2 gain ``gamma`` from the disturbance ``w`` (the residual dipole ``m0`` as an arbitrary
dipole of norm ``|m0|`` plus, per inertia, the constant holding torque; ``|w| <= 1`` each) to the
weighted angles [deg] and the weighted dipole. The gains are ``K_k = Y_k H_k^-1``.

The design model is a one-step-per-phase approximation of the true loop; the verification
therefore re-evaluates every LMI in numpy and computes the Floquet multipliers of the **true**
periodic loop at the design points. Certification over the box (vertices, samples, search) and
in the sampled-data loop is :func:`robustmag.certify`'s.
"""

from __future__ import annotations

import dataclasses
import math
import time
import warnings
from dataclasses import dataclass

import numpy as np

from .. import validate
from ..errors import InputError, VerificationError
from ..mission import load_mission
from ..model.allocation import weighted_projection
from ..model.dynamics import linearize
from ..model.loop import GAIN_INPUTS, PeriodicLoop, skew
from .common import Design
from .lmi_options import A_REF_RAD, design_inertias
from .periodic_lmi_active import SOLVE_METHODS, solve_active_set

OBJECTIVES = ("gain", "hinf")
"""``"gain"``: the smallest gain-norm bound that meets the decay over the design points;
``"hinf"``: the smallest L2-gain bound from the disturbances to the weighted angles and input."""

DEFAULTS = {
    "objective": "gain",
    "phases": 48, "decay_rate_w0": 0.3, "angle_weights": (1.0, 1.0, 1.0),
    "control_weight": 0.02, "vertices": "box+nominal", "gain_input": "dipole",
    "q": (1.0, 1.0, 1.0), "solver": "CLARABEL", "margin": 1e-6, "solve": "one-shot",
}
"""Defaults of the robust periodic LMI (the mission's ``[controller.lmi]`` record describes the
constant-gain synthesis and is not used). ``solve`` is how the program is solved (``"one-shot"``
or ``"active-set"``, :mod:`robustmag.design.periodic_lmi_active`): both return an optimum of the
same program, so it is not part of the design's ``parameters``."""

SUBSTEPS = 32
"""Field samples per phase for the phase averages of the input matrices."""


def _sym(M):
    return (M + M.T) / 2


@dataclass
class PeriodicGainProblem:
    """Scaled data of one robust periodic LMI (see the module docstring).

    Attributes (scaled units unless stated)
    ---------------------------------------
    inertias : ndarray (n, 3, 3)
        Design inertias [kg m^2]; ``labels`` their names.
    fields : list
        Field objects of the design points (the design points are inertias x fields).
    E, At : ndarray (n, 6, 6)
        Descriptor matrices per inertia.
    Bu : ndarray (f, N, 6, 3)
        Phase-averaged input matrices per field and phase (``B_t B_k``).
    Bw : ndarray (n, f, N, 6, nw)
        Disturbance input (already multiplied by h) per design point and phase.
    Cz, Dz : ndarray
        Performance output ``z = Cz x_hat + Dz u_hat``.
    """

    mission: object
    inertias: np.ndarray
    labels: list
    fields: list
    E: np.ndarray
    At: np.ndarray
    Bu: np.ndarray
    Bw: np.ndarray
    Cz: np.ndarray
    Dz: np.ndarray
    h: float
    lam: float
    phases: int
    state_scale: np.ndarray
    input_unit: float
    gain_input: str
    q: np.ndarray
    params: dict
    margin: float
    solver: str
    objective: str = "gain"
    gain_bound: float | None = None
    subset: tuple | None = None
    solve_method: str = "one-shot"

    @property
    def points(self):
        """Design points ``(i, f)``: inertia index x field index (only those of ``subset``, the
        indices into the full list, if given: the sub-problem of the active-set solve)."""
        pts = [(i, f) for i in range(len(self.inertias)) for f in range(len(self.fields))]
        return pts if self.subset is None else [pts[p] for p in self.subset]

    def restricted(self, subset) -> "PeriodicGainProblem":
        """The same program over the design points ``subset`` (indices into the full list)."""
        return dataclasses.replace(self, subset=tuple(int(p) for p in subset))

    def gains_physical(self, K_hat) -> np.ndarray:
        """Physical gains (N, 3, 6) [A m^2 per rad, per rad/s] or [N m per ...] from scaled ones."""
        return self.input_unit * np.asarray(K_hat) * self.state_scale[None, None, :]

    # ---------------------------------------------------------------- the LMIs
    def lmis(self):
        """Every LMI as ``(name, key, blocks)``; ``blocks`` are the local decision variables,
        ``(kind, index)`` with kind ``"g"``, ``"H"`` (phase k), ``"Y"`` (phase k) or ``"P"``
        ((point, phase)). :meth:`evaluate` gives the matrix from the blocks' values."""
        N = self.phases
        out = []
        for p in range(len(self.points)):
            for k in range(N):
                blocks = [("H", k), ("Y", k), ("P", (p, k)), ("P", (p, (k + 1) % N))]
                if self.objective == "hinf":
                    out.append(("bounded-real", (p, k), [("g", 0)] + blocks))
                else:
                    out.append(("decay", (p, k), blocks))
        if self.objective == "gain":
            for k in range(N):
                out.append(("gain", (None, k), [("g", 0), ("H", k), ("Y", k)]))
        elif self.gain_bound is not None:
            for k in range(N):
                out.append(("gain-bound", (None, k), [("H", k), ("Y", k)]))
        return out

    def evaluate(self, name, key, values, *, xp=np):
        """The matrix of one LMI (required ``> margin I``) from its blocks' values.

        ``values`` are the blocks' values in the order of :meth:`lmis`: numpy arrays with a
        leading batch axis (then the result is (B, n, n); the solver's data and the numpy
        re-verification) or cvxpy expressions with ``xp`` a ``bmat`` wrapper (the cvxpy route).
        """
        p, k = key
        batched = xp is np
        if name in ("gain", "gain-bound"):
            if name == "gain":
                g, H, Y = values
            else:
                H, Y = values
                g = (np.full(H.shape[0], self.gain_bound ** 2) if batched
                     else self.gain_bound ** 2)
            if batched:
                n = H.shape[0]
                M = np.zeros((n, 9, 9))
                M[:, :3, :3] = g[:, None, None] * np.eye(3)
                M[:, :3, 3:] = Y
                M[:, 3:, :3] = np.swapaxes(Y, 1, 2)
                M[:, 3:, 3:] = H + np.swapaxes(H, 1, 2) - np.eye(6)
                return (M + np.swapaxes(M, 1, 2)) / 2
            return _sym(xp([[g * np.eye(3), Y], [Y.T, H + H.T - np.eye(6)]]))
        if name == "bounded-real":
            g, H, Y, Pk, Pn = values
        else:
            H, Y, Pk, Pn = values
        i, f = self.points[p]
        E, At, h = self.E[i], self.At[i], self.h
        T = (lambda a: np.swapaxes(a, 1, 2)) if batched else (lambda a: a.T)
        FH = (E + h * At) @ H - h * self.Bu[f, k] @ Y
        EH = E @ H
        lam2 = self.lam ** 2
        if name == "decay":
            if batched:
                M = np.zeros((H.shape[0], 12, 12))
                M[:, :6, :6] = lam2 * Pn
                M[:, :6, 6:] = FH
                M[:, 6:, :6] = T(FH)
                M[:, 6:, 6:] = EH + T(EH) - Pk
                return (M + T(M)) / 2
            return _sym(xp([[lam2 * Pn, FH], [FH.T, EH + EH.T - Pk]]))
        nz, nw = self.Cz.shape[0], self.Bw.shape[-1]
        CG = self.Cz @ H - self.Dz @ Y
        Bw = self.Bw[i, f, k]
        if batched:
            n = 12 + nw + nz
            M = np.zeros((H.shape[0], n, n))
            M[:, :6, :6] = lam2 * Pn
            M[:, :6, 6:12] = FH
            M[:, 6:12, :6] = T(FH)
            M[:, 6:12, 6:12] = EH + T(EH) - Pk
            M[:, :6, 12:12 + nw] = Bw
            M[:, 12:12 + nw, :6] = Bw.T
            M[:, 12:12 + nw, 12:12 + nw] = np.eye(nw)
            M[:, 6:12, 12 + nw:] = T(CG)
            M[:, 12 + nw:, 6:12] = CG
            M[:, 12 + nw:, 12 + nw:] = g[:, None, None] * np.eye(nz)
            return (M + T(M)) / 2
        Z = np.zeros
        return _sym(xp([[lam2 * Pn, FH, Bw, Z((6, nz))],
                        [FH.T, EH + EH.T - Pk, Z((6, nw)), CG.T],
                        [Bw.T, Z((nw, 6)), np.eye(nw), Z((nw, nz))],
                        [Z((nz, 6)), CG, Z((nz, nw)), g * np.eye(nz)]]))

    def block_values(self, blocks, sol, batch=True):
        """The solution's values of an LMI's blocks (with a batch axis of 1 if ``batch``)."""
        out = []
        for kind, idx in blocks:
            if kind == "g":
                v = np.array([sol["g"]]) if batch else sol["g"]
            elif kind == "P":
                v = sol["P"][idx[0], idx[1]]
                v = v[None] if batch else v
            else:
                v = sol[kind][idx]
                v = v[None] if batch else v
            out.append(v)
        return out

    def solve(self, *, route: str = "clarabel"):
        """Solve (minimise gamma^2) in one program: ``route="clarabel"`` assembles the conic data
        directly (fast); ``"cvxpy"`` goes through cvxpy (slow to compile; an independent route for
        tests); ``"active-set"`` is the constraint generation over the design points of
        :func:`robustmag.design.periodic_lmi_active.solve_active_set` (same optimum)."""
        from .lmi_solver import solve_periodic_gains, solve_periodic_gains_cvxpy
        if route == "clarabel":
            return solve_periodic_gains(self)
        if route == "cvxpy":
            return solve_periodic_gains_cvxpy(self)
        if route == "active-set":
            return solve_active_set(self)
        raise InputError(f"route: expected 'clarabel', 'cvxpy' or 'active-set', got {route!r}",
                         "route")


def periodic_gain_problem(mission, *, objective, phases, decay_rate_w0, angle_weights, control_weight,
                          vertices, gain_input, q, solver, margin, fields=None, gain_bound=None,
                          solve=DEFAULTS["solve"]):
    """Validate the options of :func:`design_periodic_lmi` and build the scaled LMI data."""
    mission = load_mission(mission)
    objective = validate.choice(objective, OBJECTIVES, "objective")
    solve = validate.choice(solve, SOLVE_METHODS, "solve")
    N = validate.count(phases, "phases", 4, 720)
    alpha = validate.number(decay_rate_w0, "decay_rate_w0", nonnegative=True)
    aw = validate.vector(angle_weights, 3, "angle_weights")
    if np.any(aw < 0) or not np.any(aw > 0):
        raise InputError(f"angle_weights: expected three non-negative weights, not all zero; got "
                         f"{aw.tolist()}", "angle_weights")
    cw = validate.number(control_weight, "control_weight", nonnegative=True)
    if gain_input not in GAIN_INPUTS:
        raise InputError(f"gain_input: expected one of {GAIN_INPUTS}, got {gain_input!r}",
                         "gain_input")
    q = validate.vector(q, 3, "q")
    if np.any(q <= 0):
        raise InputError(f"q: expected three positive weights, got {q.tolist()}", "q")
    solver = str(solver).upper()
    if solver not in ("CLARABEL", "SCS"):
        raise InputError(f"solver: expected 'CLARABEL' or 'SCS', got {solver!r}", "solver")
    margin = validate.number(margin, "margin", nonnegative=True)
    if gain_bound is not None:
        if objective != "hinf":
            raise InputError("gain_bound: only with objective='hinf' (objective='gain' minimises "
                             "the gain bound itself)", "gain_bound")
        gain_bound = validate.number(gain_bound, "gain_bound", positive=True)
    inertias, labels = design_inertias(mission, vertices)
    if fields is None:
        fields = [PeriodicLoop(mission, np.zeros((3, 6)), gain_input="dipole").field]
    fields = list(fields) if isinstance(fields, (list, tuple)) else [fields]
    for f in fields:
        if not callable(f) or not hasattr(f, "period_s"):
            raise InputError(f"fields: expected field objects with period_s and __call__(t), got "
                             f"{type(f).__name__}", "fields")

    w0 = mission.orbit.rate_rad_s
    T = mission.orbit.period_s
    J_ref = float(np.trace(mission.spacecraft.inertia_kgm2) / 3)
    T_unit = J_ref * w0 ** 2 * A_REF_RAD
    S = np.array([1 / A_REF_RAD] * 3 + [1 / (A_REF_RAD * w0)] * 3)
    b_ref = mission.orbit.field_strength_T
    n = len(inertias)
    E = np.zeros((n, 6, 6))
    At = np.zeros_like(E)
    for i, J in enumerate(inertias):
        lm = linearize(J, w0)
        E[i] = np.eye(6)
        E[i, 3:, 3:] = J / J_ref
        At[i, :3, 3:] = np.eye(3)
        At[i, 3:, :3] = lm.A_tilde[3:, :3] / (J_ref * w0 ** 2)
        At[i, 3:, 3:] = lm.A_tilde[3:, 3:] / (J_ref * w0)
    Bt = np.vstack([np.zeros((3, 3)), np.eye(3)])
    h = 2 * math.pi / N
    t = (np.arange(N * SUBSTEPS) + 0.5) * T / (N * SUBSTEPS)
    m0 = np.asarray(mission.spacecraft.residual_dipole_Am2, dtype=float)
    m0n = float(np.linalg.norm(m0))
    dip_unit = T_unit / b_ref                      # scaled dipole unit [A m^2]
    input_unit = dip_unit if gain_input == "dipole" else T_unit
    hold = PeriodicLoop(mission, np.zeros((3, 6)), gain_input="dipole",
                        inertias=inertias)._disturbance_const / T_unit
    has_hold = bool(np.any(np.linalg.norm(hold, axis=-1) > 0))
    nw = (3 if m0n > 0 else 0) + (1 if has_hold else 0)
    if nw == 0:
        raise InputError("the mission has no residual dipole and no holding torque: the periodic "
                         "LMI's performance bound has no disturbance; set "
                         "spacecraft.residual_dipole_Am2", "residual_dipole_Am2")
    Bu = np.zeros((len(fields), N, 6, 3))
    Bw = np.zeros((n, len(fields), N, 6, nw))
    for f, fld in enumerate(fields):
        b = np.asarray(fld(t), dtype=float).reshape(N, SUBSTEPS, 3) / b_ref
        Bdip = -np.einsum("ij,kjl->kil", Bt, skew(b.mean(axis=1)))        # (N, 6, 3)
        if gain_input == "dipole":
            Bu[f] = Bdip
        else:
            G = weighted_projection(q, b.reshape(-1, 3)).reshape(N, SUBSTEPS, 3, 3).mean(axis=1)
            Bu[f] = np.einsum("ij,kjl->kil", Bt, G)
        cols = []
        if m0n > 0:
            cols.append(np.broadcast_to(h * Bdip * (m0n / dip_unit), (n, N, 6, 3)))
        if has_hold:
            cols.append(np.broadcast_to((h * hold @ Bt.T)[:, None, :, None], (n, N, 6, 1)))
        Bw[:, f] = np.concatenate(cols, axis=-1)
    rows = [np.diag(aw) @ np.hstack([np.eye(3), np.zeros((3, 3))])]
    drows = [np.zeros((3, 3))]
    if cw > 0:
        rows.append(np.zeros((3, 6)))
        drows.append(cw * np.eye(3))
    keep = np.concatenate([aw > 0, np.ones(3 * (len(rows) - 1), dtype=bool)])
    Cz, Dz = np.vstack(rows)[keep], np.vstack(drows)[keep]
    params = {"gains": "periodic", "objective": objective, "phases": N, "decay_rate_w0": alpha,
              "angle_weights": aw.tolist(), "control_weight": cw,
              "vertices": vertices if isinstance(vertices, str) else inertias.tolist(),
              "gain_input": gain_input, "q": q.tolist(), "solver": solver, "margin": margin,
              "gain_bound": gain_bound,
              "fields": [f.to_dict() if hasattr(f, "to_dict") else repr(f) for f in fields]}
    return PeriodicGainProblem(
        mission=mission, inertias=inertias, labels=labels, fields=fields, E=E, At=At, Bu=Bu,
        Bw=Bw, Cz=Cz, Dz=Dz, h=h, lam=math.exp(-alpha * h), phases=N, state_scale=S,
        input_unit=input_unit, gain_input=gain_input, q=q, params=params, margin=margin,
        solver=solver, objective=objective, gain_bound=gain_bound, solve_method=solve)


def verify_periodic_gains(prob: PeriodicGainProblem, sol: dict) -> dict:
    """Numpy re-verification: every LMI from the returned values, then the true loop's Floquet
    multipliers at the design points; raise :class:`VerificationError` on failure."""
    for k in ("H", "Y", "P"):
        if not np.all(np.isfinite(sol[k])):
            raise VerificationError(f"periodic LMI solution: {k} is not finite")
    vm = 0.1 * prob.margin          # the solver meets "> margin I" to its feasibility tolerance
    worst = math.inf
    for name, key, blocks in prob.lmis():
        M = prob.evaluate(name, key, prob.block_values(blocks, sol))[0]
        m = float(np.linalg.eigvalsh(M).min())
        worst = min(worst, m)
        if not m >= vm:
            p, k = key
            where = (f"design point {p} ({prob.labels[prob.points[p][0]]}, field "
                     f"{prob.points[p][1]}), phase {k}" if p is not None else f"phase {k}")
            raise VerificationError(
                f"periodic LMI '{name}' at {where} fails the numpy re-check: smallest eigenvalue "
                f"{m:.3g} < {vm:.3g}")
    K = prob.gains_physical(sol["K_hat"])
    design = Design(K=K, q=prob.q, kind="lmi", gain_input=prob.gain_input)
    rho = []
    err = []
    for fld in prob.fields:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            res = PeriodicLoop(prob.mission, design, inertias=prob.inertias, field=fld).multipliers()
        rho.append(np.atleast_1d(res.spectral_radius))
        err.append(np.atleast_1d(res.error_estimate))
    rho, err = np.array(rho), np.array(err)              # (fields, inertias)
    bad = np.argwhere(rho - err >= 1)
    if bad.size:
        f, i = bad[0]
        raise VerificationError(
            f"the periodic LMI holds for its one-step-per-phase design model but the true loop is "
            f"unstable at {prob.labels[i]} (field {f}): Floquet rho = {rho[f, i]:.4f}; increase "
            "phases or lower decay_rate_w0")
    return {"lmi_min_eigenvalue": worst, "verify_margin": vm,
            "floquet_rho": rho.T.tolist(), "floquet_error": err.T.tolist(),
            "floquet_rho_worst": float(rho.max()),
            "design_model_rho_bound": prob.lam ** prob.phases}


def design_periodic_lmi(mission, *, objective=None, phases=None, decay_rate_w0=None, angle_weights=None,
                        control_weight=None, vertices=None, gain_input=None, q=None, solver=None,
                        margin=None, fields=None, gain_bound=None, solve=None) -> Design:
    """Robust periodic state feedback over the inertia box (``rm.design_lmi(m, gains="periodic")``).

    Parameters (None = :data:`DEFAULTS`)
    ------------------------------------
    mission : Mission or str
    phases : int
        Gain phases N per orbit (the gain is piecewise constant on ``[k T / N, (k + 1) T / N)``
        from the ascending node).
    decay_rate_w0 : float
        Decay rate alpha of the design model [units of w0]: ``rho <= exp(-2 pi alpha)`` per orbit.
    angle_weights : array_like (3,)
        Weights of roll, pitch, yaw [deg] in the performance output.
    control_weight : float
        Weight of the scaled dipole (or torque) in the performance output; it bounds the gains.
    vertices : str or array_like (n, 3, 3)
        Design inertias: ``"box+nominal"`` (default), ``"box"``, ``"nominal"`` or an array.
    gain_input : {"dipole", "torque"}
        ``"dipole"``: ``m = -K_k x``; ``"torque"``: ``T = -Gamma(q, b) K_k x``.
    q : array_like (3,)
        Projection weights (torque input only).
    solver : {"CLARABEL", "SCS"}
    margin : float
        Strictness of the LMIs (``> margin I``).
    gain_bound : float, optional
        With ``objective="hinf"``: also require ``||K_hat_k||_2 <= gain_bound`` (scaled units) at
        every phase.
    fields : field object or list of them, optional
        Fields of the design points (inertias x fields); default the mission's periodic field.
        A list of fitted periodic fields makes the gain robust over a field family.
    solve : {"one-shot", "active-set"}
        ``"one-shot"``: the whole program in one Clarabel solve; ``"active-set"``: constraint
        generation over the design points (:mod:`robustmag.design.periodic_lmi_active`; the same
        optimum and the same re-verification at every design point). Not part of ``parameters``.

    Returns
    -------
    Design
        ``kind="lmi"``, ``K`` (N, 3, 6); ``info`` holds the L2-gain bound ``hinf_gamma`` of the
        design model (from ``w``, ``|w| <= 1`` per channel, to the weighted angles [deg]), the
        compile and solve times (``solve``; with ``"active-set"`` also ``active_set``: the
        iterations, the active points and the subset-solve and check times per iteration), the
        numpy re-verification and the true loop's Floquet multipliers at the design points.
    """
    t0 = time.perf_counter()
    given = {"objective": objective, "phases": phases, "decay_rate_w0": decay_rate_w0, "angle_weights": angle_weights,
             "control_weight": control_weight, "vertices": vertices, "gain_input": gain_input,
             "q": q, "solver": solver, "margin": margin, "solve": solve}
    opts = {k: DEFAULTS[k] if v is None else v for k, v in given.items()}
    prob = periodic_gain_problem(mission, fields=fields, gain_bound=gain_bound, **opts)
    sol = prob.solve(route="active-set" if prob.solve_method == "active-set" else "clarabel")
    report = verify_periodic_gains(prob, sol)
    K = prob.gains_physical(sol["K_hat"])
    bound = math.sqrt(sol["g"])
    decay = (f"for the one-step-per-phase design model at every design point (and the convex hull "
             f"of the design inertias): decay {prob.lam:.6f} per phase (rho <= "
             f"{prob.lam ** prob.phases:.4f} per orbit)")
    if prob.objective == "hinf":
        proven = (f"{decay} and L2 gain {bound:.4g} from the residual dipole (|m0|-normalised, any "
                  "direction) and the holding torque to the weighted angles [deg] and input")
        extra = {"hinf_gamma": bound}
    else:
        proven = f"{decay} with every scaled phase gain ||K_hat_k||_2 <= {bound:.4g}"
        extra = {"gain_bound_scaled": bound,
                 "gain_norm_scaled": [float(np.linalg.norm(k, 2)) for k in sol["K_hat"]]}
    info = {"synthesis_time_s": time.perf_counter() - t0, "compile_time_s": sol["compile_time_s"],
            "solve_time_s": sol["solve_time_s"], "solver": prob.solver, "status": sol["status"],
            "solve": prob.solve_method, "n_design_points": len(prob.points), **extra,
            "verification": report,
            "proven": proven,
            "not_proven": ("the true loop between the phase nodes and away from the design points "
                           "(run robustmag.certify; the Floquet multipliers at the design points are "
                           "in verification)"),
            "parameter_sources": {k: ("call" if v is not None else "default")
                                  for k, v in given.items()}}
    if "active_set" in sol:
        info["active_set"] = sol["active_set"]
    return Design(K=K, q=prob.q, kind="lmi", inertia_kgm2=prob.mission.spacecraft.inertia_kgm2,
                  parameters=dict(prob.params), info=info, mission=prob.mission.name,
                  gain_input=prob.gain_input)
