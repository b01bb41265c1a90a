"""Forward simulation of an inflated membrane: St. Venant-Kirchhoff triangles (C++ core).

The membrane is discretised by linear (constant-strain) triangles in total Lagrangian form with
an isotropic St. Venant-Kirchhoff plane-stress law, a thickness per face and a rest (unstressed)
shape given by rest vertex positions. Units are SI: m, Pa, N, kg/m^3.

Tension field (``wrinkling=True``): a membrane carries no compression. The relaxed energy of
the St. Venant-Kirchhoff law (Pipkin 1986, Steigmann 1990) classifies each face by its principal
Green strains ``E1 >= E2`` (mixed criterion): *taut* when the minor principal stress is positive
(``E2 > -nu E1``, plain SVK), *wrinkled* when it would not be but ``E1 > 0`` (uniaxial tension
``S = E E1 n1 n1``, energy ``E E1^2 / 2`` per rest volume), *slack* when ``E1 <= 0`` (no stress).
The energy is C1; its tangent is exact in each state (with the implicit derivative of the free
wrinkle strain). A wrinkled face has no stiffness against its lateral strain and a slack one none
at all, so while any face is not taut the solver keeps ``mu >= 1e-8`` (only in the factorised
matrix; residual, energy and the converged state are exact) and the adjoint solves with that same
regularised tangent. With ``wrinkling=False`` (default) the law is plain SVK. A known limit: with
a non-conservative load (free-rim follower pressure, area load) the line search is on the residual
norm, which is flat over slack regions, so such a solve should start from a taut state (e.g. the
converged pressure-only state, as the pipeline does); from a slack start it may not converge
(reported as such).

Loads (each only computed when non-zero):

* ``pressure`` (Pa): follower air pressure along the right-hand normal of ``triangles``. When
  every vertex on the rim of the triangulated surface is fixed (or the surface is closed) it is
  the potential ``-p V`` with ``V = sum x0 . (x1 x x2) / 6``, whose tangent is exact and
  symmetric. With a free rim that potential is not the follower load, so each face then carries
  the nodal forces ``p (x1 - x0) x (x2 - x0) / 6`` with their exact non-symmetric stiffness
  (``pressure_model="auto"`` chooses; ``"volume"`` / ``"follower"`` force either).
* ``area_load`` (N/m^2, e.g. concrete ``thickness * density * 9.81``): along -z per *current*
  area, as in :func:`compas_pneuform.fdm.equilibrium.solve_equilibrium`; its exact stiffness is
  non-symmetric (``-q/3 e_z (dA/dx)^T``). Such a load has no potential.
* ``membrane_density`` (kg/m^3): the membrane's own weight, ``rho g t A0`` per face (rest area,
  i.e. conserved mass), along -z.
* ``point_loads`` (n, 3) N, dead loads.

Cables (``cables``, vertex pairs): tension-only two-node elements in the same model, with an axial
stiffness ``cable_EA`` (N) and an unstressed length ``cable_rest_length`` (m) per cable. Their law is
the one-dimensional St. Venant-Kirchhoff law of the triangles: with ``l`` the current length and the
Green-Lagrange strain ``e = (l^2 - l0^2) / (2 l0^2)``, the axial force is ``N = EA e l / l0``
(``EA (l - l0) / l0`` to first order; the law of Kratos' ``CableElement3D2N``). A cable no longer
than ``l0`` is slack: no force, no stiffness. The kink is smoothed over a Green-Lagrange strain band
of 1e-5 above zero (a C2 quintic, exact law beyond it), so the tangent stays continuous and Newton
quadratic. A model may consist of cables only (no triangles).

Solver: Newton-Raphson with the exact tangent, a sparse supernodal Cholesky factorisation of the
C++ core (``_core.SparseCholesky``: AMD order, symbolic analysis once per model, dense
Eigen kernels; it reports a tangent that is not positive definite) and an Armijo line search on
the total potential. With a non-conservative load (free-rim follower pressure, current-area
load) the tangent is non-symmetric: it is solved by GMRES preconditioned with the Cholesky factor
of its symmetric part (Eigen ``SparseLU`` when that part is not positive definite or GMRES
stalls), with the line search on the residual norm. A flat, stress-free start has a singular
tangent: the factorised matrix is then ``K + mu E R``, with ``R`` the geometric stiffness of a
unit isotropic prestress; ``mu`` grows (to 1e-4, then x10) while the factor is not positive
definite or the step fails, and shrinks x10 after each full step down to exactly 0, so the final
iterations are pure Newton. When a load level does not converge within ``maxiter`` the solver
steps the load automatically (halving the increment). When a follower-pressure solve still fails
(a flat start with stiff edge cables: the residual line search has no first-order decrease), the
same pressure is solved as the volume potential ``-p V`` first and the follower problem restarted
from that equilibrium (``info["predictor"]`` is then True; not with ``load_stepping=False``).
With wrinkling, after a full Newton step that changed the tension-field state of some faces, one
Newton step on a small patch around them (the other vertices held) moves the taut | wrinkled
front on without a new factorisation of the whole tangent (``local``; ``info["local_steps"]``).

Convergence: ``max |r_free| <= tol * max(max |f_int|, max |f_ext|)`` (relative; ``info["criterion"]
== "tolerance"``), or, when that lies below what double precision resolves (sliver triangles: a
triangle of height h amplifies the rounding of the current metric by ~1/h^2), the round-off
floor: once the residual stagnates and the Newton step is negligible (<= sqrt(eps) x the model
size), ``|r_i| <= floor_i`` at every free dof, with ``floor`` a first-order worst-case bound of the
rounding error of the residual (``info["criterion"] == "round-off floor"``, ``info["residual_floor"]``
its max in N). A floor above 1e-3 of the force scale is refused (not converged). ``residual`` is
the absolute max-norm of the free residual in N.
"""

from __future__ import annotations

import time

import numpy as np
import scipy.sparse as sp

from ..constants import GRAVITY
from .. import _core
from ..errors import ConvergenceError, InputError
from .result import MembraneResult, check_array

__all__ = ["MembraneModel", "MembraneResult", "simulate_membrane"]



class MembraneModel:
    """Stateful membrane model: pattern and symbolic factorisation are built once and reused.

    Parameters
    ----------
    rest_vertices : (n, 3) array
        Rest (unstressed) positions, m.
    triangles : (f, 3) int array
        Triangles; their right-hand normal is the direction of positive pressure.
    fixed : (k,) int array
        Vertices fixed at prescribed positions (all three components).
    E : float
        Young's modulus, Pa.
    nu : float
        Poisson's ratio.
    fixed_dofs : (n, 3) bool array, optional
        Additional fixed components (e.g. symmetry planes), held at their start positions.
    pressure_model : {"auto", "volume", "follower"}
        How pressure is applied (see the module docstring). "auto" uses the volume potential
        when every rim vertex is fully fixed, else the per-face follower load.
    wrinkling : bool
        Tension-field (relaxed SVK) membrane that carries no compression (see the module
        docstring); False: plain St. Venant-Kirchhoff.
    cables : (m, 2) int array, optional
        Vertex pairs of tension-only cables (see the module docstring); their EA (N) and rest
        lengths (m) are given to :meth:`solve`. With cables, ``triangles`` may be empty (a cable
        net; ``E`` and ``nu`` then only need to be valid numbers).

    Examples
    --------
    A square membrane fixed at its corners and inflated by 100 Pa:

    >>> import numpy as np
    >>> rest = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0.5, 0.5, 0]], float)
    >>> tris = np.array([[0, 1, 4], [1, 2, 4], [2, 3, 4], [3, 0, 4]])
    >>> model = MembraneModel(rest_vertices=rest, triangles=tris, fixed=[0, 1, 2, 3], E=1e6, nu=0.3)
    >>> res = model.solve(thickness=1e-3, pressure=100.0)
    >>> res.converged, bool(res.vertices[4, 2] > 0)
    (True, True)
    """

    def __init__(self, *, rest_vertices, triangles, fixed, E, nu, fixed_dofs=None, pressure_model="auto", wrinkling=False,
                 cables=None):
        rest = check_array(rest_vertices, (None, 3), "rest_vertices")
        n = len(rest)
        if triangles is None or (np.size(triangles) == 0 and cables is not None):
            triangles = np.zeros((0, 3), dtype=np.int64)
        tris = check_array(triangles, (None, 3), "triangles", dtype=np.int64)
        cab = np.zeros((0, 2), dtype=np.int64) if cables is None or np.size(cables) == 0 else check_array(
            cables, (None, 2), "cables", dtype=np.int64)
        if n == 0 or (len(tris) == 0 and len(cab) == 0):
            raise InputError("rest_vertices and triangles (or cables) must not be empty")
        badc = np.argwhere((cab < 0) | (cab >= n))
        if len(badc):
            i, j = badc[0]
            raise InputError(f"cables[{i}][{j}] = {cab[i, j]} is not a vertex index (0..{n - 1})")
        loop = np.flatnonzero(cab[:, 0] == cab[:, 1]) if len(cab) else []
        if len(loop):
            raise InputError(f"cables[{loop[0]}] joins vertex {cab[loop[0], 0]} to itself")
        bad = np.argwhere((tris < 0) | (tris >= n))
        if len(bad):
            i, j = bad[0]
            raise InputError(f"triangles[{i}][{j}] = {tris[i, j]} is not a vertex index (0..{n - 1})")
        fixed = np.atleast_1d(check_array(fixed, (None,), "fixed", dtype=np.int64))
        badf = fixed[(fixed < 0) | (fixed >= n)]
        if len(badf):
            raise InputError(f"fixed vertex {badf[0]} is out of range 0..{n - 1}")
        if not (np.isfinite(E) and E > 0):
            raise InputError(f"E must be a positive modulus in Pa, got {E}")
        if not (np.isfinite(nu) and -1.0 < nu < 0.5):
            raise InputError(f"nu must lie in (-1, 0.5), got {nu}")
        if not isinstance(wrinkling, (bool, np.bool_)):
            raise InputError(f"wrinkling must be True or False, got {wrinkling!r}")
        if pressure_model not in ("auto", "volume", "follower"):
            raise InputError(f"pressure_model must be 'auto', 'volume' or 'follower', got {pressure_model!r}")
        mask = np.zeros((n, 3), dtype=bool)
        mask[fixed] = True
        if fixed_dofs is not None:
            mask |= check_array(fixed_dofs, (n, 3), "fixed_dofs", dtype=bool)
        try:
            self._core = _core.Model(rest, tris.astype(np.int32), mask, float(E), float(nu), wrinkling=bool(wrinkling),
                                     cables=cab.astype(np.int32))
        except ValueError as e:
            raise InputError(str(e)) from None
        self.rest_vertices = rest
        self.triangles = tris
        self.cables = cab
        self.fixed = fixed
        self.fixed_mask = mask
        self.E = float(E)
        self.nu = float(nu)
        self.pressure_model = pressure_model
        self.wrinkling = bool(wrinkling)
        self.follower = pressure_model == "follower" or (pressure_model == "auto" and not self._core.rim_fixed)
        self._last = None
        self._patterns = {}  # CSR structure of each triplet output of the core, see _csr

    @property
    def num_vertices(self):
        return len(self.rest_vertices)

    @property
    def num_cables(self):
        return len(self.cables)

    def cable_rest_shape_lengths(self):
        """Lengths of the cables in the rest shape (m): the default cable rest lengths."""
        if not len(self.cables):
            return np.zeros(0)
        return np.linalg.norm(self.rest_vertices[self.cables[:, 1]] - self.rest_vertices[self.cables[:, 0]], axis=1)

    def set_rest_vertices(self, rest_vertices):
        """Replace the rest shape (m); keeps the sparsity pattern and symbolic factorisation."""
        rest = check_array(rest_vertices, (self.num_vertices, 3), "rest_vertices")
        try:
            self._core.set_rest(rest)
        except ValueError as e:
            raise InputError(str(e)) from None
        self.rest_vertices = rest
        self._last = None

    def rest_areas(self):
        """Rest area of every face (f,), m^2."""
        X = self.rest_vertices[self.triangles]
        return 0.5 * np.linalg.norm(np.cross(X[:, 1] - X[:, 0], X[:, 2] - X[:, 0]), axis=1)

    def tension_state(self, x):
        """Tension-field state of every face at positions ``x`` (n, 3), by the mixed criterion.

        Computed from the strains whatever ``wrinkling`` is (with plain SVK it tells which faces
        would wrinkle).

        Returns
        -------
        dict
            ``state`` (f,) int: 0 taut, 1 wrinkled, 2 slack; ``wrinkle_direction`` (f, 3): unit
            tension direction of the wrinkled faces in the deformed configuration, zero
            otherwise; ``wrinkled_area_ratio``, ``slack_area_ratio``: their fractions of the
            rest area.
        """
        state, direction = self._core.tension_state(self._x(x))
        state = np.asarray(state, dtype=np.int64)
        area = self.rest_areas()
        total = float(area.sum())
        return {
            "state": state,
            "wrinkle_direction": np.asarray(direction),
            "wrinkled_area_ratio": float(area[state == 1].sum() / total),
            "slack_area_ratio": float(area[state == 2].sum() / total),
        }

    def taut_penalty(self, x, pretension, delta=1e-6):
        """Taut penalty of the state ``x`` (n, 3) m and its exact partial derivatives.

        ``Phi = sum_e A_e phi_e / sum_e A_e`` with ``A_e`` the rest areas and
        ``phi_e = (max(0, s0 - S2_e) / E)^2``, ``s0 = pretension`` (Pa) and ``S2_e`` the minor
        principal 2nd Piola-Kirchhoff stress of the plain SVK law (Pa; negative where the
        tension field wrinkles, whatever ``wrinkling`` is), its principal strains smoothed by
        ``delta`` at equal principal strains (an error of at most ``E / (1 - nu^2) delta``).
        Dimensionless: the area mean of the squared shortfall below the pretension relative to E.

        Returns
        -------
        dict
            ``value`` (float); ``x`` (n, 3) dPhi/dx (1/m); ``rest_vertices`` (n, 3) dPhi/dX (1/m);
            ``thickness`` (f,) and ``pressure`` (float): zero (the stress of a face does not depend
            on its thickness, and the pressure acts only through ``x``).
        """
        value, gx, grest = self._core.taut_penalty(self._x(x), float(pretension), float(delta))
        return {"value": float(value), "x": np.asarray(gx), "rest_vertices": np.asarray(grest),
                "thickness": np.zeros(len(self.triangles)), "pressure": 0.0}

    # -- loads and states ---------------------------------------------------------------------
    def _cable_values(self, value, name, unit, default=None):
        m = self.num_cables
        if value is None:
            if m and default is None:
                raise InputError(f"{name}: the model has {m} cables; give one value ({unit}) or one per cable")
            return np.zeros(0) if not m else default
        a = np.broadcast_to(np.asarray(value, dtype=float), (m,)) if np.ndim(value) == 0 else value
        a = check_array(a, (m,), name)
        bad = np.flatnonzero(~(a > 0))
        if len(bad):
            raise InputError(f"{name} of cable {bad[0]} must be positive ({unit}), got {a[bad[0]]}")
        return np.ascontiguousarray(a, dtype=float)

    def _loads(self, thickness=None, pressure=0.0, area_load=0.0, membrane_density=0.0, point_loads=None, follower=None,
               cable_EA=None, cable_rest_length=None):
        f = len(self.triangles)
        if thickness is None:
            if f:
                raise InputError("thickness: give the membrane thickness (m), one value or one per face")
            thickness = np.zeros(0)
        t = np.broadcast_to(np.asarray(thickness, dtype=float), (f,)) if np.ndim(thickness) == 0 else thickness
        t = check_array(t, (f,), "thickness")
        if np.any(t <= 0):
            raise InputError(f"thickness of face {int(np.argmax(t <= 0))} must be positive (m)")
        for name, v in (("pressure", pressure), ("area_load", area_load), ("membrane_density", membrane_density)):
            if not np.isfinite(v):
                raise InputError(f"{name} must be finite, got {v}")
        if membrane_density < 0:
            raise InputError(f"membrane_density must be >= 0 kg/m^3, got {membrane_density}")
        pl = np.zeros((0, 3)) if point_loads is None else check_array(point_loads, (self.num_vertices, 3), "point_loads")
        return _core.Loads(
            thickness=np.ascontiguousarray(t),
            pressure=float(pressure),
            area_load=float(area_load),
            membrane_density=float(membrane_density),
            gravity=GRAVITY,
            point_loads=pl,
            follower=self.follower if follower is None else follower,
            cable_EA=self._cable_values(cable_EA, "cable_EA", "N"),
            cable_rest_length=self._cable_values(cable_rest_length, "cable_rest_length", "m",
                                                 default=self.cable_rest_shape_lengths()),
        )

    def _x(self, x):
        x = np.asarray(x, dtype=float)
        if x.shape == (3 * self.num_vertices,):
            x = x.reshape(-1, 3)
        return check_array(x, (self.num_vertices, 3), "x")

    # -- simulation ---------------------------------------------------------------------------
    def solve(
        self,
        *,
        thickness=None,
        pressure=0.0,
        area_load=0.0,
        membrane_density=0.0,
        point_loads=None,
        cable_EA=None,
        cable_rest_length=None,
        x0=None,
        fixed_positions=None,
        tol=1e-10,
        maxiter=50,
        load_stepping=True,
        raise_on_failure=True,
        chord=True,
        local=True,
        details=True,
    ):
        """Find the equilibrium of the membrane under the given loads.

        Parameters
        ----------
        thickness : float or (f,) array
            Membrane thickness per face, m (not needed by a model without triangles).
        pressure : float
            Follower air pressure, Pa.
        area_load : float
            Load per current area along -z, N/m^2 (concrete layer).
        membrane_density : float
            Membrane density for its self-weight, kg/m^3.
        point_loads : (n, 3) array, optional
            Nodal dead loads, N.
        cable_EA : float or (m,) array
            Axial stiffness of each cable, N (needed when the model has cables).
        cable_rest_length : float or (m,) array, optional
            Unstressed length of each cable, m (default: its length in the rest shape).
        x0 : (n, 3) array, optional
            Start positions (default: the rest positions).
        fixed_positions : (k, 3) array, optional
            Positions of the ``fixed`` vertices (default: their rest positions); reached
            together with the load when they differ from the start.
        tol : float
            Relative residual tolerance (see module docstring).
        maxiter : int
            Newton iterations per load step.
        load_stepping : bool
            Step the load automatically when a load level fails.
        raise_on_failure : bool
            Raise :class:`ConvergenceError` if not converged, else return ``converged=False``.
        chord : bool
            After a full Newton step that changed no face's tension-field state, try a chord step
            with the same factorisation (kept if it passes the line search's test;
            ``info["chord_steps"]`` counts them). False: Newton steps only.
        local : bool
            With wrinkling, after a full Newton step that changed the tension-field state of some
            faces, one Newton step on a small patch around them (the other vertices held; kept if
            it decreases the potential; ``info["local_steps"]`` counts them). False: none.
        details : bool
            Also evaluate the stresses, membrane forces, reactions and (with wrinkling) the tension
            field of the result. False leaves ``stress``, ``membrane_forces`` and ``reactions`` None
            and ``info`` without the tension field: an optimiser that only needs the positions (and
            the cable forces) saves their evaluation in every solve.

        Returns
        -------
        MembraneResult
        """
        t0 = time.perf_counter()
        cable_kw = {"cable_EA": cable_EA, "cable_rest_length": cable_rest_length}
        loads = self._loads(thickness, pressure, area_load, membrane_density, point_loads, **cable_kw)
        start = self.rest_vertices.copy() if x0 is None else check_array(x0, (self.num_vertices, 3), "x0")
        target = start.copy()
        if fixed_positions is None:
            target[self.fixed] = self.rest_vertices[self.fixed]
        else:
            target[self.fixed] = check_array(fixed_positions, (len(self.fixed), 3), "fixed_positions")
        if x0 is None:
            start[self.fixed] = target[self.fixed]
        x, info = self._core.solve(start, target, loads, tol=float(tol), maxiter=int(maxiter), load_stepping=bool(load_stepping),
                                   chord=bool(chord), local=bool(local))
        reactions = stress = forces = None
        if details:
            # reactions from the physical (per-face follower) pressure load: at fixed rim vertices the
            # gradient of -p V is not the pressure load, though it is at every free vertex
            true_loads = self._loads(thickness, pressure, area_load, membrane_density, point_loads, follower=True,
                                     **cable_kw)
            r = self._core.residual(x, true_loads).reshape(-1, 3)
            reactions = np.where(self.fixed_mask, r, 0.0)
            stress = self._core.principal_stress(x)
            forces = stress * np.broadcast_to(np.asarray(0.0 if thickness is None else thickness, float),
                                              (len(self.triangles),))[:, None]
            if self.wrinkling:
                info.update(self.tension_state(x))
        self._last = (x, loads) if info["converged"] else None
        if self.num_cables:
            cable_forces = np.asarray(self._core.cable_forces(x, loads), dtype=float)
            cable_slack = np.asarray(self._core.cable_state(x, loads)) == 2
            lengths = np.linalg.norm(x[self.cables[:, 1]] - x[self.cables[:, 0]], axis=1)
            l0 = self._cable_values(cable_rest_length, "cable_rest_length", "m", default=self.cable_rest_shape_lengths())
            cable_strain = lengths / l0 - 1.0
        else:
            cable_forces, cable_slack, cable_strain = np.zeros(0), np.zeros(0, dtype=bool), np.zeros(0)
        res = MembraneResult(
            vertices=x,
            converged=bool(info["converged"]),
            iterations=int(info["iterations"]),
            residual=float(info["residual"]),
            residual_history=list(info["residual_history"]),
            load_steps=int(info["load_steps"]),
            stress=stress,
            membrane_forces=forces,
            reactions=reactions,
            load_factor=float(info["load_factor"]),
            time_s=time.perf_counter() - t0,
            info=info,
            cable_forces=cable_forces,
            cable_slack=cable_slack,
            cable_strain=cable_strain,
        )
        if not res.converged and raise_on_failure:
            raise ConvergenceError(
                f"membrane Newton did not converge: reached load factor {res.load_factor:.4g} after "
                f"{res.iterations} iterations, residual {res.residual:.3g} N",
                iterations=res.iterations,
                residual=res.residual,
            )
        return res

    # -- derivatives --------------------------------------------------------------------------
    def energy(self, x, **loads):
        """Total potential (J) at positions ``x`` (n, 3); loads as in :meth:`solve`.

        Raises InputError for loads without a potential (area load per current area, follower
        pressure on a free rim).
        """
        L = self._loads(**loads)
        if not L.conservative:
            raise InputError("energy: the area load (per current area) and the free-rim follower pressure have no potential")
        return self._core.energy(self._x(x), L)

    def gradient(self, x, **loads):
        """Residual ``f_int - f_ext`` (3n,), N: the gradient of the potential when it exists.

        At fixed rim dofs under the volume pressure model this is the gradient of ``-p V``, not
        the support reaction (see ``MembraneResult.reactions``); at free dofs both agree.
        """
        return self._core.residual(self._x(x), self._loads(**loads))

    def hessian(self, x, **loads):
        """Exact tangent d(gradient)/dx as scipy CSR (3n, 3n), N/m (non-symmetric for non-conservative loads)."""
        r, c, v = self._core.tangent(self._x(x), self._loads(**loads))
        m = 3 * self.num_vertices
        return sp.csr_matrix((v, (r, c)), shape=(m, m))

    def _csr(self, key, r, c, v, shape):
        """CSR matrix of the triplets (r, c, v) (duplicates summed), its structure cached under
        ``key`` and reused while the same (r, c) come again: the FEM's sparsity patterns repeat
        from one solve to the next, so only the values are summed (O(nnz), no sort)."""
        r, c, v = np.asarray(r), np.asarray(c), np.asarray(v, dtype=float)
        cached = self._patterns.get(key)
        if cached is None or cached[0] != shape or not (np.array_equal(cached[1], r) and np.array_equal(cached[2], c)):
            lin = r.astype(np.int64) * shape[1] + c
            unique, inverse = np.unique(lin, return_inverse=True)
            rows = unique // shape[1]
            indptr = np.zeros(shape[0] + 1, dtype=np.int64)
            np.cumsum(np.bincount(rows, minlength=shape[0]), out=indptr[1:])
            index_dtype = np.int32 if max(len(unique), shape[1]) < 2**31 else np.int64
            cached = (shape, r.copy(), c.copy(), inverse.ravel(), (unique % shape[1]).astype(index_dtype),
                      indptr.astype(index_dtype))
            self._patterns[key] = cached
        _, _, _, inverse, indices, indptr = cached
        data = np.bincount(inverse, weights=v, minlength=len(indices))
        A = sp.csr_matrix((data, indices, indptr), shape=shape, copy=False)
        A.has_sorted_indices = True
        return A

    def sensitivities(self, x, **loads):
        """Derivatives of the residual (3n,) at state ``x`` with respect to the parameters.

        Returns
        -------
        dict
            ``"thickness"``: (3n, f) CSR; ``"pressure"``: (3n,); ``"area_load"``: (3n,);
            ``"rest_vertices"``: (3n, 3n) CSR (columns: flattened rest coordinates);
            ``"rest_scale"``: (3n,), derivative w.r.t. r for rest vertices ``r * rest_vertices``
            (scaling about the origin) at r = 1; with cables ``"cable_EA"`` (3n, m) CSR, N/N, and
            ``"cable_rest_length"`` (3n, m) CSR, N/m (the cables' rest lengths are not moved by
            ``rest_vertices``: they are their own parameters).
        """
        x = self._x(x)
        L = self._loads(**loads)
        m, f = 3 * self.num_vertices, len(self.triangles)
        dt = self._csr("thickness", *self._core.sens_thickness(x, L), (m, f))
        dX = self._csr("rest_vertices", *self._core.sens_rest(x, L), (m, m))
        out = {
            "thickness": dt,
            "pressure": self._core.sens_pressure(x, L),
            "area_load": self._core.sens_area_load(x),
            "rest_vertices": dX,
            "rest_scale": dX @ self.rest_vertices.ravel(),
        }
        if self.num_cables:
            nc = self.num_cables
            r, c, v = self._core.sens_cable_EA(x, L)
            out["cable_EA"] = sp.csr_matrix((v, (r, c)), shape=(m, nc))
            r, c, v = self._core.sens_cable_rest_length(x, L)
            out["cable_rest_length"] = sp.csr_matrix((v, (r, c)), shape=(m, nc))
        return out

    def pullback(self, x, lam, **loads):
        """Products ``lam . dR/dtheta`` of a vector ``lam`` (3n,) or (n, 3) with the residual
        sensitivities at state ``x``: the transposes of the matrices of :meth:`sensitivities` applied
        to ``lam``, computed element by element without forming them (one adjoint gradient).

        Returns
        -------
        dict
            ``"thickness"`` (f,) N/m per m of thickness times ``lam``; ``"rest_vertices"`` (3n,)
            (flattened rest coordinates); ``"pressure"`` (float); with cables ``"cable_EA"`` (m,) and
            ``"cable_rest_length"`` (m,).
        """
        lam = np.asarray(lam, dtype=float).reshape(-1)
        if lam.shape != (3 * self.num_vertices,) or not np.all(np.isfinite(lam)):
            raise InputError(f"pullback: lam must be finite with {3 * self.num_vertices} entries")
        t, rest, p, ea, l0 = self._core.pullback(self._x(x), self._loads(**loads), lam)
        out = {"thickness": np.asarray(t), "rest_vertices": np.asarray(rest).ravel(), "pressure": float(p)}
        if self.num_cables:
            out["cable_EA"], out["cable_rest_length"] = np.asarray(ea), np.asarray(l0)
        return out

    def cable_forces(self, x, **loads):
        """Axial force of each cable (m,), N (>= 0), at positions ``x``; loads as in :meth:`solve`."""
        return np.asarray(self._core.cable_forces(self._x(x), self._loads(**loads)), dtype=float)

    def adjoint(self, rhs):
        """Solve ``K^T lam = rhs`` on the free dofs with the tangent of the last converged solve.

        Parameters
        ----------
        rhs : (3n,) or (n, 3) array

        Returns
        -------
        (n, 3) ndarray
            ``lam``, zero at fixed dofs.
        """
        if self._last is None:
            raise InputError("adjoint: no converged solve on this model yet")
        b = np.asarray(rhs, dtype=float).reshape(-1)
        if b.shape != (3 * self.num_vertices,) or not np.all(np.isfinite(b)):
            raise InputError(f"adjoint: rhs must be finite with {3 * self.num_vertices} entries")
        return self._core.adjoint(b).reshape(-1, 3)


def simulate_membrane(*, rest_vertices, triangles, fixed, E, nu, fixed_dofs=None, pressure_model="auto", wrinkling=False,
                      cables=None, **solve_kwargs):
    """One-shot twin of :class:`MembraneModel` ``.solve``: build the model and solve once.

    Parameters are those of :class:`MembraneModel` and :meth:`MembraneModel.solve`.

    Returns
    -------
    MembraneResult

    Examples
    --------
    >>> import numpy as np
    >>> rest = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [0.5, 0.5, 0]], float)
    >>> tris = [[0, 1, 4], [1, 2, 4], [2, 3, 4], [3, 0, 4]]
    >>> res = simulate_membrane(rest_vertices=rest, triangles=tris, fixed=[0, 1, 2, 3], E=1e6, nu=0.3,
    ...                         thickness=1e-3, pressure=100.0)
    >>> res.converged, res.load_steps
    (True, 1)
    """
    model = MembraneModel(
        rest_vertices=rest_vertices, triangles=triangles, fixed=fixed, E=E, nu=nu, fixed_dofs=fixed_dofs,
        pressure_model=pressure_model, wrinkling=wrinkling, cables=cables
    )
    return model.solve(**solve_kwargs)
