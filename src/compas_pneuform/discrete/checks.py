"""Mesh checks at the boundary: what a CAD mesh must satisfy before the numerics see it.

Every check names what is wrong (which vertex, which face, by the file's keys) and what to change.
Lengths in m. Used by :mod:`compas_pneuform.io` for every mesh it reads (so also for the meshes of
a scene) and by :mod:`compas_pneuform.api`.

* non-finite coordinates (NaN, inf);
* faces with fewer than 3 vertices, repeated or missing vertices;
* near-zero-area faces: ``2 |N| / L^2 < area_tol`` with ``N`` the vector area and ``L`` the
  longest edge of the face (for a triangle this is its height over its longest edge); slivers
  above the threshold are accepted (see :func:`face_quality`);
* duplicate vertices: two vertices of the faces closer than ``duplicate_tol`` times the diagonal
  of the bounding box (an unwelded seam: the membrane would open there under pressure);
* non-manifold edges (more than two faces) and non-manifold vertices (two fans of faces
  touching at one vertex);
* inconsistent orientation: neighbouring faces that traverse their shared edge in the same
  direction. :func:`orient_faces` finds the smallest set of faces to flip per connected
  component; a non-orientable mesh (a Moebius strip) is refused.

Openings (RhinoVAULT faces with ``_is_loaded: false``) are dropped by the readers before these
checks; their vertices stay (they are fixed by :func:`compas_pneuform.api.fit`).
"""

from collections import deque

import numpy as np
from scipy.spatial import cKDTree

from ..errors import InputError

__all__ = ["AREA_TOL", "DUPLICATE_TOL", "face_quality", "orient_faces", "check_mesh"]

#: Faces with 2 |vector area| / (longest edge)^2 below this are refused as near-zero-area.
AREA_TOL = 1e-6
#: Largest accepted coordinate magnitude, m (larger values overflow squared distances).
MAX_COORDINATE = 1e9
#: Vertices closer than this fraction of the bounding-box diagonal are duplicates.
DUPLICATE_TOL = 1e-9


def face_quality(vertices, faces):
    """Shape quality of polygon faces: ``2 |N| / L^2`` (``N`` vector area, ``L`` longest edge).

    0.5 for a right isosceles triangle, 0.87 for an equilateral one, 2.0 for a square; a
    sliver of height ``h`` over its longest edge ``L`` has ``h / L``; 0 for a degenerate face.

    Parameters
    ----------
    vertices : (n, 3) float array, m
    faces : list of list of int

    Returns
    -------
    (f,) float array

    Examples
    --------
    >>> import numpy as np
    >>> v = np.array([[0, 0, 0], [1, 0, 0], [0.5, 1e-3, 0], [0, 1, 0]], float)
    >>> face_quality(v, [[0, 1, 2], [0, 1, 3]]).round(6).tolist()
    [0.001, 0.5]
    """
    x = np.asarray(vertices, dtype=float)
    out = np.empty(len(faces))
    for i, face in enumerate(faces):  # not a hot path: once per mesh read
        p = x[face]
        q = np.roll(p, -1, axis=0)
        n = 0.5 * np.cross(p, q).sum(axis=0)
        longest = float(np.max(np.linalg.norm(q - p, axis=1)))
        out[i] = 2.0 * float(np.linalg.norm(n)) / longest ** 2 if longest > 0 else 0.0
    return out


def _edge_users(faces):
    users = {}
    for f, face in enumerate(faces):
        for u, v in zip(face, face[1:] + face[:1]):
            users.setdefault((min(u, v), max(u, v)), []).append((f, (u, v)))
    return users


def orient_faces(faces, *, face_keys=None, source="mesh"):
    """Faces to flip so that every pair of neighbours traverses their shared edge oppositely.

    Per connected component (through manifold edges) the smaller of the two consistent
    orientations' flip sets is returned (ties: keep the orientation of the first face).

    Parameters
    ----------
    faces : list of list of int
    face_keys : list, optional
        Names of the faces in error messages (default: their indices).
    source : str
        Named in error messages.

    Returns
    -------
    list of int
        Indices (into ``faces``) of the faces to reverse; empty when consistent.

    Raises
    ------
    InputError
        If the mesh is not orientable.

    Examples
    --------
    >>> orient_faces([[0, 1, 2], [1, 2, 3], [2, 3, 4]])
    [1]
    """
    keys = list(range(len(faces))) if face_keys is None else list(face_keys)
    neighbours = [[] for _ in faces]
    for users in _edge_users(faces).values():
        if len(users) == 2:
            (f, e), (g, d) = users
            neighbours[f].append((g, e == d))  # True: the pair needs opposite flip states
            neighbours[g].append((f, e == d))
    state = [None] * len(faces)
    flips = []
    for seed in range(len(faces)):
        if state[seed] is not None:
            continue
        state[seed] = False
        component = [seed]
        queue = deque([seed])
        while queue:
            f = queue.popleft()
            for g, differ in neighbours[f]:
                want = state[f] != differ
                if state[g] is None:
                    state[g] = want
                    component.append(g)
                    queue.append(g)
                elif state[g] != want:
                    raise InputError("{}: the mesh is not orientable (faces {} and {} cannot both face the same side); "
                                     "cut it or remesh it".format(source, keys[f], keys[g]))
        flipped = [f for f in component if state[f]]
        kept = [f for f in component if not state[f]]
        flips += flipped if len(flipped) <= len(kept) else kept
    return sorted(flips)


def check_mesh(vertices, faces, *, vertex_keys=None, face_keys=None, source="mesh", area_tol=AREA_TOL,
               duplicate_tol=DUPLICATE_TOL):
    """Check a polygon mesh for the numerics; raise :class:`InputError` naming the first problem.

    Parameters
    ----------
    vertices : (n, 3) float array
        Coordinates, m.
    faces : list of list of int
        Vertex indices of the (loaded) faces.
    vertex_keys, face_keys : list, optional
        The file's keys, used in the messages (default: the indices).
    source : str
        The file (or ``"target"``, ...) named in the messages.
    area_tol : float
        Near-zero-area threshold on :func:`face_quality`.
    duplicate_tol : float
        Duplicate-vertex distance as a fraction of the bounding-box diagonal.

    Raises
    ------
    InputError
        No faces, a bad face, a non-finite coordinate, a near-zero-area face, duplicate
        vertices, a non-manifold edge or vertex, or inconsistent orientation (the message lists
        the faces to flip).

    Examples
    --------
    >>> import numpy as np
    >>> v = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float)
    >>> check_mesh(v, [[0, 1, 2], [0, 2, 3]])
    >>> check_mesh(v, [[0, 1, 2], [0, 3, 2]])
    Traceback (most recent call last):
    ...
    compas_pneuform.errors.InputError: mesh: faces 0 and 1 have opposite orientation at edge (0, 2): reverse face 1 (1 of 2 faces) so that all normals face the same side
    """
    x = np.asarray(vertices, dtype=float).reshape(-1, 3)
    n = len(x)
    vk = list(range(n)) if vertex_keys is None else list(vertex_keys)
    fk = list(range(len(faces))) if face_keys is None else list(face_keys)
    if not len(faces):
        raise InputError("{}: mesh has no (loaded) faces".format(source))
    for f, face in enumerate(faces):
        if len(face) < 3:
            raise InputError("{}: face {} has fewer than 3 vertices".format(source, fk[f]))
        if len(set(face)) != len(face):
            raise InputError("{}: face {} repeats a vertex {}".format(source, fk[f], [vk[i] for i in face]))
        bad = [i for i in face if not 0 <= i < n]
        if bad:
            raise InputError("{}: face {} refers to missing vertex {}".format(source, fk[f], bad[0]))
    bad = np.flatnonzero(~np.isfinite(x).all(axis=1))
    if len(bad):
        raise InputError("{}: vertex {} has a non-finite coordinate {}".format(source, vk[bad[0]], x[bad[0]].tolist()))
    bad = np.flatnonzero((np.abs(x) > MAX_COORDINATE).any(axis=1))
    if len(bad):
        raise InputError("{}: vertex {} has a coordinate beyond {:g} m {}; check the units".format(
            source, vk[bad[0]], MAX_COORDINATE, x[bad[0]].tolist()))

    users = _edge_users(faces)
    for (u, v), us in users.items():
        if len(us) > 2:
            names = ", ".join(str(fk[f]) for f, _ in us)
            raise InputError("{}: non-manifold edge ({}, {}) is shared by {} faces ({}); split it so that every edge "
                             "has at most two faces".format(source, vk[u], vk[v], len(us), names))

    quality = face_quality(x, faces)
    worst = int(np.argmin(quality))
    if quality[worst] < area_tol:
        raise InputError("{}: face {} has (near) zero area (2 area / longest edge^2 = {:.3g} < {:g}); remove it or "
                         "merge its vertices".format(source, fk[worst], quality[worst], area_tol))

    used = np.unique(np.concatenate([np.asarray(face) for face in faces]))
    diag = float(np.linalg.norm(x[used].max(axis=0) - x[used].min(axis=0)))
    if len(used) > 1 and diag > 0:
        pairs = cKDTree(x[used]).query_pairs(duplicate_tol * diag, output_type="ndarray")
        if len(pairs):
            i, j = sorted(used[pairs[0]])
            raise InputError("{}: vertices {} and {} coincide (distance {:.3g} m); weld them so that their faces share "
                             "edges".format(source, vk[i], vk[j], float(np.linalg.norm(x[i] - x[j]))))

    _check_vertex_fans(faces, users, vk, source)

    for (u, v), us in users.items():
        if len(us) == 2 and us[0][1] == us[1][1]:
            flips = orient_faces(faces, face_keys=fk, source=source)
            listed = ", ".join(str(fk[f]) for f in flips[:10]) + (", ..." if len(flips) > 10 else "")
            raise InputError("{}: faces {} and {} have opposite orientation at edge ({}, {}): reverse face{} {} ({} of {} "
                             "faces) so that all normals face the same side".format(
                                 source, fk[us[0][0]], fk[us[1][0]], vk[u], vk[v], "s" if len(flips) > 1 else "",
                                 listed, len(flips), len(faces)))
    return None


def _check_vertex_fans(faces, users, vk, source):
    """Refuse vertices where two separate fans of faces touch (a bow tie)."""
    around = {}
    for f, face in enumerate(faces):
        for v in face:
            around.setdefault(v, []).append(f)
    # faces around a vertex are connected through the edges at that vertex shared by two faces
    link = {}
    for (u, v), us in users.items():
        if len(us) == 2:
            f, g = us[0][0], us[1][0]
            for w in (u, v):
                link.setdefault(w, []).append((f, g))
    for v, fs in around.items():
        if len(fs) < 2:
            continue
        parent = {f: f for f in fs}

        def find(f):
            while parent[f] != f:
                parent[f] = parent[parent[f]]
                f = parent[f]
            return f

        for f, g in link.get(v, ()):
            parent[find(f)] = find(g)
        roots = {find(f) for f in fs}
        if len(roots) > 1:
            raise InputError("{}: non-manifold vertex {}: {} separate fans of faces meet there; split the vertex or "
                             "add the faces between them".format(source, vk[v], len(roots)))


def check_pressure_side(vertices, faces, pressure, *, source="mesh"):
    """Refuse an inflation pressure that would act downwards on an open mesh.

    The pressure acts along the right-hand normals of the faces. For an open mesh (a vault, a
    formwork) whose normals point down on the whole (sum of the vector areas has z < 0), a
    positive pressure would push the membrane down, into the vault.

    Raises
    ------
    InputError
        If ``pressure > 0`` and the summed vector area of ``faces`` points in -z.
    """
    if not pressure > 0 or not len(faces):
        return
    x = np.asarray(vertices, dtype=float)
    nz = plan = 0.0
    for face in faces:
        p = x[face]
        az = 0.5 * float(np.sum(p[:, 0] * np.roll(p[:, 1], -1) - p[:, 1] * np.roll(p[:, 0], -1)))
        nz += az
        plan += abs(az)
    if nz < -1e-9 * max(plan, 1e-300):
        raise InputError("{}: the face normals point down (summed vector area z = {:.4g} m^2): the pressure of {:g} Pa "
                         "would push the membrane down; reverse the orientation of the faces".format(source, nz, pressure))
