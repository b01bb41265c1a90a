"""Best-fit force densities (paper section 3.1): the fit problem, its optimisers and its certificate."""

from .certificate import Certificate
from .forcedensities import FitResult, fit_forcedensities
from .problem import FitProblem

__all__ = ["Certificate", "FitProblem", "FitResult", "fit_forcedensities"]
