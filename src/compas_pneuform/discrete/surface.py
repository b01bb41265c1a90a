"""Closest points on a triangulated surface (exact at faces, edges and vertices).

A KD-tree over sample points of the triangles (centroids of a k x k split of the larger ones, so
each sample covers at most twice the median triangle radius) gives candidate triangles; every
candidate is projected exactly (Ericson's region test, *Real-Time Collision Detection*, 5.1.5; the
kernels, per point and triangle, are C++: cpp/geometry/closest.cpp).
The search is exact: a point keeps asking for more candidates until the k-th nearest sample is
farther than the best distance found plus the largest sample radius, so no closer triangle can
be missed. Of several triangles at the same (computed) distance the one of lowest index is taken.

Repeated queries of points that move a little (the vertices of a fit or of a materialisation)
start from the triangle each point had in the last query of as many points: if a point is within
``reach / 2`` of that triangle ``h`` at distance ``d``, every triangle closer than ``d`` lies within
``2 d <= reach`` of ``h``, so among the neighbours of ``h`` (precomputed once; the triangles within
``reach`` of it) those whose bounding sphere comes within ``d`` are all the candidates. The result is
the same as that of the full query (same points, distances, triangles and regions); points farther
out take the full query.
"""

import numpy as np
from scipy.spatial import cKDTree

from ..errors import InputError
from .triangulation import SCHEME, triangulate

__all__ = ["closest_points", "closest_point_triangles", "deviation", "TargetSurface", "TriangleSurface"]


def closest_point_triangles(p, a, b, c, return_region=False):
    """Closest points on triangles ``(a, b, c)`` to points ``p`` (all (k, 3), row-wise).

    With ``return_region`` also the feature of each triangle that holds the closest point:
    0 interior, 1/2/3 vertex a/b/c, 4/5/6 edge ab/ac/bc.

    Examples
    --------
    >>> import numpy as np
    >>> a, b, c = np.array([[0.0, 0, 0]]), np.array([[1.0, 0, 0]]), np.array([[0.0, 1, 0]])
    >>> closest_point_triangles(np.array([[0.2, 0.2, 1.0]]), a, b, c)
    array([[0.2, 0.2, 0. ]])
    >>> closest_point_triangles(np.array([[2.0, 2.0, 0.0]]), a, b, c, return_region=True)
    (array([[0.5, 0.5, 0. ]]), array([6]))
    """
    from .. import _core  # here, not at the top: a Rhino-side client imports this module without the core

    p, a, b, c = (np.asarray(v, dtype=float).reshape(-1, 3) for v in (p, a, b, c))
    out, region = _core.closest_point_triangles(p, a, b, c)  # cpp/geometry/closest.cpp
    return (out, region) if return_region else out


class TriangleSurface:
    """A triangulated surface prepared for repeated closest-point queries (KD-tree built once).

    Parameters
    ----------
    vertices : (n, 3) float
    triangles : (f, 3) int

    Examples
    --------
    >>> s = TriangleSurface([[0, 0, 0], [1, 0, 0], [0, 1, 0]], [[0, 1, 2]])
    >>> s.closest([[1.0, 1.0, 2.0]])[1].round(4)
    array([2.1213])
    """

    def __init__(self, vertices, triangles):
        v = np.asarray(vertices, dtype=float)
        t = np.asarray(triangles, dtype=np.int64).reshape(-1, 3)
        if v.ndim != 2 or v.shape[1] != 3 or not np.isfinite(v).all():
            raise InputError("target vertices must be a finite (n, 3) array")
        if len(t) == 0:
            raise InputError("the target surface has no triangles")
        if t.min() < 0 or t.max() >= len(v):
            raise InputError(f"a target triangle refers to a vertex outside 0..{len(v) - 1}")
        self.vertices, self.triangles = v, t
        self.a, self.b, self.c = v[t[:, 0]], v[t[:, 1]], v[t[:, 2]]
        centroids = (self.a + self.b + self.c) / 3.0
        nrm = np.cross(self.b - self.a, self.c - self.a)
        ln = np.linalg.norm(nrm, axis=1, keepdims=True)
        self.normals = np.divide(nrm, ln, out=np.zeros_like(nrm), where=ln > 0)
        # KD-tree over sample points: each triangle is split into k^2 similar sub-triangles so
        # that every sample covers a sub-triangle of radius <= r (twice the median radius)
        rad = np.sqrt(np.max([((p - centroids) ** 2).sum(1) for p in (self.a, self.b, self.c)], axis=0))
        r = max(2.0 * float(np.median(rad)), 1e-300)
        k = np.clip(np.ceil(rad / r).astype(np.int64), 1, 64)
        samples, owner = [centroids[k == 1]], [np.flatnonzero(k == 1)]
        for kk in np.unique(k[k > 1]):
            idx = np.flatnonzero(k == kk)
            i, j = np.meshgrid(np.arange(kk), np.arange(kk), indexing="ij")
            up = (i + j) <= kk - 1
            dn = (i + j) <= kk - 2
            uw = np.r_[np.c_[i[up] + 1 / 3, j[up] + 1 / 3], np.c_[i[dn] + 2 / 3, j[dn] + 2 / 3]] / kk
            pts = (self.a[idx, None] + uw[None, :, :1] * (self.b - self.a)[idx, None]
                   + uw[None, :, 1:] * (self.c - self.a)[idx, None])
            samples.append(pts.reshape(-1, 3))
            owner.append(np.repeat(idx, len(uw)))
        self.owner = np.concatenate(owner)
        self.radius = float((rad / k).max()) * (1 + 1e-9)
        self.tree = cKDTree(np.concatenate(samples))
        self.nt = len(t)
        # bounding spheres of the triangles and of the samples' sub-triangles (the fast path)
        self.centroids, self.bounds = centroids, rad * (1 + 1e-9)
        self._sample_radius = (rad / k)[self.owner] * (1 + 1e-9)
        self.reach = float(np.median(rad))  # the fast path serves points within reach / 2 of their last triangle
        self._near = None  # (indptr, indices): the triangles within reach of each triangle, built on first use
        self._hints = {}  # number of points -> triangles of the last query of as many points

    def _neighbours(self):
        """CSR (indptr, indices) of the triangles within :attr:`reach` of each triangle (itself included).

        Two triangles at distance ``<= reach`` have samples within ``r_1 + r_2 + reach`` (``r`` the
        radii of the samples' sub-triangles): the pairs of samples that close are a superset.
        """
        if self._near is None:
            rs = self._sample_radius
            pts = self.tree.data
            pairs = self.tree.query_pairs(2.0 * float(rs.max()) + self.reach, output_type="ndarray")
            i, j = pairs[:, 0], pairs[:, 1]
            close = np.linalg.norm(pts[i] - pts[j], axis=1) <= (rs[i] + rs[j] + self.reach) * (1 + 1e-9)
            ti, tj = self.owner[i[close]], self.owner[j[close]]
            own = np.arange(self.nt)
            key = np.sort(np.concatenate([ti * self.nt + tj, tj * self.nt + ti, own * self.nt + own]))
            key = key[np.r_[True, key[1:] != key[:-1]]]
            rows, cols = key // self.nt, key % self.nt
            self._near = (np.searchsorted(rows, np.arange(self.nt + 1)), cols)
        return self._near

    def _closest_near(self, p, hint):
        """The fast path: for points ``p`` (m, 3) within ``reach / 2`` of their triangles ``hint`` (m,),
        the exact closest features; returns (served (m,) bool, best, dist, face, region) of the served."""
        from .. import _core

        indptr, indices = self._neighbours()
        served, cp, d, f, reg = _core.closest_near(p, hint, indptr, indices, self.a, self.b, self.c, self.centroids,
                                                    self.bounds, self.reach)  # cpp/geometry/closest.cpp
        served = served.astype(bool)
        return served, cp[served], d[served], f[served], reg[served]

    def closest(self, points, k=8, return_region=False):
        """Closest points (m, 3), distances (m,) and triangle indices (m,) for points (m, 3).

        With ``return_region`` also the region of the closest point in its triangle (m,), coded as
        in :func:`closest_point_triangles` (0 interior, 1-3 vertices, 4-6 edges). Of triangles at
        the same distance the lowest index is returned. The triangles found are kept as the start
        of the next query of as many points (the fast path of the module docstring; same result).
        """
        p = np.asarray(points, dtype=float).reshape(-1, 3)
        m = len(p)
        best = np.empty((m, 3))
        dist = np.full(m, np.inf)
        face = np.zeros(m, dtype=np.int64)
        region = np.zeros(m, dtype=np.int64)
        todo = np.arange(m)
        hint = self._hints.get(m)
        if hint is not None and m:
            served, cp, d, f, reg = self._closest_near(p, hint)
            sel = np.flatnonzero(served)
            best[sel], dist[sel], face[sel], region[sel] = cp, d, f, reg
            todo = np.flatnonzero(~served)
        self._full_query(p, todo, k, best, dist, face, region)
        if m and np.isfinite(p).all():
            if len(self._hints) >= 8 and m not in self._hints:
                self._hints.pop(next(iter(self._hints)))
            self._hints[m] = face.copy()
        return (best, dist, face, region) if return_region else (best, dist, face)

    def _full_query(self, p, todo, k, best, dist, face, region):
        """The KD-tree query of the points ``p[todo]``, written into best, dist, face, region."""
        ns = len(self.owner)
        k = min(k, ns)
        while len(todo):
            dk, ik = self.tree.query(p[todo], k=k)
            dk, ik = dk.reshape(len(todo), -1), self.owner[ik.reshape(len(todo), -1)]
            pp = np.repeat(p[todo], ik.shape[1], axis=0)
            fi = ik.ravel()
            cp, reg = closest_point_triangles(pp, self.a[fi], self.b[fi], self.c[fi], return_region=True)
            d = np.linalg.norm(cp - pp, axis=1).reshape(len(todo), -1)
            dmin = d.min(axis=1)
            # the lowest triangle index among the candidates at the smallest distance
            tied = np.where(d == dmin[:, None], ik, np.iinfo(np.int64).max)
            fmin = tied.min(axis=1)
            j = np.argmax(tied == fmin[:, None], axis=1)
            rows = np.arange(len(todo))
            better = (dmin < dist[todo]) | ((dmin == dist[todo]) & (fmin < face[todo]))
            sel = todo[better]
            dist[sel] = dmin[better]
            best[sel] = cp.reshape(len(todo), -1, 3)[rows, j][better]
            face[sel] = fmin[better]
            region[sel] = reg.reshape(len(todo), -1)[rows, j][better]
            if k >= ns:
                break
            # exact stop rule: no unseen sample is within dist + radius
            ok = dk[:, -1] > dist[todo] + self.radius
            todo = todo[~ok]
            k = min(4 * k, ns)


def closest_points(points, vertices, triangles):
    """Closest points on a triangulated surface.

    Parameters
    ----------
    points : (k, 3) float
    vertices : (n, 3) float
        Vertices of the surface (m).
    triangles : (f, 3) int

    Returns
    -------
    closest : (k, 3) float
    distance : (k,) float
    face_index : (k,) int

    Examples
    --------
    >>> c, d, f = closest_points([[0.25, 0.25, 1.0], [-1.0, 0.5, 0.0]],
    ...                          [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], [[0, 1, 2], [0, 2, 3]])
    >>> c
    array([[0.25, 0.25, 0.  ],
           [0.  , 0.5 , 0.  ]])
    >>> d
    array([1., 1.])
    """
    return TriangleSurface(vertices, triangles).closest(points)


class TargetSurface(TriangleSurface):
    """The target surface of a polygon mesh: its :func:`~compas_pneuform.discrete.triangulation.triangulate`
    (centroid fan) as a :class:`TriangleSurface`. Every deviation the package reports is a distance
    to this surface (:meth:`distance`).

    Parameters
    ----------
    vertices : (n, 3) float
        Target vertices (m).
    faces : sequence of sequences of int
        Target polygons.

    Examples
    --------
    >>> s = TargetSurface([[0, 0, 0], [2, 0, 0], [2, 2, 0], [0, 2, 0]], [[0, 1, 2, 3]])
    >>> s.distance([[1.0, 1.0, 0.5], [3.0, 1.0, 0.0]]).tolist()
    [0.5, 1.0]
    >>> s.scheme
    'centroid fan'
    """

    scheme = SCHEME

    def __init__(self, vertices, faces):
        self.triangulation = triangulate(vertices, faces)
        super().__init__(self.triangulation.vertices, self.triangulation.triangles)

    def distance(self, points):
        """Distance of each point (k, 3) to the target surface (k,), m."""
        return np.asarray(self.closest(points)[1], dtype=float)


def deviation(points, vertices, faces):
    """The deviation of points from a target: their distance to its :class:`TargetSurface` (m).

    Examples
    --------
    >>> deviation([[0.5, 0.5, 2.0]], [[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], [[0, 1, 2, 3]]).tolist()
    [2.0]
    """
    return TargetSurface(vertices, faces).distance(points)
