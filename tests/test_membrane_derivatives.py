"""Energy, gradient, Hessian and parameter sensitivities of the membrane FEM against central
finite differences (1e-6 relative), and adjoint gradients against finite differences of solves."""

import numpy as np
import pytest
import scipy.sparse as sp

from compas_pneuform.fem.membrane import MembraneModel
from test_membrane_meshes import disc
from fd import central, rel

E, NU = 2e5, 0.38


def setup(pressure_model="auto"):
    rng = np.random.default_rng(3)
    V, T, rim = disc(1.0, 3)
    V[:, 2] = 0.2 * (1 - V[:, 0] ** 2 - V[:, 1] ** 2)  # curved rest shape
    model = MembraneModel(rest_vertices=V, triangles=T, fixed=rim, E=E, nu=NU, pressure_model=pressure_model)
    x = 1.1 * V + 0.03 * rng.standard_normal(V.shape)
    loads = dict(
        thickness=1e-3 * (1 + 0.5 * rng.random(len(T))),
        pressure=300.0,
        membrane_density=900.0,
        point_loads=rng.standard_normal(V.shape),
    )
    return model, x, loads




def test_gradient_is_the_derivative_of_the_energy():
    model, x, loads = setup()
    g = model.gradient(x, **loads)
    fd = central(lambda y: model.energy(y, **loads), x, 1e-6).ravel()
    assert rel(g, fd) < 1e-6


@pytest.mark.parametrize("extra", [{}, {"area_load": 400.0}])
@pytest.mark.parametrize("pressure_model", ["volume", "follower"])
def test_hessian_is_the_derivative_of_the_gradient(pressure_model, extra):
    model, x, loads = setup(pressure_model)
    loads.update(extra)
    H = model.hessian(x, **loads).toarray()
    fd = central(lambda y: model.gradient(y, **loads), x, 1e-6)
    assert rel(H, fd) < 1e-6
    if pressure_model == "volume" and not extra:
        assert np.allclose(H, H.T, rtol=0, atol=1e-10 * abs(H).max())


def test_residual_sensitivities_to_thickness_pressure_and_area_load():
    model, x, loads = setup()
    loads["area_load"] = 400.0
    s = model.sensitivities(x, **loads)
    t = loads["thickness"]
    fd_t = central(lambda tt: model.gradient(x, **{**loads, "thickness": tt}), t, 1e-9)
    assert rel(s["thickness"].toarray(), fd_t) < 1e-6
    for name in ("pressure", "area_load"):
        fd = central(lambda v: model.gradient(x, **{**loads, name: v[0]}), [loads[name]], 1e-3).ravel()
        assert rel(s[name], fd) < 1e-6


def test_residual_sensitivities_to_rest_vertices_and_rest_scale():
    model, x, loads = setup()
    s = model.sensitivities(x, **loads)
    X = model.rest_vertices.copy()

    def grad_at(rest):
        model.set_rest_vertices(np.asarray(rest).reshape(-1, 3))
        return model.gradient(x, **loads)

    fd = central(grad_at, X, 1e-6)
    assert rel(s["rest_vertices"].toarray(), fd) < 1e-6
    fd_r = central(lambda r: grad_at(r[0] * X), [1.0], 1e-6).ravel()
    assert rel(s["rest_scale"], fd_r) < 1e-6
    model.set_rest_vertices(X)


@pytest.mark.parametrize("area_load", [0.0, 60.0])
def test_adjoint_gradient_of_a_shape_objective_matches_finite_differences(area_load):
    # J(t) = sum z^2 at equilibrium; dJ/dt = -lam^T dR/dt with K^T lam = dJ/dx.
    V, T, rim = disc(1.0, 4)
    model = MembraneModel(rest_vertices=V, triangles=T, fixed=rim, E=E, nu=NU)
    t = 1e-3 * (1 + 0.3 * np.cos(np.arange(len(T))))
    loads = dict(pressure=200.0, area_load=area_load)

    def J(tt):
        res = model.solve(thickness=tt, tol=1e-13, **loads)
        return np.sum(res.vertices[:, 2] ** 2), res

    _, res = J(t)
    dJdx = np.zeros_like(res.vertices)
    dJdx[:, 2] = 2 * res.vertices[:, 2]
    lam = model.adjoint(dJdx)
    # the adjoint solves K^T lam = rhs on the free dofs
    free = ~model.fixed_mask.ravel()
    K = model.hessian(res.vertices, thickness=t, **loads).tocsr()[free][:, free]
    assert rel(K.T @ lam.ravel()[free], dJdx.ravel()[free]) < 1e-9
    grad = -(model.sensitivities(res.vertices, thickness=t, **loads)["thickness"].T @ lam.ravel())
    h = 1e-8
    fd = np.array([(J(t + h * e)[0] - J(t - h * e)[0]) / (2 * h) for e in np.eye(len(T))[:8]])
    assert rel(grad[:8], fd) < 1e-5
    assert sp.issparse(model.sensitivities(res.vertices, thickness=t, **loads)["rest_vertices"])


@pytest.mark.parametrize("pressure_model", ["volume", "follower"])
@pytest.mark.parametrize("wrinkling", [False, True])
def test_pullback_is_lam_times_the_residual_sensitivities(wrinkling, pressure_model):
    # lam . dR/dtheta against central differences of lam . R(theta), and against the transposed
    # sensitivity matrices applied to lam (a separate derivation: 9 dual passes per element in the
    # rest coordinates, the pullback 3 in the entries of the rest metric)
    rng = np.random.default_rng(5)
    V, T, rim = disc(1.0, 3)
    V[:, 2] = 0.2 * (1 - V[:, 0] ** 2 - V[:, 1] ** 2)
    cables = np.array([[0, 1], [2, 9]])
    model = MembraneModel(rest_vertices=V, triangles=T, fixed=rim, E=E, nu=NU, wrinkling=wrinkling,
                          pressure_model=pressure_model, cables=cables)
    # stretched along x, compressed along y: wrinkled faces with the tension field
    x = V * [1.1, 0.97, 1.05] + 0.01 * rng.standard_normal(V.shape)
    if wrinkling:
        assert np.count_nonzero(model.tension_state(x)["state"] == 1) >= 5
    lengths = np.linalg.norm(V[cables[:, 1]] - V[cables[:, 0]], axis=1)
    loads = dict(thickness=1e-3 * (1 + 0.5 * rng.random(len(T))), pressure=300.0, membrane_density=900.0,
                 cable_EA=np.array([2e3, 3e3]), cable_rest_length=0.95 * lengths)
    lam = rng.standard_normal(V.shape)
    pb = model.pullback(x, lam, **loads)

    def lam_r(**change):
        return float(lam.ravel() @ model.gradient(x, **{**loads, **change}))

    fd_t = central(lambda t: lam_r(thickness=t), loads["thickness"], 1e-9)
    assert rel(pb["thickness"], fd_t) < 1e-6
    fd_p = central(lambda p: lam_r(pressure=p[0]), [300.0], 1e-3)
    assert rel([pb["pressure"]], fd_p) < 1e-6
    for name, h in (("cable_EA", 1e-2), ("cable_rest_length", 1e-9)):
        fd = central(lambda v: lam_r(**{name: v}), loads[name], h)
        assert rel(pb[name], fd) < 1e-6

    def at_rest(rest):
        model.set_rest_vertices(np.asarray(rest).reshape(-1, 3))
        return lam_r()

    fd_X = central(at_rest, V, 1e-6)
    model.set_rest_vertices(V)
    assert rel(pb["rest_vertices"], fd_X) < 1e-6
    s = model.sensitivities(x, **loads)
    for name in ("thickness", "rest_vertices", "cable_EA", "cable_rest_length"):
        assert rel(pb[name], s[name].T @ lam.ravel()) < 1e-12
    assert rel([pb["pressure"]], [s["pressure"] @ lam.ravel()]) < 1e-12


@pytest.mark.parametrize("wrinkling", [False, True])
@pytest.mark.parametrize("area_load", [0.0, 60.0])
def test_adjoint_after_warm_started_solves_is_the_exact_solve(wrinkling, area_load):
    # the adjoint refines from the factor of the solver's last Newton step (a nearby state; with a
    # load per current area the tangent is not symmetric, and GMRES on it is preconditioned by that
    # step's factor of the symmetric part) or factorises the converged tangent (a solve that needed
    # no step): each against a dense solve
    V, T, rim = disc(1.0, 4)
    model = MembraneModel(rest_vertices=V, triangles=T, fixed=rim, E=E, nu=NU, wrinkling=wrinkling)
    t = 1e-3 * (1 + 0.3 * np.cos(np.arange(len(T))))
    loads = dict(pressure=200.0, area_load=area_load)
    res = model.solve(thickness=t, pressure=200.0, tol=1e-12)  # a taut start (module docstring of fem.membrane)
    res = model.solve(thickness=t, tol=1e-12, x0=res.vertices, **loads)
    rng = np.random.default_rng(2)
    free = ~model.fixed_mask.ravel()
    for step, scale in enumerate((1.02, 1.0, 1.0)):  # a warm-started change, then no change at all
        t = t * scale
        res = model.solve(thickness=t, tol=1e-12, x0=res.vertices, **loads)
        assert res.converged and (res.info["factorizations"] > 0) == (step == 0)
        rhs = rng.standard_normal(res.vertices.shape)
        lam = model.adjoint(rhs).ravel()
        K = model.hessian(res.vertices, thickness=t, **loads).toarray()[free][:, free]
        assert (np.abs(K - K.T).max() > 1e-6 * np.abs(K).max()) == (area_load > 0)
        exact = np.linalg.solve(K.T, rhs.ravel()[free])
        assert rel(lam[free], exact) < 1e-11
        assert np.all(lam[~free] == 0.0)
