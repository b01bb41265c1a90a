"""Frozen features of the fit at ties: a vertex equidistant to two features keeps the one it had."""

import types

import numpy as np
import pytest

from compas_pneuform.discrete.surface import TargetSurface
from compas_pneuform.fit.problem import FitProblem


def valley():
    """Two triangles of a V-shaped valley, z = |x| over -1 <= x <= 1, 0 <= y <= 1 (mirror images in x = 0)."""
    V = np.array([[-1.0, 0.0, 1.0], [0.0, 0.0, 0.0], [0.0, 1.0, 0.0], [-1.0, 1.0, 1.0], [1.0, 0.0, 1.0], [1.0, 1.0, 1.0]])
    F = [[0, 1, 2, 3], [1, 4, 5, 2]]
    pb = FitProblem(types.SimpleNamespace(free=np.array([0])), TargetSurface(V, F), None, "surface", {})
    return pb


def test_a_tie_keeps_its_feature_and_a_real_change_does_not():
    pb = valley()
    on_plane = np.array([[0.0, 0.5, 0.5]])  # on the plane of symmetry: both faces at 0.5 / sqrt(2)
    left = pb.model(np.array([[-0.01, 0.5, 0.5]]))  # the left face's plane (normal (1, 0, 1) / sqrt(2)), frozen
    right = pb.model(np.array([[0.01, 0.5, 0.5]]))
    n_left, n_right = np.array([1.0, 0.0, 1.0]) / np.sqrt(2.0), np.array([-1.0, 0.0, 1.0]) / np.sqrt(2.0)
    np.testing.assert_allclose(left.M[0], np.outer(n_left, n_left), atol=1e-12)
    np.testing.assert_allclose(right.M[0], np.outer(n_right, n_right), atol=1e-12)
    d = 0.5 / np.sqrt(2.0)
    for old in (left, right):  # both are exact on the plane of symmetry
        assert np.linalg.norm(old.residual(on_plane)) == pytest.approx(d, rel=1e-12)
    tied = pb.model(on_plane)  # whichever the tie-break picks
    for old in (left, right):
        kept = tied.keeping(old, on_plane)
        assert kept.key[0] == old.key[0]
        np.testing.assert_array_equal(kept.M, old.M)
    # a vertex that moved over the other face: the old plane no longer gives its distance, so the
    # new feature is taken
    moved = np.array([[0.3, 0.5, 0.5]])
    new = pb.model(moved)
    np.testing.assert_allclose(new.M[0], np.outer(n_right, n_right), atol=1e-12)
    assert np.linalg.norm(left.residual(moved)) == pytest.approx(0.8 / np.sqrt(2.0), rel=1e-12)
    assert np.linalg.norm(new.residual(moved)) == pytest.approx(0.2 / np.sqrt(2.0), rel=1e-12)
    taken = new.keeping(left, moved)
    assert taken.key[0] == new.key[0]
    np.testing.assert_array_equal(taken.M, new.M)


def test_symmetric_cross_vault_fit_converges(tmp_path):
    """The compas_tna cross vault on its 4 corners is symmetric: vertices on its planes of symmetry
    are equidistant to mirror faces. With the features of ties re-picked by the tie-break the fit's
    outer loop kept seeing feature changes and stopped at its iteration limit (200, max deviation
    3.8 mm); with ties kept it reaches deviation_tol (1e-4 of the 14.1 m span). Its outer loop
    crosses the planes' kinks by halving first steps that raise the true distance: 350 iterations
    with exact Levenberg-Marquardt steps (142 with the inexact ones of SuperLU in symmetric mode
    before the block LDL^T of the step system), well inside the fit's limit of 500."""
    pytest.importorskip("compas_tna")
    from compas_tna.diagrams import FormDiagram
    from compas_tna.equilibrium import vertical_from_zmax

    from compas_pneuform.workflow.compute import fit_stage

    form = FormDiagram.create_cross(n=10, supports="corners")
    vertical_from_zmax(form, 3.0, kmax=200)
    form.to_json(str(tmp_path / "cross.json"))
    scene = {"target": str(tmp_path / "cross.json"), "supports": "mesh", "materials": 3,
             "effects": [{"type": "pressure", "pressure": 1000.0},
                         {"type": "concrete", "thickness": 0.02, "density": 1600.0}]}
    report = fit_stage(scene).to_report()
    assert report["converged"], report["message"]
    assert report["criterion"] == "deviation"
    assert report["iterations"] < 400
    assert report["max_deviation"] <= report["deviation_tol"]
