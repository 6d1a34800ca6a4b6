"""Certificate of the attitude loop in a non-periodic field: bounds on a joint spectral radius.

In the real geomagnetic field the loop ``dx/dt = A(t) x`` (the continuous closed loop of
:meth:`robustmag.model.loop.PeriodicLoop.closed_loop`, or its sampled-data version with a
zero-order hold of the dipole) is not periodic: one orbit starting at ``t_i`` maps the state by
its own ``M_i = Φ(t_i + T, t_i)`` (6 x 6). :func:`joint_spectral_radius` integrates these
one-orbit maps for every orbit start of ``days`` days (``starts_per_orbit`` start phases per
orbit) at each inertia of a set, and bounds the joint spectral radius of ``{M_i}`` per inertia
with :func:`robustmag.design.jsr.joint_spectral_radius_bounds`: an upper bound below 1 proves
that the loop at that inertia decays for **any** sequence of those orbits (in particular the
real one, and the same orbits in any other order or repetition); a lower bound ``>= 1`` says that
some sequence of them does not decay (not necessarily the real one).

What is proven and what is sampled: each inertia's bound is proven up to the integration error
estimate, which the bounds carry (``upper_error``); the claim over the inertia box rests on the
evaluated inertias (the vertices by default), i.e. it is *sampled* evidence, since the joint
spectral radius is not convex in the inertia. A Lyapunov matrix ``P`` is found per inertia: the
loop at one inertia sees a sequence of orbits, not a switching between inertias.

Integration. Continuous loop: 6th-order Magnus factors on one uniform grid over the whole span
(``K`` steps per orbit, a multiple of the gain phases and of ``starts_per_orbit``, so that every
window starts on the grid and no step straddles a gain switch); each ``M_i`` is the ordered
product of the ``K`` factors of its window. ``K`` is doubled until the two-resolution difference
``‖ΔM_i‖ <= rtol ‖M_i‖`` (states scaled to ``[angles, rates / w0]``), first on the first orbit
and then on all; the finer maps are returned and the difference is the error passed to the
bounds. Sampled loop: the one-sample maps ``F_k = e^{A h} - Γ_k K_d,k`` with
``Γ_k = ∫_0^h e^{A (h - τ)} B (-[b(t_k + τ)]x) dτ`` by Gauss-Legendre quadrature (4 and 6 nodes
for the error estimate), any field; ``M_i`` is the product over the samples of one orbit.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from .. import validate
from ..design.jsr import check_options, joint_spectral_radius_bounds
from ..errors import InputError, SolverFailure
from ..mission import Mission, load_mission
from ..model import field as field_module
from ..model.allocation import weighted_projection
from ..model.field import DipoleField
from ..model.loop import PeriodicLoop, skew
from ..periodic import floquet
from ..serialize import jsonable

__all__ = ["DAY_S", "INERTIA_SETS", "RealFieldJSR", "joint_spectral_radius"]

DAY_S = 86400.0
"""One day [s]."""

INERTIA_SETS = ("vertices", "nominal")
"""Named inertia sets: the 2^p vertices of the mission's box, or the design inertia."""

DEFAULT_RTOL = 1e-6
DEFAULT_MAX_STEPS = 16384
_START_STEPS = 64
_QUAD_NODES = (4, 6)
_MEMORY_BYTES = 150e6
_BYTES_PER_STEP = 3 * 36 * 8 * 4     # Magnus-6: 3 nodes of 6 x 6 and temporaries, per step


@dataclass(frozen=True)
class RealFieldJSR:
    """Joint-spectral-radius bounds of the one-orbit maps of a loop, per inertia.

    Attributes
    ----------
    verdict : {"stable", "unstable", "undecided"}
        ``"stable"`` if every inertia's verdict is; ``"unstable"`` if one is; else undecided.
    upper, upper_error, lower, lower_error : ndarray (n,)
        Per inertia: the bounds on the joint spectral radius of its one-orbit maps
        (dimensionless: growth per orbit) and their error bounds (integration error included).
    upper_source : tuple of str
        Which bound is the best upper bound at each inertia (``"cqlf"``, ``"norm_2"``, ...).
    verdicts : tuple of str
        Per inertia.
    worst_index : int
        Inertia with the largest ``upper + upper_error``; ``worst_upper`` is that sum,
        ``worst_lower`` the largest lower bound: ``max_J JSR(J)`` lies in between.
    sequence_growth : ndarray (n,)
        Evidence, not a certificate: ``‖Φ(N T, 0)‖_2^{1/N}`` of the actual sequence of the
        ``N`` orbits from ``t = 0`` (states scaled to ``[angles, rates / w0]``): the mean growth
        per orbit of the worst initial state along this field.
    inertias : ndarray (n, 3, 3)
        The evaluated inertias [kg m^2].
    bounds : tuple of JSRBounds
        The full result per inertia (with its Lyapunov matrix ``P``).
    maps : ndarray (n, W, 6, 6)
        The one-orbit maps ``M_i`` (state ``[angles rad, rates rad/s]``).
    map_error : ndarray (n, W)
        ``‖ΔM_i‖_2`` of the two-resolution difference (unscaled state).
    starts_s : ndarray (W,)
        Start times of the windows [s from the field's epoch, at an ascending node].
    loop : {"continuous", "sampled"}
    inputs : dict
        Days, orbits, starts, field description, loop description, resolution, tolerances.
    timings : dict
        Wall times [s] of the integration and the bounds.
    notes : tuple of str
        E.g. a refinement that stopped at its cap (its error is in the bounds).
    """

    verdict: str
    upper: np.ndarray
    upper_error: np.ndarray
    lower: np.ndarray
    lower_error: np.ndarray
    upper_source: tuple
    verdicts: tuple
    worst_index: int
    worst_upper: float
    worst_lower: float
    sequence_growth: np.ndarray = field(repr=False)
    inertias: np.ndarray = field(repr=False)
    bounds: tuple = field(repr=False)
    maps: np.ndarray = field(repr=False)
    map_error: np.ndarray = field(repr=False)
    starts_s: np.ndarray = field(repr=False)
    loop: str = "continuous"
    inputs: dict = field(default_factory=dict, repr=False)
    timings: dict = field(default_factory=dict, repr=False)
    notes: tuple = ()

    @property
    def stable(self) -> bool:
        return self.verdict == "stable"

    def __repr__(self) -> str:
        return (f"RealFieldJSR(verdict={self.verdict!r}, worst_upper={self.worst_upper:.5g}, "
                f"worst_lower={self.worst_lower:.5g}, inertias={len(self.upper)}, "
                f"windows={len(self.starts_s)}, loop={self.loop!r})")

    def to_dict(self) -> dict:
        """JSON-serialisable summary (per-inertia bounds without the maps)."""
        return jsonable({
            "verdict": self.verdict, "worst_index": self.worst_index,
            "worst_upper": self.worst_upper, "worst_lower": self.worst_lower,
            "upper": self.upper, "upper_error": self.upper_error, "lower": self.lower,
            "lower_error": self.lower_error, "upper_source": list(self.upper_source),
            "sequence_growth": self.sequence_growth,
            "verdicts": list(self.verdicts), "inertias_kgm2": self.inertias,
            "max_map_error": self.map_error.max(axis=1), "starts_s": self.starts_s,
            "loop": self.loop, "inputs": self.inputs, "timings": self.timings,
            "notes": list(self.notes), "bounds": [b.to_dict() for b in self.bounds]})


# ------------------------------------------------------------------------------ set-up

def default_field(mission):
    """The mission's field model: ``robustmag.model.field.field_for(mission)`` where the
    package provides it, else the periodic dipole model :meth:`DipoleField.from_mission`."""
    make = getattr(field_module, "field_for", None)
    return make(mission) if callable(make) else DipoleField.from_mission(mission)


def _inertia_set(mission, inertias):
    if isinstance(inertias, str):
        validate.choice(inertias, INERTIA_SETS, "inertias")
        if inertias == "nominal":
            return mission.spacecraft.inertia_kgm2[None], "nominal"
        return mission.spacecraft.inertia_box.vertices(), "vertices"
    try:
        J = np.array(inertias, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"inertias: expected one of {INERTIA_SETS} or inertias of shape (3, 3) "
                         f"or (n, 3, 3) [kg m^2], got {type(inertias).__name__}",
                         "inertias") from None
    if J.ndim == 2:
        J = J[None]
    if J.ndim != 3 or J.shape[1:] != (3, 3) or J.shape[0] < 1:
        raise InputError(f"inertias: expected one of {INERTIA_SETS} or inertias of shape (3, 3) "
                         f"or (n, 3, 3) [kg m^2], got shape {J.shape}", "inertias")
    return J, "given"


def _lcm(a: int, b: int) -> int:
    return a * b // math.gcd(a, b)


def _scaled_rel_error(maps, diff, w0):
    """``‖D^-1 ΔM D‖_2 / ‖D^-1 M D‖_2`` with ``D = diag(1, 1, 1, w0, w0, w0)`` (angle
    integrals of integral action: ``1 / w0``)."""
    d = _state_scale(maps.shape[-1], w0)
    sc = lambda M: M / d[:, None] * d[None, :]  # noqa: E731
    num = np.linalg.norm(sc(diff), 2, axis=(-2, -1))
    den = np.linalg.norm(sc(maps), 2, axis=(-2, -1))
    return num / np.where(den > 0, den, 1.0)


def _state_scale(nx, w0):
    """``diag(D)``: angles 1, rates ``w0``, angle integrals ``1 / w0`` (``nx - 6`` of them)."""
    return np.concatenate([np.ones(3), np.full(3, w0), np.full(nx - 6, 1.0 / w0)])


def _sequence_growth(maps, per_window, w0):
    """``‖D^-1 M_{(N-1)S} ··· M_S M_0 D‖_2^{1/N}`` per inertia (renormalised products)."""
    nx = maps.shape[-1]
    d = _state_scale(nx, w0)
    seq = maps[:, ::per_window] / d[:, None] * d[None, :]
    prod = np.broadcast_to(np.eye(nx), (maps.shape[0], nx, nx)).copy()
    log = np.zeros(maps.shape[0])
    for k in range(seq.shape[1]):
        prod = seq[:, k] @ prod
        big = np.linalg.norm(prod, 2, axis=(1, 2))
        big = np.where(big > 0, big, 1.0)
        prod /= big[:, None, None]
        log += np.log(big)
    return np.exp(log / seq.shape[1])


# ------------------------------------------------------------------------------ continuous

def _blocks(windows, per_block):
    """``(j0, j1)`` ranges of consecutive windows, ``per_block`` at a time."""
    return [(j0, min(windows, j0 + per_block)) for j0 in range(0, windows, per_block)]


def _continuous_maps(loop, windows, per_window, steps, bar):
    """One-orbit maps (n, W, 6, 6) from Magnus-6 factors on one grid of ``steps`` per orbit.

    The grid is global (``t_k = k T / steps``); it is integrated in blocks of consecutive windows
    and chunks of inertias so that memory stays bounded for long spans.
    """
    shift = steps // per_window                      # grid steps between window starts
    h = loop.period_s / steps
    n = loop.n
    units = max(1, int(_MEMORY_BYTES // (steps * _BYTES_PER_STEP)))   # (inertia, window) pairs
    per_block = min(windows, units)
    chunk = max(1, units // per_block)
    out = np.empty((n, windows, loop.nx, loop.nx))
    for lo in range(0, n, chunk):
        sub = loop.with_inertias(loop.inertias[lo:lo + chunk])
        for j0, j1 in _blocks(windows, per_block):
            total = (j1 - j0 - 1) * shift + steps
            t_off = j0 * shift * h
            a = lambda t, sub=sub, t_off=t_off: sub.closed_loop(np.asarray(t) + t_off)  # noqa: E731
            with np.errstate(over="ignore", invalid="ignore"):
                F = floquet.transition_factors(a, total * h, total, "magnus6", vectorized=True)
            _check_finite(F, loop.inertias[lo:lo + chunk], j0 * shift * h)
            with np.errstate(over="ignore", invalid="ignore"):
                out[lo:lo + chunk, j0:j1] = floquet.factor_product(
                    _windows(F, j1 - j0, shift, steps))
            _check_finite(out[lo:lo + chunk, j0:j1], loop.inertias[lo:lo + chunk],
                          j0 * shift * h)
        if bar is not None:
            bar.update(min(chunk, n - lo))
    return out


def _refine(compute, start, steps, rtol, cap, w0):
    """Maps at ``K`` and ``2 K`` steps per orbit, ``K`` doubled until converged (or ``steps``
    fixed); returns ``(fine, fine - coarse, 2 K, converged)``."""
    K = steps if steps is not None else start
    coarse = compute(K)
    while True:
        fine = compute(2 * K)
        diff = fine - coarse
        ok = bool(np.all(_scaled_rel_error(fine, diff, w0) <= rtol))
        if steps is not None or ok or 4 * K > cap:
            return fine, diff, 2 * K, ok
        coarse, K = fine, 2 * K


# ------------------------------------------------------------------------------ sampled

def _discrete_gains(loop, tk):
    """Dipole gains ``K_d,k`` (m, 3, 6) at the sample times ``tk`` [s] (as
    :meth:`PeriodicLoop.discrete_gains`, at any times)."""
    K = loop.gain(tk)
    if loop.gain_input == "dipole":
        return K
    b = loop.field(tk)
    return (skew(b) @ weighted_projection(loop.q, b) @ K
            / np.einsum("ni,ni->n", b, b)[:, None, None])


def _sampled_maps(loop, windows, per_window, ns, nodes, bar):
    """One-orbit maps (n, W, 6, 6) of the sampled loop (``ns`` samples per orbit, samples at
    ``t_k = k T / ns``), in blocks of consecutive windows."""
    h = loop.period_s / ns
    shift = ns // per_window
    x, w = np.polynomial.legendre.leggauss(nodes)
    tau = (x + 1) * h / 2
    Phi = floquet.batched_expm(loop.A * h)
    E = floquet.batched_expm(loop.A[:, None] * (h - tau)[None, :, None, None]) @ loop.B[:, None]
    nx = loop.nx
    E2 = np.swapaxes(E * (w * h / 2)[None, :, None, None], 1, 2).reshape(loop.n, nx, 3 * nodes)
    per_block = max(1, min(windows, int(_MEMORY_BYTES // (ns * (800 + 400 * nodes)))))
    out = np.empty((loop.n, windows, nx, nx))
    for j0, j1 in _blocks(windows, per_block):
        total = (j1 - j0 - 1) * shift + ns
        tk = (j0 * shift + np.arange(total)) * h
        Kd = _discrete_gains(loop, tk)                                    # (total, 3, 6)
        # -Gamma_k K_d,k = sum_q (w_q h / 2) E_q [b(t_k + tau_q)]x K_d,k = E2 @ C_k
        Sb = skew(loop.field(tk[:, None] + tau[None, :]))                 # (total, q, 3, 3)
        Ct = np.ascontiguousarray(np.swapaxes(Sb.reshape(total, 3 * nodes, 3) @ Kd, 0, 1))
        del Sb
        for i in range(loop.n):
            F = np.swapaxes(np.tensordot(E2[i], Ct, axes=(1, 0)), 0, 1)  # (total, 6, 6), 1 GEMM
            F += Phi[i]
            _check_finite(F, loop.inertias[i:i + 1], tk[0])
            with np.errstate(over="ignore", invalid="ignore"):
                out[i, j0:j1] = floquet.factor_product(_windows(F, j1 - j0, shift, ns))
            _check_finite(out[i, j0:j1], loop.inertias[i:i + 1], tk[0])
        if bar is not None:
            bar.update(j1 - j0)
    return out


def _check_finite(F, inertias, t0_s):
    """Raise SolverFailure on overflowed factors or maps (a loop far from stable)."""
    if not np.all(np.isfinite(F)):
        diag = inertias.reshape(len(inertias), 9)[:, [0, 4, 8]].tolist()
        raise SolverFailure(f"the one-orbit maps overflow in the window from t = {t0_s:.6g} s at "
                            f"one of the inertias with diagonals {diag} kg m^2: the loop grows "
                            f"beyond the double range in one orbit there; check the gain",
                            "overflow", "magnus6")


def _windows(F, windows, shift, length):
    """``(..., W, length, 6, 6)``: the factors of each window (a view when they do not overlap)."""
    if shift == length:
        return F[..., :windows * length, :, :].reshape(
            F.shape[:-3] + (windows, length) + F.shape[-2:])
    idx = np.arange(windows)[:, None] * shift + np.arange(length)[None, :]
    return F[..., idx, :, :]


# ------------------------------------------------------------------------------ public API

def joint_spectral_radius(mission, design, *, days: float = 1.0, field=None,
                          inertias="vertices", sample_time_s=None, starts_per_orbit: int = 1,
                          steps=None, rtol: float = DEFAULT_RTOL,
                          max_steps: int = DEFAULT_MAX_STEPS, lower_length: int = 6,
                          tol: float = 1e-4, margin: float = 1e-6, cond_max: float = 1e6,
                          max_products: int = 4096, merge_tol: float = 1e-9,
                          solver: str = "CLARABEL", progress: bool = False) -> RealFieldJSR:
    """Bounds on the joint spectral radius of the loop's one-orbit maps over ``days`` days.

    Parameters
    ----------
    mission : Mission or str
    design : Design, PeriodicLoop or array_like (3, 6) / (N, 3, 6)
        The gain (a bare torque gain uses the mission's projection weights, with a warning). A
        PeriodicLoop also gives the field when ``field`` is None.
    days : float
        Time span [days]: the windows start at every orbit start ``k T`` (and the
        ``starts_per_orbit - 1`` phases between) for the ``floor(days * 86400 / T)`` whole orbits
        of the span; the last windows may end up to ``T (1 - 1/starts_per_orbit)`` after it.
    field : object, optional
        Field model, ``period_s`` [s] (the orbit period ``T``) and ``__call__(t) -> (..., 3)``
        [T] in orbit axes at times ``t`` [s] from the field's epoch (an ascending node); need
        not be periodic.
        Default: :func:`default_field` (the mission's field).
    inertias : {"vertices", "nominal"} or array_like (3, 3) / (n, 3, 3)
        Where to evaluate [kg m^2]: the 2^p vertices of the mission's inertia box (32 for
        GOCE), the design inertia, or given inertias.
    sample_time_s : float, optional
        None: the continuous loop. A sample time [s]: the sampled-data loop with ``N_s =
        round(T / Ts)`` samples per orbit (a multiple of ``starts_per_orbit``) and a zero-order
        hold of the dipole.
    starts_per_orbit : int
        Start phases per orbit (1: ascending nodes only). All windows of an inertia form one set.
    steps : int, optional
        Continuous loop: fixed Magnus-6 steps per orbit ``K`` (maps at ``K`` and ``2 K``, the
        finer returned); a multiple of the gain phases and of ``starts_per_orbit``. None:
        adaptive (see the module notes).
    rtol : float
        Relative two-resolution difference of the maps at which the refinement stops
        (dimensionless, states scaled to ``[angles, rates / w0]``).
    max_steps : int
        Cap of the adaptive refinement [steps per orbit]; a map that does not reach ``rtol``
        keeps its larger error, which the bounds carry (and a note says so).
    lower_length, tol, margin, cond_max, max_products, merge_tol, solver
        As in :func:`~robustmag.design.jsr.joint_spectral_radius_bounds` (``merge_tol``:
        windows with equal maps, e.g. in a periodic field, enter the SDP once).
    progress : bool
        tqdm progress bars (stderr) over the integration chunks and the inertias.

    Returns
    -------
    RealFieldJSR

    Notes
    -----
    In a field periodic with ``T`` (the dipole) all maps of one inertia from ascending nodes are
    the monodromy, so the bounds bracket the Floquet spectral radius; other start phases give
    similar matrices (same spectrum), and their set's joint spectral radius may be larger.
    """
    t_start = time.perf_counter()
    mission = mission if isinstance(mission, Mission) else load_mission(mission)
    days = validate.number(days, "days", positive=True, unit="days")
    per_window = validate.count(starts_per_orbit, "starts_per_orbit", 1)
    rtol = validate.number(rtol, "rtol", lo=0, hi=1, open_lo=True, open_hi=True)
    max_steps = validate.count(max_steps, "max_steps", 8)
    progress = validate.boolean(progress, "progress")
    options = check_options(lower_length=lower_length, tol=tol, margin=margin,
                            cond_max=cond_max, max_products=max_products, merge_tol=merge_tol,
                            cqlf=True, solver=solver)
    del options["cqlf"]
    J, set_label = _inertia_set(mission, inertias)
    if field is None:
        field = design.field if isinstance(design, PeriodicLoop) else default_field(mission)
    loop = PeriodicLoop(mission, design, field=field, inertias=J)
    T = loop.period_s
    if not (math.isfinite(T) and T > 0):
        raise InputError(f"field: expected a positive period_s [s] (the orbit period), got {T!r}",
                         "field")
    orbits = int(math.floor(days * DAY_S / T * (1 + 1e-12)))
    if orbits < 1:
        raise InputError(f"days: expected a span of at least one orbit ({T / DAY_S:.4g} days), "
                         f"got {days:g}", "days")
    windows = orbits * per_window
    starts = np.arange(windows) * T / per_window
    w0 = 2 * math.pi / T
    notes = []
    from tqdm import tqdm     # plain bars (no notebook widgets needed)

    t0 = time.perf_counter()
    sampled = sample_time_s is not None
    if sampled:
        if steps is not None:
            raise InputError("steps: the sampled loop integrates each sample by quadrature; drop "
                             "steps (or sample_time_s for the continuous loop)", "steps")
        ns = loop.sample_count(sample_time_s)
        if ns % per_window:
            raise InputError(f"starts_per_orbit: expected a divisor of the {ns} samples per orbit "
                             f"(sample_time_s = {sample_time_s}), got {per_window}",
                             "starts_per_orbit")
        bar = tqdm(total=2 * windows, desc="one-orbit maps", unit="window",
                   disable=not progress, leave=False)
        coarse, maps = (_sampled_maps(loop, windows, per_window, ns, q, bar) for q in _QUAD_NODES)
        bar.close()
        diff = maps - coarse
        resolution = {"samples_per_orbit": ns, "sample_time_s": T / ns,
                      "method": f"zoh, Gauss-Legendre {_QUAD_NODES[1]} nodes (error: vs "
                                f"{_QUAD_NODES[0]})"}
    else:
        multiple = _lcm(loop.phases, per_window)
        if steps is not None:
            steps = validate.count(steps, "steps", 1)
            if steps % multiple:
                raise InputError(f"steps: expected a multiple of {multiple} (the gain phases "
                                 f"{loop.phases} and starts_per_orbit {per_window}), got {steps}",
                                 "steps")
        with np.errstate(all="ignore"):
            bw = loop.bandwidth_rad_s()
        need = int(math.ceil(bw * T / 4)) if math.isfinite(bw) else max_steps
        start = min(max(_START_STEPS, need), max(max_steps // 2, multiple))
        start = -(-start // multiple) * multiple
        bar = tqdm(desc="one-orbit maps", unit="inertia", disable=not progress, leave=False)
        first = lambda K: _continuous_maps(loop, 1, 1, K, None)  # noqa: E731
        if steps is None:                 # the resolution of the first orbit, then all windows
            _, _, K1, _ = _refine(first, start, None, rtol, max_steps, w0)
            start = max(start, K1 // 2)
        run = lambda K: _continuous_maps(loop, windows, per_window, K, bar)  # noqa: E731
        maps, diff, K, ok = _refine(run, start, steps, rtol, max_steps, w0)
        bar.close()
        if not ok and steps is None:
            notes.append(f"refinement stopped at max_steps = {max_steps} steps per orbit before "
                         f"rtol = {rtol:g}; the maps' larger error is carried by the bounds")
        resolution = {"steps_per_orbit": K, "method": "magnus6 (error: vs half the steps)",
                      "rtol": rtol, "max_steps": max_steps}
    t_maps = time.perf_counter() - t0

    t0 = time.perf_counter()
    bounds = []
    for i in tqdm(range(loop.n), desc="joint spectral radius", unit="inertia",
                  disable=not progress, leave=False):
        bounds.append(joint_spectral_radius_bounds(maps[i], matrix_error=diff[i], **options))
    t_bounds = time.perf_counter() - t0

    up = np.array([b.upper for b in bounds])
    ue = np.array([b.upper_error for b in bounds])
    lo = np.array([b.lower for b in bounds])
    le = np.array([b.lower_error for b in bounds])
    verdicts = tuple(b.verdict for b in bounds)
    verdict = ("stable" if all(v == "stable" for v in verdicts)
               else "unstable" if "unstable" in verdicts else "undecided")
    worst = int(np.argmax(up + ue))
    fd = field.to_dict() if hasattr(field, "to_dict") else {"model": repr(field)}
    inputs = {"mission": mission.name, "days": days, "orbits": orbits,
              "starts_per_orbit": per_window, "windows": windows, "period_s": T,
              "field": fd, "loop": loop.describe(), "inertia_set": set_label,
              "n_inertias": loop.n, **resolution,
              "jsr": options}
    return RealFieldJSR(
        verdict=verdict, upper=up, upper_error=ue, lower=lo, lower_error=le,
        upper_source=tuple(b.upper_source for b in bounds), verdicts=verdicts,
        worst_index=worst, worst_upper=float(up[worst] + ue[worst]), worst_lower=float(lo.max()),
        sequence_growth=_sequence_growth(maps, per_window, w0),
        inertias=loop.inertias.copy(), bounds=tuple(bounds), maps=maps,
        map_error=np.linalg.norm(diff, 2, axis=(-2, -1)), starts_s=starts,
        loop="sampled" if sampled else "continuous", inputs=inputs,
        timings={"maps_s": t_maps, "bounds_s": t_bounds, "total_s": time.perf_counter() - t_start},
        notes=tuple(notes))
