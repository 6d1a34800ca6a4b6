"""LMI robust state feedback (docs/designs.md): verification, infeasibility, robustness,
relation to the LQR, the periodic-loop LMI, the mission record and input validation."""

import dataclasses
import math

import numpy as np
import pytest

import robustmag as rm
from robustmag.certify.satellite import continuous_multipliers
from robustmag.design.lmi import design_lmi, lmi_problem
from robustmag.design.lqr import averaged_model, lqr_gain
from robustmag.errors import InfeasibleDesign, InputError, VerificationError
from robustmag.model.dynamics import linear_matrices

# averaged-model LMIs at the nominal inertia only: about 0.5 s per solve
NOMINAL_AVERAGED = {"loop": "averaged", "vertices": "nominal"}


@pytest.fixture(scope="module")
def goce(goce):
    """GOCE without its recorded [controller.lmi] table: these tests exercise the built-in defaults."""
    return goce.replace(controller=dataclasses.replace(goce.controller, lmi={}))


@pytest.fixture(scope="module")
def nominal_solution(goce):
    prob = lmi_problem(goce, **NOMINAL_AVERAGED)
    return prob, prob.solve()


@pytest.fixture(scope="module")
def robust_design(goce):
    # the 32 box vertices and the nominal inertia (which lies outside the box), ~7 s
    return design_lmi(goce, loop="averaged")


@pytest.fixture(scope="module")
def periodic_design(goce):
    return design_lmi(goce)          # built-in defaults: periodic LMI at the nominal inertia, ~4 s


def test_recorded_mission_parameters_reproduce_the_best_design(periodic_design):
    # goce.toml records the LMI inputs search_design found; they equal the built-in defaults, and
    # design_lmi is a pure LMI synthesis (the tuned design ships as a file: tests/design/test_files.py)
    recorded = design_lmi(rm.load_mission("goce"))
    assert recorded.kind == "lmi" and "gain_factors" not in recorded.parameters
    assert np.array_equal(recorded.K, periodic_design.K)
    assert recorded.info["parameter_sources"]["loop"] == "mission"


def test_gain_factors_are_no_longer_applied(goce):
    with pytest.raises(InputError, match="rm.tune_gain") as err:
        design_lmi(goce, gain_factors=np.ones((3, 6)))
    assert err.value.field == "gain_factors" and "rm.load_design" in str(err.value)
    with pytest.raises(InputError, match="gain_factors"):
        design_lmi(goce, gain_factors="all")
    # "none" (formerly: do not apply the recorded factors) is a deprecated no-op
    with pytest.warns(DeprecationWarning, match="gain_factors"):
        d = design_lmi(goce, gain_factors="none", loop="averaged", vertices="nominal")
    assert d.kind == "lmi"


# ------------------------------------------------------------------ verification

def test_untampered_solution_passes_the_numpy_recheck(nominal_solution):
    prob, sol = nominal_solution
    assert sol.status == "optimal"
    report = prob.verify(sol)
    assert min(report["lmi_margins"].values()) >= report["verify_margin"] == 0.5 * prob.margin
    assert report["averaged_max_real_w0"] < -prob.alpha
    # the H-infinity norm computed independently (Hamiltonian bisection) is below the LMI bound
    assert max(report["hinf_vertex_norms"]) <= sol.scalars["gamma"] * (1 + 1e-6)


@pytest.mark.parametrize("tamper", ["flip_K", "scale_K", "indefinite_X", "shrink_gamma"])
def test_tampered_solution_is_rejected(nominal_solution, tamper):
    prob, sol = nominal_solution
    bad = sol.copy()
    if tamper == "flip_K":
        bad.Y = -bad.Y                                   # K -> -K
    elif tamper == "scale_K":
        bad.Y = 3.0 * bad.Y                              # K -> 3 K
    elif tamper == "indefinite_X":
        bad.X = bad.X - 2 * np.linalg.eigvalsh(bad.X).min() * np.eye(6)
    else:
        bad.scalars = {**bad.scalars, "gamma": 0.5 * bad.scalars["gamma"]}
    with pytest.raises(VerificationError):
        prob.verify(bad)


def test_tampered_periodic_solution_is_rejected(goce):
    prob = lmi_problem(goce, phases=12)
    sol = prob.solve()
    prob.verify(sol)
    bad = sol.copy()
    bad.slacks["P"] = bad.slacks["P"].copy()
    bad.slacks["P"][0, 3] *= -1.0                        # a Lyapunov matrix made negative
    with pytest.raises(VerificationError, match="phase node 3"):
        prob.verify(bad)


# ------------------------------------------------------------------ infeasibility

def test_absurd_decay_with_tight_dipole_budget_is_infeasible_with_advice(goce):
    with pytest.raises(InfeasibleDesign) as err:
        design_lmi(goce, **NOMINAL_AVERAGED, decay_rate_w0=20.0, max_natural_freq_w0=30.0,
                   dipole_limit_Am2=1.0)
    msg = str(err.value)
    assert "infeasible" in msg and "relax" in msg and "dipole_limit_Am2" in msg
    assert err.value.solver == "CLARABEL" and err.value.status.startswith("infeasible")
    # and the advice is right: without the dipole budget the same request is feasible
    d = design_lmi(goce, **NOMINAL_AVERAGED, decay_rate_w0=20.0, max_natural_freq_w0=30.0,
                   dipole_limit_Am2=math.inf)
    assert d.info["verification"]["averaged_max_real_w0"] < -20.0


def test_infeasible_without_diagnosis_still_raises(goce):
    with pytest.raises(InfeasibleDesign, match="diagnose=True"):
        design_lmi(goce, **NOMINAL_AVERAGED, decay_rate_w0=20.0, max_natural_freq_w0=30.0,
                   dipole_limit_Am2=1.0, diagnose=False)


# ------------------------------------------------------------------ robustness of the averaged design

def test_robust_gain_stabilises_the_averaged_loop_over_the_whole_box(goce, robust_design):
    d = robust_design
    w0 = goce.orbit.rate_rad_s
    alpha = d.parameters["decay_rate_w0"]
    box = goce.spacecraft.inertia_box
    # vertices (where the LMIs were imposed) and random interior points (covered because the
    # descriptor LMIs are affine in J): Re(lambda) < -alpha w0 and |lambda| <= r w0 everywhere
    J = np.concatenate([box.vertices(), box.sample(200, seed=3), goce.spacecraft.inertia_kgm2[None]])
    A, B, _ = linear_matrices(J, w0)
    ev = np.linalg.eigvals(A - B @ d.gamma_bar @ d.K) / w0
    assert ev.real.max() < -alpha
    assert np.abs(ev).max() <= d.parameters["max_natural_freq_w0"] * (1 + 1e-9)
    assert d.info["n_vertices"] == 33 and d.info["status"] == "optimal"
    # the invariant-ellipsoid torque bound holds and is translated from the dipole limit
    v = d.info["verification"]
    assert v["ellipsoid_max_level"] <= 1 + 1e-6
    assert v["torque_on_ellipsoid_Nm"] <= d.info["torque_limit_Nm"] * (1 + 1e-6)
    assert d.info["torque_limit_Nm"] == pytest.approx(
        400.0 * d.info["field_min_T"] / d.info["gamma_norm_max"])


def test_averaged_designs_are_reproducible_from_their_parameters(goce):
    # an explicit inertia list and non-default options: the recorded parameters (a JSON-able
    # list of inertias, the options) give the same gain again (2 design points keep it cheap;
    # the path is the same as the box's)
    J = np.stack([goce.spacecraft.inertia_kgm2, goce.spacecraft.inertia_box.vertices()[1]])
    d = design_lmi(goce, loop="averaged", vertices=J, decay_rate_w0=0.2)
    assert isinstance(d.parameters["vertices"], list)
    e = design_lmi(goce, **d.parameters)
    assert np.allclose(e.K, d.K, rtol=1e-6, atol=1e-9 * np.abs(d.K).max())


def test_scs_and_clarabel_agree(goce, nominal_solution):
    _, sol = nominal_solution
    d = design_lmi(goce, **NOMINAL_AVERAGED, solver="scs")
    # SCS (first order, eps 1e-7) and Clarabel (interior point) on the same LMIs
    assert d.info["solver"] == "SCS"
    assert d.info["hinf_gamma"] == pytest.approx(sol.scalars["gamma"], rel=1e-3)


# ------------------------------------------------------------------ LQ objective vs LQR

def test_single_vertex_lq_relates_to_the_lqr(goce):
    q = (13.0, 1.0, 1.0)
    d = design_lmi(goce, loop="averaged", objective="lq", vertices="nominal", q=q,
                   decay_rate_w0=0.0, max_natural_freq_w0=math.inf, dipole_limit_Am2=math.inf)
    A, Bb, _ = averaged_model(goce, q)
    W, R = np.diag(goce.controller.lqr_W), np.diag(goce.controller.lqr_R)
    K_lqr, S = lqr_gain(A, Bb, W, R)
    # same stability of the averaged loop
    assert np.linalg.eigvals(A - Bb @ d.K).real.max() < 0
    assert np.linalg.eigvals(A - Bb @ K_lqr).real.max() < 0
    # guaranteed costs are upper bounds on the optimal LQR cost, and close to it
    x0 = goce.x0
    D = np.diag(np.abs(x0))
    lqr_x0, lqr_avg = float(x0 @ S @ x0), float(np.trace(D @ S @ D))
    assert lqr_x0 * (1 - 1e-9) <= d.info["lq_x0_cost_bound"] <= 1.05 * lqr_x0
    assert lqr_avg * (1 - 1e-9) <= d.info["lq_cost_bound"] <= 1.05 * lqr_avg
    # the actual cost of the LMI gain (Lyapunov equation) lies between the two
    actual = d.info["verification"]["lq_x0_vertex_costs"][0]
    assert lqr_x0 * (1 - 1e-9) <= actual <= d.info["lq_x0_cost_bound"] * (1 + 1e-6)
    # the weakly weighted roll/yaw directions leave the gain free there; the pitch gains agree
    assert np.allclose(d.K[1, [1, 4]], K_lqr[1, [1, 4]], rtol=0.05)


# ------------------------------------------------------------------ periodic-loop LMI

def test_periodic_lmi_certifies_the_nominal_true_loop(goce, periodic_design):
    d = periodic_design
    v = d.info["verification"]
    assert d.parameters["loop"] == "periodic" and d.kind == "lmi"
    # the sampled-phase LMI promises rho <= exp(-2 pi alpha); the Floquet multipliers agree
    assert v["lmi_rho_bound"] == pytest.approx(math.exp(-2 * math.pi * d.parameters["decay_rate_w0"]))
    assert v["lmi_bound_holds"] and v["floquet_rho"][0] < v["lmi_rho_bound"]
    rho = float(np.atleast_1d(continuous_multipliers(goce, d).spectral_radius)[0])
    assert rho == pytest.approx(v["floquet_rho"][0], rel=1e-6)
    e = design_lmi(goce, **d.parameters)
    assert np.array_equal(e.K, d.K) or np.allclose(e.K, d.K, rtol=1e-6)


def test_defaults_come_from_the_mission_lmi_table(goce):
    table = {"loop": "averaged", "vertices": "nominal", "q": [4.0, 1.0, 1.0], "objective": "h2"}
    m = goce.replace(controller=dataclasses.replace(goce.controller, lmi=table))
    d = design_lmi(m)
    assert d.parameters["q"] == [4.0, 1.0, 1.0] and d.parameters["objective"] == "h2"
    assert d.parameters["loop"] == "averaged" and d.info["n_vertices"] == 1
    # an explicit keyword wins over the table
    assert design_lmi(m, objective="hinf").parameters["objective"] == "hinf"
    bad = goce.replace(controller=dataclasses.replace(goce.controller, lmi={"bandwidth": 2.0}))
    with pytest.raises(InputError) as err:
        design_lmi(bad)
    assert err.value.field == "controller.lmi.bandwidth"


def test_record_that_fixes_the_periodic_loop_must_be_consistent(goce):
    # a record with loop = "periodic" and an option of the averaged loop contradicts itself
    for extra, name in (({"objective": "h2"}, "objective"), ({"min_damping": 0.3}, "min_damping")):
        table = {"loop": "periodic", **extra}
        m = goce.replace(controller=dataclasses.replace(goce.controller, lmi=table))
        with pytest.raises(InputError) as err:
            lmi_problem(m)
        assert err.value.field == f"controller.lmi.{name}"
    # without a recorded loop, a recorded averaged-only option is a default of the averaged loop,
    # reported as unused on the periodic one
    from robustmag.design.lmi_options import resolve_options
    m = goce.replace(controller=dataclasses.replace(goce.controller, lmi={"min_damping": 0.3}))
    opts = resolve_options(m, {})
    assert opts.periodic and opts.sources["min_damping"] == "mission (unused on this loop)"
    assert resolve_options(m, {"loop": "averaged"}).values["min_damping"] == 0.3
    # recorded tuning factors (the former replay) point to the design files
    m = goce.replace(controller=dataclasses.replace(goce.controller, lmi={"gain_factors": [[1.0] * 6] * 3}))
    with pytest.raises(InputError, match="rm.load_design") as err:
        lmi_problem(m)
    assert err.value.field == "controller.lmi.gain_factors"
    # a bad recorded value names the mission field
    m = goce.replace(controller=dataclasses.replace(goce.controller, lmi={"phases": 2}))
    with pytest.raises(InputError) as err:
        lmi_problem(m)
    assert err.value.field == "controller.lmi.phases"


def test_thesis_gamma_bar_and_its_deprecated_alias(goce):
    a = lmi_problem(goce, **NOMINAL_AVERAGED, gamma_bar="thesis", q=(13.0, 1.0, 1.0))
    with pytest.warns(DeprecationWarning, match="'seed' is deprecated"):
        b = lmi_problem(goce, **NOMINAL_AVERAGED, gamma_bar="seed", q=(13.0, 1.0, 1.0))
    assert a.params["gamma_bar"] == b.params["gamma_bar"] == "thesis"
    assert np.array_equal(a.Gb, b.Gb) and np.allclose(a.Gb, rm.gamma_bar((13, 1, 1), 96.0, "thesis"))


# ------------------------------------------------------------------ input validation

@pytest.mark.parametrize("kw,field", [
    ({"q": (0, 1, 1)}, "q"),
    ({"gamma_bar": "exact"}, "gamma_bar"),
    ({"objective": "lqg"}, "objective"),
    ({"solver": "MOSEK"}, "solver"),
    ({"solver": 3}, "solver"),
    ({"loop": "lifted"}, "loop"),
    ({"loop": "averaged", "decay_rate_w0": -1.0}, "decay_rate_w0"),
    ({"loop": "averaged", "decay_rate_w0": float("nan")}, "decay_rate_w0"),
    ({"loop": "averaged", "max_natural_freq_w0": 0.01}, "max_natural_freq_w0"),
    ({"loop": "averaged", "min_damping": 1.2}, "min_damping"),
    ({"loop": "averaged", "dipole_limit_Am2": -5.0}, "dipole_limit_Am2"),
    ({"loop": "averaged", "excursion": (1.0, 1.0, 1.0)}, "excursion"),
    ({"angle_weights": (0.0, 0.0, 0.0)}, "angle_weights"),
    ({"control_weight": -1.0}, "control_weight"),
    ({"loop": "averaged", "fluctuation_weight": "big"}, "fluctuation_weight"),
    ({"margin": 1.0}, "margin"),
    ({"phases": 4}, "phases"),
    ({"phases": 24.5}, "phases"),
    ({"dilation": 0.0}, "dilation"),
    ({"vertices": "corners"}, "vertices"),
    ({"vertices": np.zeros((2, 3, 3))}, "vertices"),
    ({"vertices": np.ones((2, 2))}, "vertices"),
    ({"performance_at": "everywhere"}, "performance_at"),
    ({"loop": "averaged", "objective": "lq", "x0": np.zeros(6)}, "x0"),
    ({"loop": "averaged", "lq_R": (1.0, 1.0, 0.0)}, "lq_R"),
    ({"loop": "periodic", "objective": "h2"}, "objective"),
    ({"loop": "periodic", "min_damping": 0.5}, "min_damping"),
    ({"loop": "periodic", "dipole_limit_Am2": 400.0}, "dipole_limit_Am2"),
])
def test_bad_inputs_raise_input_error(goce, kw, field):
    with pytest.raises(InputError) as err:
        lmi_problem(goce, **kw)
    assert err.value.field == field


def test_unknown_keyword(goce):
    with pytest.raises(InputError, match="unknown LMI parameter"):
        lmi_problem(goce, bandwidth=2.0)
    with pytest.raises(TypeError):
        design_lmi(goce, bandwidth=2.0)
    with pytest.raises(InputError, match="diagnose"):
        design_lmi(goce, diagnose="yes")


def test_only_the_lmi_solver_imports_cvxpy():
    import pathlib
    import re
    root = pathlib.Path(rm.__file__).parent
    pattern = re.compile(r"^\s*(import cvxpy|from cvxpy)", re.MULTILINE)
    users = sorted(p.relative_to(root).as_posix() for p in root.rglob("*.py")
                   if pattern.search(p.read_text()))
    assert users == ["design/lmi_solver.py"]


def test_loop_selection(goce):
    # an averaged-only option in the call selects the averaged model (no loop given) ...
    assert lmi_problem(goce, vertices="nominal", max_natural_freq_w0=2.0).loop == "averaged"
    assert lmi_problem(goce, vertices="nominal", objective="lq").loop == "averaged"
    # ... the built-in default is the periodic LMI, whose options are rejected on the averaged one
    assert lmi_problem(goce).loop == "periodic"
    with pytest.raises(InputError) as err:
        lmi_problem(goce, loop="averaged", phases=48)
    assert err.value.field == "phases"
    with pytest.raises(InputError) as err:
        lmi_problem(goce, loop="periodic", x0=np.zeros(6))
    assert err.value.field == "x0"
    # recorded options of the other loop are not used
    m = goce.replace(controller=dataclasses.replace(goce.controller, lmi={"min_damping": 0.3}))
    assert lmi_problem(m).params["min_damping"] == 0.0
    assert lmi_problem(m, loop="averaged").params["min_damping"] == 0.3
