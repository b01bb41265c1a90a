"""Central finite differences for the derivative checks of the tests."""

import numpy as np


def rel(a, b):
    """Relative difference ||a - b|| / ||b||."""
    return np.linalg.norm(np.asarray(a) - np.asarray(b)) / np.linalg.norm(np.asarray(b))


def central(f, x, h):
    """Jacobian of f at x by central differences of step h (columns: the components of x)."""
    x = np.asarray(x, float).ravel()
    cols = []
    for i in range(len(x)):
        xp, xm = x.copy(), x.copy()
        xp[i] += h
        xm[i] -= h
        cols.append((np.asarray(f(xp)) - np.asarray(f(xm))) / (2 * h))
    return np.array(cols).T
