"""Tests of robustmag.periodic.magnus_kernel: the compiled Magnus factors.

The compiled route is compared with independent ones: the numpy route of floquet
(``_magnus_omega`` then ``_expm_stack``, the same arithmetic batched in numpy), and the
exponential of the numpy Magnus exponent by ``scipy.linalg.expm`` (Padé approximation) and in
128-bit ball arithmetic (python-flint); then end to end, on the Floquet multipliers of the
satellite loop and on lifted sampled-data loops of other sizes.
"""

import os
import subprocess
import sys
import threading

import flint
import numpy as np
import pytest
import scipy.linalg

import robustmag as rm
from robustmag.certify.satellite import batched_loop
from robustmag.errors import InputError
from robustmag.periodic import floquet as fq
from robustmag.periodic import magnus_kernel as mk

pytestmark = pytest.mark.skipif(mk._numba_magnus() is None, reason="numba is not installed")

NODES = {"magnus4": 2, "magnus6": 3}


def node_stack(rng, count, n, nodes, top=60.0):
    """Node matrices of smooth segments whose Magnus exponents have 1-norms from ~1e-6 to
    ~``top`` (h = 1): every Taylor level of ``floquet._TAYLOR`` and up to ~6 squarings.

    A common normal matrix (skew-symmetric plus a multiple of the identity, so that its
    exponential is well conditioned) plus a variation between the nodes of 2 % at norm <= 1,
    less above (the Magnus series converges for norms below pi; beyond, its commutator terms
    would dominate).
    """
    g = rng.standard_normal((count, n, n))
    shift = rng.uniform(-0.1, 0.1, (count, 1, 1)) * np.eye(n)
    common = (g - np.swapaxes(g, -1, -2)) / 2 + shift
    common /= np.abs(common).sum(axis=-2).max(axis=-1)[:, None, None]
    scale = np.logspace(-6, np.log10(top), count)[:, None, None, None]
    wiggle = 0.02 / np.maximum(1.0, scale) ** 3 * rng.standard_normal((count, nodes, n, n)) / n
    return ((common[:, None] + wiggle) * scale)[rng.permutation(count)]   # levels mixed in lanes


def numpy_route(amat, h, method):
    omega = fq._magnus_omega(amat, h, method)
    return omega, fq._expm_stack(omega)


def exact_expm(x):
    """expm in 128-bit ball arithmetic, rounded to double."""
    old = flint.ctx.prec
    flint.ctx.prec = 128
    try:
        e = flint.arb_mat([[flint.arb(float(v)) for v in row] for row in x]).exp()
        return np.array([[float(e[i, j].mid()) for j in range(x.shape[1])]
                         for i in range(x.shape[0])])
    finally:
        flint.ctx.prec = old


def rel_err(x, ref):
    """Per factor: max |x - ref| / max |ref|."""
    return np.abs(x - ref).max(axis=(-2, -1)) / np.abs(ref).max(axis=(-2, -1))


@pytest.mark.parametrize("method", ["magnus4", "magnus6"])
@pytest.mark.parametrize("n", [1, 2, 6, 9])
def test_factors_agree_with_numpy_route_and_scipy(method, n):
    rng = np.random.default_rng(10 * n + NODES[method])
    amat = node_stack(rng, 700, n, NODES[method])
    got = mk.magnus_factors(amat, 1.0, method)
    omega, ref = numpy_route(amat, 1.0, method)
    norm = np.abs(omega).sum(axis=-2).max(axis=-1)
    thresholds = [theta for _, theta, _ in fq._TAYLOR]
    levels = np.searchsorted(thresholds, norm)               # len(thresholds): scaled
    assert set(levels) == set(range(len(thresholds) + 1))    # every level, and scaling
    assert norm.max() > 16 * thresholds[-1]                  # several squarings
    assert got.shape == ref.shape and got.dtype == np.float64
    assert rel_err(got, ref).max() <= 1e-13
    # scaling and squaring loses about log2(norm) bits; scipy's Padé route itself errs by up
    # to a few 1e-12 on these
    eps = np.finfo(float).eps
    sub = np.arange(0, len(omega), 3)
    exact = np.array([exact_expm(o) for o in omega[sub]])
    assert np.all(rel_err(got[sub], exact) <= 16 * eps * np.maximum(1.0, norm[sub]))
    sp = np.array([scipy.linalg.expm(o) for o in omega])
    assert rel_err(got, sp).max() <= 1e-11


def test_constant_matrix_gives_the_exact_exponential():
    # for A constant the commutators vanish: Omega = h A exactly, in both orders
    rng = np.random.default_rng(1)
    a = rng.standard_normal((40, 5, 5)) * np.logspace(-3, 1, 40)[:, None, None]
    for method, q in NODES.items():
        got = mk.magnus_factors(np.repeat(a[:, None], q, axis=1), 0.5, method)
        sp = np.array([scipy.linalg.expm(0.5 * x) for x in a])
        assert rel_err(got, sp).max() <= 1e-13


def test_non_finite_and_huge_exponents_end_and_stay_in_their_lanes():
    rng = np.random.default_rng(2)
    amat = node_stack(rng, 130, 6, 3, top=5.0)
    amat[3, 0, 1, 2] = np.nan
    amat[70, 2, 0, 0] = np.inf
    amat[71] *= 1e150                                   # finite, ~1000 squarings, overflows
    got = mk.magnus_factors(amat, 1.0, "magnus6")
    with np.errstate(all="ignore"):
        _, ref = numpy_route(amat, 1.0, "magnus6")
    bad = [3, 70, 71]
    assert not np.isfinite(got[bad]).all(axis=(-2, -1)).any()
    assert not np.isfinite(ref[bad]).all(axis=(-2, -1)).any()
    good = np.setdiff1d(np.arange(130), bad)
    assert rel_err(got[good], ref[good]).max() <= 1e-13


def test_engine_switch_dtypes_and_shapes(monkeypatch):
    rng = np.random.default_rng(3)
    amat = node_stack(rng, 10, 3, 3, top=2.0)
    assert mk.magnus_factors(amat.astype(complex), 1.0, "magnus6") is None
    assert mk.magnus_factors(amat.astype(np.float32), 1.0, "magnus6") is None
    with pytest.raises(InputError, match=r"\(K, 2, n, n\)"):
        mk.magnus_factors(amat, 1.0, "magnus4")
    assert mk.magnus_factors(amat[:, :2], 1.0, "magnus4").shape == (10, 3, 3)
    monkeypatch.setattr(mk, "ENGINE", "numpy")
    assert mk.magnus_factors(amat, 1.0, "magnus6") is None
    monkeypatch.setattr(mk, "ENGINE", "fast")
    with pytest.raises(InputError, match="ROBUSTMAG_MAGNUS_ENGINE"):
        mk.magnus_factors(amat, 1.0, "magnus6")


def test_environment_variable_sets_the_engine():
    code = "from robustmag.periodic import magnus_kernel as mk; print(mk.ENGINE)"
    env = dict(os.environ, ROBUSTMAG_MAGNUS_ENGINE="numpy")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         check=True)
    assert out.stdout.strip() == "numpy"


def test_threads_get_the_serial_numbers():
    rng = np.random.default_rng(4)
    stacks = [node_stack(rng, 500, 6, 3, top=20.0) for _ in range(4)]
    serial = [mk.magnus_factors(s, 0.7, "magnus6") for s in stacks]
    out = [None] * 4

    def work(i):
        out[i] = mk.magnus_factors(stacks[i], 0.7, "magnus6")
    threads = [threading.Thread(target=work, args=(i,)) for i in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for a, b in zip(out, serial):
        assert np.array_equal(a, b)


def both_engines(monkeypatch, fn):
    """``fn()`` with the compiled route and with the numpy route forced."""
    monkeypatch.setattr(mk, "ENGINE", "auto")
    fast = fn()
    monkeypatch.setattr(mk, "ENGINE", "numpy")
    slow = fn()
    monkeypatch.setattr(mk, "ENGINE", "auto")
    return fast, slow


@pytest.mark.filterwarnings("ignore:Floquet multipliers not converged")
@pytest.mark.parametrize("method, steps", [("magnus6", 64), ("magnus4", 256)])
def test_satellite_multipliers_equal_between_routes(goce, monkeypatch, method, steps):
    design = rm.load_design("goce-tuned")
    box = goce.spacecraft.inertia_box
    J = np.concatenate([goce.spacecraft.inertia_kgm2[None], box.vertices()[:2], box.sample(3)])
    loop = batched_loop(goce, design, J)
    fast, slow = both_engines(monkeypatch, lambda: loop.multipliers(steps=steps, eig="product",
                                                                     method=method))
    assert fast.steps == slow.steps and np.all(np.abs(slow.multipliers) < 1)
    assert np.abs(fast.multipliers - slow.multipliers).max() <= 1e-12


def test_lifted_sampled_loop_of_another_size(monkeypatch):
    # a 4-state plant with 2 inputs: the lifted (augmented) system is 6x6 with a different
    # structure; 3 states with 1 input give 4x4
    rng = np.random.default_rng(5)
    for n, m in ((4, 2), (3, 1)):
        a0, a1 = rng.standard_normal((2, n, n)) * 0.3
        b = rng.standard_normal((n, m))
        k = 0.2 * rng.standard_normal((m, n))

        def a(t):
            t = np.asarray(t, float)
            return a0 + np.cos(t)[..., None, None] * a1
        fast, slow = both_engines(monkeypatch, lambda: fq.lifted_monodromy(
            a, b, k, 2 * np.pi, samples=16, substeps=4, method="magnus6"))
        assert np.abs(fast - slow).max() <= 1e-13 * np.abs(slow).max()
