"""A catalogue of real cords for the cables of a hybrid materialisation, and their sizing. SI units.

The cords are stranded steel wire ropes of class 6x36 with an independent wire rope core
(6x36WS-IWRC, rope grade 1770 N/mm^2), the common construction of EN 12385-4 (Steel wire ropes,
Safety, Part 4: Stranded ropes for general lifting applications), nominal diameters d of its
series from 4 to 40 mm. Their data follow from the calculation factors of EN 12385-4 / ISO 2408
for this class (as tabulated e.g. in the technical notes of the rope maker Vornbäumen,
"Calculation variables", https://www.vornbaeumen.de/en/service/technical-notes/calculation-variables.html):

* minimum breaking force ``F_min = K d^2 R_r`` with the breaking force factor K = 0.356 and the
  rope grade R_r = 1770 N/mm^2 (8 mm: 40.3 kN, as in the standard's table);
* metallic cross-section ``A = C d^2`` with the metallic area factor C = 0.460;
* mass per length ``W d^2`` with W = 0.409 kg / (100 m mm^2);
* axial stiffness ``EA`` with the rope modulus E = 100 kN/mm^2 of six-strand IWRC ropes
  (the modulus of the rope, not of the wire: Feyrer, Wire Ropes, Springer 2015, section 3.4,
  gives 90-110 kN/mm^2 for this construction under working loads).

A cord's *working load* is its minimum breaking force divided by a safety factor
(``settings.materialise.cable_safety_factor``, default :data:`SAFETY_FACTOR` = 2.5: the partial
factors of EN 1993-1-11 for tension components, gamma_F 1.35 on the load times 1.5 gamma_R on the
breaking force, about 2.0, rounded up for formwork re-used under wet concrete).
"""

from typing import NamedTuple

import numpy as np

from ..errors import InputError

__all__ = ["CATALOGUE", "SAFETY_FACTOR", "Cord", "group_cords", "required_cord", "rest_length_for_force"]

#: Default safety factor: working load = minimum breaking force / SAFETY_FACTOR.
SAFETY_FACTOR = 2.5

K_BREAKING, C_AREA, W_MASS, GRADE, MODULUS = 0.356, 0.460, 0.409e-2, 1770.0e6, 100.0e9
DIAMETERS_MM = (4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 16, 18, 20, 22, 24, 26, 28, 32, 36, 40)


class Cord(NamedTuple):
    """One cord of the catalogue (SI units).

    Attributes
    ----------
    name : str
    diameter : float
        Nominal diameter (m).
    area : float
        Metallic cross-section (m^2).
    EA : float
        Axial stiffness (N).
    breaking_load : float
        Minimum breaking force (N).
    mass : float
        Mass per length (kg/m).
    """

    name: str
    diameter: float
    area: float
    EA: float
    breaking_load: float
    mass: float

    def working_load(self, safety_factor=SAFETY_FACTOR):
        """Breaking load / safety factor (N)."""
        return self.breaking_load / float(safety_factor)


def _cord(d_mm):
    d2 = float(d_mm) ** 2  # mm^2
    area = C_AREA * d2 * 1e-6
    return Cord("steel wire rope 6x36WS-IWRC 1770, {:g} mm".format(d_mm), d_mm * 1e-3, area, MODULUS * area,
                K_BREAKING * d2 * GRADE * 1e-6, W_MASS * d2)


#: The cords, thinnest first.
CATALOGUE = tuple(_cord(d) for d in DIAMETERS_MM)


def required_cord(force, *, strain=0.005, safety_factor=SAFETY_FACTOR, catalogue=CATALOGUE):
    """Index of the thinnest cord that carries ``force`` (N) within its working load and at a
    strain of at most ``strain`` (EA strain >= force); the strongest cord when none does (the
    reports then flag the cable as ``overloaded``: utilisation above 1).

    Examples
    --------
    >>> CATALOGUE[required_cord(12.0e3)].diameter
    0.008
    >>> required_cord(1e12) == len(CATALOGUE) - 1
    True
    """
    F = float(force)
    for i, cord in enumerate(catalogue):
        if cord.working_load(safety_factor) >= F and cord.EA * strain >= F:
            return i
    return len(catalogue) - 1


def group_cords(required, lengths, k, catalogue=CATALOGUE):
    """Assign each cable one of at most ``k`` cord sizes, each at least the size it requires.

    The exact 1-D partition of the distinct required sizes (sorted) into k contiguous classes,
    each class taking its largest size, minimising the total steel volume (area x length).

    Parameters
    ----------
    required : array_like of int (m,)
        Index of each cable's required cord (:func:`required_cord`).
    lengths : array_like (m,)
        Cable lengths (m).
    k : int
        Number of cord sizes (>= 1).

    Returns
    -------
    ndarray of int (m,)
        Catalogue index of each cable's cord.

    Examples
    --------
    >>> group_cords([0, 1, 5, 6], [1.0, 1.0, 1.0, 1.0], 2).tolist()
    [1, 1, 6, 6]
    """
    req = np.asarray(required, dtype=int).ravel()
    L = np.asarray(lengths, dtype=float).ravel()
    if int(k) < 1:
        raise InputError("settings.materialise.cable_sizes: expected at least 1, got {}".format(k))
    if req.size == 0:
        return req.copy()
    sizes = np.unique(req)
    n, k = len(sizes), min(int(k), len(sizes))
    length_of = np.array([L[req == s].sum() for s in sizes])
    area = np.array([catalogue[s].area for s in sizes])
    cost = np.full((k + 1, n + 1), np.inf)
    cut = np.zeros((k + 1, n + 1), dtype=int)
    cost[0, 0] = 0.0
    for j in range(1, k + 1):
        for b in range(1, n + 1):  # classes 1..j cover sizes[:b]; the last class is sizes[a:b]
            for a in range(j - 1, b):
                c = cost[j - 1, a] + area[b - 1] * length_of[a:b].sum()
                if c < cost[j, b]:
                    cost[j, b], cut[j, b] = c, a
    assigned, b = {}, n
    for j in range(k, 0, -1):
        a = cut[j, b]
        for s in sizes[a:b]:
            assigned[int(s)] = int(sizes[b - 1])
        b = a
    return np.array([assigned[int(s)] for s in req], dtype=int)


def rest_length_for_force(length, force, EA):
    """Rest length l0 (m) at which a cable of the FEM law carries ``force`` (N) at ``length`` (m).

    The law (:func:`~compas_pneuform.materialise.problem.cable_force_partials`, cpp/core/cable.hpp)
    is ``N = EA s(e) l / l0`` with the Green-Lagrange strain ``e = (l^2 - l0^2) / (2 l0^2)`` and
    s(e) = e above the smoothing band (e >= 1e-5), smoothed inside it, 0 for e <= 0. Above the band,
    with u = l0 / l, ``N / EA = (1 - u^2) / (2 u^3)``, decreasing in u, is solved by Newton's method
    from the first-order root u = 1 / (1 + N / EA); inside it, where that root's strain e* falls,
    the root of the smoothed law lies in [e*, e* + 1e-5] (e - 1e-5 <= s(e) <= e) and is found by
    bisection to round-off. A force of 0 gives l0 = l.

    Examples
    --------
    >>> l0 = rest_length_for_force(1.0, 1.0e3, 1.0e5)
    >>> e = (1.0 - l0**2) / (2 * l0**2)
    >>> bool(abs(1.0e5 * e / l0 - 1.0e3) < 1e-9)
    True
    """
    from .problem import CABLE_BAND, cable_force_partials

    l = np.asarray(length, dtype=float)
    s = np.asarray(force, dtype=float) / np.asarray(EA, dtype=float)
    if np.any(~np.isfinite(s)) or np.any(s < 0) or np.any(~(l > 0)):
        raise InputError("cables: rest lengths need positive lengths and stiffness and forces >= 0")
    u = 1.0 / (1.0 + s)
    for _ in range(50):
        g = (1.0 - u * u) / (2.0 * u**3) - s
        dg = -1.5 / u**4 + 0.5 / u**2
        step = g / dg
        u = u - step
        if np.all(np.abs(step) <= 1e-15):
            break
    e = 0.5 * (1.0 / (u * u) - 1.0)
    band = (s > 0) & (e < CABLE_BAND)
    if np.any(band):
        sb = np.broadcast_to(s, u.shape)[band]
        lo, hi = e[band], e[band] + CABLE_BAND
        ones = np.ones(len(sb))
        x1 = np.zeros((len(sb), 3))
        x1[:, 0] = 1.0
        for _ in range(64):
            mid = 0.5 * (lo + hi)
            N = cable_force_partials(np.zeros((len(sb), 3)), x1, ones, 1.0 / np.sqrt(1.0 + 2.0 * mid))[0]
            low = N < sb
            lo, hi = np.where(low, mid, lo), np.where(low, hi, mid)
        u = np.array(u, dtype=float)
        u[band] = 1.0 / np.sqrt(1.0 + lo + hi)
    return u * l
