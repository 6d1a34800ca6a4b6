import numpy as np

import robustmag as rm


def modulated_gain(lqr, phases: int, amplitude: float) -> rm.Design:
    """An orbit-phase-scheduled gain: the LQR gain modulated by +-amplitude over ``phases``."""
    k = np.arange(phases)
    K = lqr.K[None] * (1 + amplitude * np.sin(2 * np.pi * k / phases))[:, None, None]
    return rm.Design(K=K, q=lqr.q)
