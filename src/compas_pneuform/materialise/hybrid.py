"""Which edges of the fitted network become cables in a hybrid (membrane + cables) materialisation,
and their initial sizes and rest lengths. SI units (m, N, Pa).

Two rules (``settings.materialise``):

* ``edge_cables`` (default true): every *free boundary edge* (an edge on the rim of the target,
  i.e. of one loaded face only, that does not join two supports) becomes a cable, as the free
  edge of every membrane roof. A pressurised membrane's free edge takes the force of a cable,
  which no membrane strip within the thickness bounds can carry.
* ``crease_cables`` (default true): every edge whose fitted force F exceeds what the thickest
  allowed membrane carries over the edge's tributary width at the strain bound,
  ``F > E (upper bound x t0) c_max w``, with ``w`` = (area of the faces beside the edge) / (2 l)
  (the width of :func:`~compas_pneuform.materialise.initial.membrane_forces`) and ``c_max`` the
  upper bound of ``settings.materialise.strain_bounds``; and, when ``crease_angle`` is set
  (degrees; default None: off), every *valley crease* edge: an edge between two faces that fold
  towards the side the pressure pushes to (the faces' normals) by at least that angle (e.g. 20).
  A pressurised membrane bulges: it cannot keep a valley without a line force pulling it in,
  which an arched cable along the valley gives (the restraining cables of restrained pneumatic
  formwork); a smooth surface's fold per edge shrinks with the mesh, a crease's does not.

Either setting may instead be a list of polylines of vertex keys of the target, e.g.
``[[0, 1, 2, 3], [7, 8]]``: each consecutive pair of keys is an edge of the target that becomes
a cable (a pair of keys is a polyline of one edge); ``[]`` or false selects none.

Ties (``settings.materialise.ties``; default ``"auto"``): tension-only cables from membrane
vertices straight down to anchors on the ground (the horizontal plane of the lowest support), as the
restraining cables of restrained pneumatic formwork that pull the membrane towards the floor slab.
A pressurised membrane alone bulges where the target is flatter than the pressure's hoop curve (a
barrel's straight generators carry no load across them, so each section must be a hoop curve); a
tie takes up the difference. ``true`` ties every free vertex higher than :data:`TIE_MIN_HEIGHT`
of the target's rise above the ground, a list of vertex keys ties those; ``"auto"`` materialises
without ties first and again with them when the grouped membrane misses the target after a
converged per-face stage
(:func:`compas_pneuform.workflow.compute.run_pipeline`). Each tie starts as the thinnest cord, just
taut (:data:`TIE_PRESTRAIN`); its rest length is optimised with the membrane.

Each cable's initial cord is the thinnest of :data:`~compas_pneuform.materialise.catalogue.CATALOGUE`
that carries the fitted force within its working load and at a working strain
(``cable_strain``); its initial rest length is the one at which the cable of that EA carries the
fitted force at its target length (:func:`~compas_pneuform.materialise.catalogue.rest_length_for_force`).
"""

from typing import NamedTuple

import numpy as np

from ..discrete.boundary import boundary
from ..discrete.triangulation import face_areas, face_edges
from ..errors import SceneError
from .catalogue import CATALOGUE, required_cord, rest_length_for_force

__all__ = ["CableSelection", "TIE_MIN_HEIGHT", "TIE_PRESTRAIN", "add_ties", "membrane_share", "select_cables",
           "size_cables", "tie_vertices"]

#: A vertex lower than this fraction of the target's rise above the ground gets no tie (``ties: true``).
TIE_MIN_HEIGHT = 0.1
#: Start strain of a tie: just taut, so that its rest length has a gradient.
TIE_PRESTRAIN = 1e-4


class CableSelection(NamedTuple):
    """The cables of a hybrid materialisation.

    Attributes
    ----------
    edges : ndarray of int (m, 2)
        Vertex index pairs of the cables (rows of the fitted network's edges).
    edge_index : ndarray of int (m,)
        Row of each cable in the fitted network's edges.
    kind : list of str
        ``"edge"`` (free boundary), ``"crease"`` (force above the membrane's capacity), ``"given"``
        or ``"tie"`` (a vertex tied to an anchor: its row is ``(i, -1 - j)``, j the anchor).
    forces : ndarray (m,)
        Fitted force of each cable (N).
    lengths : ndarray (m,)
        Length of each cable on the target (m).
    cord : ndarray of int (m,)
        Catalogue index of each cable's cord.
    EA : ndarray (m,)
        Axial stiffness (N).
    rest_lengths : ndarray (m,)
        Rest length at which the cable carries its fitted force on the target (m).
    anchors : ndarray (k, 3) or None
        The ties' anchors (m); their rows have ``edge_index`` -1 and fitted force 0.
    """

    edges: np.ndarray
    edge_index: np.ndarray
    kind: list
    forces: np.ndarray
    lengths: np.ndarray
    cord: np.ndarray
    EA: np.ndarray
    rest_lengths: np.ndarray
    anchors: np.ndarray = None

    @property
    def edge_rows(self):
        """Mask of the cables on edges of the network (all but the ties)."""
        return np.asarray(self.edge_index) >= 0


def tributary_widths(vertices, faces, edges):
    """Width carried by each edge (m): (area of its adjacent faces) / (2 l)."""
    fe, eid, owner = face_edges([list(f) for f in faces])
    area = face_areas(vertices, faces)
    width_of = {}
    l = np.linalg.norm(vertices[fe[:, 1]] - vertices[fe[:, 0]], axis=1)
    trib = np.bincount(eid, weights=area[owner], minlength=len(fe)) / (2.0 * l)
    for (a, b), w in zip(fe, trib):
        width_of[(int(a), int(b))] = float(w)
    return np.array([width_of.get((min(u, v), max(u, v)), 0.0) for u, v in np.asarray(edges, int)])


def free_boundary_edges(faces, edges, fixed):
    """Mask of the edges on the rim of the loaded faces that do not join two supports."""
    rim = {(int(a), int(b)) for a, b in boundary(faces)[0]}
    fixed = set(int(i) for i in np.asarray(fixed).ravel())
    return np.array([(min(u, v), max(u, v)) in rim and not (u in fixed and v in fixed) for u, v in np.asarray(edges, int)],
                    dtype=bool)


def face_normals(vertices, faces):
    """Unit normal (Newell's method) and centroid of each polygon face."""
    V = np.asarray(vertices, dtype=float)
    normals, centroids = np.zeros((len(faces), 3)), np.zeros((len(faces), 3))
    for i, f in enumerate(faces):
        P = V[list(f)]
        normals[i] = np.cross(P, np.roll(P, -1, axis=0)).sum(axis=0)
        centroids[i] = P.mean(axis=0)
    return normals / np.linalg.norm(normals, axis=1)[:, None], centroids


def valley_edges(vertices, faces, edges, fixed, angle):
    """Mask of the edges between two faces folding towards their normals by at least ``angle``
    degrees (valley creases on the pressure side), except edges joining two supports.

    Examples
    --------
    >>> V = [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [2, 0, 1], [2, 1, 1]]
    >>> valley_edges(V, [[0, 1, 2, 3], [1, 4, 5, 2]], [[1, 2], [0, 1]], [], 30.0).tolist()
    [True, False]
    """
    fe, eid, owner = face_edges([list(f) for f in faces])
    n, c = face_normals(vertices, faces)
    count = np.bincount(eid, minlength=len(fe))
    first = np.full(len(fe), -1)
    second = np.full(len(fe), -1)
    for e, f in zip(eid, owner):
        if first[e] < 0:
            first[e] = f
        else:
            second[e] = f
    inner = np.flatnonzero((count == 2) & (second >= 0))
    a, b = first[inner], second[inner]
    fold = np.degrees(np.arccos(np.clip(np.einsum("ij,ij->i", n[a], n[b]), -1.0, 1.0)))
    d = c[b] - c[a]
    valley = (np.einsum("ij,ij->i", d, n[a]) > 0) & (np.einsum("ij,ij->i", -d, n[b]) > 0) & (fold >= angle)
    found = {(int(u), int(v)) for (u, v) in fe[inner[valley]]}
    fixed = set(int(i) for i in np.asarray(fixed).ravel())
    return np.array([(min(u, v), max(u, v)) in found and not (u in fixed and v in fixed)
                     for u, v in np.asarray(edges, int)], dtype=bool).reshape(-1)


def given_edges(value, name, edges, keys):
    """Mask of the edges named by polylines of vertex keys (see the module docstring)."""
    index = {key: i for i, key in enumerate(keys)}
    row = {(min(int(u), int(v)), max(int(u), int(v))): j for j, (u, v) in enumerate(np.asarray(edges, int))}
    mask = np.zeros(len(edges), dtype=bool)
    if not isinstance(value, (list, tuple)):
        raise SceneError("{}: expected true, false or a list of polylines of vertex keys, got {!r}".format(name, value))
    for line in value:
        if not isinstance(line, (list, tuple)) or len(line) < 2:
            raise SceneError("{}: each polyline must list at least two vertex keys, got {!r}".format(name, line))
        for a, b in zip(line[:-1], line[1:]):
            for k in (a, b):
                if k not in index:
                    raise SceneError("{}: vertex key {!r} is not a vertex of the target".format(name, k))
            e = (min(index[a], index[b]), max(index[a], index[b]))
            if e not in row:
                raise SceneError("{}: vertices {!r} and {!r} are not joined by an edge of the target".format(name, a, b))
            mask[row[e]] = True
    return mask


def select_cables(*, vertices, faces, edges, forces, fixed, keys, E, thickness_max, strain_max, edge_cables=True,
                  crease_cables=True, crease_angle=None):
    """Edges of the fitted network that become cables (see the module docstring).

    Parameters
    ----------
    vertices : array_like (n, 3)
        Target vertices (m).
    faces : list of lists of int
    edges : array_like of int (m, 2)
    forces : array_like (m,)
        Fitted edge forces (N).
    fixed : array_like of int
        Supported vertices.
    keys : list
        Vertex key of each row of ``vertices`` (for the lists of keys).
    E : float
        Young's modulus of the membrane (Pa).
    thickness_max : float
        Thickest allowed membrane (m): upper thickness bound x t0.
    strain_max : float
        Upper bound of the membrane strain c.
    edge_cables, crease_cables : bool or list of lists of keys
    crease_angle : float, optional
        Fold (degrees) from which a valley edge is a crease (with ``crease_cables`` true); None: no
        valley rule.

    Returns
    -------
    (ndarray of int, list of str)
        Rows of ``edges`` that become cables, and the kind of each.
    """
    V = np.asarray(vertices, dtype=float)
    F = np.asarray(forces, dtype=float).ravel()
    kinds = {}
    if isinstance(edge_cables, bool):
        edge = free_boundary_edges(faces, edges, fixed) if edge_cables else np.zeros(len(F), bool)
    else:
        edge = given_edges(edge_cables, "settings.materialise.edge_cables", edges, keys)
    if isinstance(crease_cables, bool):
        capacity = float(E) * float(thickness_max) * float(strain_max) * tributary_widths(V, faces, edges)
        crease = F > capacity if crease_cables else np.zeros(len(F), bool)
        if crease_cables and crease_angle is not None:
            crease |= valley_edges(V, faces, edges, fixed, float(crease_angle))
    else:
        crease = given_edges(crease_cables, "settings.materialise.crease_cables", edges, keys)
    for j in np.flatnonzero(crease):
        kinds[int(j)] = "crease" if isinstance(crease_cables, bool) else "given"
    for j in np.flatnonzero(edge):
        kinds[int(j)] = "edge" if isinstance(edge_cables, bool) else "given"
    rows = np.array(sorted(kinds), dtype=int)
    return rows, [kinds[int(j)] for j in rows]


def size_cables(rows, kind, *, vertices, edges, forces, strain=0.005, safety_factor=2.5, catalogue=CATALOGUE):
    """The initial cords and rest lengths of the selected cables (see the module docstring).

    A cable with no fitted tension takes the thinnest cord and the rest length of its target length.

    Returns
    -------
    CableSelection
    """
    V = np.asarray(vertices, dtype=float)
    E = np.asarray(edges, dtype=int)[rows].reshape(-1, 2)
    F = np.maximum(np.asarray(forces, dtype=float).ravel()[rows], 0.0)
    L = np.linalg.norm(V[E[:, 1]] - V[E[:, 0]], axis=1)
    cord = np.array([required_cord(f, strain=strain, safety_factor=safety_factor, catalogue=catalogue) for f in F],
                    dtype=int)
    EA = np.array([catalogue[i].EA for i in cord])
    l0 = rest_length_for_force(L, F, EA) if len(F) else np.zeros(0)
    return CableSelection(E, np.asarray(rows, int), list(kind), F, L, cord, EA, l0)


def tie_vertices(vertices, fixed, keys, ties):
    """Rows of ``vertices`` to tie (see the module docstring) and the ground level (m).

    Parameters
    ----------
    vertices : array_like (n, 3)
        Target vertices (m).
    fixed : array_like of int
        Supported vertices.
    keys : list
        Vertex key of each row (for a list of keys).
    ties : bool or list of keys

    Returns
    -------
    (ndarray of int, float)
    """
    V = np.asarray(vertices, dtype=float)
    fixed = np.unique(np.asarray(fixed, dtype=int))
    ground = float(V[fixed, 2].min())
    if isinstance(ties, (list, tuple)):
        index = {key: i for i, key in enumerate(keys)}
        rows = []
        for k in ties:
            if k not in index:
                raise SceneError("settings.materialise.ties: vertex key {!r} is not a vertex of the target".format(k))
            if index[k] in set(fixed.tolist()):
                raise SceneError("settings.materialise.ties: vertex {!r} is a support".format(k))
            if V[index[k], 2] <= ground:
                raise SceneError("settings.materialise.ties: vertex {!r} is not above the ground (z = {:g} m, the "
                                 "lowest support)".format(k, ground))
            rows.append(index[k])
        return np.unique(np.array(rows, dtype=int)), ground
    if not ties:
        return np.zeros(0, dtype=int), ground
    free = np.setdiff1d(np.arange(len(V)), fixed)
    rise = float(V[:, 2].max()) - ground
    return free[V[free, 2] - ground > TIE_MIN_HEIGHT * rise], ground


def add_ties(selection, rows, ground, *, vertices, catalogue=CATALOGUE, prestrain=TIE_PRESTRAIN):
    """``selection`` (a :class:`CableSelection` or None) with a tie from each of ``rows`` of
    ``vertices`` straight down to an anchor at height ``ground`` (m): the thinnest cord, rest length
    ``l / (1 + prestrain)``."""
    V = np.asarray(vertices, dtype=float)
    rows = np.asarray(rows, dtype=int)
    anchors = V[rows].copy()
    anchors[:, 2] = ground
    L = V[rows, 2] - ground
    k = len(rows)
    ties = CableSelection(np.stack([rows, -1 - np.arange(k)], axis=1), np.full(k, -1), ["tie"] * k, np.zeros(k), L,
                          np.zeros(k, dtype=int), np.full(k, catalogue[0].EA), L / (1.0 + prestrain), anchors)
    if selection is None or not len(selection.edges):
        return ties
    return CableSelection(*(np.concatenate([np.asarray(a), np.asarray(b)]) if not isinstance(a, list) else a + b
                            for a, b in zip(selection[:-1], ties[:-1])), anchors)


def membrane_share(*, vertices, faces, edges, forces, rows):
    """Edge forces for the membrane's initial thickness (eqs 15-17) when ``rows`` are cables (N).

    A cable carries its edge's fitted force, so the membrane beside it is sized as the rest of the
    membrane: each cable edge takes the median membrane force per width of the other edges
    (F / w, w the tributary width) times its own width.
    """
    F = np.asarray(forces, dtype=float).copy()
    if not len(rows):
        return F
    w = tributary_widths(np.asarray(vertices, dtype=float), faces, edges)
    rows = np.asarray(rows, dtype=int)
    rows = rows[rows >= 0]  # ties are on no edge
    other = np.ones(len(F), dtype=bool)
    other[rows] = False
    n = F[other & (w > 0)] / w[other & (w > 0)]
    F[rows] = float(np.median(n[n > 0])) * w[rows]
    return F
