"""LMI robust state feedback over the inertia polytope (SPEC sections 2 and 5).

This is the only module of robustmag that imports cvxpy (lazily, inside the solve).

Two closed-loop models (``loop=``)
----------------------------------
``"averaged"`` -- one constant gain ``K`` (ideal torque ``T_mi = -K x``) for the
**orbit-averaged** model ``dx/dt = A(J) x + B(J) Gamma_bar (-K x) + B(J) w`` (seed 4.6), in the
descriptor form of SPEC section 2, ``E(J) dx/dt = A_tilde(J) x + B_tilde Gamma_bar u + B_tilde w``
with ``E = blkdiag(I3, J)`` and ``A_tilde`` **affine in the entries of J**. Every LMI is affine in
``(E, A_tilde)`` for fixed decision variables, which are common to all design inertias; so the
LMIs at the 2^p box vertices hold on the whole box (on the convex hull of the design inertias).

``"periodic"`` -- the same descriptor data with the **true** projection ``Gamma(q, b(t))`` at
``phases`` orbit phases and a periodic Lyapunov function (dilated LMI, see :func:`design_lmi`).

What is proven and what is not
------------------------------
*Averaged* (LMI solved, then re-verified in numpy at every vertex with a margin): for every
inertia of the convex hull of the design inertias, the averaged closed loop
``A(J) - B(J) Gamma_bar K`` has its poles in the requested region (decay rate, disk, sector), the
performance bound holds (at the nominal inertia, or everywhere with ``performance_at="all"``)
and the ideal torque stays within the dipole budget on the invariant ellipsoid. Nothing about the
**true periodic loop** ``A(J) - B(J) Gamma(q, b(t)) K``: averaging only holds for loops slow
against the orbit rate (SPEC section 5), and on GOCE the averaged designs are in fact unstable on
the true loop unless they are heavily regularised.

*Periodic*: for each design inertia, a periodic quadratic Lyapunov function meets the decay and
L2-gain LMI at the sampled phases (not between them: the verification adds the Floquet
multipliers of those loops). No claim for inertias outside the design set.

Over the whole inertia box the true loop is only ever checked by :mod:`robustmag.certify`
(vertices, samples, worst-case search), which :func:`search_design` runs on every candidate.

Scaling
-------
The LMIs are posed in scaled units so that the data are O(1): time ``tau = w0 t`` (eigenvalues
in units of the orbit rate), angles in units of ``a_ref = 1 deg``, rates in ``a_ref w0``,
inertia in ``J_ref = trace(J_nominal) / 3`` and torque in ``T_unit = J_ref w0^2 a_ref``. The
scaled descriptor form is still affine in J; the physical gain is
``K = T_unit K_hat diag(1/a_ref I3, 1/(a_ref w0) I3)``.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import time
import warnings
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from ..errors import InfeasibleDesign, InputError, SolverFailure, VerificationError
from ..mission import Mission, check_inertia, check_weights, load_mission
from ..model.allocation import weighted_projection
from ..model.averaging import GAMMA_BAR_VARIANTS, gamma_bar as _gamma_bar
from ..model.dynamics import linear_matrices, linearize
from ..model.field import mission_field
from .common import Design, weight_matrix as _weight
from .tuning import GOAL_DEG

OBJECTIVES = ("hinf", "h2", "lq")
"""Performance objectives of :func:`design_lmi`."""

SOLVERS = ("CLARABEL", "SCS")
"""Conic solvers accepted by :func:`design_lmi` (through cvxpy)."""

VERTEX_SETS = ("box", "nominal", "box+nominal")
"""Named sets of design inertias of :func:`design_lmi`."""

PERFORMANCE_AT = ("nominal", "all")
"""Where :func:`design_lmi` imposes the performance LMI: at the nominal inertia only (the others
get the stability / region / gain constraints), or at every design inertia."""

LOOPS = ("averaged", "periodic")
"""Closed-loop models of :func:`design_lmi`: the orbit-averaged LTI model, or the true periodic
loop sampled at ``phases`` orbit phases."""

A_REF_RAD = math.pi / 180.0
"""Reference angle of the scaled LMI [rad] (1 deg)."""

DEFAULTS = {
    # common
    "loop": "periodic",
    "q": (1.0, 1.0, 1.0),
    "gamma_bar": "corrected",
    "objective": "hinf",
    "decay_rate_w0": 0.02,
    "angle_weights": (1.0, 0.2, 2.0),
    "control_weight": 0.0,
    "vertices": None,               # "box+nominal" (averaged) / "nominal" (periodic)
    "performance_at": "nominal",
    "solver": "CLARABEL",
    "margin": 1e-4,
    # loop = "periodic"
    "phases": 24,
    "dilation": 10.0,
    # loop = "averaged" only
    "max_natural_freq_w0": 3.0,
    "min_damping": 0.0,
    "dipole_limit_Am2": None,       # min(mission.magnetorquers.m_max_Am2)
    "excursion": None,              # |mission.x0|
    "fluctuation_weight": 0.0,
    "lq_W": None,                   # mission.controller.lqr_W
    "lq_R": None,                   # mission.controller.lqr_R
    "x0": None,                     # mission.x0
}
"""Built-in defaults of :func:`design_lmi` (used when neither the call nor the mission's
``[controller.lmi]`` table gives a value); ``None`` means "from the mission". The common and
periodic values are the LMI of the best GOCE design (see :func:`search_design`): the periodic
LMI at the nominal inertia with q = (1, 1, 1) -- stable on the nominal true loop (rho 0.60) with a
steady roll of 0.73 deg and yaw of 0.21 deg under the 2 A m^2 residual dipole, but NOT stable at
the high-sigma1 corner of the inertia box (rho 1.06). The GOCE mission also records the
``gain_factors`` of its true-loop tuning, which make it certified over the box (worst rho 0.686)."""

_PARAMS = tuple(DEFAULTS)

AVERAGED_ONLY = ("max_natural_freq_w0", "min_damping", "dipole_limit_Am2", "excursion",
                 "fluctuation_weight", "lq_W", "lq_R", "x0")
"""Options of the averaged-model LMI only (giving one in a call selects ``loop="averaged"``)."""

PERIODIC_ONLY = ("phases", "dilation")
"""Options of the periodic-loop LMI only."""

_NEUTRAL = {"max_natural_freq_w0": math.inf, "min_damping": 0.0, "dipole_limit_Am2": math.inf,
            "fluctuation_weight": 0.0, "excursion": None, "lq_W": None, "lq_R": None, "x0": None}

SOLVER_OPTIONS = {
    "CLARABEL": {"tol_gap_abs": 1e-7, "tol_gap_rel": 1e-7, "tol_feas": 1e-8, "max_iter": 500},
    "SCS": {"eps_abs": 1e-6, "eps_rel": 1e-6, "max_iters": 50000},
}
"""Solver tolerances. A status of "optimal" under these is still only accepted after the
independent numpy re-verification (:meth:`LMIProblem.verify`)."""

FIELD_SAMPLES_PER_ORBIT = 3600
"""Orbit phases used to bound ``|b|`` from below and ``||Gamma(q, b)||`` from above."""


# --------------------------------------------------------------------------- helpers

def _bmat(rows):
    """``cvxpy.bmat`` if any block is a cvxpy expression, else ``numpy.block``."""
    import cvxpy as cp
    if any(isinstance(b, cp.Expression) for r in rows for b in r):
        return cp.bmat(rows)
    return np.block([[np.asarray(b, dtype=float) for b in r] for r in rows])


def _sym(M):
    return (M + M.T) / 2


def _finite_float(value, name, *, lo=None, allow_inf=False, positive=False):
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise InputError(f"{name}: expected a number, got {value!r}", name)
    v = float(value)
    if math.isnan(v) or (math.isinf(v) and not (allow_inf and v > 0)):
        raise InputError(f"{name}: expected a finite number{' or inf' if allow_inf else ''}, got {v}",
                         name)
    if positive and v <= 0:
        raise InputError(f"{name}: expected a positive number, got {v}", name)
    if lo is not None and v < lo:
        raise InputError(f"{name}: expected a number >= {lo}, got {v}", name)
    return v


def _vector(value, n, name, *, positive=False, nonnegative=False):
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected {n} numbers, got {value!r}", name) from None
    if arr.shape != (n,) or not np.all(np.isfinite(arr)):
        raise InputError(f"{name}: expected {n} finite numbers, got {value!r}", name)
    if positive and np.any(arr <= 0):
        raise InputError(f"{name}: expected {n} positive numbers, got {arr.tolist()}", name)
    if nonnegative and np.any(arr < 0):
        raise InputError(f"{name}: expected {n} non-negative numbers, got {arr.tolist()}", name)
    return arr


def _sqrtm_psd(w):
    ev, V = np.linalg.eigh(_sym(w))
    return (V * np.sqrt(np.clip(ev, 0, None))) @ V.T


def fluctuation_matrix(mission, q, G_bar, J_ref: float) -> np.ndarray:
    """Mean square of the angular-acceleration fluctuation ``J_hat^-1 (Gamma(q, b(t)) - G_bar) u``.

    Returns ``M = mean_t[(Gamma(t) - G_bar)^T J_hat^-2 (Gamma(t) - G_bar)]`` (3, 3), with
    ``J_hat = J_nominal / J_ref``: ``u^T M u`` is the orbit-mean square of the part of the
    acceleration (scaled units, deg per orbit-radian^2 for u in torque units ``T_unit``) that the
    averaged model leaves out. The first-order averaging error of the loop is driven by it.
    """
    t = np.linspace(0.0, mission.orbit.period_s, FIELD_SAMPLES_PER_ORBIT, endpoint=False)
    dG = weighted_projection(q, mission_field(mission, t)) - np.asarray(G_bar)
    Jinv = np.linalg.inv(mission.spacecraft.inertia_kgm2 / J_ref)
    F = Jinv @ dG
    return _sym(np.einsum("nji,njk->ik", F, F) / len(t))


def field_bounds(mission, q) -> tuple[float, float]:
    """``(min |b| [T], max ||Gamma(q, b(t))||_2)`` over one orbit (sampled densely).

    Used to translate the dipole limit into a bound on the ideal torque (see :func:`design_lmi`).
    """
    t = np.linspace(0.0, mission.orbit.period_s, FIELD_SAMPLES_PER_ORBIT, endpoint=False)
    b = mission_field(mission, t)
    G = weighted_projection(q, b)
    return float(np.linalg.norm(b, axis=1).min()), float(np.linalg.norm(G, 2, axis=(1, 2)).max())


# --------------------------------------------------------------------------- problem data

@dataclass
class LMISolution:
    """Numerical values returned by the solver (scaled units, see the module docstring).

    Attributes
    ----------
    X : ndarray (6, 6)
        Lyapunov matrix (the invariant ellipsoid is ``{x_hat : x_hat^T X^-1 x_hat <= 1}``).
    Y : ndarray (3, 6)
        ``Y = K_hat X``.
    slacks : dict of ndarray
        Finsler multipliers of each descriptor LMI.
    scalars : dict of float
        ``gamma`` (H-infinity), ``nu`` (H2 squared bound), ``cost`` (LQ bound) when used.
    Xi : ndarray or None
        H2 auxiliary matrix.
    status, solver : str
    solve_time_s : float
    """

    X: np.ndarray
    Y: np.ndarray
    slacks: dict
    scalars: dict
    Xi: np.ndarray | None = None
    status: str = ""
    solver: str = ""
    solve_time_s: float = 0.0

    @property
    def K_hat(self) -> np.ndarray:
        """Scaled gain ``Y X^-1``."""
        return np.linalg.solve(self.X.T, self.Y.T).T

    def copy(self) -> "LMISolution":
        return dataclasses.replace(
            self, X=self.X.copy(), Y=self.Y.copy(),
            slacks={k: v.copy() for k, v in self.slacks.items()}, scalars=dict(self.scalars),
            Xi=None if self.Xi is None else self.Xi.copy())


@dataclass
class LMIProblem:
    """Scaled data of one LMI synthesis (built by :func:`lmi_problem`).

    Attributes (scaled units unless stated)
    ---------------------------------------
    inertias : ndarray (n, 3, 3)
        Design vertices [kg m^2].
    E, At : ndarray (n, 6, 6)
        Scaled descriptor matrices ``E_hat = blkdiag(I, J/J_ref)`` and ``A_tilde_hat``.
    Bt : ndarray (6, 3)
        ``[0; I3]``.
    Gb : ndarray (3, 3)
        Gamma_bar.
    """

    mission: Mission
    params: dict
    q: np.ndarray
    inertias: np.ndarray
    vertex_labels: list
    E: np.ndarray
    At: np.ndarray
    Bt: np.ndarray
    Gb: np.ndarray
    w0: float
    J_ref: float
    T_unit: float
    state_scale: np.ndarray
    alpha: float
    disk: float
    sector: tuple | None
    objective: str
    Bw: np.ndarray
    Cz: np.ndarray
    Dz: np.ndarray
    disturbance_scale_Nm: float
    lq_Wh: np.ndarray
    lq_Rh: np.ndarray
    lq_scale: float
    x0_hat: np.ndarray
    gain_vertices: np.ndarray | None
    torque_limit_hat: float
    torque_limit_Nm: float
    field_min_T: float
    gamma_norm_max: float
    margin: float
    solver: str
    perf_mask: np.ndarray | None = None
    loop: str = "averaged"
    phases: int = 0
    dilation: float = 0.0
    Gt: np.ndarray | None = None
    Bwt: np.ndarray | None = None

    # ---------------------------------------------------------------- units
    def gain_physical(self, K_hat) -> np.ndarray:
        """Physical gain K [N m / rad, N m s / rad] from the scaled one."""
        return self.T_unit * np.asarray(K_hat) * self.state_scale[None, :]

    # ---------------------------------------------------------------- LMIs
    def constraint_matrices(self, v, groups=None):
        """Every LMI of the problem as ``(name, vertex, sense, matrix)``.

        ``v`` holds either cvxpy variables or numpy values under the keys ``X, Y, U_<group>,
        gamma, nu, Xi, cost``; ``sense`` is ``"neg"`` (``matrix <= -margin I``) or ``"pos"``
        (``matrix >= margin I``). The same code builds the cvxpy constraints and the numpy
        matrices of the independent re-verification.
        """
        groups = self.active_groups() if groups is None else groups
        if self.loop == "periodic":
            return self._periodic_matrices(v)
        out = [("X", None, "pos", _sym(v["X"]))]
        X, Y = v["X"], v["Y"]
        # A_cl X = E^-1 Z = Zbar + [0; J_hat^-1 Zl]: the kinematic rows do not depend on J
        Zbar = _bmat([[X[3:, :]], [np.zeros((3, 6))]])
        for k in range(len(self.inertias)):
            Jh = self.E[k, 3:, 3:]
            Zl = self.At[k, 3:, :] @ X - self.Gb @ Y
            if "decay" in groups:
                # Re(lambda) < -alpha: L = [2 alpha], M = [1]
                out.append(("decay", k, "neg",
                            _region(np.array([[2 * self.alpha]]), np.array([[1.0]]), X, Zbar, Zl, Jh,
                                    v["U_decay"])))
            if "disk" in groups:
                r = self.disk
                out.append(("disk", k, "neg",
                            _region(np.array([[-r, 0.0], [0.0, -r]]),
                                    np.array([[0.0, 1.0], [0.0, 0.0]]), X, Zbar, Zl, Jh, v["U_disk"])))
            if "sector" in groups:
                s, c = self.sector
                out.append(("sector", k, "neg",
                            _region(np.zeros((2, 2)), np.array([[s, c], [-c, s]]), X, Zbar, Zl, Jh,
                                    v["U_sector"])))
            if "performance" in groups and self.perf_mask[k]:
                out.append(("performance", k, "neg", self._performance(v, X, Y, Zbar, Zl, Jh)))
        if "performance" in groups and self.objective == "h2":
            Czcl = self.Cz @ X - self.Dz @ Y
            out.append(("h2_output", None, "pos", _sym(_bmat([[v["Xi"], Czcl], [Czcl.T, X]]))))
        if "performance" in groups and self.objective == "lq":
            # [[Xi, D], [D, X]] >= 0: Xi >= D X^-1 D, D = diag(|x0|) (initial-state box)
            D = np.diag(np.abs(self.x0_hat))
            out.append(("lq_cost", None, "pos", _sym(_bmat([[v["Xi"], D], [D, X]]))))
        if "gain" in groups:
            for j, xs in enumerate(self.gain_vertices):
                xs = xs[:, None]
                out.append(("ellipsoid", j, "pos", _sym(_bmat([[np.ones((1, 1)), xs.T], [xs, X]]))))
            T = self.torque_limit_hat
            # [[X, Y^T], [Y, T^2 I]] >= 0, scaled by diag(I, 1/T) for conditioning
            out.append(("torque", None, "pos", _sym(_bmat([[X, Y.T / T], [Y / T, np.eye(3)]]))))
        return out

    def _periodic_matrices(self, v):
        """Dissipation LMIs of the true periodic loop at the sampled phases (dilated form).

        For each design inertia j and node k (time ``tau_k = 2 pi k / N``), with ``P_j(tau)``
        piecewise linear between nodes, both one-sided derivatives ``dP = (P_k+1 - P_k) / h`` and
        ``(P_k - P_k-1) / h`` are used at node k (each segment's derivative at both of its ends).
        """
        G, L, g, lam = v["X"], v["Y"], v["gamma"], self.dilation
        out = []
        n, N, h = len(self.inertias), self.phases, 2 * math.pi / self.phases
        nz = self.Cz.shape[0]
        Z0 = np.zeros
        CG = self.Cz @ G - self.Dz @ L
        for j in range(n):
            E, At = self.E[j], self.At[j]
            EG = E @ G
            vv = -(EG + EG.T)
            P = v["P"][j]
            for k in range(N):
                out.append(("P", (j, k), "pos", _sym(P[k])))
            for k in range(N):
                AG = At @ G - self.Bt @ self.Gt[k] @ L
                Bw = self.Bwt[k]
                for dP in ((P[(k + 1) % N] - P[k]) / h, (P[k] - P[(k - 1) % N]) / h):
                    xx = dP + 2 * self.alpha * P[k] + lam * (AG + AG.T)
                    vx = P[k] + AG - lam * EG.T
                    if self.perf_mask[j]:
                        M = _bmat([[xx, vx.T, lam * Bw, CG.T],
                                   [vx, vv, Bw, Z0((6, nz))],
                                   [lam * Bw.T, Bw.T, -g * np.eye(3), Z0((3, nz))],
                                   [CG, Z0((nz, 6)), Z0((nz, 3)), -g * np.eye(nz)]])
                    else:       # stability (decay) only at this inertia
                        M = _bmat([[xx, vx.T], [vx, vv]])
                    out.append(("periodic", (j, k), "neg", _sym(M)))
        return out

    def _performance(self, v, X, Y, Zbar, Zl, Jh):
        Z0 = np.zeros
        Lyap = Zbar + Zbar.T
        cw = self.Bw[3:]                       # disturbance input of the rate rows
        if self.objective == "hinf":
            g = v["gamma"]
            nz = self.Cz.shape[0]
            Czcl = self.Cz @ X - self.Dz @ Y
            blocks = [[Lyap, Zl.T, Z0((6, 3)), Czcl.T],
                      [Zl, Z0((3, 3)), cw, Z0((3, nz))],
                      [Z0((3, 6)), cw.T, -g * np.eye(3), Z0((3, nz))],
                      [Czcl, Z0((nz, 3)), Z0((nz, 3)), -g * np.eye(nz)]]
            sizes = [6, 3, 3, nz]
        elif self.objective == "h2":
            blocks = [[Lyap, Zl.T, Z0((6, 3))],
                      [Zl, Z0((3, 3)), cw],
                      [Z0((3, 6)), cw.T, -np.eye(3)]]
            sizes = [6, 3, 3]
        else:  # lq
            Wx = self.lq_Wh @ X
            Ru = self.lq_Rh @ Y
            blocks = [[Lyap, Zl.T, Wx.T, Ru.T],
                      [Zl, Z0((3, 3)), Z0((3, 6)), Z0((3, 3))],
                      [Wx, Z0((6, 3)), -np.eye(6), Z0((6, 3))],
                      [Ru, Z0((3, 3)), Z0((3, 6)), -np.eye(3)]]
            sizes = [6, 3, 6, 3]
        return _finsler(blocks, sizes, [(1, 0)], Jh, v["U_performance"])

    def active_groups(self):
        if self.loop == "periodic":
            return ("periodic",)
        g = ["decay"]
        if math.isfinite(self.disk):
            g.append("disk")
        if self.sector is not None:
            g.append("sector")
        if self.gain_vertices is not None:
            g.append("gain")
        g.append("performance")
        return tuple(g)

    def slack_shapes(self):
        """Shapes of the Finsler multipliers of each descriptor LMI group."""
        nz = self.Cz.shape[0]
        perf = {"hinf": 12 + nz, "h2": 12, "lq": 18}[self.objective]
        return {"decay": (9, 3), "disk": (15, 3), "sector": (18, 6), "performance": (perf, 3)}

    # ---------------------------------------------------------------- solve
    def solve(self, groups=None, objective=True) -> LMISolution:
        """Solve the LMIs with cvxpy; raise on anything but status ``"optimal"``.

        Parameters
        ----------
        groups : tuple of str, optional
            Constraint groups to include (default all active ones); used by the infeasibility
            diagnosis.
        objective : bool
            Minimise the performance bound (else a pure feasibility problem).
        """
        import cvxpy as cp
        groups = self.active_groups() if groups is None else tuple(groups)
        periodic = self.loop == "periodic"
        v = {"X": cp.Variable((6, 6), symmetric=not periodic), "Y": cp.Variable((3, 6))}
        obj = 0
        if periodic:
            v["P"] = [[cp.Variable((6, 6), symmetric=True) for _ in range(self.phases)]
                      for _ in range(len(self.inertias))]
            v["gamma"] = cp.Variable(nonneg=True)
            obj = v["gamma"]
        else:
            for g, shape in self.slack_shapes().items():
                if g in groups:
                    v[f"U_{g}"] = cp.Variable(shape)
        if "performance" in groups:
            if self.objective == "hinf":
                v["gamma"] = cp.Variable(nonneg=True)
                obj = v["gamma"]
            else:
                nx = self.Cz.shape[0] if self.objective == "h2" else 6
                v["Xi"] = cp.Variable((nx, nx), symmetric=True)
                obj = cp.trace(v["Xi"])
        cons = []
        for _name, _k, sense, M in self.constraint_matrices(v, groups):
            I = np.eye(M.shape[0])
            cons.append(M << -self.margin * I if sense == "neg" else M >> self.margin * I)
        prob = cp.Problem(cp.Minimize(obj if objective else 0), cons)
        opts = dict(SOLVER_OPTIONS[self.solver])
        t0 = time.perf_counter()
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                prob.solve(solver=self.solver, **opts)
            except cp.error.SolverError as exc:
                raise SolverFailure(f"{self.solver} failed on the LMI problem ({exc}); try "
                                    f"solver='{'SCS' if self.solver == 'CLARABEL' else 'CLARABEL'}'",
                                    "error", self.solver) from None
        dt = time.perf_counter() - t0
        status = str(prob.status)
        if status in ("infeasible", "infeasible_inaccurate"):
            raise InfeasibleDesign(f"LMI problem reported {status} by {self.solver}", status, self.solver)
        if status != "optimal":
            note = "; ".join(str(w.message) for w in caught)
            raise SolverFailure(f"{self.solver} returned status {status!r} (only 'optimal' is "
                                f"accepted){'; ' + note if note else ''}; try the other solver or a "
                                "larger margin", status, self.solver)
        val = lambda x: np.array(x.value, dtype=float)  # noqa: E731
        slacks = {k[2:]: val(x) for k, x in v.items() if k.startswith("U_")}
        if periodic:
            slacks["P"] = np.array([[val(x) for x in row] for row in v["P"]])
        scalars = {k: float(v[k].value) for k in ("gamma",) if k in v}
        Xi = val(v["Xi"]) if "Xi" in v else None
        if Xi is not None:
            scalars["nu" if self.objective == "h2" else "cost"] = float(np.trace(Xi))
        return LMISolution(X=val(v["X"]), Y=val(v["Y"]), slacks=slacks, scalars=scalars, Xi=Xi,
                           status=status, solver=self.solver, solve_time_s=dt)

    # ---------------------------------------------------------------- verify
    def verify(self, sol: LMISolution, *, verify_margin=None) -> dict:
        """Independent numpy re-verification of a solution; raise VerificationError on failure.

        Two layers:

        1. every LMI of :meth:`constraint_matrices`, evaluated in numpy from the returned values
           and symmetrised, must have its eigenvalues (``eigvalsh``) beyond ``verify_margin``
           (default half the solve margin) with the right sign, at every vertex;
        2. the properties the LMIs imply are checked directly on the physical averaged closed
           loop ``A(J_v) - B(J_v) Gamma_bar K`` at every vertex: Hurwitz, poles in the region,
           the H-infinity norm (Hamiltonian bisection) / H2 norm / LQ cost (Lyapunov equations)
           below the bound, and the ideal-torque bound on the ellipsoid.

        Returns
        -------
        dict
            Worst margins per group and the checked closed-loop numbers (JSON-serialisable).
        """
        vm = 0.5 * self.margin if verify_margin is None else float(verify_margin)
        for name in ("X", "Y"):
            a = getattr(sol, name)
            if a is None or not np.all(np.isfinite(a)):
                raise VerificationError(f"LMI solution: {name} is missing or not finite")
        X = sol.X if self.loop == "periodic" else _sym(sol.X)
        vals = {"X": X, "Y": sol.Y, **{f"U_{k}": s for k, s in sol.slacks.items()},
                **sol.scalars}
        if self.loop == "periodic":
            vals["P"] = sol.slacks["P"]
        if sol.Xi is not None:
            vals["Xi"] = _sym(sol.Xi)
        worst: dict[str, float] = {}
        for name, k, sense, M in self.constraint_matrices(vals):
            ev = np.linalg.eigvalsh(_sym(np.asarray(M, dtype=float)))
            m = -ev.max() if sense == "neg" else ev.min()
            worst[name] = min(worst.get(name, np.inf), float(m))
            if not m >= vm:
                if k is None:
                    where = ""
                elif isinstance(k, tuple):
                    where = f" at vertex {k[0]} ({self.vertex_labels[k[0]]}), phase node {k[1]}"
                elif name == "ellipsoid":
                    where = f" at excursion corner {k}"
                else:
                    where = f" at vertex {k} ({self.vertex_labels[k]})"
                raise VerificationError(
                    f"LMI '{name}'{where} fails the numpy re-check: margin {m:.3g} < {vm:.3g} "
                    f"(eigenvalues must be {'<=' if sense == 'neg' else '>='} "
                    f"{'-' if sense == 'neg' else ''}{vm:.3g})")
        return {"lmi_margins": worst, "verify_margin": vm, **self._check_closed_loop(sol)}

    def _check_closed_loop(self, sol):
        if self.loop == "periodic":
            return _periodic_check(self, sol)
        K_hat = sol.K_hat
        K = self.gain_physical(K_hat)
        A, B, _ = linear_matrices(self.inertias, self.w0)
        Acl = A - B @ self.Gb @ K
        ev = np.linalg.eigvals(Acl) / self.w0                         # units of w0
        rel = 1e-6
        out = {}
        max_re = ev.real.max(axis=1)
        out["averaged_max_real_w0"] = float(max_re.max())
        out["averaged_max_abs_w0"] = float(np.abs(ev).max())
        if np.any(max_re >= 0):
            k = int(np.argmax(max_re))
            raise VerificationError(f"averaged closed loop is not Hurwitz at vertex {k} "
                                    f"({self.vertex_labels[k]}): max Re(lambda) = {max_re[k]:.3g} w0")
        if np.any(max_re > -self.alpha * (1 - rel)):
            raise VerificationError(f"averaged closed loop decays slower than the requested "
                                    f"{self.alpha} w0: max Re(lambda) = {max_re.max():.4g} w0")
        if math.isfinite(self.disk) and np.abs(ev).max() > self.disk * (1 + rel):
            raise VerificationError(f"averaged closed-loop pole of modulus {np.abs(ev).max():.4g} w0 "
                                    f"outside the disk of radius {self.disk} w0")
        if self.sector is not None:
            zeta = -ev.real / np.abs(ev)
            out["averaged_min_damping"] = float(zeta.min())
            if zeta.min() < self.sector[1] * (1 - rel) - 1e-9:
                raise VerificationError(f"averaged closed-loop damping {zeta.min():.4g} below the "
                                        f"requested {self.sector[1]}")
        # scaled closed loops for the performance checks
        Einv = np.linalg.inv(self.E)
        Ah = Einv @ (self.At - self.Bt @ self.Gb @ K_hat)
        Bh = Einv @ self.Bw
        Ch = self.Cz - self.Dz @ K_hat
        if self.objective == "hinf":
            g = sol.scalars["gamma"]
            norms = np.array([_hinf_norm(Ah[k], Bh[k], Ch) for k in np.nonzero(self.perf_mask)[0]])
            out["hinf_vertex_norms"] = norms.tolist()
            out["hinf_bound"] = g
            if norms.max() > g * (1 + rel):
                raise VerificationError(f"H-infinity norm {norms.max():.6g} exceeds the LMI bound "
                                        f"gamma = {g:.6g}")
        elif self.objective == "h2":
            nu = sol.scalars["nu"]
            h2 = np.array([_h2_norm_sq(Ah[k], Bh[k], Ch) for k in np.nonzero(self.perf_mask)[0]])
            out["h2_sq_vertex"] = h2.tolist()
            out["h2_sq_bound"] = nu
            if h2.max() > nu * (1 + rel):
                raise VerificationError(f"H2 norm^2 {h2.max():.6g} exceeds the LMI bound {nu:.6g}")
        else:
            t = sol.scalars["cost"]
            Kh = K_hat
            Qc = self.lq_Wh.T @ self.lq_Wh + Kh.T @ self.lq_Rh.T @ self.lq_Rh @ Kh
            D = np.diag(np.abs(self.x0_hat))
            x0_bound = float(self.x0_hat @ np.linalg.solve(_sym(sol.X), self.x0_hat))
            costs, costs_x0 = [], []
            for k in np.nonzero(self.perf_mask)[0]:
                P = scipy.linalg.solve_continuous_lyapunov(Ah[k].T, -Qc)
                costs.append(float(np.trace(D @ P @ D)))
                costs_x0.append(float(self.x0_hat @ P @ self.x0_hat))
            c = self.lq_scale                  # LMI costs are in units of 1/c (see _lq_scale)
            out["lq_vertex_costs"] = [x / c for x in costs]
            out["lq_cost_bound"] = t / c
            out["lq_x0_vertex_costs"] = [x / c for x in costs_x0]
            out["lq_x0_cost_bound"] = x0_bound / c
            if max(costs) > t * (1 + rel) or max(costs_x0) > x0_bound * (1 + rel):
                raise VerificationError(f"LQ cost {max(costs):.6g} (x0: {max(costs_x0):.6g}) exceeds the "
                                        f"guaranteed bound {t:.6g} (x0: {x0_bound:.6g})")
        if self.gain_vertices is not None:
            X = _sym(sol.X)
            q = np.einsum("ni,ij,nj->n", self.gain_vertices, np.linalg.inv(X), self.gain_vertices)
            Xh = _sqrtm_psd(X)
            tmax = float(np.linalg.norm(K_hat @ Xh, 2))
            out["ellipsoid_max_level"] = float(q.max())
            out["torque_on_ellipsoid_Nm"] = tmax * self.T_unit
            if q.max() > 1 + rel or tmax > self.torque_limit_hat * (1 + rel):
                raise VerificationError(
                    f"gain bound violated: excursion box level {q.max():.6g} (<= 1 required), ideal "
                    f"torque {tmax * self.T_unit:.4g} N m on the ellipsoid (<= {self.torque_limit_Nm:.4g})")
        return out


def _lin(terms):
    """Sum of ``coef * matrix`` over the non-zero coefficients (None if all are zero)."""
    acc = None
    for c, M in terms:
        if c != 0:
            acc = c * M if acc is None else acc + c * M
    return acc


def _periodic_check(prob, sol):
    from ..certify.satellite import continuous_multipliers   # lazy: certify sits beside design
    K = prob.gain_physical(sol.K_hat)
    d = Design(K=K, q=prob.q, kind="lmi")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            info = continuous_multipliers(prob.mission, d, prob.inertias)
    except (np.linalg.LinAlgError, FloatingPointError, ValueError) as exc:
        raise VerificationError(f"Floquet check of the periodic LMI gain failed ({exc}); the gain is "
                                f"too large (max |K| = {np.abs(K).max():.3g}): the LMI is near "
                                "infeasibility") from None
    rho = np.atleast_1d(info.spectral_radius)
    err = np.atleast_1d(info.error_estimate)
    bound = math.exp(-2 * math.pi * prob.alpha)
    out = {"floquet_rho": rho.tolist(), "floquet_error": err.tolist(), "lmi_rho_bound": bound,
           "lmi_bound_holds": bool(np.all(rho <= bound * (1 + 1e-6) + err)),
           "hinf_bound_periodic": sol.scalars["gamma"]}
    bad = np.nonzero(rho - err >= 1)[0]
    if bad.size:
        j = int(bad[0])
        raise VerificationError(
            f"the sampled-phase LMI holds but the true periodic loop is unstable at vertex {j} "
            f"({prob.vertex_labels[j]}): Floquet rho = {rho[j]:.4f}; the LMI misses the variation "
            f"between the {prob.phases} phase nodes: increase phases")
    return out


def _region(L, M, X, Zbar, Zl, Jh, U):
    """Chilali-Gahinet region LMI of the averaged loop, affine in the inertia.

    The region ``{z : L + M z + M^T conj(z) < 0}`` contains the eigenvalues of
    ``A_cl = E^-1 (A_tilde - B_tilde Gamma_bar K)`` if
    ``N = L (x) X + M (x) (A_cl X) + M^T (x) (A_cl X)^T < 0`` (Chilali & Gahinet 1996).
    With ``Z = A_tilde X - B_tilde Gamma_bar Y`` (affine in J) and ``E = blkdiag(I, J_hat)``,
    ``A_cl X = Zbar + [0; J_hat^-1 Zl]`` where ``Zbar = [X_rates; 0]`` and ``Zl`` are the rate rows of
    Z. So ``N = T^T Psi T`` with the extra variables ``v_i = J_hat^-1 y_i,rates``; Finsler's lemma
    with the free multiplier U gives the equivalent (for one J) ``Psi + sym(U W) < 0``, ``W`` the
    rows ``J_hat v_i - y_i,rates`` -- affine in J.
    """
    k = L.shape[0]
    rows_v = [i for i in range(k) if np.any(M[i] != 0)]
    sizes = [6] * k + [3] * len(rows_v)
    blocks = [[None] * len(sizes) for _ in sizes]
    for i in range(k):
        for j in range(k):
            b = _lin([(L[i, j], X), (M[i, j], Zbar), (M[j, i], Zbar.T)])
            blocks[i][j] = np.zeros((6, 6)) if b is None else b
    for a, i in enumerate(rows_v):
        for j in range(k):
            b = _lin([(M[i, j], Zl)])
            blocks[k + a][j] = np.zeros((3, 6)) if b is None else b
            blocks[j][k + a] = np.zeros((6, 3)) if b is None else b.T
        for c in range(len(rows_v)):
            blocks[k + a][k + c] = np.zeros((3, 3))
    return _finsler(blocks, sizes, [(k + a, i) for a, i in enumerate(rows_v)], Jh, U)


def _finsler(blocks, sizes, pairs, Jh, U):
    """``sym(Psi + U W)``; W stacks, for each pair (v, y), the rows ``J_hat v - y_rates``."""
    Psi = _bmat(blocks)
    W = np.zeros((3 * len(pairs), sum(sizes)))
    offs = np.concatenate([[0], np.cumsum(sizes)])
    for p, (iv, iy) in enumerate(pairs):
        W[3 * p:3 * p + 3, offs[iv]:offs[iv + 1]] = Jh
        W[3 * p:3 * p + 3, offs[iy] + 3:offs[iy] + 6] = -np.eye(3)
    UW = U @ W
    return _sym(Psi + UW + UW.T)


def _hinf_norm(A, B, C, rtol=1e-9):
    """H-infinity norm of ``C (sI - A)^-1 B`` (A Hurwitz) by Hamiltonian bisection."""
    w = np.concatenate([[0.0], np.logspace(-3, 3, 400)])
    lo = max(np.linalg.norm(C @ np.linalg.solve(1j * x * np.eye(len(A)) - A, B), 2) for x in w)
    hi = max(2 * lo, 1e-300)

    def has_imag(g):
        H = np.block([[A, B @ B.T / g], [-C.T @ C / g, -A.T]])
        ev = np.linalg.eigvals(H)
        return np.any(np.abs(ev.real) < 1e-8 * max(1.0, np.abs(ev).max()))

    while has_imag(hi):
        hi *= 2
    while hi - lo > rtol * hi:
        mid = 0.5 * (lo + hi)
        if has_imag(mid):
            lo = mid
        else:
            hi = mid
    return hi


def _h2_norm_sq(A, B, C):
    Wc = scipy.linalg.solve_continuous_lyapunov(A, -B @ B.T)
    return float(np.trace(C @ Wc @ C.T))


# --------------------------------------------------------------------------- building

def _lq_scale(At, E, Bt, Gb, inertias, mission, Wh, Rh) -> float:
    """Normalisation c of the LQ weights so that the Riccati solution of the nominal (or first)
    design model has largest eigenvalue 1 (the LQ LMI is otherwise too badly scaled for an
    interior-point solver: the seed's weights span 1e-9..1e-3 in scaled units)."""
    nominal = mission.spacecraft.inertia_kgm2
    k = next((i for i, J in enumerate(inertias) if np.allclose(J, nominal)), 0)
    Einv = np.linalg.inv(E[k])
    try:
        S = scipy.linalg.solve_continuous_are(Einv @ At[k], Einv @ Bt @ Gb, _sym(Wh),
                                              _sym(Rh) + 1e-300 * np.eye(3))
        top = float(np.linalg.eigvalsh(_sym(S)).max())
    except (np.linalg.LinAlgError, ValueError):
        top = float(np.linalg.eigvalsh(_sym(Wh)).max())
    return 1.0 / top if top > 0 and math.isfinite(top) else 1.0


def _is_value(value, ref) -> bool:
    """Whether ``value`` equals the scalar (or None) ``ref`` -- safe for arrays and strings."""
    if ref is None or value is None:
        return value is ref
    try:
        return float(value) == float(ref)
    except (TypeError, ValueError):
        return False


def _resolve_params(mission, overrides):
    rec = {k: v for k, v in mission.controller.lmi.items() if k != "gain_factors"}
    unknown = set(rec) - set(_PARAMS)
    if unknown:
        raise InputError(f"controller.lmi: unknown parameter(s) {sorted(unknown)}; allowed: "
                         f"{sorted(_PARAMS)}", f"controller.lmi.{sorted(unknown)[0]}")
    p = dict(DEFAULTS)
    p.update(rec)
    p.update({k: v for k, v in overrides.items() if v is not None})
    return p


def _design_vertices(mission, spec):
    box = mission.spacecraft.inertia_box
    nominal = mission.spacecraft.inertia_kgm2
    if isinstance(spec, str):
        if spec not in VERTEX_SETS:
            raise InputError(f"vertices: expected one of {VERTEX_SETS} or an (n, 3, 3) array of "
                             f"inertias, got {spec!r}", "vertices")
        V, labels = [], []
        if spec in ("box", "box+nominal"):
            V += list(box.vertices())
            labels += ["box " + "".join("+" if c > 0 else "-" for c in u)
                       for u in box.vertex_coordinates()]
        if spec in ("nominal", "box+nominal"):
            V.append(nominal)
            labels.append("nominal")
        return np.array(V, dtype=float), labels
    try:
        arr = np.array(spec, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"vertices: expected one of {VERTEX_SETS} or an (n, 3, 3) array", "vertices") \
            from None
    if arr.ndim == 2:
        arr = arr[None]
    if arr.ndim != 3 or arr.shape[1:] != (3, 3) or arr.shape[0] == 0:
        raise InputError(f"vertices: expected an (n, 3, 3) array of inertias, got shape {arr.shape}",
                         "vertices")
    for k in range(arr.shape[0]):
        try:
            check_inertia(arr[k], f"vertices[{k}]")
        except ValueError as exc:
            raise InputError(str(exc), "vertices") from None
    return arr, [f"given {k}" for k in range(arr.shape[0])]


def lmi_problem(mission, **params) -> LMIProblem:
    """Validate the parameters of :func:`design_lmi` and build the scaled LMI data.

    Same keywords as :func:`design_lmi` (``None`` = from ``mission.controller.lmi``, else the
    built-in :data:`DEFAULTS`).
    """
    mission = load_mission(mission)
    unknown = set(params) - set(_PARAMS)
    if unknown:
        raise InputError(f"unknown LMI parameter(s) {sorted(unknown)}; allowed: {sorted(_PARAMS)}",
                         sorted(unknown)[0])
    call = {k: v for k, v in params.items() if v is not None}
    if "loop" not in call and (any(k in call for k in AVERAGED_ONLY)
                               or call.get("objective") in ("h2", "lq")):
        call["loop"] = "averaged"          # an averaged-only option asks for the averaged model
    p = _resolve_params(mission, call)
    loop = p["loop"]
    if loop not in LOOPS:
        raise InputError(f"loop: expected one of {LOOPS}, got {loop!r}", "loop")
    periodic = loop == "periodic"
    # options of the other loop: an error when given in the call; recorded ones are not used
    other = AVERAGED_ONLY if periodic else PERIODIC_ONLY
    for name in other:
        if name in call and not _is_value(call[name], _NEUTRAL.get(name, DEFAULTS[name])):
            raise InputError(f"{name}: only for loop={'averaged' if periodic else 'periodic'!r}; "
                             f"leave it unset (loop={loop!r})", name)
        p[name] = _NEUTRAL.get(name, DEFAULTS[name]) if periodic else DEFAULTS[name]
    if periodic and p["objective"] != "hinf":
        if "objective" in call:
            raise InputError(f"objective: loop='periodic' supports only 'hinf', got {p['objective']!r}",
                             "objective")
        p["objective"] = "hinf"
    if isinstance(p["phases"], bool) or not isinstance(p["phases"], (int, np.integer)) \
            or not 8 <= p["phases"] <= 720:
        raise InputError(f"phases: expected an integer number of phase nodes per orbit in [8, 720], "
                         f"got {p['phases']!r}", "phases")
    phases = int(p["phases"])
    lam = _finite_float(p["dilation"], "dilation", positive=True)
    if p["vertices"] is None:
        p["vertices"] = "nominal" if periodic else "box+nominal"
    q = mission.controller.q if p["q"] is None else check_weights(p["q"], "q")
    if p["gamma_bar"] not in GAMMA_BAR_VARIANTS:
        raise InputError(f"gamma_bar: expected one of {GAMMA_BAR_VARIANTS}, got {p['gamma_bar']!r}",
                         "gamma_bar")
    if p["objective"] not in OBJECTIVES:
        raise InputError(f"objective: expected one of {OBJECTIVES}, got {p['objective']!r}", "objective")
    solver = p["solver"]
    if not isinstance(solver, str) or solver.upper() not in SOLVERS:
        raise InputError(f"solver: expected one of {SOLVERS}, got {solver!r}", "solver")
    solver = solver.upper()
    alpha = _finite_float(p["decay_rate_w0"], "decay_rate_w0", lo=0.0)
    disk = _finite_float(p["max_natural_freq_w0"], "max_natural_freq_w0", allow_inf=True, positive=True)
    zeta = _finite_float(p["min_damping"], "min_damping", lo=0.0)
    if zeta >= 1:
        raise InputError(f"min_damping: expected a damping ratio in [0, 1), got {zeta}", "min_damping")
    if disk <= alpha:
        raise InputError(f"max_natural_freq_w0 ({disk}) must exceed decay_rate_w0 ({alpha}): the "
                         "pole region would be empty", "max_natural_freq_w0")
    margin = _finite_float(p["margin"], "margin", positive=True)
    if margin > 1e-2:
        raise InputError(f"margin: expected a small strictness margin (<= 1e-2, scaled units), got "
                         f"{margin}", "margin")
    m_lim = (float(np.min(mission.magnetorquers.m_max_Am2)) if p["dipole_limit_Am2"] is None
             else _finite_float(p["dipole_limit_Am2"], "dipole_limit_Am2", allow_inf=True, positive=True))
    aw = _vector(p["angle_weights"], 3, "angle_weights", nonnegative=True)
    if not np.any(aw > 0):
        raise InputError("angle_weights: at least one weight must be positive", "angle_weights")
    cw = _finite_float(p["control_weight"], "control_weight", lo=0.0)
    fw = _finite_float(p["fluctuation_weight"], "fluctuation_weight", lo=0.0)
    W = _weight(mission.controller.lqr_W if p["lq_W"] is None else p["lq_W"], 6, "lq_W", False)
    R = _weight(mission.controller.lqr_R if p["lq_R"] is None else p["lq_R"], 3, "lq_R", True)
    x0 = mission.x0 if p["x0"] is None else _vector(p["x0"], 6, "x0")
    if p["objective"] == "lq" and not np.any(x0 != 0):
        raise InputError("x0: the guaranteed LQ cost needs a non-zero initial state", "x0")
    if p["excursion"] is None:
        exc = np.abs(mission.x0).astype(float)
        w0 = mission.orbit.rate_rad_s
        fallback = np.array([A_REF_RAD] * 3 + [A_REF_RAD * w0] * 3)
        exc = np.where(exc > 0, exc, fallback)
    else:
        exc = _vector(p["excursion"], 6, "excursion", positive=True)
    inertias, labels = _design_vertices(mission, p["vertices"])
    if p["performance_at"] not in PERFORMANCE_AT:
        raise InputError(f"performance_at: expected one of {PERFORMANCE_AT}, got {p['performance_at']!r}",
                         "performance_at")
    nominal = mission.spacecraft.inertia_kgm2
    is_nom = np.array([np.allclose(J, nominal, rtol=0, atol=1e-9) for J in inertias])
    if p["performance_at"] == "nominal" and not is_nom.any():
        inertias = np.concatenate([inertias, nominal[None]])
        labels = labels + ["nominal"]
        is_nom = np.append(is_nom, True)
    perf_mask = is_nom if p["performance_at"] == "nominal" else np.ones(len(inertias), dtype=bool)

    w0 = mission.orbit.rate_rad_s
    J_ref = float(np.trace(mission.spacecraft.inertia_kgm2) / 3)
    T_unit = J_ref * w0 ** 2 * A_REF_RAD
    S = np.array([1 / A_REF_RAD] * 3 + [1 / (A_REF_RAD * w0)] * 3)   # x_hat = S x
    E = np.zeros((len(inertias), 6, 6))
    At = np.zeros_like(E)
    for k, J in enumerate(inertias):
        lm = linearize(J, w0)
        E[k, :3, :3] = np.eye(3)
        E[k, 3:, 3:] = J / J_ref
        At[k, :3, 3:] = np.eye(3)
        At[k, 3:, :3] = lm.A_tilde[3:, :3] / (J_ref * w0 ** 2)
        At[k, 3:, 3:] = lm.A_tilde[3:, 3:] / (J_ref * w0)
    Bt = np.vstack([np.zeros((3, 3)), np.eye(3)])
    Gb = _gamma_bar(q, mission.orbit.xi_deg, variant=p["gamma_bar"])
    bmin, gmax = field_bounds(mission, q)
    T_lim = m_lim * bmin / gmax
    # disturbance normalisation: residual-dipole torque scale |m0| max|b|
    m0 = np.linalg.norm(mission.spacecraft.residual_dipole_Am2)
    t = np.linspace(0, mission.orbit.period_s, 361)
    bmax = float(np.linalg.norm(mission_field(mission, t), axis=1).max())
    T_dist = m0 * bmax if m0 > 0 else T_unit
    Bw = Bt * (T_dist / T_unit)
    # performance output: weighted angles [deg] and control_weight * u / T_lim
    rows = [np.diag(aw) @ np.hstack([np.eye(3), np.zeros((3, 3))])]
    drows = [np.zeros((3, 3))]
    if cw > 0:
        rows.append(np.zeros((3, 6)))
        ref = T_lim if math.isfinite(T_lim) else T_dist
        drows.append(cw * (T_unit / ref) * np.eye(3))
    M_fluct = fluctuation_matrix(mission, q, Gb, J_ref)
    if fw > 0:
        rows.append(np.zeros((3, 6)))
        drows.append(fw * _sqrtm_psd(M_fluct))
    keep = np.concatenate([aw > 0, np.ones(sum(r.shape[0] for r in rows[1:]), dtype=bool)])
    Cz = np.vstack(rows)[keep]
    Dz = np.vstack(drows)[keep]
    # LQ weights in scaled units: cost = int x^T W x + u^T R u dt = int x_h^T W_h x_h + u_h^T R_h u_h dtau
    Sinv = np.diag(1 / S)
    Wh = Sinv @ W @ Sinv / w0
    Rh = R * T_unit ** 2 / w0 + fw ** 2 * M_fluct
    lq_scale = 1.0
    if p["objective"] == "lq":
        lq_scale = _lq_scale(At, E, Bt, Gb, inertias, mission, Wh, Rh)
    gain_vertices = None
    if math.isfinite(T_lim):
        corners = np.array(list(itertools.product((-1.0, 1.0), repeat=6)))
        gain_vertices = corners * (exc * S)[None, :]
    Gt = Bwt = None
    if periodic:
        tk = np.arange(phases) * mission.orbit.period_s / phases
        bk = mission_field(mission, tk)
        Gt = weighted_projection(q, bk)
        m0n = float(np.linalg.norm(mission.spacecraft.residual_dipole_Am2)) or 1.0
        skew = np.zeros((phases, 3, 3))
        skew[:, 0, 1], skew[:, 0, 2] = -bk[:, 2], bk[:, 1]
        skew[:, 1, 0], skew[:, 1, 2] = bk[:, 2], -bk[:, 0]
        skew[:, 2, 0], skew[:, 2, 1] = -bk[:, 1], bk[:, 0]
        # torque m0 x b = -[b]x m0 for the unit dipole direction w = m0 / |m0|
        Bwt = -np.einsum("ij,kjl->kil", Bt, skew) * m0n / T_unit
        T_dist = m0n
    sector = None
    if zeta > 0:
        th = math.acos(zeta)          # sector |arg(-lambda)| <= theta
        sector = (math.sin(th), math.cos(th))
    resolved = {"loop": loop, "q": q.tolist(), "gamma_bar": p["gamma_bar"], "objective": p["objective"],
                "decay_rate_w0": alpha, "angle_weights": aw.tolist(), "control_weight": cw,
                "vertices": p["vertices"] if isinstance(p["vertices"], str) else inertias.tolist(),
                "performance_at": p["performance_at"], "solver": solver, "margin": margin,
                "phases": phases, "dilation": lam,
                "max_natural_freq_w0": disk, "min_damping": zeta, "dipole_limit_Am2": m_lim,
                "excursion": None if periodic else exc.tolist(), "fluctuation_weight": fw,
                "lq_W": None if periodic else W.tolist(), "lq_R": None if periodic else R.tolist(),
                "x0": None if periodic else np.asarray(x0).tolist()}
    return LMIProblem(mission=mission, params=resolved, q=q, inertias=inertias, vertex_labels=labels,
                      E=E, At=At, Bt=Bt, Gb=Gb, w0=w0, J_ref=J_ref, T_unit=T_unit, state_scale=S,
                      alpha=alpha, disk=disk, sector=sector, objective=p["objective"], Bw=Bw, Cz=Cz,
                      Dz=Dz, disturbance_scale_Nm=T_dist, lq_Wh=_sqrtm_psd(Wh * lq_scale),
                      lq_Rh=_sqrtm_psd(Rh * lq_scale), lq_scale=lq_scale,
                      x0_hat=S * np.asarray(x0, dtype=float), gain_vertices=gain_vertices,
                      torque_limit_hat=T_lim / T_unit, torque_limit_Nm=T_lim, field_min_T=bmin,
                      gamma_norm_max=gmax, margin=margin, solver=solver, loop=loop, phases=phases,
                      dilation=lam, Gt=Gt, Bwt=Bwt, perf_mask=perf_mask)


# --------------------------------------------------------------------------- public API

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
               solver=None, margin=None, gain_factors=None, diagnose: bool = True) -> Design:
    """Robust state feedback from LMIs over the inertia polytope (SPEC section 5).

    Every keyword left as None takes its value from ``mission.controller.lmi`` (the mission's
    recorded default LMI parameters) when present, else from :data:`DEFAULTS`; so
    ``design_lmi(mission)`` reproduces the recorded design and
    ``design_lmi(mission, **design.parameters)`` reproduces any design.

    Parameters
    ----------
    mission : Mission or str
        Mission (or shipped name / TOML path).
    q : array_like (3,), optional
        Projection weights (only ratios matter); default the mission's ``controller.q``.
    gamma_bar : {"corrected", "quadrature", "seed"}
        Orbit average of the projection the design uses (SPEC section 4).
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
        designs fail on the true loop (SPEC section 5). For ``"lq"`` it adds ``fw^2 M`` to the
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
        averaged-only options (:data:`AVERAGED_ONLY`) do not apply (an error if given in the call;
        recorded ones are not used). Default vertices: ``"nominal"``. If ``loop`` is not given,
        a call that sets an averaged-only option (or ``objective="h2"``/``"lq"``) uses
        ``"averaged"``; otherwise the recorded value, else :data:`DEFAULTS` (``"periodic"``).
    phases : int
        Phase nodes per orbit of the periodic LMI (8..720).
    dilation : float
        Fixed scalar lambda > 0 of the dilated periodic LMI (a line-search parameter).
    gain_factors : array_like (3, 6) or "none", optional
        Elementwise positive factors applied to the verified LMI gain, ``K = K_lmi * gain_factors``:
        the result of a certified tuning on the true loop (:func:`robustmag.design.tuning.tune_gain`,
        run by :func:`search_design`). The LMI guarantees then hold for ``K_lmi`` only; the
        tuned gain's guarantee is its Floquet certificate. The mission's recorded
        ``controller.lmi.gain_factors`` are applied only when every other parameter of the call
        equals its recorded value (they were tuned for that LMI gain); ``"none"`` disables them.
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
    Descriptor form at each vertex (scaled units, SPEC section 2):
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
    mission = load_mission(mission)
    call = {"q": q, "gamma_bar": gamma_bar, "objective": objective, "decay_rate_w0": decay_rate_w0,
            "max_natural_freq_w0": max_natural_freq_w0, "min_damping": min_damping,
            "dipole_limit_Am2": dipole_limit_Am2, "excursion": excursion, "angle_weights": angle_weights,
            "control_weight": control_weight, "fluctuation_weight": fluctuation_weight, "lq_W": lq_W,
            "lq_R": lq_R, "x0": x0, "vertices": vertices, "performance_at": performance_at,
            "loop": loop, "phases": phases, "dilation": dilation, "solver": solver, "margin": margin}
    factors, factors_source = _gain_factors(mission, call, gain_factors)
    prob = lmi_problem(mission, q=q, gamma_bar=gamma_bar, objective=objective,
                       decay_rate_w0=decay_rate_w0, max_natural_freq_w0=max_natural_freq_w0,
                       min_damping=min_damping, dipole_limit_Am2=dipole_limit_Am2, excursion=excursion,
                       angle_weights=angle_weights, control_weight=control_weight,
                       fluctuation_weight=fluctuation_weight, lq_W=lq_W, lq_R=lq_R, x0=x0,
                       vertices=vertices, performance_at=performance_at, loop=loop, phases=phases,
                       dilation=dilation, solver=solver,
                       margin=margin)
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
    params = dict(prob.params)
    if factors is not None:
        from .tuning import apply_factors
        info["lmi_gain"] = K.tolist()
        info["gain_factors_source"] = factors_source
        info["proven"] = "for the LMI gain info['lmi_gain'] only: " + info["proven"]
        info["not_proven"] = ("anything for the tuned gain K = lmi_gain * gain_factors except what its "
                              "Floquet certificate shows (run robustmag.certify); " + info["not_proven"])
        K = apply_factors(K, factors)
        params["gain_factors"] = factors.tolist()
    return Design(K=K, q=prob.q, kind="lmi", gamma_bar=prob.Gb, gamma_bar_variant=prob.params["gamma_bar"],
                  inertia_kgm2=prob.mission.spacecraft.inertia_kgm2, parameters=params, info=info,
                  mission=prob.mission.name)


def _same_value(a, b) -> bool:
    if isinstance(a, str) or isinstance(b, str):
        return a == b
    try:
        return np.array_equal(np.asarray(a, dtype=float), np.asarray(b, dtype=float))
    except (TypeError, ValueError):
        return a == b


def _gain_factors(mission, call, given):
    """Factors to apply to the LMI gain and where they come from (see :func:`design_lmi`)."""
    from .tuning import apply_factors
    if isinstance(given, str):
        if given != "none":
            raise InputError(f"gain_factors: expected a (3, 6) array of positive factors or 'none', "
                             f"got {given!r}", "gain_factors")
        return None, None
    if given is not None:
        return apply_factors(np.ones((3, 6)), given), "call"
    rec = mission.controller.lmi
    if "gain_factors" not in rec:
        return None, None
    resolved = _resolve_params(mission, {})
    if all(_same_value(v, resolved.get(k)) for k, v in call.items() if v is not None):
        try:
            return apply_factors(np.ones((3, 6)), rec["gain_factors"]), "mission controller.lmi"
        except InputError as exc:
            raise InputError(f"controller.lmi.{exc}", "controller.lmi.gain_factors") from None
    return None, None


# --------------------------------------------------------------------------- search

DEFAULT_SEARCH_BASE = {"loop": "periodic", "angle_weights": (1.0, 0.2, 2.0), "decay_rate_w0": 0.02,
                       "phases": 24}
"""Fixed parameters of the default :func:`search_design` grid."""

DEFAULT_SEARCH_GRID = {"q": [(1.0, 1.0, 1.0), (4.0, 1.0, 1.0), (13.0, 1.0, 1.0)],
                       "dilation": [3.0, 10.0], "control_weight": [0.0, 3.0]}
"""Default free parameters of :func:`search_design` (12 periodic LMI designs at the nominal
inertia, about 5 s each)."""



def _grid_points(grid):
    if isinstance(grid, dict):
        keys = list(grid)
        for k in keys:
            if not isinstance(grid[k], (list, tuple)) or len(grid[k]) == 0:
                raise InputError(f"grid[{k!r}]: expected a non-empty list of values", "grid")
        return [dict(zip(keys, vals)) for vals in itertools.product(*(grid[k] for k in keys))]
    if isinstance(grid, (list, tuple)) and grid and all(isinstance(g, dict) for g in grid):
        return [dict(g) for g in grid]
    raise InputError("grid: expected a dict of parameter -> list of values, or a list of parameter "
                     "dicts", "grid")


def search_design(mission, *, margin_rho: float = 0.9, grid=None, base=None, samples: int = 100,
                  seed: int = 0, orbits: float = 10.0, residual_dipole_Am2=None, goal_deg=GOAL_DEG,
                  refine_top: int = 2, certify_top: int = 3, tune_top: int = 1,
                  tune_evaluations: int = 4000, tune_target_rho=None, sampled_check: bool = True,
                  require_margin: bool = True, progress: bool = False) -> Design:
    """Search the free LMI parameters and keep the designs whose TRUE periodic loop is certified.

    For every grid point an LMI design is made (:func:`design_lmi` with ``base`` and the point),
    then screened on the true loop, cheapest first:

    1. Floquet spectral radius at the nominal inertia (``<= margin_rho``);
    2. at all vertices of the inertia box (batched), and a linear simulation of the nominal
       satellite under the residual dipole (steady roll / yaw amplitude, peak dipole, which must
       stay within the magnetorquer limit);
    3. the best ``refine_top`` designs that fail at a vertex are re-designed with that vertex
       added to their design inertias (one round);
    4. **certified tuning**: the best ``tune_top`` nominal-stable designs (by score) are tuned on
       the true loop (:func:`robustmag.design.tuning.tune_gain`: factors on the non-zero gain
       entries, Floquet radius at the nominal inertia and the vertices <= ``tune_target_rho``,
       peak dipole and bandwidth bounds) and the tuned designs, reproduced through
       ``design_lmi(mission, **parameters)`` (``gain_factors``), are screened like the others;
    5. the ``certify_top`` best survivors get the full robust certificate
       (:func:`robustmag.certify.robust.certify`: nominal, centre, vertices, ``samples`` random
       inertias, worst-case search) and, with ``sampled_check``, the certificate of the
       **sampled-data** loop at the mission's sample time at the nominal inertia and the vertices;
       a design is kept if every certificate ``meets(margin_rho)``.

    The score is ``roll / goal_roll + yaw / goal_yaw`` (nominal steady amplitudes [deg]).

    Parameters
    ----------
    mission : Mission or str
    margin_rho : float
        Largest accepted worst-case spectral radius of the monodromy (in (0, 1)).
    grid : dict or list of dict, optional
        Free parameters: ``{name: [values]}`` (cartesian product) or a list of parameter dicts;
        default :data:`DEFAULT_SEARCH_GRID`.
    base : dict, optional
        Fixed parameters for every point; default :data:`DEFAULT_SEARCH_BASE` (only when ``grid``
        is also the default, else empty).
    samples, seed : int
        Random inertias of the robust certificate.
    orbits : float
        Simulated orbits of the performance run.
    residual_dipole_Am2 : array_like (3,), optional
        Disturbance of the performance run; default the mission's.
    goal_deg : (float, float)
        Roll and yaw amplitudes [deg] that normalise the score.
    refine_top, certify_top : int
        Numbers of designs refined with their worst vertex / fully certified.
    tune_top : int
        Number of designs tuned on the true loop (0 = no tuning: LMI gains only).
    tune_evaluations : int
        Evaluation budget of each tuning (about 0.1 s each for GOCE).
    tune_target_rho : float, optional
        Radius bound at the nominal inertia and the vertices during the tuning; default
        ``margin_rho - 0.02`` (the worst case over the box can lie between the vertices).
    sampled_check : bool
        Also certify the sampled-data loop (zero-order hold at ``mission.controller.sample_time_s``).
    require_margin : bool
        If True (default) and no design meets ``margin_rho``, raise :class:`InfeasibleDesign`
        (its ``table`` attribute holds the search table). If False, return the best-scoring
        design that is at least stable at every vertex, else the best nominal-stable one, with
        ``info["certified"] = False``.

    Returns
    -------
    Design
        The best certified design; ``parameters`` reproduce it through
        ``design_lmi(mission, **design.parameters)``; ``info["search"]`` is the table (one row per
        candidate), ``info["certificate"]`` the summary of its certificate.
    """
    from ..certify.robust import certify          # lazy: certify sits beside design
    from ..certify.satellite import continuous_multipliers
    from ..simulation.linear import simulate_linear

    mission = load_mission(mission)
    margin_rho = _finite_float(margin_rho, "margin_rho", positive=True)
    if margin_rho >= 1:
        raise InputError(f"margin_rho: expected a spectral radius bound in (0, 1), got {margin_rho}",
                         "margin_rho")
    for name, val in (("refine_top", refine_top), ("certify_top", certify_top), ("samples", samples),
                      ("tune_top", tune_top), ("tune_evaluations", tune_evaluations)):
        if isinstance(val, bool) or not isinstance(val, (int, np.integer)) or val < 0:
            raise InputError(f"{name}: expected a non-negative integer, got {val!r}", name)
    goal = _vector(goal_deg, 2, "goal_deg", positive=True)
    tune_rho = margin_rho - 0.02 if tune_target_rho is None else \
        _finite_float(tune_target_rho, "tune_target_rho", positive=True)
    if tune_top and not 0 < tune_rho < 1:
        raise InputError(f"tune_target_rho: expected a bound in (0, 1), got {tune_rho}", "tune_target_rho")
    default_grid = grid is None
    points = _grid_points(DEFAULT_SEARCH_GRID if default_grid else grid)
    base = dict(DEFAULT_SEARCH_BASE if default_grid and base is None else (base or {}))
    rd = mission.spacecraft.residual_dipole_Am2 if residual_dipole_Am2 is None else \
        _vector(residual_dipole_Am2, 3, "residual_dipole_Am2")
    V = mission.spacecraft.inertia_box.vertices()
    m_max = mission.magnetorquers.m_max_Am2
    t_start = time.perf_counter()
    table, designs = [], []

    def log(msg):
        if progress:
            print(msg, flush=True)

    def evaluate(params, origin):
        row = {"origin": origin, "params": _jsonable_params(params)}
        t0 = time.perf_counter()
        try:
            # grid points are plain LMI designs: never the mission's recorded tuning factors
            d = design_lmi(mission, **{"gain_factors": "none", **params}, diagnose=False)
        except (SolverFailure, VerificationError, InputError) as exc:
            row.update(status=f"{type(exc).__name__}: {str(exc)[:160]}",
                       design_time_s=time.perf_counter() - t0)
            table.append(row)
            log(f"{origin}: {row['status']}")
            return None
        row["design_time_s"] = time.perf_counter() - t0
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            try:
                rn = float(np.atleast_1d(continuous_multipliers(mission, d).spectral_radius)[0])
            except (np.linalg.LinAlgError, FloatingPointError, ValueError):
                rn = math.inf
        row["nominal_rho"] = rn
        if not rn <= margin_rho:
            row["status"] = "rejected: nominal rho"
            table.append(row)
            log(f"{origin}: nominal rho {rn:.3f}")
            return None
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            try:
                rv = np.atleast_1d(continuous_multipliers(mission, d, V).spectral_radius)
            except (np.linalg.LinAlgError, FloatingPointError, ValueError):
                rv = np.full(len(V), math.inf)
        sim = simulate_linear(mission, d, orbits=orbits, residual_dipole_Am2=rd)
        amp = sim.steady_amplitude_deg
        peak = np.asarray(sim.peak_dipole_Am2, dtype=float)
        row.update(vertex_rho_max=float(rv.max()), worst_vertex=int(np.argmax(rv)),
                   roll_deg=float(amp[0]), pitch_deg=float(amp[1]), yaw_deg=float(amp[2]),
                   peak_dipole_Am2=peak.tolist(), diverged=bool(sim.diverged),
                   score=float(amp[0] / goal[0] + amp[2] / goal[1]))
        ok_dipole = bool(np.all(peak <= m_max)) and not sim.diverged
        row["status"] = ("screened" if rv.max() <= margin_rho and ok_dipole else
                         "rejected: dipole limit" if not ok_dipole else "rejected: vertex rho")
        table.append(row)
        designs.append((row, d))
        log(f"{origin}: nominal {rn:.3f} vertices {rv.max():.3f} roll {amp[0]:.3f} yaw {amp[2]:.3f} "
            f"peak {peak.max():.0f} -> {row['status']}")
        return d

    for k, pt in enumerate(points):
        evaluate({**base, **pt}, f"grid[{k}]")
    # refinement: add the worst vertex to the design inertias of the best vertex failures
    failed = sorted((r for r, _ in designs if r["status"] == "rejected: vertex rho"),
                    key=lambda r: r["score"])[:refine_top]
    for r in failed:
        d = next(dd for rr, dd in designs if rr is r)
        p = dict(d.parameters)
        cur = p.get("vertices", "nominal")
        cur_arr = _design_vertices(mission, cur)[0]
        p["vertices"] = np.concatenate([cur_arr, V[r["worst_vertex"]][None]]).tolist()
        evaluate(p, f"{r['origin']}+vertex{r['worst_vertex']}")
    # certified tuning of the best nominal-stable designs on the true loop
    if tune_top:
        from .tuning import tune_gain
        pool = sorted((x for x in designs if math.isfinite(x[0].get("score", math.inf))
                       and "gain_factors" not in x[1].parameters), key=lambda x: x[0]["score"])
        for r, d in pool[:tune_top]:
            log(f"{r['origin']}: tuning on the true loop ({tune_evaluations} evaluations)")
            tuned = tune_gain(mission, d, target_rho=tune_rho, goal_deg=goal,
                              max_evaluations=tune_evaluations, residual_dipole_Am2=rd,
                              progress=progress)
            evaluate(tuned.parameters, f"{r['origin']}+tuned")
            table[-1]["tuning"] = tuned.info["tuning"]
    # full certificates of the best survivors
    survivors = sorted((x for x in designs if x[0]["status"] == "screened"), key=lambda x: x[0]["score"])
    best = None
    for row, d in survivors[:certify_top]:
        cert = certify(mission, d, samples=samples, seed=seed)
        row["certificate"] = {"verdict": cert.verdict, "nominal_rho": cert.nominal_rho,
                              "worst_rho": cert.worst_rho, "worst_error": cert.worst_error,
                              "worst_source": cert.worst_source,
                              "worst_inertia_kgm2": np.asarray(cert.worst_inertia).tolist()}
        row["status"] = "certified" if cert.meets(margin_rho) else "rejected: certificate"
        log(f"{row['origin']}: certificate {cert.verdict} worst {cert.worst_rho:.4f} -> {row['status']}")
        if row["status"] == "certified" and sampled_check:
            ts = mission.controller.sample_time_s
            cs = certify(mission, d, samples=0, search=False, sample_time_s=ts)
            row["sampled_certificate"] = {"sample_time_s": ts, "verdict": cs.verdict,
                                          "nominal_rho": cs.nominal_rho, "worst_rho": cs.worst_rho,
                                          "worst_error": cs.worst_error, "worst_source": cs.worst_source}
            if not cs.meets(margin_rho):
                row["status"] = "rejected: sampled-data certificate"
            log(f"{row['origin']}: sampled-data (Ts = {ts:g} s) {cs.verdict} worst {cs.worst_rho:.4f} "
                f"-> {row['status']}")
        if row["status"] == "certified" and best is None:
            best = (row, d)
    elapsed = time.perf_counter() - t_start
    summary = {"margin_rho": margin_rho, "goal_deg": goal.tolist(), "samples": samples, "seed": seed,
               "elapsed_s": elapsed, "n_candidates": len(table)}
    if best is None:
        stable = [x for x in designs if x[0].get("vertex_rho_max", math.inf) < 1]
        pool = stable or designs
        msg = (f"no LMI design meets worst-case rho <= {margin_rho} over the inertia box "
               f"({len(table)} candidates, {elapsed:.0f} s)")
        if designs:
            rmin = min(designs, key=lambda x: x[0]["vertex_rho_max"])[0]
            sbest = min(designs, key=lambda x: x[0]["score"])[0]
            msg += (f"; smallest vertex rho {rmin['vertex_rho_max']:.3f} ({rmin['origin']}); best nominal "
                    f"score {sbest['score']:.2f} (roll {sbest['roll_deg']:.3f} deg, yaw "
                    f"{sbest['yaw_deg']:.3f} deg) with vertex rho {sbest['vertex_rho_max']:.3f} at "
                    f"vertex {sbest['worst_vertex']}")
        if require_margin or not pool:
            exc = InfeasibleDesign(msg + "; widen the grid or relax margin_rho", "no certified design",
                                   "search")
            exc.table = table
            raise exc
        best = min(pool, key=lambda x: x[0]["score"])
        certified = False
    else:
        certified = True
        msg = "certified"
    row, d = best
    info = {**d.info, "search": table, "search_summary": {**summary, "result": msg},
            "certified": certified, "certificate": row.get("certificate"),
            "sampled_certificate": row.get("sampled_certificate")}
    return dataclasses.replace(d, info=info)


def _jsonable_params(p):
    out = {}
    for k, v in p.items():
        if isinstance(v, np.ndarray):
            v = v.tolist()
        elif isinstance(v, tuple):
            v = list(v)
        out[k] = v
    return out
