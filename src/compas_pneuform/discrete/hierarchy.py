"""Quad subdivision hierarchies: a mesh recognised as a coarser mesh subdivided once, and the
linear maps between the two.

The "quad" scheme (``compas.datastructures.Mesh.subdivided("quad")``, the study's resolution
sweep) puts a vertex at each edge midpoint and at each face centroid and splits a face of d sides
into d quads. Each fine quad then reads, in its own cyclic order, *coarse vertex, edge midpoint,
face centre, edge midpoint*: a labelling of the fine vertices with these three kinds that every
face agrees with is what :func:`coarsen` looks for. Vertex positions play no part in the
recognition; :attr:`Coarsening.prolongation` gives the positions linear subdivision would put the
fine vertices at, so that a caller can check them.
"""

from collections import deque
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

__all__ = ["Coarsening", "coarsen"]

COARSE, MIDPOINT, CENTRE = 0, 1, 2
PATTERN = (COARSE, MIDPOINT, CENTRE, MIDPOINT)  # the cyclic order of a fine quad


@dataclass
class Coarsening:
    """A fine quad mesh as the subdivision of a coarse one.

    Attributes
    ----------
    vertices : ndarray (nc,) int
        Fine index of each coarse vertex (coarse vertex i is fine vertex ``vertices[i]``).
    faces : list of list of int
        Coarse faces over coarse vertex indices, oriented as the fine faces.
    parent : ndarray (Ff,) int
        Coarse face of each fine face.
    kind : ndarray (nf,) int
        0 coarse vertex, 1 edge midpoint, 2 face centre, per fine vertex.
    ends : ndarray (nf, 2) int
        The two coarse vertices (coarse indices) of each edge midpoint; -1 for the other kinds.
    centre_of : ndarray (nf,) int
        The coarse face of each face centre; -1 for the other kinds.
    prolongation : scipy.sparse.csr_matrix (nf, nc)
        Linear subdivision: fine vertex = its coarse vertex, the mean of its edge's two ends, or
        the centroid (mean of the corners) of its face.
    """

    vertices: np.ndarray
    faces: list
    parent: np.ndarray
    kind: np.ndarray
    ends: np.ndarray
    centre_of: np.ndarray
    prolongation: sp.csr_matrix

    def coarse_edge(self, a, b):
        """The coarse edge (pair of coarse indices, sorted) a fine edge between a coarse vertex and an
        edge midpoint lies on, or None for an edge from a midpoint to a face centre."""
        ka, kb = self.kind[a], self.kind[b]
        if {ka, kb} != {COARSE, MIDPOINT}:
            return None
        m = a if ka == MIDPOINT else b
        return tuple(sorted(int(e) for e in self.ends[m]))


def _labels(faces, start, seed, twin, kind):
    """Propagate the labels of one component from face ``start`` with its coarse corner at
    position ``seed``; the labelled faces, or None on a contradiction."""
    def assign(fi, offset):
        for j, v in enumerate(faces[fi]):
            label = PATTERN[(j - offset) % 4]
            if kind[v] == -1:
                kind[v] = label
            elif kind[v] != label:
                return False
        return True

    if not assign(start, seed):
        return None
    seen, queue = {start}, deque([start])
    while queue:
        fi = queue.popleft()
        f = faces[fi]
        for j in range(4):
            a, b = f[j], f[(j + 1) % 4]
            gi = twin.get((b, a))
            if gi is None or gi in seen:
                continue
            g = faces[gi]
            if (kind[a] == MIDPOINT) == (kind[b] == MIDPOINT):
                return None
            v = a if kind[a] != MIDPOINT else b
            i = g.index(v)
            offset = i if kind[v] == COARSE else (i + 2) % 4  # the position of g's coarse corner
            if not assign(gi, offset):
                return None
            seen.add(gi)
            queue.append(gi)
    return seen


def coarsen(faces, n):
    """The coarse mesh whose quad subdivision ``faces`` is, or None.

    Parameters
    ----------
    faces : sequence of sequence of int
        Fine faces over vertex indices 0..n-1 (consistently oriented).
    n : int
        Number of fine vertices.

    Returns
    -------
    :class:`Coarsening` or None
        None when the faces are not all quads or no labelling fits them (then the mesh is not a
        quad subdivision of any mesh).

    Examples
    --------
    >>> from compas.datastructures import Mesh
    >>> coarse = Mesh.from_vertices_and_faces([[0, 0, 0], [2, 0, 0], [2, 1, 0], [0, 1, 0], [3, 0.5, 0]],
    ...                                       [[0, 1, 2, 3], [1, 4, 2]])
    >>> fine = coarse.subdivided("quad")
    >>> keys = list(fine.vertices())
    >>> index = {k: i for i, k in enumerate(keys)}
    >>> c = coarsen([[index[v] for v in fine.face_vertices(f)] for f in fine.faces()], len(keys))
    >>> len(c.vertices), [len(f) for f in c.faces]
    (5, [4, 3])
    """
    faces = [[int(v) for v in f] for f in faces]
    if not faces or any(len(f) != 4 or len(set(f)) != 4 for f in faces):
        return None
    twin = {}
    for fi, f in enumerate(faces):
        for j in range(4):
            key = (f[j], f[(j + 1) % 4])
            if key in twin:  # not an oriented manifold
                return None
            twin[key] = fi
    boundary = {v for (a, b) in twin if (b, a) not in twin for v in (a, b)}
    kind = np.full(n, -1, dtype=int)
    done = np.zeros(len(faces), dtype=bool)
    for start in range(len(faces)):
        if done[start]:
            continue
        for seed in range(4):
            trial = kind.copy()
            seen = _labels(faces, start, seed, twin, trial)
            if seen is None or any(trial[v] == CENTRE for v in boundary if trial[v] != -1):
                continue
            kind = trial
            done[list(seen)] = True
            break
        else:
            return None
    if np.any(kind[np.unique([v for f in faces for v in f])] == -1):
        return None
    return _coarse_mesh(faces, n, kind)


def _coarse_mesh(faces, n, kind):
    """The coarse faces and the maps, or None if the labelled mesh is not a subdivision."""
    coarse = np.flatnonzero(kind == COARSE)
    cindex = np.full(n, -1, dtype=int)
    cindex[coarse] = np.arange(len(coarse))
    ends = [set() for _ in range(n)]
    around = [[] for _ in range(n)]  # fine faces around each face centre
    for fi, f in enumerate(faces):
        j = [kind[v] for v in f].index(COARSE)
        c, ea, ctr, eb = (f[(j + k) % 4] for k in range(4))
        if kind[ctr] != CENTRE:
            return None
        ends[ea].add(c)
        ends[eb].add(c)
        around[ctr].append((c, ea))
    end_pairs = np.full((n, 2), -1, dtype=int)
    for v in np.flatnonzero(kind == MIDPOINT):
        if len(ends[v]) != 2:
            return None
        end_pairs[v] = sorted(cindex[u] for u in ends[v])
    pairs = [tuple(p) for p in end_pairs[kind == MIDPOINT]]
    if len(set(pairs)) != len(pairs):  # two midpoints of one coarse edge
        return None
    cfaces, parent, centre_of = [], np.full(len(faces), -1, dtype=int), np.full(n, -1, dtype=int)
    face_of_corner = {}
    for fi, f in enumerate(faces):
        j = [kind[v] for v in f].index(COARSE)
        face_of_corner[(f[j], f[(j + 2) % 4])] = fi
    for ctr in np.flatnonzero(kind == CENTRE):
        succ = {}
        for c, ea in around[ctr]:
            other = ends[ea] - {c}
            if len(other) != 1:
                return None
            succ[c] = other.pop()
        first = around[ctr][0][0]
        cycle, c = [first], succ.get(first)
        while c is not None and c != first and len(cycle) <= len(succ):
            cycle.append(c)
            c = succ.get(c)
        if c != first or len(cycle) != len(succ) or len(cycle) < 3:
            return None
        k = len(cfaces)
        cfaces.append([int(cindex[c]) for c in cycle])
        centre_of[ctr] = k
        for c in cycle:
            parent[face_of_corner[(c, ctr)]] = k
    if np.any(parent < 0):
        return None
    rows, cols, vals = [], [], []
    for v in range(n):
        if kind[v] == COARSE:
            cols_v, vals_v = [cindex[v]], [1.0]
        elif kind[v] == MIDPOINT:
            cols_v, vals_v = list(end_pairs[v]), [0.5, 0.5]
        elif kind[v] == CENTRE:
            cols_v = cfaces[centre_of[v]]
            vals_v = [1.0 / len(cols_v)] * len(cols_v)
        else:  # on no face
            continue
        rows += [v] * len(cols_v)
        cols += cols_v
        vals += vals_v
    prolongation = sp.csr_matrix((vals, (rows, cols)), shape=(n, len(coarse)))
    return Coarsening(vertices=coarse, faces=cfaces, parent=parent, kind=kind, ends=end_pairs,
                      centre_of=centre_of, prolongation=prolongation)
