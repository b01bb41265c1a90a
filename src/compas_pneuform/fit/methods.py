"""Optimisers of the fit in s = log q: Levenberg-Marquardt on frozen target features with an outer
loop over the features, gradient descent (eq 10), and the stationarity test (SI units)."""

from typing import NamedTuple

import numpy as np
from scipy.sparse import bmat, coo_matrix, diags, identity
from scipy.sparse.linalg import splu

from ..errors import ConvergenceError, NoEquilibriumError, SingularSystemError
from .kkt import RESIDUAL_TOL, backward_error
from .problem import full

__all__ = ["projected_stationarity", "outer_loop", "gradient_descent", "levenberg_marquardt"]

#: Halvings of a step in log q that would raise the true distance, before the surface fit gives up.
HALVINGS = 20

#: Steps over which Levenberg-Marquardt measures its rate of decrease (``ftarget``, stalls).
RATE_WINDOW = 15

#: Levenberg-Marquardt stops, stalled (not converged), when its last :data:`RATE_WINDOW` steps
#: lowered f by less than this fraction together.
STALL_DECREASE = 1e-3


def projected_stationarity(f, gs, s, sbounds, active):
    """First-order optimality of f in s = log q: max |projected df/ds| / f (0 = stationary).

    Components of the variables at a bound that point out of the box are dropped (a minimum there is
    allowed), and so are the edges that are no variables. A value ``eps`` means that changing any
    one q by 1 % changes f by at most about ``0.01 eps f``.
    """
    gs = np.where(active, gs, 0.0)
    gs = np.where((s <= sbounds[0] + 1e-12) & (gs > 0), 0.0, gs)
    gs = np.where((s >= sbounds[1] - 1e-12) & (gs < 0), 0.0, gs)
    return float(np.abs(gs).max() / max(f, 1e-300)) if len(gs) else 0.0


def outer_loop(problem, s, sbounds, maxiter, tol, after_iteration, fsmall, gtol, active, deviation_tol=0.0):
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
        problem.warm_start(x1)
        for k in range(HALVINGS + 1):
            st = s0 + 0.5 ** k * (s1 - s0)
            try:
                res, _ = problem.trial(np.exp(st))
            except (NoEquilibriumError, ConvergenceError):
                problem.warm_start(x0)
                continue
            mod = problem.model(res.vertices)
            fn = float(np.sum(mod.residual(res.vertices[free]) ** 2))
            if fn < ftrue:
                return st, mod, fn, k
            problem.warm_start(x0)
        return None

    problem.solve(np.exp(s))
    model = problem.model(problem.x)
    ftrue = float(np.sum(model.residual(problem.x[free]) ** 2))
    its, outer, mu = 0, 0, None
    while its < maxiter:
        outer += 1
        x0 = problem.x
        out = levenberg_marquardt(problem, model, s, sbounds, maxiter - its, tol, after_iteration, fsmall, gtol,
                                   active, mu=mu, true_f=true_f)
        its += out.iterations
        mu = out.mu
        if out.iterations == 0:
            break  # the refreshed (exact to first order) problem is stationary, or gives no step
        found = along(s, out.s, x0, out.x)
        if found is None and out.iterations > 1 and its < maxiter:
            # the inner path misled: its first step is a descent direction of the true objective
            # (both agree to first order at s), unless s is at a kink of the distance
            one = levenberg_marquardt(problem, model, s, sbounds, 1, tol, lambda s, f: None, fsmall, gtol, active,
                                       mu=mu)
            its += one.iterations
            found = along(s, one.s, x0, one.x) if one.iterations else None
        if found is None:
            problem.warm_start(x0)
            break
        snew, new, fnew, halvings = found
        new = new.keeping(model, problem.x[free])  # ties keep their feature: a change is a change of distance
        changed = int(np.count_nonzero(new.key != model.key))
        s, model, ftrue = snew, new, fnew
        if out.stalled:
            break  # Levenberg-Marquardt crawls here: the caller goes on (L-BFGS-B on the true objective)
        if out.converged and halvings == 0 and changed == 0:
            break
        if fnew <= fsmall:
            break
        if deviation_tol and np.linalg.norm(new.residual(problem.x[free]).reshape(-1, 3), axis=1).max() <= deviation_tol:
            break  # every vertex within deviation_tol of the target (the refreshed features are the closest)
    return s, outer, its


def gradient_descent(problem, q, lo, hi, maxiter, tol, step, active, after_iteration):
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
                problem.forget_start()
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


def _step_lu(H, K, B, mu, rhs):
    """The step system of :func:`levenberg_marquardt` by SuperLU with threshold pivoting (slower, and
    filling in more, than :class:`~compas_pneuform.fit.kkt.StepSystem`, for when that fails), or None."""
    A = bmat([[H, K.T], [K, -(B @ B.T) / mu]], format="csc")
    try:
        sol = splu(A, permc_spec="COLAMD", diag_pivot_thresh=0.1).solve(rhs)
    except RuntimeError:
        return None
    return sol if backward_error(A, sol, rhs)[0] <= RESIDUAL_TOL else None


class _LMResult(NamedTuple):
    s: np.ndarray
    x: np.ndarray
    f: float
    converged: bool
    iterations: int
    mu: float
    stalled: bool = False  # stopped on STALL_DECREASE


def levenberg_marquardt(problem, model, s, sbounds, maxiter, tol, after_iteration, fsmall, gtol, active, mu=None,
                         true_f=None, ftarget=None):
    """Levenberg-Marquardt on s = log q for the residual ``model`` (one sparse KKT solve per step).

    With ``true_f`` (a function of the vertices) the solve stops early, not converged, as soon as
    ``true_f`` rises (the frozen features are then out of date) and returns the iterate with the
    lowest ``true_f`` (or the rising one if that is the first step, for the caller to shorten).
    Converged means ``f <= fsmall`` or :func:`stationarity` of the model objective ``<= gtol``; the
    step tests (``tol``) only trigger that check.
    With ``ftarget`` the solve gives up (not converged) as soon as ``f`` cannot reach ``ftarget``
    at its present rate: the decrease over the last :data:`RATE_WINDOW` steps, repeated over the
    iterations left, would leave ``f > ftarget`` (a start that is kept only if it reaches
    ``ftarget``; Levenberg-Marquardt converging to a zero residual speeds up, it does not slow down).
    It stops, not converged and ``stalled``, once its last :data:`RATE_WINDOW` steps lowered ``f`` by
    less than :data:`STALL_DECREASE` together (damped ever more at a kink of the true objective, e.g.
    free-edge vertices switching between target faces: :func:`outer_loop` then ends, and the fit goes on
    with L-BFGS-B).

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

    def evaluate(s, trial=False):
        q = np.exp(np.minimum(s, 700.0))  # exp(700) ~ 1e304: no overflow
        res, state = problem.trial(q) if trial else problem.solve(q)
        return state, model.residual(res.vertices[free])

    system = problem.step_system()
    Jx = model.J
    Hr = (Jx.T @ Jx).tocsr()
    Hr = Hr + identity(3 * nf) * (1e-9 * max(float(Hr.diagonal().max()), 1e-300))

    def stationarity(state, r, model, s, f):
        try:
            g = problem.model_gradient(state, model, r)
        except SingularSystemError:
            return np.inf  # no adjoint at a singular tangent: not a stationary point the test can certify
        return projected_stationarity(f, g * np.exp(s), s, sbounds, active)

    state, r = evaluate(s)
    f = float(r @ r)
    best = (f, s, state.x, 0)  # lowest true objective met (the model is exact at the start)
    fs = [f]  # f after every step (for ftarget)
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
            try:
                lam0 = data.adjoint(state, full(x, free, (Jx.T @ r).reshape(-1, 3)), pressure=pl["pressure"],
                                    area_load=pl["area_load"])
                grad = -data.dresidual_dq_T(x, lam0) * qq
                mu = 1e-3 * max(float(np.abs(grad).max()) ** 2 / max(f, 1e-300), 1e-300)
            except SingularSystemError:
                # singular tangent at the start (a limit point): no gradient to scale by; a damping of
                # the size of f keeps the first steps in log q short, the KKT system stays regular
                mu = max(f, 1e-300)
        checked = False
        for attempt in range(40):
            # variables the step would push across a bound are moved onto it and held there (their
            # known step enters the right-hand side), so that dx stays the linearised response
            held, dsheld = np.zeros(m, bool), np.zeros(m)
            for _ in range(4):
                Bh = B if not held.any() else (B @ diags((~held).astype(float))).tocsr()
                # eliminate ds = -B^T lam / mu: saddle point system in (dx, lam), by vertex blocks
                rhs = np.concatenate([g, -(B @ dsheld)])
                sol = system.solve(Hr, K, d, (~held).astype(float), mu, rhs)
                if sol is None:
                    sol = _step_lu(Hr, K, Bh, mu, rhs)
                if sol is None:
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
                problem.warm_start(xp)  # the linearised equilibrium predicts the new state: warm start
                try:
                    state_n, r_n = evaluate(snew, trial=True)  # a step without equilibrium fails fast
                    fn = float(r_n @ r_n)
                except (NoEquilibriumError, ConvergenceError):
                    problem.warm_start(state.x)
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
            problem.warm_start(state.x)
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
            problem.warm_start(best[2])
            return _LMResult(best[1], best[2], best[0], False, it, mu)
        if f <= fsmall or ((decrease <= tol * f or step <= tol) and stationarity(state, r, model, s, f) <= gtol):
            return _LMResult(s, state.x, f, True, it, mu)
        fs.append(f)
        if len(fs) > RATE_WINDOW and f > (1.0 - STALL_DECREASE) * fs[-1 - RATE_WINDOW]:
            return _LMResult(s, state.x, f, False, it, mu, stalled=True)  # a crawl (damping up, steps tiny)
        if ftarget is not None and len(fs) > RATE_WINDOW:
            rate = fs[-1] / fs[-1 - RATE_WINDOW]  # < 1: every accepted step lowers f
            if f * rate ** ((maxiter - it) / RATE_WINDOW) > ftarget:
                return _LMResult(s, state.x, f, False, it, mu)  # ftarget out of reach at this rate
    return _LMResult(s, state.x, f, False, maxiter, mu)
