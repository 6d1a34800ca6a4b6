"""Field objects in the simulations: resolution, validation and tabulation on the integrator grid.

A field object (the package's :class:`~robustmag.model.field.DipoleField`, or any object with
the same interface, such as an IGRF field along a real orbit) has

* ``period_s`` [s]: the orbit period (it fixes the gain schedule ``t mod period_s``);
* ``__call__(t) -> (..., 3)``: the field [T] in orbit axes (LORF) at times ``t`` [s] from the
  field's epoch, an ascending node; vectorised over ``t``;
* optionally ``periodic`` (bool): whether ``b(t + period_s) = b(t)``. A missing attribute means
  periodic (the dipole).

The simulators evaluate a field once per run, vectorised over the integrator's grid (the RK4
nodes ``t0 + k h / 2``), and feed the table to the integration; only the closed-form dipole at
the epoch (``t0_s = 0``) keeps the linear model's one-orbit affine maps.
"""

from __future__ import annotations

import hashlib

import numpy as np

from .. import validate
from ..errors import InputError
from ..model.field import DipoleField, field_for

#: Largest relative difference accepted between a field's ``period_s`` and the mission's orbit
#: period (the field must describe the simulated orbit).
PERIOD_RTOL = 1e-6


def is_dipole(field) -> bool:
    """True for the closed-form tilted dipole (:class:`~robustmag.model.field.DipoleField`)."""
    return isinstance(field, DipoleField)


def is_periodic(field) -> bool:
    """The field's ``periodic`` attribute; a field without one is periodic (the dipole)."""
    return bool(getattr(field, "periodic", True))


def check_field(field, mission, name: str = "field"):
    """Validate a field object for a simulation of ``mission``; returns it.

    Raises
    ------
    InputError
        Not callable, no ``period_s``, a ``period_s`` that is not the mission's orbit period
        (to :data:`PERIOD_RTOL`), or a ``periodic`` attribute that is not a bool.
    """
    if not callable(field) or not hasattr(field, "period_s"):
        raise InputError(f"{name}: expected a field object with period_s [s] and __call__(t) -> "
                         f"(..., 3) [T] in orbit axes (e.g. robustmag.DipoleField), got "
                         f"{type(field).__name__}", name)
    T = validate.number(field.period_s, f"{name}.period_s", positive=True, unit="s")
    T_orbit = float(mission.orbit.period_s)
    if abs(T - T_orbit) > PERIOD_RTOL * T_orbit:
        raise InputError(f"{name}: period_s = {T:.9g} s is not the mission's orbit period "
                         f"({T_orbit:.9g} s); build the field for the orbit of mission "
                         f"{mission.name!r}", name)
    periodic = getattr(field, "periodic", True)
    if not isinstance(periodic, (bool, np.bool_)):
        raise InputError(f"{name}: expected the attribute periodic to be True or False, got "
                         f"{periodic!r}", name)
    return field


def default_field(mission, design):
    """The field a simulation uses when none is given: a loop's own field, else the mission's
    (its ``[field] model``: the periodic dipole unless the mission says ``"igrf"`` or
    ``"tilted-dipole"``, e.g. ``rm.load_mission("goce", field="igrf")``)."""
    from ..model.loop import PeriodicLoop
    if isinstance(design, PeriodicLoop):
        return design.field
    return field_for(mission)


def resolve_field(mission, design, field):
    """The field of a simulation: ``field`` if given, else :func:`default_field`."""
    return check_field(default_field(mission, design) if field is None else field, mission)


def start_offset(t0_s) -> float:
    """The start of a run [s] from the field's epoch (an ascending node): a finite number."""
    return validate.number(t0_s, "t0_s", unit="s")


def tabulate(field, t, name: str = "field") -> np.ndarray:
    """``field(t)`` in one vectorised call, checked: shape ``t.shape + (3,)``, finite, non-zero.

    Parameters
    ----------
    field : field object
    t : ndarray
        Times [s] from the field's epoch.

    Returns
    -------
    ndarray, t.shape + (3,)
        The field [T] in orbit axes (a float array).
    """
    t = np.asarray(t, dtype=float)
    try:
        b = np.asarray(field(t), dtype=float)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name}: evaluating the field at {t.size} times failed ({exc}); the "
                         f"field must accept an array of times [s] and return (..., 3) [T]",
                         name) from exc
    if b.shape != t.shape + (3,):
        raise InputError(f"{name}: expected field(t) of shape {t.shape + (3,)} for times of shape "
                         f"{t.shape} (vectorised over t, orbit axes), got shape {b.shape}", name)
    if not np.all(np.isfinite(b)):
        k = int(np.argmax(~np.all(np.isfinite(b), axis=-1).ravel()))
        raise InputError(f"{name}: expected a finite field, got {b.reshape(-1, 3)[k].tolist()} "
                         f"at t = {t.ravel()[k]:.9g} s; is the time inside the field's range?",
                         name)
    if np.any(np.einsum("...i,...i->...", b, b) == 0.0):
        raise InputError(f"{name}: the field vanishes at some time; a magnetic controller needs "
                         "a non-zero field", name)
    return b


def describe(field) -> dict:
    """JSON-friendly description of a field object (recorded in ``inputs``)."""
    d = dict(field.to_dict()) if hasattr(field, "to_dict") else {"model": type(field).__name__,
                                                                   "repr": repr(field)}
    d.setdefault("periodic", is_periodic(field))
    d.setdefault("period_s", float(field.period_s))
    return d


def _key(t: np.ndarray) -> tuple:
    return t.shape, hashlib.sha1(np.ascontiguousarray(t, dtype=float).tobytes()).hexdigest()


class TableField:
    """The values of a field on given time grids, and nothing else (picklable whatever the field:
    a Monte Carlo ships it to dask workers).

    Parameters
    ----------
    field : field object
    times : list of ndarray
        The grids [s from the field's epoch] (those a simulator will ask for, e.g.
        :func:`robustmag.simulation.nonlinear.field_times`).
    """

    def __init__(self, field, times):
        self.period_s = float(field.period_s)
        self.periodic = is_periodic(field)
        self._info = describe(field)
        self._memo = {_key(np.asarray(t, dtype=float)): tabulate(field, t) for t in times}

    def to_dict(self) -> dict:
        return dict(self._info)

    def __call__(self, t):
        t = np.asarray(t, dtype=float)
        k = _key(t)
        if k not in self._memo:
            raise InputError(f"field: this table holds the field on {len(self._memo)} grids of "
                             f"one Monte Carlo epoch, not on the {t.size} times asked for; "
                             "evaluate the original field instead", "field")
        return self._memo[k].copy()

    def __repr__(self) -> str:
        return f"TableField({self._info.get('model')!r}, {len(self._memo)} grids)"


class MemoField:
    """A field object that remembers its last evaluations (the Monte Carlo chunks of one epoch
    tabulate the same grid); the same interface as the wrapped field, not a DipoleField."""

    def __init__(self, field, size: int = 4):
        self.field = field
        self.size = size
        self._memo: dict = {}

    @property
    def period_s(self):
        return self.field.period_s

    @property
    def periodic(self):
        return is_periodic(self.field)

    def to_dict(self) -> dict:
        return describe(self.field)

    def __call__(self, t):
        t = np.asarray(t, dtype=float)
        key = _key(t)
        if key not in self._memo:
            if len(self._memo) >= self.size:
                self._memo.pop(next(iter(self._memo)))
            self._memo[key] = np.asarray(self.field(t), dtype=float)
        return self._memo[key].copy()

    def __getstate__(self):          # a pickled copy (a dask task) starts with an empty memo
        return {"field": self.field, "size": self.size, "_memo": {}}

    def __repr__(self) -> str:
        return repr(self.field)
