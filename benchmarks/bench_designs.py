"""`pneuform run` on real designs: RhinoVAULT sessions and compas_tna vaults of the same kinds.

    python benchmarks/bench_designs.py [--sessions DIR] [--mm NAME ...] [--only NAME ...] [--rest scaled] [-o OUT]

Every design gets the same scene (the one a new user writes): supports as the file marks them
(``"supports": "mesh"``), 1000 Pa, 2 cm of concrete at 1600 kg/m^3, E = 50 MPa, nu = 0.38,
t0 = 1 mm, 3 materials, every setting at its default. The designs are

* every RhinoVAULT session (``*.json``) in ``--sessions DIR`` (none by default); the names given
  to ``--mm`` (default: ``rhinovault_session``) are drawn in millimetres and get ``"units": "mm"``;
* vaults made here with compas_tna (``vertical_from_zmax``, 3 m rise): a cross vault standing on
  its 4 corners (its arches free), a dome with an oculus (its rim free), a creased vault (cross
  pattern, creases stiffened 3x along the diagonals) on 6 supports, a pillow vault (every boundary
  vertex supported), a barrel vault (supported along two opposite sides, its two end arches free).

``--rest scaled`` runs every design with the paper's parametrisation instead
(``settings.materialise.rest``: rest shape = target scaled by r, no free rest offsets).

Each design runs as ``pneuform run SCENE -o OUT/NAME`` in its own process; the script prints
one row per design (faces, supports / free boundary vertices, exit status, converged per stage,
met, grouped max deviation / span, wrinkled area, cables, time) and a Markdown table to paste
into docs. Units: m, Pa.
"""

import argparse
import glob
import json
import os
import subprocess
import sys
import tempfile
import time

from compas_tna.diagrams import FormDiagram
from compas_tna.equilibrium import vertical_from_zmax

EFFECTS = [{"type": "pressure", "pressure": 1000.0}, {"type": "concrete", "thickness": 0.02, "density": 1600.0}]
MATERIAL = {"E": 5.0e7, "nu": 0.38, "thickness": 1.0e-3}
STAGES = ("fit", "initial", "materialise", "grouped")


def _tna(form, zmax=3.0):
    vertical_from_zmax(form, zmax, kmax=200)
    return form


def cross_on_corners():
    return _tna(FormDiagram.create_cross(n=10, supports="corners"))


def oculus_dome():
    form = FormDiagram.create_circular_radial(center=(5.0, 5.0), radius=5.0, n_hoops=6, n_parallels=16, r_oculus=1.5)
    for key in form.vertices():
        x, y, _ = form.vertex_coordinates(key)
        outer = abs(((x - 5.0) ** 2 + (y - 5.0) ** 2) ** 0.5 - 5.0) < 1e-6
        form.vertex_attribute(key, "is_support", outer)
    return _tna(form)


def creased_on_six():
    form = FormDiagram.create_cross(x_span=(0.0, 10.0), y_span=(0.0, 10.0), n=10, supports="corners")
    for key in form.vertices():
        x, y, _ = form.vertex_coordinates(key)
        if abs(y - 5.0) < 1e-6 and (abs(x) < 1e-6 or abs(x - 10.0) < 1e-6):
            form.vertex_attribute(key, "is_support", True)
    for u, v in form.edges():
        (x0, y0, _), (x1, y1, _) = form.vertex_coordinates(u), form.vertex_coordinates(v)
        if abs(abs(x0 - 5.0) - abs(y0 - 5.0)) < 1e-6 and abs(abs(x1 - 5.0) - abs(y1 - 5.0)) < 1e-6:
            form.edge_attribute((u, v), "q", 3.0 * form.edge_attribute((u, v), "q"))
    return _tna(form)


def barrel():
    form = FormDiagram.create_ortho(nx=10, ny=10, x_span=(0.0, 10.0), y_span=(0.0, 10.0), supports="all")
    for key in form.vertices():
        y = form.vertex_coordinates(key)[1]
        form.vertex_attribute(key, "is_support", abs(y) < 1e-6 or abs(y - 10.0) < 1e-6)
    return _tna(form)


def pillow():
    return _tna(FormDiagram.create_ortho(nx=10, ny=8, x_span=(0.0, 10.0), y_span=(0.0, 8.0), supports="all"), 2.0)


VARIANTS = {"tna_cross_on_corners": cross_on_corners, "tna_oculus_dome": oculus_dome,
            "tna_creased_on_six": creased_on_six, "tna_pillow": pillow, "tna_barrel": barrel}


def scene(target, units=None, rest="free"):
    s = {"target": target, "supports": "mesh", "effects": EFFECTS, "material": MATERIAL, "materials": 3}
    if rest != "free":
        s["settings"] = {"materialise": {"rest": rest}}
    if units:
        s["units"] = units
    return s


def describe(path):
    """Faces, supports and free boundary vertices of a target file (as the scene reads it)."""
    from compas_pneuform import io

    mesh = io.read_mesh(path)
    boundary = {k for loop in mesh.vertices_on_boundaries() for k in loop}
    supports = {k for k in mesh.vertices() if mesh.vertex_attribute(k, "is_support") or mesh.vertex_attribute(k, "is_anchor")
                or mesh.vertex_attribute(k, "is_fixed")}
    return mesh.number_of_faces(), len(supports), len(boundary - supports)


def run(name, scene_path, out):
    start = time.perf_counter()
    done = subprocess.run([os.path.join(os.path.dirname(sys.executable), "pneuform"), "run", scene_path, "-o", out],
                          capture_output=True, text=True)
    elapsed = time.perf_counter() - start
    row = {"name": name, "exit": done.returncode, "time": elapsed, "stderr": done.stderr.strip().splitlines()[-1:]}
    report = os.path.join(out, "report.json")
    if os.path.isfile(report):
        with open(report) as f:
            r = json.load(f)
        row["converged"] = {s: r[s].get("converged") for s in STAGES if isinstance(r.get(s), dict)}
        row["messages"] = {s: r[s].get("message") for s in STAGES if isinstance(r.get(s), dict)}
        g = r.get("grouped") or {}
        row.update(met=r.get("met"), ratio=g.get("max_deviation_ratio"), wrinkled=g.get("wrinkled_area_ratio"),
                   units=r.get("units"), failed=r.get("failed"))
        hybrid = (r.get("cables") or {}).get("hybrid") or {}
        row["cables"] = hybrid.get("count", 0)
    return row


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sessions", help="folder of RhinoVAULT session files (*.json)")
    parser.add_argument("--mm", nargs="*", default=["rhinovault_session"], help="sessions drawn in millimetres")
    parser.add_argument("--only", nargs="*", help="run only these designs")
    parser.add_argument("--rest", choices=("free", "scaled"), default="free",
                        help="settings.materialise.rest of every design (default: free, the package's default)")
    parser.add_argument("-o", "--out", default=None, help="output folder (default: a temporary folder)")
    args = parser.parse_args()
    out = args.out or tempfile.mkdtemp(prefix="pneuform_designs_")
    os.makedirs(out, exist_ok=True)
    designs = []  # (name, target path, units)
    if args.sessions:
        for path in sorted(glob.glob(os.path.join(args.sessions, "*.json"))):
            name = os.path.splitext(os.path.basename(path))[0]
            designs.append((name, os.path.abspath(path), "mm" if name in args.mm else None))
    for name, make in VARIANTS.items():
        path = os.path.join(out, name + ".json")
        make().to_json(path)
        designs.append((name, path, None))
    if args.only:
        designs = [d for d in designs if d[0] in args.only]
    rows = []
    print(f"{'design':<24} {'faces':>5} {'sup/free':>8} {'exit':>4} {'converged f/i/m/g':>17} {'met':>5} "
          f"{'dev/span':>8} {'wrinkled':>8} {'cables':>6} {'time s':>7}", flush=True)
    for name, path, units in designs:
        scene_path = os.path.join(out, name + ".scene.json")
        with open(scene_path, "w") as f:
            json.dump(scene(path, units, args.rest), f, indent=1)
        faces, sup, free = describe(path)
        row = run(name, scene_path, os.path.join(out, name))
        row.update(faces=faces, supports=sup, free=free, load=os.getloadavg()[0])
        rows.append(row)
        conv = "/".join({True: "y", False: "n", None: "-"}[row.get("converged", {}).get(s)] for s in STAGES)
        ratio = "{:.3%}".format(row["ratio"]) if row.get("ratio") is not None else "-"
        wr = "{:.1%}".format(row["wrinkled"]) if row.get("wrinkled") is not None else "-"
        print(f"{name:<24} {faces:>5} {sup:>3}/{free:<4} {row['exit']:>4} {conv:>17} {str(row.get('met')):>5} {ratio:>8} "
              f"{wr:>8} {row.get('cables', 0):>6} {row['time']:>7.1f}", flush=True)
        if row["exit"] != 0 or not all(row.get("converged", {}).values()):
            print("    ", row.get("stderr"), {k: v for k, v in row.get("messages", {}).items() if v}, flush=True)
    with open(os.path.join(out, "designs.json"), "w") as f:
        json.dump(rows, f, indent=1)
    print("\n| design | rest | faces | supports / free | units | exit | converged (fit, initial, materialise, grouped) | met | "
          "grouped max dev / span | wrinkled area | cables | time (s) |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        conv = ", ".join({True: "yes", False: "no", None: "-"}[r.get("converged", {}).get(s)] for s in STAGES)
        ratio = "{:.3%}".format(r["ratio"]) if r.get("ratio") is not None else "-"
        wr = "{:.1%}".format(r["wrinkled"]) if r.get("wrinkled") is not None else "-"
        print(f"| {r['name']} | {args.rest} | {r['faces']} | {r['supports']} / {r['free']} | {r.get('units') or '-'} | {r['exit']} | {conv} | "
              f"{r.get('met')} | {ratio} | {wr} | {r.get('cables', 0)} | {r['time']:.0f} |")
    print(f"\noutputs in {out}; load average at the end {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
