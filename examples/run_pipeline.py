"""Fit, materialise and group a bundled vault into a membrane of three materials.

    python examples/run_pipeline.py [OUTDIR]

The barrel vault of ``data/`` (800 Pa, 2 cm of concrete, boundary fixed) through the whole
pipeline with small iteration limits so that it takes seconds (``make demo`` runs the creased
vault with the defaults). Writes report.json, the meshes, grouped.vtu and the figures into
OUTDIR (default ``out/barrel``) and prints the deviation of the grouped membrane from the target
and the group thicknesses. SI units.
"""

import os
import sys

from compas_pneuform import pipeline
from compas_pneuform.scene import FormworkScene

HERE = os.path.dirname(os.path.abspath(__file__))
outdir = sys.argv[1] if len(sys.argv) > 1 else os.path.join("out", "barrel")

scene = FormworkScene.from_json(os.path.join(HERE, "..", "data", "barrel_vault.scene.json"))
scene.settings = {
    "fit": {"maxiter": 50},
    "materialise": {
        "maxiter": 20,               # L-BFGS-B iterations of the per-face stage (eq 18)
        "norm_maxiter": 0,           # skip the power-mean (max deviation) per-face stages
        "grouped_maxiter": 10,       # iterations of the grouped re-optimisation
        "norm_continuation": False,  # one grouped stage at the final exponent, no ladder
        "split_collapsed": False,
    },
}
report = pipeline.run(scene, outdir)

fit, grouped = report["fit"], report["grouped"]
print("span {:.4f} m; fit: max deviation {:.3e} m".format(grouped["span"], fit["max_deviation"]))
print("grouped membrane: max deviation {:.6f} m = {:.4f} % of the span".format(
    grouped["max_deviation"], 100 * grouped["max_deviation_ratio"]))
print("{} materials: thickness {} m, pressure {:.1f} Pa, rest scale r = {:.5f}".format(
    grouped["materials"], ", ".join("{:.6f}".format(t) for t in grouped["group_thickness_m"]),
    grouped["pressure"], grouped["r"]))
print("wrote", os.path.join(outdir, "report.json"))
