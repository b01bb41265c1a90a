"""The one triangulation of the package: a centroid fan of polygon faces (SI units, m).

The target's faces are triangulated for the FEM by a **centroid fan**: triangles are kept, every
other face (quad or n-gon) gets one extra vertex at the mean of its corners and is split into as
many triangles as it has sides (4 for a quad). This is symmetric (no diagonal direction is
preferred, unlike a split along one diagonal) and keeps the face orientation, so the outward
normal of the pressure load is the target's. The first ``n`` FEM vertices are the target's own
vertices; deviations are measured on those (the added centroids are free FEM nodes only). The
target *surface* used for closest points is the same centroid-fan triangulation of the target.

Every deviation the package reports is a distance to this triangulation of the target
(:class:`~compas_pneuform.discrete.surface.TargetSurface`): in the fit, the materialisation and the
Deviation component alike, and the FEM of the materialisation uses it as its mesh. The one other
scheme, ``"shorter diagonal"`` (quads split along their shorter diagonal, other polygons fanned
from their first vertex, no vertex added), triangulates a rest membrane given to ``simulate``.
"""

from typing import NamedTuple

import numpy as np
import scipy.sparse as sp

from ..errors import InputError

__all__ = ["SCHEME", "SCHEMES", "Triangulation", "triangulate", "face_edges", "face_areas", "face_laplacian", "vertex_laplacian"]

#: The name of the triangulation scheme of the target, as reports give it.
SCHEME = "centroid fan"
#: The schemes :func:`triangulate` knows.
SCHEMES = ("centroid fan", "shorter diagonal")


class Triangulation(NamedTuple):
    """Triangulation of a polygon mesh (see the module docstring).

    Attributes
    ----------
    vertices : ndarray (N, 3)
        The n target vertices followed by one centroid per non-triangular face (m; centroid fan).
    triangles : ndarray of int (T, 3)
    face : ndarray of int (T,)
        Source face of each triangle.
    n_target : int
        Number of target vertices (the first n rows of ``vertices``).
    """

    vertices: np.ndarray
    triangles: np.ndarray
    face: np.ndarray
    n_target: int


def check_faces(faces, n):
    faces = [list(map(int, f)) for f in faces]
    if not faces:
        raise InputError("the mesh has no (loaded) faces")
    for i, f in enumerate(faces):
        if len(f) < 3:
            raise InputError(f"face {i} has fewer than 3 vertices")
        if min(f) < 0 or max(f) >= n:
            raise InputError(f"face {i} refers to a vertex outside 0..{n - 1}")
    return faces


def triangulate(vertices, faces, scheme=SCHEME):
    """Triangulate polygon faces (triangles are kept as they are).

    Parameters
    ----------
    vertices : array_like (n, 3)
        Vertex coordinates (m).
    faces : sequence of sequences of int
        Polygons (any length >= 3), oriented with their outward normal by the right-hand rule.
    scheme : {"centroid fan", "shorter diagonal"}
        See the module docstring.

    Returns
    -------
    Triangulation

    Examples
    --------
    >>> tri = triangulate([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [2, 0, 0]], [[0, 1, 2, 3], [1, 4, 2]])
    >>> tri.vertices.shape, tri.triangles.shape, tri.face.tolist()
    ((6, 3), (5, 3), [0, 0, 0, 0, 1])
    >>> tri.vertices[5].tolist()
    [0.5, 0.5, 0.0]
    """
    V = np.asarray(vertices, dtype=float)
    if V.ndim != 2 or V.shape[1] != 3:
        raise InputError(f"vertices must have shape (n, 3), got {V.shape}")
    if not np.all(np.isfinite(V)):
        bad = int(np.flatnonzero(~np.all(np.isfinite(V), axis=1))[0])
        raise InputError(f"vertex {bad} has a non-finite coordinate")
    n = len(V)
    faces = check_faces(faces, n)
    if scheme not in SCHEMES:
        raise InputError(f"triangulation scheme must be one of {SCHEMES}, got {scheme!r}")
    tris, owner, centres = [], [], []
    for fi, f in enumerate(faces):
        if scheme == "shorter diagonal":
            if len(f) == 4:
                a, b, c, d = f
                split = [[a, b, d], [b, c, d]] if np.linalg.norm(V[b] - V[d]) < np.linalg.norm(V[a] - V[c]) else [[a, b, c], [a, c, d]]
            else:
                split = [[f[0], f[j], f[j + 1]] for j in range(1, len(f) - 1)]
            tris += split
            owner += [fi] * len(split)
            continue
        if len(f) == 3:
            tris.append(f)
            owner.append(fi)
            continue
        c = n + len(centres)
        centres.append(V[f].mean(axis=0))
        for a, b in zip(f, f[1:] + f[:1]):
            tris.append([a, b, c])
            owner.append(fi)
    allv = np.vstack([V] + ([np.array(centres)] if centres else []))
    return Triangulation(allv, np.array(tris, dtype=int).reshape(-1, 3), np.array(owner, dtype=int), n)


def face_edges(faces):
    """Unique undirected edges of the faces and, per face, the indices of its edges."""
    pairs = []
    owner = []
    for fi, f in enumerate(faces):
        for a, b in zip(f, f[1:] + f[:1]):
            pairs.append((min(a, b), max(a, b)))
            owner.append(fi)
    pairs = np.array(pairs, dtype=int)
    edges, inverse = np.unique(pairs, axis=0, return_inverse=True)
    return edges, inverse.ravel(), np.array(owner, dtype=int)


def face_areas(vertices, faces):
    """Area of each polygon face (m^2), as the sum of its centroid-fan triangles.

    Examples
    --------
    >>> face_areas([[0, 0, 0], [2, 0, 0], [2, 1, 0], [0, 1, 0]], [[0, 1, 2, 3]]).tolist()
    [2.0]
    """
    tri = triangulate(vertices, faces)
    X = tri.vertices[tri.triangles]
    a = 0.5 * np.linalg.norm(np.cross(X[:, 1] - X[:, 0], X[:, 2] - X[:, 0]), axis=1)
    return np.bincount(tri.face, weights=a, minlength=len(faces))


def vertex_laplacian(triangles, n):
    """Combinatorial vertex Laplacian (N, N) of a triangle mesh."""
    t = np.asarray(triangles, dtype=int)
    i = np.r_[t[:, 0], t[:, 1], t[:, 2]]
    j = np.r_[t[:, 1], t[:, 2], t[:, 0]]
    A = sp.coo_matrix((np.ones(2 * len(i)), (np.r_[i, j], np.r_[j, i])), shape=(n, n)).tocsr()
    A.data[:] = 1.0
    return (sp.diags(np.asarray(A.sum(axis=1)).ravel()) - A).tocsr()


def face_laplacian(faces):
    """Combinatorial Laplacian of the face adjacency graph (faces sharing an edge).

    (L tau)_f = deg(f) tau_f - sum of tau over the faces next to f; L is symmetric, its rows sum
    to zero, so ||L tau|| vanishes for a uniform thickness.

    Returns
    -------
    scipy.sparse.csr_matrix (F, F)

    Examples
    --------
    >>> L = face_laplacian([[0, 1, 2], [0, 2, 3], [4, 5, 6]])
    >>> L.toarray().tolist()
    [[1.0, -1.0, 0.0], [-1.0, 1.0, 0.0], [0.0, 0.0, 0.0]]
    """
    faces = [list(map(int, f)) for f in faces]
    nf = len(faces)
    _, eid, owner = face_edges(faces)
    order = np.argsort(eid, kind="stable")
    e_sorted, f_sorted = eid[order], owner[order]
    # consecutive entries with the same edge are the faces sharing it (manifold: at most two)
    same = e_sorted[1:] == e_sorted[:-1]
    i, j = f_sorted[:-1][same], f_sorted[1:][same]
    A = sp.coo_matrix((np.ones(2 * len(i)), (np.r_[i, j], np.r_[j, i])), shape=(nf, nf)).tocsr()
    A.data[:] = 1.0
    deg = np.asarray(A.sum(axis=1)).ravel()
    return (sp.diags(deg) - A).tocsr()
