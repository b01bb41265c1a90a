"""Rhino and Grasshopper scene objects of :class:`compas_pneuform.drawing.FormworkMesh` (Rhino only).

Imported by the plugin :func:`compas_pneuform.drawing.register_scene_objects_rhino`, which
:mod:`compas.plugins` calls only where Rhino runs: this module needs ``compas_rhino`` and
``compas_ghpython`` (their scene objects import Rhino).
Face colours (thickness, group) need a disjoint mesh in Rhino, so ``disjoint`` defaults to True
for them.
"""

from compas_ghpython.scene import MeshObject as GHMeshObject
from compas_rhino.scene import RhinoMeshObject

from compas_pneuform.drawing import COLOR_BY
from compas_pneuform.drawing import FormworkMeshObject

__all__ = ["RhinoFormworkMeshObject", "GHFormworkMeshObject"]


def _disjoint(color_by, kwargs):
    if color_by in COLOR_BY and COLOR_BY[color_by][0] == "face":
        kwargs.setdefault("disjoint", True)
    return kwargs


class RhinoFormworkMeshObject(FormworkMeshObject, RhinoMeshObject):
    """A result mesh drawn into the Rhino document with the colours of its ``color_by`` attribute."""

    def __init__(self, color_by="deviation", **kwargs):
        super(RhinoFormworkMeshObject, self).__init__(color_by=color_by, **_disjoint(color_by, kwargs))


class GHFormworkMeshObject(FormworkMeshObject, GHMeshObject):
    """A result mesh as Grasshopper geometry with the colours of its ``color_by`` attribute."""

    def __init__(self, color_by="deviation", **kwargs):
        super(GHFormworkMeshObject, self).__init__(color_by=color_by, **_disjoint(color_by, kwargs))
