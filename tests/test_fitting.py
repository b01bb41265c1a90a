"""Best fit of force densities: analytic membranes, recovery of known q, exact gradients."""

import numpy as np
import pytest

from compas_pneuform.fdm.equilibrium import FDMData, solve_equilibrium
from compas_pneuform.errors import InputError
from compas_pneuform.fit import FitProblem as _Problem
from compas_pneuform.fit import fit_forcedensities
from compas_pneuform.discrete.surface import TriangleSurface
from test_equilibrium import grid as equilibrium_grid


def orient(faces, xyz, outward):
    out = []
    for f in faces:
        v = xyz[f]
        n = 0.5 * np.cross(v, np.roll(v, -1, 0)).sum(0)
        out.append(list(f) if n @ outward(v.mean(0)) > 0 else list(f)[::-1])
    return out


def triangulate(faces):
    return np.array([[f[0], f[k], f[k + 1]] for f in faces for k in range(1, len(f) - 1)])


def dual_widths(edges, faces, xyz):
    """Tributary width of each edge: distance between the centroids of its two faces (nan on the boundary)."""
    adj = {}
    for fi, f in enumerate(faces):
        for a, b in zip(f, f[1:] + f[:1]):
            adj.setdefault(frozenset((a, b)), []).append(fi)
    cen = np.array([xyz[f].mean(0) for f in faces])
    w = np.full(len(edges), np.nan)
    for k, (a, b) in enumerate(edges):
        fs = adj.get(frozenset((int(a), int(b))), [])
        if len(fs) == 2:
            w[k] = np.linalg.norm(cen[fs[0]] - cen[fs[1]])
    return w


def polar_cap(R, alpha, nr, nt):
    """Meridians and parallels on a spherical cap (centre at the origin); the rim is fixed."""
    pts = [[0.0, 0.0, R]]
    th = 2 * np.pi * np.arange(nt) / nt
    for i in range(1, nr + 1):
        phi = alpha * i / nr
        pts += np.c_[R * np.sin(phi) * np.cos(th), R * np.sin(phi) * np.sin(th), np.full(nt, R * np.cos(phi))].tolist()
    xyz = np.array(pts)

    def ring(i, j):
        return 1 + (i - 1) * nt + (j % nt)

    edges, faces = [], []
    for j in range(nt):
        edges.append((0, ring(1, j)))
        faces.append([0, ring(1, j), ring(1, j + 1)])
    for i in range(1, nr + 1):
        for j in range(nt):
            if i < nr:
                edges.append((ring(i, j), ring(i, j + 1)))
                edges.append((ring(i, j), ring(i + 1, j)))
                faces.append([ring(i, j), ring(i + 1, j), ring(i + 1, j + 1), ring(i, j + 1)])
    ring_of = np.r_[0, np.repeat(np.arange(1, nr + 1), nt)]
    return xyz, np.array(edges), orient(faces, xyz, lambda c: c), np.arange(ring(nr, 0), ring(nr, 0) + nt), ring_of


def half_cylinder(R, length, nt, ny, theta0=0.35, extend=0.0):
    """Cylinder of radius R along y over theta0..pi-theta0, boundary fixed, normals outward."""
    th = np.linspace(theta0 - extend, np.pi - theta0 + extend, nt + 1)
    y = np.linspace(-length / 2 - extend, length / 2 + extend, ny + 1)
    T, Y = np.meshgrid(th, y, indexing="ij")
    xyz = np.c_[R * np.cos(T).ravel(), Y.ravel(), R * np.sin(T).ravel()]
    idx = np.arange(T.size).reshape(nt + 1, ny + 1)
    edges = np.r_[np.c_[idx[:-1].ravel(), idx[1:].ravel()], np.c_[idx[:, :-1].ravel(), idx[:, 1:].ravel()]]
    faces = np.c_[idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()].tolist()
    faces = orient(faces, xyz, lambda c: np.array([c[0], 0.0, c[2]]))
    fixed = np.unique(np.r_[idx[0], idx[-1], idx[:, 0], idx[:, -1]])
    hoop = np.r_[np.ones(nt * (ny + 1), bool), np.zeros((nt + 1) * ny, bool)]
    return xyz, edges, faces, fixed, hoop


def grid(nx, size=1.0):
    """The flat square net of test_equilibrium without the edges between two supports (no effect on the fit)."""
    xyz, edges, faces, fixed = equilibrium_grid(nx, size)
    inner = ~np.isin(edges, fixed).all(axis=1)
    return xyz, edges[inner], faces, fixed


def test_cylinder_hoop_tension_is_pR():
    R, p = 4.0, 800.0
    xyz, edges, faces, fixed, hoop = half_cylinder(R, 6.0, 12, 10)
    tx, _, tf, _, _ = half_cylinder(R, 6.0, 960, 4, extend=0.3)  # fine in the hoop direction: sag < 1e-5 m
    start = xyz.copy()
    start[np.setdiff1d(np.arange(len(xyz)), fixed), 2] = 0.0  # only the supports of the start matter
    r = fit_forcedensities(vertices=start, edges=edges, fixed=fixed, faces=faces, target_vertices=tx,
                           target_triangles=triangulate(tf), pressure=p, objective="surface")
    assert r.converged
    free = np.setdiff1d(np.arange(len(xyz)), fixed)
    assert r.deviation[free].max() < 1e-6
    w = dual_widths(edges, faces, r.vertices)
    sel = hoop & ~np.isnan(w)
    n = r.forces[sel] / w[sel]
    # discrete hoop relation F = p R w cos(dtheta / 2): 0.5 % below pR for dtheta = 0.2 rad
    dtheta = (np.pi - 0.7) / 12
    assert np.allclose(n, p * R * np.cos(dtheta / 2), rtol=2e-3)
    assert np.allclose(n, p * R, rtol=1e-2)


def test_spherical_cap_tension_is_pR_over_2():
    R, p, nr, nt = 5.0, 1000.0, 12, 36
    xyz, edges, faces, fixed, ring = polar_cap(R, np.radians(50), nr, nt)
    start = xyz.copy()
    start[np.setdiff1d(np.arange(len(xyz)), fixed), 2] = 0.0
    # the target is the net on the sphere itself (vertex objective: no tangential freedom)
    r = fit_forcedensities(vertices=start, edges=edges,
                           fixed=fixed, faces=faces, target_vertices=xyz, target_triangles=triangulate(faces),
                           pressure=p, objective="vertex")
    assert r.converged and r.deviation.max() < 1e-6
    w = dual_widths(edges, faces, r.vertices)
    # the outer half of the cap, away from the pole of the polar net (whose error decays with the
    # ring index, not with the mesh size)
    sel = ~np.isnan(w) & (ring[edges].min(axis=1) >= nr // 2)
    n = r.forces[sel] / w[sel]
    assert np.abs(n / (p * R / 2) - 1).max() < 1e-2
    assert abs(n.mean() / (p * R / 2) - 1) < 5e-3


def test_recovers_known_forcedensities_from_perturbed_start():
    xyz, edges, faces, fixed = grid(8)
    rng = np.random.default_rng(7)
    q_true = rng.uniform(8.0, 12.0, len(edges))
    loads = dict(pressure=20.0, area_load=6.0)
    target = solve_equilibrium(vertices=xyz, edges=edges, fixed=fixed, forcedensities=q_true, faces=faces,
                               tol=1e-14, **loads).vertices
    q0 = q_true * (1 + 0.3 * rng.uniform(-1, 1, len(edges)))
    # tol=1e-12: RMS deviation below 1e-12 span, enough to pin q down to 1e-6
    r = fit_forcedensities(vertices=xyz, edges=edges, fixed=fixed, faces=faces, target_vertices=target,
                           objective="vertex", q0=q0, tol=1e-12, **loads)
    assert r.converged
    assert np.abs(r.forcedensities / q_true - 1).max() < 1e-6
    assert r.deviation.max() < 1e-9


@pytest.mark.parametrize("method", ["lbfgsb", "gd"])
def test_other_methods_descend(method):
    xyz, edges, faces, fixed = grid(6)
    rng = np.random.default_rng(2)
    q_true = rng.uniform(8.0, 12.0, len(edges))
    target = solve_equilibrium(vertices=xyz, edges=edges, fixed=fixed, forcedensities=q_true, faces=faces,
                               pressure=20.0).vertices
    q0 = q_true * (1 + 0.3 * rng.uniform(-1, 1, len(edges)))
    kw = dict(vertices=xyz, edges=edges, fixed=fixed, faces=faces, target_vertices=target, objective="vertex",
              pressure=20.0, q0=q0)
    r = fit_forcedensities(method=method, maxiter=100, **kw)
    start = fit_forcedensities(method=method, maxiter=0, **kw)
    assert r.objective < 1e-2 * start.objective
    assert all(a >= b for a, b in zip(r.history, r.history[1:]))


@pytest.mark.parametrize("objective", ["surface", "vertex"])
def test_fit_gradient_matches_central_differences(objective):
    xyz, edges, faces, fixed = grid(6)
    rng = np.random.default_rng(11)
    q = rng.uniform(8.0, 12.0, len(edges))
    tx, _, tf, _ = grid(24, size=1.3)
    tx[:, 2] = 0.12 * np.cos(2.0 * tx[:, 0]) * np.cos(2.0 * tx[:, 1])
    surface = TriangleSurface(tx, triangulate(tf))
    data = FDMData.from_params(vertices=xyz, edges=edges, fixed=fixed, forcedensities=q, faces=faces)
    target = xyz + [0.0, 0.0, 0.1]
    problem = _Problem(data, surface, target, objective, dict(pressure=20.0, area_load=8.0, point_loads=None))
    f, g, _ = problem.value_and_grad(q)
    for k in rng.choice(len(edges), 8, replace=False):
        h = 1e-6 * q[k]
        dq = np.zeros(len(edges))
        dq[k] = h
        fd = (problem.value_and_grad(q + dq)[0] - problem.value_and_grad(q - dq)[0]) / (2 * h)
        assert abs(fd - g[k]) <= 1e-6 * np.abs(g).max()


def test_bad_arguments():
    xyz, edges, faces, fixed = grid(3)
    kw = dict(vertices=xyz, edges=edges, fixed=fixed, faces=faces, target_vertices=xyz)
    with pytest.raises(InputError, match="target_triangles"):
        fit_forcedensities(**kw)
    with pytest.raises(InputError, match="method"):
        fit_forcedensities(objective="vertex", method="newton", **kw)
    with pytest.raises(InputError, match="qbounds"):
        fit_forcedensities(objective="vertex", qbounds=(-1.0, None), **kw)
