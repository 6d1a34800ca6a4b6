"""The studies run end to end on small settings and write their reports."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import robustmag as rm

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow      # ~45 s; the README's quick start runs the full study, and its parts are unit-tested
def test_thesis_study_quick(tmp_path):
    out = tmp_path / "thesis"
    r = subprocess.run([sys.executable, str(ROOT / "studies" / "thesis_reproduction.py"), "-o", str(out),
                        "--quick"], capture_output=True, text=True, timeout=600,
                       env={**__import__("os").environ, "MPLBACKEND": "Agg"})
    assert r.returncode == 0, r.stderr
    assert "report.md" in r.stdout
    md = (out / "report.md").read_text()
    assert "| thesis | 13 |" in md and "| corrected | 13 |" in md
    html = (out / "report.html").read_text()
    assert "data:image/png;base64" in html
    res = json.loads((out / "results.json").read_text())
    rows = res["results"]["table"]
    assert {r["Gamma_bar"] for r in rows} == {"thesis", "corrected"}
    assert {r["q1"] for r in rows} == {1.0, 7.0, 13.0}
    # per variant: fig. 5.3, 5.4, 5.6, 5.7, 5.5, 5.8, 5.9/5.10 (q1 = 1 and 13), 5.11
    assert len(list((out / "figures").glob("fig5.*.png"))) == 18


def test_robustness_study_quick(tmp_path):
    from robustmag.studies.robustness import run
    out = run(tmp_path / "rob", quick=True, progress=False)
    md = (out / "report.md").read_text()
    assert "Floquet certificates" in md and "Monte Carlo over the box" in md
    res = json.loads((out / "results.json").read_text())["results"]
    assert {r["model"] for r in res["monte_carlo"]} == {"nonlinear", "linear"}
    assert all(r["verdict"] == "stable" for r in res["certificates"] if r["design"].startswith("LQR"))


@pytest.mark.slow      # ~45 s; its pieces (designs, steady state, certificates, bound) are unit-tested
def test_lqr_vs_lmi_study_quick(tmp_path):
    from robustmag.studies.lqr_vs_lmi import run
    out = run(tmp_path / "cmp", quick=True, progress=False)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cmp"]      # atomic: no temporary left
    assert {p.name for p in (out / "figures").iterdir()} == {"worst_vs_bound.png", "gains.png",
                                                             "multipliers.png"}
    rows = json.loads((out / "results.json").read_text())["results"]["comparison"]
    names = [r["design"] for r in rows]
    for prefix in ("averaged LQR", "Wood-Chen", "constant gain, LMI + tuning",
                   "periodic LQR (torque", "robust periodic LMI, pure",
                   "LP lower bound"):
        assert any(n.startswith(prefix) for n in names), prefix
    bound = next(r for r in rows if r["status"] == "bound")["worst angle [deg]"]
    assert 0.4 < bound < 0.6                                   # 0.5248 deg at 64 steps
    for r in rows:
        if r["status"] != "ok":
            continue
        r = {k: float(v) if v in ("inf", "-inf", "nan") else v for k, v in r.items()}  # JSON strings
        assert r["certificate"] in ("stable", "unstable", "undecided")
        # no design beats what no controller can do (a worst angle below the bound is a bug)
        assert r["worst angle [deg]"] >= bound
        if r["certificate"] == "unstable":
            assert r["worst angle [deg]"] == float("inf") or r["worst rho (box)"] > 1
        if r["design"].startswith("robust periodic LMI"):
            assert r["certificate"] == "stable" and r["worst rho (box)"] < 0.5

@pytest.mark.slow      # ~3 min; its workflows (field, Monte Carlo, JSR) are unit-tested in tests/workflows
def test_real_field_study_quick(tmp_path):
    # the whole study on reduced settings (2 samples, 1 epoch, 5 orbits, JSR over 4 orbits at
    # 2 vertices, 3 family members, the LMI at the nominal inertia): a smoke test of the path
    from robustmag.cli import build_parser
    from robustmag.studies.real_field import run
    args = build_parser().parse_args(["study", "real-field", "-o", str(tmp_path / "x"), "--quick"])
    assert args.name == "real-field" and args.quick
    out = run(tmp_path / "rf", quick=True, progress=False)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rf"]      # atomic: no temporary left
    md = (out / "report.md").read_text()
    for heading in ("## Summary", "## The field: package dipole against IGRF-14",
                    "## Nonlinear Monte Carlo in IGRF-14 and in the dipole",
                    "## Certificates: which field each one covers",
                    "## How far from the best any controller could do", "## Proven vs sampled"):
        assert heading in md
    assert "data:image/png;base64" in (out / "report.html").read_text()
    assert {p.name for p in (out / "figures").iterdir()} == {"field_error.png",
                                                            "orbit_amplitudes.png"}
    doc = json.loads((out / "results.json").read_text())
    res = doc["results"]
    names = [r["design"] for r in res["summary"]]
    shipped = ["goce-minimax", "goce-periodic-lmi", "goce-tuned",
               "goce-joint-minimax (recommended)"]
    assert names[:5] == ["thesis LQR (q1=13)", *shipped]
    names = [names[0], names[3], *names[5:]]     # the others, in the order of the earlier rows
    assert names[2:4] == ["periodic LQR", "periodic LQR, torque input, field-phase"]
    assert names[4].startswith("robust periodic LMI") and len(names) == 7
    assert names[5] == "LQR along the field (time table)"
    assert names[6] == "recommended in IGRF-14 (minimax-tuned table)"
    assert len(res["field_error"]) == 16                      # the orbits of one day
    assert all(0.9 < r["RMS |b| ratio"] < 1.1 for r in res["field_error"])
    mc = [r for r in res["monte_carlo"] if r.get("box runs")]
    assert len(mc) == 19 and {r["field"] for r in mc} == {"IGRF-14", "dipole"}
    # the recommended IGRF-14 table flies in IGRF-14 only (no periodic twin): n/a elsewhere
    assert [r["field"] for r in mc if r["design"] == names[6]] == ["IGRF-14"]
    rec = {r["design"]: r for r in res["summary"]}[names[6]]
    assert rec["tumbled, dipole"] == rec["rho, dipole (vertices)"] == "n/a"
    assert rec["tumbled, IGRF-14"] == "0/34" and rec["worst [deg], IGRF-14"] < 30
    assert all(r["box runs"] == 34 and 0 <= r["tumbled"] <= 34 for r in mc)
    floor = res["performance_bound"]["max_angle_deg"]
    assert 0 < floor < 1 and res["monte_carlo"][-1]["worst roll [deg]"] == floor
    for r in res["certificates"]:
        assert r["JSR verdict"] in ("stable", "unstable", "undecided", "failed")
        assert r["JSR lower"] <= r["JSR upper"] * (1 + 1e-9)
    inp = doc["provenance"]["inputs"]
    assert inp["quick"] and inp["monte_carlo"]["seed"] == 0 and inp["monte_carlo"]["epochs"] == 1
    assert inp["designs"][names[4]]["objective"] == "hinf"
    assert inp["designs"][names[3]]["schedule"] == "field"
    # the time table covers the Monte Carlo runs and the JSR windows; its certificates are its
    # twin's (the same recipe along each periodic field)
    assert inp["designs"][names[5]]["days"] >= 5 * 5370.0 / 86400.0
    assert "twin" in inp["designs"][names[5]]
    verdicts = {r["design"]: r["JSR verdict"] for r in res["certificates"]}
    assert verdicts[names[5]] == verdicts[names[6]] == "stable"
    assert inp["designs"][names[6]]["call"] == "load_design('goce', field='igrf')"


def test_real_field_study_lists_the_shipped_igrf_design_and_knows_its_span(goce):
    # the recommended IGRF-14 table is studied without a twin, and only where it reaches: its
    # 27 orbits cover the default runs (starts up to 16 h + 16 orbits = 1.66 days), not 2 days
    from robustmag.studies.real_field import RECOMMENDED_IGRF_NAME, designs_to_study, table_days
    makers = designs_to_study(goce, field=object(), days=1.0)
    make, opts = makers[RECOMMENDED_IGRF_NAME]
    assert "only_along" in opts and "twin" not in opts
    d = make()
    assert d.info["shipped_as"] == "goce-igrf-minimax"
    T_day = goce.orbit.period_s / 86400.0
    assert table_days(goce, d) == pytest.approx(27 * T_day, rel=1e-12)
    assert 2 / 3 + 16 * T_day <= table_days(goce, d) < 2.0
    assert table_days(goce, rm.load_design("goce")) == float("inf")
    assert RECOMMENDED_IGRF_NAME not in designs_to_study(rm.load_mission("cubesat"), field=object())


def test_real_field_study_flies_every_shipped_periodic_design(goce):
    # the shipped periodic designs (not the IGRF-14 table) are studied as periodic designs, in
    # both fields; the recommended one comes last and says so
    from robustmag.design.files import RECOMMENDED, designs_for
    from robustmag.studies.real_field import RECOMMENDED_SUFFIX, shipped_to_study
    rows = shipped_to_study(goce)
    assert sorted(n.removesuffix(RECOMMENDED_SUFFIX) for n in rows) == sorted(
        designs_for("goce"))
    assert list(rows)[-1] == RECOMMENDED["goce"] + RECOMMENDED_SUFFIX
    files = designs_for("goce")
    for name, (make, opts) in rows.items():
        d = make()
        assert np.array_equal(d.gains, files[name.removesuffix(RECOMMENDED_SUFFIX)].gains)
        assert d.schedule != "time" and "only_along" not in opts
    assert shipped_to_study(rm.load_mission("cubesat")) == {}


@pytest.mark.parametrize("kw, field", [({"orbits": 3.0}, "orbits"), ({"days": 0.01}, "days"),
                                       ({"days": 400.0}, "days"), ({"samples": -1}, "samples"),
                                       ({"epochs": 0}, "epochs"), ({"seed": 1.5}, "seed"),
                                       ({"quick": "yes"}, "quick")])
def test_real_field_study_rejects_bad_settings(kw, field):
    from robustmag.errors import InputError
    from robustmag.studies.real_field import compute
    with pytest.raises(InputError) as exc:
        compute("goce", **kw)
    assert exc.value.field == field
