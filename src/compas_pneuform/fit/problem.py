"""The fit problem: objective, exact adjoint gradient and frozen-feature models (SI units).

:class:`FitProblem` owns its warm start: the last equilibrium is kept as the start of the next
solve; callers change it only through :meth:`FitProblem.warm_start` and
:meth:`FitProblem.forget_start`.
"""

import numpy as np
from scipy.optimize import minimize_scalar
from scipy.sparse import csr_matrix

from ..errors import ConvergenceError, InputError, NoEquilibriumError
from .kkt import StepSystem

__all__ = ["FitProblem", "FrozenFeatures"]

#: Newton iterations within which the residual of a trial solve must halve (else the trial fails).
TRIAL_STALL = 5


class FrozenFeatures:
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

    def keeping(self, old, xf):
        """These features (the closest at the free vertices ``xf`` (nf, 3), m), with the feature of
        ``old`` kept at each vertex where its distance is the same (to round-off: 1e-9 relative, 1e-14 of the
        coordinates' size): a vertex equidistant to several features (e.g. on a plane of symmetry of
        the target) keeps its frozen feature instead of taking the one a tie-break picks, so that
        ``key`` changes only where the closest feature did."""
        d_new = np.linalg.norm(self.residual(xf).reshape(-1, 3), axis=1)
        d_old = np.linalg.norm(old.residual(xf).reshape(-1, 3), axis=1)
        scale = float(np.abs(xf).max()) if len(xf) else 0.0
        same = np.abs(d_old - d_new) <= 1e-9 * d_new + 1e-14 * scale
        if not same.any():
            return self
        return FrozenFeatures(np.where(same[:, None, None], old.M, self.M), np.where(same[:, None], old.c, self.c),
                              np.where(same, old.key, self.key))


class FitProblem:
    """Objective and exact gradient of the fit; keeps the last equilibrium as warm start."""

    def __init__(self, data, surface, target, objective, loads):
        self.data, self.surface, self.target, self.objective = data, surface, target, objective
        self.loads = loads  # dict(pressure=, area_load=, point_loads=)
        self.x = None  # the warm start: the last equilibrium (n, 3) m, or None
        self.evaluations = 0
        self.continuation = True
        self.stall = 0  # see FDMData.solve; TRIAL_STALL during trial()

    def step_system(self):
        """The :class:`~compas_pneuform.fit.kkt.StepSystem` of this network (built on first use)."""
        if getattr(self.data, "_step_system", None) is None:
            self.data._step_system = StepSystem(self.data)
        return self.data._step_system

    def warm_start(self, x):
        """Start the next equilibrium solve from ``x`` ((n, 3) m)."""
        self.x = x

    def forget_start(self):
        """Start the next equilibrium solve from the network's own geometry."""
        self.x = None

    def solve(self, q):
        self.data.update_forcedensities(q)
        res, state = self.data.solve(x0=self.x, return_state=True, continuation=self.continuation,
                                     stall=self.stall, **self.loads)
        if not res.converged:
            raise ConvergenceError("equilibrium did not converge", residual=res.residual)
        self.x = res.vertices
        return res, state

    def trial(self, q):
        """:meth:`solve` of a trial step: Newton from the warm start (and once from the linear
        solution) without load continuation, so that a step beyond the load ceiling of its force
        densities fails in a few Newton iterations instead of a continuation down to the ceiling
        (each Newton solve gives up once its residual has not halved in :data:`TRIAL_STALL` iterations).
        Raises :class:`~compas_pneuform.errors.ConvergenceError` (or ``NoEquilibriumError``) then;
        a step that converges gives the same equilibrium as :meth:`solve`."""
        keep, self.continuation, self.stall = self.continuation, False, TRIAL_STALL
        try:
            return self.solve(q)
        finally:
            self.continuation, self.stall = keep, 0

    def closest(self, x):
        """Closest points S (nf, 3) of the free vertices: on the target surface, or the target vertices."""
        free = self.data.free
        if self.objective == "vertex":
            return self.target[free]
        return self.surface.closest(x[free])[0]

    def model(self, x):
        """The frozen-feature residual (:class:`FrozenFeatures`) at the free vertices of ``x``."""
        nf = len(self.data.free)
        if self.objective == "vertex":
            return FrozenFeatures(np.broadcast_to(np.eye(3), (nf, 3, 3)).copy(), self.target[self.data.free], np.zeros(nf, int))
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
        return FrozenFeatures(M, S, key)

    def model_gradient(self, state, model, r):
        """df/dq (m,) of ``f = |model.residual(X)|^2`` at the equilibrium ``state`` (adjoint; r its residual)."""
        x = state.x
        lam = self.data.adjoint(state, full(x, self.data.free, 2.0 * (model.J.T @ r).reshape(-1, 3)),
                                pressure=self.loads["pressure"], area_load=self.loads["area_load"])
        return -self.data.dresidual_dq_T(x, lam)

    def model_value_and_grad(self, q, model):
        """f (m^2) and df/dq (m,) of the frozen-feature objective ``model`` at force densities q."""
        res, state = self.solve(q)
        r = model.residual(res.vertices[self.data.free])
        return float(r @ r), self.model_gradient(state, model, r)

    def value(self, q):
        """f (m^2) at force densities q (the true objective; as :meth:`value_and_grad`, without the gradient)."""
        self.evaluations += 1
        res, _ = self.solve(q)
        x = res.vertices
        d = x[self.data.free] - self.closest(x)
        return float(np.sum(d * d))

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


def check_options(objective, method, target_vertices, n):
    if objective not in ("surface", "vertex"):
        raise InputError(f"objective must be 'surface' or 'vertex', got {objective!r}")
    if method not in ("lm", "lbfgsb", "gd"):
        raise InputError(f"method must be 'lm', 'lbfgsb' or 'gd', got {method!r}")
    if objective == "vertex" and len(target_vertices) != n:
        raise InputError(f"objective='vertex' needs one target vertex per network vertex ({n}), "
                         f"got {len(target_vertices)}")


def initial_q(problem, m, scale, bounds):
    """Best uniform q (1-D bounded search on log q around the estimate ``scale``)."""
    lo, hi = np.log(scale) - np.log(100.0), np.log(scale) + np.log(100.0)
    lo, hi = max(lo, bounds[0]), min(hi, bounds[1])
    problem.continuation = False  # near the ceiling: fail fast, the search moves to larger q

    def f(s):
        try:
            return problem.value(np.full(m, np.exp(s)))
        except (NoEquilibriumError, ConvergenceError):
            problem.forget_start()
            return np.inf

    with np.errstate(invalid="ignore"):
        r = minimize_scalar(f, bounds=(lo, hi), method="bounded", options={"xatol": 0.05})
    problem.forget_start()
    problem.continuation = True
    return np.full(m, float(np.exp(r.x)))


def full(x, free, values):
    out = np.zeros_like(x)
    out[free] = values
    return out
