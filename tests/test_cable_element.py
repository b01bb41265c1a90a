"""Tension-only cable element of the FEM core (cpp/core/cable.*) against closed forms, central
finite differences (1e-6 relative) and an independent membrane solve. SI units."""

import numpy as np
import pytest
from scipy.optimize import brentq

from compas_pneuform.errors import InputError
from compas_pneuform.fem.membrane import MembraneModel
from fd import central, rel

BAND = 1e-5  # Green-Lagrange strain width of the smoothed slack/taut transition (cpp/core/cable.hpp)


def axial_force(l, l0, EA):
    """The element's law beyond the transition band: N = EA e l / l0, e = (l^2 - l0^2) / (2 l0^2)."""
    return EA * (l * l - l0 * l0) / (2 * l0 * l0) * l / l0




# -- a pre-tensioned cable under a mid-span point load ---------------------------------------

A, EA, T0 = 5.0, 1e6, 1e4  # half span (m), axial stiffness (N), pretension (N)


def pretensioned(P):
    """Two segments of rest length l0 between supports 2A apart: tension T0 when straight."""
    l0 = brentq(lambda l0: axial_force(A, l0, EA) - T0, 0.9 * A, A, xtol=1e-15, rtol=1e-15)
    rest = np.array([[-A, 0, 0], [0, 0, 0], [A, 0, 0]], float)
    model = MembraneModel(rest_vertices=rest, triangles=None, fixed=[0, 2], E=1.0, nu=0.3, cables=[[0, 1], [1, 2]])
    loads = np.zeros((3, 3))
    loads[1, 2] = -P
    res = model.solve(cable_EA=EA, cable_rest_length=l0, point_loads=loads, tol=1e-12)
    return l0, res


@pytest.mark.parametrize("P", [200.0, 2000.0, 20000.0])
def test_midspan_load_sag_and_force_exact(P):
    l0, res = pretensioned(P)
    assert res.converged
    # exact two-segment equations: vertical equilibrium 2 N(l) w / l = P, l = sqrt(A^2 + w^2)
    w = brentq(lambda w: 2 * axial_force(np.hypot(A, w), l0, EA) * w / np.hypot(A, w) - P, 0.0, A,
               xtol=1e-15, rtol=1e-15)
    sag = -res.vertices[1, 2]
    assert abs(sag - w) <= 1e-9 * w
    N = axial_force(np.hypot(A, w), l0, EA)
    assert np.allclose(res.cable_forces, N, rtol=1e-9, atol=0)
    assert not res.cable_slack.any()
    assert np.allclose(res.cable_strain, np.hypot(A, w) / l0 - 1, rtol=1e-9)
    # the supports carry the load: vertical reactions P / 2 each
    assert np.allclose(res.reactions[[0, 2], 2], P / 2, rtol=1e-9)


def test_midspan_load_small_sag_closed_form():
    # With e = e0 + w^2 / (2 l0^2) (e0 the pretension strain) the equation 2 N w / l = P of this law
    # is exactly the cubic P = 2 EA e0 w / l0 + EA w^3 / l0^3 = 2 T0 w / A + EA w^3 / l0^3. The
    # textbook small-sag form P = 2 T0 w / A + EA w^3 / A^3 (linear cable law, l0 ~ A) has the cubic
    # coefficient (A / l0)^3 = (1 + 2 e0)^1.5 ~ 1 + 3 e0 times too small: its sag differs by < 3 e0.
    for P in (50.0, 500.0, 5000.0):
        l0, res = pretensioned(P)
        e0 = (A * A - l0 * l0) / (2 * l0 * l0)
        sag = -res.vertices[1, 2]
        exact = brentq(lambda w: 2 * T0 * w / A + EA * w ** 3 / l0 ** 3 - P, 0.0, A, xtol=1e-15, rtol=1e-15)
        assert abs(sag - exact) <= 1e-9 * exact
        textbook = brentq(lambda w: 2 * T0 * w / A + EA * w ** 3 / A ** 3 - P, 0.0, A, xtol=1e-15, rtol=1e-15)
        assert abs(sag - textbook) / sag < 3 * e0
        # the pretension alone (string, P = 2 T0 w / A) misses it by far more at the larger loads
        if P >= 500.0:
            assert abs(sag - P * A / (2 * T0)) > 10 * abs(sag - textbook)


# -- slack and tension-only -----------------------------------------------------------------


def test_a_cable_shorter_than_its_rest_length_carries_nothing():
    # supports 2 m apart, two segments of 1.2 m: the cable hangs slack with no load at all
    rest = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0]], float)
    model = MembraneModel(rest_vertices=rest, triangles=None, fixed=[0, 2], E=1.0, nu=0.3, cables=[[0, 1], [1, 2]])
    res = model.solve(cable_EA=1e5, cable_rest_length=1.2)
    assert res.converged
    assert np.all(res.cable_forces == 0.0) and res.cable_slack.all()
    assert np.all(res.reactions == 0.0)
    # a slack cable has no stiffness and no energy anywhere it is no longer than l0
    rng = np.random.default_rng(1)
    for _ in range(5):
        x = rest + 0.05 * rng.standard_normal(rest.shape)
        assert np.all(np.linalg.norm(np.diff(x, axis=0), axis=1) < 1.2)
        assert model.energy(x, cable_EA=1e5, cable_rest_length=1.2) == 0.0
        assert np.all(model.gradient(x, cable_EA=1e5, cable_rest_length=1.2) == 0.0)
        assert model.hessian(x, cable_EA=1e5, cable_rest_length=1.2).count_nonzero() == 0


def test_tension_only_pushing_the_ends_together_gives_no_force():
    rest = np.array([[0, 0, 0], [1, 0, 0]], float)
    model = MembraneModel(rest_vertices=rest, triangles=None, fixed=[0, 1], E=1.0, nu=0.3, cables=[[0, 1]])
    for d in (1.0, 0.999, 0.7, 0.1, -0.5):  # shorter than l0 = 1 m, down to reversed
        res = model.solve(cable_EA=1e5, cable_rest_length=1.0, fixed_positions=[[0, 0, 0], [d, 0, 0]])
        assert res.converged and res.cable_forces[0] == 0.0 and res.cable_slack[0]
        assert np.all(res.reactions == 0.0)
    # pulled apart beyond the band it follows the law exactly
    res = model.solve(cable_EA=1e5, cable_rest_length=1.0, fixed_positions=[[0, 0, 0], [1.01, 0, 0]])
    assert res.cable_forces[0] == pytest.approx(axial_force(1.01, 1.0, 1e5), rel=1e-13)
    assert res.reactions[1, 0] == pytest.approx(axial_force(1.01, 1.0, 1e5), rel=1e-13)


def test_transition_band_is_smooth_and_monotone():
    # force and stiffness continuous through the band; force monotone in the length
    rest = np.array([[0, 0, 0], [1, 0, 0]], float)
    model = MembraneModel(rest_vertices=rest, triangles=None, fixed=[], E=1.0, nu=0.3, cables=[[0, 1]])
    e = np.linspace(-0.5 * BAND, 1.5 * BAND, 401)
    lengths = np.sqrt(1 + 2 * e)
    N = np.array([model.cable_forces([[0, 0, 0], [l, 0, 0]], cable_EA=1.0, cable_rest_length=1.0)[0] for l in lengths])
    assert np.all(np.diff(N) >= 0)
    assert np.all(N[e <= 0] == 0)
    beyond = e >= BAND
    assert np.allclose(N[beyond], axial_force(lengths[beyond], 1.0, 1.0), rtol=1e-12, atol=0)
    k = np.array([model.hessian([[0, 0, 0], [l, 0, 0]], cable_EA=1.0, cable_rest_length=1.0).toarray()[3, 3]
                  for l in lengths])
    assert np.max(np.abs(np.diff(k))) < 0.05 * np.max(k)  # no jump on a grid of BAND / 200


# -- derivatives ----------------------------------------------------------------------------


def net(with_triangles=False, band=False):
    """A small 3D cable net (and membrane triangles) with taut and slack cables."""
    rng = np.random.default_rng(7)
    V = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0], [0, 1, 0], [1, 1, 0.2], [2, 1, 0], [1, 2, 0]], float)
    cables = np.array([[0, 1], [1, 2], [3, 4], [4, 5], [1, 4], [4, 6], [0, 3], [2, 5]])
    x = V + 0.05 * rng.standard_normal(V.shape)
    lengths = np.linalg.norm(x[cables[:, 1]] - x[cables[:, 0]], axis=1)
    l0 = lengths / np.array([1.02, 1.05, 0.97, 1.01, 0.95, 1.03, 1.002, 0.99])  # three slack
    if band:  # one cable half-way through the transition band
        l0[0] = lengths[0] / np.sqrt(1 + 2 * 0.5 * BAND)
    EA = 1e5 * (1 + rng.random(len(cables)))
    tris = np.array([[0, 1, 4], [0, 4, 3], [1, 2, 5], [1, 5, 4]]) if with_triangles else None
    model = MembraneModel(rest_vertices=V, triangles=tris, fixed=[0, 2], E=5e7, nu=0.3, cables=cables)
    loads = dict(cable_EA=EA, cable_rest_length=l0)
    if with_triangles:
        loads.update(thickness=1e-3, pressure=200.0)
    return model, x, loads


@pytest.mark.parametrize("with_triangles", [False, True])
def test_gradient_and_tangent_against_central_differences(with_triangles):
    model, x, loads = net(with_triangles)
    assert model.cable_forces(x, **loads).min() == 0.0 and model.cable_forces(x, **loads).max() > 0
    if not with_triangles or model._core.rim_fixed:
        g = model.gradient(x, **loads)
        fd = central(lambda y: model.energy(y, **loads), x, 1e-6).ravel()
        assert rel(g, fd) < 1e-6
    H = model.hessian(x, **loads).toarray()
    fd = central(lambda y: model.gradient(y, **loads), x, 1e-6)
    assert rel(H, fd) < 1e-6


def test_tangent_in_the_transition_band():
    model, x, loads = net(band=True)
    cable = model.cables[0]
    H = model.hessian(x, **loads).toarray()
    dofs = np.r_[3 * cable[0]:3 * cable[0] + 3, 3 * cable[1]:3 * cable[1] + 3]
    # a step far below the band width (the force is C2 there, its third derivative ~ 1/BAND^2)
    fd = central(lambda y: model.gradient(y, **loads), x, 1e-9)
    assert rel(H[np.ix_(dofs, dofs)], fd[np.ix_(dofs, dofs)]) < 1e-6
    g = model.gradient(x, **loads)
    fd = central(lambda y: model.energy(y, **loads), x, 1e-9).ravel()
    assert rel(g[dofs], fd[dofs]) < 1e-6


@pytest.mark.parametrize("band", [False, True])
@pytest.mark.parametrize("param", ["cable_EA", "cable_rest_length"])
def test_sensitivities_against_central_differences(param, band):
    model, x, loads = net(with_triangles=True, band=band)
    S = model.sensitivities(x, **loads)[param].toarray()
    p = np.asarray(loads[param], float)
    h = (1e-6 if param == "cable_EA" else (1e-9 if band else 1e-7)) * p
    fd = np.empty_like(S)
    for c in range(len(p)):
        pp, pm = p.copy(), p.copy()
        pp[c] += h[c]
        pm[c] -= h[c]
        fd[:, c] = (model.gradient(x, **{**loads, param: pp}) - model.gradient(x, **{**loads, param: pm})) / (2 * h[c])
    assert rel(S, fd) < 1e-6
    for c in range(len(p)):
        if np.linalg.norm(fd[:, c]):
            assert rel(S[:, c], fd[:, c]) < 1e-6


def test_adjoint_gradient_of_a_sag_with_respect_to_rest_lengths():
    # J = z of the loaded node of a pretensioned net; dJ/dl0 = -lam^T dr/dl0 with K^T lam = dJ/dx
    V = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0], [0, 1, 0], [1, 1, 0], [2, 1, 0], [0, 2, 0], [1, 2, 0], [2, 2, 0]], float)
    cables = np.array([[0, 1], [1, 2], [3, 4], [4, 5], [6, 7], [7, 8], [0, 3], [3, 6], [1, 4], [4, 7], [2, 5], [5, 8]])
    model = MembraneModel(rest_vertices=V, triangles=None, fixed=[0, 1, 2, 3, 5, 6, 7, 8], E=1.0, nu=0.3, cables=cables)
    loads = np.zeros((9, 3))
    loads[4, 2] = -300.0
    l0 = 0.99 * np.ones(len(cables))
    base = dict(cable_EA=2e5, point_loads=loads, tol=1e-13)
    res = model.solve(cable_rest_length=l0, **base)
    dJdx = np.zeros(27)
    dJdx[3 * 4 + 2] = 1.0
    lam = model.adjoint(dJdx).ravel()
    S = model.sensitivities(res.vertices, cable_EA=2e5, cable_rest_length=l0, point_loads=loads)["cable_rest_length"]
    grad = -(S.T @ lam)
    fd = np.empty(len(l0))
    for c in range(len(l0)):
        h = 1e-6
        zp = model.solve(cable_rest_length=l0 + h * (np.arange(len(l0)) == c), **base).vertices[4, 2]
        zm = model.solve(cable_rest_length=l0 - h * (np.arange(len(l0)) == c), **base).vertices[4, 2]
        fd[c] = (zp - zm) / (2 * h)
    assert rel(grad, fd) < 1e-6


# -- membrane with an edge cable ------------------------------------------------------------


def square(n):
    xs = np.linspace(0.0, 1.0, n + 1)
    V = np.array([[x, y, 0.0] for y in xs for x in xs])
    idx = lambda i, j: j * (n + 1) + i  # noqa: E731
    T = []
    for j in range(n):
        for i in range(n):
            a, b, c, d = idx(i, j), idx(i + 1, j), idx(i + 1, j + 1), idx(i, j + 1)
            T += [[a, b, c], [a, c, d]]
    return V, np.array(T), idx


def test_membrane_with_an_edge_cable():
    # a pressurised square membrane fixed on three sides; its fourth edge (y = 1) is free, held by
    # a cable from corner to corner along it
    n = 6
    V, T, idx = square(n)
    edge = [idx(i, n) for i in range(n + 1)]
    fixed = sorted({idx(i, 0) for i in range(n + 1)} | {idx(0, j) for j in range(n + 1)} | {idx(n, j) for j in range(n + 1)})
    cables = np.array([[edge[i], edge[i + 1]] for i in range(n)])
    E, t, p, cable_EA = 5e7, 1e-3, 1000.0, 2e6
    hybrid = MembraneModel(rest_vertices=V, triangles=T, fixed=fixed, E=E, nu=0.3, cables=cables)
    res = hybrid.solve(thickness=t, pressure=p, cable_EA=cable_EA, tol=1e-12)
    assert res.converged
    X = res.vertices
    N = res.cable_forces
    assert np.all(N > 0) and not res.cable_slack.any()
    # the edge is pulled in and the cable bows: it carries the membrane's edge force
    assert np.all(X[edge[1:-1], 1] < 1.0)
    # 1) the same membrane with the edge held at the hybrid's positions (no cable) has the same
    #    state; its edge reactions are the forces the cable exerts on the membrane
    plain = MembraneModel(rest_vertices=V, triangles=T, fixed=sorted(set(fixed) | set(edge)), E=E, nu=0.3)
    ref = plain.solve(thickness=t, pressure=p, fixed_positions=X[sorted(set(fixed) | set(edge))], x0=X, tol=1e-12)
    assert ref.converged
    assert np.max(np.abs(ref.vertices - X)) < 1e-9
    pull = np.zeros_like(X)  # force of the cable on each node: N toward the segment's other end
    for (i, j), Nc in zip(cables, N):
        u = (X[j] - X[i]) / np.linalg.norm(X[j] - X[i])
        pull[i] += Nc * u
        pull[j] -= Nc * u
    inner = edge[1:-1]
    # at a held node f_int - f_ext = the force the support supplies (the reaction): the cable's pull
    assert rel(ref.reactions[inner], pull[inner]) < 1e-6
    # 2) global equilibrium of the hybrid: support reactions balance the pressure resultant
    a = X[T[:, 1]] - X[T[:, 0]]
    b = X[T[:, 2]] - X[T[:, 0]]
    resultant = p * 0.5 * np.cross(a, b).sum(axis=0)
    assert np.linalg.norm(res.reactions.sum(axis=0) + resultant) < 1e-8 * np.linalg.norm(resultant)


# -- bad input ------------------------------------------------------------------------------


def test_bad_cable_input_names_the_cable_and_field():
    rest = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0]], float)
    with pytest.raises(InputError, match=r"cables\[1\]\[1\] = 3"):
        MembraneModel(rest_vertices=rest, triangles=None, fixed=[0], E=1.0, nu=0.3, cables=[[0, 1], [1, 3]])
    with pytest.raises(InputError, match=r"cables\[0\] joins vertex 1 to itself"):
        MembraneModel(rest_vertices=rest, triangles=None, fixed=[0], E=1.0, nu=0.3, cables=[[1, 1]])
    with pytest.raises(InputError, match="neither|must not be empty"):
        MembraneModel(rest_vertices=rest, triangles=None, fixed=[0], E=1.0, nu=0.3)
    model = MembraneModel(rest_vertices=rest, triangles=None, fixed=[0, 2], E=1.0, nu=0.3, cables=[[0, 1], [1, 2]])
    with pytest.raises(InputError, match="cable_EA: the model has 2 cables"):
        model.solve()
    with pytest.raises(InputError, match="cable_EA of cable 1 must be positive"):
        model.solve(cable_EA=[1e5, -1.0])
    with pytest.raises(InputError, match="cable_rest_length of cable 0 must be positive"):
        model.solve(cable_EA=1e5, cable_rest_length=[0.0, 1.0])
    with pytest.raises(InputError, match=r"cable_rest_length must have shape \(2,\)"):
        model.solve(cable_EA=1e5, cable_rest_length=[1.0, 1.0, 1.0])
    with pytest.raises(InputError, match="cable_EA contains NaN"):
        model.solve(cable_EA=[np.nan, 1.0])


# -- scenes ---------------------------------------------------------------------------------


def edge_cable_scene(cables, n=6):
    """A pressurised 1 m square membrane (vertex keys 100 + j (n + 1) + i) supported on three sides;
    the fourth side (y = 1) is free."""
    from compas.datastructures import Mesh

    from compas_pneuform.scene import FormworkScene

    mesh = Mesh()
    for j in range(n + 1):
        for i in range(n + 1):
            mesh.add_vertex(key=100 + j * (n + 1) + i, x=i / n, y=j / n, z=0.0)
    for j in range(n):
        for i in range(n):
            a = 100 + j * (n + 1) + i
            mesh.add_face([a, a + 1, a + n + 2, a + n + 1])
    supports = [100 + j * (n + 1) + i for j in range(n + 1) for i in range(n + 1) if j == 0 or i in (0, n)]
    return FormworkScene(membrane=mesh, supports=supports, effects=[{"type": "pressure", "pressure": 1000.0}],
                 material={"E": 5e7, "nu": 0.3, "thickness": 1e-3}, cables=cables)


def test_simulate_scene_with_an_edge_cable():
    from compas_pneuform import api
    from compas_pneuform.api import mesh_arrays
    from compas_pneuform.discrete.triangulation import triangulate

    n = 6
    edge = [100 + n * (n + 1) + i for i in range(n + 1)]
    total = 0.999  # the whole cable's rest length (m), shared by its 6 equal segments
    scene = edge_cable_scene([{"vertices": edge, "EA": 2e6, "rest_length": total}])
    mesh, report = api.simulate(scene)
    assert report["converged"]
    cab = report["cables"]
    assert cab["count"] == 1 and cab["segments"] == n and cab["slack_segments"] == 0
    assert cab["cables"][0]["rest_length"] == pytest.approx(total, rel=1e-14)
    # the same problem built by hand on the FEM model
    keys, V, _, faces = mesh_arrays(scene.membrane)
    T = triangulate(V, faces, scheme="shorter diagonal").triangles
    index = {k: i for i, k in enumerate(keys)}
    fixed = sorted(index[k] for k in scene.supports)
    pairs = [[index[edge[i]], index[edge[i + 1]]] for i in range(n)]
    model = MembraneModel(rest_vertices=V, triangles=T, fixed=fixed, E=5e7, nu=0.3, cables=pairs, wrinkling=True)
    res = model.solve(thickness=1e-3, pressure=1000.0, cable_EA=2e6, cable_rest_length=total / n)
    assert np.allclose(cab["cables"][0]["forces"], res.cable_forces, rtol=1e-9)
    assert cab["max_force"] == pytest.approx(res.cable_forces.max(), rel=1e-9)
    lengths = np.linalg.norm(np.diff(np.array([mesh.vertex_coordinates(k) for k in edge]), axis=0), axis=1)
    assert cab["max_strain"] == pytest.approx(np.max(lengths / (total / n) - 1), rel=1e-9)
    # the taut cable, anchored at the corners, holds the free edge down: without it the edge
    # billows up ~12x more at mid-span
    bare_mesh, bare = api.simulate(edge_cable_scene(None))
    assert "cables" not in bare and bare["converged"]
    mid = edge[n // 2]
    assert mesh.vertex_coordinates(mid)[2] < 0.2 * bare_mesh.vertex_coordinates(mid)[2]


def test_scene_cable_rest_lengths_scalar_list_and_default():
    from compas_pneuform.cables_scene import scene_cables

    X = np.array([[0, 0, 0], [1, 0, 0], [3, 0, 0], [3, 1, 0]], float)
    index = {10: 0, 11: 1, 12: 2, 13: 3}
    c = scene_cables([{"vertices": [10, 11, 12, 13], "EA": 5e5, "rest_length": 3.6}], index, X)
    assert np.allclose(c.rest_length, [0.9, 1.8, 0.9]) and c.rest_length.sum() == pytest.approx(3.6)
    assert c.pairs.tolist() == [[0, 1], [1, 2], [2, 3]] and np.all(c.EA == 5e5)
    c = scene_cables([{"vertices": [10, 11], "EA": 5e5, "rest_length": [0.5]},
                      {"vertices": ["12", 13], "EA": 1e6}], index, X)
    assert c.rest_length.tolist() == [0.5, 1.0] and c.owner.tolist() == [0, 1]


@pytest.mark.parametrize("cables, message", [
    ("edge", r"cables: expected a list"),
    ([{"vertices": [10, 11]}], r"cables\[0\]\.EA: missing"),
    ([{"vertices": [10, 11], "EA": 1.0}, {"vertices": [10], "EA": 1.0}], r"cables\[1\]\.vertices: expected a list of at least 2"),
    ([{"vertices": [10, 11], "EA": -1.0}], r"cables\[0\]\.EA: must be > 0"),
    ([{"vertices": [10, 11], "EA": float("nan")}], r"cables\[0\]\.EA: expected a finite number"),
    ([{"vertices": [10, 11, 12], "EA": 1.0, "rest_length": [1.0]}], r"cables\[0\]\.rest_length: expected one number .* or 2"),
    ([{"vertices": [10, 11, 12], "EA": 1.0, "rest_length": [1.0, 0.0]}], r"cables\[0\]\.rest_length\[1\]: must be > 0"),
    ([{"vertices": [10, 11, 11], "EA": 1.0}], r"cables\[0\]\.vertices\[2\]: vertex 11 repeats"),
    ([{"vertices": [10, 1.5], "EA": 1.0}], r"cables\[0\]\.vertices\[1\]: expected a vertex key"),
    ([{"vertices": [10, 11], "EA": 1.0, "ea": 2.0}], r"cables\[0\]\.ea: unknown field"),
    ([{"vertices": [10, 99], "EA": 1.0}], r"cables\[0\]\.vertices\[1\]: vertex 99 is not in the membrane"),
])
def test_scene_cable_errors_name_the_cable_and_field(cables, message):
    from compas_pneuform.cables_scene import scene_cables
    from compas_pneuform.errors import SceneError

    X = np.array([[0, 0, 0], [1, 0, 0], [3, 0, 0]], float)
    with pytest.raises(SceneError, match=message):
        scene_cables(cables, {10: 0, 11: 1, 12: 2}, X)


def test_scene_file_with_cables_round_trips(tmp_path):
    from compas_pneuform.scene import FormworkScene
    from compas_pneuform.errors import SceneError

    n = 6
    edge = [100 + n * (n + 1) + i for i in range(n + 1)]
    scene = edge_cable_scene([{"vertices": edge, "EA": 2e6, "rest_length": [1 / n] * n}])
    scene.to_json(tmp_path / "scene.json")
    back = FormworkScene.from_json(tmp_path / "scene.json")
    assert back.cables == scene.cables
    with pytest.raises(SceneError, match=r"cables\[0\]\.EA"):
        edge_cable_scene([{"vertices": edge, "EA": "stiff"}])


# -- peer -----------------------------------------------------------------------------------


@pytest.mark.parametrize("case", ["taut", "slack"])
def test_cable_net_agrees_with_kratos(case):
    """benchmarks/bench_cables.py on a small net, when Kratos' StructuralMechanicsApplication is installed."""
    import importlib.util
    import os
    import sys

    spec = importlib.util.find_spec("KratosMultiphysics")
    if spec is None or not any(os.path.isdir(os.path.join(d, "StructuralMechanicsApplication"))
                               for d in spec.submodule_search_locations):
        pytest.skip("KratosMultiphysics + KratosStructuralMechanicsApplication not installed")
    sys.path.insert(0, os.path.join(os.path.dirname(__file__), os.pardir, "benchmarks"))
    try:
        import bench_cables
    finally:
        sys.path.pop(0)
    ours = bench_cables.run_ours(8, case)
    kratos = bench_cables.kratos_subprocess(8, case, 1)
    assert ours["converged"] and kratos["converged"]
    assert np.max(np.abs(ours["x"] - np.array(kratos["x"]))) < 1e-6 * bench_cables.SPAN
    assert (ours["slack"] > 0) == (case == "slack") and ours["slack"] == kratos["slack"]
