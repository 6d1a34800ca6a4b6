"""Mission description: frozen, validated specs and TOML loading.

All input validation of a mission lives here. Equation and section numbers "thesis ..." refer to
the MSc thesis the package reproduces (Introzzi 2010, see docs/references.md). A :class:`Mission`
holds

* :class:`OrbitSpec` -- circular orbit and tilted-dipole field parameters, and the real orbit
  (epoch, node from the local time or the RAAN, phase, or a two-line element set),
* :class:`FieldSpec` -- which field model the mission's field objects use (periodic dipole,
  IGRF-14 tilted dipole, IGRF-14 to a degree; see docs/field.md),
* :class:`SpacecraftSpec` -- nominal inertia, inertia uncertainty box, residual dipole, drag data,
* :class:`MagnetorquerSpec` -- dipole limit per axis,
* :class:`ControllerSpec` -- sample time and the default design parameters (weights q, LQR W, R;
  all optional: absent ones get scale-aware defaults, see docs/your_own_satellite.md),
* the initial state ``x0`` (roll, pitch, yaw [rad], their rates [rad/s]).

Every bad value raises :class:`robustmag.errors.MissionError` (a ``ValueError``) whose ``field``
attribute names the offending field, e.g. ``"spacecraft.inertia_kgm2"``.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import hashlib
import itertools
import json
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .errors import MissionError

MISSIONS_DIR = Path(__file__).parent / "missions"

_SATURATION_MODES = ("per_axis", "norm")

DEFAULT_EPOCH = "2026-01-01T00:00:00"
"""Default mission epoch (UTC, ISO-8601): the origin of the times of the real field models."""

FIELD_MODELS = ("dipole", "tilted-dipole", "igrf")
"""Field models of a mission's ``[field]`` section (see :class:`FieldSpec`)."""

_EPOCH_YEARS = (1800, 2200)


# --------------------------------------------------------------------------- helpers

def _finite_array(value: Any, shape: tuple[int, ...], name: str) -> np.ndarray:
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise MissionError(f"{name}: expected numbers of shape {shape}, got {value!r}", name) from None
    if arr.shape != shape:
        raise MissionError(f"{name}: expected shape {shape}, got shape {arr.shape}", name)
    if not np.all(np.isfinite(arr)):
        raise MissionError(f"{name}: expected finite numbers, got {arr.tolist()} (NaN or inf)", name)
    arr.setflags(write=False)
    return arr


def _finite_float(value: Any, name: str, *, positive: bool = False, nonnegative: bool = False,
                  lo: float | None = None, hi: float | None = None) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
        raise MissionError(f"{name}: expected a number, got {value!r}", name)
    v = float(value)
    if not math.isfinite(v):
        raise MissionError(f"{name}: expected a finite number, got {v}", name)
    if positive and v <= 0:
        raise MissionError(f"{name}: expected a positive number, got {v}", name)
    if nonnegative and v < 0:
        raise MissionError(f"{name}: expected a non-negative number, got {v}", name)
    if lo is not None and v < lo or hi is not None and v > hi:
        raise MissionError(f"{name}: expected a value in [{lo}, {hi}], got {v}", name)
    return v


def parse_epoch_utc(value: Any, name: str = "orbit.epoch", *, error: type = MissionError) -> _dt.datetime:
    """An epoch as an aware UTC datetime, from ISO-8601 text (UTC unless it carries an offset,
    ``"Z"`` or ``"+02:00"``) or a datetime (naive = UTC); ``error`` (naming ``name``) if invalid."""
    d = value
    if isinstance(value, str):
        try:
            d = _dt.datetime.fromisoformat(value.strip().replace("Z", "+00:00"))
        except ValueError:
            d = None
    if not isinstance(d, _dt.datetime):
        raise error(f"{name}: expected an ISO-8601 UTC date-time such as '2026-01-01T00:00:00', "
                    f"got {value!r}", name)
    d = d.replace(tzinfo=_dt.timezone.utc) if d.tzinfo is None else d.astimezone(_dt.timezone.utc)
    if not _EPOCH_YEARS[0] <= d.year < _EPOCH_YEARS[1]:
        raise error(f"{name}: expected a year in [{_EPOCH_YEARS[0]}, {_EPOCH_YEARS[1]}), got "
                    f"{d.isoformat()}", name)
    return d


def epoch_text(value: Any, name: str = "orbit.epoch", *, error: type = MissionError) -> str:
    """The canonical ISO-8601 text of an epoch in UTC, without offset: ``"2026-01-01T00:00:00"``."""
    d = parse_epoch_utc(value, name, error=error).replace(tzinfo=None)
    return d.isoformat(timespec="microseconds" if d.microsecond else "seconds")


def check_tle(line1: Any, line2: Any, name: str = "orbit.tle"):
    """The ``sgp4.api.Satrec`` of a two-line element set; MissionError naming ``name`` if the
    lines are not strings, fail sgp4's format or checksum checks, or do not initialise."""
    from sgp4 import io
    from sgp4.api import Satrec
    from sgp4.earth_gravity import wgs72

    if not (isinstance(line1, str) and isinstance(line2, str)):
        raise MissionError(f"{name}: expected the two lines of a TLE as strings, got {line1!r}, "
                           f"{line2!r}", name)
    try:
        io.verify_checksum(line1, line2)
        io.twoline2rv(line1, line2, wgs72)
    except ValueError as exc:
        raise MissionError(f"{name}: expected a valid two-line element set, sgp4 says: "
                           f"{' '.join(str(exc).split())}; copy both lines exactly (69 characters "
                           "each, with their checksums)", name) from None
    sat = Satrec.twoline2rv(line1, line2)
    if sat.error != 0:
        raise MissionError(f"{name}: sgp4 could not initialise the elements (error {sat.error}); "
                           "check the eccentricity and the mean motion of line 2", name)
    return sat


def check_inertia(J: Any, name: str = "inertia_kgm2") -> np.ndarray:
    """Validate an inertia matrix: finite, (3, 3), symmetric, positive definite, triangle inequality.

    Parameters
    ----------
    J : array_like, shape (3, 3)
        Inertia about the centre of mass, body axes [kg m^2].
    name : str
        Field name used in error messages.

    Returns
    -------
    ndarray, shape (3, 3)
        A read-only float copy.
    """
    arr = _finite_array(J, (3, 3), name)
    if not np.allclose(arr, arr.T, rtol=1e-12, atol=1e-12 * max(1.0, np.abs(arr).max())):
        raise MissionError(
            f"{name}: expected a symmetric inertia matrix, got J - J^T with largest entry "
            f"{np.abs(arr - arr.T).max():.3g}; give the products of inertia once per pair (J12 = J21 ...)",
            name)
    eig = np.linalg.eigvalsh(arr)
    if eig.min() <= 0:
        raise MissionError(
            f"{name}: expected a symmetric positive definite inertia, got eigenvalues "
            f"{np.round(eig, 6).tolist()}; check the diagonal entries and products of inertia", name)
    s = eig.sum()
    if np.any(2 * eig > s * (1 + 1e-12)):
        raise MissionError(
            f"{name}: principal moments {np.round(eig, 6).tolist()} violate the triangle inequality "
            "(each must not exceed the sum of the other two); not a rigid body", name)
    return arr


# --------------------------------------------------------------------------- specs

@dataclass(frozen=True)
class OrbitSpec:
    """Circular orbit and tilted-dipole field model (thesis eq. (2.14); see docs/model.md), and
    the real orbit that the IGRF field models follow (docs/field.md).

    Parameters
    ----------
    altitude_km : float
        Altitude above the reference Earth radius [km].
    inclination_deg : float
        Orbit inclination to the geographic equator [deg].
    earth_radius_km : float
        Reference Earth radius [km] (the thesis uses 6378 km).
    mu_earth_m3s2 : float
        Earth's gravitational parameter [m^3/s^2].
    field_dipole_Wbm : float
        Strength mu_m of the Earth's magnetic dipole [Wb m].
    xi_deg : float or None
        Inclination of the orbit to the geomagnetic equator [deg]; defaults to the inclination.
    eta_deg : float
        Angle from the ascending node on the geographic equator to that on the geomagnetic
        equator [deg]; the simplified model (2.15) takes 0.
    epoch : str
        Epoch (UTC, ISO-8601, e.g. ``"2026-01-01T00:00:00"``): the origin of the times of the
        real field models (:mod:`robustmag.environment`); stored in canonical form.
    ltan_h : float or None
        Local time of the ascending node at the epoch [h] in [0, 24) (18 = dawn--dusk); sets
        the RAAN through the Sun's right ascension. Exclusive with ``raan_deg``.
    raan_deg : float or None
        Right ascension of the ascending node at the epoch [deg], ECI (true equator, mean
        equinox of date). Neither given: 0.
    arg_latitude_deg : float
        Argument of latitude at the epoch [deg]; 0 (default): the epoch is at an ascending node.
    tle : tuple of two str, or None
        A two-line element set: the real orbit is then propagated by SGP4 from it (it sets the
        node and the phase, so ``ltan_h``, ``raan_deg`` and ``arg_latitude_deg`` must be absent).
        The periodic model (2.14) keeps ``altitude_km`` and ``xi_deg``.
    """

    altitude_km: float
    inclination_deg: float
    earth_radius_km: float = 6378.0
    mu_earth_m3s2: float = 3.986e14
    field_dipole_Wbm: float = 7.943e15
    xi_deg: float | None = None
    eta_deg: float = 0.0
    epoch: str = DEFAULT_EPOCH
    ltan_h: float | None = None
    raan_deg: float | None = None
    arg_latitude_deg: float = 0.0
    tle: tuple[str, str] | None = None

    def __post_init__(self):
        set_ = object.__setattr__
        set_(self, "altitude_km", _finite_float(self.altitude_km, "orbit.altitude_km", positive=True))
        set_(self, "earth_radius_km", _finite_float(self.earth_radius_km, "orbit.earth_radius_km",
                                                    positive=True))
        set_(self, "inclination_deg", _finite_float(self.inclination_deg, "orbit.inclination_deg",
                                                    lo=0.0, hi=180.0))
        set_(self, "mu_earth_m3s2", _finite_float(self.mu_earth_m3s2, "orbit.mu_earth_m3s2",
                                                  positive=True))
        set_(self, "field_dipole_Wbm", _finite_float(self.field_dipole_Wbm, "orbit.field_dipole_Wbm",
                                                     positive=True))
        xi = self.inclination_deg if self.xi_deg is None else self.xi_deg
        set_(self, "xi_deg", _finite_float(xi, "orbit.xi_deg", lo=0.0, hi=180.0))
        set_(self, "eta_deg", _finite_float(self.eta_deg, "orbit.eta_deg"))
        set_(self, "epoch", epoch_text(self.epoch, "orbit.epoch"))
        if self.ltan_h is not None and self.raan_deg is not None:
            raise MissionError(f"orbit.ltan_h: give ltan_h or raan_deg, not both (got ltan_h = "
                               f"{self.ltan_h!r} and raan_deg = {self.raan_deg!r}); remove one",
                               "orbit.ltan_h")
        if self.ltan_h is not None:
            set_(self, "ltan_h", _finite_float(self.ltan_h, "orbit.ltan_h", lo=0.0, hi=24.0))
            if self.ltan_h == 24.0:
                raise MissionError("orbit.ltan_h: expected a local time in [0, 24) h, got 24.0; "
                                   "write 0.0", "orbit.ltan_h")
        if self.raan_deg is not None:
            set_(self, "raan_deg", _finite_float(self.raan_deg, "orbit.raan_deg", lo=-360.0,
                                                 hi=360.0))
        set_(self, "arg_latitude_deg", _finite_float(self.arg_latitude_deg, "orbit.arg_latitude_deg",
                                                     lo=-360.0, hi=360.0))
        if self.tle is not None:
            if not isinstance(self.tle, (list, tuple)) or len(self.tle) != 2:
                raise MissionError(f"orbit.tle: expected a list of the two lines of a TLE, got "
                                   f"{self.tle!r}", "orbit.tle")
            given = [k for k in ("ltan_h", "raan_deg") if getattr(self, k) is not None] \
                + ["arg_latitude_deg"] * (self.arg_latitude_deg != 0.0)
            if given:
                raise MissionError(f"orbit.tle: the TLE sets the node and the phase of the orbit, "
                                   f"so {given} must be absent; remove them or the TLE", "orbit.tle")
            check_tle(self.tle[0], self.tle[1], "orbit.tle")
            set_(self, "tle", (self.tle[0], self.tle[1]))

    @property
    def radius_m(self) -> float:
        """Orbit radius a0 [m]."""
        return (self.earth_radius_km + self.altitude_km) * 1e3

    @property
    def rate_rad_s(self) -> float:
        """Orbit rate omega0 = sqrt(mu / a0^3) [rad/s]."""
        return math.sqrt(self.mu_earth_m3s2 / self.radius_m ** 3)

    @property
    def period_s(self) -> float:
        """Orbit period T = 2 pi a0^(3/2) / sqrt(mu) [s] (thesis section 2.2.1, corrected: docs/model.md)."""
        return 2 * math.pi / self.rate_rad_s

    @property
    def velocity_m_s(self) -> float:
        """Circular orbit velocity sqrt(mu / a0) [m/s]."""
        return math.sqrt(self.mu_earth_m3s2 / self.radius_m)

    @property
    def field_strength_T(self) -> float:
        """Field scale mu_m / a0^3 [T]."""
        return self.field_dipole_Wbm / self.radius_m ** 3


@dataclass(frozen=True)
class InertiaBox:
    """Interval box of inertia matrices: ``center +- halfwidth`` entry by entry (symmetric).

    The free parameters are the upper-triangle entries with a positive half-width (p of them);
    the box has 2^p vertices. Every matrix of the box must be positive definite (checked at the
    vertices, which suffices since the smallest eigenvalue is concave in J).
    """

    center_kgm2: np.ndarray
    halfwidth_kgm2: np.ndarray

    def __post_init__(self):
        c = check_inertia(self.center_kgm2, "spacecraft.inertia_center_kgm2")
        h = _finite_array(self.halfwidth_kgm2, (3, 3), "spacecraft.inertia_halfwidth_kgm2")
        if np.any(h < 0):
            raise MissionError("spacecraft.inertia_halfwidth_kgm2: expected non-negative half-widths, "
                               f"got {h.tolist()}", "spacecraft.inertia_halfwidth_kgm2")
        if not np.array_equal(h, h.T):
            raise MissionError("spacecraft.inertia_halfwidth_kgm2: expected a symmetric matrix of "
                               f"half-widths, got {h.tolist()}", "spacecraft.inertia_halfwidth_kgm2")
        object.__setattr__(self, "center_kgm2", c)
        object.__setattr__(self, "halfwidth_kgm2", h)
        for k, v in enumerate(self.vertices()):
            try:
                check_inertia(v, "spacecraft.inertia_halfwidth_kgm2")
            except MissionError as exc:
                raise MissionError(f"spacecraft.inertia_halfwidth_kgm2: vertex {k} of the inertia box "
                                   f"is not a valid inertia ({exc}); shrink the half-widths",
                                   "spacecraft.inertia_halfwidth_kgm2") from None

    @property
    def free_entries(self) -> list[tuple[int, int]]:
        """Upper-triangle index pairs (i, j) with a positive half-width."""
        return [(i, j) for i in range(3) for j in range(i, 3) if self.halfwidth_kgm2[i, j] > 0]

    @property
    def n_params(self) -> int:
        """Number p of uncertain entries."""
        return len(self.free_entries)

    def from_unit(self, u: np.ndarray) -> np.ndarray:
        """Map coordinates u in [-1, 1]^p (shape (..., p)) to inertia matrices (..., 3, 3)."""
        u = np.asarray(u, dtype=float)
        if u.shape[-1] != self.n_params:
            raise MissionError(f"expected box coordinates with last dimension {self.n_params}, "
                               f"got shape {u.shape}", "u")
        J = np.broadcast_to(self.center_kgm2, u.shape[:-1] + (3, 3)).copy()
        for k, (i, j) in enumerate(self.free_entries):
            d = u[..., k] * self.halfwidth_kgm2[i, j]
            J[..., i, j] += d
            if i != j:
                J[..., j, i] += d
        return J

    def vertex_coordinates(self) -> np.ndarray:
        """All 2^p vertices in unit coordinates, shape (2^p, p)."""
        return np.array(list(itertools.product((-1.0, 1.0), repeat=self.n_params)))

    def vertices(self) -> np.ndarray:
        """All 2^p vertex inertias, shape (2^p, 3, 3)."""
        return self.from_unit(self.vertex_coordinates())

    def sample(self, n: int, seed: int | np.random.Generator = 0) -> np.ndarray:
        """``n`` inertias drawn uniformly in the box, shape (n, 3, 3), reproducible from ``seed``."""
        rng = np.random.default_rng(seed)
        return self.from_unit(rng.uniform(-1.0, 1.0, size=(int(n), self.n_params)))

    def contains(self, J: np.ndarray, tol: float = 1e-9) -> bool:
        """Whether the (3, 3) matrix J lies in the box."""
        J = np.asarray(J, dtype=float)
        return bool(np.all(np.abs(J - self.center_kgm2) <= self.halfwidth_kgm2 + tol))


@dataclass(frozen=True)
class SpacecraftSpec:
    """Rigid spacecraft: nominal (design) inertia, uncertainty box, disturbances.

    Parameters
    ----------
    inertia_kgm2 : array_like (3, 3)
        Nominal inertia used for design [kg m^2], body axes.
    inertia_box : InertiaBox
        Uncertainty box of the inertia.
    residual_dipole_Am2 : array_like (3,)
        Residual magnetic dipole [A m^2], body axes.
    cp_offset_m : array_like (3,)
        Centre of pressure minus centre of mass [m], body axes (aerodynamic torque).
    drag_area_m2, drag_coefficient, air_density_kgm3 : float
        Aerodynamic drag data (thesis section 2.4.2); density 0 switches the aerodynamic torque off.
    """

    inertia_kgm2: np.ndarray
    inertia_box: InertiaBox
    residual_dipole_Am2: np.ndarray = field(default_factory=lambda: np.zeros(3))
    cp_offset_m: np.ndarray = field(default_factory=lambda: np.zeros(3))
    drag_area_m2: float = 1.0
    drag_coefficient: float = 2.2
    air_density_kgm3: float = 0.0

    def __post_init__(self):
        set_ = object.__setattr__
        set_(self, "inertia_kgm2", check_inertia(self.inertia_kgm2, "spacecraft.inertia_kgm2"))
        if not isinstance(self.inertia_box, InertiaBox):
            raise MissionError("spacecraft.inertia_box: expected an InertiaBox", "spacecraft.inertia_box")
        set_(self, "residual_dipole_Am2", _finite_array(self.residual_dipole_Am2, (3,),
                                                        "spacecraft.residual_dipole_Am2"))
        set_(self, "cp_offset_m", _finite_array(self.cp_offset_m, (3,), "spacecraft.cp_offset_m"))
        set_(self, "drag_area_m2", _finite_float(self.drag_area_m2, "spacecraft.drag_area_m2",
                                                 nonnegative=True))
        set_(self, "drag_coefficient", _finite_float(self.drag_coefficient,
                                                     "spacecraft.drag_coefficient", nonnegative=True))
        set_(self, "air_density_kgm3", _finite_float(self.air_density_kgm3,
                                                     "spacecraft.air_density_kgm3", nonnegative=True))

    @property
    def nominal_in_box(self) -> bool:
        """Whether the nominal design inertia lies inside the uncertainty box."""
        return self.inertia_box.contains(self.inertia_kgm2)


@dataclass(frozen=True)
class MagnetorquerSpec:
    """Three orthogonal magnetorquers along the body axes.

    Parameters
    ----------
    m_max_Am2 : array_like (3,)
        Dipole limit per axis [A m^2].
    saturation : {"per_axis", "norm"}
        How a command beyond the limit is saturated: clip each axis, or scale the whole vector
        (keeping its direction) so that every axis is within its limit.
    """

    m_max_Am2: np.ndarray
    saturation: str = "per_axis"

    def __post_init__(self):
        m = _finite_array(self.m_max_Am2, (3,), "magnetorquers.m_max_Am2")
        if np.any(m <= 0):
            raise MissionError(f"magnetorquers.m_max_Am2: expected positive limits, got {m.tolist()}",
                               "magnetorquers.m_max_Am2")
        object.__setattr__(self, "m_max_Am2", m)
        if self.saturation not in _SATURATION_MODES:
            raise MissionError(f"magnetorquers.saturation: expected one of {_SATURATION_MODES}, "
                               f"got {self.saturation!r}", "magnetorquers.saturation")


@dataclass(frozen=True)
class ControllerSpec:
    """Controller data and default design parameters.

    Every design parameter is optional: a mission that gives none gets **scale-aware defaults**
    made from its own inertia, orbit and magnetorquers (docs/your_own_satellite.md), not GOCE's
    numbers. A value given in the mission is used as given (GOCE keeps the thesis's weights).

    Parameters
    ----------
    sample_time_s : float
        Controller sample time Ts [s] (zero-order hold).
    q : array_like (3,) or None
        Default weights of the weighted projection (only ratios matter), all > 0. None (absent
        from the mission file): the **inertia rule** ``q_i = max_j J_jj / J_ii`` of the design
        inertia -- the axis with the small inertia gets the large weight, as the thesis's
        q1 = 13 does for GOCE's small roll inertia (GOCE's ratio J33 / J11 is 17.7). The rule is
        applied by :class:`Mission` (``q_source`` then reads ``"inertia rule"``).
    lqr_W : array_like (6,) or None
        Diagonal of the LQR state weight W (>= 0). None: the scale-aware (Bryson) default of
        :func:`robustmag.design.lqr.default_lqr_weights`.
    lqr_R : array_like (3,) or None
        Diagonal of the LQR input weight R (> 0). None: the scale-aware (Bryson) default.
    attitude_goal_deg : float
        Attitude goal theta_max [deg] of the default weights (Bryson's rule
        ``W_angles = 1 / theta_max^2``); default 1 deg. Unused when lqr_W and lqr_R are given.
    lqr_bandwidth_w0 : float
        Bandwidth of the default weights in units of the orbit rate w0 (default 3): the averaged
        model holds only for a loop slow against the orbit rate, so the default weights keep the
        averaged poles within a few w0. Unused when lqr_W and lqr_R are given.
    lmi : dict
        Parameters recorded for the default LMI design (see ``robustmag.design_lmi``).
    q_source : str
        ``"mission"`` (q given) or ``"inertia rule"`` (q filled in by :class:`Mission`); not a
        mission-file field.
    """

    sample_time_s: float = 1.0
    q: np.ndarray | None = None
    lqr_W: np.ndarray | None = None
    lqr_R: np.ndarray | None = None
    attitude_goal_deg: float = 1.0
    lqr_bandwidth_w0: float = 3.0
    lmi: dict = field(default_factory=dict)
    q_source: str = "mission"

    def __post_init__(self):
        set_ = object.__setattr__
        set_(self, "sample_time_s", _finite_float(self.sample_time_s, "controller.sample_time_s",
                                                  positive=True))
        if self.q is not None:
            set_(self, "q", check_weights(self.q, "controller.q"))
        if self.q_source not in Q_SOURCES:
            raise MissionError(f"controller.q_source: expected one of {Q_SOURCES}, got "
                               f"{self.q_source!r}", "controller.q_source")
        if self.lqr_W is not None:
            W = _finite_array(self.lqr_W, (6,), "controller.lqr_W")
            if np.any(W < 0):
                raise MissionError(f"controller.lqr_W: expected non-negative weights, got {W.tolist()}",
                                   "controller.lqr_W")
            set_(self, "lqr_W", W)
        if self.lqr_R is not None:
            R = _finite_array(self.lqr_R, (3,), "controller.lqr_R")
            if np.any(R <= 0):
                raise MissionError(f"controller.lqr_R: expected positive weights, got {R.tolist()}",
                                   "controller.lqr_R")
            set_(self, "lqr_R", R)
        set_(self, "attitude_goal_deg", _finite_float(self.attitude_goal_deg,
                                                      "controller.attitude_goal_deg", positive=True))
        if self.attitude_goal_deg >= 90.0:
            raise MissionError(f"controller.attitude_goal_deg: expected a small attitude goal "
                               f"(< 90 deg; the design model is linearised), got "
                               f"{self.attitude_goal_deg}", "controller.attitude_goal_deg")
        set_(self, "lqr_bandwidth_w0", _finite_float(self.lqr_bandwidth_w0,
                                                     "controller.lqr_bandwidth_w0", positive=True))
        if not isinstance(self.lmi, dict):
            raise MissionError("controller.lmi: expected a table of LMI design parameters",
                               "controller.lmi")


Q_SOURCES = ("mission", "inertia rule")
"""Where a mission's projection weights come from (:attr:`ControllerSpec.q_source`)."""


def inertia_rule_q(J: Any) -> np.ndarray:
    """Default projection weights of an inertia: ``q_i = max_j J_jj / J_ii`` (read-only (3,)).

    The axis of the smallest inertia gets the largest weight (its torque is the hardest to make
    through the projection and the most needed), as the thesis's q1 = 13 for GOCE's roll axis.
    """
    d = np.diag(np.asarray(J, dtype=float))
    q = d.max() / d
    q.setflags(write=False)
    return q


def check_weights(q: Any, name: str = "q") -> np.ndarray:
    """Validate projection weights: three finite numbers > 0. Raises MissionError naming ``name``."""
    arr = _finite_array(q, (3,), name)
    if np.any(arr <= 0):
        raise MissionError(f"{name}: expected three positive projection weights (only ratios matter), "
                           f"got {arr.tolist()}", name)
    return arr


@dataclass(frozen=True)
class FieldSpec:
    """Which geomagnetic field model the mission's field objects use (``[field]`` section).

    Parameters
    ----------
    model : {"dipole", "tilted-dipole", "igrf"}
        ``"dipole"`` (default): the package's periodic model (2.14) from ``[orbit]``
        (``xi_deg``, ``eta_deg``, ``field_dipole_Wbm``), what every design and certificate
        uses. ``"tilted-dipole"``: IGRF-14's degree-1 dipole rotating with the Earth, along the
        real orbit. ``"igrf"``: IGRF-14 to ``degree`` along the real orbit.
    degree : int
        Largest spherical-harmonic degree of the ``"igrf"`` model, 1..13 (default 13).
    """

    model: str = "dipole"
    degree: int = 13

    def __post_init__(self):
        if not isinstance(self.model, str) or self.model not in FIELD_MODELS:
            raise MissionError(f"field.model: expected one of {FIELD_MODELS}, got {self.model!r}",
                               "field.model")
        d = self.degree
        if isinstance(d, bool) or not isinstance(d, (int, np.integer)) or not 1 <= d <= 13:
            raise MissionError(f"field.degree: expected an integer in [1, 13] (IGRF-14 stops at "
                               f"degree 13), got {d!r}", "field.degree")
        object.__setattr__(self, "degree", int(d))


@dataclass(frozen=True)
class Mission:
    """A complete mission description. Build it with :func:`load_mission` or from the specs."""

    name: str
    orbit: OrbitSpec
    spacecraft: SpacecraftSpec
    magnetorquers: MagnetorquerSpec
    controller: ControllerSpec = field(default_factory=ControllerSpec)
    x0: np.ndarray = field(default_factory=lambda: np.zeros(6))
    description: str = ""
    source: str = ""
    field: FieldSpec = dataclasses.field(default_factory=FieldSpec)

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name:
            raise MissionError(f"name: expected a non-empty string, got {self.name!r}", "name")
        for attr, cls in (("orbit", OrbitSpec), ("spacecraft", SpacecraftSpec),
                          ("magnetorquers", MagnetorquerSpec), ("controller", ControllerSpec),
                          ("field", FieldSpec)):
            if not isinstance(getattr(self, attr), cls):
                raise MissionError(f"{attr}: expected a {cls.__name__}", attr)
        object.__setattr__(self, "x0", _finite_array(self.x0, (6,), "initial_state.x0"))
        c = self.controller
        if c.q is None or c.q_source == "inertia rule":
            # absent weights follow the design inertia (also after replace(spacecraft=...))
            object.__setattr__(self, "controller", dataclasses.replace(
                c, q=inertia_rule_q(self.spacecraft.inertia_kgm2), q_source="inertia rule"))

    def replace(self, **changes) -> "Mission":
        """A copy with some top-level fields replaced (specs are re-validated)."""
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict:
        """A JSON-serialisable description (used for input hashes in reports)."""
        def conv(obj):
            if isinstance(obj, np.ndarray):
                return obj.tolist()
            if dataclasses.is_dataclass(obj):
                return {f.name: conv(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
            if isinstance(obj, dict):
                return {k: conv(v) for k, v in obj.items()}
            if isinstance(obj, tuple):
                return [conv(v) for v in obj]
            return obj
        return conv(self)

    def digest(self) -> str:
        """SHA-256 of the canonical JSON description (first 16 hex digits)."""
        text = json.dumps(self.to_dict(), sort_keys=True, default=str)
        return hashlib.sha256(text.encode()).hexdigest()[:16]


# --------------------------------------------------------------------------- loading

def shipped_missions() -> list[str]:
    """Names of the missions shipped with the package."""
    return sorted(p.stem for p in MISSIONS_DIR.glob("*.toml"))


def _take(table: dict, section: str, allowed: set[str]) -> dict:
    unknown = set(table) - allowed
    if unknown:
        raise MissionError(f"[{section}]: unknown field(s) {sorted(unknown)}; allowed: {sorted(allowed)}",
                           f"{section}.{sorted(unknown)[0]}")
    return table


def mission_from_dict(data: dict, source: str = "") -> Mission:
    """Build a :class:`Mission` from the nested dict of a mission TOML file."""
    if not isinstance(data, dict):
        raise MissionError("expected a table of mission sections", "mission")
    top = _take(data, "mission", {"name", "description", "orbit", "spacecraft", "magnetorquers",
                                  "controller", "initial_state", "field"})
    for sec in ("orbit", "spacecraft", "magnetorquers"):
        if sec not in top or not isinstance(top[sec], dict):
            raise MissionError(f"[{sec}]: missing section", sec)
    o = _take(dict(top["orbit"]), "orbit", {f.name for f in dataclasses.fields(OrbitSpec)}
              | {"radius_km"})
    if "radius_km" in o:
        if "altitude_km" in o:
            raise MissionError("[orbit]: give altitude_km or radius_km, not both", "orbit.radius_km")
        r = _finite_float(o.pop("radius_km"), "orbit.radius_km", positive=True)
        o["altitude_km"] = r - float(o.get("earth_radius_km", 6378.0))
    if "altitude_km" not in o or "inclination_deg" not in o:
        raise MissionError("[orbit]: altitude_km (or radius_km) and inclination_deg are required",
                           "orbit.altitude_km")
    orbit = OrbitSpec(**o)
    s = _take(dict(top["spacecraft"]), "spacecraft",
              {"inertia_kgm2", "inertia_center_kgm2", "inertia_halfwidth_kgm2", "residual_dipole_Am2",
               "cp_offset_m", "drag_area_m2", "drag_coefficient", "air_density_kgm3"})
    if "inertia_kgm2" not in s:
        raise MissionError("[spacecraft]: inertia_kgm2 is required", "spacecraft.inertia_kgm2")
    J = s.pop("inertia_kgm2")
    center = s.pop("inertia_center_kgm2", J)
    half = s.pop("inertia_halfwidth_kgm2", np.zeros((3, 3)))
    sc = SpacecraftSpec(inertia_kgm2=J, inertia_box=InertiaBox(center, half), **s)
    m = _take(dict(top["magnetorquers"]), "magnetorquers", {"m_max_Am2", "saturation"})
    if "m_max_Am2" not in m:
        raise MissionError("[magnetorquers]: m_max_Am2 is required", "magnetorquers.m_max_Am2")
    mt = MagnetorquerSpec(**m)
    c = _take(dict(top.get("controller", {})), "controller",
              {"sample_time_s", "q", "lqr_W", "lqr_R", "attitude_goal_deg", "lqr_bandwidth_w0",
               "lmi"})
    ctrl = ControllerSpec(**c)
    init = _take(dict(top.get("initial_state", {})), "initial_state", {"x0"})
    if not isinstance(top.get("field", {}), dict):
        raise MissionError(f"[field]: expected a table (model = ..., degree = ...), got "
                           f"{top['field']!r}", "field")
    fs = FieldSpec(**_take(dict(top.get("field", {})), "field", {"model", "degree"}))
    return Mission(name=top.get("name", "mission"), orbit=orbit, spacecraft=sc, magnetorquers=mt,
                   controller=ctrl, x0=init.get("x0", np.zeros(6)),
                   description=top.get("description", ""), source=source, field=fs)


def load_mission(name_or_path: str | Path | Mission, field: str | None = None) -> Mission:
    """Load a mission: a shipped name (e.g. ``"goce"``) or the path of a TOML file.

    Parameters
    ----------
    name_or_path : str or Path or Mission
        Shipped mission name (see :func:`shipped_missions`) or path to a ``.toml`` file. A
        :class:`Mission` is returned unchanged (but for ``field``).
    field : {"dipole", "tilted-dipole", "igrf"}, optional
        Overrides the field model of the mission's ``[field]`` section (its ``degree`` is kept),
        e.g. ``load_mission("goce", field="igrf")``.

    Raises
    ------
    MissionError
        If the file does not exist, is not valid TOML, or holds an invalid value (``field`` names it).
    """
    if field is not None:                    # FieldSpec checks the model (MissionError "field.model")
        m = load_mission(name_or_path)
        return m.replace(field=dataclasses.replace(m.field, model=field))
    if isinstance(name_or_path, Mission):
        return name_or_path
    if not isinstance(name_or_path, (str, Path)):
        raise MissionError(f"expected a mission name or a TOML path, got {name_or_path!r}", "mission")
    p = Path(name_or_path)
    if p.suffix != ".toml" and (MISSIONS_DIR / f"{p.name}.toml").exists() and not p.exists():
        p = MISSIONS_DIR / f"{p.name}.toml"
    if not p.is_file():
        raise MissionError(f"mission {str(name_or_path)!r}: no such file and no shipped mission of that "
                           f"name; shipped missions: {shipped_missions()}", "mission")
    try:
        data = tomllib.loads(p.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise MissionError(f"mission file {p}: invalid TOML ({exc})", "mission") from None
    return mission_from_dict(data, source=str(p))
