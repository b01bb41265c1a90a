"""Face loads: analytic totals and exact Jacobians (central differences)."""

import numpy as np
import pytest

from compas_pneuform.errors import InputError
from compas_pneuform.fdm.loads import FaceLoads, face_loads, face_loads_jacobian


def central_jacobian(fun, x, h=1e-6):
    n = x.size
    J = np.zeros((n, n))
    for j in range(n):
        e = np.zeros(n)
        e[j] = h
        J[:, j] = (fun((x.ravel() + e).reshape(x.shape)) - fun((x.ravel() - e).reshape(x.shape))).ravel() / (2 * h)
    return J


def test_flat_polygon_totals():
    # regular hexagon of circumradius 2 in the plane z = 3, counter-clockwise: normal +z
    t = np.linspace(0, 2 * np.pi, 7)[:-1]
    x = np.c_[2 * np.cos(t), 2 * np.sin(t), np.full(6, 3.0)]
    area = 3 * np.sqrt(3) / 2 * 4
    f = face_loads(x, [list(range(6))], pressure=250.0, area_load=40.0)
    assert np.allclose(f.sum(0), [0, 0, (250.0 - 40.0) * area], rtol=1e-12)
    assert np.allclose(f[:, 2], (250.0 - 40.0) * area / 6)


def test_closed_surface_pressure_balances():
    # a cube with outward faces: the total pressure force vanishes; the total area is 6
    v = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0, 0, 1], [1, 0, 1], [1, 1, 1], [0, 1, 1]], float)
    faces = [[0, 3, 2, 1], [4, 5, 6, 7], [0, 1, 5, 4], [1, 2, 6, 5], [2, 3, 7, 6], [3, 0, 4, 7]]
    loads = FaceLoads(faces, 8)
    f = loads.forces(v, pressure=1000.0)
    assert np.allclose(f.sum(0), 0.0, atol=1e-9)
    # every corner is pushed outward along (+-1, +-1, +-1) by 3 quarter faces
    assert np.allclose(f, 250.0 * np.sign(v - 0.5))
    assert loads.area(v) == pytest.approx(6.0)
    w = loads.forces(v, area_load=10.0)
    assert w[:, 2].sum() == pytest.approx(-60.0)


@pytest.mark.parametrize("pressure,area_load", [(1200.0, 0.0), (0.0, 314.0), (1500.0, 314.0)])
def test_jacobian_matches_central_differences(pressure, area_load):
    rng = np.random.default_rng(3)
    x = rng.normal(size=(9, 3))
    faces = [[0, 1, 2], [1, 3, 4, 2], [4, 5, 6, 7, 8], [2, 4, 8]]
    loads = FaceLoads(faces, 9)
    J = loads.jacobian(x, pressure=pressure, area_load=area_load).toarray()
    Jn = central_jacobian(lambda y: loads.forces(y, pressure=pressure, area_load=area_load), x)
    assert np.abs(J - Jn).max() <= 1e-6 * np.abs(Jn).max()
    assert np.allclose(face_loads_jacobian(x, faces, pressure=pressure, area_load=area_load).toarray(), J)


def test_pressure_stiffness_is_symmetric_on_interior_vertices():
    # pressure loads of a closed triangulated surface are the gradient of the enclosed volume
    v = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], float)
    v += np.random.default_rng(0).normal(scale=0.1, size=v.shape)
    faces = [[0, 2, 4], [2, 1, 4], [1, 3, 4], [3, 0, 4], [2, 0, 5], [1, 2, 5], [3, 1, 5], [0, 3, 5]]
    J = FaceLoads(faces, 6).jacobian(v, pressure=1.0).toarray()
    assert np.abs(J - J.T).max() < 1e-12


def test_bad_faces():
    with pytest.raises(InputError, match="face 1"):
        FaceLoads([[0, 1, 2], [0, 1]], 3)
    with pytest.raises(InputError, match="face 0"):
        FaceLoads([[0, 1, 7]], 3)
