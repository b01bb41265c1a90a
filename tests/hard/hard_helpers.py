"""Geometry builders and independent checks shared by the hard-case tests (SI units)."""

import numpy as np
from compas.datastructures import Mesh


def grid(nx, ny, dx=1.0, dy=None, z=None):
    """A plan grid of nx x ny quads (vertices row-major), normals +z; ``z(x, y)`` lifts it."""
    dy = dx if dy is None else dy
    V = np.array([[i * dx, j * dy, 0.0] for j in range(ny + 1) for i in range(nx + 1)])
    if z is not None:
        V[:, 2] = z(V[:, 0], V[:, 1])
    k = lambda i, j: j * (nx + 1) + i  # noqa: E731
    F = [[k(i, j), k(i + 1, j), k(i + 1, j + 1), k(i, j + 1)] for j in range(ny) for i in range(nx)]
    return V, F


def edges_of(faces):
    E = set()
    for f in faces:
        for u, v in zip(f, f[1:] + f[:1]):
            E.add((min(u, v), max(u, v)))
    return np.array(sorted(E))


def boundary_of(faces):
    count = {}
    for f in faces:
        for u, v in zip(f, f[1:] + f[:1]):
            count[(min(u, v), max(u, v))] = count.get((min(u, v), max(u, v)), 0) + 1
    return np.array(sorted({w for e, c in count.items() if c == 1 for w in e}))


def mesh_of(V, F, supports=()):
    mesh = Mesh.from_vertices_and_faces(np.asarray(V).tolist(), F)
    for k in supports:
        mesh.vertex_attribute(int(k), "is_support", True)
    return mesh


def disk_grid(k, a=1.0):
    """A square grid of spacing a/k over the disk of radius a; vertices with r >= a fixed."""
    h, m = a / k, k + 1
    ij = [(i, j) for j in range(-m, m + 1) for i in range(-m, m + 1)]
    idx = {p: n for n, p in enumerate(ij)}
    V = np.array([[i * h, j * h, 0.0] for i, j in ij])
    F = [[idx[(i, j)], idx[(i + 1, j)], idx[(i + 1, j + 1)], idx[(i, j + 1)]] for j in range(-m, m) for i in range(-m, m)]
    fixed = np.flatnonzero(np.hypot(V[:, 0], V[:, 1]) > a - 1e-9)
    return V, edges_of(F), fixed, F


def vector_areas(x, faces):
    """N = 1/2 sum v_i x v_(i+1) per face (an independent implementation for the checks)."""
    return np.array([0.5 * np.cross(x[f], np.roll(x[f], -1, axis=0)).sum(axis=0) for f in faces])


def fdm_residual(x, edges, q, faces, pressure=0.0, area_load=0.0, point_loads=None):
    """Free-body residual of a force density network, written independently of the package (N)."""
    r = np.zeros_like(x)
    d = q[:, None] * (x[edges[:, 0]] - x[edges[:, 1]])
    np.add.at(r, edges[:, 0], d)
    np.add.at(r, edges[:, 1], -d)
    N = vector_areas(x, faces) if len(faces) else np.zeros((0, 3))
    for f, n in zip(faces, N):
        load = pressure * n - area_load * np.linalg.norm(n) * np.array([0, 0, 1.0])
        r[f] -= load / len(f)
    if point_loads is not None:
        r -= point_loads
    return r


def octant(k, R=1.0):
    """One eighth of a sphere of radius R (outward normals) and its symmetry-plane dof mask."""
    A, B, C = np.eye(3)
    idx, V = {}, []
    for i in range(k + 1):
        for j in range(k + 1 - i):
            p = (i * A + j * B + (k - i - j) * C) / k
            idx[(i, j)] = len(V)
            V.append(R * p / np.linalg.norm(p))
    T = []
    for i in range(k):
        for j in range(k - i):
            T.append([idx[(i, j)], idx[(i + 1, j)], idx[(i, j + 1)]])
            if j < k - i - 1:
                T.append([idx[(i + 1, j)], idx[(i + 1, j + 1)], idx[(i, j + 1)]])
    V, T = np.array(V), np.array(T)
    n = np.cross(V[T[:, 1]] - V[T[:, 0]], V[T[:, 2]] - V[T[:, 0]])
    flip = np.einsum("ij,ij->i", n, V[T].mean(axis=1)) < 0
    T[flip] = T[flip][:, ::-1]
    return V, T, np.abs(V) < 1e-12


def flat_disc(nr, a=1.0):
    """A flat triangulated disc of radius a (rings of 6i points), normals +z, and its rim."""
    from scipy.spatial import Delaunay

    pts = [[0.0, 0.0]]
    for i in range(1, nr + 1):
        th = np.arange(6 * i) * 2 * np.pi / (6 * i) + (i % 2) * np.pi / (6 * i)
        pts += list(np.c_[a * i / nr * np.cos(th), a * i / nr * np.sin(th)])
    pts = np.array(pts)
    T = Delaunay(pts).simplices
    V = np.c_[pts, np.zeros(len(pts))]
    down = np.cross(V[T[:, 1]] - V[T[:, 0]], V[T[:, 2]] - V[T[:, 0]])[:, 2] < 0
    T[down] = T[down][:, ::-1]
    return V, T, np.flatnonzero(np.hypot(pts[:, 0], pts[:, 1]) > a - 1e-9)
