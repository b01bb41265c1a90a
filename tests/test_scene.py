"""Scenes: JSON round trip, validation naming the key, supports, effects; the bundled vaults."""

import json
import math
import os

import compas
import compas.scene
import numpy as np
import pytest
from compas.datastructures import Mesh

from compas_pneuform.api import span
from compas_pneuform.errors import InputError
from compas_pneuform.errors import SceneError
from compas_pneuform.scene import DTYPE
from compas_pneuform import scene as scene_module
from compas_pneuform.scene import FormworkScene

DATA = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "data")
VAULTS = ["barrel_vault", "cross_vault", "creased_vault"]


def square(n=3, keys_from=0):
    vertices = [[i, j, 0.1 * i * j] for j in range(n + 1) for i in range(n + 1)]
    faces = [[j * (n + 1) + i, j * (n + 1) + i + 1, (j + 1) * (n + 1) + i + 1, (j + 1) * (n + 1) + i] for j in range(n) for i in range(n)]
    mesh = Mesh()
    for k, v in enumerate(vertices):
        mesh.add_vertex(key=k + keys_from, x=v[0], y=v[1], z=v[2], is_support=k == 0)
    for f in faces:
        mesh.add_face([k + keys_from for k in f])
    return mesh


EFFECTS = [
    {"type": "pressure", "pressure": 800.0},
    {"type": "concrete", "thickness": 0.02, "density": 1600.0},
    {"type": "point_loads", "loads": {"5": [0.0, 0.0, -10.0]}},
]


def test_round_trip_compas_json(tmp_path):
    scene = FormworkScene(target=square(), supports=[0, 3], effects=EFFECTS, material={"E": 5e7, "nu": 0.38, "thickness": 0.002},
                  membrane=square(2), thickness=[0.001, 0.002, 0.003, 0.004], materials=2, settings={"fit": {"maxiter": 7}})
    path = str(tmp_path / "scene.json")
    compas.json_dump(scene, path)
    back = compas.json_load(path)
    assert isinstance(back, FormworkScene)
    assert back.__data__.keys() == scene.__data__.keys()
    for key in ("supports", "effects", "material", "thickness", "materials", "settings"):
        assert getattr(back, key) == getattr(scene, key), key
    for key in ("target", "membrane"):
        a, b = getattr(scene, key), getattr(back, key)
        assert list(a.vertices()) == list(b.vertices())
        assert np.allclose([a.vertex_coordinates(k) for k in a.vertices()], [b.vertex_coordinates(k) for k in b.vertices()])
        assert [a.face_vertices(f) for f in a.faces()] == [b.face_vertices(f) for f in b.faces()]
    again = FormworkScene.from_json(path)  # the COMPAS form is also a scene file
    assert again.effects == scene.effects
    scene.to_json(str(tmp_path / "copy.json"))
    assert FormworkScene.from_json(str(tmp_path / "copy.json")).thickness == scene.thickness


def test_scene_file_with_relative_and_inline_meshes(tmp_path, monkeypatch):
    folder = tmp_path / "project"
    folder.mkdir()
    compas.json_dump(square(keys_from=10), str(folder / "target.json"))
    scene_file = folder / "vault.scene.json"
    scene_file.write_text(json.dumps({"target": "target.json", "membrane": square(1).__data__, "effects": EFFECTS[:2]}))
    monkeypatch.chdir(tmp_path)  # paths resolve against the scene's folder, not the working directory
    scene = FormworkScene.from_json(str(scene_file))
    assert sorted(scene.target.vertices())[0] == 10
    assert scene.membrane.number_of_faces() == 1
    assert scene.sources == [str(scene_file), os.path.join(str(folder), "target.json")]
    assert scene.pressure == 800.0
    assert scene.area_load == pytest.approx(0.02 * 1600 * 9.81)
    assert scene.effect("point_loads") is None and scene.point_loads(scene.target) is None
    assert scene.effect_types == ["pressure", "concrete"]


def test_missing_target_file_is_an_input_error(tmp_path):
    scene_file = tmp_path / "s.json"
    scene_file.write_text(json.dumps({"target": "nowhere.json"}))
    with pytest.raises(InputError, match="nowhere.json: file not found"):
        FormworkScene.from_json(str(scene_file))


@pytest.mark.parametrize("data, key", [
    ({"targte": None}, "unknown key 'targte'"),
    ({"effects": [{"type": "wind", "speed": 3}]}, r"effects\[0\].type: unknown effect 'wind'"),
    ({"effects": [{"type": "pressure"}]}, r"effects\[0\].pressure: expected a finite number"),
    ({"effects": [{"type": "pressure", "presure": 800}]}, r"effects\[0\].presure: unknown field of a 'pressure' effect"),
    ({"effects": [{"type": "concrete", "thickness": -0.02, "density": 1600}]}, r"effects\[0\].thickness: must be > 0"),
    ({"effects": [{"type": "pressure", "pressure": 1}, {"type": "pressure", "pressure": 2}]}, "listed twice"),
    ({"effects": [{"type": "point_loads", "loads": {"1": [0, 0]}}]}, r"effects\[0\].loads\['1'\]"),
    ({"supports": "edges"}, "supports: expected"),
    ({"material": {"E": 1e6, "nu": 0.7}}, "material.nu"),
    ({"material": {"E": float("nan")}}, "material.E"),
    ({"materials": 0}, "materials: expected a positive integer"),
    ({"thickness": [0.001, 0.0]}, r"thickness\[1\]: must be > 0"),
    ({"settings": {"maxiter": 3}}, "settings: expected"),
])
def test_validation_names_the_key(data, key):
    with pytest.raises(SceneError, match=key):
        FormworkScene.from_dict(data)


def test_thickness_must_match_membrane_faces():
    with pytest.raises(SceneError, match="thickness: 2 values for 9 membrane faces"):
        FormworkScene(membrane=square(3), thickness=[0.001, 0.002])


def test_supports():
    mesh = square(3, keys_from=100)
    assert FormworkScene(target=mesh).fixed_keys(mesh) == [100]
    assert FormworkScene(target=mesh, supports="boundary").fixed_keys(mesh) == sorted(set(mesh.vertices()) - {105, 106, 109, 110})
    assert FormworkScene(target=mesh, supports=[101, "102"]).fixed_keys(mesh) == [101, 102]
    with pytest.raises(SceneError, match="supports: vertex 7 is not in the mesh"):
        FormworkScene(target=mesh, supports=[7]).fixed_keys(mesh)
    for k in mesh.vertices():
        mesh.vertex_attribute(k, "is_support", False)
    with pytest.raises(SceneError, match="supports: no supports"):
        FormworkScene(target=mesh).fixed_keys(mesh)


def test_point_loads_in_vertex_order():
    mesh = square(1, keys_from=3)
    scene = FormworkScene(target=mesh, effects=[{"type": "point_loads", "loads": {"5": [1, 2, 3], 6: [0, 0, -4]}}])
    assert scene.point_loads(mesh).tolist() == [[0, 0, 0], [0, 0, 0], [1, 2, 3], [0, 0, -4]]
    bad = FormworkScene(target=mesh, effects=[{"type": "point_loads", "loads": {"99": [1, 2, 3]}}])
    with pytest.raises(SceneError, match="vertex 99"):
        bad.point_loads(mesh)


# -- the bundled vaults -------------------------------------------------------------


def angle_defects(mesh):
    """2 pi minus the corner angles around each interior vertex (> 0 synclastic, < 0 anticlastic)."""
    boundary = set(mesh.vertices_on_boundary())
    total = {k: 0.0 for k in mesh.vertices() if k not in boundary}
    for f in mesh.faces():
        keys = mesh.face_vertices(f)
        for i, k in enumerate(keys):
            if k in total:
                p, a, b = (np.array(mesh.vertex_coordinates(x)) for x in (k, keys[i - 1], keys[(i + 1) % len(keys)]))
                u, v = a - p, b - p
                total[k] += math.acos(np.clip(u @ v / np.linalg.norm(u) / np.linalg.norm(v), -1, 1))
    return {k: 2 * math.pi - angle for k, angle in total.items()}


@pytest.mark.parametrize("name", VAULTS)
def test_bundled_vaults_load(name):
    scene = FormworkScene.from_json(os.path.join(DATA, name + ".scene.json"))
    mesh = scene.target
    xyz = np.array([mesh.vertex_coordinates(k) for k in mesh.vertices()])
    assert 300 <= len(xyz) <= 1500
    assert 5.0 <= max(np.ptp(xyz[:, 0]), np.ptp(xyz[:, 1])) <= 15.0
    assert 1.5 <= np.ptp(xyz[:, 2]) <= 4.0
    assert scene.pressure > scene.area_load > 0
    assert scene.effect("concrete") == {"type": "concrete", "thickness": 0.02, "density": 1600.0}
    assert scene.material["nu"] == 0.38
    fixed = scene.fixed_keys(mesh)
    assert 5.0 <= span(xyz[[list(mesh.vertices()).index(k) for k in fixed]]) <= 20.0
    with open(os.path.join(DATA, name + ".json")) as f:
        raw = json.load(f)["data"]
    unloaded = [k for k, attr in raw["facedata"].items() if attr.get("_is_loaded") is False]
    assert mesh.number_of_faces() == len(raw["face"]) - len(unloaded)
    assert mesh.number_of_vertices() == len(raw["vertex"])


def test_barrel_is_developable_and_creased_vault_is_partly_anticlastic():
    barrel = FormworkScene.from_json(os.path.join(DATA, "barrel_vault.scene.json")).target
    assert max(abs(d) for d in angle_defects(barrel).values()) < 1e-3
    creased = FormworkScene.from_json(os.path.join(DATA, "creased_vault.scene.json")).target
    defects = np.array(list(angle_defects(creased).values()))
    assert (defects < -1e-3).sum() >= 10  # anticlastic along the creases
    assert (defects > 1e-3).sum() > (defects < -1e-3).sum()  # mostly synclastic bays
    # three sides supported, the fourth (x = 0) open
    xyz = {k: creased.vertex_coordinates(k) for k in creased.vertices()}
    free_boundary = [k for k in set(creased.vertices_on_boundary()) if not creased.vertex_attribute(k, "is_support")]
    assert free_boundary and all(abs(xyz[k][0]) < 1e-9 for k in free_boundary)
    supported_sides = {side for k in creased.vertices() if creased.vertex_attribute(k, "is_support")
                       for side, hit in (("y0", xyz[k][1] < 1e-9), ("y1", xyz[k][1] > 8 - 1e-9), ("x1", xyz[k][0] > 12 - 1e-9)) if hit}
    assert supported_sides == {"y0", "y1", "x1"}


#: Written by ``compas.json_dump(FormworkScene(...), path, pretty=True)`` with the class still named Scene
#: (commit 34a9653, 2026-12-15): the format every scene file had before the rename.
OLD_FILE = os.path.join(os.path.dirname(os.path.abspath(__file__)), "data", "scene_before_rename.json")


def test_old_scene_file_reads_and_writes_back_the_same_format(tmp_path):
    old = json.load(open(OLD_FILE))
    assert old["dtype"] == DTYPE == "compas_pneuform.scene/Scene"
    scene = compas.json_load(OLD_FILE)
    assert type(scene) is FormworkScene                        # no deprecated class on reading
    assert scene.supports == [0, 1, 3] and scene.materials == 2 and scene.settings == {"fit": {"maxiter": 7}}
    assert scene.pressure == 800.0 and scene.area_load == pytest.approx(0.02 * 1600.0 * 9.81, rel=1e-15)
    assert scene.target.vertex_coordinates(2) == [1.0, 1.0, 0.2]
    again = str(tmp_path / "again.json")
    compas.json_dump(scene, again, pretty=True)
    new = json.load(open(again))
    assert new["dtype"] == old["dtype"]
    assert set(new) == set(old) and set(new["data"]) == set(old["data"])
    for key in ("supports", "effects", "material", "materials", "settings", "cables", "thickness", "membrane"):
        assert new["data"][key] == old["data"][key], key
    assert new["data"]["target"]["data"]["vertex"] == old["data"]["target"]["data"]["vertex"]
    assert new["data"]["target"]["data"]["face"] == old["data"]["target"]["data"]["face"]
    assert type(FormworkScene.from_json(again)) is FormworkScene  # the scene-file reader takes it too


def test_old_name_warns_and_still_works():
    with pytest.warns(DeprecationWarning, match="FormworkScene"):
        scene = scene_module.Scene(target=square(), supports="boundary", effects=EFFECTS)
    assert isinstance(scene, FormworkScene)
    assert json.loads(compas.json_dumps(scene))["dtype"] == DTYPE
    assert type(compas.json_loads(compas.json_dumps(scene))) is FormworkScene
    assert FormworkScene is not compas.scene.Scene and scene_module.Scene is not compas.scene.Scene
