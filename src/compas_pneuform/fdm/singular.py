"""Where a tangent stiffness of the force density network is singular, in words (SI units).

A factorisation that fails ("Factor is exactly singular") is a state of the solver, not an
internal error: :func:`factor_or_raise` factors the matrix and, if it cannot, raises
:class:`~compas_pneuform.errors.SingularSystemError` naming the free vertices that carry the
singular mode and why: vertices whose rows are (numerically) zero (their edges carry no force and
no load stiffens them), or, for a matrix small enough, the vertices with the largest share of
the singular vector of the smallest singular value (a mechanism of the network, or a limit point
of the pressure load: a free rim that can move without changing the equilibrium).
"""

import numpy as np
from scipy.sparse.linalg import splu

from ..errors import SingularSystemError

__all__ = ["factor_or_raise", "singular_error", "singular_vertices", "DENSE_LIMIT"]

#: Largest number of unknowns for which the singular mode is found with a dense SVD.
DENSE_LIMIT = 1500

#: A row block whose norm is below this fraction of the largest is read as zero.
ZERO_ROW = 1e-13


def singular_vertices(K, free, count=6):
    """(vertices, why): the vertex indices of the singular mode of ``K`` ((3 nf, 3 nf) over ``free``)."""
    K = K.tocsr()
    nf = len(free)
    rows = np.sqrt(np.asarray(K.multiply(K).sum(axis=1)).ravel()).reshape(nf, 3).max(axis=1)
    big = float(rows.max()) if nf else 0.0
    zero = np.flatnonzero(~np.isfinite(rows) | (rows <= ZERO_ROW * max(big, 1e-300)))
    if len(zero):
        return [int(free[i]) for i in zero[:count]], "their edges carry no force (zero rows of the stiffness)"
    if 3 * nf <= DENSE_LIMIT:
        A = K.toarray()
        if np.isfinite(A).all():
            _, sv, vt = np.linalg.svd(A)
            mode = np.linalg.norm(vt[-1].reshape(nf, 3), axis=1)
            order = np.argsort(-mode)[:count]
            return [int(free[i]) for i in order], ("they carry the singular mode (smallest singular value {:.3g} of "
                                                   "the largest {:.3g}): a mechanism or a limit point of the pressure "
                                                   "load there".format(sv[-1], sv[0]))
        return [], "the stiffness has non-finite entries (force densities overflow)"
    return [], "the stiffness is singular (a mechanism or a limit point of the pressure load)"


def singular_error(K, free, where, error):
    """The :class:`SingularSystemError` of a failed factorisation of ``K`` (``error`` its message)."""
    vertices, why = singular_vertices(K, free)
    return SingularSystemError("{}: the tangent stiffness is singular ({}) at vertices {}: {}".format(
        where, " ".join(str(error).split()), vertices, why), vertices=vertices)


def factor_or_raise(K, free, where, **options):
    """``splu(K, **options)``, or :class:`SingularSystemError` naming ``where``, the vertices and why."""
    try:
        return splu(K, **options)
    except RuntimeError as e:
        raise singular_error(K, free, where, e) from None
