"""Hybrid materialisation (membrane + cables): cord catalogue, cable selection, the adjoint gradient
with respect to the cables' rest lengths, and the pipeline on a cross vault standing on its corners."""

import itertools
import json
import os
import time

import meshio
import numpy as np
import pytest

from compas_pneuform.errors import SceneError
from compas_pneuform.fem.membrane import MembraneModel
from compas_pneuform.materialise import MaterialiseProblem, initial_materialisation
from compas_pneuform.materialise.catalogue import (CATALOGUE, group_cords, required_cord, rest_length_for_force)
from compas_pneuform.materialise.hybrid import membrane_share, select_cables, size_cables, valley_edges
from compas_pneuform.materialise.problem import CABLE_BAND, cable_force_partials
from compas_pneuform.scene import FormworkScene
from compas_pneuform.workflow.compute import fit_stage, run_pipeline
from compas_pneuform.workflow.export import write_pipeline
from compas_pneuform.workflow.settings import MaterialiseSettings


def cross_vault_scene(n=6, **settings):
    """A cross vault made with compas_tna, standing on its 4 corners with its 4 arches free; the
    scene of issue 14 (1000 Pa, 2 cm of concrete at 1600 kg/m^3, E = 50 MPa, nu = 0.38, t0 = 1 mm)."""
    diagrams = pytest.importorskip("compas_tna.diagrams")
    equilibrium = pytest.importorskip("compas_tna.equilibrium")
    form = diagrams.FormDiagram.create_cross(x_span=(0.0, 10.0), y_span=(0.0, 10.0), n=n, supports="corners")
    equilibrium.vertical_from_zmax(form, 3.0, kmax=200)
    effects = [{"type": "pressure", "pressure": 1000.0}, {"type": "concrete", "thickness": 0.02, "density": 1600.0}]
    return FormworkScene(target=form, supports="mesh", effects=effects, material={"E": 5.0e7, "nu": 0.38, "thickness": 1.0e-3},
                 materials=3, settings={"materialise": settings})


# -- catalogue ----------------------------------------------------------------------------------


def test_catalogue_matches_the_standard_table():
    # EN 12385-4, 6x36WS-IWRC, grade 1770: minimum breaking force of the 8 mm and 20 mm ropes (kN, rounded)
    mbf = {c.diameter: c.breaking_load for c in CATALOGUE}
    assert mbf[0.008] / 1e3 == pytest.approx(40.3, abs=0.05)
    assert mbf[0.020] / 1e3 == pytest.approx(252.0, abs=0.5)
    assert all(a.EA < b.EA and a.breaking_load < b.breaking_load for a, b in zip(CATALOGUE, CATALOGUE[1:]))


def test_required_cord_is_the_thinnest_that_carries_the_force():
    F = 30.0e3
    i = required_cord(F, strain=0.005, safety_factor=2.5)
    c = CATALOGUE[i]
    assert c.working_load(2.5) >= F and c.EA * 0.005 >= F
    p = CATALOGUE[i - 1]
    assert p.working_load(2.5) < F or p.EA * 0.005 < F
    # beyond the catalogue: the strongest cord, which then carries more than its working load
    strongest = CATALOGUE[required_cord(1e9)]
    assert strongest is CATALOGUE[-1] and strongest.working_load(2.5) < 1e9


def test_rest_length_reproduces_the_force_of_the_fem_cable():
    # one cable between two fixed points 2 m apart: the C++ element's force at the computed rest length,
    # above the smoothing band of the slack/taut transition (Green-Lagrange strain 1e-5) and inside it
    length, EA = 2.0, 2.9e6
    for F in (0.0, 5.0e3, 60.0e3, 0.3, 14.5, 28.7, 29.5):
        l0 = float(rest_length_for_force(length, F, EA))
        model = MembraneModel(rest_vertices=[[0, 0, 0], [length, 0, 0]], triangles=None, fixed=[0, 1], E=1.0, nu=0.0,
                              cables=[[0, 1]])
        forces = model.cable_forces([[0, 0, 0], [length, 0, 0]], cable_EA=EA, cable_rest_length=max(l0, 1e-12))
        assert forces[0] == pytest.approx(F, rel=1e-10, abs=1e-6)


def test_group_cords_is_the_cheapest_partition():
    rng = np.random.default_rng(3)
    for _ in range(20):
        req = rng.integers(0, 12, size=9)
        L = rng.uniform(0.5, 3.0, size=9)
        for k in (1, 2, 3):
            got = group_cords(req, L, k)
            assert np.all(got >= req) and len(set(got)) <= k
            cost = lambda a: sum(CATALOGUE[s].area * l for s, l in zip(a, L))  # noqa: E731
            sizes = sorted(set(req))
            best = np.inf  # brute force: every choice of at most k offered sizes among the required ones
            for m in range(1, k + 1):
                for offer in itertools.combinations(sizes, m):
                    if max(offer) < max(sizes):
                        continue
                    best = min(best, cost([min(o for o in offer if o >= r) for r in req]))
            assert cost(got) == pytest.approx(best, rel=1e-12)


# -- selection and settings ---------------------------------------------------------------------


def grid(n=3):
    V = np.array([[i, j, 0.0] for j in range(n + 1) for i in range(n + 1)], dtype=float)
    idx = lambda i, j: j * (n + 1) + i  # noqa: E731
    F = [[idx(i, j), idx(i + 1, j), idx(i + 1, j + 1), idx(i, j + 1)] for j in range(n) for i in range(n)]
    E = sorted({tuple(sorted((f[a], f[(a + 1) % 4]))) for f in F for a in range(4)})
    return V, F, np.array(E)


def test_selection_free_edges_creases_and_key_lists():
    V, F, E = grid(3)
    keys = ["v{}".format(i) for i in range(len(V))]
    fixed = [0, 3, 12, 15]
    forces = np.full(len(E), 100.0)
    crease = int(np.flatnonzero((E == [5, 6]).all(axis=1))[0])
    forces[crease] = 1.0e5  # above E t c w = 5e7 * 1e-3 * 0.25 * 1 m = 12.5 kN
    rows, kind = select_cables(vertices=V, faces=F, edges=E, forces=forces, fixed=fixed, keys=keys, E=5e7,
                               thickness_max=1e-3, strain_max=0.25)
    rim = [j for j, (u, v) in enumerate(E) if {u, v} <= set(range(16)) - {5, 6, 9, 10}
           and (V[u][0] == V[v][0] in (0, 3) or V[u][1] == V[v][1] in (0, 3))]
    assert sorted(rows) == sorted(rim + [crease])
    assert kind.count("crease") == 1 and kind.count("edge") == 12
    rows, kind = select_cables(vertices=V, faces=F, edges=E, forces=forces, fixed=fixed, keys=keys, E=5e7,
                               thickness_max=1e-3, strain_max=0.25, edge_cables=[["v0", "v1", "v2"]], crease_cables=False)
    assert sorted(map(tuple, E[rows])) == [(0, 1), (1, 2)] and kind == ["given", "given"]
    with pytest.raises(SceneError, match="settings.materialise.edge_cables.*'v9'.*'v0'"):
        select_cables(vertices=V, faces=F, edges=E, forces=forces, fixed=fixed, keys=keys, E=5e7, thickness_max=1e-3,
                      strain_max=0.25, edge_cables=[["v9", "v0"]])
    with pytest.raises(SceneError, match="'nope'"):
        select_cables(vertices=V, faces=F, edges=E, forces=forces, fixed=fixed, keys=keys, E=5e7, thickness_max=1e-3,
                      strain_max=0.25, crease_cables=[["nope", "v0"]])


def folded_plates(fold_deg, valley=True):
    """Two unit squares joined along the y axis (edge 1-4), the second rotated by ``fold_deg`` about it,
    upwards (towards the faces' +z normals: a valley) or downwards (a ridge)."""
    a = np.radians(fold_deg) * (1.0 if valley else -1.0)
    x, z = np.cos(a), np.sin(a)
    V = [[-1, 0, 0], [0, 0, 0], [x, 0, z], [-1, 1, 0], [0, 1, 0], [x, 1, z]]
    return V, [[0, 1, 4, 3], [1, 2, 5, 4]], np.array([[1, 4], [0, 1], [1, 2]])


@pytest.mark.parametrize("fold", [5.0, 19.0, 21.0, 60.0, 120.0])
def test_valley_creases_by_their_fold(fold):
    V, F, E = folded_plates(fold)
    assert valley_edges(V, F, E, [], 20.0).tolist() == [fold >= 20.0, False, False]
    V, F, E = folded_plates(fold, valley=False)  # a ridge: the pressure rounds it, no cable pulls it in
    assert not valley_edges(V, F, E, [], 20.0).any()
    V, F, E = folded_plates(fold)
    assert not valley_edges(V, F, E, [1, 4], 1.0).any()  # an edge between two supports is no cable


def test_valley_rule_is_part_of_crease_cables():
    V, F, E = folded_plates(30.0)
    common = dict(vertices=V, faces=F, edges=E, forces=np.zeros(3), fixed=[0, 3], keys=list(range(6)), E=5e7,
                  thickness_max=1e-3, strain_max=0.25, edge_cables=False)
    assert select_cables(**common)[0].tolist() == []  # off by default: only forces select creases
    rows, kind = select_cables(crease_angle=20.0, **common)
    assert rows.tolist() == [0] and kind == ["crease"]
    assert select_cables(crease_angle=20.0, **dict(common, crease_cables=False))[0].tolist() == []
    assert select_cables(crease_angle=45.0, **common)[0].tolist() == []


def test_settings_are_checked_with_their_key():
    scene = FormworkScene(settings={"materialise": {"edge_cables": [[0, 1, 2]], "crease_cables": False, "cable_sizes": 2}})
    s = MaterialiseSettings.from_scene(scene)
    assert s.edge_cables == [[0, 1, 2]] and s.crease_cables is False and s.cable_sizes == 2
    assert MaterialiseSettings.from_scene(FormworkScene()).crease_angle is None
    for bad in ({"edge_cables": "yes"}, {"cable_sizes": 0}, {"cable_strain": 0.5}, {"cable_safety_factor": 0.5},
                {"crease_angle": 0}, {"crease_angle": 180.0}, {"crease_angle": "20"}, {"crease_angle": True}):
        with pytest.raises(SceneError, match="settings.materialise." + next(iter(bad))):
            MaterialiseSettings.from_scene(FormworkScene(settings={"materialise": bad}))


# -- the adjoint gradient w.r.t. the cables' rest lengths -----------------------------------------


@pytest.fixture(scope="module")
def fitted():
    return fit_stage(cross_vault_scene(n=4))


def hybrid_start(fit):
    """The issue's membrane, the cables the default rules select on ``fit``, and the initial design."""
    mat = {"E": 5.0e7, "nu": 0.38, "thickness": 1.0e-3}
    rows, kind = select_cables(vertices=fit.vertices, faces=fit.faces, edges=fit.edges, forces=fit.forces, fixed=fit.fixed,
                               keys=fit.keys, E=mat["E"], thickness_max=1.2e-3, strain_max=0.25)
    sel = size_cables(rows, kind, vertices=fit.vertices, edges=fit.edges, forces=fit.forces)
    share = membrane_share(vertices=fit.vertices, faces=fit.faces, edges=fit.edges, forces=fit.forces, rows=rows)
    init = initial_materialisation(share, target_vertices=fit.vertices, faces=fit.faces, edges=fit.edges,
                                   fixed=fit.fixed, E=mat["E"], thickness=mat["thickness"],
                                   network_vertices=fit.fitted_vertices)
    return mat, rows, kind, sel, init


def test_gradient_wrt_cable_rest_lengths(fitted):
    fit = fitted
    mat, rows, kind, sel, init = hybrid_start(fit)
    assert kind.count("edge") == 16  # the four free arches
    pb = MaterialiseProblem(target_vertices=fit.vertices, faces=fit.faces, fixed=fit.fixed, E=mat["E"], nu=mat["nu"],
                            thickness=mat["thickness"], area_load=fit.scene.area_load, cables=sel.edges, cable_EA=sel.EA,
                            cable_rest_length=sel.rest_lengths, tol=1e-12)
    tau, c, p = init.relative_thickness, init.strain, fit.scene.pressure
    ev = pb.evaluate(tau, c, p, norm=8.0)
    x, params = pb.state
    g = ev.grad_cable_rest_length
    assert g.shape == (len(rows),)
    for j in range(0, len(rows), 3):
        h = 1e-6 * sel.rest_lengths[j]
        f = []
        for s in (1.0, -1.0):
            l0 = sel.rest_lengths.copy()
            l0[j] += s * h
            pb.warm_start(x, params)
            f.append(pb.evaluate(tau, c, p, norm=8.0, gradient=False, cable_rest_length=l0).objective)
        fd = (f[0] - f[1]) / (2 * h)
        assert g[j] == pytest.approx(fd, rel=1e-6, abs=1e-6 * np.abs(g).max())


def test_cable_force_partials_match_the_element_and_finite_differences():
    # taut, in the smoothed band and slack: N against the C++ element, the partials against central differences
    rng = np.random.default_rng(7)
    x0 = rng.normal(size=(6, 3))
    u = rng.normal(size=(6, 3))
    u /= np.linalg.norm(u, axis=1)[:, None]
    l0 = rng.uniform(0.5, 2.0, size=6)
    e = np.array([0.02, 0.004, 0.5 * CABLE_BAND, 0.9 * CABLE_BAND, -0.01, 0.1])  # Green-Lagrange strains
    x1 = x0 + u * (l0 * np.sqrt(1.0 + 2.0 * e))[:, None]
    EA = rng.uniform(1e5, 1e6, size=6)
    N, dx1, dl0 = cable_force_partials(x0, x1, EA, l0)
    V = np.vstack([x0, x1])
    model = MembraneModel(rest_vertices=V, triangles=None, fixed=list(range(12)), E=1.0, nu=0.0,
                          cables=[[i, 6 + i] for i in range(6)])
    assert np.allclose(N, model.cable_forces(V, cable_EA=EA, cable_rest_length=l0), rtol=1e-12, atol=1e-9)
    assert N[4] == 0.0 and np.all(dx1[4] == 0.0) and dl0[4] == 0.0
    for j in range(6):
        h = 1e-4 * CABLE_BAND * l0[j]
        for k in range(3):
            a, b = x1.copy(), x1.copy()
            a[j, k] += h
            b[j, k] -= h
            fd = (cable_force_partials(x0, a, EA, l0)[0][j] - cable_force_partials(x0, b, EA, l0)[0][j]) / (2 * h)
            assert dx1[j, k] == pytest.approx(fd, rel=1e-6, abs=1e-6 * EA[j])
        a, b = l0.copy(), l0.copy()
        a[j] += h
        b[j] -= h
        fd = (cable_force_partials(x0, x1, EA, a)[0][j] - cable_force_partials(x0, x1, EA, b)[0][j]) / (2 * h)
        assert dl0[j] == pytest.approx(fd, rel=1e-6, abs=1e-6 * EA[j])


def test_gradient_of_the_cable_force_term(fitted):
    # the cable-force term's adjoint gradient w.r.t. rest lengths, thickness, strain and pressure against central
    # differences; and the term's value against the forces of the FEM cables
    fit = fitted
    mat, rows, kind, sel, init = hybrid_start(fit)
    kw = dict(target_vertices=fit.vertices, faces=fit.faces, fixed=fit.fixed, E=mat["E"], nu=mat["nu"],
              thickness=mat["thickness"], area_load=fit.scene.area_load, cables=sel.edges, cable_EA=sel.EA,
              cable_rest_length=sel.rest_lengths, tol=1e-12, wrinkling=True)
    target = sel.forces.copy()
    target[0] = 0.0  # a cable without a target force is not in the term
    pb = MaterialiseProblem(cable_forces=target, cable_force_weight=2.0, **kw)
    plain = MaterialiseProblem(**kw)
    tau, c, p = init.relative_thickness, init.strain, fit.scene.pressure
    ev = pb.evaluate(tau, c, p, norm=8.0)
    ev0 = plain.evaluate(tau, c, p, norm=8.0, gradient=False)
    N = ev.fem.cable_forces
    n = int(pb.measured.sum())
    expected = 2.0 * n / (len(N) - 1) * np.sum(((N[1:] - target[1:]) / target[1:]) ** 2)
    assert ev.objective - ev0.objective == pytest.approx(expected, rel=1e-9)
    assert expected > 1e-2 * ev0.objective  # the term is not negligible here, so the check below tests it
    x, params = pb.state

    def objective(tau=tau, c=c, p=p, l0=sel.rest_lengths):
        pb.warm_start(x, params)
        return pb.evaluate(tau, c, p, norm=8.0, gradient=False, cable_rest_length=l0).objective

    for j in range(0, len(rows), 3):
        h = 1e-6 * sel.rest_lengths[j]
        a, b = sel.rest_lengths.copy(), sel.rest_lengths.copy()
        a[j] += h
        b[j] -= h
        fd = (objective(l0=a) - objective(l0=b)) / (2 * h)
        g = ev.grad_cable_rest_length
        assert g[j] == pytest.approx(fd, rel=1e-5, abs=1e-6 * np.abs(g).max())
    for i in range(0, len(tau), 7):
        h = 1e-6
        a, b = tau.copy(), tau.copy()
        a[i] += h
        b[i] -= h
        fd = (objective(tau=a) - objective(tau=b)) / (2 * h)
        assert ev.grad_thickness[i] == pytest.approx(fd, rel=1e-5, abs=1e-6 * np.abs(ev.grad_thickness).max())
    h = 1e-6 * c
    assert ev.grad_strain == pytest.approx((objective(c=c + h) - objective(c=c - h)) / (2 * h), rel=1e-5)
    h = 1e-6 * p
    assert ev.grad_pressure == pytest.approx((objective(p=p + h) - objective(p=p - h)) / (2 * h), rel=1e-5)


# -- the pipeline on the cross vault ------------------------------------------------------------


@pytest.fixture(scope="module")
def cross_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("cross")
    start = time.perf_counter()
    messages = []
    result = run_pipeline(cross_vault_scene(n=8), progress=lambda stage, message: messages.append(message))
    elapsed = time.perf_counter() - start
    report = write_pipeline(result, out)
    result.messages = messages
    return result, report, out, elapsed


def test_cross_vault_cables_are_the_free_arches(cross_run):
    result, report, out, elapsed = cross_run
    hybrid = report["cables"]["hybrid"]
    assert hybrid["edge"] == 32  # 4 arches of 8 edges
    assert len(hybrid["sizes"]) <= 3 and sum(s["count"] for s in hybrid["sizes"]) == hybrid["count"]
    grouped = result.grouped.result
    for j in hybrid["overloaded"]:  # flagged exactly when above the working load
        assert grouped.cable_forces[j] > CATALOGUE[int(result.grouped.cords[j])].working_load(2.5)
    assert hybrid["utilisation_max"] == pytest.approx(max(
        F / CATALOGUE[int(c)].working_load(2.5) for F, c in zip(grouped.cable_forces, result.grouped.cords)))


def test_cross_vault_on_four_corners_materialises(cross_run):
    result, report, out, elapsed = cross_run
    grouped = result.grouped.result
    assert grouped.max_deviation / result.span <= 0.005
    for stage in ("fit", "materialise", "grouped"):
        assert report[stage]["converged"], (stage, report[stage].get("message"))
    assert elapsed < 180.0
    # the free arches of the membrane lie on the arches of the design, not only on its surface: the
    # distance of each free boundary vertex to the target's boundary, sampled densely along its edges
    target = result.scene.target
    keys = list(result.fit.keys)
    rim = [e for e in target.edges() if target.is_edge_on_boundary(e)]
    samples = np.concatenate([np.linspace(target.vertex_coordinates(u), target.vertex_coordinates(v), 2001) for u, v in rim])
    free = [k for k in target.vertices_on_boundary() if not target.vertex_attribute(k, "is_support")]
    d = [np.linalg.norm(samples - grouped.vertices[keys.index(k)], axis=1).min() for k in free]
    assert report["grouped"]["rim_deviation"] == pytest.approx(max(d), abs=1e-3 * result.problem.h)


def test_with_free_edges_measured_to_the_boundary_the_arches_stay_in_place():
    # free_edges "boundary": the free arches' vertices are measured to the target's arches, and the
    # grouped membrane's edge lies on them within the target ratio (by default it may slide along
    # the surface: rim_deviation says how far)
    result = run_pipeline(cross_vault_scene(n=8, free_edges="boundary"))
    grouped = result.grouped.result
    report = result.to_report()
    assert report["materialise"]["converged"] and report["grouped"]["converged"]
    assert report["grouped"]["rim_deviation_ratio"] <= 0.005 and report["grouped"]["met"]
    assert grouped.max_deviation >= report["grouped"]["rim_deviation"] - 1e-12  # the reported deviation includes it


def test_edge_cable_force_is_the_fitted_boundary_force():
    # the fit's boundary forces carried by the edge cables: held at them (cable_force_weight) the
    # cables need a higher pressure, which bulges the membrane between them; ties to the ground
    # hold it down, and the target is met with every edge cable within 5 % of its fitted force
    # (docs/results.md, "Edge cables at their fitted forces, with ties")
    result = run_pipeline(cross_vault_scene(n=8, ties=True, cable_force_weight=1.0))
    sel, grouped = result.materialise.cables, result.grouped.result
    assert result.materialise.result.converged and grouped.converged
    assert grouped.max_deviation <= 0.005 * result.fit.span
    assert sel.kind.count("tie") > 0
    edge = np.array([k == "edge" for k in sel.kind])
    fitted = result.fit.forces[sel.edge_index[edge]]
    fem = grouped.cable_forces[edge]
    assert edge.sum() == 32 and np.all(np.abs(fem / fitted - 1.0) <= 0.05)


def test_slack_edge_cables_are_reported(cross_run):
    # the warning names the free-edge cables below half their fitted force, exactly when there are any
    result, report, out, elapsed = cross_run
    sel, grouped = result.materialise.cables, result.grouped.result
    edge = np.array([k == "edge" for k in sel.kind])
    ratio = grouped.cable_forces[edge] / result.fit.forces[sel.edge_index[edge]]
    warned = [m for m in result.messages if "free-edge cables carry less than half" in m]
    assert len(warned) == int(np.any(ratio < 0.5))
    if warned:
        low, count = int(np.sum(ratio < 0.5)), int(edge.sum())
        assert warned[0].startswith("warning: {} of {} free-edge cables".format(low, count))


def test_cable_outputs(cross_run):
    result, report, out, elapsed = cross_run
    for key in ("EA", "count", "total_rest_length", "strain_max"):  # the cable-net alternative stays
        assert key in report["cables"]
    assert json.load(open(out / "cables.json"))["cables"]
    records = json.load(open(out / "edge_cables.json"))["cables"]
    grouped = result.grouped.result
    assert len(records) == report["cables"]["hybrid"]["count"] == len(grouped.cable_forces)
    keys = set(result.fit.keys)
    for r, F, l0, EA in zip(records, grouped.cable_forces, grouped.cable_rest_length, grouped.cable_EA):
        assert set(r["vertices"]) <= keys and r["force"] == F and r["rest_length"] == l0 and r["EA"] == EA
        e = (r["length"] ** 2 - l0**2) / (2 * l0**2)  # the element's law (smoothed for 0 < e < 1e-5)
        if e <= 0.0:
            assert F == 0.0
        elif e >= 1e-5:
            assert F == pytest.approx(EA * e * r["length"] / l0, rel=1e-9)
    m = meshio.read(str(out / "grouped.vtu"))
    assert np.array_equal(m.cells_dict["line"], result.problem.cables)
    assert np.allclose(m.cell_data_dict["cable_force"]["line"], grouped.cable_forces)


def test_simulate_reproduces_the_grouped_membrane_and_cables(cross_run):
    """`grouped.scene.json` (rest membrane, anchors, effects at the grouped pressure, thickness, cords'
    EA and rest lengths) through `pneuform simulate` lands on the grouped equilibrium; the rest
    membrane carries the same cables as a mesh attribute."""
    from compas.datastructures import Mesh

    from compas_pneuform import api

    result, report, out, elapsed = cross_run
    assert report["files"]["grouped_scene"] == "grouped.scene.json"
    rest = Mesh.from_json(str(out / "grouped_rest.json"))
    inflated = Mesh.from_json(str(out / "grouped_inflated.json"))
    grouped = result.grouped.result
    cables = rest.attributes["cables"]
    assert [c["vertices"] for c in cables] == result.problem.cables.tolist()
    assert [c["rest_length"] for c in cables] == grouped.cable_rest_length.tolist()
    scene = FormworkScene.from_json(str(out / "grouped.scene.json"))
    _, cold = api.simulate(scene)
    assert cold["converged"]  # from the rest shape, as a user runs it
    # started at the grouped shape, the scene's equilibrium is the grouped one: every load, support,
    # thickness and cable is in the file
    scene.settings = {"simulate": {"x0": [inflated.vertex_coordinates(k) for k in rest.vertices()]}}
    mesh, rep = api.simulate(scene)
    assert rep["converged"]
    for k in rest.vertices():
        assert np.allclose(mesh.vertex_coordinates(k), inflated.vertex_coordinates(k), atol=1e-6), k
    forces = np.array([c["max_force"] for c in rep["cables"]["cables"]])
    assert np.allclose(forces, grouped.cable_forces, rtol=1e-6, atol=1e-6 * grouped.cable_forces.max())


def test_cords_are_rechosen_for_the_grouped_forces(cross_run):
    """A grouped result whose cables all have the strongest cord gets the cords its own forces need,
    with rest lengths re-cut so that the equilibrium (positions, forces) stays as it was."""
    from compas_pneuform.workflow.grouped import recut_cables

    result = cross_run[0]
    problem, grouped, settings = result.problem, result.grouped.result, result.settings
    before = problem.cable_EA.copy()
    length = grouped.cable_rest_length * (1.0 + grouped.cable_strain)
    thick = np.full(len(length), CATALOGUE[-1].EA)
    problem.set_cable_EA(thick)
    try:
        l0 = rest_length_for_force(length, grouped.cable_forces, thick)
        ev = problem.evaluate(grouped.relative_thickness, grouped.strain, grouped.pressure, offset=grouped.rest_offset,
                              gradient=False, x0=grouped.vertices, cable_rest_length=l0)
        strongest = grouped._replace(vertices=ev.vertices.copy(), cable_EA=thick, cable_rest_length=l0,
                                     cable_forces=np.asarray(ev.fem.cable_forces, float).copy(),
                                     cable_strain=np.asarray(ev.fem.cable_strain, float).copy())
        said = []
        res, cords = recut_cables(problem, strongest, np.full(len(l0), len(CATALOGUE) - 1), settings,
                                  lambda stage, message: said.append(message))
        EA = problem.cable_EA.copy()
    finally:
        problem.set_cable_EA(before)
    assert said and said[0].startswith("cords re-chosen for the grouped forces")
    assert np.max(np.abs(res.vertices - grouped.vertices)) <= 1e-6 * problem.h
    assert np.allclose(res.cable_forces, grouped.cable_forces, rtol=1e-6, atol=1e-6 * grouped.cable_forces.max())
    assert np.array_equal(res.cable_EA, EA) and np.array_equal(EA, [CATALOGUE[int(c)].EA for c in cords])
    sf, strain = float(settings.cable_safety_factor), float(settings.cable_strain)
    for F, c in zip(res.cable_forces, cords):  # each cord carries its force, unless none in the catalogue does
        cord = CATALOGUE[int(c)]
        assert (F <= cord.working_load(sf) * (1 + 1e-9) and F <= cord.EA * strain * (1 + 1e-9)) or int(c) == len(CATALOGUE) - 1
    assert len(set(cords.tolist())) <= settings.cable_sizes
    assert np.any(cords != len(CATALOGUE) - 1)  # this vault's cables need less than the strongest cord


# -- the paper's parametrisation with crease cables ---------------------------------------------


def test_paper_parametrisation_with_valley_cables_meets_the_target():
    """The bundled creased vault with the paper's degrees of freedom (rest shape = target scaled by r,
    thickness per face, pressure) misses 0.5 % of the span as a membrane only (0.75 %, docs/results.md);
    with cables along its two valley creases (``crease_angle`` 20 degrees) it meets it."""
    data = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "data")
    scene = FormworkScene.from_json(os.path.join(data, "creased_vault.scene.json"))
    scene.settings = {"materialise": {"rest": "scaled", "crease_angle": 20.0}}
    result = run_pipeline(scene)
    sel = result.materialise.cables
    keys = [sorted((result.fit.keys[u], result.fit.keys[v])) for u, v in sel.edges]
    # the two creases of the vault: keys 33, 58, ..., 383 and 41, 66, ..., 391 (14 edges each)
    creases = [sorted((a + 25 * k, a + 25 * (k + 1))) for a in (33, 41) for k in range(14)]
    assert sorted(keys) == sorted(creases) and set(sel.kind) == {"crease"}
    for stage in (result.fit.result, result.materialise.result, result.grouped.result):
        assert stage.converged, stage.message
    assert result.grouped.result.max_deviation / result.span <= 0.005
