"""Hard cases of the membrane FEM: inflation from flat, large stretch, load stepping, thickness, slivers."""

import numpy as np
import pytest
from closed_forms import hencky_coefficient
from hard_helpers import flat_disc, octant

from compas_pneuform.errors import ConvergenceError, InputError
from compas_pneuform.fem.membrane import simulate_membrane
from compas_pneuform.discrete.checks import check_mesh

E, NU = 1.0e6, 0.3  # Pa, -


def test_flat_stress_free_disc_inflated_from_zero_matches_hencky():
    """The flat start has a singular tangent; the solver must still reach Hencky's deflection."""
    assert hencky_coefficient(0.3) == pytest.approx(0.6534, abs=2e-4)  # the classical value
    V, T, rim = flat_disc(14)
    t, a = 1e-3, 1.0
    p = 1e-4 * E * t / a
    r = simulate_membrane(rest_vertices=V, triangles=T, fixed=rim, E=E, nu=NU, thickness=t, pressure=p)
    assert r.converged and np.isfinite(r.vertices).all()
    K = r.vertices[0, 2] / a / (p * a / (E * t)) ** (1 / 3)
    assert K == pytest.approx(hencky_coefficient(NU), rel=5e-3)  # measured 0.6542 vs 0.6534


def sphere_pressure(lam, t, R):
    """Pressure that stretches a St. Venant-Kirchhoff sphere of radius R equibiaxially by lam:
    S = E / (1 - nu) (lam^2 - 1) / 2, membrane force per current length t S, p = 2 t S / (lam R)."""
    return t * E * (lam ** 2 - 1) / ((1 - NU) * lam * R)


@pytest.mark.parametrize("lam", [1.5, 3.0])
def test_sphere_at_very_high_pressure_matches_the_analytic_stretch(lam):
    """A sphere (one octant, symmetry planes) inflated to 50 % / 200 % stretch."""
    V, T, mask = octant(12)
    t, R = 1e-3, 1.0
    r = simulate_membrane(rest_vertices=V, triangles=T, fixed=[], fixed_dofs=mask, E=E, nu=NU, thickness=t,
                          pressure=sphere_pressure(lam, t, R))
    assert r.converged and np.isfinite(r.vertices).all()
    radius = np.linalg.norm(r.vertices, axis=1)
    assert np.abs(radius / (lam * R) - 1).max() < 0.01  # measured 0.5-0.7 % (faceted octant, k = 12)
    S = E / (1 - NU) * (lam ** 2 - 1) / 2
    assert np.abs(r.stress / S - 1).max() < 0.02  # measured 1.4 %


def test_load_stepping_recovers_and_unrecoverable_failures_are_reported():
    V, T, mask = octant(12)
    t, R, lam = 1e-3, 1.0, 3.0
    kw = dict(rest_vertices=V, triangles=T, fixed=[], fixed_dofs=mask, E=E, nu=NU, thickness=t,
              pressure=sphere_pressure(lam, t, R))
    with pytest.raises(ConvergenceError, match="did not converge") as info:
        simulate_membrane(load_stepping=False, **kw)
    assert info.value.iterations > 0 and np.isfinite(info.value.residual)
    r = simulate_membrane(**kw)
    assert r.converged and r.load_steps > 1 and r.load_factor == 1.0
    assert np.abs(np.linalg.norm(r.vertices, axis=1) / lam - 1).max() < 0.01
    with pytest.raises(ConvergenceError) as info:  # too few iterations per step: load stepping gives up
        simulate_membrane(maxiter=1, **kw)
    assert info.value.iterations > 0 and info.value.residual > 0
    out = simulate_membrane(maxiter=1, raise_on_failure=False, **kw)
    assert not out.converged and out.load_factor < 1.0 and np.isfinite(out.vertices).all()


@pytest.mark.parametrize("t", [1e-6, 1e-1])
def test_thickness_at_its_bounds(t):
    """Very thin and very thick membranes at the same stretch (the pressure scales with t)."""
    V, T, mask = octant(8)
    lam = 1.5
    r = simulate_membrane(rest_vertices=V, triangles=T, fixed=[], fixed_dofs=mask, E=E, nu=NU, thickness=t,
                          pressure=sphere_pressure(lam, t, 1.0))
    assert r.converged
    assert np.abs(np.linalg.norm(r.vertices, axis=1) / lam - 1).max() < 0.02


@pytest.mark.parametrize("t", [0.0, -1e-3, np.nan])
def test_thickness_out_of_bounds_is_refused(t):
    V, T, mask = octant(4)
    with pytest.raises(InputError, match="thickness"):
        simulate_membrane(rest_vertices=V, triangles=T, fixed=[], fixed_dofs=mask, E=E, nu=NU, thickness=t, pressure=1.0)


def fan(height):
    """A unit square fan around (0.5, 0.5) with vertex 5 at (0.5, height): triangle (0, 1, 5) on the
    fixed edge (0, 1) is a sliver (consistently oriented, normals +z)."""
    V = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0.5, 0.5, 0], [0.5, height, 0]], float)
    T = np.array([[0, 5, 4], [5, 1, 4], [1, 2, 4], [2, 3, 4], [3, 0, 4], [0, 1, 5]])
    if height > 0:
        check_mesh(V, T.tolist())
    return V, T


def test_zero_area_rest_triangle_is_an_input_error():
    V, T = fan(0.0)
    with pytest.raises(InputError, match="triangle 5 is degenerate"):
        simulate_membrane(rest_vertices=V, triangles=T, fixed=[0, 1, 2, 3], E=E, nu=NU, thickness=1e-3, pressure=10.0)


def test_moderate_sliver_converges():
    V, T = fan(1e-2)
    r = simulate_membrane(rest_vertices=V, triangles=T, fixed=[0, 1, 2, 3], E=E, nu=NU, thickness=1e-3, pressure=10.0)
    assert r.converged and np.isfinite(r.stress).all()
    assert r.vertices[4, 2] > 0


def test_sliver_of_1e_3_converges_at_the_default_tolerance():
    V, T = fan(1e-3)
    r = simulate_membrane(rest_vertices=V, triangles=T, fixed=[0, 1, 2, 3], E=E, nu=NU, thickness=1e-3, pressure=10.0)
    assert r.converged and r.load_steps == 1 and np.isfinite(r.stress).all()


def test_sliver_of_1e_4_converges_at_the_default_tolerance():
    V, T = fan(1e-4)
    r = simulate_membrane(rest_vertices=V, triangles=T, fixed=[0, 1, 2, 3], E=E, nu=NU, thickness=1e-3, pressure=10.0)
    assert r.converged


# -- through the api / scene -------------------------------------------------------------------


def _membrane_scene(V, T, thickness=1e-3, pressure=10.0, **kw):
    from hard_helpers import mesh_of

    from compas_pneuform.scene import FormworkScene

    return FormworkScene(target=None, membrane=mesh_of(V, T.tolist()), supports=[0, 1, 2, 3],
                 effects=[{"type": "pressure", "pressure": pressure}], material={"E": E, "nu": NU, "thickness": thickness},
                 **kw)


def test_failed_simulate_names_the_sliver_and_what_to_change():
    from compas_pneuform import api

    V, T = fan(1e-6)  # 1e-4 now converges (round-off floor test); at 1e-6 the floor is ~7 % of the load
    with pytest.raises(ConvergenceError, match=r"sliver triangles \(worst: in face 5.*remesh them or loosen "
                                               r"settings.simulate.tol") as info:
        api.simulate(_membrane_scene(V, T))
    assert info.value.iterations > 0 and info.value.residual is not None
    mesh, report = api.simulate(_membrane_scene(V, T, settings={"simulate": {"tol": 1e-2}}))  # the advice works
    assert report["converged"]


def test_simulate_refuses_a_membrane_whose_normals_point_down():
    from compas_pneuform import api

    V, T = fan(1e-2)
    with pytest.raises(InputError, match="membrane: the face normals point down"):
        api.simulate(_membrane_scene(V, T[:, ::-1].copy()))


@pytest.mark.parametrize("thickness", [0.0, -1e-3, 1e13])
def test_scene_thickness_out_of_bounds_is_a_scene_error(thickness):
    from compas_pneuform.errors import SceneError

    V, T = fan(1e-2)
    with pytest.raises(SceneError, match="material.thickness"):
        _membrane_scene(V, T, thickness=thickness)


@pytest.mark.parametrize("qbounds,match", [([0.0, 1.0], "qbounds"), ([5.0, 1.0], "qbounds"), (["a", 1], "qbounds")])
def test_bad_q_bounds_are_named(qbounds, match):
    from hard_helpers import grid, mesh_of

    from compas_pneuform import api
    from compas_pneuform.errors import PneuformError
    from compas_pneuform.scene import FormworkScene

    V, F = grid(3, 3, z=lambda x, y: 0.1 * x * (3 - x) * y * (3 - y))
    scene = FormworkScene(target=mesh_of(V, F), supports="boundary", effects=[{"type": "pressure", "pressure": 10.0}],
                  settings={"fit": {"qbounds": qbounds}})
    with pytest.raises(PneuformError, match=match):
        api.fit(scene)
