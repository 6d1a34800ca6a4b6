"""Result type of every simulation (linear or nonlinear, single or batched)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .. import validate
from ..serialize import jsonable
from .metrics import orbit_amplitude, settling_orbits, steady_amplitude

#: The small-angle limit [rad]: beyond 90 deg the linear model is not valid (the reports call a
#: linear run beyond it "left the small-angle range", a nonlinear one "tumbled").
DIVERGENCE_ANGLE_RAD = np.pi / 2
#: Default tumble threshold [deg]: a run whose |angle| exceeds it at some output time has lost
#: the attitude (``tumbled``).
TUMBLE_DEG = 30.0


def beyond_small_angles(diverged, max_angle_deg) -> np.ndarray:
    """Runs that diverged or had some ``|angle|`` beyond 90 deg (:data:`DIVERGENCE_ANGLE_RAD`):
    their settling time is +inf, and the Monte Carlo summary counts their metrics as +inf."""
    limit = np.rad2deg(DIVERGENCE_ANGLE_RAD)
    return np.asarray(diverged, dtype=bool) | np.any(np.asarray(max_angle_deg) > limit, axis=-1)


def check_tumble_deg(value) -> float:
    """The tumble threshold [deg]: a number in (0, 180]."""
    return validate.number(value, "tumble_deg", lo=0.0, hi=180.0, open_lo=True, unit="deg")


@dataclass(frozen=True)
class SimulationResult:
    """Time histories and the metrics of the thesis (Introzzi 2010, see docs/references.md).

    Histories may carry a leading batch axis (Monte Carlo); :meth:`item` extracts one run.

    Attributes
    ----------
    t_s : ndarray (n_t,)
        Time [s].
    x : ndarray (..., n_t, 6)
        State: roll, pitch, yaw [rad] relative to the orbit frame, and their rates [rad/s].
    dipole_Am2 : ndarray (..., n_t, 3)
        Commanded (after saturation, if any) dipole [A m^2], body axes.
    control_torque_Nm : ndarray (..., n_t, 3)
        Magnetic control torque m x b [N m].
    disturbance_torque_Nm : ndarray (..., n_t, 3)
        Residual-dipole (and aerodynamic, nonlinear model) torque [N m].
    period_s : float
        Orbit period [s].
    steady_amplitude_deg : ndarray (..., 3)
        max |angle| over the last 2 orbits [deg] (roll, pitch, yaw).
    settling_orbits_axis : ndarray (..., 3)
        Settling time per axis [orbits] (definition in :mod:`robustmag.simulation.metrics`);
        +inf for a run that diverged or went beyond 90 deg.
    settling_orbits : ndarray (...) or float
        Max over the axes.
    peak_dipole_Am2, steady_dipole_Am2 : ndarray (..., 3)
    saturation_fraction : ndarray (...) or float
        Fraction of samples with some axis at the magnetorquer limit.
    diverged : ndarray (...) of bool, or bool
        The numerical solution blew up: a non-finite state (overflow or NaN) at some output.
    inertia_kgm2 : ndarray (..., 3, 3) or None
        Simulated inertia [kg m^2], body axes.
    inputs : dict
        Everything needed to reproduce the run (seeds, orbits, disturbances, field, ``t0_s``...).
    orbit_amplitude_deg : ndarray (..., n_orbits, 3)
        ``max |angle|`` [deg] (roll, pitch, yaw) over every orbit of the run: orbit ``j`` holds
        the outputs with ``j T <= t_s < (j + 1) T`` (the last, possibly partial, orbit also the
        final output); ``n_orbits = ceil(duration / T)``. Non-finite angles count as +inf.
    max_angle_deg : ndarray (..., 3)
        ``max |angle|`` [deg] over the whole run (+inf for a non-finite state).
    tumbled : ndarray (...) of bool, or bool
        The run left the attitude: some ``|angle|`` beyond ``tumble_deg`` (``inputs``, default
        :data:`TUMBLE_DEG` = 30 deg) at an output time, or a non-finite state; ``diverged``
        implies ``tumbled``.
    t0_s : float
        Start of the run [s] from the field's epoch (an ascending node); ``t_s`` counts from
        the start.
    """

    t_s: np.ndarray
    x: np.ndarray
    dipole_Am2: np.ndarray
    control_torque_Nm: np.ndarray
    disturbance_torque_Nm: np.ndarray
    period_s: float
    steady_amplitude_deg: np.ndarray
    settling_orbits_axis: np.ndarray
    settling_orbits: np.ndarray
    peak_dipole_Am2: np.ndarray
    steady_dipole_Am2: np.ndarray
    saturation_fraction: np.ndarray
    diverged: np.ndarray
    inertia_kgm2: np.ndarray | None = None
    inputs: dict = field(default_factory=dict)
    orbit_amplitude_deg: np.ndarray | None = None
    max_angle_deg: np.ndarray | None = None
    tumbled: np.ndarray | bool = False
    t0_s: float = 0.0

    @classmethod
    def from_histories(cls, t_s, x, dipole, torque, disturbance, *, period_s, m_max_Am2,
                       inputs=None, inertia_kgm2=None, window_orbits: float = 2.0,
                       t0_s: float = 0.0, tumble_deg: float = TUMBLE_DEG):
        """Build a result and compute the metrics from histories of shape (..., n_t, k).

        ``t_s`` [s] counts from the start of the run, ``t0_s`` [s] is the start from the field's
        epoch; ``tumble_deg`` [deg] is the tumble threshold.
        """
        t_s = np.asarray(t_s, dtype=float)
        x = np.asarray(x, dtype=float)
        dipole = np.broadcast_to(dipole, x.shape[:-1] + (3,))
        torque = np.broadcast_to(torque, x.shape[:-1] + (3,))
        disturbance = np.broadcast_to(disturbance, x.shape[:-1] + (3,))
        ang = x[..., :3]
        finite = np.all(np.isfinite(x), axis=(-2, -1))
        diverged = ~finite
        abs_ang = np.rad2deg(np.abs(np.nan_to_num(ang, nan=np.inf)))
        max_angle = np.max(abs_ang, axis=-2)
        tumbled = diverged | np.any(max_angle > tumble_deg, axis=-1)
        with np.errstate(invalid="ignore"):
            per_orbit = orbit_amplitude(t_s, abs_ang, period_s)
            amp = np.rad2deg(steady_amplitude(t_s, ang, period_s, window_orbits))
            settle = settling_orbits(t_s, ang, period_s, window_orbits)
            peak_m = np.max(np.abs(dipole), axis=-2)
            steady_m = steady_amplitude(t_s, dipole, period_s, window_orbits)
            at_limit = np.any(np.abs(dipole) >= np.asarray(m_max_Am2) * (1 - 1e-9), axis=-1)
        # no settling time for a run that diverged or went beyond the small-angle limit
        settle = np.where(beyond_small_angles(diverged, max_angle)[..., None], np.inf, settle)
        return cls(t_s=t_s, x=x, dipole_Am2=np.asarray(dipole), control_torque_Nm=np.asarray(torque),
                   disturbance_torque_Nm=np.asarray(disturbance), period_s=float(period_s),
                   steady_amplitude_deg=amp, settling_orbits_axis=settle,
                   settling_orbits=np.max(settle, axis=-1), peak_dipole_Am2=peak_m,
                   steady_dipole_Am2=steady_m, saturation_fraction=np.mean(at_limit, axis=-1),
                   diverged=diverged, inertia_kgm2=inertia_kgm2, inputs=dict(inputs or {}),
                   orbit_amplitude_deg=per_orbit, max_angle_deg=max_angle, tumbled=tumbled,
                   t0_s=float(t0_s))

    @property
    def batch_size(self) -> int | None:
        """Number of runs in a batched result, None for a single run."""
        return None if self.x.ndim == 2 else self.x.shape[0]

    def item(self, k: int) -> "SimulationResult":
        """Run ``k`` of a batched result (scalars unwrapped)."""
        if self.x.ndim == 2:
            return self
        J = None if self.inertia_kgm2 is None else np.asarray(self.inertia_kgm2)
        if J is not None and J.ndim == 3:
            J = J[k]
        return SimulationResult(
            t_s=self.t_s, x=self.x[k], dipole_Am2=self.dipole_Am2[k],
            control_torque_Nm=self.control_torque_Nm[k],
            disturbance_torque_Nm=self.disturbance_torque_Nm[k], period_s=self.period_s,
            steady_amplitude_deg=self.steady_amplitude_deg[k],
            settling_orbits_axis=self.settling_orbits_axis[k],
            settling_orbits=float(self.settling_orbits[k]), peak_dipole_Am2=self.peak_dipole_Am2[k],
            steady_dipole_Am2=self.steady_dipole_Am2[k],
            saturation_fraction=float(self.saturation_fraction[k]), diverged=bool(self.diverged[k]),
            inertia_kgm2=J, inputs=self.inputs,
            orbit_amplitude_deg=None if self.orbit_amplitude_deg is None else self.orbit_amplitude_deg[k],
            max_angle_deg=None if self.max_angle_deg is None else self.max_angle_deg[k],
            tumbled=bool(np.asarray(self.tumbled)[k]) if np.ndim(self.tumbled) else bool(self.tumbled),
            t0_s=self.t0_s)

    @property
    def t_orbits(self) -> np.ndarray:
        """Time in orbits."""
        return self.t_s / self.period_s

    @property
    def angles_deg(self) -> np.ndarray:
        """Roll, pitch, yaw [deg], shape (..., n_t, 3)."""
        return np.rad2deg(self.x[..., :3])

    def summary(self) -> dict:
        """Metrics as a dict of plain Python numbers and lists (non-finite numbers kept)."""
        return jsonable({"steady_amplitude_deg": self.steady_amplitude_deg,
                         "settling_orbits": self.settling_orbits,
                         "settling_orbits_axis": self.settling_orbits_axis,
                         "peak_dipole_Am2": self.peak_dipole_Am2,
                         "steady_dipole_Am2": self.steady_dipole_Am2,
                         "saturation_fraction": self.saturation_fraction,
                         "diverged": self.diverged, "tumbled": self.tumbled,
                         "max_angle_deg": self.max_angle_deg,
                         "orbit_amplitude_deg": self.orbit_amplitude_deg, "t0_s": self.t0_s,
                         "inputs": self.inputs}, nonfinite="keep")

    def __repr__(self) -> str:
        model = self.inputs.get("model", "?")
        orbits = (self.t_s[-1] - self.t_s[0]) / self.period_s if self.t_s.size else 0.0
        head = f"SimulationResult({model}, {orbits:.3g} orbits, {self.t_s.size} samples"
        amp = np.asarray(self.steady_amplitude_deg, dtype=float)
        if self.batch_size is None:
            return (f"{head}, steady roll/pitch/yaw {'/'.join(f'{a:.3g}' for a in amp)} deg, "
                    f"settling {float(self.settling_orbits):.3g} orbits, peak dipole "
                    f"{float(np.max(self.peak_dipole_Am2)):.3g} A m^2"
                    f"{', DIVERGED' if self.diverged else ', TUMBLED' if self.tumbled else ''})")
        worst = np.max(np.where(np.isfinite(amp), amp, np.inf), axis=0)
        return (f"{head}, batch of {self.batch_size}, worst steady roll/pitch/yaw "
                f"{'/'.join(f'{a:.3g}' for a in worst)} deg, {int(np.sum(self.diverged))} diverged, "
                f"{int(np.sum(self.tumbled))} tumbled)")
