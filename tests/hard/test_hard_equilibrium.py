"""Hard cases of the force density equilibrium: pressure ceiling, q spread, load stepping, slivers."""

import numpy as np
import pytest
from hard_helpers import disk_grid, edges_of, fdm_residual, grid

from compas_pneuform.fdm.equilibrium import solve_equilibrium
from compas_pneuform.errors import ConvergenceError, InputError, NoEquilibriumError

Q, A = 10.0, 1.0  # N/m, m


@pytest.fixture(scope="module")
def disk():
    return disk_grid(6, A)


def _check_equilibrium(r, V, E, fixed, q, F, **loads):
    """Finite, converged, and in equilibrium by an independent residual."""
    assert r.converged and np.isfinite(r.vertices).all()
    assert np.allclose(r.vertices[fixed], V[fixed])
    res = fdm_residual(r.vertices, E, q, F, **loads)
    free = np.setdiff1d(np.arange(len(V)), fixed)
    scale = np.abs(q * r.lengths).max()
    assert np.abs(res[free]).max() <= 1e-8 * scale


def test_pressure_ceiling_of_a_disk_net_matches_2q_over_a(disk):
    """Uniform q over a disk of radius a: the continuum limit is a spherical cap (constant mean
    curvature p / 2q) that exists up to the hemisphere, p* = 2 q / a. Above it: NoEquilibriumError
    with the estimated limit; just below the solver's own limit: converged, verified equilibrium."""
    V, E, fixed, F = disk
    q = np.full(len(E), Q)
    with pytest.raises(NoEquilibriumError, match=r"ceiling .* about") as info:
        solve_equilibrium(vertices=V, edges=E, fixed=fixed, forcedensities=q, faces=F, pressure=1.05 * 2 * Q / A)
    limit = info.value.limit
    assert limit == pytest.approx(2 * Q / A, rel=0.03)  # measured 19.72-19.75 vs 20 at k = 6
    below = 0.98 * limit
    r = solve_equilibrium(vertices=V, edges=E, fixed=fixed, forcedensities=q, faces=F, pressure=below)
    _check_equilibrium(r, V, E, fixed, q, F, pressure=below)
    assert r.load_steps >= 1 and r.vertices[:, 2].max() > 0.5 * A  # close to the hemisphere
    with pytest.raises(NoEquilibriumError):
        solve_equilibrium(vertices=V, edges=E, fixed=fixed, forcedensities=q, faces=F, pressure=1.02 * limit)


def test_ceiling_by_bisection_with_fine_continuation_agrees(disk):
    """Independent estimate: walk up the pressure in small warm-started steps, bisect the last
    step that fails; the error's limit must be within 1 % of that path-following ceiling."""
    V, E, fixed, F = disk
    q = np.full(len(E), Q)
    x, p, dp = None, 0.0, 1.0
    while dp > 0.01:
        try:
            r = solve_equilibrium(vertices=V, edges=E, fixed=fixed, forcedensities=q, faces=F, pressure=p + dp,
                                  x0=x, continuation=False)
            assert r.converged
            x, p = r.vertices, p + dp
        except (NoEquilibriumError, ConvergenceError):
            dp *= 0.5
    with pytest.raises(NoEquilibriumError) as info:
        solve_equilibrium(vertices=V, edges=E, fixed=fixed, forcedensities=q, faces=F, pressure=1.2 * p)
    assert info.value.limit == pytest.approx(p, rel=0.01)


def strip(n, a=1.0, b=0.2):
    """Two parallel chains of n edges between supports at x = -a, a, with quads between them and no
    transverse edges: under follower pressure each chain is a regular arc with
    tan(phi / 2) = p b / (4 q) per segment; it closes into a full circle at p* = 4 q / b tan(pi / n)."""
    xs = np.linspace(-a, a, n + 1)
    V = np.array([[x, 0, 0] for x in xs] + [[x, b, 0] for x in xs], float)
    E = np.array([[i, i + 1] for i in range(n)] + [[n + 1 + i, n + 2 + i] for i in range(n)])
    F = [[i, i + 1, n + 2 + i, n + 1 + i] for i in range(n)]
    return V, E, [0, n, n + 1, 2 * n + 1], F


@pytest.mark.parametrize("fraction", [0.5, 0.9, 0.99])
def test_strip_below_its_ceiling_is_the_analytic_arc(fraction):
    n, a, b = 20, 1.0, 0.2
    V, E, fixed, F = strip(n, a, b)
    pstar = 4 * Q / b * np.tan(np.pi / n)
    p = fraction * pstar
    q = np.full(len(E), Q)
    r = solve_equilibrium(vertices=V, edges=E, fixed=fixed, forcedensities=q, faces=F, pressure=p)
    _check_equilibrium(r, V, E, fixed, q, F, pressure=p)
    theta = n * 2 * np.arctan(p * b / (4 * Q))
    R = a / np.sin(theta / 2)
    centre = np.array([0.0, -R * np.cos(theta / 2)])
    radius = np.linalg.norm(r.vertices[: n + 1][:, [0, 2]] - centre, axis=1)
    assert np.abs(radius - R).max() <= 1e-9 * R


def test_strip_above_its_ceiling_is_no_equilibrium():
    """Above p* the strip still has a solution, an arc winding more than 360 degrees (self-penetrating);
    det(K) keeps its sign there (a pair of real eigenvalues crosses zero), so only the eigenvalue check
    of equilibrium._newton rejects it and the continuation stalls at the ceiling."""
    n, a, b = 20, 1.0, 0.2
    V, E, fixed, F = strip(n, a, b)
    pstar = 4 * Q / b * np.tan(np.pi / n)
    with pytest.raises(NoEquilibriumError) as info:
        solve_equilibrium(vertices=V, edges=E, fixed=fixed, forcedensities=np.full(len(E), Q), faces=F,
                          pressure=1.05 * pstar)
    assert info.value.limit == pytest.approx(pstar, rel=0.05)


def test_load_stepping_recovers_what_a_full_newton_step_cannot(disk):
    V, E, fixed, F = disk
    q = np.full(len(E), Q)
    p = 0.97 * 2 * Q / A * 0.98
    with pytest.raises(ConvergenceError, match="did not converge") as info:
        solve_equilibrium(vertices=V, edges=E, fixed=fixed, forcedensities=q, faces=F, pressure=p, continuation=False,
                          maxiter=3)
    assert isinstance(info.value, ConvergenceError)  # Newton failed; it is not a ceiling
    assert info.value.iterations > 0
    assert info.value.residual is not None and np.isfinite(info.value.residual) and info.value.residual > 0
    r = solve_equilibrium(vertices=V, edges=E, fixed=fixed, forcedensities=q, faces=F, pressure=p, maxiter=3)
    assert r.load_steps > 1
    _check_equilibrium(r, V, E, fixed, q, F, pressure=p)


def test_force_densities_spread_over_1e6():
    V, F = grid(8, 8, dx=0.5)
    E = edges_of(F)
    fixed = [i for i in range(len(V)) if V[i, 0] in (0, 4) or V[i, 1] in (0, 4)]
    rng = np.random.default_rng(1)
    q = 10.0 ** rng.uniform(-3, 3, len(E))
    q[[0, 1]] = 1e-3, 1e3
    loads = np.zeros_like(V)
    loads[:, 2] = -1.0
    r = solve_equilibrium(vertices=V, edges=E, fixed=fixed, forcedensities=q, point_loads=loads)
    _check_equilibrium(r, V, E, fixed, q, F, point_loads=loads)
    # against a dense solve of the same linear system, built here
    free = np.setdiff1d(np.arange(len(V)), fixed)
    C = np.zeros((len(E), len(V)))
    C[np.arange(len(E)), E[:, 0]], C[np.arange(len(E)), E[:, 1]] = 1, -1
    D = C.T @ (q[:, None] * C)
    xf = np.linalg.solve(D[np.ix_(free, free)], loads[free] - D[np.ix_(free, fixed)] @ V[fixed])
    assert np.allclose(r.vertices[free], xf, rtol=0, atol=1e-9 * np.abs(xf).max())
    # and with follower pressure (Newton): still converged and verified
    r = solve_equilibrium(vertices=V, edges=E, fixed=fixed, forcedensities=q, faces=F, pressure=0.5)
    _check_equilibrium(r, V, E, fixed, q, F, pressure=0.5)


@pytest.mark.parametrize("height", [1e-3, 1e-5])
def test_sliver_triangles_in_the_network(height):
    """A fan with one sliver triangle: the equilibrium under pressure is still verified."""
    V = np.array([[0, 0, 0], [2, 0, 0], [2, 2, 0], [0, 2, 0], [1, 1, 0], [1, height, 0]], float)
    F = [[0, 5, 4], [5, 1, 4], [1, 2, 4], [2, 3, 4], [3, 0, 4], [0, 1, 5]]  # (0, 1, 5): the sliver, normal +z
    E = edges_of(F)
    q = np.full(len(E), 5.0)
    for fixed in ([0, 1, 2, 3], [0, 1, 2, 3, 5]):
        r = solve_equilibrium(vertices=V, edges=E, fixed=fixed, forcedensities=q, faces=F, pressure=2.0)
        _check_equilibrium(r, V, E, fixed, q, F, pressure=2.0)


def test_bad_arrays_are_named_input_errors():
    V, F = grid(2, 2)
    E = edges_of(F)
    kw = dict(edges=E, fixed=[0, 2, 6, 8], faces=F, pressure=1.0)
    bad = V.copy()
    bad[4, 2] = np.nan
    with pytest.raises(InputError, match="vertex 4 has a non-finite"):
        solve_equilibrium(vertices=bad, forcedensities=np.ones(len(E)), **kw)
    with pytest.raises(InputError, match="not finite"):
        solve_equilibrium(vertices=V, forcedensities=np.r_[np.inf, np.ones(len(E) - 1)], **kw)
    with pytest.raises(InputError, match="finite"):
        solve_equilibrium(vertices=V, forcedensities=np.ones(len(E)), **dict(kw, pressure=np.nan))


def test_every_vertex_fixed_under_pressure_returns_the_reactions():
    """Nothing to solve: the supports carry the pressure (reactions balance p * N), no crash."""
    V = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0.0]])
    r = solve_equilibrium(vertices=V, edges=[[0, 1], [1, 2], [2, 0]], fixed=[0, 1, 2], forcedensities=[1.0, 1.0, 1.0],
                          faces=[[0, 1, 2]], pressure=10.0)
    assert r.converged and np.allclose(r.vertices, V)
    assert r.reactions[:, 2].sum() == pytest.approx(-10.0 * 0.5)
