"""Inflate a flat circular membrane and compare its centre deflection with Hencky's solution.

    python examples/simulate_membrane.py [SCENE_OUT.json]

A flat, stress-free disc of radius a = 1 m (E = 1 MPa, nu = 0.3, t = 1 mm), clamped at its rim,
under an air pressure p with p a / (E t) = 1e-4. Hencky's closed form for the clamped circular
membrane gives the centre deflection w0 = K a (p a / (E t))^(1/3) with K = 0.6534 for nu = 0.3.
The FEM (:func:`compas_pneuform.api.simulate`) starts from the flat disc. The scene is also
written to SCENE_OUT.json (default ``out/disc.scene.json``), for
``pneuform simulate out/disc.scene.json -o out/disc.json``. SI units.
"""

import os
import sys

import numpy as np
from compas.datastructures import Mesh
from scipy.spatial import Delaunay

from compas_pneuform import api
from compas_pneuform.scene import FormworkScene

A, E, NU, T = 1.0, 1.0e6, 0.3, 1.0e-3  # m, Pa, -, m
P = 1e-4 * E * T / A  # Pa
K_HENCKY = 0.6534  # Hencky's coefficient for nu = 0.3


def disc(rings=14):
    """A flat triangulated disc: rings of 6 i points, faces oriented with their normal along +z."""
    pts = [[0.0, 0.0]]
    for i in range(1, rings + 1):
        angles = 2 * np.pi * (np.arange(6 * i) + 0.5 * (i % 2)) / (6 * i)
        pts += list(np.c_[A * i / rings * np.cos(angles), A * i / rings * np.sin(angles)])
    pts = np.array(pts)
    triangles = Delaunay(pts).simplices
    a, b, c = (pts[triangles[:, j]] for j in range(3))
    down = (b - a)[:, 0] * (c - a)[:, 1] - (b - a)[:, 1] * (c - a)[:, 0] < 0
    triangles[down] = triangles[down][:, ::-1]
    vertices = np.c_[pts, np.zeros(len(pts))]
    return Mesh.from_vertices_and_faces(vertices.tolist(), triangles.tolist())


scene = FormworkScene(membrane=disc(), supports="boundary", effects=[{"type": "pressure", "pressure": P}],
              material={"E": E, "nu": NU, "thickness": T})
mesh, report = api.simulate(scene)
scene.to_json(sys.argv[1] if len(sys.argv) > 1 else os.path.join("out", "disc.scene.json"))

w0 = mesh.vertex_attribute(0, "z")  # vertex 0 is the centre
K = w0 / A / (P * A / (E * T)) ** (1 / 3)
print("converged: {} in {} Newton iterations".format(report["converged"], report["iterations"]))
print("max displacement {:.6f} m; centre deflection w0 = {:.6f} m, Hencky: {:.6f} m".format(
    report["max_displacement"], w0, K_HENCKY * A * (P * A / (E * T)) ** (1 / 3)))
print("K = w0 / a / (p a / (E t))^(1/3) = {:.4f} (Hencky, nu = 0.3: {})".format(K, K_HENCKY))
