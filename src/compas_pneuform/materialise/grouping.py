"""Exact optimal grouping of per-face thicknesses into k materials.

A membrane with a thickness per face cannot be made; a membrane of k materials can. The grouping
is the optimal 1-D k-partition of the values (weighted k-means in one dimension, solved exactly by
dynamic programming on the sorted values, not by random-start Lloyd iterations): it minimises

    sum_f w_f (v_f - c_{g(f)})^2

over all assignments g of the faces to k groups, with c_j the weighted mean of group j. In one
dimension the optimal groups are contiguous runs of the sorted values, so a DP over split points
finds the global optimum in O(k n^2) time (vectorised over the split point; n = number of faces).

When the re-optimisation of the group values drives two groups onto the same value (typically
both onto a thickness bound) one material is wasted; :func:`split_collapsed` merges them and
spends the freed group on splitting the most heterogeneous remaining group in two.
"""

from typing import NamedTuple

import numpy as np

from compas_pneuform.errors import InputError

__all__ = ["Grouping", "group_thickness", "grouping_cost", "split_collapsed"]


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


def split_collapsed(labels, group_values, values, *, weights=None, tol=1e-3):
    """Merge two groups of (nearly) equal value and split the most heterogeneous other group.

    Parameters
    ----------
    labels : array_like of int, shape (f,)
        Group of each face, 0..k-1.
    group_values : array_like, shape (k,)
        Current value of each group (e.g. the re-optimised relative thickness).
    values : array_like, shape (f,)
        Per-face values the grouping came from (e.g. the per-face optimum).
    weights : array_like, shape (f,), optional
        Face weights (areas, m^2); default ones.
    tol : float
        Two groups whose values differ by at most this are collapsed.

    Returns
    -------
    (labels, group_values) or None
        None when no two groups are collapsed or no other group holds distinct values. Else the
        new assignment (the collapsed pair merged into the lower index a; the freed index b holds
        the upper half of the split group, split by the optimal 1-D 2-partition of ``values``)
        and start values: a keeps its value, the two halves the split group's value shifted by
        the offsets of their means from the group's weighted mean of ``values``.

    Examples
    --------
    >>> lab, g = split_collapsed([0, 0, 1, 1, 2, 2], [0.3, 1.2, 1.2], [0.2, 0.4, 1.1, 1.2, 1.2, 1.2])
    >>> lab.tolist(), [round(float(x), 6) for x in g]
    ([0, 2, 1, 1, 1, 1], [0.2, 1.2, 0.4])
    """
    labels = np.asarray(labels, dtype=int).ravel()
    g = np.asarray(group_values, dtype=float).ravel()
    v = np.asarray(values, dtype=float).ravel()
    w = np.ones_like(v) if weights is None else np.asarray(weights, dtype=float).ravel()
    if v.shape != labels.shape or w.shape != labels.shape:
        raise InputError(f"split_collapsed: {labels.size} labels, {v.size} values and {w.size} weights")
    if labels.size == 0 or labels.min() < 0 or labels.max() >= g.size:
        raise InputError(f"split_collapsed: labels must lie in 0..{g.size - 1}")
    if g.size < 2:
        return None
    order = np.argsort(g, kind="stable")
    gaps = np.diff(g[order])
    i = int(np.argmin(gaps))
    if gaps[i] > tol:
        return None
    a, b = sorted((int(order[i]), int(order[i + 1])))
    new = np.where(labels == b, a, labels)
    best, cost = None, 0.0
    for j in range(g.size):
        sel = new == j
        if j in (a, b) or not np.any(sel) or np.ptp(v[sel]) == 0.0:
            continue
        c = grouping_cost(v[sel], np.zeros(int(sel.sum()), dtype=int), w[sel])
        if c > cost:
            best, cost = j, c
    if best is None:
        return None
    sel = np.flatnonzero(new == best)
    half = group_thickness(v[sel], 2, weights=w[sel])
    mean = float(np.sum(w[sel] * v[sel]) / np.sum(w[sel]))
    new[sel[half.labels == 1]] = b
    out = g.copy()
    out[best] = g[best] + half.centres[0] - mean
    out[b] = g[best] + half.centres[1] - mean
    return new, out
