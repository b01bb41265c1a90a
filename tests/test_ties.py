"""Ties: tension-only cables from membrane vertices down to anchors on the ground.

A barrel's straight generators carry no load across them, so a pressurised membrane can only form a
barrel whose section is the hoop curve of its pressure and weight (tests/test_barrel.py); a parabolic
section is not one, and ties pulling the membrane towards the ground make up the difference.
"""

import json

import numpy as np
import pytest
from compas import json_load
from compas.datastructures import Mesh

from compas_pneuform.api import simulate
from compas_pneuform.errors import InputError, SceneError
from compas_pneuform.materialise import MaterialiseProblem
from compas_pneuform.materialise.hybrid import tie_vertices
from compas_pneuform.materialise.problem import CABLE_BAND
from compas_pneuform.pipeline import run
from compas_pneuform.scene import FormworkScene
from compas_pneuform.workflow.settings import MaterialiseSettings

P = 1000.0  # Pa
EFFECTS = [{"type": "pressure", "pressure": P}, {"type": "concrete", "thickness": 0.02, "density": 1600.0}]
MATERIAL = {"E": 5.0e7, "nu": 0.38, "thickness": 1.0e-3}
N = 8  # faces across and along the barrel


def parabolic_barrel(width=10.0, length=10.0, rise=3.0, n=10):
    """Quad grid of a barrel with a parabolic section (generators along x), supported along y = 0 and
    y = width, its two end arches free: vertices (m), faces, support indices."""
    Y = np.linspace(0.0, width, n + 1)
    Z = 4.0 * rise * Y / width * (1.0 - Y / width)
    vertices = np.array([[x, y, z] for x in np.linspace(0.0, length, n + 1) for y, z in zip(Y, Z)])
    faces = [[i * (n + 1) + j, (i + 1) * (n + 1) + j, (i + 1) * (n + 1) + j + 1, i * (n + 1) + j + 1]
             for i in range(n) for j in range(n)]
    supports = [i * (n + 1) + j for i in range(n + 1) for j in (0, n)]
    return vertices, faces, supports


def small_problem(ties=True):
    """A 4 x 4 pillow (boundary supported) with its four inner-ring vertices tied to the ground."""
    n = 4
    V = np.array([[i, j, 0.8 * np.sin(np.pi * i / n) * np.sin(np.pi * j / n)] for j in range(n + 1) for i in range(n + 1)])
    F = [[j * (n + 1) + i, j * (n + 1) + i + 1, (j + 1) * (n + 1) + i + 1, (j + 1) * (n + 1) + i] for j in range(n) for i in range(n)]
    fixed = [k for k, (x, y, _) in enumerate(V) if x in (0, n) or y in (0, n)]
    tied = np.array([6, 8, 16, 18])
    anchors = V[tied] * [1.0, 1.0, 0.0] + [0.1, -0.05, -0.5]  # not plumb below: the tie's direction matters
    lengths = np.linalg.norm(V[tied] - anchors, axis=1)
    kw = dict(target_vertices=V, faces=F, fixed=fixed, E=5e7, nu=0.38, thickness=1e-3, area_load=300.0,
              taut_weight=0.0, wrinkling=False, tol=1e-12)
    if ties:
        kw.update(cables=np.stack([tied, -1 - np.arange(4)], axis=1), cable_EA=2e5, cable_rest_length=lengths / 1.002,
                  anchors=anchors)
    return MaterialiseProblem(**kw), V, tied, anchors


def test_a_tie_pulls_its_vertex_towards_its_anchor_by_the_cable_law():
    pb, V, tied, anchors = small_problem()
    tau = np.ones(len(pb.faces))
    ev = pb.evaluate(tau, 0.01, P, gradient=False)
    X = ev.vertices
    assert X.shape == (len(pb.tri.vertices) + 4, 3)
    assert np.array_equal(X[pb.anchor_index(np.arange(4))], anchors)  # held where they are
    # the force of each tie from the closed-form law (Green-Lagrange strain e above the smoothing band)
    l = np.linalg.norm(X[tied] - anchors, axis=1)
    l0 = pb.cable_rest_length
    e = (l**2 - l0**2) / (2.0 * l0**2)
    assert np.all(e > CABLE_BAND)
    np.testing.assert_allclose(ev.fem.cable_forces, 2e5 * e * l / l0, rtol=1e-10)
    # the ties pull down: the tied vertices sit lower than without ties, the others hardly move
    free, _, _, _ = small_problem(ties=False)
    X0 = free.evaluate(tau, 0.01, P, gradient=False).vertices
    assert np.all(X[tied, 2] < X0[tied, 2] - 1e-3)
    # the deviation and every distance report only the membrane: an anchor is no vertex of it
    assert len(ev.deviation) == len(V)
    assert np.all(pb.distance_all(X)[pb.anchor_index(np.arange(4))] == 0.0)


def test_tie_gradients_match_central_differences():
    pb, V, tied, anchors = small_problem()
    rng = np.random.default_rng(3)
    tau = 1.0 + 0.2 * rng.random(len(pb.faces))
    offset = 0.01 * rng.standard_normal((len(pb.target), 3))
    l0 = pb.cable_rest_length * (1.0 - 0.003 * rng.random(4))
    c = 0.01

    ev = pb.evaluate(tau, c, P, offset=offset, cable_rest_length=l0)
    x, params = pb.state
    assert np.all(ev.fem.cable_forces > 0)  # every tie taut

    def f(c_=c, l0_=l0):
        pb.warm_start(x, params)
        return pb.evaluate(tau, c_, P, offset=offset, gradient=False, cable_rest_length=l0_).objective

    g = ev.grad_cable_rest_length
    for j in range(4):
        d = np.zeros(4)
        d[j] = 1e-6 * l0[j]
        fd = (f(l0_=l0 + d) - f(l0_=l0 - d)) / (2.0 * d[j])
        assert g[j] == pytest.approx(fd, rel=1e-6, abs=1e-6 * np.abs(g).max())
    fd = (f(c_=c + 1e-6) - f(c_=c - 1e-6)) / 2e-6
    assert ev.grad_strain == pytest.approx(fd, rel=1e-6)
    # an anchor's rest offset moves nothing: its gradient is zero
    assert np.all(ev.grad_rest.reshape(-1, 3)[pb.anchor_index(np.arange(4))] == 0.0)


def test_bad_ties_are_named():
    pb, V, tied, anchors = small_problem()
    with pytest.raises(InputError, match="anchor 4 of 4"):
        MaterialiseProblem(target_vertices=V, faces=pb.faces, fixed=pb.supports, E=5e7, nu=0.38, thickness=1e-3,
                           cables=[[6, -5]], cable_EA=1e5, anchors=anchors)
    mesh = Mesh.from_vertices_and_faces(*parabolic_barrel(n=4)[:2])
    scene = FormworkScene(target=mesh, settings={"materialise": {"ties": "sometimes"}})
    with pytest.raises(SceneError, match="settings.materialise.ties"):
        MaterialiseSettings.from_scene(scene)
    V, F, supports = parabolic_barrel(n=4)
    with pytest.raises(SceneError, match="vertex 0 is a support"):
        tie_vertices(V, supports, list(range(len(V))), [0])
    rows, ground = tie_vertices(V, supports, list(range(len(V))), True)
    assert ground == 0.0 and set(rows) == {k for k in range(len(V)) if k not in supports and V[k, 2] > 0.3}


def test_a_parabolic_barrel_meets_its_target_with_ties(tmp_path):
    V, F, supports = parabolic_barrel(n=N)
    mesh = Mesh.from_vertices_and_faces(V.tolist(), F)
    for key in mesh.vertices():
        mesh.vertex_attribute(key, "is_support", key in set(supports))
    scene = FormworkScene(target=mesh, supports="mesh", effects=EFFECTS, material=MATERIAL, materials=3)
    report = run(scene, tmp_path / "auto")  # ties "auto": without ties first, with them only after a miss
    assert report["converged"] and report["met"], {s: report[s].get("message") for s in ("fit", "materialise", "grouped")}
    hybrid = report["cables"]["hybrid"]
    assert hybrid["tie"] > 0 and hybrid["edge"] == 2 * N  # tied: the membrane alone missed the target
    records = json.load(open(tmp_path / "auto" / "edge_cables.json"))["cables"]
    ties = [r for r in records if r["kind"] == "tie"]
    assert len(ties) == hybrid["tie"] and max(r["force"] for r in ties) > 100.0  # they carry load
    for r in ties:  # plumb below its vertex, on the ground (the supports' level)
        x, y, _ = V[r["vertices"][0]]
        assert r["anchor"] == pytest.approx([x, y, 0.0], abs=1e-12)
    # the grouped scene reproduces the grouped state with its ties
    sim, sreport = simulate(str(tmp_path / "auto" / "grouped.scene.json"))
    inflated = json_load(str(tmp_path / "auto" / "grouped_inflated.json"))
    assert sreport["converged"] and sreport["cables"]["count"] == hybrid["count"]
    for k in inflated.vertices():
        assert np.allclose(sim.vertex_coordinates(k), inflated.vertex_coordinates(k), atol=1e-6), k


def test_a_free_edge_is_measured_to_the_boundary_of_the_target():
    """With ``free_edges="boundary"`` a vertex of a free edge that slides along the surface, away from the design's edge, deviates by
    its distance to that edge (the surface distance would be 0); an interior vertex by its distance to
    the surface."""
    n = 4
    V = np.array([[i / n, j / n, 0.0] for j in range(n + 1) for i in range(n + 1)])
    F = [[j * (n + 1) + i, j * (n + 1) + i + 1, (j + 1) * (n + 1) + i + 1, (j + 1) * (n + 1) + i] for j in range(n) for i in range(n)]
    fixed = [k for k, (x, y, _) in enumerate(V) if y == 0.0 or x in (0.0, 1.0)]  # the side y = 1 is free
    assert not len(MaterialiseProblem(target_vertices=V, faces=F, fixed=fixed, E=5e7, nu=0.38, thickness=1e-3).rim_vertices)
    pb = MaterialiseProblem(target_vertices=V, faces=F, fixed=fixed, E=5e7, nu=0.38, thickness=1e-3, free_edges="boundary")
    assert sorted(pb.rim_vertices) == [21, 22, 23]  # the free edge's vertices (its ends are supports)
    X = pb.target.copy()
    X[22] += [0.03, -0.2, 0.0]  # slid inward in the plane of the target: on the surface
    X[12] += [0.0, 0.0, 0.05]  # an interior vertex 5 cm off the surface
    S, d = pb.deviation(X)
    assert d[22] == pytest.approx(0.2, abs=1e-12) and np.allclose(S[22], [0.53, 1.0, 0.0], atol=1e-12)
    assert d[12] == pytest.approx(0.05, abs=1e-12)
    np.testing.assert_allclose(pb.surface_deviation(X), d, atol=1e-12)
    assert pb.distance_all(X)[22] == pytest.approx(0.2, abs=1e-12)
    assert pb.surface.distance(X[[22]])[0] == pytest.approx(0.0, abs=1e-12)  # what the surface alone says
