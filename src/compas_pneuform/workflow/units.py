"""The scene's length unit (scene key ``units``: "m", "cm" or "mm") in and out of the numerics.

The numerics always run in metres: the coordinates of the target and of a rest membrane (and
the rest lengths of scene cables) are multiplied by the scene's
:attr:`~compas_pneuform.scene.FormworkScene.length_scale` on the way in (and positions taken about the
scene's :attr:`~compas_pneuform.scene.FormworkScene.origin`). On the way out, these come back in the
scene's unit (and positions in the scene's coordinates):

* every mesh written: vertex coordinates and the vertex attributes ``deviation``, ``anchor`` and
  ``rest`` and the edge attribute ``length``;
* every report: the keys of :data:`LENGTH_KEYS` wherever they occur (deviations, span, deviation
  tolerance, mismatches, rest offsets, displacements, cable lengths).

Everything else stays SI, and every report says so with its ``"units"`` key: forces (N),
reactions (N), force densities q (N/m), pressures and stresses (Pa), the membrane's thickness
(m, also ``group_thickness_m``), loads per area (N/m^2); ratios (``max_deviation_ratio``,
strains, relative thickness) have no unit.

A scene that names no ``units`` and whose target is wider than :data:`WIDEST` or narrower than
:data:`NARROWEST` (largest side of its bounding box, read as metres) gets a warning naming the key.
"""

import numpy as np

__all__ = ["LENGTH_KEYS", "WIDEST", "NARROWEST", "units_warning", "report_in_units", "mesh_in_units"]

#: Report keys that are lengths (m inside, the scene's unit in the reports).
LENGTH_KEYS = frozenset({
    "max_deviation", "mean_deviation", "span", "deviation_tol", "inflation_mismatch", "equilibrium_mismatch",
    "rest_offset_max", "max_deviation_before_reoptimisation", "total_rest_length", "max_displacement",
    "rim_deviation",
})

#: A target wider than this (m) with no ``units`` key is most likely drawn in cm or mm.
WIDEST = 200.0
#: A target narrower than this (m) with no ``units`` key is most likely drawn in a larger unit.
NARROWEST = 0.2

#: Vertex attributes of the written meshes that are lengths or positions.
_VERTEX_LENGTHS = ("deviation", "anchor", "rest")


def units_warning(scene, vertices):
    """A warning (str) when ``scene`` names no ``units`` and its target looks drawn in another unit, else None.

    ``vertices`` (n, 3) are the target's coordinates as given.
    """
    if scene.units is not None or not len(vertices):
        return None
    width = float(np.max(np.ptp(np.asarray(vertices, dtype=float), axis=0)))
    if NARROWEST <= width <= WIDEST:
        return None
    return ("units: the scene has no \"units\" key and its target is {:.4g} wide, read as {:.4g} m (outside "
            "{:g}-{:g} m): if it is drawn in another unit, set the scene's \"units\" key (\"m\", \"cm\" or \"mm\")"
            .format(width, width, NARROWEST, WIDEST))


def _divide(value, scale):
    if isinstance(value, bool) or value is None:
        return value
    if isinstance(value, (int, float)):
        return float(value) / scale
    return value


def report_in_units(report, scene):
    """``report`` (a dict in metres) with its lengths in the scene's unit, in place; the report and
    each of its sections with a length get ``"units"`` (the scene's unit)."""
    scale = scene.length_scale

    def walk(d):
        lengths = False
        for key, value in list(d.items()):
            if isinstance(value, dict):
                walk(value)
            elif key in LENGTH_KEYS:
                lengths = True
                if scale != 1.0:
                    d[key] = _divide(value, scale)
        if lengths:  # every section with a length says in which unit
            d["units"] = scene.unit

    walk(report)
    report["units"] = scene.unit
    return report


def mesh_in_units(mesh, scene):
    """``mesh`` (written by :mod:`~compas_pneuform.workflow.export`, in metres about
    :attr:`~compas_pneuform.scene.FormworkScene.origin`) in the scene's unit and coordinates, in place."""
    scale, origin = scene.length_scale, scene.origin
    mesh.attributes["units"] = "{} (coordinates and lengths), N, Pa".format(scene.unit)
    if scale == 1.0 and not origin.any():
        return mesh
    for key in mesh.vertices():
        xyz = mesh.vertex_attributes(key, "xyz")
        mesh.vertex_attributes(key, "xyz", [(c + o) / scale for c, o in zip(xyz, origin)])
        for name in _VERTEX_LENGTHS:
            value = mesh.vertex_attribute(key, name)
            if isinstance(value, (list, tuple)):  # a position ("anchor", "rest")
                mesh.vertex_attribute(key, name, [(c + o) / scale for c, o in zip(value, origin)])
            elif value is not None:
                mesh.vertex_attribute(key, name, _divide(value, scale))
    for cable in mesh.attributes.get("cables") or []:
        cable["rest_length"] = cable["rest_length"] / scale
    for edge in mesh.edges():
        length = mesh.edge_attribute(edge, "length")
        if length is not None:
            mesh.edge_attribute(edge, "length", length / scale)
    return mesh
