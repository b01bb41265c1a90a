"""Force density method with follower pressure and concrete weight: face loads, cached network data
and the equilibrium solve (Newton, continuation, stability)."""

from .equilibrium import EquilibriumResult, FDMData, solve_equilibrium
from .loads import FaceLoads, face_loads, face_loads_jacobian

__all__ = ["EquilibriumResult", "FDMData", "FaceLoads", "face_loads", "face_loads_jacobian", "solve_equilibrium"]
