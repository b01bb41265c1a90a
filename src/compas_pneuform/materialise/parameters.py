"""The optimisation vector of a materialisation and its map to the model parameters.

z = [z_tau (tau = M z_tau: per face, or per group), c / c0, (p / p0), (offset / h), (z_cable)]:
thickness, rest strain c (r = 1 / (1 + c)), pressure (Pa), rest-vertex offsets (m) and the rest
lengths of the cables of a hybrid materialisation (m), scaled to order one.

The cables' rest lengths are ``l0 = l_ref (1 - e_ref z_cable)``: ``l_ref`` the start rest lengths,
``e_ref`` the working strain of each cable at the start (its fitted force / EA, at least 1e-4), so
that z_cable = 0 is the start and z_cable = 1 about doubles the cable's force (the cable's strain
grows by e_ref), z_cable = -1 makes it about slack.
"""

import numpy as np

from ..errors import PneuformError

__all__ = ["ParameterVector"]


class ParameterVector:
    """L-BFGS-B over z = [z_tau (tau = M z_tau), c / c0, (p / p0), (offset / h)] with failure handling."""

    def __init__(self, problem, M, strain0, pressure0, fix_pressure, free_rest, norm=2.0, cable_rest0=None,
                 cable_strain=None):
        self.pb, self.M = problem, M
        self.norm = float(norm)
        self.c0, self.p0 = float(strain0), float(pressure0)
        self.fix_p = fix_pressure or pressure0 == 0.0
        self.free_rest = bool(free_rest)
        self.nt = M.shape[1]
        self.nz = self.nt + 1 + (0 if self.fix_p else 1)
        self.offset_scale = problem.h  # rest offsets in units of the mean edge length  # rest offsets are a few percent of an edge
        self.n_off = 3 * len(problem.target) if self.free_rest else 0
        self.cable_ref = None if cable_rest0 is None else np.asarray(cable_rest0, dtype=float).ravel()
        if self.cable_ref is not None:
            e = np.full(len(self.cable_ref), 1e-3) if cable_strain is None else np.asarray(cable_strain, float).ravel()
            self.cable_scale = self.cable_ref * np.maximum(e, 1e-4)  # m per unit of z_cable
        self.nfail = 0
        self.f_scale = None
        self.last = None  # (f, g) of the last successful evaluation
        self.nfev = 0
        self.history = []
        self.best = (np.inf, None)
        self.best_x = None
        self.best_dev = np.inf
        self.last_f = np.inf

    def split(self, z):
        tau = self.M @ z[: self.nt]
        c = self.c0 * z[self.nt]
        p = self.p0 if self.fix_p else self.p0 * z[self.nt + 1]
        offset = z[self.nz : self.nz + self.n_off].reshape(-1, 3) * self.offset_scale if self.free_rest else None
        return tau, c, p, offset

    def chain(self, g_tau, g_strain, g_pressure, g_rest, g_cable):
        """A gradient w.r.t. the model parameters (as :meth:`MaterialiseProblem.evaluate`'s) as one w.r.t. z."""
        g = [self.M.T @ g_tau, [g_strain * self.c0]]
        if not self.fix_p:
            g.append([g_pressure * self.p0])
        if self.free_rest:
            g.append(np.asarray(g_rest).ravel() * self.offset_scale)
        if self.cable_ref is not None:
            g.append(-np.asarray(g_cable) * self.cable_scale)
        return np.concatenate(g)

    def gauss_newton_diagonal(self, z, probes=16, seed=0):
        """Estimate of the diagonal of the Gauss-Newton matrix of the (scaled) objective w.r.t. z.

        The data term's from random probes at z
        (:meth:`~compas_pneuform.materialise.problem.MaterialiseProblem.gauss_newton_probes`), plus
        the exact diagonals of the two smoothing terms (thickness and rest offsets); the taut
        penalty and the cable-force term are not in it. Evaluates the objective and gradient at z
        first (one evaluation). Returns the diagonal (nz,) and (f, g) of z.
        """
        nfail = self.nfail
        f, g = self(z)
        if self.nfail != nfail:
            raise PneuformError("materialise: no equilibrium at the point of the Gauss-Newton diagonal")
        tau, c, p, offset = self.split(z)
        D = np.zeros_like(g)
        for probe in self.pb.gauss_newton_probes(c, p, rest=self.free_rest, norm=self.norm, probes=probes, seed=seed):
            D += self.chain(*probe) ** 2
        D /= max(int(probes), 1)
        LM = (self.pb.L @ self.M).tocsc() if hasattr(self.M, "tocsc") else self.pb.L @ self.M
        D[: self.nt] += 2.0 * self.pb.smoothing * np.asarray(LM.multiply(LM).sum(axis=0)).ravel()
        if self.free_rest:
            Lv = self.pb.Lv.tocsc()
            col = np.asarray(Lv.multiply(Lv).sum(axis=0)).ravel()
            D[self.nz : self.nz + self.n_off] += 2.0 * self.pb.rest_smoothing * np.repeat(col, 3)
        return D * self.f_scale, (f, g)

    def cable_rest_length(self, z):
        """Rest lengths of the cables (m) of z, or None without cables."""
        if self.cable_ref is None:
            return None
        return self.cable_ref - self.cable_scale * np.asarray(z[self.nz + self.n_off :], dtype=float)

    def __call__(self, z):
        self.nfev += 1
        tau, c, p, offset = self.split(z)
        if self.best_x is not None and self.last_f > 2.0 * self.best[0]:
            # warm start from the best equilibrium so far when the last trial was much worse: it may
            # sit on another branch (SVK membranes have several equilibria where in compression)
            self.pb.warm_start(self.best_x, self.best_params)
        try:
            ev = self.pb.evaluate(tau, c, p, offset=offset, norm=self.norm, cable_rest_length=self.cable_rest_length(z))
        except PneuformError:
            self.nfail += 1
            if self.last is None:
                raise
            # no equilibrium here: answer with a steep quadratic about the last good point, so that
            # the line search backtracks towards it with consistent values and slopes
            f0, g0, z0 = self.last
            dz = np.asarray(z, dtype=float) - z0
            mu = 10.0 * max(abs(f0), 1.0) / max(float(dz @ dz), 1e-300)
            return f0 + float(g0 @ dz) + mu * float(dz @ dz), g0 + 2.0 * mu * dz
        if self.f_scale is None:
            self.f_scale = 1.0 / max(ev.objective, 1e-300)
        g = self.chain(ev.grad_thickness, ev.grad_strain, ev.grad_pressure, ev.grad_rest,
                       ev.grad_cable_rest_length) * self.f_scale
        f = ev.objective * self.f_scale
        self.last = (f, g, np.array(z, dtype=float))
        self.last_f = ev.objective
        if ev.objective < self.best[0]:
            self.best = (ev.objective, np.array(z))
            self.best_x = ev.vertices.copy()
            self.best_params = self.pb.state[1]
            self.best_dev = float(ev.deviation.max())
        return f, g
