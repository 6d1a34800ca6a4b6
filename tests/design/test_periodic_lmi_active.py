"""Active-set (constraint-generation) solve of the robust periodic LMI: the same optimum as the
one-shot program, every LMI re-verified at every design point (also those never in the active
set), the hinf bound verified where it is reported, bad options."""

import numpy as np
import pytest

from robustmag.design.periodic_lmi import (DEFAULTS, design_periodic_lmi, periodic_gain_problem,
                                           verify_periodic_gains)
from robustmag.design.periodic_lmi_active import HINF_SLACK, solve_active_set
from robustmag.errors import InputError


def _problem(goce, idx, **kw):
    # nominal + the box vertices idx, 8 phases, a decay feasible at 8 phases: seconds
    V = goce.spacecraft.inertia_box.vertices()
    inertias = np.concatenate([goce.spacecraft.inertia_kgm2[None], V[idx]])
    return periodic_gain_problem(goce, **dict(DEFAULTS, phases=8, decay_rate_w0=0.1,
                                              vertices=inertias, **kw))


# nominal, ----- , +++++, ----+, ++++-: the last two bind at the optimum, +++++ does not
FIVE = [0, 31, 1, 30]


def _lmi_min_eigenvalue(prob, sol):
    """Smallest eigenvalue over every LMI of the full program (the numpy re-check's first part)."""
    return min(float(np.linalg.eigvalsh(prob.evaluate(name, key, prob.block_values(b, sol))[0]).min())
               for name, key, b in prob.lmis())


def _check_log(sol, npts):
    log = sol["active_set"]["per_iteration"]
    assert sol["active_set"]["iterations"] == len(log) >= 1
    assert log[-1]["failing_points"] == []                   # stopped because every point passed
    for a, b in zip(log, log[1:]):                           # the active set only grows
        assert set(a["active_points"]) < set(b["active_points"])
    for r in log:
        assert r["checks"] == npts - r["n_active"]
        for key in ("subset_compile_time_s", "subset_solve_time_s", "checks_compile_time_s",
                    "checks_solve_time_s"):
            assert r[key] >= 0
    return log


@pytest.mark.slow
def test_active_set_gain_equals_one_shot_and_verifies_everywhere(goce):
    # max_add=1: several iterations, and +++++ is never active: its P comes from its check
    prob = _problem(goce, FIVE, objective="gain")
    a = solve_active_set(prob, max_add=1)
    log = _check_log(a, len(prob.points))
    assert len(log) >= 2
    assert 2 not in a["active_set"]["final_active_points"]
    assert a["P"].shape == (len(prob.points), prob.phases, 6, 6)
    b = prob.solve()                                         # one-shot, independent route
    assert a["g"] == pytest.approx(b["g"], rel=1e-4)
    assert a["g"] == log[-1]["subset_objective"]             # the bound is the subset optimum
    report = verify_periodic_gains(prob, a)                  # every LMI, every design point
    assert report["lmi_min_eigenvalue"] >= 0.1 * prob.margin


@pytest.mark.slow
def test_active_set_hinf_reports_the_bound_checked_at_every_point(goce):
    # hinf: gamma^2 enters every point's LMI; the checks fix it at the subset optimum (1 + slack)
    # and that is the bound returned, verified at the point left out of the active set
    prob = _problem(goce, FIVE, objective="hinf")
    a = solve_active_set(prob, initial=[0, 1, 3, 4])
    _check_log(a, len(prob.points))
    assert a["active_set"]["final_active_points"] == [0, 1, 3, 4]
    assert a["g"] == pytest.approx(a["active_set"]["subset_objective"] * (1 + HINF_SLACK),
                                   rel=1e-12)
    assert _lmi_min_eigenvalue(prob, a) >= 0.1 * prob.margin
    b = prob.solve()
    assert a["g"] == pytest.approx(b["g"], rel=1e-4)


def test_design_periodic_lmi_records_the_active_set_solve(goce):
    V = goce.spacecraft.inertia_box.vertices()
    inertias = np.concatenate([goce.spacecraft.inertia_kgm2[None], V[[1, 30]]])
    d = design_periodic_lmi(goce, phases=8, decay_rate_w0=0.1, vertices=inertias,
                            solve="active-set")
    info = d.info
    assert info["solve"] == "active-set" and info["parameter_sources"]["solve"] == "call"
    assert "solve" not in d.parameters                        # same program, same parameters
    log = info["active_set"]["per_iteration"]
    assert info["active_set"]["iterations"] == len(log) and log[0]["n_active"] == 1
    assert info["compile_time_s"] == pytest.approx(
        sum(r["subset_compile_time_s"] + r["checks_compile_time_s"] for r in log))
    assert info["solve_time_s"] == pytest.approx(
        sum(r["subset_solve_time_s"] + r["checks_solve_time_s"] for r in log))
    assert info["synthesis_time_s"] >= info["compile_time_s"] + info["solve_time_s"]
    assert info["verification"]["floquet_rho_worst"] < 1
    assert DEFAULTS["solve"] in ("one-shot", "active-set")


@pytest.mark.parametrize("kw, field", [({"solve": "two-shot"}, "solve"),
                                       ({"solve": 1}, "solve")])
def test_bad_solve_option(goce, kw, field):
    with pytest.raises(InputError) as exc:
        design_periodic_lmi(goce, phases=8, **kw)
    assert exc.value.field == field


def test_bad_active_set_arguments(goce):
    prob = _problem(goce, [1])
    with pytest.raises(InputError, match="max_add"):
        solve_active_set(prob, max_add=0)
    with pytest.raises(InputError, match="initial"):
        solve_active_set(prob, initial=[7])
    with pytest.raises(InputError, match="full program"):
        solve_active_set(prob.restricted([0]))
    with pytest.raises(InputError, match="route"):
        prob.solve(route="two-shot")
