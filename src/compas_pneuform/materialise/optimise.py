"""Optimisers of the materialisation: L-BFGS-B with adjoint gradients (per face, per group) and the
genetic alternative (scipy's differential evolution). SI units: m, N, Pa."""

import time
from typing import NamedTuple

import numpy as np
import scipy.optimize
import scipy.sparse as sp
from threadpoolctl import threadpool_limits

from ..errors import InputError, PneuformError
from .parameters import ParameterVector

__all__ = ["MaterialiseResult", "gauss_newton_scale", "objective_change", "optimise", "optimise_grouped"]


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
    cable_rest_length : ndarray (m,) or None
        Rest length of each cable of a hybrid materialisation (m).
    cable_EA : ndarray (m,) or None
        Axial stiffness of each cable (N).
    cable_forces : ndarray (m,) or None
        Axial force of each cable at the equilibrium (N).
    cable_strain : ndarray (m,) or None
        Engineering strain (l - l0) / l0 of each cable at the equilibrium.
    criterion : str or None
        The stopping criterion that was met (see :func:`optimise`): ``"deviation"``,
        ``"objective_change"``, ``"rung"``, ``"lbfgsb"`` or ``"population"`` (GA); None when not
        converged (e.g. stopped at the iteration limit). The pipeline's coarse to fine renames a
        ``"deviation"`` stop at the coarser level's quality ``"coarse_deviation"`` (per-face stage)
        or ``"per_face_deviation"`` (grouped stage; :mod:`compas_pneuform.workflow`).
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
    cable_rest_length: np.ndarray = None
    cable_EA: np.ndarray = None
    cable_forces: np.ndarray = None
    cable_strain: np.ndarray = None
    criterion: str = None


#: Message prefix of a stage stopped by the objective-change criterion (see :func:`objective_change`).
CHANGE_MESSAGE = "objective fell by {:.3g} % over the last {} iterations (<= {:.3g} %)"


#: Message of a rung below the ladder's last exponent stopped by ``rung_tol`` (see :func:`optimise`).
RUNG_MESSAGE = "rung: max deviation fell by {:.3g} % over the last {} iterations (<= {:.3g} %)"


#: Message of a stage that ended on a stall (see :func:`optimise`, ``change_tol``).
STALL_MESSAGE = ("stalled: no better point over the last {} iterations (stall {} of at most 3; L-BFGS-B restarts "
                 "from the best point after the first two)")


def objective_change(history, window):
    """Relative decrease ``(f[-1 - window] - f[-1]) / |f[-1]|`` of the best objective over the last
    ``window`` iterations of ``history`` (best objective after each iteration), or None while the
    history is shorter than ``window + 1``."""
    window = int(window)
    if window < 1 or len(history) < window + 1:
        return None
    a, b = float(history[-1 - window]), float(history[-1])
    return (a - b) / max(abs(b), 1e-300)


def _result(problem, tau, c, p, *, offset=None, converged, iterations, nfev, t0, history, method, message,
            labels=None, groups=None, x0=None, norm=2.0, cable_rest_length=None, criterion=None):
    ev = problem.evaluate(tau, c, p, offset=offset, gradient=False, x0=x0, norm=norm, cable_rest_length=cable_rest_length)
    hybrid = len(problem.cables) > 0
    l0 = problem.state[1][4] if hybrid else None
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
        cable_rest_length=None if not hybrid else np.array(l0, dtype=float),
        cable_EA=None if not hybrid else problem.cable_EA.copy(),
        cable_forces=None if not hybrid else np.asarray(ev.fem.cable_forces, dtype=float).copy(),
        cable_strain=None if not hybrid else np.asarray(ev.fem.cable_strain, dtype=float).copy(),
        criterion=criterion if converged else None,
    )


class _Scaled:
    """The objective of a :class:`ParameterVector` over y = scale * z (elementwise)."""

    def __init__(self, fun, scale):
        self.fun, self.scale = fun, np.asarray(scale, float)

    def __call__(self, y):
        f, g = self.fun(np.asarray(y, float) / self.scale)
        return f, g / self.scale


def parameter_groups(fun):
    """Slices of z of the parameter groups of a :class:`ParameterVector`: thickness, strain,
    pressure (unless fixed), rest offsets (free rest shape), cable rest lengths (with cables)."""
    groups = [("thickness", slice(0, fun.nt)), ("strain", slice(fun.nt, fun.nt + 1))]
    k = fun.nt + 1
    if not fun.fix_p:
        groups.append(("pressure", slice(k, k + 1)))
        k += 1
    if fun.free_rest:
        groups.append(("rest_offset", slice(k, k + fun.n_off)))
        k += fun.n_off
    if fun.cable_ref is not None:
        groups.append(("cable_rest_length", slice(k, k + len(fun.cable_ref))))
    return groups


def gauss_newton_scale(fun, z0, probes=16):
    """Scale of each variable of z: the square root of its Gauss-Newton diagonal
    (:meth:`ParameterVector.gauss_newton_diagonal`), floored within each parameter group at 1e-2
    of the group's median, so that L-BFGS-B works on variables of unit curvature."""
    D, _ = fun.gauss_newton_diagonal(z0, probes=probes)
    scale = np.ones_like(z0)
    for name, s in parameter_groups(fun):
        floor = 1e-2 * float(np.median(D[s]))
        if floor > 0:  # a group without curvature at z0 (e.g. slack cables) keeps its own scale
            scale[s] = np.sqrt(np.maximum(D[s], floor))
    return scale


def _lbfgsb(problem, M, z_tau0, strain0, pressure0, *, bounds, strain_bounds, pressure_bounds, fix_pressure,
            maxiter, tol, callback, method, labels=None, free_rest=False, offset0=None, deviation_tol=0.0,
            rest_bound=3.0, norm=2.0, rest_limit=None, cable_rest0=None, cable_strain=None, cable_bounds=(-1.0, 4.0),
            change_tol=0.0, change_window=10, precondition=False, rung_tol=0.0, first_step=1.0):
    t_start = time.perf_counter()
    if cable_rest0 is None and len(problem.cables):
        cable_rest0 = problem.cable_rest_length
    fun = ParameterVector(problem, M, strain0, pressure0, fix_pressure, free_rest, norm, cable_rest0=cable_rest0,
                          cable_strain=cable_strain)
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
    if fun.cable_ref is not None:
        z0.append(np.zeros(len(fun.cable_ref)))
        bnds += [tuple(map(float, cable_bounds))] * len(fun.cable_ref)
    z0 = np.concatenate(z0)
    lo_b, hi_b = np.array([b[0] for b in bnds], float), np.array([b[1] for b in bnds], float)
    # with every variable bounded, L-BFGS-B's first step (and each restart's) is minus the gradient
    # in y = scale z, i.e. -g_z / scale^2 in z: a uniform factor 1 / sqrt(first_step) shortens it
    scale = (gauss_newton_scale(fun, z0) if precondition else np.ones_like(z0)) / np.sqrt(float(first_step))

    stop = {"criterion": None, "message": None, "stall": False}
    since = [0]  # iterations of the history before the last restart after a stall
    deviations = []  # max deviation of the best point after each iteration (for rung_tol)

    def cb(intermediate_result):
        fun.history.append(fun.best[0])
        deviations.append(fun.best_dev)
        if callback is not None:
            callback(len(fun.history), fun.best[0])
        if fun.best_dev <= deviation_tol:
            stop.update(criterion="deviation", message="max deviation {:.3g} m <= deviation_tol".format(fun.best_dev))
            raise StopIteration
        change = objective_change(fun.history[since[0]:], change_window) if change_tol > 0 else None
        if change is not None and not change > 0:
            # no iteration of the window found a better point (each accepted step only lowered the
            # quadratic that answers where the FEM has no equilibrium): a stall, not convergence
            stop["stall"] = True
            raise StopIteration
        if change is not None and change <= change_tol:
            stop.update(criterion="objective_change",
                        message=CHANGE_MESSAGE.format(100.0 * max(change, 0.0), int(change_window), 100.0 * change_tol))
            raise StopIteration
        change = objective_change(deviations, change_window) if rung_tol > 0 else None
        if change is not None and change <= rung_tol:
            stop.update(criterion="rung", message=RUNG_MESSAGE.format(100.0 * change, int(change_window),
                                                                      100.0 * rung_tol))
            raise StopIteration

    # L-BFGS-B can stall where the FEM has no equilibrium along a line search; then it is restarted
    # (fresh curvature memory) from the best point, while that still pays (> 0.1 % per restart), and
    # after a stall (a change window without a better point) at most twice
    def run(scale, start, remaining):
        fy = _Scaled(fun, scale)
        ybnds = list(zip(lo_b * scale, hi_b * scale))
        stalls = 0
        for _ in range(5):
            before = fun.best[0]
            stop.update(stall=False, message=None)
            # one BLAS thread: L-BFGS-B's many small BLAS calls wait for a second thread otherwise,
            # and its idle threads keep spinning on the cores the FEM needs (docs/benchmarks.md)
            with threadpool_limits(limits=1, user_api="blas"):
                opt = scipy.optimize.minimize(
                    fy, np.clip(start * scale, lo_b * scale, hi_b * scale), jac=True, method="L-BFGS-B", bounds=ybnds,
                    callback=cb, options={"maxiter": max(remaining, 1), "ftol": tol, "gtol": 1e-8, "maxcor": 20},
                )
            remaining -= max(int(opt.nit), 1)
            if stop["stall"]:
                stalls += 1
                stop["message"] = STALL_MESSAGE.format(int(change_window), stalls)
                if stalls > 2 or remaining <= 0 or fun.best[1] is None:
                    break
                since[0] = len(fun.history)
                start = fun.best[1]
                continue
            if stop["criterion"] is not None or remaining <= 0 or opt.status == 1 or fun.best[1] is None:
                break
            if not fun.best[0] < (1.0 - 1e-3) * before:
                break
            start = fun.best[1]
        return opt, remaining

    opt, remaining = run(scale, z0, int(maxiter))
    if precondition and stop["criterion"] is None and remaining > 0 and len(fun.history) < max(int(change_window), 2):
        # the scaled stage ended on L-BFGS-B's own test before one change window: the scaling did
        # not suit this start (seen as a stop after 2 iterations at the initial deviation); the
        # stage goes on unscaled from its best point
        scale = np.ones_like(z0) / np.sqrt(float(first_step))
        opt, remaining = run(scale, z0 if fun.best[1] is None else fun.best[1], remaining)
    z = fun.best[1] if fun.best[1] is not None else opt.x / scale
    tau, c, p, offset = fun.split(z)
    if stop["criterion"] is None and fun.best_dev <= deviation_tol:  # reached in the last line search
        stop.update(criterion="deviation", message="max deviation {:.3g} m <= deviation_tol".format(fun.best_dev))
    criterion = stop["criterion"] or ("lbfgsb" if opt.success else None)
    return _result(
        problem, tau, c, p, offset=offset, converged=criterion is not None, iterations=len(fun.history),
        nfev=fun.nfev, t0=t_start, history=fun.history, method=method, criterion=criterion,
        message=stop["message"] or opt.message,
        labels=labels,
        groups=None if labels is None else np.asarray(z[: M.shape[1]], float), x0=fun.best_x, norm=norm,
        cable_rest_length=fun.cable_rest_length(z),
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
                   t0=t_start, history=history, method="ga", message=opt.message, x0=state["x"],
                   criterion="population")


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
    cable_rest0=None,
    cable_strain=None,
    cable_bounds=(-1.0, 4.0),
    change_tol=0.0,
    change_window=10,
    precondition=False,
    rung_tol=0.0,
    first_step=1.0,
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
    cable_rest0 : array_like (m,), optional
        Adjoint only, with a problem with cables: start rest lengths of the cables (m; default the
        problem's ``cable_rest_length``); they are optimised with the thicknesses (see
        :class:`~compas_pneuform.materialise.parameters.ParameterVector`).
    cable_strain : array_like (m,), optional
        Working strain of each cable at the start (fitted force / EA), the scale of its variable.
    cable_bounds : (float, float)
        Bounds of the scaled cable variables: l0 = l_ref (1 - cable_strain z), z within these.
    change_tol : float
        Adjoint only: stop (converged, ``criterion="objective_change"``) once the best objective
        fell by at most this fraction of its value over the last ``change_window`` iterations
        (:func:`objective_change`); 0 (default) leaves only L-BFGS-B's own tests. A window in
        which the best objective did not fall at all is a stall, not convergence: no accepted
        step found a better point (each only lowered the quadratic that answers a trial point
        without FEM equilibrium). L-BFGS-B then restarts from the best point (fresh curvature
        memory; the next window starts there), at most twice; a third stall ends the stage, not
        converged (``message`` "stalled: ...").
    change_window : int
        Iterations of the window of ``change_tol``.
    precondition : bool
        Adjoint only: L-BFGS-B works on ``y = s * z``, each variable of z scaled by the square root
        of its Gauss-Newton diagonal at the start (:func:`gauss_newton_scale`: 16 random adjoint
        probes of the data term, the smoothing terms exactly), so that every variable starts with
        a curvature of about one. The optimum is that of z; only the path to it changes (and
        L-BFGS-B's projected-gradient test ``gtol`` applies to the gradient w.r.t. y).
    rung_tol : float
        Adjoint only, for a stage that only starts the next one (a rung of the exponent ladder
        below its last exponent): also stop (converged, ``criterion="rung"``) once the max
        deviation of the best point fell by at most this fraction of its value over the last
        ``change_window`` iterations (or rose); 0 (default) switches the test off.
    first_step : float
        Adjoint only: factor of L-BFGS-B's first step (and of the first after each restart),
        taken before it knows any curvature: minus the gradient in its variables, every variable
        being bounded. The variables are scaled by ``1 / sqrt(first_step)``, a uniform scale that
        L-BFGS-B's later steps do not depend on. A stage that starts at an optimum carried over
        from a coarser level takes a short one: the full step leaves the FEM's equilibrium on fine
        meshes.

    Returns
    -------
    MaterialiseResult
        ``converged`` is True only when a stopping criterion was met, and ``criterion`` names it:
        ``"deviation"`` (max deviation at most ``deviation_tol``), ``"objective_change"`` and
        ``"rung"`` (above),
        ``"lbfgsb"`` (L-BFGS-B's relative reduction ``tol`` or projected gradient 1e-8 of the
        objective scaled to 1 at the start) or ``"population"`` (GA). A stop at ``maxiter`` or a
        failed line search is not converged (``criterion`` None).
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
                       offset0=offset0, cable_rest0=cable_rest0, cable_strain=cable_strain, cable_bounds=cable_bounds,
                       change_tol=float(change_tol), change_window=int(change_window),
                       precondition=bool(precondition), rung_tol=float(rung_tol), first_step=float(first_step))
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
    cable_rest0=None,
    cable_strain=None,
    cable_bounds=(-1.0, 4.0),
    change_tol=0.0,
    change_window=10,
    precondition=False,
    first_step=1.0,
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
    rest_bound, rest_limit, deviation_tol, norm, callback, cable_rest0, cable_strain, cable_bounds, change_tol,
    change_window, precondition, first_step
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
                   rest_bound=rest_bound, norm=norm, rest_limit=rest_limit, cable_rest0=cable_rest0,
                   cable_strain=cable_strain, cable_bounds=cable_bounds, change_tol=float(change_tol),
                   change_window=int(change_window), precondition=bool(precondition), first_step=float(first_step))
