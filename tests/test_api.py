"""api.fit / api.simulate on small problems checked against independent computations."""

import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from compas.datastructures import Mesh

from compas_pneuform import api
from compas_pneuform.discrete.triangulation import triangulate
from compas_pneuform.errors import SceneError
from compas_pneuform.scene import FormworkScene


def grid_mesh(n, size=1.0, keys_from=0, z=None):
    """An n x n quad grid over [0, size]^2 (counter-clockwise from +z), vertex keys from ``keys_from``."""
    h = size / n
    mesh = Mesh()
    for j in range(n + 1):
        for i in range(n + 1):
            x, y = i * h, j * h
            mesh.add_vertex(key=keys_from + j * (n + 1) + i, x=x, y=y, z=0.0 if z is None else z(x, y))
    for j in range(n):
        for i in range(n):
            a = keys_from + j * (n + 1) + i
            mesh.add_face([a, a + 1, a + n + 2, a + n + 1])
    return mesh


def hanging_net(n=6, q=2.0, load=-3.0):
    """Independent linear FDM solve (scipy): boundary fixed, uniform q, vertical point loads."""
    mesh = grid_mesh(n, size=3.0, keys_from=100)
    keys = list(mesh.vertices())
    index = {k: i for i, k in enumerate(keys)}
    boundary = sorted({index[k] for k in mesh.vertices_on_boundary()})
    free = [i for i in range(len(keys)) if i not in boundary]
    edges = np.array([[index[u], index[v]] for u, v in mesh.edges()])
    m = np.arange(len(edges))
    C = sp.coo_matrix((np.r_[np.ones(len(edges)), -np.ones(len(edges))], (np.r_[m, m], np.r_[edges[:, 0], edges[:, 1]])),
                      shape=(len(edges), len(keys))).tocsr()
    D = C.T @ sp.diags(np.full(len(edges), q)) @ C
    xyz = np.array([mesh.vertex_coordinates(k) for k in keys])
    p = np.zeros(len(keys))
    p[free] = load
    z = np.zeros(len(keys))
    z[free] = spla.spsolve(D[free][:, free].tocsc(), p[free])
    for k in keys:
        mesh.vertex_attribute(k, "z", z[index[k]])
    loads = {str(keys[i]): [0.0, 0.0, load] for i in free}
    return mesh, loads, xyz, z, q


def test_fit_recovers_an_independently_solved_hanging_net():
    target, loads, xyz, z, q = hanging_net()
    scene = FormworkScene(target=target, supports="boundary", effects=[{"type": "point_loads", "loads": loads}])
    mesh, report = api.fit(scene)
    assert list(mesh.vertices()) == list(target.vertices())
    assert report["converged"] and report["effects"] == ["point_loads"]
    assert report["max_deviation"] < 1e-5 * report["span"]
    assert report["span"] == pytest.approx(3.0 * np.sqrt(2))  # the diagonal between corner supports
    for u, v in mesh.edges():
        length = np.linalg.norm(np.subtract(mesh.vertex_coordinates(u), mesh.vertex_coordinates(v)))
        assert mesh.edge_attribute((u, v), "length") == pytest.approx(length, rel=1e-9)
        assert mesh.edge_attribute((u, v), "force") == pytest.approx(mesh.edge_attribute((u, v), "q") * length, rel=1e-9)
    # the reactions carry the applied loads: sum R + sum P = 0
    R = np.array([mesh.vertex_attributes(k, ["rx", "ry", "rz"]) for k in mesh.vertices()])
    total = sum(np.array(v) for v in loads.values())
    assert np.allclose(R.sum(axis=0) + total, 0.0, atol=1e-6 * abs(total[2]))
    # no pressure and no area load: the check solve is a single linear solve
    assert report["equilibrium_iterations"] == 1 and report["load_steps"] <= 1
    deviation = np.array(mesh.vertices_attribute("deviation"))
    assert report["max_deviation"] == pytest.approx(deviation.max())
    # the vertex-to-vertex objective (a fit setting) recovers the net vertex by vertex
    scene.settings = {"fit": {"objective": "vertex"}}
    mesh, report = api.fit(scene)
    X = np.array([mesh.vertex_coordinates(k) for k in mesh.vertices()])
    assert np.allclose(X[:, :2], xyz[:, :2], atol=1e-4) and np.allclose(X[:, 2], z, atol=1e-4)
    active = [(u, v) for u, v in mesh.edges() if not (mesh.vertex_attribute(u, "is_support") and mesh.vertex_attribute(v, "is_support"))]
    assert np.allclose([mesh.edge_attribute(e, "q") for e in active], q, rtol=1e-3)


def test_fit_with_pressure_iterates_and_reports_it():
    target = grid_mesh(6, size=4.0, z=lambda x, y: 0.25 * np.sin(np.pi * x / 4) * np.sin(np.pi * y / 4))
    scene = FormworkScene(target=target, supports="boundary", effects=[{"type": "pressure", "pressure": 200.0}],
                  settings={"fit": {"maxiter": 30}})
    mesh, report = api.fit(scene)
    assert report["effects"] == ["pressure"]
    assert report["equilibrium_iterations"] > 1  # follower pressure: Newton iterations, not one linear solve
    assert report["pressure"] == 200.0 and report["area_load"] == 0.0
    X = np.array([mesh.vertex_coordinates(k) for k in mesh.vertices()])
    assert X[:, 2].max() > 0.1  # pressure along the +z normals of the counter-clockwise faces lifts it
    assert report["max_deviation_ratio"] == pytest.approx(report["max_deviation"] / report["span"])


def test_fit_settings_are_checked():
    target, loads, *_ = hanging_net(3)
    scene = FormworkScene(target=target, supports="boundary", effects=[{"type": "point_loads", "loads": loads}],
                  settings={"fit": {"maxiterations": 3}})
    with pytest.raises(SceneError, match="settings.fit.maxiterations: unknown setting"):
        api.fit(scene)


def test_span():
    assert api.span([[0, 0, 0], [10, 0, 5], [10, 6, 0], [0, 6, 0], [5, 3, 0]]) == pytest.approx(np.hypot(10, 6))
    assert api.span([[0, 0, 0], [1, 0, 0], [2, 0, 0]]) == 2.0  # collinear supports
    assert api.span([[1, 1, 1]]) == 0.0


def test_triangulate_keeps_orientation_and_owners():
    v = np.array([[0, 0, 0], [1, 0, 0], [1.2, 1, 0], [0, 1, 0], [2, 0.5, 0], [0.5, -1, 0]], dtype=float)
    tris, owner = triangulate(v, [[0, 1, 2, 3], [1, 4, 2], [0, 5, 4, 2, 3]], scheme="shorter diagonal")[1:3]
    assert owner.tolist() == [0, 0, 1, 2, 2, 2]
    area = lambda t: np.cross(v[t[1]] - v[t[0]], v[t[2]] - v[t[0]])[2] / 2  # noqa: E731
    assert all(area(t) > 0 for t in tris)  # counter-clockwise faces give counter-clockwise triangles
    assert sum(area(t) for t in tris[:2]) == pytest.approx(1.1)


# -- simulate -----------------------------------------------------------------------


def flat_membrane_scene(effects, n=6, keys_from=50, **kwargs):
    membrane = grid_mesh(n, size=2.0, keys_from=keys_from)
    return FormworkScene(membrane=membrane, supports="boundary", effects=effects,
                 material={"E": 5.0e6, "nu": 0.38, "thickness": 0.001}, **kwargs)


def test_simulate_pressure_inflates_and_keeps_keys():
    scene = flat_membrane_scene([{"type": "pressure", "pressure": 500.0}])
    mesh, report = api.simulate(scene)
    assert report["converged"] and report["effects"] == ["pressure"]
    assert list(mesh.vertices()) == list(scene.membrane.vertices())
    X = np.array([mesh.vertex_coordinates(k) for k in mesh.vertices()])
    rest = np.array(mesh.vertices_attribute("rest"))
    fixed = np.array(mesh.vertices_attribute("is_support"))
    assert np.allclose(X[fixed], rest[fixed])
    assert X[~fixed, 2].min() > 0  # pressure lifts every free vertex of the flat membrane
    # symmetric problem, symmetric answer: the centre is the highest point
    centre = list(mesh.vertices()).index(50 + 3 * 7 + 3)
    assert X[centre, 2] == pytest.approx(X[:, 2].max())
    assert all(mesh.face_attribute(f, "stress_max") > 0 for f in mesh.faces())

    assert report["iterations"] >= 1 and report["residual"] >= 0 and report["load_steps"] >= 1


def test_simulate_reactions_balance_the_pressure():
    mesh, _ = api.simulate(flat_membrane_scene([{"type": "pressure", "pressure": 500.0}]))
    # the supports carry the pressure resultant p * (plan area), whatever the deformed shape
    R = np.array([mesh.vertex_attributes(k, ["rx", "ry", "rz"]) for k in mesh.vertices()])
    assert abs(R[:, 2].sum()) == pytest.approx(500.0 * 2.0 * 2.0, rel=1e-6)
    assert np.allclose(R[:, :2].sum(axis=0), 0.0, atol=1e-6 * 2000.0)


def test_simulate_without_pressure_only_carries_the_concrete():
    scene = flat_membrane_scene([{"type": "concrete", "thickness": 0.02, "density": 1600.0}],
                                thickness=[0.001] * 36)
    mesh, report = api.simulate(scene)
    assert report["effects"] == ["concrete"] and report["pressure"] == 0.0
    X = np.array([mesh.vertex_coordinates(k) for k in mesh.vertices()])
    fixed = np.array(mesh.vertices_attribute("is_support"))
    assert X[~fixed, 2].max() < 0  # no pressure was applied: the weight pulls every free vertex down
    # the supports carry the concrete on the current (deformed) area
    keys = list(mesh.vertices())
    area = 0.0
    for f in mesh.faces():
        a, b, c, d = (X[keys.index(k)] for k in mesh.face_vertices(f))
        area += (np.linalg.norm(np.cross(b - a, c - a)) + np.linalg.norm(np.cross(c - a, d - a))) / 2
    R = np.array([mesh.vertex_attributes(k, ["rx", "ry", "rz"]) for k in mesh.vertices()])
    assert area > 4.0
    assert abs(R[:, 2].sum()) == pytest.approx(0.02 * 1600.0 * 9.81 * area, rel=1e-4)


def test_simulate_needs_membrane_and_material():
    with pytest.raises(SceneError, match="membrane"):
        api.simulate(FormworkScene(target=grid_mesh(2)))
    scene = FormworkScene(membrane=grid_mesh(2), supports="boundary", material={"E": 1e6})
    with pytest.raises(SceneError, match="material.nu"):
        api.simulate(scene)


def test_simulate_holds_supports_at_their_anchors(tmp_path):
    """A rest membrane 10 % smaller than its anchors (as the pipeline writes it): uniform stretch 1/0.9, exactly."""
    import compas

    rest = grid_mesh(4, size=2.0)
    for key in rest.vertices():
        x, y, _ = rest.vertex_coordinates(key)
        rest.vertex_attributes(key, "xyz", [1.0 + 0.9 * (x - 1.0), 1.0 + 0.9 * (y - 1.0), 0.0])
    for key in rest.vertices_on_boundary():
        x, y, _ = rest.vertex_coordinates(key)
        rest.vertex_attribute(key, "is_support", True)
        rest.vertex_attribute(key, "anchor", [1.0 + (x - 1.0) / 0.9, 1.0 + (y - 1.0) / 0.9, 0.0])
    compas.json_dump(rest, tmp_path / "rest.json")
    scene = FormworkScene.from_dict({"membrane": "rest.json", "supports": "mesh", "effects": [],
                             "material": {"E": 5e6, "nu": 0.38, "thickness": 1e-3}}, folder=str(tmp_path))
    deformed, report = api.simulate(scene)
    assert report["converged"]
    for key in rest.vertices():
        x, y, _ = rest.vertex_coordinates(key)
        expected = [1.0 + (x - 1.0) / 0.9, 1.0 + (y - 1.0) / 0.9, 0.0]
        assert deformed.vertex_coordinates(key) == pytest.approx(expected, abs=1e-9)
