"""Coarse to fine: a target that is a coarser mesh subdivided once is fitted and materialised on
that coarser mesh first, and the fine stages start from its results, carried over by linear
subdivision. SI units (m, N/m, Pa).

A designer refines the mesh to see whether the result holds: the fine problem is the same
surface with four times the faces, and its optimum lies close to the coarse one carried over.
What is carried over (:func:`prolonged_forcedensities`, :func:`prolonged_start`):

- force densities: a membrane's q is its stress resultant (N/m) whatever the mesh size, a
  concentrated force F along an edge (a crease) needs q = F / L. A coarse edge's q splits into the
  membrane's part m (the lower of its q and the mean q of the edges across it in its faces) and
  the rest; an edge on a coarse edge takes m + 2 (q - m), an edge inside a coarse face (from an
  edge midpoint to the face centre) the mean m of the two coarse edges beside it;
- thickness per face: its coarse face's; r, p as they are;
- rest shape and inflated state: every FEM vertex (target vertices and face centroids) by the
  linear map of :class:`~compas_pneuform.discrete.hierarchy.Coarsening`;
- cable rest lengths: a cable on a coarse cable keeps its rest strain.

The fine stages started from these take a short first L-BFGS-B step
(``settings.materialise.coarse_first_step``, :class:`~compas_pneuform.workflow.settings.MaterialiseSettings`).

Only exact subdivisions are taken (every new vertex at its edge's midpoint or its face's
centroid, to :data:`EXACT` of the mean edge length), so that both levels describe one surface.
"""

from dataclasses import dataclass
from types import SimpleNamespace
from typing import Any

import numpy as np
import scipy.sparse as sp
from compas.datastructures import Mesh

from ..discrete.arrays import mesh_arrays
from ..discrete.hierarchy import MIDPOINT
from ..discrete.hierarchy import Coarsening
from ..discrete.hierarchy import coarsen
from ..scene import FormworkScene

__all__ = ["EXACT", "Level", "coarser", "levels", "prolonged_forcedensities", "fem_prolongation", "prolonged_start", "restricted_cables"]

#: A fine vertex farther than this fraction of the mean edge length from where linear subdivision
#: puts it makes the mesh not an exact subdivision.
EXACT = 1e-6


@dataclass
class Level:
    """One coarser level: its ``scene`` (the target replaced by the coarser mesh) and the
    :class:`~compas_pneuform.discrete.hierarchy.Coarsening` of the finer target onto it."""

    scene: Any
    coarsening: Coarsening


def coarser(scene, min_faces):
    """The scene on the coarser mesh whose exact quad subdivision its target is, or None.

    None also when that mesh has fewer than ``min_faces`` faces, or the scene has point loads or a
    fixed start ``settings.fit.q0`` (both given per vertex or edge of the fine mesh).
    """
    target = scene.target
    if target is None or scene.effect("point_loads") or scene.settings_for("fit").get("q0") is not None:
        return None
    keys, V, edges, faces = mesh_arrays(target)
    c = coarsen(faces, len(keys))
    if c is None or len(c.faces) < int(min_faces):
        return None
    h = float(np.linalg.norm(V[edges[:, 1]] - V[edges[:, 0]], axis=1).mean())
    if np.abs(c.prolongation @ V[c.vertices] - V).max() > EXACT * h:
        return None
    mesh = Mesh()
    mesh.attributes.update(target.attributes)
    ckeys = [keys[i] for i in c.vertices]
    for key in ckeys:
        mesh.add_vertex(key=key, attr_dict=dict(target.vertex_attributes(key)))
    for f in c.faces:
        mesh.add_face([ckeys[j] for j in f])
    supports = scene.supports
    if supports not in ("mesh", "boundary"):
        kept = set(ckeys)
        supports = [k for k in supports if int(k) in kept]
        if not supports:
            return None
    coarse = FormworkScene(target=mesh, supports=supports, effects=scene.effects, material=scene.material,
                           materials=scene.materials, settings=scene.settings, name=scene.name, units=scene.units)
    if list(coarse.target.vertices()) != ckeys:  # the scene's own checks changed the mesh
        return None
    coarse.origin = scene.origin  # the arrays of both levels about one point
    return Level(scene=coarse, coarsening=c)


def levels(scene, min_faces):
    """The coarser levels of a scene, finest first (empty when its target is no subdivision)."""
    out = []
    while True:
        level = coarser(out[-1].scene if out else scene, min_faces)
        if level is None:
            return out
        out.append(level)


def prolonged_forcedensities(c, coarse_edges, coarse_q, fine_edges):
    """Start force densities (N/m) of the fine edges from the coarse fit's.

    Parameters
    ----------
    c : :class:`~compas_pneuform.discrete.hierarchy.Coarsening`
    coarse_edges : (mc, 2) int
        Coarse edges over coarse vertex indices, with ``coarse_q`` (mc,) N/m.
    fine_edges : (mf, 2) int
        Fine edges over fine vertex indices.

    Returns
    -------
    ndarray (mf,)
    """
    key = lambda a, b: (min(a, b), max(a, b))  # noqa: E731
    q = {key(a, b): float(v) for (a, b), v in zip(np.asarray(coarse_edges, int), coarse_q)}
    across = {}  # q of the edges across each coarse edge in its faces (opposite, or not touching it)
    for f in c.faces:
        d = len(f)
        for j in range(d):
            a, b = f[j], f[(j + 1) % d]
            others = [key(f[i], f[(i + 1) % d]) for i in range(d) if i != j]
            far = [e for e in others if a not in e and b not in e] or others
            across.setdefault(key(a, b), []).extend(q[e] for e in far)
    # the membrane's part of each coarse edge's q (its neighbours' level), the rest a concentrated force
    membrane = {e: min(v, float(np.mean(across[e]))) for e, v in q.items() if e in across}
    out = np.empty(len(fine_edges))
    for i, (a, b) in enumerate(np.asarray(fine_edges, int)):
        edge = c.coarse_edge(a, b)
        if edge is not None:  # half the length: a concentrated force F needs twice F / L
            out[i] = 2.0 * q[edge] - membrane.get(edge, q[edge])
        else:  # from an edge midpoint to a face centre: the membrane of the two coarse edges beside it
            m, ctr = (a, b) if c.kind[a] == MIDPOINT else (b, a)
            u, v = c.ends[m]
            f = c.faces[int(c.centre_of[ctr])]
            d, j = len(f), [key(f[k], f[(k + 1) % len(f)]) for k in range(len(f))].index(key(u, v))
            before, after = key(f[j - 1], f[j]), key(f[(j + 1) % d], f[(j + 2) % d])
            out[i] = 0.5 * (membrane[before] + membrane[after])
    return out


def restricted_cables(c, fine_edges, selection, coarse_edges):
    """The cables of a coarse level from those of the fine one: a coarse edge is a cable when a fine
    edge on it is (with that edge's kind); fine cables inside a coarse face have no coarse edge.

    Parameters
    ----------
    c : :class:`~compas_pneuform.discrete.hierarchy.Coarsening`
    fine_edges : (mf, 2) int
    selection : (rows, kinds)
        Rows of ``fine_edges`` that are cables and the kind of each.
    coarse_edges : (mc, 2) int
        Over coarse vertex indices.

    Returns
    -------
    (ndarray of int, list of str)
        Rows of ``coarse_edges`` and their kinds.
    """
    index = {(min(a, b), max(a, b)): j for j, (a, b) in enumerate(np.asarray(coarse_edges, int))}
    kinds = {}
    rows, kind = selection
    for row, k in zip(np.asarray(rows, int), kind):
        edge = c.coarse_edge(*fine_edges[row])
        if edge is not None and edge in index:
            kinds.setdefault(index[edge], k)
    out = np.array(sorted(kinds), dtype=int)
    return out, [kinds[int(j)] for j in out]


def fem_prolongation(c, coarse_problem, fine_problem):
    """The linear map (N_fine, N_coarse) between the FEM vertices of two levels, or None.

    FEM vertices are the target's followed by one centroid per polygon face
    (:func:`~compas_pneuform.discrete.triangulation.triangulate`): a coarse face centre is its
    coarse face's centroid vertex, a fine centroid the mean of its quad's corners.
    """
    nc, nf = len(c.vertices), len(c.kind)
    centroid = np.full(len(c.faces), -1, dtype=int)
    polygons = [k for k, f in enumerate(c.faces) if len(f) > 3]
    centroid[polygons] = nc + np.arange(len(polygons))
    Nc = len(coarse_problem.target)
    Nf = len(fine_problem.target)
    n_fine_faces = len(fine_problem.faces)
    if Nc != nc + len(polygons) or Nf != nf + n_fine_faces or coarse_problem.n != nc or fine_problem.n != nf:
        return None
    P = c.prolongation.tocoo()
    rows, cols, vals = list(P.row), list(P.col), list(P.data)
    centres = [v for v in range(nf) if c.centre_of[v] >= 0 and centroid[c.centre_of[v]] >= 0]
    drop = set(centres)
    keep = [i for i, r in enumerate(rows) if r not in drop]
    rows, cols, vals = [rows[i] for i in keep], [cols[i] for i in keep], [vals[i] for i in keep]
    rows += centres
    cols += [int(centroid[c.centre_of[v]]) for v in centres]
    vals += [1.0] * len(centres)
    T = sp.csr_matrix((vals, (rows, cols)), shape=(nf, Nc))
    faces = fine_problem.faces
    A = sp.csr_matrix((np.full(4 * n_fine_faces, 0.25), (np.repeat(np.arange(n_fine_faces), 4),
                                                            np.asarray(faces, dtype=int).ravel())), shape=(n_fine_faces, nf))
    return sp.vstack([T, A @ T]).tocsr()


def prolonged_start(c, coarse, fine_problem, *, free_rest, rest_limit):
    """The coarse per-face result carried over to the fine problem, or None.

    Parameters
    ----------
    c : :class:`~compas_pneuform.discrete.hierarchy.Coarsening`
    coarse : :class:`~compas_pneuform.workflow.stages.MaterialiseStage`
        The coarse level's per-face stage (its ``problem`` and ``result``).
    fine_problem : :class:`~compas_pneuform.materialise.MaterialiseProblem`
    free_rest : bool
        Carry the rest shape over as offsets of the fine scaled target.
    rest_limit : float
        Bound of each offset coordinate (m).

    Returns
    -------
    SimpleNamespace or None
        ``relative_thickness`` (F,), ``strain``, ``pressure`` (Pa), ``rest_offset`` (N, 3) m or
        None, ``cable_rest_length`` (m,) m or None, ``vertices`` (N, 3) m: the start of the
        fine Newton solve.
    """
    res, cp = coarse.result, coarse.problem
    Q = fem_prolongation(c, cp, fine_problem)
    if Q is None:
        return None
    vertices = fine_problem.target + Q @ (np.asarray(res.vertices, float) - cp.target)
    offset = None
    if free_rest:
        offset = Q @ np.asarray(res.rest_vertices, float) - fine_problem.rest_vertices(res.strain)
        offset = np.clip(offset, -rest_limit, rest_limit)
    rest_length = None
    if len(fine_problem.cables):
        rest_length = fine_problem.cable_rest_length.copy()
        if len(cp.cables) and res.cable_rest_length is not None:
            index = {(min(a, b), max(a, b)): j for j, (a, b) in enumerate(cp.cables)}
            for i, (a, b) in enumerate(fine_problem.cables):
                j = index.get(c.coarse_edge(a, b))
                if j is not None:  # the same rest strain as the coarse cable
                    rest_length[i] = res.cable_rest_length[j] * fine_problem.cable_lengths[i] / cp.cable_lengths[j]
    return SimpleNamespace(relative_thickness=np.asarray(res.relative_thickness, float)[c.parent], strain=float(res.strain),
                           pressure=float(res.pressure), rest_offset=offset, cable_rest_length=rest_length,
                           vertices=vertices)
