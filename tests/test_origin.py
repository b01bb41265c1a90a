"""A drawing placed far from the world origin (site coordinates) solves as the same drawing at the origin.

The reference is the same vault drawn about the origin (the centre of its bounding box there): the
far vault (moved by hundreds of kilometres) must give the same results, bit for bit (its coordinates
about its origin are exactly the reference's), and every file written must be in the far scene's
coordinates. Without a local origin of the numerics the far fit found no equilibrium at all (the
pressure's work and the line searches' energies are sums over absolute coordinates).
"""

import json

import meshio
import numpy as np
import pytest
from compas.datastructures import Mesh

from compas_pneuform import api
from compas_pneuform.discrete.surface import TargetSurface
from compas_pneuform.errors import SceneError
from compas_pneuform.pipeline import run
from compas_pneuform.scene import FormworkScene

FAR = np.array([4.5e5, 5.2e6, 250.0])  # m: a site's projected coordinates and elevation
CENTRE = np.array([1.5, 1.25, 358.5 / 1024.0])  # m: the centre of the vault's bounding box


def vault(offset=(0.0, 0.0, 0.0), n=4, L=3.0, W=2.5, h=0.7):
    """A small pillow vault (L x W m, rise about h m, higher towards +x: no plane of symmetry, so that
    the fit has one optimum, not mirror images of one) moved by ``offset`` (m); its boundary supported.

    Coordinates are multiples of 2^-10 m (and so is every offset used here): moved far away and back
    about its origin, the vault's coordinates are then exactly those of the vault drawn about the
    origin, and the two solves see the same numbers."""
    o = np.asarray(offset, float)
    V = [(o + np.round(1024.0 * np.array([i * L / n, j * W / n, h * (1 - (2 * i / n - 1) ** 2) * (1 - (2 * j / n - 1) ** 2)
                                          * (0.8 + 0.4 * i / n)])) / 1024.0).tolist()
         for j in range(n + 1) for i in range(n + 1)]
    idx = lambda i, j: j * (n + 1) + i  # noqa: E731
    F = [[idx(i, j), idx(i + 1, j), idx(i + 1, j + 1), idx(i, j + 1)] for j in range(n) for i in range(n)]
    return Mesh.from_vertices_and_faces(V, F)


def scene(offset=(0.0, 0.0, 0.0)):
    effects = [{"type": "pressure", "pressure": 1000.0}, {"type": "concrete", "thickness": 0.02, "density": 1600.0}]
    settings = {"materialise": {"maxiter": 30, "grouped_maxiter": 20, "norm_maxiter": 10}}
    return FormworkScene(target=vault(offset), supports="boundary", effects=effects, materials=2, settings=settings,
                         material={"E": 5e7, "nu": 0.38, "thickness": 1e-3})


def coordinates(mesh):
    return np.array([mesh.vertex_coordinates(k) for k in sorted(mesh.vertices())])


def test_origin_is_zero_near_the_world_origin_and_the_box_centre_far_from_it():
    assert not scene().origin.any()  # the vault at the origin: solved as drawn
    assert not scene(-CENTRE).origin.any()  # centred on the origin
    assert np.allclose(scene(FAR).origin, FAR + CENTRE, rtol=0, atol=1e-9)  # bounding box 3 x 2.5 x 0.7 m
    assert np.allclose(scene((0.0, 0.0, 250.0)).origin, CENTRE + [0.0, 0.0, 250.0])  # only raised: far along z
    s = scene(FAR)
    s.origin = [1.0, 2.0, 3.0]
    assert s.origin.tolist() == [1.0, 2.0, 3.0]
    with pytest.raises(SceneError, match="origin"):
        s.origin = [1.0, np.nan, 0.0]


def distance_to_target(points, target):
    """Distance (m) of points to the target surface, computed in the target's own coordinates."""
    V = coordinates(target)
    faces = [target.face_vertices(f) for f in target.faces()]  # keys are 0..n-1 in order
    return TargetSurface(V, faces).distance(np.asarray(points, float))


def test_fit_far_from_the_origin_equals_the_fit_at_the_origin():
    mesh0, rep0 = api.fit(scene(-CENTRE))
    far = scene(FAR - CENTRE)
    mesh, rep = api.fit(far)
    assert rep0["converged"] and rep["converged"]
    for key in ("max_deviation_ratio", "max_deviation", "iterations", "q_max", "force_max", "span"):
        assert rep[key] == rep0[key], key
    # the written network is in the scene's coordinates, at the reported deviation from the far target
    d = distance_to_target(coordinates(mesh), far.target)
    assert float(d.max()) == pytest.approx(rep["max_deviation"], rel=1e-6, abs=1e-9)
    assert np.abs(coordinates(mesh) - coordinates(far.target)).max() < 0.5  # at the far target, not at the origin


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    out0, out = tmp_path_factory.mktemp("origin"), tmp_path_factory.mktemp("far")
    return (run(scene(-CENTRE), str(out0)), out0), (run(scene(FAR - CENTRE), str(out)), out)


def test_pipeline_far_from_the_origin_equals_the_pipeline_at_the_origin(runs):
    (rep0, out0), (rep, out) = runs
    for section in ("fit", "materialise", "grouped"):
        for key in ("max_deviation_ratio", "iterations", "converged"):
            assert rep[section][key] == rep0[section][key], (section, key)
    assert rep["grouped"]["pressure"] == rep0["grouped"]["pressure"]
    target = vault(FAR - CENTRE)
    inflated = Mesh.from_json(str(out / "grouped_inflated.json"))
    X = coordinates(inflated)
    written = np.array([inflated.vertex_attribute(k, "deviation") for k in sorted(inflated.vertices())])
    assert np.allclose(distance_to_target(X, target), written, rtol=0, atol=1e-7)  # m
    on_target = np.array([inflated.vertex_attribute(k, "target_key") is not None for k in sorted(inflated.vertices())])
    assert float(written[on_target].max()) == pytest.approx(rep["grouped"]["max_deviation"], rel=1e-6)
    for name in ("grouped_rest", "fit"):
        assert np.abs(coordinates(Mesh.from_json(str(out / (name + ".json"))))[:25] - coordinates(target)).max() < 0.5
    rest = Mesh.from_json(str(out / "grouped_rest.json"))
    anchors = np.array([rest.vertex_attribute(k, "anchor") for k in rest.vertices() if rest.vertex_attribute(k, "is_support")])
    assert np.all(np.abs(anchors - FAR) < 2.0)  # the supports' anchors in the scene's coordinates
    assert np.allclose(meshio.read(str(out / "grouped.vtu")).points, X, rtol=0, atol=1e-6)
    assert json.load(open(out / "report.json"))["met"] == rep0["met"]


def test_far_rest_membrane_simulates_back_to_the_reported_shape(runs):
    """The written rest membrane, far from the origin, simulated as a scene of its own."""
    _, (rep, out) = runs
    rest = Mesh.from_json(str(out / "grouped_rest.json"))
    inflated = Mesh.from_json(str(out / "grouped_inflated.json"))
    thickness = [rest.face_attribute(f, "thickness") for f in rest.faces()]
    s = FormworkScene(target=None, membrane=rest, supports="mesh", thickness=thickness,
                      effects=[{"type": "pressure", "pressure": rep["grouped"]["pressure"]},
                               {"type": "concrete", "thickness": 0.02, "density": 1600.0}],
                      material={"E": 5e7, "nu": 0.38}, settings={"simulate": {"tol": 1e-12}})
    assert s.origin.any()
    mesh, report = api.simulate(s)
    assert report["converged"]
    assert np.allclose(coordinates(mesh), coordinates(inflated), rtol=0, atol=1e-6)
