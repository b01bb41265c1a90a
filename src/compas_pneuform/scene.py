"""The scene: what to fit or simulate, and under which effects. SI units throughout.

A scene file is plain JSON (the keys are a contract; see README "Scenes")::

    {
      "target": "barrel_vault.json",            # path relative to the scene file, or inline COMPAS JSON
      "supports": "mesh",                       # "mesh" | "boundary" | [vertex keys]
      "effects": [
        {"type": "pressure", "pressure": 800.0},                     # Pa, follower, outward
        {"type": "concrete", "thickness": 0.02, "density": 1600.0}   # m, kg/m^3
      ],
      "material": {"E": 5.0e7, "nu": 0.38, "thickness": 0.002},     # Pa, -, m
      "membrane": null,                         # rest mesh for simulate (path or inline)
      "thickness": null,                        # per-face membrane thickness (m), membrane face order
      "materials": 3,
      "settings": {"fit": {}, "simulate": {}},
      "cables": [],                             # simulate: [{"vertices": [keys], "EA": N, "rest_length": m}]
      "units": "m"                              # "m" (default) | "cm" | "mm": units of the mesh coordinates
    }

``units`` names the length unit of the coordinates of ``target`` and ``membrane`` and of a cable's
``rest_length`` only; every other number of a scene stays SI (thickness m, pressure Pa, E Pa,
density kg/m^3, loads N). The numerics run in metres; see :mod:`compas_pneuform.workflow.units`
for what the results give back in the scene's units.

Only the effects listed are simulated; an unknown effect type is an error.
"""

import math
import os
import warnings

import numpy as np
from compas.data import Data
from compas.datastructures import Mesh

from . import io
from .cables_scene import parse_cables
from .constants import GRAVITY
from .errors import SceneError

__all__ = ["FormworkScene", "Scene", "GRAVITY", "EFFECT_FIELDS", "DTYPE", "UNITS"]

#: Known effect types and their (required) fields: Pa; m and kg/m^3; kg/m^3; {vertex key: [fx, fy, fz]} N.
EFFECT_FIELDS = {
    "pressure": ("pressure",),
    "concrete": ("thickness", "density"),
    "self_weight": ("density",),
    "point_loads": ("loads",),
}

#: Largest magnitude accepted for any scene number (SI units); larger values overflow the numerics.
MAX_MAGNITUDE = 1e12

#: The COMPAS data type written for a scene (``compas.json_dump``); unchanged by the class's rename.
DTYPE = "compas_pneuform.scene/Scene"

KEYS = ("target", "supports", "effects", "material", "membrane", "thickness", "materials", "settings", "name", "cables",
        "units")

#: Length units a scene may name (key ``units``) and their size in metres.
UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001}


class FormworkScene(Data):
    """A fit / simulate problem: target, supports, effects, material and settings.

    Named so as not to shadow :class:`compas.scene.Scene`; its COMPAS JSON keeps the data type
    :data:`DTYPE` (``"compas_pneuform.scene/Scene"``), so files written before and after read alike.

    Parameters
    ----------
    target : :class:`compas.datastructures.Mesh`, optional
        The target surface (only loaded faces; vertex attribute ``is_support``).
    supports : {"mesh", "boundary"} or list of int, optional
        Which vertices are fixed: the mesh's ``is_support`` flags, all boundary vertices, or keys.
    effects : list of dict, optional
        Each ``{"type": ..., ...}``; see :data:`EFFECT_FIELDS`. Pa, m, kg/m^3, N.
    material : dict, optional
        ``{"E": Pa, "nu": -, "thickness": m}`` of the membrane.
    membrane : :class:`compas.datastructures.Mesh`, optional
        The rest (unstressed) membrane for :func:`compas_pneuform.api.simulate`.
    thickness : list of float, optional
        Per-face membrane thickness (m) in the order of ``membrane.faces()``; without it ``simulate``
        takes the membrane's face attributes ``thickness`` (when every face has one), else
        ``material["thickness"]``.
    materials : int, optional
        Number of distinct membrane materials for materialisation (default 3).
    settings : dict, optional
        Solver settings by section: ``{"fit": {...}, "simulate": {...}, ...}``; each section's
        keys are passed as keyword arguments to the corresponding solver.
    cables : list of dict, optional
        Tension-only cables on the membrane for simulate: ``{"vertices": [keys], "EA": N,
        "rest_length": m or [m per segment]}``; see :mod:`compas_pneuform.cables_scene`.
    units : {"m", "cm", "mm"}, optional
        Length unit of the mesh coordinates (and cable rest lengths); None (not given) means
        metres. Everything else is SI.

    Examples
    --------
    >>> from compas.datastructures import Mesh
    >>> mesh = Mesh.from_vertices_and_faces([[0, 0, 0], [1, 0, 0], [1, 1, 0]], [[0, 1, 2]])
    >>> scene = FormworkScene(target=mesh, supports="boundary",
    ...                       effects=[{"type": "concrete", "thickness": 0.02, "density": 1600.0}])
    >>> scene.pressure, round(scene.area_load, 3), scene.effect_types
    (0.0, 313.92, ['concrete'])
    """

    def __init__(self, target=None, supports="mesh", effects=None, material=None, membrane=None,
                 thickness=None, materials=3, settings=None, name=None, cables=None, units=None):
        super().__init__(name=name)
        # meshes pass through io so that they are checked and cleaned like files are
        self.target = io.mesh_from_data(target, source="target", key_order=True) if isinstance(target, Mesh) else target
        self.supports = supports
        if effects is not None and not (isinstance(effects, list) and all(isinstance(e, dict) for e in effects)):
            raise SceneError('effects: expected a list of {{"type": ..., ...}} objects, got {!r}'.format(effects))
        for key, value in (("material", material), ("settings", settings)):
            if value is not None and not isinstance(value, dict):
                raise SceneError("{}: expected a JSON object, got {!r}".format(key, value))
        self.effects = [dict(e) for e in (effects or [])]
        self.material = dict(material) if material else None
        self.membrane = io.mesh_from_data(membrane, source="membrane") if isinstance(membrane, Mesh) else membrane
        self.thickness = None if thickness is None else [float(t) for t in thickness]
        self.materials = materials
        self.settings = dict(settings or {})
        self.sources = []  # files read to make this scene (never overwritten by the writers)
        parse_cables(cables)  # SceneError naming the cable and field
        self.cables = [dict(c) for c in cables] if cables else []
        self.units = units
        self.validate()

    # -- COMPAS data protocol ------------------------------------------------

    @classmethod
    def __clstype__(cls):
        return DTYPE

    @property
    def __data__(self):
        data = {
            "target": self.target,
            "supports": self.supports,
            "effects": self.effects,
            "material": self.material,
            "membrane": self.membrane,
            "thickness": self.thickness,
            "materials": self.materials,
            "settings": self.settings,
            "cables": self.cables,
        }
        if self.units is not None:  # written only when the scene names its units ("m" otherwise)
            data["units"] = self.units
        return data

    @classmethod
    def __from_data__(cls, data, folder=None):
        return cls.from_dict(data, folder=folder)

    @classmethod
    def from_dict(cls, data, folder=None, source="scene"):
        """Make a scene from a plain dict; mesh paths are relative to ``folder`` (default: cwd)."""
        if not isinstance(data, dict):
            raise SceneError("{}: a scene must be a JSON object, got {}".format(source, type(data).__name__))
        if isinstance(data.get("dtype"), str) and isinstance(data.get("data"), dict):
            data = data["data"]
        unknown = sorted(set(data) - set(KEYS))
        if unknown:
            raise SceneError("{}: unknown key {!r} (known: {})".format(source, unknown[0], ", ".join(KEYS)))
        sources = []
        meshes = {}
        for key in ("target", "membrane"):
            meshes[key] = _resolve_mesh(data.get(key), key, folder, source, sources)
        kwargs = {k: data[k] for k in KEYS if k in data and k not in meshes}
        try:
            scene = cls(target=meshes["target"], membrane=meshes["membrane"], **kwargs)
        except SceneError as e:
            raise SceneError("{}: {}".format(source, e)) from None
        scene.sources = sources
        return scene

    @classmethod
    def from_json(cls, filepath):
        """Read a scene file; relative mesh paths are resolved against the scene's folder.

        Raises
        ------
        InputError
            The scene file or a mesh it names cannot be read.
        SceneError
            A key is unknown, missing or out of range.
        """
        filepath = os.fspath(filepath)
        scene = cls.from_dict(io.read_json(filepath), folder=os.path.dirname(os.path.abspath(filepath)), source=filepath)
        scene.sources.insert(0, filepath)
        return scene

    def to_json(self, filepath, pretty=True):
        """Write the scene (meshes inline) atomically; ``FormworkScene.from_json`` reads it back."""
        io.write_json_atomic(self, filepath, inputs=self.sources, pretty=pretty)

    # -- validation ------------------------------------------------------------

    def validate(self):
        """Check every key; raise :class:`SceneError` naming the first bad one."""
        for key in ("target", "membrane"):
            value = getattr(self, key)
            if value is not None and not isinstance(value, Mesh):
                raise SceneError("{}: expected a mesh, got {}".format(key, type(value).__name__))
        s = self.supports
        if not (s in ("mesh", "boundary") or (isinstance(s, list) and all(_is_int(k) for k in s))):
            raise SceneError('supports: expected "mesh", "boundary" or a list of vertex keys, got {!r}'.format(s))
        if not isinstance(self.effects, list):
            raise SceneError("effects: expected a list")
        seen = set()
        for i, effect in enumerate(self.effects):
            kind = effect.get("type")
            if not isinstance(kind, str) or kind not in EFFECT_FIELDS:
                raise SceneError("effects[{}].type: unknown effect {!r} (known: {})".format(i, kind, ", ".join(EFFECT_FIELDS)))
            if kind in seen:
                raise SceneError("effects[{}]: effect {!r} is listed twice".format(i, kind))
            seen.add(kind)
            extra = sorted(set(effect) - {"type", "name"} - set(EFFECT_FIELDS[kind]))
            if extra:
                raise SceneError("effects[{}].{}: unknown field of a {!r} effect (fields: {})".format(
                    i, extra[0], kind, ", ".join(EFFECT_FIELDS[kind])))
            for field in EFFECT_FIELDS[kind]:
                if field != "loads":
                    _check_number(effect.get(field), "effects[{}].{}".format(i, field), positive=field != "pressure")
            if kind == "point_loads":
                loads = effect.get("loads")
                if not isinstance(loads, dict):
                    raise SceneError("effects[{}].loads: expected {{vertex key: [fx, fy, fz]}}".format(i))
                for key, value in loads.items():
                    if not _is_int(key) or not (isinstance(value, (list, tuple)) and len(value) == 3):
                        raise SceneError("effects[{}].loads[{!r}]: expected vertex key -> [fx, fy, fz] (N)".format(i, key))
                    for c in value:
                        _check_number(c, "effects[{}].loads[{!r}]".format(i, key))
        if self.material is not None:
            for field in ("E", "nu", "thickness", "strength"):
                if field in self.material:
                    _check_number(self.material[field], "material.{}".format(field), positive=field != "nu")
            if "wrinkling" in self.material and not isinstance(self.material["wrinkling"], bool):
                raise SceneError("material.wrinkling: expected true (tension-field membrane) or false (plain SVK), "
                                 "got {!r}".format(self.material["wrinkling"]))
            nu = self.material.get("nu")
            if nu is not None and not -1.0 < nu < 0.5:
                raise SceneError("material.nu: Poisson's ratio {} is outside (-1, 0.5)".format(nu))
        if self.thickness is not None:
            for i, t in enumerate(self.thickness):
                _check_number(t, "thickness[{}]".format(i), positive=True)
            if self.membrane is not None and len(self.thickness) != self.membrane.number_of_faces():
                raise SceneError("thickness: {} values for {} membrane faces".format(len(self.thickness), self.membrane.number_of_faces()))
        if self.units is not None and self.units not in UNITS:
            raise SceneError("units: expected one of {}, got {!r}".format(", ".join('"{}"'.format(u) for u in UNITS), self.units))
        if isinstance(self.materials, bool) or not isinstance(self.materials, int) or self.materials < 1:
            raise SceneError("materials: expected a positive integer, got {!r}".format(self.materials))
        if not isinstance(self.settings, dict) or not all(isinstance(v, dict) for v in self.settings.values()):
            raise SceneError('settings: expected {"fit": {...}, "simulate": {...}}')

    # -- units -------------------------------------------------------------------

    @property
    def unit(self):
        """The scene's length unit ("m" when the scene names none)."""
        return self.units or "m"

    @property
    def length_scale(self):
        """Metres per length unit of the scene (1.0, 0.01 or 0.001)."""
        return UNITS[self.unit]

    @property
    def origin(self):
        """Origin of the numerics (3,) in metres: the target's (or else the membrane's) coordinates,
        in metres, less this point are what the solvers see.

        Zero for a mesh near the world origin (the centre of its bounding box no farther from it,
        along every axis, than the box's largest side); otherwise the centre of its bounding box, so
        that a drawing placed far from the origin (site coordinates) solves as the same drawing at
        the origin: round-off grows with the size of the coordinates, not the changes the solvers
        resolve (docs/method.md, "Coordinates"). Every mesh and file written is back in
        the scene's coordinates; the arrays of the stages (``FitStage.vertices`` and the results'
        vertices) are about this origin. Set it to solve a scene about another scene's origin (the
        coarser levels of :mod:`~compas_pneuform.workflow.multilevel`).
        """
        if getattr(self, "_origin", None) is not None:
            return self._origin.copy()
        mesh = self.target if self.target is not None else self.membrane
        if not isinstance(mesh, Mesh) or not mesh.number_of_vertices():
            return np.zeros(3)
        xyz = np.array([mesh.vertex_coordinates(k) for k in mesh.vertices()], dtype=float) * self.length_scale
        lo, hi = xyz.min(axis=0), xyz.max(axis=0)
        centre, size = 0.5 * (lo + hi), float(np.max(hi - lo))
        return np.zeros(3) if float(np.max(np.abs(centre))) <= size else centre

    @origin.setter
    def origin(self, point):
        point = np.asarray(point, dtype=float).reshape(-1)
        if point.shape != (3,) or not np.all(np.isfinite(point)):
            raise SceneError("origin: expected three finite coordinates (m), got {!r}".format(point.tolist()))
        self._origin = point

    # -- effects -----------------------------------------------------------------

    def effect(self, kind):
        """The effect dict of type ``kind``, or None if the scene does not name it."""
        for effect in self.effects:
            if effect["type"] == kind:
                return effect
        return None

    @property
    def effect_types(self):
        """The effect types named by the scene, in order."""
        return [e["type"] for e in self.effects]

    @property
    def pressure(self):
        """Inflation pressure, Pa (0.0 when the scene has no pressure effect)."""
        e = self.effect("pressure")
        return float(e["pressure"]) if e else 0.0

    @property
    def area_load(self):
        """Weight of the concrete layer, N/m^2 = thickness * density * g (0.0 without concrete)."""
        e = self.effect("concrete")
        return float(e["thickness"]) * float(e["density"]) * GRAVITY if e else 0.0

    @property
    def membrane_density(self):
        """Density of the membrane material for its own weight, kg/m^3 (0.0 without self_weight)."""
        e = self.effect("self_weight")
        return float(e["density"]) if e else 0.0

    def point_loads(self, mesh):
        """Point loads as an (n, 3) array (N) in the order of ``mesh.vertices()``, or None."""
        e = self.effect("point_loads")
        if not e:
            return None
        index = {key: i for i, key in enumerate(mesh.vertices())}
        loads = np.zeros((len(index), 3))
        for key, value in e["loads"].items():
            if int(key) not in index:
                raise SceneError("effects.point_loads: vertex {} is not in the mesh".format(key))
            loads[index[int(key)]] += value
        return loads

    def settings_for(self, section):
        """The solver settings of ``section`` ("fit", "simulate", ...) as a dict (may be empty)."""
        return dict(self.settings.get(section, {}))

    # -- supports ----------------------------------------------------------------

    def fixed_keys(self, mesh):
        """The vertex keys of ``mesh`` that are supported according to ``self.supports``.

        Raises
        ------
        SceneError
            If none are found, or a listed key is not a vertex of ``mesh``.
        """
        if self.supports == "mesh":
            keys = [k for k in mesh.vertices() if mesh.vertex_attribute(k, "is_support")]
            where = "no vertex of the mesh is marked is_support/is_anchor/is_fixed"
        elif self.supports == "boundary":
            # every boundary, the rims of openings included (vertices_on_boundary gives only one)
            keys = sorted({k for loop in mesh.vertices_on_boundaries() for k in loop})
            where = "the mesh has no boundary"
        else:
            vertices = set(mesh.vertices())
            missing = [k for k in self.supports if int(k) not in vertices]
            if missing:
                raise SceneError("supports: vertex {} is not in the mesh".format(missing[0]))
            keys = [int(k) for k in self.supports]
            where = "the list is empty"
        if not keys:
            raise SceneError("supports: no supports ({}); set \"supports\" to \"boundary\" or a list of vertex keys".format(where))
        return keys


def _is_int(value):
    if isinstance(value, bool):
        return False
    if isinstance(value, int):
        return True
    return isinstance(value, str) and value.lstrip("-").isdigit()


def _check_number(value, name, positive=False):
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise SceneError("{}: expected a finite number, got {!r}".format(name, value))
    if abs(value) > MAX_MAGNITUDE:
        raise SceneError("{}: {!r} is out of range (|value| <= {:g} in SI units)".format(name, value, MAX_MAGNITUDE))
    if positive and value <= 0:
        raise SceneError("{}: must be > 0, got {}".format(name, value))


def _resolve_mesh(value, key, folder, source, sources):
    # a target in key order (the same numbering, hence solver paths, from a file as from memory); a
    # membrane in its file's order, which its per-face thickness list and simulate's x0 refer to
    key_order = key == "target"
    if value is None or isinstance(value, Mesh):
        return value
    if isinstance(value, str):
        path = value if os.path.isabs(value) or folder is None else os.path.join(folder, value)
        sources.append(path)
        return io.read_mesh(path, key_order=key_order)
    if isinstance(value, dict):
        return io.mesh_from_data(value, source="{}: {} (inline)".format(source, key), key_order=key_order)
    raise SceneError("{}: {}: expected a file path or inline COMPAS mesh JSON, got {}".format(source, key, type(value).__name__))


class Scene(FormworkScene):
    """Deprecated name of :class:`FormworkScene` (it shadows :class:`compas.scene.Scene`); kept for one release.

    Making one warns (DeprecationWarning) and gives a Scene that is a FormworkScene; reading COMPAS
    JSON of data type :data:`DTYPE` (old and new files) gives a FormworkScene without a warning.
    """

    def __init__(self, *args, **kwargs):
        warnings.warn("compas_pneuform.scene.Scene is deprecated: use compas_pneuform.scene.FormworkScene "
                      "(Scene shadows compas.scene.Scene)", DeprecationWarning, stacklevel=2)
        super().__init__(*args, **kwargs)

    @classmethod
    def __from_data__(cls, data, folder=None):
        return FormworkScene.from_dict(data, folder=folder)
