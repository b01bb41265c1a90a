"""Validation of the tension-field (wrinkling) membrane against two classical analytic solutions.

1. Stein-Hedgepeth annulus (Stein & Hedgepeth 1961, NASA TN D-813): a flat annulus, inner
   radius a bonded to a rigid hub, outer radius b, uniform isotropic pretension T (N/m), hub
   turned by a torque M. With m = M / (2 pi a^2 T) the membrane stays taut for m <= 1; for
   m > 1 a wrinkled zone a < r < R forms. R / a is the root of the small-strain tension-field
   system derived in docs/validation_wrinkling.md, solved here for the same b / a and nu as
   the FEM; with b / a -> infinity and nu = 0.3 it gives R / a = 1.2281, 1.4452, 1.9045,
   2.3904 at m = 1.5, 2, 3, 4 (the values of issue 15, 1.22798, 1.44490, 1.90491, 2.39041,
   to three decimals; the largest difference is 3.6e-4 at m = 3).
2. Comer-Levy inflated cantilever tube (Comer & Levy 1963, AIAA J. 1(7)): a closed tube of
   radius R and length L under pressure p carries the axial membrane force p R / 2; a tip load
   P bends it, and the compressive side of the root section wrinkles when the root moment
   reaches p pi R^3 / 2; the moment approaches p pi R^3 (tip load p pi R^3 / L) as the
   wrinkled zone spreads round the section, and the tube cannot carry more.

SI units throughout: m, N, Pa.
"""

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import brentq, root

from compas_pneuform.fem.membrane import MembraneModel

NU = 0.3
ISSUE_M = (1.5, 2.0, 3.0, 4.0)
ISSUE_R = (1.22798, 1.44490, 1.90491, 2.39041)


# -- Stein-Hedgepeth: small-strain tension-field solution ---------------------------------------
def _wrinkled_radial_displacement(r, c, k, eps0):
    """Radial displacement u_r(r) (a = T = Y = 1) in the wrinkled zone, closed form.

    The tension rays are the straight lines r sin(phi) = c; the ray strain k / (c sqrt(r^2 - c^2))
    with a principal direction along the ray gives u_r' - u_r tan^2(phi) / r = eps1 cos(2 phi) /
    cos^2(phi), integrated from the hub, u_r(1) = eps0.
    """
    s, sa = r * r - c * c, 1.0 - c * c
    integral = 0.5 * k / c * (np.log(s / sa) + c * c / s - c * c / sa)
    return np.sqrt(s) / r * (eps0 / np.sqrt(sa) + integral)


def _wrinkled_radial_displacement_ode(r, c, k, eps0):
    """Same as :func:`_wrinkled_radial_displacement`, by numerical integration (independent check)."""

    def rhs(rho, u):
        tan2 = c * c / (rho * rho - c * c)
        eps1 = k / (c * np.sqrt(rho * rho - c * c))
        return [u[0] * tan2 / rho + eps1 * (1.0 - tan2)]

    sol = solve_ivp(rhs, (1.0, r), [eps0], rtol=1e-12, atol=1e-15)
    return sol.y[0, -1]


def stein_hedgepeth_radius(m, nu, b_over_a=np.inf, ode=False):
    """Outer radius R / a of the wrinkled zone of the Stein-Hedgepeth annulus (small strain).

    Parameters
    ----------
    m : float
        Torque ratio M / (2 pi a^2 T).
    nu : float
        Poisson's ratio.
    b_over_a : float
        Outer radius over hub radius; the outer rim is held at the radius of the uniform
        pretension (u_r(b) = T (1 - nu) b / Y), or the far field is T when infinite.
    ode : bool
        Integrate the wrinkled zone's radial displacement numerically instead of in closed form.

    Returns
    -------
    float
        R / a (1.0 for m <= 1: no wrinkled zone).
    """
    if m <= 1.0:
        return 1.0
    k, eps0 = m, 1.0 - nu  # units a = T = Y = 1: k = M / (2 pi), eps0 = T (1 - nu) / Y
    ur = _wrinkled_radial_displacement_ode if ode else _wrinkled_radial_displacement

    def equations(v):
        c, R = v
        s = R * R - c * c
        # wrinkled side at R: sigma_r = tau cot(phi), sigma_theta = tau tan(phi), tau = k / R^2;
        # the taut (Lame) side has the same sigma_r and, being on the verge of wrinkling,
        # sigma_r sigma_theta = tau^2, hence the same sigma_theta
        sr, st = k * np.sqrt(s) / (c * R**2), k * c / (R**2 * np.sqrt(s))
        A, B = (sr + st) / 2, R**2 * (sr - st) / 2  # sigma_r, theta = A +- B / r^2
        continuity = R * ((1 - nu) * A - (1 + nu) * B / R**2) - ur(R, c, k, eps0)
        if np.isinf(b_over_a):
            outer = A - 1.0
        else:
            outer = (1 - nu) * A - (1 + nu) * B / b_over_a**2 - (1 - nu)
        return [continuity, outer]

    sol = root(equations, [0.85, np.sqrt(m) * 1.02], method="hybr", options={"xtol": 1e-13})
    c, R = sol.x
    assert sol.success and 0.0 < c < 1.0 < R, sol
    assert np.max(np.abs(equations(sol.x))) < 1e-10
    return float(R)


def test_stein_hedgepeth_system_reproduces_the_issue_values():
    for m, expected in zip(ISSUE_M, ISSUE_R):
        R = stein_hedgepeth_radius(m, NU)
        assert abs(R - expected) < 5e-4, (m, R, expected)  # equal to three decimals
        assert R > np.sqrt(m) * 1.002  # the shortcut sqrt(M / (2 pi T)) is not the solution
        # the closed-form wrinkled-zone displacement against numerical integration
        assert stein_hedgepeth_radius(m, NU, ode=True) == pytest.approx(R, rel=1e-8)
        # a very large finite annulus tends to the infinite one
        assert stein_hedgepeth_radius(m, NU, b_over_a=1e5) == pytest.approx(R, rel=1e-8)
    # onset: R -> a sqrt(m) as m -> 1 (the taut solution wrinkles where tau = M / (2 pi r^2) > T)
    assert stein_hedgepeth_radius(1.001, NU) == pytest.approx(np.sqrt(1.001), rel=1e-5)


# -- Stein-Hedgepeth: FEM ------------------------------------------------------------------------
A_HUB, B_RIM = 1.0, 50.0  # m
E, H = 1e6, 1e-3  # Pa, m
PRESTRETCH = 1.0 + 1e-4  # small strain, as the analytic solution


def annulus_mesh(q, nth, seed=0):
    """Polar mesh of the annulus a <= r <= b: rings in geometric progression (ratio ~1 + q),
    nth vertices per ring (every other ring turned by half a step), interior vertices moved
    radially at random by up to 0.3 of the local ring spacing (so that no ring of faces lines up
    with the wrinkle boundary). Returns vertices, triangles, hub and rim vertex indices."""
    nr = int(np.ceil(np.log(B_RIM / A_HUB) / np.log(1 + q)))
    radii = A_HUB * (B_RIM / A_HUB) ** (np.arange(nr + 1) / nr)
    rng = np.random.default_rng(seed)
    pts, tris = [], []
    for i, r in enumerate(radii):
        t = 2 * np.pi * (np.arange(nth) + 0.5 * (i % 2)) / nth
        rr = np.full(nth, r)
        if 0 < i < nr:
            rr *= 1 + 0.3 * np.log(B_RIM / A_HUB) / nr * rng.uniform(-1, 1, nth)
        pts.append(np.c_[rr * np.cos(t), rr * np.sin(t), np.zeros(nth)])
    for i in range(nr):
        for j in range(nth):
            a0, a1 = i * nth + j, i * nth + (j + 1) % nth
            b0, b1 = a0 + nth, a1 + nth
            tris += [[a0, a1, b0], [a1, b1, b0]] if i % 2 == 0 else [[a0, a1, b1], [a0, b1, b0]]
    return np.vstack(pts), np.array(tris), np.arange(nth), np.arange(nr * nth, (nr + 1) * nth)


class AnnulusFEM:
    """The annulus pre-stretched uniformly (hub and rim held at PRESTRETCH times their rest
    radius: an exact uniform isotropic pretension T = E h / (1 - nu) (PRESTRETCH^2 - 1) / 2 per
    current length), then the hub turned rigidly by prescribed positions; the torque is read
    from the hub reactions. Out-of-plane displacements are held (a plane problem)."""

    def __init__(self, q, nth, seed=0):
        V, T, self.hub, self.rim = annulus_mesh(q, nth, seed)
        fixed_dofs = np.zeros((len(V), 3), bool)
        fixed_dofs[:, 2] = True
        self.model = MembraneModel(
            rest_vertices=V, triangles=T, fixed=np.r_[self.hub, self.rim], E=E, nu=NU, fixed_dofs=fixed_dofs, wrinkling=True
        )
        self.V, self.T = V, T
        self.tension = E * H / (1 - NU) * (PRESTRETCH**2 - 1) / 2
        self.x = PRESTRETCH * V
        area = 0.5 * np.linalg.norm(np.cross(V[T[:, 1]] - V[T[:, 0]], V[T[:, 2]] - V[T[:, 0]]), axis=1)
        self.area = area

    def turn(self, beta):
        """Solve with the hub turned by beta (rad); returns (m, result)."""
        c, s = np.cos(beta), np.sin(beta)
        hub = PRESTRETCH * self.V[self.hub] @ np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
        res = self.model.solve(thickness=H, x0=self.x, fixed_positions=np.r_[hub, PRESTRETCH * self.V[self.rim]], maxiter=100)
        self.x, self.beta = res.vertices, beta
        X, F = res.vertices[self.hub], res.reactions[self.hub]
        torque = abs(np.sum(X[:, 0] * F[:, 1] - X[:, 1] * F[:, 0]))
        return torque / (2 * np.pi * (PRESTRETCH * A_HUB) ** 2 * self.tension), res

    def solve_for(self, m_target):
        """Secant iteration on the hub rotation until m is reached to 1e-5; returns the result."""
        G = E * H / (2 * (1 + NU))
        torque = m_target * 2 * np.pi * (PRESTRETCH * A_HUB) ** 2 * self.tension
        b0 = torque / (4 * np.pi * G) * (1 / A_HUB**2 - 1 / B_RIM**2)  # taut annulus in torsion
        b1 = 1.2 * b0
        m0, _ = self.turn(b0)
        m1, res = self.turn(b1)
        for _ in range(20):
            if abs(m1 / m_target - 1) <= 1e-5:
                return res
            b0, b1 = b1, b1 + (m_target - m1) * (b1 - b0) / (m1 - m0)
            m0, (m1, res) = m1, self.turn(b1)
        raise AssertionError(f"hub rotation for m = {m_target} not found")

    def wrinkled_radius(self, res):
        """Outer radius of the wrinkled zone from the per-face states: the radius of the disc
        whose area is the hub's plus the rest area of the wrinkled faces."""
        state = res.info["state"]
        return np.sqrt(A_HUB**2 + self.area[state == 1].sum() / np.pi), state


def test_annulus_taut_for_m_up_to_one():
    fem = AnnulusFEM(0.1, 64)
    for m in (0.9, 1.0):
        res = fem.solve_for(m)
        assert res.converged
        assert np.all(res.info["state"] == 0), (m, np.bincount(res.info["state"]))


def test_annulus_wrinkled_radius_converges_to_stein_hedgepeth():
    levels = [(0.2, 32), (0.1, 64), (0.05, 128)]  # 1.6k, 5.8k, 23k triangles
    err = np.zeros((len(ISSUE_M), len(levels)))
    for j, (q, nth) in enumerate(levels):
        fem = AnnulusFEM(q, nth, seed=1)
        for i, m in enumerate(ISSUE_M):
            res = fem.solve_for(m)
            R, state = fem.wrinkled_radius(res)
            assert not np.any(state == 2)  # no slack face: the rays stay in tension
            err[i, j] = R / stein_hedgepeth_radius(m, NU, B_RIM / A_HUB) - 1
            if j == len(levels) - 1:
                # the finest mesh against the issue's values (b / a = 50 is 0.25 % from b = infinity)
                assert abs(R / ISSUE_R[i] - 1) < 0.02, (m, R)
    assert np.all(np.abs(err[:, -1]) < 0.02), err
    rms = np.sqrt(np.mean(err**2, axis=0))
    assert np.all(np.diff(rms) < 0), rms  # the error falls under refinement


# -- Comer-Levy tube ----------------------------------------------------------------------------
R_TUBE, L_TUBE, P_TUBE = 0.5, 5.0, 1000.0  # m, m, Pa
E_TUBE, H_TUBE = 5e8, 1e-3  # Pa, m (p R / (E h) = 1e-3)


def tube_mesh(nth, nx, ncap):
    """Cylinder along x (root ring at x = 0, tip ring at x = L), closed at the tip by a
    hemispherical cap (its meridional membrane force p R / 2 matches the tube's axial force, so
    it does not pull the tip ring in). Outward normals. Returns vertices, triangles, root and
    tip ring indices."""
    rings = [(L_TUBE * i / nx, R_TUBE) for i in range(nx + 1)]
    rings += [(L_TUBE + R_TUBE * np.sin(0.5 * np.pi * k / ncap), R_TUBE * np.cos(0.5 * np.pi * k / ncap)) for k in range(1, ncap)]
    pts = []
    for i, (x, r) in enumerate(rings):
        t = 2 * np.pi * (np.arange(nth) + 0.5 * (i % 2)) / nth - np.pi / 2  # a vertex at the bottom
        pts.append(np.c_[np.full(nth, x), r * np.cos(t), r * np.sin(t)])
    pts.append([[L_TUBE + R_TUBE, 0.0, 0.0]])
    apex = sum(len(p) for p in pts) - 1
    tris = []
    for i in range(len(rings) - 1):
        for j in range(nth):
            a0, a1 = i * nth + j, i * nth + (j + 1) % nth
            b0, b1 = a0 + nth, a1 + nth
            tris += [[a0, a1, b0], [a1, b1, b0]] if i % 2 == 0 else [[a0, a1, b1], [a0, b1, b0]]
    last = (len(rings) - 1) * nth
    tris += [[last + j, last + (j + 1) % nth, apex] for j in range(nth)]
    return np.vstack(pts), np.array(tris), np.arange(nth), np.arange(nx * nth, (nx + 1) * nth)


def comer_levy_curvature(M, p, R, Y):
    """Bending curvature (1/m) of an inflated tube section under moment M (N m), by tension-field
    beam theory (Comer & Levy 1963): axial membrane force Y kappa R (cos(theta) - cos(theta0)) on
    the taut part |theta| < theta0 of the section (theta from the tension side), zero on the
    wrinkled part; the axial balance with p pi R^2 and the moment give
    M / (p pi R^3) = (theta0 - sin theta0 cos theta0) / (2 (sin theta0 - theta0 cos theta0)),
    kappa = p pi / (2 Y (sin theta0 - theta0 cos theta0)); M / (E I) below the onset."""
    if M <= p * np.pi * R**3 / 2:
        return M / (Y * np.pi * R**3)
    mu = M / (p * np.pi * R**3)
    if mu >= 1.0:
        return np.inf
    t0 = brentq(lambda t: (t - np.sin(t) * np.cos(t)) / (2 * (np.sin(t) - t * np.cos(t))) - mu, 1e-3, np.pi, xtol=1e-15)
    return p * np.pi / (2 * Y * (np.sin(t0) - t0 * np.cos(t0)))


def comer_levy_deflection(P, p, R, L, Y, nu):
    """Tip deflection (m) of the cantilever under tip load P (N): bending by
    :func:`comer_levy_curvature` integrated along the span, and the taut tube's shear
    deflection P L / (G h pi R) (the shear area of a thin tube is half its wall). Returns
    (bending, shear)."""
    from scipy.integrate import quad

    x_onset = L - p * np.pi * R**3 / (2 * P)
    pts = [x_onset] if 0 < x_onset < L else None
    bending = quad(lambda x: comer_levy_curvature(P * (L - x), p, R, Y) * (L - x), 0, L, points=pts, limit=200)[0]
    return bending, P * L / (Y / (2 * (1 + nu)) * np.pi * R)


class CantileverTube:
    """The inflated tube of :func:`tube_mesh` (wrinkling on), root ring held at the radius of the
    inflated closed tube (no hoop restraint there), pressure P_TUBE, vertical tip load on the
    tip ring as the shear flow of a thin tube, P cos(theta) / (pi R) along the ring's tangent
    (resultant -P e_z, no torque, no moment about the axis)."""

    def __init__(self, nth=32, nx=40, ncap=8):
        V, T, self.root, self.tip = tube_mesh(nth, nx, ncap)
        self.V, self.T, self.nth = V, T, nth
        self.model = MembraneModel(rest_vertices=V, triangles=T, fixed=self.root, E=E_TUBE, nu=NU, wrinkling=True)
        hoop = P_TUBE * R_TUBE / (E_TUBE * H_TUBE) * (1 - NU / 2)
        self.x_root = V[self.root] * [1.0, 1 + hoop, 1 + hoop]
        self.theta = np.arctan2(V[self.tip, 2], V[self.tip, 1])
        inflated = self.model.solve(thickness=H_TUBE, pressure=P_TUBE, fixed_positions=self.x_root, maxiter=100)
        self.inflated = inflated

    def tip_load(self, P):
        f = np.zeros_like(self.V)
        q = -(P / np.pi) * (2 * np.pi / self.nth) * np.cos(self.theta)
        f[self.tip, 1], f[self.tip, 2] = -q * np.sin(self.theta), q * np.cos(self.theta)
        return f

    def solve(self, P, x0=None, **kw):
        """Returns (result, root moment about y (N m), tip deflection from the inflated state (m))."""
        x0 = self.inflated.vertices if x0 is None else x0
        kw.setdefault("maxiter", 100)
        res = self.model.solve(thickness=H_TUBE, pressure=P_TUBE, point_loads=self.tip_load(P), x0=x0, fixed_positions=self.x_root, **kw)
        X, F = res.vertices[self.root], res.reactions[self.root]
        moment = -np.sum(X[:, 2] * F[:, 0] - X[:, 0] * F[:, 2])
        w = -(res.vertices[self.tip, 2] - self.inflated.vertices[self.tip, 2]).mean()
        return res, moment, w

    def onset(self, rel=2e-3):
        """Bisection on P between a taut and a wrinkled state; returns (taut, wrinkled) solves."""
        M_onset = P_TUBE * np.pi * R_TUBE**3 / 2
        lo, hi = 0.8 * M_onset / L_TUBE, 1.2 * M_onset / L_TUBE
        res_lo, res_hi = self.solve(lo), self.solve(hi)
        assert np.all(res_lo[0].info["state"] == 0) and np.any(res_hi[0].info["state"] == 1)
        while hi - lo > rel * M_onset / L_TUBE:
            mid = 0.5 * (lo + hi)
            r = self.solve(mid)
            if np.any(r[0].info["state"] == 1):
                hi, res_hi = mid, r
            else:
                lo, res_lo = mid, r
        return (lo, res_lo), (hi, res_hi)


def test_comer_levy_tube_wrinkling_onset_and_capacity():
    tube = CantileverTube()
    V, T = tube.V, tube.T
    assert np.all(tube.inflated.info["state"] == 0)
    M_onset, M_collapse = P_TUBE * np.pi * R_TUBE**3 / 2, P_TUBE * np.pi * R_TUBE**3
    P_collapse = M_collapse / L_TUBE

    (lo, res_lo), (hi, res_hi) = tube.onset()
    assert res_hi[1] / M_onset == pytest.approx(1.0, abs=0.05), res_hi[1] / M_onset
    # the first wrinkles are at the root, on the compressive (bottom) side
    state = res_hi[0].info["state"]
    centroids = V[T[state == 1]].mean(axis=1)
    assert np.all(centroids[:, 0] < 0.1 * L_TUBE) and np.all(centroids[:, 2] < 0)
    # below the onset: a linear (taut) curve, the beam with its shear deflection
    w_half = tube.solve(0.5 * lo)[2]
    assert (0.5 * lo / w_half) == pytest.approx(lo / res_lo[2], rel=2e-3)
    bending, shear = comer_levy_deflection(0.5 * lo, P_TUBE, R_TUBE, L_TUBE, E_TUBE * H_TUBE, NU)
    assert w_half == pytest.approx(bending + shear, rel=0.01)
    stiffness0 = lo / res_lo[2]

    # the load-deflection curve towards the capacity p pi R^3 / L
    x = res_hi[0].vertices
    fracs = (0.6, 0.7, 0.8, 0.9, 0.95, 0.98)
    moments, deflections = [], []
    for frac in fracs:
        res, moment, w = tube.solve(frac * P_collapse, x)
        x = res.vertices
        moments.append(moment)
        deflections.append(w)
        assert moment < M_collapse  # the root moment stays below the collapse moment
        assert np.any(res.info["state"] == 1)
    secant = np.array(fracs) * P_collapse / np.array(deflections)
    assert np.all(np.diff(secant) < 0) and secant[0] < stiffness0  # it softens after the onset
    assert deflections[-1] > 3 * 0.98 * P_collapse / stiffness0  # ... strongly near the capacity
    assert moments[-1] > 0.95 * M_collapse  # the moment approaches p pi R^3
    # beyond the capacity Newton finds no equilibrium
    beyond = tube.solve(1.1 * P_collapse, x, maxiter=60, load_stepping=False, raise_on_failure=False)[0]
    assert not beyond.converged


def _report():
    """Print the tables of docs/validation_wrinkling.md."""
    print("Stein-Hedgepeth annulus, nu = 0.3: R/a of the small-strain system")
    print("| m | issue 15 | b/a = infinity | b/a = 50 |")
    print("|---:|---:|---:|---:|")
    for m, r in zip(ISSUE_M, ISSUE_R):
        print(f"| {m:g} | {r:.5f} | {stein_hedgepeth_radius(m, NU):.5f} | {stein_hedgepeth_radius(m, NU, B_RIM / A_HUB):.5f} |")
    print("\nFEM (b/a = 50, pre-stretch 1e-4): wrinkled-zone radius R/a from the face states (error vs b/a = 50 system)")
    levels = [(0.2, 32), (0.1, 64), (0.05, 128)]
    rows = {m: [] for m in ISSUE_M}
    sizes, rms = [], []
    for q, nth in levels:
        fem = AnnulusFEM(q, nth, seed=1)
        sizes.append(len(fem.T))
        e = []
        for m in ISSUE_M:
            R, _ = fem.wrinkled_radius(fem.solve_for(m))
            e.append(R / stein_hedgepeth_radius(m, NU, B_RIM / A_HUB) - 1)
            rows[m].append(f"{R:.4f} ({e[-1]:+.2%})")
        rms.append(np.sqrt(np.mean(np.square(e))))
    print("| m | " + " | ".join(f"{n} triangles" for n in sizes) + " |")
    print("|---:|" + "---:|" * len(sizes))
    for m in ISSUE_M:
        print(f"| {m:g} | " + " | ".join(rows[m]) + " |")
    print("| rms error | " + " | ".join(f"{r:.2%}" for r in rms) + " |")
    tube = CantileverTube()
    M_onset, M_collapse = P_TUBE * np.pi * R_TUBE**3 / 2, P_TUBE * np.pi * R_TUBE**3
    P_collapse = M_collapse / L_TUBE
    (lo, _), (hi, res_hi) = tube.onset()
    print(f"\nComer-Levy tube ({len(tube.T)} triangles): first wrinkled face between P = {lo / P_collapse:.4f} and "
          f"{hi / P_collapse:.4f} p pi R^3 / L; root moment there {res_hi[1] / M_onset:.4f} p pi R^3 / 2")
    print("| P / (p pi R^3 / L) | root moment / (p pi R^3) | tip deflection (mm) | Comer-Levy bending (mm) | + taut shear (mm) | wrinkled faces |")
    print("|---:|---:|---:|---:|---:|---:|")
    x = None
    for f in (0.2, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 0.95, 0.98):
        res, M, w = tube.solve(f * P_collapse, x)
        x = res.vertices
        b, s = comer_levy_deflection(f * P_collapse, P_TUBE, R_TUBE, L_TUBE, E_TUBE * H_TUBE, NU)
        print(f"| {f:.2f} | {M / M_collapse:.4f} | {w * 1e3:.2f} | {b * 1e3:.2f} | {(b + s) * 1e3:.2f} | {int(np.sum(res.info['state'] == 1))} |")
    beyond = tube.solve(1.1 * P_collapse, x, maxiter=60, load_stepping=False, raise_on_failure=False)[0]
    print(f"P = 1.1 p pi R^3 / L: converged {beyond.converged} ({beyond.iterations} Newton iterations, residual {beyond.residual:.3g} N)")


if __name__ == "__main__":
    _report()
