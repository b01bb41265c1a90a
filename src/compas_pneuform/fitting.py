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
to bounds on ``s``); edges between two supports do not change the equilibrium and are no variables
(their q stays at the start value; ``FitResult.fixed_edges``). The default ``method="lm"`` treats
the fit as the least-squares problem it is: Levenberg-Marquardt whose step minimises
``||r + J_x dx||^2 + mu ||ds||^2`` subject to the linearised equilibrium ``K dx + (dR/ds) ds = 0``,
solved as one sparse quasi-definite KKT system (never forming the dense Jacobian ``dX/dq``);
variables at a bound that a step would push out stay there. The distance to a faceted target is
not smooth (its Hessian jumps between faces, edges and vertices), so the surface fit is an outer
loop over *frozen features*: every free vertex gets the face plane, edge line or vertex of the
target that holds its closest point, and ``r_i = M_i (X_i - c_i)`` with the projector ``M_i``
(``n n^T``, ``I - t t^T`` or ``I``) is exactly its distance as long as the feature holds. The
inner LM solves this smooth problem while the true distance keeps decreasing (to convergence, if
the features hold); then the features are recomputed (a first step that raises the true objective
is halved until it does not, up to ``HALVINGS`` times). It stops when the inner problem converged
and the features did not change (or the refreshed problem gives no step). When the target has one vertex per network
vertex and no ``q0`` is given, a vertex-to-vertex fit (<= 50 iterations, counted in ``maxiter``)
runs first and is kept as the start if it matches the target vertices (RMS below 1e-5 span).
The default start is the best uniform q (bounded 1-D search).
``method="lbfgsb"`` (L-BFGS-B on f and its adjoint gradient) and ``method="gd"`` (the paper's
gradient descent ``q <- q - lambda grad f``, projected on the bounds, step halved whenever ``f``
would rise) are kept for comparison. Every equilibrium is warm-started from the previous one.

Convergence is judged on the true objective, whatever the method: ``converged`` needs (a) ``f``
below ``n_free (tol span)^2`` (RMS distance below ``tol`` times the target's diagonal) or the
projected gradient ``max |q df/dq| / f <= gtol`` (``FitResult.stationarity``; exact adjoint
gradient of the distance to the faceted target, which is differentiable except where a vertex is
equidistant from two faces), and (b) a fresh equilibrium solve of the final q from the target
geometry (from the fitted one if the target has other vertices) reproduces the fitted state
(``FitResult.certificate``). Whether inflating the unloaded network in load steps reaches the
same state is reported as ``certificate.branch`` and does not decide convergence.
Note: on a faceted target under pressure an exact match needs straight net segments on flat
facets, i.e. q -> infinity: without an upper bound on q such fits improve without end and are
honestly reported not stationary.
"""

import time
from typing import NamedTuple

import numpy as np
from scipy.optimize import minimize, minimize_scalar
from scipy.sparse import bmat, coo_matrix, csr_matrix, diags, identity
from scipy.sparse.linalg import splu

from .equilibrium import EquilibriumResult, FDMData
from .errors import ConvergenceError, InputError, NoEquilibriumError, PneuformError
from .geometry import TriangleSurface

__all__ = ["Certificate", "FitResult", "fit_forcedensities"]

#: A fresh solve reproduces the fitted state if it lands within this fraction of the span (or of 1 m).
MISMATCH_TOL = 1e-6
#: Halvings of a step in log q that would raise the true distance, before the surface fit gives up.
HALVINGS = 20


class FitResult(NamedTuple):
    """Result of :func:`fit_forcedensities` (SI units).

    forcedensities (m,) N/m; vertices (n, 3) m; forces (m,) N; lengths (m,) m; reactions (n, 3) N;
    deviation (n,) distance of every vertex to the target surface, m; converged (stationary and
    certified, see :func:`fit_forcedensities`); iterations (optimiser steps, inner steps for
    ``lm``); objective (sum of squared distances, m^2); gradient_norm (max |df/dq|, m^2 per N/m);
    history (objective per iteration); equilibrium (EquilibriumResult of the final q); time_s;
    stationary (the objective test alone); stationarity (max |q df/dq| / f over the free
    variables, projected on the bounds); outer_iterations (feature refreshes of ``lm`` on the
    surface, 0 otherwise); fixed_edges (indices of the edges between two supports, not optimised);
    certificate (:class:`Certificate`); criterion (``"matched"``: RMS distance below ``tol`` times
    the target's diagonal, ``"deviation"``: every vertex within ``deviation_tol`` of the target,
    ``"stationary"``: stationarity below ``gtol``, or None).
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
    stationary: bool = False
    stationarity: float = float("nan")
    outer_iterations: int = 0
    fixed_edges: np.ndarray = None
    certificate: "Certificate" = None
    criterion: str = None


class _Model:
    """Residual ``r_k = M_k (X_k - c_k)`` per free vertex k with 3x3 projectors ``M_k`` (linear in X).

    The squared norm ``|r_k|^2`` is the squared distance of ``X_k`` to a frozen feature of the
    target: a face plane (``M = n n^T``), an edge line (``M = I - t t^T``) or a point (``M = I``;
    also the vertex objective). ``key`` names the feature (for telling when it changes).
    """

    def __init__(self, M, c, key):
        self.M, self.c, self.key = M, c, key
        nf = len(c)
        rows = np.repeat(np.arange(3 * nf), 3)
        cols = (3 * np.arange(nf)[:, None, None] + np.arange(3)[None, None, :]).repeat(3, 1).ravel()
        self.J = csr_matrix((M.ravel(), (rows, cols)), shape=(3 * nf, 3 * nf))

    def residual(self, xf):
        return np.einsum("kij,kj->ki", self.M, xf - self.c).ravel()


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

    def closest(self, x):
        """Closest points S (nf, 3) of the free vertices: on the target surface, or the target vertices."""
        free = self.data.free
        if self.objective == "vertex":
            return self.target[free]
        return self.surface.closest(x[free])[0]

    def model(self, x):
        """The frozen-feature residual (:class:`_Model`) at the free vertices of ``x``."""
        nf = len(self.data.free)
        if self.objective == "vertex":
            return _Model(np.broadcast_to(np.eye(3), (nf, 3, 3)).copy(), self.target[self.data.free], np.zeros(nf, int))
        sf = self.surface
        S, _, face, region = sf.closest(x[self.data.free], return_region=True)
        tri, nv, nt = sf.triangles, len(sf.vertices), sf.nt
        M = np.broadcast_to(np.eye(3), (nf, 3, 3)).copy()
        key = face.copy()
        on_face = region == 0
        n = sf.normals[face[on_face]]
        M[on_face] = n[:, :, None] * n[:, None, :]
        corner = (region >= 1) & (region <= 3)
        key[corner] = nt + tri[face[corner], region[corner] - 1]
        edge = region >= 4
        pair = np.array([[0, 1], [0, 2], [1, 2]])[region[edge] - 4]
        ia, ib = tri[face[edge], pair[:, 0]], tri[face[edge], pair[:, 1]]
        t = sf.vertices[ib] - sf.vertices[ia]
        ln = np.linalg.norm(t, axis=1, keepdims=True)
        t = np.divide(t, ln, out=np.zeros_like(t), where=ln > 0)
        M[edge] -= t[:, :, None] * t[:, None, :]
        key[edge] = nt + nv + np.minimum(ia, ib) * nv + np.maximum(ia, ib)
        return _Model(M, S, key)

    def model_gradient(self, state, model, r):
        """df/dq (m,) of ``f = |model.residual(X)|^2`` at the equilibrium ``state`` (adjoint; r its residual)."""
        x = state.x
        lam = self.data.adjoint(state, _full(x, self.data.free, 2.0 * (model.J.T @ r).reshape(-1, 3)),
                                pressure=self.loads["pressure"], area_load=self.loads["area_load"])
        return -self.data.dresidual_dq_T(x, lam)

    def model_value_and_grad(self, q, model):
        """f (m^2) and df/dq (m,) of the frozen-feature objective ``model`` at force densities q."""
        res, state = self.solve(q)
        r = model.residual(res.vertices[self.data.free])
        return float(r @ r), self.model_gradient(state, model, r)

    def value_and_grad(self, q):
        """f (m^2), df/dq (m,) and the equilibrium at force densities q (the true objective)."""
        self.evaluations += 1
        res, state = self.solve(q)
        x = res.vertices
        d = x[self.data.free] - self.closest(x)
        g = np.zeros_like(x)
        g[self.data.free] = 2.0 * d  # the gradient of the squared distance to a surface is 2 (X - S)
        lam = self.data.adjoint(state, g, pressure=self.loads["pressure"], area_load=self.loads["area_load"])
        return float(np.sum(d * d)), -self.data.dresidual_dq_T(x, lam), res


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
                       objective="surface", method="lm", maxiter=200, tol=1e-9, gtol=1e-6, deviation_tol=0.0,
                       progress=False, callback=None, step=None):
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
        Relative tolerance of the optimiser steps (f drops by less than ``tol * f``, the step in
        log q is below ``tol``), and the fit counts as matched when the RMS distance is below
        ``tol`` times the target's diagonal.
    gtol : float
        Stationarity: converged if ``max |q df/dq|`` over the free variables (projected on the
        bounds) is at most ``gtol * f``.
    deviation_tol : float
        m. Stop, and count as converged (``criterion="deviation"``), once no free vertex is farther
        than ``deviation_tol`` from the target. 0 (default): fit to a match or to stationarity. On a
        faceted target whose creases the network can only approach with ever larger q (the
        infimum of the distance is not attained), this is the criterion that ends a fit.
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
    if not gtol > 0:
        raise InputError("gtol must be > 0")
    if not deviation_tol >= 0:
        raise InputError("deviation_tol must be >= 0 (m)")
    loads = dict(pressure=float(pressure), area_load=float(area_load), point_loads=point_loads)
    problem = _Problem(data, surface, tv, objective, loads)
    sbounds = (np.log(lo), np.inf if hi is None else np.log(hi))
    # an edge between two supports does not change the equilibrium (zero gradient): not a variable
    active = ~np.isin(data.edges, data.fixed).all(axis=1)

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
    # f small enough: RMS distance below tol * span (the model is then exact to rounding)
    fmatch = (3 if objective == "vertex" else 1) * len(data.free) * (tol * span) ** 2
    fsmall = max(fmatch, float(deviation_tol) ** 2)  # below it the optimisers stop

    def after_iteration(s, f):
        history.append(f)
        if bar is not None:
            bar.update(1)
            bar.set_postfix(f=f"{f:.3e}")
        if callback is not None:
            callback(len(history), np.exp(s), f)

    outer = 0
    if method == "lm":
        s, iterations = np.log(q), 0
        if objective == "surface" and len(tv) == n and q0 is None:
            # the distance to a polyhedral target is not smooth at its vertices and edges, where
            # the network vertices sit; if the target vertices themselves can be matched (RMS
            # below 1e-5 span) the smooth vertex-to-vertex fit is the better start
            pre = _Problem(data, surface, tv, "vertex", loads)
            pre.x = problem.x
            nres = 3 * len(data.free)
            out = _levenberg_marquardt(pre, pre.model(None), s, sbounds, min(maxiter // 2, 50), tol,
                                       lambda s, f: None, nres * (tol * span) ** 2, gtol, active)
            iterations += out.iterations
            if out.f <= nres * (1e-5 * span) ** 2:
                s, problem.x = out.s, out.x
            else:
                problem.x = None
        if objective == "surface":
            s, outer, its = _outer_loop(problem, s, sbounds, maxiter - iterations, tol, after_iteration, fsmall, gtol,
                                        active, deviation_tol)
        else:
            out = _levenberg_marquardt(problem, problem.model(None), s, sbounds, maxiter, tol, after_iteration,
                                       fsmall, gtol, active)
            s, its = out.s, out.iterations
        iterations += its
        q = np.exp(s)
    elif method == "lbfgsb":
        best = {"f": np.inf, "s": np.log(q), "g": np.zeros(int(active.sum()))}
        s_all = np.log(q)

        def fun(sa):
            ss = s_all.copy()
            ss[active] = sa
            qq = np.exp(ss)
            try:
                f, g, _ = problem.value_and_grad(qq)
            except (NoEquilibriumError, ConvergenceError):
                # no equilibrium (e.g. above the pressure ceiling): a high value makes the line search
                # step back; the last gradient keeps the optimiser from reading a stationary point
                problem.x = None
                return 1e3 * max(best["f"] / fscale, 1.0), best["g"]
            best["g"] = (g * qq)[active] / fscale
            if f < best["f"]:
                best["f"], best["s"] = f, ss
            return f / fscale, best["g"]

        r = minimize(fun, s_all[active], jac=True, method="L-BFGS-B", bounds=[sbounds] * int(active.sum()),
                     callback=lambda sa: after_iteration(best["s"], best["f"]),
                     options={"maxiter": maxiter, "ftol": tol, "gtol": tol, "maxcor": 20})
        iterations = int(r.nit)
        q = np.exp(best["s"])
    else:
        q, iterations = _gradient_descent(problem, q, lo, hi, maxiter, tol, step, active, after_iteration)
    if bar is not None:
        bar.close()

    f, g, res = problem.value_and_grad(q)
    stationarity = _stationarity(f, g * q, np.log(q), sbounds, active)
    x = res.vertices
    if surface is not None:
        deviation = surface.closest(x)[1]
    else:
        deviation = np.linalg.norm(x - tv, axis=1)
    within = deviation_tol > 0 and float(deviation[data.free].max(initial=0.0)) <= deviation_tol
    criterion = ("matched" if f <= fmatch else "deviation" if within else "stationary" if stationarity <= gtol
                 else None)
    converged = criterion is not None
    check = _certify(problem, q, res, tv if len(tv) == n else None, span)
    return FitResult(q, x, res.forces, res.lengths, res.reactions, deviation, converged and check.reproduced,
                     iterations, f, float(np.abs(g).max()), history, res, time.perf_counter() - t0,
                     stationary=bool(converged), stationarity=stationarity, outer_iterations=outer,
                     fixed_edges=np.flatnonzero(~active), certificate=check, criterion=criterion)


def _stationarity(f, gs, s, sbounds, active):
    """First-order optimality of f in s = log q: max |projected df/ds| / f (0 = stationary).

    Components of the variables at a bound that point out of the box are dropped (a minimum there is
    allowed), and so are the edges that are no variables. A value ``eps`` means that changing any
    one q by 1 % changes f by at most about ``0.01 eps f``.
    """
    gs = np.where(active, gs, 0.0)
    gs = np.where((s <= sbounds[0] + 1e-12) & (gs > 0), 0.0, gs)
    gs = np.where((s >= sbounds[1] - 1e-12) & (gs < 0), 0.0, gs)
    return float(np.abs(gs).max() / max(f, 1e-300)) if len(gs) else 0.0


class Certificate(NamedTuple):
    """Fresh equilibrium solves of the fitted q (SI units), see :func:`fit_forcedensities`.

    start: the geometry the certifying solve starts from, ``"target"`` or ``"fit"``;
    reproduced: that solve lands on the fitted state (within 1e-6 span);
    mismatch: its max coordinate difference to the fitted state (m), None if it failed;
    branch: ``"inflation"`` if loading the unloaded network in steps (continuation in load from the
    linear solution, how the formwork is inflated) reaches the fitted state, ``"other"`` if it lands
    elsewhere, ``"none"`` if it finds no equilibrium; inflation_mismatch (m) or None;
    equilibrium: EquilibriumResult of the certifying solve (or None); error: its message (or None).
    """

    start: str
    reproduced: bool
    mismatch: float
    branch: str
    inflation_mismatch: float
    equilibrium: EquilibriumResult
    error: str


def _certify(problem, q, res, target, span):
    """Solve q afresh from the target (or the fitted) geometry and by inflation from the unloaded net."""
    data, loads = problem.data, problem.loads
    data.update_forcedensities(q)
    tol = MISMATCH_TOL * max(span, 1.0)
    start, x0 = ("target", target) if target is not None else ("fit", res.vertices)
    eq, error, mismatch = None, None, None
    try:
        eq = data.solve(x0=x0, **loads)
        mismatch = float(np.abs(eq.vertices - res.vertices).max())
    except PneuformError as e:
        error = str(e).splitlines()[0]
    reproduced = mismatch is not None and mismatch <= tol and eq.converged
    geometric = data.loads is not None and (loads["pressure"] or loads["area_load"])
    if not geometric:
        return Certificate(start, reproduced, mismatch, "inflation", mismatch, eq, error)
    try:
        inflated = data.solve(**loads)
        im = float(np.abs(inflated.vertices - res.vertices).max())
        branch = "inflation" if im <= tol else "other"
    except PneuformError:
        im, branch = None, "none"
    return Certificate(start, reproduced, mismatch, branch, im, eq, error)


def _outer_loop(problem, s, sbounds, maxiter, tol, after_iteration, fsmall, gtol, active, deviation_tol=0.0):
    """Levenberg-Marquardt on frozen target features, refreshed until they no longer change.

    Returns (s, outer iterations, inner iterations). Every outer iteration finds the closest
    feature (face, edge or vertex) of the target for each free vertex, solves the smooth problem
    "squared distances to these features" (to ``gtol``, or as long as the true distance decreases)
    and recomputes the features. If the true objective would rise, the step in log q is halved
    until it does not (up to ``HALVINGS`` times; if the whole inner path fails, its first step is
    tried). Stops when the inner problem converged and the features did not change, or the
    refreshed problem gives no step or no descent.
    """
    free = problem.data.free

    def true_f(x):
        return float(np.sum((x[free] - problem.closest(x)) ** 2))

    def along(s0, s1, x0, x1):
        """(s, model, f, halvings) at the first of s0 + t (s1 - s0), t = 1, 1/2, ..., 2^-HALVINGS, below ftrue
        (else None); warm starts x1 (at s1) and x0 (at s0)."""
        problem.x = x1
        for k in range(HALVINGS + 1):
            st = s0 + 0.5 ** k * (s1 - s0)
            try:
                res, _ = problem.solve(np.exp(st))
            except (NoEquilibriumError, ConvergenceError):
                problem.x = x0
                continue
            mod = problem.model(res.vertices)
            fn = float(np.sum(mod.residual(res.vertices[free]) ** 2))
            if fn < ftrue:
                return st, mod, fn, k
            problem.x = x0
        return None

    problem.solve(np.exp(s))
    model = problem.model(problem.x)
    ftrue = float(np.sum(model.residual(problem.x[free]) ** 2))
    its, outer, mu = 0, 0, None
    while its < maxiter:
        outer += 1
        x0 = problem.x
        out = _levenberg_marquardt(problem, model, s, sbounds, maxiter - its, tol, after_iteration, fsmall, gtol,
                                   active, mu=mu, true_f=true_f)
        its += out.iterations
        mu = out.mu
        if out.iterations == 0:
            break  # the refreshed (exact to first order) problem is stationary, or gives no step
        found = along(s, out.s, x0, out.x)
        if found is None and out.iterations > 1 and its < maxiter:
            # the inner path misled: its first step is a descent direction of the true objective
            # (both agree to first order at s), unless s is at a kink of the distance
            one = _levenberg_marquardt(problem, model, s, sbounds, 1, tol, lambda s, f: None, fsmall, gtol, active,
                                       mu=mu)
            its += one.iterations
            found = along(s, one.s, x0, one.x) if one.iterations else None
        if found is None:
            problem.x = x0
            break
        snew, new, fnew, halvings = found
        changed = int(np.count_nonzero(new.key != model.key))
        s, model, ftrue = snew, new, fnew
        if out.converged and halvings == 0 and changed == 0:
            break
        if fnew <= fsmall:
            break
        if deviation_tol and np.linalg.norm(new.residual(problem.x[free]).reshape(-1, 3), axis=1).max() <= deviation_tol:
            break  # every vertex within deviation_tol of the target (the refreshed features are the closest)
    return s, outer, its


def _gradient_descent(problem, q, lo, hi, maxiter, tol, step, active, after_iteration):
    """The paper's q <- q - lambda grad f, projected on the bounds; lambda halves if f would rise.

    Returns (q, iterations).
    """
    f, g, _ = problem.value_and_grad(q)
    g = np.where(active, g, 0.0)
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
                return q, it - 1  # no descent possible along -grad
        q, decrease, f, g = qn, f - fn, fn, np.where(active, gn, 0.0)
        after_iteration(np.log(q), f)
        if decrease <= tol * f or f == 0.0:
            return q, it
    return q, maxiter


class _LMResult(NamedTuple):
    s: np.ndarray
    x: np.ndarray
    f: float
    converged: bool
    iterations: int
    mu: float


def _levenberg_marquardt(problem, model, s, sbounds, maxiter, tol, after_iteration, fsmall, gtol, active, mu=None,
                         true_f=None):
    """Levenberg-Marquardt on s = log q for the residual ``model`` (one sparse KKT solve per step).

    With ``true_f`` (a function of the vertices) the solve stops early, not converged, as soon as
    ``true_f`` rises (the frozen features are then out of date) and returns the iterate with the
    lowest ``true_f`` (or the rising one if that is the first step, for the caller to shorten).
    Converged means ``f <= fsmall`` or :func:`_stationarity` of the model objective ``<= gtol``; the
    step tests (``tol``) only trigger that check.

    The step minimises ``||r + J_x dx||^2 + mu ||ds||^2`` subject to the linearised equilibrium
    ``K dx + B ds = 0`` (``B = dR/ds``; the state is an equilibrium to the solver's tolerance, whose
    left-over residual is not the optimiser's to correct: it would swamp the last decreases), i.e.
    ``[[J_x^T J_x, 0, K^T], [0, mu I, B^T], [K, B, 0]] [dx, ds, lam] = [-J_x^T r, 0, 0]``.
    """
    data, free = problem.data, problem.data.free
    pl = problem.loads
    nf, m = len(free), len(s)
    u, v = data.edges[:, 0], data.edges[:, 1]
    fu, fv = data.fidx[u], data.fidx[v]
    ax = np.arange(3)
    s = np.clip(s, sbounds[0], sbounds[1])

    def evaluate(s):
        res, state = problem.solve(np.exp(np.minimum(s, 700.0)))  # exp(700) ~ 1e304: no overflow
        return state, model.residual(res.vertices[free])

    Jx = model.J
    Hr = (Jx.T @ Jx).tocsr()
    Hr = Hr + identity(3 * nf) * (1e-9 * max(float(Hr.diagonal().max()), 1e-300))

    def stationarity(state, r, model, s, f):
        return _stationarity(f, problem.model_gradient(state, model, r) * np.exp(s), s, sbounds, active)

    state, r = evaluate(s)
    f = float(r @ r)
    best = (f, s, state.x, 0)  # lowest true objective met (the model is exact at the start)
    nu = 2.0
    for it in range(1, maxiter + 1):
        if f <= fsmall:
            return _LMResult(s, state.x, f, True, it - 1, mu)
        x = state.x
        qq = np.exp(s)
        K = data._tangent(x, pl["pressure"], pl["area_load"]).tocsr()
        d = qq[:, None] * (x[u] - x[v])  # dR/ds_e at u (free rows), minus at v
        rows = np.concatenate([(3 * fu[:, None] + ax), (3 * fv[:, None] + ax)])
        cols = np.concatenate([np.repeat(np.arange(m)[:, None], 3, 1)] * 2)
        vals = np.concatenate([d, -d])
        keep = rows >= 0
        B = coo_matrix((vals[keep], (rows[keep], cols[keep])), shape=(3 * nf, m)).tocsr()
        g = -(Jx.T @ r)
        if mu is None:  # initial damping ~ 1e-3 of the curvature of f along the gradient
            lam0 = data.adjoint(state, _full(x, free, (Jx.T @ r).reshape(-1, 3)), pressure=pl["pressure"],
                                area_load=pl["area_load"])
            grad = -data.dresidual_dq_T(x, lam0) * qq
            mu = 1e-3 * max(float(np.abs(grad).max()) ** 2 / max(f, 1e-300), 1e-300)
        checked = False
        for attempt in range(40):
            # variables the step would push across a bound are moved onto it and held there (their
            # known step enters the right-hand side), so that dx stays the linearised response
            held, dsheld = np.zeros(m, bool), np.zeros(m)
            for _ in range(4):
                Bh = B if not held.any() else (B @ diags((~held).astype(float))).tocsr()
                BBt = (Bh @ Bh.T).tocsr()
                # eliminate ds = -B^T lam / mu: quasi-definite system in (dx, lam)
                A = bmat([[Hr, K.T], [K, -BBt / mu]], format="csc")
                try:
                    sol = splu(A, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                               options={"SymmetricMode": True}).solve(np.concatenate([g, -(B @ dsheld)]))
                except RuntimeError:
                    sol = None
                if sol is None or not np.isfinite(sol).all():
                    sol = None
                    break
                dx, ds = sol[:3 * nf], -(Bh.T @ sol[3 * nf:]) / mu + dsheld
                crossing = ~held & ((s + ds < sbounds[0]) | (s + ds > sbounds[1]))
                if not crossing.any():
                    break
                held |= crossing
                dsheld[crossing] = np.clip(s + ds, sbounds[0], sbounds[1])[crossing] - s[crossing]
            if sol is not None:
                snew = np.clip(s + ds, sbounds[0], sbounds[1])
                rm = r + Jx @ dx
                predicted = f - float(rm @ rm)
                if predicted <= tol * f and not checked:
                    # the damped model cannot reduce f any further: stationary, or too much damping
                    if stationarity(state, r, model, s, f) <= gtol:
                        return _LMResult(s, x, f, True, it - 1, mu)
                    checked = True
                    mu *= 0.1
                    continue
                xp = x.copy()
                xp[free] += dx.reshape(-1, 3)
                problem.x = xp  # the linearised equilibrium predicts the new state: warm start
                try:
                    state_n, r_n = evaluate(snew)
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
            problem.x = state.x
            return _LMResult(s, state.x, f, f <= fsmall, it - 1, mu)
        step = float(np.abs(snew - s).max())
        decrease = f - fn
        s, state, r, f = snew, state_n, r_n, fn
        ft = f if true_f is None else true_f(state.x)
        after_iteration(s, ft)
        if ft < best[0]:
            best = (ft, s, state.x, it)
        else:  # the frozen features are out of date: back to the lowest true objective
            if best[3] == 0:
                return _LMResult(s, state.x, f, False, it, mu)  # the first step already raised it
            problem.x = best[2]
            return _LMResult(best[1], best[2], best[0], False, it, mu)
        if f <= fsmall or ((decrease <= tol * f or step <= tol) and stationarity(state, r, model, s, f) <= gtol):
            return _LMResult(s, state.x, f, True, it, mu)
    return _LMResult(s, state.x, f, False, maxiter, mu)


def _full(x, free, values):
    out = np.zeros_like(x)
    out[free] = values
    return out
