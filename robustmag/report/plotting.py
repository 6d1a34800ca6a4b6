"""Figures of the reports (the only module of robustmag that imports matplotlib).

Every function draws on a :class:`matplotlib.figure.Figure` with the Agg canvas (no pyplot, so no
window ever opens and no global state is touched), saves it as PNG into memory and writes the
file atomically; it returns the path written. Inputs are plain arrays (or simulation results), so
the functions can be used from notebooks and studies as well as from the CLI.

Conventions: time is in orbits, angles in degrees, dipoles in A m^2, torques in N m.
"""

from __future__ import annotations

import io
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from ..errors import InputError
from .io import atomic_write_bytes

AXES = ("roll", "pitch", "yaw")
DPI = 110

# Styles of the named multiplier groups of a robust certificate.
_GROUP_MARKERS = {
    "nominal": dict(marker="o", s=46, facecolors="none", edgecolors="tab:blue", linewidths=1.6,
                    zorder=5),
    "vertices": dict(marker="s", s=14, color="tab:orange", alpha=0.75, zorder=3),
    "samples": dict(marker=".", s=8, color="tab:gray", alpha=0.45, zorder=2),
    "worst": dict(marker="x", s=60, color="tab:red", linewidths=2.0, zorder=6),
}


# --------------------------------------------------------------------------- helpers

def _new_figure(width_in: float, height_in: float):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    fig = Figure(figsize=(width_in, height_in), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _save(fig, path) -> Path:
    """Render ``fig`` to PNG in memory and write it to ``path`` atomically."""
    path = Path(path)
    if path.suffix.lower() != ".png":
        raise InputError(f"path: expected a .png file name, got {str(path)!r}", "path")
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=DPI)
    return atomic_write_bytes(path, buf.getvalue())


def _runs(runs) -> list[tuple[str, object]]:
    """Normalise one result, a ``{label: result}`` mapping or ``[(label, result), ...]``."""
    if isinstance(runs, Mapping):
        items = list(runs.items())
    elif isinstance(runs, Sequence) and not isinstance(runs, (str, bytes)):
        items = []
        for k, r in enumerate(runs):
            if isinstance(r, tuple) and len(r) == 2 and isinstance(r[0], str):
                items.append(r)
            else:
                items.append((getattr(r, "label", None) or f"run {k + 1}", r))
    else:
        items = [("", runs)]
    if not items:
        raise InputError("runs: expected at least one simulation result", "runs")
    for label, r in items:
        if not hasattr(r, "t_s") or not hasattr(r, "x"):
            raise InputError(f"runs: {label or 'item'} is not a simulation result (needs t_s and x)",
                             "runs")
        if np.ndim(r.x) != 2:
            raise InputError(f"runs: {label or 'item'} is a batched result; pass result.item(k)",
                             "runs")
    return items


def _finite(a) -> np.ndarray:
    a = np.asarray(a, dtype=float).ravel()
    return a[np.isfinite(a)]


# --------------------------------------------------------------------------- time histories

def plot_attitude(runs, path, *, title: str | None = None, axes=AXES) -> Path:
    """Roll, pitch and yaw [deg] against time [orbits], several runs overlaid.

    Parameters
    ----------
    runs : SimulationResult, mapping label -> result, or sequence of results / (label, result)
        Single (non-batched) simulation results.
    path : str or Path
        PNG file to write.
    title : str, optional
        Figure title.
    axes : sequence of str
        Which angles to draw (subset of ``("roll", "pitch", "yaw")``).

    Returns
    -------
    Path
        The file written.
    """
    items = _runs(runs)
    bad = [a for a in axes if a not in AXES]
    if bad or not axes:
        raise InputError(f"axes: expected a non-empty subset of {AXES}, got {list(axes)}", "axes")
    fig = _new_figure(7.5, 1.9 * len(axes) + 0.6)
    ax_list = fig.subplots(len(axes), 1, sharex=True, squeeze=False)[:, 0]
    for label, r in items:
        t = np.asarray(r.t_s) / r.period_s
        ang = np.rad2deg(np.asarray(r.x)[:, :3])
        for ax, name in zip(ax_list, axes):
            ax.plot(t, ang[:, AXES.index(name)], lw=1.1, label=label or None)
    for ax, name in zip(ax_list, axes):
        ax.set_ylabel(f"{name} [deg]")
        ax.grid(True, alpha=0.3)
        ax.axhline(0.0, color="k", lw=0.5)
    ax_list[-1].set_xlabel("time [orbits]")
    if any(label for label, _ in items):
        ax_list[0].legend(fontsize="small", loc="upper right")
    if title:
        fig.suptitle(title)
    return _save(fig, path)


def plot_dipoles_torques(result, path, *, title: str | None = None, m_max_Am2=None) -> Path:
    """Commanded dipole [A m^2], control torque and disturbance torque [N m] against time [orbits].

    Parameters
    ----------
    result : SimulationResult
        One (non-batched) run.
    path : str or Path
        PNG file to write.
    m_max_Am2 : array_like (3,), optional
        Magnetorquer limits, drawn as dashed lines when they are within twice the peak dipole.
    """
    (_, r), = _runs(result)
    t = np.asarray(r.t_s) / r.period_s
    m = np.asarray(r.dipole_Am2)
    tc = np.asarray(r.control_torque_Nm)
    td = np.asarray(r.disturbance_torque_Nm)
    fig = _new_figure(7.5, 6.4)
    ax_m, ax_t, ax_d = fig.subplots(3, 1, sharex=True)
    for k in range(3):
        ax_m.plot(t, m[:, k], lw=1.0, label=f"m_{'xyz'[k]}")
        ax_t.plot(t, tc[:, k], lw=1.0, label=f"T_{'xyz'[k]}")
        ax_d.plot(t, td[:, k], lw=1.0, label=f"T_d{'xyz'[k]}")
    if m_max_Am2 is not None:
        lim = float(np.max(np.asarray(m_max_Am2, dtype=float)))
        peak = float(np.nanmax(np.abs(m))) if m.size else 0.0
        if np.isfinite(peak) and lim <= 2 * peak:
            for s in (-1, 1):
                ax_m.axhline(s * lim, color="k", ls="--", lw=0.8)
    ax_m.set_ylabel("dipole [A m²]")
    ax_t.set_ylabel("control torque [N m]")
    ax_d.set_ylabel("disturbance [N m]")
    ax_d.set_xlabel("time [orbits]")
    for ax in (ax_m, ax_t, ax_d):
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize="small", loc="best", ncol=3)
    if title:
        fig.suptitle(title)
    return _save(fig, path)


# --------------------------------------------------------------------------- certificates

def plot_multipliers(groups: Mapping[str, object], path, *, title: str | None = None,
                     zoom: bool = True) -> Path:
    """Floquet characteristic multipliers in the complex plane with the unit circle.

    Parameters
    ----------
    groups : mapping name -> array_like of complex
        Multipliers per group, any shape (flattened). The names ``"nominal"``, ``"vertices"``,
        ``"samples"`` and ``"worst"`` get fixed styles; others are drawn with default markers.
        Non-finite values are dropped.
    path : str or Path
        PNG file to write.
    zoom : bool
        Add a second panel zoomed on the multipliers closest to the unit circle (the ones that
        decide stability; most multipliers of a slow loop cluster near 1).
    """
    if not isinstance(groups, Mapping) or not groups:
        raise InputError("groups: expected a non-empty mapping name -> multipliers", "groups")
    data = {}
    for name, mu in groups.items():
        mu = np.asarray(mu, dtype=complex).ravel()
        data[str(name)] = mu[np.isfinite(mu)]
    fig = _new_figure(10.0 if zoom else 5.4, 5.0)
    panels = fig.subplots(1, 2 if zoom else 1, squeeze=False)[0]
    th = np.linspace(0, 2 * np.pi, 721)
    all_mu = np.concatenate([v for v in data.values()]) if data else np.zeros(0)
    for i, ax in enumerate(panels):
        ax.plot(np.cos(th), np.sin(th), color="k", lw=0.8)
        ax.axhline(0, color="k", lw=0.4)
        ax.axvline(0, color="k", lw=0.4)
        for name, mu in data.items():
            if mu.size == 0:
                continue
            style = dict(_GROUP_MARKERS.get(name, dict(marker="^", s=16)))
            ax.scatter(mu.real, mu.imag, label=f"{name} ({mu.size})" if i == 0 else None, **style)
        ax.set_aspect("equal")
        ax.grid(True, alpha=0.3)
        ax.set_xlabel("Re μ")
        ax.set_ylabel("Im μ")
    r_max = max(1.05, 1.05 * float(np.max(np.abs(all_mu)))) if all_mu.size else 1.05
    panels[0].set_xlim(-r_max, r_max)
    panels[0].set_ylim(-r_max, r_max)
    panels[0].set_title("multipliers and the unit circle")
    if zoom:
        ax = panels[1]
        if all_mu.size:
            # the decile of largest moduli and the unit-circle point nearest to the worst one:
            # the window shows the stability margin
            mod = np.abs(all_mu)
            near = all_mu[mod >= np.quantile(mod, 0.9)]
            w = all_mu[int(np.argmax(mod))]
            pts = np.concatenate([near, [w / abs(w) if abs(w) > 0 else 1.0]])
            lo_x, hi_x = pts.real.min(), pts.real.max()
            lo_y, hi_y = pts.imag.min(), pts.imag.max()
            half = 0.55 * max(hi_x - lo_x, hi_y - lo_y, 2e-2)
            cx, cy = (lo_x + hi_x) / 2, (lo_y + hi_y) / 2
            ax.set_xlim(cx - half, cx + half)
            ax.set_ylim(cy - half, cy + half)
        ax.set_title("zoom on the largest multipliers")
    if panels[0].get_legend_handles_labels()[0]:       # nothing finite to show: no legend
        panels[0].legend(fontsize="small", loc="lower left")
    if title:
        fig.suptitle(title)
    return _save(fig, path)


def plot_rho(groups: Mapping[str, object], path, *, margin: float | None = None,
             title: str | None = None) -> Path:
    """Spectral radius ρ = max |μ| per inertia (vertex, sample, ...), sorted, against rank.

    Parameters
    ----------
    groups : mapping name -> array_like of float
        ρ per candidate inertia of each group (e.g. ``{"vertices": rho_v, "samples": rho_s}``);
        a scalar group (``"nominal"``, ``"worst"``) is drawn as a horizontal marker line.
    margin : float, optional
        Required stability margin: a dashed line at ``1 - margin`` (the solid line is ρ = 1).
    """
    if not isinstance(groups, Mapping) or not groups:
        raise InputError("groups: expected a non-empty mapping name -> spectral radii", "groups")
    if margin is not None and not (np.isfinite(margin) and 0 <= margin < 1):
        raise InputError(f"margin: expected a number in [0, 1), got {margin!r}", "margin")
    fig = _new_figure(7.5, 4.2)
    ax = fig.subplots()
    for name, rho in groups.items():
        rho = np.asarray(rho, dtype=float)
        if rho.ndim == 0:
            if np.isfinite(rho):
                style = _GROUP_MARKERS.get(name, {})
                ax.axhline(float(rho), lw=1.2, ls=":", color=style.get("color", style.get(
                    "edgecolors", "tab:purple")), label=f"{name}: ρ = {float(rho):.6f}")
            continue
        r = np.sort(_finite(rho))[::-1]
        if r.size == 0:
            continue
        x = (np.arange(r.size) + 0.5) / r.size
        style = _GROUP_MARKERS.get(name, dict(marker="."))
        ax.plot(x, r, ls="-", lw=0.8, marker=style.get("marker", "."), ms=3,
                color=style.get("color"), label=f"{name} ({r.size}), max {r[0]:.6f}")
    ax.axhline(1.0, color="k", lw=1.2, label="ρ = 1 (stability limit)")
    if margin:
        ax.axhline(1.0 - margin, color="k", ls="--", lw=0.9, label=f"ρ = 1 − {margin:g} (margin)")
    ax.set_xlabel("fraction of the group (sorted, worst first)")
    ax.set_ylabel("spectral radius ρ = max |μ|")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize="small", loc="best")
    if title:
        fig.suptitle(title)
    return _save(fig, path)


# --------------------------------------------------------------------------- comparisons

def plot_comparison(rows: Sequence[Mapping], metrics: Sequence[str], path, *,
                    label_key: str = "design", title: str | None = None,
                    log: Sequence[str] = ()) -> Path:
    """Bar charts comparing designs (e.g. LQR vs LMI), one panel per metric.

    Parameters
    ----------
    rows : sequence of mapping
        One row per design, with ``label_key`` and a number (or a 3-vector, drawn as grouped bars
        roll/pitch/yaw) for each metric.
    metrics : sequence of str
        Keys of the rows to draw.
    log : sequence of str
        Metrics drawn on a logarithmic axis.

    Notes
    -----
    A value of +inf (an unstable design: a diverging amplitude, an infinite settling time) is
    not an empty bar: it is drawn as a red hatched bar up to the top of the axis, labelled "∞";
    NaN is labelled "n/a".
    """
    if not rows or not metrics:
        raise InputError("rows, metrics: expected at least one row and one metric", "rows")
    missing = [m for m in metrics if any(m not in r for r in rows)]
    if missing:
        raise InputError(f"metrics: {missing} missing from some rows", "metrics")
    labels = [str(r.get(label_key, f"design {k + 1}")) for k, r in enumerate(rows)]
    n = len(metrics)
    ncol = min(n, 3)
    nrow = -(-n // ncol)
    fig = _new_figure(3.6 * ncol, 3.2 * nrow)
    panels = np.atleast_1d(fig.subplots(nrow, ncol, squeeze=False)).ravel()
    x = np.arange(len(rows))
    for ax, metric in zip(panels, metrics):
        vals = [np.atleast_1d(np.asarray(r[metric], dtype=float)) for r in rows]
        width_n = max(v.size for v in vals)
        w = 0.8 / width_n
        special = []            # (x position, +inf or nan) of the bars without a finite height
        for j in range(width_n):
            raw = [v[j] if v.size > j else np.nan for v in vals]
            h = [np.nan if not np.isfinite(v) else v for v in raw]
            lab = AXES[j] if width_n == 3 else None
            xj = x + (j - (width_n - 1) / 2) * w
            ax.bar(xj, h, width=w, label=lab)
            special += [(xj[i], v) for i, v in enumerate(raw)
                        if not np.isfinite(v) and (v > 0 or np.isnan(v)) and i < len(rows)
                        and vals[i].size > j]
        ax.set_xticks(x, labels, rotation=20, ha="right", fontsize="small")
        ax.set_title(metric, fontsize="medium")
        ax.grid(True, axis="y", alpha=0.3)
        if metric in log:
            ax.set_yscale("log")
        _mark_non_finite(ax, special, w, log=metric in log)
        if width_n == 3:
            ax.legend(fontsize="x-small")
    for ax in panels[n:]:
        ax.set_visible(False)
    if title:
        fig.suptitle(title)
    return _save(fig, path)


def _mark_non_finite(ax, special, width: float, *, log: bool = False):
    """Hatched bars up to the axis top labelled "∞" for +inf values, a "n/a" label for NaN."""
    if not special:
        return
    lo, hi = ax.get_ylim()
    if any(np.isposinf(v) for _, v in special):
        hi = hi * 1.15 if log else hi + 0.12 * (hi - lo)
        ax.set_ylim(lo, hi)
    bottom = lo if log else max(lo, 0.0)
    for xi, v in special:
        if np.isposinf(v):
            ax.bar(xi, hi - bottom, bottom=bottom, width=width, fill=False, hatch="///",
                   edgecolor="tab:red", linewidth=0.8)
            ax.annotate("∞", (xi, hi), xytext=(0, -2), textcoords="offset points", ha="center",
                        va="top", color="tab:red", fontsize="large", fontweight="bold",
                        bbox=dict(facecolor="white", edgecolor="none", pad=1.0))
        else:
            ax.annotate("n/a", (xi, bottom), xytext=(0, 2), textcoords="offset points",
                        ha="center", va="bottom", color="0.4", fontsize="x-small", rotation=90)
    ax.set_ylim(lo, hi)


def plot_gamma_bar(q1, curves: Mapping[str, object], path, *, title: str | None = None,
                   xlabel: str = "q1 (q2 = q3 = 1)") -> Path:
    """Diagonal of the averaged projection Γ̄ against q1 for several variants.

    Parameters
    ----------
    q1 : array_like (n,)
        Abscissa (the weight q1, or any other swept quantity, see ``xlabel``).
    curves : mapping variant -> array_like (n, 3)
        Diagonal ``(Γ̄11, Γ̄22, Γ̄33)`` per abscissa value, e.g. ``{"corrected": ..., "seed": ...}``
        (``"seed"``: the thesis's formula (4.8)).
    path : str or Path
        PNG file to write.

    Notes
    -----
    The band [0, 1] is shaded: the diagonal of an average of projections cannot leave it, which
    the formula (4.8) of the thesis (Introzzi 2010, see docs/references.md) does
    (``docs/averaging.md``).
    """
    q1 = np.asarray(q1, dtype=float).ravel()
    if not isinstance(curves, Mapping) or not curves:
        raise InputError("curves: expected a non-empty mapping variant -> (n, 3) diagonals", "curves")
    fig = _new_figure(10.5, 3.6)
    panels = fig.subplots(1, 3, sharex=True)
    styles = ["-", "--", ":", "-."]
    for v, (name, diag) in enumerate(curves.items()):
        diag = np.asarray(diag, dtype=float)
        if diag.shape != (q1.size, 3):
            raise InputError(f"curves[{name!r}]: expected shape ({q1.size}, 3), got {diag.shape}",
                             "curves")
        for k, ax in enumerate(panels):
            ax.plot(q1, diag[:, k], ls=styles[v % len(styles)], lw=1.5, label=name)
    for k, ax in enumerate(panels):
        ax.axhspan(0.0, 1.0, color="tab:green", alpha=0.08, lw=0)
        ax.axhline(0.0, color="k", lw=0.5)
        ax.axhline(1.0, color="k", lw=0.5)
        ax.set_title(rf"$\bar{{\Gamma}}_{{{k + 1}{k + 1}}}$")
        ax.set_xlabel(xlabel)
        ax.grid(True, alpha=0.3)
    panels[0].legend(fontsize="small")
    if title:
        fig.suptitle(title)
    return _save(fig, path)


def plot_histogram(values, path, *, bins: int = 30, xlabel: str = "", title: str | None = None,
                   vlines: Mapping[str, float] | None = None) -> Path:
    """Histogram of one sample (array) or several overlaid (mapping label -> array).

    Parameters
    ----------
    values : array_like or mapping label -> array_like
        Samples; non-finite values are dropped (and counted in the legend).
    vlines : mapping label -> float, optional
        Reference values drawn as vertical lines (e.g. the nominal value, a requirement).
    """
    if not isinstance(bins, (int, np.integer)) or isinstance(bins, bool) or bins < 1:
        raise InputError(f"bins: expected a positive integer, got {bins!r}", "bins")
    data = values if isinstance(values, Mapping) else {"": values}
    fig = _new_figure(6.4, 3.8)
    ax = fig.subplots()
    finite_all = [_finite(v) for v in data.values()]
    pooled = np.concatenate(finite_all) if finite_all else np.zeros(0)
    edges = np.histogram_bin_edges(pooled, bins=bins) if pooled.size else bins
    for (label, v), f in zip(data.items(), finite_all):
        n_bad = np.asarray(v, dtype=float).size - f.size
        lab = label + (f" ({n_bad} non-finite)" if n_bad else "")
        ax.hist(f, bins=edges, alpha=0.6 if len(data) > 1 else 0.85, label=lab or None)
    for label, x in (vlines or {}).items():
        ax.axvline(float(x), color="k", ls="--", lw=1.0)
        ax.annotate(label, (float(x), 1), xycoords=("data", "axes fraction"), rotation=90,
                    va="top", ha="right", fontsize="small")
    ax.set_xlabel(xlabel)
    ax.set_ylabel("count")
    ax.grid(True, alpha=0.3)
    if any(label for label in data) or any(np.asarray(v, dtype=float).size > _finite(v).size
                                           for v in data.values()):
        ax.legend(fontsize="small")
    if title:
        fig.suptitle(title)
    return _save(fig, path)


# --------------------------------------------------------------------------- per-orbit curves

def plot_field_error(orbit, panels: Mapping[str, Mapping[str, object]], path, *,
                     title: str | None = None) -> Path:
    """Per-orbit comparison of two field models, one panel per quantity.

    Parameters
    ----------
    orbit : array_like (n,)
        Orbit index or start [orbits] (abscissa).
    panels : mapping ylabel -> mapping label -> array_like (n,)
        One panel per entry, e.g. ``{"RMS |b| ratio": {"dipole / IGRF": r}, "direction error
        [deg]": {"RMS": a, "max": b}}``; a label ``"reference"`` is drawn as a dotted line.
    path : str or Path
        PNG file to write.
    title : str, optional
        Figure title.

    Returns
    -------
    Path
        The file written.
    """
    x = np.asarray(orbit, dtype=float).ravel()
    if not isinstance(panels, Mapping) or not panels:
        raise InputError("panels: expected a non-empty mapping ylabel -> {label: values}", "panels")
    fig = _new_figure(7.5, 2.2 * len(panels) + 0.6)
    axes = fig.subplots(len(panels), 1, sharex=True, squeeze=False)[:, 0]
    for ax, (ylabel, curves) in zip(axes, panels.items()):
        if not isinstance(curves, Mapping) or not curves:
            raise InputError(f"panels[{ylabel!r}]: expected a non-empty mapping label -> values",
                             "panels")
        for label, y in curves.items():
            y = np.asarray(y, dtype=float).ravel()
            if y.size != x.size:
                raise InputError(f"panels[{ylabel!r}][{label!r}]: expected {x.size} values, got "
                                 f"{y.size}", "panels")
            if label == "reference":
                ax.plot(x, y, "k:", lw=1.0)
            else:
                ax.plot(x, y, marker="o", ms=3, lw=1.2, label=label)
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
        if any(label != "reference" for label in curves):
            ax.legend(fontsize="small", loc="best")
    axes[-1].set_xlabel("orbit from the epoch")
    if title:
        fig.suptitle(title)
    return _save(fig, path)


def plot_orbit_amplitudes(curves: Mapping[str, Mapping[str, object]], path, *,
                          skip_orbits: int = 0, title: str | None = None,
                          ylabel: str = "p95 of max |angle| per orbit [deg]") -> Path:
    """Per-orbit attitude amplitudes [deg] of several designs in several fields, per axis.

    Parameters
    ----------
    curves : mapping design -> mapping field -> array_like (n_orbits, 3)
        E.g. ``{"LQR": {"IGRF-14": a, "dipole": b}}`` (roll, pitch, yaw per orbit); one colour per
        design, one line style per field (solid, dashed, dotted, in order). Non-finite values
        are left out (a tumbled or diverged run).
    path : str or Path
        PNG file to write.
    skip_orbits : int
        The first orbits (the transient) are shaded.
    title : str, optional
        Figure title.
    ylabel : str
        What the curves are (drawn on a logarithmic axis).

    Returns
    -------
    Path
        The file written.
    """
    if not isinstance(curves, Mapping) or not curves:
        raise InputError("curves: expected a non-empty mapping design -> {field: (n, 3)}", "curves")
    styles = ["-", "--", ":", "-."]
    colors = [f"C{k}" for k in range(10)]
    n_lines = sum(len(v) if isinstance(v, Mapping) else 1 for v in curves.values())
    fig = _new_figure(7.5, 6.6 + 0.18 * ((n_lines + 1) // 2))
    axes = fig.subplots(3, 1, sharex=True)
    for c, (design, by_field) in enumerate(curves.items()):
        if not isinstance(by_field, Mapping) or not by_field:
            raise InputError(f"curves[{design!r}]: expected a non-empty mapping field -> (n, 3)",
                             "curves")
        for s, (fld, a) in enumerate(by_field.items()):
            a = np.asarray(a, dtype=float)
            if a.ndim != 2 or a.shape[1] != 3:
                raise InputError(f"curves[{design!r}][{fld!r}]: expected shape (n_orbits, 3), got "
                                 f"{a.shape}", "curves")
            x = np.arange(a.shape[0]) + 0.5
            for k, ax in enumerate(axes):
                y = np.where(np.isfinite(a[:, k]) & (a[:, k] > 0), a[:, k], np.nan)
                ax.plot(x, y, ls=styles[s % len(styles)], color=colors[c % len(colors)], lw=1.3,
                        marker=".", ms=4, label=f"{design}, {fld}" if k == 0 else None)
    for k, ax in enumerate(axes):
        if skip_orbits:
            ax.axvspan(0, skip_orbits, color="0.85", alpha=0.5, lw=0)
        ax.set_yscale("log")
        ax.set_ylabel(f"{AXES[k]} [deg]")
        ax.grid(True, which="both", alpha=0.3)
    fig.legend(fontsize="x-small", loc="outside lower center", ncol=2)
    axes[-1].set_xlabel("orbit of the run")
    fig.supylabel(ylabel, fontsize="small")
    if title:
        fig.suptitle(title)
    return _save(fig, path)


def plot_worst_vs_bound(rows: Sequence[Mapping], bound_deg: float, path, *,
                        key: str = "worst over the box [deg]", label_key: str = "design",
                        title: str | None = None) -> Path:
    """Worst roll/pitch/yaw amplitude of each design (grouped bars, log axis) against a bound.

    Parameters
    ----------
    rows : sequence of mapping
        One row per design with ``label_key`` and ``key`` (3 angles [deg]; +inf for a design
        unstable somewhere in the box, drawn as a hatched "∞" bar).
    bound_deg : float
        The LP lower bound [deg] (``rm.performance_bound(mission).max_angle_deg``): a dashed line.
    """
    if not rows:
        raise InputError("rows: expected at least one design row", "rows")
    if not (np.isfinite(bound_deg) and bound_deg > 0):
        raise InputError(f"bound_deg: expected a positive number, got {bound_deg!r}", "bound_deg")
    vals = np.array([np.asarray(r[key], dtype=float).reshape(3) for r in rows])
    labels = [str(r.get(label_key, f"design {k + 1}")) for k, r in enumerate(rows)]
    fig = _new_figure(max(7.0, 0.9 * len(rows) + 3.0), 4.8)
    ax = fig.subplots()
    x = np.arange(len(rows))
    w = 0.8 / 3
    special = []
    for j, axis in enumerate(AXES):
        xj = x + (j - 1) * w
        h = np.where(np.isfinite(vals[:, j]), vals[:, j], np.nan)
        ax.bar(xj, h, width=w, label=axis)
        special += [(xj[i], v) for i, v in enumerate(vals[:, j]) if not np.isfinite(v)]
    ax.set_yscale("log")
    ax.axhline(bound_deg, color="k", ls="--", lw=1.2,
               label=f"LP bound {bound_deg:.3g} deg (any controller)")
    ax.set_xticks(x, labels, rotation=25, ha="right", fontsize="x-small")
    ax.set_ylabel("worst steady amplitude over the box [deg]")
    ax.grid(True, axis="y", alpha=0.3, which="both")
    _mark_non_finite(ax, special, w, log=True)
    ax.legend(fontsize="small")
    if title:
        ax.set_title(title)
    return _save(fig, path)


def plot_gains_over_orbit(gains: Mapping[str, object], path, *, title: str | None = None) -> Path:
    """Periodic gains against the orbit phase: the 2-norm of each row of ``K_k``.

    Parameters
    ----------
    gains : mapping name -> array_like (N, 3, nx)
        Phase gains of each design (piecewise constant over N equal phases: drawn as steps).
        Rows are normalised by the design's largest row norm, so designs of different units
        (torque or dipole gains) share one axis per channel. With integral action
        (``nx > 6``) the norm is that of the state-feedback part (the first 6 columns).
    """
    if not isinstance(gains, Mapping) or not gains:
        raise InputError("gains: expected a non-empty mapping name -> (N, 3, 6) gains", "gains")
    fig = _new_figure(8.0, 7.0)
    panels = fig.subplots(3, 1, sharex=True)
    for name, K in gains.items():
        K = np.asarray(K, dtype=float)
        if K.ndim != 3 or K.shape[1] != 3 or K.shape[2] < 6:
            raise InputError(f"gains[{name!r}]: expected shape (N, 3, 6) (or (N, 3, 6 + integrals)),"
                             f" got {K.shape}", "gains")
        norms = np.linalg.norm(K[..., :6], axis=2)                # (N, 3)
        scale = float(np.max(norms)) or 1.0
        phase = np.arange(K.shape[0] + 1) / K.shape[0]
        for i, ax in enumerate(panels):
            ax.stairs(norms[:, i] / scale, phase, label=str(name))
    for i, ax in enumerate(panels):
        ax.set_ylabel(f"|K_k row {AXES[i]}| / max")
        ax.grid(True, alpha=0.3)
    panels[-1].set_xlabel("orbit phase (fraction of the orbit from the gain's phase origin)")
    panels[0].legend(fontsize="x-small")
    if title:
        fig.suptitle(title)
    return _save(fig, path)
