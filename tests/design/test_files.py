"""Shipped design files (rm.load_design / rm.shipped_designs) and the layering of the design package."""

import ast
import json
import pathlib

import numpy as np
import pytest

import robustmag as rm
from robustmag.design.files import DESIGNS_DIR
from robustmag.errors import InputError


@pytest.fixture(scope="module")
def tuned():
    return rm.load_design("goce-tuned")


@pytest.fixture(scope="module")
def pure(goce):
    return rm.design_lmi(goce)                       # the pure periodic LMI gain, ~4 s


def test_shipped_designs_are_listed_and_packaged():
    assert "goce-tuned" in rm.shipped_designs()
    assert (DESIGNS_DIR / "goce-tuned.json").is_file()
    pyproject = pathlib.Path(rm.__file__).parent.parent / "pyproject.toml"
    if pyproject.is_file():                          # source tree: the files are package data
        assert '"designs/*.json"' in pyproject.read_text()


def test_load_design_round_trip(tmp_path, tuned):
    assert tuned.kind == "lmi+tuned" and tuned.mission == "goce"
    prov = tuned.info["provenance"]
    assert prov["certificates"]["continuous"]["worst_rho"] == pytest.approx(0.686)
    assert prov["certificates"]["sampled_data"]["sample_time_s"] == 1.0
    path = tuned.save(tmp_path / "copy.json")
    again = rm.load_design(path)
    assert np.array_equal(again.K, tuned.K) and np.array_equal(again.q, tuned.q)
    assert again.kind == tuned.kind and again.info["provenance"] == prov
    assert rm.load_design(str(path)).parameters == tuned.parameters
    assert rm.load_design(tuned) is tuned


def test_bad_design_name_lists_the_shipped_ones(tmp_path):
    with pytest.raises(InputError) as err:
        rm.load_design("goce-tunned")
    assert err.value.field == "design" and "goce-tuned" in str(err.value)
    assert "shipped designs" in str(err.value)
    with pytest.raises(InputError, match="shipped designs"):
        rm.load_design(tmp_path / "missing.json")
    with pytest.raises(InputError, match="shipped designs"):
        rm.load_design(3)
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(InputError, match="invalid JSON"):
        rm.load_design(bad)


def test_design_lmi_is_the_pure_lmi_gain_not_the_shipped_one(pure, tuned):
    assert pure.kind == "lmi" and "gain_factors" not in pure.parameters
    assert not np.allclose(pure.K, tuned.K)


def test_shipped_tuned_gain_is_the_lmi_gain_times_its_factors(goce, pure, tuned):
    from robustmag.workflows.tuning import apply_factors, gain_mask
    F = np.asarray(tuned.info["provenance"]["tuning"]["gain_factors"])
    assert np.array_equal(F, np.asarray(tuned.parameters["gain_factors"]))
    # The LMI's minimiser is fixed only to the interior-point solver's tolerances: the same code
    # and options re-solved on another machine (BLAS, CPU, solver build) gave gains within 7e-6
    # of the largest entry (1e-2 relative in the smallest entries, along flat directions of the
    # objective). Changed options or factors move the gain by O(1): 1e-4 of its scale tells them
    # apart.
    ref = np.asarray(tuned.info["reference_K"])
    scale = np.abs(ref).max()
    assert np.allclose(pure.K, ref, rtol=0, atol=1e-4 * scale)
    assert np.allclose(tuned.K, apply_factors(ref, F), rtol=1e-15, atol=0)   # the file itself
    assert np.allclose(tuned.K, apply_factors(pure.K, F), rtol=0,
                       atol=1e-4 * np.abs(tuned.K).max())
    # the LMI parameters recorded in the file reproduce the reference gain
    lmi_params = tuned.info["provenance"]["lmi"]["parameters"]
    assert lmi_params == pure.parameters
    assert lmi_params == {k: v for k, v in tuned.parameters.items() if k != "gain_factors"}
    # factors only on the structurally coupled entries
    mask = gain_mask(goce, pure)
    assert np.all(F[~mask] == 1.0) and np.any(F[mask] != 1.0)


def test_shipped_file_is_a_design_dict_plus_provenance():
    data = json.loads((DESIGNS_DIR / "goce-tuned.json").read_text())
    assert set(data) == set(rm.Design(K=np.zeros((3, 6)), q=np.ones(3)).to_dict()) | {"provenance"}
    assert "provenance" not in data["info"]


def _imported_modules(path: pathlib.Path, package: str):
    """Absolute names of every module imported by ``path`` (also inside functions)."""
    tree = ast.parse(path.read_text())
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            out.add(mod)
            out.update(f"{mod}.{a.name}" for a in node.names)
    return out


def test_design_package_imports_no_higher_or_sibling_layer():
    root = pathlib.Path(rm.__file__).parent / "design"
    forbidden = ("robustmag.certify", "robustmag.simulation", "robustmag.report", "robustmag.workflows",
                 "robustmag.studies", "robustmag.cli")
    for path in sorted(root.rglob("*.py")):
        mods = _imported_modules(path, "robustmag.design")
        bad = sorted(m for m in mods if m.startswith(forbidden))
        assert not bad, f"{path.name} imports {bad}"


def test_mission_name_loads_its_recommended_design():
    from robustmag.design.files import RECOMMENDED
    d = rm.load_design("goce")
    ref = rm.load_design(RECOMMENDED["goce"])
    np.testing.assert_array_equal(d.K, ref.K)
    assert d.mission == "goce" and d.info["recommended_for"] == "goce"
    with pytest.raises(rm.InputError, match="recommended by mission"):
        rm.load_design("no-such-design")
