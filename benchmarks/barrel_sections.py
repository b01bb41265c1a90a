"""What a pressurised membrane can reach on a barrel vault: hoop action alone, section by section.

    python benchmarks/barrel_sections.py [--pressures 500 1000 2000 4000 1e5] [--run] [-o OUT]

A barrel's generators are straight, so a strip of membrane (and any cable beside it in the same
section) carries the loads of its section by hoop action alone: with tension N(s), tangent angle
theta(s), follower pressure p along the normal and the concrete weight w per unit of arc length,

    N' = w sin(theta),    N theta' = -(p - w cos(theta)),

a two-parameter family of curves (theta and N at the first support) for each p. The script takes
the middle section of the compas_tna barrel of ``bench_designs.py`` (the funicular of the vault's
own weight, 3 m rise over 10 m, its two end arches free), finds for each pressure the member of
that family through both supports nearest to the section's vertices (least squares, then the max
distance) and prints it as a fraction of the span (the diagonal of the supports' bounding box, as
the reports' ``max_deviation_ratio``). A barrel whose section *is* such a curve (p = 1000 Pa) is
built too; ``--run`` sends both through ``pneuform run`` with the designs' scene (1000 Pa, 2 cm of
concrete at 1600 kg/m^3, E = 50 MPa, nu = 0.38, t0 = 1 mm) and prints their grouped deviations.
The estimate is two-dimensional: the end arches let the FEM's shear carry a little load along the
barrel, so a run can end slightly below it. Units: m, N, Pa.
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile

import numpy as np
from scipy.optimize import least_squares

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path[:0] = [HERE, os.path.join(HERE, os.pardir, "tests")]
import closed_forms  # noqa: E402  (the hoop curve, independent of the package)
from bench_designs import EFFECTS, MATERIAL, barrel  # noqa: E402

W = EFFECTS[1]["thickness"] * EFFECTS[1]["density"] * 9.81  # concrete weight, N/m^2
SPAN = 10.0 * 2**0.5  # supports' bounding-box diagonal of the 10 x 10 m barrel


def distance_to_polyline(curve, points):
    a, b = curve[:-1], curve[1:]
    d = b - a
    out = []
    for q in points:
        t = np.clip(((q - a) * d).sum(1) / (d * d).sum(1), 0.0, 1.0)
        out.append(np.sqrt(((a + t[:, None] * d - q) ** 2).sum(1)).min())
    return np.array(out)


def nearest_hoop_curve(section, p):
    """Max distance (m) of the section's points to the nearest hoop curve through both supports."""
    def residual(x):
        c = closed_forms.hoop_curve(p, W, *x)
        return np.r_[distance_to_polyline(c, section), 10.0 * (c[-1] - section[-1])]

    best = min((least_squares(residual, [t0, max(p - W, 50.0) * 5.0, 12.0], x_scale=[1.0, p * 5.0, 10.0])
                for t0 in (0.8, 1.0, 1.2)), key=lambda r: r.cost)
    r = residual(best.x)
    return float(np.abs(r[:-2]).max()), float(np.abs(r[-2:]).max())


def pressure_barrel(p=1000.0):
    from compas.datastructures import Mesh

    vertices, faces, supports = closed_forms.pressure_barrel(p, W)
    mesh = Mesh.from_vertices_and_faces(vertices.tolist(), faces)
    for key in mesh.vertices():
        mesh.vertex_attribute(key, "is_support", key in set(supports))
    return mesh


def run(name, mesh, out):
    import compas

    path = os.path.join(out, name + ".scene.json")
    scene = {"target": json.loads(compas.json_dumps(mesh)), "supports": "mesh", "effects": EFFECTS,
             "material": MATERIAL, "materials": 3}
    with open(path, "w") as f:
        json.dump(scene, f)
    done = subprocess.run([os.path.join(os.path.dirname(sys.executable), "pneuform"), "run", path, "-o",
                           os.path.join(out, name)], capture_output=True, text=True)
    with open(os.path.join(out, name, "report.json")) as f:
        r = json.load(f)
    g = r["grouped"]
    return done.returncode, g["max_deviation_ratio"], g["pressure"], r["converged"], r["met"]


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--pressures", nargs="*", type=float, default=[500.0, 1000.0, 2000.0, 4000.0, 1e5])
    parser.add_argument("--run", action="store_true", help="also run both barrels through pneuform run")
    parser.add_argument("-o", "--out", default=None)
    args = parser.parse_args()
    form = barrel()
    P = np.array([form.vertex_coordinates(k) for k in form.vertices()])
    mid = P[np.abs(P[:, 0] - 5.0) < 1e-6]
    mid = mid[np.argsort(mid[:, 1])]
    section = np.c_[mid[:, 1] - mid[0, 1], mid[:, 2] - mid[0, 2]]
    print(f"compas_tna barrel, middle section: rise {section[:, 1].max():.3f} m, span {SPAN:.3f} m, w = {W:.2f} Pa")
    print("| pressure (Pa) | max distance of the section's vertices to the nearest hoop curve (m) | / span |")
    print("|---:|---:|---:|")
    for p in args.pressures:
        d, miss = nearest_hoop_curve(section, p)
        print(f"| {p:g} | {d:.4f} | {d / SPAN:.3%} |")
    if args.run:
        out = args.out or tempfile.mkdtemp(prefix="pneuform_barrels_")
        os.makedirs(out, exist_ok=True)
        print("\n| barrel | exit | grouped max dev / span | p (Pa) | converged | met |")
        print("|---|---|---:|---:|---|---|")
        for name, mesh in (("tna_barrel", form), ("pressure_barrel", pressure_barrel())):
            code, ratio, p, conv, met = run(name, mesh, out)
            print(f"| {name} | {code} | {ratio:.3%} | {p:.0f} | {conv} | {met} |")
        print(f"\noutputs in {out}")


if __name__ == "__main__":
    main()
