"""The boundary of a mesh and the closest points on it (SI units: m)."""

import numpy as np

__all__ = ["boundary", "closest_on_segments"]


def boundary(faces, fixed=()):
    """Edges of one face only (k, 2) of the polygons ``faces`` (lists of vertex indices), and the
    vertices on them that are not in ``fixed`` (the free boundary's vertices, sorted).

    Examples
    --------
    >>> edges, free = boundary([[0, 1, 2, 3], [1, 4, 5, 2]], fixed=[0, 3])
    >>> len(edges), free.tolist()
    (6, [1, 2, 4, 5])
    """
    count = {}
    for f in faces:
        for a, b in zip(f, list(f[1:]) + [f[0]]):
            key = (min(int(a), int(b)), max(int(a), int(b)))
            count[key] = count.get(key, 0) + 1
    edges = np.array([e for e, c in count.items() if c == 1], dtype=int).reshape(-1, 2)
    held = set(np.asarray(fixed, dtype=int).ravel().tolist())
    return edges, np.array(sorted({int(i) for i in edges.ravel()} - held), dtype=int)


def closest_on_segments(P, A, B):
    """Closest points (k, 3) and distances (k,) of the points P (k, 3) to the union of the segments
    from A (s, 3) to B (s, 3).

    Examples
    --------
    >>> S, d = closest_on_segments([[0.5, 1.0, 0.0], [2.0, 0.0, 0.0]], [[0, 0, 0]], [[1, 0, 0]])
    >>> S.tolist(), d.tolist()
    ([[0.5, 0.0, 0.0], [1.0, 0.0, 0.0]], [1.0, 1.0])
    """
    P, A, B = (np.asarray(x, dtype=float).reshape(-1, 3) for x in (P, A, B))
    AB = B - A
    D = P[:, None, :] - A[None]
    t = np.clip((D * AB[None]).sum(-1) / np.maximum((AB * AB).sum(-1), 1e-300)[None], 0.0, 1.0)
    dist = np.linalg.norm(D - t[..., None] * AB[None], axis=2)
    j = dist.argmin(axis=1)
    k = np.arange(len(P))
    return A[j] + t[k, j][:, None] * AB[j], dist[k, j]
