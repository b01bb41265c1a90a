"""Materialise fitted force densities as a graded membrane (paper section 3.2, eqs 15-18).

Units are SI: m, N, Pa. Thickness is handled as the *relative* thickness tau = t / t0 of the
standard membrane (thickness t0, Young's modulus E), bounded by default to 0.12 <= tau <= 1.2.

Discretisation
--------------
The target's faces are triangulated for the FEM by a **centroid fan**: triangles are kept, every
other face (quad or n-gon) gets one extra vertex at the mean of its corners and is split into as
many triangles as it has sides (4 for a quad). This is symmetric (no diagonal direction is
preferred, unlike a split along one diagonal) and keeps the face orientation, so the outward
normal of the pressure load is the target's. The first ``n`` FEM vertices are the target's own
vertices; deviations are measured on those (the added centroids are free FEM nodes only). The
target *surface* used for closest points is the same centroid-fan triangulation of the target.

Initial materialisation (eqs 15-17)
-----------------------------------
An edge of the fitted network with force F and tributary width w (the area of its adjacent faces
divided by twice its length) carries a membrane force per length n_e = F / w (N/m); a face takes
the mean n_f of its edges. Keeping the strain F/(EA) = c uniform (eq 16) gives t_f = n_f / (E c):
the thickness is proportional to the force. c is chosen so that the ``percentile`` (default 95th,
area weighted) of n_f maps onto the upper thickness bound; faces outside the bounds are clipped.
The rest (unstressed) mesh is the target scaled by r = l0 / l = 1 / (1 + c) (eqs 15, 17) about
the centroid of the supports. The scaling centre does not matter for the membrane (a rigid
translation of the rest shape changes no strain): the supports are fixed at their *target*
positions in the FEM, whatever the rest mesh.

Optimisation (eq 18)
--------------------
With X(tau, r, p) the FEM equilibrium (St. Venant-Kirchhoff, follower pressure p, concrete
weight) the objective is

    f = sum_i ||X_i - S_i||^2 / h^2  +  w ||L tau||^2

with S_i the closest point of the target surface to X_i (``objective="surface"``) or the target
vertex itself (``objective="vertex"``), h the mean edge length of the target (so that f is
dimensionless), L the combinatorial face Laplacian (faces sharing an edge) and w the smoothing
weight (scene setting ``"smoothing"``). The default optimiser is L-BFGS-B with exact **adjoint**
gradients: per evaluation one Newton equilibrium (warm-started from the previous one) and one
adjoint solve K^T lambda = df/dX with the factor of the converged tangent, then
df/dtheta = -lambda . dR/dtheta for theta = thickness, rest shape (through r) and pressure.
The genetic option (``method="ga"``) is scipy's differential evolution over a reduced
parametrisation (see :func:`optimise`).

The acceptance measure of a materialisation is the *maximum* deviation, while eq 18 sums squares.
With ``norm`` P > 2 the data term becomes ``n M_P(d / h)^2``, M_P the power mean of exponent P of
the distances d of the n free target vertices: a smooth approximation of ``n max(d / h)^2`` from
below (P = 2 is eq 18 exactly), with the same adjoint machinery: the adjoint right-hand side
``2 (X_i - S_i) / h^2`` of eq 18 is weighted per vertex by ``s^(2/P - 1) v_i^(P-2)``, with
``v_i = d_i / max d`` and ``s`` the mean of ``v^P``.

Concrete load
-------------
The wet concrete is sprayed onto the membrane in the shape of the target: by default
(``concrete="dead"``) it is a fixed mass, its weight ``q A`` (q in N/m^2, A the area of the target
surface) lumped onto the FEM vertices (a third of each triangle's target area per corner) as fixed
nodal forces along -z. Gravity on a fixed mass is a dead, conservative load: no load stiffness, so
with the rim fixed the FEM tangent stays symmetric and is factorised by LDL^T (about twice as fast
per evaluation as the LU of the non-symmetric tangent of a load per current area, measured on the
creased vault). ``concrete="current"`` keeps the load per current area of the inflated membrane
(the FEM's ``area_load``). The two differ by the change of area between target and inflated
membrane, which the optimisation drives towards zero anyway.
"""

import time
from typing import NamedTuple

import numpy as np
import scipy.optimize
import scipy.sparse as sp

from compas_pneuform.errors import ConvergenceError
from compas_pneuform.errors import InputError
from compas_pneuform.errors import PneuformError

__all__ = [
    "STANDARD_MEMBRANE",
    "Triangulation",
    "triangulate",
    "face_laplacian",
    "face_areas",
    "membrane_forces",
    "InitialMaterialisation",
    "initial_materialisation",
    "scaled_rest",
    "Evaluation",
    "MaterialiseProblem",
    "MaterialiseResult",
    "optimise",
    "optimise_grouped",
]

#: The standard membrane (scene ``"material"`` defaults). E*t0 = 100 kN/m: an elastomeric
#: (TPU-like) film of E = 50 MPa and 2 mm, whose strains under inflation pressures of a few
#: hundred Pa plus 2 cm of concrete over vaults of 5-15 m span are a few percent.
STANDARD_MEMBRANE = {"E": 50.0e6, "nu": 0.38, "thickness": 2.0e-3}


# ---------------------------------------------------------------------------------------------
# discretisation
# ---------------------------------------------------------------------------------------------


class Triangulation(NamedTuple):
    """Centroid-fan triangulation of a polygon mesh (see the module docstring).

    Attributes
    ----------
    vertices : ndarray (N, 3)
        The n target vertices followed by one centroid per non-triangular face (m).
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


def _check_faces(faces, n):
    faces = [list(map(int, f)) for f in faces]
    if not faces:
        raise InputError("materialise: the mesh has no (loaded) faces")
    for i, f in enumerate(faces):
        if len(f) < 3:
            raise InputError(f"materialise: face {i} has fewer than 3 vertices")
        if min(f) < 0 or max(f) >= n:
            raise InputError(f"materialise: face {i} refers to a vertex outside 0..{n - 1}")
    return faces


def triangulate(vertices, faces):
    """Triangulate polygon faces by a centroid fan (triangles are kept as they are).

    Parameters
    ----------
    vertices : array_like (n, 3)
        Vertex coordinates (m).
    faces : sequence of sequences of int
        Polygons (any length >= 3), oriented with their outward normal by the right-hand rule.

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
        raise InputError(f"materialise: vertices must have shape (n, 3), got {V.shape}")
    if not np.all(np.isfinite(V)):
        bad = int(np.flatnonzero(~np.all(np.isfinite(V), axis=1))[0])
        raise InputError(f"materialise: vertex {bad} has a non-finite coordinate")
    n = len(V)
    faces = _check_faces(faces, n)
    tris, owner, centres = [], [], []
    for fi, f in enumerate(faces):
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
    return Triangulation(allv, np.array(tris, dtype=int), np.array(owner, dtype=int), n)


def _face_edges(faces):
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


def _vertex_laplacian(triangles, n):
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
    _, eid, owner = _face_edges(faces)
    order = np.argsort(eid, kind="stable")
    e_sorted, f_sorted = eid[order], owner[order]
    # consecutive entries with the same edge are the faces sharing it (manifold: at most two)
    same = e_sorted[1:] == e_sorted[:-1]
    i, j = f_sorted[:-1][same], f_sorted[1:][same]
    A = sp.coo_matrix((np.ones(2 * len(i)), (np.r_[i, j], np.r_[j, i])), shape=(nf, nf)).tocsr()
    A.data[:] = 1.0
    deg = np.asarray(A.sum(axis=1)).ravel()
    return (sp.diags(deg) - A).tocsr()


def membrane_forces(vertices, faces, edges, forces):
    """Membrane force per unit length of each face from the fitted edge forces (N/m).

    An edge with force F and tributary width w = (area of its adjacent faces) / (2 l) carries
    n_e = F / w; each face takes the mean of n_e over its edges. For a square grid under uniform
    membrane tension n this returns n.

    Parameters
    ----------
    vertices : array_like (n, 3)
        Geometry the forces belong to (m), e.g. the fitted equilibrium or the target.
    faces : sequence of sequences of int
    edges : array_like of int (m, 2)
        The network's edges, in the order of ``forces``; every face side must be one of them.
    forces : array_like (m,)
        Axial edge forces (N).

    Returns
    -------
    ndarray (F,)

    Examples
    --------
    >>> V = [[0, 0, 0], [1, 0, 0], [2, 0, 0], [0, 1, 0], [1, 1, 0], [2, 1, 0]]
    >>> F = [[0, 1, 4, 3], [1, 2, 5, 4]]
    >>> E = [[0, 1], [1, 2], [3, 4], [4, 5], [0, 3], [1, 4], [2, 5]]
    >>> membrane_forces(V, F, E, [5.0, 5, 5, 5, 5, 10, 5]).tolist()  # boundary edges: half width
    [10.0, 10.0]
    """
    V = np.asarray(vertices, dtype=float)
    faces = _check_faces(faces, len(V))
    E = np.asarray(edges, dtype=int).reshape(-1, 2)
    Fo = np.asarray(forces, dtype=float).ravel()
    if len(Fo) != len(E):
        raise InputError(f"materialise: {len(Fo)} edge forces for {len(E)} edges")
    fe, eid, owner = _face_edges(faces)
    # map face sides onto the given edges
    key = lambda a: a[:, 0].astype(np.int64) * (len(V) + 1) + a[:, 1]  # noqa: E731
    Es = np.sort(E, axis=1)
    order = np.argsort(key(Es))
    pos = np.searchsorted(key(Es)[order], key(fe))
    pos = np.clip(pos, 0, len(E) - 1)
    found = key(Es)[order][pos] == key(fe)
    if not np.all(found):
        a, b = fe[np.flatnonzero(~found)[0]]
        raise InputError(f"materialise: face side ({a}, {b}) is not an edge of the fitted network")
    force_of = Fo[order[pos]]  # force of each unique face edge
    area = face_areas(V, faces)
    l = np.linalg.norm(V[fe[:, 1]] - V[fe[:, 0]], axis=1)
    trib = np.bincount(eid, weights=area[owner], minlength=len(fe)) / (2.0 * l)
    n_e = force_of / trib
    count = np.bincount(owner, minlength=len(faces))
    return np.bincount(owner, weights=n_e[eid], minlength=len(faces)) / count


# ---------------------------------------------------------------------------------------------
# initial materialisation (eqs 15-17)
# ---------------------------------------------------------------------------------------------


class InitialMaterialisation(NamedTuple):
    """Result of :func:`initial_materialisation`.

    Attributes
    ----------
    r : float
        Rest-shape scale l0 / l = 1 / (1 + strain).
    strain : float
        The uniform deformation ratio c = F / (EA) (eq 16).
    thickness : ndarray (F,)
        Per-face thickness (m), clipped to the bounds.
    relative_thickness : ndarray (F,)
        thickness / t0.
    membrane_force : ndarray (F,)
        Membrane force per length from the fit (N/m).
    rest_vertices : ndarray (N, 3)
        The centroid-fan triangulated target scaled by r about ``centre`` (m).
    centre : ndarray (3,)
        The scaling centre (centroid of the supports).
    """

    r: float
    strain: float
    thickness: np.ndarray
    relative_thickness: np.ndarray
    membrane_force: np.ndarray
    rest_vertices: np.ndarray
    centre: np.ndarray


def scaled_rest(vertices, centre, r):
    """Rest vertices: ``centre + r (vertices - centre)`` (m)."""
    V = np.asarray(vertices, dtype=float)
    return centre + r * (V - centre)


def initial_materialisation(
    forces, *, target_vertices, faces, edges, fixed, E, thickness, bounds=(0.12, 1.2), percentile=95.0,
    network_vertices=None, strain_bounds=None,
):
    """Thickness per face and rest-shape scale from the fitted edge forces (eqs 15-17).

    Parameters
    ----------
    forces : array_like (m,) or FitResult
        Fitted axial edge forces (N), or anything with a ``forces`` attribute.
    target_vertices : array_like (n, 3)
        Target vertices (m); the forces are mapped to faces on this geometry.
    faces : sequence of sequences of int
        Loaded faces of the target.
    edges : array_like of int (m, 2)
        Edges of the fitted network, in the order of ``forces``.
    fixed : array_like of int
        Supported vertices (the scaling centre is their centroid).
    E : float
        Young's modulus of the standard membrane (Pa).
    thickness : float
        Thickness t0 of the standard membrane (m).
    bounds : (float, float)
        Bounds of the relative thickness t / t0.
    percentile : float
        Area-weighted percentile of the face forces that is mapped onto the upper bound.
    strain_bounds : (float, float), optional
        Bounds of the uniform strain c (those of the optimisation): c is clipped into them. A fit
        with force densities far beyond what a membrane can carry (e.g. along the straight lines
        of a barrel vault, where any force is in equilibrium) would otherwise give an absurd rest
        scale r = 1 / (1 + c); with the clip those faces end at the upper thickness bound.
    network_vertices : array_like (n, 3), optional
        Geometry of the fitted network the forces belong to (its vertices may have slid along the
        target surface); the tributary widths are measured on it. Default ``target_vertices``.

    Returns
    -------
    InitialMaterialisation

    Examples
    --------
    >>> V = [[0, 0, 0], [1, 0, 0], [2, 0, 0], [0, 1, 0], [1, 1, 0], [2, 1, 0]]
    >>> F = [[0, 1, 4, 3], [1, 2, 5, 4]]
    >>> E = [[0, 1], [1, 2], [3, 4], [4, 5], [0, 3], [1, 4], [2, 5]]
    >>> m = initial_materialisation([50.0] * 5 + [100.0, 50.0], target_vertices=V, faces=F, edges=E, fixed=[0, 2, 3, 5],
    ...                             E=1e5, thickness=1e-2, bounds=(0.1, 1.0), percentile=100)
    >>> round(m.strain, 6), round(m.r, 6), m.relative_thickness.tolist()  # n = 100 N/m everywhere
    (0.1, 0.909091, [1.0, 1.0])
    """
    F = np.asarray(getattr(forces, "forces", forces), dtype=float)
    V = np.asarray(target_vertices, dtype=float)
    fixed = np.asarray(fixed, dtype=int).ravel()
    if E <= 0 or thickness <= 0:
        raise InputError(f"materialise: E ({E}) and thickness ({thickness}) must be positive")
    lo, hi = map(float, bounds)
    if not 0 < lo < hi:
        raise InputError(f"materialise: thickness bounds must satisfy 0 < lower < upper, got {bounds}")
    if fixed.size == 0:
        raise InputError("materialise: no supports (fixed vertices)")
    if np.any(F <= 0):
        raise InputError(f"materialise: edge {int(np.flatnonzero(F <= 0)[0])} has a non-positive force; a membrane carries tension only")
    W = V if network_vertices is None else np.asarray(network_vertices, dtype=float)
    nf = membrane_forces(W, faces, edges, F)
    area = face_areas(W, faces)
    order = np.argsort(nf)
    cum = np.cumsum(area[order]) / area.sum()
    n_ref = nf[order][min(np.searchsorted(cum, percentile / 100.0 - 1e-12), len(nf) - 1)]
    strain = n_ref / (E * thickness * hi)
    if strain_bounds is not None:
        strain = float(np.clip(strain, *map(float, strain_bounds)))
    rel = np.clip(nf / (E * thickness * strain), lo, hi)
    r = 1.0 / (1.0 + strain)
    centre = V[fixed].mean(axis=0)
    tri = triangulate(V, faces)
    return InitialMaterialisation(
        r=float(r),
        strain=float(strain),
        thickness=rel * thickness,
        relative_thickness=rel,
        membrane_force=nf,
        rest_vertices=scaled_rest(tri.vertices, centre, r),
        centre=centre,
    )


# ---------------------------------------------------------------------------------------------
# the objective of eq 18 and its adjoint gradient
# ---------------------------------------------------------------------------------------------


class Evaluation(NamedTuple):
    """One evaluation of :meth:`MaterialiseProblem.evaluate`.

    Attributes
    ----------
    objective : float
        f (dimensionless, see the module docstring).
    grad_thickness : ndarray (F,) or None
        df / d tau (relative thickness per face).
    grad_strain : float or None
        df / dc, with r = 1 / (1 + c).
    grad_pressure : float or None
        df / dp (1/Pa).
    vertices : ndarray (N, 3)
        Equilibrium of the FEM vertices (m).
    deviation : ndarray (n,)
        Distance of each target vertex to the target surface (or its target position) (m).
    fem : MembraneResult
    """

    objective: float
    grad_thickness: np.ndarray
    grad_strain: float
    grad_pressure: float
    vertices: np.ndarray
    deviation: np.ndarray
    fem: object
    grad_rest: np.ndarray = None


def _power_mean_squared(u, P):
    """``n M_P(u)^2`` of non-negative u (n values) and the weights w with d/du_i = 2 w_i u_i.

    M_P(u) = (sum u_i^P / n)^(1/P) is the power mean: for P = 2 the value is the sum of squares,
    for growing P it tends to n max(u)^2 from below (M_2 <= M_P <= max u). Evaluated relative to
    max u, so that large P neither overflows nor underflows.

    Examples
    --------
    >>> v, w = _power_mean_squared(np.array([3.0, 4.0]), 2.0)
    >>> float(v), w.tolist()
    (25.0, [1.0, 1.0])
    >>> v, w = _power_mean_squared(np.array([1.0, 3.0]), 8.0)
    >>> bool(np.isclose(v, 2 * ((1 + 3**8) / 2) ** 0.25)), bool(0.8 * 2 * 3.0**2 < v < 2 * 3.0**2)
    (True, True)
    """
    P = float(P)
    if P == 2.0:
        return float(u @ u), np.ones_like(u)
    if P < 2.0:
        raise InputError(f"materialise: the norm exponent must be >= 2, got {P}")
    m = float(u.max()) if u.size else 0.0
    if m == 0.0:
        return 0.0, np.zeros_like(u)
    v = u / m
    s = float(np.mean(v**P))
    # d(n m^2 s^(2/P)) / du_i = 2 s^(2/P - 1) v_i^(P-1) m  =  2 [s^(2/P - 1) v_i^(P-2)] u_i
    return len(u) * m * m * s ** (2.0 / P), s ** (2.0 / P - 1.0) * v ** (P - 2.0)


class MaterialiseProblem:
    """The membrane materialisation problem of one target (eq 18), with adjoint gradients.

    The FEM model (:class:`compas_pneuform.fem.membrane.MembraneModel`) is built once; every
    evaluation rescales its rest shape (keeping the symbolic factorisation) and warm-starts Newton
    from the previous equilibrium.

    Parameters
    ----------
    target_vertices : array_like (n, 3)
        Target vertices (m).
    faces : sequence of sequences of int
        Loaded faces (oriented outward).
    fixed : array_like of int
        Supported vertices; held at their target positions.
    E, nu : float
        Young's modulus (Pa) and Poisson's ratio of the standard membrane.
    thickness : float
        Thickness t0 of the standard membrane (m).
    area_load : float
        Concrete weight per area, N/m^2 acting in -z (0: not simulated).
    concrete : {"dead", "current"}
        How the concrete weight is applied. ``"dead"`` (default): the wet concrete is a fixed mass
        sprayed onto the target surface, ``area_load`` times the target area lumped onto the
        vertices (a third of each FEM triangle's target area to each corner) as fixed nodal forces
        along -z: a conservative load with no stiffness of its own, so with a fixed rim the tangent
        stays symmetric (one sparse Cholesky per Newton step). ``"current"``: ``area_load`` per
        *current* area of the inflated membrane (the FEM's ``area_load``; non-symmetric tangent,
        GMRES preconditioned by the Cholesky factor of its symmetric part). The two differ by the
        area change between target and inflated membrane, which the optimisation drives to zero.
    membrane_density : float
        Density of the membrane (kg/m^3) for its own weight (0: not simulated).
    centre : array_like (3,), optional
        Scaling centre of the rest shape; default the centroid of the supports.
    smoothing : float
        Weight w of the thickness Laplacian term.
    rest_smoothing : float
        Weight of the vertex-Laplacian term of a free rest shape (only used with an offset).
    objective : {"surface", "vertex"}
        Distance to the closest point of the target surface, or to the target vertex.
    tol : float
        Newton tolerance of the FEM (N).
    """

    def __init__(
        self,
        *,
        target_vertices,
        faces,
        fixed,
        E,
        nu,
        thickness,
        area_load=0.0,
        concrete="dead",
        membrane_density=0.0,
        centre=None,
        smoothing=1e-3,
        rest_smoothing=1e-2,
        objective="surface",
        tol=1e-9,
    ):
        from compas_pneuform.fem.membrane import MembraneModel

        if objective not in ("surface", "vertex"):
            raise InputError(f"materialise: objective must be 'surface' or 'vertex', got {objective!r}")
        if concrete not in ("dead", "current"):
            raise InputError(f"materialise: concrete must be 'dead' or 'current', got {concrete!r}")
        self.tri = triangulate(target_vertices, faces)
        self.faces = [list(map(int, f)) for f in faces]
        self.fixed = np.unique(np.asarray(fixed, dtype=int).ravel())
        n = self.tri.n_target
        if self.fixed.size == 0:
            raise InputError("materialise: no supports (fixed vertices)")
        if self.fixed.min() < 0 or self.fixed.max() >= n:
            raise InputError(f"materialise: a support index is outside 0..{n - 1}")
        self.n = n
        self.E, self.nu, self.t0 = float(E), float(nu), float(thickness)
        self.area_load = float(area_load)
        self.concrete = concrete
        self.membrane_density = float(membrane_density)
        self.smoothing = float(smoothing)
        self.rest_smoothing = float(rest_smoothing)
        self.objective_kind = objective
        self.tol = float(tol)
        self.target = self.tri.vertices  # (N, 3) target incl. centroids
        T, F = len(self.tri.triangles), len(self.faces)
        self.P = sp.csr_matrix((np.ones(T), (np.arange(T), self.tri.face)), shape=(T, F))
        self.L = face_laplacian(self.faces)
        self.Lv = _vertex_laplacian(self.tri.triangles, len(self.target))
        self.area = face_areas(self.tri.vertices[:n], self.faces)
        e, _, _ = _face_edges(self.faces)
        self.h = float(np.linalg.norm(self.target[e[:, 1]] - self.target[e[:, 0]], axis=1).mean())
        self.centre = self.target[self.fixed].mean(axis=0) if centre is None else np.asarray(centre, float)
        self.d_rest_dr = (self.target - self.centre).ravel()
        self.measured = np.ones(n, dtype=bool)
        self.measured[self.fixed] = False
        self.model = MembraneModel(
            rest_vertices=self.target, triangles=self.tri.triangles, fixed=self.fixed, E=self.E, nu=self.nu
        )
        self.point_loads = None
        if self.area_load and concrete == "dead":
            X = self.target[self.tri.triangles]
            a = 0.5 * np.linalg.norm(np.cross(X[:, 1] - X[:, 0], X[:, 2] - X[:, 0]), axis=1)
            lumped = np.bincount(self.tri.triangles.ravel(), weights=np.repeat(a / 3.0, 3), minlength=len(self.target))
            self.point_loads = np.zeros_like(self.target)
            self.point_loads[:, 2] = -self.area_load * lumped  # N
        self._x = self.target.copy()
        self._params = None  # parameters of the equilibrium self._x
        self.nsolves = 0

    # -- pieces -------------------------------------------------------------------------------

    def loads(self, tau, pressure):
        """Keyword loads of the FEM for relative thickness ``tau`` (F,) and pressure (Pa)."""
        kw = {"thickness": self.t0 * np.asarray(tau, dtype=float)[self.tri.face]}
        if pressure:
            kw["pressure"] = float(pressure)
        if self.point_loads is not None:
            kw["point_loads"] = self.point_loads
        elif self.area_load:
            kw["area_load"] = self.area_load
        if self.membrane_density:
            kw["membrane_density"] = self.membrane_density
        return kw

    def rest_vertices(self, strain, offset=None):
        """Rest shape for the uniform strain c: the target scaled by r = 1 / (1 + c) (m), plus an
        optional per-vertex ``offset`` (N, 3) (m) when the rest shape is free."""
        rest = scaled_rest(self.target, self.centre, 1.0 / (1.0 + strain))
        return rest if offset is None else rest + np.asarray(offset, dtype=float).reshape(rest.shape)

    def equilibrium(self, tau, strain, pressure, *, offset=None, x0=None):
        """FEM equilibrium for (tau, c, p[, offset]), warm-started from the previous one.

        Newton starts from the previous equilibrium (or ``x0``). If it fails, the parameters are
        moved from those of the previous equilibrium to the new ones in adaptive steps (parameter
        continuation, each step warm-started), and as a last resort the FEM starts from the target
        with its own load stepping. Raises a :class:`~compas_pneuform.errors.PneuformError` when
        all of that fails.
        """
        tau = np.asarray(tau, dtype=float)
        new = (tau, float(strain), float(pressure), None if offset is None else np.asarray(offset, float))
        fixed_positions = self.target[self.fixed]

        def attempt(params, start, stepping):
            t, c, p, o = params
            self.model.set_rest_vertices(self.rest_vertices(c, o))
            return self.model.solve(x0=start, fixed_positions=fixed_positions, tol=self.tol, maxiter=50 if stepping else 20,
                                    load_stepping=stepping, raise_on_failure=True, **self.loads(t, p))

        res = None
        try:
            res = attempt(new, self._x if x0 is None else x0, False)
        except PneuformError:
            old = self._params if x0 is None else None
            if old is not None and (old[3] is None) == (new[3] is None):
                res = self._continuation(attempt, old, new)
                if res is None:  # the path from a known equilibrium failed: a cold start will not do better
                    raise ConvergenceError("materialise: no equilibrium reached by parameter continuation")
            if res is None:
                res = attempt(new, self.target, True)
        self.nsolves += 1
        self._x = np.array(res.vertices, dtype=float)
        self._params = new
        return res

    def _continuation(self, attempt, old, new, min_step=1.0 / 16):
        """Walk the parameters from ``old`` (solved, state self._x) to ``new``; None on failure."""

        def mix(s):
            return tuple(None if a is None else (1 - s) * np.asarray(a) + s * np.asarray(b) for a, b in zip(old, new))

        x, s, h = self._x.copy(), 0.0, 0.5
        while s < 1.0:
            s_try = min(1.0, s + h)
            try:
                res = attempt(mix(s_try), x, False)
            except PneuformError:
                h /= 2.0
                if h < min_step:
                    self.model.set_rest_vertices(self.rest_vertices(old[1], old[3]))
                    return None
                continue
            x, s, h = np.array(res.vertices, dtype=float), s_try, min(2.0 * h, 1.0)
        return res

    def deviation(self, X):
        """Closest targets S (n, 3) and distances (n,) of the target vertices of state X (m)."""
        P = np.asarray(X, dtype=float)[: self.n]
        if self.objective_kind == "vertex":
            S = self.target[: self.n].copy()
        else:
            from compas_pneuform.geometry import closest_points

            S = np.asarray(closest_points(P, self.target, self.tri.triangles)[0], dtype=float)
        S[self.fixed] = P[self.fixed]
        return S, np.linalg.norm(P - S, axis=1)

    def surface_deviation(self, X):
        """Distance of the target vertices of state X to the target surface (m)."""
        return self.distance_all(np.asarray(X)[: self.n])

    def distance_all(self, X):
        """Distance of every given point (e.g. all FEM vertices) to the target surface (m)."""
        from compas_pneuform.geometry import closest_points

        return np.asarray(closest_points(np.asarray(X, float), self.target, self.tri.triangles)[1], float)

    # -- objective ----------------------------------------------------------------------------

    def evaluate(self, tau, strain, pressure, *, offset=None, gradient=True, x0=None, norm=2.0):
        """Objective of eq 18 and, with ``gradient``, its adjoint gradient.

        The data term is ``n M_P(d / h)^2`` with M_P the power mean of exponent P = ``norm`` of
        the distances d of the n free target vertices: P = 2 is eq 18's sum of squares; a larger
        P (8-16) is a smooth approximation of ``n max(d / h)^2``, the squared *maximum* distance,
        from below (``M_2 <= M_P <= max``), so the smoothing weight keeps its meaning.

        Parameters
        ----------
        tau : array_like (F,)
            Relative thickness per face.
        strain : float
            Uniform deformation ratio c (rest scale r = 1 / (1 + c)).
        pressure : float
            Inflation pressure (Pa).
        offset : array_like (N, 3), optional
            Free rest shape: offset of each rest vertex from the scaled target (m); adds the
            term ``rest_smoothing * ||Lv offset / h||^2`` (Lv the vertex Laplacian of the FEM mesh).

        x0 : array_like (N, 3), optional
            Newton start (default: the previous equilibrium).
        norm : float
            Exponent P >= 2 of the data term (see above).

        Returns
        -------
        Evaluation
            With ``grad_rest`` (N, 3) = df / d offset when ``offset`` is given.
        """
        tau = np.asarray(tau, dtype=float)
        res = self.equilibrium(tau, strain, pressure, offset=offset, x0=x0)
        X = self._x
        S, d = self.deviation(X)
        diff = X[: self.n] - S
        Lt = self.L @ tau
        data, wdata = _power_mean_squared(d[self.measured] / self.h, norm)
        f = float(data + self.smoothing * (Lt @ Lt))
        if offset is not None:
            Lo = self.Lv @ (np.asarray(offset, dtype=float).reshape(-1, 3) / self.h)
            f += self.rest_smoothing * float(np.sum(Lo**2))
        if not gradient:
            return Evaluation(f, None, None, None, X, d, res)
        rhs = np.zeros_like(X)
        rhs[: self.n][self.measured] = (2.0 / self.h**2) * wdata[:, None] * diff[self.measured]
        lam = np.asarray(self.model.adjoint(rhs), dtype=float).ravel()
        sens = self.model.sensitivities(X, **self.loads(tau, pressure))
        g_tau = -self.t0 * (self.P.T @ (sens["thickness"].T @ lam)) + 2.0 * self.smoothing * (self.L.T @ Lt)
        r = 1.0 / (1.0 + strain)
        g_strain = -float(lam @ (sens["rest_vertices"] @ self.d_rest_dr)) * (-(r**2))
        g_p = -float(lam @ np.asarray(sens["pressure"]).ravel()) if pressure else 0.0
        g_rest = None
        if offset is not None:
            g_rest = -(sens["rest_vertices"].T @ lam).reshape(-1, 3)
            g_rest = g_rest + 2.0 * self.rest_smoothing / self.h * (self.Lv.T @ Lo)
        return Evaluation(f, np.asarray(g_tau).ravel(), g_strain, g_p, X, d, res, g_rest)


# ---------------------------------------------------------------------------------------------
# optimisers
# ---------------------------------------------------------------------------------------------


class MaterialiseResult(NamedTuple):
    """Result of :func:`optimise` / :func:`optimise_grouped`.

    Attributes
    ----------
    r : float
        Rest-shape scale l0 / l.
    strain : float
        Uniform deformation ratio c = 1 / r - 1.
    thickness : ndarray (F,)
        Thickness per face (m).
    relative_thickness : ndarray (F,)
        Thickness per face relative to the standard membrane.
    pressure : float
        Inflation pressure (Pa).
    vertices : ndarray (N, 3)
        Inflated FEM vertices (the first n are the target's) (m).
    rest_vertices : ndarray (N, 3)
        Rest (cutting) shape of the membrane (m).
    deviation : ndarray (n,)
        Distance of each target vertex to the target surface (m).
    max_deviation : float
        (m)
    objective : float
    converged : bool
        The optimiser met its tolerance (for the genetic algorithm: its population converged).
    iterations : int
    nfev : int
        Objective (FEM equilibrium) evaluations.
    time_s : float
    history : list of float
        Best objective after each iteration.
    method : str
    message : str
    labels : ndarray (F,) or None
        Group of each face (grouped result only).
    group_thickness : ndarray (k,) or None
        Relative thickness of each group (grouped result only).
    rest_offset : ndarray (N, 3) or None
        Offset of the rest shape from the scaled target (free rest shape only) (m).
    """

    r: float
    strain: float
    thickness: np.ndarray
    relative_thickness: np.ndarray
    pressure: float
    vertices: np.ndarray
    rest_vertices: np.ndarray
    deviation: np.ndarray
    max_deviation: float
    objective: float
    converged: bool
    iterations: int
    nfev: int
    time_s: float
    history: list
    method: str
    message: str
    labels: np.ndarray = None
    group_thickness: np.ndarray = None
    rest_offset: np.ndarray = None


class _Scaled:
    """L-BFGS-B over z = [z_tau (tau = M z_tau), c / c0, (p / p0), (offset / h)] with failure handling."""

    def __init__(self, problem, M, strain0, pressure0, fix_pressure, free_rest, norm=2.0):
        self.pb, self.M = problem, M
        self.norm = float(norm)
        self.c0, self.p0 = float(strain0), float(pressure0)
        self.fix_p = fix_pressure or pressure0 == 0.0
        self.free_rest = bool(free_rest)
        self.nt = M.shape[1]
        self.nz = self.nt + 1 + (0 if self.fix_p else 1)
        self.offset_scale = problem.h  # rest offsets in units of the mean edge length  # rest offsets are a few percent of an edge
        self.nfail = 0
        self.f_scale = None
        self.last = None  # (f, g) of the last successful evaluation
        self.nfev = 0
        self.history = []
        self.best = (np.inf, None)
        self.best_x = None
        self.best_dev = np.inf
        self.last_f = np.inf

    def split(self, z):
        tau = self.M @ z[: self.nt]
        c = self.c0 * z[self.nt]
        p = self.p0 if self.fix_p else self.p0 * z[self.nt + 1]
        offset = z[self.nz :].reshape(-1, 3) * self.offset_scale if self.free_rest else None
        return tau, c, p, offset

    def __call__(self, z):
        self.nfev += 1
        tau, c, p, offset = self.split(z)
        if self.best_x is not None and self.last_f > 2.0 * self.best[0]:
            # warm start from the best equilibrium so far when the last trial was much worse: it may
            # sit on another branch (SVK membranes have several equilibria where in compression)
            self.pb._x, self.pb._params = self.best_x, self.best_params
        try:
            ev = self.pb.evaluate(tau, c, p, offset=offset, norm=self.norm)
        except PneuformError:
            self.nfail += 1
            if self.last is None:
                raise
            # no equilibrium here: answer with a steep quadratic about the last good point, so that
            # the line search backtracks towards it with consistent values and slopes
            f0, g0, z0 = self.last
            dz = np.asarray(z, dtype=float) - z0
            mu = 10.0 * max(abs(f0), 1.0) / max(float(dz @ dz), 1e-300)
            return f0 + float(g0 @ dz) + mu * float(dz @ dz), g0 + 2.0 * mu * dz
        if self.f_scale is None:
            self.f_scale = 1.0 / max(ev.objective, 1e-300)
        g = [self.M.T @ ev.grad_thickness, [ev.grad_strain * self.c0]]
        if not self.fix_p:
            g.append([ev.grad_pressure * self.p0])
        if self.free_rest:
            g.append(ev.grad_rest.ravel() * self.offset_scale)
        g = np.concatenate(g) * self.f_scale
        f = ev.objective * self.f_scale
        self.last = (f, g, np.array(z, dtype=float))
        self.last_f = ev.objective
        if ev.objective < self.best[0]:
            self.best = (ev.objective, np.array(z))
            self.best_x = ev.vertices.copy()
            self.best_params = self.pb._params
            self.best_dev = float(ev.deviation.max())
        return f, g


def _result(problem, tau, c, p, *, offset=None, converged, iterations, nfev, t0, history, method, message,
            labels=None, groups=None, x0=None, norm=2.0):
    ev = problem.evaluate(tau, c, p, offset=offset, gradient=False, x0=x0, norm=norm)
    d = problem.surface_deviation(ev.vertices)
    r = 1.0 / (1.0 + c)
    return MaterialiseResult(
        r=float(r),
        strain=float(c),
        thickness=problem.t0 * np.asarray(tau, float),
        relative_thickness=np.asarray(tau, float),
        pressure=float(p),
        vertices=ev.vertices.copy(),
        rest_vertices=problem.rest_vertices(c, offset),
        deviation=d,
        max_deviation=float(d.max()),
        objective=ev.objective,
        converged=bool(converged),
        iterations=int(iterations),
        nfev=int(nfev),
        time_s=time.perf_counter() - t0,
        history=list(history),
        method=method,
        message=str(message),
        labels=labels,
        group_thickness=groups,
        rest_offset=None if offset is None else np.asarray(offset, float).copy(),
    )


def _lbfgsb(problem, M, z_tau0, strain0, pressure0, *, bounds, strain_bounds, pressure_bounds, fix_pressure,
            maxiter, tol, callback, method, labels=None, free_rest=False, offset0=None, deviation_tol=0.0,
            rest_bound=3.0, norm=2.0, rest_limit=None):
    t_start = time.perf_counter()
    fun = _Scaled(problem, M, strain0, pressure0, fix_pressure, free_rest, norm)
    lo, hi = bounds
    c_lo, c_hi = strain_bounds
    z0 = [np.clip(z_tau0, lo, hi), [1.0]]
    bnds = [(lo, hi)] * M.shape[1] + [(c_lo / strain0, c_hi / strain0)]
    if not fun.fix_p:
        p_lo, p_hi = (0.25 * pressure0, 4.0 * pressure0) if pressure_bounds is None else pressure_bounds
        z0.append([1.0])
        bnds.append((p_lo / pressure0, p_hi / pressure0))
    if free_rest:
        off = np.zeros(3 * len(problem.target)) if offset0 is None else np.asarray(offset0, float).ravel()
        # each rest coordinate moves at most rest_bound * c0 * h: neighbouring rest lengths then
        # change by less than the prestrain, so no region of the membrane turns slack
        b = (rest_bound * strain0 * problem.h if rest_limit is None else float(rest_limit)) / fun.offset_scale
        z0.append(np.clip(off / fun.offset_scale, -b, b))
        bnds += [(-b, b)] * len(off)
    z0 = np.concatenate(z0)

    def cb(intermediate_result):
        fun.history.append(fun.best[0])
        if callback is not None:
            callback(len(fun.history), fun.best[0])
        if fun.best_dev <= deviation_tol:
            raise StopIteration

    # L-BFGS-B can stall where the FEM has no equilibrium along a line search; then it is restarted
    # (fresh curvature memory) from the best point, while that still pays (> 0.1 % per restart)
    remaining, start = int(maxiter), z0
    for _ in range(5):
        before = fun.best[0]
        opt = scipy.optimize.minimize(
            fun, start, jac=True, method="L-BFGS-B", bounds=bnds, callback=cb,
            options={"maxiter": max(remaining, 1), "ftol": tol, "gtol": 1e-8, "maxcor": 20},
        )
        remaining -= max(int(opt.nit), 1)
        if fun.best_dev <= deviation_tol or remaining <= 0 or opt.status == 1 or fun.best[1] is None:
            break
        if not fun.best[0] < (1.0 - 1e-3) * before:
            break
        start = fun.best[1]
    z = fun.best[1] if fun.best[1] is not None else opt.x
    tau, c, p, offset = fun.split(z)
    reached = fun.best_dev <= deviation_tol
    return _result(
        problem, tau, c, p, offset=offset, converged=bool(opt.success or reached), iterations=len(fun.history),
        nfev=fun.nfev, t0=t_start, history=fun.history, method=method,
        message="max deviation {:.3g} m <= deviation_tol".format(fun.best_dev) if reached else opt.message,
        labels=labels,
        groups=None if labels is None else np.asarray(z[: M.shape[1]], float), x0=fun.best_x, norm=norm,
    )


def _plan_basis(problem):
    """Smooth multiplicative basis over the plan of the face centroids: 1, x, y, x^2, xy, y^2."""
    C = np.array([problem.tri.vertices[f].mean(axis=0) for f in problem.faces])[:, :2]
    lo, hi = C.min(axis=0), C.max(axis=0)
    u = 2.0 * (C - lo) / np.where(hi > lo, hi - lo, 1.0) - 1.0
    x, y = u[:, 0], u[:, 1]
    return np.column_stack([np.ones_like(x), x, y, x * x, x * y, y * y])


def _ga(problem, tau0, strain0, pressure0, *, bounds, fix_pressure, maxiter, tol, seed, popsize, callback):
    """Differential evolution over tau = clip(tau0 * exp(B a)), c / c0 and p / p0."""
    t_start = time.perf_counter()
    B = _plan_basis(problem)
    lo, hi = bounds
    fix_p = fix_pressure or pressure0 == 0.0
    nb = B.shape[1]
    history = []
    state = {"nfev": 0, "best": (np.inf, None), "x": None}

    def split(z):
        tau = np.clip(tau0 * np.exp(B @ z[:nb]), lo, hi)
        c = strain0 * z[nb]
        p = pressure0 if fix_p else pressure0 * z[nb + 1]
        return tau, c, p

    def fun(z):
        state["nfev"] += 1
        tau, c, p = split(z)
        try:
            ev = problem.evaluate(tau, c, p, gradient=False)
        except PneuformError:
            return 1e30
        if ev.objective < state["best"][0]:
            state["best"] = (ev.objective, np.array(z))
            state["x"] = ev.vertices.copy()
        return ev.objective

    def cb(xk, convergence=None):
        history.append(state["best"][0])
        if callback is not None:
            callback(len(history), state["best"][0])

    bnds = [(-1.0, 1.0)] * nb + [(0.3, 3.0)] + ([] if fix_p else [(0.5, 2.0)])
    x0 = np.r_[np.zeros(nb), 1.0, [] if fix_p else [1.0]]
    opt = scipy.optimize.differential_evolution(
        fun, bnds, x0=x0, maxiter=int(maxiter), popsize=int(popsize), tol=tol, seed=seed, polish=False,
        callback=cb, init="sobol",
    )
    z = state["best"][1] if state["best"][1] is not None else opt.x
    tau, c, p = split(z)
    return _result(problem, tau, c, p, converged=opt.success, iterations=opt.nit, nfev=state["nfev"],
                   t0=t_start, history=history, method="ga", message=opt.message, x0=state["x"])


def optimise(
    problem,
    *,
    thickness0,
    strain0,
    pressure0,
    bounds=(0.12, 1.2),
    method="adjoint",
    optimise_pressure=True,
    maxiter=200,
    tol=1e-9,
    strain_bounds=(0.002, 0.25),
    pressure_bounds=None,
    seed=0,
    popsize=10,
    free_rest=False,
    rest_bound=3.0,
    rest_limit=None,
    deviation_tol=0.0,
    norm=2.0,
    offset0=None,
    callback=None,
):
    """Optimise the relative thickness per face, the rest scale r and the pressure p (eq 18).

    Parameters
    ----------
    problem : MaterialiseProblem
    thickness0 : array_like (F,)
        Start relative thickness (e.g. from :func:`initial_materialisation`).
    strain0 : float
        Start uniform strain c (r = 1 / (1 + c)).
    pressure0 : float
        Start pressure (Pa); 0 means no pressure (not optimised).
    bounds : (float, float)
        Bounds of the relative thickness.
    method : {"adjoint", "ga"}
        ``"adjoint"``: L-BFGS-B with adjoint gradients over every face thickness, the strain c
        within ``strain_bounds`` and the pressure within ``pressure_bounds`` (Pa; default
        0.25 to 4 times ``pressure0``).
        ``"ga"``: scipy's differential evolution (``maxiter`` generations of ``popsize`` x
        dimension members, ``seed``) over a reduced parametrisation: tau = clip(tau0 exp(B a))
        with B the six quadratic polynomials over the plan (a in [-1, 1]^6), c / c0 in [0.3, 3]
        and p / p0 in [0.5, 2]. Per-face variables are out of reach of a genetic algorithm.
    optimise_pressure : bool
        Keep the pressure fixed at ``pressure0`` when False.
    free_rest : bool
        Beyond the paper (adjoint only): also move every rest vertex (3N more variables, the
        gradient comes from the same adjoint solve), regularised by ``problem.rest_smoothing``.
        False keeps the paper's rest shape, the target scaled by r.
    rest_bound : float
        With ``free_rest``: each rest coordinate moves at most ``rest_bound * strain0 * h`` (h the
        mean edge length), so that no part of the membrane is cut so long that it turns slack.
    rest_limit : float, optional
        With ``free_rest``: the bound of each rest coordinate's offset in m, replacing
        ``rest_bound * strain0 * h``. A sequence of stages should share one limit (the pipeline
        takes it from the initial strain): a stage started with a smaller ``strain0`` would
        otherwise clip the offsets it starts from.
    maxiter : int
        Iterations (L-BFGS-B) or generations (GA).
    tol : float
        Relative objective tolerance (L-BFGS-B ``ftol`` on the objective scaled to 1 at the start;
        GA population ``tol``).
    deviation_tol : float
        Adjoint only: stop (converged) as soon as the max deviation is at most this (m).
    norm : float
        Adjoint only: exponent P of the power mean in the data term (see
        :meth:`MaterialiseProblem.evaluate`): 2 = eq 18's sum of squares, 8-16 a smooth
        approximation of the squared maximum deviation.
    offset0 : array_like (N, 3), optional
        With ``free_rest``: start rest offset (m).
    callback : callable(iteration, best objective), optional

    Returns
    -------
    MaterialiseResult
    """
    tau0 = np.asarray(thickness0, dtype=float).ravel()
    if len(tau0) != len(problem.faces):
        raise InputError(f"materialise: {len(tau0)} thickness values for {len(problem.faces)} faces")
    if method == "adjoint":
        M = sp.identity(len(tau0), format="csr")
        return _lbfgsb(problem, M, tau0, strain0, pressure0, bounds=bounds, strain_bounds=strain_bounds,
                       pressure_bounds=pressure_bounds, fix_pressure=not optimise_pressure, maxiter=maxiter,
                       tol=tol, callback=callback, method="adjoint-free-rest" if free_rest else "adjoint",
                       free_rest=free_rest, deviation_tol=deviation_tol, rest_bound=rest_bound, norm=norm,
                       rest_limit=rest_limit,
                       offset0=offset0)
    if method == "ga":
        return _ga(problem, np.clip(tau0, *bounds), strain0, pressure0, bounds=bounds,
                   fix_pressure=not optimise_pressure, maxiter=maxiter, tol=max(tol, 1e-6), seed=seed,
                   popsize=popsize, callback=callback)
    raise InputError(f"materialise: method must be 'adjoint' or 'ga', got {method!r}")


def optimise_grouped(
    problem,
    labels,
    *,
    group_thickness0,
    strain0,
    pressure0,
    bounds=(0.12, 1.2),
    optimise_pressure=True,
    maxiter=200,
    tol=1e-9,
    strain_bounds=(0.002, 0.25),
    pressure_bounds=None,
    offset0=None,
    free_rest=False,
    rest_bound=3.0,
    rest_limit=None,
    deviation_tol=0.0,
    norm=2.0,
    callback=None,
):
    """Re-optimise k group thicknesses, r and p with the face-to-group assignment fixed.

    Same objective and adjoint gradient as :func:`optimise`, chained through tau = G g with G the
    (F, k) assignment matrix. The smoothing term is kept as it is (with a fixed assignment it only
    weighs the contrast between neighbouring groups).

    Parameters
    ----------
    problem : MaterialiseProblem
    labels : array_like of int (F,)
        Group of each face, 0..k-1.
    group_thickness0 : array_like (k,)
        Start relative thickness of each group.
    strain0, pressure0, bounds, optimise_pressure, maxiter, tol, strain_bounds, pressure_bounds, free_rest,
    rest_bound, rest_limit, deviation_tol, norm, callback
        As in :func:`optimise`.
    offset0 : array_like (N, 3), optional
        Start rest offset (m) with ``free_rest`` (e.g. the ungrouped result's ``rest_offset``).

    Returns
    -------
    MaterialiseResult
        With ``labels`` and ``group_thickness`` (relative) set.
    """
    labels = np.asarray(labels, dtype=int).ravel()
    g0 = np.asarray(group_thickness0, dtype=float).ravel()
    if len(labels) != len(problem.faces):
        raise InputError(f"materialise: {len(labels)} labels for {len(problem.faces)} faces")
    if labels.min() < 0 or labels.max() >= len(g0):
        raise InputError(f"materialise: labels must lie in 0..{len(g0) - 1}")
    F = len(labels)
    M = sp.csr_matrix((np.ones(F), (np.arange(F), labels)), shape=(F, len(g0)))
    return _lbfgsb(problem, M, g0, strain0, pressure0, bounds=bounds, strain_bounds=strain_bounds,
                   pressure_bounds=pressure_bounds, fix_pressure=not optimise_pressure, maxiter=maxiter,
                   tol=tol, callback=callback, method="adjoint-grouped" + ("-free-rest" if free_rest else ""),
                   labels=labels, free_rest=free_rest, offset0=offset0, deviation_tol=deviation_tol,
                   rest_bound=rest_bound, norm=norm, rest_limit=rest_limit)
