"""Linear periodic simulation of the true loop (thesis ch. 5; Introzzi 2010, see docs/references.md).

``dx/dt = A(J) x + B(J) [T_c(t, x) + m0 x b(t) - T_hold(J)]``

with the control torque of the design (constant or orbit-phase-scheduled, torque or dipole
gain), the residual-dipole torque ``m0 x b`` and the holding torque of the products of inertia
(see ``docs/model.md``). The loop is a :class:`~robustmag.model.loop.PeriodicLoop`; the field is
its field model in orbit axes (equal to body axes to first order). Batched over inertias: one
fixed-step RK4 integration advances every inertia at once; ``method="ode"`` integrates one
inertia with ``scipy.integrate.solve_ivp`` (DOP853) as the independent reference.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field

import numpy as np
from scipy.integrate import solve_ivp

from .. import validate
from ..errors import InputError
from ..mission import check_inertia, load_mission
from ..model.allocation import saturate
from ..model.loop import PeriodicLoop
from .fields import check_field, default_field, describe, is_dipole, is_periodic, start_offset
from .fields import tabulate
from .linear_tabulated import control_histories, rk4_steps, tabulated_maps
from .result import TUMBLE_DEG, SimulationResult, check_tumble_deg

LINEAR_METHODS = ("rk4", "ode")
#: Largest step times fastest frozen-time closed-loop eigenvalue of :func:`steady_state`'s RK4
#: (RK4 is unstable beyond 2.78; at 0.5 its relative error per step on that mode is 3e-4).
MAX_STEP_BANDWIDTH = 0.5


def _check_inertia_batch(mission, inertia) -> np.ndarray:
    """The simulated inertia(s): the mission's design inertia, or a validated (3, 3) / (n, 3, 3)."""
    if inertia is None:
        return mission.spacecraft.inertia_kgm2
    J = np.asarray(inertia, dtype=float)
    if J.ndim == 2:
        return check_inertia(J, "inertia")
    if J.ndim == 3 and J.shape[1:] == (3, 3):
        for k in range(J.shape[0]):
            check_inertia(J[k], f"inertia[{k}]")
        return J
    raise InputError(f"inertia: expected (3, 3) or (n, 3, 3), got shape {J.shape}", "inertia")


def _holding(holding_torque, bias):
    """The holding-torque switch; ``bias`` is its deprecated name."""
    if bias is not None:
        warnings.warn("bias= is deprecated: use holding_torque=", DeprecationWarning, stacklevel=3)
        holding_torque = bias
    return validate.boolean(holding_torque, "holding_torque")


def linear_loop(mission, design, inertia=None, residual_dipole_Am2=None,
                holding_torque: bool = True, field=None) -> PeriodicLoop:
    """The :class:`PeriodicLoop` of a simulation: the design on the simulated inertia(s).

    ``field``: the field object (default the design's when it is a loop, else the mission's
    field, :func:`robustmag.simulation.fields.default_field`).
    """
    J = _check_inertia_batch(mission, inertia)
    if isinstance(design, PeriodicLoop):
        return PeriodicLoop(mission, design, field=design.field if field is None else field,
                            inertias=J,
                            residual_dipole_Am2=(design.residual_dipole_Am2
                                                 if residual_dipole_Am2 is None else residual_dipole_Am2),
                            holding_torque=holding_torque)._labelled(design.label)
    return PeriodicLoop(mission, design, field=default_field(mission, design) if field is None
                        else field, inertias=J,
                        residual_dipole_Am2=residual_dipole_Am2, holding_torque=holding_torque)


def simulate_linear(mission, design, *, orbits: float = 10.0, residual_dipole_Am2=None, x0=None,
                    inertia=None, steps_per_orbit: int = 2000, output_per_orbit: int = 400,
                    method: str = "rk4", saturation: bool = False, holding_torque: bool = True,
                    rtol: float = 1e-9, bias=None, field=None, t0_s: float = 0.0,
                    tumble_deg: float = TUMBLE_DEG) -> SimulationResult:
    """Simulate the linear periodic closed loop.

    Parameters
    ----------
    mission : Mission or str
    design : Design, PeriodicLoop or array_like (3, 6) / (N, 3, 6)
        Constant or periodic gain (see :class:`~robustmag.model.loop.PeriodicLoop`); with
        integral action the integrators start at 0 and the result holds the 6 plant states.
    orbits : float
        Duration in orbits.
    residual_dipole_Am2 : None, float or array_like (3,)
        Residual dipole [A m^2]: None -> the mission's (``spacecraft.residual_dipole_Am2``);
        0 switches it off.
    x0 : array_like (6,), optional
        Initial state; default the mission's.
    inertia : array_like (3, 3) or (n, 3, 3), optional
        Inertia of the simulated satellite(s); default the design inertia of the mission. A batch
        returns batched histories (leading axis n).
    steps_per_orbit : int
        RK4 steps per orbit (default 2000, a 2.7 s step for GOCE: the loop's fastest mode is
        about 100 times slower). With periodic gains it is rounded up to a multiple of the gain
        phases (the value used is in ``inputs``).
    output_per_orbit : int
        Stored samples per orbit (must divide ``steps_per_orbit``).
    method : {"rk4", "ode"}
        Batched fixed-step RK4, or solve_ivp DOP853 (one inertia only, ``rtol``).
    saturation : bool
        Clip the commanded dipole at the magnetorquer limits (the thesis's linear loop has none).
    holding_torque : bool
        Include the holding torque of the products of inertia (``bias`` is its deprecated name).
    field : field object, optional
        The field in orbit axes (``period_s`` [s], ``__call__(t) -> (..., 3)`` [T] at times [s]
        from its epoch, an ascending node; optionally ``periodic``); default the design's when
        it is a :class:`~robustmag.model.loop.PeriodicLoop`, else the mission's tilted dipole.
    t0_s : float
        Start of the run [s] from the field's epoch (default 0). The field is
        ``field(t0_s + t)`` and the gain schedule stays on the orbit phase from the epoch:
        step ``[t_i, t_i + h]`` uses the phase of ``t0_s + t_i + h / 2`` (with ``t0_s`` off the
        step grid a gain switch may fall inside a step: a first-order local error at the
        switch). ``t_s`` of the result counts from the start.
    tumble_deg : float
        Tumble threshold [deg] of the result's ``tumbled`` (default 30).

    Notes
    -----
    Routes of ``method="rk4"`` (the same scheme, tested against each other): the closed-form
    dipole at ``t0_s = 0`` uses the loop's affine one-orbit maps
    (:meth:`~robustmag.model.loop.PeriodicLoop.rk4_maps`); any other periodic field (or the
    dipole from another start) tabulates one orbit of the field on the RK4 nodes
    ``t0_s + k h / 2`` and builds the maps from the table; a non-periodic field (or
    ``saturation=True``) tabulates the whole horizon and steps the state.
    """
    mission = load_mission(mission)
    orbits = validate.number(orbits, "orbits", positive=True, unit="orbits")
    validate.choice(method, LINEAR_METHODS, "method")
    holding_torque = _holding(holding_torque, bias)
    steps_per_orbit, output_per_orbit = _grid_options(steps_per_orbit, output_per_orbit)
    x0 = mission.x0 if x0 is None else validate.finite_array(x0, (6,), "x0")
    saturation = validate.boolean(saturation, "saturation")
    t0 = start_offset(t0_s)
    tumble_deg = check_tumble_deg(tumble_deg)
    loop = linear_loop(mission, design, inertia, residual_dipole_Am2, holding_torque, field)
    check_field(loop.field, mission)
    batched = loop.batched
    if method == "ode" and batched:
        raise InputError("method='ode' integrates one inertia; pass a (3, 3) inertia or use 'rk4'",
                         "method")
    steps_per_orbit, output_per_orbit = _phase_grid(loop, steps_per_orbit, output_per_orbit)
    period = loop.period_s
    A, B = loop.A, loop.B
    mt = mission.magnetorquers

    def control(t, X):                       # t [s] from the field's epoch
        t_mr, m = loop.control(t, X)
        if saturation:
            m = saturate(m, mt.m_max_Am2, mt.saturation)
            t_mr = np.cross(m, loop.field(t))
        t_d = np.cross(loop.residual_dipole_Am2, loop.field(t))
        return t_mr, m, t_d

    const = loop._disturbance_const

    def rhs(t, X):
        t_mr, _, t_d = control(t, X)
        u = t_mr + t_d + const
        return np.einsum("bij,bj->bi", A, X) + np.einsum("bij,bj->bi", B, u)

    n_steps = int(round(orbits * steps_per_orbit))
    every = steps_per_orbit // output_per_orbit
    h = period / steps_per_orbit
    t_out = np.arange(0, n_steps + 1, every) * h
    nx = loop.nx                       # 6, plus the controller's integrators (start at 0)
    X = np.zeros((loop.n, nx))
    X[:, :6] = x0
    closed_form = is_dipole(loop.field) and t0 == 0.0 and loop.periodic_loop
    hist = None
    if method == "rk4" and not closed_form:
        route = "tabulated, maps of one orbit" if loop.periodic_loop and not saturation \
            else "tabulated, state steps"
        xs, hist = _rk4_tabulated(loop, X, t0, h, steps_per_orbit, n_steps, every,
                                  (mt.m_max_Am2, mt.saturation) if saturation else None)
    elif method == "rk4" and not saturation:
        route = "closed-form dipole, maps of one orbit"
        xs = _rk4_affine(loop, X, steps_per_orbit, n_steps, every)
    elif method == "rk4":
        route = "closed-form dipole, state steps"
        xs = np.empty((len(t_out), loop.n, nx))
        xs[0] = X
        k_out = 1
        for i in range(n_steps):
            t = i * h
            te = t + h * (1 - 1e-12)     # the end point of a step keeps the step's gain phase
            k1 = rhs(t, X)
            k2 = rhs(t + h / 2, X + h / 2 * k1)
            k3 = rhs(t + h / 2, X + h / 2 * k2)
            k4 = rhs(te, X + h * k3)
            X = X + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            if (i + 1) % every == 0:
                xs[k_out] = X
                k_out += 1
        xs = np.moveaxis(xs, 0, 1)  # (batch, n_t, nx)
    else:
        route = "solve_ivp DOP853, field evaluated at every stage"
        sol = solve_ivp(lambda t, x: rhs(t0 + t, x[None])[0], (0.0, t_out[-1]), X[0],
                        method="DOP853", t_eval=t_out, rtol=rtol, atol=rtol * 1e-6,
                        max_step=period / (4 * loop.phases) if loop.periodic else np.inf)
        if not sol.success:
            raise RuntimeError(f"solve_ivp failed: {sol.message}")
        xs = sol.y.T[None]
    with np.errstate(all="ignore"):
        if hist is None:
            t_mr, m, t_d = control((t_out + t0 if t0 != 0.0 else t_out)[None, :], xs)
        else:
            t_mr, m, t_d = hist(xs)
    inputs = {"model": "linear", "orbits": orbits,
              "residual_dipole_Am2": loop.residual_dipole_Am2.tolist(),
              "x0": np.asarray(x0).tolist(), "steps_per_orbit": steps_per_orbit, "method": method,
              "saturation": saturation, "holding_torque": holding_torque, "design": loop.label,
              "gain_phases": loop.phases, "gain_input": loop.gain_input,
              "integral": list(loop.integral),
              "mission": mission.name, "mission_digest": mission.digest(), "t0_s": t0,
              "field": describe(loop.field), "field_periodic": is_periodic(loop.field),
              "route": route, "tumble_deg": tumble_deg}
    res = SimulationResult.from_histories(
        t_out, xs[..., :6], m, t_mr, t_d, period_s=period, m_max_Am2=mt.m_max_Am2, inputs=inputs,
        inertia_kgm2=loop.inertias if batched else loop.inertias[0], t0_s=t0,
        tumble_deg=tumble_deg)
    return res if batched else res.item(0)


_MAX_MAP_BYTES = 150e6


def _chunk(loop, n_per) -> int:
    return max(1, int(_MAX_MAP_BYTES // (n_per * (loop.nx + 1) ** 2 * 8 * 3)))


def _rk4_affine(loop, X, n_per, n_steps, every, maps=None):
    """RK4 of the linear periodic loop as precomputed affine one-step maps over one orbit.

    The loop is linear in x with T-periodic coefficients, so the RK4 step from phase k is an
    affine map ``z -> M_k z`` of ``z = [x; 1]`` (:meth:`PeriodicLoop.rk4_maps`, or ``maps(index)``
    (n, n_per, nx + 1, nx + 1) for the inertias ``index``); the maps of one orbit are computed at
    once (vectorised) and then applied cyclically. Identical to stepping RK4 on the state.
    Returns the full states (batch, n_out, nx).
    """
    nx = loop.nx
    nb = loop.n
    out = []
    chunk = _chunk(loop, n_per)
    for lo in range(0, nb, chunk):
        sl = slice(lo, min(nb, lo + chunk))
        M = loop.rk4_maps(n_per, index=sl) if maps is None else maps(sl)
        z = np.concatenate([X[sl], np.ones((X[sl].shape[0], 1))], axis=1)
        n_out = n_steps // every + 1
        zs = np.empty((n_out, z.shape[0], nx))
        zs[0] = z[:, :nx]
        k_out = 1
        Mt = np.ascontiguousarray(np.moveaxis(M, 1, 0))                # (N, b, nx+1, nx+1)
        with np.errstate(all="ignore"):
            for i in range(n_steps):
                z = np.einsum("bij,bj->bi", Mt[i % n_per], z)
                if (i + 1) % every == 0:
                    zs[k_out] = z[:, :nx]
                    k_out += 1
        out.append(np.moveaxis(zs, 0, 1))
    return np.concatenate(out, axis=0)


def _grid_options(steps_per_orbit, output_per_orbit):
    """Validated ``(steps_per_orbit, output_per_orbit)``."""
    steps_per_orbit = validate.count(steps_per_orbit, "steps_per_orbit", 10)
    if isinstance(output_per_orbit, bool) or not isinstance(output_per_orbit, (int, np.integer)) \
            or output_per_orbit < 1 or steps_per_orbit % output_per_orbit:
        raise InputError(f"output_per_orbit: expected a positive divisor of steps_per_orbit "
                         f"({steps_per_orbit}), got {output_per_orbit!r}", "output_per_orbit")
    return steps_per_orbit, output_per_orbit


def _phase_grid(loop, steps_per_orbit, output_per_orbit):
    """With periodic gains: the steps per orbit rounded up to a multiple of the phases, the
    outputs per orbit adjusted to divide them."""
    if loop.periodic and steps_per_orbit != loop.steps_for(steps_per_orbit):
        every0 = steps_per_orbit // output_per_orbit
        steps_per_orbit = loop.steps_for(steps_per_orbit)
        while steps_per_orbit % every0:
            every0 -= 1
        output_per_orbit = steps_per_orbit // every0
    return steps_per_orbit, output_per_orbit


def _table_times(loop, h, n_per, n_steps, t0, saturation):
    """RK4 nodes [s from the field's epoch] of the tabulated routes: one orbit (periodic field,
    no saturation) or the whole horizon."""
    n_tab = n_per if loop.periodic_loop and not saturation else n_steps
    t_nodes = np.arange(2 * n_tab + 1) * (h / 2)
    return t_nodes + t0 if t0 != 0.0 else t_nodes


def field_times(mission, design, *, orbits: float, t0_s: float = 0.0, field=None,
                steps_per_orbit: int = 2000, output_per_orbit: int = 400,
                saturation: bool = False, method: str = "rk4", **_other) -> list:
    """The time arrays [s from the field's epoch] at which :func:`simulate_linear` (RK4)
    evaluates a field other than the closed-form dipole from its epoch: its one table (empty
    list for the closed-form route and ``method="ode"``, which calls the field itself). A Monte
    Carlo tabulates a field that cannot travel to dask workers on them."""
    mission = load_mission(mission)
    orbits = validate.number(orbits, "orbits", positive=True, unit="orbits")
    steps_per_orbit, output_per_orbit = _grid_options(steps_per_orbit, output_per_orbit)
    t0 = start_offset(t0_s)
    with warnings.catch_warnings():                 # a bare gain's q warning: the simulator's
        warnings.simplefilter("ignore")
        loop = linear_loop(mission, design, field=field)
    if method != "rk4" or (is_dipole(loop.field) and t0 == 0.0):
        return []
    n_per, _ = _phase_grid(loop, steps_per_orbit, output_per_orbit)
    n_steps = int(round(orbits * n_per))
    return [_table_times(loop, loop.period_s / n_per, n_per, n_steps, t0,
                         validate.boolean(saturation, "saturation"))]


def _rk4_tabulated(loop, X, t0, h, n_per, n_steps, every, sat):
    """RK4 of the loop in its field tabulated on the RK4 nodes ``t0 + k h / 2``.

    A periodic field without saturation: one orbit of the field, its affine maps applied
    cyclically (:func:`_rk4_affine`); otherwise the whole horizon, stepping the state
    (:func:`~robustmag.simulation.linear_tabulated.rk4_steps`). Returns the histories
    (batch, n_t, nx) and a function of them giving ``(t_mr, m, t_d)`` at the outputs.
    """
    cyclic = loop.periodic_loop and sat is None
    n_tab = n_per if cyclic else n_steps
    b = tabulate(loop.field, _table_times(loop, h, n_per, n_steps, t0, sat is not None))
    K_steps = loop.gain(t0 + (np.arange(n_tab) + 0.5) * h)        # gain of every step
    if cyclic:
        xs = _rk4_affine(loop, X, n_per, n_steps, every,
                         maps=lambda sl: tabulated_maps(loop, b, K_steps, h, sl))
    else:
        xs = rk4_steps(loop, X, b, K_steps, h, n_steps, every, sat)
    idx = np.arange(0, n_steps + 1, every)
    b_out = b[(2 * idx) % (2 * n_tab)] if cyclic else b[2 * idx]
    K_out = loop.gain(t0 + idx * h)
    return xs, lambda x: control_histories(loop, b_out, K_out, x, sat)


@dataclass(frozen=True)
class SteadyState:
    """The periodic steady state of the linear loop under constant disturbances.

    Attributes
    ----------
    t_s : ndarray (N + 1,)
        Times of one orbit [s].
    x : ndarray (..., N + 1, nx)
        The T-periodic solution ``x*(t)`` (``x*(T) = x*(0)``); NaN where no steady state exists.
        ``nx = 6`` (angles, rates), plus the controller's integrated angles of a design with
        integral action (their orbit mean of the angle is then 0).
    amplitude_deg : ndarray (..., 3)
        ``max |angle|`` over the orbit [deg] (roll, pitch, yaw): what
        :attr:`SimulationResult.steady_amplitude_deg` tends to for long runs.
    dipole_Am2 : ndarray (..., N + 1, 3)
        Commanded dipole along ``x*``.
    peak_dipole_Am2 : ndarray (..., 3)
        ``max |m|`` per axis over the orbit.
    rho : ndarray (...)
        Spectral radius of the RK4 one-orbit map (an estimate of the Floquet radius; use
        :func:`robustmag.certify` for a certificate).
    stable : ndarray (...) of bool
        ``rho < 1`` (a periodic steady state exists and attracts).
    inputs : dict
    """

    t_s: np.ndarray
    x: np.ndarray
    amplitude_deg: np.ndarray
    dipole_Am2: np.ndarray
    peak_dipole_Am2: np.ndarray
    rho: np.ndarray
    stable: np.ndarray
    inputs: dict = field(default_factory=dict)

    def __repr__(self) -> str:
        amp = np.asarray(self.amplitude_deg, dtype=float).reshape(-1, 3)
        rho = np.atleast_1d(self.rho)
        what = "" if amp.shape[0] == 1 else f"{amp.shape[0]} inertias, worst "
        return (f"SteadyState({what}rho={np.max(rho):.6g}, amplitude_deg roll/pitch/yaw="
                f"{np.round(np.max(amp, axis=0), 4).tolist()}, peak_dipole_Am2="
                f"{np.round(np.max(np.asarray(self.peak_dipole_Am2).reshape(-1, 3), axis=0), 1).tolist()}, "
                f"design={self.inputs.get('design')!r})")


def steady_state(mission, design, *, residual_dipole_Am2=None, inertia=None,
                 steps_per_orbit: int = 1000, holding_torque: bool = True, bias=None) -> SteadyState:
    """Periodic steady state of the linear true loop, directly (no transient to wait for).

    The RK4 maps of one orbit (the ones :func:`simulate_linear` steps with) compose into the
    affine monodromy ``x(T) = Phi x(0) + c``; the periodic solution starts at
    ``x*(0) = (I - Phi)^-1 c`` and is propagated over one orbit. Batched over inertias.

    Parameters
    ----------
    mission : Mission or str
    design : Design, PeriodicLoop or array_like (3, 6) / (N, 3, 6)
    residual_dipole_Am2 : None, float or array_like (3,)
        Residual dipole [A m^2]: None -> the mission's; 0 switches it off.
    inertia : array_like (3, 3) or (n, 3, 3), optional
        Default the design inertia of the mission.
    steps_per_orbit : int
        RK4 steps per orbit (>= 10; rounded up to a multiple of the gain phases). A minimum:
        raised so that the step times the loop's fastest frozen-time eigenvalue
        (:meth:`~robustmag.model.loop.PeriodicLoop.bandwidth_rad_s`) is at most
        :data:`MAX_STEP_BANDWIDTH` -- a fast gain would otherwise make RK4 itself unstable and
        a stable loop look unstable. The value used is ``inputs["steps_per_orbit"]``.
    holding_torque : bool
        Include the holding torque of the products of inertia (``bias``: deprecated name).
    """
    mission = load_mission(mission)
    steps_per_orbit = validate.count(steps_per_orbit, "steps_per_orbit", 10)
    holding_torque = _holding(holding_torque, bias)
    loop = linear_loop(mission, design, inertia, residual_dipole_Am2, holding_torque)
    if loop.time_scheduled:
        loop.require_periodic_field("Periodic steady states")
    if not is_periodic(loop.field):
        raise InputError("design: the loop's field is not periodic (periodic = False), so the "
                         "loop has no periodic steady state; simulate it instead "
                         "(robustmag.simulate)", "design")
    batched = loop.batched
    with np.errstate(all="ignore"):
        bw = loop.bandwidth_rad_s()
    if math.isfinite(bw):
        steps_per_orbit = max(steps_per_orbit,
                              math.ceil(loop.period_s * bw / MAX_STEP_BANDWIDTH))
    n = loop.steps_for(steps_per_orbit)
    h = loop.period_s / n
    nb = loop.n
    rho = np.full(nb, np.inf)
    nx = loop.nx
    xs = np.full((nb, n + 1, nx), np.nan)
    chunk = _chunk(loop, n)
    with np.errstate(all="ignore"):
        for lo in range(0, nb, chunk):
            sl = slice(lo, min(nb, lo + chunk))
            M = loop.rk4_maps(n, index=sl)                            # (b, n, nx+1, nx+1)
            P = np.broadcast_to(np.eye(nx + 1), (M.shape[0], nx + 1, nx + 1)).copy()
            for k in range(n):
                P = M[:, k] @ P
            Phi, c = P[:, :nx, :nx], P[:, :nx, nx]
            finite = np.all(np.isfinite(Phi), axis=(1, 2))
            r = np.full(M.shape[0], np.inf)
            if finite.any():
                r[finite] = np.max(np.abs(np.linalg.eigvals(Phi[finite])), axis=-1)
            rho[sl] = r
            s = np.flatnonzero(r < 1)
            if s.size:
                z = np.concatenate([np.linalg.solve(np.eye(nx) - Phi[s], c[s][..., None])[..., 0],
                                    np.ones((s.size, 1))], axis=1)
                xc = np.empty((s.size, n + 1, nx))
                xc[:, 0] = z[:, :nx]
                for k in range(n):
                    z = np.einsum("bij,bj->bi", M[s, k], z)
                    xc[:, k + 1] = z[:, :nx]
                xs[lo + s] = xc
        stable = rho < 1
        t = np.arange(n + 1) * h
        _, m = loop.control(t[None, :], xs)                 # t = T is phase 0 again
        amp = np.rad2deg(np.max(np.abs(xs[..., :3]), axis=1))
        peak = np.max(np.abs(m), axis=1)
    amp[~stable] = np.inf
    peak[~stable] = np.inf
    inputs = {"model": "linear periodic steady state",
              "residual_dipole_Am2": loop.residual_dipole_Am2.tolist(), "steps_per_orbit": n,
              "holding_torque": holding_torque, "design": loop.label, "gain_phases": loop.phases,
              "gain_input": loop.gain_input, "integral": list(loop.integral),
              "mission": mission.name, "mission_digest": mission.digest()}
    res = SteadyState(t, xs, amp, m, peak, rho, stable, inputs)
    if batched:
        return res
    return SteadyState(t, xs[0], amp[0], m[0], peak[0], float(rho[0]), bool(stable[0]), inputs)
