"""``rm.simulate``: one entry point for the linear and the nonlinear simulation."""

from __future__ import annotations

from ..errors import InputError

SIM_MODELS = ("linear", "nonlinear")


def simulate(mission, design, orbits: float = 10.0, residual_dipole_Am2=None, model: str = "linear",
             **options):
    """Simulate a design on a mission.

    Parameters
    ----------
    mission : Mission or str
    design : Design
    orbits : float
        Duration [orbits].
    residual_dipole_Am2 : array_like (3,), optional
        Residual dipole [A m^2]; default none.
    model : {"linear", "nonlinear"}
        ``"linear"``: the linear periodic loop (:func:`~robustmag.simulation.linear.simulate_linear`);
        ``"nonlinear"``: the quaternion rigid-body model with the sampled, saturating controller.
    **options
        Passed to the chosen simulator (``x0``, ``inertia``, ...).

    Returns
    -------
    SimulationResult
    """
    if model == "linear":
        from .linear import simulate_linear
        return simulate_linear(mission, design, orbits=orbits, residual_dipole_Am2=residual_dipole_Am2,
                               **options)
    if model == "nonlinear":
        try:
            from .nonlinear import simulate_nonlinear
        except ImportError:
            raise InputError("model='nonlinear' is not available in this version", "model") from None
        return simulate_nonlinear(mission, design, orbits=orbits,
                                  residual_dipole_Am2=residual_dipole_Am2, **options)
    raise InputError(f"model: expected one of {SIM_MODELS}, got {model!r}", "model")
