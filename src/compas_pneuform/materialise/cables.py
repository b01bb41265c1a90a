"""Cable-net alternative to the membrane: unstressed cable lengths from the fitted forces.

The force densities of the fit can be built as a net of cables instead of a graded membrane
(paper section 4.2). A cable of axial stiffness EA (N) that must carry the force F (N) at the
fitted length l (m) is cut to the unstressed length l0 = l / (1 + F / EA) (eq 15 with A the
cable's cross-section). SI units.
"""

from typing import NamedTuple

import numpy as np

from compas_pneuform.errors import InputError

__all__ = ["CableNet", "cable_net"]


class CableNet(NamedTuple):
    """Per-cable data of :func:`cable_net`.

    Attributes
    ----------
    edges : ndarray of int (m, 2)
    forces : ndarray (m,)
        Axial force (N).
    lengths : ndarray (m,)
        Stressed (fitted) length (m).
    rest_lengths : ndarray (m,)
        Unstressed length to cut (m).
    strain : ndarray (m,)
        Engineering strain F / EA.
    EA : ndarray (m,)
        Axial stiffness of each cable (N).
    """

    edges: np.ndarray
    forces: np.ndarray
    lengths: np.ndarray
    rest_lengths: np.ndarray
    strain: np.ndarray
    EA: np.ndarray

    def to_data(self, keys=None):
        """Plain JSON-able dict (one record per cable); ``keys`` maps vertex indices to mesh keys."""
        k = (lambda i: int(i)) if keys is None else (lambda i: keys[int(i)])  # noqa: E731
        return {
            "units": {"force": "N", "length": "m", "EA": "N"},
            "cables": [
                {"edge": [k(u), k(v)], "force": float(f), "length": float(l), "rest_length": float(l0),
                 "strain": float(s), "EA": float(ea)}
                for (u, v), f, l, l0, s, ea in zip(self.edges, self.forces, self.lengths, self.rest_lengths,
                                                   self.strain, self.EA)
            ],
            "total_rest_length": float(self.rest_lengths.sum()),
        }


def cable_net(*, edges, forces, lengths, EA):
    """Unstressed lengths of the cables of a fitted network.

    Parameters
    ----------
    edges : array_like of int (m, 2)
    forces : array_like (m,)
        Fitted axial forces (N), tension positive.
    lengths : array_like (m,)
        Fitted (stressed) lengths (m).
    EA : float or array_like (m,)
        Axial stiffness of the cables (N), one value for all or one per cable.

    Returns
    -------
    CableNet

    Raises
    ------
    InputError
        On mismatched shapes, non-positive lengths or stiffness, or a compressed cable.

    Examples
    --------
    >>> net = cable_net(edges=[[0, 1]], forces=[1000.0], lengths=[1.01], EA=1.0e5)
    >>> float(net.rest_lengths[0])
    1.0
    """
    E = np.asarray(edges, dtype=int).reshape(-1, 2)
    F = np.asarray(forces, dtype=float).ravel()
    L = np.asarray(lengths, dtype=float).ravel()
    EA = np.broadcast_to(np.asarray(EA, dtype=float), F.shape).copy() if np.ndim(EA) == 0 else np.asarray(EA, float).ravel()
    if not (len(E) == len(F) == len(L) == len(EA)):
        raise InputError(f"cables: {len(E)} edges, {len(F)} forces, {len(L)} lengths and {len(EA)} EA values differ")
    for name, a in (("length", L), ("EA", EA)):
        bad = np.flatnonzero(~(np.isfinite(a) & (a > 0)))
        if bad.size:
            raise InputError(f"cables: {name} of cable {int(bad[0])} must be positive and finite, got {a[bad[0]]}")
    bad = np.flatnonzero(~(np.isfinite(F) & (F >= 0)))
    if bad.size:
        raise InputError(f"cables: cable {int(bad[0])} has force {F[bad[0]]} N; a cable carries tension only")
    strain = F / EA
    return CableNet(E, F, L, L / (1.0 + strain), strain, EA)
