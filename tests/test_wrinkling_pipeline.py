"""Wrinkling in the pipeline: the taut penalty and its exact derivatives, the materialisation's
adjoint gradient with the tension-field membrane, and the tension-field / utilisation reports."""

import meshio
import numpy as np
import pytest
from compas.datastructures import Mesh

from compas_pneuform import api
from compas_pneuform import materialise as mt
from compas_pneuform.errors import SceneError
from compas_pneuform.fem.membrane import MembraneModel
from compas_pneuform.materialise.optimise import _result
from compas_pneuform.plotting import plot_taut_tradeoff
from compas_pneuform.plotting import plot_wrinkling
from compas_pneuform.scene import FormworkScene
from compas_pneuform.study import COLUMNS
from compas_pneuform.study import SWEEPS
from compas_pneuform.workflow import export
from compas_pneuform.workflow.settings import MaterialiseSettings


def central(f, x, h):
    return (f(x + h) - f(x - h)) / (2 * h)


def patch(n=3):
    """An n x n grid of the unit square in triangles (vertices, triangles)."""
    xs, ys = np.meshgrid(np.linspace(0, 1, n + 1), np.linspace(0, 1, n + 1))
    V = np.c_[xs.ravel(), ys.ravel(), np.zeros(xs.size)]
    T = []
    for i in range(n):
        for j in range(n):
            a = i * (n + 1) + j
            T += [[a, a + 1, a + n + 2], [a, a + n + 2, a + n + 1]]
    return V, np.array(T)


def test_taut_penalty_of_a_homogeneous_wrinkled_square_and_its_exact_derivatives():
    V, T = patch()
    E, nu, s0 = 1e6, 0.3, 2e3
    M = MembraneModel(rest_vertices=V, triangles=T, fixed=[0], E=E, nu=nu, wrinkling=True)
    x = V * np.array([1.05, 0.98, 1.0])
    # homogeneous stretch: S2 = c (E2 + nu E1) in every face, Phi = ((s0 - S2) / E)^2 exactly
    E1, E2 = (1.05**2 - 1) / 2, (0.98**2 - 1) / 2
    S2 = E / (1 - nu**2) * (E2 + nu * E1)
    assert M.taut_penalty(x, s0)["value"] == pytest.approx(((s0 - S2) / E) ** 2, rel=1e-9)
    assert M.taut_penalty(V * 1.05, 0.0)["value"] == 0.0  # equibiaxial tension: taut, no shortfall
    # a perturbed state (faces taut and wrinkled): partial derivatives against central differences
    rng = np.random.default_rng(0)
    x = x + rng.normal(0.0, 3e-3, x.shape)
    p = M.taut_penalty(x, s0)
    assert p["value"] > 0 and np.all(p["thickness"] == 0.0) and p["pressure"] == 0.0
    h = 1e-7
    for i, k in [(0, 0), (5, 1), (6, 2), (15, 0), (10, 1)]:
        e = np.zeros_like(x)
        e[i, k] = 1.0
        fd = central(lambda s: M.taut_penalty(x + s * e, s0)["value"], 0.0, h)
        assert p["x"][i, k] == pytest.approx(fd, rel=1e-6, abs=1e-10)

        def rest(s):
            M.set_rest_vertices(V + s * e)
            return M.taut_penalty(x, s0)["value"]

        fd = central(rest, 0.0, h)
        M.set_rest_vertices(V)
        assert p["rest_vertices"][i, k] == pytest.approx(fd, rel=1e-6, abs=1e-10)


def pillow(n=4, L=4.0, h=0.8):
    V = np.array([[i * L / n, j * L / n, 0.0] for j in range(n + 1) for i in range(n + 1)])
    V[:, 2] = h * (1 - (2 * V[:, 0] / L - 1) ** 2) * (1 - (2 * V[:, 1] / L - 1) ** 2)
    idx = lambda i, j: j * (n + 1) + i  # noqa: E731
    F = [[idx(i, j), idx(i + 1, j), idx(i + 1, j + 1), idx(i, j + 1)] for j in range(n) for i in range(n)]
    B = [idx(i, j) for j in range(n + 1) for i in range(n + 1) if i in (0, n) or j in (0, n)]
    return V, F, B


@pytest.mark.parametrize("free_rest, taut_weight", [(False, 0.0), (False, 300.0), (True, 300.0)])
def test_adjoint_gradient_with_wrinkling_and_the_taut_penalty_matches_central_differences(free_rest, taut_weight):
    V, F, B = pillow()
    pb = mt.MaterialiseProblem(target_vertices=V, faces=F, fixed=B, E=5e7, nu=0.38, thickness=2e-3, area_load=313.92,
                               smoothing=1e-2, tol=1e-13, wrinkling=True, taut_weight=taut_weight,
                               taut_pretension=2e5)
    rng = np.random.default_rng(3)
    tau = rng.uniform(0.3, 1.1, len(pb.faces))
    c, p = 0.01, 300.0
    off = rng.normal(0.0, 0.01, pb.target.shape) if free_rest else None
    ev = pb.evaluate(tau, c, p, offset=off)
    field = pb.tension_field(ev.vertices, pb.rest_vertices(c, off))
    assert field["wrinkled_area_ratio"] > 0  # the test is about a membrane that wrinkles
    if taut_weight:
        assert field["taut_penalty"] > 0
    base = ev.vertices.copy()

    def f(t=tau, cc=c, pp=p, o=off):
        pb._x, pb._params = base.copy(), None
        return pb.evaluate(t, cc, pp, offset=o, gradient=False).objective

    checks = [(ev.grad_strain, central(lambda x: f(cc=x), c, 1e-7)),
              (ev.grad_pressure, central(lambda x: f(pp=x), p, 1e-3))]
    for j in (0, 5, 11):
        e = np.zeros(len(tau))
        e[j] = 1.0
        checks.append((ev.grad_thickness[j], central(lambda s: f(t=tau + s * e), 0.0, 1e-5)))
    if free_rest:
        for j in (4, 40, 3 * len(pb.target) - 1):
            e = np.zeros(off.size)
            e[j] = 1.0
            e = e.reshape(off.shape)
            checks.append((ev.grad_rest.flat[j], central(lambda s: f(o=off + s * e), 0.0, 1e-6)))
    for analytic, fd in checks:
        assert analytic == pytest.approx(fd, rel=1e-6)


def stretched_square(n=4, lx=1.05, ly=0.98, **material):
    """The issue's flat 1 m square (E = 1 MPa, nu = 0.3, 1 mm): pulled 5 % in x, pushed in 2 % in y."""
    m = Mesh()
    h = 1.0 / n
    for j in range(n + 1):
        for i in range(n + 1):
            m.add_vertex(key=j * (n + 1) + i, x=i * h, y=j * h, z=0.0)
    for j in range(n):
        for i in range(n):
            a = j * (n + 1) + i
            m.add_face([a, a + 1, a + n + 2, a + n + 1])
    for k in m.vertices_on_boundary():
        x, y, _ = m.vertex_coordinates(k)
        m.vertex_attribute(k, "anchor", [lx * x, ly * y, 0.0])
    return FormworkScene(membrane=m, supports="boundary", effects=[],
                 material=dict({"E": 1e6, "nu": 0.3, "thickness": 1e-3}, **material))


def test_simulate_reports_the_tension_field_and_the_utilisation():
    Y, nu = 1e6, 0.3
    E1, E2 = (1.05**2 - 1) / 2, (0.98**2 - 1) / 2
    # default: the tension-field membrane; uniaxial Cauchy stress (lambda1 / lambda2) Y E1
    mesh, report = api.simulate(stretched_square(strength=1e5))
    assert report["wrinkling"] is True and report["converged"]
    assert report["wrinkled_area_ratio"] == pytest.approx(1.0) and report["slack_area_ratio"] == 0.0
    u = report["utilisation"]
    assert u["max_stress"] == pytest.approx(Y * E1 * 1.05 / 0.98, rel=1e-9)
    assert u["max_strain"] == pytest.approx(0.05, rel=1e-9)
    assert u["value"] == pytest.approx(u["max_stress"] / 1e5) and not u["exceeded"] and report["warnings"] == []
    states = [s for f in mesh.faces() for s in mesh.face_attribute(f, "state")]
    assert states == ["wrinkled"] * 32
    d = np.array([v for f in mesh.faces() for v in mesh.face_attribute(f, "wrinkle_direction")])
    assert np.allclose(np.abs(d), [1.0, 0.0, 0.0], atol=1e-9)
    # plain SVK (the paper's model): the same faces would wrinkle; it carries sigma_y < 0
    _, svk = api.simulate(stretched_square(wrinkling=False, strength=5e4))
    c = Y / (1 - nu**2)
    assert svk["wrinkled_area_ratio"] == pytest.approx(1.0)
    assert svk["utilisation"]["max_stress"] == pytest.approx(c * (E1 + nu * E2) * 1.05 / 0.98, rel=1e-9)
    assert svk["utilisation"]["exceeded"] and "exceeds material.strength" in svk["warnings"][0]


def test_taut_material_keys_and_settings_are_checked():
    with pytest.raises(SceneError, match="material.wrinkling"):
        stretched_square(wrinkling="yes").validate()
    with pytest.raises(SceneError, match="material.strength"):
        stretched_square(strength=-1.0).validate()
    scene = stretched_square()
    scene.settings = {"materialise": {"taut_weight": -1.0}}
    with pytest.raises(SceneError, match="settings.materialise.taut_weight"):
        MaterialiseSettings.from_scene(scene)


def test_tension_field_in_the_membrane_meshes_the_vtu_and_the_figure(tmp_path):
    V, F, B = pillow()
    pb = mt.MaterialiseProblem(target_vertices=V, faces=F, fixed=B, E=5e7, nu=0.38, thickness=2e-3, area_load=313.92,
                               wrinkling=True)
    tau = np.random.default_rng(3).uniform(0.3, 1.1, len(F))  # a design that wrinkles (as above)
    res = _result(pb, tau, 0.01, 300.0, converged=True, iterations=0, nfev=1, t0=0.0, history=[], method="none",
                  message="")
    field = pb.tension_field(res.vertices, res.rest_vertices)
    state = np.asarray(field["state"])
    assert set(state.tolist()) >= {0, 1}  # taut and wrinkled triangles both present
    # the area ratio is the rest area of the wrinkled triangles over the whole rest area
    R = res.rest_vertices[pb.tri.triangles]
    area = 0.5 * np.linalg.norm(np.cross(R[:, 1] - R[:, 0], R[:, 2] - R[:, 0]), axis=1)
    assert field["wrinkled_area_ratio"] == pytest.approx(area[state == 1].sum() / area.sum(), rel=1e-12)
    d = np.asarray(field["wrinkle_direction"])
    assert np.allclose(np.linalg.norm(d[state == 1], axis=1), 1.0) and np.all(d[state != 1] == 0.0)
    mesh = export.membrane_mesh(pb, res.vertices, res, list(range(pb.n)), field=field)
    names = [mesh.face_attribute(t, "state") for t in mesh.faces()]
    assert names == [export.STATES[s] for s in state]
    path = tmp_path / "m.vtu"
    export.write_vtu(str(path), pb, res, pb.distance_all(res.vertices), field=field)
    back = meshio.read(str(path))
    assert np.array_equal(back.cell_data["state"][0], state)
    assert np.allclose(back.cell_data["wrinkle_direction"][0], d)
    png = tmp_path / "fig_wrinkling.png"
    plot_wrinkling(str(png), vertices=res.vertices, triangles=pb.tri.triangles, state=state, direction=d)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_study_sweeps_the_taut_weight_and_plots_the_trade_off(tmp_path):
    setting, values = SWEEPS["taut"]
    assert setting == "taut_weight" and 0.0 in values
    assert {"taut_weight", "wrinkled_area_ratio", "slack_area_ratio"} <= set(COLUMNS)
    rows = [{"taut_weight": 0.0, "wrinkled_area_ratio": 0.23, "max_deviation": 0.0018},
            {"taut_weight": 1000.0, "wrinkled_area_ratio": 0.05, "max_deviation": 0.0022}]
    png = tmp_path / "tradeoff.png"
    plot_taut_tradeoff(rows, str(png))
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
