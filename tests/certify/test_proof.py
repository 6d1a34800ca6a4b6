"""The rigorous stability proof over a parameter box (robustmag.certify.proof, rm.prove)."""

import importlib
import json
import math

import numpy as np
import pytest

import robustmag as rm
from robustmag.errors import InputError
from robustmag.workflows.prove import SatelliteFamily, check_proof, prove

core = importlib.import_module("robustmag.certify.proof")
pa = importlib.import_module("robustmag.certify.proof_arb")
flint = pytest.importorskip("flint")
arb, arb_mat = flint.arb, flint.arb_mat

# --------------------------------------------------------------------------- a 2x2 example
# x_{k+1} = M_k(a) x_k, period 2: M_0 = c [[a, 2], [0, a]], M_1 = c [[a, 0], [2, a]]. The
# monodromy c^2 [[a^2, 2a], [2a, 4 + a^2]] has spectral radius c^2 (sqrt(1 + a^2) + 1)^2, so the
# system is stable iff |a| < a* = sqrt((1/c - 1)^2 - 1) (= 2.108 for c = 0.3). Each step is far
# from a contraction (norm ~ 0.3 (a + 2)): the Lyapunov function must act on the whole period.
C = 0.3
A_STAR = math.sqrt((1 / C - 1) ** 2 - 1)


def exact_rho(a):
    return C ** 2 * (math.sqrt(1 + a * a) + 1) ** 2


def family(lo, hi):
    ac, ah = (lo + hi) / 2, (hi - lo) / 2

    def maps(u):
        a = arb(ac) + u[0] * arb(ah)
        return [arb_mat([[C * a, 2 * C], [0, C * a]]), arb_mat([[C * a, 0], [2 * C, C * a]])]

    def jac(u):
        d = arb(C) * arb(ah)
        return [[arb_mat([[d, 0], [0, d]]), arb_mat([[d, 0], [0, d]])]]

    def a_range(box):
        return (ac + (box.center[0] - box.radius[0]) * ah, ac + (box.center[0] + box.radius[0]) * ah)

    return maps, jac, a_range


def test_closed_form_of_the_example():
    for a in (0.0, 1.0, 2.0, 2.5):
        M = C ** 2 * np.array([[a * a, 2 * a], [2 * a, 4 + a * a]])
        assert np.max(np.abs(np.linalg.eigvals(M))) == pytest.approx(exact_rho(a), rel=1e-12)
    assert exact_rho(A_STAR) == pytest.approx(1.0, rel=1e-12)


@pytest.mark.parametrize("use_jac", [True, False])
def test_proves_a_box_inside_the_stable_region(use_jac):
    maps, jac, a_range = family(0.5, 1.9)
    p = core.prove_periodic_family(maps, 1, jac_fn=jac if use_jac else None, max_subboxes=50)
    assert p.verdict == "proven" and p.proven_fraction == 1.0
    assert all(b.status == "proven" and b.bound < 1 for b in p.subboxes)
    assert p.lyapunov.shape == (1, 2, 2) and p.lumps == 1 and p.lump == 2
    assert "proven" in repr(p) and p.seconds > 0


def test_does_not_prove_a_box_crossing_the_boundary():
    maps, jac, a_range = family(1.5, 2.5)
    p = core.prove_periodic_family(maps, 1, jac_fn=jac, max_subboxes=50)
    assert p.verdict == "refuted" and p.proven_fraction == 0.0
    a_cx = 2.0 + p.counterexample["u"][0] * 0.5
    assert a_cx > A_STAR
    assert 1 < p.counterexample["rho_lower"] <= exact_rho(a_cx) * (1 + 1e-12)


def test_box_up_to_the_boundary_stays_open_and_proofs_stay_inside():
    maps, jac, a_range = family(1.5, A_STAR)
    p = core.prove_periodic_family(maps, 1, jac_fn=jac, max_subboxes=60)
    assert p.verdict == "open" and 0.9 < p.proven_fraction < 1.0
    proven = [a_range(b) for b in p.subboxes if b.status == "proven"]
    unproven = [a_range(b) for b in p.subboxes if b.status != "proven"]
    assert max(hi for _, hi in proven) < A_STAR                  # sound: nothing past a*
    assert any(lo <= A_STAR <= hi + 1e-12 for lo, hi in unproven)   # the boundary is open


def test_lumps_of_one_step_are_more_conservative():
    # one lump per step needs ||W_(k+1) M_k W_k^-1|| < 1 at every step: the weak per-step
    # margin of this non-normal system makes it fail where the whole period is proven
    maps, jac, _ = family(0.5, 1.9)
    p1 = core.prove_periodic_family(maps, 1, jac_fn=jac, lump=1, max_subboxes=8)
    assert p1.lumps == 2 and p1.lump == 1
    p2 = core.prove_periodic_family(maps, 1, jac_fn=jac, max_subboxes=8)
    assert p2.verdict == "proven"
    assert p1.verdict in ("proven", "open")


# --------------------------------------------------------------------------- artefacts

@pytest.fixture
def small_proof(tmp_path):
    maps, jac, _ = family(0.5, 1.9)
    p = core.prove_periodic_family(maps, 1, jac_fn=jac, max_subboxes=50)
    path = tmp_path / "proof.json"
    p.save(path)
    return p, path, maps, jac


def test_saved_proof_rechecks(small_proof):
    p, path, maps, jac = small_proof
    c = check_proof(path, maps_fn=maps, jac_fn=jac)
    assert c.verdict == "proven" and c == "proven" and c.proven_fraction == 1.0 and not c.failed
    data = json.loads(path.read_text())
    assert data["format"] == core.FORMAT and data["verdict"] == "proven"


def _tampered(path, tmp_path, **changes):
    data = json.loads(path.read_text())
    data.update(changes)
    out = tmp_path / "tampered.json"
    out.write_text(json.dumps(data))
    return out


def test_tampered_lyapunov_sequence_is_refused(small_proof, tmp_path):
    p, path, maps, jac = small_proof
    P = np.array(json.loads(path.read_text())["lyapunov"])
    # not a Lyapunov matrix for these maps (positive definite, but the decrease fails)
    bad = P.copy()
    bad[0] = np.diag([P[0, 0, 0], 1e4 * P[0, 1, 1]])
    c = check_proof(_tampered(path, tmp_path, lyapunov=bad.tolist()), maps_fn=maps, jac_fn=jac)
    assert c.verdict != "proven" and c.failed
    # not positive definite / not symmetric
    c = check_proof(_tampered(path, tmp_path, lyapunov=(-P).tolist()), maps_fn=maps, jac_fn=jac)
    assert c.verdict != "proven"
    asym = P.copy()
    asym[0, 0, 1] += 1e-3
    c = check_proof(_tampered(path, tmp_path, lyapunov=asym.tolist()), maps_fn=maps, jac_fn=jac)
    assert c.verdict != "proven" and "symmetric" in c.message


def test_sub_boxes_must_cover_the_box(small_proof, tmp_path):
    p, path, maps, jac = small_proof
    data = json.loads(path.read_text())
    boxes = data["subboxes"]
    if len(boxes) == 1:                                # split the single box into two halves
        boxes = [{"center": [-0.5], "radius": [0.5], "status": "proven"},
                 {"center": [0.5], "radius": [0.5], "status": "proven"}]
    assert check_proof(_tampered(path, tmp_path, subboxes=boxes), maps_fn=maps,
                       jac_fn=jac) == "proven"
    c = check_proof(_tampered(path, tmp_path, subboxes=boxes[:-1]), maps_fn=maps, jac_fn=jac)
    assert c.verdict == "open" and "cover" in c.message
    overlapping = boxes + [{"center": [0.0], "radius": [0.25], "status": "proven"}]
    assert check_proof(_tampered(path, tmp_path, subboxes=overlapping), maps_fn=maps,
                       jac_fn=jac) == "open"


def test_verification_is_independent_of_any_sdp(small_proof, tmp_path):
    # the re-check only uses the stored sequence: a valid sequence nobody solved for proves,
    # an invalid one does not, whatever the artefact claims about an SDP
    p, path, maps, jac = small_proof
    claims = {"sdp": {"status": "solved", "verified": True, "gamma": 0.01}}
    valid = [np.eye(2).tolist()]              # ||M(a)|| = rho(M(a)) < 1: the identity works
    c = check_proof(_tampered(path, tmp_path, lyapunov=valid, info={**json.loads(
        path.read_text())["info"], **claims}), maps_fn=maps, jac_fn=jac)
    assert c.verdict == "proven"
    invalid = [np.diag([1.0, 100.0]).tolist()]
    c = check_proof(_tampered(path, tmp_path, lyapunov=invalid, info={**json.loads(
        path.read_text())["info"], **claims}), maps_fn=maps, jac_fn=jac)
    assert c.verdict == "open"


def test_refutation_artefact_rechecks(tmp_path):
    maps, jac, _ = family(1.5, 2.5)
    p = core.prove_periodic_family(maps, 1, jac_fn=jac)
    p.save(tmp_path / "r.json")
    assert check_proof(tmp_path / "r.json", maps_fn=maps, jac_fn=jac) == "refuted"
    # a "counterexample" inside the stable region is not confirmed
    bad = _tampered(tmp_path / "r.json", tmp_path, counterexample={"u": [-1.0], "rho_lower": 2.0})
    assert check_proof(bad, maps_fn=maps, jac_fn=jac) == "open"


def test_artefact_errors(tmp_path):
    with pytest.raises(InputError, match="does not exist"):
        check_proof(tmp_path / "missing.json")
    (tmp_path / "x.json").write_text("{}")
    with pytest.raises(InputError, match="format"):
        check_proof(tmp_path / "x.json")
    maps, jac, _ = family(0.5, 1.9)
    p = core.prove_periodic_family(maps, 1, jac_fn=jac)
    p.save(tmp_path / "g.json")
    with pytest.raises(InputError, match="maps_fn"):
        check_proof(tmp_path / "g.json")


def test_input_validation():
    maps, jac, _ = family(0.5, 1.9)
    with pytest.raises(InputError):
        core.prove_periodic_family("not callable", 1)
    with pytest.raises(InputError):
        core.prove_periodic_family(maps, 0)
    with pytest.raises(InputError):
        core.prove_periodic_family(maps, 1, max_subboxes=0)
    with pytest.raises(InputError):
        core.prove_periodic_family(maps, 1, weight=np.eye(3))
    with pytest.raises(InputError):
        core.prove_periodic_family(maps, 1, lump=0)


# --------------------------------------------------------------------------- rigour of the parts

def test_norm_bound_is_an_upper_bound_and_tight(rng):
    X = rng.standard_normal((3000, 6, 6)) * np.exp(rng.uniform(-8, 8, (3000, 1, 1)))
    X[:5] = np.eye(6) * 0.9999
    X[5:10] = rng.standard_normal((5, 6, 1)) @ rng.standard_normal((5, 1, 6))   # rank one
    X[10] = 0.0
    b = pa.norm2_upper(X)
    s = np.linalg.norm(X, 2, axis=(1, 2))
    assert np.all(b >= s) and np.all(b[s > 0] <= 1.01 * s[s > 0]) and b[10] < 1e-100
    assert np.isinf(pa.norm2_upper(np.full((1, 2, 2), np.nan)))[0]


def test_spectral_radius_lower_bound(rng):
    for _ in range(20):
        T = rng.standard_normal((5, 5))
        rho = np.max(np.abs(np.linalg.eigvals(T)))
        lo = pa.spectral_radius_lower(T, 1e-12)
        assert lo <= rho * (1 + 1e-9)
        assert lo > 0.9 * rho           # the dominant eigenvalue is found
    R = 1.01 * np.array([[np.cos(1.0), -np.sin(1.0)], [np.sin(1.0), np.cos(1.0)]])
    assert 1 < pa.spectral_radius_lower(R, 1e-14) <= 1.01 * (1 + 1e-12)     # a complex pair


def test_taylor_model_bound_holds_on_a_random_family(rng):
    # a nonlinear 3x3 family with 40 steps and 2 parameters: the rigorous bound of the lumped
    # map on a sub-box exceeds its norm at every sampled point of the sub-box
    N, d = 40, 3
    A = rng.standard_normal((N, d, d)) * 0.15 + np.eye(d) * 0.7
    B = rng.standard_normal((N, 2, d, d)) * 0.05
    Cq = rng.standard_normal((N, d, d)) * 0.05

    def maps(u):
        return [arb_mat(A[k].tolist()) + arb_mat(B[k, 0].tolist()) * u[0]
                + arb_mat(B[k, 1].tolist()) * u[1] + arb_mat(Cq[k].tolist()) * (u[0] * u[1])
                for k in range(N)]

    def jac(u):
        return [[arb_mat(B[k, 0].tolist()) + arb_mat(Cq[k].tolist()) * u[1] for k in range(N)],
                [arb_mat(B[k, 1].tolist()) + arb_mat(Cq[k].tolist()) * u[0] for k in range(N)]]

    fam = core.ArbFamily(maps, 2, jac)
    Fc = fam.points(np.zeros((1, 2)))[0]
    Mc = np.linalg.multi_dot(Fc[::-1])
    Q = np.eye(d)
    if np.max(np.abs(np.linalg.eigvals(Mc))) >= 1:
        pytest.skip("random family not stable at the centre")
    metric = core._Metric(Fc, Q, core.lump_bounds(N, None))
    center, radius = np.array([0.2, -0.3]), np.array([0.25, 0.5])
    leaf = fam.leaf(center, radius)
    tm = pa.lump_taylor_model(leaf, metric.W, metric.V, metric.theta, 0, N, [])
    bound = float(tm.bound()[0])
    U = center + radius * np.vstack([pa.vertices(2), rng.uniform(-1, 1, (30, 2))])
    F = fam.points(U)
    W0i = np.linalg.inv(metric.W[0])
    worst = max(np.linalg.norm(metric.W[N] @ np.linalg.multi_dot(Fu[::-1]) @ W0i, 2) for Fu in F)
    assert worst <= bound < worst + 0.5


def test_satellite_enclosure_contains_the_model(goce, rng):
    # the split step model F = Zh [I; (I (x) J^-1) C]: Zh to first order (bound q), J^-1 to
    # second order (bound rho3), both containing the package's float model on the sub-box
    d = rm.load_design("goce-tuned")
    fam = SatelliteFamily(goce, d, 1.0)
    center, radius = np.array([0.5, -0.5, 0.25, 0.0, -0.25]), np.array([0.25, 0.5, 0.25, 0.5, 0.5])
    leaf = fam.leaf(center, radius)
    dl = np.vstack([rng.uniform(-1, 1, (10, 5)), pa.vertices(5)[::4]])
    J = goce.spacecraft.inertia_box.from_unit(center + radius * dl)
    mono = np.array([[x[i] * x[l] for i, l in pa.monomial_pairs(5)] for x in dl])
    K = leaf.K0 + np.einsum("ni,iab->nab", dl, leaf.K1) + np.einsum("np,pab->nab", mono, leaf.K2)
    assert np.all(np.abs(np.linalg.inv(J) - K) <= leaf.rho3)
    Phi, P, _ = rm.PeriodicLoop(goce, d, inertias=J).zoh_parts(1.0)
    S = np.diag(fam.enc.scale)
    blk = np.zeros((len(dl), 15, 15))
    blk[:, :6, :6] = np.eye(6)
    for t in range(3):
        blk[:, 6 + 3 * t:9 + 3 * t, 6 + 3 * t:9 + 3 * t] = J
    Zh = np.concatenate([S @ Phi @ np.linalg.inv(S), S @ P], axis=2) @ blk
    resid = np.abs(Zh - leaf.Z0 - np.einsum("ni,iab->nab", dl, leaf.Z1))
    assert np.all(resid <= leaf.q + 1e-15)
    # the point enclosure reproduces the model's step maps
    F = fam.points(center[None])[0]
    Z0, _ = fam.enc.point(center)
    assert np.allclose(Z0 @ fam.G[:5], F[:5], rtol=0, atol=1e-12)


def test_lyapunov_weight_sdp():
    from robustmag.design.lmi_solver_proof import lyapunov_weight, symmetric_basis
    maps, jac, _ = family(0.5, 1.9)
    fam = core.ArbFamily(maps, 1, jac)
    U = core.design_points(1, 4, 0)
    F = fam.points(U)
    bounds = core.lump_bounds(2, None)
    Pb = core.periodic_lyapunov(F[0], symmetric_basis(2))[:, bounds]
    M = np.array([[Fu[1] @ Fu[0]] for Fu in F])
    res = lyapunov_weight(Pb, M, mu=0.2)
    assert res["verified"] and res["gamma"] < 1
    assert res["gamma_numpy"] <= res["gamma"] * (1 + 1e-3)
    assert np.all(np.linalg.eigvalsh(res["weight"]) > 0)
    with pytest.raises(InputError):
        lyapunov_weight(Pb, M[:, :, :1])


# --------------------------------------------------------------------------- GOCE

def test_refutes_the_corrected_averaging_lqr_q1_1(goce):
    d = rm.design_lqr(goce, q=(1, 1, 1), gamma_bar="corrected")
    cert = rm.certify(goce, d, sample_time_s=1.0, samples=0, search=False)
    assert cert.verdict == "unstable" and cert.worst_rho > 1.05       # sampled rho 1.073
    p = prove(goce, d, max_subboxes=5)
    assert p.verdict == "refuted" and p.proven_fraction == 0.0
    cx = p.counterexample
    assert 1.0 < cx["rho_lower"] <= cert.worst_rho * (1 + 1e-9)
    box = goce.spacecraft.inertia_box
    assert np.all(np.abs(np.array(cx["u"])) == 1.0)                    # a vertex of the box
    assert np.allclose(cx["inertia_kgm2"], box.from_unit(np.array(cx["u"])))


@pytest.mark.slow
def test_proves_the_periodic_lmi_design_over_the_whole_box(goce, tmp_path):
    d = rm.load_design("goce-periodic-lmi")
    p = prove(goce, d, max_subboxes=60, time_limit_s=900)
    assert p.verdict == "proven" and p.proven_fraction == 1.0
    p.save(tmp_path / "goce.json")
    assert check_proof(tmp_path / "goce.json") == "proven"
    data = json.loads((tmp_path / "goce.json").read_text())
    bad = np.array(data["lyapunov"])
    bad[0] = np.diag(np.diag(bad[0]) * np.array([1, 1, 1, 1e3, 1e3, 1e3]))
    data["lyapunov"] = bad.tolist()
    (tmp_path / "bad.json").write_text(json.dumps(data))
    assert check_proof(tmp_path / "bad.json") != "proven"
    other = rm.load_design("goce-tuned")
    assert check_proof(tmp_path / "goce.json", design=other) != "proven"     # another loop


@pytest.mark.slow
def test_proves_the_recommended_design_over_the_whole_box(goce, tmp_path):
    # the recommended GOCE design (a high-gain field-phase torque gain, sampled rho 0.345): 41
    # sub-boxes proven of 81 checked, 66 s on 2 cores (benchmarks/proof.py)
    d = rm.load_design("goce")
    p = prove(goce, d, max_subboxes=200, time_limit_s=1200)
    assert p.verdict == "proven" and p.proven_fraction == 1.0
    p.save(tmp_path / "rec.json")
    assert check_proof(tmp_path / "rec.json") == "proven"
    assert check_proof(tmp_path / "rec.json", design=rm.load_design("goce-minimax")) != "proven"


@pytest.mark.slow
def test_identity_weight_proof_without_sdp(goce):
    # a Lyapunov sequence the SDP never produced (identity weight) proves the same design
    p = prove(goce, rm.load_design("goce-periodic-lmi"), sdp=False, max_subboxes=120,
              time_limit_s=900)
    assert p.verdict == "proven" and p.info["sdp"] is None
