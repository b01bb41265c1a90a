"""Factorisations of the FDM tangent and what they say about stability: the sign of the
determinant, the real eigenvalues nearest zero, and the SPD factor of D (SI units)."""

import numpy as np
from scipy.sparse.linalg import ArpackError, ArpackNoConvergence, LinearOperator, eigs, splu

from .._core import SparseCholesky

#: Tangents up to this size: all eigenvalues (dense); larger: the few nearest zero.
DENSE_EIG_MAX = 100
#: Eigenvalues of K nearest zero checked for a sign change (ARPACK, shift-invert).
NEAR_ZERO_EIGS = 4


def _perm_parity(perm):
    """+1 or -1: sign of a permutation, by counting cycles (pointer doubling, vectorised)."""
    n = len(perm)
    label = np.arange(n)
    p = np.asarray(perm)
    for _ in range(max(1, int(np.ceil(np.log2(max(n, 2))))) + 1):
        label = np.minimum(label, label[p])
        p = p[p]
    cycles = np.count_nonzero(label == np.arange(n))
    return -1 if (n - cycles) % 2 else 1


def _det_sign(lu):
    """Sign of the determinant of the matrix factorised by ``lu`` (+1 for a Cholesky factor)."""
    if isinstance(lu, SparseCholesky):
        return 1
    d = lu.U.diagonal()
    s = -1 if np.count_nonzero(d < 0) % 2 else 1
    return s * _perm_parity(lu.perm_r) * _perm_parity(lu.perm_c)


def _negative_eigenvalues(K, lu):
    """``(real, all)``: numbers of eigenvalues of the tangent ``K`` that are real and negative, and
    that have a negative real part; all eigenvalues for small ``K``, else the :data:`NEAR_ZERO_EIGS`
    nearest zero (shift-invert Arnoldi on the factor ``lu``). ``None`` if ARPACK fails.

    ``det(K)`` only sees an odd number of real eigenvalues crossing zero; a pair (e.g. two symmetric
    chains reaching their limit together) leaves its sign unchanged. A real pair crossing zero adds
    to both counts; a complex pair entering the left half plane (K stays regular) only to ``all``,
    and a complex pair splitting on the negative real axis only to ``real``.
    """
    n = K.shape[0]
    if n <= DENSE_EIG_MAX:
        ev = np.linalg.eigvals(K.toarray())
    else:
        op = LinearOperator((n, n), matvec=lambda v: lu.solve(np.asarray(v, dtype=float).ravel()), dtype=float)
        v0 = np.random.default_rng(0).standard_normal(n)  # reproducible, not orthogonal to symmetric modes
        try:
            ev = 1.0 / eigs(op, k=NEAR_ZERO_EIGS, which="LM", ncv=min(n - 1, 3 * NEAR_ZERO_EIGS), tol=1e-4, v0=v0,
                            return_eigenvectors=False)
        except (ArpackNoConvergence, ArpackError):
            return None
    neg = ev.real < 0
    real = np.abs(ev.imag) <= 1e-3 * np.abs(ev)
    return int(np.count_nonzero(neg & real)), int(np.count_nonzero(neg))


def _factor_spd(A, data=None):
    """Factor of the symmetric force density matrix ``A`` (CSC) with a ``.solve(b)`` for b (nf,) or (nf, k).

    The supernodal Cholesky of the C++ core when ``A`` is positive definite (always for q > 0 and
    every free vertex connected to a support); its symbolic analysis is done once per ``data``
    (:class:`FDMData`, whose pattern of ``D`` is fixed) and shared by all its factors, each of
    which stays valid. Otherwise (q of mixed sign, or singular) SuperLU in symmetric mode, which
    raises ``RuntimeError`` when ``A`` is exactly singular and gives :func:`_det_sign`.
    """
    like = getattr(data, "_chol", None)
    try:
        chol = SparseCholesky(A, like=like)
    except ValueError:  # another pattern than the one analysed: analyse it
        like, chol = None, SparseCholesky(A)
    if data is not None and like is None:
        data._chol = chol
    if chol.factorize(A):
        return chol
    return splu(A, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0, options={"SymmetricMode": True})
