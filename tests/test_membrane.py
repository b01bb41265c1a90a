"""Physics of the membrane FEM against closed-form solutions (Hencky, sphere, cylinder) and
the behaviour of its Newton solver (quadratic convergence, load stepping, failure reports)."""

import numpy as np
import pytest

from compas_pneuform.errors import ConvergenceError, InputError
from compas_pneuform.fem.membrane import MembraneModel, simulate_membrane
from test_membrane_meshes import cylinder, disc, sphere_octant
from test_wrinkling import grid

E, T0 = 1e6, 1e-3


def hencky(rings, nu, load=1e-3, a=1.0):
    V, T, rim = disc(a, rings)
    p = load * E * T0 / a
    res = simulate_membrane(rest_vertices=V, triangles=T, fixed=rim, E=E, nu=nu, thickness=T0, pressure=p)
    return res


@pytest.mark.parametrize("nu, K", [(0.3, 0.6534), (0.38, 0.6320)])
def test_hencky_centre_deflection_converges_with_refinement(nu, K):
    # w0 = K a (p a / (E h))^(1/3), exact series solution of Hencky's clamped membrane.
    w_exact = K * (1e-3) ** (1 / 3)
    errors = []
    for rings in (8, 16, 32):
        res = hencky(rings, nu)
        assert res.converged and res.load_steps == 1
        errors.append(abs(res.vertices[0, 2] - w_exact) / w_exact)  # vertex 0 is the centre
    assert errors[0] > errors[1] > errors[2]
    assert errors[2] < 0.01


def test_newton_converges_quadratically():
    res = hencky(16, 0.3)
    e = np.array(res.residual_history)
    # the last three iterates before the round-off floor: order of convergence >= 1.8
    k = len(e) - 3
    order = np.log(e[k + 2] / e[k + 1]) / np.log(e[k + 1] / e[k])
    assert order > 1.8, e
    assert res.iterations <= 10


def test_newton_near_the_solution_takes_few_iterations():
    V, T, rim = disc(1.0, 16)
    model = MembraneModel(rest_vertices=V, triangles=T, fixed=rim, E=E, nu=0.3)
    p = 1e-3 * E * T0
    # Newton steps only: with chord steps (the default) an iteration is two steps of one factor
    first = model.solve(thickness=T0, pressure=p, chord=False)
    again = model.solve(thickness=T0, pressure=p * 1.2, x0=first.vertices, chord=False)
    assert again.converged and again.load_steps == 1 and again.iterations <= 6
    assert again.info["chord_steps"] == 0
    rho = np.array(again.residual_history[1:]) / np.array(again.residual_history[:-1])
    assert np.all(rho[-3:] < 0.1) and rho[-2] < rho[-3], rho  # superlinear: contraction factors fall


def _square(n, a=1.0):
    """Structured n x n square of side a (tests/test_wrinkling.py's grid) and its rim."""
    V, T = grid(n, a)
    return V, T, np.where(np.abs(V[:, :2]).max(axis=1) > a / 2 * (1 - 1e-9))[0]


@pytest.mark.parametrize("case", ["warm-started disc", "wrinkling square"])
def test_chord_steps_save_factorisations_and_reach_the_same_state(case):
    """A chord step reuses the iteration's factor: fewer factorisations, the same equilibrium,
    and the reported residual is the residual at the returned state (recomputed here)."""
    if case == "warm-started disc":
        V, T, rim = disc(1.0, 16)
        model = MembraneModel(rest_vertices=V, triangles=T, fixed=rim, E=E, nu=0.3)
        x0 = model.solve(thickness=T0, pressure=1e-3 * E * T0).vertices
        loads = dict(thickness=T0, pressure=1.2e-3 * E * T0)
        kw = dict(x0=x0)
    else:  # the benchmark's case: x pulled 5 %, y pushed in 2 %, inflated (wrinkled bands)
        V, T, rim = _square(16)
        model = MembraneModel(rest_vertices=V, triangles=T, fixed=rim, E=E, nu=0.3, wrinkling=True)
        loads = dict(thickness=T0, pressure=20.0)
        kw = dict(fixed_positions=V[rim] * [1.05, 0.98, 1.0])
    newton = model.solve(**loads, **kw, chord=False)
    chord = model.solve(**loads, **kw)
    assert newton.converged and chord.converged
    assert newton.info["chord_steps"] == 0 and chord.info["chord_steps"] >= 1
    assert chord.info["factorizations"] < newton.info["factorizations"]
    free = ~model.fixed_mask
    for res in (newton, chord):
        r = model.gradient(res.vertices, **loads).reshape(-1, 3)
        # (the two sum the element forces in other orders: at the converged state, near the
        # round-off floor, they differ in the 5th digit; a residual of another iterate would
        # differ by the contraction of a step, >= 10x)
        assert res.residual == pytest.approx(np.abs(r[free]).max(), rel=1e-3, abs=0.0)
        assert res.residual_history[-1] == res.residual
    u = np.abs(newton.vertices - V).max()
    assert np.abs(chord.vertices - newton.vertices).max() <= 1e-8 * u
    if model.wrinkling:
        assert np.array_equal(model.tension_state(chord.vertices)["state"], model.tension_state(newton.vertices)["state"])


@pytest.mark.parametrize("pressure_model", ["volume", "follower"])
def test_pressurised_sphere_octant_with_symmetry_planes(pressure_model):
    # SVK sphere: p = E t0 (lam - 1/lam) / ((1 - nu) R0); membrane force p R / 2.
    nu, R0, lam = 0.3, 1.0, 1.2
    p = E * T0 * (lam - 1 / lam) / ((1 - nu) * R0)
    errors, force_errors = [], []
    for n in (8, 16):
        V, T = sphere_octant(R0, n)
        model = MembraneModel(
            rest_vertices=V, triangles=T, fixed=[], E=E, nu=nu, fixed_dofs=np.abs(V) < 1e-12, pressure_model=pressure_model
        )
        res = model.solve(thickness=T0, pressure=p)
        assert res.converged
        radius = np.linalg.norm(res.vertices, axis=1)
        errors.append(abs(radius.mean() / (lam * R0) - 1))
        force_errors.append(abs(res.membrane_forces.mean() / (p * lam * R0 / 2) - 1))
    assert errors[1] < errors[0] / 3 and errors[1] < 1e-3
    assert force_errors[1] < force_errors[0] / 3 and force_errors[1] < 0.005
    assert np.allclose(res.membrane_forces, p * lam * R0 / 2, rtol=0.02)


def test_follower_pressure_by_inexact_gmres_steps_stays_quadratic_and_exact():
    """The free-rim follower pressure has a non-symmetric tangent: Newton steps by GMRES, each
    stopped at a relative residual that shrinks with Newton's (its forcing term). The convergence
    must stay quadratic, and the state must be the one of the volume pressure model (whose tangent
    is symmetric, solved by Cholesky alone): on the symmetry planes both loads are the same."""
    nu, R0 = 0.3, 1.0
    p = E * T0 * (1.2 - 1 / 1.2) / ((1 - nu) * R0)
    V, T = sphere_octant(R0, 16)
    states = {}
    for pressure_model in ("volume", "follower"):
        model = MembraneModel(rest_vertices=V, triangles=T, fixed=[], E=E, nu=nu, fixed_dofs=np.abs(V) < 1e-12,
                              pressure_model=pressure_model)
        first = model.solve(thickness=T0, pressure=p)
        again = model.solve(thickness=T0, pressure=1.1 * p, x0=first.vertices, chord=False)
        assert again.converged and again.load_steps == 1
        states[pressure_model] = again.vertices
    K = model.hessian(again.vertices, thickness=T0, pressure=1.1 * p)
    assert abs(K - K.T).max() > 1e-3 * abs(K).max()  # a non-symmetric tangent: the GMRES path
    e = np.array(again.residual_history)
    k = len(e) - 3
    order = np.log(e[k + 2] / e[k + 1]) / np.log(e[k + 1] / e[k])
    assert order > 1.8, e
    u = np.abs(states["volume"] - V).max()
    assert np.abs(states["follower"] - states["volume"]).max() <= 1e-8 * u


def test_cylinder_with_fixed_ends():
    # lam_theta^2 = 1 + 2 (1 - nu^2) p R0 / (E t0) away from the fixed ends.
    nu, R0, lam = 0.3, 1.0, 1.05
    p = (lam**2 - 1) * E * T0 / (2 * (1 - nu**2) * R0)
    V, T, ends = cylinder(R0, 6.0, 32, 48)
    res = simulate_membrane(rest_vertices=V, triangles=T, fixed=ends, E=E, nu=nu, thickness=T0, pressure=p)
    assert res.converged
    mid = np.abs(V[:, 2] - 3.0) < 0.2
    radius = np.hypot(res.vertices[mid, 0], res.vertices[mid, 1])
    assert abs(radius.mean() / R0 - lam) < 0.01 * (lam - 1)
    assert radius.std() < 1e-3 * (lam - 1)


@pytest.mark.parametrize("chord, maxiter", [(False, 6), (True, 5)])  # chord steps converge in 6
def test_load_stepping_recovers_a_case_that_fails_in_one_step(chord, maxiter):
    V, T, rim = disc(1.0, 16)
    model = MembraneModel(rest_vertices=V, triangles=T, fixed=rim, E=E, nu=0.3)
    p = 1e-2 * E * T0
    with pytest.raises(ConvergenceError):
        model.solve(thickness=T0, pressure=p, maxiter=maxiter, load_stepping=False, chord=chord)
    stepped = model.solve(thickness=T0, pressure=p, maxiter=maxiter, chord=chord)
    direct = model.solve(thickness=T0, pressure=p, maxiter=50, chord=chord)
    assert stepped.converged and stepped.load_steps > 1 and direct.load_steps == 1
    assert np.allclose(stepped.vertices, direct.vertices, atol=1e-9)


def test_failure_is_reported_not_returned_as_converged():
    V, T, rim = disc(1.0, 8)
    model = MembraneModel(rest_vertices=V, triangles=T, fixed=rim, E=E, nu=0.3)
    res = model.solve(thickness=T0, pressure=10.0, maxiter=2, load_stepping=False, raise_on_failure=False)
    assert not res.converged and res.load_factor == 0.0
    assert res.residual > 0
    with pytest.raises(ConvergenceError) as info:
        model.solve(thickness=T0, pressure=10.0, maxiter=2, load_stepping=False)
    assert info.value.iterations == 2


def test_reactions_balance_the_loads():
    # disc under pressure, concrete (current area) and self-weight: sum of reactions + loads = 0
    V, T, rim = disc(1.0, 8)
    q, rho = 50.0, 1000.0
    res = simulate_membrane(
        rest_vertices=V, triangles=T, fixed=rim, E=E, nu=0.3, thickness=T0, pressure=1000.0, area_load=q, membrane_density=rho
    )
    x = res.vertices
    a = x[T]
    m = np.cross(a[:, 1] - a[:, 0], a[:, 2] - a[:, 0])
    area = 0.5 * np.linalg.norm(m, axis=1)
    rest_area = 0.5 * np.linalg.norm(np.cross(V[T[:, 1]] - V[T[:, 0]], V[T[:, 2]] - V[T[:, 0]]), axis=1)
    load = 1000.0 * m.sum(axis=0) / 2 - np.array([0, 0, q * area.sum() + rho * 9.81 * T0 * rest_area.sum()])
    assert np.allclose(res.reactions.sum(axis=0), -load, rtol=1e-8, atol=1e-9)
    assert res.converged and np.all(res.reactions[np.setdiff1d(np.arange(len(V)), rim)] == 0)


def test_bad_input_names_the_problem():
    V, T, rim = disc(1.0, 4)
    bad = T.copy()
    bad[3, 1] = len(V) + 5
    with pytest.raises(InputError, match=r"triangles\[3\]\[1\]"):
        MembraneModel(rest_vertices=V, triangles=bad, fixed=rim, E=E, nu=0.3)
    with pytest.raises(InputError, match="fixed vertex"):
        MembraneModel(rest_vertices=V, triangles=T, fixed=[len(V)], E=E, nu=0.3)
    model = MembraneModel(rest_vertices=V, triangles=T, fixed=rim, E=E, nu=0.3)
    thick = np.full(len(T), T0)
    thick[7] = -1.0
    with pytest.raises(InputError, match="face 7"):
        model.solve(thickness=thick, pressure=1.0)
    degenerate = V.copy()
    degenerate[T[0, 1]] = degenerate[T[0, 0]]
    with pytest.raises(InputError, match="degenerate"):
        MembraneModel(rest_vertices=degenerate, triangles=T, fixed=rim, E=E, nu=0.3)


def test_prescribed_rim_on_a_smaller_rest_disc_gives_uniform_equibiaxial_stress():
    # rest disc r * a, rim held at radius a: uniform stretch lam = 1/r, S = E (lam^2 - 1) / (2 (1 - nu))
    nu, r = 0.38, 0.9
    V, T, rim = disc(1.0, 6)
    model = MembraneModel(rest_vertices=r * V, triangles=T, fixed=rim, E=E, nu=nu)
    res = model.solve(thickness=T0, fixed_positions=V[rim])
    lam = 1 / r
    assert res.converged
    assert np.allclose(res.vertices, V, atol=1e-9)
    assert np.allclose(res.stress, E * (lam**2 - 1) / (2 * (1 - nu)), rtol=1e-9)


def test_a_solve_is_bitwise_reproducible():
    """The same model solved again (other allocations in between, so buffers land at other
    addresses) gives the same bits: the vectorised kernels must not sum in an order that depends
    on memory alignment. (With malloc-aligned factor storage 1 solve in 6 differed in the last bit,
    enough to flip an optimiser's line search at the end of a materialisation.)"""
    V, T, rim = disc(1.0, 20)
    first = None
    keep = []
    for i in range(12):
        keep.append(np.empty(1 + 3 * i))  # shifts the heap between solves
        model = MembraneModel(rest_vertices=V, triangles=T, fixed=rim, E=1e6, nu=0.3)
        x = model.solve(thickness=1e-3, pressure=1.0).vertices
        if first is None:
            first = x
        assert np.array_equal(x, first), i
