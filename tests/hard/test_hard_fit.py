"""Hard fits: q at its bounds, targets no tension-only network can match, the creased vault."""

import os

import numpy as np
import pytest
from hard_helpers import boundary_of, edges_of, fdm_residual, grid, mesh_of

from compas_pneuform import api
from compas_pneuform.fdm.equilibrium import solve_equilibrium
from compas_pneuform.errors import NoEquilibriumError
from compas_pneuform.fit import fit_forcedensities
from compas_pneuform.scene import FormworkScene

DATA = os.path.join(os.path.dirname(__file__), "..", "..", "data")


def dome(x, y):
    return 0.6 - 0.1 * ((x - 2) ** 2 + (y - 2) ** 2)


def problem(z=dome, n=4):
    V, F = grid(n, n, z=z)
    E = edges_of(F)
    fixed = boundary_of(F)
    tris = np.array([t for a, b, c, d in F for t in ((a, b, c), (a, c, d))])
    return V, F, E, fixed, tris


def test_q_at_its_upper_bound_ends_at_the_bound_with_the_deviation_reported():
    """The target needs q ~ 100 N/m; with q <= 20 the fit must stop at the bound, report the
    deviation of that equilibrium (checked by a fresh solve) and not claim a match."""
    V, F, E, fixed, tris = problem()
    target = solve_equilibrium(vertices=V, edges=E, fixed=fixed, forcedensities=np.full(len(E), 100.0),
                               point_loads=np.tile([0, 0, -100.0], (len(V), 1))).vertices
    loads = np.tile([0, 0, -100.0], (len(V), 1))
    r = fit_forcedensities(vertices=V, edges=E, fixed=fixed, faces=F, target_vertices=target, target_triangles=tris,
                           point_loads=loads, qbounds=(1e-3, 20.0), maxiter=50)
    assert np.isfinite(r.forcedensities).all() and np.isfinite(r.vertices).all()
    assert r.forcedensities.max() <= 20.0 * (1 + 1e-12) and r.forcedensities.min() >= 1e-3
    assert np.isclose(r.forcedensities, 20.0, rtol=1e-6).sum() >= len(E) // 2  # most edges at the bound
    fresh = solve_equilibrium(vertices=V, edges=E, fixed=fixed, forcedensities=r.forcedensities, point_loads=loads)
    assert np.allclose(fresh.vertices, r.vertices, atol=1e-9)
    assert r.deviation.max() > 0.1  # far from the target, and said so


def test_q_at_its_lower_bound():
    V, F, E, fixed, tris = problem()
    loads = np.tile([0, 0, -1.0], (len(V), 1))
    target = solve_equilibrium(vertices=V, edges=E, fixed=fixed, forcedensities=np.full(len(E), 1e-2),
                               point_loads=loads).vertices
    r = fit_forcedensities(vertices=V, edges=E, fixed=fixed, faces=F, target_vertices=target, target_triangles=tris,
                           point_loads=loads, qbounds=(1.0, None), q0=np.full(len(E), 0.5), maxiter=30)
    assert r.forcedensities.min() >= 1.0 and np.isfinite(r.objective)
    assert np.isclose(r.forcedensities, 1.0, rtol=1e-6).sum() >= len(E) // 2


def test_fit_q_bound_below_the_pressure_ceiling_is_not_reported_as_converged():
    """With q <= 5 N/m no equilibrium exists for 100 Pa on this 6 x 4 m vault (ceiling ~ 14 Pa):
    the fit may end on a path-dependent state but must not call it converged."""
    V, F = grid(6, 4, z=lambda x, y: 0.5 - 0.05 * ((x - 3) ** 2 + (y - 2) ** 2))
    scene = FormworkScene(target=mesh_of(V, F), supports="boundary", effects=[{"type": "pressure", "pressure": 100.0}],
                  settings={"fit": {"maxiter": 40, "qbounds": [1e-3, 5.0]}})
    try:
        mesh, report = api.fit(scene)
    except NoEquilibriumError as e:  # the named error, with the ceiling for the q reached
        assert e.limit is not None and 0 < e.limit < 100.0 and "raise q" in str(e)
        return
    assert report["q_max"] <= 5.0 * (1 + 1e-12)
    assert np.isfinite(report["max_deviation"])
    if report["equilibrium_error"] is not None or report["equilibrium_mismatch"] > 1e-6 * report["span"]:
        assert not report["converged"] and report["warnings"]


def test_pit_that_no_tension_network_can_match_ends_at_a_finite_compromise():
    """A dome with one free vertex pushed below all its neighbours: under upward pressure, tension-only
    q puts every free vertex above a weighted mean of its neighbours, so the pit cannot be matched."""
    def pitted(x, y):
        return dome(x, y) - 0.4 * ((np.abs(x - 2) < 1e-9) & (np.abs(y - 2) < 1e-9))

    V, F = grid(4, 4, z=pitted)
    scene = FormworkScene(target=mesh_of(V, F), supports="boundary", effects=[{"type": "pressure", "pressure": 50.0}],
                  settings={"fit": {"maxiter": 60, "objective": "vertex"}})  # on the surface it could slide out of the pit
    mesh, report = api.fit(scene)
    dev = np.array([mesh.vertex_attribute(k, "deviation") for k in mesh.vertices()])
    assert np.isfinite(dev).all() and report["max_deviation"] == pytest.approx(dev.max())
    assert report["max_deviation"] > 1e-3  # the pit is not matched ...
    assert report["q_max"] < 1e8 and np.isfinite(report["objective"])  # ... and q did not blow up
    # the fitted state is an equilibrium (independent residual) whatever the optimiser says
    keys, X, E, faces = api.mesh_arrays(mesh)
    q = np.array([mesh.edge_attribute((keys[u], keys[v]), "q") for u, v in E])
    free = [i for i, k in enumerate(keys) if not mesh.vertex_attribute(k, "is_support")]
    r = fdm_residual(X, E, q, faces, pressure=50.0)
    assert np.abs(r[free]).max() <= 1e-7 * np.abs(q * np.linalg.norm(X[E[:, 0]] - X[E[:, 1]], axis=1)).max()
    # the compromise is no worse than the best uniform q
    uniform = []
    for s in np.geomspace(30, 3000, 15):
        try:
            x = solve_equilibrium(vertices=V, edges=E, fixed=boundary_of(F), forcedensities=np.full(len(E), s),
                                  faces=F, pressure=50.0).vertices
            uniform.append(np.sum((x[free] - V[free]) ** 2))
        except NoEquilibriumError:
            pass
    best_uniform = min(uniform)
    assert report["objective"] <= best_uniform * (1 + 1e-9)


def test_creased_vault_fit_is_a_finite_compromise():
    """The bundled creased vault is anticlastic along its creases; a short fit must end finite, with
    the deviation reported per vertex and in the report."""
    scene = FormworkScene.from_json(os.path.join(DATA, "creased_vault.scene.json"))
    scene.settings = {"fit": {"maxiter": 4}}
    mesh, report = api.fit(scene)
    dev = np.array([mesh.vertex_attribute(k, "deviation") for k in mesh.vertices()])
    assert np.isfinite(dev).all() and report["max_deviation"] == pytest.approx(dev.max())
    assert 0 < report["max_deviation"] < 0.05 * report["span"]
    assert np.isfinite([report["q_min"], report["q_max"], report["objective"]]).all()
    assert report["q_min"] > 0
