"""Active-set (constraint-generation) solve of the robust periodic LMI: exact, not a relaxation.

The robust periodic LMI of :mod:`robustmag.design.periodic_lmi` has decision variables shared by
all design points (the slacks ``H_k``, the ``Y_k = K_k H_k``, ``gamma^2``) and a Lyapunov
sequence ``P_j,.`` of its own per design point j. For fixed ``(H, Y, gamma^2)`` the LMIs of
different design points are therefore decoupled. :func:`solve_active_set`:

1. solves the full program over an active subset S of the design points only (a relaxation:
   its optimum is at most the full optimum);
2. with ``(H, Y)`` (and ``gamma^2``) fixed, checks every other design point j by a small SDP in
   ``P_j,.`` alone (:func:`check_point`: the largest ``t`` with every LMI of j ``>= t I``); the
   point passes if its LMIs, evaluated **in numpy** from the returned ``P_j,.``, clear the
   program's margin;
3. adds the failing points (all of them, or the ``max_add`` worst) to S and repeats; stops
   when every point passes (at the latest when S is every point: the one-shot program).

At the end the returned ``(H, Y, P, gamma^2)`` satisfy every LMI at every design point, with
``P_j,.`` from the last subset solve (j in S) or from j's check (j not in S): a feasible point of
the full program whose objective is the subset's optimum, hence optimal for the full program (to
the solver's tolerance). With ``objective="gain"`` the bound ``kappa^2`` enters only the
``(H, Y)`` gain LMIs (all in the subset solve), so the returned bound is the subset's optimum.
With ``objective="hinf"`` ``gamma^2`` enters every point's LMI: the checks fix it at the subset's
optimum times ``1 + HINF_SLACK`` and that value is the one returned (and re-verified): never a
bound that was not checked at every design point. The caller still re-verifies every LMI at
every design point in numpy (:func:`robustmag.design.periodic_lmi.verify_periodic_gains`).

Cost: it pays off only if few design points bind. On GOCE (defaults) about 18 of the 33 points
bind at the optimum, the nominal-only gain fails at every vertex, and Clarabel's time for a
subset is not proportional to its size (the fill of its factorisation decides), so the one-shot
solve stays the default (measurements: docs/designs.md, "Active-set solve").
"""

from __future__ import annotations

import math
import time

import numpy as np

from .. import validate
from ..errors import InfeasibleDesign, InputError
from .lmi_solver import _periodic_result, _svec_index, clarabel_settings

SOLVE_METHODS = ("active-set", "one-shot")
"""``"active-set"``: constraint generation over the design points (this module);
``"one-shot"``: the whole program in one Clarabel solve."""

HINF_SLACK = 1e-6
"""Relative slack on ``gamma^2`` in the checks of ``objective="hinf"`` (the returned bound is the
subset's optimum times ``1 + HINF_SLACK``)."""

T_CAP = 1.0
"""Upper bound on the check's ``t`` (it keeps the check bounded; any ``t >= margin`` passes)."""


def initial_points(prob) -> list:
    """Start of the active set: the design points of the nominal inertia (else of the design
    inertia nearest the mean), every field."""
    pts = prob.points
    if "nominal" in prob.labels:
        i0 = prob.labels.index("nominal")
    else:
        d = prob.inertias - prob.inertias.mean(axis=0)
        i0 = int(np.argmin(np.linalg.norm(d, axis=(1, 2))))
    return [p for p, (i, _f) in enumerate(pts) if i == i0]


def _point_lmis(prob, p):
    """The LMIs of design point ``p`` (index into the full list): ``(name, key)`` per phase."""
    name = "bounded-real" if prob.objective == "hinf" else "decay"
    return [(name, (p, k)) for k in range(prob.phases)]


def point_min_eigenvalue(prob, p, H, Y, P, g) -> float:
    """Smallest eigenvalue over the LMIs of design point ``p`` at ``(H, Y, P_p,., g)`` (numpy)."""
    N = prob.phases
    worst = math.inf
    for name, (_, k) in _point_lmis(prob, p):
        vals = [H[k][None], Y[k][None], P[k][None], P[(k + 1) % N][None]]
        if name == "bounded-real":
            vals = [np.array([g])] + vals
        M = prob.evaluate(name, (p, k), vals)[0]
        worst = min(worst, float(np.linalg.eigvalsh(M).min()))
    return worst


def check_point(prob, p, H, Y, g) -> dict:
    """The SDP of one design point with ``(H, Y, g)`` fixed: ``max t`` s.t. every LMI of point
    ``p`` is ``>= t I`` (``t <= T_CAP``), variables ``P_p,0..N-1`` only; Clarabel's conic data
    assembled as in :func:`robustmag.design.lmi_solver.solve_periodic_gains`.

    Returns ``{"P": (N, 6, 6), "t", "min_eigenvalue" (numpy, at the returned P), "status",
    "compile_time_s", "solve_time_s"}``; never raises on a solver status (the numpy value
    decides whether the point passes).
    """
    import clarabel
    import scipy.sparse as sp
    t0 = time.perf_counter()
    N = prob.phases
    iu = np.triu_indices(6)
    nsym = len(iu[0])
    nvar = 1 + nsym * N                          # x = [t, svec-free P_0, ..., P_{N-1}]
    L = 2 * nsym                                 # local variables: P_k, P_k+1
    unitP = np.zeros((nsym, 6, 6))
    for j, (u, w) in enumerate(zip(*iu)):
        unitP[j, u, w] = unitP[j, w, u] = 1.0
    Pk = np.zeros((L + 1, 6, 6))
    Pn = np.zeros((L + 1, 6, 6))
    Pk[1:1 + nsym] = unitP
    Pn[1 + nsym:] = unitP
    A_rows, A_cols, A_vals, b_parts, cones = [], [], [], [], []
    row0 = 0
    for name, (_, k) in _point_lmis(prob, p):
        vals = [np.broadcast_to(H[k], (L + 1, 6, 6)), np.broadcast_to(Y[k], (L + 1, 3, 6)), Pk, Pn]
        if name == "bounded-real":
            vals = [np.full(L + 1, g)] + vals
        M = prob.evaluate(name, (p, k), vals)
        n = M.shape[1]
        rows, cols, scale = _svec_index(n)
        sv = M[:, rows, cols] * scale
        const, coef = sv[0], sv[1:] - sv[0]
        eye = np.eye(n)[rows, cols] * scale
        gidx = np.concatenate([1 + nsym * k + np.arange(nsym),
                               1 + nsym * ((k + 1) % N) + np.arange(nsym)])
        li, si = np.nonzero(coef)
        d = np.nonzero(eye)[0]                   # s = M(P) - t I  in the PSD cone
        A_rows += [row0 + si, row0 + d]
        A_cols += [gidx[li], np.zeros(len(d), dtype=int)]
        A_vals += [-coef[li, si], eye[d]]
        b_parts.append(const)
        cones.append(clarabel.PSDTriangleConeT(n))
        row0 += len(rows)
    A_rows.append(np.array([row0])); A_cols.append(np.array([0])); A_vals.append(np.array([1.0]))
    b_parts.append(np.array([T_CAP])); cones.append(clarabel.NonnegativeConeT(1)); row0 += 1
    A = sp.csc_matrix((np.concatenate(A_vals), (np.concatenate(A_rows), np.concatenate(A_cols))),
                      shape=(row0, nvar))
    q = np.zeros(nvar)
    q[0] = -1.0
    st = clarabel_settings()
    t1 = time.perf_counter()
    res = clarabel.DefaultSolver(sp.csc_matrix((nvar, nvar)), q, A, np.concatenate(b_parts),
                                 cones, st).solve()
    t2 = time.perf_counter()
    x = np.asarray(res.x, dtype=float)
    P = np.zeros((N, 6, 6))
    if x.shape == (nvar,) and np.all(np.isfinite(x)):
        Pv = x[1:].reshape(N, nsym)
        P[:, iu[0], iu[1]] = Pv
        P[:, iu[1], iu[0]] = Pv
        m = point_min_eigenvalue(prob, p, H, Y, P, g)
        t = float(x[0])
    else:
        m, t = -math.inf, -math.inf
    return {"P": P, "t": t, "min_eigenvalue": m, "status": str(res.status),
            "compile_time_s": t1 - t0, "solve_time_s": t2 - t1}


def solve_active_set(prob, *, initial=None, max_add: int | None = None) -> dict:
    """Solve the robust periodic LMI ``prob`` by constraint generation over its design points.

    Parameters
    ----------
    prob : PeriodicGainProblem
        The full program (every design point).
    initial : list of int, optional
        Start of the active set (indices into ``prob.points``; default :func:`initial_points`).
    max_add : int, optional
        At most this many failing points (the smallest check ``t`` first) join per iteration
        (default: every failing point).

    Returns
    -------
    dict
        The keys of :func:`robustmag.design.lmi_solver.solve_periodic_gains` over **all** design
        points (``P`` of shape (points, N, 6, 6); ``compile_time_s``/``solve_time_s`` summed over
        the subset solves and the checks), plus ``active_set``: per iteration the active points,
        the subset solve's compile and solve times and iterations, the checks' compile and solve
        times, the failing points; and the final active set.
    """
    t_start = time.perf_counter()
    npts = len(prob.points)
    if prob.subset is not None:
        raise InputError("solve_active_set: expected the full program (subset=None)", "subset")
    if max_add is not None:
        max_add = validate.count(max_add, "max_add", 1)
    active = sorted(set(initial_points(prob) if initial is None else (int(p) for p in initial)))
    if not active or active[0] < 0 or active[-1] >= npts:
        raise InputError(f"initial: expected indices in [0, {npts}), got {initial!r}", "initial")
    log = []
    while True:
        t_it = time.perf_counter()
        try:
            sol = prob.restricted(active).solve()
        except InfeasibleDesign as exc:                 # a relaxation: the full program is too
            raise InfeasibleDesign(f"{exc} (active-set iteration {len(log) + 1}: already over "
                                   f"{len(active)} of the {npts} design points)", exc.status,
                                   exc.solver) from None
        H, Y = sol["H"], sol["Y"]
        g = sol["g"] * (1 + HINF_SLACK) if prob.objective == "hinf" else sol["g"]
        checks = {p: check_point(prob, p, H, Y, g) for p in range(npts) if p not in active}
        fails = sorted((c["t"], p) for p, c in checks.items()
                       if not c["min_eigenvalue"] >= prob.margin)
        log.append({
            "active_points": list(active), "n_active": len(active),
            "subset_compile_time_s": sol["compile_time_s"],
            "subset_solve_time_s": sol["solve_time_s"], "subset_iterations": sol["iterations"],
            "subset_objective": sol["g"],
            "checks": len(checks),
            "checks_compile_time_s": sum(c["compile_time_s"] for c in checks.values()),
            "checks_solve_time_s": sum(c["solve_time_s"] for c in checks.values()),
            "failing_points": [p for _t, p in fails],
            "worst_check_t": min((c["t"] for c in checks.values()), default=None),
            "iteration_time_s": time.perf_counter() - t_it})
        if not fails:
            break
        active = sorted(active + [p for _t, p in fails[:max_add]])
    P = np.zeros((npts, prob.phases, 6, 6))
    for j, p in enumerate(active):
        P[p] = sol["P"][j]
    for p, c in checks.items():
        P[p] = c["P"]
    compile_s = sum(r["subset_compile_time_s"] + r["checks_compile_time_s"] for r in log)
    solve_s = sum(r["subset_solve_time_s"] + r["checks_solve_time_s"] for r in log)
    return _periodic_result(
        prob, H, Y, P, g, "optimal", solver_status=sol["solver_status"],
        compile_time_s=compile_s, solve_time_s=solve_s,
        total_time_s=time.perf_counter() - t_start,
        active_set={"method": "active-set", "iterations": len(log), "max_add": max_add,
                    "final_active_points": list(active),
                    "final_active_labels": [_label(prob, p) for p in active],
                    "subset_objective": sol["g"], "per_iteration": log})


def _label(prob, p):
    i, f = prob.points[p]
    return prob.labels[i] if len(prob.fields) == 1 else f"{prob.labels[i]} / field {f}"
