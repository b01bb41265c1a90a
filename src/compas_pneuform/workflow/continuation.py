"""Continuation in the exponent P of the power-mean (max-deviation) objective, shared by the
per-face and the grouped stages."""

import numpy as np

from ..errors import PneuformError

__all__ = ["exponents", "ladder"]


def ladder(exponents, stage, start, say, name):
    """Continuation in the exponent P of the objective: ``stage(result, P)`` for each P in turn,
    each started from the last result kept; a result is kept only while it lowers the max
    deviation (by more than 0.1 %), the first that does not (or finds no equilibrium) ends the
    ladder. Returns the last result kept and the exponents kept."""
    kept = []
    for P in exponents:
        try:
            res = stage(start, P)
        except PneuformError:
            if start is None:
                raise
            break
        say(name.split()[0], "{} (P = {:g}): max deviation {:.4g} m in {:.1f} s".format(name, P, res.max_deviation, res.time_s))
        if start is not None and not res.max_deviation < (1.0 - 1e-3) * start.max_deviation:
            break
        start = res
        kept.append(float(P))
    return start, kept


def exponents(settings):
    """The exponents P of the power-mean stages: 4, 8, ... up to ``norm`` with ``norm_continuation``."""
    norm = float(settings.norm)
    return [P for P in 2.0 ** np.arange(1, 8) if P < norm] + [norm] if settings.norm_continuation else [norm]
