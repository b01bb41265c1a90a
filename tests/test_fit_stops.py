"""The vertex pre-fit of the fit gives up when its rate of decrease cannot reach its target."""

import numpy as np
import pytest

from compas_pneuform.fdm.equilibrium import FDMData
from compas_pneuform.fit.methods import RATE_WINDOW, levenberg_marquardt
from compas_pneuform.fit.problem import FitProblem
from test_fit_speed import grid


def net(n=8, q=100.0):
    """An n x n grid net over 1 m x 1 m (load ceiling about 400 Pa at q = 100 N/m for n = 8)."""
    V, E, fixed, F = grid(n)
    V = V / n
    return FDMData.from_params(vertices=V, edges=E, fixed=fixed, forcedensities=np.full(len(E), q), faces=F), V, E, F


def lm_problem(noise, seed=1):
    """Vertex fit of a pressurised grid to its own equilibrium under random q, plus ``noise`` m."""
    data, V, E, F = net(6)
    rng = np.random.default_rng(seed)
    loads = dict(pressure=50.0, area_load=0.0, point_loads=None)
    data.update_forcedensities(100.0 * np.exp(0.3 * rng.standard_normal(len(E))))
    target = data.solve(**loads).vertices.copy()
    target[data.free] += noise * rng.standard_normal((len(data.free), 3))
    pb = FitProblem(data, None, target, "vertex", loads)
    active = ~np.isin(data.edges, data.fixed).all(axis=1)
    return pb, np.log(np.full(len(E), 100.0)), (np.log(1e-6), np.inf), active


def run_lm(pb, s, sbounds, active, maxiter, fsmall, ftarget=None):
    history = []
    pb.forget_start()
    out = levenberg_marquardt(pb, pb.model(None), s, sbounds, maxiter, 1e-12, lambda s, f: history.append(f),
                              fsmall, 1e-12, active, ftarget=ftarget)
    return out, history


def test_ftarget_gives_up_where_the_rate_cannot_reach_it():
    pb, s, sb, active = lm_problem(noise=0.01)  # noise cannot be matched: f stays near its floor
    ftarget, maxiter = 1e-12, 40
    full, history = run_lm(pb, s, sb, active, maxiter, 0.0)
    assert min(history) > ftarget  # the target is out of reach indeed
    short, _ = run_lm(pb, s, sb, active, maxiter, 0.0, ftarget=ftarget)
    # the first step k at which f_k (f_k / f_(k-W))^((maxiter - k) / W) > ftarget, from the full history
    f0 = pb.solve(np.exp(s))[0].vertices
    start = float(np.sum((f0[pb.data.free] - pb.target[pb.data.free]) ** 2))
    fs = [start] + history
    expect = next(k for k in range(RATE_WINDOW, len(fs))
                  if fs[k] * (fs[k] / fs[k - RATE_WINDOW]) ** ((maxiter - k) / RATE_WINDOW) > ftarget)
    assert not short.converged
    assert short.iterations == expect < full.iterations
    assert short.f == pytest.approx(history[expect - 1], rel=1e-12)


def test_ftarget_keeps_a_fit_that_reaches_it():
    pb, s, sb, active = lm_problem(noise=0.0)  # an exact match exists
    ftarget = len(pb.data.free) * 3 * (1e-5 * 1.4) ** 2
    fsmall = ftarget * 1e-8
    a, ha = run_lm(pb, s, sb, active, 50, fsmall)
    b, hb = run_lm(pb, s, sb, active, 50, fsmall, ftarget=ftarget)
    assert a.converged and b.converged and a.f <= fsmall
    assert a.iterations == b.iterations and ha == hb


def test_a_fit_that_levenberg_marquardt_leaves_short_goes_on_with_lbfgsb():
    """A compas_tna vault of 12 x 8 m supported on three sides, the fourth (straight) side free: the
    free edge's vertices switch between faces and Levenberg-Marquardt finds no descent along its path
    at about 1.5 % of the span (the fit stopped there, not converged); L-BFGS-B on the true objective
    goes on from its result to the deviation criterion."""
    diagrams = pytest.importorskip("compas_tna.diagrams")
    equilibrium = pytest.importorskip("compas_tna.equilibrium")
    from compas_pneuform.scene import FormworkScene
    from compas_pneuform.workflow.compute import fit_stage

    form = diagrams.FormDiagram.create_ortho(nx=12, ny=8, x_span=(0.0, 12.0), y_span=(0.0, 8.0), supports="all")
    for key in form.vertices():
        x, y, _ = form.vertex_coordinates(key)
        rim = abs(x) < 1e-6 or abs(x - 12.0) < 1e-6 or abs(y) < 1e-6 or abs(y - 8.0) < 1e-6
        form.vertex_attribute(key, "is_support", rim and not (abs(y - 8.0) < 1e-6 and 1e-6 < x < 12.0 - 1e-6))
    equilibrium.vertical_from_zmax(form, 3.0, kmax=200)
    effects = [{"type": "pressure", "pressure": 1000.0}, {"type": "concrete", "thickness": 0.02, "density": 1600.0}]
    report = fit_stage(FormworkScene(target=form, supports="mesh", effects=effects)).to_report()
    assert report["converged"] and report["criterion"] == "deviation", report["message"]
    assert report["max_deviation_ratio"] <= 1e-4
