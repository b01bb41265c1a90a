"""Cables of a scene: parsing, validation and the segments the FEM solves. SI units (m, N).

A scene's ``"cables"`` is a list of polylines through vertex keys of the membrane::

    "cables": [
      {"vertices": [k0, k1, k2, ...],   # vertex keys of the rest membrane, >= 2, no repeats in a row
       "EA": 1.5e7,                     # axial stiffness, N (> 0)
       "rest_length": 4.98}             # optional, m: one number or one per segment
    ]

Each polyline becomes ``len(vertices) - 1`` two-node tension-only cable elements (segments ``k_i,
k_{i+1}``; see :mod:`compas_pneuform.fem.membrane`), all with the cable's ``EA``. ``rest_length``:

* a number: the unstressed length of the *whole* cable, distributed over its segments in
  proportion to their lengths in the rest membrane (the cable is cut to that total length and
  slides nowhere: each segment keeps its share);
* a list of ``len(vertices) - 1`` numbers: the unstressed length of each segment;
* omitted: each segment's length in the rest membrane (the cable is unstressed in the rest shape).

Errors name the cable by its index and the field (``cables[2].rest_length: ...``).
"""

import math
from typing import NamedTuple

import numpy as np

from compas_pneuform.errors import SceneError

__all__ = ["CABLE_FIELDS", "SceneCables", "parse_cables", "scene_cables"]

#: Fields of one cable of a scene.
CABLE_FIELDS = ("vertices", "EA", "rest_length")

#: Largest magnitude accepted for a cable number (as the scene's other numbers).
MAX_MAGNITUDE = 1e12


def _number(value, name):
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise SceneError("{}: expected a finite number, got {!r}".format(name, value))
    if value <= 0:
        raise SceneError("{}: must be > 0, got {}".format(name, value))
    if value > MAX_MAGNITUDE:
        raise SceneError("{}: {!r} is out of range (<= {:g} in SI units)".format(name, value, MAX_MAGNITUDE))
    return float(value)


def _key(value, name):
    if isinstance(value, bool):
        raise SceneError("{}: expected a vertex key (integer), got {!r}".format(name, value))
    if isinstance(value, int):
        return value
    if isinstance(value, str) and value.lstrip("-").isdigit():
        return int(value)
    if isinstance(value, float) and value.is_integer():
        return int(value)
    raise SceneError("{}: expected a vertex key (integer), got {!r}".format(name, value))


def parse_cables(value):
    """Check the structure of a scene's ``"cables"`` (no mesh needed).

    Parameters
    ----------
    value : list of dict or None

    Returns
    -------
    list of dict
        ``{"vertices": [int, ...], "EA": float, "rest_length": None | float | [float, ...]}`` per cable.

    Raises
    ------
    SceneError
        Naming the cable index and field of the first problem.
    """
    if value is None:
        return []
    if not isinstance(value, list):
        raise SceneError('cables: expected a list of {{"vertices": [...], "EA": N, "rest_length": m}} objects, got {!r}'.format(value))
    out = []
    for c, cable in enumerate(value):
        where = "cables[{}]".format(c)
        if not isinstance(cable, dict):
            raise SceneError("{}: expected an object with fields {}, got {!r}".format(where, ", ".join(CABLE_FIELDS), cable))
        unknown = sorted(set(cable) - set(CABLE_FIELDS))
        if unknown:
            raise SceneError("{}.{}: unknown field of a cable (fields: {})".format(where, unknown[0], ", ".join(CABLE_FIELDS)))
        for field in ("vertices", "EA"):
            if field not in cable:
                raise SceneError("{}.{}: missing ({})".format(where, field, "vertex keys of the polyline" if field == "vertices"
                                                              else "axial stiffness, N"))
        keys = cable["vertices"]
        if not isinstance(keys, list) or len(keys) < 2:
            raise SceneError("{}.vertices: expected a list of at least 2 vertex keys, got {!r}".format(where, keys))
        keys = [_key(k, "{}.vertices[{}]".format(where, i)) for i, k in enumerate(keys)]
        for i in range(len(keys) - 1):
            if keys[i] == keys[i + 1]:
                raise SceneError("{}.vertices[{}]: vertex {} repeats the one before it (a segment needs two vertices)".format(
                    where, i + 1, keys[i]))
        EA = _number(cable["EA"], where + ".EA")
        rest = cable.get("rest_length")
        if rest is not None:
            if isinstance(rest, list):
                if len(rest) != len(keys) - 1:
                    raise SceneError("{}.rest_length: expected one number (the cable's total, m) or {} (one per segment), "
                                     "got a list of {}".format(where, len(keys) - 1, len(rest)))
                rest = [_number(r, "{}.rest_length[{}]".format(where, i)) for i, r in enumerate(rest)]
            else:
                rest = _number(rest, where + ".rest_length")
        out.append({"vertices": keys, "EA": EA, "rest_length": rest})
    return out


class SceneCables(NamedTuple):
    """The cable segments of a scene, indexed like the membrane's vertex array.

    Attributes
    ----------
    pairs : (m, 2) int ndarray
        Vertex indices of each segment.
    EA : (m,) ndarray
        Axial stiffness of each segment, N.
    rest_length : (m,) ndarray
        Unstressed length of each segment, m.
    owner : (m,) int ndarray
        Index of the scene cable each segment belongs to.
    cables : list of dict
        The parsed scene cables (vertex keys).
    """

    pairs: np.ndarray
    EA: np.ndarray
    rest_length: np.ndarray
    owner: np.ndarray
    cables: list

    def solve_kwargs(self):
        """Keyword arguments of :func:`compas_pneuform.fem.membrane.simulate_membrane` for the cables."""
        return {"cables": self.pairs, "cable_EA": self.EA, "cable_rest_length": self.rest_length}

    def report(self, result):
        """The ``"cables"`` section of a simulate report from a :class:`MembraneResult` (N, m)."""
        forces = np.asarray(result.cable_forces, dtype=float)
        strain = np.asarray(result.cable_strain, dtype=float)
        slack = np.asarray(result.cable_slack, dtype=bool)
        per_cable = []
        for c, cable in enumerate(self.cables):
            s = self.owner == c
            per_cable.append({
                "vertices": cable["vertices"],
                "EA": cable["EA"],
                "rest_length": float(self.rest_length[s].sum()),
                "forces": [float(f) for f in forces[s]],
                "max_force": float(forces[s].max()),
                "max_strain": float(strain[s].max()),
                "slack_segments": int(slack[s].sum()),
            })
        return {
            "units": {"force": "N", "length": "m", "EA": "N", "strain": "engineering (l - l0) / l0"},
            "count": len(self.cables),
            "segments": int(len(self.pairs)),
            "max_force": float(forces.max()) if len(forces) else 0.0,
            "max_strain": float(strain.max()) if len(strain) else 0.0,
            "slack_segments": int(slack.sum()),
            "cables": per_cable,
        }


def scene_cables(value, index, rest_vertices):
    """The segments of a scene's cables on the rest membrane, or None when there are none.

    Parameters
    ----------
    value : list of dict or None
        The scene's ``"cables"`` (see the module docstring).
    index : dict
        Vertex key -> row of ``rest_vertices``.
    rest_vertices : (n, 3) array
        Rest positions of the membrane's vertices, m.

    Returns
    -------
    SceneCables or None

    Raises
    ------
    SceneError
        A vertex key not in the membrane, or a bad field (naming the cable and field).
    """
    cables = parse_cables(value)
    if not cables:
        return None
    X = np.asarray(rest_vertices, dtype=float)
    pairs, EA, rest, owner = [], [], [], []
    for c, cable in enumerate(cables):
        rows = []
        for i, key in enumerate(cable["vertices"]):
            if key not in index:
                raise SceneError("cables[{}].vertices[{}]: vertex {} is not in the membrane".format(c, i, key))
            rows.append(index[key])
        seg = np.array([[rows[i], rows[i + 1]] for i in range(len(rows) - 1)])
        lengths = np.linalg.norm(X[seg[:, 1]] - X[seg[:, 0]], axis=1)
        zero = np.flatnonzero(lengths == 0.0)
        if len(zero):
            raise SceneError("cables[{}].vertices: vertices {} and {} coincide in the rest membrane".format(
                c, cable["vertices"][zero[0]], cable["vertices"][zero[0] + 1]))
        r = cable["rest_length"]
        if r is None:
            l0 = lengths
        elif isinstance(r, list):
            l0 = np.array(r, dtype=float)
        else:
            l0 = r * lengths / lengths.sum()
        pairs.append(seg)
        EA.append(np.full(len(seg), cable["EA"]))
        rest.append(l0)
        owner.append(np.full(len(seg), c))
    return SceneCables(pairs=np.vstack(pairs), EA=np.concatenate(EA), rest_length=np.concatenate(rest),
                       owner=np.concatenate(owner), cables=cables)
