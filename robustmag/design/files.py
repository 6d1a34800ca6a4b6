"""Designs shipped as files with the package (``robustmag/designs/*.json``).

A shipped design is a :meth:`Design.to_dict <robustmag.design.common.Design.to_dict>` plus a
``"provenance"`` object saying how it was made (read back into ``info["provenance"]``). A design
that is the result of a workflow -- e.g. an LMI gain tuned on the true loop -- is recorded here
once instead of being recomputed: ``rm.load_design("goce-tuned")``.
"""

from __future__ import annotations

from pathlib import Path

from ..errors import InputError
from .common import Design

DESIGNS_DIR = Path(__file__).resolve().parent.parent / "designs"
"""Folder of the shipped design files."""


RECOMMENDED = {"goce": "goce-joint-minimax"}
"""The recommended design of a shipped mission, loaded by the mission's name
(``rm.load_design("goce")``). GOCE: ``goce-joint-minimax``, the periodic LQR (48 phases on the
measured field phase, torque input) with every gain entry tuned minimax over the inertia box in
the package's dipole *and* along IGRF-14's prediction at the nominal inertia and the 32 vertices:
worst steady roll/pitch/yaw 0.788/0.734/0.796 deg over the box (the floor for any controller is
0.525 deg), nominal roll/yaw 0.099/0.099 deg, dipoles <= 21 A m^2 steady and <= 50 A m^2 from
x0 (192 start phases), certified worst rho 0.345 (continuous and sampled at 1 s; the sampled
loop proven stable over the whole box, ``rm.prove``); in IGRF-14 no
tumble in the nonlinear Monte Carlo over the box (1596 runs), worst after the third orbit
0.94/0.93/0.99 deg, joint-spectral-radius bound 0.916 over a day -- from the start epochs it was
tuned on: from 17 of 47 other start times it exceeds 1 deg after the third orbit (worst 4.4 deg)
and from one (14 h) a vertex tumbles (docs/designs.md, "Recorded designs"). In the dipole alone
``goce-minimax`` is closer to the floor (0.60 deg) but tumbles in IGRF-14; ``goce-periodic-lmi``
(a pure LMI synthesis) has the larger stability margin (rho 0.047, proven over the whole box at
Ts = 1 s) at 3.25 deg."""


RECOMMENDED_IN_FIELD = {("goce", "igrf"): "goce-igrf-minimax"}
"""The recommended design of a shipped mission in a real field, ``rm.load_design("goce",
field="igrf")``. GOCE in IGRF-14: the real-field study's LQR time table along IGRF-14, tuned
minimax along it (a time table from the mission's epoch, 2026-01-01, over 27 orbits): no tumble
in the nonlinear IGRF-14 Monte Carlo over the box (1596 runs), worst after the third orbit
0.86 / 0.92 / 0.97 deg, joint-spectral-radius bound 0.75 over a day at the vertices
(docs/designs.md, "Minimax tuning of a time table"). A table holds only for its field, epoch
and span; ``load_design("goce")`` (one field-phase gain for both fields) flies in either."""


def shipped_designs() -> list[str]:
    """Names of the designs shipped with the package (e.g. ``"goce-tuned"``)."""
    return sorted(p.stem for p in DESIGNS_DIR.glob("*.json"))


def designs_for(mission_name: str, *, time_tables: bool = False) -> dict:
    """The shipped designs made for a mission, ``{name: Design}`` (e.g. GOCE's tuned design).

    Time tables (gains along one real field's prediction, ``schedule="time"``) only with
    ``time_tables=True``: they have no periodic steady state or Floquet certificate, and fly only
    in the field and over the span they were made for."""
    out = {}
    for name in shipped_designs():
        d = Design.load(DESIGNS_DIR / f"{name}.json")
        if d.mission == mission_name and (time_tables or d.schedule != "time"):
            out[name] = d
    return out


def design_path(name: str) -> Path:
    """Path of the shipped design ``name``; InputError listing the shipped ones if there is none."""
    if isinstance(name, str) and name in RECOMMENDED:
        name = RECOMMENDED[name]
    p = DESIGNS_DIR / f"{name}.json"
    if not isinstance(name, str) or "/" in name or "\\" in name or not p.is_file():
        raise InputError(f"design {name!r}: no such file and no shipped design of that name; "
                         f"shipped designs: {shipped_designs()}, recommended by mission: "
                         f"{sorted(RECOMMENDED)}", "design")
    return p


def load_design(name_or_path: str | Path | Design, *, field: str | None = None) -> Design:
    """Load a design: a shipped name (see :func:`shipped_designs`) or the path of a JSON file.

    Parameters
    ----------
    name_or_path : str or Path or Design
        Shipped design name (e.g. ``"goce-tuned"``), a mission name with a recommended design
        (:data:`RECOMMENDED`, e.g. ``"goce"``), or path to a design file written by
        :meth:`Design.save <robustmag.design.common.Design.save>`. A :class:`Design` is returned
        unchanged.
    field : str, optional
        With a mission name: the design recommended for that field model alone
        (:data:`RECOMMENDED_IN_FIELD`, e.g. ``load_design("goce", field="igrf")``, a time table
        along IGRF-14); ``None`` or ``"dipole"``: the mission's recommended design
        (:data:`RECOMMENDED`; GOCE's is designed for the dipole and IGRF-14 both).

    Raises
    ------
    InputError
        No such file and no shipped design of that name (the message lists the shipped ones), or
        a malformed file.
    """
    if field is not None and field != "dipole":
        key = (name_or_path, field)
        if not isinstance(name_or_path, str) or key not in RECOMMENDED_IN_FIELD:
            raise InputError(f"field={field!r}: expected a mission name with a recommended design "
                             f"in that field, one of {sorted(RECOMMENDED_IN_FIELD)}, got "
                             f"{name_or_path!r}", "field")
        from dataclasses import replace
        d = Design.load(design_path(RECOMMENDED_IN_FIELD[key]))
        return replace(d, info={**d.info, "recommended_for": f"{name_or_path} (field {field})",
                                "shipped_as": RECOMMENDED_IN_FIELD[key]})
    if isinstance(name_or_path, Design):
        return name_or_path
    if not isinstance(name_or_path, (str, Path)):
        raise InputError(f"design: expected a shipped design name or a JSON path, got "
                         f"{name_or_path!r}; shipped designs: {shipped_designs()}", "design")
    p = Path(name_or_path)
    if not p.is_file():
        if isinstance(name_or_path, str) and p.suffix != ".json" and len(p.parts) == 1:
            p = design_path(name_or_path)
        else:
            raise InputError(f"design {str(name_or_path)!r}: no such file; shipped designs: "
                             f"{shipped_designs()}", "design")
    d = Design.load(p)
    if isinstance(name_or_path, str) and name_or_path in RECOMMENDED and not Path(name_or_path).is_file():
        from dataclasses import replace
        d = replace(d, info={**d.info, "recommended_for": name_or_path,
                             "shipped_as": RECOMMENDED[name_or_path]})
    return d
