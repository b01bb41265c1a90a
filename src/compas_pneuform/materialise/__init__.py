"""Materialisation of the fitted force flow (paper section 3.2): the initial design (eqs 15-17), the
FEM problem (eq 18), its parameter vector, the optimisers, grouping into materials and cable nets."""

from .cables import CableNet, cable_net
from .grouping import Grouping, group_thickness, grouping_cost, split_collapsed
from .initial import InitialMaterialisation, initial_materialisation, membrane_forces, scaled_rest
from .optimise import MaterialiseResult, optimise, optimise_grouped
from .parameters import ParameterVector
from .problem import Evaluation, MaterialiseProblem

__all__ = ["CableNet", "Evaluation", "Grouping", "InitialMaterialisation", "MaterialiseProblem", "MaterialiseResult",
           "ParameterVector", "cable_net", "group_thickness", "grouping_cost", "initial_materialisation",
           "membrane_forces", "optimise", "optimise_grouped", "scaled_rest", "split_collapsed"]
