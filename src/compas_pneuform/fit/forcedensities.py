"""Best fit of force densities to a target surface, with an exact adjoint gradient (SI units).

The objective is ``f(q) = sum_i ||X_i(q) - S_i||^2`` over the free vertices, ``X(q)`` the
equilibrium of :mod:`compas_pneuform.fdm.equilibrium` (with follower pressure and area load) and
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
runs first and is kept as the start if it matches the target vertices (RMS below 1e-5 size); it
gives up as soon as its rate of decrease cannot reach that within its iterations.
The default start is the best uniform q (bounded 1-D search).
``method="lbfgsb"`` (L-BFGS-B on f and its adjoint gradient) and ``method="gd"`` (the paper's
gradient descent ``q <- q - lambda grad f``, projected on the bounds, step halved whenever ``f``
would rise) are kept for comparison. Every equilibrium is warm-started from the previous one.

Convergence is judged on the true objective, whatever the method: ``converged`` needs (a) ``f``
below ``n_free (tol size)^2`` (RMS distance below ``tol`` times the target's diagonal) or the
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
from scipy.optimize import minimize
from tqdm.auto import tqdm

from ..discrete.surface import TriangleSurface
from ..errors import ConvergenceError, InputError, NoEquilibriumError, PneuformError, SingularSystemError
from ..fdm.equilibrium import EquilibriumResult, FDMData
from .certificate import Certificate, certify
from .methods import gradient_descent, levenberg_marquardt, outer_loop, projected_stationarity
from .problem import FitProblem, check_options, initial_q

__all__ = ["FitResult", "fit_forcedensities"]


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


#: Rounds of L-BFGS-B, then Levenberg-Marquardt again, after a Levenberg-Marquardt fit that stopped short.
FALLBACKS = 1


def _lbfgsb(problem, s0, sbounds, active, maxiter, tol, fscale, after_iteration):
    """L-BFGS-B on the log force densities of the ``active`` edges from ``s0``: (best s, its objective,
    iterations, its equilibrium (n, 3) m or None)."""
    best = {"f": np.inf, "s": np.array(s0, dtype=float), "g": np.zeros(int(active.sum())), "x": None}
    s_all = np.array(s0, dtype=float)

    def fun(sa):
        ss = s_all.copy()
        ss[active] = sa
        qq = np.exp(ss)
        try:
            f, g, _ = problem.value_and_grad(qq)
        except (NoEquilibriumError, ConvergenceError):
            # no equilibrium (e.g. above the pressure ceiling): a high value makes the line search
            # step back; the last gradient keeps the optimiser from reading a stationary point
            problem.forget_start()
            return 1e3 * max(best["f"] / fscale, 1.0), best["g"]
        best["g"] = (g * qq)[active] / fscale
        if f < best["f"]:
            best["f"], best["s"], best["x"] = f, ss, problem.x
        return f / fscale, best["g"]

    r = minimize(fun, s_all[active], jac=True, method="L-BFGS-B", bounds=[sbounds] * int(active.sum()),
                 callback=lambda sa: after_iteration(best["s"], best["f"]),
                 options={"maxiter": maxiter, "ftol": tol, "gtol": tol, "maxcor": 20})
    return best["s"], best["f"], int(r.nit), best["x"]


def fit_forcedensities(*, vertices, edges, fixed, faces=(), target_vertices, target_triangles=None,
                       target_surface=None, pressure=0.0, area_load=0.0, point_loads=None, q0=None, qbounds=(1e-6, None),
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
    target_surface : :class:`~compas_pneuform.discrete.surface.TriangleSurface`, optional
        The target surface itself (e.g. a :class:`~compas_pneuform.discrete.surface.TargetSurface`),
        instead of ``target_triangles`` over ``target_vertices``.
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
    >>> from compas_pneuform.fdm.equilibrium import solve_equilibrium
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
    check_options(objective, method, tv, n)
    surface = target_surface
    if surface is None and target_triangles is not None and len(target_triangles):
        surface = TriangleSurface(tv, target_triangles)
    elif surface is None and objective == "surface":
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
    problem = FitProblem(data, surface, tv, objective, loads)
    sbounds = (np.log(lo), np.inf if hi is None else np.log(hi))
    # an edge between two supports does not change the equilibrium (zero gradient): not a variable
    active = ~np.isin(data.edges, data.fixed).all(axis=1)

    size = float(np.linalg.norm(tv.max(0) - tv.min(0)))  # length scale of the tolerances: the target's diagonal (m)
    if q0 is None:
        intensity = abs(pressure) + abs(area_load)
        if point_loads is not None:
            intensity += float(np.abs(point_loads).sum()) / max(size ** 2, 1e-300)
        if intensity == 0:
            q = np.ones(m)
        else:
            q = initial_q(problem, m, intensity * size / 4.0, sbounds)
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
        bar = tqdm(total=maxiter, desc="fit q", unit="it")
    # f small enough: RMS distance below tol * size (the model is then exact to rounding)
    fmatch = (3 if objective == "vertex" else 1) * len(data.free) * (tol * size) ** 2
    fsmall = max(fmatch, float(deviation_tol) ** 2)  # below it the optimisers stop

    def after_iteration(s, f):
        history.append(f)
        if bar is not None:
            bar.update(1)
            bar.set_postfix(f=f"{f:.3e}")
        if callback is not None:
            callback(len(history), np.exp(s), f)

    def stopped_short(qq):
        """(The fit at ``qq`` meets none of the convergence criteria below, its objective)."""
        try:
            f, g, res = problem.value_and_grad(qq)
        except PneuformError:
            return False, np.inf
        dev = surface.closest(res.vertices)[1] if surface is not None else np.linalg.norm(res.vertices - tv, axis=1)
        within = deviation_tol > 0 and float(dev[data.free].max(initial=0.0)) <= deviation_tol
        stationary = projected_stationarity(f, g * qq, np.log(qq), sbounds, active) <= gtol
        return not (f <= fmatch or within or stationary), f

    outer = 0
    if method == "lm":
        s, iterations = np.log(q), 0
        if objective == "surface" and len(tv) == n and q0 is None:
            # the distance to a polyhedral target is not smooth at its vertices and edges, where
            # the network vertices sit; if the target vertices themselves can be matched (RMS
            # below 1e-5 size) the smooth vertex-to-vertex fit is the better start
            pre = FitProblem(data, surface, tv, "vertex", loads)
            pre.warm_start(problem.x)
            nres = 3 * len(data.free)
            keep = nres * (1e-5 * size) ** 2
            out = levenberg_marquardt(pre, pre.model(None), s, sbounds, min(maxiter // 2, 50), tol,
                                       lambda s, f: None, nres * (tol * size) ** 2, gtol, active, ftarget=keep)
            iterations += out.iterations
            if out.f <= keep:
                s = out.s
                problem.warm_start(out.x)
            else:
                problem.forget_start()
        if objective == "surface":
            for attempt in range(FALLBACKS + 1):
                s, o, its = outer_loop(problem, s, sbounds, maxiter - iterations, tol, after_iteration, fsmall, gtol,
                                       active, deviation_tol)
                iterations, outer = iterations + its, outer + o
                short, f_lm = stopped_short(np.exp(s))
                if not (short and iterations < maxiter and attempt < FALLBACKS):
                    break
                # the features refreshed by the outer loop can leave Levenberg-Marquardt no descent
                # along its path while the true objective still has one (vertices on a free edge
                # switching between faces): L-BFGS-B on the true objective goes on from there, and
                # Levenberg-Marquardt again from its result (with a fresh damping)
                x_lm = problem.x  # the warm start of the next solve if the LM point stays the result
                s_lb, f_lb, its_lb, x_lb = _lbfgsb(problem, s, sbounds, active, maxiter - iterations, tol, fscale,
                                                   after_iteration)
                iterations += its_lb
                if not f_lb < f_lm:
                    problem.warm_start(x_lm)
                    break
                s = s_lb
                problem.warm_start(x_lb)
            its = 0
        else:
            out = levenberg_marquardt(problem, problem.model(None), s, sbounds, maxiter, tol, after_iteration,
                                       fsmall, gtol, active)
            s, its = out.s, out.iterations
        iterations += its
        q = np.exp(s)
    elif method == "lbfgsb":
        s, _, iterations, _ = _lbfgsb(problem, np.log(q), sbounds, active, maxiter, tol, fscale, after_iteration)
        q = np.exp(s)
    else:
        q, iterations = gradient_descent(problem, q, lo, hi, maxiter, tol, step, active, after_iteration)
    if bar is not None:
        bar.close()

    try:
        f, g, res = problem.value_and_grad(q)
    except SingularSystemError as e:
        raise SingularSystemError("the fit ends at force densities whose equilibrium has a singular tangent ({}); "
                                  "support the vertices named, or give them stiffer edges (qbounds)".format(e),
                                  vertices=e.vertices, iterations=iterations) from None
    stationarity = projected_stationarity(f, g * q, np.log(q), sbounds, active)
    x = res.vertices
    if surface is not None:
        deviation = surface.closest(x)[1]
    else:
        deviation = np.linalg.norm(x - tv, axis=1)
    within = deviation_tol > 0 and float(deviation[data.free].max(initial=0.0)) <= deviation_tol
    criterion = ("matched" if f <= fmatch else "deviation" if within else "stationary" if stationarity <= gtol
                 else None)
    converged = criterion is not None
    check = certify(problem, q, res, tv if len(tv) == n else None, size)
    return FitResult(q, x, res.forces, res.lengths, res.reactions, deviation, converged and check.reproduced,
                     iterations, f, float(np.abs(g).max()), history, res, time.perf_counter() - t0,
                     stationary=bool(converged), stationarity=stationarity, outer_iterations=outer,
                     fixed_edges=np.flatnonzero(~active), certificate=check, criterion=criterion)
