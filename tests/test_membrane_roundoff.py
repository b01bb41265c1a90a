"""Round-off floor acceptance of the membrane Newton solver (sliver triangles), SI units.

The reference residual is an independent numpy implementation of the SVK CST forces and the
pressure (volume-gradient) load, evaluated in extended precision (np.longdouble).
"""

import numpy as np
import pytest

from compas_pneuform.errors import ConvergenceError
from compas_pneuform.fem.membrane import MembraneModel, simulate_membrane

E, NU, T0, P = 1.0e6, 0.3, 1e-3, 10.0
FIXED = [0, 1, 2, 3]


def fan(height):
    V = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0.5, 0.5, 0], [0.5, height, 0]], float)
    T = np.array([[0, 5, 4], [5, 1, 4], [1, 2, 4], [2, 3, 4], [3, 0, 4], [0, 1, 5]])
    return V, T


def residual_ld(V, T, x):
    """Free residual f_int - p dV/dx in long double (independent of the C++ code)."""
    ld = np.longdouble
    X, x = V.astype(ld), x.astype(ld)
    c, nu = ld(E) / (1 - ld(NU) ** 2), ld(NU)
    R = np.zeros(x.shape, ld)
    for tri in T:
        X0, X1, X2 = X[tri]
        E1, E2 = X1 - X0, X2 - X0
        e1, e2 = x[tri[1]] - x[tri[0]], x[tri[2]] - x[tri[0]]
        G = np.array([[E1 @ E1, E1 @ E2], [E1 @ E2, E2 @ E2]])
        det = G[0, 0] * G[1, 1] - G[0, 1] ** 2
        a = np.array([[G[1, 1], -G[0, 1]], [-G[0, 1], G[0, 0]]]) / det
        g = np.array([[e1 @ e1, e1 @ e2], [e1 @ e2, e2 @ e2]])
        eps = (g - G) / 2
        S = c * (nu * np.trace(a @ eps) * a + (1 - nu) * a @ eps @ a)
        tA = ld(T0) * np.sqrt(det) / 2
        f1, f2 = tA * (S[0, 0] * e1 + S[0, 1] * e2), tA * (S[0, 1] * e1 + S[1, 1] * e2)
        R[tri] += np.array([-(f1 + f2), f1, f2])
        for k in range(3):
            R[tri[k]] -= ld(P) * np.cross(x[tri[(k + 1) % 3]], x[tri[(k + 2) % 3]]) / 6
    return R


@pytest.mark.parametrize("height", [1e-4, 1e-5])
def test_sliver_accepted_at_the_round_off_floor_is_an_equilibrium(height):
    V, T = fan(height)
    model = MembraneModel(rest_vertices=V, triangles=T, fixed=FIXED, E=E, nu=NU)
    r = model.solve(thickness=T0, pressure=P)
    assert r.converged and r.info["criterion"] == "round-off floor" and r.load_steps == 1
    assert r.iterations <= 10
    floor = model._core.residual_floor(r.vertices, model._loads(T0, P)).reshape(-1, 3)
    assert r.info["residual_floor"] == pytest.approx(floor[4:].max())
    # the exact residual of the returned state is within the floor at every free dof...
    exact = np.abs(residual_ld(V, T, r.vertices))[4:].astype(float)
    assert np.all(exact <= floor[4:]), (exact, floor[4:])
    # ...and the floor is far below the load (the state is an equilibrium to ~1e-3 of the load)
    assert floor[4:].max() <= 1e-3 * P


def test_the_floor_grows_like_one_over_height_squared_in_the_sliver():
    """The metric rounding is amplified by a^2 ~ 1/h^2 and damped by one h in the forces."""
    floors = []
    for h in (1e-3, 1e-4):
        V, T = fan(h)
        m = MembraneModel(rest_vertices=V, triangles=T, fixed=FIXED, E=E, nu=NU)
        x = m.solve(thickness=T0, pressure=P, tol=1e-6).vertices
        floors.append(m._core.residual_floor(x, m._loads(T0, P)).reshape(-1, 3)[5, 1])
    assert floors[1] / floors[0] == pytest.approx(100.0, rel=0.2)


def test_well_conditioned_mesh_converges_by_the_tolerance():
    V, T = fan(0.25)
    r = simulate_membrane(rest_vertices=V, triangles=T, fixed=FIXED, E=E, nu=NU, thickness=T0, pressure=P)
    assert r.converged and r.info["criterion"] == "tolerance"
    assert np.abs(residual_ld(V, T, r.vertices))[4:].max() < 1e-9


def test_unresolvable_sliver_is_not_converged():
    V, T = fan(1e-6)  # floor ~0.24 N against a 3 N load: refused, never returned as converged
    with pytest.raises(ConvergenceError):
        simulate_membrane(rest_vertices=V, triangles=T, fixed=FIXED, E=E, nu=NU, thickness=T0, pressure=P)
    r = simulate_membrane(rest_vertices=V, triangles=T, fixed=FIXED, E=E, nu=NU, thickness=T0, pressure=P,
                          raise_on_failure=False)
    assert not r.converged and r.info["criterion"] == "not converged"


@pytest.mark.parametrize("chord, maxiter", [(False, 4), (True, 3)])  # with chord steps 4 reach 3e-7 N
def test_too_few_iterations_are_not_accepted_by_the_floor(chord, maxiter):
    V, T = fan(1e-4)
    r = simulate_membrane(rest_vertices=V, triangles=T, fixed=FIXED, E=E, nu=NU, thickness=T0, pressure=P,
                          maxiter=maxiter, load_stepping=False, raise_on_failure=False, chord=chord)
    assert not r.converged and r.residual > 1e-4
