"""Closed forms and reference solutions the tests compare against (independent of the package)."""

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq


def hencky_coefficient(nu):
    """K of w0 / a = K (p a / (E t))^(1/3) of a clamped circular membrane (Hencky), by shooting on
    the axisymmetric Foeppl membrane equations (a = E t = p = 1): r s'' + 3 s' + r / (8 s^2) = 0
    for s = N_r, s'(0) = 0, (1 - nu) s(1) + s'(1) = 0 (no radial displacement at the rim),
    w' = -r / (2 s)."""

    def shoot(s0):
        r0, c = 1e-6, -1.0 / (32 * s0 ** 2)
        return solve_ivp(lambda r, y: [y[1], (-3 * y[1] - r / (8 * y[0] ** 2)) / r], (r0, 1.0),
                         [s0 + c * r0 ** 2 / 2, c * r0], rtol=1e-11, atol=1e-13, dense_output=True)

    s0 = brentq(lambda s0: (1 - nu) * shoot(s0).y[0, -1] + shoot(s0).y[1, -1], 0.05, 2.0, xtol=1e-14)
    r = np.linspace(1e-6, 1.0, 20001)
    return float(np.trapezoid(r / (2 * shoot(s0).sol(r)[0]), r))
