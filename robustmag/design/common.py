"""The :class:`Design` type shared by every design routine (LQR, Wood-Chen, LMI)."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import InputError


DESIGN_KINDS = ("lqr", "wood-chen", "lmi", "lmi+tuned", "lqr+tuned", "periodic-lqr",
                "periodic-lqr+tuned", "custom")
"""Kinds of design; a gain changed after its synthesis (tuning) says so in its kind."""


@dataclass(frozen=True)
class Design:
    """A state-feedback attitude controller through the weighted projection.

    With ``gain_input="torque"`` the ideal torque is ``T_mi = -K x`` (x = [roll, pitch, yaw,
    rates], orbit axes), mapped to the realisable torque ``Gamma(q, b) T_mi`` and commanded as the
    dipole ``b x T_mr / |b|^2``; with ``gain_input="dipole"`` the gain commands the dipole
    ``m = -K x`` [A m^2] directly. A periodic design holds N gains, piecewise constant on
    ``[k T / N, (k + 1) T / N)`` from the ascending node (see ``docs/model.md``).

    Attributes
    ----------
    K : ndarray (3, 6) or (N, 3, 6)
        Gain [N m / rad, N m s / rad] (or [A m^2 / rad, ...] for a dipole gain); a periodic
        design stores its N phase gains.
    q : ndarray (3,)
        Projection weights used with this gain.
    kind : str
        One of :data:`DESIGN_KINDS` (``"lqr"``, ``"wood-chen"``, ``"lmi"``, ``"lmi+tuned"``,
        ``"custom"`` ...).
    gamma_bar : ndarray (3, 3) or None
        Averaged projection the design was made on (None for designs that do not use one).
    gamma_bar_variant : str or None
        ``"corrected"``, ``"quadrature"`` or ``"thesis"`` (see docs/averaging.md).
    inertia_kgm2 : ndarray (3, 3)
        Inertia of the design model.
    parameters : dict
        Design parameters (weights, poles, LMI options ...), JSON-serialisable.
    info : dict
        Diagnostics (timings, solver status, verification margins ...), JSON-serialisable.
    mission : str
        Name of the mission the design was made for.
    gain_input : {"torque", "dipole"}
        What the gain commands.
    schedule : {"orbit", "field", "time"}
        What selects the phase gain of a periodic design: ``"orbit"`` the orbit phase from the
        ascending node, ``"field"`` the phase of the measured field in orbit axes,
        ``atan2(b_z / 2, b_x)`` (:func:`~robustmag.model.field.field_phase`; equal to the orbit
        phase in the aligned dipole field, it follows the real field's drift); ``"time"``: the
        gains are a table over time from the field's epoch (``slots_per_orbit`` slots per
        orbit; not periodic: a gain computed along the prediction of a real field). Constant
        designs ignore it.
    slots_per_orbit : int or None
        Slots per orbit of a time-scheduled gain table (None for the other schedules).
    integral : tuple of {"roll", "pitch", "yaw"}
        Integrated angles fed back (integral action): the gain then acts on
        ``[x; z]``, ``z_i = int angle_i dt``, and has ``6 + len(integral)`` columns (the extra
        ones in this order). Empty: a static state feedback.
    cross_track_gains : ndarray (N, 3, nx) or None
        Corrections ``L_k`` of the phase gains by the field's cross-track offset: the gain of
        phase ``k`` at time t is ``K_k + sigma(t) L_k``, ``sigma`` the orbit-averaged cross-track
        field ratio minus that of the dipole of inclination ``cross_track_xi_deg``
        (:func:`~robustmag.model.field.cross_track_offset`; 0 in that dipole, so that every
        result there is the phase gains' own; with ``mirror_xi_deg``, where the switch is on,
        the offset of the mirror image the switched gain acts in). None: no correction.
    cross_track_xi_deg : float or None
        The reference inclination [deg] of ``sigma`` (with ``cross_track_gains``).
    cross_track_gains_negative : ndarray (N, 3, nx) or None
        Corrections ``Ln_k`` of their own where ``sigma(t) < 0`` (the gain ``K_k + sigma(t)
        Ln_k`` there, ``K_k + sigma(t) L_k`` where ``sigma >= 0``: continuous at ``sigma = 0``),
        a correction on each side of the reference inclination. None: ``cross_track_gains`` on
        both sides (a correction linear in ``sigma``).
    mirror_xi_deg : float or None
        Half-orbit mirror switch of a periodic torque gain (N even): while the field's
        orbit-averaged effective inclination is below this value [deg] (the cross-track offset
        against it is positive), the gain of phase ``k + N/2`` acts in place of phase ``k``
        (:meth:`~robustmag.model.loop.PeriodicLoop.mirrored`). The dipole of inclination
        ``180 - xi`` is that of ``xi`` half an orbit later with the opposite sign, so a gain made
        for inclinations above 90 deg, mirrored below 90, acts in a field that crosses 90 deg as
        it acts in its mirror image. None: no switch.
    """

    K: np.ndarray
    q: np.ndarray
    kind: str = "custom"
    gamma_bar: np.ndarray | None = None
    gamma_bar_variant: str | None = None
    inertia_kgm2: np.ndarray | None = None
    parameters: dict = field(default_factory=dict)
    info: dict = field(default_factory=dict)
    mission: str = ""
    gain_input: str = "torque"
    schedule: str = "orbit"
    integral: tuple = ()
    slots_per_orbit: int | None = None
    cross_track_gains: np.ndarray | None = None
    cross_track_xi_deg: float | None = None
    cross_track_gains_negative: np.ndarray | None = None
    mirror_xi_deg: float | None = None

    def __post_init__(self):
        from ..model.loop import (GAIN_INPUTS, GAIN_SCHEDULES, check_cross_track, check_gains,
                                  check_integral, check_slots)
        from ..model.gains import check_cross_track_negative, check_mirror
        integral = check_integral(self.integral)
        object.__setattr__(self, "integral", integral)
        K = check_gains(self.K, "K", 6 + len(integral))
        K = K[0] if K.shape[0] == 1 and np.ndim(self.K) == 2 else K
        if self.kind not in DESIGN_KINDS:
            raise InputError(f"kind: expected one of {DESIGN_KINDS}, got {self.kind!r}", "kind")
        if self.gain_input not in GAIN_INPUTS:
            raise InputError(f"gain_input: expected one of {GAIN_INPUTS}, got {self.gain_input!r}",
                             "gain_input")
        if self.schedule not in GAIN_SCHEDULES:
            raise InputError(f"schedule: expected one of {GAIN_SCHEDULES}, got {self.schedule!r}",
                             "schedule")
        if self.schedule != "time" and self.slots_per_orbit is not None:
            raise InputError(f"slots_per_orbit: only a time-scheduled design (schedule='time') has "
                             f"slots, got {self.slots_per_orbit!r} with schedule={self.schedule!r}",
                             "slots_per_orbit")
        object.__setattr__(self, "slots_per_orbit",
                           check_slots(self.schedule, K.shape[0] if K.ndim == 3 else 1,
                                       self.slots_per_orbit))
        q = np.array(self.q, dtype=float)
        if q.shape != (3,) or not np.all(np.isfinite(q)) or np.any(q <= 0):
            raise InputError(f"q: expected three positive weights, got {q.tolist()}", "q")
        for a in (K, q):
            a.setflags(write=False)
        object.__setattr__(self, "K", K)
        object.__setattr__(self, "q", q)
        if self.gamma_bar is not None:
            object.__setattr__(self, "gamma_bar", np.array(self.gamma_bar, dtype=float))
        if self.inertia_kgm2 is not None:
            object.__setattr__(self, "inertia_kgm2", np.array(self.inertia_kgm2, dtype=float))
        L, xi0 = check_cross_track(self.cross_track_gains, self.cross_track_xi_deg,
                                   self.gains.shape, self.schedule)
        object.__setattr__(self, "cross_track_gains", L)
        object.__setattr__(self, "cross_track_xi_deg", xi0)
        object.__setattr__(self, "cross_track_gains_negative", check_cross_track_negative(
            self.cross_track_gains_negative, L))
        object.__setattr__(self, "mirror_xi_deg", check_mirror(
            self.mirror_xi_deg, self.gains.shape, self.schedule, self.gain_input))

    @property
    def gains(self) -> np.ndarray:
        """The gain as N phase gains (N, 3, nx); N = 1 for a constant design (nx = 6 plus the
        integrated angles)."""
        return self.K if self.K.ndim == 3 else self.K[None]

    @property
    def phases(self) -> int:
        """Gain phases per orbit (a time table: its slots per orbit)."""
        return self.slots_per_orbit if self.schedule == "time" else self.gains.shape[0]

    @property
    def periodic(self) -> bool:
        """Whether the gain is scheduled (more than one gain; on the orbit or the field phase,
        or a time table: ``schedule``)."""
        return self.gains.shape[0] > 1

    @property
    def time_span_orbits(self) -> float | None:
        """Orbits from the field's epoch covered by a time-scheduled gain table (else None)."""
        if self.schedule != "time":
            return None
        return self.gains.shape[0] / self.slots_per_orbit

    def __repr__(self) -> str:
        shape = "x".join(str(v) for v in self.K.shape)
        sch = f", schedule={self.schedule!r}" if self.periodic else ""
        sch += f", integral={self.integral!r}" if self.integral else ""
        return (f"Design({self.label!r}, K {shape}, q={self.q.tolist()}, gain_input="
                f"{self.gain_input!r}{sch}, mission={self.mission!r})")

    def with_q(self, q) -> "Design":
        """The same gain applied through other projection weights (the thesis's figs. 5.3/5.4)."""
        from dataclasses import replace
        return replace(self, q=np.array(q, dtype=float),
                       info={**self.info, "q_design": self.q.tolist()})

    def with_schedule(self, schedule: str) -> "Design":
        """The same phase gains selected by another schedule (``"orbit"`` or ``"field"``).

        In the aligned dipole field (no node offset) both select the same gain at every time, so
        the design model's certificates carry over; in the real field the field schedule follows
        the field's phase (see the class notes).
        """
        from dataclasses import replace
        if schedule == self.schedule:
            return self
        return replace(self, schedule=schedule, info={**self.info, "schedule_design": self.schedule})

    @property
    def label(self) -> str:
        """Short human-readable label."""
        q1 = self.q[0] / self.q[2]
        v = f", {self.gamma_bar_variant}" if self.gamma_bar_variant else ""
        p = f", {self.phases} phases" if self.periodic else ""
        g = ", dipole gain" if self.gain_input == "dipole" else ""
        f = ", field-phase" if self.periodic and self.schedule == "field" else ""
        if self.schedule == "time":
            p = f", time table {self.time_span_orbits:g} orbits x {self.phases} slots"
        i = ", integral " + "/".join(self.integral) if self.integral else ""
        c = ", cross-track" if self.cross_track_gains is not None else ""
        c += " (two-sided)" if self.cross_track_gains_negative is not None else ""
        c += f", mirror < {self.mirror_xi_deg:g} deg" if self.mirror_xi_deg is not None else ""
        return f"{self.kind} (q1={q1:g}{v}{p}{f}{c}{g}{i})"

    def to_dict(self) -> dict:
        """JSON-serialisable form (read back by :meth:`from_dict`)."""
        def arr(a):
            return None if a is None else np.asarray(a).tolist()
        return {"kind": self.kind, "K": arr(self.K), "q": arr(self.q), "gamma_bar": arr(self.gamma_bar),
                "gamma_bar_variant": self.gamma_bar_variant, "inertia_kgm2": arr(self.inertia_kgm2),
                "parameters": _jsonable(self.parameters), "info": _jsonable(self.info),
                "mission": self.mission, "gain_input": self.gain_input, "schedule": self.schedule,
                "integral": list(self.integral), "slots_per_orbit": self.slots_per_orbit,
                **({} if self.cross_track_gains is None else {
                    "cross_track_gains": arr(self.cross_track_gains),
                    "cross_track_xi_deg": self.cross_track_xi_deg}),
                **({} if self.cross_track_gains_negative is None else {
                    "cross_track_gains_negative": arr(self.cross_track_gains_negative)}),
                **({} if self.mirror_xi_deg is None else {"mirror_xi_deg": self.mirror_xi_deg})}

    @classmethod
    def from_dict(cls, data: dict) -> "Design":
        """Inverse of :meth:`to_dict`; raises InputError on a malformed dict."""
        if not isinstance(data, dict) or "K" not in data or "q" not in data:
            raise InputError("design: expected a JSON object with at least 'K' (3x6) and 'q' (3)",
                             "design")
        keys = {"kind", "K", "q", "gamma_bar", "gamma_bar_variant", "inertia_kgm2", "parameters",
                "info", "mission", "gain_input", "schedule", "integral", "slots_per_orbit",
                "cross_track_gains", "cross_track_xi_deg", "cross_track_gains_negative",
                "mirror_xi_deg", "provenance"}
        unknown = set(data) - keys
        if unknown:
            raise InputError(f"design: unknown field(s) {sorted(unknown)}", "design")
        data = dict(data)
        if "provenance" in data:                     # shipped design files carry their history
            data["info"] = {**(data.get("info") or {}), "provenance": data.pop("provenance")}
        return cls(**{k: data[k] for k in keys if k in data})

    def save(self, path: str | Path) -> Path:
        """Write the design as JSON (atomically)."""
        from ..serialize import atomic_write_text
        return atomic_write_text(path, json.dumps(self.to_dict(), indent=2))

    @classmethod
    def load(cls, path: str | Path) -> "Design":
        """Read a design JSON file written by :meth:`save`."""
        from ..serialize import read_json_file
        return cls.from_dict(read_json_file(path, "design file", "design"))


from ..serialize import jsonable  # noqa: E402


def _jsonable(obj):
    return jsonable(obj, nonfinite="keep")


def weight_matrix(w, n: int, name: str, positive: bool) -> np.ndarray:
    """Validate a weight: ``n`` diagonal entries or an (n, n) symmetric matrix, PSD (or PD)."""
    w = np.asarray(w, dtype=float)
    if w.shape == (n,):
        w = np.diag(w)
    if w.shape != (n, n) or not np.all(np.isfinite(w)):
        raise InputError(f"{name}: expected {n} diagonal weights or an ({n}, {n}) matrix, got shape "
                         f"{w.shape}", name)
    if not np.allclose(w, w.T):
        raise InputError(f"{name}: expected a symmetric weight matrix", name)
    ev = np.linalg.eigvalsh(w)
    if (positive and ev.min() <= 0) or (not positive and ev.min() < -1e-14 * max(1, ev.max())):
        kind = "positive definite" if positive else "positive semidefinite"
        raise InputError(f"{name}: expected a {kind} weight, got eigenvalues {ev.tolist()}", name)
    return w
