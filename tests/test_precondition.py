"""The diagonal (Gauss-Newton) preconditioner of the materialisation's L-BFGS-B stages."""

import numpy as np
import pytest
import scipy.sparse as sp

from compas_pneuform import materialise as mt
from compas_pneuform.materialise.optimise import _Scaled, gauss_newton_scale, parameter_groups
from compas_pneuform.materialise.problem import power_mean_squared

from test_materialise import central, problem
from test_stopping import sphere_optimum


def scaled_distances(pb, base, norm, tau, c, p, off):
    """u = d / h of the free target vertices of the equilibrium of (tau, c, p, off), from ``base``."""
    pb._x, pb._params = base.copy(), None
    ev = pb.evaluate(tau, c, p, offset=off, gradient=False, norm=norm)
    return ev.deviation[pb.measured] / pb.h


@pytest.mark.parametrize("norm, free_rest", [(2.0, True), (8.0, False)])
def test_each_probe_is_the_transposed_jacobian_of_the_data_term_times_its_sign_vector(norm, free_rest):
    """probe . v = sqrt(2) w^T W^(1/2) (J v), with J v the directional derivative of the scaled
    distances u = d / h (central differences of the FEM equilibrium), W the power-mean weights
    and w the probe's +-1 vector (the same generator as the method)."""
    pb = problem("surface")
    rng = np.random.default_rng(5)
    tau = rng.uniform(0.4, 1.1, len(pb.faces))
    c, p = 0.03, 800.0
    off = rng.normal(0.0, 0.01, pb.target.shape) if free_rest else None
    ev = pb.evaluate(tau, c, p, offset=off, norm=norm)
    base = ev.vertices.copy()
    u0 = ev.deviation[pb.measured] / pb.h
    _, W = power_mean_squared(u0, norm)
    probes = pb.gauss_newton_probes(c, p, rest=free_rest, norm=norm, probes=2, seed=7)
    signs = np.random.default_rng(7)
    vt = rng.normal(size=len(tau))
    vc, vp = 0.01, 40.0
    vo = rng.normal(0.0, 1.0, pb.target.shape) if free_rest else None
    s = 1e-6
    Jv = (scaled_distances(pb, base, norm, tau + s * vt, c + s * vc, p + s * vp, None if off is None else off + s * vo)
          - scaled_distances(pb, base, norm, tau - s * vt, c - s * vc, p - s * vp,
                             None if off is None else off - s * vo)) / (2 * s)
    for g_tau, g_c, g_p, g_rest, g_cable in probes:
        w = signs.choice([-1.0, 1.0], size=len(u0))
        expected = np.sqrt(2.0) * float((w * np.sqrt(W)) @ Jv)
        got = float(g_tau @ vt) + g_c * vc + g_p * vp + (float(np.sum(g_rest * vo)) if free_rest else 0.0)
        assert got == pytest.approx(expected, rel=1e-5)
        assert g_cable is None and (g_rest is None) == (not free_rest)


def test_the_diagonal_estimate_converges_to_the_finite_difference_gauss_newton_diagonal():
    """Grouped variables z = [g1, g2, c / c0, p / p0]: the exact Gauss-Newton diagonal of the
    scaled objective, 2 f_scale sum_i (du_i / dz_j)^2 + the smoothing term's 2 w (L G)^T (L G)
    diagonal, from finite-difference Jacobian columns; Hutchinson's estimate with 4000 probes has a
    relative standard deviation of at most sqrt(2 / 4000) = 2.2 % per entry, so 10 % is 4.5 sigma."""
    pb = problem("surface", smoothing=1e-2)
    F = len(pb.faces)
    labels = (np.arange(F) % 2).astype(int)
    G = sp.csr_matrix((np.ones(F), (np.arange(F), labels)), shape=(F, 2))
    c0, p0 = 0.03, 800.0
    fun = mt.ParameterVector(pb, G, c0, p0, fix_pressure=False, free_rest=False)
    z = np.array([0.5, 0.9, 1.0, 1.0])
    D, (f, g) = fun.gauss_newton_diagonal(z, probes=4000)
    base = pb._x.copy()

    def u(zz):
        return scaled_distances(pb, base, 2.0, G @ zz[:2], c0 * zz[2], p0 * zz[3], None)

    exact = np.zeros(4)
    for j in range(4):
        e = np.zeros(4)
        e[j] = 1e-6
        col = (u(z + e) - u(z - e)) / 2e-6
        exact[j] = 2.0 * float(col @ col)
    LG = (pb.L @ G).toarray()
    exact[:2] += 2.0 * pb.smoothing * (LG**2).sum(axis=0)
    exact *= fun.f_scale
    assert D == pytest.approx(exact, rel=0.1)
    assert f == pytest.approx(1.0)  # the objective is scaled to 1 at its first evaluation


def test_scaled_objective_is_the_parameter_vector_over_scaled_variables():
    pb = problem("surface")
    fun = mt.ParameterVector(pb, sp.identity(len(pb.faces), format="csr"), 0.03, 800.0, fix_pressure=False,
                             free_rest=False)
    z = np.r_[np.random.default_rng(2).uniform(0.4, 1.1, len(pb.faces)), 1.0, 1.0]
    scale = gauss_newton_scale(fun, z, probes=8)
    names = [n for n, _ in parameter_groups(fun)]
    assert names == ["thickness", "strain", "pressure"]
    assert np.all(scale > 0)
    fy = _Scaled(fun, scale)
    y = z * scale
    fy0, gy = fy(y)
    base = pb._x.copy()
    for j in (0, len(pb.faces), len(pb.faces) + 1):
        e = np.zeros_like(y)
        e[j] = 1.0

        def f1(s):
            pb._x, pb._params = base.copy(), None
            fun.best_x = None
            return fy(y + s * e)[0]

        assert gy[j] == pytest.approx(central(f1, 0.0, 1e-6 * scale[j]), rel=1e-6)


def test_preconditioned_stage_finds_the_optimum_of_a_pressurised_sphere():
    """As test_stopping's sphere (only c free), with the preconditioner: the same optimum as the
    bounded scalar minimisation, converged by the objective-change criterion."""
    pb, lam, p, ref = sphere_optimum()
    F = len(pb.faces)
    res = mt.optimise_grouped(pb, np.zeros(F, dtype=int), group_thickness0=[1.0], strain0=0.5 * (lam - 1),
                              pressure0=p, bounds=(1.0 - 1e-12, 1.0), optimise_pressure=False, maxiter=100,
                              tol=1e-15, change_tol=1e-4, change_window=1, precondition=True)
    assert res.converged and res.criterion in ("objective_change", "lbfgsb"), res.message
    assert res.strain == pytest.approx(ref.x, rel=1e-4)
    assert res.objective <= ref.fun * (1 + 1e-6)


def test_a_scaled_stage_that_stops_at_once_goes_on_unscaled(monkeypatch):
    """A scaling that stalls L-BFGS-B at its start (here 1e12 on every variable: the scaled gradient
    is below L-BFGS-B's pgtol) must not end the stage at the start as "converged": the stage goes on
    unscaled and reaches the sphere's optimum."""
    import importlib

    optimise = importlib.import_module("compas_pneuform.materialise.optimise")
    monkeypatch.setattr(optimise, "gauss_newton_scale", lambda fun, z0, probes=16: np.full_like(z0, 1e12))
    pb, lam, p, ref = sphere_optimum()
    F = len(pb.faces)
    res = mt.optimise_grouped(pb, np.zeros(F, dtype=int), group_thickness0=[1.0], strain0=0.5 * (lam - 1),
                              pressure0=p, bounds=(1.0 - 1e-12, 1.0), optimise_pressure=False, maxiter=100,
                              tol=1e-15, change_tol=1e-4, change_window=3, precondition=True)
    assert res.strain == pytest.approx(ref.x, rel=1e-4)


def test_precondition_setting_must_be_a_flag():
    from compas_pneuform.errors import SceneError
    from compas_pneuform.scene import FormworkScene
    from compas_pneuform.workflow.settings import MaterialiseSettings

    from test_materialise import pillow

    V, F, _, B = pillow()
    from compas.datastructures import Mesh

    scene = FormworkScene(target=Mesh.from_vertices_and_faces(V.tolist(), F), supports=[int(b) for b in B])
    assert MaterialiseSettings.from_scene(scene).precondition is True
    assert MaterialiseSettings.from_scene(scene, {"precondition": False}).precondition is False
    with pytest.raises(SceneError, match="settings.materialise.precondition"):
        MaterialiseSettings.from_scene(scene, {"precondition": 1})
