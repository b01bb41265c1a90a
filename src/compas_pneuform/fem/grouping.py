"""Exact optimal grouping of per-face thicknesses into k materials.

A membrane with a thickness per face cannot be made; a membrane of k materials can. The grouping
is the optimal 1-D k-partition of the values (weighted k-means in one dimension, solved exactly by
dynamic programming on the sorted values, not by random-start Lloyd iterations): it minimises

    sum_f w_f (v_f - c_{g(f)})^2

over all assignments g of the faces to k groups, with c_j the weighted mean of group j. In one
dimension the optimal groups are contiguous runs of the sorted values, so a DP over split points
finds the global optimum in O(k n^2) time (vectorised over the split point; n = number of faces).
"""

from typing import NamedTuple

import numpy as np

from compas_pneuform.errors import InputError

__all__ = ["Grouping", "group_thickness", "grouping_cost"]


class Grouping(NamedTuple):
    """Result of :func:`group_thickness`.

    Attributes
    ----------
    labels : ndarray of int, shape (f,)
        Group index of each face, 0..k-1, groups ordered by increasing centre.
    centres : ndarray, shape (k,)
        Weighted mean value of each group (same unit as the input, e.g. m).
    cost : float
        Weighted within-group sum of squares of the optimum.
    """

    labels: np.ndarray
    centres: np.ndarray
    cost: float


def grouping_cost(values, labels, weights=None):
    """Weighted within-group sum of squared deviations from the group means.

    Parameters
    ----------
    values : array_like, shape (f,)
    labels : array_like of int, shape (f,)
    weights : array_like, shape (f,), optional
        Defaults to ones (for thicknesses: the face areas, m^2).

    Returns
    -------
    float

    Examples
    --------
    >>> grouping_cost([1.0, 1.0, 3.0, 5.0], [0, 0, 1, 1])
    2.0
    """
    v = np.asarray(values, dtype=float)
    g = np.asarray(labels, dtype=int)
    w = np.ones_like(v) if weights is None else np.asarray(weights, dtype=float)
    k = g.max() + 1 if g.size else 0
    sw = np.bincount(g, weights=w, minlength=k)
    swv = np.bincount(g, weights=w * v, minlength=k)
    mean = np.divide(swv, sw, out=np.zeros(k), where=sw > 0)
    return float(np.sum(w * (v - mean[g]) ** 2))


def group_thickness(values, k, *, weights=None):
    """Group values into k groups with the exact optimal weighted 1-D k-means.

    Parameters
    ----------
    values : array_like, shape (f,)
        Per-face values (for example thickness in m, or relative to the standard membrane).
    k : int
        Number of groups (materials). If there are fewer distinct values than k, the number of
        groups returned equals the number of distinct values.
    weights : array_like, shape (f,), optional
        Non-negative weights, for example the face areas (m^2). Defaults to ones.

    Returns
    -------
    Grouping
        labels (f,), centres (k,) sorted increasingly, cost.

    Raises
    ------
    InputError
        On empty, non-finite or mis-shaped input, k < 1, or negative / all-zero weights.

    Examples
    --------
    >>> g = group_thickness([0.1, 0.12, 0.5, 0.52, 1.0], 3)
    >>> g.labels.tolist()
    [0, 0, 1, 1, 2]
    >>> [round(float(c), 3) for c in g.centres]
    [0.11, 0.51, 1.0]
    """
    v = np.asarray(values, dtype=float)
    if v.ndim != 1 or v.size == 0:
        raise InputError(f"group_thickness: values must be a non-empty 1-D array, got shape {v.shape}")
    if not np.all(np.isfinite(v)):
        raise InputError(f"group_thickness: value of face {int(np.flatnonzero(~np.isfinite(v))[0])} is not finite")
    if int(k) != k or k < 1:
        raise InputError(f"group_thickness: number of groups k must be a positive integer, got {k!r}")
    w = np.ones_like(v) if weights is None else np.asarray(weights, dtype=float)
    if w.shape != v.shape:
        raise InputError(f"group_thickness: weights shape {w.shape} does not match values shape {v.shape}")
    if not np.all(np.isfinite(w)) or np.any(w < 0) or not np.any(w > 0):
        raise InputError("group_thickness: weights must be finite, non-negative and not all zero")

    # Work on distinct sorted values (merging equal values merges their weights): exact and smaller.
    uniq, inverse = np.unique(v, return_inverse=True)
    wu = np.bincount(inverse, weights=w)
    keep = wu > 0
    if not np.all(keep):  # values of zero weight do not influence the optimum; assign them afterwards
        uniq_k, wu_k = uniq[keep], wu[keep]
    else:
        uniq_k, wu_k = uniq, wu
    n = uniq_k.size
    k = int(min(k, n))

    # Prefix sums for O(1) segment cost: cost(j, i) of values j..i-1 (half-open).
    W = np.concatenate([[0.0], np.cumsum(wu_k)])
    S = np.concatenate([[0.0], np.cumsum(wu_k * uniq_k)])
    Q = np.concatenate([[0.0], np.cumsum(wu_k * uniq_k**2)])

    def seg_cost(j, i):
        sw = W[i] - W[j]
        ss = S[i] - S[j]
        return np.maximum(Q[i] - Q[j] - ss * ss / sw, 0.0)

    # D[m, i]: optimal cost of the first i values in m+1 groups; B: start of the last group.
    D = np.full((k, n + 1), np.inf)
    B = np.zeros((k, n + 1), dtype=int)
    D[0, 1:] = seg_cost(np.zeros(n, dtype=int), np.arange(1, n + 1))
    for m in range(1, k):
        for i in range(m + 1, n + 1):
            j = np.arange(m, i)  # last group is j..i-1, at least one value in each earlier group
            c = D[m - 1, j] + seg_cost(j, np.full_like(j, i))
            a = int(np.argmin(c))
            D[m, i] = c[a]
            B[m, i] = j[a]
    # Backtrack the split points.
    bounds = [n]
    i = n
    for m in range(k - 1, 0, -1):
        i = B[m, i]
        bounds.append(i)
    bounds.append(0)
    bounds = bounds[::-1]
    label_k = np.zeros(n, dtype=int)
    for g in range(k):
        label_k[bounds[g] : bounds[g + 1]] = g
    # group means computed directly (not from prefix-sum differences) for full accuracy
    centres = np.bincount(label_k, weights=wu_k * uniq_k, minlength=k) / np.bincount(label_k, weights=wu_k, minlength=k)
    # Map back to all distinct values (zero-weight ones go to the nearest centre), then to faces.
    if np.all(keep):
        label_u = label_k
    else:
        label_u = np.abs(uniq[:, None] - centres[None, :]).argmin(axis=1)
        label_u[keep] = label_k
    labels = label_u[inverse]
    return Grouping(labels=labels, centres=centres, cost=float(D[k - 1, n]))
