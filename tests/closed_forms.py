"""Closed forms and reference solutions the tests compare against (independent of the package)."""

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq, least_squares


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


def hoop_curve(p, w, theta0, N0, length, n=400):
    """Section of a membrane strip carrying pressure p (along its normal) and a weight w per unit
    of arc length (Pa, N/m^2) by hoop action alone: N' = w sin(theta), N theta' = -(p - w cos(theta)),
    from (0, 0) with tangent angle theta0 and tension N0 (N/m) over the arc length ``length`` (m).
    Returns the (n, 2) points (y, z), m."""

    def rhs(s, u):
        return [np.cos(u[2]), np.sin(u[2]), -(p - w * np.cos(u[2])) / u[3], w * np.sin(u[2])]

    sol = solve_ivp(rhs, (0.0, length), [0.0, 0.0, theta0, N0], t_eval=np.linspace(0.0, length, n), rtol=1e-10,
                    atol=1e-12)
    return np.c_[sol.y[0], sol.y[1]]


def pressure_barrel(p, w, width=10.0, length=10.0, rise=3.0, n=10):
    """A barrel vault whose section is the hoop curve of pressure p with weight w (:func:`hoop_curve`)
    through (0, 0) and (width, 0) with the given rise: a membrane in uniaxial hoop tension forms it
    exactly. Quad grid of n x n faces, generators along x over ``length``; returns vertices (m),
    faces and the indices of the support vertices (the two long edges y = 0 and y = width)."""

    def miss(x):
        c = hoop_curve(p, w, *x, n=2001)
        return [c[-1, 0] - width, c[-1, 1], c[:, 1].max() - rise]

    x = least_squares(miss, [1.2, p * width / 2, 1.2 * width], x_scale=[1.0, p * width / 2, width], xtol=1e-14,
                      ftol=1e-14).x
    c = hoop_curve(p, w, *x, n=2001)
    s = np.r_[0.0, np.cumsum(np.linalg.norm(np.diff(c, axis=0), axis=1))]
    si = np.linspace(0.0, s[-1], n + 1)
    Y, Z = np.interp(si, s, c[:, 0]), np.interp(si, s, c[:, 1])
    Y[0], Y[-1], Z[0], Z[-1] = 0.0, width, 0.0, 0.0
    vertices = np.array([[xi, y, z] for xi in np.linspace(0.0, length, n + 1) for y, z in zip(Y, Z)])
    faces = [[i * (n + 1) + j, (i + 1) * (n + 1) + j, (i + 1) * (n + 1) + j + 1, i * (n + 1) + j + 1]
             for i in range(n) for j in range(n)]
    supports = [i * (n + 1) + j for i in range(n + 1) for j in (0, n)]
    return vertices, faces, supports
