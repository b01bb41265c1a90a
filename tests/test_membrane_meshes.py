"""Mesh generators for the membrane tests (disc, sphere octant, open cylinder), and their checks."""

import numpy as np
from scipy.spatial import Delaunay


def disc(a, rings):
    """Flat disc of radius a in z=0 by rings (6 i points on ring i); triangles with normal +z."""
    pts = [[0.0, 0.0]]
    for i in range(1, rings + 1):
        m = 6 * i
        t = 2 * np.pi * np.arange(m) / m + (np.pi / m if i % 2 else 0.0)
        pts += list(np.c_[a * i / rings * np.cos(t), a * i / rings * np.sin(t)])
    pts = np.array(pts)
    tri = Delaunay(pts).simplices.copy()
    p = pts[tri]
    cross = (p[:, 1, 0] - p[:, 0, 0]) * (p[:, 2, 1] - p[:, 0, 1]) - (p[:, 1, 1] - p[:, 0, 1]) * (p[:, 2, 0] - p[:, 0, 0])
    tri[cross < 0] = tri[cross < 0][:, [0, 2, 1]]
    rim = np.where(np.hypot(pts[:, 0], pts[:, 1]) > a * (1 - 1e-9))[0]
    return np.c_[pts, np.zeros(len(pts))], tri, rim


def sphere_octant(R, n):
    """Octant x, y, z >= 0 of a sphere of radius R: the face x+y+z=1 split n x n, projected."""
    index, verts = {}, []
    for i in range(n + 1):
        for j in range(n + 1 - i):
            k = n - i - j
            index[i, j] = len(verts)
            v = np.array([i, j, k], float) / n
            verts.append(R * v / np.linalg.norm(v))
    tris = []
    for i in range(n):
        for j in range(n - i):
            tris.append([index[i, j], index[i + 1, j], index[i, j + 1]])
            if j < n - i - 1:
                tris.append([index[i + 1, j], index[i + 1, j + 1], index[i, j + 1]])
    V, T = np.array(verts), np.array(tris)
    c = np.cross(V[T[:, 1]] - V[T[:, 0]], V[T[:, 2]] - V[T[:, 0]])
    T[np.einsum("ij,ij->i", c, V[T].mean(axis=1)) < 0] = T[np.einsum("ij,ij->i", c, V[T].mean(axis=1)) < 0][:, [0, 2, 1]]
    return V, T


def cylinder(R, length, m, k):
    """Open cylinder around z, m points per ring, k + 1 rings; outward normals; end rings."""
    t = 2 * np.pi * np.arange(m) / m
    z = np.linspace(0.0, length, k + 1)
    V = np.array([[R * np.cos(a + (np.pi / m) * (j % 2)), R * np.sin(a + (np.pi / m) * (j % 2)), zz] for j, zz in enumerate(z) for a in t])
    T = []
    for j in range(k):
        for i in range(m):
            a, b = j * m + i, j * m + (i + 1) % m
            c, d = a + m, b + m
            if j % 2 == 0:
                T += [[a, b, c], [b, d, c]]
            else:
                T += [[a, b, d], [a, d, c]]
    T = np.array(T)
    nrm = np.cross(V[T[:, 1]] - V[T[:, 0]], V[T[:, 2]] - V[T[:, 0]])
    out = V[T].mean(axis=1) * [1, 1, 0]
    flip = np.einsum("ij,ij->i", nrm, out) < 0
    T[flip] = T[flip][:, [0, 2, 1]]
    ends = np.where((np.abs(V[:, 2]) < 1e-12) | (np.abs(V[:, 2] - length) < 1e-12))[0]
    return V, T, ends


def _areas(V, T):
    return 0.5 * np.linalg.norm(np.cross(V[T[:, 1]] - V[T[:, 0]], V[T[:, 2]] - V[T[:, 0]]), axis=1)


def test_generators_cover_the_exact_areas():
    V, T, rim = disc(1.0, 12)
    assert abs(_areas(V, T).sum() - np.pi) < 0.02 and len(rim) == 72
    V, T = sphere_octant(1.0, 16)
    assert abs(_areas(V, T).sum() - np.pi / 2) < 0.01
    V, T, ends = cylinder(1.0, 2.0, 32, 8)
    assert abs(_areas(V, T).sum() - 4 * np.pi) < 0.05 and len(ends) == 64
