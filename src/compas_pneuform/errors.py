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
    "SingularSystemError",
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


class SingularSystemError(ConvergenceError):
    """A linear system of a solver is singular (or too ill-conditioned to factor) at its state.

    The message names where (the vertices that carry the singular mode) and why (e.g. a vertex
    whose edges carry no force, a free edge that can move without changing the equilibrium).

    Attributes
    ----------
    vertices : list of int
        Indices (or keys, once a stage has translated them) of the vertices of the singular mode.
    """

    def __init__(self, message, vertices=(), iterations=None, residual=None):
        super().__init__(message, iterations=iterations, residual=residual)
        self.vertices = list(vertices)
