"""Performance bound: the smallest attitude error that ANY dipole history can hold over the box.

The linear model of the package (:class:`~robustmag.model.loop.PeriodicLoop` without feedback),
``dx/dt = A(J) x + B(J) [m(t) x b(t) + m0 x b(t) - T_hold(J)]``, is linear in the dipole
``m(t)``. Every controller -- linear or not, LQR, LMI, periodic or anything else -- that holds a
one-orbit periodic steady state does so with some periodic dipole history inside the
magnetorquer limits, so minimising the largest angle over all such histories (a linear
programme) gives a value no controller beats at that inertia; its worst over the box vertices is
a floor under any controller's worst case over the box.

The orbit is cut into ``S = steps`` equal intervals from the ascending node, the dipole is held
on each and the angles are limited at the grid points; the step maps are exact (Van Loan's
15x15 exponential, :func:`zoh_maps`). HiGHS solves the LP through
:func:`scipy.optimize.linprog`; only an optimal status is accepted, and the optimal dipole
history is re-simulated in numpy (a periodic solve through the monodromy) before the number is
reported. Theory, accuracy and the GOCE numbers: ``docs/bound.md``.
"""

from __future__ import annotations

import math
import platform
import time
from dataclasses import dataclass, field

import numpy as np
import scipy
import scipy.sparse as sp
from scipy.optimize import linprog

from .. import validate
from ..errors import InputError, SolverFailure, VerificationError
from ..mission import check_inertia, load_mission
from ..model.field import DipoleField
from ..model.loop import PeriodicLoop, skew
from ..periodic.floquet import batched_expm
from ..serialize import jsonable

__all__ = ["AXES", "DEFAULT_STEPS", "INERTIA_CHOICES", "LP_METHODS", "InertiaBound",
           "PerformanceBound", "TradeOff", "performance_bound", "zoh_maps"]

AXES = ("roll", "pitch", "yaw")
INERTIA_CHOICES = ("vertices", "vertices+nominal")
LP_METHODS = ("highs-ipm", "highs-ds", "highs")
DEFAULT_STEPS = 64
"""Default intervals per orbit: 84 s for GOCE, within 0.3 % of the converged bound (docs/bound.md)."""
DEFAULT_VERIFY_TOL_DEG = 1e-6
_DEG = 180.0 / math.pi


# --------------------------------------------------------------------------- exact step maps

def _expm_z(loop, tau_s: float) -> np.ndarray:
    """``expm(Z tau)`` (n, 15, 15) of Van Loan's 15x15 matrices (see :func:`zoh_maps`)."""
    if not (hasattr(loop.field, "harmonics") and hasattr(loop.field, "rate_rad_s")):
        raise InputError("field: the exact step maps need a field with harmonics(t) and "
                         "rate_rad_s (the mission's dipole field has them)", "field")
    w = loop.field.rate_rad_s
    Z = np.zeros((loop.n, 15, 15))
    Z[:, :6, :6] = loop.A
    Z[:, :6, 6:9] = Z[:, :6, 9:12] = loop.B
    Z[:, 9:12, 12:15], Z[:, 12:15, 9:12] = -w * np.eye(3), w * np.eye(3)
    return batched_expm(Z * tau_s)


def _blocks(loop, steps, E):
    """(Phi, G, d) of :func:`zoh_maps` from ``E = expm(Z tau)``."""
    _, b_c, u, v = loop.field.harmonics(np.arange(steps) * loop.period_s / steps)
    Phi, P0, Pc, Ps = E[:, :6, :6], E[:, :6, 6:9], E[:, :6, 9:12], -E[:, :6, 12:15]
    G = -(P0[:, None] @ skew(b_c)[None, None] + Pc[:, None] @ skew(u)[None]
          + Ps[:, None] @ skew(v)[None])                                       # (n, S, 6, 3)
    c = -loop.holding_torque_Nm if loop.include_holding_torque else np.zeros((loop.n, 3))
    d = G @ loop.residual_dipole_Am2 + (P0 @ c[..., None])[:, None, :, 0]
    return np.ascontiguousarray(Phi), G, d


def zoh_maps(loop: PeriodicLoop, steps: int, fraction: float = 1.0):
    """Exact maps of the open-loop model over ``[t_k, t_k + fraction h]`` with a held dipole.

    Parameters
    ----------
    loop : PeriodicLoop
        Supplies ``A(J), B(J)`` (batched over its n inertias), the field (with ``harmonics``),
        the residual dipole and the holding-torque switch; its gain is not used.
    steps : int
        S, the intervals per orbit: ``t_k = k T / S``, ``h = T / S`` [s].
    fraction : float
        Part of the interval covered, in (0, 1] (below 1: the states inside the interval).

    Returns
    -------
    Phi : ndarray (n, 6, 6)
        ``exp(A tau)``, ``tau = fraction h``.
    G : ndarray (n, S, 6, 3)
        Response to a dipole held from ``t_k`` [state units per A m^2], orbit axes.
    d : ndarray (n, S, 6)
        Response to the disturbance ``m0 x b(t) - T_hold``: ``G_k m0 + P_0 c``.

    Notes
    -----
    ``x(t_k + tau) = Phi x_k + G_k m_k + d_k``. With ``b(t_k + s) = b_c + cos(w s) u_k +
    sin(w s) v_k`` (exact for the dipole field) and ``m x b = -[b]x m``:
    ``G_k = -(P_0 [b_c]x + P_c [u_k]x + P_s [v_k]x)``, where ``P_0 = int_0^tau e^{A(tau-s)} B ds``
    and ``P_c, P_s`` are its cosine and sine moments, all blocks of ``expm(Z tau)`` of the 15x15
    matrix ``Z`` that appends an oscillator at the orbit rate ``w`` (Van Loan 1978), computed
    by the package's batched Taylor exponential
    (:func:`~robustmag.periodic.floquet.batched_expm`, ~1e-13 relative to scipy's Pade).
    Exact to rounding: the tests check the maps against ``solve_ivp`` to 1e-8.
    """
    steps = validate.count(steps, "steps", 1)
    fraction = validate.number(fraction, "fraction", lo=0.0, hi=1.0, open_lo=True)
    return _blocks(loop, steps, _expm_z(loop, fraction * loop.period_s / steps))


def _intersample_maps(loop, steps, points):
    """Maps to ``t_k + j h / points``, j = 1 .. points - 1 (powers of one exponential)."""
    E1 = _expm_z(loop, loop.period_s / steps / points)
    out, E = [], E1
    for _ in range(1, points):
        out.append(_blocks(loop, steps, E))
        E = E @ E1
    return out


# --------------------------------------------------------------------------- the LP

class _Pattern:
    """Sparsity of the LP for S intervals, shared by every inertia (only the values change).

    Variables ``[x~_0 .. x~_{S-1} (6S), m~_0 .. m~_{S-1} (3S), s]`` in scaled units: angles in
    deg, rates in deg per radian of orbit (``x~ = D x``), dipole over ``m_scale``, ``s`` in deg.
    Equalities ``x~_{k+1} - Phi~ x~_k - G~_k m~_k = d~_k`` with ``x~_S = x~_0`` (periodicity).
    """

    def __init__(self, steps: int):
        S = self.S = steps
        self.nx, self.nm = 6 * S, 3 * S
        self.nvar = self.nx + self.nm + 1
        k, i6, i3 = np.arange(S), np.arange(6), np.arange(3)
        rows_x = 6 * k[:, None] + i6                                           # (S, 6)
        r = np.concatenate([rows_x.ravel(),
                            np.repeat(rows_x[:, :, None], 6, axis=2).ravel(),
                            np.repeat(rows_x[:, :, None], 3, axis=2).ravel()])
        c = np.concatenate([(6 * ((k + 1) % S)[:, None] + i6).ravel(),
                            np.broadcast_to(rows_x[:, None, :], (S, 6, 6)).ravel(),
                            np.broadcast_to((self.nx + 3 * k[:, None] + i3)[:, None, :],
                                            (S, 6, 3)).ravel()])
        M = sp.csr_matrix((np.arange(r.size, dtype=float) + 1, (r, c)), shape=(self.nx, self.nvar))
        self.perm = M.data.astype(np.int64) - 1          # csr data order -> value index
        self.A_eq = M

    def equalities(self, Phi_t, G_t):
        vals = np.concatenate([np.ones(self.nx), -np.broadcast_to(Phi_t, (self.S, 6, 6)).ravel(),
                               -G_t.ravel()])
        A = self.A_eq.copy()
        A.data = vals[self.perm]
        return A

    def inequalities(self, weights):
        """Rows ``+-w_i x~_k[i] - s <= 0`` for the axes with a weight; axis order kept."""
        axes = [i for i in range(3) if weights[i] > 0]
        k = np.arange(self.S)
        col = (6 * k[:, None] + np.asarray(axes)[None, :]).T.ravel()         # axis-major
        w = np.repeat([weights[i] for i in axes], self.S)
        m = col.size
        r = np.arange(2 * m)
        A = sp.csr_matrix((np.concatenate([w, -w, -np.ones(2 * m)]),
                           (np.concatenate([r, r]),
                            np.concatenate([col, col, np.full(2 * m, self.nvar - 1)]))),
                          shape=(2 * m, self.nvar))
        return A, axes


@dataclass
class _Problem:
    """The scaled data of one inertia and the limits (internal)."""

    Phi: np.ndarray          # (6, 6)
    G: np.ndarray            # (S, 6, 3)
    d: np.ndarray            # (S, 6)
    limit_Am2: np.ndarray    # (3,)
    scale_D: np.ndarray      # (6,)
    m_scale: float


def _solve(pattern, prob, weights, bounds_deg, method, what):
    """Minimise s over the periodic trajectories: ``w_i |angle_i(t_k)| <= s`` for weighted axes,
    ``|angle_j(t_k)| <= bounds_deg[j]`` for the others. Returns (status, x (S, 6), m (S, 3), s,
    dual share per axis) with x, m in SI units; status "optimal" or "infeasible"."""
    D = prob.scale_D
    Phi_t = D[:, None] * prob.Phi / D[None, :]
    G_t = D[None, :, None] * prob.G * prob.m_scale
    A_eq = pattern.equalities(Phi_t, G_t)
    A_ub, axes = pattern.inequalities(weights)
    S, nx, nm = pattern.S, pattern.nx, pattern.nm
    lo, hi = np.full(pattern.nvar, -np.inf), np.full(pattern.nvar, np.inf)
    ang = np.broadcast_to(np.asarray(bounds_deg, dtype=float), (S, 3))
    lo[:nx].reshape(S, 6)[:, :3] = -ang
    hi[:nx].reshape(S, 6)[:, :3] = ang
    mb = np.broadcast_to(prob.limit_Am2 / prob.m_scale, (S, 3)).ravel()
    lo[nx:nx + nm], hi[nx:nx + nm] = -mb, mb
    lo[-1] = 0.0
    cost = np.zeros(pattern.nvar)
    cost[-1] = 1.0
    res = linprog(cost, A_ub=A_ub, b_ub=np.zeros(A_ub.shape[0]), A_eq=A_eq,
                  b_eq=(D * prob.d).ravel(), bounds=np.column_stack([lo, hi]), method=method)
    if res.status == 2:
        return "infeasible", None, None, math.inf, None
    if res.status != 0 or res.x is None:
        raise SolverFailure(f"performance bound ({what}): linprog(method={method!r}) returned "
                            f"status {res.status} ({res.message}); expected 0 (optimal). Try "
                            f"method='highs-ds' or fewer steps", status=str(res.status),
                            solver=f"scipy.optimize.linprog/{method}")
    z = res.x
    x = z[:nx].reshape(S, 6) / D
    m = z[nx:nx + nm].reshape(S, 3) * prob.m_scale
    share = np.zeros(3)
    marg = getattr(getattr(res, "ineqlin", None), "marginals", None)
    if marg is not None and len(axes):
        a = np.abs(np.asarray(marg)).reshape(2, len(axes), S).sum(axis=(0, 2))
        if a.sum() > 0:
            share[axes] = a / a.sum()
    return "optimal", x, m, max(0.0, float(z[-1])), share     # s >= 0 up to HiGHS's rounding


def _periodic_solution(prob, m):
    """The periodic state history (S + 1, 6) driven by the dipole history m (S, 3), from the
    monodromy: ``(I - Phi^S) x_0 = sum_k Phi^(S-1-k) (G_k m_k + d_k)``; also cond(I - Phi^S)."""
    S = m.shape[0]
    f = np.einsum("kij,kj->ki", prob.G, m) + prob.d
    y = np.zeros(6)
    for k in range(S):
        y = prob.Phi @ y + f[k]
    M = np.eye(6) - np.linalg.matrix_power(prob.Phi, S)
    D = prob.scale_D
    cond = float(np.linalg.cond(D[:, None] * M / D[None, :]))     # in the LP's scaled units
    xs = np.empty((S + 1, 6))
    xs[0] = np.linalg.solve(M, y)
    for k in range(S):
        xs[k + 1] = prob.Phi @ xs[k] + f[k]
    return xs, cond


def _verify(prob, x_lp, m, s, weights, bounds_deg, tol_deg, what):
    """Re-simulate the LP's dipole history in numpy; VerificationError if anything disagrees.

    Checks: the dipole within the limits; the periodic solution of the exact maps for that
    dipole (solved independently through the monodromy) equal to the LP's states and periodic;
    its grid maximum of the weighted angles equal to s, and the bounded angles within bounds.
    Returns the verified states (S + 1, 6) and the residuals [deg].
    """
    over = np.max(np.abs(m) - prob.limit_Am2 * (1 + 1e-9) - 1e-9)
    xs, cond = _periodic_solution(prob, m)
    D = prob.scale_D
    gap = float(np.max(np.abs((xs[:-1] - x_lp) * D)))
    period = float(np.max(np.abs((xs[-1] - xs[0]) * D)))
    ang = np.abs(xs[:-1, :3]) * _DEG
    w = np.asarray(weights)
    top = float(np.max(ang[:, w > 0] * w[w > 0])) if np.any(w > 0) else 0.0
    b = np.asarray(bounds_deg)
    excess = float(np.max(ang[:, w == 0] - b[w == 0], initial=-np.inf))
    problems = []
    if over > 0:
        problems.append(f"dipole beyond the limit by {over:.3g} A m^2")
    if not (cond < 1e12 and gap <= tol_deg and period <= tol_deg):
        problems.append(f"periodic solution differs from the LP states by {gap:.3g} deg (end - "
                        f"start {period:.3g} deg, cond(I - Phi^S) = {cond:.3g})")
    if abs(top - s) > tol_deg:
        problems.append(f"re-simulated max angle {top:.9g} deg vs the LP's {s:.9g} deg")
    if excess > tol_deg:
        problems.append(f"a limited angle exceeds its limit by {excess:.3g} deg")
    if problems:
        raise VerificationError(f"performance bound ({what}): the numpy re-simulation of the "
                                f"optimal dipole history fails (tolerance {tol_deg:g} deg): "
                                + "; ".join(problems) + ". Try method='highs-ds' or other steps")
    return xs, {"lp_state_gap_deg": gap, "periodicity_deg": period, "max_angle_gap_deg":
                abs(top - s), "monodromy_condition": cond}


# --------------------------------------------------------------------------- results

@dataclass(frozen=True)
class InertiaBound:
    """The bound at one inertia.

    Attributes
    ----------
    label : str
        ``"vertex k"``, ``"nominal"`` or ``"inertia k"``.
    inertia_kgm2 : ndarray (3, 3)
        Body axes [kg m^2].
    max_angle_deg : float
        Best achievable ``max_k max_i |angle_i(t_k)|`` [deg] (roll, pitch, yaw; orbit axes).
    binding_axis : str
        Axis whose limit decides the bound: the largest share of the LP's dual weight.
    dual_share : ndarray (3,)
        Share of the dual weight (sensitivity of the bound) per axis; sums to 1.
    axis_max_deg : ndarray (3,)
        Grid maximum per axis of the optimal trajectory found (non-binding axes may sit anywhere
        up to the bound: another optimal history may differ there).
    intersample_max_deg : ndarray (3,)
        Maximum per axis of that trajectory including ``intersample_points`` points inside
        every interval (exact maps): how far it swings between the grid points.
    peak_dipole_Am2 : ndarray (3,)
        ``max |m_j|`` of the optimal history.
    verification : dict
        Residuals of the numpy re-simulation [deg] and cond(I - Phi^S) in scaled units.
    """

    label: str
    inertia_kgm2: np.ndarray
    max_angle_deg: float
    binding_axis: str
    dual_share: np.ndarray
    axis_max_deg: np.ndarray
    intersample_max_deg: np.ndarray
    peak_dipole_Am2: np.ndarray
    verification: dict

    def to_dict(self) -> dict:
        return jsonable({k: getattr(self, k) for k in self.__dataclass_fields__}, nonfinite="keep")


@dataclass(frozen=True)
class TradeOff:
    """Best bound on some axes given limits on others, per inertia and worst over them.

    Attributes
    ----------
    minimise : tuple of str
        Axes whose largest grid ``|angle|`` is minimised (e.g. ``("roll",)``).
    limits_deg : dict
        ``{axis: limit}``: ``|angle(t_k)| <= limit`` [deg] imposed; other axes are free.
    bound_deg : float
        Worst over the inertias of the best achievable value [deg]; ``inf`` if the limits
        cannot be met at some inertia.
    per_inertia_deg : ndarray (n,)
        The best value at each inertia [deg] (``inf`` where infeasible).
    feasible : ndarray (n,) of bool
    limit_factor : ndarray (n,)
        Where infeasible: the smallest factor by which all the limits must be multiplied to be
        met (from a second LP that confirms the infeasibility, > 1); NaN elsewhere.
    worst_index : int
    """

    minimise: tuple
    limits_deg: dict
    bound_deg: float
    per_inertia_deg: np.ndarray
    feasible: np.ndarray
    limit_factor: np.ndarray
    worst_index: int

    def __repr__(self) -> str:
        lim = ", ".join(f"|{a}| <= {v:g}" for a, v in self.limits_deg.items()) or "no limits"
        return (f"TradeOff(best max |{'/'.join(self.minimise)}| = {self.bound_deg:.4g} deg given "
                f"{lim}, worst at inertia {self.worst_index})")

    def to_dict(self) -> dict:
        return jsonable({k: getattr(self, k) for k in self.__dataclass_fields__}, nonfinite="keep")


@dataclass(frozen=True)
class PerformanceBound:
    """What no controller can beat: the LP bound on the largest attitude angle over inertias.

    Attributes
    ----------
    max_angle_deg : float
        Worst over the inertias of the best achievable grid ``max |angle|`` [deg].
    worst_index : int
        Index of that inertia in :attr:`per_vertex`.
    per_vertex : tuple of InertiaBound
        One entry per inertia (the box vertices by default).
    trade_offs : tuple of TradeOff
        The trade-offs requested with ``trade_offs=`` (more with :meth:`trade_off`).
    t_s : ndarray (S + 1,)
        Grid times from the ascending node [s].
    x : ndarray (n, S + 1, 6)
        Verified optimal periodic trajectories [rad, rad/s] (one optimal solution each).
    dipole_Am2 : ndarray (n, S, 3)
        Their dipole histories, held on ``[t_k, t_{k+1})`` [A m^2], body = orbit axes.
    inputs : dict
        Mission, steps, step [s], dipole limit, residual dipole, holding torque, inertias,
        solver and tolerances.
    timings : dict
        Wall-clock times [s] of the maps, the LPs and the whole call.
    """

    max_angle_deg: float
    worst_index: int
    per_vertex: tuple
    trade_offs: tuple
    t_s: np.ndarray
    x: np.ndarray
    dipole_Am2: np.ndarray
    inputs: dict
    timings: dict = field(default_factory=dict)
    _problems: tuple = field(default=(), repr=False, compare=False)

    def __repr__(self) -> str:
        w = self.per_vertex[self.worst_index]
        return (f"PerformanceBound(max_angle_deg={self.max_angle_deg:.4f} at {w.label} "
                f"({w.binding_axis} binds), inertias={len(self.per_vertex)}, steps="
                f"{self.inputs['steps']}, dipole_limit_Am2={self.inputs['dipole_limit_Am2']}, "
                f"trade_offs={len(self.trade_offs)})")

    def trade_off(self, minimise="roll", limits_deg=None) -> TradeOff:
        """Best worst-case bound on ``minimise`` given angle limits on other axes.

        Parameters
        ----------
        minimise : str or tuple of str
            ``"roll"``, ``"pitch"``, ``"yaw"`` or several (their largest |angle| is minimised).
        limits_deg : dict, optional
            ``{axis: limit [deg]}`` for axes not minimised, e.g. ``{"pitch": 0.3}``; axes that
            are neither minimised nor limited are free.

        Returns
        -------
        TradeOff
            Solved at every inertia of this bound, with its steps, dipole limit and solver.
        """
        mins, limits = _objective(minimise, limits_deg)
        if not self._problems:
            raise InputError("trade_off: this bound carries no LP data; compute it with "
                             "rm.performance_bound(..., trade_offs=...)", "trade_off")
        return _trade_off(self._problems, mins, limits, self.inputs["solver"]["method"],
                          self.inputs["verify_tol_deg"])

    def to_dict(self, *, histories: bool = False) -> dict:
        """JSON-ready dict (non-finite numbers kept as floats); ``histories=True`` adds the
        grid, trajectories and dipole histories."""
        out = {"kind": "performance bound", "max_angle_deg": self.max_angle_deg,
               "worst_index": self.worst_index,
               "per_vertex": [v.to_dict() for v in self.per_vertex],
               "trade_offs": [t.to_dict() for t in self.trade_offs], "inputs": self.inputs,
               "timings": self.timings}
        if histories:
            out.update(t_s=self.t_s, x=self.x, dipole_Am2=self.dipole_Am2)
        return jsonable(out, nonfinite="keep")

    def to_markdown(self) -> str:
        """Tables of the bound per inertia and of the trade-offs."""
        lines = [f"Bound on max |angle| over {len(self.per_vertex)} inertias: "
                 f"**{self.max_angle_deg:.4f} deg** ({self.per_vertex[self.worst_index].label}); "
                 f"{self.inputs['steps']} steps per orbit, dipole limit "
                 f"{self.inputs['dipole_limit_Am2']} A m^2.", "",
                 "| inertia | bound [deg] | binds | J11 J22 J33 J12 J13 J23 [kg m^2] |",
                 "|---|---|---|---|"]
        for v in self.per_vertex:
            J = v.inertia_kgm2
            js = " ".join(f"{J[i, j]:g}" for i, j in ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2)))
            lines.append(f"| {v.label} | {v.max_angle_deg:.4f} | {v.binding_axis} | {js} |")
        if self.trade_offs:
            lines += ["", "| minimised | limits [deg] | bound [deg] | worst inertia |", "|---|---|---|---|"]
            for t in self.trade_offs:
                lim = ", ".join(f"{a} {v:g}" for a, v in t.limits_deg.items()) or "none"
                lines.append(f"| {'/'.join(t.minimise)} | {lim} | {t.bound_deg:.4f} | "
                             f"{self.per_vertex[t.worst_index].label} |")
        return "\n".join(lines)


# --------------------------------------------------------------------------- inputs

def _dipole_limit(mission, value) -> np.ndarray:
    if value is None:
        return np.asarray(mission.magnetorquers.m_max_Am2, dtype=float).copy()
    msg = ("dipole_limit_Am2: expected None (the mission's magnetorquer limit), a number or 3 "
           "finite numbers >= 0 [A m^2]")
    try:
        if isinstance(value, (bool, str)):
            raise TypeError
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{msg}, got {value!r}", "dipole_limit_Am2") from None
    arr = np.full(3, float(arr)) if arr.ndim == 0 else arr
    if arr.shape != (3,) or not np.all(np.isfinite(arr)) or np.any(arr < 0):
        raise InputError(f"{msg}, got {value!r}; for no limit give a large finite number",
                         "dipole_limit_Am2")
    return arr


def _inertias(mission, value):
    """(inertias (n, 3, 3), labels, description) of the ``inertias`` argument."""
    box = mission.spacecraft.inertia_box
    if value is None or isinstance(value, str):
        choice = validate.choice("vertices" if value is None else value, INERTIA_CHOICES,
                                 "inertias")
        J = box.vertices()
        labels = [f"vertex {k}" for k in range(J.shape[0])]
        if choice == "vertices+nominal":
            J = np.concatenate([J, mission.spacecraft.inertia_kgm2[None]])
            labels.append("nominal")
        return J, labels, choice
    msg = (f"inertias: expected None, one of {INERTIA_CHOICES}, a (3, 3) inertia or an (n, 3, 3) "
           f"array [kg m^2], got")
    try:
        J = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{msg} {type(value).__name__}", "inertias") from None
    J = J[None] if J.ndim == 2 else J
    if J.ndim != 3 or J.shape[1:] != (3, 3) or J.shape[0] < 1:
        raise InputError(f"{msg} shape {np.shape(value)}", "inertias")
    for k in range(J.shape[0]):
        check_inertia(J[k], f"inertias[{k}]")
    return J, [f"inertia {k}" for k in range(J.shape[0])], "array"


def _objective(minimise, limits_deg):
    """(minimised axes tuple, {axis: limit}) validated."""
    mins = (minimise,) if isinstance(minimise, str) else minimise
    if not isinstance(mins, (tuple, list)) or not mins or any(a not in AXES for a in mins) \
            or len(set(mins)) != len(mins):
        raise InputError(f"minimise: expected one of {AXES} or a tuple of distinct ones, got "
                         f"{minimise!r}", "minimise")
    limits = {} if limits_deg is None else limits_deg
    if not isinstance(limits, dict):
        raise InputError(f"limits_deg: expected a dict {{axis: limit [deg]}}, e.g. "
                         f"{{'pitch': 0.3}}, got {limits_deg!r}", "limits_deg")
    out = {}
    for a, v in limits.items():
        if a not in AXES or a in mins:
            raise InputError(f"limits_deg: expected keys among the axes not minimised "
                             f"{tuple(x for x in AXES if x not in mins)}, got {a!r}", "limits_deg")
        out[a] = validate.number(v, f"limits_deg[{a!r}]", nonnegative=True, unit="deg")
    return tuple(mins), {a: out[a] for a in AXES if a in out}


def _trade_off(problems, mins, limits, method, tol_deg) -> TradeOff:
    S = problems[0].G.shape[0]
    pattern = _Pattern(S)
    w = np.array([1.0 if a in mins else 0.0 for a in AXES])
    b = np.array([limits.get(a, math.inf) for a in AXES])
    n = len(problems)
    best = np.full(n, math.inf)
    factor = np.full(n, math.nan)
    for k, prob in enumerate(problems):
        what = f"trade-off at inertia {k}"
        status, x, m, s, _ = _solve(pattern, prob, w, b, method, what)
        if status == "optimal":
            _verify(prob, x, m, s, w, b, tol_deg, what)
            best[k] = s
            continue
        # confirm the infeasibility: the smallest common factor t on the limits that can be met
        lim = np.array([1.0 / limits[a] if limits.get(a, 0) > 0 else 0.0 for a in AXES])
        zero = np.array([0.0 if limits.get(a, 1) == 0 else math.inf for a in AXES])
        st2, x2, m2, t, _ = _solve(pattern, prob, lim, zero, method, what + " (confirmation)")
        if st2 == "optimal":
            if t <= 1 + 1e-6:
                raise SolverFailure(f"performance bound ({what}): HiGHS reported the limits "
                                    f"{limits} infeasible, but they can be met (factor {t:.6g}); "
                                    f"try method='highs-ds'", status="inconsistent",
                                    solver=f"scipy.optimize.linprog/{method}")
            _verify(prob, x2, m2, t, lim, zero, tol_deg, what + " (confirmation)")
        factor[k] = t
    worst = int(np.argmax(best))
    return TradeOff(mins, dict(limits), float(best[worst]), best, np.isfinite(best), factor, worst)


# --------------------------------------------------------------------------- the function

def performance_bound(mission, dipole_limit_Am2=None, inertias=None, *,
                      steps: int = DEFAULT_STEPS, trade_offs=(), residual_dipole_Am2=None,
                      holding_torque: bool = True, method: str = "highs-ipm",
                      verify_tol_deg: float = DEFAULT_VERIFY_TOL_DEG,
                      intersample_points: int = 8) -> PerformanceBound:
    """The best largest attitude angle that any dipole history achieves, worst over inertias.

    For each inertia, a linear programme over one-orbit periodic trajectories of the linear
    model (``x(T) = x(0)``) and piecewise-constant dipole histories with ``|m_j| <= limit_j``
    minimises ``max_k max_i |angle_i(t_k)|`` (roll, pitch, yaw; orbit axes) at the grid points.
    The value is a floor under the steady max angle of every controller (see Notes).

    Parameters
    ----------
    mission : Mission or str
        Orbit, field, residual dipole, inertia box, magnetorquer limits.
    dipole_limit_Am2 : None, float or array_like (3,)
        Dipole limit per body axis [A m^2]; None: the mission's ``magnetorquers.m_max_Am2``.
        0 on every axis: no dipole, the open-loop periodic response.
    inertias : None, {"vertices", "vertices+nominal"}, array_like (3, 3) or (n, 3, 3)
        Inertias [kg m^2], body axes. None: the 2^p vertices of the mission's inertia box.
    steps : int
        Intervals per orbit S (8 ... 4096) of the piecewise-constant dipole and of the angle
        grid. Default 64 (84 s for GOCE: within 0.3 % of the converged value; docs/bound.md).
    trade_offs : sequence of (minimise, limits_deg) pairs
        Trade-offs solved with the bound (:meth:`PerformanceBound.trade_off`), e.g.
        ``[("roll", {"pitch": 0.3}), ("roll", {"pitch": 0.3, "yaw": 0.5})]``.
    residual_dipole_Am2 : None, float or array_like (3,)
        Residual dipole [A m^2]: None -> the mission's; 0 switches it off.
    holding_torque : bool
        Include the holding torque of the products of inertia (as ``-T_hold``).
    method : {"highs-ipm", "highs-ds", "highs"}
        HiGHS algorithm of :func:`scipy.optimize.linprog`: interior point with crossover (the
        fastest here), dual simplex, or HiGHS's choice. They agree to ~1e-7 deg (tested).
    verify_tol_deg : float
        Tolerance [deg] of the numpy re-simulation of every optimal dipole history.
    intersample_points : int
        Points per interval (1 ... 64) at which the optimal trajectories are also evaluated,
        for :attr:`InertiaBound.intersample_max_deg` (1: the grid only).

    Returns
    -------
    PerformanceBound

    Raises
    ------
    InputError
        A bad argument (the message says what was expected).
    SolverFailure
        HiGHS returned anything but optimal (``.status``; an infeasible bound LP means that
        no periodic trajectory exists, e.g. no dipole and a Floquet multiplier 1).
    VerificationError
        The numpy re-simulation disagrees with the LP.

    Notes
    -----
    *What it bounds.* Any controller that holds a periodic steady state commands some periodic
    dipole history within the limits, so its steady max angle is at least the LP value at its
    inertia -- up to the discretisation: the LP restricts the dipole to be constant on the S
    intervals (which can only raise the value) and imposes the angle limit at the S grid points
    only (which can only lower it). The value converges as S grows (GOCE: changes of 0.2 % from
    64 to 128 steps and of 0.03 % from 128 to 256, docs/bound.md); the trajectory found may swing
    further between grid points (:attr:`InertiaBound.intersample_max_deg`). A controller that
    knows the inertia is allowed, so the worst over the vertices bounds every robust
    controller's worst case over the box from below.

    *The LP* (scaled: angles in deg, rates in deg per radian of orbit, dipole over its largest
    limit). Variables ``x_0 .. x_{S-1}``, ``m_0 .. m_{S-1}`` and ``s``; minimise ``s`` subject to
    ``x_{k+1} = Phi x_k + G_k m_k + d_k`` (with ``x_S = x_0``), ``-s <= angle_i(t_k) <= s`` and
    ``|m_kj| <= limit_j`` (exact step maps: :func:`zoh_maps`). The sparsity pattern is built
    once and shared by all inertias. The binding axis is the one with the largest share of the
    dual weight of the angle constraints.
    """
    t_start = time.perf_counter()
    mission = load_mission(mission)
    limit = _dipole_limit(mission, dipole_limit_Am2)
    J, labels, inertia_spec = _inertias(mission, inertias)
    steps = validate.count(steps, "steps", 8, 4096)
    method = validate.choice(method, LP_METHODS, "method")
    tol = validate.number(verify_tol_deg, "verify_tol_deg", positive=True, unit="deg")
    isp = validate.count(intersample_points, "intersample_points", 1, 64)
    holding_torque = validate.boolean(holding_torque, "holding_torque")
    if isinstance(trade_offs, (str, dict)) or not isinstance(trade_offs, (list, tuple)):
        raise InputError(f"trade_offs: expected a sequence of (minimise, limits_deg) pairs, e.g. "
                         f"[('roll', {{'pitch': 0.3}})], got {trade_offs!r}", "trade_offs")
    specs = []
    for k, item in enumerate(trade_offs):
        if not isinstance(item, (list, tuple)) or len(item) != 2:
            raise InputError(f"trade_offs[{k}]: expected a (minimise, limits_deg) pair, e.g. "
                             f"('roll', {{'pitch': 0.3}}), got {item!r}", "trade_offs")
        specs.append(_objective(*item))

    model = getattr(getattr(mission, "field", None), "model", "dipole")
    if model != "dipole":
        raise InputError(f"mission: the bound is over one-orbit periodic trajectories and needs the "
                         f"periodic dipole field (2.14); this mission's field is {model!r}: load it "
                         f"with field='dipole'", "mission")
    loop = PeriodicLoop(mission, np.zeros((3, 6)), q=np.ones(3), gain_input="dipole",
                        field=DipoleField.from_mission(mission), inertias=J,
                        residual_dipole_Am2=residual_dipole_Am2, holding_torque=holding_torque)
    Phi, G, d = zoh_maps(loop, steps)
    D = np.r_[np.full(3, _DEG), np.full(3, _DEG / mission.orbit.rate_rad_s)]
    m_scale = float(np.max(limit)) if np.max(limit) > 0 else 1.0
    problems = tuple(_Problem(Phi[k], G[k], d[k], limit, D, m_scale) for k in range(J.shape[0]))
    pattern = _Pattern(steps)
    ones, free = np.ones(3), np.full(3, math.inf)
    sub = _intersample_maps(loop, steps, isp)
    n, t_lp, per = J.shape[0], time.perf_counter(), []
    xs_all, m_all = np.empty((n, steps + 1, 6)), np.empty((n, steps, 3))
    for k, prob in enumerate(problems):
        what = labels[k]
        status, x, m, s, share = _solve(pattern, prob, ones, free, method, what)
        if status != "optimal":
            raise SolverFailure(f"performance bound ({what}): linprog(method={method!r}) reports "
                                f"the LP infeasible: no periodic trajectory with |m_j| <= "
                                f"{limit.tolist()} A m^2 exists (a Floquet multiplier 1 of the "
                                f"open loop with too small a dipole limit?)", status="2",
                                solver=f"scipy.optimize.linprog/{method}")
        xv, resid = _verify(prob, x, m, s, ones, free, tol, what)
        inner = [np.einsum("ij,kj->ki", P[k], xv[:-1]) + np.einsum("kij,kj->ki", Gs[k], m) + ds[k]
                 for P, Gs, ds in sub]
        axis_max = np.max(np.abs(xv[:-1, :3]), axis=0) * _DEG
        inter = np.max([axis_max] + [np.max(np.abs(y[:, :3]), axis=0) * _DEG for y in inner], axis=0)
        xs_all[k], m_all[k] = xv, m
        per.append(InertiaBound(what, J[k].copy(), s, AXES[int(np.argmax(share))], share,
                                axis_max, inter, np.max(np.abs(m), axis=0), resid))
    worst = int(np.argmax([v.max_angle_deg for v in per]))
    t_to = time.perf_counter()
    tos = tuple(_trade_off(problems, mins, lims, method, tol) for mins, lims in specs)
    inputs = {"mission": mission.name, "mission_digest": mission.digest(), "steps": steps,
              "step_s": loop.period_s / steps, "period_s": loop.period_s,
              "dipole_limit_Am2": limit.tolist(), "holding_torque": holding_torque,
              "residual_dipole_Am2": loop.residual_dipole_Am2.tolist(), "inertias": inertia_spec,
              "inertias_kgm2": J.tolist(), "constraint": "|angle_i(t_k)| at the S grid points",
              "dipole": "piecewise constant on the S intervals",
              "discretisation": "exact zero-order-hold maps (15x15 matrix exponential)",
              "field": loop.field.to_dict(),
              "solver": {"name": "scipy.optimize.linprog", "method": method,
                         "scipy": scipy.__version__, "numpy": np.__version__,
                         "python": platform.python_version()},
              "verify_tol_deg": tol, "intersample_points": isp,
              "trade_offs": [[list(mn), lm] for mn, lm in specs]}
    t = np.arange(steps + 1) * loop.period_s / steps
    timings = {"maps_s": t_lp - t_start, "bound_lps_s": t_to - t_lp,
               "trade_offs_s": time.perf_counter() - t_to, "total_s": time.perf_counter() - t_start}
    return PerformanceBound(per[worst].max_angle_deg, worst, tuple(per), tos, t, xs_all, m_all,
                            inputs, timings, problems)
