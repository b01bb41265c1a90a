"""Reading targets and membranes, and writing results atomically.

Readable formats (chosen by the file's extension and, for JSON, by its content):

* RhinoVAULT session JSON (compas_rv): a scene whose ``scene.data.items`` include a
  ``compas_rv.datastructures/ThrustDiagram``; the ThrustDiagram is used.
* compas_tna ``FormDiagram`` / ``ThrustDiagram`` JSON, plain COMPAS ``Mesh`` JSON.
* legacy RhinoVAULT 2 / COMPAS 1 JSON (``dva``/``dea``/``dfa`` keys, ``is_anchor`` supports),
  also a session ``{"data": {"thrust": ..., "form": ...}}``.
* OBJ, PLY, VTU, VTK, OFF, STL through meshio.

Every reader returns a plain :class:`compas.datastructures.Mesh` with the file's vertex and
face keys (in the file's order, or with ``key_order`` in key order), coordinates in metres, the boolean vertex attribute ``is_support`` (true where the
file says ``is_support``, ``is_anchor`` or ``is_fixed``) and only the *loaded* faces: faces with
``_is_loaded: false`` (RhinoVAULT openings) are dropped, their vertices are kept.
Whatever cannot be used raises :class:`~compas_pneuform.errors.InputError` naming the file
and the problem.
"""

import json
import math
import os
import tempfile

import compas
import meshio
from compas.datastructures import Mesh

from .discrete.checks import check_mesh
from .errors import InputError

__all__ = [
    "read_json",
    "read_mesh",
    "mesh_from_data",
    "write_json_atomic",
    "write_text_atomic",
    "write_bytes_atomic",
]

SUPPORT_FLAGS = ("is_support", "is_anchor", "is_fixed")
MESHIO_EXTENSIONS = (".obj", ".ply", ".vtu", ".vtk", ".off", ".stl")


# ---------------------------------------------------------------------------
# reading
# ---------------------------------------------------------------------------


def read_json(path):
    """Read a JSON file as plain Python data (no COMPAS decoding).

    Raises
    ------
    InputError
        If the file is missing, unreadable or not valid JSON.
    """
    try:
        with open(path, "r", encoding="utf-8") as f:
            return json.load(f)
    except FileNotFoundError:
        raise InputError("{}: file not found".format(path)) from None
    except json.JSONDecodeError as e:
        raise InputError("{}: not valid JSON (line {}, column {}: {})".format(path, e.lineno, e.colno, e.msg)) from None
    except (OSError, UnicodeDecodeError) as e:
        raise InputError("{}: cannot read ({})".format(path, e)) from None


def read_mesh(path, key_order=False):
    """Read a target or membrane mesh from any supported file.

    Parameters
    ----------
    path : str or os.PathLike
        A ``.json`` file (RhinoVAULT session, compas_tna diagram, COMPAS or legacy mesh) or an
        ``.obj``/``.ply``/``.vtu``/``.vtk``/``.off``/``.stl`` file. Coordinates in metres.
    key_order : bool, optional
        List the vertices and faces in the order of their keys instead of the file's (see
        :func:`mesh_from_data`).

    Returns
    -------
    :class:`compas.datastructures.Mesh`
        The loaded faces, all vertices, the vertex attribute ``is_support``.

    Raises
    ------
    InputError
        Unreadable file, unknown format, NaN coordinates, no faces, non-manifold edges.

    Examples
    --------
    >>> import os, tempfile, compas
    >>> from compas.datastructures import Mesh
    >>> mesh = Mesh.from_vertices_and_faces([[0, 0, 0], [1, 0, 0], [1, 1, 0.5]], [[0, 1, 2]])
    >>> path = os.path.join(tempfile.mkdtemp(), "tri.json")
    >>> compas.json_dump(mesh, path)
    >>> read_mesh(path).number_of_faces()
    1
    """
    path = os.fspath(path)
    ext = os.path.splitext(path)[1].lower()
    if ext == ".json":
        return mesh_from_data(read_json(path), source=path, key_order=key_order)
    if ext in MESHIO_EXTENSIONS:
        return _read_meshio(path)
    raise InputError("{}: unknown mesh format {!r} (use .json, {})".format(path, ext, ", ".join(MESHIO_EXTENSIONS)))


def mesh_from_data(data, source="<inline>", key_order=False):
    """Build a mesh from JSON data of any supported kind (see the module docstring).

    Parameters
    ----------
    data : dict or :class:`compas.datastructures.Mesh`
        Parsed JSON (a session, a ``{"dtype", "data"}`` wrapper or bare mesh data), or a mesh.
    source : str
        Named in error messages (the file path, or ``"<inline>"``).
    key_order : bool, optional
        List the vertices and faces in the order of their keys, whatever order ``data`` holds them
        in (JSON written with sorted keys lists 0, 1, 10, 100, ...): the same mesh then has the same
        numbering, hence gives the same solver paths, from a file as from memory. Scenes read their
        targets so; by default the order of ``data`` is kept (per-face lists refer to it).

    Returns
    -------
    :class:`compas.datastructures.Mesh`
    """
    if isinstance(data, Mesh):
        data = data.__data__
    if not isinstance(data, dict):
        raise InputError("{}: expected a JSON object holding a mesh, got {}".format(source, type(data).__name__))
    found = _find_meshes(data, "")
    if not found:
        raise InputError("{}: no mesh found (expected a COMPAS mesh, a TNA diagram or a RhinoVAULT session)".format(source))
    thrust = [m for label, m in found if "thrust" in label.lower()]
    if thrust:
        return _build(thrust[0], source, key_order)
    if len(found) > 1:
        labels = ", ".join(label or "<root>" for label, _ in found)
        raise InputError("{}: session holds several meshes ({}) but no ThrustDiagram".format(source, labels))
    return _build(found[0][1], source, key_order)


def _is_mesh_data(d):
    return isinstance(d, dict) and isinstance(d.get("vertex"), dict) and isinstance(d.get("face"), dict)


def _find_meshes(obj, label, depth=0):
    """All mesh data dicts in a JSON tree, with a label (dtype or key path) for each."""
    if _is_mesh_data(obj):
        return [(label, obj)]
    if depth > 6:
        return []
    found = []
    if isinstance(obj, dict):
        dtype = obj.get("dtype") if isinstance(obj.get("dtype"), str) else ""
        for key, value in obj.items():
            if isinstance(value, (dict, list)):
                found += _find_meshes(value, dtype or "{}/{}".format(label, key), depth + 1)
    elif isinstance(obj, list):
        for value in obj:
            found += _find_meshes(value, label, depth + 1)
    return found


#: Vertex attributes kept from a mesh file ([x, y, z] each), as the pipeline writes its rest meshes:
#: ``anchor`` (where a support is held, m), ``concrete_load`` (the dead concrete weight, N; with
#: the mesh attributes ``concrete`` = "dead" and ``area_load``, N/m^2, it was computed for).
VECTOR_ATTRIBUTES = {"anchor": "m", "concrete_load": "N"}


def _mapping(value, what, source):
    """``value`` if it is a JSON object, {} if missing/null; else an InputError naming ``what``."""
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise InputError("{}: {} must be a JSON object, got {}".format(source, what, type(value).__name__))
    return value


def _key(value):
    """An integer key from an int or a decimal string (no floats, no bools)."""
    if isinstance(value, bool):
        raise ValueError(value)
    if isinstance(value, int):
        return value
    if isinstance(value, str) and value.strip().lstrip("-").isdigit():
        return int(value)
    raise ValueError(value)


def _build(data, source, key_order=False):
    """A clean Mesh from COMPAS 2 or COMPAS 1 (legacy ``dva``/``dfa``) mesh data."""
    vdefault = _mapping(data.get("default_vertex_attributes") or data.get("dva"), "default_vertex_attributes", source)
    fdefault = _mapping(data.get("default_face_attributes") or data.get("dfa"), "default_face_attributes", source)
    facedata = _mapping(data.get("facedata"), "facedata", source)
    loaded_default = fdefault.get("_is_loaded", True)

    vertices = {}
    for key, attr in data["vertex"].items():
        try:
            k = _key(key)
        except ValueError:
            raise InputError("{}: vertex key {!r} is not an integer".format(source, key)) from None
        attr = _mapping(attr, "vertex {}".format(k), source)
        xyz = []
        for name in "xyz":
            value = attr.get(name, vdefault.get(name, 0.0))
            if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value):
                raise InputError("{}: vertex {} has coordinate {}={!r} (must be a finite number)".format(source, k, name, value))
            xyz.append(float(value))
        support = any(bool(attr.get(flag, vdefault.get(flag, False))) for flag in SUPPORT_FLAGS)
        vectors = {}
        for name, unit in VECTOR_ATTRIBUTES.items():
            value = attr.get(name)
            if value is None:
                continue
            if not (isinstance(value, list) and len(value) == 3 and all(
                    isinstance(c, (int, float)) and not isinstance(c, bool) and math.isfinite(c) for c in value)):
                raise InputError("{}: vertex {} has {}={!r} (must be [x, y, z] in {})".format(source, k, name, value, unit))
            vectors[name] = [float(c) for c in value]
        vertices[k] = (xyz, support, vectors)

    faces, thickness = {}, {}
    for fkey, fverts in data["face"].items():
        fattr = _mapping(facedata.get(fkey) or facedata.get(str(fkey)), "facedata of face {}".format(fkey), source)
        if not fattr.get("_is_loaded", loaded_default):
            continue
        try:
            if not isinstance(fverts, list):
                raise ValueError(fverts)
            faces[_key(fkey)] = [_key(v) for v in fverts]
        except ValueError:
            raise InputError("{}: face {!r} must be a list of integer vertex keys, got {!r}".format(source, fkey, fverts)) from None
        t = fattr.get("thickness", fdefault.get("thickness"))
        if t is not None:  # a membrane's own thickness per face (m), as the pipeline's *_rest.json carry it
            if not (isinstance(t, (int, float)) and not isinstance(t, bool) and math.isfinite(t) and t > 0):
                raise InputError("{}: face {} has thickness={!r} (must be a positive number, m)".format(source, fkey, t))
            thickness[_key(fkey)] = float(t)
    attributes = _mapping(data.get("attributes"), "attributes", source)
    # how a rest mesh written by the pipeline carries its concrete (kept only with "concrete")
    concrete = {key: attributes.get(key) for key in ("concrete", "area_load")} if "concrete" in attributes else {}
    if concrete and not (concrete["concrete"] in ("dead", "current") and isinstance(
            concrete["area_load"], (int, float)) and math.isfinite(concrete["area_load"])):
        raise InputError("{}: attributes concrete={!r}, area_load={!r} (must be 'dead' or 'current' and N/m^2)".format(
            source, concrete.get("concrete"), concrete.get("area_load")))
    return _assemble(vertices, faces, source, concrete, thickness, key_order)


def _read_meshio(path):
    if not os.path.isfile(path):
        raise InputError("{}: file not found".format(path))
    try:
        m = meshio.read(path)
    except (Exception, SystemExit) as e:  # meshio raises many kinds of errors (and sys.exit) for bad files
        raise InputError("{}: cannot read mesh ({}: {})".format(path, type(e).__name__, e)) from None
    flags = None
    for name in SUPPORT_FLAGS:
        if name in m.point_data:
            flags = m.point_data[name].reshape(len(m.points), -1)[:, 0] != 0
            break
    vertices = {}
    for i, p in enumerate(m.points):
        xyz = [float(c) for c in p] + [0.0] * (3 - len(p))
        bad = [c for c in xyz if not math.isfinite(c)]
        if bad:
            raise InputError("{}: vertex {} has a non-finite coordinate {}".format(path, i, bad[0]))
        vertices[i] = (xyz[:3], bool(flags[i]) if flags is not None else False, {})
    faces = {}
    for block in m.cells:
        if block.type in ("triangle", "quad", "polygon") or block.type.startswith("polygon"):
            for cell in block.data:
                faces[len(faces)] = [int(v) for v in cell]
    return _assemble(vertices, faces, path)


def _assemble(vertices, faces, source, attributes=None, thickness=None, key_order=False):
    """Check the mesh (:func:`compas_pneuform.discrete.checks.check_mesh`) and build the Mesh."""
    if not faces:
        raise InputError("{}: mesh has no (loaded) faces".format(source))
    for fkey, fverts in faces.items():
        for v in fverts:
            if v not in vertices:
                raise InputError("{}: face {} refers to missing vertex {}".format(source, fkey, v))
    if key_order:
        vertices = dict(sorted(vertices.items()))
        faces = dict(sorted(faces.items()))
    vkeys = list(vertices)
    index = {k: i for i, k in enumerate(vkeys)}
    check_mesh([vertices[k][0] for k in vkeys], [[index[v] for v in fverts] for fverts in faces.values()],
               vertex_keys=vkeys, face_keys=list(faces), source=source)
    mesh = Mesh()
    mesh.attributes.update(attributes or {})
    for key, (xyz, support, vectors) in vertices.items():
        mesh.add_vertex(key=key, x=xyz[0], y=xyz[1], z=xyz[2], is_support=support, **vectors)
    thickness = thickness or {}
    for fkey, fverts in faces.items():
        mesh.add_face(fverts, fkey=fkey, **({"thickness": thickness[fkey]} if fkey in thickness else {}))
    return mesh


# ---------------------------------------------------------------------------
# writing
# ---------------------------------------------------------------------------


def _same_file(a, b):
    try:
        return os.path.samefile(a, b)
    except OSError:
        return os.path.realpath(a) == os.path.realpath(b)


def write_bytes_atomic(data, path, *, inputs=()):
    """Write bytes to ``path`` atomically: a temporary file in the same folder, then ``os.replace``.

    Parameters
    ----------
    data : bytes
    path : str or os.PathLike
        The output file; missing parent folders are created.
    inputs : sequence of paths, optional
        Files that were read to make ``data``; writing over any of them is refused.

    Raises
    ------
    InputError
        If ``path`` is one of ``inputs`` or a folder.
    """
    path = os.fspath(path)
    for source in inputs:
        if source and os.path.exists(path) and _same_file(path, source):
            raise InputError("{}: refusing to overwrite an input file; choose another output path".format(path))
    if os.path.isdir(path):
        raise InputError("{}: is a folder, expected a file path".format(path))
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=folder, prefix="." + os.path.basename(path) + ".", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def write_text_atomic(text, path, *, inputs=()):
    """Write a string (UTF-8) atomically; see :func:`write_bytes_atomic`."""
    write_bytes_atomic(text.encode("utf-8"), path, inputs=inputs)


def write_json_atomic(obj, path, *, inputs=(), pretty=True):
    """Write ``obj`` as JSON atomically; COMPAS data objects are encoded with the COMPAS encoder.

    Examples
    --------
    >>> import os, tempfile
    >>> path = os.path.join(tempfile.mkdtemp(), "report.json")
    >>> write_json_atomic({"max_deviation": 0.01}, path)
    >>> read_json(path)
    {'max_deviation': 0.01}
    """
    write_text_atomic(compas.json_dumps(obj, pretty=pretty) + "\n", path, inputs=inputs)
