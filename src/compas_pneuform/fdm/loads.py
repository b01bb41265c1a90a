"""Geometry-dependent face loads on a polygon network and their exact Jacobians.

Two loads act on the *loaded* faces of the network (SI units: Pa = N/m^2, N):

* follower pressure ``p`` (Pa) along the right-hand normal of each face;
* an area load ``w`` (N/m^2) in -z per *current* face area (a wet concrete layer:
  ``w = thickness * density * 9.81``).

Both are written with the vector area of a polygon with vertices ``v_1 .. v_k``,
``N = 1/2 sum_i v_i x v_(i+1)`` (exact for any polygon, planar or not; ``|N|`` is its area when
planar). The face force ``p N - w |N| e_z`` is shared equally by the ``k`` vertices of the face;
for triangles this is the usual one-third tributary rule. With ``u_j = (v_(j-1) - v_(j+1)) / 2``
the derivatives are ``dN/dv_j = [u_j]_x`` (cross-product matrix) and
``d|N|/dv_j = n x u_j`` (``n`` the unit normal), so the Jacobian is exact and sparse: one 3x3 block
per pair of vertices sharing a face. Index patterns are built once per network
(:class:`FaceLoads`) and reused for every evaluation; only the values are recomputed.
"""

import numpy as np
from scipy.sparse import csr_matrix

from ..errors import InputError

__all__ = ["SparsePattern", "FaceLoads", "face_loads", "face_loads_jacobian"]


class SparsePattern:
    """A fixed COO pattern with duplicates, assembled into CSR by a precomputed map.

    Parameters
    ----------
    rows, cols : array of int
        Row and column of every (possibly repeated) entry.
    shape : tuple of int

    Examples
    --------
    >>> pat = SparsePattern([0, 0, 1], [1, 1, 0], (2, 2))
    >>> pat.matrix([1.0, 2.0, 5.0]).toarray()
    array([[0., 3.],
           [5., 0.]])
    """

    def __init__(self, rows, cols, shape):
        rows = np.asarray(rows, dtype=np.int64).ravel()
        cols = np.asarray(cols, dtype=np.int64).ravel()
        self.shape = (int(shape[0]), int(shape[1]))
        key = rows * self.shape[1] + cols
        uniq, self.inverse = np.unique(key, return_inverse=True)
        self.nnz = len(uniq)
        r = uniq // self.shape[1]
        self.indices = (uniq % self.shape[1]).astype(np.int32)
        self.indptr = np.searchsorted(r, np.arange(self.shape[0] + 1)).astype(np.int32)
        self._uniq = uniq
        self._transposed = False  # not computed yet

    def transposed(self):
        """Position of the transposed entry of every stored entry (nnz,) int, or None when the
        pattern is not symmetric (``A.data[t]`` are then the values of ``A^T`` on this pattern)."""
        if self._transposed is False:
            self._transposed = None
            if self.shape[0] == self.shape[1]:
                n = self.shape[0]
                tkey = (self._uniq % n) * n + self._uniq // n
                t = np.minimum(np.searchsorted(self._uniq, tkey), max(self.nnz - 1, 0))
                if self.nnz and np.array_equal(self._uniq[t], tkey):
                    self._transposed = t
        return self._transposed

    def matrix(self, values):
        """CSR matrix with the summed ``values`` (one per COO entry)."""
        data = np.bincount(self.inverse, weights=np.asarray(values, float).ravel(), minlength=self.nnz)
        return csr_matrix((data, self.indices.copy(), self.indptr.copy()), shape=self.shape)


def _skew(u):
    """Cross-product matrices [u]_x of an (..., 3) array."""
    s = np.zeros(u.shape[:-1] + (3, 3))
    s[..., 0, 1] = -u[..., 2]
    s[..., 0, 2] = u[..., 1]
    s[..., 1, 0] = u[..., 2]
    s[..., 1, 2] = -u[..., 0]
    s[..., 2, 0] = -u[..., 1]
    s[..., 2, 1] = u[..., 0]
    return s


class FaceLoads:
    """Pressure and area load pattern of a polygon network (built once, evaluated often).

    Parameters
    ----------
    faces : sequence of sequence of int
        The loaded faces (polygons with >= 3 vertices), right-hand orientation = outward normal.
    n : int
        Number of vertices of the network.

    Examples
    --------
    >>> import numpy as np
    >>> x = np.array([[0.0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]])
    >>> loads = FaceLoads([[0, 1, 2, 3]], 4)
    >>> loads.forces(x, pressure=100.0, area_load=0.0)[:, 2]
    array([25., 25., 25., 25.])
    >>> loads.area(x)
    1.0
    """

    def __init__(self, faces, n):
        self.n = int(n)
        faces = [list(map(int, f)) for f in faces]
        self.groups = []
        for k in sorted({len(f) for f in faces}):
            if k < 3:
                bad = next(i for i, f in enumerate(faces) if len(f) == k)
                raise InputError(f"face {bad} has {k} vertices; a loaded face needs at least 3")
            idx = [i for i, f in enumerate(faces) if len(f) == k]
            arr = np.array([faces[i] for i in idx], dtype=np.int64).reshape(-1, k)
            if arr.min() < 0 or arr.max() >= self.n:
                bad = idx[int(np.argmax((arr < 0).any(1) | (arr >= self.n).any(1)))]
                raise InputError(f"face {bad} refers to a vertex index outside 0..{self.n - 1}")
            self.groups.append(arr)
        rows, cols = [], []
        for arr in self.groups:
            nf, k = arr.shape
            # entry (face, i, j, a, b): row 3*face[i] + a, col 3*face[j] + b
            r = 3 * arr[:, :, None, None, None] + np.arange(3)[None, None, None, :, None]
            c = 3 * arr[:, None, :, None, None] + np.arange(3)[None, None, None, None, :]
            r, c = np.broadcast_arrays(r, c)
            rows.append(r.ravel())
            cols.append(c.ravel())
        self.rows = np.concatenate(rows) if rows else np.zeros(0, np.int64)
        self.cols = np.concatenate(cols) if cols else np.zeros(0, np.int64)
        self._pattern = None

    def _vector_areas(self, x, arr):
        v = x[arr]  # (F, k, 3)
        N = 0.5 * np.cross(v, np.roll(v, -1, axis=1)).sum(axis=1)
        return v, N

    def area(self, x):
        """Total area sum |N| of the loaded faces (m^2)."""
        return float(sum(np.linalg.norm(self._vector_areas(x, a)[1], axis=1).sum() for a in self.groups))

    def forces(self, x, *, pressure=0.0, area_load=0.0):
        """Nodal forces (n, 3) in N of pressure (Pa, along the normal) and area load (N/m^2, -z)."""
        x = np.asarray(x, float)
        out = np.zeros((self.n, 3))
        for arr in self.groups:
            k = arr.shape[1]
            _, N = self._vector_areas(x, arr)
            f = pressure * N
            if area_load:
                f[:, 2] -= area_load * np.linalg.norm(N, axis=1)
            f /= k
            idx = arr.ravel()
            for a in range(3):
                out[:, a] += np.bincount(idx, weights=np.repeat(f[:, a], k), minlength=self.n)
        return out

    def jacobian_values(self, x, *, pressure=0.0, area_load=0.0):
        """Values of d(forces)/dx on the COO entries ``(self.rows, self.cols)`` of the 3n dofs."""
        x = np.asarray(x, float)
        vals = []
        for arr in self.groups:
            nf, k = arr.shape
            v, N = self._vector_areas(x, arr)
            u = 0.5 * (np.roll(v, 1, axis=1) - np.roll(v, -1, axis=1))  # (F, k, 3)
            M = pressure * _skew(u)  # (F, k, 3, 3): dN/dv_j scaled
            if area_load:
                a = np.linalg.norm(N, axis=1)
                nhat = np.divide(N, a[:, None], out=np.zeros_like(N), where=a[:, None] > 0)
                M[:, :, 2, :] -= area_load * np.cross(nhat[:, None, :], u)
            M /= k
            vals.append(np.broadcast_to(M[:, None], (nf, k, k, 3, 3)).ravel())
        return np.concatenate(vals) if vals else np.zeros(0)

    def jacobian(self, x, *, pressure=0.0, area_load=0.0):
        """Sparse Jacobian (3n x 3n CSR) of :meth:`forces`, dofs ordered ``3*i + axis``."""
        if self._pattern is None:
            self._pattern = SparsePattern(self.rows, self.cols, (3 * self.n, 3 * self.n))
        return self._pattern.matrix(self.jacobian_values(x, pressure=pressure, area_load=area_load))


def face_loads(vertices, faces, *, pressure=0.0, area_load=0.0):
    """Nodal forces (n, 3), in N, of follower pressure and an area load on polygon faces.

    Parameters
    ----------
    vertices : (n, 3) float
        Current coordinates (m).
    faces : sequence of sequence of int
        Loaded faces; the right-hand orientation gives the direction of the pressure.
    pressure : float
        Pa, along the face normal.
    area_load : float
        N/m^2 in -z per current face area.

    Returns
    -------
    (n, 3) float

    Examples
    --------
    >>> x = [[0.0, 0, 0], [2, 0, 0], [0, 1, 0]]
    >>> face_loads(x, [[0, 1, 2]], pressure=3.0, area_load=6.0)[:, 2]
    array([-1., -1., -1.])
    """
    x = np.asarray(vertices, float)
    return FaceLoads(faces, len(x)).forces(x, pressure=pressure, area_load=area_load)


def face_loads_jacobian(vertices, faces, *, pressure=0.0, area_load=0.0):
    """Exact Jacobian d(face_loads)/dx as a (3n, 3n) CSR matrix, dofs ``3*i + axis``.

    Examples
    --------
    >>> x = [[0.0, 0, 0], [1, 0, 0], [0, 1, 0]]
    >>> face_loads_jacobian(x, [[0, 1, 2]], pressure=6.0).shape
    (9, 9)
    """
    x = np.asarray(vertices, float)
    return FaceLoads(faces, len(x)).jacobian(x, pressure=pressure, area_load=area_load)
