"""Grasshopper glue for the components in ``compas_pneuform/interop/components/``: conversions, backend choice, messages.

Importable without Rhino and without the numerics (nothing of numpy, scipy or the compiled FEM is
imported at import time), so Rhino's own Python can load it; the components' ``code.py`` stays a
few lines.
A component calls :func:`call` with the name of a function of :mod:`compas_pneuform.rpc`; it runs

* in-process when this Python can run the numerics (the package's modules and the compiled FEM
  import: the environment compas_pneuform was installed into), or
* through a loopback RPC server started with the interpreter of the environment where
  compas_pneuform is installed: the components' ``python`` input, the ``PNEUFORM_PYTHON``
  environment variable, or a default environment (:func:`find_interpreter`: ``~/pneuform-env``
  or a conda environment named ``pneuform``). The server is kept in Grasshopper's ``sticky``
  dict and reused while it answers.

``PNEUFORM_BACKEND`` = ``auto`` (default) | ``local`` | ``rpc`` forces one path.

Long calls (Materialise) run as jobs (:func:`compas_pneuform.interop.background.run_job`): the
component starts the job, shows its stage and fraction and is solved again until the result is
there, so the canvas stays responsive.
Units are SI (m, N, Pa, kg/m^3).
"""

import atexit
import contextlib
import importlib
import json
import os
import shutil

__all__ = [
    "STICKY_KEY",
    "local_available",
    "find_interpreter",
    "default_environments",
    "sticky",
    "server",
    "call",
    "to_mesh",
    "make_scene",
    "deviation_colors",
    "to_rhino_mesh",
    "report_text",
    "message",
    "guard",
    "ready",
    "scene_component",
    "fit_component",
    "simulate_component",
    "materialise_component",
    "group_component",
    "deviation_component",
]

#: Key of the running :class:`~compas_pneuform.rpc.ServerProcess` in Grasshopper's sticky dict.
STICKY_KEY = "compas_pneuform.rpc.server"

_NUMERIC_MODULES = ("compas_pneuform.api", "compas_pneuform.pipeline", "compas_pneuform._core")


def local_available():
    """True if this interpreter can run the numerics in-process (api, pipeline, compiled FEM import)."""
    for name in _NUMERIC_MODULES:
        try:
            importlib.import_module(name)
        except Exception:
            return False
    return True


def sticky():
    """Grasshopper's ``scriptcontext.sticky`` dict, or None outside Rhino."""
    try:
        import scriptcontext
    except ImportError:
        return None
    return scriptcontext.sticky


#: Names of the environments looked for when neither a ``python`` input nor ``PNEUFORM_PYTHON`` is given.
DEFAULT_ENVIRONMENTS = ("pneuform-env", "pneuform")


def default_environments(home=None):
    """Interpreters of the default environments, in the order they are tried.

    ``~/pneuform-env`` (the virtual environment docs/install.md creates), then conda/mamba
    environments named ``pneuform`` or ``pneuform-env`` under ``~/miniconda3``, ``~/anaconda3``,
    ``~/miniforge3``, ``~/mambaforge`` and ``~/.conda``.

    Parameters
    ----------
    home : str, optional
        The user's home folder (default ``~``).

    Returns
    -------
    list of str
        Candidate interpreter paths (they need not exist).
    """
    home = os.path.expanduser("~") if home is None else home
    exe = ("Scripts", "python.exe") if os.name == "nt" else ("bin", "python")
    conda_exe = ("python.exe",) if os.name == "nt" else ("bin", "python")
    found = [os.path.join(home, "pneuform-env", *exe)]
    for root in ("miniconda3", "anaconda3", "miniforge3", "mambaforge", ".conda"):
        for name in DEFAULT_ENVIRONMENTS:
            found.append(os.path.join(home, root, "envs", name, *conda_exe))
    return found


def find_interpreter(python=None, home=None):
    """The interpreter the RPC server runs: ``python``, else ``PNEUFORM_PYTHON``, else a default environment.

    Parameters
    ----------
    python : str, optional
        An interpreter path or a command name on ``PATH``.
    home : str, optional
        Home folder searched for the default environments (see :func:`default_environments`).

    Returns
    -------
    str

    Raises
    ------
    compas_pneuform.errors.PneuformError
        None given and no default environment exists; the message lists where it looked.
    """
    python = python or os.environ.get("PNEUFORM_PYTHON")
    if python and not os.path.isabs(python):
        python = shutil.which(python) or python
    if python:
        return python
    candidates = default_environments(home)
    for candidate in candidates:
        if os.path.isfile(candidate):
            return candidate
    from compas_pneuform.errors import PneuformError

    raise PneuformError(
        "compas_pneuform cannot compute in this Python (its numerics or compiled FEM do not import) and no "
        "environment with it was found (looked for {}): give the component's 'python' input (or the "
        "PNEUFORM_PYTHON environment variable) the python of the environment where compas_pneuform is "
        "installed".format(candidates[0]))


def server(*, python=None, store=None, restart=False):
    """The RPC server kept in ``store`` (default: Grasshopper's sticky), started if needed.

    Parameters
    ----------
    python : str, optional
        Interpreter of the environment with compas_pneuform; default :func:`find_interpreter`.
    store : dict, optional
        Where the running server is kept between solutions.
    restart : bool, optional
        Stop a running server and start a new one.

    Returns
    -------
    compas_pneuform.rpc.ServerProcess
    """
    from compas_pneuform.interop.rpc import ServerProcess

    store = sticky() if store is None else store
    if store is None:
        raise ValueError("server: no store to keep the server in (outside Grasshopper pass store={})")
    python = find_interpreter(python)
    running = store.get(STICKY_KEY)
    if running is not None and (restart or running.python != python or not running.alive()):
        running.stop()
        running = None
    if running is None:
        running = ServerProcess(python=python)
        atexit.register(running.stop)
        store[STICKY_KEY] = running
    return running


def call(name, *args, python=None, store=None, **kwargs):
    """Call ``compas_pneuform.rpc.<name>(*args, **kwargs)`` in-process or through the RPC server.

    Parameters
    ----------
    name : str
        One of :data:`compas_pneuform.rpc.SERVED`.
    python : str, optional
        Interpreter for the server (see :func:`server`).
    store : dict, optional
        Where the server is kept between calls (default: Grasshopper's sticky dict; without one,
        a server is started and stopped for this call alone).

    Returns
    -------
    object
        What the rpc function returns (dicts of COMPAS objects and plain values).
    """
    from compas_pneuform.interop import rpc

    if name not in rpc.SERVED:
        raise ValueError("{!r} is not a function of compas_pneuform.rpc".format(name))
    backend = os.environ.get("PNEUFORM_BACKEND", "auto")
    if backend not in ("auto", "local", "rpc"):
        raise ValueError("PNEUFORM_BACKEND must be auto, local or rpc, got {!r}".format(backend))
    if backend == "local" or (backend == "auto" and local_available()):
        return getattr(rpc, name)(*args, **kwargs)
    store = sticky() if store is None else store
    if store is None:
        with rpc.start_proxy(python=find_interpreter(python)) as proxy:
            return getattr(proxy, name)(*args, **kwargs)
    return getattr(server(python=python, store=store).proxy(), name)(*args, **kwargs)


# ==============================================================================
# conversions
# ==============================================================================


def _is_point(obj):
    if all(hasattr(obj, c) for c in "XYZ"):
        return True
    if all(hasattr(obj, c) for c in "xyz"):
        return True
    return isinstance(obj, (list, tuple)) and len(obj) == 3 and all(isinstance(c, (int, float)) for c in obj)


def _xyz(obj):
    if all(hasattr(obj, c) for c in "XYZ"):
        return [float(obj.X), float(obj.Y), float(obj.Z)]
    if all(hasattr(obj, c) for c in "xyz"):
        return [float(obj.x), float(obj.y), float(obj.z)]
    return [float(c) for c in obj]


def to_mesh(obj, name="mesh"):
    """A COMPAS Mesh from a COMPAS Mesh, a Rhino mesh, a file path or COMPAS JSON data.

    Parameters
    ----------
    obj : Mesh or Rhino.Geometry.Mesh or str or dict
    name : str
        Named in error messages (the component input).

    Returns
    -------
    compas.datastructures.Mesh or None
        None when ``obj`` is None.
    """
    from compas.datastructures import Mesh

    from compas_pneuform.errors import InputError

    if obj is None or isinstance(obj, Mesh):
        return obj
    if isinstance(obj, str):
        from compas_pneuform import io

        return io.read_mesh(obj)
    if isinstance(obj, dict):
        from compas_pneuform import io

        return io.mesh_from_data(obj, source=name)
    try:
        from compas_rhino.conversions import mesh_to_compas
    except ImportError:
        mesh_to_compas = None
    if mesh_to_compas is not None and type(obj).__name__ == "Mesh":
        return mesh_to_compas(obj)
    raise InputError("{}: expected a mesh (Rhino or COMPAS), a mesh file path or COMPAS JSON, got {}".format(
        name, type(obj).__name__))


def _supports(value, mesh, tol):
    """"mesh", "boundary", a list of vertex keys, or a list of points (nearest vertex within tol)."""
    from compas_pneuform.errors import SceneError

    if value is None or value == []:
        return "mesh"
    if isinstance(value, str):
        return value.strip().lower()
    value = list(value)
    if len(value) == 1 and isinstance(value[0], str) and not value[0].strip().isdigit():
        return value[0].strip().lower()
    if all(isinstance(v, str) and v.strip().isdigit() for v in value):
        return [int(v) for v in value]
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) and float(v).is_integer() for v in value):
        return [int(v) for v in value]
    if all(_is_point(v) for v in value):
        keys = []
        for p in value:
            x, y, z = _xyz(p)
            key = min(mesh.vertices(), key=lambda k: sum((a - b) ** 2 for a, b in zip(mesh.vertex_coordinates(k), (x, y, z))))
            d = sum((a - b) ** 2 for a, b in zip(mesh.vertex_coordinates(key), (x, y, z))) ** 0.5
            if d > tol:
                raise SceneError("supports: no target vertex within {} m of the point ({:g}, {:g}, {:g})".format(tol, x, y, z))
            keys.append(key)
        return sorted(set(keys))
    raise SceneError('supports: expected "mesh", "boundary", vertex keys (integers) or points')


def make_scene(*, target, supports=None, pressure=None, concrete_thickness=None, concrete_density=None,
               E=None, nu=None, thickness=None, materials=None, membrane=None, settings=None, tol=1e-6):
    """Build a scene from Grasshopper inputs (None means "not given": the scene's default).

    Parameters
    ----------
    target : mesh-like
        Target surface (see :func:`to_mesh`).
    supports : str or list of int or list of points, optional
        ``"mesh"`` (the target's ``is_support`` flags; default), ``"boundary"``, vertex keys, or
        points (each snapped to the target vertex within ``tol`` m).
    pressure : float, optional
        Inflation pressure, Pa; adds a ``pressure`` effect.
    concrete_thickness, concrete_density : float, optional
        Concrete layer, m and kg/m^3 (density default 1600); adds a ``concrete`` effect.
    E, nu, thickness : float, optional
        Membrane Young's modulus (Pa), Poisson's ratio and standard thickness (m).
    materials : int, optional
        Number of membrane materials (default 3).
    membrane : mesh-like, optional
        Rest membrane for Simulate.
    settings : dict or str, optional
        Solver settings by section, as a dict or JSON text.

    Returns
    -------
    FormworkScene or dict
        A :class:`~compas_pneuform.scene.FormworkScene` where it can be built (numpy available), else the
        equivalent scene-file dict with inline meshes (the RPC server builds the Scene).
    """
    target = to_mesh(target, "target")
    if target is None:
        from compas_pneuform.errors import SceneError

        raise SceneError("target: no target mesh given")
    membrane = to_mesh(membrane, "membrane")
    effects = []
    if pressure is not None:
        effects.append({"type": "pressure", "pressure": float(pressure)})
    if concrete_thickness is not None:
        density = 1600.0 if concrete_density is None else float(concrete_density)
        effects.append({"type": "concrete", "thickness": float(concrete_thickness), "density": density})
    material = {k: float(v) for k, v in (("E", E), ("nu", nu), ("thickness", thickness)) if v is not None}
    if isinstance(settings, str):
        try:
            settings = json.loads(settings) if settings.strip() else None
        except ValueError as error:
            from compas_pneuform.errors import SceneError

            raise SceneError("settings: not valid JSON ({})".format(error)) from None
    data = {"target": target, "supports": _supports(supports, target, tol), "effects": effects}
    if material:
        data["material"] = material
    if membrane is not None:
        data["membrane"] = membrane
    if materials is not None:
        data["materials"] = int(materials)
    if settings:
        data["settings"] = settings
    try:
        from compas_pneuform.scene import FormworkScene
    except ImportError:
        return data
    return FormworkScene.from_dict(data)


def deviation_colors(values, vmax=None):
    """Colours from blue (0) over yellow to red (``vmax``, default the largest value).

    The deviation map of :mod:`compas_pneuform.colors` (None or NaN: grey).

    Parameters
    ----------
    values : sequence of float
        Deviations, m.
    vmax : float, optional
        Deviation shown in full red, m.

    Returns
    -------
    list of compas.colors.Color

    Examples
    --------
    >>> [c.hex for c in deviation_colors([0.0, 0.5, 1.0])]
    ['#0000ff', '#ffff00', '#ff0000']
    """
    from compas_pneuform import colors

    return colors.deviation_colors(values, vmax)


def to_rhino_mesh(mesh, vertexcolors=None):
    """A Rhino mesh for display (inside Rhino); the COMPAS mesh itself elsewhere."""
    if mesh is None:
        return None
    try:
        from compas_rhino.conversions import mesh_to_rhino
    except ImportError:
        return mesh
    # a copy: compas_rhino appends colours for the centres of n-gons to the list it is given
    colors = list(vertexcolors) if vertexcolors else None
    return mesh_to_rhino(mesh, vertexcolors=colors, disjoint=False)


def report_text(report):
    """A report dict as indented JSON text (for a Grasshopper panel)."""
    if report is None:
        return None
    import compas

    return compas.json_dumps(report, pretty=True)


# ==============================================================================
# messages
# ==============================================================================


def message(ghenv, text, level="Error"):
    """Show ``text`` on the component (``level``: Error, Warning, Remark)."""
    try:
        from Grasshopper.Kernel import GH_RuntimeMessageLevel

        level = getattr(GH_RuntimeMessageLevel, level)
    except ImportError:
        pass
    ghenv.Component.AddRuntimeMessage(level, text)


def _first_line(error):
    text = str(error).strip() or type(error).__name__
    line = text.splitlines()[0]
    from compas_pneuform.errors import PneuformError

    if isinstance(error, PneuformError) and not line.startswith(type(error).__name__):
        line = "{}: {}".format(type(error).__name__, line)
    return line


@contextlib.contextmanager
def guard(ghenv):
    """Run a component body; any error becomes one Error message on the component.

    Examples
    --------
    >>> class Component:
    ...     def AddRuntimeMessage(self, level, text):
    ...         print(level, text)
    >>> class Env:
    ...     Component = Component()
    >>> with guard(Env()):
    ...     raise ValueError("thickness must be > 0")
    Error thickness must be > 0
    """
    try:
        yield
    except Exception as error:
        message(ghenv, _first_line(error), "Error")


def ready(ghenv, **inputs):
    """False (with a Warning per missing input) if any of the given inputs is None."""
    missing = [name for name, value in inputs.items() if value is None]
    for name in missing:
        message(ghenv, "Input '{}' is missing".format(name), "Warning")
    return not missing


# ==============================================================================
# component bodies (one per folder in components/)
# ==============================================================================


def scene_component(target, supports=None, pressure=None, concrete_thickness=None, concrete_density=None,
                    E=None, nu=None, thickness=None, materials=None, membrane=None, settings=None, save=None):
    """Scene component: build the scene; write it as a scene JSON file when ``save`` is a path.

    Returns
    -------
    tuple
        ``(scene, saved)``: the Scene (or scene dict) and the path written (or None).
        The file runs headless: ``pneuform fit SAVED -o fit.json``.
    """
    import compas

    from compas_pneuform import io

    scene = make_scene(target=target, supports=supports, pressure=pressure, concrete_thickness=concrete_thickness,
                       concrete_density=concrete_density, E=E, nu=nu, thickness=thickness, materials=materials,
                       membrane=membrane, settings=settings)
    saved = None
    if save:
        saved = os.path.abspath(save)
        io.write_text_atomic(compas.json_dumps(scene, pretty=True), saved)
    return scene, saved


def fit_component(scene, python=None):
    """Fit component: ``(mesh, geometry, report, max_deviation, q)``; q per edge (N/m)."""
    result = call("fit", scene, python=python)
    mesh, report = result["mesh"], result["report"]
    q = [mesh.edge_attribute(edge, "q") for edge in mesh.edges()]
    return mesh, to_rhino_mesh(mesh), report_text(report), report.get("max_deviation"), q


def simulate_component(scene, python=None):
    """Simulate component: ``(mesh, geometry, report, converged)``."""
    result = call("simulate", scene, python=python)
    mesh, report = result["mesh"], result["report"]
    return mesh, to_rhino_mesh(mesh), report_text(report), report.get("converged")


def materialise_component(scene, python=None, ghenv=None, cancel=False):
    """Materialise component: ``(meshes, geometry, report, max_deviation, thickness, labels)``.

    With ``ghenv`` the pipeline runs as a job (:func:`compas_pneuform.interop.background.run_job`):
    all six are None while it runs or after ``cancel``; without, the call blocks until the result
    is there.

    ``meshes`` is the dict of result meshes by name (``grouped_inflated``, ``grouped_rest``, ...);
    ``geometry`` the inflated grouped membrane; ``max_deviation`` of the grouped design (m);
    ``thickness`` (m) and ``labels`` (material index, face attribute ``group``) per triangle.
    """
    if ghenv is None:
        result = call("materialise", scene, python=python)
    else:
        from compas_pneuform.interop.background import run_job  # background imports this module

        result = run_job(ghenv, "materialise", scene, cancel=cancel, python=python)
        if result is None:
            return (None,) * 6
    report, meshes = result["report"], result["meshes"]
    main = _main_mesh(meshes)
    grouped = report.get("grouped", {})
    thickness = labels = None
    if main is not None:
        thickness = _face_values(main, "thickness")
        labels = _face_values(main, "group")
    return meshes, to_rhino_mesh(main), report_text(report), grouped.get("max_deviation"), thickness, labels


def _main_mesh(meshes):
    for word in ("grouped", "inflated", "materialise", "membrane"):
        for name in sorted(meshes):
            if word in name:
                return meshes[name]
    return meshes[sorted(meshes)[-1]] if meshes else None


def _face_values(mesh, name):
    values = [mesh.face_attribute(face, name) for face in mesh.faces()]
    return None if any(v is None for v in values) else values


def group_component(values=None, materials=None, scene=None, python=None):
    """Group component: ``(labels, thickness, centres, report)``."""
    if isinstance(materials, float) and materials.is_integer():
        materials = int(materials)
    result = call("group", scene, values=list(values) if values else None, materials=materials, python=python)
    report = result["report"]
    return result["labels"], result["thickness"], report["centres"], report_text(report)


def deviation_component(mesh, target=None, vmax=None, python=None):
    """Deviation component: ``(geometry, colors, deviation, max_deviation)``.

    The deviation (m) is the mesh's vertex attribute ``deviation`` (written by Fit and the
    pipeline) or, when a target is given, the distance of each vertex to the target surface.
    """
    mesh = to_mesh(mesh, "mesh")
    if target is not None:
        values = call("deviation", mesh, to_mesh(target, "target"), python=python)["deviation"]
    else:
        values = [mesh.vertex_attribute(key, "deviation") for key in mesh.vertices()]
        if any(v is None for v in values):
            from compas_pneuform.errors import InputError

            raise InputError("mesh: no per-vertex 'deviation' attribute; connect a target to compute it")
    colors = deviation_colors(values, vmax)
    return to_rhino_mesh(mesh, vertexcolors=colors), colors, values, max(values) if values else None
