"""Hard meshes at the boundary: slivers, zero areas, duplicates, orientation, openings, non-manifold."""

import json

import compas
import numpy as np
import pytest
from hard_helpers import fdm_residual, grid, mesh_of

from compas_pneuform import api, cli, io
from compas_pneuform.errors import InputError
from compas_pneuform.discrete.checks import check_mesh, orient_faces

P = 50.0  # Pa


def mesh_json(V, F, path, supports=(), unloaded=()):
    mesh = mesh_of(V, F, supports)
    for f in unloaded:
        mesh.face_attribute(f, "_is_loaded", False)
    compas.json_dump(mesh, str(path))
    return str(path)


def scene_file(tmp_path, target, pressure=P, supports="boundary", settings=None):
    path = tmp_path / "case.scene.json"
    path.write_text(json.dumps({"target": target, "supports": supports,
                                "effects": [{"type": "pressure", "pressure": pressure}],
                                "settings": {"fit": settings or {"maxiter": 30}}}))
    return str(path)


def run_cli(argv, capsys):
    code = cli.main(argv)
    err = capsys.readouterr().err.strip()
    return code, err


def test_sliver_is_accepted_and_the_fit_is_in_equilibrium(tmp_path):
    V, F = grid(4, 4, dx=0.5, z=lambda x, y: 0.2 - 0.05 * ((x - 1) ** 2 + (y - 1) ** 2))
    V[7, 1] = V[2, 1] + 1e-3  # vertex 7 (interior, row 1) nearly onto the row below: slivers next to it
    tris = [[a, b, c] for a, b, c, d in F for a, b, c in ((a, b, c), (a, c, d))]
    path = mesh_json(V, tris, tmp_path / "sliver.json")
    mesh, report = api.fit(scene_file(tmp_path, path))
    assert report["converged"] and np.isfinite(report["max_deviation"])
    keys, X, E, faces = api.mesh_arrays(mesh)
    q = np.array([mesh.edge_attribute((keys[u], keys[v]), "q") for u, v in E])
    fixed = [i for i, k in enumerate(keys) if mesh.vertex_attribute(k, "is_support")]
    free = np.setdiff1d(np.arange(len(keys)), fixed)
    r = fdm_residual(X, E, q, faces, pressure=P)
    assert np.abs(r[free]).max() <= 1e-7 * np.abs(q * np.linalg.norm(X[E[:, 0]] - X[E[:, 1]], axis=1)).max()


def test_near_zero_area_face_is_refused_by_name(tmp_path, capsys):
    V, F = grid(2, 2)
    V = np.vstack([V, [[0.5, -1e-9, 0]]])  # vertex 9, 1e-9 m below the edge (0, 1)
    path = mesh_json(V, [[0, 9, 1]] + F, tmp_path / "zero.json")  # face 0 = (0, 9, 1): near-zero area
    with pytest.raises(InputError, match=r"zero.json: face 0 has \(near\) zero area"):
        io.read_mesh(path)
    code, err = run_cli(["fit", scene_file(tmp_path, path), "-o", str(tmp_path / "o.json")], capsys)
    assert code == 2 and "\n" not in err and "face 0 has (near) zero area" in err
    V[9, 1] = -1e-3  # a 1e-3 sliver is accepted
    assert io.read_mesh(mesh_json(V, [[0, 9, 1]] + F, tmp_path / "sliver.json")).number_of_faces() == 5


def test_duplicate_vertices_are_refused_naming_both(tmp_path, capsys):
    V, F = grid(2, 2)
    V = np.vstack([V, V[[1, 4, 7]]])  # unwelded seam along x = 1: right half uses 9, 10, 11
    F = [F[0], [9, 2, 5, 10], F[2], [10, 5, 8, 11]]
    path = mesh_json(V, F, tmp_path / "seam.json")
    with pytest.raises(InputError, match=r"seam.json: vertices 1 and 9 coincide .* weld them"):
        io.read_mesh(path)
    code, err = run_cli(["fit", scene_file(tmp_path, path), "-o", str(tmp_path / "o.json")], capsys)
    assert code == 2 and "\n" not in err and "coincide" in err


def test_inconsistent_orientation_names_the_faces_to_flip_and_flipping_them_works(tmp_path):
    V, F = grid(4, 3, z=lambda x, y: 0.1 * np.sin(x) * np.sin(y))
    flipped = [1, 6, 7]
    bad = [f[::-1] if i in flipped else f for i, f in enumerate(F)]
    assert orient_faces(bad) == flipped
    path = mesh_json(V, bad, tmp_path / "flip.json")
    with pytest.raises(InputError, match=r"reverse faces 1, 6, 7 \(3 of 12 faces\)"):
        io.read_mesh(path)
    fixed = [f[::-1] if i in flipped else f for i, f in enumerate(bad)]
    assert io.read_mesh(mesh_json(V, fixed, tmp_path / "ok.json")).number_of_faces() == 12


def test_moebius_strip_is_not_orientable():
    n = 12
    t = np.arange(n) * 2 * np.pi / n
    V = []
    for s in (-0.2, 0.2):
        V += [[(1 + s * np.cos(a / 2)) * np.cos(a), (1 + s * np.cos(a / 2)) * np.sin(a), s * np.sin(a / 2)] for a in t]
    F = [[i, (i + 1) % n, n + (i + 1) % n, n + i] for i in range(n - 1)] + [[n - 1, n, 0, 2 * n - 1]]
    with pytest.raises(InputError, match="not orientable"):
        check_mesh(np.array(V), F)


def test_non_manifold_edge_and_vertex_are_refused(tmp_path, capsys):
    V, F = grid(2, 2)
    V = np.vstack([V, [[1, 1, 1]]])
    fin = F + [[1, 4, 9]]
    with pytest.raises(InputError, match=r"non-manifold edge \(1, 4\) is shared by 3 faces"):
        check_mesh(V, fin)
    bowtie = [[0, 1, 4, 3], [4, 5, 8, 7]]  # two quads touching only at vertex 4
    with pytest.raises(InputError, match="non-manifold vertex 4: 2 separate fans"):
        check_mesh(V, bowtie)
    path = mesh_json(V[:9], bowtie, tmp_path / "bowtie.json")
    code, err = run_cli(["fit", scene_file(tmp_path, path), "-o", str(tmp_path / "o.json")], capsys)
    assert code == 2 and "\n" not in err and "non-manifold vertex 4" in err


@pytest.mark.parametrize("value", ["NaN", "Infinity", "-Infinity"])
def test_non_finite_coordinates_are_refused(tmp_path, value, capsys):
    V, F = grid(2, 2)
    path = mesh_json(V, F, tmp_path / "nan.json")
    text = open(path).read()
    data = json.loads(text)
    data["data"]["vertex"]["4"]["z"] = "@@"
    open(path, "w").write(json.dumps(data).replace('"@@"', value))
    with pytest.raises(InputError, match="vertex 4 has coordinate z="):
        io.read_mesh(path)
    code, err = run_cli(["fit", scene_file(tmp_path, path), "-o", str(tmp_path / "o.json")], capsys)
    assert code == 2 and "\n" not in err and "vertex 4" in err


def test_normals_pointing_down_under_pressure_are_refused(tmp_path):
    V, F = grid(3, 3, z=lambda x, y: 0.1 * x * (3 - x) * y * (3 - y) / 2)
    down = mesh_json(V, [f[::-1] for f in F], tmp_path / "down.json")
    with pytest.raises(InputError, match="face normals point down .* reverse the orientation"):
        api.fit(scene_file(tmp_path, down))
    mesh, report = api.fit(scene_file(tmp_path, mesh_json(V, F, tmp_path / "up.json")))
    assert report["converged"]


def test_opening_faces_carry_no_load(tmp_path):
    """A RhinoVAULT opening (a face with _is_loaded false) is dropped: the supports carry exactly the
    pressure on the loaded plan area (the boundary, the opening's rim included, is fixed)."""
    n, dx = 5, 0.4
    V, F = grid(n, n, dx=dx, z=lambda x, y: 0.3 * np.sin(np.pi * x / 2) * np.sin(np.pi * y / 2))
    hole = 12  # the middle face
    path = mesh_json(V, F, tmp_path / "open.json", unloaded=[hole])
    mesh = io.read_mesh(path)
    assert mesh.number_of_faces() == n * n - 1 and mesh.number_of_vertices() == (n + 1) ** 2
    out, report = api.fit(scene_file(tmp_path, path))
    assert report["converged"] and report["faces"] == n * n - 1
    rz = sum(out.vertex_attribute(k, "rz") for k in out.vertices())
    assert abs(rz) == pytest.approx(P * (n * n - 1) * dx * dx, rel=1e-8)
    assert all(out.vertex_attribute(k, "is_support") for k in F[hole])
