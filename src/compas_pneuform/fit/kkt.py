"""The saddle point system of a Levenberg-Marquardt step of the fit, factorised by vertex blocks.

The step of :func:`~compas_pneuform.fit.methods.levenberg_marquardt` solves

    [[H, K^T], [K, -C]] [dx, lam] = [g, h]

with ``H = J_x^T J_x`` (3x3 blocks per free vertex, singular along the target's tangent planes but
for a 1e-9 regularisation), ``K`` the FDM tangent and ``C = B B^T / mu``. The diagonal pivots of
``H`` are then tiny and a factorisation that takes them (SuperLU in symmetric mode) loses every
digit on large networks (relative residuals of 10 to 1000 were measured at 6,144 faces), while one
that pivots for size (SuperLU with a threshold) fills in without bound. Here the unknowns are
ordered by vertex, ``(dx_i, lam_i)`` side by side with the 6x6 block pattern of the vertex graph
(explicit zeros completing it), so that the block LDL^T of the C++ core
(:class:`~compas_pneuform._core.SparseBlockLDLT`) eliminates the six dofs of a vertex together:
its pivot block holds ``K_ii``, which is regular, whatever ``H_ii`` is. The rows and columns are
scaled to unit max norm first; every solve is checked by its backward error (with up to
:data:`REFINEMENTS` steps of iterative refinement) and ``None`` is returned when it stays above
:data:`RESIDUAL_TOL`.
"""

import numpy as np
from scipy.sparse import csc_matrix

__all__ = ["StepSystem"]

#: Backward error ``|A x - b| / (|A| |x| + |b|)`` (max norms) above which a solve of the step
#: system counts as failed.
RESIDUAL_TOL = 1e-10
#: Steps of iterative refinement at most (each a solve with the factor).
REFINEMENTS = 3


def backward_error(A, x, b, norm_a=None):
    """Normwise backward error ``|b - A x| / (|A| |x| + |b|)`` of a solution ``x`` (max norms; inf
    if anything is not finite): the relative change of ``A`` and ``b`` that makes ``x`` exact."""
    with np.errstate(over="ignore", invalid="ignore"):
        r = b - A @ x
        if norm_a is None:
            norm_a = float(abs(A).sum(axis=1).max())
        den = norm_a * float(np.abs(x).max()) + float(np.abs(b).max())
        err = float(np.abs(r).max()) / den if den > 0 else 0.0
    return (err if np.isfinite(err) else np.inf), r


class StepSystem:
    """The step system of one FDM network in per-vertex order, its pattern built once.

    Parameters
    ----------
    data : :class:`~compas_pneuform.fdm.equilibrium.FDMData`
    """

    def __init__(self, data):
        from .._core import SparseBlockLDLT  # the compiled core, imported where it runs

        self._ldlt_type = SparseBlockLDLT
        nf = len(data.free)
        self.nf = nf
        kpat = data._newton_pattern()
        kr = np.repeat(np.arange(3 * nf), np.diff(kpat.indptr))  # dof rows of K's stored entries
        kc = kpat.indices.astype(np.int64)
        # vertex graph of K (with the diagonal), each pair a dense 6x6 block
        vkey = np.unique(np.concatenate([(kr // 3) * nf + kc // 3, (kc // 3) * nf + kr // 3, np.arange(nf) * (nf + 1)]))
        vi, vj = vkey // nf, vkey % nf
        a = np.arange(6)
        rows = (6 * vi[:, None, None] + a[None, :, None]).repeat(6, 2).ravel()
        cols = (6 * vj[:, None, None] + a[None, None, :]).repeat(6, 1).ravel()
        n = 6 * nf
        self.n = n
        self._keys = np.sort(rows * n + cols)
        self.indices = (self._keys % n).astype(np.int32)
        self.indptr = np.searchsorted(self._keys // n, np.arange(n + 1)).astype(np.int32)
        self._row = np.repeat(np.arange(n), np.diff(self.indptr))
        # K at (lam_i, dx_j) and K^T at (dx_j, lam_i)
        li, lj = 6 * (kr // 3) + 3 + kr % 3, 6 * (kc // 3) + kc % 3
        self._pos_k = np.concatenate([self._where(li, lj), self._where(lj, li)])
        # C = sum over edges of d_e d_e^T on the multipliers of its free ends, with signs
        u, v = data.fidx[data.edges[:, 0]], data.fidx[data.edges[:, 1]]
        pos, sign, edge = [], [], []
        for p, q, s in ((u, u, 1.0), (v, v, 1.0), (u, v, -1.0), (v, u, -1.0)):
            e = np.flatnonzero((p >= 0) & (q >= 0))
            r = (6 * p[e, None, None] + 3 + np.arange(3)[None, :, None]).repeat(3, 2)
            c = (6 * q[e, None, None] + 3 + np.arange(3)[None, None, :]).repeat(3, 1)
            pos.append(self._where(r.ravel(), c.ravel()))
            sign.append(np.full(9 * len(e), s))
            edge.append(e)
        self._pos_c, self._sign_c, self._edge_c = np.concatenate(pos), np.concatenate(sign), np.concatenate(edge)
        self._hr = None  # (H, its positions)
        self._factor = None  # the analysed LDL^T (shared by every factorisation)

    def _where(self, rows, cols):
        key = np.asarray(rows, np.int64) * self.n + np.asarray(cols, np.int64)
        pos = np.searchsorted(self._keys, key)
        assert np.array_equal(self._keys[np.minimum(pos, len(self._keys) - 1)], key), "entry outside the block pattern"
        return pos

    def _order(self, top, bottom):
        z = np.empty((self.nf, 6))
        z[:, :3], z[:, 3:] = top.reshape(-1, 3), bottom.reshape(-1, 3)
        return z.ravel()

    def solve(self, H, K, d, weights, mu, rhs):
        """The step ``[dx, lam]`` (6 nf,) in the caller's order, or ``None`` if the factorisation fails
        or its solve stays inaccurate.

        Parameters
        ----------
        H : (3nf, 3nf) sparse
            ``J_x^T J_x`` plus its regularisation (the same matrix for many calls: positions cached).
        K : (3nf, 3nf) CSR on the FDM Newton pattern
        d : (m, 3) float
            ``dR/ds_e`` at the first end of every edge (its second end gets ``-d``).
        weights : (m,) float
            1 for the edges whose ``s`` is free, 0 for those held on a bound.
        mu : float
            Damping; ``C = sum_e weights_e d_e d_e^T / mu``.
        rhs : (6nf,) float
            ``[g, h]`` in the caller's order.
        """
        if self._hr is None or self._hr[0] is not H:
            Hc = H.tocoo()
            r, c = 6 * (Hc.row // 3) + Hc.row % 3, 6 * (Hc.col // 3) + Hc.col % 3
            self._hr = (H, self._where(r, c), Hc.data)
        _, pos_h, hval = self._hr
        dd = (d[:, :, None] * d[:, None, :]) * (weights / mu)[:, None, None]
        cval = -self._sign_c * dd.reshape(-1, 9)[self._edge_c].ravel()
        vals = np.bincount(np.concatenate([pos_h, self._pos_k, self._pos_c]),
                           weights=np.concatenate([hval, K.data, K.data, cval]), minlength=len(self._keys))
        if not np.isfinite(vals).all():
            return None
        scale = 1.0 / np.sqrt(np.maximum(np.maximum.reduceat(np.abs(vals), self.indptr[:-1]), 1e-300))
        S = csc_matrix((vals * scale[self._row] * scale[self.indices], self.indices, self.indptr), shape=(self.n, self.n))
        if self._factor is None:
            self._factor = self._ldlt_type(S)  # symmetric: the CSR arrays are those of the CSC
        f = self._factor
        if not f.factorize(S):
            return None
        # (the backward error of the scaled system S y = c, y = x / scale, c = scale b, which is
        # the one factorised: in the unscaled one the largest entries (C ~ 1e12) would hide any error)
        c = scale * self._order(rhs[:3 * self.nf], rhs[3 * self.nf:])
        norm_s = float(np.add.reduceat(np.abs(S.data), self.indptr[:-1]).max())
        y = f.solve(c)
        for k in range(REFINEMENTS + 1):
            err, r = backward_error(S, y, c, norm_s)
            if err <= RESIDUAL_TOL:
                x = (scale * y).reshape(-1, 6)
                return np.concatenate([x[:, :3].ravel(), x[:, 3:].ravel()])
            if k < REFINEMENTS and np.isfinite(err):
                y = y + f.solve(r)  # a step of iterative refinement
        return None
