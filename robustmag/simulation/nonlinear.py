"""Nonlinear simulation: rigid body with quaternion attitude and the sampled magnetic controller.

The model is split over three modules:

* :mod:`robustmag.simulation.rigid_body`: the plant (quaternion kinematics, Euler's equations,
  gravity gradient, the field rotated by the actual attitude, the residual dipole and the
  aerodynamic torque) and the attitude helpers re-exported here;
* :mod:`robustmag.simulation.kernels`: the sampled controller (constant or periodic gains,
  torque or dipole input, zero-order hold of the dipole, saturation, measurement noise) and the
  two RK4 engines (numba kernel and its numpy twin, equal to rounding);
* this module: :func:`simulate_nonlinear`, which validates the inputs, builds the time grids,
  tabulates the field on the RK4 nodes (any field object, see
  :mod:`robustmag.simulation.fields`), builds the histories and computes the metrics.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .. import validate
from ..errors import InputError
from ..mission import check_inertia, load_mission
from ..model.loop import PeriodicLoop, residual_dipole
from .fields import describe, is_periodic, resolve_field, start_offset, tabulate
from .kernels import SATURATION_REL_TOL, numba, run_numba, run_numpy  # noqa: F401
from .result import TUMBLE_DEG, SimulationResult, check_tumble_deg
from .rigid_body import (GIMBAL_COS2_FLOOR, NonlinearPlant, _euler_state,  # noqa: F401
                         dcm_from_quaternion, euler_state_from_quaternion, quaternion_from_euler,
                         state_from_euler)

__all__ = ["ENGINES", "NonlinearPlant", "check_inertia_batch", "dcm_from_quaternion",
           "euler_state_from_quaternion", "quaternion_from_euler", "simulate_nonlinear",
           "state_from_euler"]

#: Metrics window (last orbits) -- the same as :meth:`SimulationResult.from_histories`.
WINDOW_ORBITS = 2.0
SIM_OUTPUT_DEFAULT = 400
ENGINES = ("auto", "numba", "numpy")


def check_inertia_batch(inertia, default) -> np.ndarray:
    """Validate an inertia (3, 3) or a batch (n, 3, 3) [kg m^2]; None gives ``default``."""
    if inertia is None:
        return np.asarray(default, dtype=float)
    try:
        J = np.asarray(inertia, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"inertia: expected numbers of shape (3, 3) or (n, 3, 3), got {inertia!r}",
                         "inertia") from None
    if J.ndim == 2 and J.shape == (3, 3):
        return np.array(check_inertia(J, "inertia"))
    if J.ndim == 3 and J.shape[1:] == (3, 3) and J.shape[0] >= 1:
        for k in range(J.shape[0]):
            check_inertia(J[k], f"inertia[{k}]")
        return J.copy()
    raise InputError(f"inertia: expected shape (3, 3) or (n, 3, 3) with n >= 1, got {J.shape}",
                     "inertia")


def _grid_options(mission, sample_time_s, substeps, output_per_orbit):
    """Validated ``(Ts [s], substeps, output_per_orbit)``."""
    substeps = validate.count(substeps, "substeps", 1)
    output_per_orbit = validate.count(output_per_orbit, "output_per_orbit", 1)
    Ts = mission.controller.sample_time_s if sample_time_s is None else sample_time_s
    Ts = validate.number(Ts, "sample_time_s", positive=True, unit="s")
    period = mission.orbit.period_s
    if Ts > period / 20:
        raise InputError(f"sample_time_s: {Ts} s is not small against the orbit period "
                         f"({period:.1f} s); use at most period/20", "sample_time_s")
    return Ts, substeps, output_per_orbit


def _grids(period, orbits, output_per_orbit, Ts, substeps):
    """Time grids [s from the start]: output j at ``t = j T / N_out``; RK4 step i on
    ``[i h, (i + 1) h]`` with its nodes ``2i, 2i + 1, 2i + 2`` at ``k h / 2``."""
    n_int = max(1, int(round(orbits * output_per_orbit)))
    t_out = np.arange(n_int + 1) * (period / output_per_orbit)
    h = Ts / substeps
    out_step = np.floor(t_out / h + 1e-9).astype(np.int64)
    out_theta = np.clip(t_out / h - out_step, 0.0, 1.0)
    n_steps = int(out_step[-1]) + 1
    n_samples = len(range(0, n_steps, substeps))
    t_nodes = np.arange(2 * n_steps + 1) * (h / 2)
    return t_out, h, out_step, out_theta, n_steps, n_samples, t_nodes


def _from_epoch(t, t0: float):
    """Times from the start -> from the field's epoch (unchanged arrays when t0 = 0)."""
    return t + t0 if t0 != 0.0 else t


def field_times(mission, design, *, orbits: float, t0_s: float = 0.0,
                sample_time_s: float | None = None, substeps: int = 1,
                output_per_orbit: int = SIM_OUTPUT_DEFAULT, **_other) -> list:
    """The time arrays [s from the field's epoch] at which :func:`simulate_nonlinear` evaluates
    a field with these options (the RK4 nodes, then the outputs): a Monte Carlo tabulates a
    field that cannot travel to dask workers on them. Other simulator options are ignored."""
    mission = load_mission(mission)
    Ts, substeps, output_per_orbit = _grid_options(mission, sample_time_s, substeps,
                                                   output_per_orbit)
    t0 = start_offset(t0_s)
    g = _grids(mission.orbit.period_s, validate.number(orbits, "orbits", positive=True),
               output_per_orbit, Ts, substeps)
    return [_from_epoch(g[6], t0), _from_epoch(g[0], t0)]


def with_field(mission, loop: PeriodicLoop, field) -> PeriodicLoop:
    """``loop`` on the simulation's field (the same object when it already is the loop's)."""
    if field is loop.field:
        return loop
    return PeriodicLoop(mission, loop, field=field, inertias=loop.inertias,
                        residual_dipole_Am2=loop.residual_dipole_Am2,
                        holding_torque=loop.include_holding_torque)._labelled(loop.label)


def _sample_gains(loop, t_samples) -> dict:
    """The kernels' gains ``K`` and the index ``phase`` of each sample's gain: the phase gains
    and their phases; with cross-track corrections, each sample's own gain."""
    if loop.cross_track_gains is None:
        return {"K": np.asarray(loop.gains, dtype=float),
                "phase": loop.phase_index(t_samples).astype(np.int64)}
    return {"K": np.ascontiguousarray(loop.gain(t_samples), dtype=float),
            "phase": np.arange(len(t_samples), dtype=np.int64)}


def simulate_nonlinear(mission, design, *, orbits: float = 10.0, residual_dipole_Am2=None, x0=None,
                       inertia=None, sample_time_s: float | None = None, substeps: int = 1,
                       output_per_orbit: int = SIM_OUTPUT_DEFAULT, aero: bool | None = None,
                       saturation: bool = True, gravity_gradient: bool = True,
                       attitude_noise_rad: float = 0.0, rate_noise_rad_s: float = 0.0,
                       field_noise_T: float = 0.0, noise_seed: int = 0,
                       engine: str = "auto", field=None, t0_s: float = 0.0,
                       tumble_deg: float = TUMBLE_DEG) -> SimulationResult:
    """Simulate the nonlinear rigid body under the sampled, saturating magnetic controller.

    Parameters
    ----------
    mission : Mission or str
        Mission (orbit, field, magnetorquers, drag data, controller sample time, x0).
    design : Design, PeriodicLoop or array_like (3, 6) / (N, 3, 6)
        The controller: constant or periodic gains (``design.gains`` (N, 3, 6), piecewise
        constant over N equal phases of the orbit from the ascending node; the sample at
        ``t_k`` uses the gain of phase ``floor(N t_k / T) mod N``), the projection weights ``q``
        and ``gain_input``: ``"torque"`` for the ideal torque ``T_mi = -K x`` [N m/rad,
        N m s/rad] through the weighted projection, ``"dipole"`` for the dipole ``m = -K x``
        [A m^2/rad, A m^2 s/rad] directly (see :class:`~robustmag.model.loop.PeriodicLoop`).
    orbits : float
        Duration [orbits] (> 0); ``orbits * output_per_orbit`` is rounded to an integer.
    residual_dipole_Am2 : None, float or array_like (3,)
        Residual dipole m0 [A m^2], body axes: None (default) -> the mission's
        (``spacecraft.residual_dipole_Am2``), a number -> on every axis (0 switches it off), or
        three numbers; the same meaning as in
        :func:`~robustmag.simulation.linear.simulate_linear`.
    x0 : array_like (6,), optional
        Initial roll, pitch, yaw relative to LORF [rad] and their rates [rad/s]; default the
        mission's. The pitch must be within +-90 deg (3-2-1 singularity).
    inertia : array_like (3, 3) or (n, 3, 3), optional
        True inertia(s) of the simulated satellite(s) [kg m^2]; default the mission's nominal
        inertia. A batch is integrated at once and returns batched histories (leading axis n).
    sample_time_s : float, optional
        Controller sample time Ts [s] (zero-order hold of the dipole); default the mission's
        ``controller.sample_time_s``; at most period/20.
    substeps : int
        RK4 steps per sample interval (1 is enough at Ts = 1 s for GOCE: the fastest closed-loop
        mode has a time constant of about 200 s; halving the step changes the angles by less
        than 1e-9 rad, tested).
    output_per_orbit : int
        Stored output samples per orbit (uniform grid, the t = 0 state included).
    aero : bool, optional
        Aerodynamic torque. None (default): on when the mission's air density and
        centre-of-pressure offset give a non-zero torque; True: on (raises if the mission's data
        make it identically zero); False: off.
    saturation : bool
        Saturate the dipole at ``mission.magnetorquers.m_max_Am2`` (mode ``saturation``).
    gravity_gradient : bool
        Include the gravity-gradient torque (switch off only for studies of the model).
    attitude_noise_rad, rate_noise_rad_s, field_noise_T : float
        Standard deviations of white Gaussian measurement noise added at every sample to the
        measured Euler angles [rad], their rates [rad/s] and the body field [T]; default 0
        (the controller measures the true state).
    noise_seed : int
        Seed of the noise generator (used only when some noise is non-zero). The noise of
        satellite k depends only on (seed, k, sample index): the engines give the same numbers.
    engine : {"auto", "numba", "numpy"}
        ``"numba"``: compiled kernel, the batch split over the cores (the first call compiles,
        in about 10 s, then the code is cached on disk); ``"numpy"``: the same scheme vectorised
        over the batch in numpy (about 6 times slower for a 500-run batch, 100 times for a single
        run; the cross-check of the tests); ``"auto"``: numba when installed.

    Returns
    -------
    SimulationResult
        ``x`` (..., n_t, 6): 3-2-1 Euler angles of body relative to LORF [rad] and their rates,
        ``dipole_Am2``: commanded (held, saturated) dipole, ``control_torque_Nm``: ``m x b_body``,
        ``disturbance_torque_Nm``: ``m0 x b_body`` plus the aerodynamic torque. Batched when
        ``inertia`` is. The dipole metrics (``peak_dipole_Am2``, ``steady_dipole_Am2``,
        ``saturation_fraction``) are taken over EVERY controller sample, not only the stored
        outputs; the angle metrics come from the output grid as for the linear model.

    Notes
    -----
    See the module docstring for the model. At small angles the loop reduces to the linear
    periodic loop of :func:`~robustmag.simulation.linear.simulate_linear` (tested), including the
    constant torque that products of inertia cause at the LORF attitude (``docs/model.md``).
    """
    mission = load_mission(mission)
    orbits = validate.number(orbits, "orbits", positive=True, unit="orbits")
    loop = design if isinstance(design, PeriodicLoop) else PeriodicLoop(mission, design)
    field = resolve_field(mission, design, field)
    loop = with_field(mission, loop, field)
    t0 = start_offset(t0_s)
    tumble_deg = check_tumble_deg(tumble_deg)
    engine = validate.choice(engine, ENGINES, "engine")
    if engine == "numba" and numba is None:
        raise InputError("engine='numba' but numba is not installed; pip install numba or use "
                         "engine='numpy'", "engine")
    use_numba = numba is not None and engine != "numpy"
    Ts, substeps, output_per_orbit = _grid_options(mission, sample_time_s, substeps,
                                                   output_per_orbit)
    period, w0 = mission.orbit.period_s, mission.orbit.rate_rad_s
    if residual_dipole_Am2 is None and isinstance(design, PeriodicLoop):
        m0 = np.array(design.residual_dipole_Am2, dtype=float)
    else:
        m0 = residual_dipole(mission, residual_dipole_Am2)
    x0 = validate.finite_array(mission.x0 if x0 is None else x0, (6,), "x0")
    if abs(x0[1]) >= np.pi / 2:
        raise InputError(f"x0: pitch {x0[1]} rad is at or beyond the 3-2-1 singularity (+-pi/2)", "x0")
    J = check_inertia_batch(inertia, mission.spacecraft.inertia_kgm2)
    if not (aero is None or isinstance(aero, (bool, np.bool_))):
        raise InputError(f"aero: expected None, True or False, got {aero!r}", "aero")
    saturation = validate.boolean(saturation, "saturation")
    gravity_gradient = validate.boolean(gravity_gradient, "gravity_gradient")
    noise_sd = tuple(validate.number(v, n, nonnegative=True)
                     for v, n in ((attitude_noise_rad, "attitude_noise_rad"),
                                  (rate_noise_rad_s, "rate_noise_rad_s"), (field_noise_T, "field_noise_T")))
    noise_seed = validate.count(noise_seed, "noise_seed", 0)
    sc = mission.spacecraft
    cp = np.asarray(sc.cp_offset_m, dtype=float)
    drag_N = 0.5 * sc.air_density_kgm3 * sc.drag_coefficient * sc.drag_area_m2 \
        * mission.orbit.velocity_m_s ** 2
    aero_possible = drag_N > 0 and bool(np.any(cp != 0))
    if aero is True and not aero_possible:
        raise InputError("aero=True but the mission's aerodynamic torque is identically zero "
                         f"(air_density_kgm3={sc.air_density_kgm3}, cp_offset_m={cp.tolist()}); "
                         "give the mission a density and a centre-of-pressure offset", "aero")
    aero_on = aero_possible if aero is None else bool(aero)
    mt = mission.magnetorquers
    m_max = np.asarray(mt.m_max_Am2, dtype=float)
    sat_mode = 0 if not saturation else {"per_axis": 1, "norm": 2}[mt.saturation]

    t_out, h, out_step, out_theta, n_steps, n_samples, t_nodes = _grids(
        period, orbits, output_per_orbit, Ts, substeps)
    t_samples = _from_epoch(np.arange(n_samples) * Ts, t0)
    window_start = t_out[-1] - WINDOW_ORBITS * period - 1e-9 * period
    quat0, omega0 = state_from_euler(x0, w0)
    n = 1 if J.ndim == 2 else J.shape[0]
    S0 = np.broadcast_to(np.concatenate([quat0, omega0]), (n, 7)).copy()
    params = {
        "J": J, "w0": w0, "gg": 3.0 * w0 ** 2 if gravity_gradient else 0.0,
        "drag_N": drag_N if aero_on else 0.0, "cp": cp, "h": h, "substeps": substeps,
        "n_steps": n_steps, "out_step": out_step, "out_theta": out_theta,
        "bo": tabulate(field, _from_epoch(t_nodes, t0)),
        "m0": m0, "m_max": m_max, "sat_mode": sat_mode, **_sample_gains(loop, t_samples),
        "dipole_input": loop.gain_input == "dipole", "q": np.asarray(loop.q, dtype=float), "S0": S0,
        "iz": loop.integral_indices,
        "window_step": int(np.ceil(window_start / h - 1e-9)),
        "noise": any(noise_sd), "noise_sd": noise_sd, "noise_seed": noise_seed}
    with np.errstate(all="ignore"):
        states, dipoles, peak, steady, n_sat = (run_numba if use_numba else run_numpy)(params)

    # histories (batch first): angles and rates, torques
    with np.errstate(all="ignore"):
        C = dcm_from_quaternion(states[..., :4])                                 # (n, n_t, 3, 3)
        x = np.stack(_euler_state([[C[..., i, j] for j in range(3)] for i in range(3)],
                                  [states[..., 4 + i] for i in range(3)], w0), axis=-1)  # (n, n_t, 6)
        b_orbit = tabulate(field, _from_epoch(t_out, t0))
        b_body = np.einsum("ntij,tj->nti", C, b_orbit)
        torque = np.cross(dipoles, b_body)
        dist = np.cross(np.broadcast_to(m0, dipoles.shape), b_body)
        if aero_on:
            dist = dist + drag_N * np.cross(C[..., :, 0], cp)
    inputs = {"model": "nonlinear", "orbits": orbits, "residual_dipole_Am2": m0.tolist(),
              "x0": x0.tolist(), "sample_time_s": Ts, "substeps": substeps,
              "output_per_orbit": output_per_orbit, "aero": aero_on,
              "drag_force_N": drag_N if aero_on else 0.0, "cp_offset_m": cp.tolist(),
              "saturation": bool(saturation), "gravity_gradient": bool(gravity_gradient),
              "noise": {"attitude_rad": noise_sd[0], "rate_rad_s": noise_sd[1],
                        "field_T": noise_sd[2], "seed": noise_seed},
              "integrator": "rk4 (fixed step, dipole zero-order hold)",
              "engine": "numba" if use_numba else "numpy",
              "attitude": "quaternion of body relative to LORF, scalar first",
              "gain_phases": loop.phases, "gain_input": loop.gain_input,
              "integral": list(loop.integral), "design": getattr(design, "label", "custom"), "mission": mission.name,
              "mission_digest": mission.digest(), "t0_s": t0, "field": describe(field),
              "field_periodic": is_periodic(field), "tumble_deg": tumble_deg}
    res = SimulationResult.from_histories(
        t_out, x, dipoles, torque, dist, period_s=period, m_max_Am2=m_max, inputs=inputs,
        inertia_kgm2=J, window_orbits=WINDOW_ORBITS, t0_s=t0, tumble_deg=tumble_deg)
    res = dataclasses.replace(res, peak_dipole_Am2=peak, steady_dipole_Am2=steady,
                              saturation_fraction=n_sat / n_samples)
    return res if J.ndim == 3 else res.item(0)
