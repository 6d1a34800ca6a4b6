"""A rigorous proof that a parameter-dependent periodic discrete-time system is stable on a box.

The system ``x_{k+1} = F_k(u) x_k`` (N steps per period, ``u`` in the unit box ``[-1, 1]^p``) is
proven asymptotically stable for **every** ``u`` in the box by a periodic quadratic Lyapunov
function and interval (ball) arithmetic -- not by samples:

1. a **Lyapunov sequence** ``P_0, ..., P_{G-1}`` (``P_G = P_0``) at the boundaries of G lumps of
   L steps (``M_j(u) = F_{jL+L-1}(u) ... F_{jL}(u)``; default one lump, the whole period) and a
   per-step metric ``W_k`` inside the lumps, both from the periodic Lyapunov equation
   ``P_k = F_k^T P_{k+1} F_k + Q`` of the box centre (:func:`periodic_lyapunov`; the weight
   ``Q`` may come from an SDP over design points, see :mod:`robustmag.workflows.prove`);
2. for a sub-box, a **Taylor model** of each lumped map in the metric (first order in the box
   coordinates at every step, products kept to second order, rigorous remainder: see
   :mod:`robustmag.certify.proof_arb`), hence a bound ``s_j >= sup_u ||W_(j+1) M_j(u)
   W_j^-1||_2`` (the affine part's norm is convex, so its maximum is at the sub-box's vertices);
3. ``s_j < 1`` for every lump (with the exact residual of the Cholesky factors of the stored
   ``P_j``) proves ``P_j - M_j(u)^T P_(j+1) M_j(u) > 0`` on the sub-box, hence stability there;
4. **branch and bound**: a sub-box that fails is bisected along the coordinate that moves the
   step maps most; a sub-box whose centre has a rigorous spectral radius above 1 is a
   counterexample (verdict ``"refuted"``).

The verification uses only the stored ``P_j``, the weight ``Q`` and the sub-box list (an SDP's
claim is never trusted): :meth:`Proof.save` writes them, :func:`verify_artefact` re-checks.
Theory: ``docs/proof.md``.
"""

from __future__ import annotations

import json
import math
import time
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from .. import validate
from ..errors import InputError
from ..serialize import atomic_write_text, jsonable
from . import proof_arb as pa

__all__ = ["ArbFamily", "Proof", "ProofCheck", "SubBox", "lump_bounds", "periodic_lyapunov",
           "probe_bound", "prove_family", "prove_periodic_family", "verify_artefact"]

VERDICTS = ("proven", "refuted", "open")
FORMAT = "robustmag-proof/1"
MAX_DIRECTIONS = 24


# --------------------------------------------------------------------------- results

@dataclass
class SubBox:
    """A sub-box ``center +- radius`` of the unit box and what the check found.

    ``status``: ``"proven"`` (the Lyapunov inequalities hold on the whole sub-box), ``"open"``
    (not proven: failed, or not checked within the budget) or ``"refuted"`` (its centre is a
    counterexample). ``bound``: the largest rigorous ``s_j`` of its lumps (inf if unchecked).
    """

    center: np.ndarray
    radius: np.ndarray
    status: str = "open"
    bound: float = math.inf
    seconds: float = 0.0

    @property
    def volume_fraction(self) -> float:
        """Volume of the sub-box as a fraction of the unit box."""
        return float(np.prod(self.radius))

    def to_dict(self) -> dict:
        return {"center": self.center.tolist(), "radius": self.radius.tolist(),
                "status": self.status, "bound": self.bound if math.isfinite(self.bound) else None,
                "seconds": self.seconds}

    @classmethod
    def from_dict(cls, d) -> "SubBox":
        try:
            c = np.array(d["center"], dtype=float)
            r = np.array(d["radius"], dtype=float)
            b = math.inf if d.get("bound") is None else float(d["bound"])
            return cls(c, r, str(d.get("status", "open")), b, float(d.get("seconds", 0.0)))
        except (KeyError, TypeError, ValueError):
            raise InputError(f"proof artefact: malformed sub-box {d!r}", "subboxes") from None


@dataclass
class Proof:
    """Result of :func:`prove_periodic_family` / :func:`robustmag.prove`.

    Attributes
    ----------
    verdict : {"proven", "refuted", "open"}
        ``"proven"``: stable for every parameter of the box (every sub-box proven);
        ``"refuted"``: a point of the box with a rigorous spectral radius above 1
        (``counterexample``); ``"open"``: neither within the budget.
    proven_fraction : float
        Volume fraction of the unit box that is proven.
    subboxes : list of SubBox
    seconds : float
    lyapunov : ndarray (G, n, n)
        The Lyapunov sequence ``P_j`` at the lump boundaries (the system's coordinates).
    lump : int
        Steps per lump L (the last lump may be shorter); ``lumps`` = G.
    weight : ndarray (n, n)
        The weight ``Q`` of the per-step metric (periodic Lyapunov equation at the box centre).
    counterexample : dict or None
        ``{"u": unit coordinates, "rho_lower": rigorous lower bound of the spectral radius}``
        (plus the inertia for the satellite).
    info : dict
        Design points, SDP data, timings, the system's description.
    """

    verdict: str
    proven_fraction: float
    subboxes: list
    seconds: float
    lyapunov: np.ndarray
    lump: int
    lumps: int
    weight: np.ndarray
    counterexample: dict | None = None
    info: dict = field(default_factory=dict)

    def __repr__(self) -> str:
        n = len(self.subboxes)
        k = sum(b.status == "proven" for b in self.subboxes)
        return (f"Proof(verdict={self.verdict!r}, proven_fraction={self.proven_fraction:.4f}, "
                f"subboxes={k}/{n} proven, lumps={self.lumps} x {self.lump} steps, "
                f"seconds={self.seconds:.1f})")

    @property
    def checked_subboxes(self) -> list:
        """The sub-boxes that were checked (a bound was computed)."""
        return [b for b in self.subboxes if math.isfinite(b.bound) or b.status == "proven"]

    def to_dict(self) -> dict:
        return jsonable({"format": FORMAT, "verdict": self.verdict,
                         "proven_fraction": self.proven_fraction, "seconds": self.seconds,
                         "lump": self.lump, "lumps": self.lumps,
                         "lyapunov": self.lyapunov, "weight": self.weight,
                         "counterexample": self.counterexample,
                         "subboxes": [b.to_dict() for b in self.subboxes], "info": self.info},
                        nonfinite="null")

    def save(self, path):
        """Write the proof artefact (JSON, atomically): enough to re-check it with
        :func:`robustmag.check_proof` (floats are written exactly)."""
        return atomic_write_text(path, json.dumps(self.to_dict(), indent=1))


@dataclass
class ProofCheck:
    """Result of re-checking a proof artefact: ``verdict`` and what failed."""

    verdict: str
    proven_fraction: float
    failed: list
    seconds: float
    message: str = ""

    def __eq__(self, other):
        if isinstance(other, str):
            return self.verdict == other
        return NotImplemented

    def __repr__(self) -> str:
        return (f"ProofCheck(verdict={self.verdict!r}, proven_fraction={self.proven_fraction:.4f}, "
                f"failed={len(self.failed)}, seconds={self.seconds:.1f}"
                + (f", message={self.message!r}" if self.message else "") + ")")


# --------------------------------------------------------------------------- families

class ArbFamily:
    """A periodic family given by ball-arithmetic callables (the generic interface).

    Parameters
    ----------
    maps_fn : callable
        ``maps_fn(u) -> sequence of N flint.arb_mat`` (n x n): the step maps at the unit-box
        point ``u`` (a list of p ``flint.arb`` balls), computed with ball arithmetic so that the
        result encloses the maps of every point of the balls.
    n_params : int
        Dimension p of the unit box.
    jac_fn : callable, optional
        ``jac_fn(u) -> p sequences of N arb_mat``: the derivatives ``dF_k/du_i`` (same rules).
        With it each step gets a mean-value form (first order + second-order remainder);
        without it the whole variation over a sub-box is a remainder (more bisection).
    """

    factored = False

    def __init__(self, maps_fn, n_params: int, jac_fn=None):
        if not callable(maps_fn) or (jac_fn is not None and not callable(jac_fn)):
            raise InputError("maps_fn: expected a callable u -> list of flint.arb_mat", "maps_fn")
        self.maps_fn, self.jac_fn = maps_fn, jac_fn
        self.n_params = validate.count(n_params, "box_dim", lo=1)
        F = self._eval(np.zeros(self.n_params), np.zeros(self.n_params))
        self.n_steps, self.dim = len(F), F[0].nrows()

    def _eval(self, c, r, jac=False):
        import flint
        u = [flint.arb(float(a), float(b)) for a, b in zip(c, r)]
        out = (self.jac_fn if jac else self.maps_fn)(u)
        try:
            seq = list(out)
        except TypeError:
            raise InputError("maps_fn: expected a sequence of flint.arb_mat", "maps_fn") from None
        if not seq:
            raise InputError("maps_fn: returned no step maps", "maps_fn")
        return seq

    def points(self, U) -> np.ndarray:
        """Float step maps (n_points, N, n, n) at unit-box points."""
        out = []
        for u in np.atleast_2d(U):
            with pa.precision():
                out.append([pa.arb_mid_rad(M)[0] for M in self._eval(u, np.zeros_like(u))])
        return np.array(out)

    def leaf(self, center, radius) -> pa.LeafData:
        with pa.precision():
            Fc = self._eval(center, np.zeros_like(center))
            F0 = np.array([pa.arb_mid_rad(M)[0] for M in Fc])
            rad = np.array([pa.arb_abs_upper(M, F0[k]) for k, M in enumerate(Fc)])
            p = self.n_params
            F1 = np.zeros((len(Fc), p) + F0.shape[1:])
            if np.any(radius > 0):
                if self.jac_fn is None:
                    Fb = self._eval(center, radius)
                    rad = np.array([pa.arb_abs_upper(M, F0[k]) for k, M in enumerate(Fb)])
                else:
                    import flint
                    Jc = self._eval(center, np.zeros_like(center), jac=True)
                    Jb = self._eval(center, radius, jac=True)
                    for i in range(p):
                        ri = flint.arb(float(radius[i]))
                        for k in range(len(Fc)):
                            F1[k, i] = pa.arb_mid_rad(Jc[i][k] * ri)[0]
                            rad[k] += pa.arb_abs_upper(Jb[i][k] * ri, F1[k, i])
        return pa.LeafData(F0=F0, F1=F1, rad=pa.up(rad))

    def point_leaf(self, center) -> pa.LeafData:
        leaf = self.leaf(np.asarray(center, dtype=float), np.zeros(self.n_params))
        leaf.F1 = leaf.F1[:, :0]
        return leaf

    def describe(self) -> dict:
        return {"kind": "generic", "n_params": self.n_params, "dim": self.dim,
                "steps": self.n_steps}


# --------------------------------------------------------------------------- metric

def lump_bounds(n_steps: int, lump) -> np.ndarray:
    """Lump boundaries ``[0, L, 2L, ..., N]`` (``lump`` None: one lump, the whole period)."""
    L = n_steps if lump is None else validate.count(lump, "lump", lo=1)
    L = min(L, n_steps)
    b = list(range(0, n_steps, L)) + [n_steps]
    return np.array(b, dtype=int)


def periodic_lyapunov(F, Q) -> np.ndarray:
    """The periodic solution ``P_k = F_k^T P_(k+1) F_k + Q`` (``P_N = P_0``) of stable step maps
    ``F`` (N, n, n): (N+1, n, n), symmetric. ``Q`` (n, n) or a stack (m, n, n) of weights (then
    (m, N+1, n, n), linear in Q). Raises InputError if the monodromy is not stable."""
    import scipy.linalg
    F = np.asarray(F, dtype=float)
    Q = np.asarray(Q, dtype=float)
    single = Q.ndim == 2
    Qs = Q[None] if single else Q
    N, n = F.shape[0], F.shape[-1]
    M = np.eye(n)
    for k in range(N):
        M = F[k] @ M
    rho = float(np.max(np.abs(np.linalg.eigvals(M))))
    if not rho < 1:
        raise InputError(f"the system at the box centre is not stable (spectral radius {rho:.6g}): "
                         "no Lyapunov sequence", "design")
    S = np.zeros_like(Qs)
    for k in range(N - 1, -1, -1):
        S = F[k].T @ S @ F[k] + Qs
    P0 = np.array([scipy.linalg.solve_discrete_lyapunov(M.T, s) for s in S])
    P = np.empty((Qs.shape[0], N + 1, n, n))
    P[:, N] = P0
    for k in range(N - 1, -1, -1):
        P[:, k] = F[k].T @ P[:, k + 1] @ F[k] + Qs
    P = 0.5 * (P + np.swapaxes(P, -1, -2))
    return P[0] if single else P


class _Metric:
    """The per-step metric ``W_k`` (upper-triangular Cholesky factors), the stored Lyapunov
    sequence at the lump boundaries and the rigorous data of its factors."""

    def __init__(self, F_center, weight, bounds, lyapunov=None):
        P = periodic_lyapunov(F_center, weight)
        self.bounds = bounds
        G = len(bounds) - 1
        self.lyapunov = (np.array([P[b] for b in bounds[:-1]]) if lyapunov is None
                         else np.asarray(lyapunov, dtype=float))
        if self.lyapunov.shape != (G,) + P.shape[1:]:
            raise InputError(f"lyapunov: expected {G} matrices of shape {P.shape[1:]}, got shape "
                             f"{self.lyapunov.shape}", "lyapunov")
        if not np.all(np.isfinite(self.lyapunov)) or not np.array_equal(
                self.lyapunov, np.swapaxes(self.lyapunov, -1, -2)):
            raise InputError("lyapunov: expected finite, exactly symmetric matrices", "lyapunov")
        with np.errstate(all="ignore"):
            W = np.linalg.cholesky(P).transpose(0, 2, 1)
            for j, b in enumerate(bounds[:-1]):
                W[b] = np.linalg.cholesky(self.lyapunov[j]).T
            W[bounds[-1]] = W[0]
            self.W = np.ascontiguousarray(W)
            self.V = np.linalg.inv(W)
        self.theta = pa.inverse_defects(self.W, self.V)
        self.disc = [pa.cholesky_discrepancy(self.lyapunov[j], self.W[b])
                     for j, b in enumerate(bounds[:-1])]
        self.disc.append(self.disc[0])


def _metric_or_refusal(F_center, weight, bounds, lyapunov):
    try:
        return _Metric(F_center, weight, bounds, lyapunov), ""
    except np.linalg.LinAlgError:
        return None, "a stored Lyapunov matrix is not positive definite"
    except InputError as exc:
        return None, str(exc)


# --------------------------------------------------------------------------- checks

def _check_box(family, metric, center, radius, max_directions):
    """Rigorous check of one sub-box: ``(proven, bound, scores)``."""
    leaf = family.leaf(center, radius)
    dirs = leaf.select_directions(metric.W, metric.V, max_directions)
    b = metric.bounds
    worst, proven = 0.0, True
    for j in range(len(b) - 1):
        tm = pa.lump_taylor_model(leaf, metric.W, metric.V, metric.theta, b[j], b[j + 1], dirs)
        s = float(tm.bound()[0])
        worst = max(worst, s)
        if not (s < 1 and pa.lyapunov_margin(s, metric.disc[j], metric.disc[j + 1]) > 0):
            proven = False
            break
    scores = None if proven else leaf.scores(metric.W, metric.V) + 1e-12 * np.asarray(radius)
    return proven, worst, scores


def probe_bound(family, weight, lump=None, radius: float = 0.5,
                max_directions: int = MAX_DIRECTIONS) -> float:
    """The largest rigorous lump bound ``s_j`` on the centred sub-box of half-width
    ``radius`` with the metric of ``weight`` (used to compare candidate weights)."""
    p = family.n_params
    metric = _Metric(family.points(np.zeros((1, p)))[0], weight, lump_bounds(family.n_steps, lump))
    leaf = family.leaf(np.zeros(p), np.full(p, float(radius)))
    dirs = leaf.select_directions(metric.W, metric.V, max_directions)
    b = metric.bounds
    return max(float(pa.lump_taylor_model(leaf, metric.W, metric.V, metric.theta, b[j], b[j + 1],
                                          dirs).bound()[0]) for j in range(len(b) - 1))


def _rigorous_rho(family, metric, u) -> float:
    """A rigorous lower bound of the spectral radius at the unit-box point ``u``."""
    leaf = family.point_leaf(u)
    b = metric.bounds
    roots = [pa.lump_taylor_model(leaf, metric.W, metric.V, metric.theta, b[j], b[j + 1], [])
             for j in range(len(b) - 1)]
    T = pa.TaylorModels.reduce(pa.TaylorModels.concat(roots)) if len(roots) > 1 else roots[0]
    return pa.spectral_radius_lower(T.c0[0], float(T.e[0]))


def _float_rho(F) -> np.ndarray:
    """Spectral radii of the products of float step maps (n_points, N, n, n)."""
    X = np.broadcast_to(np.eye(F.shape[-1]), (F.shape[0],) + F.shape[-2:]).copy()
    logs = np.zeros(F.shape[0])
    with np.errstate(all="ignore"):
        for k in range(F.shape[1]):
            X = F[:, k] @ X
            s = np.abs(X).max(axis=(1, 2))
            s = np.where(s > 0, s, 1.0)
            X /= s[:, None, None]
            logs += np.log(s)
        lam = np.abs(np.linalg.eigvals(X)).max(-1)
    return np.exp(np.log(np.where(lam > 0, lam, 1e-300)) + logs)


def design_points(n_params: int, samples: int, seed) -> np.ndarray:
    """The box centre, its vertices (up to 2^10) and ``samples`` uniform points (unit box)."""
    pts = [np.zeros((1, n_params))]
    if n_params <= 10:
        pts.append(pa.vertices(n_params))
    rng = np.random.default_rng(seed)
    if samples:
        pts.append(rng.uniform(-1.0, 1.0, size=(samples, n_params)))
    return np.vstack(pts)


def prove_family(family, *, weight=None, lump=None, design_pts=None, design_maps=None,
                 max_subboxes: int = 2000, time_limit_s: float = 1200.0, progress: bool = False,
                 max_directions: int = MAX_DIRECTIONS, info=None, describe=None) -> Proof:
    """Branch and bound over the unit box of a family (see the module notes).

    ``family``: an :class:`ArbFamily` or any object with ``n_params``, ``n_steps``, ``dim``,
    ``points(U)``, ``leaf(center, radius)``, ``point_leaf(center)``. ``weight``: the metric's
    ``Q`` (default the identity). ``design_pts``: unit-box points scanned first for a
    counterexample (float spectral radius above 1, then the rigorous check); ``design_maps``
    their float step maps if already computed. ``describe(u)``: extra data of a
    counterexample point.
    """
    t0 = time.perf_counter()
    max_subboxes = validate.count(max_subboxes, "max_subboxes", lo=1)
    time_limit_s = validate.number(time_limit_s, "time_limit_s", positive=True, allow_inf=True)
    p, n = family.n_params, family.dim
    Q = np.eye(n) if weight is None else np.asarray(weight, dtype=float)
    if Q.shape != (n, n) or not np.all(np.isfinite(Q)):
        raise InputError(f"weight: expected a finite ({n}, {n}) matrix, got shape {Q.shape}", "weight")
    Q = 0.5 * (Q + Q.T)
    bounds = lump_bounds(family.n_steps, lump)
    info = dict(info or {})
    centre = np.zeros(p)
    F_c = family.points(centre[None])[0]
    empty = dict(lyapunov=np.zeros((len(bounds) - 1, n, n)), lump=int(bounds[1] - bounds[0]),
                 lumps=len(bounds) - 1, weight=Q, info=info)
    # counterexample scan at the design points
    U = design_points(p, 0, 0) if design_pts is None else np.atleast_2d(design_pts)
    rho = _float_rho(family.points(U) if design_maps is None else design_maps)
    info["design_points"] = int(len(U))
    info["design_rho_max"] = float(np.max(rho))
    if not float(_float_rho(F_c[None])[0]) < 1:
        # no Lyapunov sequence at the centre: rigorous check with a neutral metric
        metric = _Metric.__new__(_Metric)
        _neutral_metric(metric, family.n_steps, n, bounds)
        rl = _rigorous_rho(family, metric, centre)
        if rl > 1:
            return Proof("refuted", 0.0, [SubBox(centre, np.ones(p), "refuted")],
                         time.perf_counter() - t0, counterexample=_cx(centre, rl, describe), **empty)
        return Proof("open", 0.0, [SubBox(centre, np.ones(p))], time.perf_counter() - t0, **empty)
    metric = _Metric(F_c, Q, bounds)
    for i in np.argsort(-rho):
        if not rho[i] > 1:
            break
        rl = _rigorous_rho(family, metric, U[i])
        if rl > 1:
            cx = _cx(U[i], rl, describe)
            return Proof("refuted", 0.0, [SubBox(np.zeros(p), np.ones(p), "refuted")],
                         time.perf_counter() - t0, lyapunov=metric.lyapunov,
                         lump=empty["lump"], lumps=empty["lumps"], weight=Q, counterexample=cx,
                         info=info)
    boxes, cx, times = _branch_and_bound(family, metric, max_subboxes, time_limit_s, progress,
                                         max_directions, t0, describe)
    frac = float(sum(b.volume_fraction for b in boxes if b.status == "proven"))
    verdict = "refuted" if cx else ("proven" if all(b.status == "proven" for b in boxes) else "open")
    info["seconds_per_subbox"] = float(np.mean(times)) if times else None
    info["checked_subboxes"] = len(times)
    info["bb_seconds"] = float(np.sum(times))
    return Proof(verdict, frac, boxes, time.perf_counter() - t0, lyapunov=metric.lyapunov,
                 lump=empty["lump"], lumps=empty["lumps"], weight=Q, counterexample=cx, info=info)


def _neutral_metric(metric, N, n, bounds):
    metric.bounds = bounds
    metric.W = np.broadcast_to(np.eye(n), (N + 1, n, n)).copy()
    metric.V = metric.W.copy()
    metric.theta = np.zeros(N + 1)
    metric.lyapunov = np.broadcast_to(np.eye(n), (len(bounds) - 1, n, n)).copy()


def _cx(u, rl, describe) -> dict:
    out = {"u": np.asarray(u, dtype=float).tolist(), "rho_lower": float(rl)}
    if describe is not None:
        out.update(describe(np.asarray(u, dtype=float)))
    return out


def _branch_and_bound(family, metric, max_subboxes, time_limit_s, progress, max_directions, t0,
                      describe):
    p = family.n_params
    queue = deque([SubBox(np.zeros(p), np.ones(p))])
    done, cx, checked, times = [], None, 0, []
    bar = _progress_bar(progress)
    try:
        while queue and checked < max_subboxes and time.perf_counter() - t0 < time_limit_s:
            box = queue.popleft()
            t1 = time.perf_counter()
            ok, s, scores = _check_box(family, metric, box.center, box.radius, max_directions)
            box.bound, box.seconds = s, time.perf_counter() - t1
            checked += 1
            times.append(box.seconds)
            if ok:
                box.status = "proven"
                done.append(box)
            else:
                rho_c = float(_float_rho(family.points(box.center[None]))[0])
                if rho_c > 1:
                    rl = _rigorous_rho(family, metric, box.center)
                    if rl > 1:
                        box.status = "refuted"
                        done.append(box)
                        cx = _cx(box.center, rl, describe)
                        break
                i = int(np.argmax(scores))
                for sgn in (-1.0, 1.0):
                    r = box.radius.copy()
                    r[i] /= 2
                    c = box.center.copy()
                    c[i] += sgn * r[i]
                    queue.append(SubBox(c, r))
            if bar is not None:
                frac = sum(b.volume_fraction for b in done if b.status == "proven")
                bar.update(1)
                bar.set_postfix(proven=f"{frac:.4f}", queued=len(queue))
    finally:
        if bar is not None:
            bar.close()
    return done + list(queue), cx, times


def _progress_bar(progress):
    if not progress:
        return None
    try:
        from tqdm.auto import tqdm
    except ImportError:                          # pragma: no cover - tqdm is a dependency
        return None
    return tqdm(desc="proof sub-boxes", unit="box")


def prove_periodic_family(maps_fn, box_dim: int, *, jac_fn=None, weight=None, lump=None,
                          max_subboxes: int = 500, time_limit_s: float = 600.0,
                          progress: bool = False, samples: int = 0, seed: int = 0) -> Proof:
    """Prove a periodic family ``x_{k+1} = F_k(u) x_k`` stable for every ``u`` in ``[-1, 1]^p``.

    Parameters
    ----------
    maps_fn : callable
        ``maps_fn(u) -> list of N flint.arb_mat``, the step maps at the box point ``u`` (a list
        of ``box_dim`` ``flint.arb`` balls), written with ball arithmetic (so that the result
        encloses the maps for every point of the balls); see :class:`ArbFamily`.
    box_dim : int
        Number p of parameters (the unit box ``[-1, 1]^p``).
    jac_fn : callable, optional
        ``jac_fn(u) -> p lists of N arb_mat``: the derivatives of the maps (recommended).
    weight : array_like (n, n), optional
        Weight Q of the periodic Lyapunov equation at the box centre (default identity).
    lump : int, optional
        Steps per lump (default: the whole period, one lump).
    max_subboxes, time_limit_s : int, float
        Budget of the branch and bound (sub-boxes checked, wall time [s]).
    progress : bool
        Show a tqdm progress bar.
    samples, seed : int
        Random unit-box points added to the centre and vertices for the counterexample scan.

    Returns
    -------
    Proof
    """
    family = ArbFamily(maps_fn, box_dim, jac_fn)
    validate.count(samples, "samples")
    pts = design_points(family.n_params, samples, seed)
    proof = prove_family(family, weight=weight, lump=lump, design_pts=pts,
                         max_subboxes=max_subboxes, time_limit_s=time_limit_s, progress=progress)
    proof.info["system"] = family.describe()
    return proof


# --------------------------------------------------------------------------- re-check

def read_artefact(path) -> dict:
    """The JSON of a proof artefact (format checked)."""
    from ..serialize import read_json_file
    data = read_json_file(path, "proof artefact", "path")
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise InputError(f"proof artefact {path}: expected format {FORMAT!r}", "path")
    return data


def verify_artefact(data: dict, family, *, max_directions: int = MAX_DIRECTIONS) -> ProofCheck:
    """Re-run only the rigorous verification of a proof artefact on ``family``.

    Uses the stored Lyapunov sequence, weight, lump length and sub-boxes; re-checks every
    sub-box stored as proven (and the counterexample of a refutation); checks that the proven
    sub-boxes tile the unit box. Nothing is searched and no SDP is solved.
    """
    t0 = time.perf_counter()
    try:
        boxes = [SubBox.from_dict(b) for b in data["subboxes"]]
        weight = np.array(data["weight"], dtype=float)
        lyap = np.array(data["lyapunov"], dtype=float)
        bounds = lump_bounds(family.n_steps, int(data["lump"]))
    except (KeyError, TypeError, ValueError) as exc:
        raise InputError(f"proof artefact: missing or malformed field ({exc})", "path") from None
    p = family.n_params
    if len(bounds) - 1 != int(data.get("lumps", -1)):
        return ProofCheck("open", 0.0, [], time.perf_counter() - t0, "lump data inconsistent")
    F_c = family.points(np.zeros((1, p)))[0]
    cx = data.get("counterexample")
    if data.get("verdict") == "refuted" and cx:
        metric, _ = _metric_or_refusal(F_c, weight, bounds, None)
        if metric is None:
            metric = _Metric.__new__(_Metric)
            _neutral_metric(metric, family.n_steps, family.dim, bounds)
        rl = _rigorous_rho(family, metric, np.array(cx["u"], dtype=float))
        ok = rl > 1
        return ProofCheck("refuted" if ok else "open", 0.0, [] if ok else ["counterexample"],
                          time.perf_counter() - t0, "" if ok else "counterexample not confirmed")
    metric, why = _metric_or_refusal(F_c, weight, bounds, lyap)
    if metric is None:
        return ProofCheck("open", 0.0, ["lyapunov"], time.perf_counter() - t0, why)
    proven = [b for b in boxes if b.status == "proven"]
    failed, frac = [], 0.0
    for k, b in enumerate(proven):
        if b.center.shape != (p,) or b.radius.shape != (p,) or np.any(b.radius <= 0) \
                or np.any(np.abs(b.center) + b.radius > 1):
            failed.append(k)
            continue
        ok, _, _ = _check_box(family, metric, b.center, b.radius, max_directions)
        if ok:
            frac += b.volume_fraction
        else:
            failed.append(k)
    good = [b for k, b in enumerate(proven) if k not in set(failed)]
    tiles = _tiles_unit_box(good, p)
    verdict = "proven" if tiles and not failed else "open"
    msg = "" if verdict == "proven" else (
        f"{len(failed)} stored sub-box(es) failed the re-check" if failed
        else "the proven sub-boxes do not cover the unit box")
    return ProofCheck(verdict, float(frac), failed, time.perf_counter() - t0, msg)


def _tiles_unit_box(boxes, p) -> bool:
    """Whether closed sub-boxes with pairwise disjoint interiors have total volume 1 (then their
    union is the closed unit box)."""
    if not boxes:
        return False
    C = np.array([b.center for b in boxes])
    R = np.array([b.radius for b in boxes])
    if math.fsum(float(np.prod(r)) for r in R) != 1.0:
        return False
    for i in range(len(boxes) - 1):
        overlap = np.all(np.abs(C[i + 1:] - C[i]) < R[i + 1:] + R[i], axis=1)
        if np.any(overlap):
            return False
    return True
