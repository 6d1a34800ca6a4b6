"""New-user failures of the command line: unstable loops, out-of-range simulations, absurd
counts, atomic report folders, honest messages, zero-width boxes, figures and help texts.

Driven through ``main([...])`` as tests/test_cli.py does, and as a real subprocess
(``python -m robustmag.cli``) where the entry point itself matters."""

from __future__ import annotations

import importlib
import json
import os
import stat
import subprocess
import sys
import tempfile
import types
from pathlib import Path

import numpy as np
import pytest

import robustmag as rm
from robustmag.cli import main
from robustmag.report import builders, plotting
from robustmag.serialize import atomic_folder

REPO_ROOT = Path(rm.__file__).resolve().parent.parent


def cli(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def cli_subprocess(*argv, env=None):
    env = dict(os.environ, MPLBACKEND="Agg", **(env or {}))
    env["PYTHONPATH"] = os.pathsep.join([str(REPO_ROOT), *filter(None, env.get("PYTHONPATH", "")
                                                                  .split(os.pathsep))])
    return subprocess.run([sys.executable, "-m", "robustmag.cli", *map(str, argv)],
                          capture_output=True, text=True, env=env, timeout=300)


def one_line_error(err: str, *patterns: str):
    lines = err.strip().splitlines()
    assert len(lines) == 1, f"expected one line on stderr, got:\n{err}"
    assert lines[0].startswith("robustmag: error: ") and "Traceback" not in err
    for pattern in patterns:
        assert pattern.lower() in lines[0].lower(), lines[0]
    return lines[0]


def _design_file(folder: Path, name: str, **changes) -> Path:
    data = rm.design_lqr("goce").to_dict()
    data["info"] = {}
    data.update(changes)
    path = folder / f"{name}.json"
    path.write_text(json.dumps(data))
    return path


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("designs")
    K = np.asarray(rm.design_lqr("goce").K)
    nan_K = K.copy()
    nan_K[0, 0] = np.nan
    return {"ok": _design_file(tmp, "ok"),
            "negative": _design_file(tmp, "negative", K=(-K).tolist()),
            "huge": _design_file(tmp, "huge", K=(1e6 * K).tolist()),
            "nan": _design_file(tmp, "nan", K=nan_K.tolist()),
            "hello": _design_file(tmp, "hello", K="hello"),
            "banana": _design_file(tmp, "banana", kind="banana")}


@pytest.fixture(scope="module")
def zero_box_mission(tmp_path_factory):
    text = Path(rm.__file__).parent.joinpath("missions", "goce.toml").read_text()
    lines = [("inertia_halfwidth_kgm2 = [[0.0, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]"
              if line.startswith("inertia_halfwidth_kgm2") else line) for line in text.splitlines()]
    path = tmp_path_factory.mktemp("mission") / "zero_box.toml"
    path.write_text("\n".join(lines) + "\n")
    return path


# --------------------------------------------------------------------------- 1. unstable loops

def test_certify_of_an_overflowing_loop_is_a_failed_check_subprocess(tmp_path, files):
    """K x 1e6: the monodromy overflows; the verdict is printed, the report written, exit 1."""
    res = cli_subprocess("certify", "goce", files["huge"], "--samples", "2", "-o", tmp_path / "c")
    assert res.returncode == 1, res.stderr
    assert "infs or NaNs" not in res.stderr and "Traceback" not in res.stderr
    assert "robustmag: error" not in res.stderr
    assert res.stdout.count("certificate: ") == 1
    verdict = res.stdout.split("certificate: ")[1].split()[0]
    assert verdict in ("unstable", "undecided")
    assert (tmp_path / "c" / "report.md").is_file()
    data = json.loads((tmp_path / "c" / "results.json").read_text())
    assert data["results"]["verdict"] == verdict


def test_certify_negated_gain_exits_1_with_verdict(capsys, tmp_path, files):
    code, out, err = cli(capsys, "certify", "goce", files["negative"], "--samples", "2",
                         "-o", tmp_path / "c")
    assert code == 1 and "certificate: unstable" in out and "error" not in err
    assert (tmp_path / "c" / "report.html").is_file()


@pytest.mark.parametrize("exc", [ValueError("array must not contain infs or NaNs"),
                                 np.linalg.LinAlgError("Singular matrix"),
                                 FloatingPointError("overflow encountered in matmul")],
                         ids=["ValueError", "LinAlgError", "FloatingPointError"])
def test_numerical_failure_of_certify_is_a_failed_check_not_bad_input(capsys, tmp_path, files,
                                                                      monkeypatch, exc):
    robust = importlib.import_module("robustmag.certify.robust")

    def broken(*args, **kwargs):
        raise exc

    monkeypatch.setattr(robust, "certify", broken)
    code, out, err = cli(capsys, "certify", "goce", files["ok"], "--samples", "2",
                         "-o", tmp_path / "c")
    assert code == 1, err
    assert out.startswith("certificate: undecided (the Floquet computation failed numerically")
    assert type(exc).__name__ in out and "Traceback" not in err
    data = json.loads((tmp_path / "c" / "results.json").read_text())
    assert data["results"]["verdict"] == "undecided" and type(exc).__name__ in data["results"]["error"]
    assert "UNDECIDED" in (tmp_path / "c" / "report.md").read_text()


def test_input_errors_inside_the_computation_stay_bad_input(capsys, tmp_path, files, monkeypatch):
    robust = importlib.import_module("robustmag.certify.robust")

    def bad(*args, **kwargs):
        raise rm.InputError("samples: expected an integer >= 0, got -1", "samples")

    monkeypatch.setattr(robust, "certify", bad)
    code, out, err = cli(capsys, "certify", "goce", files["ok"], "-o", tmp_path / "c")
    assert code == 2 and out == ""
    one_line_error(err, "samples")


# --------------------------------------------------------------------------- 2. simulate outcomes

def test_linear_run_leaving_the_small_angle_range_is_not_diverged(capsys, tmp_path, files):
    """A certified-stable loop under a huge residual dipole: the linear model leaves its range."""
    out_dir = tmp_path / "s"
    code, out, err = cli(capsys, "simulate", "goce", files["ok"], "--orbits", "1",
                         "--residual-dipole", "2000", "-o", out_dir)
    assert code == 0, err
    assert "DIVERGED" not in out
    assert "left the small-angle range (|angle| > 90 deg" in out
    assert "the linear model is not valid there" in out and "--nonlinear" in out
    assert "loop itself is stable" in out
    res = json.loads((out_dir / "results.json").read_text())["results"]
    assert res["outcome"]["linear"] == "left small-angle range"
    assert res["diverged"]["linear"] is False
    code, out, _ = cli(capsys, "simulate", "goce", files["ok"], "--orbits", "1",
                       "--residual-dipole", "2000", "-o", out_dir, "--json")
    doc = json.loads(out)
    assert doc["outcome"] == "left small-angle range" and doc["diverged"] is False


def test_unstable_linear_run_really_diverges(capsys, tmp_path, files):
    code, out, _ = cli(capsys, "simulate", "goce", files["negative"], "--orbits", "2",
                       "-o", tmp_path / "s", "--json")
    assert code == 1
    doc = json.loads(out)
    assert doc["diverged"] is True and doc["outcome"] == "unstable"
    assert "grows without bound" in doc["outcome_text"] and "rho" in doc["outcome_text"]
    code, out, _ = cli(capsys, "simulate", "goce", files["huge"], "--orbits", "2",
                       "-o", tmp_path / "s2")
    assert code == 1 and "DIVERGED: the state became non-finite" in out
    res = json.loads((tmp_path / "s2" / "results.json").read_text())["results"]
    assert res["outcome"]["linear"] == "diverged"


def test_run_outcome_classifies_the_nonlinear_tumble():
    x = np.zeros((5, 6))
    x[3, 0] = np.deg2rad(120.0)
    run = types.SimpleNamespace(x=x)
    assert builders.run_outcome(run, "nonlinear")[0] == "tumbled"
    assert "TUMBLED" in builders.run_outcome(run, "nonlinear")[1]
    assert builders.run_outcome(run, "linear")[0] == "left small-angle range"
    assert builders.run_outcome(run, "linear", loop_rho=1.2)[0] == "unstable"
    assert builders.run_outcome(types.SimpleNamespace(x=np.zeros((5, 6))), "linear") == ("ok", "")
    x[4, 4] = np.inf
    assert builders.run_outcome(run, "nonlinear")[0] == "diverged"
    assert set(builders.FAILED_OUTCOMES) == {"diverged", "unstable", "tumbled"}


# --------------------------------------------------------------------------- 3. absurd counts

def test_absurd_sample_count_is_refused_up_front_subprocess(tmp_path, files):
    res = cli_subprocess("certify", "goce", files["ok"], "--samples", "1000000000",
                         "-o", tmp_path / "c")
    assert res.returncode == 2 and res.stdout == ""
    line = one_line_error(res.stderr, "--samples 1000000000", "memory", "at most")
    assert "MemoryError" not in line
    assert not (tmp_path / "c").exists()


@pytest.mark.parametrize("argv, asked", [
    (["--monte-carlo", "1000000000"], "--monte-carlo 1000000000"),
    (["--orbits", "1e9"], "--orbits 1e+09"),
    (["--orbits", "1e9", "--nonlinear"], "--orbits 1e+09"),
    (["--orbits", "5000", "--monte-carlo", "10"], "--orbits 5000"),
])
def test_absurd_counts_are_refused(capsys, tmp_path, files, argv, asked):
    code, out, err = cli(capsys, "simulate", "goce", files["ok"], *argv, "-o", tmp_path / "s")
    assert code == 2 and out == ""
    one_line_error(err, asked, "needs about", "limit")
    assert not (tmp_path / "s").exists()


def test_memory_limit_can_be_set_and_long_runs_are_announced(capsys, tmp_path, files, monkeypatch):
    monkeypatch.setenv("ROBUSTMAG_MAX_MEMORY_GB", "0.25")
    code, _, err = cli(capsys, "certify", "goce", files["ok"], "--samples", "2000",
                       "-o", tmp_path / "c")
    assert code == 2
    one_line_error(err, "ROBUSTMAG_MAX_MEMORY_GB", "256 MB")
    from robustmag import cli_checks
    monkeypatch.setenv("ROBUSTMAG_MAX_MEMORY_GB", "1000")
    cli_checks.check_simulation_size(10, 5370.0, 1.0, "linear", runs=100_000, chunk=128,
                                     asked_runs=100_000)
    assert "will take about" in capsys.readouterr().err


# --------------------------------------------------------------------------- 4. atomic folders

def test_rerun_replaces_the_whole_report_folder(capsys, tmp_path, files):
    out_dir = tmp_path / "s"
    assert cli(capsys, "simulate", "goce", files["ok"], "--orbits", "1", "-o", out_dir)[0] == 0
    (out_dir / "stale_figure.png").write_bytes(b"old")
    # mark the old results (its timestamp has 1 s resolution: two fast runs can write the same)
    (out_dir / "results.json").write_text("old run")
    assert cli(capsys, "simulate", "goce", files["ok"], "--orbits", "1", "-o", out_dir)[0] == 0
    assert not (out_dir / "stale_figure.png").exists()          # nothing of the old run survives
    assert json.loads((out_dir / "results.json").read_text())["title"].startswith("Simulation")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s"]   # no temporary sibling left


def test_interrupted_rerun_leaves_the_old_report_complete(capsys, tmp_path, files, monkeypatch):
    out_dir = tmp_path / "s"
    assert cli(capsys, "simulate", "goce", files["ok"], "--orbits", "1", "-o", out_dir)[0] == 0
    old = {p.name: p.read_bytes() for p in out_dir.iterdir()}

    def interrupted(runs, model, mission, design, folder, **kw):
        plotting.plot_attitude(runs[model], Path(folder) / "attitude.png")   # half written
        raise KeyboardInterrupt

    monkeypatch.setattr(builders, "simulation_report", interrupted)
    code, _, err = cli(capsys, "simulate", "goce", files["ok"], "--orbits", "1", "-o", out_dir)
    assert code == 130 and "interrupted" in err
    assert {p.name: p.read_bytes() for p in out_dir.iterdir()} == old
    assert sorted(p.name for p in tmp_path.iterdir()) == ["s"]


def test_report_files_and_folder_get_the_umask_permissions(capsys, tmp_path, files):
    old = os.umask(0o027)
    try:
        out_dir = tmp_path / "c"
        code, _, err = cli(capsys, "certify", "goce", files["ok"], "--samples", "0",
                           "-o", out_dir)
    finally:
        os.umask(old)
    assert code in (0, 1), err
    assert stat.S_IMODE(out_dir.stat().st_mode) == 0o750         # not mkdtemp's 0700
    for p in out_dir.rglob("*"):
        want = 0o750 if p.is_dir() else 0o640
        assert stat.S_IMODE(p.stat().st_mode) == want, p


def test_output_that_is_an_existing_file_is_refused(capsys, tmp_path, files):
    toml = tmp_path / "x.toml"
    toml.write_text("a = 1\n")
    code, out, err = cli(capsys, "design", "lqr", "goce", "-o", toml)
    assert code == 2 and out == ""
    one_line_error(err, "exists and is not a design file")
    assert toml.read_text() == "a = 1\n"
    code, _, err = cli(capsys, "certify", "goce", files["ok"], "-o", toml)
    assert code == 2
    one_line_error(err, "not a folder")
    assert toml.read_text() == "a = 1\n"
    design = tmp_path / "d.json"                                  # re-writing a design is fine
    assert cli(capsys, "design", "lqr", "goce", "-o", design)[0] == 0
    assert cli(capsys, "design", "lqr", "goce", "--q1", "7", "-o", design)[0] == 0


def test_a_folder_of_other_files_is_never_replaced(capsys, tmp_path, files):
    precious = tmp_path / "mine"
    precious.mkdir()
    (precious / "thesis.tex").write_text("keep me")
    code, _, err = cli(capsys, "certify", "goce", files["ok"], "-o", precious)
    assert code == 2
    one_line_error(err, "not a report folder")
    assert (precious / "thesis.tex").read_text() == "keep me"


def test_atomic_folder_unit(tmp_path):
    target = tmp_path / "rep"
    with atomic_folder(target) as tmp:
        assert tmp.parent == tmp_path and tmp.name.startswith(".rep.")
        (tmp / "results.json").write_text("1")
    assert (target / "results.json").read_text() == "1"
    with pytest.raises(RuntimeError):
        with atomic_folder(target) as tmp:
            (tmp / "results.json").write_text("2")
            raise RuntimeError
    assert (target / "results.json").read_text() == "1"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rep"]


# --------------------------------------------------------------------------- 5. honest messages

def test_nan_in_K_says_finite(capsys, tmp_path, files):
    code, _, err = cli(capsys, "certify", "goce", files["nan"], "-o", tmp_path / "c")
    assert code == 2
    line = one_line_error(err, "finite")
    assert "got shape" not in line


def test_text_K_gets_a_clear_message(capsys, tmp_path, files):
    code, _, err = cli(capsys, "certify", "goce", files["hello"], "-o", tmp_path / "c")
    assert code == 2
    line = one_line_error(err, "K")
    assert "could not convert" not in line and "hello" in line


def test_directory_as_design_says_is_a_directory(capsys, tmp_path):
    folder = tmp_path / "adir"
    folder.mkdir()
    code, _, err = cli(capsys, "certify", "goce", folder, "-o", tmp_path / "c")
    assert code == 2
    line = one_line_error(err, "is a directory")
    assert "does not exist" not in line and "no such file" not in line


def test_design_kind_banana_is_refused_in_one_line(capsys, tmp_path, files):
    code, _, err = cli(capsys, "simulate", "goce", files["banana"], "-o", tmp_path / "s")
    assert code == 2
    one_line_error(err, "kind", "banana")


def test_unwritable_output_names_the_folder_not_the_temporary_file(capsys, tmp_path, monkeypatch):
    real = tempfile.mkstemp

    def denied(*args, dir=None, prefix=None, suffix=None, **kw):
        raise PermissionError(13, "Permission denied", os.path.join(dir, f"{prefix}abc123{suffix}"))

    monkeypatch.setattr(tempfile, "mkstemp", denied)
    folder = tmp_path / "ro"
    code, out, err = cli(capsys, "design", "lqr", "goce", "-o", folder / "d.json")
    monkeypatch.setattr(tempfile, "mkstemp", real)
    assert code == 2 and out == ""
    line = one_line_error(err, str(folder), "Permission denied")
    assert "abc123" not in line and ".tmp" not in line


@pytest.mark.skipif(not Path("/proc/self").is_dir(), reason="needs /proc (Linux)")
def test_unwritable_report_folder_subprocess(tmp_path, files):
    res = cli_subprocess("certify", "goce", files["ok"], "--samples", "0", "-o", "/proc/cert")
    assert res.returncode == 2
    line = one_line_error(res.stderr, "cannot write into folder '/proc'")
    assert ".tmp" not in line


def test_adjusted_sample_time_is_said(capsys, tmp_path, files):
    code, out, err = cli(capsys, "certify", "goce", files["ok"], "--samples", "0",
                         "--sample-time", "7", "-o", tmp_path / "c")
    assert code in (0, 1), err
    n = round(rm.load_mission("goce").orbit.period_s / 7)
    assert f"sample time 7 s -> {n} samples per orbit, effective Ts = 7.00" in out
    assert "certificate: " in out and "for the sampled-data loop" in out
    md = (tmp_path / "c" / "report.md").read_text()
    assert "sampled-data loop (zero-order hold of the dipole, Ts = 7.00" in md


# --------------------------------------------------------------------------- 6. zero-width box

def test_zero_width_box_says_what_was_skipped(capsys, tmp_path, files, zero_box_mission):
    out_dir = tmp_path / "c"
    code, out, err = cli(capsys, "certify", zero_box_mission, files["ok"], "--samples", "5",
                         "-o", out_dir)
    assert code == 0, err
    assert "no free parameters" in out and "samples, vertices and worst-case search were skipped" in out
    assert "worst rho (nominal and box centre)" in out and "worst rho over the box" not in out
    md = (out_dir / "report.md").read_text()
    assert "no free parameters" in md and "5 requested random samples" in md
    res = json.loads((out_dir / "results.json").read_text())["results"]
    assert res["box_free_parameters"] == 0 and res["skipped"] == ["samples", "vertices", "search"]
    assert "no free parameters" in res["worst_rho_label"]


# --------------------------------------------------------------------------- 7. figures, messages

def test_comparison_marks_infinite_values(tmp_path, monkeypatch):
    figs = []
    real = plotting._save
    monkeypatch.setattr(plotting, "_save", lambda fig, path: (figs.append(fig), real(fig, path))[1])
    plotting.plot_comparison([{"design": "LQR", "rho": 0.9, "steady [deg]": [2, 0.1, 0.7]},
                              {"design": "WC", "rho": np.inf, "steady [deg]": [np.inf] * 3}],
                             ["rho", "steady [deg]"], tmp_path / "cmp.png", log=("steady [deg]",))
    for ax in figs[0].axes[:2]:
        assert "∞" in [t.get_text() for t in ax.texts]
        assert any(p.get_hatch() for p in ax.patches)
        assert ax.get_ylim()[1] > 0.9


def test_monte_carlo_histogram_title_names_the_design(capsys, tmp_path, files, monkeypatch):
    titles = []
    real = plotting.plot_histogram

    def spy(*args, **kw):
        titles.append(kw.get("title"))
        return real(*args, **kw)

    monkeypatch.setattr(plotting, "plot_histogram", spy)
    code, _, err = cli(capsys, "simulate", "goce", files["ok"], "--orbits", "0.5",
                       "--monte-carlo", "1", "-o", tmp_path / "mc")
    assert code == 0, err
    label = rm.Design.load(files["ok"]).label
    assert titles and all(t.startswith(label) for t in titles)


def test_design_explains_the_averaged_poles(capsys, tmp_path):
    code, out, _ = cli(capsys, "design", "lqr", "goce", "-o", tmp_path / "d.json")
    assert code == 0
    assert "slowest Re = " in out and "decays at" in out and "orbit rate w0" in out
    assert "slow against the orbit rate" in out and "certificate of the true periodic loop" in out


def test_certify_help_says_which_loop(capsys):
    code, out, _ = cli(capsys, "certify", "--help")
    assert code == 0
    text = " ".join(out.split())
    assert "sampled-data loop" in text and "instead of the continuous loop" in text
    assert "round(T/TS)" in text
