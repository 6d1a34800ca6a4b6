"""The search over LMI parameters with true-loop screening, tuning and certificates."""

import math

import numpy as np
import pytest

from robustmag.design.lmi import design_lmi
from robustmag.errors import InfeasibleDesign, InputError
from robustmag.simulation.linear import steady_state
from robustmag.workflows.search import search_design


def test_search_reports_its_table_and_honours_the_margin(goce):
    grid = [{"loop": "averaged", "vertices": "nominal", "objective": "lq", "q": [13.0, 1.0, 1.0],
             "decay_rate_w0": 0.0, "max_natural_freq_w0": math.inf, "dipole_limit_Am2": math.inf}]
    with pytest.raises(InfeasibleDesign) as err:
        search_design(goce, grid=grid, samples=0, refine_top=0, tune_top=0)
    assert "no LMI design meets" in str(err.value) and len(err.value.table) == 1
    d = search_design(goce, grid=grid, samples=0, refine_top=0, tune_top=0, require_margin=False)
    row = d.info["search"][0]
    assert d.info["certified"] is False and row["status"] == "rejected: vertex rho"
    assert 0 < row["nominal_rho"] < 0.9 and row["vertex_rho_max"] > 0.9
    assert row["roll_deg"] > 0 and row["yaw_deg"] > 0 and len(row["peak_dipole_Am2"]) == 3
    assert row["params"]["max_natural_freq_w0"] == math.inf
    # robust-performance score: worst steady amplitudes over the vertices (+ samples), from an
    # independent steady-state call; infinite when the loop is unstable at some vertex
    worst = np.array([row["worst_roll_deg"], row["worst_pitch_deg"], row["worst_yaw_deg"]])
    goal = d.info["search_summary"]["goal_deg"]
    assert row["score"] == pytest.approx(worst[0] / goal[0] + worst[2] / goal[1])
    assert row["nominal_score"] == pytest.approx(row["roll_deg"] / goal[0] + row["yaw_deg"] / goal[1])
    if row["vertex_rho_max"] < 1:
        ss = steady_state(goce, d, inertia=goce.spacecraft.inertia_box.vertices(), steps_per_orbit=500)
        assert np.allclose(worst, np.max(ss.amplitude_deg, axis=0), rtol=1e-9)
        assert worst[0] > row["roll_deg"]            # the products of inertia act over the box
    else:
        assert np.all(np.isinf(worst))
    n = search_design(goce, grid=grid, samples=0, refine_top=0, tune_top=0, require_margin=False,
                      score="nominal").info["search"][0]
    assert n["score"] == pytest.approx(row["nominal_score"]) and "worst_roll_deg" not in n
    e = design_lmi(goce, **d.parameters)
    assert np.allclose(e.K, d.K, rtol=1e-6, atol=1e-12)


@pytest.mark.parametrize("kw,field", [
    ({"margin_rho": 1.5}, "margin_rho"),
    ({"grid": "all"}, "grid"),
    ({"grid": {"q": []}}, "grid"),
    ({"grid": [{"gain_factors": np.ones((3, 6)).tolist()}]}, "grid"),
    ({"samples": -1}, "samples"),
    ({"goal_deg": (0.5,)}, "goal_deg"),
    ({"tune_target_rho": 1.2}, "tune_target_rho"),
    ({"sampled_check": "no"}, "sampled_check"),
    ({"base": [1, 2]}, "base"),
    ({"score": "best"}, "score"),
    ({"score_samples": -3}, "score_samples"),
])
def test_bad_search_inputs(goce, kw, field):
    with pytest.raises(InputError) as err:
        search_design(goce, **kw)
    assert err.value.field == field


def test_unknown_search_keyword(goce):
    with pytest.raises(TypeError):
        search_design(goce, gird={})


def test_search_runs_the_tuning_stage(goce):
    # one cheap averaged LMI design, a 30-evaluation tuning, no full certificate needed
    grid = [{"loop": "averaged", "vertices": "nominal", "objective": "lq", "q": [13.0, 1.0, 1.0],
             "decay_rate_w0": 0.0, "max_natural_freq_w0": math.inf, "dipole_limit_Am2": math.inf}]
    try:
        d = search_design(goce, grid=grid, samples=0, refine_top=0, tune_evaluations=30,
                          sampled_check=False, require_margin=False)
    except InfeasibleDesign as exc:       # no design stable at every vertex and nominal-stable
        table = exc.table
    else:
        table = d.info["search"]
    origins = [r["origin"] for r in table]
    assert origins[0] == "grid[0]" and "grid[0]+tuned" in origins
    row = table[origins.index("grid[0]+tuned")]
    assert row["params"]["gain_factors"] and row["tuning"]["evaluations"] == 30
    assert "nominal_rho" in row and row["design_time_s"] > 0
    assert row["tuning"]["final"]["objective"] <= row["tuning"]["start"]["objective"]
