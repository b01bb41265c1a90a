"""The study: local process pool vs a Dask LocalCluster, the CSV and figure, and refinement.

The scene is a spherical cap under pressure with its whole boundary fixed on the sphere: a
membrane in uniform isotropic tension under a uniform pressure is exactly that sphere (Laplace),
so the discretisation error of the inflated membrane is measured against the analytic sphere and
must fall under refinement at the rate of a faceted sphere, O(h^2).
"""

import os

import numpy as np
import pytest
from compas.datastructures import Mesh

from compas_pneuform import cli
from compas_pneuform import study
from compas_pneuform.errors import InputError
from compas_pneuform.scene import FormworkScene
from compas_pneuform.plotting import pareto_front

R = 2.0
CENTRE = np.array([0.0, 0.0, -1.2])
SWEEPS = {"resolution": ["level", [1, 2]], "materialise": ["materialise_method", ["ga"]], "materials": ["materials", [1]]}


def cap(n=2, a=1.0):
    """Quad grid over [-a, a]^2 lifted onto the sphere (all vertices on it)."""
    xs = np.linspace(-a, a, n + 1)
    V = [[x, y, CENTRE[2] + np.sqrt(R * R - x * x - y * y)] for y in xs for x in xs]
    F = [[j * (n + 1) + i, j * (n + 1) + i + 1, (j + 1) * (n + 1) + i + 1, (j + 1) * (n + 1) + i]
         for j in range(n) for i in range(n)]
    return Mesh.from_vertices_and_faces(V, F)


def cap_scene():
    return FormworkScene(target=cap(), supports="boundary", effects=[{"type": "pressure", "pressure": 500.0}],
                 material={"E": 5e7, "nu": 0.38, "thickness": 0.002}, materials=2,
                 settings={"study": {"sweeps": SWEEPS, "reference": {"sphere": CENTRE.tolist() + [R]}}})


@pytest.fixture(scope="module")
def local(tmp_path_factory):
    """The study run from the CLI with a local pool of 2 processes."""
    folder = tmp_path_factory.mktemp("study")
    path = str(folder / "cap.scene.json")
    cap_scene().to_json(path)
    out = str(folder / "out")
    code = cli.main(["study", path, "-o", out, "--quick", "--workers", "2"])
    assert code == 0
    return path, out, study.read_csv(os.path.join(out, "study.csv"))


def test_dask_local_cluster_gives_the_same_numbers(local):
    from distributed import LocalCluster

    path, out, rows = local
    with LocalCluster(n_workers=1, threads_per_worker=2, processes=False, dashboard_address=None) as cluster:
        code = cli.main(["study", path, "-o", out + "_dask", "--quick", "--scheduler", cluster.scheduler_address])
    assert code == 0
    dask_rows = study.read_csv(os.path.join(out + "_dask", "study.csv"))
    assert [r["run"] for r in dask_rows] == [r["run"] for r in rows]
    checked = 0
    for a, b in zip(rows, dask_rows):
        for c in study.COLUMNS:
            if "deviation" in c or c == "surface_error":  # relative to the span; "_m" in m (span 2.83 m)
                assert abs(a[c] - b[c]) <= 1e-9, (a["run"], c, a[c], b[c])
                checked += 1
        for c in ("level", "tol", "fit_method", "materialise_method", "materials", "vertices"):
            assert a[c] == b[c]
    assert checked == 8 * len(rows)


def test_csv_has_one_row_per_run_with_settings_times_and_deviations(local):
    path, out, rows = local
    tasks = study.plan(path, quick=True)
    assert len(rows) == len(tasks) == 1 + 2 + 1 + 1
    with open(os.path.join(out, "study.csv")) as f:
        assert f.readline().strip().split(",") == study.COLUMNS
    for task, row in zip(tasks, rows):
        for c in ("run", "sweep", "level", "tol", "fit_method", "materialise_method", "materials", "fit_maxiter"):
            assert row[c] == task[c], c
        for c in ("fit_time_s", "materialise_time_s", "group_time_s"):
            assert row[c] > 0
        assert row["total_time_s"] >= row["fit_time_s"] + row["materialise_time_s"] + row["group_time_s"] - 1e-9
        for c in ("fit_max_deviation", "max_deviation", "mean_deviation", "surface_error"):
            assert np.isfinite(row[c]) and row[c] >= 0
        assert row["mean_deviation"] <= row["max_deviation"]
        assert row["max_deviation_m"] == pytest.approx(row["max_deviation"] * row["span_m"], rel=1e-12)
        # span: the plan diagonal of the square cap (its corners are supports)
        assert row["span_m"] == pytest.approx(2 * np.sqrt(2), rel=1e-12)
    assert {r["sweep"] for r in rows} == {"baseline", "resolution", "materialise", "materials"}
    assert [r["vertices"] for r in rows if r["sweep"] in ("baseline", "resolution")] == [9, 25, 81]
    table = open(os.path.join(out, "study.md")).read()
    assert table.count("\n| ") == len(rows) + 1  # header + one line per run


def test_figure_shows_every_row(local):
    _, out, rows = local
    with open(os.path.join(out, "study.png"), "rb") as f:
        assert f.read(8) == b"\x89PNG\r\n\x1a\n"
    plotted = study.write_results(rows, os.path.join(out, "again"))["plotted"]
    assert sorted(plotted) == ["materialise", "materials", "resolution"]
    seen = set()
    for sweep, points in plotted.items():
        expected = [r for r in rows if r["sweep"] in (sweep, "baseline")]
        assert [p[0] for p in points] == [r["run"] for r in expected]
        for (run, t, d), r in zip(points, expected):
            assert t == r["total_time_s"] and d == pytest.approx(r["max_deviation"], rel=1e-12)
        seen.update(p[0] for p in points)
    assert seen == {r["run"] for r in rows}


def test_refinement_error_falls_at_second_order(local):
    _, _, rows = local
    levels, errors, order = study.refinement_rate(rows)
    assert levels == [0, 1, 2]
    assert errors[0] > errors[1] > errors[2]
    # a faceted sphere: chord sagitta h^2 / (8 R), h halves per level -> order 2
    assert 1.6 < order < 2.4
    # the coarsest error is of the size of the sagitta of its longest chord (the face diagonal)
    h = np.hypot(1.0, 1.0)
    span = 2 * np.sqrt(2)
    assert 0.3 * h * h / (8 * R) / span < errors[0] < 1.5 * h * h / (8 * R) / span


def test_pareto_front():
    t = [3.0, 1.0, 2.0, 4.0, 2.5]
    d = [0.1, 0.5, 0.4, 0.05, 0.45]
    assert pareto_front(t, d) == [1, 2, 0, 3]  # (2.5, 0.45) is beaten by (2.0, 0.4)
    assert pareto_front([1.0, 1.0], [0.2, 0.1]) == [1]


def test_subdivision_keeps_supports_on_supported_boundary_edges():
    m = cap()
    for k in m.vertices():  # support only the row y = -1 (keys 0, 1, 2)
        m.vertex_attribute(k, "is_support", k in (0, 1, 2))
    fine, supports = study.subdivide(m, "mesh", 2)
    assert supports == "mesh"
    sup = [k for k in fine.vertices() if fine.vertex_attribute(k, "is_support")]
    ys = [fine.vertex_coordinates(k)[1] for k in sup]
    assert len(sup) == 9 and np.allclose(ys, -1.0)  # 8 segments on the supported side, no other vertex
    fine, supports = study.subdivide(cap(), [0, 1, 2, 5], 1)  # a list: 0-1-2 and 2-5 are supported edges
    xyz = {k: fine.vertex_coordinates(k) for k in supports}
    assert len(supports) == 4 + 3 and all(np.isclose(p[1], -1.0) or np.isclose(p[0], 1.0) for p in xyz.values())


def test_subdivision_projects_onto_the_reference_sphere():
    fine, _ = study.subdivide(cap(), "boundary", 2, sphere=CENTRE.tolist() + [R])
    V = np.array([fine.vertex_coordinates(k) for k in fine.vertices()])
    assert len(V) == 81
    assert np.allclose(np.linalg.norm(V - CENTRE, axis=1), R, atol=1e-12)


def test_bad_study_settings_are_reported():
    scene = cap_scene()
    with pytest.raises(InputError, match="unknown setting 'maxiter'"):
        study.plan(scene, baseline={"maxiter": 3})
    scene.settings["study"] = {"sweep": {}}
    with pytest.raises(InputError, match="settings.study.sweep"):
        study.plan(scene)
    scene.settings["study"] = {"reference": {"plane": [0, 0, 1]}}
    with pytest.raises(InputError, match="reference"):
        study.plan(scene)
