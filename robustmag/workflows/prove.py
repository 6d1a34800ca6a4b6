"""``rm.prove``: a rigorous proof that the sampled-data loop is stable over the whole inertia box.

:func:`prove` builds the exact zero-order-hold step maps of the sampled loop
(``F_k(J) = Z(J) G_k``, :meth:`robustmag.model.loop_sampled.SampledDataMixin.zoh_parts`),
chooses the weight of a periodic Lyapunov sequence by an SDP over design inertias (the box
centre, its vertices and random samples; :mod:`robustmag.design.lmi_solver_proof`) and runs the
rigorous branch and bound of :mod:`robustmag.certify.proof` over the box's unit coordinates.
:func:`check_proof` re-runs only the rigorous verification from a saved artefact. Theory and
limits: ``docs/proof.md``.
"""

from __future__ import annotations

import hashlib

import numpy as np

from .. import validate
from ..certify import proof as core
from ..certify import proof_arb as pa
from ..errors import InputError
from ..mission import Mission, load_mission
from ..model.dynamics import _affine_basis
from ..model.loop import PeriodicLoop

__all__ = ["SatelliteFamily", "check_proof", "prove"]

STATE_SCALE = np.array([1.0, 1.0, 1.0, 1024.0, 1024.0, 1024.0])   # rates in ~1/w0: exact scaling
_MAX_POINT_BYTES = 100e6


class SatelliteEnclosure:
    """Ball-arithmetic enclosures of the exact zero-order-hold step maps of the satellite.

    ``F_k(J) = Phi(J) + P(J) C_k``, ``[Phi P]`` the top of the Van Loan exponential
    ``exp(h X(J))`` of :meth:`robustmag.model.loop_sampled.SampledDataMixin.zoh_parts`.
    ``X(J)`` is built in ball arithmetic from the model's own data (the affine coefficients of
    ``J A(J)``, ``B = [0; J^-1]``, the field rate ``w``, the sample interval ``h``), so the
    enclosure is of exactly the map the package computes in floating point; states are scaled by
    ``scale`` (powers of two: exact).

    Since ``P = [Gamma B, Gamma_c B, Gamma_s B]`` is linear in ``B = E J^-1`` (``E = [0; I]``),
    ``[Phi P] = Zh(J) blkdiag(I, J^-1, J^-1, J^-1)`` with ``Zh`` the same exponential with ``E``
    in place of ``B``: ``Zh`` depends on the inertia only through the weak gyroscopic and
    gravity-gradient terms of ``A(J)`` (first-order model, :meth:`taylor`), ``J^-1`` has an
    exact second-order expansion (:meth:`inverse`). The derivative of the exponential along a
    box coordinate is the upper-right block of ``exp([[h X, h dX], [0, h X]])`` (Najfeld and
    Havel 1995), at the centre and over the whole sub-box (mean-value remainder).
    """

    def __init__(self, *, lower0, coef, h, w, center_J, halfwidth, free_entries, scale):
        self.lower0 = np.asarray(lower0, dtype=float)          # (3, 6)
        self.coef = np.asarray(coef, dtype=float)              # (6, 3, 6)
        self.h, self.w = float(h), float(w)
        self.Jc = np.asarray(center_J, dtype=float)
        self.hw = np.asarray(halfwidth, dtype=float)
        self.free = [tuple(e) for e in free_entries]
        self.scale = np.asarray(scale, dtype=float)
        self.order = [(0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2)]   # jv ordering of the model

    def _inertia(self, u):
        """J(u) (arb_mat) for box coordinates ``u`` (arb balls)."""
        import flint
        J = [[flint.arb(float(self.Jc[i, j])) for j in range(3)] for i in range(3)]
        for k, (i, j) in enumerate(self.free):
            d = u[k] * float(self.hw[i, j])
            J[i][j] += d
            if i != j:
                J[j][i] += d
        return flint.arb_mat(J)

    def _unit(self, k):
        """``dJ/du_k`` (arb_mat)."""
        import flint
        a, b = self.free[k]
        E = flint.arb_mat(3, 3)
        E[a, b] = float(self.hw[a, b])
        if a != b:
            E[b, a] = float(self.hw[a, b])
        return E

    def _generator(self, u, direction=None, split=True):
        """``h X(u)`` (15x15; with ``E`` in place of ``B`` if ``split``) and, for a box
        coordinate ``direction``, ``h dX/du``."""
        import flint
        J = self._inertia(u)
        Ji = J.inv()
        jv = [J[i, j] for i, j in self.order]
        lower = pa.arb_matrix(self.lower0)
        for k in range(6):
            lower += pa.arb_matrix(self.coef[k]) * jv[k]
        h, w = flint.arb(self.h), flint.arb(self.w)
        s = self.scale
        X = flint.arb_mat(15, 15)
        A_low = Ji * lower
        for i in range(3):
            X[i, 3 + i] = h * float(s[i] / s[3 + i])
            for j in range(6):
                X[3 + i, j] = h * A_low[i, j] * float(s[3 + i] / s[j])
            for j in range(3):
                b = (1 if i == j else 0) if split else Ji[i, j]
                X[3 + i, 6 + j] = h * b * float(s[3 + i])
                X[3 + i, 9 + j] = h * b * float(s[3 + i])
            X[9 + i, 12 + i] = -h * w
            X[12 + i, 9 + i] = h * w
        if direction is None:
            return X, None
        dJ = self._unit(direction)
        dJi = -(Ji * dJ * Ji)
        k = self.order.index(self.free[direction])
        dA = dJi * lower + Ji * (pa.arb_matrix(self.coef[k]) * float(self.hw[self.free[direction]]))
        D = flint.arb_mat(15, 15)
        for i in range(3):
            for j in range(6):
                D[3 + i, j] = h * dA[i, j] * float(s[3 + i] / s[j])
            if not split:
                for j in range(3):
                    D[3 + i, 6 + j] = h * dJi[i, j] * float(s[3 + i])
                    D[3 + i, 9 + j] = h * dJi[i, j] * float(s[3 + i])
        return X, D

    @staticmethod
    def _top(E, col0):
        """The 6x15 block ``[Phi P0 Pc Ps]`` of an exponential (columns from ``col0``)."""
        import flint
        Z = flint.arb_mat(6, 15)
        for i in range(6):
            for j in range(15):
                v = E[i, col0 + j]
                Z[i, j] = -v if j >= 12 else v
        return Z

    @staticmethod
    def _balls(center, radius):
        import flint
        return [flint.arb(float(c), float(r)) for c, r in zip(center, radius)]

    def point(self, center):
        """``(Z0, q)``: floats and entrywise radii enclosing ``[Phi P]`` at the box point."""
        with pa.precision():
            X, _ = self._generator(self._balls(center, np.zeros(len(center))), split=False)
            Z = self._top(X.exp(), 0)
            Z0, _ = pa.arb_mid_rad(Z)
            return Z0, pa.arb_abs_upper(Z, Z0)

    def taylor(self, center, radius):
        """``(Zh0, Zh1 (p, 6, 15), q)``: ``|Zh(u) - Zh0 - sum_i delta_i Zh1_i| <= q`` for every
        ``u = center + radius * delta`` of the sub-box."""
        import flint
        center, radius = np.asarray(center, dtype=float), np.asarray(radius, dtype=float)
        p = len(center)
        Z1 = np.zeros((p, 6, 15))
        with pa.precision():
            uc, ub = self._balls(center, np.zeros(p)), self._balls(center, radius)
            X, _ = self._generator(uc)
            Zc = self._top(X.exp(), 0)
            Z0, _ = pa.arb_mid_rad(Zc)
            q = pa.arb_abs_upper(Zc, Z0)
            for i in range(p):
                ri = flint.arb(float(radius[i]))
                Xc, Dc = self._generator(uc, i)
                Z1[i], _ = pa.arb_mid_rad(self._top(_block_exp(Xc, Dc), 15) * ri)
                Xb, Db = self._generator(ub, i)
                q = q + pa.arb_abs_upper(self._top(_block_exp(Xb, Db), 15) * ri, Z1[i])
        return Z0, Z1, pa.up(q)

    def inverse(self, center, radius):
        """``(K0, K1 (p, 3, 3), K2 (P2, 3, 3), rho3)``: ``J(u)^-1 = K0 + sum_i delta_i K1_i +
        sum_{i<=l} delta_i delta_l K2_il + R3`` with ``|R3| <= rho3`` on the sub-box, from
        ``J^-1 = Jc^-1 (I - X + X^2 - X^3 (I + X)^-1)``, ``X = (J - Jc) Jc^-1``."""
        import flint
        center, radius = np.asarray(center, dtype=float), np.asarray(radius, dtype=float)
        p = len(center)
        pairs = pa.monomial_pairs(p)
        with pa.precision():
            Jc = self._inertia(self._balls(center, np.zeros(p)))
            Ki = Jc.inv()
            D = [self._unit(i) * flint.arb(float(radius[i])) for i in range(p)]
            K1 = [-(Ki * Di * Ki) for Di in D]
            K2 = []
            for i, l in pairs:
                t = Ki * D[i] * Ki * D[l] * Ki
                K2.append(t if i == l else t + Ki * D[l] * Ki * D[i] * Ki)
            dJ = self._inertia(self._balls(center, radius)) - Jc
            X = dJ * Ki
            eye = flint.arb_mat(3, 3)
            for i in range(3):
                eye[i, i] = 1
            R3 = -(Ki * X * X * X * (eye + X).inv())
            K0, _ = pa.arb_mid_rad(Ki)
            rho = pa.arb_abs_upper(R3) + pa.arb_abs_upper(Ki, K0)
            K1m = np.zeros((p, 3, 3))
            K2m = np.zeros((len(pairs), 3, 3))
            for i, M in enumerate(K1):
                K1m[i], _ = pa.arb_mid_rad(M)
                rho = rho + pa.arb_abs_upper(M, K1m[i])
            for k, M in enumerate(K2):
                K2m[k], _ = pa.arb_mid_rad(M)
                rho = rho + pa.arb_abs_upper(M, K2m[k])
        return K0, K1m, K2m, pa.up(rho)


def _block_exp(X, D):
    """``exp([[X, D], [0, X]])`` (ball matrix)."""
    import flint
    n = X.nrows()
    B = flint.arb_mat(2 * n, 2 * n)
    for i in range(n):
        for j in range(n):
            B[i, j] = X[i, j]
            B[n + i, n + j] = X[i, j]
            B[i, n + j] = D[i, j]
    return B.exp()


class SatelliteFamily:
    """The sampled-data loop of a mission and design as a family over the inertia box.

    States are scaled by :data:`STATE_SCALE` (``x_hat = S x``; powers of two, exact): the
    step maps are ``S F_k S^-1`` and the Lyapunov matrices are those of ``x_hat`` (in the
    model's coordinates ``P = S P_hat S``).
    """

    factored = True

    def __init__(self, mission, design, sample_time_s):
        box = mission.spacecraft.inertia_box
        self.mission, self.design, self.box = mission, design, box
        self.loop = PeriodicLoop(mission, design, inertias=box.center_kgm2)
        if self.loop.integral:
            raise InputError(f"design: the proof covers static state feedback (6 states); this "
                             f"design feeds back the integrals of {list(self.loop.integral)}: "
                             "certify it with rm.certify (vertices, samples, search)", "design")
        self.loop.require_periodic_field("Proofs over the box")
        if self.loop.cross_track_gains is not None and np.any(self.loop.cross_track(0.0) != 0):
            raise InputError(
                f"design: its cross-track corrections act in this field (offset "
                f"{float(self.loop.cross_track(0.0)):.3g}: the field's inclination is not the "
                f"design's reference {self.loop.cross_track_xi_deg:g} deg); the proof covers the "
                "phase gains alone: prove it in the reference field, or certify it with rm.certify",
                "design")
        if not hasattr(self.loop.field, "harmonics"):
            raise InputError("field: the proof needs the exact sampled-data maps of a field with "
                             "harmonics (the mission's dipole field)", "field")
        self.sample_time_s = float(sample_time_s)
        self.n_steps = self.loop.sample_count(self.sample_time_s)
        self.n_params, self.dim = box.n_params, 6
        if self.n_params < 1:
            raise InputError("spacecraft.inertia_box: the box has no uncertain entry; use "
                             "rm.certify for a single inertia", "spacecraft.inertia_box")
        _, _, C = self.loop.zoh_parts(self.sample_time_s)
        S = STATE_SCALE
        self.C = np.ascontiguousarray(C / S[None, None, :])               # (N, 9, 6), exact
        self.G = np.ascontiguousarray(np.concatenate(
            [np.broadcast_to(np.eye(6), (self.n_steps, 6, 6)), self.C], axis=1))
        w = self.loop.field.harmonics(np.zeros(1))[0]
        lower0, coef, _ = _affine_basis(mission.orbit.rate_rad_s)
        self.h = self.loop.period_s / self.n_steps
        self.enc = SatelliteEnclosure(lower0=lower0, coef=coef, h=self.h, w=w,
                                         center_J=box.center_kgm2, halfwidth=box.halfwidth_kgm2,
                                         free_entries=box.free_entries, scale=S)
        dig = hashlib.sha256()
        for a in (self.G, lower0, coef, np.array([self.h, w]), box.center_kgm2,
                  box.halfwidth_kgm2, S):
            dig.update(np.ascontiguousarray(a, dtype=float).tobytes())
        self.digest = dig.hexdigest()

    def points(self, U) -> np.ndarray:
        """Float step maps (n, N, 6, 6) (scaled states) at unit-box points."""
        U = np.atleast_2d(np.asarray(U, dtype=float))
        S = STATE_SCALE
        per = max(1, int(_MAX_POINT_BYTES // (self.n_steps * 36 * 8)))
        out = []
        for lo in range(0, len(U), per):
            loop = self.loop.with_inertias(self.box.from_unit(U[lo:lo + per]))
            F = loop.zoh_factors(self.sample_time_s)
            out.append(F * S[None, None, :, None] / S[None, None, None, :])
        return np.concatenate(out)

    def leaf(self, center, radius) -> pa.LeafData:
        Z0, Z1, q = self.enc.taylor(center, radius)
        K0, K1, K2, rho3 = self.enc.inverse(center, radius)
        return pa.LeafData(Z0=Z0, Z1=Z1, q=q, K0=K0, K1=K1, K2=K2, rho3=rho3, C=self.C)

    def point_leaf(self, center) -> pa.LeafData:
        Z0, q = self.enc.point(center)
        return pa.LeafData(Z0=Z0, Z1=np.zeros((0, 6, 15)), q=q, G=self.G)

    def describe_point(self, u) -> dict:
        return {"inertia_kgm2": self.box.from_unit(np.asarray(u, dtype=float)).tolist()}

    def describe(self) -> dict:
        return {"kind": "satellite", "mission": self.mission.name,
                "mission_digest": self.mission.digest(), "design": self.design_dict(),
                "sample_time_s": self.sample_time_s, "samples_per_orbit": self.n_steps,
                "sample_interval_s": self.h, "free_entries": [list(e) for e in self.box.free_entries],
                "state_scale": STATE_SCALE.tolist(), "data_digest": self.digest}

    def design_dict(self) -> dict:
        K = np.asarray(self.loop.gains)
        return {"K": K.tolist(), "q": self.loop.q.tolist(), "gain_input": self.loop.gain_input,
                "schedule": self.loop.schedule, "label": self.loop.label,
                **({} if self.loop.mirror_xi_deg is None else {
                    "mirror_xi_deg": self.loop.mirror_xi_deg,
                    "mirrored": bool(np.any(self.loop.mirrored(0.0)))})}


def _lumped(F, bounds):
    """Lumped products (n, G, d, d) of step maps (n, N, d, d)."""
    n, d = F.shape[0], F.shape[-1]
    out = np.empty((n, len(bounds) - 1, d, d))
    for j in range(len(bounds) - 1):
        X = np.broadcast_to(np.eye(d), (n, d, d)).copy()
        for k in range(bounds[j], bounds[j + 1]):
            X = F[:, k] @ X
        out[:, j] = X
    return out


SDP_CONDITIONING = (0.05, 0.2, 0.5)      # candidate Q >= mu I / n of the weight SDP
PROBE_RADII = (0.5, 0.25, 0.125)


def _choose_weight(family, F_pts, bounds, lump):
    """The weight of the Lyapunov sequence: the identity or an SDP solution (one per
    conditioning bound ``mu``), whichever gives the smallest rigorous bound on a centred probe
    sub-box (the SDP's contraction at the design points alone favours ill-conditioned weights,
    whose metric inflates the Taylor-model remainders)."""
    from ..design.lmi_solver_proof import lyapunov_weight, symmetric_basis
    Pb = core.periodic_lyapunov(F_pts[0], symmetric_basis(6))[:, bounds]
    maps = _lumped(F_pts, bounds)
    cands = [("identity", np.eye(6), None)]
    runs = []
    for mu in SDP_CONDITIONING:
        res = lyapunov_weight(Pb, maps, mu=mu)
        runs.append({"mu": mu, **{k: v for k, v in res.items() if k != "weight"}})
        if res["weight"] is not None and res["verified"]:
            cands.append((f"sdp mu={mu}", res["weight"], res["gamma_numpy"]))
    probes = []
    best = None
    for r in PROBE_RADII:
        vals = [core.probe_bound(family, Q, lump, r) for _, Q, _ in cands]
        probes.append({"radius": r, "bounds": dict(zip([c[0] for c in cands], vals))})
        k = int(np.nanargmin(np.where(np.isfinite(vals), vals, np.inf)))
        best = k
        if vals[k] < 1:
            break
    info = {"runs": runs, "probes": probes, "chosen": cands[best][0],
            "design_contraction": cands[best][2]}
    return cands[best][1], info


def prove(mission, design, *, sample_time_s=None, lump=None, max_subboxes: int = 2000,
          time_limit_s: float = 1200.0, progress: bool = False, seed: int = 0,
          samples: int = 16, sdp: bool = True):
    """Prove the sampled-data loop stable for every inertia of the mission's inertia box.

    Parameters
    ----------
    mission : Mission or str
    design : Design, array_like or PeriodicLoop
        The gain (as for :func:`robustmag.certify`).
    sample_time_s : float, optional
        Controller sample time [s]; default the mission's. ``N_s = round(T / Ts)`` samples.
    lump : int, optional
        Samples per lump of the Lyapunov sequence (default: the whole orbit, one lump; see
        ``docs/proof.md`` for why that is the least conservative choice).
    max_subboxes : int
        Sub-boxes checked at most by the branch and bound.
    time_limit_s : float
        Wall-time budget [s] (the sub-box under check is finished).
    progress : bool
        tqdm progress bar.
    seed, samples : int
        Random design inertias (with the centre and the vertices) for the SDP and the
        counterexample scan.
    sdp : bool
        Choose the Lyapunov weight by the SDP (else the identity weight of the scaled state).

    Returns
    -------
    robustmag.certify.proof.Proof
        ``verdict`` ("proven", "refuted", "open"), ``proven_fraction``, ``subboxes``,
        ``seconds``, ``lyapunov`` (the sequence for the scaled state, ``info["state_scale"]``),
        ``lump``; ``save(path)`` writes the artefact for :func:`check_proof`.
    """
    import time
    t0 = time.perf_counter()
    m = mission if isinstance(mission, Mission) else load_mission(mission)
    ts = m.controller.sample_time_s if sample_time_s is None else sample_time_s
    ts = validate.number(ts, "sample_time_s", positive=True, unit="s")
    validate.count(samples, "samples")
    validate.count(seed, "seed")
    validate.boolean(sdp, "sdp")
    family = SatelliteFamily(m, design, ts)
    bounds = core.lump_bounds(family.n_steps, lump)
    U = core.design_points(family.n_params, samples, seed)
    F_pts = family.points(U)
    info = {"system": family.describe(), "sdp": None}
    weight = np.eye(6)                                  # identity of the scaled state
    rho_pts = core._float_rho(F_pts)
    if sdp and np.all(rho_pts < 1):
        weight, info["sdp"] = _choose_weight(family, F_pts, bounds, lump)
    info["setup_seconds"] = time.perf_counter() - t0
    left = max(1.0, float(time_limit_s) - info["setup_seconds"]) \
        if np.isfinite(time_limit_s) else time_limit_s
    proof = core.prove_family(family, weight=weight, lump=lump, design_pts=U, design_maps=F_pts,
                              max_subboxes=max_subboxes, time_limit_s=left, progress=progress,
                              info=info, describe=family.describe_point)
    proof.seconds = time.perf_counter() - t0
    return proof


def check_proof(path, *, mission=None, design=None, maps_fn=None, jac_fn=None):
    """Re-run only the rigorous verification of a saved proof artefact.

    The stored Lyapunov sequence, weight, lump length and sub-boxes are re-checked (nothing is
    searched, no SDP is solved); a changed Lyapunov sequence, a changed loop or a sub-box
    list that does not cover the box is refused (verdict not ``"proven"``).

    Parameters
    ----------
    path : str or Path
        The artefact written by ``Proof.save``.
    mission, design : optional
        For a satellite proof: default the stored mission (a shipped mission's name) and the
        stored gain; the loop they give must be the stored one (data digest).
    maps_fn, jac_fn : callable, optional
        For a proof of :func:`robustmag.certify.proof.prove_periodic_family`: the family.

    Returns
    -------
    robustmag.certify.proof.ProofCheck
        ``verdict`` ("proven", "refuted", "open"), ``proven_fraction``, ``failed``, ``message``.
    """
    data = core.read_artefact(path)
    system = (data.get("info") or {}).get("system") or {}
    if system.get("kind") == "generic":
        if maps_fn is None:
            raise InputError("maps_fn: a proof of prove_periodic_family needs its maps_fn (and "
                             "jac_fn) to be re-checked", "maps_fn")
        family = core.ArbFamily(maps_fn, int(system.get("n_params", 0)), jac_fn)
        return core.verify_artefact(data, family)
    if system.get("kind") != "satellite":
        raise InputError("proof artefact: unknown system kind", "path")
    m = mission if mission is not None else load_mission(system["mission"])
    if not isinstance(m, Mission):
        m = load_mission(m)
    if design is None:
        d = system["design"]
        design = PeriodicLoop(m, np.array(d["K"]), q=d["q"], gain_input=d["gain_input"],
                              schedule=d["schedule"])
    family = SatelliteFamily(m, design, float(system["sample_time_s"]))
    if family.digest != system.get("data_digest"):
        return core.ProofCheck("open", 0.0, ["loop"], 0.0,
                               "the loop (mission, design or sample time) differs from the proof's")
    return core.verify_artefact(data, family)
