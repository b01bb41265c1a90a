"""compas_pneuform through COMPAS RPC: the functions a Rhino/Grasshopper client calls.

The functions :func:`fit`, :func:`simulate`, :func:`materialise` and :func:`group` are meant for
``compas.rpc.Proxy("compas_pneuform.rpc")``: each takes a scene (a
:class:`~compas_pneuform.scene.FormworkScene`, its ``__data__``/COMPAS-JSON dict, a scene-file dict or the
path of a scene JSON file) and returns a dict of COMPAS meshes and the ``report`` of the matching
CLI command. Everything is JSON-able with :class:`compas.data.DataEncoder`. Units are SI
(m, N, Pa, kg/m^3). These calls keep no state between calls.

Long calls run as jobs so that neither the server nor the canvas blocks: :func:`job_start`
(``"materialise"``, ``"study"``, ``"fit"``, ``"simulate"``, ``"group"``) returns a job id at once,
:func:`job_status` its stage and fraction, :func:`job_result` the same value the direct call
returns, :func:`job_cancel` stops it (its worker process is terminated). The jobs are the state
of the serving process (:func:`compas_pneuform.interop.jobs.manager`).

:func:`start_server` / :func:`start_proxy` start the server the safe way (see
:class:`ServerProcess`). The numerics are imported inside the served functions only, so a client
whose Python cannot run them (Rhino) can still import this module and use the helpers.

Examples
--------
>>> import compas_pneuform.rpc as rpc
>>> rpc.ping()
'pong'
>>> rpc.group(values=[0.1, 0.11, 0.5, 0.52, 1.0], materials=2)["report"]["materials"]
2
"""

import os
import sys

from compas_pneuform.interop import jobs
# the server's process management, importable from here as before
from compas_pneuform.interop.server import BoundProxy  # noqa: F401
from compas_pneuform.interop.server import ServerProcess  # noqa: F401
from compas_pneuform.interop.server import _answers  # noqa: F401
from compas_pneuform.interop.server import _free_port  # noqa: F401
from compas_pneuform.interop.server import start_proxy  # noqa: F401
from compas_pneuform.interop.server import start_server  # noqa: F401

__all__ = [
    "SERVED",
    "ping",
    "version",
    "fit",
    "simulate",
    "materialise",
    "group",
    "deviation",
    "study",
    "job_start",
    "job_status",
    "job_result",
    "job_cancel",
    "ServerProcess",
    "BoundProxy",
    "start_server",
    "start_proxy",
]

#: Names of the functions the RPC server serves (``compas_pneuform.rpc.<name>``).
SERVED = ("ping", "version", "fit", "simulate", "materialise", "study", "group", "deviation",
          "job_start", "job_status", "job_result", "job_cancel")



# ==============================================================================
# served functions
# ==============================================================================


def ping():
    """Answer ``"pong"`` (a cheap liveness check).

    Returns
    -------
    str
    """
    return "pong"


def version():
    """Return the compas_pneuform version and the interpreter that serves it.

    Returns
    -------
    dict
        ``{"compas_pneuform", "compas", "python", "executable"}``.
    """
    import platform

    import compas

    from compas_pneuform import __version__

    return {"compas_pneuform": __version__, "compas": compas.__version__,
            "python": platform.python_version(), "executable": sys.executable}


def _as_scene(scene):
    """Coerce a Scene, a (COMPAS JSON or scene-file) dict or a scene-file path to a Scene."""
    from compas_pneuform.workflow.compute import as_scene

    return as_scene(scene)


def fit(scene, **options):
    """Fit force densities to the scene's target (``pneuform fit``).

    Parameters
    ----------
    scene : FormworkScene or dict or str
        Scene object, scene dict or path of a scene JSON file.
    **options
        Passed to :func:`compas_pneuform.api.fit` (e.g. ``progress``).

    Returns
    -------
    dict
        ``{"mesh": Mesh, "report": dict}``: the fitted network (per-edge q, force, length; per-vertex
        deviation and reactions) and the report of ``pneuform fit`` (deviations in m).
    """
    from compas_pneuform import api

    mesh, report = api.fit(_as_scene(scene), **options)
    return {"mesh": mesh, "report": report}


def simulate(scene, **options):
    """Inflate the scene's membrane with the FEM (``pneuform simulate``).

    Parameters
    ----------
    scene : FormworkScene or dict or str
    **options
        Passed to :func:`compas_pneuform.api.simulate`.

    Returns
    -------
    dict
        ``{"mesh": Mesh, "report": dict}``: the deformed membrane (same vertex keys, per-face
        stresses in Pa) and the report of ``pneuform simulate``.
    """
    from compas_pneuform import api

    mesh, report = api.simulate(_as_scene(scene), **options)
    return {"mesh": mesh, "report": report}


def materialise(scene, outdir=None, **options):
    """Run the whole pipeline fit -> materialise -> group (``pneuform run``).

    Parameters
    ----------
    scene : FormworkScene or dict or str
    outdir : str, optional
        Where the pipeline writes its files (report, meshes, .vtu, PNGs). Default: none (the
        results come straight from memory).
    **options
        Passed to :func:`compas_pneuform.pipeline.run`.

    Returns
    -------
    dict
        ``{"report": dict, "meshes": {name: Mesh}, "outdir": str or None}``: the pipeline's
        ``report.json`` (sections ``fit``, ``materialise``, ``grouped``) and its COMPAS meshes,
        keyed by file name without ``.json``.
    """
    from compas_pneuform import pipeline
    from compas_pneuform.workflow.export import write_pipeline

    result = pipeline.run(_as_scene(scene), **options)  # in memory; files only when outdir is given
    report = write_pipeline(result, outdir) if outdir else result.to_report()
    return {"report": report, "meshes": result.meshes(), "outdir": outdir}


def group(scene=None, *, values=None, materials=None, weights=None):
    """Group per-face thicknesses into a few materials (exact optimal 1-D grouping).

    Parameters
    ----------
    scene : FormworkScene or dict or str, optional
        Gives ``thickness`` (per face, m) and ``materials`` when ``values``/``materials`` are not given.
    values : sequence of float, optional
        The thicknesses to group (m, or relative to the standard membrane).
    materials : int, optional
        Number of groups k (default: the scene's ``materials``, else 3).
    weights : sequence of float, optional
        Weight of each value (e.g. face areas, m^2); default ones.

    Returns
    -------
    dict
        ``{"labels": list of int, "thickness": list of float (the group value of each face),
        "report": {"materials", "centres", "counts", "max_error", "cost"}}``.

    Examples
    --------
    >>> out = group(values=[1.0, 1.5, 3.5, 3.0], materials=2)
    >>> out["labels"], out["report"]["centres"]
    ([0, 0, 1, 1], [1.25, 3.25])
    """
    import numpy as np

    from compas_pneuform.errors import InputError
    from compas_pneuform.materialise import group_thickness

    if values is None or materials is None:
        if scene is None and values is None:
            raise InputError("group: give a scene with a per-face 'thickness' or values=")
        sc = _as_scene(scene) if scene is not None else None
        if values is None:
            values = sc.thickness
            if values is None:
                raise InputError("group: the scene has no per-face 'thickness' to group")
        if materials is None:
            materials = getattr(sc, "materials", None) or 3
    try:
        values = np.asarray(values, dtype=float).ravel()
    except (TypeError, ValueError):
        raise InputError("group: values must be a list of numbers") from None
    if isinstance(materials, bool) or not isinstance(materials, (int, np.integer)) or materials < 1:
        raise InputError("group: materials must be a positive integer, got {!r}".format(materials))
    result = group_thickness(values, int(materials), weights=weights)
    labels = np.asarray(result.labels, dtype=int)
    centres = np.asarray(result.centres, dtype=float)
    grouped = centres[labels]
    report = {
        "materials": int(len(centres)),
        "centres": centres.tolist(),
        "counts": np.bincount(labels, minlength=len(centres)).tolist(),
        "max_error": float(np.max(np.abs(grouped - values))) if len(values) else 0.0,
        "cost": float(result.cost),
    }
    return {"labels": labels.tolist(), "thickness": grouped.tolist(), "report": report}


def deviation(mesh, target):
    """Distance of every vertex of ``mesh`` to the surface of ``target`` (m).

    Parameters
    ----------
    mesh : Mesh or dict
        The result mesh (COMPAS mesh or its JSON data).
    target : Mesh or dict
        The target surface (:class:`compas_pneuform.discrete.surface.TargetSurface`: its centroid
        fan, the surface of every deviation the package reports).

    Returns
    -------
    dict
        ``{"deviation": list (one per vertex, in ``mesh.vertices()`` order), "report":
        {"max_deviation", "mean_deviation", "span", "max_deviation_ratio"}}`` in m; ``span`` is
        :func:`compas_pneuform.api.span` of the target's supports (``is_support``), or of all its
        vertices when it marks none.

    Examples
    --------
    >>> from compas.datastructures import Mesh
    >>> square = Mesh.from_vertices_and_faces([[0, 0, 0], [2, 0, 0], [2, 2, 0], [0, 2, 0]], [[0, 1, 2, 3]])
    >>> lifted = square.copy()
    >>> lifted.vertex_attribute(0, "z", 0.1)
    >>> deviation(lifted, square)["deviation"]
    [0.1, 0.0, 0.0, 0.0]
    """
    import numpy as np

    from compas_pneuform import io
    from compas_pneuform.discrete import deviation as surface_deviation
    from compas_pneuform.discrete import span as plan_span

    mesh = io.mesh_from_data(mesh, source="mesh")
    target = io.mesh_from_data(target, source="target")
    points = np.array([mesh.vertex_coordinates(key) for key in mesh.vertices()], dtype=float)
    tv, tf = target.to_vertices_and_faces()
    tv = np.asarray(tv, dtype=float)
    distance = surface_deviation(points, tv, tf)
    supports = [target.vertex_coordinates(k) for k in target.vertices() if target.vertex_attribute(k, "is_support")]
    span = plan_span(supports if len(supports) > 1 else tv)
    dmax = float(np.max(distance)) if len(distance) else 0.0
    report = {"max_deviation": dmax, "mean_deviation": float(np.mean(distance)) if len(distance) else 0.0,
              "span": span, "max_deviation_ratio": dmax / span if span > 0 else float("nan")}
    return {"deviation": distance.tolist(), "report": report}


def study(scene, outdir, *, quick=False, levels=None, baseline=None, workers=None, on_stage=None):
    """What accuracy costs in time (``pneuform study``): the sweeps of :mod:`compas_pneuform.study`.

    Parameters
    ----------
    scene : FormworkScene or dict or str
    outdir : str
        Folder for ``study.csv``, ``study.md`` and ``study.png`` (created if missing).
    quick : bool, optional
        Small iteration limits and fewer values (``--quick``).
    levels : list of int, optional
        Subdivision levels of the resolution sweep.
    baseline : dict, optional
        Baseline settings (``--set KEY=VALUE``; keys of :data:`compas_pneuform.study.BASELINE`).
    workers : int, optional
        Processes of the local pool (default: all CPUs).
    on_stage : callable, optional
        ``on_stage(stage, fraction)``: ``"runs"`` with the share of runs finished after each run,
        then ``"write"`` and ``"done"`` (1.0).

    Returns
    -------
    dict
        ``{"rows": list of dict (the CSV rows, times in s, deviations relative to the span unless
        ``_m``), "files": {kind: path}, "outdir": str}``.
    """
    from compas_pneuform import study as st

    scene = _as_scene(scene)
    tasks = st.plan(scene, quick=quick, levels=levels, baseline=baseline)
    notify = on_stage or (lambda stage, fraction: None)
    notify("runs", 0.0)
    rows = st.run_study(tasks, workers=workers, progress=False,
                        on_row=lambda done: notify("runs", len(done) / len(tasks)))
    notify("write", 1.0 - 1e-9)
    os.makedirs(os.fspath(outdir), exist_ok=True)
    written = st.write_results(rows, os.fspath(outdir), title="Study", inputs=scene.sources)
    notify("done", 1.0)
    return {"rows": rows, "files": written["files"], "outdir": os.fspath(outdir)}


# ==============================================================================
# jobs
# ==============================================================================


def job_start(function, *args, **kwargs):
    """Start ``function(*args, **kwargs)`` of this module as a background job.

    Parameters
    ----------
    function : str
        One of :data:`compas_pneuform.interop.jobs.JOBS` (``"materialise"``, ``"fit"``, ...).
    *args, **kwargs
        Its arguments, as for the direct call.

    Returns
    -------
    str
        The job id, for :func:`job_status`, :func:`job_result` and :func:`job_cancel`.
    """
    return jobs.manager().start(function, *args, **kwargs)


def job_status(job_id):
    """State (``running``, ``done``, ``failed``, ``cancelled``), stage and fraction of a job.

    Returns
    -------
    dict
        See :meth:`compas_pneuform.interop.jobs.JobManager.status`.
    """
    return jobs.manager().status(job_id)


def job_result(job_id):
    """The finished job's return value (as the direct call's); the job is forgotten afterwards.

    Raises
    ------
    compas_pneuform.interop.jobs.JobError
        Still running, failed (its error in one line) or cancelled.
    """
    return jobs.manager().result(job_id)


def job_cancel(job_id):
    """Stop a job (its worker process is terminated) and return its status."""
    return jobs.manager().cancel(job_id)


# ==============================================================================
# compas' stock service: user errors as one line
# ==============================================================================


def _served_by_compas_service():
    """True in a process started as ``python -m compas.rpc.services.<name>`` (``Proxy`` without ``service=``)."""
    spec = getattr(sys.modules.get("__main__"), "__spec__", None)
    return getattr(spec, "name", "").startswith("compas.rpc.services.")


def _one_line_errors(function):
    """Make ``function`` send a user error as one line through compas' stock dispatcher.

    compas' dispatcher sends ``traceback.format_exc()``; for a
    :class:`~compas_pneuform.errors.PneuformError` or :class:`~compas_pneuform.interop.jobs.JobError`
    the wrapper sets ``sys.tracebacklimit = 0`` and drops the exception's context, so that text
    is the one line ``"compas_pneuform.errors.SceneError: ..."``. The limit is lifted again when
    any served function is entered, so other failures keep their traceback.
    """
    import functools

    @functools.wraps(function)
    def served(*args, **kwargs):
        from compas_pneuform.errors import PneuformError

        if getattr(sys, "tracebacklimit", None) == 0 and _one_line_errors.limited:
            del sys.tracebacklimit
        _one_line_errors.limited = False
        try:
            return function(*args, **kwargs)
        except (PneuformError, jobs.JobError) as error:
            error.__cause__ = None
            error.__suppress_context__ = True
            if getattr(sys, "tracebacklimit", None) is None:
                sys.tracebacklimit = 0
                _one_line_errors.limited = True
            raise

    return served


_one_line_errors.limited = False

if _served_by_compas_service():
    for _name in SERVED:
        globals()[_name] = _one_line_errors(globals()[_name])
