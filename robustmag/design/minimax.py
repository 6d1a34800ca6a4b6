"""Minimax tuning of a periodic gain: the worst case over inertias and fields, by gradient.

The LQR and LMI designs optimise a surrogate (a quadratic cost at one inertia, a Lyapunov
bound); the quantities a mission is judged on are the worst periodic steady-state angles over
the inertia box, the peak dipole and the Floquet multipliers. This module tunes all the entries
of a periodic gain ``K_k`` (``N`` phases x 3 x ``nx``) to make those worst cases small directly:
a goal-attainment problem

    minimise  max_r  q_r(K) / limit_r,

the ratios being every |angle| of the exact periodic steady state (residual dipole and holding
torque, :func:`~robustmag.simulation.linear.steady_state`'s problem) at every inertia and field
over ``angle_limit_deg``, every dipole component of the steady state and of the response from
the mission's ``x0`` over ``dipole_limit_Am2``, the nominal roll and yaw over
``nominal_limit_deg`` and every spectral radius over ``rho_limit``. The max is smoothed by the
``p``-norm of the ratios (``p`` raised stage by stage, ``stages``), minimised by L-BFGS with
exact gradients from ``jax`` (reverse mode through the one-orbit maps; an optional dependency:
``pip install "robustmag[minimax]"``).

The internal model is the linear periodic loop of
:class:`~robustmag.model.loop.PeriodicLoop` in dipole fields of the mission's strength at the
inclinations ``field_xi_deg`` (a field-phase schedule makes the node offset irrelevant), each
phase split into equal steps (``steps_per_orbit`` rounded up to a multiple of the phases) whose maps are the degree-5 Taylor polynomial of the
exact step exponential. The result records the worst cases of the internal model and how much
they change with twice the steps (``info["discretisation_change"]``); it is *not* a
certificate: certify the returned design (:func:`~robustmag.certify`) and check its steady
state and simulations on models it was not tuned on (the nonlinear plant, a real field) before
using it. The problem is not convex: the result is a local optimum from the starting design.

Along a real field (``along=``): a field-phase gain tuned in dipole fields alone can lean on
their geometry (a fixed inclination, the dipole's phase) and lose the attitude in the real
field. With ``along``, the linear loop's responses from ``x0`` along that field (IGRF-14 along
the mission's orbit, from ``epochs`` start times, ``orbits`` orbits each, the gain's phase read
from the field at each step) add the ratios of :func:`~robustmag.tune_minimax_table`: every
|angle| after ``settle_orbits`` over ``angle_limit_deg``, before over ``early_limit_deg``, every
dipole component over ``dipole_limit_Am2``, and with ``orbit_map_limit`` the norms of the
one-orbit maps along the field (the responses from one ``x0`` are not the loop's stability:
tuned on them alone, some orbit's map of the day can come to grow). The objective is the log of
the ``p``-norm of the ratios of both models; one gain meets the dipole's periodic goals and the
real field's. With ``cross_track=True`` the parameters also hold cross-track corrections
``L_k`` of the phase gains (``Design.cross_track_gains``; the gain ``K_k + sigma(t) L_k``,
``sigma`` the field's orbit-averaged cross-track offset from the mission's dipole,
:func:`~robustmag.model.field.cross_track_offset`): 0 in the dipole problem, they shape the
responses along the real field only (docs/model.md, "Cross-track corrections").
Theory and measurements: docs/designs.md ("Minimax tuning").
"""

from __future__ import annotations

import math
import time
from dataclasses import replace

import numpy as np

from .. import validate
from ..errors import InputError
from ..mission import load_mission
from ..model.allocation import weighted_projection
from ..model.field import DipoleField, cross_track_offset
from ..model.loop import PeriodicLoop, skew
from .common import Design
from .minimax_family import (correction_sides, corrections_parameters, family_settings,
                             initial_corrections, side_offsets)
from .minimax_lbfgs import _lbfgs

#: Default smoothing stages ``(p, iterations)`` of the max.
DEFAULT_STAGES = ((16, 100), (64, 100))
TAYLOR_DEGREE = 5
ANGLE_AXES = ("roll", "pitch", "yaw")


def _jax():
    try:
        import jax
    except ImportError:     # pragma: no cover - exercised where jax is missing
        raise InputError("tune_minimax needs the optional dependency jax: pip install "
                         "\"robustmag[minimax]\" (or pip install jax)", "jax") from None
    jax.config.update("jax_enable_x64", True)
    return jax, jax.numpy


def _positive(name, value):
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{name}: expected a positive number, got {value!r}", name) from None
    if not (math.isfinite(v) and v > 0):
        raise InputError(f"{name}: expected a positive number, got {value!r}", name)
    return v


def _count(name, value, low=1):
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < low:
        raise InputError(f"{name}: expected an integer >= {low}, got {value!r}", name)
    return int(value)


def _stages(stages):
    msg = "stages: expected a sequence of (p >= 2, iterations >= 0) pairs, got"
    try:
        out = tuple((float(p), int(it)) for p, it in stages)
    except (TypeError, ValueError):
        raise InputError(f"{msg} {stages!r}", "stages") from None
    if not out or any(not (p >= 2 and math.isfinite(p)) or it < 0 for p, it in out):
        raise InputError(f"{msg} {stages!r}", "stages")
    return out


def _inertias(mission, inertias) -> np.ndarray:
    """The problem's inertias (n, 3, 3): default the nominal one and the box vertices."""
    if inertias is None:
        box = mission.spacecraft.inertia_box
        inertias = np.concatenate([mission.spacecraft.inertia_kgm2[None], box.vertices()])
    inertias = np.asarray(inertias, dtype=float)
    if inertias.ndim != 3 or inertias.shape[1:] != (3, 3) or not np.all(np.isfinite(inertias)):
        raise InputError(f"inertias: expected an array (n, 3, 3) of inertias [kg m^2], got shape "
                         f"{inertias.shape}", "inertias")
    return inertias


def _tuned_kind(design) -> str:
    """Kind of a tuned design: ``"<kind>+tuned"`` for the LQR and LMI families."""
    return {"periodic-lqr": "periodic-lqr+tuned", "lmi": "lmi+tuned"}.get(
        design.kind, design.kind if design.kind.endswith("+tuned") else "custom")


class MinimaxProblem:
    """The goal-attainment problem of :func:`tune_minimax` (its internal model, module notes).

    ``metrics(K)`` returns the worst cases of a gain (N, 3, nx) in the internal model;
    ``objective(P, p)`` / ``value_and_grad(p)`` work on the scaled parameters ``P``
    (``K = K0 + P * column_scale``, rates in units of the orbit rate).
    """

    def __init__(self, mission, design, *, inertias, field_xi_deg, angle_limit_deg,
                 dipole_limit_Am2, nominal_limit_deg, rho_limit, steps_per_orbit,
                 transient_orbits, transient_starts=1, x0_dipole_every_step=False,
                 family_xi_deg=(), family_rho_limit=None, family_angle_limit_deg=None,
                 cross_track_xi_deg=None, cross_track_sides=1, correction_scale=1.0):
        jax, jnp = _jax()
        self.jax, self.jnp = jax, jnp
        self.mission, self.design = mission, design
        self.inertias = inertias
        self.xi_main = tuple(float(x) for x in field_xi_deg)
        self.xi_family = tuple(float(x) for x in family_xi_deg)
        self.xi = self.xi_main + self.xi_family
        loop = PeriodicLoop(mission, design, inertias=inertias)
        self.N, self.nx, self.T = loop.phases, loop.nx, loop.period_s
        self.nJ, self.nf = len(inertias), len(self.xi)
        self.n = self.nf * self.nJ
        self.n_main = len(self.xi_main) * self.nJ      # systems of the main fields come first
        # cross-track corrections K_k + sigma L_k, sigma = cot xi - cot xi0 in a dipole field
        self.cross_track = cross_track_xi_deg is not None
        self.xi0 = None if cross_track_xi_deg is None else float(cross_track_xi_deg)
        self.ng = self.N * 3 * self.nx
        self.sides = int(cross_track_sides) if self.cross_track else 0
        self.npar = (1 + self.sides) * self.ng
        sig = np.zeros(self.nf)
        if self.cross_track:
            sig = np.array([cross_track_offset(DipoleField(1.0, 1.0, x), 0.0, self.xi0,
                                               design.mirror_xi_deg) for x in self.xi],
                           dtype=float)
        self.sigma = sig
        self.per = -(-int(steps_per_orbit) // self.N)
        self.S = self.N * self.per
        self.h = self.T / self.S
        tm = (np.arange(self.S) + 0.5) * self.h
        f0 = DipoleField.from_mission(mission)
        G, Cb, kidx, bw = [], [], [], []
        for xi in self.xi:
            lp = PeriodicLoop(mission, design, inertias=inertias,
                              field=DipoleField(f0.rate_rad_s, f0.strength_T, xi, f0.eta_deg))
            b = lp.field(tm)
            if design.gain_input == "torque":
                G.append(weighted_projection(lp.q, b))          # torque of the command
                # dipole of the command: b x T / |b|^2
                Cb.append(skew(b) / np.einsum("si,si->s", b, b)[:, None, None] @ G[-1])
            else:        # dipole gain: torque = m x b = -[b]x m, the dipole is the command
                G.append(-skew(b))
                Cb.append(np.broadcast_to(np.eye(3), (self.S, 3, 3)))
            kidx.append(lp.phase_index(tm))
            bw.append(np.einsum("nij,nsj->nsi", lp.B, lp.disturbance_torque(tm)))
        w0 = mission.orbit.rate_rad_s
        sc = np.ones(self.nx)
        sc[3:6] = w0
        self.scale = sc
        A = np.concatenate([loop.A] * self.nf, 0) / sc[None, :, None] * sc[None, None, :]
        B = np.concatenate([loop.B] * self.nf, 0) / sc[None, :, None]
        self.fid = np.repeat(np.arange(self.nf), self.nJ)
        K = np.asarray(design.K, dtype=float)
        self.K0 = K * sc                                            # gain on the scaled state
        self.colscale = np.sqrt(np.mean(self.K0 ** 2, axis=(0, 1))) + 1e-30
        self.lscale = self.colscale * float(correction_scale)      # the corrections' parameters
        x0 = np.zeros(self.nx)
        x0[:6] = mission.x0
        self.limits = (math.radians(angle_limit_deg), float(dipole_limit_Am2),
                       math.radians(nominal_limit_deg), float(rho_limit))
        self.family_limits = (
            None if family_rho_limit is None else float(family_rho_limit),
            None if family_angle_limit_deg is None else math.radians(family_angle_limit_deg))
        self.ntr = transient_orbits
        self.nstarts = transient_starts
        self.x0_every = bool(x0_dipole_every_step)
        j = jnp.asarray
        self._c = dict(A=j(A), B=j(B), G=j(np.stack(G)), Cb=j(np.stack(Cb)),
                       kidx=j(np.stack(kidx)), fid=j(self.fid), bw=j(np.concatenate(bw, 0) / sc),
                       K0=j(self.K0), cs=j(self.colscale), x0=j(x0 / sc))
        if self.cross_track:          # corrections (sides, N, 3, nx), offsets (sides, nf)
            self.L0 = initial_corrections(design, self.sides, self.K0.shape, sc)
            self._c.update(L0=j(self.L0), sig=j(side_offsets(sig, self.sides)),
                           ls=j(self.lscale))

    # ------------------------------------------------------------------ internal model
    def gain(self, P) -> np.ndarray:
        """The gain (N, 3, nx) in physical units of the parameters P."""
        P = np.asarray(P, dtype=float)[:self.ng].reshape(self.N, 3, self.nx)
        return (self.K0 + P * self.colscale) / self.scale

    def corrections(self, P, side: int = 0) -> np.ndarray:
        """The cross-track corrections (N, 3, nx) in physical units of the parameters P (side
        1: those where ``sigma < 0``, with two sides)."""
        P = np.asarray(P, dtype=float)[self.ng:].reshape(self.L0.shape)
        return (self.L0[side] + P[side] * self.lscale) / self.scale

    def parameters(self, K, L=None, Ln=None) -> np.ndarray:
        """Inverse of :meth:`gain` (with cross-track corrections: of all)."""
        p = ((np.asarray(K, dtype=float) * self.scale - self.K0) / self.colscale).ravel()
        if not self.cross_track:
            return p
        return np.concatenate([p, corrections_parameters(L, Ln, self.L0, self.scale,
                                                         self.lscale)])

    def _quantities(self, P):
        jax, jnp, c = self.jax, self.jnp, self._c
        n, nx, S = self.n, self.nx, self.S
        K = c["K0"] + P[:self.ng].reshape(self.N, 3, nx) * c["cs"]
        Kt = K[c["kidx"]]                                       # (nf, S, 3, nx)
        if self.cross_track:
            L = c["L0"] + P[self.ng:].reshape(self.L0.shape) * c["ls"]
            Kt = Kt + jnp.einsum("af,afsij->fsij", c["sig"], L[:, c["kidx"]])
        F = jnp.einsum("fsij,fsjk->fsik", c["G"], Kt)[c["fid"]]          # torque = -F x
        Fm = jnp.einsum("fsij,fsjk->fsik", c["Cb"], Kt)[c["fid"]]        # dipole = -Fm x
        Z = jnp.zeros((n, S, nx + 1, nx + 1))
        Z = Z.at[:, :, :nx, :nx].set(c["A"][:, None] - jnp.einsum("nij,nsjk->nsik", c["B"], F))
        Z = Z.at[:, :, :nx, nx].set(c["bw"])
        hZ = self.h * Z
        eye = jnp.eye(nx + 1)
        E = eye
        for k in range(TAYLOR_DEGREE, 0, -1):                 # Horner: I + hZ (I + hZ/2 (...))
            E = eye + hZ / k @ E
        E = jnp.swapaxes(E, 0, 1)                               # (S, n, nx+1, nx+1)

        def prod(Mc, Es):
            return Es @ Mc, None
        Mon, _ = jax.lax.scan(prod, jnp.broadcast_to(eye, (n, nx + 1, nx + 1)), E)
        M, aff = Mon[:, :nx, :nx], Mon[:, :nx, nx]
        xp = jnp.linalg.solve(jnp.eye(nx)[None] - M, aff[..., None])[..., 0]

        def step(x, Es):
            x = jnp.einsum("nij,nj->ni", Es[:, :nx, :nx], x) + Es[:, :nx, nx]
            return x, x
        _, X = jax.lax.scan(step, xp, E)                        # steady states at step ends
        nm = self.n_main              # dipoles and transients: the main fields' systems
        Xm, Em = X[:, :nm], E[:, :nm]
        starts = [jnp.concatenate([Xm[-1:], Xm[:-1]], 0), Xm]   # ... and step starts
        for k in range(self.nstarts if self.ntr else 0):
            s0 = k * S // self.nstarts                          # start at step s0 of the orbit
            Ek = jnp.roll(Em, -s0, axis=0)
            x = jnp.broadcast_to(c["x0"], (nm, nx))
            for _ in range(self.ntr):
                x_end = x
                x, Xt = jax.lax.scan(step, x, Ek)
                # back to the step order of the orbit (Fm is indexed by step)
                starts.append(jnp.roll(jnp.concatenate([x_end[None], Xt[:-1]], 0), s0, axis=0))
                starts.append(jnp.roll(Xt, s0, axis=0))
        if self.x0_every and self.ntr:   # x0 at every step: the first instant from any start
            starts.append(jnp.broadcast_to(c["x0"], (S, nm, nx)))
        Xall = jnp.stack(starts)                                # (k, S, nm, nx)
        dip = -jnp.einsum("nsij,ksnj->ksni", Fm[:nm], Xall)
        rho = jnp.max(jnp.abs(jnp.linalg.eigvals(M)), axis=1)
        return X[:, :, :3], dip, rho

    def objective(self, P, p):
        """Log of the ``p``-norm of all ratios (module notes); a smooth upper bound of the log
        of their max."""
        jnp = self.jnp
        a_lim, m_lim, n_lim, r_lim = self.limits
        ang, dip, rho = self._quantities(P)
        nm = self.n_main
        nominal = ang[:, :nm:self.nJ][:, :, jnp.array([0, 2])]   # inertia 0 of every field
        parts = [(ang[:, :nm] / a_lim).ravel(), (dip / m_lim).ravel(),
                 (nominal / n_lim).ravel(), rho[:nm] / r_lim]
        fr, fa = self.family_limits
        if nm < self.n:
            if fr is not None:
                parts.append(rho[nm:] / fr)
            if fa is not None:
                parts.append((ang[:, nm:] / fa).ravel())
        r = jnp.concatenate(parts)
        r2 = r ** 2 + 1e-30
        top = self.jax.lax.stop_gradient(jnp.max(r2))
        return 0.5 * jnp.log(top) + 0.5 / p * jnp.log(jnp.sum((r2 / top) ** p))

    def value_and_grad(self, p):
        """Jitted ``P -> (objective, gradient)`` at smoothing ``p``."""
        return self.jax.jit(self.jax.value_and_grad(lambda P: self.objective(P, p)))

    def metrics(self, K, L=None, Ln=None) -> dict:
        """Worst cases of a gain K (N, 3, nx) (with cross-track corrections L, and Ln where
        ``sigma < 0``) in the internal model (module notes); the family fields' apart."""
        ang, dip, rho = (np.asarray(v) for v in self._quantities(self.jnp.asarray(
            self.parameters(K, L, Ln) if self.cross_track else self.parameters(K))))
        amp = np.degrees(np.abs(ang).max(0))                       # (n, 3)
        a_lim, m_lim, n_lim, r_lim = self.limits
        nm = self.n_main
        nominal = amp[:nm:self.nJ]
        ratio = max(amp[:nm].max() / math.degrees(a_lim), float(np.abs(dip).max()) / m_lim,
                    nominal[:, [0, 2]].max() / math.degrees(n_lim),
                    float(rho[:nm].max()) / r_lim)
        out = {"worst_amplitude_deg": amp[:nm].max(0).tolist(),
               "nominal_amplitude_deg": nominal.max(0).tolist(),
               "peak_dipole_Am2": float(np.abs(dip).max()),
               "worst_rho": float(rho[:nm].max()), "nominal_rho": float(rho[:nm:self.nJ].max()),
               "per_field_worst_deg": [amp[f * self.nJ:(f + 1) * self.nJ].max(0).tolist()
                                       for f in range(len(self.xi_main))]}
        if nm < self.n:
            fr, fa = self.family_limits
            fam = [slice(nm + f * self.nJ, nm + (f + 1) * self.nJ)
                   for f in range(len(self.xi_family))]
            out["family"] = {"xi_deg": list(self.xi_family),
                             "sigma": self.sigma[len(self.xi_main):].tolist(),
                             "worst_rho": [float(rho[s].max()) for s in fam],
                             "worst_amplitude_deg": [amp[s].max(0).tolist() for s in fam]}
            if fr is not None:
                ratio = max(ratio, float(rho[nm:].max()) / fr)
            if fa is not None:
                ratio = max(ratio, amp[nm:].max() / math.degrees(fa))
        out["worst_ratio"] = float(ratio)
        return out


def tune_minimax(mission, design, *, inertias=None, field_xi_deg=None,
                 angle_limit_deg: float = 0.7, dipole_limit_Am2: float = 45.0,
                 nominal_limit_deg: float = 0.1, rho_limit: float = 0.5,
                 steps_per_orbit: int = 576, transient_orbits: int = 1,
                 transient_starts: int = 1, x0_dipole_every_step: bool = False,
                 stages=DEFAULT_STAGES, along=None, along_goals=None,
                 cross_track=False, family_xi_deg=None, family_goals=None,
                 correction_scale: float = 1.0, progress: bool = True) -> Design:
    """Tune every entry of a periodic gain for the worst case (module notes).

    Parameters
    ----------
    mission : Mission or str
    design : Design
        Starting design: periodic (N phases), ``schedule`` ``"orbit"`` or ``"field"``, any gain
        input and integral states (e.g. :func:`~robustmag.design_periodic_lqr`).
    inertias : array_like (n, 3, 3), optional
        Inertias of the problem; default the nominal and the box vertices. The first is the
        "nominal" one of ``nominal_limit_deg``.
    field_xi_deg : sequence of float, optional
        Inclinations [deg] of the dipole fields of the problem; default the mission's.
    angle_limit_deg, dipole_limit_Am2, nominal_limit_deg, rho_limit : float
        The goals of the ratios: worst steady |angle|, dipole component (steady and from x0),
        nominal roll and yaw, spectral radius.
    steps_per_orbit : int
        Steps per orbit of the internal model (rounded up to a multiple of the phases).
    transient_orbits : int
        Orbits of the response from the mission's x0 whose dipoles count (0: none).
    transient_starts : int
        Start phases of that response, equally spaced over the orbit from the ascending node
        (1: the node only; a gain tuned for one start can be aggressive at the others).
    x0_dipole_every_step : bool
        Also the dipole of the command at ``x0`` at every step of the orbit (with
        ``transient_orbits`` > 0): the first instant of the response from any start phase,
        where its peak dipole usually is. Cheap; a few ``transient_starts`` sample the whole
        orbit's start phases only coarsely, and the gain can peak between them.
    stages : sequence of (p, iterations)
        Smoothing stages of the max (L-BFGS iterations at each ``p``).
    along : {"igrf", "tilted-dipole"} or field object, optional
        Also a real field the gain must fly in: the responses of the loop from ``x0`` along it
        (the mission's orbit from its epoch; a name is the mission's field of that model) join
        the goals with :func:`~robustmag.tune_minimax_table`'s ratios (module notes, "Along a
        real field"). Needs ``schedule="field"``: a gain on the orbit phase assumes the
        dipole's phase.
    along_goals : dict, optional
        Settings of those responses (defaults :data:`ALONG_GOALS`): ``epochs`` (a number over a
        day, or offsets [s] from the field's epoch), ``orbits``, ``settle_orbits``,
        ``angle_limit_deg`` (after ``settle_orbits``), ``early_limit_deg`` (before),
        ``dipole_limit_Am2``, ``steps_per_orbit``, ``inertias`` (indices into ``inertias``,
        the first always among them; None: all of them), and ``orbit_map_limit`` / ``map_days``: the goal on the one-orbit
        maps of ``map_days`` days along the field (as in
        :func:`~robustmag.tune_minimax_table`, each stage's metric the common quadratic
        Lyapunov function of every inertia's maps at the stage's start; None: no such goal).
    cross_track : {False, True, "two-sided"}
        Also tune cross-track corrections ``L_k`` of the phase gains (``Design.cross_track_gains``,
        the gain ``K_k + sigma(t) L_k``; :func:`~robustmag.model.field.cross_track_offset`,
        reference inclination the mission's), from zero; a design that has them keeps tuning
        them. ``"two-sided"``: also corrections of their own where ``sigma < 0``
        (``Design.cross_track_gains_negative``), from the one-sided ones (the same gain).
        They act along the real field only (``along`` needed): in the problem's dipole
        fields, which must then have the reference inclination, ``sigma = 0``.
    family_xi_deg : sequence of float, optional
        Inclinations [deg] of more dipole fields, the **field family** a real field sweeps
        (e.g. :func:`~robustmag.field_family`'s range): at every inertia their goals are
        ``family_goals`` only (no dipole, transient or nominal goal). With cross-track
        corrections they act there (``sigma = cot xi - cot xi0``) and are tuned in the
        dipole problem too. Needs ``schedule="field"``.
    family_goals : dict, optional
        Goals in the family fields (defaults
        :data:`~robustmag.design.minimax_family.FAMILY_GOALS`): ``rho_limit`` on every
        spectral radius, ``angle_limit_deg`` on every steady |angle| (None: no such goal).
    correction_scale : float
        With ``cross_track``: the corrections' parameters in units of this times the phase
        gains' (the rms of each gain column; default 1). The offset ``sigma`` is about 0.1, so a
        unit step of a correction moves the gain about 10 times less than one of a phase gain:
        ``1 / max |sigma|`` gives them the same lever where the offset is largest.
    progress : bool
        tqdm bar over the iterations (stderr).

    Returns
    -------
    Design
        The tuned gain; ``info`` holds the internal model's worst cases before and after, the
        objective per stage, the discretisation change and timings (with ``along``: also
        ``info["along"]``, the responses' worst cases before and after at the chosen inertias
        and after at all of them). Not certified: certify it, and run the nonlinear Monte Carlo
        in that field.
    """
    mission = load_mission(mission)
    if not isinstance(design, Design):
        raise InputError(f"design: expected a Design (e.g. design_periodic_lqr(...)), got "
                         f"{type(design).__name__}", "design")
    K = np.asarray(design.K, dtype=float)
    if K.ndim != 3 or K.shape[0] < 2:
        raise InputError(f"design: expected a periodic design (gains of shape (N, 3, nx), N >= 2), "
                         f"got gains of shape {K.shape}", "design")
    if design.schedule not in ("orbit", "field"):
        raise InputError(f"design: expected schedule 'orbit' or 'field' (a periodic gain), got "
                         f"{design.schedule!r}: tune a time table with tune_minimax_table", "design")
    inertias = _inertias(mission, inertias)
    if field_xi_deg is None:
        field_xi_deg = (mission.orbit.xi_deg,)
    try:
        xi = [float(x) for x in np.atleast_1d(field_xi_deg)]
    except (TypeError, ValueError):
        raise InputError(f"field_xi_deg: expected inclinations [deg], got {field_xi_deg!r}",
                         "field_xi_deg") from None
    if not xi or not all(math.isfinite(x) for x in xi):
        raise InputError(f"field_xi_deg: expected finite inclinations [deg], got {field_xi_deg!r}",
                         "field_xi_deg")
    if design.schedule == "orbit" and len(xi) > 1:
        raise InputError("field_xi_deg: several fields need a field-phase schedule (schedule="
                         "'field'): an orbit-phase gain assumes one field", "field_xi_deg")
    limits = dict(angle_limit_deg=_positive("angle_limit_deg", angle_limit_deg),
                  dipole_limit_Am2=_positive("dipole_limit_Am2", dipole_limit_Am2),
                  nominal_limit_deg=_positive("nominal_limit_deg", nominal_limit_deg),
                  rho_limit=_positive("rho_limit", rho_limit))
    steps = _count("steps_per_orbit", steps_per_orbit)
    ntr = _count("transient_orbits", transient_orbits, 0)
    nst = _count("transient_starts", transient_starts)
    tr = dict(transient_orbits=ntr, transient_starts=nst,
              x0_dipole_every_step=validate.boolean(x0_dipole_every_step,
                                                    "x0_dipole_every_step"))
    stages = _stages(stages)

    al = None if along is None else _along_settings(mission, design, inertias, along,
                                                     along_goals)
    sides = correction_sides(design, cross_track)
    xt = sides > 0
    if xt:
        if al is None:
            raise InputError("cross_track: the corrections act only along a real field (in the "
                             "reference dipole the cross-track offset is 0): pass along=",
                             "cross_track")
        xi0 = (design.cross_track_xi_deg if design.cross_track_gains is not None
               else mission.orbit.xi_deg)
        if any(x != xi0 for x in xi):
            raise InputError(f"field_xi_deg: with cross-track corrections the dipole fields must "
                             f"have their reference inclination {xi0:g} deg (where they do not "
                             f"act), got {xi}", "field_xi_deg")
        al["cross_track"] = True if sides == 1 else "two-sided"

    lsc = _positive("correction_scale", correction_scale)
    if lsc != 1.0 and not xt:
        raise InputError(f"correction_scale: scales the cross-track corrections' parameters; "
                         f"got {correction_scale!r} without them: pass cross_track=True or "
                         f"'two-sided'", "correction_scale")

    fam = family_settings(design, family_xi_deg, family_goals)
    if fam:
        tr.update(fam)
        if xt:
            tr.update(cross_track_xi_deg=xi0, cross_track_sides=sides)
    t0 = time.perf_counter()
    prob = MinimaxProblem(mission, design, inertias=inertias, field_xi_deg=xi,
                          steps_per_orbit=steps, correction_scale=lsc, **tr, **limits)
    Lc0 = (design.cross_track_gains, design.cross_track_gains_negative)
    before = prob.metrics(K, *Lc0)                       # L read only if the problem has them
    n_gain = prob.npar                  # with corrections in the family: [gains, corrections]
    P = np.zeros(n_gain)
    fld_prob = None
    if al is not None:
        fld_prob = _along_problem(mission, design, inertias[al["inertias"]], al, maps=True,
                                  correction_scale=lsc)
        along_before = fld_prob.metrics(K, *Lc0)
        P = np.zeros(fld_prob.npar)              # with corrections: [phase gains, corrections]
        jsr = []
        # one parameter vector: both problems scale the gain in the same way
        if not (np.allclose(fld_prob.K0, prob.K0) and np.allclose(fld_prob.colscale,
                                                                    prob.colscale)
                and (not prob.cross_track or np.allclose(fld_prob._c["ls"], prob.lscale))):
            raise RuntimeError("tune_minimax: the two internal models scale the gain "
                               "differently")
    history = []
    bar = None
    if progress:
        from tqdm import tqdm
        bar = tqdm(total=sum(it for _, it in stages), desc="minimax", leave=False, disable=None)
    for p, iters in stages:
        if iters == 0:
            continue
        if fld_prob is not None and al["map_orbits"]:
            # each stage's metric: the CQLF of every inertia's one-orbit maps at its start
            from .minimax_table import _lyapunov
            jsr.append(_lyapunov(fld_prob, P))
        vg = prob.value_and_grad(p) if fld_prob is None else _joint_value_and_grad(
            prob, fld_prob, p, n_gain)
        res = _lbfgs(vg, prob.jnp, P, iters, bar,
                     "tune_minimax: the optimiser left the finite range (start from a stable "
                     "design)")
        P = res.x
        history.append({"p": p, "iterations": int(res.nit), "objective": float(res.fun),
                        "message": str(res.message)})
    if bar is not None:
        bar.close()
    Kt = prob.gain(P[:n_gain])
    Lc = ((fld_prob.corrections(P), fld_prob.corrections(P, 1) if sides == 2 else None)
          if xt else (None, None))
    if prob.cross_track and not all(np.allclose(prob.corrections(P, i), Lc[i], rtol=1e-12, atol=0)
                                    for i in range(sides)):
        raise RuntimeError("tune_minimax: the two internal models read the corrections "
                           "differently")
    after = prob.metrics(Kt, *Lc)
    fine = MinimaxProblem(mission, design, inertias=inertias, field_xi_deg=xi,
                          steps_per_orbit=2 * prob.S, **tr, **limits).metrics(Kt, *Lc)
    change = {"amplitude_deg": float(np.max(np.abs(np.subtract(fine["worst_amplitude_deg"],
                                                               after["worst_amplitude_deg"])))),
              "peak_dipole_Am2": abs(fine["peak_dipole_Am2"] - after["peak_dipole_Am2"]),
              "rho": abs(fine["worst_rho"] - after["worst_rho"])}
    if fam:
        change["family_rho"] = float(np.max(np.abs(np.subtract(
            fine["family"]["worst_rho"], after["family"]["worst_rho"]))))
        change["family_amplitude_deg"] = float(np.max(np.abs(np.subtract(
            fine["family"]["worst_amplitude_deg"], after["family"]["worst_amplitude_deg"]))))
    kind = _tuned_kind(design)
    parameters = {"tuned_from": {"kind": design.kind, "label": getattr(design, "label", ""),
                                 "parameters": design.parameters},
                  "field_xi_deg": xi, "inertias": inertias.tolist(), "steps_per_orbit": prob.S,
                  **{k: v for k, v in tr.items()
                     if k not in ("cross_track_xi_deg", "cross_track_sides")},
                  "stages": [list(s) for s in stages], **limits,
                  **({"correction_scale": lsc} if xt else {})}
    info = {"method": "minimax tuning (goal attainment, L-BFGS, jax gradients)",
            "before": before, "after": after, "stages": history,
            "discretisation_change": change, "certified": False}
    if al is not None:
        parameters["along"] = {k: v for k, v in al.items() if k != "field_object"}
        info["along"] = _along_results(mission, design, inertias, al, fld_prob, along_before,
                                       Kt, Lc)
        if al["map_orbits"]:
            from .minimax_table import _lyapunov
            info["along"]["internal_jsr"] = {
                "orbits": al["map_orbits"], "stages": jsr, "after": _lyapunov(fld_prob, P),
                "note": "bounds on the internal model's one-orbit maps (Taylor steps) at the "
                        "problem's inertias, not a certificate: use joint_spectral_radius"}
    info["seconds"] = time.perf_counter() - t0
    extra = {} if not xt else {"cross_track_gains": Lc[0], "cross_track_xi_deg": xi0,
                               "cross_track_gains_negative": Lc[1]}
    return replace(design, K=Kt, kind=kind, parameters=parameters, info=info, **extra)


#: Defaults of ``tune_minimax(along_goals=...)``: the responses from x0 along a real field.
ALONG_GOALS = {"epochs": 3, "orbits": 16.0, "settle_orbits": 3.0, "angle_limit_deg": 0.8,
               "early_limit_deg": 8.0, "dipole_limit_Am2": 200.0, "steps_per_orbit": 288,
               "inertias": None, "orbit_map_limit": None, "map_days": 1.0}


def _along_settings(mission, design, inertias, along, goals) -> dict:
    """Checked settings of the responses along a real field (``tune_minimax(along=...)``)."""
    from ..mission import FIELD_MODELS
    from ..model.field import field_for
    from .minimax_table import _epochs
    if design.schedule != "field":
        raise InputError(f"along: the responses along a real field need a field-phase schedule "
                         f"(schedule='field'), got schedule {design.schedule!r}: a gain on the "
                         "orbit phase assumes the dipole's phase", "along")
    if isinstance(along, str):
        if along not in FIELD_MODELS or along == "dipole":
            raise InputError(f"along: expected a real field model "
                             f"{[f for f in FIELD_MODELS if f != 'dipole']} or a field object, "
                             f"got {along!r}", "along")
        fld, name = field_for(mission, along), along
    elif callable(along):
        fld, name = along, str(getattr(along, "name", type(along).__name__))
    else:
        raise InputError(f"along: expected a field model name or a field object (callable t -> "
                         f"(n, 3) field), got {type(along).__name__}", "along")
    g = dict(ALONG_GOALS)
    if goals is not None:
        if not isinstance(goals, dict) or set(goals) - set(ALONG_GOALS):
            extra = sorted(set(goals) - set(ALONG_GOALS)) if isinstance(goals, dict) else goals
            raise InputError(f"along_goals: expected a dict with keys among "
                             f"{sorted(ALONG_GOALS)}, got {extra!r}", "along_goals")
        g.update(goals)
    E = _epochs(g["epochs"])
    orbits = _positive("along_goals['orbits']", g["orbits"])
    try:
        settle = float(g["settle_orbits"])
    except (TypeError, ValueError):
        settle = math.nan
    if not (math.isfinite(settle) and 0 <= settle < orbits):
        raise InputError(f"along_goals['settle_orbits']: expected 0 <= settle_orbits < orbits "
                         f"({orbits:g}), got {g['settle_orbits']!r}", "along_goals")
    idx = g["inertias"]
    n = len(inertias)
    if idx is None:
        idx = list(range(n))
    else:
        try:
            idx = sorted({0, *(int(i) for i in idx)})
        except (TypeError, ValueError):
            idx = None
        if idx is None or idx[0] < 0 or idx[-1] >= n:
            raise InputError(f"along_goals['inertias']: expected indices into inertias "
                             f"(0..{n - 1}), got {g['inertias']!r}", "along_goals")
    map_limit = (None if g["orbit_map_limit"] is None
                 else _positive("along_goals['orbit_map_limit']", g["orbit_map_limit"]))
    map_days = _positive("along_goals['map_days']", g["map_days"])
    n_maps = int(math.floor(map_days * 86400.0 / mission.orbit.period_s * (1 + 1e-12)))
    if map_limit is not None and n_maps < 1:
        raise InputError(f"along_goals['map_days']: expected at least one orbit "
                         f"({mission.orbit.period_s / 86400.0:.4g} days), got {map_days:g}",
                         "along_goals")
    return {"field": name, "field_object": fld, "epochs_s": E.tolist(), "orbits": orbits,
            "orbit_map_limit": map_limit, "map_days": map_days,
            "map_orbits": n_maps if map_limit is not None else 0,
            "settle_orbits": settle,
            "angle_limit_deg": _positive("along_goals['angle_limit_deg']", g["angle_limit_deg"]),
            "early_limit_deg": _positive("along_goals['early_limit_deg']", g["early_limit_deg"]),
            "dipole_limit_Am2": _positive("along_goals['dipole_limit_Am2']",
                                          g["dipole_limit_Am2"]),
            "steps_per_orbit": _count("along_goals['steps_per_orbit']", g["steps_per_orbit"], 8),
            "inertias": idx}


def _along_problem(mission, design, inertias, al, steps=None, maps=False,
                   correction_scale=1.0):
    """The real field's model (:class:`~robustmag.design.minimax_table.TableMinimaxProblem`);
    ``maps``: with the goal on the one-orbit maps."""
    from .minimax_table import TableMinimaxProblem
    return TableMinimaxProblem(
        mission, design, inertias=inertias, epochs_s=np.asarray(al["epochs_s"]),
        orbits=al["orbits"], settle_orbits=al["settle_orbits"],
        angle_limit_deg=al["angle_limit_deg"], early_limit_deg=al["early_limit_deg"],
        dipole_limit_Am2=al["dipole_limit_Am2"], correction="periodic",
        steps_per_orbit=al["steps_per_orbit"] if steps is None else steps,
        field=al["field_object"], map_limit=al["orbit_map_limit"] if maps else None,
        map_orbits=al["map_orbits"] if maps else 0, cross_track=al.get("cross_track", False),
        correction_scale=correction_scale)


def _joint_value_and_grad(prob, fld_prob, p, n_gain=None):
    """Jitted ``P -> (objective, gradient)`` of both problems' ratios: the log of the p-norm of
    all of them (the two log p-norms combined exactly); the dipole problem's parameters are the
    first ``n_gain`` (the phase gains; then the cross-track corrections, if any)."""
    jax, jnp = prob.jax, prob.jnp
    n_gain = prob.N * 3 * prob.nx if n_gain is None else n_gain

    def f(P):
        return jnp.logaddexp(p * prob.objective(P[:n_gain], p),
                             p * fld_prob.objective(P, p)) / p
    return jax.jit(jax.value_and_grad(f))


def _along_results(mission, design, inertias, al, fld_prob, before, Kt, Lc=(None, None)) -> dict:
    """Worst cases of the responses along the field: before/after at the problem's inertias,
    after at all inertias, and their change with twice the steps (``Lc``: the corrections)."""
    after = fld_prob.metrics(Kt, *Lc)
    out = {"before": before, "after": after}
    if len(al["inertias"]) < len(inertias):
        out["after_all_inertias"] = _along_problem(mission, design, inertias, al).metrics(Kt, *Lc)
    fine = _along_problem(mission, design, inertias[al["inertias"]], al,
                          steps=2 * fld_prob.steps_per_orbit).metrics(Kt, *Lc)
    out["discretisation_change"] = {
        "amplitude_deg": float(np.max(np.abs(np.subtract(fine["worst_amplitude_deg"],
                                                         after["worst_amplitude_deg"])))),
        "peak_dipole_Am2": abs(fine["peak_dipole_Am2"] - after["peak_dipole_Am2"])}
    out["note"] = ("linear, unsaturated internal model along the field (Taylor steps): not a "
                   "certificate; run the nonlinear Monte Carlo and joint_spectral_radius there")
    return out
