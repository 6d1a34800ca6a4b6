"""The true periodic closed loop of the satellite: one object used by every layer.

``dx/dt = A(J) x + B(J) [T_c(t, x) + m0 x b(t) - T_hold(J)]``

* ``A(J), B(J)``: the linearised attitude model about the orbit frame (see
  :func:`robustmag.model.dynamics.linear_matrices`);
* ``T_c = -F(t) x`` the control torque. With ``gain_input="torque"`` the gain gives the ideal
  torque ``T_i = -K(t) x``, realised through the weighted projection:
  ``F(t) = Gamma(q, b(t)) K(t)`` and the dipole ``m = b x T_c / |b|^2``. With
  ``gain_input="dipole"`` the gain commands the dipole ``m = -K(t) x`` directly and
  ``T_c = m x b``, so ``F(t) = -[b(t)]x K(t)``;
* ``K(t)`` piecewise constant over ``N`` equal phases of the orbit from the ascending node:
  ``K(t) = K_k`` on ``[k T / N, (k + 1) T / N)`` (``N = 1``: a constant gain); with
  ``schedule="field"`` the phase is that of the field the loop measures,
  ``phi = atan2(b_z / 2, b_x)`` (:func:`~robustmag.model.field.field_phase`), and
  ``K(t) = K_k`` while ``phi(t)`` is in ``[2 pi k / N, 2 pi (k + 1) / N)`` -- the same gain at
  every time in the aligned dipole field from its node, the field's own phase in the real one;
  with ``schedule="time"`` the gains are a **table over time** from the field's epoch, not
  periodic: ``M`` slots of ``T / N`` each (``N`` = ``slots_per_orbit``), ``K(t) = K_k`` on
  ``[k T / N, (k + 1) T / N)`` for ``0 <= k < M`` (a gain computed along a real field's
  prediction, :func:`~robustmag.design.periodic_lqr.design_periodic_lqr`); such a loop has no
  Floquet multipliers or periodic steady state (its certificate is the joint spectral radius of
  its one-orbit maps) and a time outside the table is an error;
* ``m0 x b`` the residual-dipole torque and ``T_hold`` the **holding torque**: the constant
  torque that holds the orbit-frame attitude of a satellite with products of inertia
  (``w0^2 [4 J23, -3 J13, -J12]``, :func:`robustmag.model.dynamics.holding_torque`); with no
  actuator supplying it, it acts on the loop as the disturbance ``-T_hold``.

Controller states: a design with ``integral=("yaw", ...)`` also feeds back the integrals of
those angles, ``z_i = int angle_i dt``; the loop's state is then ``[x; z]`` of dimension
``nx = 6 + len(integral)`` (``dz/dt = C_z x``, :meth:`PeriodicLoop.integrator_input`), the gains
are (N, 3, nx) and every method below works on that state. In the periodic steady state the
integrated angles have zero orbit mean (``z(T) = z(0)``). The loop (also its sampled-data
certificate) integrates them exactly with the plant; the simulated sampled controller accumulates
``Ts angle_k`` at its samples instead, a difference of order ``Ts / T``.

The loop is batched over inertias (leading axis ``n``). Its methods give the frozen-time
matrices, the Floquet multipliers (continuous loop, or the lifted sampled-data loop with a
zero-order hold of the dipole), the orbit-averaged LTI model, and the affine RK4 maps of one
orbit used by the linear simulation and the periodic steady state. Theory: ``docs/model.md`` and
``docs/certificates.md``.
"""

from __future__ import annotations

import math
import warnings

import numpy as np

from ..errors import InputError
from ..periodic import floquet
from .allocation import dipole_command, weighted_projection
from .dynamics import linear_matrices
from .field import DipoleField, cross_track_offset, field_phase, mirror_switched
from .gains import (ANGLE_NAMES, GAIN_INPUTS, GAIN_SCHEDULES, check_cross_track,
                    check_cross_track_negative, check_gains, check_integral, check_mirror,
                    check_slots, residual_dipole)
from .loop_sampled import SampledDataMixin, sample_count, skew

__all__ = ["ANGLE_NAMES", "DEFAULT_METHOD", "DEFAULT_RTOL", "GAIN_INPUTS", "GAIN_SCHEDULES",
           "PeriodicLoop", "check_cross_track", "check_gains", "check_integral", "gain_of",
           "residual_dipole", "check_slots", "sample_count", "skew"]

_MAX_FAST_STEPS = 8192          # segments per orbit beyond which a fast loop gets one fixed evaluation          # memory of the exact sampled-data maps per chunk of inertias
DEFAULT_RTOL = 1e-6
DEFAULT_METHOD = "magnus6"


def _check_inertias(J):
    J = np.asarray(J, dtype=float)
    if J.shape[-2:] != (3, 3) or J.ndim not in (2, 3):
        raise InputError(f"inertias: expected a (3, 3) inertia or an (n, 3, 3) batch [kg m^2], got "
                         f"shape {J.shape}", "inertias")
    if not np.all(np.isfinite(J)):
        raise InputError("inertias: expected finite inertias, got NaN or inf entries", "inertias")
    Jb = J if J.ndim == 3 else J[None]
    if not np.allclose(Jb, np.swapaxes(Jb, 1, 2), rtol=1e-12, atol=0.0):
        raise InputError("inertias: expected symmetric inertia matrices", "inertias")
    ev = np.linalg.eigvalsh(Jb)
    if np.any(ev[:, 0] <= 0):
        k = int(np.argmin(ev[:, 0]))
        raise InputError(f"inertias: expected positive definite inertias, got eigenvalues "
                         f"{ev[k].tolist()} at index {k}", "inertias")
    return Jb, J.ndim == 3


def gain_of(design, mission=None, q=None, gain_input=None, states: int = 6):
    """``(gains (N, 3, states), q, gain_input)`` of a design, a loop or a bare gain array
    (``states``: 6 plus the number of integrated angles).

    A bare array needs projection weights for a torque gain: ``q`` if given, else the mission's
    (``controller.q``) with a warning saying so. A python-control static gain (a ``StateSpace``
    without states, ``u = D x``) is read as ``K = -D``.
    """
    if isinstance(design, PeriodicLoop):
        return design.gains, design.q, design.gain_input
    if hasattr(design, "gains") and hasattr(design, "q") and hasattr(design, "gain_input"):
        gi = design.gain_input if gain_input is None else gain_input
        qq = design.q if q is None else q
        return (check_gains(design.gains, "design gains", states), np.asarray(qq, dtype=float),
                gi)
    if hasattr(design, "nstates") and hasattr(design, "D"):          # python-control system
        if design.nstates != 0 or np.shape(design.D) != (3, 6):
            raise InputError(f"design: a python-control system is accepted only as a static gain "
                             f"u = D x with D of shape (3, 6), got {design.nstates} states and D "
                             f"of shape {np.shape(design.D)}", "design")
        design = -np.asarray(design.D, dtype=float)
    if isinstance(design, (np.ndarray, list, tuple)):
        K = check_gains(design, "design", states)
        gi = "torque" if gain_input is None else gain_input
        if q is None:
            if gi == "torque":
                if mission is None:
                    raise InputError("q: a bare torque gain needs the projection weights q it was "
                                     "designed with; pass q=...", "q")
                q = mission.controller.q
                warnings.warn(f"a bare gain array is applied through the weighted projection with "
                              f"the mission's weights q = {np.asarray(q).tolist()}; pass q= (or "
                              f"a Design) to choose them", UserWarning, stacklevel=3)
            else:
                q = np.ones(3)
        return K, np.asarray(q, dtype=float), gi
    raise InputError(f"design: expected a robustmag Design, a PeriodicLoop or a (3, 6) / (N, 3, 6) "
                     f"gain array, got {type(design).__name__}", "design")


class PeriodicLoop(SampledDataMixin):
    """The true periodic closed loop of a mission with a given gain.

    Parameters
    ----------
    mission : Mission
        The mission (orbit, inertia, residual dipole, controller sample time).
    design : Design, array_like (3, 6) or (N, 3, 6), or PeriodicLoop
        The gain: a :class:`~robustmag.Design`, or a bare gain (constant or periodic, piecewise
        constant over N equal phases from the ascending node; see the module notes).
    q : array_like (3,), optional
        Projection weights (torque gains); default the design's, or the mission's for a bare
        array (with a warning).
    gain_input : {"torque", "dipole"}, optional
        What the gain commands; default the design's (``"torque"`` for a bare array).
    field : object, optional
        Field model with ``period_s`` and ``__call__(t) -> (..., 3)`` [T] in orbit axes; default
        the mission's dipole (:class:`~robustmag.model.field.DipoleField`).
    inertias : array_like (3, 3) or (n, 3, 3), optional
        Inertia(s) of the loop [kg m^2]; default the mission's design inertia.
    residual_dipole_Am2 : None, float or array_like (3,)
        Residual dipole [A m^2]: None -> the mission's; 0 switches it off.
    holding_torque : bool
        Include the holding torque of the products of inertia (as the disturbance ``-T_hold``).
    schedule : {"orbit", "field", "time"}, optional
        What selects the phase gain of a periodic gain (module notes); default the design's
        (``"orbit"`` for a bare array).
    slots_per_orbit : int, optional
        ``schedule="time"``: gain slots per orbit ``N`` (slot ``k`` on ``[k T / N, (k + 1) T / N)``
        from the field's epoch); default the design's.
    integral : sequence of {"roll", "pitch", "yaw"}, optional
        Integrated angles of the controller (module notes, "Controller states"); default the
        design's (none for a bare array). The gains then have ``6 + len(integral)`` columns.
    """

    def __init__(self, mission, design, *, q=None, gain_input=None, field=None, inertias=None,
                 residual_dipole_Am2=None, holding_torque: bool = True, schedule=None,
                 integral=None, slots_per_orbit=None):
        from ..mission import Mission, load_mission
        if not isinstance(mission, Mission):
            mission = load_mission(mission)
        self.mission = mission
        self.integral = check_integral(getattr(design, "integral", ()) if integral is None
                                       else integral)
        K, qq, gi = gain_of(design, mission, q, gain_input, 6 + len(self.integral))
        if gi not in GAIN_INPUTS:
            raise InputError(f"gain_input: expected one of {GAIN_INPUTS}, got {gi!r}", "gain_input")
        if qq.shape != (3,) or not np.all(np.isfinite(qq)) or np.any(qq <= 0):
            raise InputError(f"q: expected three positive projection weights, got {qq.tolist()}", "q")
        self.gains, self.q, self.gain_input = K, qq, gi
        self.schedule = getattr(design, "schedule", "orbit") if schedule is None else schedule
        if self.schedule not in GAIN_SCHEDULES:
            raise InputError(f"schedule: expected one of {GAIN_SCHEDULES}, got {self.schedule!r}",
                             "schedule")
        self.gains.setflags(write=False)
        self.slots_per_orbit = check_slots(self.schedule, K.shape[0], getattr(
            design, "slots_per_orbit", None) if slots_per_orbit is None else slots_per_orbit)
        self.cross_track_gains, self.cross_track_xi_deg = check_cross_track(
            getattr(design, "cross_track_gains", None), getattr(design, "cross_track_xi_deg", None),
            K.shape, self.schedule)
        self.cross_track_gains_negative = check_cross_track_negative(
            getattr(design, "cross_track_gains_negative", None), self.cross_track_gains)
        self.mirror_xi_deg = check_mirror(getattr(design, "mirror_xi_deg", None), K.shape,
                                          self.schedule, gi)
        self.field = DipoleField.from_mission(mission) if field is None else field
        if not (callable(self.field) and hasattr(self.field, "period_s")):
            raise InputError("field: expected a field model with period_s and __call__(t) -> (..., 3) "
                             "[T] in orbit axes", "field")
        xi = getattr(self.field, "xi_deg", 90.0)
        if self.schedule == "field" and K.shape[0] > 1 and abs(math.sin(math.radians(xi))) < 0.05:
            raise InputError(f"schedule: a field-phase schedule needs a field that turns in the "
                             f"orbit plane, but the field's inclination is xi = {xi:g} deg (|sin xi| "
                             f"< 0.05): use schedule='orbit'", "schedule")
        if inertias is None:
            inertias = mission.spacecraft.inertia_kgm2
        self.inertias, self.batched = _check_inertias(inertias)
        self.residual_dipole_Am2 = residual_dipole(mission, residual_dipole_Am2)
        if not isinstance(holding_torque, bool):
            raise InputError(f"holding_torque: expected True or False, got {holding_torque!r}",
                             "holding_torque")
        self.include_holding_torque = holding_torque
        self.label = getattr(design, "label", "custom gain")
        A, B, bias = linear_matrices(self.inertias, mission.orbit.rate_rad_s)
        self.A, self.B = self._augmented(A, B)
        self._cache = {}         # inertia-independent data (shared by with_inertias copies)
        # linear_matrices returns the torque acting at the orbit-frame attitude, -T_hold
        self.holding_torque_Nm = -bias
        self._disturbance_const = bias if holding_torque else np.zeros_like(bias)

    # ------------------------------------------------------------------ basics
    def _augmented(self, A, B):
        """The plant with the controller's integrators: ``d/dt z_i = angle_i`` (rows 6 on)."""
        nz = len(self.integral)
        if nz == 0:
            return A, B
        n = A.shape[0]
        Aa = np.zeros((n, 6 + nz, 6 + nz))
        Aa[:, :6, :6] = A
        Aa[:, 6:, :6] = self.integrator_input()
        Ba = np.zeros((n, 6 + nz, 3))
        Ba[:, :6] = B
        return Aa, Ba

    @property
    def integral_indices(self) -> list:
        """State indices (0 roll, 1 pitch, 2 yaw) of the integrated angles, in their order."""
        return [ANGLE_NAMES.index(a) for a in self.integral]

    def integrator_input(self) -> np.ndarray:
        """``C_z`` (n_z, 6) of the controller states ``dz/dt = C_z x`` (the integrated angles)."""
        C = np.zeros((len(self.integral), 6))
        C[np.arange(len(self.integral)), self.integral_indices] = 1.0
        return C

    @property
    def nx(self) -> int:
        """State dimension of the loop: 6 (angles, rates) plus the integrated angles."""
        return 6 + len(self.integral)

    @property
    def period_s(self) -> float:
        return float(self.field.period_s)

    @property
    def phases(self) -> int:
        """Number N of gain phases per orbit (1: constant gain; a time table: its slots per
        orbit, so that integration steps never straddle a gain switch)."""
        return self.slots_per_orbit if self.time_scheduled else self.gains.shape[0]

    @property
    def periodic(self) -> bool:
        """Whether the gain varies with time (periodic phases, or a time table)."""
        return self.gains.shape[0] > 1

    @property
    def time_scheduled(self) -> bool:
        """Whether the gains are a table over time from the field's epoch (module notes)."""
        return self.schedule == "time"

    @property
    def periodic_loop(self) -> bool:
        """Whether the loop is periodic with the orbit: a periodic field and no time table."""
        return bool(getattr(self.field, "periodic", True)) and not self.time_scheduled

    def time_span_s(self) -> tuple:
        """``(start, end)`` [s from the field's epoch] covered by the gain table
        (``(-inf, inf)`` unless time-scheduled)."""
        if not self.time_scheduled:
            return (-math.inf, math.inf)
        return (0.0, self.gains.shape[0] * self.period_s / self.slots_per_orbit)

    @property
    def field_scheduled(self) -> bool:
        """Whether the phase gains are selected by the measured field's phase."""
        return self.periodic and self.schedule == "field"

    def phase_origin_s(self) -> float:
        """A time [s] at which a gain phase starts: 0 for the orbit schedule; for the field
        schedule the time at which the field's phase is 0 (a :class:`DipoleField`: ``eta / w0``).

        The continuous loop's Floquet multipliers (invariant under the start time) are computed
        over ``[t_s, t_s + T]`` from it, so that no integration segment straddles a gain switch.
        """
        if not self.field_scheduled:
            return 0.0
        origin = getattr(self.field, "phase_origin_s", None)
        if origin is None:
            raise InputError(
                f"schedule: the continuous loop of a field-phase-scheduled gain needs a field whose "
                f"phase grows uniformly (a DipoleField), got {type(self.field).__name__}: certify "
                "the sampled-data loop (sample_time_s=) or use schedule='orbit'", "schedule")
        return float(origin)

    @property
    def n(self) -> int:
        """Number of inertias in the batch."""
        return self.inertias.shape[0]

    def with_inertias(self, inertias) -> "PeriodicLoop":
        """The same loop for other inertia(s)."""
        out = PeriodicLoop(self.mission, self, field=self.field, inertias=inertias,
                           integral=self.integral,
                           residual_dipole_Am2=self.residual_dipole_Am2,
                           holding_torque=self.include_holding_torque)._labelled(self.label)
        out._cache = self._cache
        return out

    def _labelled(self, label):
        self.label = label
        return self

    def __repr__(self) -> str:
        kind = f"periodic gain, {self.phases} phases" if self.periodic else "constant gain"
        if self.field_scheduled:
            kind += " on the field phase"
        if self.time_scheduled:
            kind = (f"gain table over {self.time_span_s()[1] / self.period_s:g} orbits "
                    f"({self.slots_per_orbit} slots per orbit)")
        if self.cross_track_gains is not None:
            kind += f", cross-track corrections (xi0 = {self.cross_track_xi_deg:g} deg)"
            if self.cross_track_gains_negative is not None:
                kind += " of their own on each side"
        if self.mirror_xi_deg is not None:
            kind += f", half-orbit mirror below {self.mirror_xi_deg:g} deg"
        if self.integral:
            kind += ", integral of " + "/".join(self.integral)
        return (f"PeriodicLoop(mission={self.mission.name!r}, {self.label!r}, {kind}, "
                f"gain_input={self.gain_input!r}, q={self.q.tolist()}, inertias={self.n}, "
                f"field={type(self.field).__name__}, residual_dipole_Am2="
                f"{self.residual_dipole_Am2.tolist()}, holding_torque={self.include_holding_torque})")

    def describe(self) -> dict:
        """JSON-serialisable description (recorded in results)."""
        fd = self.field.to_dict() if hasattr(self.field, "to_dict") else {"model": repr(self.field)}
        span = ({"slots_per_orbit": self.slots_per_orbit, "slots": int(self.gains.shape[0]),
                 "span_s": self.time_span_s()[1]} if self.time_scheduled else {})
        return {"design": self.label, "phases": self.phases, "gain_input": self.gain_input,
                "schedule": self.schedule, **span, "integral": list(self.integral),
                **({} if self.cross_track_gains is None else {
                    "cross_track_xi_deg": self.cross_track_xi_deg,
                    "cross_track_sides": 1 if self.cross_track_gains_negative is None else 2}),
                **({} if self.mirror_xi_deg is None else {"mirror_xi_deg": self.mirror_xi_deg}),
                "q": self.q.tolist(), "field": fd, "inertias": self.n,
                "residual_dipole_Am2": self.residual_dipole_Am2.tolist(),
                "holding_torque": self.include_holding_torque}

    # ------------------------------------------------------------------ frozen time
    def phase_index(self, t, *, right: bool = False) -> np.ndarray:
        """Gain phase ``k`` active at times ``t`` [s] (``right=True``: the phase of ``[t - 0, t)``,
        for the end point of an interval). The field schedule reads the loop's field at ``t``."""
        if self.gains.shape[0] == 1:
            return np.zeros(np.shape(t), dtype=int)
        if self.time_scheduled:
            s = np.asarray(t, dtype=float) / self.period_s * self.slots_per_orbit
            k = np.ceil(s - 1e-9) - 1 if right else np.floor(s + 1e-9)
            M = self.gains.shape[0]
            bad = (k < 0) | (s > M + 1e-9)           # the table's end point is its last slot's
            k = np.minimum(k, M - 1)
            if np.any(bad):
                tb = float(np.asarray(t, dtype=float).ravel()[np.argmax(np.ravel(bad))])
                a, b = self.time_span_s()
                raise InputError(f"t: {tb:.6g} s from the field's epoch is outside the time-"
                                 f"scheduled gain's table [{a:g}, {b:.6g}] s ({M} slots of "
                                 f"{self.period_s / self.slots_per_orbit:.6g} s); design the gain "
                                 "over a longer span (days=) or start the run earlier", "t")
            return k.astype(int)
        if self.schedule == "field":
            s = field_phase(self.field(t)) / (2 * np.pi) * self.phases
        else:
            s = np.asarray(t, dtype=float) / self.period_s * self.phases
        # a time on a phase boundary (up to rounding: k T / N computed in floating point) starts
        # the next phase
        tol = 1e-9
        k = np.ceil(s - tol) - 1 if right else np.floor(s + tol)
        return self._mirrored_phase(k, t)

    def _mirrored_phase(self, k, t) -> np.ndarray:
        """Phase indices ``k`` (of the times ``t``) mod N, shifted by N / 2 where :meth:`mirrored`."""
        k = np.asarray(k)
        if self.mirror_xi_deg is not None:
            k = k + (self.phases // 2) * self.mirrored(t)
        return np.mod(k, self.phases).astype(int)

    def mirrored(self, t) -> np.ndarray:
        """Whether the half-orbit mirror switch is on at times ``t`` [s] (bool array).

        With ``mirror_xi_deg`` the gain of phase ``k + N/2`` acts in place of phase ``k`` while
        the field's orbit-averaged cross-track ratio says its effective inclination is below
        ``mirror_xi_deg`` (:func:`~robustmag.model.field.cross_track_offset` against that
        inclination > 0). In the dipole of inclination ``180 - xi`` the field is that of ``xi``
        half an orbit later with the sign changed, ``b(180 - xi, t) = -b(xi, t + T/2)``, and the
        weighted projection is even in ``b``: the mirrored torque gain makes the loop at ``180 -
        xi`` the loop at ``xi`` shifted by half an orbit (the same multipliers). Without the
        switch: all False."""
        if self.mirror_xi_deg is None:
            return np.zeros(np.shape(t), dtype=bool)
        return mirror_switched(self.field, t, self.mirror_xi_deg)

    def gain(self, t, *, phase=None) -> np.ndarray:
        """Gain ``K(t)`` (..., 3, nx) at times t (or at given phase indices; with cross-track
        corrections ``K_k + sigma(t) L_k``, :meth:`cross_track`; with corrections of their own
        where ``sigma < 0``, ``K_k + sigma(t) Ln_k`` there)."""
        k = self.phase_index(t) if phase is None else np.asarray(phase)
        if self.cross_track_gains is None:
            return self.gains[k]
        s = self.cross_track(t)
        L = self.cross_track_gains[k]
        if self.cross_track_gains_negative is not None:
            L = np.where((s < 0)[..., None, None], self.cross_track_gains_negative[k], L)
        return self.gains[k] + s[..., None, None] * L

    def corrections_record(self) -> dict:
        """The cross-track corrections as results record them (``{}`` without corrections)."""
        if self.cross_track_gains is None:
            return {}
        Ln = self.cross_track_gains_negative
        return {"cross_track_gains": self.cross_track_gains.tolist(),
                "cross_track_xi_deg": self.cross_track_xi_deg,
                **({} if Ln is None else {"cross_track_gains_negative": Ln.tolist()})}

    def cross_track(self, t) -> np.ndarray:
        """The field's cross-track offset ``sigma(t)`` read by the gain's corrections
        (:func:`~robustmag.model.field.cross_track_offset`; with the mirror switch the offset of
        the mirror image where the switch is on; zeros without corrections)."""
        if self.cross_track_gains is None:
            return np.zeros(np.shape(t))
        return cross_track_offset(self.field, t, self.cross_track_xi_deg, self.mirror_xi_deg)

    def feedback(self, t, *, phase=None) -> np.ndarray:
        """``F(t)`` (..., 3, nx) of the control torque ``T_c = -F(t) x`` at times t."""
        b = self.field(t)
        K = self.gain(t, phase=phase)
        if self.gain_input == "torque":
            return weighted_projection(self.q, b) @ K
        return -skew(b) @ K

    def closed_loop(self, t, *, phase=None) -> np.ndarray:
        """Frozen-time closed-loop matrices ``A(J) - B(J) F(t)``.

        Scalar t -> (n, nx, nx); a 1-D array of m times -> (n, m, nx, nx) (the convention of the
        generic Floquet kernels; ``nx = 6`` plus the integrated angles).
        """
        t = np.asarray(t, dtype=float)
        F = self.feedback(t, phase=phase)
        if t.ndim == 0:
            return self.A - self.B @ F
        out = np.repeat(self.A[:, None], t.size, axis=1)
        out[..., 3:6, :] -= self.B[:, None, 3:6, :] @ F[None]
        return out

    def disturbance_torque(self, t) -> np.ndarray:
        """Disturbance torque (n, ..., 3) [N m]: ``m0 x b(t) - T_hold``."""
        t = np.asarray(t, dtype=float)
        tm = np.cross(self.residual_dipole_Am2, self.field(t))                # t.shape + (3,)
        c = self._disturbance_const.reshape((self.n,) + (1,) * t.ndim + (3,))
        return tm[None] + c

    def control(self, t, x):
        """Control torque ``T_c`` and dipole ``m`` (both (..., 3)) for states x (..., nx) at t.

        ``t`` broadcasts against the leading axes of ``x``; no saturation.
        """
        t = np.asarray(t, dtype=float)
        b = self.field(t)
        K = self.gain(t)
        u = -np.einsum("...ij,...j->...i", K, x)
        if self.gain_input == "torque":
            torque = np.einsum("...ij,...j->...i", weighted_projection(self.q, b), u)
            return torque, dipole_command(torque, b)
        return np.cross(u, b), u

    def require_periodic_field(self, what: str) -> None:
        """Raise :class:`InputError` if the loop's field is not periodic (``field.periodic``) or
        its gain is a time table (not periodic either)."""
        if self.time_scheduled:
            raise InputError(
                f"{what} need a periodic loop, but this gain is a table over time "
                f"({self.gains.shape[0]} slots from the field's epoch, schedule='time'): bound "
                "the loop with rm.joint_spectral_radius, or simulate it (rm.simulate, "
                "rm.monte_carlo)", "design")
        if not getattr(self.field, "periodic", True):
            raise InputError(
                f"{what} need a periodic field, but this loop's field is "
                f"{getattr(self.field, 'name', type(self.field).__name__)!r} (not periodic with "
                "the orbit): certify or design on the periodic model (the default "
                "rm.load_mission(name)), on members of rm.field_family(mission), or bound the real "
                "loop with rm.joint_spectral_radius", "field")

    def bandwidth_rad_s(self, samples: int = 64) -> float:
        """Largest frozen-time closed-loop eigenvalue modulus [rad/s] over the orbit and batch
        (at ``samples`` equally spaced times ``k T / samples``)."""
        t = np.arange(samples) * self.period_s / samples
        return float(np.max(np.abs(np.linalg.eigvals(self.closed_loop(t)))))

    # ------------------------------------------------------------------ Floquet
    def multipliers(self, sample_time_s=None, *, rtol: float = DEFAULT_RTOL, steps=None,
                    method=None, eig: str = "auto", min_steps=None):
        """Floquet multipliers of the loop (batched): a :class:`~robustmag.periodic.floquet.FloquetResult`.

        Parameters
        ----------
        sample_time_s : float, optional
            None: the continuous loop. A sample time [s]: the lifted sampled-data loop with
            ``N_s = round(T / Ts)`` samples per orbit and a zero-order hold of the dipole
            (``info.samples`` is N_s; the effective sample time is ``T / N_s``).
        rtol, steps, method, eig
            As in :func:`robustmag.floquet_multipliers` (``steps``: segments per orbit for the
            continuous loop, sub-steps per sample for the sampled one). ``method`` None:
            ``"magnus6"`` for the continuous loop; for the sampled loop ``"exact"`` --
            closed-form zero-order-hold maps (:meth:`zoh_factors`) -- when the field provides
            its harmonics (the dipole does), else ``"magnus6"``. With periodic gains the
            continuous loop's segments are kept a multiple of the gain phases, so that no
            integration step straddles a gain switch.
        min_steps : int, optional
            Continuous loop: first resolution of the adaptive refinement. Default: enough
            segments per orbit for ``h max|eig(A - B F(t))| <= 4`` (the frozen-time bandwidth),
            so a fast loop never overflows its one-segment factors; a loop that would need more
            than 8192 segments (far faster than the orbit, where the averaged design model
            does not hold) gets a bounded evaluation in the log domain (:meth:`_fast`), and its
            error estimate decides the verdict.

        A computation that fails on non-finite numbers (a loop so unstable that its factors
        overflow) returns ``spectral_radius = inf`` with ``error_estimate = inf``: a verdict of
        "undecided", never "stable".
        """
        self.require_periodic_field("Floquet multipliers")
        if sample_time_s is not None:
            if method is None:
                method = "exact" if hasattr(self.field, "harmonics") else DEFAULT_METHOD
            if method == "exact" and steps is not None:
                raise InputError("steps: the exact sampled-data maps have no integration steps; "
                                 "drop steps or choose method='magnus6'", "steps")
            return self._sampled(sample_time_s, rtol, steps, method, eig)
        if method is None:
            method = DEFAULT_METHOD
        if steps is None:
            with np.errstate(all="ignore"):
                bw = self.bandwidth_rad_s()
            need = int(math.ceil(bw * self.period_s / 4)) if math.isfinite(bw) else _MAX_FAST_STEPS
            if need > _MAX_FAST_STEPS:
                # a loop far faster than the orbit (outside the averaging's validity): a bounded
                # evaluation in the log domain; its error estimate decides
                return self._squeezed(self._fast(method, rtol))
            else:
                min_steps = max(filter(None, (min_steps, need)), default=None)
        try:
            with np.errstate(over="ignore", invalid="ignore"):
                _, info = floquet.floquet_multipliers(
                    self._aligned_closed_loop(), self.period_s, steps=steps, method=method, eig=eig, rtol=rtol,
                    vectorized=True, segments=self.phases, min_steps=min_steps, return_info=True)
        except InputError:
            raise
        except (ValueError, np.linalg.LinAlgError, FloatingPointError):
            info = self._failed(method, rtol)
        return self._squeezed(info)

    def _aligned_closed_loop(self):
        """``t -> A_cl(t_s + t)`` with ``t_s`` = :meth:`phase_origin_s` (the loop itself when 0)."""
        ts = self.phase_origin_s()
        if ts == 0.0:
            return self.closed_loop
        return lambda t: self.closed_loop(np.asarray(t, dtype=float) + ts)

    def _fast(self, method, rtol):
        """Multipliers of a loop too fast for the adaptive refinement, from log-moduli.

        The exponents at ``S = 8192`` and ``S/2`` segments (product route, renormalised, so that
        a multiplier beyond the double range keeps a finite log-modulus ``L``). The reported
        radius is ``rho = exp(min(L, 700))`` with the error ``rho (1 - exp(-|L_S - L_S/2|))``:
        ``rho - error`` is then a lower bound of the true radius as far as the two-resolution
        estimate holds, so a certainly unstable loop is called unstable even when its
        multiplier overflows.
        """
        seg = self.phases
        fine = max(seg, _MAX_FAST_STEPS // 2 - (_MAX_FAST_STEPS // 2) % seg)
        coarse = max(seg, fine // 2 - (fine // 2) % seg)
        logs, infos = [], []
        try:
            with np.errstate(all="ignore"), warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                for st in (fine, coarse):
                    ex, info = floquet.floquet_exponents(self._aligned_closed_loop(), self.period_s, steps=st,
                                                         method=method, eig="product", rtol=rtol,
                                                         vectorized=True, return_info=True)
                    logs.append(np.max(np.atleast_2d(ex).real, axis=-1) * self.period_s)
                    infos.append(info)
        except InputError:
            raise
        except (ValueError, np.linalg.LinAlgError, FloatingPointError):
            return self._failed(method, rtol)
        L, Lc = logs
        info = infos[0]
        rho = np.exp(np.minimum(L, 700.0))
        err = rho * -np.expm1(-np.abs(L - Lc))
        bad = ~(np.isfinite(L) & np.isfinite(Lc))
        rho[bad], err[bad] = np.inf, np.inf
        import dataclasses
        return dataclasses.replace(info, spectral_radius=rho, error_estimate=err, converged=False)

    def _failed(self, method, rtol):
        """The result of a computation that met non-finite numbers: rho = inf, error = inf."""
        n = self.n
        nx = self.nx
        spec = floquet._Spectrum(np.full((n, nx), np.inf + 0j), np.full((n, nx), np.inf),
                                 np.zeros((n, nx)), np.zeros(n, dtype=bool), np.full(n, np.inf))
        return floquet._result(spec, np.full(n, np.inf), (n,), 0, method, rtol, False, None)

    def spectral_radius(self, sample_time_s=None, **kw):
        """``max |multiplier|`` (float, or (n,) for a batch)."""
        return self.multipliers(sample_time_s, **kw).spectral_radius

    def _squeezed(self, info):
        if self.batched:
            return info
        import dataclasses
        one = lambda v: v[0] if np.ndim(v) and np.shape(v)[0] == 1 else v  # noqa: E731
        return dataclasses.replace(
            info, multipliers=one(info.multipliers), spectral_radius=float(one(info.spectral_radius)),
            error_estimate=float(one(info.error_estimate)),
            product_condition=float(one(info.product_condition)))

    # ------------------------------------------------------------------ averaged model
    def averaged_feedback(self, intervals_per_orbit: int = 256) -> np.ndarray:
        """Orbit average ``F_bar = (1/T) int_0^T F(t) dt`` (3, nx).

        Composite 16-point Gauss-Legendre on at least ``intervals_per_orbit`` equal intervals,
        each inside one gain phase (F is smooth there; with strongly unequal projection weights
        it has sharp peaks, hence the fine default; tested against the closed-form average).
        """
        x, w = np.polynomial.legendre.leggauss(16)
        N, T = self.phases, self.period_s
        sub = max(1, -(-intervals_per_orbit // N))           # intervals per phase
        m = N * sub
        k = np.repeat(np.arange(m), x.size)
        t = (k + (np.tile(x, m) + 1) / 2) * T / m + self.phase_origin_s()
        F = self.feedback(t, phase=self._mirrored_phase(k // sub, t))
        return np.einsum("m,mij->ij", np.tile(w, m) / (2 * m), F)

    def averaged(self, index: int = 0):
        """The orbit-averaged LTI closed loop as a python-control ``StateSpace``.

        ``dx/dt = (A(J) - B(J) F_bar) x + B(J) w`` with the disturbance torque ``w`` [N m] as
        input and the full state as output, at inertia ``index`` of the batch. For a constant
        torque gain ``F_bar = Gamma_bar(q) K`` with the exact orbit average of the projection.
        """
        import control
        F = self.averaged_feedback()
        A = self.A[index] - self.B[index] @ F
        return control.ss(A, self.B[index], np.eye(self.nx), np.zeros((self.nx, 3)))

    # ------------------------------------------------------------------ RK4 maps
    def steps_for(self, steps_per_orbit: int) -> int:
        """The RK4 steps per orbit actually used: ``steps_per_orbit`` rounded up to a multiple of
        the gain phases (so that every step lies inside one phase)."""
        N = self.phases
        return int(math.ceil(steps_per_orbit / N) * N)

    def rk4_maps(self, steps_per_orbit: int, *, index=slice(None)) -> np.ndarray:
        """RK4 steps of one orbit as affine maps of ``z = [x; 1]``: (n, S, nx + 1, nx + 1).

        ``S = steps_for(steps_per_orbit)``; step ``k`` covers ``[k h, (k + 1) h)``, ``h = T / S``,
        and uses the gain of its phase at all three RK4 stages.
        """
        S = self.steps_for(steps_per_orbit)
        h = self.period_s / S
        t = np.arange(S) * h
        phase = self.phase_index(t + h / 2)
        nodes = [(self.feedback(tt, phase=phase), self.field(tt)) for tt in (t, t + h / 2, t + h)]
        return self.rk4_affine_steps(nodes, h, index)

    def rk4_affine_steps(self, nodes, h: float, index=slice(None)) -> np.ndarray:
        """RK4 steps (b, S, nx + 1, nx + 1) of the affine loop ``[x; 1]`` from its values at the nodes.

        ``nodes``: three pairs ``(F, b)`` -- feedback matrices (S, 3, nx) and field (S, 3) [T] at
        the start, middle and end of the S steps of length ``h`` [s]; ``index`` selects the
        inertias. ``K1 = Z(t)``, ``K2 = Z(t + h/2) (I + h/2 K1)``, ``K3 = Z(t + h/2) (I + h/2 K2)``,
        ``K4 = Z(t + h) (I + h K3)``, step ``I + h/6 (K1 + 2 K2 + 2 K3 + K4)``.
        """
        A, B = self.A[index], self.B[index]
        c = self._disturbance_const[index]
        maps = []
        nx = self.nx
        for F, b in nodes:
            Acl = A[:, None] - np.einsum("bij,njk->bnik", B, F)                  # (b, S, nx, nx)
            w = np.cross(self.residual_dipole_Am2, b)[None] + c[:, None]
            Z = np.zeros(Acl.shape[:2] + (nx + 1, nx + 1))
            Z[..., :nx, :nx] = Acl
            Z[..., :nx, nx] = np.einsum("bij,bnj->bni", B, w)
            maps.append(Z)
        Z0, Zh, Z1 = maps
        eye = np.eye(nx + 1)
        K1 = Z0
        K2 = Zh @ (eye + h / 2 * K1)
        K3 = Zh @ (eye + h / 2 * K2)
        K4 = Z1 @ (eye + h * K3)
        return eye + h / 6 * (K1 + 2 * K2 + 2 * K3 + K4)

    def one_orbit_map(self, steps_per_orbit: int = 1000):
        """The affine RK4 one-orbit map ``x(T) = Phi x(0) + c``: ``(Phi (n, nx, nx), c (n, nx))``."""
        M = self.rk4_maps(steps_per_orbit)
        nx = self.nx
        P = np.broadcast_to(np.eye(nx + 1), (M.shape[0], nx + 1, nx + 1)).copy()
        with np.errstate(all="ignore"):
            for k in range(M.shape[1]):
                P = M[:, k] @ P
        return P[:, :nx, :nx], P[:, :nx, nx]
