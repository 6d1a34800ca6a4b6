"""Report rendering (Markdown / self-contained HTML / JSON) and the plotting helpers."""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest

import robustmag as rm
from robustmag.errors import InputError
from robustmag.report import plotting
from robustmag.report.render import (PROVENANCE_PACKAGES, Report, dumps, format_value,
                                     markdown_to_html, to_jsonable)

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def goce():
    return rm.load_mission("goce")


@pytest.fixture(scope="module")
def sim(goce):
    design = rm.design_lqr(goce)
    return rm.simulate(goce, design, orbits=1, residual_dipole_Am2=(2, 2, 2))


@pytest.fixture(scope="module")
def png(tmp_path_factory, sim):
    return plotting.plot_attitude(sim, tmp_path_factory.mktemp("fig") / "attitude.png")


# --------------------------------------------------------------------------- JSON and formatting

def test_to_jsonable_handles_numpy_complex_and_non_finite():
    obj = {"a": np.arange(3), "z": 1 + 2j, "zs": np.array([1j, 2]), "inf": float("inf"),
           "nan": np.float64("nan"), "t": (np.int64(3), np.bool_(True)), "p": Path("x/y")}
    out = to_jsonable(obj)
    assert out == {"a": [0, 1, 2], "z": {"re": 1.0, "im": 2.0},
                   "zs": {"re": [0.0, 2.0], "im": [1.0, 0.0]}, "inf": "inf", "nan": "nan",
                   "t": [3, True], "p": "x/y"}
    json.loads(dumps({"m": np.array([np.inf, 1.0])}))  # strict JSON


def test_format_value():
    assert format_value(3.14159265, 3) == "3.14"
    assert format_value(None) == "—"
    assert format_value(True) == "yes"
    assert format_value(float("inf")) == "∞"
    assert format_value([1.0, 2.5]) == "(1, 2.5)"
    assert format_value(np.int64(7)) == "7"


# --------------------------------------------------------------------------- Markdown -> HTML

def test_markdown_to_html_escapes_and_supports_the_subset():
    text = ("# Head <b>\n\nSome **bold** and *em* and `a<b` text with <script>alert(1)</script>.\n\n"
            "- one\n- two [link](https://example.org)\n\n"
            "| a | b |\n|---|---|\n| 1 | x\\|y |\n\n```\n<raw>\n```\n\n[bad](javascript:alert(1))")
    out = markdown_to_html(text)
    assert "<h1>Head &lt;b&gt;</h1>" in out
    assert "<strong>bold</strong>" in out and "<em>em</em>" in out
    assert "<code>a&lt;b</code>" in out
    assert "<script>" not in out and "&lt;script&gt;" in out
    assert "<ul><li>one</li><li>two <a href=\"https://example.org\">link</a></li></ul>" in out
    assert "<td>x|y</td>" in out
    assert "<pre><code>&lt;raw&gt;</code></pre>" in out
    assert "javascript:" not in out


def test_underscores_in_names_are_not_emphasis():
    assert "<em>" not in markdown_to_html("m_max_Am2 and inertia_kgm2")


# --------------------------------------------------------------------------- the Report builder

def _report(png, goce):
    rep = Report("A <title> & more", command=["robustmag", "simulate", "goce"])
    rep.section("Metrics", "Text with | pipe and <tag>.")
    rep.table([{"axis": "roll", "amp [deg]": 2.123456, "note": "a|b"}, {"axis": "pitch", "extra": None}],
              caption="Per-axis", key="metrics")
    rep.figure(png, "Attitude <angles>")
    rep.add_results(answer=np.float64(42.0), poles=np.array([-1 + 1j, -1 - 1j]))
    rep.provenance(mission=goce, inputs={"orbits": 1}, seeds={"samples": 0})
    rep.proven_vs_sampled(["nominal loop, ρ = 0.9"], ["500 random inertias"])
    return rep


def test_write_produces_three_files_atomically(tmp_path, png, goce):
    paths = _report(png, goce).write(tmp_path / "out")
    assert [p.name for p in paths] == ["report.md", "report.html", "results.json"]
    assert all(p.is_file() for p in paths)
    assert not list((tmp_path / "out").glob("*.tmp")) and not list((tmp_path / "out").glob(".*"))


def test_markdown_links_figures_relatively_and_escapes_cells(tmp_path, png, goce):
    out = tmp_path / "out"
    md = _report(png, goce).write(out).markdown.read_text()
    assert md.startswith("# A <title> & more\n")
    links = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", md)
    assert links and all(not Path(link).is_absolute() for link in links)
    assert all((out / link).is_file() for link in links)  # copied into the folder
    assert "| roll | 2.123 | a\\|b |" in md
    assert "## Proven vs sampled" in md and "## Provenance" in md
    assert goce.digest() in md
    assert "robustmag simulate goce" in md


def test_figure_inside_the_folder_is_linked_in_place(tmp_path, sim, goce):
    out = tmp_path / "out"
    fig = plotting.plot_attitude(sim, out / "attitude.png")
    md = Report("x").figure(fig, "c").write(out).markdown.read_text()
    assert "](attitude.png)" in md
    assert not (out / "figures").exists()


def test_html_is_self_contained_and_escaped(tmp_path, png, goce):
    html_text = _report(png, goce).write(tmp_path / "out").html.read_text()
    assert html_text.startswith("<!DOCTYPE html>")
    srcs = re.findall(r'src="([^"]*)"', html_text)
    assert srcs and all(s.startswith("data:image/png;base64,") for s in srcs)
    assert "<link" not in html_text and "<script" not in html_text
    assert "<title>A &lt;title&gt; &amp; more</title>" in html_text
    assert "&lt;tag&gt;" in html_text and "<tag>" not in html_text
    assert "<td>a|b</td>" in html_text
    assert "Proven vs sampled" in html_text


def test_results_json_has_results_tables_and_provenance(tmp_path, png, goce):
    data = json.loads(_report(png, goce).write(tmp_path / "out").json.read_text())
    assert data["title"] == "A <title> & more"
    assert data["results"]["answer"] == 42.0
    assert data["results"]["poles"] == {"re": [-1.0, -1.0], "im": [1.0, -1.0]}
    assert data["results"]["metrics"][0]["axis"] == "roll"
    assert data["tables"][0]["caption"] == "Per-axis"
    prov = data["provenance"]
    assert set(PROVENANCE_PACKAGES) <= set(prov["packages"])
    assert prov["mission"]["digest"] == goce.digest()
    assert prov["mission"]["nominal_inertia_in_box"] is False  # the thesis's design inertia
    assert prov["inputs"] == {"orbits": 1} and prov["seeds"] == {"samples": 0}
    assert prov["started_utc"] and prov["written_utc"] and prov["command"]
    assert data["proven_vs_sampled"]["sampled"] == ["500 random inertias"]
    assert data["figures"][0]["path"].endswith(".png")


@pytest.mark.parametrize("call", [
    lambda r: r.table({"a": 1}),
    lambda r: r.table([1, 2]),
    lambda r: r.figure("/nonexistent.png"),
    lambda r: r.section("x", level=7),
])
def test_report_rejects_bad_content(call):
    with pytest.raises(InputError):
        call(Report("t"))


def test_report_rejects_empty_title_and_file_as_folder(tmp_path):
    with pytest.raises(InputError):
        Report("  ")
    f = tmp_path / "file"
    f.write_text("x")
    with pytest.raises(InputError, match="not a folder"):
        Report("t").write(f)


# --------------------------------------------------------------------------- plotting

def _is_png(p: Path) -> bool:
    return p.is_file() and p.read_bytes()[:8] == PNG_MAGIC


def test_plot_functions_write_pngs(tmp_path, sim):
    rng = np.random.default_rng(0)
    mu = rng.uniform(0.2, 0.95, 12) * np.exp(1j * rng.uniform(-3, 3, 12))
    paths = [
        plotting.plot_attitude({"a": sim, "b": sim}, tmp_path / "att.png", title="t"),
        plotting.plot_attitude([sim], tmp_path / "att1.png", axes=("roll",)),
        plotting.plot_dipoles_torques(sim, tmp_path / "mt.png", m_max_Am2=(50, 50, 50)),
        plotting.plot_multipliers({"nominal": mu[:6], "vertices": mu, "samples": mu * 0.9,
                                   "worst": mu[:1], "other": [np.nan]}, tmp_path / "mu.png"),
        plotting.plot_multipliers({"nominal": mu}, tmp_path / "mu1.png", zoom=False),
        plotting.plot_rho({"vertices": np.abs(mu), "samples": [0.5, 0.7, np.inf], "nominal": 0.6,
                           "worst": 0.95}, tmp_path / "rho.png", margin=0.01),
        plotting.plot_comparison([{"design": "LQR", "rho": 0.99, "steady [deg]": [2, 0.1, 0.7]},
                                  {"design": "LMI", "rho": 0.97, "steady [deg]": [1, 0.1, 0.5]}],
                                 ["rho", "steady [deg]"], tmp_path / "cmp.png", log=("rho",)),
        plotting.plot_gamma_bar([1, 2, 3], {"corrected": np.full((3, 3), 0.5),
                                            "seed": np.ones((3, 3))}, tmp_path / "gb.png"),
        plotting.plot_histogram(rng.normal(size=50), tmp_path / "h.png", vlines={"nominal": 0.0}),
        plotting.plot_histogram({"a": rng.normal(size=20), "b": [1.0, np.nan]}, tmp_path / "h2.png"),
    ]
    assert all(_is_png(p) for p in paths)
    assert not list(tmp_path.glob("*.tmp")) and not list(tmp_path.glob(".*"))


@pytest.mark.parametrize("call", [
    lambda p, s: plotting.plot_attitude(s, p / "x.jpg"),
    lambda p, s: plotting.plot_attitude([], p / "x.png"),
    lambda p, s: plotting.plot_attitude(s, p / "x.png", axes=("spin",)),
    lambda p, s: plotting.plot_attitude({"bad": object()}, p / "x.png"),
    lambda p, s: plotting.plot_multipliers({}, p / "x.png"),
    lambda p, s: plotting.plot_rho({"v": [0.5]}, p / "x.png", margin=1.5),
    lambda p, s: plotting.plot_comparison([{"design": "a"}], ["rho"], p / "x.png"),
    lambda p, s: plotting.plot_gamma_bar([1, 2], {"seed": np.ones((3, 3))}, p / "x.png"),
    lambda p, s: plotting.plot_histogram([1.0], p / "x.png", bins=0),
])
def test_plot_functions_reject_bad_input(tmp_path, sim, call):
    with pytest.raises(InputError):
        call(tmp_path, sim)


def test_plotting_is_the_only_matplotlib_user_and_avoids_pyplot():
    pkg = Path(rm.__file__).parent
    users = sorted(str(p.relative_to(pkg)) for p in pkg.rglob("*.py")
                   if re.search(r"^\s*(import|from)\s+matplotlib", p.read_text(), re.M))
    assert users == ["report/plotting.py"]
    assert "pyplot" not in re.sub(r'""".*?"""', "", (pkg / "report" / "plotting.py").read_text(),
                                  flags=re.S)


def test_to_jsonable_is_the_shared_converter_with_the_report_policy():
    """robustmag.serialize.jsonable underneath; on top: non-finite numbers as text, to_dict
    objects, sets and str() for anything else."""
    from robustmag.serialize import jsonable

    class WithDict:
        def to_dict(self):
            return {"x": np.float64(np.inf), "k": np.int32(2)}

    obj = {"a": np.array([[1.5, -np.inf]]), "o": WithDict(), "s": {3}, "other": object,
           "n": None, "b": np.bool_(False)}
    out = to_jsonable(obj)
    assert out["a"] == [[1.5, "-inf"]] and out["o"] == {"x": "inf", "k": 2}
    assert out["s"] == [3] and out["other"] == str(object) and out["n"] is None
    assert out["b"] is False
    finite = {"m": np.arange(4.0).reshape(2, 2), "c": np.array([1 + 1j])}
    assert to_jsonable(finite) == jsonable(finite)


def test_gains_plot_takes_integral_gains_and_rejects_bad_shapes(tmp_path):
    from robustmag.report.plotting import plot_gains_over_orbit
    K = np.ones((4, 3, 8))
    assert plot_gains_over_orbit({"with integrals": K}, tmp_path / "g.png").is_file()
    with pytest.raises(rm.InputError, match=r"\(N, 3, 6\)"):
        plot_gains_over_orbit({"bad": np.ones((4, 3, 5))}, tmp_path / "h.png")
