"""The whole pipeline on a small pillow: report contract, files, and an independent re-simulation."""

import json
import os

import meshio
import numpy as np
import pytest
from compas.datastructures import Mesh

from compas_pneuform import cli
from compas_pneuform.errors import SceneError
from compas_pneuform.pipeline import run
from compas_pneuform.scene import FormworkScene


def pillow_scene(n=5, L=4.0, h=0.8, **kw):
    V = [[i * L / n, j * L / n, h * (1 - (2 * i / n - 1) ** 2) * (1 - (2 * j / n - 1) ** 2)]
         for j in range(n + 1) for i in range(n + 1)]
    idx = lambda i, j: j * (n + 1) + i  # noqa: E731
    F = [[idx(i, j), idx(i + 1, j), idx(i + 1, j + 1), idx(i, j + 1)] for j in range(n) for i in range(n)]
    mesh = Mesh.from_vertices_and_faces(V, F)
    effects = [{"type": "pressure", "pressure": 800.0}, {"type": "concrete", "thickness": 0.02, "density": 1600.0}]
    settings = {"materialise": {"maxiter": 60, "grouped_maxiter": 100}}
    settings["materialise"].update(kw)
    return FormworkScene(target=mesh, supports="boundary", effects=effects,
                 material={"E": 5e7, "nu": 0.38, "thickness": 2e-3}, materials=2, settings=settings)


@pytest.fixture(scope="module", params=["dead", "current"])
def result(tmp_path_factory, request):
    out = tmp_path_factory.mktemp("run")
    report = run(pillow_scene(concrete=request.param), str(out))
    return out, report


def test_report_contract(result):
    out, report = result
    on_disk = json.load(open(out / "report.json"))
    for section in ("fit", "materialise", "grouped"):
        for key in ("converged", "max_deviation", "span", "max_deviation_ratio"):
            assert key in on_disk[section], (section, key)
        assert on_disk[section]["max_deviation_ratio"] == pytest.approx(
            on_disk[section]["max_deviation"] / on_disk[section]["span"])
    for section in ("materialise", "grouped"):
        for key in ("thickness_min", "thickness_max", "pressure", "r"):
            assert key in on_disk[section]
        assert 0.12 - 1e-12 <= on_disk[section]["thickness_min"] <= on_disk[section]["thickness_max"] <= 1.2 + 1e-12
        assert 0 < on_disk[section]["r"] < 1
    g = on_disk["grouped"]
    assert g["materials"] == 2 and len(g["group_thickness"]) == 2
    assert on_disk["materialise"]["converged"] and on_disk["grouped"]["converged"]
    # the optimiser improves on the initial materialisation
    assert on_disk["materialise"]["max_deviation"] < on_disk["initial"]["max_deviation"]


def test_grouped_membrane_inflates_to_the_reported_shape(result):
    """Independent check: rebuild the FEM from the written rest membrane alone (rest positions,
    per-face thickness, supports and their anchors, the scene's loads and material) with the one-shot
    simulate_membrane, and compare with the written inflated shape and the reported deviation.
    The dead concrete load is rebuilt from the target alone: q times a third of the target area of
    each centroid-fan triangle at each of its corners."""
    from compas_pneuform.fem.membrane import simulate_membrane
    from compas_pneuform.discrete.surface import closest_points

    out, report = result
    rest = Mesh.from_json(str(out / "grouped_rest.json"))
    inflated = Mesh.from_json(str(out / "grouped_inflated.json"))
    keys = list(rest.vertices())
    index = {k: i for i, k in enumerate(keys)}
    R = np.array([rest.vertex_coordinates(k) for k in keys])
    T = np.array([[index[k] for k in rest.face_vertices(f)] for f in rest.faces()])
    thickness = np.array([rest.face_attribute(f, "thickness") for f in rest.faces()])
    assert len({rest.face_attribute(f, "group") for f in rest.faces()}) == 2
    assert len(set(np.round(thickness, 12))) == 2
    fixed = np.array([i for i, k in enumerate(keys) if rest.vertex_attribute(k, "is_support")])
    anchors = np.array([rest.vertex_attribute(keys[i], "anchor") for i in fixed])
    scene = pillow_scene()
    # the target (the pillow), centroid-fan triangulated: FEM vertices = target vertices, then centroids
    target = scene.target
    tk = list(target.vertices())
    TV = np.array([target.vertex_coordinates(k) for k in tk])
    tris, cents = [], []
    for f in target.faces():
        fv = target.face_vertices(f)
        c = len(TV) + len(cents)
        cents.append(TV[fv].mean(axis=0))
        tris += [[a, b, c] for a, b in zip(fv, fv[1:] + fv[:1])]
    surf = np.vstack([TV, cents])
    loads = {"area_load": scene.area_load}
    if rest.attributes["concrete"] == "dead":
        tris_a = np.array(tris)
        a = 0.5 * np.linalg.norm(np.cross(surf[tris_a[:, 1]] - surf[tris_a[:, 0]], surf[tris_a[:, 2]] - surf[tris_a[:, 0]]), axis=1)
        P = np.zeros_like(surf)
        np.add.at(P[:, 2], tris_a.ravel(), -scene.area_load * np.repeat(a / 3, 3))
        P = P[np.array(keys)]  # the rest mesh's vertex key is the FEM vertex index
        written = np.array([rest.vertex_attribute(k, "concrete_load") for k in keys])
        assert np.abs(written - P).max() < 1e-9 * np.abs(P).max()
        loads = {"point_loads": P}
    res = simulate_membrane(rest_vertices=R, triangles=T, fixed=fixed, E=5e7, nu=0.38, thickness=thickness,
                            pressure=report["grouped"]["pressure"], fixed_positions=anchors,
                            x0=np.array([inflated.vertex_coordinates(k) for k in keys]), **loads)
    assert res.converged
    Y = np.array([inflated.vertex_coordinates(k) for k in keys])
    assert np.abs(res.vertices - Y).max() < 1e-6
    # deviation: distance of the target's vertices to the target surface
    on_target = [i for i, k in enumerate(keys) if rest.vertex_attribute(k, "target_key") is not None]
    d = closest_points(res.vertices[on_target], surf, np.array(tris))[1]
    assert d.max() == pytest.approx(report["grouped"]["max_deviation"], rel=1e-6)
    assert report["grouped"]["max_deviation"] < report["initial"]["max_deviation"]


def test_simulate_command_reproduces_the_grouped_membrane(result, tmp_path):
    """`pneuform simulate` of the written rest membrane (a scene naming it, the grouped pressure, the
    pipeline's effects and material, per-face thickness) lands on the written inflated shape, for the
    concrete as a dead load (carried by the rest mesh) and per current area alike."""
    from compas_pneuform import api

    out, report = result
    rest = Mesh.from_json(str(out / "grouped_rest.json"))
    inflated = Mesh.from_json(str(out / "grouped_inflated.json"))
    base = pillow_scene()
    effects = [{"type": "pressure", "pressure": report["grouped"]["pressure"]}] + base.effects[1:]
    scene = FormworkScene(membrane=rest, supports="mesh", effects=effects, material=base.material,
                  thickness=[rest.face_attribute(f, "thickness") for f in rest.faces()])
    mesh, rep = api.simulate(scene)
    assert rep["converged"]
    for k in rest.vertices():
        assert np.allclose(mesh.vertex_coordinates(k), inflated.vertex_coordinates(k), atol=1e-6), k


def test_vtu_and_figures(result):
    out, report = result
    m = meshio.read(str(out / "grouped.vtu"))
    tri = m.cells_dict["triangle"]
    assert m.cell_data_dict["thickness"]["triangle"].shape == (len(tri),)
    assert set(np.round(m.cell_data_dict["thickness"]["triangle"], 12)) == set(np.round(report["grouped"]["group_thickness"], 12))
    assert m.point_data["deviation"].shape == (len(m.points),)
    for name in ("fig_forcedensities", "fig_thickness", "fig_grouped", "fig_deviation"):
        with open(out / (name + ".png"), "rb") as f:
            assert f.read(8) == b"\x89PNG\r\n\x1a\n"


def test_cables(result):
    out, report = result
    data = json.load(open(out / "cables.json"))
    fitted = Mesh.from_json(str(out / "fit.json"))
    assert len(data["cables"]) == fitted.number_of_edges()
    EA = report["cables"]["EA"]
    for c in data["cables"]:
        assert c["rest_length"] * (1 + c["force"] / EA) == pytest.approx(c["length"], rel=1e-12)
        assert fitted.edge_attribute(tuple(c["edge"]), "force") == pytest.approx(c["force"])


def test_unknown_setting_is_named(tmp_path):
    with pytest.raises(SceneError, match="settings.materialise.colour"):
        run(pillow_scene(colour=1), str(tmp_path))


def test_cli_run(tmp_path, capsys):
    scene = pillow_scene(n=4)
    path = tmp_path / "pillow.scene.json"
    scene.to_json(str(path))
    code = cli.main(["run", str(path), "-o", str(tmp_path / "out")])
    assert code == 0
    assert "grouped" in capsys.readouterr().out
    assert os.path.exists(tmp_path / "out" / "report.json")
