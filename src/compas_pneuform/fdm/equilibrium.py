"""Force density equilibrium with follower pressure and area loads (SI units: m, N, Pa).

The residual of the free vertices is ``R(x) = C^T Q C x - P(x)`` with ``P`` the point loads plus the
face loads of :mod:`compas_pneuform.fdm.loads`. Without pressure and area load ``P`` is constant and the
equilibrium is one sparse linear solve (one factorisation of ``D = C_N^T Q C_N``, three right-hand
sides). With them, Newton's method on ``R`` uses the exact tangent ``K = D (x) I_3 - dP/dx``, a
backtracking line search and, if a full step fails, continuation in the load factor (pressure and
area load scaled together) with step halving. Above the pressure ceiling (a limit point; for fixed
``q`` roughly ``2 q / a`` with ``a`` the half span) no equilibrium exists: the continuation stalls,
or the determinant of ``K`` changes sign, or (``q > 0``) a real eigenvalue of ``K`` turns negative
(a pair crossing zero together leaves the determinant's sign unchanged), and
:class:`~compas_pneuform.errors.NoEquilibriumError` is raised with the last load that was reached. A NaN mesh is never returned.
Where the symmetric part of ``K`` is positive definite (a Cholesky factorisation exists) both
tests are certified without being computed: every eigenvalue then has a positive real part.

Sparsity patterns are built once per network in :class:`FDMData` (like compas_fd's
``FDNumericalData``); changing ``q`` only refreshes values.
"""

from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from scipy.sparse import coo_matrix, csc_matrix
from scipy.sparse.linalg import splu

from .._core import SparseCholesky
from ..errors import ConvergenceError, InputError, NoEquilibriumError
from .loads import FaceLoads, SparsePattern
from .stability import _det_sign, _factor_spd, _negative_eigenvalues  # noqa: F401 (eq._det_sign, eq._factor_spd)
from .singular import factor_or_raise
from .singular import singular_error
from .singular import singular_vertices

__all__ = ["EquilibriumResult", "FDMData", "solve_equilibrium"]

MIN_LOAD_STEP = 1e-3  # smallest continuation step, relative to the load factor reached


class EquilibriumResult(NamedTuple):
    """Equilibrium of a force density network (SI units).

    vertices (n, 3) m; forces (m,) N (tension positive); lengths (m,) m; reactions (n, 3) N, the
    forces the supports apply (zero at free vertices); residual: max norm of the free residual (N);
    iterations: linear solves (Newton iterations); load_steps: accepted continuation steps
    (0 for a single linear solve); converged.
    """

    vertices: np.ndarray
    forces: np.ndarray
    lengths: np.ndarray
    reactions: np.ndarray
    residual: float
    iterations: int
    load_steps: int
    converged: bool


@dataclass
class _State:
    x: np.ndarray
    lam: float = 0.0
    lu: object = None  # factor of K (3nf) at x, or None
    lu_x: np.ndarray = None  # the x at which lu was computed
    dlu: object = None  # factor of D (nf), when the loads do not follow the geometry
    negative: tuple = (0, 0)  # _negative_eigenvalues of K at x (K = D (x) I_3 > 0 at the start)


@dataclass
class FDMData:
    """Numerical data of a force density network, built once and updated in place.

    Parameters
    ----------
    vertices : (n, 3) float
    edges : (m, 2) int
    fixed : (k,) int
    forcedensities : (m,) float
    faces : sequence of sequence of int, optional
        Loaded faces (for pressure / area load).

    Examples
    --------
    >>> import numpy as np
    >>> data = FDMData.from_params(vertices=[[0, 0, 0], [1, 0, 0], [2, 0, 0]],
    ...                            edges=[[0, 1], [1, 2]], fixed=[0, 2], forcedensities=[1.0, 1.0])
    >>> r = data.solve(point_loads=np.array([[0, 0, 0], [0, 0, -1.0], [0, 0, 0]]))
    >>> round(float(r.vertices[1, 2]), 6)
    -0.5
    """

    xyz: np.ndarray
    edges: np.ndarray
    fixed: np.ndarray
    free: np.ndarray
    q: np.ndarray
    faces: list = field(default_factory=list)

    @classmethod
    def from_params(cls, *, vertices, edges, fixed, forcedensities, faces=()):
        x = np.array(vertices, dtype=float)
        if x.ndim != 2 or x.shape[1] != 3:
            raise InputError(f"vertices must be an (n, 3) array, got shape {x.shape}")
        bad = np.flatnonzero(~np.isfinite(x).all(axis=1))
        if len(bad):
            raise InputError(f"vertex {bad[0]} has a non-finite coordinate")
        n = len(x)
        e = np.array(edges, dtype=np.int64).reshape(-1, 2)
        if len(e) == 0:
            raise InputError("the network has no edges")
        if e.min() < 0 or e.max() >= n:
            i = int(np.argmax((e < 0).any(1) | (e >= n).any(1)))
            raise InputError(f"edge {i} refers to a vertex index outside 0..{n - 1}")
        if np.any(e[:, 0] == e[:, 1]):
            raise InputError(f"edge {int(np.argmax(e[:, 0] == e[:, 1]))} connects a vertex to itself")
        fixed = np.unique(np.array(fixed, dtype=np.int64).ravel())
        if len(fixed) == 0:
            raise InputError("no fixed vertices (supports): the equilibrium is undetermined")
        if fixed.min() < 0 or fixed.max() >= n:
            raise InputError(f"fixed vertex index outside 0..{n - 1}")
        mask = np.ones(n, bool)
        mask[fixed] = False
        free = np.flatnonzero(mask)
        degree = np.bincount(e.ravel(), minlength=n)
        lonely = free[degree[free] == 0]
        if len(lonely):
            raise InputError(f"free vertex {lonely[0]} is not connected to any edge")
        data = cls(x, e, fixed, free, np.zeros(len(e)), list(faces))
        data._build()
        data.update_forcedensities(forcedensities)
        return data

    def _build(self):
        n, nf = len(self.xyz), len(self.free)
        self.fidx = np.full(n, -1, dtype=np.int64)
        self.fidx[self.free] = np.arange(nf)
        u, v = self.fidx[self.edges[:, 0]], self.fidx[self.edges[:, 1]]
        eid = np.arange(len(self.edges))
        rows = np.concatenate([u, v, u, v])
        cols = np.concatenate([u, v, v, u])
        sign = np.concatenate([np.ones(2 * len(eid)), -np.ones(2 * len(eid))])
        ids = np.concatenate([eid] * 4)
        keep = (rows >= 0) & (cols >= 0)
        self._d_rows, self._d_cols = rows[keep], cols[keep]
        self._d_sign, self._d_edge = sign[keep], ids[keep]
        self.loads = FaceLoads(self.faces, n) if len(self.faces) else None
        self._kpat = None
        self._kchol = None  # Cholesky analysis of the symmetric part of K (see _definite_part)

    def _newton_pattern(self):
        if self._kpat is None:
            ax = np.arange(3)
            rows = [(3 * self._d_rows[:, None] + ax).ravel()]
            cols = [(3 * self._d_cols[:, None] + ax).ravel()]
            if self.loads is not None:
                lr = 3 * self.fidx[self.loads.rows // 3] + self.loads.rows % 3
                lc = 3 * self.fidx[self.loads.cols // 3] + self.loads.cols % 3
                self._lkeep = (self.fidx[self.loads.rows // 3] >= 0) & (self.fidx[self.loads.cols // 3] >= 0)
                rows.append(lr[self._lkeep])
                cols.append(lc[self._lkeep])
            nd = 3 * len(self.free)
            self._kpat = SparsePattern(np.concatenate(rows), np.concatenate(cols), (nd, nd))
        return self._kpat

    def update_forcedensities(self, q):
        """Set new force densities (m,), refreshing the matrix values only."""
        q = np.asarray(q, dtype=float).ravel()
        if q.shape != (len(self.edges),):
            raise InputError(f"forcedensities must have one value per edge ({len(self.edges)}), got {q.size}")
        if not np.isfinite(q).all():
            raise InputError(f"force density of edge {int(np.argmax(~np.isfinite(q)))} is not finite")
        self.q = q
        self._dvals = q[self._d_edge] * self._d_sign
        self._D = None

    @property
    def D(self):
        """The free-free force density matrix C_N^T Q C_N (CSC, nf x nf)."""
        if self._D is None:
            nf = len(self.free)
            self._D = coo_matrix((self._dvals, (self._d_rows, self._d_cols)), shape=(nf, nf)).tocsc()
        return self._D

    # ------------------------------------------------------------------ residuals
    def internal(self, x):
        """C^T Q C x: (n, 3) sum of the bar forces q (x_i - x_j) at every vertex, in N."""
        u, v = self.edges[:, 0], self.edges[:, 1]
        f = self.q[:, None] * (x[u] - x[v])
        n = len(x)
        out = np.empty((n, 3))
        for a in range(3):
            out[:, a] = np.bincount(u, f[:, a], n) - np.bincount(v, f[:, a], n)
        return out

    def _support_rhs(self):
        """``-D_NF x_F`` (nf, 3): the pull of the supports through the edges with one fixed end."""
        u, v = self.edges[:, 0], self.edges[:, 1]
        fu, fv = self.fidx[u], self.fidx[v]
        b = np.zeros((len(self.free), 3))
        for rows, other in ((fu, v), (fv, u)):
            sel = (rows >= 0) & (self.fidx[other] < 0)
            w = self.q[sel, None] * self.xyz[other[sel]]
            for a in range(3):
                b[:, a] += np.bincount(rows[sel], w[:, a], len(self.free))
        return b

    def external(self, x, pressure, area_load, point_loads):
        p = np.zeros_like(x) if point_loads is None else np.array(point_loads, float)
        if self.loads is not None and (pressure or area_load):
            p = p + self.loads.forces(x, pressure=pressure, area_load=area_load)
        return p

    def _tangent(self, x, pressure, area_load):
        pat = self._newton_pattern()
        vals = [np.repeat(self._dvals, 3)]
        if self.loads is not None:
            jv = self.loads.jacobian_values(x, pressure=pressure, area_load=area_load)
            vals.append(-jv[self._lkeep])
        return pat.matrix(np.concatenate(vals))

    # ------------------------------------------------------------------ solve
    def solve(self, *, x0=None, pressure=0.0, area_load=0.0, point_loads=None, tol=1e-9, maxiter=100,
              continuation=True, return_state=False, stall=0):
        """Equilibrium for the current force densities; see :func:`solve_equilibrium`.

        ``x0`` (n, 3) is a warm start for the free vertices (used only with pressure or area load);
        the fixed vertices always keep the coordinates given to :meth:`from_params`. With ``stall``
        > 0 a Newton solve gives up (as at ``maxiter``) once its residual norm has not halved in
        ``stall`` iterations: for trial points that should fail fast (a damped Newton crawling far
        from an equilibrium); 0, the default: no such limit.
        """
        pressure, area_load = float(pressure), float(area_load)
        if point_loads is not None:
            point_loads = np.asarray(point_loads, float)
            if point_loads.shape != self.xyz.shape or not np.isfinite(point_loads).all():
                raise InputError(f"point_loads must be a finite ({len(self.xyz)}, 3) array")
        if not (np.isfinite(pressure) and np.isfinite(area_load)):
            raise InputError("pressure and area_load must be finite numbers")
        # (no free vertex: nothing moves, the supports carry the loads)
        geometric = self.loads is not None and (pressure != 0.0 or area_load != 0.0) and len(self.free) > 0
        # linear solve: loads independent of the geometry (also the start of continuation)
        x = self.xyz.copy()
        b = self._support_rhs()
        if point_loads is not None:
            b += point_loads[self.free]
        lu = None
        iterations = 0
        if not geometric or x0 is None:
            try:
                lu = _factor_spd(self.D, self)
                sol = lu.solve(b)
            except RuntimeError:
                vertices, why = singular_vertices(self._tangent(x, 0.0, 0.0), self.free)
                raise InputError("the force density matrix is singular at vertices {}: {} (check q and the "
                                 "supports)".format(vertices, why)) from None
            if not np.isfinite(sol).all():
                raise InputError("the force density matrix is singular (check q and the supports)")
            x[self.free] = sol
            iterations = 1
        if not geometric:
            state = _State(x, 1.0, dlu=lu)
            return self._result(state, pressure, area_load, point_loads, tol, iterations, 0, return_state)
        refsign = 1 if np.all(self.q > 0) else _det_sign(lu if lu is not None else _factor_spd(self.D, self))
        # q > 0: K = D (x) I_3 is positive definite at the start of the path, so any real negative
        # eigenvalue of K at a converged state means the path crossed a limit point (or jumped to a
        # branch beyond one). With q of mixed sign only the determinant sign is compared.
        eigcheck = bool(np.all(self.q > 0))
        start = _State(x, 0.0)
        steps = 0
        if x0 is not None:
            x0 = np.array(x0, float)
            if x0.shape != x.shape or not np.isfinite(x0).all():
                raise InputError(f"x0 must be a finite ({len(x)}, 3) array")
            xw = x.copy()
            xw[self.free] = x0[self.free]
            st, its = self._newton(_State(xw, 1.0), 1.0, pressure, area_load, point_loads, tol, maxiter, refsign,
                                   eigcheck, stall)
            iterations += its
            if st is not None:
                return self._result(st, pressure, area_load, point_loads, tol, iterations, 1, return_state)
            # warm start failed: continuation from the linear solution
            try:
                x[self.free] = _factor_spd(self.D, self).solve(b)
            except RuntimeError:  # q far out (a trial step): no start, no equilibrium found
                raise ConvergenceError("the force density matrix is singular at these force densities (q from "
                                       f"{self.q.min():.3g} to {self.q.max():.3g} N/m)", iterations=iterations) from None
            iterations += 1
            start = _State(x, 0.0)
        state, dlam = start, 1.0
        while state.lam < 1.0:
            target = min(1.0, state.lam + dlam)
            st, its = self._newton(state, target, pressure, area_load, point_loads, tol, maxiter, refsign,
                                   eigcheck, stall)
            iterations += its
            if st is not None:
                state = st
                steps += 1
                dlam *= 1.5
                continue
            if not continuation:
                # residual (N) of the last accepted state under the load that failed
                with np.errstate(over="ignore", invalid="ignore"):  # may be inf far out: said so in the message
                    rfail = float(np.abs(self._free_residual(state.x, target * pressure, target * area_load,
                                                             point_loads)[0]).max())
                raise ConvergenceError(
                    f"Newton did not converge for pressure {pressure:g} Pa / area load {area_load:g} N/m^2 "
                    f"(residual {rfail:.3g} N; try continuation=True)", iterations=iterations, residual=rfail)
            dlam *= 0.5
            if dlam < MIN_LOAD_STEP * max(state.lam, 0.01):
                what, val = ("pressure", pressure) if pressure else ("area load", area_load)
                limit = state.lam * val
                raise NoEquilibriumError(
                    f"no equilibrium for {what} {val:g}: the load ceiling for these force densities is about "
                    f"{limit:.6g} (raise q or lower the {what})", limit=limit)
        return self._result(state, pressure, area_load, point_loads, tol, iterations, steps, return_state)

    def _definite_part(self, K):
        """True if the symmetric part of the tangent ``K`` (CSR on the Newton pattern) is positive
        definite (a Cholesky factor exists): then ``x^T K x > 0`` for every ``x``, so every eigenvalue
        of ``K`` has a positive real part, which certifies what the determinant sign and the
        eigenvalues nearest zero would be checked for, at the cost of one Cholesky factorisation.
        False (those checks decide) when it is not, or the pattern is not symmetric."""
        t = self._newton_pattern().transposed()
        if t is None:
            return False
        S = csc_matrix((0.5 * (K.data + K.data[t]), K.indices, K.indptr), shape=K.shape)  # symmetric: CSR = CSC
        like = getattr(self, "_kchol", None)
        chol = SparseCholesky(S, like=like)
        if like is None:
            self._kchol = chol
        return chol.factorize(S)

    def _scale(self, x, P):
        lengths = np.linalg.norm(x[self.edges[:, 0]] - x[self.edges[:, 1]], axis=1)
        return max(float(np.abs(self.q * lengths).max()), float(np.abs(P).max()), 1e-300)

    def _free_residual(self, x, p, w, point_loads):
        P = self.external(x, p, w, point_loads)
        return (self.internal(x) - P)[self.free], P

    def _newton(self, state, lam, pressure, area_load, point_loads, tol, maxiter, refsign, eigcheck=False, stall=0):
        """Newton at load factor ``lam`` from ``state``; returns (_State or None, iterations).

        ``refsign`` is the sign of det K at the start of the path; a converged state whose tangent
        has another determinant sign, or (with ``eigcheck``) more real negative eigenvalues than the
        tangent at ``state`` that did not come from complex pairs, lies beyond a limit point and is
        rejected (None). With ``stall`` > 0, None once the residual norm has not halved in the last
        ``stall`` iterations.
        """
        p, w = lam * pressure, lam * area_load
        x = state.x.copy()
        with np.errstate(over="ignore", invalid="ignore"):  # a start far out is rejected below
            R, P = self._free_residual(x, p, w, point_loads)
            rn = np.linalg.norm(R)
        lu, lux = None, None
        norms = [rn]  # residual norm after every step
        for it in range(1, maxiter + 1):
            if not np.isfinite(rn):
                return None, it
            if np.abs(R).max() <= tol * self._scale(x, P):
                negative = state.negative
                if lu is not None and self._definite_part(Kr):
                    # every eigenvalue of K has a positive real part: det K > 0, none real negative
                    if refsign != 1:
                        return None, it
                    negative = (0, 0)
                elif lu is not None:
                    if _det_sign(lu) != refsign:
                        return None, it  # passed a limit point: unstable branch
                    if eigcheck:
                        negative = _negative_eigenvalues(K, lu) or state.negative
                        if negative[0] > state.negative[0] and negative[1] > state.negative[1]:
                            return None, it  # an even number of real eigenvalues crossed zero
                return _State(x, lam, lu, lux, negative=negative), it - 1
            if stall and len(norms) > stall and rn > 0.5 * norms[-1 - stall]:
                return None, it - 1  # a damped crawl: no halving of the residual in `stall` iterations
            try:
                Kr = self._tangent(x, p, w)
                K = Kr.tocsc()
                lu = splu(K, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.1)
            except RuntimeError:
                return None, it
            lux = x.copy()
            dx = -lu.solve(R.ravel()).reshape(-1, 3)
            if not np.isfinite(dx).all():
                return None, it
            alpha = 1.0
            while True:
                xt = x.copy()
                xt[self.free] += alpha * dx
                with np.errstate(over="ignore", invalid="ignore"):  # a trial point far out is rejected below
                    Rt, Pt = self._free_residual(xt, p, w, point_loads)
                    rt = np.linalg.norm(Rt)
                if np.isfinite(rt) and rt <= (1.0 - 1e-4 * alpha) * rn:
                    break
                alpha *= 0.5
                if alpha < 1e-4:
                    return None, it
            x, R, P, rn = xt, Rt, Pt, rt
            norms.append(rn)
        return None, maxiter

    def _result(self, state, pressure, area_load, point_loads, tol, iterations, steps, return_state):
        x = state.x
        P = self.external(x, pressure, area_load, point_loads)
        full = self.internal(x) - P
        residual = float(np.abs(full[self.free]).max()) if len(self.free) else 0.0
        reactions = np.zeros_like(x)
        reactions[self.fixed] = full[self.fixed]
        lengths = np.linalg.norm(x[self.edges[:, 0]] - x[self.edges[:, 1]], axis=1)
        forces = self.q * lengths
        scale = max(float(np.abs(forces).max()), float(np.abs(P).max()), 1e-300)
        converged = residual <= max(tol, 1e-12) * scale
        res = EquilibriumResult(x, forces, lengths, reactions, residual, int(iterations), int(steps), bool(converged))
        return (res, state) if return_state else res

    # ------------------------------------------------------------------ sensitivities
    def tangent_solver(self, state, *, pressure=0.0, area_load=0.0):
        """A function ``solve(rhs, trans=False)`` for ``K dx = rhs`` (or ``K^T``) on the free dofs.

        ``rhs`` and the result are (nf, 3) arrays over the free vertices; ``K = dR/dx`` at the
        equilibrium ``state`` includes the load stiffness of pressure and area load. The
        factorisation is computed once per state and reused. A singular ``K`` raises
        :class:`~compas_pneuform.errors.SingularSystemError` naming its vertices.
        """
        geometric = self.loads is not None and (pressure or area_load)
        if not geometric:
            if state.dlu is None:
                try:
                    state.dlu = _factor_spd(self.D, self)
                except RuntimeError as e:  # singular: its vertices named from D (x) I_3
                    raise singular_error(self._tangent(state.x, 0.0, 0.0), self.free, "adjoint solve", e) from None
            lu = state.dlu
            return lambda rhs, trans=False: lu.solve(np.asarray(rhs, float).reshape(-1, 3))
        if state.lu is None or state.lu_x is None or not np.array_equal(state.lu_x, state.x):
            state.lu = factor_or_raise(self._tangent(state.x, pressure, area_load).tocsc(), self.free, "adjoint solve",
                                       permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.1)
            state.lu_x = state.x.copy()
        lu = state.lu
        return lambda rhs, trans=False: lu.solve(np.asarray(rhs, float).ravel(),
                                                 trans="T" if trans else "N").reshape(-1, 3)

    def adjoint(self, state, g, *, pressure=0.0, area_load=0.0):
        """Solve ``K^T lam = g`` on the free vertices at the equilibrium ``state``.

        ``g`` is (n, 3) (values at fixed vertices are ignored); returns (n, 3), zero at fixed vertices.
        """
        lam = np.zeros_like(state.x)
        solve = self.tangent_solver(state, pressure=pressure, area_load=area_load)
        lam[self.free] = solve(np.asarray(g, float)[self.free], trans=True)
        return lam

    def dresidual_dq(self, x, dq):
        """``(dR/dq) dq`` as (n, 3): edge (i, j) adds ``dq_e (x_i - x_j)`` at i and the opposite at j."""
        u, v = self.edges[:, 0], self.edges[:, 1]
        c = np.asarray(dq, float)[:, None] * (x[u] - x[v])
        n = len(x)
        out = np.empty((n, 3))
        for a in range(3):
            out[:, a] = np.bincount(u, c[:, a], n) - np.bincount(v, c[:, a], n)
        return out

    def dresidual_dq_T(self, x, lam):
        """``(dR/dq)^T lam`` (m,): for edge (i, j), ``(lam_i - lam_j) . (x_i - x_j)``."""
        u, v = self.edges[:, 0], self.edges[:, 1]
        return np.einsum("ij,ij->i", lam[u] - lam[v], x[u] - x[v])


def solve_equilibrium(*, vertices, edges, fixed, forcedensities, faces=(), pressure=0.0, area_load=0.0,
                      point_loads=None, tol=1e-9, maxiter=100, continuation=True, x0=None):
    """Equilibrium of a force density network under point, pressure and area loads.

    Parameters
    ----------
    vertices : (n, 3) float
        Coordinates in m; the fixed vertices stay where they are, the free ones are found
        (``x0``, if given, warm-starts them for the nonlinear solve).
    edges : (m, 2) int
    fixed : (k,) int
        Supported vertices (at least one).
    forcedensities : (m,) float
        Force densities q = force / length, N/m.
    faces : sequence of sequence of int, optional
        Loaded faces; their right-hand normals give the pressure direction.
    pressure : float, optional
        Follower pressure in Pa, normal to the current faces.
    area_load : float, optional
        N/m^2 in -z per current face area (e.g. concrete: thickness * density * 9.81).
    point_loads : (n, 3) float, optional
        Fixed nodal loads in N.
    tol : float, optional
        Convergence: max free residual <= tol * (largest bar force or nodal load).
    maxiter : int, optional
        Newton iterations per load step.
    continuation : bool, optional
        Ramp the load (halving the step on failure) if a full Newton solve fails.

    Returns
    -------
    EquilibriumResult

    Raises
    ------
    NoEquilibriumError
        The load is above the ceiling (limit point); ``.limit`` is the last load reached.
    ConvergenceError
        Newton failed with ``continuation=False``.
    InputError
        Bad arrays (NaN, out-of-range indices, no supports, isolated free vertex).

    Examples
    --------
    A square cable net inflated by 100 Pa:

    >>> from compas.datastructures import Mesh
    >>> mesh = Mesh.from_meshgrid(dx=1.0, nx=4)
    >>> key = {k: i for i, k in enumerate(mesh.vertices())}
    >>> xyz = [mesh.vertex_coordinates(k) for k in mesh.vertices()]
    >>> edges = [(key[u], key[v]) for u, v in mesh.edges()]
    >>> fixed = [key[k] for k in mesh.vertices_on_boundary()]
    >>> faces = [[key[k] for k in mesh.face_vertices(f)] for f in mesh.faces()]
    >>> r = solve_equilibrium(vertices=xyz, edges=edges, fixed=fixed, forcedensities=[100.0] * len(edges),
    ...                       faces=faces, pressure=100.0)
    >>> r.converged, r.load_steps, round(float(r.vertices[:, 2].max()), 3)
    (True, 1, 0.071)
    """
    data = FDMData.from_params(vertices=vertices, edges=edges, fixed=fixed, forcedensities=forcedensities,
                               faces=faces)
    return data.solve(x0=x0, pressure=pressure, area_load=area_load, point_loads=point_loads, tol=tol,
                      maxiter=maxiter, continuation=continuation)
