"""Drawing results with :mod:`compas.scene`: result meshes coloured by deviation, thickness, group or force.

A :class:`FormworkMesh` is a COMPAS mesh (a result mesh of fit, materialise or group, see
``PipelineResult.meshes()``) that :class:`compas.scene.Scene` draws with a
:class:`FormworkMeshObject`::

    from compas.scene import Scene
    from compas_pneuform.drawing import FormworkMesh

    scene = Scene()
    obj = scene.add(FormworkMesh.from_mesh(mesh), color_by="deviation")
    scene.draw()          # in Rhino: the mesh with vertex colours
    obj.legend            # [("0 m", Color), ..., ("0.012 m", Color)]

``color_by`` takes the attribute the result meshes carry (SI units):

* ``"deviation"``: vertex attribute ``deviation``, distance to the target, m (vertex colours);
* ``"thickness"``: face attribute ``relative_thickness``, thickness / standard thickness (face colours);
* ``"group"``: face attribute ``group``, the material index (face colours, categorical);
* ``"force"``: edge attribute ``force``, N, of a fitted network (edge colours, edges shown).

The scene objects are registered through :mod:`compas.plugins` (this module is listed in
``compas_pneuform.__all_plugins__``): the context-free :class:`FormworkMeshObject` always, the
Rhino and Grasshopper ones (:mod:`compas_pneuform.interop._rhinoscene`) only where Rhino runs. This
module imports without Rhino and without numpy.
"""

from compas.datastructures import Mesh
from compas.plugins import plugin
from compas.scene import MeshObject
from compas.scene import register

from . import colors

__all__ = ["COLOR_BY", "FormworkMesh", "FormworkMeshObject", "attribute_values", "register_scene_objects",
           "register_scene_objects_rhino"]

#: color_by -> (mesh element, attribute name, colour map kind of :mod:`compas_pneuform.colors`).
COLOR_BY = {
    "deviation": ("vertex", "deviation", "deviation"),
    "thickness": ("face", "relative_thickness", "thickness"),
    "group": ("face", "group", "group"),
    "force": ("edge", "force", "cables"),
}


class FormworkMesh(Mesh):
    """A result mesh of compas_pneuform, drawn by :class:`FormworkMeshObject` in a :class:`compas.scene.Scene`."""

    @classmethod
    def from_mesh(cls, mesh):
        """A FormworkMesh with the vertices, faces and attributes of ``mesh`` (a copy)."""
        if not isinstance(mesh, Mesh):
            raise ValueError("mesh: expected a compas.datastructures.Mesh, got {}".format(type(mesh).__name__))
        return mesh.copy(cls=cls)


def attribute_values(mesh, color_by):
    """The keys and values the colours of ``color_by`` are made of.

    Returns
    -------
    tuple
        ``(element, keys, values)``: ``"vertex"``, ``"face"`` or ``"edge"``, the keys in the mesh's
        order, and the attribute per key (None where a key has none).

    Raises
    ------
    ValueError
        ``color_by`` is unknown, or no element of the mesh carries the attribute.
    """
    if color_by not in COLOR_BY:
        raise ValueError("color_by: unknown {!r} (known: {})".format(color_by, ", ".join(COLOR_BY)))
    element, name, _ = COLOR_BY[color_by]
    if element == "vertex":
        keys = list(mesh.vertices())
        values = [mesh.vertex_attribute(key, name) for key in keys]
    elif element == "face":
        keys = list(mesh.faces())
        values = [mesh.face_attribute(key, name) for key in keys]
    else:
        keys = list(mesh.edges())
        values = [mesh.edge_attribute(key, name) for key in keys]
    if not keys or all(v is None for v in values):
        raise ValueError("color_by={!r}: the mesh has no {} attribute {!r}".format(color_by, element, name))
    return element, keys, values


class FormworkMeshObject(MeshObject):
    """Scene object of a result mesh, coloured by one of its attributes.

    Parameters
    ----------
    color_by : {"deviation", "thickness", "group", "force"}, optional
        What the colours show (see :data:`COLOR_BY`); None draws the mesh in one colour.
    vmin, vmax : float, optional
        Range of the colour map, in the attribute's unit (m, t/t0, N); default the data's
        (0 to the largest for deviation and force). Not used for groups.
    **kwargs
        Passed on to :class:`compas.scene.MeshObject` (and the context's mesh object).

    Attributes
    ----------
    legend : list of (str, compas.colors.Color)
        Labels with values and units, and their colours.
    """

    def __init__(self, color_by="deviation", vmin=None, vmax=None, **kwargs):
        super(FormworkMeshObject, self).__init__(**kwargs)
        self.color_by = color_by
        self.vmin = vmin
        self.vmax = vmax
        self.legend = []
        if color_by is None:
            return
        element, keys, values = attribute_values(self.mesh, color_by)
        kind = COLOR_BY[color_by][2]
        if kind == "group":
            cols = colors.group_colors(values)
            self.legend = colors.group_legend(values)
        else:
            if kind == "cables":
                colors.cable_colors(values)  # ValueError naming a negative (compressive) force
            scale = colors.scale(kind, values, vmin=vmin, vmax=vmax)
            cols = scale.colors(values)
            self.legend = scale.legend()
        mapping = dict(zip(keys, cols))
        if element == "vertex":
            self.vertexcolor = mapping
        elif element == "face":
            self.facecolor = mapping
        else:
            self.edgecolor = mapping
            self.show_edges = True


    @property
    def settings(self):
        """The mesh object's settings and ``color_by``, ``vmin``, ``vmax`` (kept when a compas Scene is saved)."""
        settings = super(FormworkMeshObject, self).settings
        settings.update(color_by=self.color_by, vmin=self.vmin, vmax=self.vmax)
        return settings


@plugin(category="factories", pluggable_name="register_scene_objects")
def register_scene_objects():
    """Register :class:`FormworkMeshObject` for :class:`FormworkMesh` outside any CAD context."""
    register(FormworkMesh, FormworkMeshObject, context=None)


@plugin(category="factories", pluggable_name="register_scene_objects", requires=["Rhino"])
def register_scene_objects_rhino():
    """Register the Rhino and Grasshopper scene objects of :class:`FormworkMesh` (only where Rhino runs)."""
    from .interop._rhinoscene import GHFormworkMeshObject
    from .interop._rhinoscene import RhinoFormworkMeshObject

    register(FormworkMesh, RhinoFormworkMeshObject, context="Rhino")
    register(FormworkMesh, GHFormworkMeshObject, context="Grasshopper")
