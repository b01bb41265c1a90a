"""Fits to faceted targets: closest features, the frozen-feature residual, stationarity, branches."""

import os

import numpy as np
import pytest

from compas_pneuform import api
from compas_pneuform.fdm.equilibrium import FDMData, solve_equilibrium
from compas_pneuform.fit import FitProblem as _Problem
from compas_pneuform.fit import fit_forcedensities
from compas_pneuform.discrete.surface import TriangleSurface, closest_point_triangles
from test_fitting import grid, half_cylinder, triangulate

DATA = os.path.join(os.path.dirname(__file__), "..", "data")


def brute_closest(p, a, b, c):
    """Closest point and region (0 face, 1-3 vertex a/b/c, 4-6 edge ab/ac/bc) by trying every feature."""
    n = np.cross(b - a, c - a)
    n /= np.linalg.norm(n)
    cands, codes = [], []
    proj = p - np.dot(p - a, n) * n
    # barycentric coordinates of the projection
    T = np.c_[b - a, c - a]
    v, w = np.linalg.lstsq(T, proj - a, rcond=None)[0]
    if v > 0 and w > 0 and v + w < 1:
        cands.append(proj)
        codes.append(0)
    for code, (u0, u1) in zip((4, 5, 6), ((a, b), (a, c), (b, c))):
        t = np.clip(np.dot(p - u0, u1 - u0) / np.dot(u1 - u0, u1 - u0), 0, 1)
        if 0 < t < 1:
            cands.append(u0 + t * (u1 - u0))
            codes.append(code)
    for code, u in zip((1, 2, 3), (a, b, c)):
        cands.append(u)
        codes.append(code)
    d = [np.linalg.norm(p - x) for x in cands]
    k = int(np.argmin(d))
    return cands[k], codes[k]


def test_closest_point_regions_match_brute_force():
    rng = np.random.default_rng(3)
    a, b, c = np.array([0.0, 0, 0]), np.array([2.0, 0.3, 0.1]), np.array([0.4, 1.7, -0.2])
    p = rng.uniform(-1.5, 2.5, (400, 3))
    cp, region = closest_point_triangles(p, np.tile(a, (400, 1)), np.tile(b, (400, 1)), np.tile(c, (400, 1)),
                                         return_region=True)
    ref = [brute_closest(x, a, b, c) for x in p]
    assert np.allclose(cp, [r[0] for r in ref], atol=1e-12)
    assert np.array_equal(region, [r[1] for r in ref])
    assert set(region) == set(range(7))  # every kind of feature was exercised


def faceted_problem():
    """A 12 x 10 half-cylinder net under 800 Pa and a target cylinder of only 8 flat facets around."""
    xyz, edges, faces, fixed, _ = half_cylinder(4.0, 6.0, 12, 10)
    tx, _, tf, _, _ = half_cylinder(4.0, 6.0, 8, 2, extend=0.3)
    tri = triangulate(tf)
    start = xyz.copy()
    free = np.setdiff1d(np.arange(len(xyz)), fixed)
    start[free, 2] = 0.0
    start[fixed] = TriangleSurface(tx, tri).closest(start[fixed])[0]  # supports on the facets
    return start, edges, faces, fixed, free, tx, tri


def test_frozen_feature_residual_is_the_distance_with_an_exact_gradient():
    start, edges, faces, fixed, free, tx, tri = faceted_problem()
    surface = TriangleSurface(tx, tri)
    q = np.random.default_rng(5).uniform(1500.0, 2500.0, len(edges))
    data = FDMData.from_params(vertices=start, edges=edges, fixed=fixed, forcedensities=q, faces=faces)
    problem = _Problem(data, surface, tx, "surface", dict(pressure=800.0, area_load=300.0, point_loads=None))
    problem.solve(q)
    # features of points pushed 0.5 m outwards (radially): faces, and edges near the convex ridges
    y = problem.x.copy()
    y[free] *= [1.125, 1.0, 1.125]
    model = problem.model(y)
    # at the point it was built for, the residual norm is the distance to the faceted target (brute force)
    a, b, c = tx[tri[:, 0]], tx[tri[:, 1]], tx[tri[:, 2]]
    dist = [min(np.linalg.norm(p - brute_closest(p, *abc)[0]) for abc in zip(a, b, c)) for p in y[free]]
    assert np.allclose(np.linalg.norm(model.residual(y[free]).reshape(-1, 3), axis=1), dist, atol=1e-12)
    kinds = np.bincount(surface.closest(y[free], return_region=True)[3], minlength=7)
    assert kinds[0] > 0 and kinds[4:].sum() > 0  # faces and edges both present
    # the gradient of the frozen objective at the equilibria of q: adjoint against central differences
    f, g = problem.model_value_and_grad(q, model)
    rng = np.random.default_rng(1)
    for k in rng.choice(np.flatnonzero(~np.isin(edges, fixed).all(axis=1)), 8, replace=False):
        dq = np.zeros(len(q))
        dq[k] = 1e-6 * q[k]
        fd = (problem.model_value_and_grad(q + dq, model)[0] - problem.model_value_and_grad(q - dq, model)[0]) / (
            2 * dq[k])
        assert abs(fd - g[k]) <= 1e-6 * np.abs(g).max()


def test_fit_to_a_faceted_cylinder_converges_onto_the_facets():
    """8 flat facets, q <= 1e4 N/m: the previous fit (closest point updated every iteration, signed
    distance residual) ended at maxiter=200 with 6e-6 m; the frozen-feature loop lands on the facets."""
    start, edges, faces, fixed, free, tx, tri = faceted_problem()
    r = fit_forcedensities(vertices=start, edges=edges, fixed=fixed, faces=faces, target_vertices=tx,
                           target_triangles=tri, pressure=800.0, qbounds=(1e-6, 1e4))
    assert r.converged and r.stationary and r.iterations < 50
    assert r.forcedensities.max() <= 1e4 * (1 + 1e-12)
    # independent: brute-force distance of every free vertex to the 8 x 2 x 2 facets
    a, b, c = tx[tri[:, 0]], tx[tri[:, 1]], tx[tri[:, 2]]
    dist = [min(np.linalg.norm(p - brute_closest(p, *abc)[0]) for abc in zip(a, b, c)) for p in r.vertices[free]]
    assert max(dist) < 1e-7
    # the fitted q is an equilibrium reached both from the target geometry and by inflation
    fresh = solve_equilibrium(vertices=start, edges=edges, fixed=fixed, forcedensities=r.forcedensities, faces=faces,
                              pressure=800.0)
    assert np.abs(fresh.vertices - r.vertices).max() < 1e-6
    assert r.certificate.reproduced and r.certificate.branch == "inflation"
    # edges between two supports are no variables: q stays at the start value
    assert len(r.fixed_edges) and np.ptp(r.forcedensities[r.fixed_edges]) == 0.0


def test_converged_compromise_is_stationary_by_central_differences():
    """A pit no tension-only network can match (vertex objective): the fit ends at a compromise with
    f > 0; its stationarity is checked by central differences of an independent objective."""
    xyz, edges, faces, fixed = grid(4, size=4.0)
    z = 0.6 - 0.1 * (xyz[:, 0] ** 2 + xyz[:, 1] ** 2)
    z[np.argmin(np.linalg.norm(xyz[:, :2], axis=1))] -= 0.4
    target = np.c_[xyz[:, :2], z]
    target[fixed] = xyz[fixed]
    free = np.setdiff1d(np.arange(len(xyz)), fixed)
    r = fit_forcedensities(vertices=xyz, edges=edges, fixed=fixed, faces=faces, target_vertices=target,
                           pressure=50.0, objective="vertex", maxiter=100)
    assert r.converged and r.objective > 1e-3

    def f(q):
        x = solve_equilibrium(vertices=xyz, edges=edges, fixed=fixed, forcedensities=q, faces=faces, pressure=50.0,
                              tol=1e-13, x0=r.vertices).vertices
        return float(np.sum((x[free] - target[free]) ** 2))

    def gfd(q):  # q * df/dq by central differences in log q
        out = []
        for k in range(len(q)):
            h = np.zeros(len(q))
            h[k] = 1e-4
            out.append((f(q * np.exp(h)) - f(q * np.exp(-h))) / 2e-4)
        return np.array(out)

    g = gfd(r.forcedensities)
    assert np.abs(g).max() <= 1e-5 * r.objective
    g0 = gfd(np.full(len(edges), float(np.median(r.forcedensities))))  # and the test can fail: a uniform q is not
    assert np.abs(g0).max() > 1e-2 * f(np.full(len(edges), float(np.median(r.forcedensities))))


def test_barrel_vault_fit_is_certified_from_the_target_and_reports_its_branch():
    mesh, report = api.fit(os.path.join(DATA, "barrel_vault.scene.json"))
    assert report["converged"] and report["check_start"] == "target"
    assert report["max_deviation"] < 1e-6 * report["span"]
    keys, _, edges, faces = api.mesh_arrays(mesh)
    target = api.mesh_arrays(api._as_scene(os.path.join(DATA, "barrel_vault.scene.json")).target)[1]
    X = np.array([mesh.vertex_coordinates(k) for k in keys])
    q = np.array([mesh.edge_attribute((keys[u], keys[v]), "q") for u, v in edges])
    fixed = [i for i, k in enumerate(keys) if mesh.vertex_attribute(k, "is_support")]
    kw = dict(vertices=target, edges=edges, fixed=fixed, forcedensities=q, faces=faces, pressure=800.0,
              area_load=0.02 * 1600.0 * 9.81)
    from_target = solve_equilibrium(x0=target, **kw).vertices
    inflated = solve_equilibrium(**kw).vertices
    assert np.abs(from_target - X).max() < 1e-6 * report["span"]
    mismatch = np.abs(inflated - X).max()
    if mismatch > 1e-6 * report["span"]:  # inflation from flat lands elsewhere: said so, with the distance
        assert report["branch"] == "other" and report["inflation_mismatch"] == pytest.approx(mismatch, rel=1e-3)
        assert any("second branch" in w for w in report["warnings"])
    else:
        assert report["branch"] == "inflation"
    assert report["fixed_edges"] == int(np.sum(np.isin(edges, fixed).all(axis=1)))


@pytest.mark.parametrize("deviation_tol", [1e-2, 1e-3])
def test_deviation_tol_stops_once_every_vertex_is_that_close(deviation_tol):
    """deviation_tol (m) ends the fit, converged with criterion "deviation", as soon as no free vertex
    is farther from the faceted target (brute-force distances), earlier than the full match."""
    start, edges, faces, fixed, free, tx, tri = faceted_problem()
    kw = dict(vertices=start, edges=edges, fixed=fixed, faces=faces, target_vertices=tx, target_triangles=tri,
              pressure=800.0)
    full = fit_forcedensities(**kw)
    r = fit_forcedensities(deviation_tol=deviation_tol, **kw)
    assert r.converged and r.criterion == "deviation" and r.iterations < full.iterations
    a, b, c = tx[tri[:, 0]], tx[tri[:, 1]], tx[tri[:, 2]]
    dist = [min(np.linalg.norm(p - brute_closest(p, *abc)[0]) for abc in zip(a, b, c)) for p in r.vertices[free]]
    assert max(dist) <= deviation_tol
    assert max(dist) > 1e3 * full.deviation[free].max()  # it did stop early: the full fit goes much closer
