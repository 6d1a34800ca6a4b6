"""One smoothing stage of the minimax tunings: L-BFGS-B (scipy) on a jitted objective and
gradient, kept in the finite range: a trial step where the internal model's response overflows
is seen by the line search as a worse value, so that it backs off (:func:`_lbfgs`)."""

from __future__ import annotations

import math

import numpy as np

from ..errors import InputError

#: What the optimiser sees of a non-finite objective before any finite one (the objectives are
#: logs of p-norms of ratios, O(1)): far above any finite one.
_NONFINITE = 1e10


def _lbfgs(value_and_grad, jnp, P, iters, bar, failure):
    """One smoothing stage: L-BFGS-B from ``P`` for ``iters`` iterations (``bar`` ticked per
    iteration); InputError ``failure`` if it leaves the finite range."""
    from scipy.optimize import minimize

    best, seen = [None], {}

    def fun(x):
        v, g = value_and_grad(jnp.asarray(x))
        v, g = float(v), np.asarray(g, dtype=float)
        finite = math.isfinite(v) and bool(np.all(np.isfinite(g)))
        seen[np.asarray(x, dtype=float).tobytes()] = v if finite else math.nan
        if not finite:
            # a trial step out of the finite range (the internal model's response overflows):
            # the best value so far + 1 with no slope, so that the line search backs off
            # (about a third of the step) instead of stopping on the non-finite number
            return (_NONFINITE if best[0] is None else best[0] + 1.0), np.zeros_like(g)
        best[0] = v if best[0] is None else min(best[0], v)
        return v, g
    res = minimize(fun, P, jac=True, method="L-BFGS-B", options={"maxiter": iters},
                   callback=(lambda _x: bar.update(1)) if bar is not None else None)
    if not np.all(np.isfinite(res.x)):
        raise InputError(failure, "design")
    # the objective at the returned point itself (after a failed line search L-BFGS-B can
    # report the value of another trial, here perhaps a stand-in for a non-finite one)
    res.fun = seen.get(np.asarray(res.x, dtype=float).tobytes(), res.fun)
    if not math.isfinite(res.fun) or not res.fun < _NONFINITE:
        import warnings
        warnings.warn(f"minimax tuning: the stage ended on a non-finite objective after "
                      f"{res.nit} iterations (L-BFGS-B: {res.message}); the gain is its last "
                      "iterate: check its metrics, or start from a better-conditioned design",
                      RuntimeWarning, stacklevel=3)
    return res
