"""Scene key "units": the numerics run in metres, results come back in the scene's units.

The reference is the same vault scaled to metres by hand (its millimetre coordinates x 0.001): the
millimetre scene must give the same shape (coordinates / 1000), the same ratios, lengths x 1000
and the same forces, and a target far outside 0.2-200 m without "units" must warn naming the key.
"""

import json

import numpy as np
import pytest
from compas.datastructures import Mesh

from compas_pneuform import api
from compas_pneuform.errors import SceneError
from compas_pneuform.pipeline import run
from compas_pneuform.scene import FormworkScene

MM = 1000.0


def vault(scale=1.0, n=4, L=3.0, h=0.7):
    """A small pillow vault (L x L m, rise h m), coordinates multiplied by ``scale``; corners and edges supported."""
    V = [[scale * i * L / n, scale * j * L / n, scale * h * (1 - (2 * i / n - 1) ** 2) * (1 - (2 * j / n - 1) ** 2)]
         for j in range(n + 1) for i in range(n + 1)]
    idx = lambda i, j: j * (n + 1) + i  # noqa: E731
    F = [[idx(i, j), idx(i + 1, j), idx(i + 1, j + 1), idx(i, j + 1)] for j in range(n) for i in range(n)]
    return Mesh.from_vertices_and_faces(V, F)


def in_metres(mesh):
    """The millimetre mesh scaled to metres by hand."""
    out = mesh.copy()
    for key in out.vertices():
        out.vertex_attributes(key, "xyz", [c * 0.001 for c in mesh.vertex_coordinates(key)])
    return out


def scene(scale=1.0, units=None, target=None, **materialise):
    effects = [{"type": "pressure", "pressure": 1000.0}, {"type": "concrete", "thickness": 0.02, "density": 1600.0}]
    settings = {"materialise": dict({"maxiter": 30, "grouped_maxiter": 20, "norm_maxiter": 10}, **materialise)}
    return FormworkScene(target=vault(scale) if target is None else target, supports="boundary", effects=effects, units=units,
                 material={"E": 5e7, "nu": 0.38, "thickness": 1e-3}, materials=2, settings=settings)


def coordinates(mesh):
    return np.array([mesh.vertex_coordinates(k) for k in sorted(mesh.vertices())])


def test_unknown_unit_names_the_key():
    with pytest.raises(SceneError, match="units"):
        scene(units="inch")


def test_mm_target_without_units_warns_naming_the_key():
    _, report = api.fit(scene(scale=MM))
    assert any('"units"' in w for w in report["warnings"]), report["warnings"]
    _, report = api.fit(scene(scale=MM, units="mm"))
    assert not any('"units"' in w for w in report["warnings"])
    assert report["units"] == "mm"
    _, report = api.fit(scene())  # 3 m in metres: no warning
    assert not any('"units"' in w for w in report["warnings"]) and report["units"] == "m"


def test_tiny_target_without_units_warns():
    _, report = api.fit(scene(scale=0.01))  # a 3 cm wide target read as metres
    assert any('"units"' in w for w in report["warnings"])


def test_fit_in_mm_equals_the_vault_in_metres():
    mesh_m, rep_m = api.fit(scene())
    mesh_mm, rep_mm = api.fit(scene(scale=MM, units="mm"))
    assert rep_mm["max_deviation_ratio"] == pytest.approx(rep_m["max_deviation_ratio"], rel=1e-3)
    for key in ("max_deviation", "span", "deviation_tol", "mean_deviation"):
        assert rep_mm[key] == pytest.approx(MM * rep_m[key], rel=1e-3, abs=1e-9), key
    for key in ("q_max", "force_max", "pressure", "area_load"):  # SI: not scaled
        assert rep_mm[key] == pytest.approx(rep_m[key], rel=1e-3), key
    assert np.allclose(coordinates(mesh_mm), MM * coordinates(mesh_m), atol=1e-6 * MM)
    for u, v in mesh_m.edges():
        assert mesh_mm.edge_attribute((u, v), "length") == pytest.approx(MM * mesh_m.edge_attribute((u, v), "length"))
        assert mesh_mm.edge_attribute((u, v), "force") == pytest.approx(mesh_m.edge_attribute((u, v), "force"), rel=1e-6)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    out_m, out_mm = tmp_path_factory.mktemp("m"), tmp_path_factory.mktemp("mm")
    return ((run(scene(target=in_metres(vault(MM))), str(out_m)), out_m),
            (run(scene(scale=MM, units="mm"), str(out_mm)), out_mm))


def test_pipeline_in_mm_equals_the_vault_in_metres(runs):
    (rep_m, out_m), (rep_mm, out_mm) = runs
    assert rep_mm["units"] == "mm" and rep_m["units"] == "m"
    for section in ("fit", "materialise", "grouped"):
        assert rep_mm[section]["units"] == "mm"
        a, b = rep_mm[section]["max_deviation_ratio"], rep_m[section]["max_deviation_ratio"]
        assert abs(a - b) <= 1e-3 * b, (section, a, b)  # within 0.1 % of each other
        assert rep_mm[section]["max_deviation"] == pytest.approx(MM * rep_m[section]["max_deviation"], rel=1e-3)
        assert rep_mm[section]["span"] == pytest.approx(MM * rep_m[section]["span"], rel=1e-9)
        assert rep_mm[section]["converged"] == rep_m[section]["converged"]
    # SI quantities are not scaled
    assert rep_mm["grouped"]["pressure"] == pytest.approx(rep_m["grouped"]["pressure"], rel=1e-3)
    assert rep_mm["grouped"]["group_thickness_m"] == pytest.approx(rep_m["grouped"]["group_thickness_m"], rel=1e-3)
    on_disk = json.load(open(out_mm / "report.json"))
    assert on_disk["units"] == "mm"
    inflated_m = json.load(open(out_m / "grouped_inflated.json"))
    inflated_mm = json.load(open(out_mm / "grouped_inflated.json"))
    assert inflated_mm["data"]["attributes"]["units"].startswith("mm")
    xyz_m = np.array([v["x"] for v in inflated_m["data"]["vertex"].values()])
    xyz_mm = np.array([v["x"] for v in inflated_mm["data"]["vertex"].values()])
    assert np.allclose(xyz_mm, MM * xyz_m, rtol=1e-9, atol=1e-9 * MM)


def test_rest_membrane_in_mm_simulates_back_to_the_reported_shape(runs, tmp_path):
    """The written rest membrane (mm) simulated as a mm scene reproduces the grouped inflated shape."""
    _, (rep_mm, out_mm) = runs
    rest = Mesh.from_json(str(out_mm / "grouped_rest.json"))
    inflated = Mesh.from_json(str(out_mm / "grouped_inflated.json"))
    thickness = [rest.face_attribute(f, "thickness") for f in rest.faces()]
    s = FormworkScene(target=None, membrane=rest, supports="mesh", units="mm", thickness=thickness,
              effects=[{"type": "pressure", "pressure": rep_mm["grouped"]["pressure"]},
                       {"type": "concrete", "thickness": 0.02, "density": 1600.0}],
              material={"E": 5e7, "nu": 0.38}, settings={"simulate": {"tol": 1e-12}})
    mesh, report = api.simulate(s)
    assert report["converged"] and report["units"] == "mm"
    assert np.allclose(coordinates(mesh), coordinates(inflated), atol=1e-4)  # mm
