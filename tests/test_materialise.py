"""Materialisation: formulas of eqs 15-17, the face Laplacian, and the adjoint gradient of eq 18."""

import numpy as np
import pytest
import scipy.sparse as sp

from compas_pneuform.errors import InputError
from compas_pneuform.fem import materialise as mt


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
    tri = mt.triangulate(V, F)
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
    assert np.allclose(mt.face_areas(V, F), 1.0)


def test_face_laplacian_is_the_graph_laplacian_of_face_adjacency():
    _, F, _, _ = grid(3, 3)
    L = mt.face_laplacian(F).toarray()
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
    tri = mt.triangulate(V, F)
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
