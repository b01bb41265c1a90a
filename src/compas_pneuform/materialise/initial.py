"""Initial materialisation of fitted force densities (paper eqs 15-17). SI units: m, N, Pa.

Units are SI: m, N, Pa. Thickness is handled as the *relative* thickness tau = t / t0 of the
standard membrane (thickness t0, Young's modulus E), bounded by default to 0.12 <= tau <= 1.2.

An edge of the fitted network with force F and tributary width w (the area of its adjacent faces
divided by twice its length) carries a membrane force per length n_e = F / w (N/m); a face takes
the mean n_f of its edges. Keeping the strain F/(EA) = c uniform (eq 16) gives t_f = n_f / (E c):
the thickness is proportional to the force. c is chosen so that the ``percentile`` (default 95th,
area weighted) of n_f maps onto the upper thickness bound; faces outside the bounds are clipped.
The rest (unstressed) mesh is the target scaled by r = l0 / l = 1 / (1 + c) (eqs 15, 17) about
the centroid of the supports. The scaling centre does not matter for the membrane (a rigid
translation of the rest shape changes no strain): the supports are fixed at their *target*
positions in the FEM, whatever the rest mesh.
"""

from typing import NamedTuple

import numpy as np

from ..discrete.triangulation import check_faces, face_areas, face_edges, triangulate
from ..errors import InputError

__all__ = ["membrane_forces", "InitialMaterialisation", "initial_materialisation", "scaled_rest"]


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
    faces = check_faces(faces, len(V))
    E = np.asarray(edges, dtype=int).reshape(-1, 2)
    Fo = np.asarray(forces, dtype=float).ravel()
    if len(Fo) != len(E):
        raise InputError(f"materialise: {len(Fo)} edge forces for {len(E)} edges")
    fe, eid, owner = face_edges(faces)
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
