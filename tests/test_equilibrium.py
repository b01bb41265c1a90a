"""Force density equilibrium: linear solve, Newton with follower loads, ceiling, sensitivities."""

import numpy as np
import pytest
from compas_fd.solvers import fd_numpy

import compas_pneuform.fdm.equilibrium as eq
from compas_pneuform.fdm.equilibrium import FDMData, solve_equilibrium
from compas_pneuform.errors import ConvergenceError, InputError, NoEquilibriumError
from compas_pneuform.fdm.loads import FaceLoads


def grid(nx, size=1.0):
    """Flat square net of (nx+1)^2 vertices centred at 0; quads with normal +z; boundary fixed."""
    t = np.linspace(-size / 2, size / 2, nx + 1)
    X, Y = np.meshgrid(t, t, indexing="ij")
    xyz = np.c_[X.ravel(), Y.ravel(), np.zeros(X.size)]
    idx = np.arange(X.size).reshape(nx + 1, nx + 1)
    edges = np.r_[np.c_[idx[:-1].ravel(), idx[1:].ravel()], np.c_[idx[:, :-1].ravel(), idx[:, 1:].ravel()]]
    faces = np.c_[idx[:-1, :-1].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()]
    fixed = np.unique(np.r_[idx[0], idx[-1], idx[:, 0], idx[:, -1]])
    return xyz, edges, faces.tolist(), fixed


def test_linear_solve_matches_compas_fd():
    xyz, edges, faces, fixed = grid(12)
    rng = np.random.default_rng(1)
    q = rng.uniform(1.0, 5.0, len(edges))
    loads = np.zeros_like(xyz)
    loads[:, 2] = -rng.uniform(0.5, 1.5, len(xyz))
    ref = fd_numpy(vertices=xyz.tolist(), fixed=fixed.tolist(), edges=edges.tolist(), forcedensities=q.tolist(),
                   loads=loads.tolist())
    r = solve_equilibrium(vertices=xyz, edges=edges, fixed=fixed, forcedensities=q, point_loads=loads)
    assert r.converged and r.iterations == 1 and r.load_steps == 0
    assert np.allclose(r.vertices, ref.vertices, atol=1e-12)
    assert np.allclose(r.forces, np.ravel(ref.forces), rtol=1e-10)
    # the supports carry the whole load
    assert np.allclose(r.reactions.sum(0), -loads.sum(0), rtol=1e-10)


def test_no_pressure_means_one_linear_solve(monkeypatch):
    calls = []
    for name in ("_factor_spd", "splu"):  # factorisations of D (Cholesky) and of a tangent (SuperLU)
        real = getattr(eq, name)
        monkeypatch.setattr(eq, name, lambda *a, _real=real, **k: calls.append(1) or _real(*a, **k))

    def forbidden(*a, **k):
        raise AssertionError("face loads evaluated although no pressure/area load was requested")

    monkeypatch.setattr(FaceLoads, "forces", forbidden)
    monkeypatch.setattr(FaceLoads, "jacobian_values", forbidden)
    xyz, edges, faces, fixed = grid(8)
    loads = np.zeros_like(xyz)
    loads[:, 2] = -1.0
    r = solve_equilibrium(vertices=xyz, edges=edges, fixed=fixed, forcedensities=np.ones(len(edges)), faces=faces,
                          point_loads=loads)
    assert len(calls) == 1 and r.iterations == 1 and r.load_steps == 0 and r.converged


@pytest.mark.parametrize("pressure,area_load", [(20.0, 0.0), (25.0, 8.0)])
def test_newton_equilibrium_and_global_balance(pressure, area_load):
    xyz, edges, faces, fixed = grid(10)
    q = np.full(len(edges), 10.0)
    r = solve_equilibrium(vertices=xyz, edges=edges, fixed=fixed, forcedensities=q, faces=faces, pressure=pressure,
                          area_load=area_load)
    assert r.converged and r.residual < 1e-9 * r.forces.max()
    # independent check of the free residual: bar forces against the loads at the solution
    P = FaceLoads(faces, len(xyz)).forces(r.vertices, pressure=pressure, area_load=area_load)
    f = q[:, None] * (r.vertices[edges[:, 0]] - r.vertices[edges[:, 1]])
    internal = np.zeros_like(xyz)
    np.add.at(internal, edges[:, 0], f)
    np.add.at(internal, edges[:, 1], -f)
    free = np.setdiff1d(np.arange(len(xyz)), fixed)
    assert np.abs((internal - P)[free]).max() < 1e-9 * r.forces.max()
    # the vector area of a membrane depends only on its boundary (here the flat unit square):
    # the supports take exactly p * 1 m^2 upward pressure, minus the weight of the current area
    area = FaceLoads(faces, len(xyz)).area(r.vertices)
    assert r.reactions[:, 2].sum() == pytest.approx(-(pressure * 1.0 - area_load * area), rel=1e-9)
    assert np.allclose(r.reactions[free], 0.0)


def _ceiling_by_displacement_control(xyz, edges, faces, fixed, q):
    """Critical pressure as the maximum of p along a path controlled by the height of the centre."""
    data = FDMData.from_params(vertices=xyz, edges=edges, fixed=fixed, forcedensities=q, faces=faces)
    loads = FaceLoads(faces, len(xyz))
    free = data.free
    c = int(np.argmin(np.linalg.norm(xyz[:, :2], axis=1)))
    dofs = (3 * free[:, None] + np.arange(3)).ravel()
    ic = 3 * int(np.flatnonzero(free == c)[0]) + 2
    D = np.kron(data.D.toarray(), np.eye(3))
    x, p, best = xyz.copy(), 0.0, 0.0
    for h in np.linspace(0.01, 1.0, 100):
        for _ in range(30):
            R = (data.internal(x) - loads.forces(x, pressure=p))[free].ravel()
            g = x[c, 2] - h
            if max(np.abs(R).max(), abs(g)) < 1e-10:
                break
            A = np.zeros((len(R) + 1, len(R) + 1))
            A[:-1, :-1] = D - loads.jacobian(x, pressure=p).toarray()[np.ix_(dofs, dofs)]
            A[:-1, -1] = -loads.forces(x, pressure=1.0)[free].ravel()
            A[-1, ic] = 1.0
            d = np.linalg.solve(A, -np.r_[R, g])
            x[free] += d[:-1].reshape(-1, 3)
            p += d[-1]
        best = max(best, p)
    return best


def test_pressure_ceiling():
    xyz, edges, faces, fixed = grid(6)
    q = np.full(len(edges), 10.0)
    pc = _ceiling_by_displacement_control(xyz, edges, faces, fixed, q)
    assert 1.0 < pc / (2 * 10.0 / 0.5) < 1.2  # the estimate 2 q / a for half span a = 0.5 m
    kw = dict(vertices=xyz, edges=edges, fixed=fixed, forcedensities=q, faces=faces)
    below = solve_equilibrium(pressure=0.995 * pc, **kw)
    assert below.converged and np.isfinite(below.vertices).all()
    with pytest.raises(NoEquilibriumError) as err:
        solve_equilibrium(pressure=1.005 * pc, **kw)
    assert err.value.limit == pytest.approx(pc, rel=2e-3)
    with pytest.raises(ConvergenceError):
        solve_equilibrium(pressure=3 * pc, continuation=False, **kw)


def test_dx_dq_matches_central_differences():
    xyz, edges, faces, fixed = grid(6)
    rng = np.random.default_rng(5)
    q = rng.uniform(8.0, 12.0, len(edges))
    loads = dict(pressure=20.0, area_load=6.0)
    data = FDMData.from_params(vertices=xyz, edges=edges, fixed=fixed, forcedensities=q, faces=faces)
    r, state = data.solve(return_state=True, tol=1e-13, **loads)
    solve = data.tangent_solver(state, **loads)
    for k in rng.choice(len(edges), 6, replace=False):
        dq = np.zeros(len(edges))
        dq[k] = 1.0
        analytic = -solve(data.dresidual_dq(r.vertices, dq)[data.free])
        h = 1e-5 * q[k]
        xs = []
        for sgn in (1, -1):
            data.update_forcedensities(q + sgn * h * dq)
            xs.append(data.solve(x0=r.vertices, tol=1e-13, **loads).vertices[data.free])
        data.update_forcedensities(q)
        fd = (xs[0] - xs[1]) / (2 * h)
        assert np.abs(analytic - fd).max() <= 1e-6 * np.abs(fd).max()


def test_bad_input():
    xyz, edges, faces, fixed = grid(3)
    q = np.ones(len(edges))
    bad = xyz.copy()
    bad[5, 1] = np.nan
    with pytest.raises(InputError, match="vertex 5"):
        solve_equilibrium(vertices=bad, edges=edges, fixed=fixed, forcedensities=q)
    with pytest.raises(InputError, match="fixed"):
        solve_equilibrium(vertices=xyz, edges=edges, fixed=[], forcedensities=q)
    with pytest.raises(InputError, match="one value per edge"):
        solve_equilibrium(vertices=xyz, edges=edges, fixed=fixed, forcedensities=q[:-1])
    with pytest.raises(InputError, match="vertex 16"):
        solve_equilibrium(vertices=np.r_[xyz, [[9.0, 9, 9]]], edges=edges, fixed=fixed, forcedensities=q)
