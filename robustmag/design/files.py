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


RECOMMENDED = {"goce": "goce-periodic-lmi"}
"""The recommended design of a shipped mission, loaded by the mission's name
(``rm.load_design("goce")``). GOCE: the robust periodic LMI (a pure LMI synthesis, 48 phases):
certified worst rho 0.047 over the inertia box (continuous and sampled at 1 s), proven over the
whole box at Ts = 1 s, peak dipole 16 A m^2 -- in the package's dipole field. It does not reach
the performance goal over the box (worst steady roll/pitch/yaw 3.25/2.86/1.84 deg against a
floor of 0.53 deg for any controller) and is not robust in the IGRF-14 field (docs/designs.md,
"Recorded designs"). ``goce-minimax`` meets the performance goal over the box in the dipole field
(0.61 deg worst, certified rho 0.31) but tumbles in IGRF-14."""


def shipped_designs() -> list[str]:
    """Names of the designs shipped with the package (e.g. ``"goce-tuned"``)."""
    return sorted(p.stem for p in DESIGNS_DIR.glob("*.json"))


def designs_for(mission_name: str) -> dict:
    """The shipped designs made for a mission, ``{name: Design}`` (e.g. GOCE's tuned design)."""
    out = {}
    for name in shipped_designs():
        d = Design.load(DESIGNS_DIR / f"{name}.json")
        if d.mission == mission_name:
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


def load_design(name_or_path: str | Path | Design) -> Design:
    """Load a design: a shipped name (see :func:`shipped_designs`) or the path of a JSON file.

    Parameters
    ----------
    name_or_path : str or Path or Design
        Shipped design name (e.g. ``"goce-tuned"``), a mission name with a recommended design
        (:data:`RECOMMENDED`, e.g. ``"goce"``), or path to a design file written by
        :meth:`Design.save <robustmag.design.common.Design.save>`. A :class:`Design` is returned
        unchanged.

    Raises
    ------
    InputError
        No such file and no shipped design of that name (the message lists the shipped ones), or
        a malformed file.
    """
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
