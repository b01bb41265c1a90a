"""A small study: how the error of the formwork falls when the target is refined.

    python examples/study_refinement.py [OUTDIR]

The target is a spherical cap (2 m x 2 m in plan, sphere radius R = 2 m) with its whole
boundary fixed on the sphere, under 500 Pa. A membrane in uniform tension under a uniform
pressure is exactly a sphere, so the study measures the inflated membrane against the analytic
sphere. The ``resolution`` sweep subdivides the target 1 and 2 times; a faceted sphere's error
falls with h^2, so the observed order should be close to 2. ``study.run`` plans the runs, runs
them in two worker processes and writes study.csv, study.md and study.png into OUTDIR (default
``out/study_refinement``); its ``to_report()`` gives the observed order. SI units.
"""

import os
import sys

import numpy as np
from compas.datastructures import Mesh

from compas_pneuform import study
from compas_pneuform.scene import FormworkScene

R, CENTRE = 2.0, [0.0, 0.0, -1.2]  # m
outdir = sys.argv[1] if len(sys.argv) > 1 else os.path.join("out", "study_refinement")


def cap(n=2, a=1.0):
    """An n x n quad grid over [-a, a]^2 with every vertex lifted onto the sphere."""
    xs = np.linspace(-a, a, n + 1)
    vertices = [[x, y, CENTRE[2] + np.sqrt(R * R - x * x - y * y)] for y in xs for x in xs]
    faces = [[j * (n + 1) + i, j * (n + 1) + i + 1, (j + 1) * (n + 1) + i + 1, (j + 1) * (n + 1) + i]
             for j in range(n) for i in range(n)]
    return Mesh.from_vertices_and_faces(vertices, faces)


if __name__ == "__main__":  # the study's worker processes import this file
    scene = FormworkScene(target=cap(), supports="boundary", effects=[{"type": "pressure", "pressure": 500.0}],
                  material={"E": 5e7, "nu": 0.38, "thickness": 0.002}, materials=2)
    result = study.run(scene, outdir, workers=2, title="spherical cap", sweeps={"resolution": ["level", [1, 2]]},
                       reference={"sphere": CENTRE + [R]}, quick=True)
    rows = result.rows
    refinement = result.to_report()["refinement"]["surface_error"]
    levels, order = refinement["levels"], refinement["order"]
    for level, row in zip(levels, sorted(rows, key=lambda r: r["level"])):
        print("level {:.0f}: {} vertices, surface error {:.4g} % of span, {:.1f} s".format(
            level, row["vertices"], 100 * row["surface_error"], row["total_time_s"]))
    print("observed order of the surface error: {:.2f}".format(order))
    print("wrote", ", ".join(os.path.join(outdir, "study." + ext) for ext in ("csv", "md", "png")))
