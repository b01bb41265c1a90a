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
loads follow the geometry (measured 13-57 % off at useful pressures; 24-69 % on a 10 m grid vault
at 200-400 Pa with concrete).

All optimisers work on ``s = log q`` (positive q, tension only, scale-free steps; ``qbounds`` map
to bounds on ``s``). The default ``method="lm"`` treats the fit as the least-squares problem it is:
Levenberg-Marquardt whose step minimises ``||r + J_x dx||^2 + mu ||ds||^2`` subject to the
linearised equilibrium ``K dx + (dR/ds) ds = 0``, solved as one sparse symmetric KKT system
(never forming the dense Jacobian ``dX/dq``). The surface residual of vertex ``i`` is its signed
distance to the target, whose derivative is the unit direction ``(X - S) / |X - S|`` (the
linearised equilibrium is eliminated exactly: ``ds = -(dR/ds)^T lam / mu`` leaves a quasi-definite
system in ``dx, lam``). On a spherical cap this reaches 1e-12 m in a few dozen iterations where
L-BFGS-B needs ~1000. The distance to a polyhedral target is not smooth at its vertices and edges,
which is where the network vertices sit; so when the target has one vertex per network vertex and
no ``q0`` is given, a vertex-to-vertex fit (<= 50 iterations, counted in ``maxiter``) runs first and is kept as the start
if it matches the target vertices (RMS below 1e-5 span) -- e.g. a TNA barrel vault reaches 3e-8 m.
The default start is the best uniform q (bounded 1-D search).
``method="lbfgsb"`` (L-BFGS-B on f and its adjoint gradient) and ``method="gd"`` (the paper's
gradient descent ``q <- q - lambda grad f``, projected on the bounds, step halved whenever ``f``
would rise) are kept for comparison. Every equilibrium is warm-started from the previous one.
"""

import time
from typing import NamedTuple

import numpy as np
from scipy.optimize import minimize, minimize_scalar
from scipy.sparse import bmat, coo_matrix, csr_matrix, identity
from scipy.sparse.linalg import splu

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
        self.continuation = True

    def solve(self, q):
        self.data.update_forcedensities(q)
        res, state = self.data.solve(x0=self.x, return_state=True, continuation=self.continuation, **self.loads)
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


def _check(objective, method, target_vertices, n):
    if objective not in ("surface", "vertex"):
        raise InputError(f"objective must be 'surface' or 'vertex', got {objective!r}")
    if method not in ("lm", "lbfgsb", "gd"):
        raise InputError(f"method must be 'lm', 'lbfgsb' or 'gd', got {method!r}")
    if objective == "vertex" and len(target_vertices) != n:
        raise InputError(f"objective='vertex' needs one target vertex per network vertex ({n}), "
                         f"got {len(target_vertices)}")


def _initial_q(problem, m, scale, bounds):
    """Best uniform q (1-D bounded search on log q around the estimate ``scale``)."""
    lo, hi = np.log(scale) - np.log(100.0), np.log(scale) + np.log(100.0)
    lo, hi = max(lo, bounds[0]), min(hi, bounds[1])
    problem.continuation = False  # near the ceiling: fail fast, the search moves to larger q

    def f(s):
        try:
            return problem.value_and_grad(np.full(m, np.exp(s)))[0]
        except (NoEquilibriumError, ConvergenceError):
            problem.x = None
            return np.inf

    with np.errstate(invalid="ignore"):
        r = minimize_scalar(f, bounds=(lo, hi), method="bounded", options={"xatol": 0.05})
    problem.x = None
    problem.continuation = True
    return np.full(m, float(np.exp(r.x)))


def fit_forcedensities(*, vertices, edges, fixed, faces=(), target_vertices, target_triangles=None,
                       pressure=0.0, area_load=0.0, point_loads=None, q0=None, qbounds=(1e-6, None),
                       objective="surface", method="lm", maxiter=200, tol=1e-9, progress=False,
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
    method : {"lm", "lbfgsb", "gd"}
        Levenberg-Marquardt with sparse KKT steps (default), L-BFGS-B, or the paper's gradient descent.
    maxiter : int
        Optimiser iterations.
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

    span = float(np.linalg.norm(tv.max(0) - tv.min(0)))
    if q0 is None:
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
    best = {"f": np.inf, "s": np.log(q), "size": len(problem.residuals(res0.vertices)[0]), "g": np.ones(m)}

    def fun(s):
        qq = np.exp(s)
        try:
            f, g, _ = problem.value_and_grad(qq)
        except (NoEquilibriumError, ConvergenceError):
            # no equilibrium (e.g. above the pressure ceiling): a high value makes the line search
            # step back; the last gradient keeps the optimiser from reading a stationary point
            problem.x = None
            return 1e3 * max(best["f"] / fscale, 1.0), best["g"]
        best["g"] = g * qq / fscale
        if f < best["f"]:
            best["f"], best["s"] = f, s.copy()
        return f / fscale, best["g"]

    def after_iteration(s):
        history.append(best["f"])
        if bar is not None:
            bar.update(1)
            bar.set_postfix(f=f"{best['f']:.3e}")
        if callback is not None:
            callback(len(history), np.exp(s), best["f"])

    if method == "lm":
        # f small enough: RMS residual below tol * span (the model is then exact to rounding)
        fsmall = best["size"] * (tol * span) ** 2
        iterations = 0
        if objective == "surface" and len(tv) == n and q0 is None:
            # the distance to a polyhedral target is not smooth at its vertices and edges, where
            # the network vertices sit; if the target vertices themselves can be matched (RMS
            # below 1e-5 span) the smooth vertex-to-vertex fit is the better start
            pre = _Problem(data, surface, tv, "vertex", loads)
            pre.x = problem.x
            nres = 3 * len(data.free)
            vb = {"f": np.inf, "s": np.log(q), "size": nres}
            _, iterations = _levenberg_marquardt(pre, q, sbounds, min(maxiter // 2, 50), tol, vb, lambda s: None,
                                                 nres * (tol * span) ** 2)
            if vb["f"] <= nres * (1e-5 * span) ** 2:
                q, problem.x = np.exp(vb["s"]), pre.x
                best["f"] = np.inf
            else:
                problem.x = None
        converged, its = _levenberg_marquardt(problem, q, sbounds, maxiter - iterations, tol, best, after_iteration,
                                              fsmall)
        iterations += its
        for _ in range(2):
            # the fitted state must be the equilibrium reached by loading from the start geometry,
            # not another branch the warm starts wandered onto: else continue from that one
            if iterations >= maxiter or _on_start_branch(problem, np.exp(best["s"]), span):
                break
            problem.x, best["f"] = None, np.inf
            converged, its = _levenberg_marquardt(problem, np.exp(best["s"]), sbounds, maxiter - iterations, tol,
                                                  best, after_iteration, fsmall)
            iterations += its
    elif method == "lbfgsb":
        r = minimize(fun, np.log(q), jac=True, method="L-BFGS-B", bounds=[sbounds] * m, callback=after_iteration,
                     options={"maxiter": maxiter, "ftol": tol, "gtol": tol, "maxcor": 20})
        converged = bool(r.success)
        iterations = int(r.nit)
    else:
        converged, iterations = _gradient_descent(problem, q, lo, hi, maxiter, tol, step, best, after_iteration)
    if bar is not None:
        bar.close()
    converged = converged and _on_start_branch(problem, np.exp(best["s"]), span)

    q = np.exp(best["s"])
    f, g, res = problem.value_and_grad(q)
    x = res.vertices
    if surface is not None:
        deviation = surface.closest(x)[1]
    else:
        deviation = np.linalg.norm(x - tv, axis=1)
    return FitResult(q, x, res.forces, res.lengths, res.reactions, deviation, converged, iterations, f,
                     float(np.abs(g).max()), history, res, time.perf_counter() - t0)


def _on_start_branch(problem, q, span):
    """True if the (warm-started) state of q is also the one solved from the start geometry.

    A mismatch above 1e-6 * max(span, 1 m) means the fit followed another equilibrium branch.
    """
    x = problem.solve(q)[0].vertices
    try:
        fresh = problem.data.solve(**problem.loads).vertices
    except (NoEquilibriumError, ConvergenceError):
        return False
    return float(np.abs(fresh - x).max()) <= 1e-6 * max(span, 1.0)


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



def _levenberg_marquardt(problem, q, sbounds, maxiter, tol, best, after_iteration, fsmall):
    """Levenberg-Marquardt on s = log q with one sparse KKT solve per step (no dense Jacobian).

    The step minimises ``||r + J_x dx||^2 + mu ||ds||^2`` subject to the linearised equilibrium
    ``K dx + B ds = -R`` (``B = dR/ds``), i.e. the sparse symmetric system
    ``[[J_x^T J_x, 0, K^T], [0, mu I, B^T], [K, B, 0]] [dx, ds, lam] = [-J_x^T r, 0, -R]``.
    """
    data, free = problem.data, problem.data.free
    pl = problem.loads
    nf, m = len(free), len(q)
    u, v = data.edges[:, 0], data.edges[:, 1]
    fu, fv = data.fidx[u], data.fidx[v]
    ax = np.arange(3)
    s = np.clip(np.log(q), sbounds[0], sbounds[1])

    def evaluate(s):
        res, state = problem.solve(np.exp(np.minimum(s, 700.0)))  # exp(700) ~ 1e304: no overflow
        r, U = problem.residuals(res.vertices)
        return res, state, r, U

    _, state, r, U = evaluate(s)
    f = float(r @ r)
    best["f"], best["s"] = f, s.copy()
    mu, nu = None, 2.0
    for it in range(1, maxiter + 1):
        x = state.x
        qq = np.exp(s)
        K = data._tangent(x, pl["pressure"], pl["area_load"]).tocsr()
        d = qq[:, None] * (x[u] - x[v])  # dR/ds_e at u (free rows), minus at v
        rows = np.concatenate([(3 * fu[:, None] + ax), (3 * fv[:, None] + ax)])
        cols = np.concatenate([np.repeat(np.arange(m)[:, None], 3, 1)] * 2)
        vals = np.concatenate([d, -d])
        keep = rows >= 0
        B = coo_matrix((vals[keep], (rows[keep], cols[keep])), shape=(3 * nf, m)).tocsr()
        if U is None:
            Jx = identity(3 * nf, format="csr")
        else:
            Jx = csr_matrix((U.ravel(), np.arange(3 * nf), np.arange(0, 3 * nf + 1, 3)), shape=(nf, 3 * nf))
        H = (Jx.T @ Jx).tocsr()
        g = -(Jx.T @ r)
        R = (data.internal(x) - data.external(x, pl["pressure"], pl["area_load"], pl["point_loads"]))[free].ravel()
        BBt = (B @ B.T).tocsr()
        Hr = H + identity(3 * nf) * (1e-9 * max(float(H.diagonal().max()), 1e-300))
        if mu is None:  # initial damping ~ 1e-3 of the curvature of f along the gradient
            lam0 = data.adjoint(state, _full(x, free, (Jx.T @ r).reshape(-1, 3)), pressure=pl["pressure"],
                                area_load=pl["area_load"])
            grad = -data.dresidual_dq_T(x, lam0) * qq
            mu = 1e-3 * max(float(np.abs(grad).max()) ** 2 / max(f, 1e-300), 1e-300)
        for attempt in range(40):
            # eliminate ds = -B^T lam / mu: quasi-definite system in (dx, lam)
            A = bmat([[Hr, K.T], [K, -BBt / mu]], format="csc")
            try:
                sol = splu(A, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                           options={"SymmetricMode": True}).solve(np.concatenate([g, -R]))
            except RuntimeError:
                sol = None
            if sol is not None and np.isfinite(sol).all():
                dx, ds = sol[:3 * nf], -(B.T @ sol[3 * nf:]) / mu
                snew = np.clip(s + ds, sbounds[0], sbounds[1])
                rm = r + Jx @ dx
                predicted = f - float(rm @ rm)
                if attempt == 0 and predicted <= tol * f:
                    return True, it - 1  # the Gauss-Newton model cannot reduce f any further
                xp = x.copy()
                xp[free] += dx.reshape(-1, 3)
                problem.x = xp  # the linearised equilibrium predicts the new state: warm start
                try:
                    _, state_n, r_n, U_n = evaluate(snew)
                    fn = float(r_n @ r_n)
                except (NoEquilibriumError, ConvergenceError):
                    problem.x = state.x
                    fn = np.inf
                rho = (f - fn) / predicted if predicted > 0 else -1.0
            else:
                fn, rho = np.inf, -1.0
            if rho > 1e-4 and fn < f:
                mu *= max(1.0 / 3.0, 1.0 - (2.0 * rho - 1.0) ** 3)
                nu = 2.0
                break
            mu *= nu
            nu *= 2.0
        else:
            return f <= fsmall, it - 1
        step = float(np.abs(snew - s).max())
        decrease = f - fn
        s, state, r, U, f = snew, state_n, r_n, U_n, fn
        best["f"], best["s"] = f, s.copy()
        after_iteration(s)
        if decrease <= tol * f or step <= tol or f <= fsmall:
            return True, it
    return False, maxiter


def _full(x, free, values):
    out = np.zeros_like(x)
    out[free] = values
    return out
