"""Colour maps for results: deviation (m), thickness (relative), groups (categorical), cable forces (N).

Plain colour lists of :class:`compas.colors.Color`, usable anywhere (Rhino, Grasshopper, a
viewer, matplotlib via ``color.rgb``), and legends as lists of ``(label, colour)`` whose labels
carry the values and their units.
Pure Python: nothing of numpy is imported, so Rhino's own Python can use it.

A continuous map is piecewise linear in RGB between its stops, over ``[vmin, vmax]``; values
outside are clamped to the end colours. A value that is None or NaN gets :data:`MISSING` (grey).

Examples
--------
>>> [c.hex for c in deviation_colors([0.0, 0.005, 0.01])]
['#0000ff', '#ffff00', '#ff0000']
>>> [label for label, color in legend("deviation", 0.0, 0.01, n=3)]
['0 m', '0.005 m', '0.01 m']
"""

import math

from compas.colors import Color

__all__ = [
    "MISSING",
    "COLORMAPS",
    "ColorScale",
    "scale",
    "deviation_colors",
    "thickness_colors",
    "cable_colors",
    "group_colors",
    "legend",
    "group_legend",
]

#: Colour of a value that is missing (None) or NaN.
MISSING = Color(0.6, 0.6, 0.6)

#: Continuous maps: name -> (RGB stops from vmin to vmax, unit of the legend labels, default vmin).
COLORMAPS = {
    # deviation from the target, m: 0 blue, half of vmax yellow, vmax red
    "deviation": (((0.0, 0.0, 1.0), (1.0, 1.0, 0.0), (1.0, 0.0, 0.0)), "m", 0.0),
    # thickness relative to the standard membrane (t / t0, no unit): dark violet, teal, yellow
    "thickness": (((0.267, 0.005, 0.329), (0.128, 0.567, 0.551), (0.993, 0.906, 0.144)), "t/t0", None),
    # cable force, N: 0 (slack) pale yellow, orange, vmax dark red
    "cables": (((1.0, 1.0, 0.8), (1.0, 0.5, 0.0), (0.5, 0.0, 0.0)), "N", 0.0),
}

#: Categorical palette of the groups (materials): group i gets GROUPS[i % len(GROUPS)].
GROUPS = (
    (0.122, 0.467, 0.706),
    (1.000, 0.498, 0.055),
    (0.173, 0.627, 0.173),
    (0.839, 0.153, 0.157),
    (0.580, 0.404, 0.741),
    (0.549, 0.337, 0.294),
    (0.890, 0.467, 0.761),
    (0.498, 0.498, 0.498),
    (0.737, 0.741, 0.133),
    (0.090, 0.745, 0.812),
)


def _finite(value):
    return value is not None and not (isinstance(value, float) and math.isnan(value))


def _floats(values, name):
    out = []
    for i, value in enumerate(values):
        if value is None:
            out.append(None)
            continue
        try:
            value = float(value)
        except (TypeError, ValueError):
            raise ValueError("{}[{}]: expected a number, got {!r}".format(name, i, value)) from None
        out.append(None if math.isnan(value) else value)
    return out


class ColorScale(object):
    """A piecewise-linear colour map over ``[vmin, vmax]`` with the unit of its values.

    Parameters
    ----------
    stops : sequence of (float, float, float)
        RGB colours (0-1) at equally spaced values from ``vmin`` to ``vmax`` (at least two).
    vmin, vmax : float
        Values of the first and last stop, in ``unit``; ``vmax >= vmin``.
    unit : str
        Unit of the values (``"m"``, ``"N"``, ``"t/t0"``), written into the legend labels.
    """

    def __init__(self, stops, vmin, vmax, unit=""):
        if len(stops) < 2:
            raise ValueError("stops: a colour scale needs at least two colours")
        vmin, vmax = float(vmin), float(vmax)
        if not (math.isfinite(vmin) and math.isfinite(vmax)) or vmax < vmin:
            raise ValueError("vmin, vmax: expected finite numbers with vmax >= vmin, got {!r}, {!r}".format(vmin, vmax))
        self.stops = [tuple(float(c) for c in stop) for stop in stops]
        self.vmin = vmin
        self.vmax = vmax
        self.unit = unit

    def fraction(self, value):
        """Where ``value`` lies on the scale, 0 (vmin) to 1 (vmax), clamped; 0 for an empty range."""
        if self.vmax <= self.vmin:
            return 0.0
        return min(max((value - self.vmin) / (self.vmax - self.vmin), 0.0), 1.0)

    def __call__(self, value):
        """The colour of one value (:data:`MISSING` for None or NaN)."""
        if not _finite(value):
            return MISSING
        t = self.fraction(float(value)) * (len(self.stops) - 1)
        i = min(int(math.floor(t)), len(self.stops) - 2)
        s = t - i
        a, b = self.stops[i], self.stops[i + 1]
        return Color(*[(1.0 - s) * x + s * y for x, y in zip(a, b)])

    def colors(self, values):
        """A colour per value."""
        return [self(v) for v in values]

    def label(self, value):
        """``value`` with the unit, e.g. ``"0.005 m"``."""
        return "{:.4g} {}".format(value, self.unit).strip()

    def legend(self, n=5):
        """``n`` (>= 2) equally spaced values from vmin to vmax as ``(label, colour)`` pairs."""
        if n < 2:
            raise ValueError("n: a legend needs at least 2 entries, got {!r}".format(n))
        if self.vmax <= self.vmin:
            return [(self.label(self.vmin), self(self.vmin))]
        values = [self.vmin + (self.vmax - self.vmin) * k / (n - 1) for k in range(n)]
        return [(self.label(v), self(v)) for v in values]


def scale(kind, values=(), vmin=None, vmax=None):
    """The :class:`ColorScale` of a continuous kind (``"deviation"``, ``"thickness"``, ``"cables"``).

    Parameters
    ----------
    kind : str
        One of :data:`COLORMAPS`.
    values : sequence of float, optional
        The data; the range defaults to theirs (None and NaN ignored).
    vmin, vmax : float, optional
        Ends of the range, in the unit of the kind (m, t/t0, N). Default: the kind's own vmin
        (0 for deviation and cables) or the smallest value, and the largest value.

    Returns
    -------
    ColorScale
    """
    if kind not in COLORMAPS:
        raise ValueError("kind: unknown colour map {!r} (known: {})".format(kind, ", ".join(COLORMAPS)))
    stops, unit, default_min = COLORMAPS[kind]
    finite = [v for v in _floats(values, kind) if v is not None]
    if vmin is None:
        vmin = default_min if default_min is not None else min(finite + [1.0])
    if vmax is None:
        vmax = max(finite + [float(vmin)])
    return ColorScale(stops, vmin, max(float(vmax), float(vmin)), unit)


def deviation_colors(values, vmax=None):
    """Colours of deviations (m) from blue (0) over yellow to red (``vmax``, default the largest).

    Parameters
    ----------
    values : sequence of float
        Deviations, m (None or NaN: :data:`MISSING`).
    vmax : float, optional
        Deviation shown in full red, m; 0 or None means the largest value.

    Returns
    -------
    list of compas.colors.Color
    """
    return scale("deviation", values, vmax=vmax or None).colors(_floats(values, "deviation"))


def thickness_colors(values, vmin=None, vmax=None):
    """Colours of thicknesses relative to the standard membrane (t/t0), from the smallest to the largest."""
    return scale("thickness", values, vmin=vmin, vmax=vmax).colors(_floats(values, "thickness"))


def cable_colors(forces, vmax=None):
    """Colours of cable forces (N) from pale yellow (0, slack) to dark red (``vmax``, default the largest)."""
    forces = _floats(forces, "cables")
    for i, force in enumerate(forces):
        if force is not None and force < 0:
            raise ValueError("cables[{}]: a cable force is >= 0 N (tension only), got {!r}".format(i, force))
    return scale("cables", forces, vmax=vmax or None).colors(forces)


def _group(label, i):
    if label is None:
        return None
    if isinstance(label, float) and label.is_integer():
        label = int(label)
    if isinstance(label, bool) or not isinstance(label, int) or label < 0:
        raise ValueError("groups[{}]: expected a group index (integer >= 0), got {!r}".format(i, label))
    return label


def group_colors(labels):
    """A categorical colour per group index (integer >= 0; None: :data:`MISSING`)."""
    out = []
    for i, label in enumerate(labels):
        label = _group(label, i)
        out.append(MISSING if label is None else Color(*GROUPS[label % len(GROUPS)]))
    return out


def legend(kind, vmin, vmax, n=5):
    """Legend of a continuous kind: ``n`` pairs ``(label with unit, colour)`` from vmin to vmax.

    Parameters
    ----------
    kind : str
        ``"deviation"`` (m), ``"thickness"`` (t/t0) or ``"cables"`` (N).
    vmin, vmax : float
        The range, in the kind's unit (as given to the colour function).
    n : int, optional
        Number of entries.

    Returns
    -------
    list of (str, compas.colors.Color)
    """
    return scale(kind, vmin=vmin, vmax=vmax).legend(n)


def group_legend(labels, thickness=None):
    """Legend of the groups present in ``labels``: ``("group k: T m", colour)``, sorted by group.

    Parameters
    ----------
    labels : sequence of int
        Group index per face.
    thickness : sequence of float, optional
        Thickness of each group, m, indexed by group (``report["grouped"]["group_thickness_m"]``).

    Returns
    -------
    list of (str, compas.colors.Color)
    """
    groups = sorted({g for g in (_group(label, i) for i, label in enumerate(labels)) if g is not None})
    entries = []
    for g in groups:
        text = "group {}".format(g)
        if thickness is not None:
            if g >= len(thickness):
                raise ValueError("thickness: no thickness for group {} (given for {})".format(g, len(thickness)))
            text += ": {:.4g} m".format(float(thickness[g]))
        entries.append((text, Color(*GROUPS[g % len(GROUPS)])))
    return entries
