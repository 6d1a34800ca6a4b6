"""The probes' files kept in studies/probes/ (switched designs of the joint tuning's generator,
studies/joint_minimax_design.py, not shipped; docs/designs.md records them): each loads as the
structure its probe tunes, and where the file records its checks, the steady state over the box
and the certificate are what the package computes now."""

from pathlib import Path

import numpy as np
import pytest

import robustmag as rm
from robustmag.model.loop import PeriodicLoop

PROBES = Path(__file__).resolve().parents[2] / "studies" / "probes"
FILES = sorted(PROBES.glob("*.json"))


def test_the_probe_files_are_there():
    assert {p.stem for p in FILES} >= {"mirror", "mirror-tent"}


@pytest.mark.parametrize("path", FILES, ids=[p.stem for p in FILES])
def test_probe_file_loads_as_its_structure(goce, path):
    d = rm.load_design(path)
    assert d.periodic and d.schedule == "field" and d.gain_input == "torque"
    assert d.mirror_xi_deg == 90.0                     # the half-orbit switch below 90 deg
    loop = PeriodicLoop(goce, d)
    assert loop.mirror_xi_deg == 90.0
    assert (loop.cross_track_gains is not None) == path.stem.startswith("mirror-tent")
    if loop.cross_track_gains is not None:
        # read with the switch: no correction in the mission's own dipole (96 deg), 0.105 at 90
        assert float(np.max(np.abs(loop.cross_track(np.linspace(0, 6e3, 7))))) < 1e-12


@pytest.mark.parametrize("path", [p for p in FILES if p.stem == "mirror-tent"],
                         ids=lambda p: p.stem)
def test_recorded_checks_are_what_the_package_computes(goce, path):
    d = rm.load_design(path)
    checks = d.info["checks"]
    assert checks is not None
    box = goce.spacecraft.inertia_box
    inertias = np.concatenate([goce.spacecraft.inertia_kgm2[None], box.vertices()])
    ss = rm.steady_state(goce, d, inertia=inertias, steps_per_orbit=2400)
    rec = checks["steady_state"]
    np.testing.assert_allclose(np.max(ss.amplitude_deg, axis=0), rec["worst_amplitude_deg"],
                               rtol=1e-6)
    np.testing.assert_allclose(ss.amplitude_deg[0], rec["nominal_amplitude_deg"], rtol=1e-6)
    c = rm.certify(goce, d, samples=0, seed=0, search=False)
    # nominal + vertices only: never above the recorded worst over 500 samples and the search
    assert c.verdict == "stable"
    assert c.worst_rho <= checks["certificates"]["continuous"]["worst_rho"] * (1 + 1e-9)
