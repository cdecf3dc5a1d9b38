"""The Hertzian contact law of the paper (its equation 6), in UFL and in numpy.

B(g) = tau - C g           for g < 0 (penetration: a penalty),
B(g) = tau exp(-C g / tau) for g >= 0,
both branches meet at g = 0 with value tau and slope -C, so B is C^1 and Newton sees an
exact, continuous Jacobian. The pressure acts normal to each contact boundary, equal and
opposite on the pair.
"""

import numpy as np
import ufl


def hertz_pressure(g, tau, C):
    # max(g, 0) in the open branch: the compiled kernel evaluates both branches, and
    # exp(-C g / tau) overflows for g < 0 when tau is small (inf * 0 = NaN in the Jacobian)
    open_branch = tau * ufl.exp(-C * ufl.max_value(g, 0.0) / tau)
    return ufl.conditional(ufl.lt(g, 0), tau - C * g, open_branch)


def hertz_pressure_np(g, tau, C):
    """tau: a number or an array shaped like g (broadcast by numpy's own rules)."""
    g = np.asarray(g, dtype=float)
    open_side = tau * np.exp(-C * np.maximum(g, 0.0) / tau)
    return np.where(g < 0, tau - C * g, open_side)


def gap(gap0, d_mirror, d, N):
    """Normal gap between paired points: g = (X_m + d_m - X - d) . N, with gap0 = X_m - X."""
    return ufl.inner(gap0 + d_mirror - d, N)


def traction_residual(pressure, N, psi, ds):
    """+ B N . psi on the contact boundary (the traction -B N pushes the body back)."""
    return pressure * ufl.inner(N, psi) * ds
