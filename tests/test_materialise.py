"""Materialisation: formulas of eqs 15-17, the face Laplacian, and the adjoint gradient of eq 18."""

import numpy as np
import pytest
import scipy.sparse as sp

from compas_pneuform.errors import InputError
from compas_pneuform import materialise as mt
from compas_pneuform.discrete import triangulation


def grid(nx, ny, hx=1.0, hy=1.0, z=None):
    """A quad grid (vertices, faces, edges, boundary vertices) in the xy plane (or lifted by z(x, y))."""
    V = np.array([[i * hx, j * hy, 0.0] for j in range(ny + 1) for i in range(nx + 1)])
    if z is not None:
        V[:, 2] = z(V[:, 0], V[:, 1])
    idx = lambda i, j: j * (nx + 1) + i  # noqa: E731
    F = [[idx(i, j), idx(i + 1, j), idx(i + 1, j + 1), idx(i, j + 1)] for j in range(ny) for i in range(nx)]
    E = sorted({tuple(sorted((f[a], f[(a + 1) % 4]))) for f in F for a in range(4)})
    B = [idx(i, j) for j in range(ny + 1) for i in range(nx + 1) if i in (0, nx) or j in (0, ny)]
    return V, F, np.array(E), np.array(B)


def test_triangulation_keeps_area_orientation_and_vertices():
    V, F, _, _ = grid(3, 2, z=lambda x, y: 0.1 * x * y)
    tri = triangulation.triangulate(V, F)
    assert tri.n_target == len(V) and len(tri.vertices) == len(V) + len(F)
    assert np.array_equal(tri.vertices[: len(V)], V)
    assert len(tri.triangles) == 4 * len(F)
    X = tri.vertices[tri.triangles]
    normals = np.cross(X[:, 1] - X[:, 0], X[:, 2] - X[:, 0])
    assert np.all(normals[:, 2] > 0)  # counter-clockwise quads stay counter-clockwise
    # centroid vertices are the mean of their corners
    assert np.allclose(tri.vertices[len(V) :], V[np.array(F)].mean(axis=1))


def test_face_areas_of_a_planar_grid():
    V, F, _, _ = grid(3, 2, hx=0.5, hy=2.0)
    assert np.allclose(triangulation.face_areas(V, F), 1.0)


def test_face_laplacian_is_the_graph_laplacian_of_face_adjacency():
    _, F, _, _ = grid(3, 3)
    L = triangulation.face_laplacian(F).toarray()
    assert np.allclose(L, L.T)
    assert np.allclose(L.sum(axis=1), 0.0)
    # corner face has 2 neighbours, edge face 3, the centre face 4
    assert np.diag(L).tolist() == [2, 3, 2, 3, 4, 3, 2, 3, 2]
    assert L[4, 1] == L[4, 3] == L[4, 5] == L[4, 7] == -1 and L[4, 0] == 0
    # ||L tau|| vanishes exactly for a uniform thickness and only then (connected mesh)
    w, _ = np.linalg.eigh(L)
    assert abs(w[0]) < 1e-12 and w[1] > 1e-3


def test_membrane_force_of_uniform_tension_on_a_rectangular_grid():
    # uniform isotropic membrane tension n: an x-edge of length hx carries n * hy (tributary width),
    # boundary edges half of it; every face must get back n.
    n, hx, hy = 250.0, 0.5, 0.8
    V, F, E, _ = grid(4, 3, hx, hy)
    L = V[E[:, 1]] - V[E[:, 0]]
    along_x = np.abs(L[:, 0]) > 0
    width = np.where(along_x, hy, hx)
    on_boundary_line = np.where(along_x, np.isin(V[E[:, 0], 1], [0, 3 * hy]), np.isin(V[E[:, 0], 0], [0, 4 * hx]))
    forces = n * width * np.where(on_boundary_line, 0.5, 1.0)
    assert np.allclose(mt.membrane_forces(V, F, E, forces), n)


def test_initial_materialisation_eqs_15_to_17():
    E_mod, t0, hi = 5e7, 2e-3, 1.2
    V, F, E, B = grid(4, 4, z=lambda x, y: 0.2 * x * (4 - x))
    rng = np.random.default_rng(0)
    forces = rng.uniform(100.0, 400.0, len(E))
    m = mt.initial_materialisation(forces, target_vertices=V, faces=F, edges=E, fixed=B, E=E_mod,
                                   thickness=t0, bounds=(0.12, hi), percentile=100.0)
    nf = mt.membrane_forces(V, F, E, forces)
    # eq 16 with t proportional to F: the largest face force maps to the upper bound
    assert m.strain == pytest.approx(nf.max() / (E_mod * t0 * hi), rel=1e-12)
    assert np.allclose(m.relative_thickness, np.clip(nf / nf.max() * hi, 0.12, hi))
    assert np.allclose(m.thickness, t0 * m.relative_thickness)
    # the deformation ratio F/(E t w) is then the same c for every unclipped face
    unclipped = m.relative_thickness > 0.12
    assert np.allclose(nf[unclipped] / (E_mod * m.thickness[unclipped]), m.strain)
    # eqs 15 and 17: l0 = l / (1 + c) for every edge of the rest mesh, r = l0 / l
    assert m.r == pytest.approx(1.0 / (1.0 + m.strain))
    tri = triangulation.triangulate(V, F)
    l = np.linalg.norm(tri.vertices[E[:, 1]] - tri.vertices[E[:, 0]], axis=1)
    l0 = np.linalg.norm(m.rest_vertices[E[:, 1]] - m.rest_vertices[E[:, 0]], axis=1)
    assert np.allclose(l0, l / (1.0 + m.strain))
    assert np.allclose(m.centre, V[B].mean(axis=0))


@pytest.mark.parametrize(
    "change, match",
    [
        ({"forces": -1.0}, "non-positive force"),
        ({"E": 0.0}, "must be positive"),
        ({"bounds": (1.2, 0.12)}, "bounds"),
        ({"fixed": []}, "no supports"),
    ],
)
def test_initial_materialisation_rejects_bad_input(change, match):
    V, F, E, B = grid(2, 2)
    kw = dict(target_vertices=V, faces=F, edges=E, fixed=B, E=5e7, thickness=2e-3)
    forces = np.full(len(E), 10.0)
    if "forces" in change:
        forces[3] = change.pop("forces")
    kw.update(change)
    with pytest.raises(InputError, match=match):
        mt.initial_materialisation(forces, **kw)


def test_missing_edge_is_named():
    V, F, E, _ = grid(2, 1)
    with pytest.raises(InputError, match="not an edge"):
        mt.membrane_forces(V, F, E[1:], np.ones(len(E) - 1))


# ---------------------------------------------------------------------------------------------
# with the FEM: adjoint gradients against central differences, and an analytic inflation
# ---------------------------------------------------------------------------------------------


def pillow(n=4, L=4.0, h=0.8):
    return grid(n, n, L / n, L / n, z=lambda x, y: h * (1 - (2 * x / L - 1) ** 2) * (1 - (2 * y / L - 1) ** 2))


def problem(objective, smoothing=1e-2, **kw):
    V, F, _, B = pillow()
    return mt.MaterialiseProblem(target_vertices=V, faces=F, fixed=B, E=5e7, nu=0.38, thickness=2e-3,
                                 area_load=313.92, smoothing=smoothing, objective=objective, tol=1e-13, **kw)


def central(f, x, h):
    return (f(x + h) - f(x - h)) / (2 * h)


@pytest.mark.parametrize("objective, free_rest, norm, concrete", [
    ("surface", False, 2.0, "dead"), ("vertex", False, 2.0, "dead"), ("surface", True, 2.0, "dead"),
    ("vertex", True, 2.0, "dead"), ("surface", False, 2.0, "current"), ("surface", True, 2.0, "current"),
    ("surface", False, 8.0, "dead"), ("vertex", True, 12.0, "dead"), ("surface", False, 16.0, "current"),
])
def test_adjoint_gradient_matches_central_differences(objective, free_rest, norm, concrete):
    pb = problem(objective, concrete=concrete)
    rng = np.random.default_rng(3)
    tau = rng.uniform(0.3, 1.1, len(pb.faces))
    c, p = 0.03, 800.0
    off = rng.normal(0.0, 0.01, pb.target.shape) if free_rest else None
    ev = pb.evaluate(tau, c, p, offset=off, norm=norm)
    base = ev.vertices.copy()

    def f(t=tau, cc=c, pp=p, o=off):
        pb._x, pb._params = base.copy(), None  # every difference starts from the same equilibrium
        return pb.evaluate(t, cc, pp, offset=o, gradient=False, norm=norm).objective

    def unit(n, j):
        e = np.zeros(n)
        e[j] = 1.0
        return e

    checks = [(ev.grad_strain, central(lambda x: f(cc=x), c, 1e-6)),
              (ev.grad_pressure, central(lambda x: f(pp=x), p, 1e-2))]
    for j in (0, 5, 11):
        e = unit(len(tau), j)
        checks.append((ev.grad_thickness[j], central(lambda s: f(t=tau + s * e), 0.0, 1e-5)))
    if free_rest:
        for j in (4, 40, 3 * len(pb.target) - 1):
            e = unit(off.size, j).reshape(off.shape)
            checks.append((ev.grad_rest.flat[j], central(lambda s: f(o=off + s * e), 0.0, 1e-6)))
    for analytic, fd in checks:
        assert analytic == pytest.approx(fd, rel=1e-6)


def test_grouped_chain_rule_of_the_scaled_objective():
    """The optimiser's own objective (scaled variables, tau = G g) against central differences."""
    pb = problem("surface")
    labels = np.arange(len(pb.faces)) % 3
    G = sp.csr_matrix((np.ones(len(labels)), (np.arange(len(labels)), labels)), shape=(len(labels), 3))
    fun = mt.ParameterVector(pb, G, 0.03, 800.0, fix_pressure=False, free_rest=False)
    z = np.array([0.4, 0.7, 1.0, 1.1, 0.9])
    f0, g = fun(z)
    base = pb._x.copy()
    for j in range(len(z)):
        e = np.zeros_like(z)
        e[j] = 1e-6

        def fz(s):
            pb._x, pb._params = base.copy(), None
            fun.best_x = None
            return fun(z + s * e / 1e-6)[0]

        assert g[j] == pytest.approx(central(fz, 0.0, 1e-6), rel=1e-6)


def spherical_cap(R=5.0, half_angle=0.6, n=6):
    """Quad mesh of a spherical cap (radius R) over a square grid in the angles, boundary fixed."""
    u = np.linspace(-half_angle, half_angle, n + 1)
    V = []
    for b in u:
        for a in u:
            d = np.array([np.tan(a), np.tan(b), 1.0])
            V.append(R * d / np.linalg.norm(d))
    V = np.array(V) - [0.0, 0.0, R * np.cos(half_angle)]
    idx = lambda i, j: j * (n + 1) + i  # noqa: E731
    F = [[idx(i, j), idx(i + 1, j), idx(i + 1, j + 1), idx(i, j + 1)] for j in range(n) for i in range(n)]
    B = [idx(i, j) for j in range(n + 1) for i in range(n + 1) if i in (0, n) or j in (0, n)]
    return V, F, np.array(B)


def test_optimiser_recovers_the_analytic_rest_scale_of_a_pressurised_sphere():
    """A spherical membrane of rest radius R0 under pressure p stretches equibiaxially by lambda with
    p = E t (lambda - 1/lambda) / ((1 - nu) R0) (SVK). For a cap of the sphere R = lambda R0, uniform
    thickness and the rim held on the sphere, the best rest scale is therefore r = 1 / lambda."""
    from scipy.optimize import brentq

    R, E, nu, t, p = 5.0, 5e7, 0.38, 2e-3, 800.0
    lam = brentq(lambda l: E * t * (l - 1 / l) / ((1 - nu) * R / l) - p, 1.0 + 1e-9, 2.0)
    errors = []
    for n in (4, 8, 16):
        V, F, B = spherical_cap(R=R, n=n)
        pb = mt.MaterialiseProblem(target_vertices=V, faces=F, fixed=B, E=E, nu=nu, thickness=t, smoothing=0.0,
                                   objective="vertex", tol=1e-12)
        res = mt.optimise_grouped(pb, np.zeros(len(F), dtype=int), group_thickness0=[1.0], strain0=0.5 * (lam - 1),
                                  pressure0=p, bounds=(1.0 - 1e-12, 1.0), optimise_pressure=False, maxiter=100)
        assert res.converged
        errors.append(abs(res.strain / (lam - 1) - 1))  # relative error of the strain c = 1/r - 1
    # second-order convergence of the discretisation towards the analytic r = 1 / lambda
    assert errors[0] / errors[1] > 3.0 and errors[1] / errors[2] > 3.0
    assert errors[2] < 0.015
    assert res.max_deviation < 2e-5 * R


@pytest.mark.parametrize("grouped", [False, True])
def test_first_step_scales_the_first_trial_point_only(grouped):
    """``first_step`` shortens L-BFGS-B's first step: its trial point lies at that fraction of the
    default one's distance from the start, in every variable (a uniform scale of the variables),
    and the optimisation still lowers the objective."""
    seen = {}
    for first in (1.0, 0.01):
        pb = problem("surface")
        calls, values = [], []
        evaluate = pb.evaluate

        def spy(tau, strain, pressure, **kw):
            calls.append(np.concatenate([np.asarray(tau, float), [strain, pressure]]))
            ev = evaluate(tau, strain, pressure, **kw)
            values.append(ev.objective)
            return ev

        pb.evaluate = spy
        kw = dict(strain0=0.1, pressure0=800.0, maxiter=30, first_step=first)  # no bound in reach of the full step
        if grouped:
            labels = np.arange(len(pb.faces)) % 2
            res = mt.optimise_grouped(pb, labels, group_thickness0=[0.8, 0.6], **kw)
        else:
            res = mt.optimise(pb, thickness0=np.full(len(pb.faces), 0.8), **kw)
        seen[first] = (calls[1] - calls[0], res, values[0])
    full, short = seen[1.0][0], seen[0.01][0]
    assert np.abs(full).max() > 0
    assert np.allclose(short, 0.01 * full, rtol=1e-9, atol=1e-12 * np.abs(full).max())
    for _, res, start in seen.values():
        assert res.objective < 0.9 * start


def test_optimise_reduces_the_deviation_and_the_ga_runs():
    V, F, E, B = pillow()
    pb = mt.MaterialiseProblem(target_vertices=V, faces=F, fixed=B, E=5e7, nu=0.38, thickness=2e-3, area_load=313.92)
    forces = np.full(len(E), 1000.0)
    init = mt.initial_materialisation(forces, target_vertices=V, faces=F, edges=E, fixed=B, E=5e7, thickness=2e-3)
    d0 = pb.surface_deviation(pb.evaluate(init.relative_thickness, init.strain, 800.0, gradient=False).vertices).max()
    adj = mt.optimise(pb, thickness0=init.relative_thickness, strain0=init.strain, pressure0=800.0, maxiter=40)
    assert adj.max_deviation < 0.5 * d0
    assert np.all((adj.relative_thickness >= 0.12) & (adj.relative_thickness <= 1.2))
    assert 400.0 - 1e-9 <= adj.pressure <= 3200.0 + 1e-9 * 3200
    ga = mt.optimise(pb, thickness0=init.relative_thickness, strain0=init.strain, pressure0=800.0, method="ga",
                     maxiter=2, popsize=3)
    assert ga.method == "ga" and ga.nfev > 10 and ga.max_deviation <= d0 + 1e-12
    with pytest.raises(InputError, match="method"):
        mt.optimise(pb, thickness0=init.relative_thickness, strain0=init.strain, pressure0=800.0, method="pso")


def _area(X, T):
    return float(0.5 * np.linalg.norm(np.cross(X[T[:, 1]] - X[T[:, 0]], X[T[:, 2]] - X[T[:, 0]]), axis=1).sum())


@pytest.mark.parametrize("concrete", ["dead", "current"])
def test_concrete_load_balances_the_reactions(concrete):
    """Global vertical equilibrium: the rim is planar (z = 0, plan 4 m x 4 m), so the pressure's
    resultant is p * 16 m^2 whatever the inflated shape; the concrete weighs q * (target area) when
    dead, q * (current area) otherwise. The support reactions must balance both."""
    pb = problem("surface", concrete=concrete)
    q, p = 313.92, 800.0
    res = pb.equilibrium(np.full(len(pb.faces), 0.8), 0.03, p)
    T = pb.tri.triangles
    weighed = _area(pb.target, T) if concrete == "dead" else _area(res.vertices, T)
    assert abs(_area(res.vertices, T) - _area(pb.target, T)) > 1e-3  # the two modes differ here
    R = res.reactions.sum(axis=0)
    assert R[2] == pytest.approx(-(p * 16.0 - q * weighed), rel=1e-9)
    assert np.abs(R[:2]).max() < 1e-9 * p * 16.0


def test_dead_concrete_keeps_the_tangent_symmetric():
    tau = np.full(16, 0.8)
    for concrete, symmetric in (("dead", True), ("current", False)):
        pb = problem("surface", concrete=concrete)
        res = pb.equilibrium(tau, 0.03, 800.0)
        K = pb.model.hessian(res.vertices, **pb.loads(tau, 800.0))
        free = np.repeat(~np.isin(np.arange(len(pb.target)), pb.fixed), 3)
        K = K[free][:, free]
        asym = abs(K - K.T).max() / abs(K).max()
        assert (asym < 1e-12) == symmetric, (concrete, asym)


def test_power_mean_objective_tends_to_the_maximum_deviation():
    """The data term n M_P(d/h)^2 lies between eq 18's sum of squares and n max(d/h)^2 and tends to
    the latter as P grows (computed independently from the distances)."""
    pb = problem("surface", smoothing=0.0)
    ev = pb.evaluate(np.full(16, 0.8), 0.03, 800.0, gradient=False)
    u = ev.deviation[pb.measured] / pb.h
    n = len(u)
    values = [pb.evaluate(np.full(16, 0.8), 0.03, 800.0, gradient=False, norm=P).objective for P in (2, 8, 16, 64)]
    assert values[0] == pytest.approx(float(u @ u), rel=1e-12)
    assert all(a < b for a, b in zip(values, values[1:]))
    assert values[-1] < n * u.max() ** 2 and values[-1] > 0.9 * n * u.max() ** 2


def test_initial_strain_is_clipped_into_its_bounds():
    """n = 100 N/m everywhere: unclipped c = n / (E t0 tau_max) = 0.1; with bounds (0.002, 0.05)
    c = 0.05 and t = n / (E c) = 2 t0 -> clipped to the upper bound 1."""
    V = [[0, 0, 0], [1, 0, 0], [2, 0, 0], [0, 1, 0], [1, 1, 0], [2, 1, 0]]
    F = [[0, 1, 4, 3], [1, 2, 5, 4]]
    E = [[0, 1], [1, 2], [3, 4], [4, 5], [0, 3], [1, 4], [2, 5]]
    kw = dict(target_vertices=V, faces=F, edges=E, fixed=[0, 2, 3, 5], E=1e5, thickness=1e-2, bounds=(0.1, 1.0),
              percentile=100)
    forces = [50.0] * 5 + [100.0, 50.0]
    assert mt.initial_materialisation(forces, **kw).strain == pytest.approx(0.1)
    m = mt.initial_materialisation(forces, strain_bounds=(0.002, 0.05), **kw)
    assert m.strain == pytest.approx(0.05) and m.r == pytest.approx(1 / 1.05)
    assert m.relative_thickness.tolist() == [1.0, 1.0]


def test_rest_limit_is_the_bound_of_the_rest_offsets():
    """The free rest offsets are boxed by rest_bound * strain0 * h, or by the given rest_limit (m):
    a later stage with a smaller start strain must not clip the offsets it starts from."""
    pb = problem("surface")
    rng = np.random.default_rng(5)
    off = rng.uniform(-1.0, 1.0, pb.target.shape) * 0.02 * pb.h
    off[pb.fixed] = 0.0
    kw = dict(thickness0=np.full(16, 0.8), strain0=0.005, pressure0=800.0, free_rest=True, offset0=off, maxiter=2)
    default = 3.0 * 0.005 * pb.h  # below the largest start offset
    assert np.abs(off).max() > default
    clipped = mt.optimise(pb, **kw)
    assert np.abs(clipped.rest_offset).max() <= default * (1 + 1e-12)
    kept = mt.optimise(pb, rest_limit=0.05 * pb.h, **kw)
    assert default < np.abs(kept.rest_offset).max() <= 0.05 * pb.h * (1 + 1e-12)
