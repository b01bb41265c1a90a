"""Coarse to fine: recognising a quad subdivision, carrying a coarse level's results to the fine
mesh, and the pipeline solving a subdivided target from its coarser mesh."""

import numpy as np
import pytest
from compas.datastructures import Mesh

from compas_pneuform.discrete.arrays import mesh_arrays
from compas_pneuform.discrete.hierarchy import coarsen
from compas_pneuform.discrete.triangulation import triangulate
from compas_pneuform.errors import SceneError
from compas_pneuform.scene import FormworkScene
from compas_pneuform.workflow.compute import run_pipeline
from compas_pneuform.workflow.multilevel import coarser
from compas_pneuform.workflow.multilevel import fem_prolongation
from compas_pneuform.workflow.multilevel import prolonged_forcedensities
from compas_pneuform.workflow.multilevel import restricted_cables
from compas_pneuform.workflow.settings import MaterialiseSettings


def mixed_mesh():
    """Quads, a triangle and a pentagon, not flat."""
    V = [[0, 0, 0], [1, 0, 0.1], [2, 0, 0], [3, 0.2, 0.3], [0, 1, 0.2], [1, 1, 0.5], [2, 1, 0.4], [3, 1, 0.1],
         [0, 2, 0], [1, 2, 0.3], [2, 2, 0.2], [3.5, 2.2, 0], [1.5, 3, 0.1]]
    F = [[0, 1, 5, 4], [1, 2, 6, 5], [2, 3, 7, 6], [4, 5, 9, 8], [6, 7, 11, 10], [5, 6, 10, 12, 9], [8, 9, 12]]
    return Mesh.from_vertices_and_faces(V, F)


def indexed(mesh):
    keys, V, E, F = mesh_arrays(mesh)
    return keys, V, E, F


def test_coarsen_recovers_the_mesh_a_quad_subdivision_came_from():
    coarse = mixed_mesh()
    fine = coarse.subdivided("quad")
    keys, V, _, F = indexed(fine)
    c = coarsen(F, len(keys))
    assert c is not None
    # the coarse vertices are the original ones (compas keeps their keys), the faces the original
    # faces up to their starting vertex, in the same orientation
    ckeys = [keys[i] for i in c.vertices]
    assert sorted(ckeys) == sorted(coarse.vertices())
    got = {tuple(np.roll([ckeys[j] for j in f], -int(np.argmin([ckeys[j] for j in f])))) for f in c.faces}
    want = {tuple(np.roll(coarse.face_vertices(f), -int(np.argmin(coarse.face_vertices(f))))) for f in coarse.faces()}
    assert got == want
    # linear subdivision: every fine vertex from the coarse ones
    assert np.allclose(c.prolongation @ V[c.vertices], V, atol=1e-12)
    # each fine face lies in its parent (its coarse corner is a corner of the parent)
    for fi, f in enumerate(F):
        corner = [v for v in f if c.kind[v] == 0]
        assert len(corner) == 1 and int(np.flatnonzero(c.vertices == corner[0])[0]) in c.faces[c.parent[fi]]


def test_coarsen_refuses_what_is_no_subdivision():
    grid = Mesh.from_meshgrid(dx=3.0, nx=3)  # 3 x 3 quads: no 2 x 2 blocks
    keys, _, _, F = indexed(grid)
    assert coarsen(F, len(keys)) is None
    tri = Mesh.from_vertices_and_faces([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]])
    assert coarsen([[0, 1, 2]], 3) is None and tri.number_of_faces() == 1


def test_coarser_takes_only_exact_subdivisions():
    base = mixed_mesh()
    for k in base.vertices():
        base.vertex_attribute(k, "is_support", k in (0, 2, 8))
    scene = FormworkScene(target=base.subdivided("quad"), supports="mesh",
                          effects=[{"type": "pressure", "pressure": 500.0}])
    level = coarser(scene, 1)
    assert level is not None and level.scene.target.number_of_faces() == base.number_of_faces()
    assert sorted(level.scene.fixed_keys(level.scene.target)) == [0, 2, 8]
    assert coarser(scene, base.number_of_faces() + 1) is None  # below the smallest coarse level
    smooth = FormworkScene(target=base.subdivided("catmullclark"), supports="boundary",
                           effects=[{"type": "pressure", "pressure": 500.0}])
    assert coarser(smooth, 1) is None  # a smoothing scheme moves the coarse vertices: not one surface


def test_carried_force_densities_keep_membrane_stress_and_crease_force():
    """A membrane's q is its stress resultant (N/m), kept on refinement; a crease carrying a force F
    beyond the membrane's share needs q = F / L on edges of half the length."""
    n = 4
    coarse = Mesh.from_meshgrid(dx=4.0, nx=n)
    fine = coarse.subdivided("quad")
    keys, V, E, F = indexed(fine)
    c = coarsen(F, len(keys))
    _, Vc, Ec, _ = indexed(coarse)
    ckeys = [keys[i] for i in c.vertices]
    assert ckeys == list(coarse.vertices())
    q_membrane, F_crease = 3.0e3, 1.2e4
    L = 1.0
    crease = np.isclose(Vc[Ec[:, 0], 1], 2.0) & np.isclose(Vc[Ec[:, 1], 1], 2.0)  # the line y = 2
    qc = np.where(crease, q_membrane + F_crease / L, q_membrane)
    qf = prolonged_forcedensities(c, Ec, qc, E)
    on_crease = np.isclose(V[E[:, 0], 1], 2.0) & np.isclose(V[E[:, 1], 1], 2.0)
    assert on_crease.sum() == 2 * crease.sum()
    assert np.allclose(qf[~on_crease], q_membrane)
    assert np.allclose(qf[on_crease], q_membrane + F_crease / (L / 2))  # the same force on half the length


def test_fem_prolongation_maps_the_coarse_fem_mesh_onto_the_fine():
    coarse = mixed_mesh()
    fine = coarse.subdivided("quad")
    keys, V, _, F = indexed(fine)
    c = coarsen(F, len(keys))
    Vc = V[c.vertices]

    class Problem:  # the attributes fem_prolongation reads
        def __init__(self, vertices, faces):
            self.tri = triangulate(vertices, faces, scheme="centroid fan")
            self.target, self.faces, self.n = self.tri.vertices, faces, len(vertices)

    cp, fp = Problem(Vc, c.faces), Problem(V, F)
    Q = fem_prolongation(c, cp, fp)
    assert Q.shape == (len(fp.target), len(cp.target))
    assert np.allclose(Q @ cp.target, fp.target, atol=1e-12)  # centroids included
    assert np.allclose(Q.sum(axis=1), 1.0)


def test_restricted_cables_follow_the_coarse_edges():
    coarse = Mesh.from_meshgrid(dx=2.0, nx=2)
    fine = coarse.subdivided("quad")
    keys, V, E, F = indexed(fine)
    c = coarsen(F, len(keys))
    _, Vc, Ec, _ = indexed(coarse)
    rows = np.flatnonzero(np.isclose(V[E, 1], 0.0).all(axis=1))  # the fine edges along y = 0
    inside = np.flatnonzero(np.isclose(V[E, 1], 0.5).all(axis=1))  # inside coarse faces: no coarse edge
    out, kinds = restricted_cables(c, E, (np.r_[rows, inside], ["edge"] * len(rows) + ["crease"] * len(inside)), Ec)
    assert sorted(map(tuple, np.sort(Ec[out], axis=1))) == sorted(
        tuple(sorted(e)) for e in np.asarray(Ec) if np.isclose(Vc[e, 1], 0.0).all())
    assert kinds == ["edge"] * len(out)


def subdivided_pillow(n=4, L=4.0, h=0.8):
    V = [[i * L / n, j * L / n, h * (1 - (2 * i / n - 1) ** 2) * (1 - (2 * j / n - 1) ** 2)]
         for j in range(n + 1) for i in range(n + 1)]
    idx = lambda i, j: j * (n + 1) + i  # noqa: E731
    F = [[idx(i, j), idx(i + 1, j), idx(i + 1, j + 1), idx(i, j + 1)] for j in range(n) for i in range(n)]
    return Mesh.from_vertices_and_faces(V, F).subdivided("quad")


def scene(**materialise):
    settings = {"materialise": dict({"coarse_faces": 64}, **materialise)}
    return FormworkScene(target=subdivided_pillow(n=8), supports="boundary",
                         effects=[{"type": "pressure", "pressure": 800.0},
                                  {"type": "concrete", "thickness": 0.02, "density": 1600.0}],
                         material={"E": 5e7, "nu": 0.38, "thickness": 2e-3}, materials=2, settings=settings)


@pytest.fixture(scope="module")
def both():
    return run_pipeline(scene()), run_pipeline(scene(coarse_to_fine=False))


def test_pipeline_solves_a_subdivided_target_from_its_coarser_mesh(both):
    multi, single = both
    report = multi.to_report()
    levels = report["materialise"]["levels"]
    assert [lv["faces"] for lv in levels] == [64]
    assert levels[0]["fit"]["converged"] and levels[0]["materialise"]["converged"]
    assert single.to_report()["materialise"]["levels"] == []
    for section in ("fit", "materialise", "grouped"):
        assert report[section]["converged"], section
    # the fine per-face stage started from the coarse level's result: one stage, the last exponent
    assert report["materialise"]["norm_stages"] == [16.0]
    assert len(multi.materialise.result.relative_thickness) == 256
    # and ends no worse than the fine mesh solved on its own
    assert report["grouped"]["max_deviation"] <= single.to_report()["grouped"]["max_deviation"]


def test_a_carried_start_without_equilibrium_is_scaled_above_the_load():
    """Force densities 1000 times too weak for the pressure have no FDM equilibrium; scaled by the
    ratio of the load to their ceiling (times 1.1) they are the fit's own, up to a factor of about
    1.1 x 1000: the fit starts from them and converges."""
    from compas_pneuform.workflow.compute import CEILING_MARGIN
    from compas_pneuform.workflow.compute import fit_from
    from compas_pneuform.workflow.compute import fit_stage

    fine = scene()
    lines = []
    own = fit_stage(fine)
    weak = own.forcedensities * 1e-3  # far below the pressure's ceiling: no FDM equilibrium
    fit = fit_from(fine, weak, say=lambda stage, message: lines.append(message))
    assert fit.result.converged
    assert len(lines) == 1 and "no equilibrium" in lines[0] and "scaled by" in lines[0]
    s = float(lines[0].rsplit("scaled by", 1)[1])
    # the ceiling of own q lies above the load (it has an equilibrium), that of q / 1000 1000 times lower
    assert 1e3 * CEILING_MARGIN * 0.5 < s < 1e3 * CEILING_MARGIN


# -- where the fine stages stop (settings.materialise.coarse_finish) ----------------------------


def test_the_grouped_stage_stops_once_it_carries_the_per_face_quality_over(both):
    """On the pillow the coarse level fits its own vertices far closer than the fine mesh can (the
    fine per-face stage runs on to the objective-change test); the grouped stage stops as soon as it
    is no worse than that converged per-face result, and without ``coarse_finish`` it runs on. With
    the default short first step (``coarse_first_step``) the grouped stage here meets the
    objective-change test first, so the rule is shown with the full first step."""
    report = both[0].to_report()
    m, g = report["materialise"], report["grouped"]
    assert m["converged"] and m["criterion"] == "objective_change"
    assert g["converged"] and g["criterion"] in ("objective_change", "per_face_deviation")
    full = run_pipeline(scene(coarse_first_step=1.0)).to_report()
    m1, g1 = full["materialise"], full["grouped"]
    assert m1["converged"] and m1["criterion"] == "objective_change"
    assert g1["converged"] and g1["criterion"] == "per_face_deviation"
    assert g1["max_deviation"] <= m1["max_deviation"]
    assert "the per-face stage's" in g1["optimiser_message"]
    on = run_pipeline(scene(coarse_finish=False, coarse_first_step=1.0)).to_report()["grouped"]
    assert on["criterion"] == "objective_change" and on["iterations"] > g1["iterations"]


@pytest.mark.parametrize("bad", [0.0, -0.1, 1.5, float("nan")])
def test_a_first_step_outside_0_1_is_refused(bad):
    with pytest.raises(SceneError, match="settings.materialise.coarse_first_step"):
        MaterialiseSettings.from_scene(scene(), {"coarse_first_step": bad})


def test_a_stage_that_did_not_converge_sets_no_bar():
    """With 10 iterations per stage the fine per-face stage stops at its limit (not converged): the
    grouped stage after it is not held to its deviation and runs on to the objective-change test."""
    report = run_pipeline(scene(maxiter=10, norm_maxiter=10)).to_report()
    assert not report["materialise"]["converged"]
    assert report["grouped"]["criterion"] == "objective_change"


def test_the_creased_vault_refined_once_carries_the_coarse_quality_over():
    """The bundled creased vault subdivided once (6,144 FEM triangles; issue 12): the fine per-face
    stage stops once it is no worse than the coarse level's converged per-face result, the grouped
    stage once it is no worse than that; every stage converged."""
    import os

    from compas_pneuform.study import subdivide

    data = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "data")
    coarse = FormworkScene.from_json(os.path.join(data, "creased_vault.scene.json"))
    mesh, supports = subdivide(coarse.target, coarse.supports, 1)
    fine = FormworkScene(target=mesh, supports=supports, effects=coarse.effects, material=coarse.material,
                         materials=coarse.materials, settings=coarse.settings, units=coarse.units)
    report = run_pipeline(fine).to_report()
    level = report["materialise"]["levels"][0]
    assert level["faces"] == 384 and level["materialise"]["converged"]
    m, g = report["materialise"], report["grouped"]
    assert report["fit"]["converged"] and m["converged"] and g["converged"]
    assert m["criterion"] == "coarse_deviation"
    assert m["max_deviation_ratio"] <= level["materialise"]["max_deviation_ratio"]
    assert g["criterion"] in ("per_face_deviation", "objective_change")
    assert g["max_deviation"] <= m["max_deviation"] or g["criterion"] == "objective_change"
