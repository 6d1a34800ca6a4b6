"""The conic solve of the LMI synthesis: the only module of robustmag that imports cvxpy.

:func:`solve` builds the cvxpy problem from :meth:`LMIProblem.constraint_matrices
<robustmag.design.lmi_formulations.LMIProblem.constraint_matrices>`, solves it and maps the
solver's status: only ``"optimal"`` with a solution gives an
:class:`~robustmag.design.lmi_formulations.LMISolution`; an infeasible status raises
:class:`~robustmag.errors.InfeasibleDesign`, anything else :class:`~robustmag.errors.SolverFailure`
(both with ``.status`` and ``.solver``). A returned solution is still only trusted after the
numpy re-verification (:mod:`robustmag.design.lmi_verify`). :func:`cqlf_problem` and
:func:`solve_conic` do the same for the common quadratic Lyapunov function of
:mod:`robustmag.design.jsr` (same tolerances, same status mapping).
"""

from __future__ import annotations

import math
import time
import warnings

import numpy as np

from ..errors import InfeasibleDesign, SolverFailure
from .lmi_formulations import LMISolution

SOLVER_OPTIONS = {
    "CLARABEL": {"tol_gap_abs": 1e-7, "tol_gap_rel": 1e-7, "tol_feas": 1e-8, "max_iter": 500},
    "SCS": {"eps_abs": 1e-7, "eps_rel": 1e-7, "max_iters": 50000},
}
"""Solver tolerances. A status of "optimal" under these is still only accepted after the
independent numpy re-verification (:func:`robustmag.design.lmi_verify.verify`)."""

INFEASIBLE_STATUSES = ("infeasible", "infeasible_inaccurate")


def bmat(rows):
    """``cvxpy.bmat`` if any block is a cvxpy expression, else ``numpy.block``."""
    import cvxpy as cp
    if any(isinstance(b, cp.Expression) for r in rows for b in r):
        return cp.bmat(rows)
    return np.block([[np.asarray(b, dtype=float) for b in r] for r in rows])


def build(prob, groups=None, objective: bool = True):
    """The cvxpy problem of ``prob`` and its variables: ``(cvxpy.Problem, dict of variables)``.

    Parameters
    ----------
    groups : tuple of str, optional
        Constraint groups to include (default all active ones); used by the infeasibility
        diagnosis.
    objective : bool
        Minimise the performance bound (else a pure feasibility problem).
    """
    import cvxpy as cp
    groups = prob.active_groups() if groups is None else tuple(groups)
    periodic = prob.loop == "periodic"
    v = {"X": cp.Variable((6, 6), symmetric=not periodic), "Y": cp.Variable((3, 6))}
    obj = 0
    if periodic:
        v["P"] = [[cp.Variable((6, 6), symmetric=True) for _ in range(prob.phases)]
                  for _ in range(len(prob.inertias))]
        v["gamma"] = cp.Variable(nonneg=True)
        obj = v["gamma"]
    else:
        for g, shape in prob.slack_shapes().items():
            if g in groups:
                v[f"U_{g}"] = cp.Variable(shape)
    if "performance" in groups:
        if prob.objective == "hinf":
            v["gamma"] = cp.Variable(nonneg=True)
            obj = v["gamma"]
        else:
            nx = prob.Cz.shape[0] if prob.objective == "h2" else 6
            v["Xi"] = cp.Variable((nx, nx), symmetric=True)
            obj = cp.trace(v["Xi"])
    cons = []
    for _name, _k, sense, M in prob.constraint_matrices(v, groups, bmat=bmat):
        eye = np.eye(M.shape[0])
        cons.append(M << -prob.margin * eye if sense == "neg" else M >> prob.margin * eye)
    return cp.Problem(cp.Minimize(obj if objective else 0), cons), v


def solve(prob, groups=None, objective: bool = True) -> LMISolution:
    """Solve the LMIs of ``prob`` with cvxpy; raise on anything but status ``"optimal"``.

    See :func:`build` for the parameters.

    Raises
    ------
    InfeasibleDesign
        Status ``"infeasible"`` or ``"infeasible_inaccurate"``.
    SolverFailure
        A solver error, any other status, or ``"optimal"`` without finite values.
    """
    import cvxpy as cp
    problem, v = build(prob, groups, objective)
    other = "SCS" if prob.solver == "CLARABEL" else "CLARABEL"
    t0 = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            problem.solve(solver=prob.solver, **SOLVER_OPTIONS[prob.solver])
        except cp.error.SolverError as exc:
            raise SolverFailure(f"{prob.solver} failed on the LMI problem ({exc}); try "
                                f"solver='{other}'", "error", prob.solver) from None
    dt = time.perf_counter() - t0
    status = str(problem.status)
    if status in INFEASIBLE_STATUSES:
        raise InfeasibleDesign(f"LMI problem reported {status} by {prob.solver}", status,
                               prob.solver)
    if status != "optimal":
        note = "; ".join(str(w.message) for w in caught)
        raise SolverFailure(f"{prob.solver} returned status {status!r} (only 'optimal' is "
                            f"accepted){'; ' + note if note else ''}; try solver='{other}' or a "
                            "larger margin", status, prob.solver)
    if any(x.value is None for x in _variables(v)):
        raise SolverFailure(f"{prob.solver} reported 'optimal' without a solution; try "
                            f"solver='{other}'", "no solution", prob.solver)
    val = lambda x: np.array(x.value, dtype=float)  # noqa: E731
    slacks = {k[2:]: val(x) for k, x in v.items() if k.startswith("U_")}
    if "P" in v:
        slacks["P"] = np.array([[val(x) for x in row] for row in v["P"]])
    scalars = {k: float(v[k].value) for k in ("gamma",) if k in v}
    Xi = val(v["Xi"]) if "Xi" in v else None
    if Xi is not None:
        scalars["nu" if prob.objective == "h2" else "cost"] = float(np.trace(Xi))
    return LMISolution(X=val(v["X"]), Y=val(v["Y"]), slacks=slacks, scalars=scalars, Xi=Xi,
                       status=status, solver=prob.solver, solve_time_s=dt)


def cqlf_problem(matrices, cond_max: float):
    """``max t`` s.t. ``g2 P - M_iᵀ P M_i ⪰ t I`` (every i), ``trace P = 1``,
    ``P ⪰ I / cond_max`` (so ``cond P <= cond_max``; the trace keeps every number O(1)).

    Returns ``(problem, P, t, g2)``: the cvxpy problem, its variables and the parameter ``g2``
    (the trial ``γ²``, set before each solve; the problem is compiled once).
    """
    import cvxpy as cp
    n = matrices.shape[-1]
    eye = np.eye(n)
    P = cp.Variable((n, n), symmetric=True)
    t = cp.Variable()
    g2 = cp.Parameter(nonneg=True)
    cons = [P >> eye / float(cond_max), cp.trace(P) == 1]
    for M in matrices:
        S = g2 * P - cp.Constant(M.T) @ P @ cp.Constant(M)
        cons.append(0.5 * (S + S.T) - t * eye >> 0)
    return cp.Problem(cp.Maximize(t), cons), P, t, g2


def solve_conic(problem, solver: str) -> tuple[str, float, str]:
    """Solve a cvxpy ``problem`` with ``solver`` at :data:`SOLVER_OPTIONS`; never raises.

    Returns
    -------
    status : str
        ``"optimal"``, ``"infeasible"`` (either infeasible status), ``"error"`` (the solver
        raised) or the solver's other status. Only ``"optimal"`` may be used, and then only
        after a numpy re-check of the values.
    solve_time_s : float
        Wall time of the solve [s].
    note : str
        The solver's error or warnings ("" if none).
    """
    import cvxpy as cp
    t0 = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            problem.solve(solver=solver, **SOLVER_OPTIONS[solver])
        except cp.error.SolverError as exc:
            return "error", time.perf_counter() - t0, str(exc)
    status = str(problem.status)
    note = "; ".join(str(w.message) for w in caught)
    return ("infeasible" if status in INFEASIBLE_STATUSES else status,
            time.perf_counter() - t0, note)


def _variables(v):
    for k, x in v.items():
        if k == "P":
            yield from (y for row in x for y in row)
        else:
            yield x


def _periodic_result(prob, H, Y, P, g, status, **timing) -> dict:
    K_hat = np.linalg.solve(np.swapaxes(H, 1, 2), np.swapaxes(Y, 1, 2)).swapaxes(1, 2)
    return {"H": H, "Y": Y, "P": P, "g": float(g), "K_hat": K_hat, "status": status, **timing}


def build_periodic_gains_cvxpy(prob):
    """The cvxpy problem of the robust periodic LMI and its variables ``(problem, v)``."""
    import cvxpy as cp
    N, npts = prob.phases, len(prob.points)
    v = {"g": cp.Variable(nonneg=True), "H": [cp.Variable((6, 6)) for _ in range(N)],
         "Y": [cp.Variable((3, 6)) for _ in range(N)],
         "P": [[cp.Variable((6, 6), symmetric=True) for _ in range(N)] for _ in range(npts)]}

    def var(kind, idx):
        if kind == "g":
            return v["g"]
        if kind == "P":
            return v["P"][idx[0]][idx[1]]
        return v[kind][idx]
    cons = []
    for name, key, blocks in prob.lmis():
        M = prob.evaluate(name, key, [var(*b) for b in blocks], xp=bmat)
        cons.append(M >> prob.margin * np.eye(M.shape[0]))
    return cp.Problem(cp.Minimize(v["g"]), cons), v


def solve_periodic_gains_cvxpy(prob) -> dict:
    """The robust periodic LMI through cvxpy (an independent route for tests; slow to compile).

    Same returns and status rules as :func:`solve_periodic_gains`.
    """
    import cvxpy as cp
    t0 = time.perf_counter()
    problem, v = build_periodic_gains_cvxpy(prob)
    other = "SCS" if prob.solver == "CLARABEL" else "CLARABEL"
    try:
        problem.solve(solver=prob.solver, **SOLVER_OPTIONS[prob.solver])
    except cp.error.SolverError as exc:
        raise SolverFailure(f"{prob.solver} failed on the periodic LMI ({exc}); try "
                            f"solver='{other}'", "error", prob.solver) from None
    status = str(problem.status)
    if status in INFEASIBLE_STATUSES:
        raise InfeasibleDesign(f"periodic LMI infeasible ({status}, {prob.solver})", status,
                               prob.solver)
    if status != "optimal" or v["g"].value is None:
        raise SolverFailure(f"{prob.solver} returned status {status!r} on the periodic LMI (only "
                            "'optimal' is accepted)", status, prob.solver)
    val = lambda x: np.array(x.value, dtype=float)  # noqa: E731
    return _periodic_result(prob, np.array([val(x) for x in v["H"]]),
                            np.array([val(x) for x in v["Y"]]),
                            np.array([[val(x) for x in row] for row in v["P"]]), v["g"].value,
                            "optimal", compile_time_s=math.nan, solve_time_s=math.nan,
                            total_time_s=time.perf_counter() - t0)


def clarabel_settings():
    """Clarabel settings of the directly assembled programs (tolerances of ``SOLVER_OPTIONS``)."""
    import clarabel
    settings = clarabel.DefaultSettings()
    settings.verbose = False
    opts = SOLVER_OPTIONS["CLARABEL"]
    settings.tol_gap_abs, settings.tol_gap_rel = opts["tol_gap_abs"], opts["tol_gap_rel"]
    settings.tol_feas, settings.max_iter = opts["tol_feas"], opts["max_iter"]
    return settings


def _svec_index(n):
    """Row/column indices of Clarabel's PSD-triangle vectorisation (upper triangle, by columns)
    and the sqrt(2) scale of the off-diagonal entries."""
    rows, cols = np.triu_indices(n)
    order = np.lexsort((rows, cols))               # column-major: by column, then row
    rows, cols = rows[order], cols[order]
    return rows, cols, np.where(rows == cols, 1.0, math.sqrt(2.0))


def solve_periodic_gains(prob) -> dict:
    """Solve the robust periodic LMI by assembling Clarabel's conic data directly.

    Each LMI is affine in its local decision variables (``gamma^2``, ``H_k``, ``Y_k``,
    ``P_p,k``, ``P_p,k+1``): its coefficients are the LMI evaluated (by
    :meth:`~robustmag.design.periodic_lmi.PeriodicGainProblem.lmi_numeric`, the code of the numpy
    re-verification) at the zero point and at the unit vectors. cvxpy canonicalises these
    thousands of small blocks at ~0.1 s each; this route builds them in well under a second.
    Same status rules as :func:`solve`.
    """
    import clarabel
    import scipy.sparse as sp
    t0 = time.perf_counter()
    N, npts = prob.phases, len(prob.points)
    iu = np.triu_indices(6)
    nsym = len(iu[0])
    off_H, off_Y = 1, 1 + 36 * N
    off_P = off_Y + 18 * N
    nvar = off_P + nsym * N * npts
    size = {"g": 1, "H": 36, "Y": 18, "P": nsym}

    def global_index(kind, idx):
        if kind == "g":
            return np.array([0])
        if kind == "H":
            return off_H + 36 * idx + np.arange(36)
        if kind == "Y":
            return off_Y + 18 * idx + np.arange(18)
        return off_P + nsym * (idx[0] * N + idx[1]) + np.arange(nsym)

    def unit_values(blocks):
        """Values of the blocks at zero (row 0) and at every local unit vector."""
        L = sum(size[k] for k, _ in blocks)
        vals, r = [], 1
        for kind, _ in blocks:
            if kind == "g":
                a = np.zeros(L + 1)
                a[r] = 1.0
            elif kind == "P":
                a = np.zeros((L + 1, 6, 6))
                for j, (u, w) in enumerate(zip(*iu)):
                    a[r + j, u, w] = a[r + j, w, u] = 1.0
            else:
                shape = (6, 6) if kind == "H" else (3, 6)
                a = np.zeros((L + 1,) + shape)
                for j in range(size[kind]):
                    a[(r + j,) + np.unravel_index(j, shape)] = 1.0
            vals.append(a)
            r += size[kind]
        return vals

    cache = {}
    A_rows, A_cols, A_vals, b_parts, cones = [], [], [], [], []
    row0 = 0
    for name, key, blocks in prob.lmis():
        sig = tuple(k for k, _ in blocks)
        if sig not in cache:
            cache[sig] = unit_values(blocks)
        M = prob.evaluate(name, key, cache[sig])
        n = M.shape[1]
        rows, cols, scale = _svec_index(n)
        sv = M[:, rows, cols] * scale
        const, coef = sv[0], sv[1:] - sv[0]
        gidx = np.concatenate([global_index(*b) for b in blocks])
        li, si = np.nonzero(coef)
        A_rows.append(row0 + si)
        A_cols.append(gidx[li])
        A_vals.append(-coef[li, si])
        b_parts.append(const - prob.margin * (np.eye(n)[rows, cols] * scale))
        cones.append(clarabel.PSDTriangleConeT(n))
        row0 += len(rows)
    # gamma^2 >= 0
    A_rows.append(np.array([row0])); A_cols.append(np.array([0])); A_vals.append(np.array([-1.0]))
    b_parts.append(np.zeros(1)); cones.append(clarabel.NonnegativeConeT(1)); row0 += 1
    A = sp.csc_matrix((np.concatenate(A_vals), (np.concatenate(A_rows), np.concatenate(A_cols))),
                      shape=(row0, nvar))
    b = np.concatenate(b_parts)
    q = np.zeros(nvar); q[0] = 1.0
    settings = clarabel_settings()
    t1 = time.perf_counter()
    solver = clarabel.DefaultSolver(sp.csc_matrix((nvar, nvar)), q, A, b, cones, settings)
    res = solver.solve()
    t2 = time.perf_counter()
    status = str(res.status)
    if "Infeasible" in status:
        raise InfeasibleDesign(
            f"periodic LMI infeasible ({status}, CLARABEL) at {npts} design points with "
            f"decay_rate_w0={prob.params['decay_rate_w0']}, phases={N}"
            + (f", gain_bound={prob.gain_bound}" if prob.gain_bound is not None else "")
            + ": lower decay_rate_w0, raise phases"
            + (" or raise gain_bound" if prob.gain_bound is not None else ""), status, "CLARABEL")
    if status != "Solved":
        raise SolverFailure(f"CLARABEL returned status {status!r} on the periodic LMI (only "
                            "'Solved' is accepted); try solve(route='cvxpy') with solver='SCS'",
                            status, "CLARABEL")
    x = np.asarray(res.x, dtype=float)
    if not np.all(np.isfinite(x)):
        raise SolverFailure("CLARABEL reported 'Solved' without a finite solution", "no solution",
                            "CLARABEL")
    Hs = x[off_H:off_Y].reshape(N, 6, 6)
    Ys = x[off_Y:off_P].reshape(N, 3, 6)
    Pv = x[off_P:].reshape(npts, N, nsym)
    Ps = np.zeros((npts, N, 6, 6))
    Ps[..., iu[0], iu[1]] = Pv
    Ps[..., iu[1], iu[0]] = Pv
    return _periodic_result(prob, Hs, Ys, Ps, x[0], "optimal", solver_status=status,
                            compile_time_s=t1 - t0, solve_time_s=t2 - t1, total_time_s=t2 - t0,
                            iterations=int(res.iterations), rows=int(row0), variables=int(nvar),
                            nonzeros=int(A.nnz))
