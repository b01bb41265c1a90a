"""Colour maps, legends and the compas.scene registration of the result-mesh scene object."""

import ast
import inspect
import json
import math

import compas_pneuform
import pytest
from compas.colors import Color
from compas.datastructures import Mesh
from compas.plugins import PluginValidator
from compas.plugins import plugin_manager
from compas.scene import Scene as CompasScene
from compas.scene import get_sceneobject_cls

from compas_pneuform import colors
from compas_pneuform import drawing
from compas_pneuform.interop import ghpython


def rgb(color):
    return tuple(round(c, 9) for c in color.rgb)


def test_deviation_endpoints_midpoint_quarter():
    out = colors.deviation_colors([0.0, 0.01, 0.02, 0.005, 0.015], vmax=0.02)
    assert rgb(out[0]) == (0.0, 0.0, 1.0)          # 0 m: blue
    assert rgb(out[1]) == (1.0, 1.0, 0.0)          # vmax/2: yellow
    assert rgb(out[2]) == (1.0, 0.0, 0.0)          # vmax: red
    assert rgb(out[3]) == (0.5, 0.5, 0.5)          # vmax/4: halfway blue -> yellow
    assert rgb(out[4]) == (1.0, 0.5, 0.0)          # 3 vmax/4: halfway yellow -> red


def test_deviation_default_range_clamp_and_nan():
    out = colors.deviation_colors([0.0, 0.04, float("nan"), None, -1.0, 0.08])
    assert rgb(out[0]) == (0.0, 0.0, 1.0)
    assert rgb(out[1]) == (1.0, 1.0, 0.0)          # default vmax is the largest finite value (0.08)
    assert out[2] is colors.MISSING and out[3] is colors.MISSING
    assert rgb(out[4]) == (0.0, 0.0, 1.0)          # clamped at 0
    assert rgb(out[5]) == (1.0, 0.0, 0.0)
    assert [rgb(c) for c in colors.deviation_colors([0.0, 0.0])] == [(0.0, 0.0, 1.0)] * 2   # empty range
    assert rgb(colors.deviation_colors([5.0], vmax=1.0)[0]) == (1.0, 0.0, 0.0)            # clamped at vmax


def test_ghpython_deviation_colors_uses_the_colour_module():
    values = [0.0, 0.003, 0.01, 0.0071]
    assert [c.hex for c in ghpython.deviation_colors(values)] == [c.hex for c in colors.deviation_colors(values)]
    assert [c.hex for c in ghpython.deviation_colors([0.0, 0.5, 1.0])] == ["#0000ff", "#ffff00", "#ff0000"]


def test_thickness_range_of_the_data():
    stops = colors.COLORMAPS["thickness"][0]
    out = colors.thickness_colors([0.8, 1.0, 1.2])
    assert rgb(out[0]) == stops[0] and rgb(out[2]) == stops[2]
    assert rgb(out[1]) == stops[1]                  # midpoint of [0.8, 1.2]
    half = colors.thickness_colors([0.9], vmin=0.8, vmax=1.2)[0]
    assert rgb(half) == tuple(round((a + b) / 2, 9) for a, b in zip(stops[0], stops[1]))


def test_cables_and_negative_force():
    out = colors.cable_colors([0.0, 500.0, 1000.0])
    stops = colors.COLORMAPS["cables"][0]
    assert [rgb(c) for c in out] == [stops[0], stops[1], stops[2]]
    with pytest.raises(ValueError, match=r"cables\[1\]"):
        colors.cable_colors([1.0, -2.0])


def test_groups_categorical_and_bad_label():
    out = colors.group_colors([0, 1, 2, 0, None, 2.0, len(colors.GROUPS)])
    assert rgb(out[0]) == colors.GROUPS[0] and rgb(out[1]) == colors.GROUPS[1]
    assert len({rgb(c) for c in out[:3]}) == 3
    assert out[3].hex == out[0].hex and out[5].hex == out[2].hex and out[6].hex == out[0].hex
    assert out[4] is colors.MISSING
    with pytest.raises(ValueError, match=r"groups\[1\]"):
        colors.group_colors([0, -1])
    with pytest.raises(ValueError, match=r"groups\[0\]"):
        colors.group_colors(["a"])


def test_legends_carry_values_and_units():
    entries = colors.legend("deviation", 0.0, 0.02, n=5)
    assert [label for label, _ in entries] == ["0 m", "0.005 m", "0.01 m", "0.015 m", "0.02 m"]
    assert all(isinstance(c, Color) for _, c in entries)
    assert rgb(entries[2][1]) == (1.0, 1.0, 0.0)
    assert [label for label, _ in colors.legend("cables", 0.0, 1500.0, n=3)] == ["0 N", "750 N", "1500 N"]
    assert [label for label, _ in colors.legend("thickness", 0.8, 1.2, n=3)] == ["0.8 t/t0", "1 t/t0", "1.2 t/t0"]
    groups = colors.group_legend([2, 0, 2], thickness=[0.0015, 0.002, 0.0031])
    assert [label for label, _ in groups] == ["group 0: 0.0015 m", "group 2: 0.0031 m"]
    assert rgb(groups[1][1]) == colors.GROUPS[2]
    with pytest.raises(ValueError, match="kind"):
        colors.legend("pressure", 0.0, 1.0)


def test_colour_modules_import_no_numpy():
    """colors and drawing import nothing of numpy themselves (compas decides that on its own)."""
    for module in (colors, drawing):
        tree = ast.parse(inspect.getsource(module))
        names = [alias.name for node in ast.walk(tree) if isinstance(node, ast.Import) for alias in node.names]
        names += [node.module or "" for node in ast.walk(tree) if isinstance(node, ast.ImportFrom)]
        assert not [n for n in names if n.split(".")[0] in ("numpy", "scipy", "Rhino", "compas_rhino")], names


SELECTOR = PluginValidator(plugin_manager)


def test_plugins_declared_and_discovered():
    assert "compas_pneuform.drawing" in compas_pneuform.__all_plugins__
    rhino = drawing.register_scene_objects_rhino.__plugin_spec__
    assert rhino["extension_point_url"].endswith("/factories/register_scene_objects")
    assert rhino["pluggable_name"] == "register_scene_objects"
    assert rhino["requires"] == ["Rhino"]
    base = drawing.register_scene_objects.__plugin_spec__
    assert base["pluggable_name"] == "register_scene_objects" and not base["requires"]
    # compas finds both through the package's __all_plugins__; only the base one is selectable without Rhino
    found = {p.id: p for p in plugin_manager.registry[rhino["extension_point_url"]]}
    base_plugin = found["compas_pneuform.drawing.register_scene_objects"]
    rhino_plugin = found["compas_pneuform.drawing.register_scene_objects_rhino"]
    assert SELECTOR.is_plugin_selectable(base_plugin)
    assert not SELECTOR.is_plugin_selectable(rhino_plugin)


def result_mesh():
    mesh = Mesh.from_vertices_and_faces([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], [[0, 1, 2], [0, 2, 3]])
    for key, d in zip(mesh.vertices(), [0.0, 0.01, 0.02, 0.005]):
        mesh.vertex_attribute(key, "deviation", d)
    for face, (t, g) in zip(mesh.faces(), [(0.8, 0), (1.2, 1)]):
        mesh.face_attributes(face, ["relative_thickness", "group"], [t, g])
    for edge, f in zip(mesh.edges(), [0.0, 100.0, 200.0, 50.0, 150.0]):
        mesh.edge_attribute(edge, "force", f)
    return mesh


def test_scene_draws_a_formwork_mesh_with_the_registered_object():
    mesh = drawing.FormworkMesh.from_mesh(result_mesh())
    assert get_sceneobject_cls(mesh) is drawing.FormworkMeshObject    # discovered through the plugin
    obj = CompasScene().add(mesh, color_by="deviation")
    assert isinstance(obj, drawing.FormworkMeshObject)
    assert rgb(obj.vertexcolor[0]) == (0.0, 0.0, 1.0) and rgb(obj.vertexcolor[2]) == (1.0, 0.0, 0.0)
    assert rgb(obj.vertexcolor[1]) == (1.0, 1.0, 0.0)
    assert obj.legend[0][0] == "0 m" and obj.legend[-1][0] == "0.02 m"
    obj = CompasScene().add(mesh, color_by="group")
    assert [rgb(obj.facecolor[f]) for f in mesh.faces()] == [colors.GROUPS[0], colors.GROUPS[1]]
    assert [label for label, _ in obj.legend] == ["group 0", "group 1"]
    obj = CompasScene().add(mesh, color_by="thickness")
    assert obj.legend[0][0] == "0.8 t/t0" and obj.legend[-1][0] == "1.2 t/t0"
    obj = CompasScene().add(mesh, color_by="force")
    edge = max(mesh.edges(), key=lambda e: mesh.edge_attribute(e, "force"))
    assert rgb(obj.edgecolor[edge]) == colors.COLORMAPS["cables"][0][2] and obj.show_edges
    assert obj.legend[-1][0] == "200 N"


def test_formwork_mesh_round_trip_and_errors(tmp_path):
    import compas

    mesh = drawing.FormworkMesh.from_mesh(result_mesh())
    text = compas.json_dumps(mesh)
    assert json.loads(text)["dtype"] == "compas_pneuform.drawing/FormworkMesh"
    back = compas.json_loads(text)
    assert isinstance(back, drawing.FormworkMesh) and back.vertex_attribute(2, "deviation") == 0.02
    bare = Mesh.from_vertices_and_faces([[0, 0, 0], [1, 0, 0], [1, 1, 0]], [[0, 1, 2]])
    with pytest.raises(ValueError, match="no vertex attribute 'deviation'"):
        CompasScene().add(drawing.FormworkMesh.from_mesh(bare), color_by="deviation")
    with pytest.raises(ValueError, match="color_by"):
        CompasScene().add(drawing.FormworkMesh.from_mesh(bare), color_by="stress")
    assert math.isclose(back.vertex_attribute(1, "deviation"), 0.01)


def test_formwork_mesh_object_survives_a_saved_compas_scene():
    import compas

    scene = CompasScene()
    obj = scene.add(drawing.FormworkMesh.from_mesh(result_mesh()), color_by="deviation", vmax=0.04)
    back = compas.json_loads(compas.json_dumps(scene)).objects[0]
    assert type(back) is drawing.FormworkMeshObject and back.color_by == "deviation" and back.vmax == 0.04
    assert rgb(back.vertexcolor[2]) == rgb(obj.vertexcolor[2]) == (1.0, 1.0, 0.0)   # 0.02 m of 0.04 m
    assert back.legend[-1][0] == "0.04 m"
