"""Periodic LQR of the true linearised loop, the dipole or the projected torque as input.

The averaged LQR (:mod:`robustmag.design.lqr`) designs on the orbit average of the projection.
Here the design model is the true periodic one, from :class:`~robustmag.model.loop.PeriodicLoop`:
``dx/dt = A(J) x + B_m(t) m`` with the dipole ``m`` [A m^2] as input and
``B_m(t) = -B(J) [b(t)]x`` (the torque is ``m x b = -[b]x m``; ``gain_input="dipole"``,
``m = -K_k x``), or ``dx/dt = A(J) x + B(J) Gamma(q, b(t)) T`` with the ideal torque as input
(``gain_input="torque"``: the loop realises ``Gamma(q, b) T`` through the measured field, so the
gain does not depend on the sign of the field's small cross-track component). The periodic
Riccati equation is solved by the generic kernel :func:`robustmag.periodic.riccati.periodic_lqr`;
the gain is piecewise constant over ``N`` equal phases from the ascending node (the phase average
of the optimal gain), selected by the orbit or the field phase (``schedule``).

Along a field that is not periodic (the mission's IGRF field on its real orbit) the same Riccati
equation is solved backward along the field's prediction instead: over the span ``[0, D]`` from
the field's epoch plus a tail of :data:`TAIL_ORBITS` orbits (the horizon closed on itself, so
the terminal value at ``D + tail`` is the Riccati solution at the start; its influence on the
gains in the span decays like the squared closed-loop contraction over the tail). The result is a
**time table** of gains (``schedule="time"``, ``N`` slots per orbit over ``ceil(D / T)`` orbits):
the time-varying LQR of the real field, which uses the field's true cross-track component
wherever it is, instead of a periodic gain that assumes the dipole's. Theory: docs/designs.md.
"""

from __future__ import annotations

import math
import time

import numpy as np

from .. import validate
from ..mission import check_inertia, load_mission
from ..errors import InputError
from ..model.allocation import weighted_projection
from ..model.field import field_for
from ..model.loop import GAIN_INPUTS, GAIN_SCHEDULES, PeriodicLoop, check_integral, skew
from ..periodic.riccati import periodic_lqr
from .common import Design, weight_matrix
from .lqr import FIELD_SAMPLES, default_lqr_weights

DEFAULT_PHASES = 96
#: Orbits past the span of a time-table design over which the Riccati equation is also solved
#: (their gains are dropped: the terminal value's influence on the span decays over them).
TAIL_ORBITS = 6
#: Default span [days] of a time-table design: one day of start epochs plus 16 orbits.
DEFAULT_DAYS = 2.0


def default_dipole_weight(mission, R_torque=None) -> np.ndarray:
    """Dipole weight equivalent to a torque weight: ``R_m = R_T |b|^2`` (``|b|`` orbit-mean).

    A dipole ``m`` perpendicular to the field makes the torque ``|m| |b|``, so
    ``m' R_m m = T' R_T T`` on average when ``R_m = R_T |b|^2``. ``R_T`` defaults to the Bryson
    torque weight of :func:`~robustmag.design.lqr.default_lqr_weights` (``1 / T_ref^2``, with
    ``T_ref = min(m_max |b|, J_ii omega_b^2 theta_max)``).
    """
    mission = load_mission(mission)
    if R_torque is None:
        R_torque = default_lqr_weights(mission).R
    R_torque = weight_matrix(R_torque, 3, "R_torque", positive=True)
    loop_field = PeriodicLoop(mission, np.zeros((3, 6)), gain_input="dipole").field
    t = (np.arange(FIELD_SAMPLES) + 0.5) * loop_field.period_s / FIELD_SAMPLES
    b2 = float(np.mean(np.sum(loop_field(t) ** 2, axis=-1)))
    return R_torque * b2


def default_integral_weight(mission, integral) -> np.ndarray:
    """Bryson weights of the integrated angles: ``(w0 / theta_max)^2`` each.

    An angle integral of ``theta_max`` held over one orbit radian (``1 / w0`` seconds) weighs as
    much as the angle ``theta_max`` itself (``theta_max``: ``controller.attitude_goal_deg``).
    """
    mission = load_mission(mission)
    theta = np.deg2rad(mission.controller.attitude_goal_deg)
    return np.full(len(check_integral(integral)), (mission.orbit.rate_rad_s / theta) ** 2)


def design_periodic_lqr(mission, *, W=None, R=None, phases: int = DEFAULT_PHASES,
                        inertia=None, gain_input: str = "dipole", q=None,
                        schedule: str = "orbit", integral=(), field=None,
                        days: float | None = None) -> Design:
    """Periodic LQR of the true linearised loop, dipole or projected-torque input (module notes).

    Parameters
    ----------
    mission : Mission or str
    W : array_like (6,), (6, 6), (nx,) or (nx, nx), optional
        State weight (``nx = 6 + len(integral)``; with 6 entries the integrated angles get
        :func:`default_integral_weight`); default the scale-aware Bryson weight of
        :func:`~robustmag.design.lqr.default_lqr_weights` (attitude goal, bandwidth
        ``controller.lqr_bandwidth_w0``), **not** the mission's ``controller.lqr_W``: those
        (GOCE: the thesis's section 5.2.2) were tuned for the averaged torque design and, on the
        true loop with the dipole as input, give GOCE a roll amplitude of ~8 deg and an
        unstable inertia box (worst rho ~1.18). Pass ``W=mission.controller.lqr_W`` to use them.
    R : array_like (3,) or (3, 3), optional
        Input weight. Dipole input: [1 / (A m^2)^2], default the **torque-equivalent** Bryson weight
        ``R_T * mean |b|^2`` of :func:`default_dipole_weight`, so that W and R keep the scale
        balance of Bryson's rule (a bare ``1 / m_max^2`` would be ~1e-6 against W ~ 1e3 and
        make the loop far faster than the orbit). On GOCE this gives a loop certified over the
        inertia box (continuous worst rho ~0.59) with peak dipoles ~30 A m^2 << m_max.
        Torque input: [1 / (N m)^2], default the Bryson torque weight ``R_T``.
    phases : int
        Number N of gain phases per orbit (the gain is the phase average of the optimal
        time-varying gain).
    inertia : array_like (3, 3), optional
        Design inertia; default the mission's nominal inertia.
    gain_input : {"dipole", "torque"}
        The design model's input (module notes).
    q : array_like (3,), optional
        Projection weights of a torque gain (default ``(1, 1, 1)``).
    schedule : {"orbit", "field"}
        What selects the phase gain (recorded in the design; the design model is the mission's
        aligned dipole, where both select the same gain).
    integral : sequence of {"roll", "pitch", "yaw"}
        Angles whose integrals are fed back (integral action): the design model is augmented
        with ``dz/dt = angle`` and the gain has ``6 + len(integral)`` columns. A constant
        disturbance torque (the holding torque of the products of inertia) then leaves no orbit
        mean on these angles.
    field : object, optional
        Field model of the design (``period_s`` and ``__call__(t) -> (..., 3)`` [T] in orbit
        axes, times from its epoch); default the mission's (``[field] model``: the periodic
        dipole of the default missions, IGRF along the real orbit for
        ``load_mission(name, field="igrf")``). A periodic field gives a periodic design; a field
        that is not periodic gives a **time table** (module notes; ``schedule="time"``).
    days : float, optional
        Span [days from the field's epoch] of a time table (default :data:`DEFAULT_DAYS`: runs
        started within one day and lasting 16 orbits); only for a field that is not periodic.

    Returns
    -------
    Design
        ``kind="periodic-lqr"``, ``K`` (N, 3, nx) with ``m = -K_k x`` (dipole input) or
        ``T = -Gamma(q, b) K_k x`` (torque input), ``q`` (unused by a dipole gain); a time
        table has ``N * ceil(days / T)`` gains and ``slots_per_orbit = N``. ``info`` holds the closed-loop
        characteristic exponents of the piecewise-constant loop (in units of w0), its spectral
        radius, the Riccati iteration (periods, convergence) and the synthesis time.
    """
    mission = load_mission(mission)
    phases = validate.count(phases, "phases", 1)
    if gain_input not in GAIN_INPUTS:
        raise InputError(f"gain_input: expected one of {GAIN_INPUTS}, got {gain_input!r}", "gain_input")
    if schedule not in GAIN_SCHEDULES:
        raise InputError(f"schedule: expected one of {GAIN_SCHEDULES}, got {schedule!r}", "schedule")
    qq = np.ones(3) if q is None else np.asarray(q, dtype=float)
    if qq.shape != (3,) or not np.all(np.isfinite(qq)) or np.any(qq <= 0):
        raise InputError(f"q: expected three positive projection weights, got {np.asarray(q).tolist()}", "q")
    J = mission.spacecraft.inertia_kgm2 if inertia is None else check_inertia(inertia, "inertia")
    integral = check_integral(integral)
    nx = 6 + len(integral)
    W_src = "call" if W is not None else "bryson"
    R_src = "call" if R is not None else ("bryson torque-equivalent (R_T mean|b|^2)"
                                          if gain_input == "dipole" else "bryson torque (R_T)")
    if W is None:
        W = default_lqr_weights(mission, inertia=J).W
    if integral and np.shape(W) in ((6,), (6, 6)):
        Wz = default_integral_weight(mission, integral)
        W = weight_matrix(W, 6, "W", positive=False)
        W = np.block([[W, np.zeros((6, len(Wz)))], [np.zeros((len(Wz), 6)), np.diag(Wz)]])
        W_src += " + bryson integral (w0 / theta_max)^2"
    W = weight_matrix(W, nx, "W", positive=False)
    if R is not None:
        R = weight_matrix(R, 3, "R", positive=True)
    elif gain_input == "dipole":
        R = default_dipole_weight(mission)
    else:
        R = weight_matrix(default_lqr_weights(mission).R, 3, "R", positive=True)
    fld = field_for(mission) if field is None else field
    if not (callable(fld) and hasattr(fld, "period_s")):
        raise InputError("field: expected a field model with period_s [s] and __call__(t) -> "
                         f"(..., 3) [T] in orbit axes, got {type(fld).__name__}", "field")
    periodic_field = bool(getattr(fld, "periodic", True))
    if periodic_field and days is not None:
        raise InputError(f"days: a span applies only to a field that is not periodic (a time "
                         f"table); the design field {type(fld).__name__} is periodic: drop days",
                         "days")
    if not periodic_field:
        if schedule != "orbit":
            raise InputError(f"schedule: along a field that is not periodic the gain is a time "
                             f"table; schedule={schedule!r} does not apply: drop it", "schedule")
        days = validate.number(DEFAULT_DAYS if days is None else days, "days", positive=True,
                               unit="days")
        span = int(math.ceil(days * 86400.0 / fld.period_s - 1e-9))
    loop = PeriodicLoop(mission, np.zeros((3, nx)), gain_input=gain_input, q=qq, inertias=J,
                        integral=integral, field=fld)
    w0 = mission.orbit.rate_rad_s
    # the Riccati equation is solved for x' = S x with the angle integrals in [rad / w0] (an
    # integral in [rad s] is ~1/w0 times an angle and would make X badly scaled)
    sc = np.concatenate([np.ones(6), np.full(nx - 6, w0)])
    A = loop.A[0] * sc[:, None] / sc[None, :]
    B = loop.B[0] * sc[:, None]
    Ws = W / sc[:, None] / sc[None, :]

    def b_m(t):
        if gain_input == "torque":
            return B @ weighted_projection(qq, fld(t))
        return -B @ skew(fld(t))

    t0 = time.perf_counter()
    # periodic convergence to 1e-9 relative (the gains are wanted to rtol = 1e-6; the backward
    # sweeps of a stiff design, e.g. with integral action, have a rounding floor near 1e-10)
    orbits = 1 if periodic_field else span + TAIL_ORBITS
    res = periodic_lqr(A, b_m, Ws, R, orbits * loop.period_s, phases=orbits * phases,
                       rtol=1e-6, tol=1e-9, vectorized=True, closed_loop=periodic_field)
    dt = time.perf_counter() - t0
    K = res.K * sc
    extra = {}
    if not periodic_field:
        K = K[:span * phases]
        schedule = "time"
        extra = {"slots_per_orbit": phases}
    parameters = {"W": W, "R": R, "phases": phases, "W_source": W_src, "R_source": R_src,
                  "gain_input": gain_input, "schedule": schedule, "integral": list(integral),
                  "gain": "phase average of R^-1 B_u(t)' X(t)"}
    info = {"synthesis_time_s": dt, "riccati_periods": res.periods,
            "riccati_convergence": res.convergence}
    if periodic_field:
        info.update({"rho_nominal": res.spectral_radius,
                     "exponents_re_w0": (res.exponents.real / w0).tolist(),
                     "exponents_im_w0": (res.exponents.imag / w0).tolist()})
    else:
        parameters.update({"days": days, "span_orbits": span, "tail_orbits": TAIL_ORBITS,
                           "field": (fld.to_dict() if hasattr(fld, "to_dict")
                                     else {"model": type(fld).__name__})})
        info["note"] = ("time table along the design field (not periodic): no Floquet "
                        "multipliers; bound the loop with rm.joint_spectral_radius")
    return Design(K=K, q=qq, kind="periodic-lqr", inertia_kgm2=J, parameters=parameters,
                  info=info, mission=mission.name, gain_input=gain_input, schedule=schedule,
                  integral=integral, **extra)
