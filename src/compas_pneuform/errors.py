"""Errors raised by compas_pneuform.

Every error a user can cause is a :class:`PneuformError`; its message names the problem
(which file, which vertex, which field) and what to change. The CLI prints it as one line
and exits non-zero; the RPC layer returns it as an error string.
"""

__all__ = [
    "PneuformError",
    "InputError",
    "SceneError",
    "NoEquilibriumError",
    "ConvergenceError",
]


class PneuformError(Exception):
    """Base class of all errors of compas_pneuform."""


class InputError(PneuformError, ValueError):
    """A file, mesh or array cannot be used as given (unreadable, NaN, non-manifold, ...)."""


class SceneError(InputError):
    """A scene names an unknown key, a missing field or a value out of range."""


class NoEquilibriumError(PneuformError):
    """No equilibrium exists for the given parameters (e.g. pressure above the ceiling for q).

    Attributes
    ----------
    limit : float or None
        The estimated limit of the load parameter (for example the critical pressure in Pa).
    """

    def __init__(self, message, limit=None):
        super().__init__(message)
        self.limit = limit


class ConvergenceError(PneuformError):
    """A solver did not converge; carries what it reached.

    Attributes
    ----------
    iterations : int
    residual : float
    """

    def __init__(self, message, iterations=None, residual=None):
        super().__init__(message)
        self.iterations = iterations
        self.residual = residual
