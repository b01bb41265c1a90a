"""Stopping criteria of the materialisation stages: ``converged`` means a criterion was met, never
the iteration limit."""

from types import SimpleNamespace

import numpy as np
import pytest
import scipy.optimize

from compas_pneuform import materialise as mt
from compas_pneuform.errors import SceneError
from compas_pneuform.materialise.optimise import objective_change
from compas_pneuform.scene import FormworkScene
from compas_pneuform.workflow.grouped import needs_ladder
from compas_pneuform.workflow.report import stage_message
from compas_pneuform.workflow.settings import MaterialiseSettings

from test_materialise import pillow, spherical_cap


def test_objective_change_is_the_relative_decrease_over_the_window():
    h = [10.0, 8.0, 5.0, 4.0, 3.9]
    assert objective_change(h, 1) == pytest.approx(0.1 / 3.9)
    assert objective_change(h, 3) == pytest.approx((8.0 - 3.9) / 3.9)
    assert objective_change(h, 4) == pytest.approx((10.0 - 3.9) / 3.9)
    assert objective_change(h, 5) is None  # fewer than window + 1 iterations
    assert objective_change([], 1) is None


def sphere(n=6):
    from scipy.optimize import brentq

    R, E, nu, t, p = 5.0, 5e7, 0.38, 2e-3, 800.0
    lam = brentq(lambda l: E * t * (l - 1 / l) / ((1 - nu) * R / l) - p, 1.0 + 1e-9, 2.0)
    V, F, B = spherical_cap(R=R, n=n)
    pb = mt.MaterialiseProblem(target_vertices=V, faces=F, fixed=B, E=E, nu=nu, thickness=t, smoothing=0.0,
                               objective="vertex", tol=1e-12)
    return pb, lam, p


def sphere_optimum():
    """:func:`sphere` and the optimum of its 1-D objective in c by bounded scalar minimisation."""
    pb, lam, p = sphere()
    F = len(pb.faces)

    def f(c):
        return pb.evaluate(np.ones(F), c, p, gradient=False).objective

    ref = scipy.optimize.minimize_scalar(f, bounds=(0.5 * (lam - 1), 2.0 * (lam - 1)), method="bounded",
                                         options={"xatol": 1e-12 * (lam - 1)})
    return pb, lam, p, ref


def test_objective_change_stops_at_the_optimum_of_a_pressurised_sphere():
    """Only the rest strain c is free (thickness pinned by its bounds, pressure fixed): the optimum
    c* of the 1-D objective is found independently by bounded scalar minimisation, and it lies
    within the discretisation error of the analytic 1 / lambda - 1 (see test_materialise)."""
    pb, lam, p, ref = sphere_optimum()
    F = len(pb.faces)
    assert abs(ref.x / (lam - 1) - 1) < 0.1  # the discrete optimum is near the analytic one
    res = mt.optimise_grouped(pb, np.zeros(F, dtype=int), group_thickness0=[1.0], strain0=0.5 * (lam - 1),
                              pressure0=p, bounds=(1.0 - 1e-12, 1.0), optimise_pressure=False, maxiter=100,
                              tol=1e-15, change_tol=1e-2, change_window=1)
    assert res.converged and res.criterion == "objective_change", res.message
    assert res.message.startswith("objective fell by")
    assert objective_change(res.history, 1) <= 1e-2  # the criterion, recomputed from the history
    assert objective_change(res.history[:-1], 1) > 1e-2  # ... and not met one iteration earlier
    assert res.strain == pytest.approx(ref.x, rel=1e-4)
    assert res.objective <= ref.fun * (1 + 1e-6)


def test_a_stage_stopped_at_its_iteration_limit_is_not_converged():
    V, F, E, B = pillow()
    pb = mt.MaterialiseProblem(target_vertices=V, faces=F, fixed=B, E=5e7, nu=0.38, thickness=2e-3, area_load=313.92)
    init = mt.initial_materialisation(np.full(len(E), 1000.0), target_vertices=V, faces=F, edges=E, fixed=B, E=5e7,
                                      thickness=2e-3)
    res = mt.optimise(pb, thickness0=init.relative_thickness, strain0=init.strain, pressure0=800.0, maxiter=3,
                      change_tol=1e-12, change_window=1)
    assert res.iterations == 3
    assert not res.converged and res.criterion is None
    assert objective_change(res.history, 1) > 1e-12  # the criterion was indeed not met
    assert stage_message(res.converged, res.message, res.iterations) == "not converged: iteration limit (3)"


def test_rung_tol_stops_once_the_max_deviation_stops_falling():
    """A rung below the ladder's last exponent stops, converged with criterion "rung", at the first
    iteration k at which the max deviation of the best point fell by at most rung_tol over the
    last window iterations. The max deviations after iterations k - window, k - 1 - window, k - 1
    and k are recomputed independently, by runs of the same start stopped at those iteration
    limits (without rung_tol)."""
    V, F, E, B = pillow()
    init = mt.initial_materialisation(np.full(len(E), 1000.0), target_vertices=V, faces=F, edges=E, fixed=B, E=5e7,
                                      thickness=2e-3)

    def run(**kw):
        pb = mt.MaterialiseProblem(target_vertices=V, faces=F, fixed=B, E=5e7, nu=0.38, thickness=2e-3,
                                   area_load=313.92)
        return mt.optimise(pb, thickness0=init.relative_thickness, strain0=init.strain, pressure0=800.0,
                           tol=1e-15, change_window=window, norm=8.0, **kw)

    window, rung_tol = 2, 0.02
    res = run(maxiter=200, rung_tol=rung_tol)
    assert res.converged and res.criterion == "rung", res.message
    assert res.message.startswith("rung: max deviation fell by")
    k = res.iterations
    assert window + 1 < k < 200
    dev = {i: run(maxiter=i).max_deviation for i in (k - 1 - window, k - window, k - 1)}
    dev[k] = res.max_deviation

    def fall(a, b):
        return (dev[a] - dev[b]) / dev[b]

    assert fall(k - window, k) <= rung_tol
    assert fall(k - 1 - window, k - 1) > rung_tol  # not met one iteration earlier
    full = run(maxiter=k + 20)
    assert full.iterations > k  # without rung_tol the stage goes on from there


def test_the_grouped_ladder_runs_only_after_a_direct_stage_that_did_not_converge():
    def result(d, converged):
        return SimpleNamespace(max_deviation=d, converged=converged)

    per_face = result(0.04, True)
    assert not needs_ladder(result(0.05, True), per_face)  # converged: kept, even above the per-face optimum
    assert needs_ladder(result(0.05, False), per_face)
    assert not needs_ladder(result(0.03, False), per_face)
    assert needs_ladder(None, per_face)


@pytest.mark.parametrize("key, value", [("change_tol", -1e-3), ("change_tol", 1.0),
                                        ("change_window", 0), ("rung_tol", -0.1), ("rung_tol", 1.0)])
def test_bad_stopping_settings_are_named(key, value):
    scene = FormworkScene()
    with pytest.raises(SceneError, match="settings.materialise." + key):
        MaterialiseSettings.from_scene(scene, {key: value})


def test_a_window_without_a_better_point_is_a_stall_not_convergence(monkeypatch):
    """After its first evaluation the pillow's stage gets, at every trial point, a value below its
    start that is not a better point of the problem (as the quadratic that answers a trial point
    without FEM equilibrium is; here an ill-conditioned one, so that L-BFGS-B keeps iterating on
    it): the best objective never falls. Before the stall rule the first window was reported as
    "objective fell by 0 %", converged; now the stage restarts from its best point twice and ends
    on the third stall, not converged."""
    from compas_pneuform.materialise import parameters

    V, F, E, B = pillow()
    pb = mt.MaterialiseProblem(target_vertices=V, faces=F, fixed=B, E=5e7, nu=0.38, thickness=2e-3, area_load=313.92)
    init = mt.initial_materialisation(np.full(len(E), 1000.0), target_vertices=V, faces=F, edges=E, fixed=B, E=5e7,
                                      thickness=2e-3)
    real = parameters.ParameterVector.__call__
    calls = {"real": 0, "answered": 0}

    def call(self, z):
        if self.last is None:
            calls["real"] += 1
            return real(self, z)
        calls["answered"] += 1
        self.nfev += 1
        f0, g0, z0 = self.last
        dz = np.asarray(z, dtype=float) - z0
        c = np.logspace(0, 6, len(dz))
        return f0 - 0.5 + float(g0 @ dz) + float(c @ dz**2), g0 + 2.0 * c * dz

    monkeypatch.setattr(parameters.ParameterVector, "__call__", call)
    res = mt.optimise(pb, thickness0=init.relative_thickness, strain0=init.strain, pressure0=800.0, maxiter=100,
                      change_tol=1e-3, change_window=4)
    assert calls["real"] == 1 and calls["answered"] > 12
    assert not res.converged and res.criterion is None
    assert res.message.startswith("stalled: no better point over the last 4 iterations (stall 3")
    assert res.iterations == 15  # 3 runs of 5 iterations (a window of 4 from its first), the best never lower
    assert len(set(res.history)) == 1
    assert stage_message(res.converged, res.message, res.iterations).startswith("not converged: stalled")
