"""Certificate of a fit: fresh equilibrium solves of the fitted force densities (SI units)."""

from typing import NamedTuple

import numpy as np

from ..errors import PneuformError
from ..fdm.equilibrium import EquilibriumResult

__all__ = ["Certificate", "certify"]

#: A fresh solve reproduces the fitted state if it lands within this fraction of the size (or of 1 m).
MISMATCH_TOL = 1e-6


class Certificate(NamedTuple):
    """Fresh equilibrium solves of the fitted q (SI units), see :func:`fit_forcedensities`.

    start: the geometry the certifying solve starts from, ``"target"`` or ``"fit"``;
    reproduced: that solve lands on the fitted state (within 1e-6 size);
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


def certify(problem, q, res, target, size):
    """Solve q afresh from the target (or the fitted) geometry and by inflation from the unloaded net."""
    data, loads = problem.data, problem.loads
    data.update_forcedensities(q)
    tol = MISMATCH_TOL * max(size, 1.0)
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
