"""The fast path of the closest-point query (the triangle of the last query as the start) against
the full KD-tree query and against brute force: same points, distances, triangles and regions."""

import numpy as np
import pytest

from compas_pneuform.discrete.surface import TargetSurface, TriangleSurface, closest_point_triangles


def creased(nx=8, seed=0):
    """A creased, faceted vault: a grid of quads with a ridge and random heights (centroid fans)."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 4.0, nx + 1)
    X, Y = np.meshgrid(t, t, indexing="ij")
    Z = 1.0 - np.abs(X - 2.0) * 0.4 + 0.05 * rng.standard_normal(X.shape)
    V = np.c_[X.ravel(), Y.ravel(), Z.ravel()]
    idx = np.arange(X.size).reshape(nx + 1, nx + 1)
    F = [[idx[i, j], idx[i + 1, j], idx[i + 1, j + 1], idx[i, j + 1]] for i in range(nx) for j in range(nx)]
    return V, F


def full_query(surface, points):
    """The same query without a start (a fresh cache of starts)."""
    saved = surface._hints
    surface._hints = {}
    try:
        return surface.closest(points, return_region=True)
    finally:
        surface._hints = saved


def brute_distance(surface, points):
    n, nt = len(points), surface.nt
    pp = np.repeat(points, nt, axis=0)
    a, b, c = (np.tile(x, (n, 1)) for x in (surface.a, surface.b, surface.c))
    return np.linalg.norm(closest_point_triangles(pp, a, b, c) - pp, axis=1).reshape(n, nt).min(axis=1)


def on_features(surface, rng):
    """Points exactly on vertices and edges of the target, and inside faces, slightly lifted or not."""
    v = surface.vertices
    tri = surface.triangles
    edges = np.r_[tri[:, [0, 1]], tri[:, [1, 2]], tri[:, [0, 2]]]
    mid = 0.5 * (v[edges[:, 0]] + v[edges[:, 1]])
    inner = (surface.a + surface.b + surface.c) / 3.0
    pts = np.r_[v, mid[rng.choice(len(mid), 60, replace=False)], inner[rng.choice(len(inner), 60, replace=False)]]
    lift = np.zeros_like(pts)
    lift[::2] = 1e-3 * rng.standard_normal((len(pts[::2]), 3))
    return pts + lift


def test_fast_path_equals_full_query_on_random_perturbations():
    rng = np.random.default_rng(1)
    surface = TargetSurface(*creased())
    taken = []
    near = surface._closest_near

    def spy(p, hint):
        out = near(p, hint)
        taken.append(int(out[0].sum()))
        return out

    surface._closest_near = spy
    p = on_features(surface, rng)
    first = surface.closest(p, return_region=True)
    assert taken == []  # no start yet: the full query
    changed = 0
    for step in range(12):
        scale = (1e-3, 1e-2, 3e-2)[step % 3]
        q = p + scale * rng.standard_normal(p.shape)
        if step == 5:
            q = p.copy()  # back onto the vertices and edges themselves (ties between triangles)
        prev = surface._hints[len(q)].copy()
        fast = surface.closest(q, return_region=True)
        ref = full_query(surface, q)
        for a, b in zip(fast, ref):
            assert np.array_equal(a, b)
        np.testing.assert_allclose(fast[1], brute_distance(surface, q), rtol=0, atol=1e-12)
        changed += int(np.count_nonzero(fast[2] != prev))
    assert sum(taken) > 0.9 * 12 * len(p)  # the fast path served nearly every point
    assert changed > 50  # many points moved to another triangle
    assert np.array_equal(first[2], full_query(surface, p)[2])


def test_points_far_from_their_last_triangle_take_the_full_query():
    rng = np.random.default_rng(2)
    surface = TargetSurface(*creased(6, seed=3))
    p = on_features(surface, rng)
    surface.closest(p)
    far = p.copy()
    far[:20] += [0.0, 0.0, 5.0 * surface.reach]  # beyond reach / 2: not served by the start
    far[20:40] = far[20:40][::-1]  # starts that belong to other points
    served, *_ = surface._closest_near(far, surface._hints[len(far)])
    assert not served[:20].any() and served[40:].all()
    fast = surface.closest(far, return_region=True)
    ref = full_query(surface, far)
    for a, b in zip(fast, ref):
        assert np.array_equal(a, b)
    np.testing.assert_allclose(fast[1], brute_distance(surface, far), rtol=0, atol=1e-12)


def test_starts_are_kept_per_number_of_points():
    surface = TriangleSurface([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], [[0, 1, 2], [1, 3, 2]])
    a = surface.closest([[0.2, 0.2, 1.0]])
    b = surface.closest([[0.9, 0.9, 0.1], [0.1, 0.1, 0.0]])
    assert set(surface._hints) == {1, 2}
    assert surface.closest([[0.2, 0.2, 1.0]])[2].tolist() == a[2].tolist() == [0]
    np.testing.assert_allclose(b[0], [[0.9, 0.9, 0.0], [0.1, 0.1, 0.0]])
    assert b[2].tolist() == [1, 0]


@pytest.mark.parametrize("point", [[0.5, 0.5, 0.3], [1.0, 1.0, 0.0], [0.5, 0.5, 0.0]])
def test_ties_go_to_the_lowest_triangle(point):
    # the diagonal (0.5, 0.5) and the corner (1, 1)... are shared by both triangles
    surface = TriangleSurface([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], [[1, 3, 2], [0, 1, 2]])
    p = np.array([point], float)
    for _ in range(2):  # the full query, then the fast path
        cp, d, face = surface.closest(p)
        assert face.tolist() == [0]
    np.testing.assert_allclose(d, brute_distance(surface, p), atol=1e-15)
