"""Fit the force densities of a pneumatic formwork to a RhinoVAULT session.

    python examples/fit_rhinovault.py [SESSION.json]

Reads the ThrustDiagram of a RhinoVAULT session (default: the bundled ``data/rv_session.json``,
a dome made by ``data/make_rv_session.py``), keeps RhinoVAULT's supports, inflates the network
with 800 Pa and loads it with 2 cm of concrete (1600 kg/m^3), and fits the force densities q so
that it lands on the thrust network. Prints the largest deviation, the fit's tolerance and the
support reactions. SI units.
"""

import os
import sys

from compas_pneuform import api
from compas_pneuform import io
from compas_pneuform.scene import FormworkScene

HERE = os.path.dirname(os.path.abspath(__file__))
path = sys.argv[1] if len(sys.argv) > 1 else os.path.join(HERE, "..", "data", "rv_session.json")

target = io.read_mesh(path)  # the ThrustDiagram; vertex attribute is_support from RhinoVAULT
scene = FormworkScene(target=target, supports="mesh",
              effects=[{"type": "pressure", "pressure": 800.0},                     # Pa
                       {"type": "concrete", "thickness": 0.02, "density": 1600.0}],  # m, kg/m^3
              material={"E": 5.0e7, "nu": 0.38, "thickness": 0.002})              # Pa, -, m
mesh, report = api.fit(scene)

rz = sum(mesh.vertex_attribute(k, "rz") for k in mesh.vertices())
print("{}: {} vertices, {} supports, span {:.4f} m".format(os.path.basename(path), report["vertices"],
                                                          report["supports"], report["span"]))
print("converged: {} ({}) after {} iterations".format(report["converged"], report["criterion"], report["iterations"]))
print("max deviation {:.3e} m (tolerance {:.3e} m), {:.2e} of the span".format(
    report["max_deviation"], report["deviation_tol"], report["max_deviation_ratio"]))
print("q from {:.4g} to {:.4g} N/m, largest force {:.4g} N".format(report["q_min"], report["q_max"], report["force_max"]))
print("sum of the vertical support reactions {:.6f} N".format(rz))
