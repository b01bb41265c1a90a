"""The scripts of ``examples/``: each runs as a user runs it (``python examples/NAME.py`` from the
repository root, in a subprocess) and a number it prints is checked against an independent one:
Hencky's coefficient from a shooting solve, the equilibrium of the support reactions with the
loads, rigorous bounds on the distance to the target, the h^2 rate of a faceted sphere."""

import json
import os
import re
import subprocess
import sys

import numpy as np
import pytest
from closed_forms import hencky_coefficient

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
NUMBER = r"([-+]?\d+(?:\.\d*)?(?:[eE][-+]?\d+)?)"


def run_example(name, *args):
    """Run ``examples/<name>`` from the repository root; return its standard output."""
    done = subprocess.run([sys.executable, os.path.join("examples", name), *map(str, args)], cwd=ROOT,
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    return done.stdout


def number(pattern, text):
    """The number(s) that ``pattern`` (with {} for each number) finds in ``text``."""
    match = re.search(pattern.format(*[NUMBER] * pattern.count("{}")), text)
    assert match, "{!r} not in the output:\n{}".format(pattern, text)
    values = [float(v) for v in match.groups()]
    return values[0] if len(values) == 1 else values


# -- simulate: Hencky's clamped circular membrane ------------------------------------------------


def test_simulate_membrane_matches_hencky(tmp_path):
    scene = tmp_path / "disc.scene.json"
    out = run_example("simulate_membrane.py", scene)
    assert "converged: True" in out
    K = number(r"K = w0 / a / \(p a / \(E t\)\)\^\(1/3\) = {}", out)
    assert K == pytest.approx(hencky_coefficient(0.3), rel=5e-3)  # measured 0.6542 vs 0.6534
    w_max, w0 = number(r"max displacement {} m; centre deflection w0 = {} m", out)
    assert w0 == pytest.approx(K * 1e-4 ** (1 / 3), rel=1e-3)  # a = 1 m, p a / (E t) = 1e-4
    assert w_max >= w0
    # the scene it wrote simulates the same from the command line
    report = tmp_path / "report.json"
    done = subprocess.run([sys.executable, "-m", "compas_pneuform.cli", "simulate", str(scene), "-o",
                           str(tmp_path / "disc.json"), "--report", str(report)], cwd=ROOT, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    with open(report) as f:
        assert json.load(f)["max_displacement"] == pytest.approx(w_max, abs=5e-7)  # printed to 1e-6 m


# -- fit of a RhinoVAULT session -----------------------------------------------------------------


def thrust_diagram(path):
    """Vertices (by key), loaded faces and supports of a session's ThrustDiagram, read from the raw JSON."""
    with open(path) as f:
        session = json.load(f)
    items = [i for i in session["scene"]["data"]["items"] if i["dtype"].endswith("/ThrustDiagram")]
    assert len(items) == 1
    data = items[0]["data"]
    default = data["default_vertex_attributes"]
    V = {int(k): np.array([v.get(c, default[c]) for c in "xyz"], float) for k, v in data["vertex"].items()}
    supports = [int(k) for k, v in data["vertex"].items() if v.get("is_support", default["is_support"])]
    loaded = [f for k, f in data["face"].items() if data["facedata"].get(k, {}).get("_is_loaded", True)]
    return V, loaded, supports


@pytest.mark.parametrize("argument", [None, "data/rv_session.json"])
def test_fit_rhinovault_session(argument):
    out = run_example("fit_rhinovault.py", *([argument] if argument else []))
    assert re.search(r"converged: True \((matched|deviation|stationary)\)", out), out
    deviation, tol = number(r"max deviation {} m \(tolerance {} m\)", out)
    assert deviation <= tol
    V, faces, supports = thrust_diagram(os.path.join(ROOT, "data", "rv_session.json"))
    xy = np.array([V[k][:2] for k in supports])
    span = np.max(np.linalg.norm(xy[:, None] - xy[None], axis=-1))
    assert number(r"span {} m", out) == pytest.approx(span, abs=1e-4)  # printed with 4 decimals
    # the supports carry the loads: the pressure p N and the concrete w |N| of every face (N its
    # vector area, the same for the fitted network and the target to within the deviation)
    p, w = 800.0, 0.02 * 1600.0 * 9.81
    N = [0.5 * sum(np.cross(V[f[i]], V[f[(i + 1) % len(f)]]) for i in range(len(f))) for f in faces]
    load_z = sum(p * n[2] - w * np.linalg.norm(n) for n in N)
    assert number(r"sum of the vertical support reactions {} N", out) == pytest.approx(-load_z, rel=1e-6)


# -- the pipeline on a bundled vault -------------------------------------------------------------


def closest_on_triangles(p, a, b, c):
    """Distance from each point p (n, 3) to each triangle (a, b, c) (m, 3): (n, m) (Ericson's regions)."""
    p = p[:, None, :]
    ab, ac, ap = b - a, c - a, p - a
    d1, d2 = (ab * ap).sum(-1), (ac * ap).sum(-1)
    bp = p - b
    d3, d4 = (ab * bp).sum(-1), (ac * bp).sum(-1)
    cp = p - c
    d5, d6 = (ab * cp).sum(-1), (ac * cp).sum(-1)
    va, vb, vc = d3 * d6 - d5 * d4, d5 * d2 - d1 * d6, d1 * d4 - d3 * d2
    with np.errstate(divide="ignore", invalid="ignore"):
        denom = va + vb + vc
        v, w = vb / denom, vc / denom
        q = a + v[..., None] * ab + w[..., None] * ac  # inside the face
        t_ab, t_ac = d1 / (d1 - d3), d2 / (d2 - d6)
        t_bc = (d4 - d3) / ((d4 - d3) + (d5 - d6))
    regions = [
        (d1 <= 0) & (d2 <= 0), (d3 >= 0) & (d4 <= d3), (d6 >= 0) & (d5 <= d6),
        (vc <= 0) & (d1 >= 0) & (d3 <= 0), (vb <= 0) & (d2 >= 0) & (d6 <= 0),
        (va <= 0) & (d4 - d3 >= 0) & (d5 - d6 >= 0),
    ]
    points = [a + 0 * q, b + 0 * q, c + 0 * q, a + t_ab[..., None] * ab, a + t_ac[..., None] * ac,
              b + t_bc[..., None] * (c - b)]
    for region, point in zip(regions[::-1], points[::-1]):  # the first region that holds wins
        q = np.where(region[..., None], point, q)
    return np.linalg.norm(p - q, axis=-1)


def distance_bounds(points, V, faces):
    """Bounds on the distance of each point to the target surface, whatever the triangulation
    of its faces (any triangle inside the convex hull of its face's corners): below, the distance
    to the union of the hulls (triangles and tetrahedra of the corners); above, the distance to
    the nearest target vertex (on the surface in every triangulation)."""
    upper = np.linalg.norm(points[:, None] - V[None], axis=-1).min(axis=1)
    tris, tets = [], []
    for f in faces:
        assert len(f) in (3, 4), "the bounds handle triangles and quads"
        tris += [[f[i], f[j], f[k]] for i, j, k in ((0, 1, 2), (0, 1, 3), (0, 2, 3), (1, 2, 3))[:1 if len(f) == 3 else 4]]
        if len(f) == 4:
            tets.append(f)
    tris = np.array(tris)
    lower = closest_on_triangles(points, V[tris[:, 0]], V[tris[:, 1]], V[tris[:, 2]]).min(axis=1)
    for tet in tets:  # inside a tetrahedron: distance 0
        M = (V[tet[1:]] - V[tet[0]]).T
        if abs(np.linalg.det(M)) < 1e-12:
            continue
        lam = np.linalg.solve(M, (points - V[tet[0]]).T).T
        inside = (lam >= 0).all(axis=1) & (lam.sum(axis=1) <= 1)
        lower[inside] = 0.0
    return lower, upper


def test_run_pipeline_on_the_barrel_vault(tmp_path):
    out = run_example("run_pipeline.py", tmp_path)
    with open(os.path.join(ROOT, "data", "barrel_vault.json")) as f:
        data = json.load(f)["data"]
    keys = sorted(int(k) for k in data["vertex"])
    V = np.array([[data["vertex"][str(k)].get(c, 0.0) for c in "xyz"] for k in keys])
    index = {k: i for i, k in enumerate(keys)}
    faces = [[index[v] for v in f] for fk, f in data["face"].items()
             if data.get("facedata", {}).get(fk, {}).get("_is_loaded", True)]
    count = {}
    for f in faces:
        for edge in zip(f, f[1:] + f[:1]):
            count[frozenset(edge)] = count.get(frozenset(edge), 0) + 1
    boundary = sorted({i for edge, n in count.items() if n == 1 for i in edge})
    xy = V[boundary, :2]
    span = np.max(np.linalg.norm(xy[:, None] - xy[None], axis=-1))  # the supports are the boundary
    assert number(r"span {} m", out) == pytest.approx(span, abs=1e-4)
    deviation, percent = number(r"grouped membrane: max deviation {} m = {} % of the span", out)
    assert percent == pytest.approx(100 * deviation / span, abs=1e-4)
    # the printed deviation lies between rigorous bounds computed from the inflated membrane
    with open(os.path.join(tmp_path, "grouped_inflated.json")) as f:
        inflated = json.load(f)["data"]
    X = np.array([[v[c] for c in "xyz"] for v in inflated["vertex"].values() if v.get("target_key") is not None])
    lower, upper = distance_bounds(X, V, faces)
    assert lower.max() - 5e-7 <= deviation <= upper.max() + 5e-7  # printed to 1e-6 m
    assert 0 < lower.max() and deviation < 0.01 * span
    k = number(r"{} materials: thickness", out)
    assert k == 3


# -- a study: refinement of a spherical cap --------------------------------------------------------


def test_study_refinement_converges_at_second_order(tmp_path):
    out = run_example("study_refinement.py", tmp_path)
    errors = [number(r"level {}: \d+ vertices, surface error {} %".replace("{}", str(level), 1), out)
              for level in range(3)]
    assert errors[0] > errors[1] > errors[2]
    # a faceted sphere: the sagitta of a chord h is h^2 / (8 R); h halves per level
    assert 1.6 < number(r"observed order of the surface error: {}", out) < 2.4
    for ext in ("csv", "md", "png"):
        assert os.path.getsize(os.path.join(tmp_path, "study." + ext)) > 0


# -- the README's Python quick start -----------------------------------------------------------------


def test_readme_python_quick_start_runs():
    with open(os.path.join(ROOT, "README.md"), encoding="utf-8") as f:
        blocks = re.findall(r"```python\n(.*?)```", f.read(), re.S)
    assert blocks
    outputs = []
    for code in blocks:
        done = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=300)
        assert done.returncode == 0, done.stderr
        outputs.append(done.stdout)
    # the first block fits the barrel vault and prints converged, max deviation, span
    converged, deviation, span = outputs[0].split()
    assert converged == "True"
    assert float(span) == pytest.approx(np.hypot(10.0, 6.0), rel=1e-12)  # the plan diagonal of the 10 m x 6 m barrel
    assert float(deviation) <= 1e-4 * float(span)  # the default deviation_tol, a fraction of the span
