"""Bounds on the joint spectral radius: literature cases of known JSR, invariances, honesty."""

import json
import math

import numpy as np
import pytest

from robustmag.design import jsr as jsr_module
from robustmag.design import lmi_solver
from robustmag.design.jsr import JSRBounds, joint_spectral_radius_bounds
from robustmag.errors import InputError

PHI = (1 + math.sqrt(5)) / 2
A1 = np.array([[1.0, 1.0], [0.0, 1.0]])
A2 = A1.T


def _rotation(theta, c):
    return c * np.array([[math.cos(theta), -math.sin(theta)], [math.sin(theta), math.cos(theta)]])


def _hidden_contraction():
    """Two contractions in a common, skewed basis: ρ̂ = 0.85 with P = T^-ᵀ T^-1, while every
    matrix norm is far above 1 (T is not diagonal, so balancing does not undo it)."""
    T = np.array([[1.0, 5.0], [0.0, 1.0]]) @ np.diag([1.0, 3.0])
    Ti = np.linalg.inv(T)
    return np.stack([T @ _rotation(0.3, 0.8) @ Ti, T @ _rotation(1.1, 0.85) @ Ti])


def _recheck(res, matrices):
    """Independent check of the returned P in the original coordinates."""
    P = res.P
    assert np.allclose(P, P.T)
    assert np.linalg.eigvalsh(P)[0] > 0
    g = res.cqlf_upper
    for M in matrices:
        S = g * g * P - M.T @ P @ M
        assert np.linalg.eigvalsh(0.5 * (S + S.T))[0] >= -1e-10 * np.linalg.norm(P, 2)


def test_blondel_theys_vladimirov_golden_ratio():
    # Jungers (2009), Example 1.1 / Blondel, Theys & Vladimirov (2003): ρ̂{A1, A2} = φ, attained
    # by ρ(A1 A2)^(1/2) = ρ([[2, 1], [1, 1]])^(1/2) = φ; ‖A1‖_2 = φ too, so the bounds meet
    res = joint_spectral_radius_bounds([A1, A2])
    assert res.lower == pytest.approx(PHI, rel=1e-13)
    assert len(res.lower_product) == 2 and set(res.lower_product) == {0, 1}
    assert res.upper == pytest.approx(PHI, rel=1e-12)
    assert res.verdict == "unstable"                  # ρ(A1 A2) > 1: some product grows
    assert res.lower - res.lower_error >= 1
    # with single matrices only, the lower bound is ρ(A1) = 1: length 2 is needed
    short = joint_spectral_radius_bounds([A1, A2], lower_length=1)
    assert short.lower == pytest.approx(1.0, abs=1e-12)


def test_blondel_pair_scaled_is_stable():
    # the same pair scaled by 0.6: ρ̂ = 0.6 φ = 0.9708 < 1
    res = joint_spectral_radius_bounds([0.6 * A1, 0.6 * A2])
    assert res.lower == pytest.approx(0.6 * PHI, rel=1e-13)
    assert res.upper == pytest.approx(0.6 * PHI, rel=1e-12)
    assert res.verdict == "stable" and res.stable


def test_single_diagonalisable_matrix_cqlf_reaches_the_spectral_radius():
    # JSR of one matrix = its spectral radius; for a diagonalisable matrix the CQLF infimum is
    # attained (P = V^-ᵀ V^-1), so the bisection reaches it to its tolerance
    A = np.array([[0.5, 10.0], [0.0, 0.3]])
    tol = 1e-4
    res = joint_spectral_radius_bounds(A, tol=tol)
    assert res.lower == pytest.approx(0.5, rel=1e-14)
    assert res.upper_source == "cqlf" and res.status == "optimal"
    assert 0.5 <= res.cqlf_upper <= 0.5 * (1 + 2 * tol)
    assert res.bounds["norm_2"]["value"] > 10
    assert res.verdict == "stable"
    assert res.verification["lmi_min_eig_rel"] >= res.verification["rounding_margin_rel"]
    _recheck(res, A[None])


def test_symmetric_set_jsr_is_the_largest_spectral_norm(rng):
    # for normal (here symmetric) matrices ‖A‖_2 = ρ(A): ρ̂ = max ‖A_i‖_2 exactly
    X = rng.normal(size=(4, 3, 3))
    S = X + np.swapaxes(X, 1, 2)
    res = joint_spectral_radius_bounds(S)
    expected = np.linalg.norm(S, 2, axis=(1, 2)).max()
    assert res.lower == pytest.approx(expected, rel=1e-12)
    assert res.upper == pytest.approx(expected, rel=1e-12)
    assert res.status == "skipped"                    # nothing left for the SDP


def test_ando_shih_bound_on_a_random_set(rng):
    # Ando & Shih (1998): ρ̂ <= γ_cqlf <= √n ρ̂, and ρ̂ <= every product-norm bound
    n = 4
    X = rng.normal(size=(3, n, n))
    res = joint_spectral_radius_bounds(X, lower_length=5)
    assert res.cqlf_upper is not None
    pn = min(v["value"] for k, v in res.bounds.items() if k.startswith("product_norm"))
    assert res.lower <= res.cqlf_upper * (1 + 1e-12)
    assert res.cqlf_upper <= math.sqrt(n) * pn
    assert res.lower <= res.upper <= res.bounds["norm_2"]["value"]
    assert res.upper == pytest.approx(min(v["value"] for v in res.bounds.values()), rel=1e-12)
    _recheck(res, X)


@pytest.mark.parametrize("c", [3.7, 1 / 64])
def test_scaling_invariance(rng, c):
    X = rng.normal(size=(3, 3, 3))
    a = joint_spectral_radius_bounds(X)
    b = joint_spectral_radius_bounds(c * X)
    assert b.lower == pytest.approx(c * a.lower, rel=1e-12)
    assert b.upper == pytest.approx(c * a.upper, rel=2 * a.options["tol"])
    assert b.upper_source == a.upper_source


def test_stable_set_certified_by_the_cqlf_only():
    S = _hidden_contraction()
    res = joint_spectral_radius_bounds(S)
    assert min(res.bounds[k]["value"] for k in ("norm_1", "norm_2", "norm_inf")) > 10
    assert res.upper_source == "cqlf"
    assert 0.85 <= res.upper <= 0.85 * (1 + 2e-4)
    assert res.lower == pytest.approx(0.85, rel=1e-12)
    assert res.verdict == "stable"
    _recheck(res, S)


@pytest.mark.parametrize("status", ["optimal_inaccurate", "error", "infeasible"])
def test_a_status_other_than_optimal_is_no_certificate(monkeypatch, status):
    monkeypatch.setattr(lmi_solver, "solve_conic", lambda problem, solver: (status, 0.0, "x"))
    res = joint_spectral_radius_bounds(_hidden_contraction())
    assert res.cqlf_upper is None and res.P is None and "cqlf" not in res.bounds
    assert res.status == "no optimal solve" and res.statuses == {status: res.solves}
    assert res.upper > 1 and res.verdict == "undecided"  # the norm bounds alone decide nothing


def test_a_solve_without_an_answer_does_not_stop_the_bisection_short(monkeypatch):
    # an optimal_inaccurate solve high in the bracket raises the bisection's lower end above
    # the optimum (no certificate there, so the search looks higher); once a verified bound
    # lands at or below that end, the search restarts below it and reaches the optimum 0.85
    real = lmi_solver.solve_conic
    calls = []

    def solve(problem, solver):
        calls.append(1)
        status, dt, note = real(problem, solver)
        return ("optimal_inaccurate" if len(calls) == 1 else status), dt, note

    monkeypatch.setattr(lmi_solver, "solve_conic", solve)
    res = joint_spectral_radius_bounds(_hidden_contraction())
    assert res.statuses.get("optimal_inaccurate") == 1
    assert res.upper_source == "cqlf" and 0.85 <= res.upper <= 0.85 * (1 + 2e-4)
    _recheck(res, _hidden_contraction())


def test_a_solution_failing_the_numpy_recheck_is_no_certificate(monkeypatch):
    real_problem, real_solve = lmi_solver.cqlf_problem, lmi_solver.solve_conic
    made = {}

    def problem(matrices, cond_max):
        out = real_problem(matrices, cond_max)
        made["P"] = out[1]
        return out

    def solve(problem, solver):
        status, dt, note = real_solve(problem, solver)
        made["P"].value = -np.eye(2)                  # a corrupted "optimal" answer
        return status, dt, note

    monkeypatch.setattr(lmi_solver, "cqlf_problem", problem)
    monkeypatch.setattr(lmi_solver, "solve_conic", solve)
    res = joint_spectral_radius_bounds(_hidden_contraction())
    assert res.status == "verification failed" and res.cqlf_upper is None
    assert res.verdict == "undecided"


def test_matrix_error_widens_the_bounds_and_the_verdict():
    S = [0.6 * A1, 0.6 * A2]
    exact = joint_spectral_radius_bounds(S)
    assert exact.upper_error == 0 and exact.verdict == "stable"
    rough = joint_spectral_radius_bounds(S, matrix_error=0.05)
    assert rough.upper_error >= 0.05 * (1 - 1e-12) and rough.lower_error > 0
    assert rough.verdict == "undecided"
    # error matrices are accepted too and enter every bound
    E = np.full((2, 2, 2), 0.01)
    mat = joint_spectral_radius_bounds(S, matrix_error=E)
    assert mat.bounds["norm_2"]["error"] == pytest.approx(0.02, rel=1e-12)


def test_defective_eigenvalue_on_the_unit_circle_is_never_stable():
    # a Jordan block: ρ̂ = 1 (not attained by any norm), ‖A^k‖ grows linearly
    res = joint_spectral_radius_bounds(A1)
    assert res.lower == pytest.approx(1.0, abs=1e-15)
    assert res.upper > 1
    assert res.verdict == "undecided"                 # defective: the lower bound has no margin
    assert math.isinf(res.lower_error)


def test_beam_search_is_a_valid_lower_bound(rng):
    X = rng.normal(size=(5, 3, 3))
    beam = joint_spectral_radius_bounds(X, max_products=30, cqlf=False)
    full = joint_spectral_radius_bounds(X, max_products=10**5, cqlf=False)
    assert beam.lower_search == "beam" and full.lower_search == "exhaustive"
    assert np.abs(np.linalg.eigvals(X)).max() <= beam.lower <= full.lower * (1 + 1e-12)
    # product-norm bounds only where every product of the length was formed
    assert "product_norm_2" in beam.bounds and "product_norm_3" not in beam.bounds
    assert "product_norm_6" in full.bounds
    w = full.lower_product
    prod = np.eye(3)
    for j in w:
        prod = X[j] @ prod
    assert np.abs(np.linalg.eigvals(prod)).max() ** (1 / len(w)) == pytest.approx(full.lower)


def test_merged_matrices_stay_in_the_verification(rng):
    A = np.array([[0.5, 10.0], [0.0, 0.3]])
    B = A + 1e-12 * rng.normal(size=(6, 2, 2))
    B[3] = np.array([[0.2, 1.0], [0.0, 0.1]])          # a distinct one
    res = joint_spectral_radius_bounds(B, merge_tol=1e-9)
    assert res.n_matrices == 6 and res.n_used == 2
    assert res.upper >= np.abs(np.linalg.eigvals(B)).max()
    _recheck(res, B)


def test_zero_matrices():
    res = joint_spectral_radius_bounds(np.zeros((2, 3, 3)))
    assert res.upper == 0 and res.lower == 0 and res.verdict == "stable"


def test_result_is_json_and_has_a_short_repr():
    res = joint_spectral_radius_bounds(_hidden_contraction())
    d = json.loads(json.dumps(res.to_dict()))
    assert d["verdict"] == "stable" and d["upper_source"] == "cqlf" and len(d["P"]) == 2
    assert d["options"]["tol"] == 1e-4
    assert isinstance(res, JSRBounds) and len(repr(res)) < 200


@pytest.mark.parametrize("matrices, match", [
    (np.ones(3), "shape"), (np.ones((2, 2, 3)), "square"), ([[np.nan, 0], [0, 1]], "finite"),
    ("abc", "real numbers"), (np.ones((0, 2, 2)), "m, n >= 1"),
])
def test_bad_matrices(matrices, match):
    with pytest.raises(InputError, match=match):
        joint_spectral_radius_bounds(matrices)


@pytest.mark.parametrize("kw, field", [
    ({"solver": "MOSEK"}, "solver"), ({"tol": 0.0}, "tol"), ({"tol": 1.0}, "tol"),
    ({"lower_length": 0}, "lower_length"), ({"max_products": 0}, "max_products"),
    ({"margin": -0.1}, "margin"), ({"cond_max": 1.0}, "cond_max"), ({"merge_tol": -1.0}, "merge_tol"),
    ({"cqlf": "yes"}, "cqlf"), ({"matrix_error": -1.0}, "matrix_error"),
    ({"matrix_error": np.ones((3, 2, 2))}, "matrix_error"),
])
def test_bad_options(kw, field):
    with pytest.raises(InputError) as exc:
        joint_spectral_radius_bounds([A1, A2], **kw)
    assert exc.value.field == field


def test_unknown_keyword_is_rejected():
    with pytest.raises(TypeError, match="not_an_option"):
        joint_spectral_radius_bounds([A1], not_an_option=1)


def test_solver_scs_gives_a_verified_bound(rng):
    X = rng.normal(size=(3, 3, 3))
    ref = joint_spectral_radius_bounds(X, tol=1e-3)
    res = joint_spectral_radius_bounds(X, solver="scs", tol=1e-3)
    assert res.solver == "SCS" and ref.solver == "CLARABEL"
    assert set(jsr_module.SOLVERS) == set(lmi_solver.SOLVER_OPTIONS)
    if res.status == "optimal":         # SCS is less accurate: a looser, still verified bound
        assert ref.lower <= res.cqlf_upper <= ref.cqlf_upper * 1.01
        _recheck(res, X)
    else:
        assert res.cqlf_upper is None
