"""Minimax tuning of a time-table gain along a non-periodic field (a real field's prediction).

A time table (:func:`~robustmag.design_periodic_lqr` on a mission whose field is not periodic:
the LQR along the field's prediction) has no periodic steady state; what a mission is judged on
is the response from its initial state ``x0`` over many orbits from several start epochs: the
worst |angle| after the first orbits, the angles while it settles and the peak dipole. This
module tunes the table for the worst of those over a set of inertias, the same goal attainment
as :func:`~robustmag.tune_minimax`:

    minimise  max_r  q_r(K) / limit_r,

the ratios being every |angle| after ``settle_orbits`` orbits over ``angle_limit_deg``, every
|angle| before over ``early_limit_deg`` and every dipole component over ``dipole_limit_Am2``, of
the linear loop (small-angle model along the mission's field, unsaturated) from ``x0`` at every
start epoch and inertia, ``orbits`` orbits each. The max is smoothed by the ``p``-norm of the
ratios (stages), minimised by L-BFGS with exact gradients from ``jax`` (optional dependency).

What is tuned (``correction``): ``"periodic"`` (default) adds to the table a correction periodic
in the orbit (``slots_per_orbit`` x 3 x nx entries, slot ``k`` corrected by entry
``k mod slots_per_orbit``: the orbit phase from the field's epoch), so every orbit of the table
gets the same change; ``"table"`` tunes every slot of the table (many more parameters, fitted to
the simulated epochs only).

A periodic gain (``schedule="orbit"`` or ``"field"``) along such a field is handled by the same
model, its phase gain chosen at each step from the clock or the field there: that is how
:func:`~robustmag.tune_minimax` ``(along=...)`` adds a real field's responses to its goals.

Stability (``orbit_map_limit``): the responses from one ``x0`` are not the loop's stability
(tuned on them alone, a one-orbit map of the day can come to grow). With a limit, the norms
``||M_i||_P`` of the one-orbit maps of ``map_days`` days from the field's epoch join the ratios,
``P`` being each inertia's common quadratic Lyapunov function of its maps at the start of the
round (:func:`~robustmag.design.jsr.joint_spectral_radius_bounds`): the largest of those norms
bounds the internal model's joint spectral radius of the result.

Inertias (``active``): one gradient costs about 0.5 s per inertia at the default settings, so the
problem is solved on the nominal inertia and the ``active`` worst of the others; the result is
evaluated on all of them and the worst ones not yet in the problem are added (``rounds``; a
round whose optimiser stopped at its iteration limit is followed by another even when none is
added).

Internal model: steps of ``h = T / steps_per_orbit`` (rounded up to a multiple of the table's
slots) on a grid from the field's epoch, so that the gain switches fall on step ends (the first
step of a response runs from its start epoch to the grid), each mapping the state with the
degree-6 Taylor polynomial of the exact step exponential of the closed loop (field, gain and
disturbance torque at the step's midpoint); the result records its worst cases before and after
and how much they change with twice the steps. It is *not* a certificate: bound the joint
spectral radius of the result (:func:`~robustmag.joint_spectral_radius`) and run the nonlinear
Monte Carlo in the field before using it. The problem is not convex: a local optimum from the
starting table.
Theory and measurements: docs/designs.md ("Minimax tuning of a time table").
"""

from __future__ import annotations

import math
import time
from dataclasses import replace

import numpy as np

from ..errors import InputError
from ..mission import load_mission
from ..model.allocation import weighted_projection
from ..model.field import cross_track_offset, field_for
from ..model.loop import PeriodicLoop, skew
from .common import Design
from .minimax import _count, _inertias, _jax, _lbfgs, _positive, _stages, _tuned_kind
from .minimax_family import correction_sides, initial_corrections, side_offsets

#: Default smoothing stages ``(p, iterations)`` of the max.
DEFAULT_STAGES = ((16, 80),)
TAYLOR_DEGREE = 6
#: ``epochs=k`` spreads k start times evenly over one day (as the Monte Carlo does).
DAY_S = 86400.0


def _epochs(epochs):
    if isinstance(epochs, (int, np.integer)) and not isinstance(epochs, bool):
        k = _count("epochs", epochs)
        return np.arange(k) * DAY_S / k
    try:
        E = np.array(epochs, dtype=float)
    except (TypeError, ValueError):
        E = None
    if E is None or E.ndim != 1 or E.size == 0 or not np.all(np.isfinite(E)) or np.any(E < 0):
        raise InputError(f"epochs: expected a number of epochs (int >= 1) or start offsets [s] "
                         f">= 0, got {epochs!r}", "epochs")
    return E


class TableMinimaxProblem:
    """The goal-attainment problem of :func:`tune_minimax_table` (module notes).

    ``metrics(K)`` gives the worst cases of a table K (M, 3, nx) in the internal model;
    ``value_and_grad(p)`` works on the scaled parameters ``P`` of the correction.
    """

    def __init__(self, mission, design, *, inertias, epochs_s, orbits, settle_orbits,
                 angle_limit_deg, early_limit_deg, dipole_limit_Am2, correction,
                 steps_per_orbit, field=None, map_limit=None, map_orbits=0,
                 cross_track=False, correction_scale=1.0):
        jax, jnp = _jax()
        self.jax, self.jnp = jax, jnp
        fld = field_for(mission) if field is None else field
        loop = PeriodicLoop(mission, design, inertias=inertias, field=fld)
        self.field = loop.field
        self.T, self.nx = loop.period_s, loop.nx
        self.M = np.asarray(design.K).shape[0]
        # a time table's slots per orbit; a periodic gain (orbit or field schedule): its phases
        self.spo_gain = (int(design.slots_per_orbit) if design.schedule == "time" else self.M)
        self.correction = correction
        self.nJ, self.ne = len(inertias), len(epochs_s)
        spo = -(-int(steps_per_orbit) // self.spo_gain) * self.spo_gain  # slots: whole steps
        self.steps_per_orbit = spo
        self.S = int(round(orbits * spo))
        self.h = h = self.T / spo
        self.settle = int(round(settle_orbits * spo))
        # steps on the grid k h from the field's epoch (the slot switches fall on step ends);
        # the first step runs from the start epoch to the next grid point
        E = np.asarray(epochs_s, dtype=float)
        first = np.ceil(E / h - 1e-9) * h - E
        first = np.where(first < 1e-9 * h, h, first)                       # (ne,)
        hs = np.full((self.ne, self.S), h)
        hs[:, 0] = first
        ends = E[:, None] + np.cumsum(hs, axis=1)
        tm = ends - 0.5 * hs                                                # step midpoints
        G, Cb, kidx = self._input_maps(loop, design, tm)
        # cross-track corrections K_k + sigma(t) L_k (tuned with the phase gains)
        self.sides = correction_sides(design, cross_track)
        self.cross_track = self.sides > 0
        self.xi0 = (design.cross_track_xi_deg if design.cross_track_gains is not None
                    else mission.orbit.xi_deg)
        w = loop.disturbance_torque(tm.ravel()).reshape(self.nJ, self.ne, self.S, 3)
        sc = np.ones(self.nx)
        sc[3:6] = mission.orbit.rate_rad_s
        self.scale = sc
        A = loop.A / sc[None, :, None] * sc[None, None, :]
        B = loop.B / sc[None, :, None]
        bw = np.einsum("jik,jesk->esji", B, w)                          # (ne, S, nJ, nx)
        self.K0 = np.asarray(design.K, dtype=float) * sc
        self.colscale = np.sqrt(np.mean(self.K0 ** 2, axis=(0, 1))) + 1e-30
        self.npar = (self.spo_gain if correction == "periodic" else self.M) * 3 * self.nx
        self.npar_gain = self.npar
        if self.cross_track:
            if design.schedule == "time":
                raise InputError("cross_track: corrections are for periodic phase gains, not a "
                                 "time table", "cross_track")
            self.L0 = initial_corrections(design, self.sides, self.K0.shape, sc)
            self.npar = (1 + self.sides) * self.npar_gain
        x0 = np.zeros(self.nx)
        x0[:6] = mission.x0
        self.limits = (math.radians(angle_limit_deg), math.radians(early_limit_deg),
                       float(dipole_limit_Am2))
        j = jnp.asarray
        self._c = dict(hs=j(hs.T[:, :, None, None, None]), A=j(A), B=j(B),
                       G=j(np.swapaxes(G, 0, 1)), Cb=j(np.swapaxes(Cb, 0, 1)),
                       k=j(kidx.T), bw=j(np.swapaxes(bw, 0, 1)),
                       K0=j(self.K0), cs=j(self.colscale),
                       x0=j(np.broadcast_to(x0 / sc, (self.ne, self.nJ, self.nx)).copy()))
        if self.cross_track:
            # the corrections' parameters scaled like the phase gains', times correction_scale
            # (tune_minimax's; 1 / rms(sigma) once stopped GOCE's first line search on a
            # non-finite objective: docs/designs.md)
            # offsets (sides, S, ne) of the corrections (sides, M, 3, nx)
            sig = cross_track_offset(self.field, tm, self.xi0, design.mirror_xi_deg)
            self._c.update(L0=j(self.L0), s=j(side_offsets(sig.T, self.sides)),
                           ls=j(self.colscale * float(correction_scale)))
        # one-orbit maps of the windows [i T, (i + 1) T) from the field's epoch (on the grid)
        self.map_orbits = int(map_orbits)
        self.map_limit = None if map_limit is None else float(map_limit)
        if self.map_orbits:
            tw = (np.arange(self.map_orbits)[:, None] * spo + np.arange(spo)[None] + 0.5) * h
            Gw, _, kw = self._input_maps(loop, design, tw)
            self._c.update(wG=j(np.swapaxes(Gw, 0, 1)), wk=j(kw.T))
            if self.cross_track:
                self._c["ws"] = j(side_offsets(cross_track_offset(
                    self.field, tw, self.xi0, design.mirror_xi_deg).T, self.sides))
            self.set_lyapunov(np.broadcast_to(np.eye(self.nx), (self.nJ, self.nx, self.nx)))

    @staticmethod
    def _input_maps(loop, design, t):
        """Torque and dipole maps of the command (..., 3, 3) and the gain slots at times t."""
        b = np.asarray(loop.field(t.ravel()), dtype=float).reshape(*t.shape, 3)
        if design.gain_input == "torque":
            G = weighted_projection(loop.q, b)                         # torque of the command
            Cb = skew(b) / np.einsum("...i,...i->...", b, b)[..., None, None] @ G  # its dipole
        else:              # dipole gain: torque = m x b = -[b]x m, the dipole is the command
            G = -skew(b)
            Cb = np.broadcast_to(np.eye(3), G.shape)
        kidx = loop.phase_index(t.ravel()).reshape(t.shape)           # InputError off the table
        return G, Cb, kidx

    def set_lyapunov(self, P):
        """Lyapunov matrices (nJ, nx, nx) [scaled states] of the maps' norms ``||M||_P``
        (kept as ``lyapunov``)."""
        P = np.array(P, dtype=float)
        self.lyapunov = P
        L = np.linalg.cholesky(0.5 * (P + np.swapaxes(P, 1, 2)))            # P = L L^T
        self._c.update(wL=self.jnp.asarray(np.swapaxes(L, 1, 2)),
                       wLi=self.jnp.asarray(np.linalg.inv(np.swapaxes(L, 1, 2))))

    # ------------------------------------------------------------------ parameters
    def _table(self, P):
        """The scaled table (M, 3, nx) of the parameters (a jax array); with cross-track
        corrections the pair (table, corrections)."""
        c, nx = self._c, self.nx
        if self.cross_track:
            return (self._gain_table(P[:self.npar_gain]),
                    c["L0"] + P[self.npar_gain:].reshape(self.sides, self.M, 3, nx) * c["ls"])
        return self._gain_table(P)

    def _gain_table(self, P):
        c, nx = self._c, self.nx
        if self.correction == "periodic":
            dK = P.reshape(self.spo_gain, 3, nx) * c["cs"]
            return c["K0"] + dK[np.arange(self.M) % self.spo_gain]
        return c["K0"] + P.reshape(self.M, 3, nx) * c["cs"]

    def gain(self, P) -> np.ndarray:
        """The table (M, 3, nx) in physical units of the parameters P."""
        P = self.jnp.asarray(P, dtype=float)[:self.npar_gain]
        return np.asarray(self._gain_table(P)) / self.scale

    def corrections(self, P, side: int = 0) -> np.ndarray:
        """The cross-track corrections (M, 3, nx) in physical units of the parameters P (side
        1: those where ``sigma < 0``, with two sides)."""
        return np.asarray(self._table(self.jnp.asarray(P, dtype=float))[1][side]) / self.scale

    @staticmethod
    def _at(K, kidx, s):
        """Gains (..., 3, nx) of the slots ``kidx``: ``K[kidx]``, or with corrections
        ``K[kidx] + sum_a s_a L_a[kidx]`` for a pair ``K = (table, L (sides, M, 3, nx))`` and
        the offsets ``s`` (sides, ...)."""
        if isinstance(K, tuple):
            out = K[0][kidx]
            for a in range(K[1].shape[0]):
                out = out + s[a][..., None, None] * K[1][a][kidx]
            return out
        return K[kidx]

    # ------------------------------------------------------------------ internal model
    def _quantities(self, P):
        K = self._table(P)
        ang, dip = self._response(K)
        return ang, dip, (self._map_norms(K) if self.map_orbits else None)

    def _exp(self, hZ, degree):
        """Degree-``degree`` Taylor polynomial of exp(hZ) (Horner)."""
        eye = self.jnp.eye(self.nx)
        E = eye
        for k in range(degree, 0, -1):
            E = eye + hZ / k @ E
        return E

    def orbit_maps(self, K):
        """One-orbit maps (W, nJ, nx, nx) [scaled states] of the scaled table K."""
        jax, jnp, c = self.jax, self.jnp, self._c
        F = c["wG"] @ self._at(K, c["wk"], c.get("ws"))                 # (spo, W, 3, nx)
        hZ = self.h * (c["A"][None, None] - jnp.einsum("jik,swkl->swjil", c["B"], F))
        E = self._exp(hZ, TAYLOR_DEGREE)

        def step(M, Es):
            return Es @ M, None
        M0 = jnp.broadcast_to(jnp.eye(self.nx), E.shape[1:])
        M, _ = jax.lax.scan(step, M0, E, unroll=8)
        return M

    def _map_norms(self, K):
        """``||M_i||_P`` (W, nJ) of the one-orbit maps in the metrics of :meth:`set_lyapunov`."""
        c = self._c
        N = c["wL"] @ self.orbit_maps(K) @ c["wLi"]
        return self.jnp.sqrt(self.jnp.linalg.eigvalsh(self.jnp.swapaxes(N, -1, -2) @ N)[..., -1])

    def _response(self, K):
        """Angles (S, ne, nJ, 3) and |dipole| of the scaled table K from x0."""
        jax, jnp, c, nx = self.jax, self.jnp, self._c, self.nx
        Ks = self._at(K, c["k"], c.get("s"))                            # (S, ne, 3, nx)
        F = c["G"] @ Ks                                                 # torque = -F x
        Fm = c["Cb"] @ Ks                                               # dipole = -Fm x
        hZ = c["hs"] * (c["A"][None, None] - jnp.einsum("jik,sekl->sejil", c["B"], F))
        E = self._exp(hZ, TAYLOR_DEGREE)                                # exp(hZ)
        eye = jnp.eye(nx)
        Ph = eye                                                        # (exp(hZ) - I)/(hZ)
        for k in range(TAYLOR_DEGREE + 1, 1, -1):
            Ph = eye + hZ / k @ Ph
        g = c["hs"][..., 0] * jnp.einsum("sejil,sejl->seji", Ph, c["bw"])

        def step(x, inp):
            Es, gs = inp
            x = jnp.einsum("ejil,ejl->eji", Es, x) + gs
            return x, x
        _, X = jax.lax.scan(step, c["x0"], (E, g), unroll=8)         # (S, ne, nJ, nx) ends
        Xs = jnp.concatenate([c["x0"][None], X[:-1]], 0)                # step starts
        dip = jnp.maximum(jnp.abs(jnp.einsum("seil,sejl->seji", Fm, X)),
                          jnp.abs(jnp.einsum("seil,sejl->seji", Fm, Xs)))
        return X[..., :3], dip

    def objective(self, P, p):
        """Log of the ``p``-norm of all ratios: a smooth upper bound of the log of their max."""
        jnp = self.jnp
        a_lim, e_lim, m_lim = self.limits
        ang, dip, mn = self._quantities(P)
        st = self.settle
        parts = [(ang[st:] / a_lim).ravel(), (ang[:st] / e_lim).ravel(), (dip / m_lim).ravel()]
        if mn is not None and self.map_limit is not None:
            parts.append((mn / self.map_limit).ravel())
        r = jnp.concatenate(parts)
        r2 = r ** 2 + 1e-30
        top = self.jax.lax.stop_gradient(jnp.max(r2))
        return 0.5 * jnp.log(top) + 0.5 / p * jnp.log(jnp.sum((r2 / top) ** p))

    def value_and_grad(self, p):
        """Jitted ``P -> (objective, gradient)`` at smoothing ``p``."""
        return self.jax.jit(self.jax.value_and_grad(lambda P: self.objective(P, p)))

    def metrics_of_parameters(self, P) -> dict:
        """Worst cases of the table of the parameters P (module notes)."""
        return self._metrics(self._quantities(self.jnp.asarray(P, dtype=float)))

    def metrics(self, K, L=None, Ln=None) -> dict:
        """Worst cases of any table K (M, 3, nx) [physical units] in the internal model (with
        cross-track corrections: and the corrections L, default none, and with two sides Ln
        where ``sigma < 0``, default L)."""
        K = np.asarray(K, dtype=float)
        if K.shape != self.K0.shape:
            raise InputError(f"K: expected a table of shape {self.K0.shape}, got {K.shape}", "K")
        Ks = self.jnp.asarray(K * self.scale)
        if self.cross_track:
            L = np.zeros_like(K) if L is None else np.asarray(L, dtype=float)
            Ls = np.stack([L, L if Ln is None else np.asarray(Ln, dtype=float)][:self.sides])
            Ks = (Ks, self.jnp.asarray(Ls * self.scale))
        return self._metrics((*self._response(Ks),
                              self._map_norms(Ks) if self.map_orbits else None))

    def _metrics(self, out) -> dict:
        ang, dip = (np.asarray(v) for v in out[:2])
        st = self.settle
        late = np.degrees(np.abs(ang[st:]).max(axis=(0, 1)))          # (nJ, 3)
        early = np.degrees(np.abs(ang[:st]).max(axis=(0, 1))).max(-1)  # (nJ,)
        peak = dip.max(axis=(0, 1, 3))                                  # (nJ,)
        a_lim, e_lim, m_lim = self.limits
        ratios = [late.max(-1) / math.degrees(a_lim), early / math.degrees(e_lim), peak / m_lim]
        extra = {}
        if out[2] is not None:
            mn = np.asarray(out[2]).max(axis=0)                         # (nJ,)
            extra = {"orbit_map_norm_per_inertia": mn.tolist()}
            if self.map_limit is not None:
                ratios.append(mn / self.map_limit)
        ratio = np.maximum.reduce(ratios)
        return {"worst_amplitude_deg": late.max(0).tolist(),
                "nominal_amplitude_deg": late[0].tolist(),
                "worst_early_deg": float(early.max()), "peak_dipole_Am2": float(peak.max()),
                "worst_ratio": float(ratio.max()), "ratio_per_inertia": ratio.tolist(), **extra}


def _lyapunov(problem, P) -> dict:
    """Set ``problem``'s map metrics to the CQLF of each inertia's one-orbit maps (internal
    model) of the parameters P; return those JSR bounds per inertia."""
    from .jsr import joint_spectral_radius_bounds
    M = np.asarray(problem.orbit_maps(problem._table(problem.jnp.asarray(P, dtype=float))))
    up, lo, Ps = [], [], []
    for j in range(M.shape[1]):
        b = joint_spectral_radius_bounds(M[:, j], lower_length=2, tol=1e-3)
        up.append(float(b.upper))
        lo.append(float(b.lower))
        # no CQLF found (e.g. unstable maps): the Euclidean norm of the scaled states
        Ps.append(np.eye(problem.nx) if b.P is None else np.asarray(b.P, dtype=float))
    problem.set_lyapunov(Ps)
    return {"upper": up, "lower": lo, "worst_upper": max(up), "worst_lower": max(lo)}


def tune_minimax_table(mission, design, *, inertias=None, epochs=3, orbits: float = 16,
                       settle_orbits: float = 3, angle_limit_deg: float = 0.8,
                       early_limit_deg: float = 4.0, dipole_limit_Am2: float = 350.0,
                       correction: str = "periodic", steps_per_orbit: int = 288,
                       active: int | None = 8, rounds: int = 3, stages=DEFAULT_STAGES,
                       orbit_map_limit: float | None = None, map_days: float = 1.0,
                       field=None, progress: bool = True) -> Design:
    """Tune a time-table gain for the worst response from ``x0`` along the field (module notes).

    Parameters
    ----------
    mission : Mission or str
        Its field is the one the table was made along (e.g.
        ``load_mission("goce", field="igrf")``).
    design : Design
        A time table (``schedule="time"``, e.g. :func:`~robustmag.design_periodic_lqr` on that
        mission).
    inertias : array_like (n, 3, 3), optional
        Default the nominal and the box vertices; the first is always in the problem.
    epochs : int or array_like
        Start epochs: ``k`` spread over a day, or offsets [s] from the field's epoch.
    orbits, settle_orbits : float
        Length of each response and the orbits after which ``angle_limit_deg`` applies.
    angle_limit_deg, early_limit_deg, dipole_limit_Am2 : float
        The goals of the ratios (module notes). Keep the dipole limit below the magnetorquer
        saturation: the internal model is unsaturated.
    correction : {"periodic", "table"}
        What is tuned (module notes).
    steps_per_orbit : int
        Steps per orbit of the internal model.
    active : int, sequence of int or None
        Inertias besides the first in the first round: the ``active`` worst of the start, or
        these indices into ``inertias`` (e.g. one per group of vertices that behave alike);
        None: all.
    rounds : int
        Active-set rounds (module notes).
    stages : sequence of (p, iterations)
        Smoothing stages of the max, per round.
    orbit_map_limit : float, optional
        Also a goal on the loop's stability: every one-orbit map ``M_i`` of the ``map_days``
        days of orbits from the field's epoch (the windows of
        :func:`~robustmag.joint_spectral_radius`) at every inertia of the problem has
        ``||M_i||_P / orbit_map_limit`` as a ratio, with ``P`` the common quadratic Lyapunov
        function of that inertia's maps at the start of the round (so the result's JSR upper
        bound in the internal model is at most that norm); ``info["internal_jsr"]`` records
        those bounds at every inertia before and after. None: no such goal.
    map_days : float
        Days of one-orbit maps (the JSR's span; the table must cover them).
    field : field object, optional
        The field of the responses; default the mission's (``[field] model``).
    progress : bool
        tqdm bar over the iterations (stderr).

    Returns
    -------
    Design
        The tuned table; ``info`` holds the worst cases over all ``inertias`` before and after,
        the rounds, the discretisation change and timings. Not a certificate.
    """
    mission = load_mission(mission)
    if not isinstance(design, Design):
        raise InputError(f"design: expected a Design (a time table, e.g. design_periodic_lqr on a "
                         f"mission with a non-periodic field), got {type(design).__name__}",
                         "design")
    if design.schedule != "time":
        raise InputError(f"design: expected a time table (schedule 'time'), got schedule "
                         f"{design.schedule!r}: tune a periodic gain with tune_minimax", "design")
    if correction not in ("periodic", "table"):
        raise InputError(f"correction: expected 'periodic' or 'table', got {correction!r}",
                         "correction")
    inertias = _inertias(mission, inertias)
    E = _epochs(epochs)
    orbits = _positive("orbits", orbits)
    settle = float(settle_orbits)
    if not (math.isfinite(settle) and 0 <= settle < orbits):
        raise InputError(f"settle_orbits: expected 0 <= settle_orbits < orbits ({orbits:g}), got "
                         f"{settle_orbits!r}", "settle_orbits")
    limits = dict(angle_limit_deg=_positive("angle_limit_deg", angle_limit_deg),
                  early_limit_deg=_positive("early_limit_deg", early_limit_deg),
                  dipole_limit_Am2=_positive("dipole_limit_Am2", dipole_limit_Am2))
    steps = _count("steps_per_orbit", steps_per_orbit, 8)
    n_in = len(inertias)
    chosen = None
    if active is None:
        act_n = n_in - 1
    elif isinstance(active, (int, np.integer)) and not isinstance(active, bool):
        act_n = min(_count("active", active, 0), n_in - 1)
    else:
        try:
            chosen = sorted({0, *(int(i) for i in active)})
        except (TypeError, ValueError):
            chosen = None
        if chosen is None or chosen[-1] >= n_in or chosen[0] < 0:
            raise InputError(f"active: expected a number of inertias or indices into inertias "
                             f"(0..{n_in - 1}), got {active!r}", "active")
        act_n = len(chosen) - 1
    rounds = _count("rounds", rounds)
    stages = _stages(stages)
    map_limit = (None if orbit_map_limit is None
                 else _positive("orbit_map_limit", orbit_map_limit))
    map_days = _positive("map_days", map_days)
    n_maps = int(math.floor(map_days * DAY_S / mission.orbit.period_s * (1 + 1e-12)))
    if map_limit is None:
        n_maps = 0
    elif n_maps < 1:
        raise InputError(f"map_days: expected at least one orbit "
                         f"({mission.orbit.period_s / DAY_S:.4g} days), got {map_days:g}",
                         "map_days")
    common = dict(epochs_s=E, orbits=orbits, settle_orbits=settle, correction=correction,
                  field=field, map_limit=map_limit, map_orbits=n_maps, **limits)

    t0 = time.perf_counter()
    full = TableMinimaxProblem(mission, design, inertias=inertias, steps_per_orbit=steps,
                               **common)
    P = np.zeros(full.npar)
    jsr_before = _lyapunov(full, P) if n_maps else None
    before = full.metrics_of_parameters(P)
    ratio = np.asarray(before["ratio_per_inertia"])
    order = [int(i) for i in np.argsort(-ratio[1:]) + 1]
    act = chosen if chosen is not None else sorted({0, *order[:act_n]})
    history = []
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=rounds * sum(it for _, it in stages), desc="minimax table", leave=False,
                   disable=None)
    for rnd in range(rounds):
        converged = True
        sub = TableMinimaxProblem(mission, design, inertias=inertias[act], steps_per_orbit=steps,
                                  **common)
        if n_maps:
            if rnd:
                _lyapunov(full, P)                   # the round's P: the CQLF of its start
            sub.set_lyapunov(full.lyapunov[act])
        for p, iters in stages:
            if iters == 0:
                continue
            res = _lbfgs(sub.value_and_grad(p), sub.jnp, P, iters, bar,
                         "tune_minimax_table: the optimiser left the finite range (start from a "
                         "table whose loop is stable)")
            P = res.x
            converged = converged and bool(res.success)
            history.append({"round": rnd, "inertias": list(act), "p": p,
                            "iterations": int(res.nit), "evaluations": int(res.nfev),
                            "objective": float(res.fun), "message": str(res.message)})
        ratio = np.asarray(full.metrics_of_parameters(P)["ratio_per_inertia"])
        new = [i for i in np.argsort(-ratio) if i not in act and ratio[i] > ratio[act].max()][:4]
        if not new and converged:
            break                  # converged on the active set, and no inertia outside is worse
        act = sorted({*act, *(int(i) for i in new)})
    if bar is not None:
        bar.close()
    Kt = full.gain(P)
    jsr_after = _lyapunov(full, P) if n_maps else None
    after = full.metrics_of_parameters(P)
    fine = TableMinimaxProblem(mission, design, inertias=inertias,
                               steps_per_orbit=2 * full.steps_per_orbit,
                               **dict(common, map_orbits=0)).metrics_of_parameters(P)
    change = {"amplitude_deg": float(np.max(np.abs(np.subtract(fine["worst_amplitude_deg"],
                                                               after["worst_amplitude_deg"])))),
              "peak_dipole_Am2": abs(fine["peak_dipole_Am2"] - after["peak_dipole_Am2"])}
    kind = _tuned_kind(design)
    parameters = {"field": design.parameters.get("field"),
                  "tuned_from": {"kind": design.kind, "label": getattr(design, "label", ""),
                                 "parameters": design.parameters},
                  "inertias": inertias.tolist(), "epochs_s": E.tolist(), "orbits": orbits,
                  "settle_orbits": settle, "correction": correction,
                  "steps_per_orbit": full.steps_per_orbit,
                  "active": act_n if chosen is None else chosen, "rounds": rounds,
                  "stages": [list(s) for s in stages], "orbit_map_limit": map_limit,
                  "map_days": map_days, **limits}
    info = {"method": "minimax tuning of a time table (goal attainment along the field, L-BFGS, "
                      "jax gradients)",
            "before": before, "after": after, "rounds": history,
            "internal_jsr": None if not n_maps else {
                "orbits": n_maps, "before": jsr_before, "after": jsr_after,
                "note": "bounds on the internal model's one-orbit maps (Taylor steps), not a "
                        "certificate: use joint_spectral_radius"},
            "discretisation_change": change, "seconds": time.perf_counter() - t0,
            "certified": False}
    return replace(design, K=Kt, kind=kind, parameters=parameters, info=info)
