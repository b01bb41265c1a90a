"""The materialisation problem (paper eq 18): FEM equilibrium, objective and adjoint gradients.

With X(tau, r, p) the FEM equilibrium (St. Venant-Kirchhoff, follower pressure p, concrete
weight) the objective is

    f = sum_i ||X_i - S_i||^2 / h^2  +  w ||L tau||^2

with S_i the closest point of the target surface to X_i (``objective="surface"``; with
``free_edges="boundary"`` a vertex of a free edge of the target measured to the target's boundary,
:meth:`MaterialiseProblem.deviation`)
or the target vertex itself (``objective="vertex"``), h the mean edge length of the target (so that f is
dimensionless), L the combinatorial face Laplacian (faces sharing an edge) and w the smoothing
weight (scene setting ``"smoothing"``). The default optimiser is L-BFGS-B with exact **adjoint**
gradients: per evaluation one Newton equilibrium (warm-started from the previous one) and one
adjoint solve K^T lambda = df/dX with the factor of the converged tangent, then
df/dtheta = -lambda . dR/dtheta for theta = thickness, rest shape (through r) and pressure.
The genetic option (``method="ga"``) is scipy's differential evolution over a reduced
parametrisation (see :func:`optimise`).

Wrinkling and the taut penalty
------------------------------
With ``wrinkling=True`` the FEM is the tension-field membrane (the relaxed SVK energy of the core:
no compression, wrinkled and slack faces); the sensitivities of the core honour the flag, so the
adjoint gradients stay exact. With ``taut_weight`` w_t > 0 the objective gains

    w_t n Phi(X, X_rest),   Phi = sum_e A_e (max(0, s0 - S2_e) / E)^2 / sum_e A_e

(n the number of free target vertices, as in the data term), the area mean of the squared shortfall
of each face's minor principal stress S2 (the plain SVK stress, negative where the membrane
wrinkles) below the pretension s0 = ``taut_pretension`` (Pa), relative to E. Its exact partial
derivatives w.r.t. X and the rest vertices come from the core (``Model.taut_penalty``); dPhi/dX
adds to the adjoint right-hand side and dPhi/dX_rest to the rest-shape gradients (through r and the
offsets); the thickness and the pressure enter only through X.

The acceptance measure of a materialisation is the *maximum* deviation, while eq 18 sums squares.
With ``norm`` P > 2 the data term becomes ``n M_P(d / h)^2``, M_P the power mean of exponent P of
the distances d of the n free target vertices: a smooth approximation of ``n max(d / h)^2`` from
below (P = 2 is eq 18 exactly), with the same adjoint machinery: the adjoint right-hand side
``2 (X_i - S_i) / h^2`` of eq 18 is weighted per vertex by ``s^(2/P - 1) v_i^(P-2)``, with
``v_i = d_i / max d`` and ``s`` the mean of ``v^P``.

Cable forces
------------
A hybrid materialisation's cables are cut for the fitted forces of their edges (at the scene's
pressure): with ``cable_force_weight`` w_c > 0 and the target force F_j of each cable the
objective gains the weak term

    w_c n mean_j ((N_j - F_j) / F_j)^2

over the cables with F_j > 0 (n as in the data term, N_j the cable's axial force at the
equilibrium, :func:`cable_force_partials`). It keeps the edge cables carrying the boundary force of
the fit instead of leaving it to the membrane strip beside them (the optimiser could otherwise slacken
the cables and lower the pressure). N_j depends on the two end positions of the cable (added to the
adjoint right-hand side) and on its rest length (a direct term of ``grad_cable_rest_length``).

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

from typing import NamedTuple

import numpy as np
import scipy.sparse as sp

from ..discrete.boundary import boundary, closest_on_segments
from ..discrete.surface import TargetSurface
from ..discrete.triangulation import face_areas, face_edges, face_laplacian, vertex_laplacian
from ..errors import ConvergenceError, InputError, PneuformError
from ..fem.membrane import MembraneModel
from .initial import scaled_rest

__all__ = ["Evaluation", "MaterialiseProblem", "cable_force_partials", "power_mean_squared", "principal_strains"]

#: Green-Lagrange strain width of the smoothed slack/taut transition of the cable law (cpp/core/cable.hpp).
CABLE_BAND = 1e-5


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
    grad_cable_rest_length: np.ndarray = None


def principal_strains(rest_vertices, vertices, triangles):
    """Principal engineering strains (T, 2) (stretch - 1, largest first) of each triangle, from the
    eigenvalues of the current metric in the rest metric (C = F^T F in the triangle's plane)."""
    R, X = np.asarray(rest_vertices, float)[triangles], np.asarray(vertices, float)[triangles]
    E1, E2 = R[:, 1] - R[:, 0], R[:, 2] - R[:, 0]
    e1, e2 = X[:, 1] - X[:, 0], X[:, 2] - X[:, 0]
    G = np.stack([np.stack([(E1 * E1).sum(1), (E1 * E2).sum(1)], -1), np.stack([(E1 * E2).sum(1), (E2 * E2).sum(1)], -1)], -2)
    g = np.stack([np.stack([(e1 * e1).sum(1), (e1 * e2).sum(1)], -1), np.stack([(e1 * e2).sum(1), (e2 * e2).sum(1)], -1)], -2)
    C = np.linalg.solve(G, g)  # mixed tensor G^-1 g: eigenvalues are the squared principal stretches
    tr, det = C[:, 0, 0] + C[:, 1, 1], np.linalg.det(C)
    disc = np.sqrt(np.maximum(tr * tr / 4.0 - det, 0.0))
    lam2 = np.stack([tr / 2.0 + disc, tr / 2.0 - disc], axis=1)
    return np.sqrt(np.maximum(lam2, 0.0)) - 1.0


def cable_force_partials(x0, x1, EA, l0):
    """Axial force N (m,) of tension-only cables of the FEM law and its partial derivatives.

    The law of :mod:`compas_pneuform.fem.membrane` (cpp/core/cable.hpp): with d = x1 - x0, l = |d|
    and e = (l^2 - l0^2) / (2 l0^2), N = EA s(e) l / l0 with s(e) = e for e >= delta, 0 for e <= 0
    and delta S(e / delta), S(t) = 6 t^3 - 8 t^4 + 3 t^5, in between (delta = :data:`CABLE_BAND`).

    Parameters
    ----------
    x0, x1 : array_like (m, 3)
        End positions of the cables (m).
    EA : array_like (m,)
        Axial stiffness (N).
    l0 : array_like (m,)
        Rest lengths (m).

    Returns
    -------
    (ndarray (m,), ndarray (m, 3), ndarray (m,))
        N (N), dN / dx1 (N/m; dN / dx0 is its negative) and dN / dl0 (N/m).

    Examples
    --------
    >>> N, dx, dl = cable_force_partials([[0, 0, 0]], [[1.1, 0, 0]], [1.0e5], [1.0])
    >>> bool(np.isclose(N[0], 1.0e5 * (1.21 - 1) / 2 * 1.1))
    True
    """
    x0, x1 = np.atleast_2d(np.asarray(x0, float)), np.atleast_2d(np.asarray(x1, float))
    EA, l0 = np.asarray(EA, float).ravel(), np.asarray(l0, float).ravel()
    d = x1 - x0
    l = np.linalg.norm(d, axis=1)
    e = 0.5 * (l * l - l0 * l0) / (l0 * l0)
    t = np.clip(e / CABLE_BAND, 0.0, 1.0)
    band = (e > 0.0) & (e < CABLE_BAND)
    s = np.where(e >= CABLE_BAND, e, np.where(band, CABLE_BAND * t**3 * (6.0 + t * (-8.0 + 3.0 * t)), 0.0))
    ds = np.where(e >= CABLE_BAND, 1.0, np.where(band, t * t * (18.0 + t * (-32.0 + 15.0 * t)), 0.0))
    N = EA * s * l / l0
    safe = np.where(l > 0.0, l, 1.0)
    dN_dx1 = (EA / l0)[:, None] * (ds * l / (l0 * l0) + s / safe)[:, None] * d
    dN_dl0 = EA * l * (ds * (-(l * l) / l0**3) / l0 - s / (l0 * l0))
    return N, dN_dx1, dN_dl0


def power_mean_squared(u, P):
    """``n M_P(u)^2`` of non-negative u (n values) and the weights w with d/du_i = 2 w_i u_i.

    M_P(u) = (sum u_i^P / n)^(1/P) is the power mean: for P = 2 the value is the sum of squares,
    for growing P it tends to n max(u)^2 from below (M_2 <= M_P <= max u). Evaluated relative to
    max u, so that large P neither overflows nor underflows.

    Examples
    --------
    >>> v, w = power_mean_squared(np.array([3.0, 4.0]), 2.0)
    >>> float(v), w.tolist()
    (25.0, [1.0, 1.0])
    >>> v, w = power_mean_squared(np.array([1.0, 3.0]), 8.0)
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
    cables : array_like of int (m, 2), optional
        Hybrid materialisation: target vertex pairs joined by tension-only cables (the FEM's
        ``cables``), with their axial stiffness ``cable_EA`` (N, one or per cable) and start rest
        lengths ``cable_rest_length`` (m, per cable; default their target lengths). The rest
        lengths are parameters of :meth:`evaluate` (``cable_rest_length``) with the adjoint
        gradient ``grad_cable_rest_length``; ``cable_EA`` is changed by :meth:`set_cable_EA`.
    wrinkling : bool
        Tension-field (wrinkling) membrane instead of plain SVK (the paper's model, default).
    taut_weight : float
        Weight w_t of the taut penalty (0: none; see the module docstring).
    taut_pretension : float
        Pretension s0 of the taut penalty (Pa): faces whose minor principal stress falls below it
        are penalised.
    cable_forces : array_like (m,), optional
        Target axial force of each cable (N; the fitted forces of their edges): the forces of the
        cable-force term (see the module docstring). Cables with a target of 0 are not in it.
    cable_force_weight : float
        Weight w_c of the cable-force term (0: none; needs ``cable_forces``).
    free_edges : {"surface", "boundary"}
        How a vertex of a free edge of the target (on an edge of one face, not a support) is
        measured: to the target surface like every other vertex, or to the target's boundary (see
        :meth:`deviation`).
    anchors : array_like (k, 3), optional
        Ties: fixed points (m, e.g. on the ground under the membrane) appended to the FEM vertices
        after the triangulation's (:attr:`anchor_index`); a cable row ``(i, -1 - j)`` joins target
        vertex i to anchor j (a tension-only tie, with its EA and rest length like any cable).
        Anchors are held where they are (their rest positions do not scale with r) and carry no
        membrane, load or deviation.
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
        cables=None,
        cable_EA=None,
        cable_rest_length=None,
        wrinkling=False,
        taut_weight=0.0,
        taut_pretension=1.0e4,
        cable_forces=None,
        cable_force_weight=0.0,
        anchors=None,
        free_edges="surface",
    ):
        if objective not in ("surface", "vertex"):
            raise InputError(f"materialise: objective must be 'surface' or 'vertex', got {objective!r}")
        if concrete not in ("dead", "current"):
            raise InputError(f"materialise: concrete must be 'dead' or 'current', got {concrete!r}")
        self.surface = TargetSurface(target_vertices, faces)  # the target surface of every deviation
        self.tri = self.surface.triangulation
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
        if not isinstance(wrinkling, (bool, np.bool_)):
            raise InputError(f"materialise: wrinkling must be True or False, got {wrinkling!r}")
        self.wrinkling = bool(wrinkling)
        self.taut_weight, self.taut_pretension = float(taut_weight), float(taut_pretension)
        if not (np.isfinite(self.taut_weight) and self.taut_weight >= 0):
            raise InputError(f"materialise: taut_weight must be >= 0, got {taut_weight!r}")
        if not (np.isfinite(self.taut_pretension) and self.taut_pretension >= 0):
            raise InputError(f"materialise: taut_pretension must be >= 0 Pa, got {taut_pretension!r}")
        self.target = self.tri.vertices  # (N, 3) target incl. centroids (and anchors, below)
        self.supports = self.fixed  # the target's supports; self.fixed also holds the anchors
        self.n_membrane = len(self.target)  # FEM vertices of the membrane; anchors after them
        self.anchors = np.zeros((0, 3)) if anchors is None else np.asarray(anchors, dtype=float).reshape(-1, 3)
        if not np.all(np.isfinite(self.anchors)):
            raise InputError("materialise: anchors must be finite points (m)")
        if len(self.anchors):
            self.target = np.vstack([self.target, self.anchors])
            self.fixed = np.concatenate([self.supports, self.anchor_index(np.arange(len(self.anchors)))])
        T, F = len(self.tri.triangles), len(self.faces)
        self.P = sp.csr_matrix((np.ones(T), (np.arange(T), self.tri.face)), shape=(T, F))
        self.L = face_laplacian(self.faces)
        self.Lv = vertex_laplacian(self.tri.triangles, len(self.target))
        self.area = face_areas(self.tri.vertices[:n], self.faces)
        e, _, _ = face_edges(self.faces)
        self.h = float(np.linalg.norm(self.target[e[:, 1]] - self.target[e[:, 0]], axis=1).mean())
        self.centre = self.target[self.supports].mean(axis=0) if centre is None else np.asarray(centre, float)
        d_rest_dr = self.target - self.centre
        d_rest_dr[self.n_membrane:] = 0.0  # anchors do not scale
        self.d_rest_dr = d_rest_dr.ravel()
        self.measured = np.ones(n, dtype=bool)
        self.measured[self.supports] = False
        # the target's boundary and its free vertices, measured to it with free_edges "boundary"
        if free_edges not in ("surface", "boundary"):
            raise InputError(f"materialise: free_edges must be 'surface' or 'boundary', got {free_edges!r}")
        self.free_edges = free_edges
        rim, free_rim = boundary(self.faces, self.supports)
        self.rim_vertices = free_rim if free_edges == "boundary" else np.zeros(0, dtype=int)
        self._rim = (self.target[rim[:, 0]], self.target[rim[:, 1]])
        # the rim's tangent at each of its free vertices (through its two boundary neighbours; zero
        # where the boundary pinches, which is then measured to the boundary polylines)
        nb = {}
        for a, b in rim:
            nb.setdefault(int(a), []).append(int(b))
            nb.setdefault(int(b), []).append(int(a))
        self._tangent = np.zeros((len(self.rim_vertices), 3))
        for j, i in enumerate(self.rim_vertices):
            if len(nb[i]) == 2:
                t = self.target[nb[i][1]] - self.target[nb[i][0]]
                self._tangent[j] = t / max(float(np.linalg.norm(t)), 1e-300)
        self.cables = np.zeros((0, 2), dtype=int) if cables is None else np.asarray(cables, dtype=int).reshape(-1, 2).copy()
        tie = self.cables < 0
        if tie.any():
            j = -1 - self.cables[tie]
            if j.max() >= len(self.anchors) or tie[:, 0].any():
                raise InputError(f"materialise: a tie (cable row (i, -1 - j)) names anchor {int(j.max())} of "
                                 f"{len(self.anchors)}, or has its anchor first")
            self.cables[tie] = self.anchor_index(j)
        if len(self.cables) and (self.cables[~tie].min(initial=0) < 0 or self.cables[~tie].max(initial=0) >= n):
            raise InputError(f"materialise: a cable vertex index is outside 0..{n - 1}")
        self.model = MembraneModel(
            rest_vertices=self.target, triangles=self.tri.triangles, fixed=self.fixed, E=self.E, nu=self.nu,
            cables=self.cables if len(self.cables) else None,
            wrinkling=self.wrinkling,
        )
        self.cable_lengths = np.linalg.norm(self.target[self.cables[:, 1]] - self.target[self.cables[:, 0]], axis=1)
        self.cable_EA = None
        self.cable_rest_length = self.cable_lengths.copy()
        if len(self.cables):
            if cable_EA is None:
                raise InputError("materialise: cables need their axial stiffness cable_EA (N)")
            self.set_cable_EA(cable_EA)
            if cable_rest_length is not None:
                self.cable_rest_length = self._cable_lengths(cable_rest_length)
        self.cable_force_weight = float(cable_force_weight)
        if not (np.isfinite(self.cable_force_weight) and self.cable_force_weight >= 0):
            raise InputError(f"materialise: cable_force_weight must be >= 0, got {cable_force_weight!r}")
        self.cable_targets = None
        if cable_forces is not None:
            a = np.asarray(cable_forces, dtype=float).ravel()
            if a.shape != (len(self.cables),) or not np.all(np.isfinite(a) & (a >= 0)):
                raise InputError(f"materialise: cable_forces must be {len(self.cables)} forces >= 0 (N)")
            self.cable_targets = a
        elif self.cable_force_weight > 0 and len(self.cables):
            raise InputError("materialise: cable_force_weight needs the target forces cable_forces (N)")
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

    # -- warm start ---------------------------------------------------------------------------

    @property
    def state(self):
        """The warm start: (vertices (N, 3) m, the parameters they are the equilibrium of, or None)."""
        return self._x, self._params

    def warm_start(self, x, params):
        """Start the next equilibrium from ``x`` ((N, 3) m), the equilibrium of ``params``."""
        self._x, self._params = x, params

    # -- cables -------------------------------------------------------------------------------

    def set_cable_EA(self, EA):
        """Axial stiffness of the cables (N, one value or one per cable); keeps the warm start."""
        a = np.broadcast_to(np.asarray(EA, dtype=float), (len(self.cables),)).copy()
        bad = np.flatnonzero(~(np.isfinite(a) & (a > 0)))
        if bad.size:
            raise InputError(f"materialise: cable_EA of cable {int(bad[0])} must be positive (N), got {a[bad[0]]}")
        self.cable_EA = a

    def _cable_lengths(self, l0):
        a = np.asarray(l0, dtype=float).ravel()
        if a.shape != (len(self.cables),) or not np.all(np.isfinite(a) & (a > 0)):
            raise InputError(f"materialise: cable_rest_length must be {len(self.cables)} positive lengths (m)")
        return a

    # -- pieces -------------------------------------------------------------------------------

    def loads(self, tau, pressure, cable_rest_length=None):
        """Keyword loads of the FEM for relative thickness ``tau`` (F,), pressure (Pa) and, with
        cables, their rest lengths (m; default ``self.cable_rest_length``)."""
        kw = {"thickness": self.t0 * np.asarray(tau, dtype=float)[self.tri.face]}
        if len(self.cables):
            kw["cable_EA"] = self.cable_EA
            kw["cable_rest_length"] = self.cable_rest_length if cable_rest_length is None else cable_rest_length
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
        if offset is not None:
            rest = rest + np.asarray(offset, dtype=float).reshape(rest.shape)
        rest[self.n_membrane:] = self.anchors  # anchors are held where they are
        return rest

    def equilibrium(self, tau, strain, pressure, *, offset=None, x0=None, cable_rest_length=None, details=True):
        """FEM equilibrium for (tau, c, p[, offset]), warm-started from the previous one.

        Newton starts from the previous equilibrium (or ``x0``). If it fails, the parameters are
        moved from those of the previous equilibrium to the new ones in adaptive steps (parameter
        continuation, each step warm-started), and as a last resort the FEM starts from the target
        with its own load stepping. Raises a :class:`~compas_pneuform.errors.PneuformError` when
        all of that fails. ``details=False`` skips the stresses, reactions and tension field of the
        result (:meth:`~compas_pneuform.fem.membrane.MembraneModel.solve`; :meth:`evaluate` needs none).
        """
        tau = np.asarray(tau, dtype=float)
        l0 = None if not len(self.cables) else (
            self.cable_rest_length if cable_rest_length is None else self._cable_lengths(cable_rest_length))
        new = (tau, float(strain), float(pressure), None if offset is None else np.asarray(offset, float), l0)
        fixed_positions = self.target[self.fixed]

        def attempt(params, start, stepping):
            t, c, p, o, lc = params
            self.model.set_rest_vertices(self.rest_vertices(c, o))
            return self.model.solve(x0=start, fixed_positions=fixed_positions, tol=self.tol, maxiter=50 if stepping else 20,
                                    load_stepping=stepping, raise_on_failure=True, details=details, **self.loads(t, p, lc))

        res = None
        try:
            res = attempt(new, self._x if x0 is None else x0, False)
        except PneuformError:
            old = self._params if x0 is None else None
            if old is not None and (old[3] is None) == (new[3] is None) and len(old) == len(new):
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
        """Closest targets S (n, 3) and distances (n,) of the target vertices of state X (m).

        With the surface objective and ``free_edges="boundary"`` a vertex of a free edge of the target is measured to the
        tangent of the target's boundary at its target vertex (a line: smooth, where the distance to
        the boundary polylines has kinks at their corners; sliding along the edge costs nothing, a
        retreat from it or a normal deviation does), every other one to the surface: a free edge can
        slide along the surface, and the membrane's edge must lie on the design's edge. The reported
        deviations (:meth:`surface_deviation`) measure such a vertex to the boundary polylines."""
        P = np.asarray(X, dtype=float)[: self.n]
        if self.objective_kind == "vertex":
            S = self.target[: self.n].copy()
        else:
            S = np.asarray(self.surface.closest(P)[0], dtype=float)
            if len(self.rim_vertices):
                V, T = self.target[self.rim_vertices], self._tangent
                on = np.einsum("ij,ij->i", P[self.rim_vertices] - V, T)
                S[self.rim_vertices] = np.where((T != 0).any(axis=1)[:, None], V + on[:, None] * T,
                                                closest_on_segments(P[self.rim_vertices], *self._rim)[0])
        S[self.supports] = P[self.supports]
        return S, np.linalg.norm(P - S, axis=1)

    def surface_deviation(self, X):
        """Deviation of the target vertices of state X (m): distance to the target surface (with
        ``free_edges="boundary"`` a free edge's vertices to the target's boundary polylines)."""
        return self.distance_all(np.asarray(X)[: self.n])

    def distance_all(self, X):
        """Distance to the target surface (m) of every FEM vertex of state ``X`` (its first rows
        the target vertices, then centroids and anchors; or only the target vertices; with
        ``free_edges="boundary"`` a free edge's vertices to the target's boundary), 0 at the anchors."""
        X = np.asarray(X, float)
        d = self.surface.distance(X[: self.n_membrane])
        if len(self.rim_vertices) and len(X) >= self.n:
            d[self.rim_vertices] = closest_on_segments(X[self.rim_vertices], *self._rim)[1]
        return np.concatenate([d, np.zeros(len(X) - len(d))])

    def anchor_index(self, j):
        """FEM vertex index of anchor ``j`` (int or array)."""
        return self.n_membrane + np.asarray(j, dtype=int)

    def tension_field(self, vertices, rest_vertices):
        """Tension field, stresses and strains of the FEM state ``vertices`` of ``rest_vertices`` (N, 3) m.

        Evaluated on a model of its own (the warm start and the factor of ``self.model`` are kept).

        Returns
        -------
        dict
            ``state`` (T,) 0 taut / 1 wrinkled / 2 slack, ``wrinkle_direction`` (T, 3),
            ``wrinkled_area_ratio``, ``slack_area_ratio`` (fractions of the rest area), ``stress``
            (T, 2) principal Cauchy stresses (Pa; relaxed with wrinkling), ``strain`` (T, 2)
            principal engineering strains (stretch - 1), ``taut_penalty`` (Phi, see the module
            docstring, at ``taut_pretension``).
        """
        model = MembraneModel(rest_vertices=np.asarray(rest_vertices, float), triangles=self.tri.triangles,
                              fixed=self.fixed, E=self.E, nu=self.nu, wrinkling=self.wrinkling)
        out = model.tension_state(vertices)
        out["stress"] = np.asarray(model._core.principal_stress(np.asarray(vertices, float)), dtype=float)
        out["strain"] = principal_strains(rest_vertices, vertices, self.tri.triangles)
        out["taut_penalty"] = model.taut_penalty(vertices, self.taut_pretension)["value"]
        return out

    # -- objective ----------------------------------------------------------------------------

    def _cable_force_term(self, X, l0):
        """The cable-force term (see the module docstring) at state X with rest lengths l0: (value,
        d / dx1 (m, 3) of each cable's second end (the first end takes its negative), d / dl0 (m,)),
        or None without it."""
        if not (self.cable_force_weight > 0 and len(self.cables)):
            return None
        F = self.cable_targets
        on = F > 0
        if not on.any():
            return None
        N, dN_dx1, dN_dl0 = cable_force_partials(X[self.cables[:, 0]], X[self.cables[:, 1]], self.cable_EA, l0)
        u = np.where(on, (N - F) / np.where(on, F, 1.0), 0.0)
        w = self.cable_force_weight * int(self.measured.sum()) / int(on.sum())
        du = np.where(on, 2.0 * w * u / np.where(on, F, 1.0), 0.0)  # d value / d N
        return w * float(u @ u), du[:, None] * dN_dx1, du * dN_dl0

    def _pullback(self, rhs, X, loads, strain, pressure, rest):
        """Derivatives (thickness (F,), strain c, pressure, rest offsets (N, 3) or None, cable rest
        lengths (m,) or None) of the linear functional ``rhs . X`` of the equilibrium X, through
        one adjoint solve K^T lam = rhs with the factor of the last converged tangent and the
        products ``lam . dR/dtheta`` of the residual sensitivities at X (``loads``: the keyword
        loads of the FEM, :meth:`loads`)."""
        lam = np.asarray(self.model.adjoint(rhs), dtype=float).ravel()
        pb = self.model.pullback(X, lam, **loads)
        g_tau = -self.t0 * (self.P.T @ pb["thickness"])
        r = 1.0 / (1.0 + strain)
        g_strain = -float(pb["rest_vertices"] @ self.d_rest_dr) * (-(r**2))
        g_p = -pb["pressure"] if pressure else 0.0
        g_rest = -pb["rest_vertices"].reshape(-1, 3) if rest else None
        g_cable = -pb["cable_rest_length"] if len(self.cables) else None
        return np.asarray(g_tau).ravel(), g_strain, g_p, g_rest, g_cable

    def gauss_newton_probes(self, strain, pressure, *, rest, norm=2.0, probes=16, seed=0):
        """Random probes of the Gauss-Newton matrix of the data term at the last evaluation.

        With u_i = d_i / h the scaled distances of the free target vertices at the equilibrium of
        the last :meth:`evaluate` with ``gradient`` (whose ``strain``, ``pressure`` and whether the
        rest shape is free, ``rest``, are passed again), J = du / dtheta and W the weights of the
        power mean (:func:`power_mean_squared`; W = I for ``norm`` 2), the data term's
        Gauss-Newton matrix is 2 J^T W J. Each probe is ``sqrt(2) J^T W^(1/2) w`` for a random
        w of +-1 entries (one adjoint solve with the factor at hand): the mean of its elementwise
        square over the probes is an unbiased estimate of the diagonal of 2 J^T W J (Hutchinson).

        Returns
        -------
        list of tuple
            One ``(thickness (F,), strain, pressure, rest offsets (N, 3) or None, cable rest
            lengths (m,) or None)`` per probe, as :meth:`evaluate`'s gradients.
        """
        X, loads = getattr(self, "_sens", (None, None))
        if X is None or X is not self._x:  # the factor and loads must be those of the last equilibrium
            raise InputError("materialise: gauss_newton_probes needs the last equilibrium evaluated with its gradient")
        S, d = self.deviation(X)
        diff = (X[: self.n] - S)[self.measured]
        dm = d[self.measured]
        normal = np.where(dm[:, None] > 0, diff / np.where(dm > 0, dm, 1.0)[:, None], 0.0)
        _, wdata = power_mean_squared(dm / self.h, norm)
        a = np.sqrt(2.0 * wdata) / self.h
        rng = np.random.default_rng(seed)
        out = []
        for _ in range(int(probes)):
            rhs = np.zeros_like(X)
            rhs[: self.n][self.measured] = (a * rng.choice([-1.0, 1.0], size=len(a)))[:, None] * normal
            out.append(self._pullback(rhs, X, loads, strain, pressure, rest))
        return out

    def evaluate(self, tau, strain, pressure, *, offset=None, gradient=True, x0=None, norm=2.0, cable_rest_length=None):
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
        cable_rest_length : array_like (m,), optional
            Rest length of each cable (m); default ``self.cable_rest_length``.

        Returns
        -------
        Evaluation
            With ``grad_rest`` (N, 3) = df / d offset when ``offset`` is given, and with cables
            ``grad_cable_rest_length`` (m,) = df / d l0 (1/m).
        """
        tau = np.asarray(tau, dtype=float)
        res = self.equilibrium(tau, strain, pressure, offset=offset, x0=x0, cable_rest_length=cable_rest_length,
                               details=False)
        l0 = self._params[4]
        X = self._x
        S, d = self.deviation(X)
        diff = X[: self.n] - S
        Lt = self.L @ tau
        data, wdata = power_mean_squared(d[self.measured] / self.h, norm)
        f = float(data + self.smoothing * (Lt @ Lt))
        if offset is not None:
            Lo = self.Lv @ (np.asarray(offset, dtype=float).reshape(-1, 3) / self.h)
            f += self.rest_smoothing * float(np.sum(Lo**2))
        taut = None
        if self.taut_weight > 0.0:
            taut = self.model.taut_penalty(X, self.taut_pretension)
            f += self.taut_weight * int(self.measured.sum()) * taut["value"]
        force_term = self._cable_force_term(X, l0)
        if force_term is not None:
            f += force_term[0]
        if not gradient:
            return Evaluation(f, None, None, None, X, d, res)
        rhs = np.zeros_like(X)
        rhs[: self.n][self.measured] = (2.0 / self.h**2) * wdata[:, None] * diff[self.measured]
        if force_term is not None:
            np.add.at(rhs, self.cables[:, 1], force_term[1])
            np.add.at(rhs, self.cables[:, 0], -force_term[1])
        if taut is not None:
            wt = self.taut_weight * int(self.measured.sum())
            rhs += wt * taut["x"]
        loads = self.loads(tau, pressure, l0)
        self._sens = (X, loads)  # of the equilibrium X = self._x (and its factor), for gauss_newton_probes
        g_tau, g_strain, g_p, g_rest, g_cable = self._pullback(rhs, X, loads, strain, pressure, offset is not None)
        g_tau = g_tau + 2.0 * self.smoothing * (self.L.T @ Lt)
        r = 1.0 / (1.0 + strain)
        if offset is not None:
            g_rest = g_rest + 2.0 * self.rest_smoothing / self.h * (self.Lv.T @ Lo)
        if taut is not None:  # the penalty's own dependence on the rest shape (thickness, p: none)
            g_strain += wt * float(taut["rest_vertices"].ravel() @ self.d_rest_dr) * (-(r**2))
            if g_rest is not None:
                g_rest = g_rest + wt * taut["rest_vertices"]
        if force_term is not None:
            g_cable = g_cable + force_term[2]
        return Evaluation(f, np.asarray(g_tau).ravel(), g_strain, g_p, X, d, res, g_rest, g_cable)
