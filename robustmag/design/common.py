"""The :class:`Design` type shared by every design routine (LQR, Wood-Chen, LMI)."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import InputError


@dataclass(frozen=True)
class Design:
    """A state-feedback attitude controller through the weighted projection.

    The ideal torque is ``T_mi = -K x`` (x = [roll, pitch, yaw, rates], orbit axes), mapped to the
    realisable torque ``Gamma(q, b) T_mi`` and commanded as the dipole ``b x T_mr / |b|^2``.

    Attributes
    ----------
    K : ndarray (3, 6)
        Gain [N m / rad, N m s / rad].
    q : ndarray (3,)
        Projection weights used with this gain.
    kind : str
        ``"lqr"``, ``"wood-chen"``, ``"lmi"`` or ``"custom"``.
    gamma_bar : ndarray (3, 3) or None
        Averaged projection the design was made on (None for designs that do not use one).
    gamma_bar_variant : str or None
        ``"corrected"``, ``"quadrature"`` or ``"seed"``.
    inertia_kgm2 : ndarray (3, 3)
        Inertia of the design model.
    parameters : dict
        Design parameters (weights, poles, LMI options ...), JSON-serialisable.
    info : dict
        Diagnostics (timings, solver status, verification margins ...), JSON-serialisable.
    mission : str
        Name of the mission the design was made for.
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

    def __post_init__(self):
        K = np.array(self.K, dtype=float)
        if K.shape != (3, 6) or not np.all(np.isfinite(K)):
            raise InputError(f"K: expected a finite (3, 6) gain, got shape {K.shape}", "K")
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

    def with_q(self, q) -> "Design":
        """The same gain applied through other projection weights (the seed's fig. 5.3/5.4)."""
        from dataclasses import replace
        return replace(self, q=np.array(q, dtype=float),
                       info={**self.info, "q_design": self.q.tolist()})

    @property
    def label(self) -> str:
        """Short human-readable label."""
        q1 = self.q[0] / self.q[2]
        v = f", {self.gamma_bar_variant}" if self.gamma_bar_variant else ""
        return f"{self.kind} (q1={q1:g}{v})"

    def to_dict(self) -> dict:
        """JSON-serialisable form (read back by :meth:`from_dict`)."""
        def arr(a):
            return None if a is None else np.asarray(a).tolist()
        return {"kind": self.kind, "K": arr(self.K), "q": arr(self.q), "gamma_bar": arr(self.gamma_bar),
                "gamma_bar_variant": self.gamma_bar_variant, "inertia_kgm2": arr(self.inertia_kgm2),
                "parameters": _jsonable(self.parameters), "info": _jsonable(self.info),
                "mission": self.mission}

    @classmethod
    def from_dict(cls, data: dict) -> "Design":
        """Inverse of :meth:`to_dict`; raises InputError on a malformed dict."""
        if not isinstance(data, dict) or "K" not in data or "q" not in data:
            raise InputError("design: expected a JSON object with at least 'K' (3x6) and 'q' (3)",
                             "design")
        keys = {"kind", "K", "q", "gamma_bar", "gamma_bar_variant", "inertia_kgm2", "parameters",
                "info", "mission"}
        unknown = set(data) - keys
        if unknown:
            raise InputError(f"design: unknown field(s) {sorted(unknown)}", "design")
        return cls(**{k: data[k] for k in keys if k in data})

    def save(self, path: str | Path) -> Path:
        """Write the design as JSON (atomically)."""
        from ..report.io import atomic_write_text
        return atomic_write_text(path, json.dumps(self.to_dict(), indent=2))

    @classmethod
    def load(cls, path: str | Path) -> "Design":
        """Read a design JSON file written by :meth:`save`."""
        p = Path(path)
        if not p.is_file():
            raise InputError(f"design file {str(p)!r} does not exist", "design")
        try:
            data = json.loads(p.read_text())
        except json.JSONDecodeError as exc:
            raise InputError(f"design file {p}: invalid JSON ({exc})", "design") from None
        return cls.from_dict(data)


def _jsonable(obj: Any):
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, (np.floating, np.integer)):
        return obj.item()
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    return obj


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
