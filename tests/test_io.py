"""Reading every target format, and the atomic writers (files are built here, in tmp_path)."""

import json
import math
import os

import compas
import meshio
import numpy as np
import pytest
from compas.datastructures import Mesh

from compas_pneuform import io
from compas_pneuform.errors import InputError


def grid(nx=4, ny=3, dx=1.0, dy=1.0):
    """Vertices (x-fastest) and counter-clockwise quad faces of an (nx x ny)-cell grid, z = a bump."""
    vertices = [[i * dx, j * dy, math.sin(math.pi * j / ny)] for j in range(ny + 1) for i in range(nx + 1)]
    faces = [[j * (nx + 1) + i, j * (nx + 1) + i + 1, (j + 1) * (nx + 1) + i + 1, (j + 1) * (nx + 1) + i] for j in range(ny) for i in range(nx)]
    return vertices, faces


def diagram_data(vertices, faces, *, supports=(), z=True, openings=(), legacy=False, flag="is_support"):
    """Mesh data as a TNA diagram writes it: string keys, default attributes, openings unloaded."""
    vertex = {str(i): {"x": v[0], "y": v[1], "z": v[2] if z else 0.0, flag: i in supports} for i, v in enumerate(vertices)}
    face = {str(i): f for i, f in enumerate(list(faces) + list(openings))}
    facedata = {str(len(faces) + i): {"_is_loaded": False} for i in range(len(openings))}
    defaults = ({"x": 0.0, "y": 0.0, "z": 0.0, flag: False}, {"q": 1.0}, {"_is_loaded": True})
    if legacy:
        return {"attributes": {}, "dva": defaults[0], "dea": defaults[1], "dfa": defaults[2], "vertex": vertex, "face": face,
                "facedata": facedata, "edgedata": {}, "max_int_key": len(vertices) - 1, "max_int_fkey": len(face) - 1}
    return {"attributes": {}, "default_vertex_attributes": defaults[0], "default_edge_attributes": defaults[1],
            "default_face_attributes": defaults[2], "vertex": vertex, "face": face, "facedata": facedata, "edgedata": {},
            "max_vertex": len(vertices) - 1, "max_face": len(face) - 1}


def barrel_session():
    """A small synthetic compas_rv session: Pattern, FormDiagram (flat), ThrustDiagram (3D), ForceDiagram."""
    nx, ny = 4, 3
    vertices, faces = grid(nx, ny)
    supports = [i for i, v in enumerate(vertices) if v[1] in (0.0, float(ny))]  # the two long sides
    ends = [[j * (nx + 1) for j in range(ny + 1)][::-1], [j * (nx + 1) + nx for j in range(ny + 1)]]  # open ends
    items = [
        {"dtype": "compas_rv.datastructures/Pattern", "data": diagram_data(vertices, faces, z=False), "guid": "a"},
        {"dtype": "compas_rv.datastructures/FormDiagram", "data": diagram_data(vertices, faces, supports=supports, z=False, openings=ends), "guid": "b"},
        {"dtype": "compas_rv.datastructures/ThrustDiagram", "data": diagram_data(vertices, faces, supports=supports, openings=ends), "guid": "c"},
        {"dtype": "compas_rv.datastructures/ForceDiagram", "data": diagram_data(vertices[:4], [[0, 1, 2, 3]]), "guid": "d"},
    ]
    session = {"data": {}, "scene": {"dtype": "compas.scene/Scene", "data": {"name": "Scene", "root": {"name": "ROOT", "children": []}, "items": items}},
               "settings": {"tna": {}}}
    return session, vertices, faces, supports


def dump(obj, path):
    with open(path, "w") as f:
        json.dump(obj, f)
    return str(path)


def coordinates(mesh):
    return np.array([mesh.vertex_coordinates(k) for k in sorted(mesh.vertices())])


def support_keys(mesh):
    return sorted(k for k in mesh.vertices() if mesh.vertex_attribute(k, "is_support"))


# -- formats ---------------------------------------------------------------------


def test_rhinovault_session_uses_thrustdiagram_and_drops_openings(tmp_path):
    session, vertices, faces, supports = barrel_session()
    mesh = io.read_mesh(dump(session, tmp_path / "session.json"))
    assert mesh.number_of_vertices() == len(vertices)  # the openings' vertices are kept
    assert mesh.number_of_faces() == len(faces)  # the two unloaded end faces are dropped
    assert sorted(len(mesh.face_vertices(f)) for f in mesh.faces()) == [4] * len(faces)
    assert np.allclose(coordinates(mesh), vertices)  # 3D thrust network, not the flat form diagram
    assert coordinates(mesh)[:, 2].max() > 0.8
    assert support_keys(mesh) == sorted(supports)


def test_session_without_thrustdiagram_is_an_error(tmp_path):
    session, *_ = barrel_session()
    session["scene"]["data"]["items"] = [i for i in session["scene"]["data"]["items"] if "Thrust" not in i["dtype"]]
    with pytest.raises(InputError, match="no ThrustDiagram"):
        io.read_mesh(dump(session, tmp_path / "s.json"))


def test_compas_tna_formdiagram(tmp_path):
    from compas_tna.diagrams import FormDiagram

    form = FormDiagram.create_ortho(x_span=(0, 4), y_span=(0, 3), nx=4, ny=3, supports="corners")
    for k in form.vertices():
        x, y = form.vertex_attributes(k, "xy")
        form.vertex_attribute(k, "z", x * (4 - x) * y * (3 - y) / 10)
    form.add_face([0, 5, 10, 15][::-1], _is_loaded=False)  # an opening along the side x = 0
    path = str(tmp_path / "form.json")
    compas.json_dump(form, path)
    mesh = io.read_mesh(path)
    assert mesh.number_of_faces() == 12
    assert support_keys(mesh) == sorted(form.supports())
    assert np.allclose(coordinates(mesh), [form.vertex_coordinates(k) for k in sorted(form.vertices())])


def test_legacy_rhinovault2_session_with_anchors(tmp_path):
    vertices, faces = grid(3, 2)
    thrust = diagram_data(vertices, faces, supports=[0, 3, 8, 11], legacy=True, flag="is_anchor", openings=[[4, 0, 8][::-1]])
    form = diagram_data(vertices, faces, supports=[0, 3, 8, 11], legacy=True, flag="is_anchor", z=False)
    session = {"data": {"form": {"dtype": "compas_rv2.datastructures/FormDiagram", "value": form},
                        "thrust": {"dtype": "compas_rv2.datastructures/ThrustDiagram", "value": thrust}}, "settings": {}}
    mesh = io.read_mesh(dump(session, tmp_path / "rv2.json"))
    assert support_keys(mesh) == [0, 3, 8, 11]
    assert mesh.number_of_faces() == len(faces)
    assert np.allclose(coordinates(mesh), vertices)


def test_plain_compas_mesh_and_is_fixed(tmp_path):
    vertices, faces = grid(2, 2)
    mesh = Mesh.from_vertices_and_faces(vertices, faces)
    mesh.vertex_attribute(4, "is_fixed", True)
    path = str(tmp_path / "mesh.json")
    compas.json_dump(mesh, path)
    back = io.read_mesh(path)
    assert support_keys(back) == [4]
    assert np.allclose(coordinates(back), vertices)
    assert [back.face_vertices(f) for f in back.faces()] == faces


@pytest.mark.parametrize("ext", ["obj", "ply", "vtu"])
def test_meshio_formats(tmp_path, ext):
    vertices, faces = grid(3, 2)
    path = str(tmp_path / ("m." + ext))
    point_data = {"is_support": np.array([1.0 if v[1] == 0 else 0.0 for v in vertices])} if ext == "vtu" else {}
    meshio.write(path, meshio.Mesh(np.array(vertices), [("quad", np.array(faces))], point_data=point_data))
    mesh = io.read_mesh(path)
    assert mesh.number_of_faces() == len(faces)
    assert np.allclose(coordinates(mesh), vertices, atol=1e-6)
    assert [mesh.face_vertices(f) for f in mesh.faces()] == faces
    if ext == "vtu":
        assert support_keys(mesh) == [0, 1, 2, 3]


# -- bad input -------------------------------------------------------------------


def test_bad_inputs_name_file_and_problem(tmp_path):
    vertices, faces = grid(2, 2)
    data = diagram_data(vertices, faces)
    with pytest.raises(InputError, match="missing.json: file not found"):
        io.read_mesh(str(tmp_path / "missing.json"))
    bad = tmp_path / "bad.json"
    bad.write_text('{"vertex": {')
    with pytest.raises(InputError, match="bad.json: not valid JSON"):
        io.read_mesh(str(bad))
    nan = json.loads(json.dumps(data))
    nan["vertex"]["4"]["z"] = float("nan")
    with pytest.raises(InputError, match="nan.json: vertex 4 has coordinate z=nan"):
        io.read_mesh(dump(nan, tmp_path / "nan.json"))
    empty = dict(data, face={})
    with pytest.raises(InputError, match="empty.json: mesh has no"):
        io.read_mesh(dump(empty, tmp_path / "empty.json"))
    allopen = dict(data, facedata={k: {"_is_loaded": False} for k in data["face"]})
    with pytest.raises(InputError, match="no \\(loaded\\) faces"):
        io.read_mesh(dump(allopen, tmp_path / "open.json"))
    fin = dict(data, face=dict(data["face"], **{"9": [1, 4, 6]}))  # a third face on the interior edge (1, 4)
    with pytest.raises(InputError, match=r"fin.json: non-manifold edge \(1, 4\) is shared by 3 faces"):
        io.read_mesh(dump(fin, tmp_path / "fin.json"))
    flipped = dict(data, face=dict(data["face"], **{"1": data["face"]["1"][::-1]}))
    with pytest.raises(InputError, match="faces 0 and 1 have opposite orientation"):
        io.read_mesh(dump(flipped, tmp_path / "flip.json"))
    missing = dict(data, face=dict(data["face"], **{"1": [1, 2, 99]}))
    with pytest.raises(InputError, match="missing vertex 99"):
        io.read_mesh(dump(missing, tmp_path / "mv.json"))
    with pytest.raises(InputError, match="unknown mesh format '.dxf'"):
        io.read_mesh(str(tmp_path / "x.dxf"))
    with pytest.raises(InputError, match="no mesh found"):
        io.read_mesh(dump({"hello": [1, 2]}, tmp_path / "nomesh.json"))
    garbage = tmp_path / "g.obj"
    garbage.write_bytes(b"\x00\xff not an obj")
    with pytest.raises(InputError, match="g.obj"):
        io.read_mesh(str(garbage))


# -- writers ---------------------------------------------------------------------


def test_atomic_writers(tmp_path):
    path = tmp_path / "sub" / "out.json"
    io.write_json_atomic({"a": [1.5, 2]}, path)
    assert json.loads(path.read_text()) == {"a": [1.5, 2]}
    io.write_text_atomic("hello\n", path)
    assert path.read_text() == "hello\n"
    with pytest.raises(TypeError):  # not serialisable: the old file stays, no temporary file is left
        io.write_json_atomic({"a": object()}, path)
    assert path.read_text() == "hello\n"
    assert os.listdir(path.parent) == ["out.json"]
    mesh = Mesh.from_vertices_and_faces([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]])
    io.write_json_atomic(mesh, path)
    assert io.read_mesh(str(path)).number_of_faces() == 1


def test_writers_refuse_to_overwrite_inputs(tmp_path):
    src = tmp_path / "target.json"
    src.write_text('{"keep": true}')
    before = src.read_bytes()
    with pytest.raises(InputError, match="refusing to overwrite an input file"):
        io.write_json_atomic({"x": 1}, str(src), inputs=[str(src)])
    with pytest.raises(InputError, match="refusing"):  # the same file under another name
        io.write_bytes_atomic(b"x", str(tmp_path / "." / "target.json"), inputs=[str(src)])
    assert src.read_bytes() == before


def test_rest_mesh_keeps_its_dead_concrete_and_rejects_a_bad_one(tmp_path):
    """A pipeline rest mesh's concrete (mesh attributes concrete/area_load, vertex concrete_load in N)
    survives reading; a mesh with only area_load (a fitted network) reads too; nonsense is an error."""
    mesh = Mesh.from_vertices_and_faces([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]])
    mesh.vertex_attribute(1, "concrete_load", [0.0, 0.0, -5.0])
    mesh.attributes.update({"concrete": "dead", "area_load": 313.92})
    path = str(tmp_path / "rest.json")
    compas.json_dump(mesh, path)
    back = io.read_mesh(path)
    assert back.attributes["concrete"] == "dead" and back.attributes["area_load"] == 313.92
    assert back.vertex_attribute(1, "concrete_load") == [0.0, 0.0, -5.0]
    del mesh.attributes["concrete"]
    compas.json_dump(mesh, path)
    assert "concrete" not in io.read_mesh(path).attributes
    mesh.attributes["concrete"] = "wet"
    compas.json_dump(mesh, path)
    with pytest.raises(InputError, match="concrete='wet'"):
        io.read_mesh(path)
    mesh.attributes["concrete"] = "dead"
    mesh.vertex_attribute(1, "concrete_load", [0.0, "x", -5.0])
    compas.json_dump(mesh, path)
    with pytest.raises(InputError, match="vertex 1 has concrete_load"):
        io.read_mesh(path)


def test_rest_mesh_keeps_its_face_thickness_and_rejects_a_bad_one(tmp_path):
    """A face attribute ``thickness`` (m) survives reading (simulate uses it when the scene gives no
    per-face list); a non-positive or non-numeric one names the face."""
    mesh = Mesh.from_vertices_and_faces([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], [[0, 1, 2], [1, 3, 2]])
    mesh.face_attribute(0, "thickness", 1.2e-3)
    path = str(tmp_path / "rest.json")
    compas.json_dump(mesh, path)
    back = io.read_mesh(path)
    assert back.face_attribute(0, "thickness") == 1.2e-3 and back.face_attribute(1, "thickness") is None
    for bad in (0.0, -1e-3, "1mm", float("nan")):
        mesh.face_attribute(1, "thickness", bad)
        compas.json_dump(mesh, path)
        with pytest.raises(InputError, match="face 1 has thickness"):
            io.read_mesh(path)


def test_a_scene_read_back_from_its_file_solves_as_the_scene_in_memory(tmp_path):
    """JSON written with sorted keys lists the vertices 0, 1, 10, 11, ..., 2, 20, ...: read back, the
    mesh is numbered in key order as in memory, so the fit takes the same path, bit for bit."""
    from compas_pneuform import api
    from compas_pneuform.scene import FormworkScene

    n = 4
    V = [[i * 0.75, j * 0.625, 0.7 * (1 - (2 * i / n - 1) ** 2) * (1 - (2 * j / n - 1) ** 2) * (0.8 + 0.1 * i)]
         for j in range(n + 1) for i in range(n + 1)]
    F = [[j * (n + 1) + i, j * (n + 1) + i + 1, (j + 1) * (n + 1) + i + 1, (j + 1) * (n + 1) + i] for j in range(n) for i in range(n)]
    effects = [{"type": "pressure", "pressure": 1000.0}, {"type": "concrete", "thickness": 0.02, "density": 1600.0}]
    memory = FormworkScene(target=Mesh.from_vertices_and_faces(V, F), supports="boundary", effects=effects)
    path = str(tmp_path / "scene.json")
    memory.to_json(path)
    with open(path) as f:
        assert list(json.load(f)["data"]["target"]["data"]["vertex"])[:3] == ["0", "1", "10"]  # what the file holds
    read = FormworkScene.from_json(path)
    assert list(read.target.vertices()) == list(range(len(V)))
    assert list(read.target.faces()) == list(range(len(F)))
    (a, ra), (b, rb) = api.fit(memory), api.fit(read)
    assert ra["converged"] and ra["iterations"] == rb["iterations"]
    for u, v in a.edges():
        assert a.edge_attribute((u, v), "q") == b.edge_attribute((u, v), "q")
