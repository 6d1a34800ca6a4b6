"""Robust periodic LMI (orbit-phase-scheduled gains): the two solver routes, the LMI's claims
checked on its design model by independent computations, the hull argument, bad inputs."""

import numpy as np
import pytest

import robustmag as rm
from robustmag.design.periodic_lmi import DEFAULTS, periodic_gain_problem, verify_periodic_gains
from robustmag.design.lmi_formulations import np_block
from robustmag.errors import InputError


def _problem(goce, **kw):
    opts = dict(DEFAULTS)
    opts.update(phases=12, vertices="nominal")
    opts.update(kw)
    return periodic_gain_problem(goce, **opts)


@pytest.fixture(scope="module")
def small(goce):
    # nominal + two opposite box vertices, 12 phases: seconds
    V = goce.spacecraft.inertia_box.vertices()
    inertias = np.concatenate([goce.spacecraft.inertia_kgm2[None], V[[0, -1]]])
    prob = _problem(goce, vertices=inertias, objective="hinf")
    return prob, prob.solve()


@pytest.mark.parametrize("objective", ["gain", "hinf"])
def test_batched_lmi_equals_the_block_form(goce, objective):
    # the solver's data and the re-verification (batched numpy) and the cvxpy route (block form
    # through bmat) evaluate the same matrices
    prob = _problem(goce, phases=6, objective=objective)
    rng = np.random.default_rng(1)
    sol = {"g": 0.7, "H": rng.normal(size=(6, 6, 6)), "Y": rng.normal(size=(6, 3, 6)),
           "P": (lambda a: a + np.swapaxes(a, -1, -2))(rng.normal(size=(1, 6, 6, 6)))}
    names = set()
    for name, key, blocks in prob.lmis():
        names.add(name)
        Mb = prob.evaluate(name, key, prob.block_values(blocks, sol))[0]
        Mblock = prob.evaluate(name, key, prob.block_values(blocks, sol, batch=False),
                               xp=np_block)
        np.testing.assert_allclose(Mb, Mblock, rtol=0, atol=1e-12)
    assert names == ({"decay", "gain"} if objective == "gain" else {"bounded-real"})


@pytest.mark.parametrize("objective", ["gain", "hinf"])
def test_direct_clarabel_route_matches_cvxpy(goce, objective):
    # same program, two assemblies (direct conic data vs cvxpy's canonicalisation): the optimum
    # agrees to the solvers' gap tolerance (1e-7 relative; 1e-4 allows for the scalings)
    prob = _problem(goce, phases=8, objective=objective)
    a = prob.solve(route="clarabel")
    b = prob.solve(route="cvxpy")
    assert a["g"] == pytest.approx(b["g"], rel=1e-4)


def _one_step_maps(prob, sol, J_index=None, inertia=None):
    """Euler one-step maps of the design model x_hat+ = Phi_k x_hat + Gw_k w (x_hat coordinates)."""
    from robustmag.model.dynamics import linearize
    N, h = prob.phases, prob.h
    if inertia is None:
        E, At = prob.E[J_index], prob.At[J_index]
    else:
        w0 = prob.mission.orbit.rate_rad_s
        J_ref = float(np.trace(prob.mission.spacecraft.inertia_kgm2) / 3)
        lm = linearize(inertia, w0)
        E = np.eye(6)
        E[3:, 3:] = inertia / J_ref
        At = np.zeros((6, 6))
        At[:3, 3:] = np.eye(3)
        At[3:, :3] = lm.A_tilde[3:, :3] / (J_ref * w0 ** 2)
        At[3:, 3:] = lm.A_tilde[3:, 3:] / (J_ref * w0)
    Einv = np.linalg.inv(E)
    K = sol["K_hat"]
    Phi = [np.eye(6) + h * Einv @ (At - prob.Bu[0, k] @ K[k]) for k in range(N)]
    return Phi, Einv


def test_design_model_decay_and_l2_gain_hold(small):
    # independent check of what the LMI proves for its design model, at every design inertia:
    # (1) the monodromy of the one-step maps has rho <= lam^N;
    # (2) the L2 gain of the periodic system (the H-infinity norm of its lifted LTI system, by a
    #     frequency sweep on the unit circle: a lower estimate of the norm) is <= gamma.
    prob, sol = small
    N, gamma = prob.phases, np.sqrt(sol["g"])
    for i in range(len(prob.inertias)):
        Phi, Einv = _one_step_maps(prob, sol, J_index=i)
        M = np.eye(6)
        for k in range(N):
            M = Phi[k] @ M
        assert np.abs(np.linalg.eigvals(M)).max() <= prob.lam ** N * (1 + 1e-6)
        # lifted system: x_{k+N} = M x_k + sum_j T(N, j+1) Gw_j w_j ; z_k = C_k T(k, 0) x + ...
        nw, nz = prob.Bw.shape[-1], prob.Cz.shape[0]
        Gw = [Einv @ prob.Bw[i, 0, k] for k in range(N)]
        Ck = [prob.Cz - prob.Dz @ sol["K_hat"][k] for k in range(N)]
        def trans(a, b):              # T(a, b) = Phi_{a-1} ... Phi_b
            out = np.eye(6)
            for k in range(b, a):
                out = Phi[k] @ out
            return out
        B = np.hstack([trans(N, j + 1) @ Gw[j] for j in range(N)])
        C = np.vstack([Ck[k] @ trans(k, 0) for k in range(N)])
        D = np.zeros((N * nz, N * nw))
        for k in range(N):
            for j in range(k):
                D[k * nz:(k + 1) * nz, j * nw:(j + 1) * nw] = Ck[k] @ trans(k, j + 1) @ Gw[j]
        worst = 0.0
        for th in np.linspace(0, np.pi, 721):
            G = D + C @ np.linalg.solve(np.exp(1j * th) * np.eye(6) - M, B)
            worst = max(worst, np.linalg.norm(G, 2))
        assert worst <= gamma * (1 + 1e-6)
        # the bound is not vacuous: within a factor 20 of the gain it bounds
        assert worst >= gamma / 20


def test_vertex_conditions_cover_the_hull(goce, small):
    # the LMIs are affine in J with one P per vertex: the design-model decay holds for inertias
    # inside the hull of the design inertias that are not design points (convex combinations)
    prob, sol = small
    rng = np.random.default_rng(3)
    for _ in range(4):
        lam = rng.dirichlet(np.ones(len(prob.inertias)))
        J = np.einsum("i,ijk->jk", lam, prob.inertias)
        Phi, _ = _one_step_maps(prob, sol, inertia=J)
        M = np.eye(6)
        for k in range(prob.phases):
            M = Phi[k] @ M
        assert np.abs(np.linalg.eigvals(M)).max() <= prob.lam ** prob.phases * (1 + 1e-6)


def test_verification_rejects_a_tampered_solution(small):
    prob, sol = small
    bad = dict(sol, g=sol["g"] * 0.5)        # a gamma below the optimum violates the LMIs
    with pytest.raises(rm.VerificationError, match="numpy re-check"):
        verify_periodic_gains(prob, bad)


def test_gain_objective_bounds_every_phase_gain(goce):
    # "gain": the smallest bound kappa with ||K_hat_k|| <= kappa that meets the decay; the
    # bound holds (H^T H >= H + H^T - I) and is attained by some phase to within a few percent
    prob = _problem(goce, phases=12, objective="gain")
    sol = prob.solve()
    norms = np.linalg.norm(sol["K_hat"], 2, axis=(1, 2))
    kappa = np.sqrt(sol["g"])
    assert norms.max() <= kappa * (1 + 1e-6)
    assert norms.max() >= 0.5 * kappa
    verify_periodic_gains(prob, sol)


def test_design_lmi_periodic_returns_a_periodic_design(goce):
    d = rm.design_lmi(goce, gains="periodic", phases=12, vertices="nominal")
    assert d.periodic and d.gains.shape == (12, 3, 6) and d.gain_input == "dipole"
    assert d.parameters["gains"] == "periodic" and d.parameters["objective"] == "gain"
    rho = rm.PeriodicLoop(goce, d).multipliers().spectral_radius
    assert float(np.max(rho)) < 1
    assert d.info["verification"]["floquet_rho_worst"] == pytest.approx(float(np.max(rho)), rel=1e-6)


@pytest.mark.parametrize("kw, field", [
    ({"objective": "h2"}, "objective"),
    ({"dilation": 3.0}, "dilation"),
    ({"phases": 2}, "phases"),
    ({"gain_input": "current"}, "gain_input"),
    ({"angle_weights": [0, 0, 0]}, "angle_weights"),
    ({"fields": [3.0]}, "fields"),
])
def test_periodic_options_are_checked(goce, kw, field):
    with pytest.raises(InputError) as exc:
        rm.design_lmi(goce, gains="periodic", **kw)
    assert exc.value.field == field


def test_gains_value_and_periodic_only_options(goce):
    with pytest.raises(InputError, match="gains"):
        rm.design_lmi(goce, gains="scheduled")
    with pytest.raises(InputError, match="only for gains='periodic'"):
        rm.design_lmi(goce, gain_input="dipole")


def test_shipped_periodic_lmi_design_is_certified_over_the_box(goce):
    # the pure robust periodic LMI (no tuning), shipped with its provenance: certified worst rho
    # <= 0.5 over nominal + centre + 32 vertices + 500 samples + search, continuous and as the
    # 1 s sampled-data controller; the recorded certificates are what certify computes now
    d = rm.load_design("goce-periodic-lmi")
    assert d.periodic and d.kind == "lmi" and d.parameters["gains"] == "periodic"
    rec = d.info["provenance"]["certificates"]
    for ts, key in ((None, "continuous"), (1.0, "sampled_1s")):
        c = rm.certify(goce, d, samples=500, seed=0, sample_time_s=ts)
        assert c.verdict == "stable" and c.worst_rho <= 0.5
        assert c.worst_rho == pytest.approx(rec[key]["worst_rho"], rel=1e-6)


@pytest.mark.slow
def test_shipped_periodic_lmi_design_is_reproduced_by_the_synthesis(goce):
    # design_lmi(gains="periodic") with its defaults rebuilds the shipped gain (same program; the
    # interior-point path may differ in the last digits across machines, hence the certificate
    # comparison rather than bitwise K)
    d = rm.design_lmi(goce, gains="periodic")
    shipped = rm.load_design("goce-periodic-lmi")
    assert d.parameters == shipped.parameters
    rho = lambda x: float(np.max(rm.PeriodicLoop(goce, x).multipliers().spectral_radius))  # noqa: E731
    assert rho(d) == pytest.approx(rho(shipped), rel=1e-3)


def test_hinf_with_a_gain_bound_keeps_every_phase_gain_below_it(goce):
    prob = _problem(goce, phases=8, objective="hinf", gain_bound=10.0, decay_rate_w0=0.12)
    sol = prob.solve()
    assert np.linalg.norm(sol["K_hat"], 2, axis=(1, 2)).max() <= 10.0 * (1 + 1e-6)
    unbounded = _problem(goce, phases=8, objective="hinf", decay_rate_w0=0.12).solve()
    assert sol["g"] >= unbounded["g"] * (1 - 1e-6)       # a constraint cannot lower the optimum
    with pytest.raises(InputError, match="gain_bound"):
        _problem(goce, phases=8, objective="gain", gain_bound=5.0)
