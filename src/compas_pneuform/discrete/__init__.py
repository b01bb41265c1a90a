"""Discretisation: the Mesh <-> array bridge, the one triangulation, the target surface and its
distance (the one deviation), the boundary, the span, and mesh checks."""

from .arrays import SPAN_DEFINITION, mesh_arrays, span
from .surface import TargetSurface, TriangleSurface, closest_points, deviation
from .triangulation import SCHEME, Triangulation, triangulate

__all__ = ["SCHEME", "SPAN_DEFINITION", "TargetSurface", "TriangleSurface", "Triangulation", "closest_points",
           "deviation", "mesh_arrays", "span", "triangulate"]
