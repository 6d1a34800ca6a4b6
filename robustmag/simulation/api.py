"""``rm.simulate``: one entry point for the linear and the nonlinear simulation."""

from __future__ import annotations

from .. import validate

SIM_MODELS = ("linear", "nonlinear")


def simulate(mission, design, orbits: float = 10.0, residual_dipole_Am2=None, model: str = "linear",
             **options):
    """Simulate a design on a mission.

    Parameters
    ----------
    mission : Mission or str
    design : Design, PeriodicLoop or array_like (3, 6) / (N, 3, 6)
        Constant or periodic gain, torque or dipole input.
    orbits : float
        Duration [orbits].
    residual_dipole_Am2 : None, float or array_like (3,)
        Residual dipole [A m^2], body axes: None (default) -> the mission's
        (``spacecraft.residual_dipole_Am2``), a number -> on every axis (0 switches it off), or
        three numbers. The same meaning for both models.
    model : {"linear", "nonlinear"}
        ``"linear"``: the linear periodic loop (:func:`~robustmag.simulation.linear.simulate_linear`);
        ``"nonlinear"``: the quaternion rigid-body model with the sampled, saturating controller
        (:func:`~robustmag.simulation.nonlinear.simulate_nonlinear`).
    **options
        Passed to the chosen simulator (``x0``, ``inertia``, ...), among them for both models
        ``field`` (any field object in orbit axes, e.g. an IGRF field along the real orbit;
        default the mission's dipole), ``t0_s`` (start [s] from the field's epoch) and
        ``tumble_deg`` (tumble threshold [deg]); see ``docs/simulation.md``.

    Returns
    -------
    SimulationResult
    """
    model = validate.choice(model, SIM_MODELS, "model")
    if model == "linear":
        from .linear import simulate_linear
        return simulate_linear(mission, design, orbits=orbits, residual_dipole_Am2=residual_dipole_Am2,
                               **options)
    from .nonlinear import simulate_nonlinear
    return simulate_nonlinear(mission, design, orbits=orbits, residual_dipole_Am2=residual_dipole_Am2,
                              **options)
