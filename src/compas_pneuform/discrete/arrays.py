"""The one bridge between COMPAS meshes and the arrays of the numerics (SI units, m)."""

import numpy as np
from scipy.spatial import ConvexHull
from scipy.spatial import QhullError

__all__ = ["mesh_arrays", "span", "SPAN_DEFINITION"]

#: What :func:`span` measures, as reports give it.
SPAN_DEFINITION = "largest plan (xy) distance between two support vertices"


def mesh_arrays(mesh):
    """Index arrays of a mesh for the numerics.

    Returns
    -------
    keys : list of int
        Vertex keys; row i of ``vertices`` is vertex ``keys[i]``.
    vertices : (n, 3) float array, m
    edges : (m, 2) int array
        Edges of the faces (each once), as vertex indices.
    faces : list of list of int
        Face vertex indices in the order of ``mesh.faces()``.
    """
    keys = list(mesh.vertices())
    index = {key: i for i, key in enumerate(keys)}
    vertices = np.array([mesh.vertex_coordinates(key) for key in keys], dtype=float)
    edges = np.array([[index[u], index[v]] for u, v in mesh.edges()], dtype=int).reshape(-1, 2)
    faces = [[index[v] for v in mesh.face_vertices(f)] for f in mesh.faces()]
    return keys, vertices, edges, faces


def span(points):
    """The span of a structure: the largest plan (xy) distance between two of its support points, m.

    Examples
    --------
    >>> span([[0, 0, 0], [3, 0, 1], [3, 4, 0]])
    5.0
    """
    xy = np.asarray(points, dtype=float).reshape(-1, 3)[:, :2]
    if len(xy) < 2:
        return 0.0
    try:
        xy = xy[ConvexHull(xy).vertices]
    except (QhullError, ValueError):  # collinear or too few points: use them all
        pass
    d = np.linalg.norm(xy[:, None, :] - xy[None, :, :], axis=-1)
    return float(d.max())
