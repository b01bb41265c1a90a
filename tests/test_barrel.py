"""A barrel vault with its two end arches free whose section is the hoop curve of the scene's
pressure with its concrete weight (tests/closed_forms.py): a membrane in uniaxial hoop tension forms
it exactly, so the pipeline must meet it with every stage converged."""

import numpy as np
from compas.datastructures import Mesh

from closed_forms import hoop_curve, pressure_barrel
from compas_pneuform.pipeline import run
from compas_pneuform.scene import FormworkScene

P, W = 1000.0, 0.02 * 1600.0 * 9.81  # Pa; the concrete's weight, N/m^2


def test_hoop_curve_is_a_circle_without_weight():
    # w = 0: N constant and theta' = -p / N, a circle of radius N / p
    c = hoop_curve(P, 0.0, 1.0, 4000.0, 5.0)
    centre = np.array([np.sin(1.0), -np.cos(1.0)]) * 4.0  # on the right of the first tangent
    assert np.allclose(np.linalg.norm(c - centre, axis=1), 4.0, atol=1e-8)


def test_pressure_barrel_is_met(tmp_path):
    vertices, faces, supports = pressure_barrel(P, W, n=10)
    mesh = Mesh.from_vertices_and_faces(vertices.tolist(), faces)
    for key in mesh.vertices():
        mesh.vertex_attribute(key, "is_support", key in set(supports))
    scene = FormworkScene(target=mesh, supports="mesh",
                          effects=[{"type": "pressure", "pressure": P},
                                   {"type": "concrete", "thickness": 0.02, "density": 1600.0}],
                          material={"E": 5.0e7, "nu": 0.38, "thickness": 1.0e-3}, materials=3)
    report = run(scene, tmp_path)
    assert report["converged"] and report["met"], {s: report[s].get("message") for s in ("fit", "materialise", "grouped")}
    assert report["grouped"]["max_deviation_ratio"] <= 0.005
    assert report["cables"]["hybrid"]["edge"] == 20  # the two free end arches, 10 edges each
