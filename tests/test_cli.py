"""The ``robustmag`` command line: driven in-process through ``main([...])`` (fast) and as a
subprocess (``python -m robustmag.cli``) for the entry point, help and error paths."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import types
from pathlib import Path

import numpy as np
import pytest

import robustmag as rm
from robustmag.cli import main

REPO_ROOT = Path(rm.__file__).resolve().parent.parent
SUBCOMMAND_HELP = [["missions"], ["design"], ["design", "lqr"], ["design", "wood-chen"],
                   ["design", "lmi"], ["design", "periodic-lqr"], ["certify"], ["simulate"],
                   ["study"]]


def cli(capsys, *argv):
    """Run main() in-process; returns (exit status, stdout, stderr)."""
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def cli_subprocess(*argv, cwd=None):
    env = dict(os.environ, MPLBACKEND="Agg")
    extra = [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p]
    env["PYTHONPATH"] = os.pathsep.join([str(REPO_ROOT), *extra])
    return subprocess.run([sys.executable, "-m", "robustmag.cli", *map(str, argv)], capture_output=True,
                          text=True, env=env, cwd=cwd, timeout=120)


def assert_one_line_error(err: str, pattern: str = ""):
    lines = err.strip().splitlines()
    assert len(lines) == 1, f"expected one line on stderr, got:\n{err}"
    assert lines[0].startswith("robustmag: error: "), lines[0]
    assert "Traceback" not in err
    if pattern:
        assert re.search(pattern, lines[0], re.I), lines[0]


@pytest.fixture(scope="module")
def design_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("design") / "design.json"
    assert main(["design", "lqr", "goce", "-o", str(path)]) == 0
    return path


@pytest.fixture(scope="module")
def unstable_design_file(tmp_path_factory):
    d = rm.design_lqr("goce")
    data = d.to_dict()
    data["K"] = (-np.asarray(d.K)).tolist()  # destabilising gain
    data["info"] = {}
    path = tmp_path_factory.mktemp("unstable") / "unstable.json"
    path.write_text(json.dumps(data))
    return path


# --------------------------------------------------------------------------- entry point and help

def test_module_entry_point_missions_json():
    res = cli_subprocess("missions", "--json")
    assert res.returncode == 0, res.stderr
    rows = json.loads(res.stdout)
    assert [r["name"] for r in rows] == rm.shipped_missions()
    goce = next(r for r in rows if r["name"] == "goce")
    assert goce["digest"] == rm.load_mission("goce").digest()
    assert abs(goce["period_s"] - 5370.1) < 0.1


def test_top_level_help(capsys):
    code, out, _ = cli(capsys, "--help")
    assert code == 0 and out.startswith("usage: robustmag")
    for name in ("missions", "design", "certify", "simulate", "study"):
        assert name in out


def test_subprocess_bad_input_is_one_line_without_traceback(tmp_path):
    res = cli_subprocess("design", "lqr", "no-such-mission", "-o", tmp_path / "d.json")
    assert res.returncode == 2
    assert_one_line_error(res.stderr, "no-such-mission.*shipped missions")
    assert res.stdout == ""


@pytest.mark.parametrize("argv", SUBCOMMAND_HELP, ids=lambda a: " ".join(a))
def test_help_of_each_subcommand(capsys, argv):
    code, out, err = cli(capsys, *argv, "--help")
    assert code == 0
    assert out.startswith("usage: robustmag " + " ".join(argv))
    assert err == ""


def test_version_and_no_command(capsys):
    code, out, _ = cli(capsys, "--version")
    assert code == 0 and rm.__version__ in out
    code, _, err = cli(capsys)
    assert code == 2 and "usage: robustmag" in err


def test_missions_human(capsys):
    code, out, _ = cli(capsys, "missions")
    goce = [line for line in out.splitlines() if line.startswith("goce ")]
    assert code == 0 and len(goce) == 1 and "5370.1 s" in goce[0]


# --------------------------------------------------------------------------- design

def test_design_lqr_writes_a_loadable_design(capsys, tmp_path):
    out = tmp_path / "sub" / "design.json"
    code, stdout, _ = cli(capsys, "design", "lqr", "goce", "-o", out)
    assert code == 0 and str(out) in stdout
    d = rm.Design.load(out)
    ref = rm.design_lqr("goce")
    assert d.kind == "lqr" and d.mission == "goce" and d.gamma_bar_variant == "corrected"
    np.testing.assert_allclose(d.K, ref.K, rtol=1e-12)
    np.testing.assert_array_equal(d.q, [13.0, 1.0, 1.0])


def test_design_options_and_json_output(capsys, tmp_path):
    out = tmp_path / "d7.json"
    code, stdout, _ = cli(capsys, "design", "lqr", "goce", "--q1", "7", "--gamma-bar", "thesis",
                          "-o", out, "--json")
    assert code == 0
    doc = json.loads(stdout)
    assert doc["path"] == str(out) and doc["design"]["gamma_bar_variant"] == "thesis"
    d = rm.Design.load(out)
    np.testing.assert_array_equal(d.q, [7.0, 1.0, 1.0])
    np.testing.assert_allclose(d.K, rm.design_lqr("goce", q=(7, 1, 1), gamma_bar="thesis").K, rtol=1e-12)

    code, _, _ = cli(capsys, "design", "lqr", "goce", "--q", "2", "1", "3", "-o", out)
    assert code == 0 and rm.Design.load(out).q.tolist() == [2.0, 1.0, 3.0]

    code, _, _ = cli(capsys, "design", "wood-chen", "goce", "--bandwidth", "3", "-o", out)
    d = rm.Design.load(out)
    assert code == 0 and d.kind == "wood-chen" and d.parameters["bandwidth"] == 3.0


def _recording(monkeypatch, module, name, result=None):
    """Replace ``module.name`` by a wrapper that records its keyword arguments (and returns
    ``result`` if given, else calls the real function and records what it returned)."""
    import importlib
    mod = importlib.import_module(module)
    real, calls = getattr(mod, name), []

    def wrapper(*args, **kwargs):
        out = real(*args, **kwargs) if result is None else result
        calls.append((kwargs, out))
        return out
    monkeypatch.setattr(mod, name, wrapper)
    return calls


def test_design_periodic_lqr(capsys, tmp_path, monkeypatch):
    out = tmp_path / "plqr.json"
    calls = _recording(monkeypatch, "robustmag.design.periodic_lqr", "design_periodic_lqr")
    code, stdout, _ = cli(capsys, "design", "periodic-lqr", "goce", "--gain-input", "torque",
                          "--q1", "2", "--phases", "24", "--schedule", "field", "-o", out)
    assert code == 0 and "24 phases, field-phase" in stdout and "averaged" not in stdout
    d = rm.Design.load(out)
    # the options reach design_periodic_lqr as given, and the file holds what it returned
    (kw, ref), = calls
    assert {k: kw[k] for k in ("gain_input", "phases", "schedule")} == {
        "gain_input": "torque", "phases": 24, "schedule": "field"}
    assert tuple(kw["q"]) == (2, 1, 1) and kw["W"] is None and kw["R"] is None
    assert d.kind == "periodic-lqr" and d.schedule == "field" and d.gain_input == "torque"
    np.testing.assert_allclose(d.K, ref.K, rtol=1e-12)
    code, _, err = cli(capsys, "design", "periodic-lqr", "goce", "--q1", "2", "-o", out)
    assert code == 2
    assert_one_line_error(err, "projection weights of a torque gain")
    code, _, err = cli(capsys, "design", "periodic-lqr", "goce", "--schedule", "sun", "-o", out)
    assert code == 2 and "invalid choice" in err
    # a gain table's span: only along a field that is not periodic (GOCE's file: the dipole)
    code, _, err = cli(capsys, "design", "periodic-lqr", "goce", "--days", "1", "-o", out)
    assert code != 0
    assert_one_line_error(err, "days")
    code, _, err = cli(capsys, "design", "lmi", "goce", "--schedule", "field", "-o", out)
    assert code == 2
    assert_one_line_error(err, "constant")


def test_design_lmi_nominal_vertex(capsys, tmp_path):
    # one design inertia keeps the synthesis fast (the 33-inertia default takes minutes)
    out = tmp_path / "lmi.json"
    code, stdout, err = cli(capsys, "design", "lmi", "goce", "--vertices", "nominal", "--q1", "13",
                            "--decay-rate", "0.05", "-o", out, "--json")
    assert code == 0, err            # this averaged LMI is feasible and passes its re-check
    d = rm.Design.load(out)
    assert d.kind == "lmi" and d.q.tolist() == [13.0, 1.0, 1.0]
    assert d.parameters["vertices"] == "nominal"
    assert json.loads(stdout)["design"]["kind"] == "lmi"


def test_design_lmi_is_the_plain_lmi_and_shipped_designs_load_by_name(capsys, tmp_path,
                                                                      monkeypatch):
    # 'design lmi' writes the pure LMI synthesis (kind "lmi"); the tuned GOCE design is a shipped
    # file that every command takes by name; --no-tuning is deprecated and changes nothing
    calls = _recording(monkeypatch, "robustmag.design.lmi", "design_lmi")
    code, _, err = cli(capsys, "design", "lmi", "goce", "-o", tmp_path / "lmi.json")
    assert code == 0, err
    plain = rm.Design.load(tmp_path / "lmi.json")
    assert plain.kind == "lmi" and "gain_factors" not in plain.parameters
    tuned = rm.load_design("goce-tuned")
    assert tuned.kind == "lmi+tuned"
    F = np.asarray(tuned.info["provenance"]["tuning"]["gain_factors"])
    # to the LMI solver's reproducibility across machines (tests/design/test_files.py)
    assert np.allclose(tuned.K, plain.K * F, rtol=0, atol=1e-4 * np.abs(tuned.K).max())
    # --no-tuning: the same call of design_lmi (the synthesis is not re-run: its result is
    # handed back), the same file
    (kw_plain, made), = calls
    again = _recording(monkeypatch, "robustmag.design.lmi", "design_lmi", result=made)
    code, _, err = cli(capsys, "design", "lmi", "goce", "--no-tuning", "-o", tmp_path / "lmi2.json")
    assert code == 0 and "deprecated" in err
    assert [kw for kw, _ in again] == [kw_plain]
    assert np.array_equal(rm.Design.load(tmp_path / "lmi2.json").K, plain.K)
    code, out, err = cli(capsys, "certify", "goce", "goce-tuned", "--samples", "2",
                         "-o", tmp_path / "cert")
    assert code == 0, err


@pytest.mark.parametrize("argv, pattern", [
    (["--objective", "bogus"], "objective"),
    (["--param", "no_such_option=3"], "no_such_option"),
    (["--param", "novalue"], "KEY=VALUE"),
])
def test_design_lmi_bad_options(capsys, tmp_path, argv, pattern):
    code, out, err = cli(capsys, "design", "lmi", "goce", *argv, "-o", tmp_path / "l.json")
    assert code == 2 and out == ""
    assert_one_line_error(err, pattern)


# --------------------------------------------------------------------------- simulate

def test_simulate_writes_report_with_embedded_figures(capsys, tmp_path, design_file):
    out = tmp_path / "sim"
    code, stdout, _ = cli(capsys, "simulate", "goce", design_file, "--orbits", "2", "-o", out)
    assert code == 0
    assert f"report: {out / 'report.md'}" in stdout
    for name in ("report.md", "report.html", "results.json", "attitude.png", "dipoles_torques.png"):
        assert (out / name).is_file(), name
    md = (out / "report.md").read_text()
    assert "](attitude.png)" in md and "](dipoles_torques.png)" in md
    html_text = (out / "report.html").read_text()
    srcs = re.findall(r'<img[^>]*src="([^"]*)"', html_text)
    assert len(srcs) == 2 and all(s.startswith("data:image/png;base64,") for s in srcs)
    data = json.loads((out / "results.json").read_text())
    summary = data["results"]["summary"]["linear"]
    assert summary["inputs"]["orbits"] == 2.0
    assert summary["inputs"]["residual_dipole_Am2"] == [2.0, 2.0, 2.0]  # the mission's default
    assert data["provenance"]["mission"]["digest"] == rm.load_mission("goce").digest()
    assert data["provenance"]["command"].startswith("robustmag simulate goce")


def test_simulate_json_and_residual_dipole(capsys, tmp_path, design_file):
    code, stdout, _ = cli(capsys, "simulate", "goce", design_file, "--orbits", "1",
                          "--residual-dipole", "0", "0", "0", "-o", tmp_path / "s", "--json")
    assert code == 0
    doc = json.loads(stdout)
    assert doc["model"] == "linear" and doc["diverged"] is False
    assert doc["summary"]["inputs"]["residual_dipole_Am2"] == [0.0, 0.0, 0.0]
    assert Path(doc["report"]["html"]).is_file()


def test_simulate_diverging_design_exits_1(capsys, tmp_path, unstable_design_file):
    code, stdout, _ = cli(capsys, "simulate", "goce", unstable_design_file, "--orbits", "2",
                          "-o", tmp_path / "s")
    assert code == 1 and "DIVERGED" in stdout and (tmp_path / "s" / "report.md").is_file()


def test_simulate_nonlinear(capsys, tmp_path, design_file):
    pytest.importorskip("robustmag.simulation.nonlinear")
    # the numpy engine: numba would compile on first use (tens of seconds in a fresh checkout)
    code, stdout, err = cli(capsys, "simulate", "goce", design_file, "--nonlinear", "--orbits", "0.25",
                            "--engine", "numpy", "-o", tmp_path / "nl", "--json")
    assert code == 0, err
    doc = json.loads(stdout)
    assert doc["model"] == "nonlinear" and doc["diverged"] is False
    data = json.loads((tmp_path / "nl" / "results.json").read_text())
    assert set(data["results"]["summary"]) == {"nonlinear", "linear"}  # linear overlaid
    assert data["provenance"]["inputs"]["engine"] == "numpy"


def test_simulate_monte_carlo(capsys, tmp_path, design_file):
    pytest.importorskip("robustmag.simulation.montecarlo")
    out = tmp_path / "mc"
    code, stdout, err = cli(capsys, "simulate", "goce", design_file, "--orbits", "1",
                            "--monte-carlo", "3", "--seed", "2", "-o", out, "--json")
    assert code == 0, err
    doc = json.loads(stdout)
    n_vertices = 2 ** rm.load_mission("goce").spacecraft.inertia_box.n_params
    assert doc["n_runs"] == 1 + n_vertices + 3 and doc["n_diverged"] == 0
    for name in ("report.md", "report.html", "results.json", "steady_roll_histogram.png"):
        assert (out / name).is_file(), name
    data = json.loads((out / "results.json").read_text())
    assert data["provenance"]["seeds"] == {"inertia_samples": 2}
    assert data["results"]["monte_carlo"]["worst_label"] == doc["worst_label"]


def test_simulate_residual_dipole_one_number_and_default(capsys, tmp_path, design_file):
    """One meaning everywhere: no flag -> the mission's residual dipole, one number -> every
    axis, 0 -> off (the same numbers as rm.simulate)."""
    goce = rm.load_mission("goce")
    design = rm.Design.load(design_file)
    for argv, expected in (([], goce.spacecraft.residual_dipole_Am2.tolist()),
                           (["--residual-dipole", "0.5"], [0.5, 0.5, 0.5]),
                           (["--residual-dipole", "0"], [0.0, 0.0, 0.0])):
        code, stdout, err = cli(capsys, "simulate", "goce", design_file, "--orbits", "1", *argv,
                                "-o", tmp_path / "r", "--json")
        assert code == 0, err
        doc = json.loads(stdout)
        assert doc["summary"]["inputs"]["residual_dipole_Am2"] == expected
        ref = rm.simulate(goce, design, orbits=1, residual_dipole_Am2=None if not argv else
                          float(argv[1]))
        np.testing.assert_allclose(doc["summary"]["steady_amplitude_deg"], ref.steady_amplitude_deg,
                                   rtol=1e-12)
    code, _, err = cli(capsys, "simulate", "goce", design_file, "--residual-dipole", "1", "2",
                       "-o", tmp_path / "r")
    assert code == 2
    assert_one_line_error(err, "--residual-dipole: expected one number")


def test_cli_is_thin_and_builders_live_in_report():
    """The report builders are in robustmag.report.builders; no feature guards in the CLI."""
    import robustmag.cli as cli_mod
    from robustmag.report import builders
    for name in ("certificate_report", "simulation_report", "monte_carlo_report",
                 "certificate_plots"):
        assert callable(getattr(builders, name))
    for gone in ("_call_with_supported", "_feature", "FeatureUnavailable", "_certificate_plots"):
        assert not hasattr(cli_mod, gone), gone
    assert len(Path(cli_mod.__file__).read_text().splitlines()) < 700


def test_help_does_not_import_heavy_modules():
    """``robustmag --help`` builds the parser only: the CLI module itself imports no numpy-heavy
    layer beyond what ``import robustmag`` already does (matplotlib and the report builders stay
    unloaded)."""
    code = ("import sys, robustmag.cli as c\n"
            "try:\n    c.main(['--help'])\nexcept SystemExit:\n    pass\n"
            "print(sorted(m for m in ('matplotlib', 'robustmag.report.builders', "
            "'robustmag.report.plotting', 'tqdm') if m in sys.modules))")
    env = dict(os.environ, MPLBACKEND="Agg")
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                         timeout=120)
    assert res.returncode == 0, res.stderr
    assert res.stdout.strip().splitlines()[-1] == "[]"


# --------------------------------------------------------------------------- bad input -> exit 2

def _bad_design_files(tmp: Path) -> dict[str, Path]:
    files = {"not-json": "this is not json", "a-list": "[1, 2, 3]", "no-K": '{"q": [1, 1, 1]}',
             "K-shape": '{"K": [[1, 2]], "q": [1, 1, 1]}', "K-text": '{"K": "abc", "q": [1, 1, 1]}',
             "q-negative": json.dumps({"K": np.zeros((3, 6)).tolist(), "q": [1, -1, 1]}),
             "unknown-field": json.dumps({"K": np.zeros((3, 6)).tolist(), "q": [1, 1, 1], "x": 1})}
    out = {}
    for name, text in files.items():
        p = tmp / f"{name}.json"
        p.write_text(text)
        out[name] = p
    return out


BAD_ARGV = {
    "nonexistent mission": (["design", "lqr", "no-such-mission", "-o", "{tmp}/d.json"], "no-such-mission"),
    "negative q": (["design", "lqr", "goce", "--q", "1", "-1", "1", "-o", "{tmp}/d.json"], "--q"),
    "q not a number": (["design", "lqr", "goce", "--q1", "abc", "-o", "{tmp}/d.json"], "--q1"),
    "q and q1": (["design", "lqr", "goce", "--q1", "2", "--q", "1", "1", "1", "-o", "{tmp}/d.json"],
                 "not allowed"),
    "bad gamma-bar": (["design", "lqr", "goce", "--gamma-bar", "wrong", "-o", "{tmp}/d.json"],
                      "gamma-bar"),
    "bad damping": (["design", "wood-chen", "goce", "--damping", "2", "-o", "{tmp}/d.json"], "damping"),
    "missing output": (["design", "lqr", "goce"], "output"),
    "output is a folder": (["design", "lqr", "goce", "-o", "{tmp}"], "folder"),
    "negative orbits": (["simulate", "goce", "{design}", "--orbits", "-2", "-o", "{tmp}/s"], "orbits"),
    "zero orbits": (["simulate", "goce", "{design}", "--orbits", "0", "-o", "{tmp}/s"], "orbits"),
    "nan residual dipole": (["simulate", "goce", "{design}", "--residual-dipole", "nan", "0", "0",
                             "-o", "{tmp}/s"], "residual-dipole"),
    "missing design file": (["simulate", "goce", "{tmp}/missing.json", "-o", "{tmp}/s"], "no such file"),
    "output folder is a file": (["simulate", "goce", "{design}", "-o", "{design}"], "not a folder"),
    "invalid mission file": (["simulate", "{tmp}/bad.toml", "{design}", "-o", "{tmp}/s"], "inertia"),
    "negative samples": (["certify", "goce", "{design}", "--samples", "-3", "-o", "{tmp}/c"], "samples"),
    "unknown study": (["study", "nope", "-o", "{tmp}/st"], "invalid choice"),
    "unknown command": (["frobnicate"], "invalid choice"),
    "seed without monte carlo": (["simulate", "goce", "{design}", "--seed", "3", "-o", "{tmp}/s"],
                                 "--monte-carlo"),
    "engine without nonlinear": (["simulate", "goce", "{design}", "--engine", "numpy", "-o", "{tmp}/s"],
                                 "--nonlinear"),
}


@pytest.mark.parametrize("case", list(BAD_ARGV), ids=list(BAD_ARGV))
def test_bad_input_exits_2_with_one_line(capsys, tmp_path, design_file, case):
    bad_toml = Path(rm.__file__).parent.joinpath("missions", "goce.toml").read_text().replace(
        "[0.0, 2690.0, 0.0]", "[0.0, -2690.0, 0.0]")
    (tmp_path / "bad.toml").write_text(bad_toml)
    argv, pattern = BAD_ARGV[case]
    argv = [a.format(tmp=tmp_path, design=design_file) for a in argv]
    code, out, err = cli(capsys, *argv)
    assert code == 2
    assert_one_line_error(err, pattern)
    assert out == ""


@pytest.mark.parametrize("kind", ["not-json", "a-list", "no-K", "K-shape", "K-text", "q-negative",
                                  "unknown-field"])
def test_malformed_design_file_exits_2(capsys, tmp_path, kind):
    path = _bad_design_files(tmp_path)[kind]
    code, out, err = cli(capsys, "simulate", "goce", path, "--orbits", "1", "-o", tmp_path / "s")
    assert code == 2
    assert_one_line_error(err)
    assert not (tmp_path / "s").exists()


def test_traceback_flag_reraises(tmp_path):
    with pytest.raises(rm.MissionError):
        main(["--traceback", "design", "lqr", "no-such-mission", "-o", str(tmp_path / "d.json")])


# --------------------------------------------------------------------------- certify

def test_certify_unstable_design_exits_1(capsys, tmp_path, unstable_design_file):
    out = tmp_path / "c"
    code, stdout, _ = cli(capsys, "certify", "goce", unstable_design_file, "--samples", "4",
                          "-o", out, "--json")
    assert code == 1
    doc = json.loads(stdout)
    assert doc["verdict"] == "unstable" and doc["stable"] is False
    assert doc["worst_rho"] > 1
    for name in ("report.md", "report.html", "results.json"):
        assert (out / name).is_file()


def test_certify_report(capsys, tmp_path, design_file):
    out = tmp_path / "c"
    code, stdout, _ = cli(capsys, "certify", "goce", design_file, "--samples", "4", "--seed", "1",
                          "-o", out)
    assert code in (0, 1)  # the verdict is the certify module's business; the wiring is tested here
    assert "certificate:" in stdout and f"report: {out / 'report.md'}" in stdout
    md = (out / "report.md").read_text()
    assert "## Proven vs sampled" in md and "## Verdict" in md
    data = json.loads((out / "results.json").read_text())
    assert data["results"]["verdict"] in ("stable", "unstable", "undecided")
    assert data["provenance"]["seeds"] == {"samples": 1}
    html_text = (out / "report.html").read_text()
    assert all(s.startswith("data:image/png;base64,") for s in re.findall(r'src="([^"]*)"', html_text))


# --------------------------------------------------------------------------- study (wiring)

def test_study_calls_the_study_module(capsys, tmp_path, monkeypatch):
    calls = {}

    def run(out_dir, *, quick=False, progress=True):
        calls["args"] = (Path(out_dir), quick, progress)
        path = Path(out_dir) / "report.md"
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text("# fake\n")
        return path

    monkeypatch.setitem(sys.modules, "robustmag.studies.lqr_vs_lmi",
                        types.SimpleNamespace(run=run))
    code, stdout, _ = cli(capsys, "study", "lqr-vs-lmi", "-o", tmp_path / "st", "--quick", "--json")
    assert code == 0
    # the study writes into a temporary sibling folder that then replaces the report folder
    written, quick, progress = calls["args"]
    assert written.parent == tmp_path and written.name.startswith(".st.")
    assert (quick, progress) == (True, False)                  # stderr is not a terminal
    assert json.loads(stdout)["report"] == str(tmp_path / "st" / "report.md")
    assert (tmp_path / "st" / "report.md").read_text() == "# fake\n"
    assert sorted(x.name for x in tmp_path.iterdir()) == ["st"]   # no temporary folder left


def test_certify_prove_writes_the_proof(capsys, tmp_path):
    # the corrected-average LQR q1 = 1 is unstable at a box vertex: the proof refutes it (fast)
    d = tmp_path / "q1.json"
    assert main(["design", "lqr", "goce", "--q1", "1", "-o", str(d)]) == 0
    capsys.readouterr()
    out = tmp_path / "cert"
    code, stdout, _ = cli(capsys, "certify", "goce", d, "--samples", "0", "--sample-time", "1.0",
                          "--prove", "-o", out)
    assert code == 1 and "proof over the box (sampled-data loop): refuted" in stdout
    assert rm.check_proof(out / "proof.json").verdict == "refuted"
    md = (out / "report.md").read_text()
    assert "## Proof over the whole box" in md and "refuted" in md
    res = json.loads((out / "results.json").read_text())["results"]
    assert res["proof"]["verdict"] == "refuted" and res["proof"]["file"] == "proof.json"
