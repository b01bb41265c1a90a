"""Names for the array shapes of the public functions (documentation aliases, numpy arrays)."""

import numpy as np

__all__ = ["FloatN", "FloatNx3", "IntNx2", "IntNx3"]

FloatN = np.ndarray  #: (n,) float
FloatNx3 = np.ndarray  #: (n, 3) float, m
IntNx2 = np.ndarray  #: (m, 2) int, vertex indices of edges
IntNx3 = np.ndarray  #: (f, 3) int, vertex indices of triangles
