"""Best fit of force densities to a target surface, with an exact adjoint gradient (SI units).

The objective is ``f(q) = sum_i ||X_i(q) - S_i||^2`` over the free vertices, ``X(q)`` the
equilibrium of :mod:`compas_pneuform.equilibrium` (with follower pressure and area load) and
``S_i`` either the closest point of ``X_i`` on the triangulated target, recomputed at every
evaluation (``objective="surface"``; the gradient of the squared distance to a surface is exactly
``2 (X - S)``), or the target vertex ``i`` (``objective="vertex"``).

Gradient: with ``R(x, q) = 0`` the equilibrium residual and ``K = dR/dx`` its full tangent
(force density stiffness minus the load stiffness of pressure and weight),
``df/dq = -(dR/dq)^T K^-T 2 (X - S)``: one extra sparse solve with the transposed factor per
evaluation. For edge ``e = (i, j)``, ``(dR/dq_e)^T lam = (lam_i - lam_j) . (x_i - x_j)``.
Note: the paper's gradient ``-D^-1 C^T diag(Cx)`` freezes the loads, which is wrong whenever the
loads follow the geometry (measured 13-57 % off at useful pressures).

All optimisers work on ``s = log q`` (positive q, tension only, scale-free steps; ``qbounds`` map
to bounds on ``s``). The default ``method="trf"`` treats the fit as the least-squares problem it is:
scipy's bounded trust-region reflective Gauss-Newton with a *matrix-free* exact Jacobian
(``J v = -K^-1 (dR/dq) (q v)`` and ``J^T u = -q (dR/dq)^T K^-T u``, applied with the one
factorisation of ``K`` per equilibrium, solved by LSMR). The surface residual of vertex ``i`` is its
signed distance to the target, whose derivative is the unit direction ``(X - S) / |X - S|``.
On a spherical cap it reaches 1e-12 m in 45 evaluations where L-BFGS-B needs ~1000.
``method="lbfgsb"`` (L-BFGS-B on f and its adjoint gradient) and ``method="gd"`` (the paper's
gradient descent ``q <- q - lambda grad f``, projected on the bounds, step halved whenever ``f``
would rise) are kept for comparison. Every equilibrium is warm-started from the previous one.
"""

import time
from typing import NamedTuple

import numpy as np
from scipy.optimize import least_squares, minimize, minimize_scalar
from scipy.sparse.linalg import LinearOperator

from .equilibrium import EquilibriumResult, FDMData
from .errors import ConvergenceError, InputError, NoEquilibriumError
from .geometry import TriangleSurface

__all__ = ["FitResult", "fit_forcedensities"]


class FitResult(NamedTuple):
    """Result of :func:`fit_forcedensities` (SI units).

    forcedensities (m,) N/m; vertices (n, 3) m; forces (m,) N; lengths (m,) m; reactions (n, 3) N;
    deviation (n,) distance of every vertex to the target surface, m; converged; iterations;
    objective (sum of squared distances, m^2); gradient_norm (max |df/dq|, m^2 per N/m);
    history (objective per iteration); equilibrium (EquilibriumResult of the final q); time_s.
    """

    forcedensities: np.ndarray
    vertices: np.ndarray
    forces: np.ndarray
    lengths: np.ndarray
    reactions: np.ndarray
    deviation: np.ndarray
    converged: bool
    iterations: int
    objective: float
    gradient_norm: float
    history: list
    equilibrium: EquilibriumResult
    time_s: float


class _Problem:
    """Objective and exact gradient of the fit; keeps the last equilibrium as warm start."""

    def __init__(self, data, surface, target, objective, loads):
        self.data, self.surface, self.target, self.objective = data, surface, target, objective
        self.loads = loads  # dict(pressure=, area_load=, point_loads=)
        self.x = None
        self.evaluations = 0

    def solve(self, q):
        self.data.update_forcedensities(q)
        res, state = self.data.solve(x0=self.x, return_state=True, **self.loads)
        if not res.converged:
            raise ConvergenceError("equilibrium did not converge", residual=res.residual)
        self.x = res.vertices
        return res, state

    def residuals(self, x):
        """Residual vector r (sum r^2 = f) and the unit directions U (nf, 3) with dr_i/dX_i = U_i.

        For ``objective="vertex"`` r is ``(X - T)`` over the free vertices (U is None).
        """
        free = self.data.free
        if self.objective == "vertex":
            return (x[free] - self.target[free]).ravel(), None
        s, dist, face = self.surface.closest(x[free])
        d = x[free] - s
        nrm = self.surface.normals[face]
        sign = np.where(np.einsum("ij,ij->i", d, nrm) < 0, -1.0, 1.0)
        pos = dist > 0
        U = nrm.copy()
        U[pos] = sign[pos, None] * d[pos] / dist[pos, None]
        return sign * dist, U

    def value_and_grad(self, q):
        """f (m^2), df/dq (m,) and the equilibrium at force densities q."""
        self.evaluations += 1
        res, state = self.solve(q)
        x = res.vertices
        r, U = self.residuals(x)
        g = np.zeros_like(x)
        g[self.data.free] = 2.0 * (r.reshape(-1, 3) if U is None else r[:, None] * U)
        lam = self.data.adjoint(state, g, pressure=self.loads["pressure"], area_load=self.loads["area_load"])
        return float(r @ r), -self.data.dresidual_dq_T(x, lam), res

    def jacobian(self, state, q, U):
        """Matrix-free Jacobian dr/ds (s = log q) at the equilibrium ``state``."""
        data, free, x = self.data, self.data.free, state.x
        solve = data.tangent_solver(state, pressure=self.loads["pressure"], area_load=self.loads["area_load"])
        nf, m = len(free), len(q)
        rows = 3 * nf if U is None else nf

        def matvec(v):
            dx = -solve(data.dresidual_dq(x, q * np.ravel(v))[free])
            return dx.ravel() if U is None else np.einsum("ij,ij->i", U, dx)

        def rmatvec(u):
            u = np.ravel(u)
            g = u.reshape(-1, 3) if U is None else u[:, None] * U
            lam = np.zeros_like(x)
            lam[free] = solve(g, trans=True)
            return -q * data.dresidual_dq_T(x, lam)

        return LinearOperator((rows, m), matvec=matvec, rmatvec=rmatvec, dtype=float)


def _check(objective, method, target_vertices, n):
    if objective not in ("surface", "vertex"):
        raise InputError(f"objective must be 'surface' or 'vertex', got {objective!r}")
    if method not in ("trf", "lbfgsb", "gd"):
        raise InputError(f"method must be 'trf', 'lbfgsb' or 'gd', got {method!r}")
    if objective == "vertex" and len(target_vertices) != n:
        raise InputError(f"objective='vertex' needs one target vertex per network vertex ({n}), "
                         f"got {len(target_vertices)}")


def _initial_q(problem, m, scale, bounds):
    """Best uniform q (1-D bounded search on log q around the estimate ``scale``)."""
    lo, hi = np.log(scale) - np.log(1e3), np.log(scale) + np.log(1e3)
    lo, hi = max(lo, bounds[0]), min(hi, bounds[1])

    def f(s):
        try:
            return problem.value_and_grad(np.full(m, np.exp(s)))[0]
        except (NoEquilibriumError, ConvergenceError):
            problem.x = None
            return np.inf

    r = minimize_scalar(f, bounds=(lo, hi), method="bounded", options={"xatol": 0.02})
    problem.x = None
    return np.full(m, float(np.exp(r.x)))


def fit_forcedensities(*, vertices, edges, fixed, faces=(), target_vertices, target_triangles=None,
                       pressure=0.0, area_load=0.0, point_loads=None, q0=None, qbounds=(1e-6, None),
                       objective="surface", method="trf", maxiter=500, tol=1e-9, progress=False,
                       callback=None, step=None):
    """Fit force densities so that the loaded equilibrium matches a target surface.

    Parameters
    ----------
    vertices : (n, 3) float
        Start geometry (m); the fixed vertices stay here.
    edges : (m, 2) int
    fixed : (k,) int
    faces : sequence of sequence of int
        Loaded faces (pressure and area load act on them).
    target_vertices : (t, 3) float
        Target surface vertices (m); with ``objective="vertex"``, one per network vertex.
    target_triangles : (f, 3) int, optional
        Triangles of the target (needed for ``objective="surface"`` and for ``deviation``;
        without them the deviation is the vertex-to-vertex distance).
    pressure : float
        Pa, follower, along the face normals.
    area_load : float
        N/m^2 in -z per current area (concrete: thickness * density * 9.81).
    point_loads : (n, 3) float, optional
        N.
    q0 : (m,) float, optional
        Start force densities (N/m); default: the best uniform value (1-D search).
    qbounds : (float or None, float or None)
        Bounds on q in N/m; the lower bound must be > 0 (tension only).
    objective : {"surface", "vertex"}
    method : {"trf", "lbfgsb", "gd"}
        Gauss-Newton trust region (default), L-BFGS-B, or the paper's gradient descent.
    maxiter : int
        Optimiser iterations (for ``"trf"``: equilibrium evaluations).
    tol : float
        Relative tolerance: stop when f drops by less than ``tol * f`` in an iteration, the step
        in log q is below ``tol``, or the gradient (w.r.t. log q, relative to f) is below ``tol``.
    progress : bool
        Show a tqdm progress bar.
    callback : callable, optional
        ``callback(iteration, q, f)`` after every iteration.
    step : float, optional
        Step ``lambda`` of ``method="gd"`` (default: 10 % change of q in the first step).

    Returns
    -------
    FitResult

    Examples
    --------
    Recover known force densities of a loaded cable net (vertex objective):

    >>> import numpy as np
    >>> from compas_pneuform.equilibrium import solve_equilibrium
    >>> x = np.array([[0.0, 0, 0], [1, 0, 0], [2, 0, 0], [3, 0, 0]])
    >>> e, fixed = [[0, 1], [1, 2], [2, 3]], [0, 3]
    >>> loads = np.array([[0, 0, 0], [0, 0, -1.0], [0, 0, -2.0], [0, 0, 0]])
    >>> target = solve_equilibrium(vertices=x, edges=e, fixed=fixed, forcedensities=[2.0, 3.0, 4.0],
    ...                            point_loads=loads).vertices
    >>> r = fit_forcedensities(vertices=x, edges=e, fixed=fixed, target_vertices=target,
    ...                        point_loads=loads, objective="vertex", q0=[1.0, 1.0, 1.0])
    >>> r.converged, np.round(r.forcedensities, 4)
    (True, array([2., 3., 4.]))
    """
    t0 = time.perf_counter()
    data = FDMData.from_params(vertices=vertices, edges=edges, fixed=fixed, forcedensities=np.ones(len(edges)),
                               faces=faces)
    n, m = len(data.xyz), len(data.edges)
    tv = np.asarray(target_vertices, dtype=float)
    if tv.ndim != 2 or tv.shape[1] != 3 or not np.isfinite(tv).all():
        raise InputError("target_vertices must be a finite (t, 3) array")
    _check(objective, method, tv, n)
    surface = None
    if target_triangles is not None and len(target_triangles):
        surface = TriangleSurface(tv, target_triangles)
    elif objective == "surface":
        raise InputError("objective='surface' needs target_triangles")
    lo = 1e-12 if qbounds[0] is None else float(qbounds[0])
    hi = None if qbounds[1] is None else float(qbounds[1])
    if lo <= 0:
        raise InputError("qbounds[0] must be > 0 (tension only)")
    if hi is not None and hi <= lo:
        raise InputError("qbounds[1] must be larger than qbounds[0]")
    loads = dict(pressure=float(pressure), area_load=float(area_load), point_loads=point_loads)
    problem = _Problem(data, surface, tv, objective, loads)
    sbounds = (np.log(lo), np.inf if hi is None else np.log(hi))

    if q0 is None:
        span = float(np.linalg.norm(tv.max(0) - tv.min(0)))
        intensity = abs(pressure) + abs(area_load)
        if point_loads is not None:
            intensity += float(np.abs(point_loads).sum()) / max(span ** 2, 1e-300)
        if intensity == 0:
            q = np.ones(m)
        else:
            q = _initial_q(problem, m, intensity * span / 4.0, sbounds)
    else:
        q = np.asarray(q0, dtype=float).ravel()
        if q.shape != (m,):
            raise InputError(f"q0 must have one value per edge ({m}), got {q.size}")
    q = np.clip(q, lo, hi)

    f0, _, res0 = problem.value_and_grad(q)
    fscale = max(f0, 1e-300)
    history = []
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=maxiter, desc="fit q", unit="it")
    best = {"f": np.inf, "s": np.log(q), "size": len(problem.residuals(res0.vertices)[0])}

    def fun(s):
        qq = np.exp(s)
        try:
            f, g, _ = problem.value_and_grad(qq)
        except (NoEquilibriumError, ConvergenceError):
            problem.x = None
            return 1e3 * max(best["f"] / fscale, 1.0), np.zeros_like(s)
        if f < best["f"]:
            best["f"], best["s"] = f, s.copy()
        return f / fscale, g * qq / fscale

    def after_iteration(s):
        history.append(best["f"])
        if bar is not None:
            bar.update(1)
            bar.set_postfix(f=f"{best['f']:.3e}")
        if callback is not None:
            callback(len(history), np.exp(s), best["f"])

    if method == "trf":
        converged, iterations = _trust_region(problem, q, sbounds, maxiter, tol, best, after_iteration)
    elif method == "lbfgsb":
        r = minimize(fun, np.log(q), jac=True, method="L-BFGS-B", bounds=[sbounds] * m, callback=after_iteration,
                     options={"maxiter": maxiter, "ftol": tol, "gtol": tol, "maxcor": 20})
        converged = bool(r.success)
        iterations = int(r.nit)
    else:
        converged, iterations = _gradient_descent(problem, q, lo, hi, maxiter, tol, step, best, after_iteration)
    if bar is not None:
        bar.close()

    q = np.exp(best["s"])
    f, g, res = problem.value_and_grad(q)
    x = res.vertices
    if surface is not None:
        deviation = surface.closest(x)[1]
    else:
        deviation = np.linalg.norm(x - tv, axis=1)
    return FitResult(q, x, res.forces, res.lengths, res.reactions, deviation, converged, iterations, f,
                     float(np.abs(g).max()), history, res, time.perf_counter() - t0)


def _gradient_descent(problem, q, lo, hi, maxiter, tol, step, best, after_iteration):
    """The paper's q <- q - lambda grad f, projected on the bounds; lambda halves if f would rise."""
    f, g, _ = problem.value_and_grad(q)
    best["f"], best["s"] = f, np.log(q)
    lam = step if step is not None else 0.1 * float(np.abs(q).max()) / max(float(np.abs(g).max()), 1e-300)
    for it in range(1, maxiter + 1):
        while True:
            qn = np.clip(q - lam * g, lo, hi)
            try:
                fn, gn, _ = problem.value_and_grad(qn)
            except (NoEquilibriumError, ConvergenceError):
                problem.x = None
                fn = np.inf
            if fn <= f:
                break
            lam *= 0.5
            if lam * float(np.abs(g).max()) < 1e-14 * float(np.abs(q).max()):
                return True, it - 1  # no descent possible along -grad: stationary to precision
        q, decrease, f, g = qn, f - fn, fn, gn
        best["f"], best["s"] = f, np.log(q)
        after_iteration(best["s"])
        if decrease <= tol * f or f == 0.0:
            return True, it
    return False, maxiter


def _trust_region(problem, q, sbounds, maxiter, tol, best, after_iteration):
    """Bounded Gauss-Newton (scipy least_squares 'trf' + LSMR) with the matrix-free exact Jacobian."""
    cache = {}
    m = len(q)

    def fun(s):
        try:
            res, state = problem.solve(np.exp(s))
        except (NoEquilibriumError, ConvergenceError):
            problem.x = None
            cache.clear()
            # a rejected trial: a large finite residual makes the trust region shrink
            return np.full(best["size"], 1e3 * (np.sqrt(best["f"]) + 1.0))
        r, U = problem.residuals(res.vertices)
        best["size"] = len(r)
        cache.update(s=s.copy(), state=state, U=U)
        f = float(r @ r)
        if f < best["f"]:
            best["f"], best["s"] = f, s.copy()
        after_iteration(s)
        return r

    def jac(s):
        if "s" not in cache or not np.array_equal(cache["s"], s):
            fun(s)
        return problem.jacobian(cache["state"], np.exp(s), cache["U"])

    s0 = np.clip(np.log(q), sbounds[0] + 1e-9, sbounds[1] - 1e-9)
    r = least_squares(fun, s0, jac=jac, method="trf", tr_solver="lsmr", bounds=([sbounds[0]] * m, [sbounds[1]] * m),
                      ftol=tol, xtol=tol, gtol=tol, max_nfev=maxiter)
    return bool(r.status > 0), int(r.nfev)
