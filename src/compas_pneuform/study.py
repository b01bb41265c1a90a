"""What accuracy costs in time: sweep the settings of one scene and time every stage. SI units.

``pneuform study SCENE.json -o OUTDIR`` runs the whole pipeline (fit, materialise, group into k
materials) once per setting, changing **one setting at a time** from a baseline:

================  ==================================================================================
sweep             values
================  ==================================================================================
``resolution``    the target subdivided ``level`` = 1, 2 (3) times (compas ``Mesh.subdivided("quad")``)
``tolerance``     the relative tolerance ``tol`` of the fit and of the materialisation
``fit``           the fit optimiser: the default of :func:`~compas_pneuform.fit.fit_forcedensities`
                  (an adjoint Gauss-Newton method), ``lbfgsb`` (adjoint L-BFGS-B), ``gd`` (the paper's
                  gradient descent)
``materialise``   the materialisation optimiser: ``adjoint`` (L-BFGS-B) or ``ga`` (differential evolution)
``materials``     the number of membrane materials k = 1..6
``taut``          the weight ``taut_weight`` of the taut penalty (settings.materialise; 0: none): the
                  trade-off between the deviation and the wrinkled area (``wrinkled_area_ratio``
                  and ``slack_area_ratio`` of the grouped membrane, fractions of its area)
================  ==================================================================================

Every run is an independent task (:func:`run_one`, a picklable function of a plain dict), run in
a local process pool or on a Dask cluster; runs are deterministic (the genetic algorithm is
seeded), so both give identical numbers. Each run records the wall time of each stage (``fit``,
``materialise``, ``group``: the k-grouping and the re-optimisation of the group thicknesses) and
the deviation reached, max and mean over the free target vertices, relative to the span
(:func:`compas_pneuform.api.span`).

Deviations are measured against the **reference surface**: the scene's original (unsubdivided)
target, centroid-fan triangulated as in :mod:`compas_pneuform.materialise`, or an analytic
sphere when the study is given one (``reference={"sphere": [cx, cy, cz, R]}``; subdivided targets
are then projected onto it). ``surface_error`` is the discretisation error of the final (grouped,
inflated) membrane: the largest distance to the reference of its vertices, edge midpoints and
triangle centroids, relative to the span.

Subdivision keeps the supports: original vertices keep their flags; a new vertex on the boundary
(the midpoint of a boundary edge) is a support when both ends of its edge are
(``supports="boundary"`` scenes simply fix the whole new boundary).
"""

import inspect
import json
import os
import sys
from dataclasses import dataclass

import compas
import numpy as np
from tqdm.auto import tqdm

from . import io
from .discrete.arrays import mesh_arrays
from .discrete.surface import TargetSurface
from .errors import InputError
from .fit import fit_forcedensities
from .plotting import plot_study
from .scene import FormworkScene
from .study_io import COLUMNS  # noqa: F401 (study.COLUMNS)
from .study_io import read_csv  # noqa: F401 (study.read_csv)
from .study_io import refinement_rate
from .study_io import to_csv
from .study_io import to_markdown
from .study_pool import error_line
from .study_pool import run_local
from .workflow.compute import as_scene
from .workflow.compute import run_pipeline

__all__ = ["SWEEPS", "QUICK", "StudyResult", "plan", "run", "run_one", "run_study", "subdivide", "write_results", "COLUMNS"]

#: Swept settings and their values (the baseline value of each is the first of ``BASELINE``).
SWEEPS = {
    "resolution": ("level", [1, 2]),
    "tolerance": ("tol", [1e-2, 1e-4, 1e-6]),
    "fit": ("fit_method", ["lbfgsb", "gd"]),
    "materialise": ("materialise_method", ["ga"]),
    "materials": ("materials", [1, 2, 4, 5, 6]),
    "taut": ("taut_weight", [0.0, 30.0, 300.0, 3000.0]),
}

#: The baseline run (``materials`` None: the scene's own number of materials; ``fit_method``
#: None: the default of :func:`compas_pneuform.fit.fit_forcedensities`).
BASELINE = {"level": 0, "tol": 1e-9, "fit_method": None, "materialise_method": "adjoint", "materials": None,
            "fit_maxiter": 200, "materialise_maxiter": 150, "grouped_maxiter": 60, "ga_generations": 15,
            "ga_popsize": 8, "taut_weight": None}

#: Iteration limits of ``--quick`` (and a single subdivision level).
QUICK = {"fit_maxiter": 30, "materialise_maxiter": 20, "grouped_maxiter": 10, "ga_generations": 2, "ga_popsize": 4}

# ---------------------------------------------------------------------------------------------
# one run
# ---------------------------------------------------------------------------------------------


def subdivide(mesh, supports, level, sphere=None):
    """The mesh subdivided ``level`` times (quad scheme), with supports carried over.

    Parameters
    ----------
    mesh : :class:`compas.datastructures.Mesh`
    supports : {"mesh", "boundary"} or list of int
        The scene's ``supports``; a list of keys is extended with the new support vertices.
    level : int
    sphere : (4,) float, optional
        ``[cx, cy, cz, R]`` (m): project every new vertex radially onto this sphere.

    Returns
    -------
    mesh, supports
        Original vertex keys are kept.

    Examples
    --------
    >>> from compas.datastructures import Mesh
    >>> m = Mesh.from_vertices_and_faces([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], [[0, 1, 2, 3]])
    >>> fine, sup = subdivide(m, [0, 1], 1)
    >>> fine.number_of_faces(), sorted(sup)
    (4, [0, 1, 4])
    """
    listed = None if supports in ("mesh", "boundary") else {int(k) for k in supports}
    for _ in range(int(level)):
        old = set(mesh.vertices())
        is_sup = (lambda k: k in listed) if listed is not None else (lambda k: bool(mesh.vertex_attribute(k, "is_support")))
        coarse_boundary = {k for k in mesh.vertices_on_boundary()}
        flags = {k: is_sup(k) for k in old}
        mesh = mesh.subdivided("quad")
        for k in set(mesh.vertices_on_boundary()) - old:
            ends = [u for u in mesh.vertex_neighbors(k) if u in coarse_boundary]
            if len(ends) == 2 and all(flags[u] for u in ends):
                if listed is not None:
                    listed.add(k)
                else:
                    mesh.vertex_attribute(k, "is_support", True)
        if sphere is not None:
            c, r = np.asarray(sphere[:3], float), float(sphere[3])
            for k in set(mesh.vertices()) - old:
                p = np.asarray(mesh.vertex_coordinates(k)) - c
                mesh.vertex_attributes(k, "xyz", (c + r * p / np.linalg.norm(p)).tolist())
    return mesh, (supports if listed is None else sorted(listed))


class _Reference:
    """Distance to the reference surface: the original target (triangulated) or a sphere."""

    def __init__(self, scene, sphere):
        self.sphere = None if sphere is None else np.asarray(sphere, float)
        if self.sphere is None:
            _, V, _, faces = mesh_arrays(scene.target)
            self.surface = TargetSurface(V, faces)

    def distance(self, points):
        points = np.asarray(points, float)
        if self.sphere is not None:
            return np.abs(np.linalg.norm(points - self.sphere[:3], axis=1) - self.sphere[3])
        return self.surface.distance(points)

    def surface_error(self, vertices, triangles):
        """Max distance of the vertices, edge midpoints and centroids of a triangle mesh (m)."""
        a, b, c = (vertices[triangles[:, i]] for i in range(3))
        samples = np.vstack([vertices, (a + b) / 2, (b + c) / 2, (c + a) / 2, (a + b + c) / 3])
        return float(self.distance(samples).max())


def run_one(task):
    """Run the pipeline once with the settings of ``task`` (a plain, picklable dict).

    Parameters
    ----------
    task : dict
        ``scene`` (the scene as COMPAS JSON text, meshes inline), ``reference`` (None or
        ``{"sphere": [cx, cy, cz, R]}``), and the settings of :data:`BASELINE` (``level``, ``tol``,
        ``fit_method``, ``materialise_method``, ``materials``, iteration limits), plus ``run`` and
        ``sweep`` (labels, passed through). The stages are :func:`compas_pneuform.pipeline.stages`
        with the scene's ``settings["materialise"]``; ``materialise_maxiter`` limits both per-face
        stages (sum of squares and power mean).

    Returns
    -------
    dict
        One row of the study (keys :data:`COLUMNS`): times in s, deviations relative to the span.
    """
    sphere = (task.get("reference") or {}).get("sphere")
    scene0 = FormworkScene.from_dict(json.loads(task["scene"]))
    ref = _Reference(scene0, sphere)
    unit = scene0.length_scale  # the reference is in the scene's units, the pipeline's arrays in metres about scene.origin
    mesh, supports = subdivide(scene0.target, scene0.supports, task["level"], sphere)
    k = int(task["materials"] or scene0.materials)
    tol = float(task["tol"])
    settings = {s: dict(v) for s, v in scene0.settings.items()}
    # the study's tolerance drives the fit (a deviation stop would cap every level at the same accuracy)
    settings["fit"] = dict(settings.get("fit", {}), method=task["fit_method"], tol=tol, maxiter=int(task["fit_maxiter"]))
    settings["fit"].setdefault("deviation_tol", 0.0)
    scene = FormworkScene(target=mesh, supports=supports, effects=scene0.effects, material=scene0.material, materials=k,
                  settings=settings, units=scene0.units)
    ga = task["materialise_method"] == "ga"
    overrides = {
        "method": task["materialise_method"], "tol": tol, "popsize": int(task["ga_popsize"]),
        "maxiter": int(task["ga_generations"] if ga else task["materialise_maxiter"]),
        "norm_maxiter": int(task["materialise_maxiter"]), "grouped_maxiter": int(task["grouped_maxiter"])}
    if task.get("taut_weight") is not None:  # None: the scene's own (or the default) taut_weight
        overrides["taut_weight"] = float(task["taut_weight"])
    res = run_pipeline(scene, settings=overrides)
    fit_report, opt, grp, problem = res.fit.to_report(), res.materialise.result, res.grouped.result, res.problem
    keys, fixed, Xfit = res.fit.keys, res.fit.fixed, res.fit.fitted_vertices
    times = {"fit": res.fit.time_s, "materialise": res.materialise.time_s, "group": res.grouped.time_s}

    span = float(fit_report["span"])
    free = np.setdiff1d(np.arange(len(keys)), fixed)
    row = {c: task.get(c) for c in COLUMNS if c in task}
    row.update({"materials": k, "vertices": len(keys), "faces": len(res.fit.faces), "span_m": span,
                "fit_time_s": times["fit"], "materialise_time_s": times["materialise"], "group_time_s": times["group"],
                "total_time_s": sum(times.values())})
    for name, X in (("fit", Xfit), ("materialise", opt.vertices[: len(keys)]), ("grouped", grp.vertices[: len(keys)])):
        d = ref.distance((X[free] + scene.origin) / unit) * unit
        prefix = "" if name == "grouped" else name + "_"
        row[prefix + "max_deviation"] = float(d.max()) / span
        row[prefix + "mean_deviation"] = float(d.mean()) / span
        if name == "grouped":
            row["max_deviation_m"] = float(d.max())
    row["surface_error"] = ref.surface_error((np.asarray(grp.vertices) + scene.origin) / unit, problem.tri.triangles) * unit / span
    row.update({"fit_converged": bool(fit_report["converged"]), "materialise_converged": bool(opt.converged),
                "grouped_converged": bool(grp.converged), "taut_weight": float(res.settings.taut_weight)})
    field = (res.fields or {}).get("grouped")
    if field is not None:
        row.update({"wrinkled_area_ratio": field["wrinkled_area_ratio"], "slack_area_ratio": field["slack_area_ratio"]})
    return row


# ---------------------------------------------------------------------------------------------
# the study
# ---------------------------------------------------------------------------------------------


def plan(scene, *, sweeps=None, baseline=None, reference=None, quick=False, levels=None):
    """The tasks of a study: the baseline, then one task per swept value (one setting changed).

    Parameters
    ----------
    scene : :class:`~compas_pneuform.scene.FormworkScene` or str
    sweeps : dict, optional
        ``{name: (setting, values)}``; default :data:`SWEEPS` (``quick``: levels 1 only, fewer values).
    baseline : dict, optional
        Overrides of :data:`BASELINE`.
    reference : dict, optional
        ``{"sphere": [cx, cy, cz, R]}``: measure deviations against this sphere (m).
    quick : bool
        Use the iteration limits of :data:`QUICK`.
    levels : list of int, optional
        Subdivision levels of the ``resolution`` sweep (replaces its values).

    Returns
    -------
    list of dict
        Plain, picklable tasks for :func:`run_one`.

    Notes
    -----
    ``sweeps``, ``baseline`` and ``reference`` not given are read from the scene's
    ``settings["study"]`` (same keys), if it has them.
    """
    scene = as_scene(scene)
    own = scene.settings_for("study")
    unknown = sorted(set(own) - {"sweeps", "baseline", "reference"})
    if unknown:
        raise InputError("settings.study.{}: unknown setting (known: baseline, reference, sweeps)".format(unknown[0]))
    sweeps = own.get("sweeps") if sweeps is None else sweeps
    baseline = own.get("baseline") if baseline is None else baseline
    reference = own.get("reference") if reference is None else reference
    if reference is not None and (set(reference) != {"sphere"} or len(reference["sphere"]) != 4):
        raise InputError("study: reference must be {\"sphere\": [cx, cy, cz, R]} (m)")
    base = dict(BASELINE)
    if quick:
        base.update(QUICK)
    base.update(baseline or {})
    unknown = sorted(set(base) - set(BASELINE))
    if unknown:
        raise InputError("study: unknown setting {!r} (known: {})".format(unknown[0], ", ".join(BASELINE)))
    if base["materials"] is None:
        base["materials"] = int(scene.materials)
    if base["fit_method"] is None:
        base["fit_method"] = inspect.signature(fit_forcedensities).parameters["method"].default
    if sweeps is None:
        sweeps = dict(SWEEPS)
        if quick:
            sweeps.update(resolution=("level", [1]), tolerance=("tol", [1e-3]), materials=("materials", [1, 6]))
    if levels:
        sweeps = dict(sweeps, resolution=("level", [int(v) for v in levels]))
    text = compas.json_dumps(scene)
    common = {"scene": text, "reference": reference}
    tasks = [dict(common, **base, run=0, sweep="baseline")]
    for name, sweep in sweeps.items():
        if not (isinstance(sweep, (list, tuple)) and len(sweep) == 2 and isinstance(sweep[1], (list, tuple))):
            raise InputError("study: sweep {!r}: expected [setting, [values...]]".format(name))
        setting, values = sweep
        if setting not in BASELINE:
            raise InputError("study: sweep {!r}: unknown setting {!r}".format(name, setting))
        for value in values:
            if value == base[setting]:
                continue
            tasks.append(dict(common, **dict(base, **{setting: value}), run=len(tasks), sweep=name))
    return tasks


def _single_thread():
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(var, "1")


def failed_row(task, error, time_s):
    """The row of a run that failed: its settings, ``error`` (one line) and ``total_time_s`` (s until it failed)."""
    row = {c: task.get(c) for c in COLUMNS if c in task}
    row.update({"total_time_s": float(time_s), "error": error})
    return row


def run_study(tasks, *, scheduler=None, workers=None, progress=True, on_row=None, timeout=None):
    """Run tasks in parallel: a local process pool, or a Dask cluster.

    A run that fails (raises, crashes, or exceeds ``timeout``) is a row with its ``error`` filled
    (:func:`failed_row`) as soon as it ends; the other runs go on.

    Parameters
    ----------
    tasks : list of dict
        From :func:`plan`.
    scheduler : str or ``distributed.Client`` or ``distributed.LocalCluster``, optional
        A Dask scheduler address (``tcp://host:8786``), client or cluster; default a local pool of
        spawned processes (:func:`compas_pneuform.study_pool.run_local`).
    workers : int, optional
        Processes of the local pool (default: the number of CPUs).
    progress : bool
        Show a tqdm progress bar.
    on_row : callable, optional
        ``on_row(rows_done)`` after each finished run (the finished rows in task order).
    timeout : float, optional
        Time limit of each run of the local pool (s); default
        :data:`~compas_pneuform.study_pool.TIMEOUT_FACTOR` times the baseline's time, at least
        :data:`~compas_pneuform.study_pool.MIN_TIMEOUT` s. With Dask the runs are not bounded.

    Returns
    -------
    list of dict
        Rows in task order.
    """
    rows = [None] * len(tasks)
    bar = tqdm(total=len(tasks), desc="study", unit="run", disable=not progress)

    def done(i, row):
        rows[i] = row
        bar.update(1)
        if row.get("error"):
            bar.write("study: run {} ({}) failed: {}".format(row.get("run"), row.get("sweep"), row["error"]))
        if on_row is not None:
            on_row([r for r in rows if r is not None])

    if scheduler is None:
        _single_thread()  # inherited by the spawned workers: deterministic single-threaded BLAS
        run_local(run_one, tasks, workers=workers or os.cpu_count() or 1, timeout=timeout, failed_row=failed_row,
                  done=done)
    else:
        try:
            from distributed import Client, as_completed as dask_completed  # optional: the dask extra
        except ImportError:  # pragma: no cover
            raise InputError("study: --scheduler needs dask.distributed (pip install compas_pneuform[dask])") from None
        client = scheduler if isinstance(scheduler, Client) else Client(scheduler)
        try:
            futures = client.map(run_one, tasks, pure=False)
            index = {f.key: i for i, f in enumerate(futures)}
            for f in dask_completed(futures):
                i = index[f.key]
                try:
                    row = f.result()
                except Exception as e:  # the run failed on its worker: a row with the error
                    row = failed_row(tasks[i], error_line(e), float("nan"))
                done(i, row)
        finally:
            if client is not scheduler:
                client.close()
    bar.close()
    return rows


def write_results(rows, outdir, *, title="Study", inputs=()):
    """Write ``study.csv``, ``study.md`` and ``study.png`` into ``outdir`` (atomically).

    Returns
    -------
    dict
        The paths written and the plotted data (see :func:`compas_pneuform.plotting.plot_study`).
    """
    os.makedirs(outdir, exist_ok=True)
    paths = {name: os.path.join(outdir, "study." + name) for name in ("csv", "md", "png")}
    io.write_text_atomic(to_csv(rows), paths["csv"], inputs=inputs)
    io.write_text_atomic(to_markdown(rows, title=title), paths["md"], inputs=inputs)
    plotted = plot_study(rows, paths["png"], title=title, inputs=inputs, known=SWEEPS)
    return {"files": paths, "plotted": plotted}


@dataclass
class StudyResult:
    """The runs of a study (:func:`run`): one row per run (keys :data:`COLUMNS`; times s,
    deviations relative to the span)."""

    rows: list
    title: str = "Study"

    def to_report(self):
        """Plain JSON: the rows, and the observed order of convergence of the resolution sweep."""
        rates = {}
        for column in ("surface_error", "max_deviation", "fit_max_deviation"):
            levels, errors, order = refinement_rate(self.rows, column)
            rates[column] = {"levels": levels, "errors": errors, "order": order}
        return {"title": self.title, "runs": len(self.rows), "rows": self.rows, "refinement": rates}

    def meshes(self):
        """A study keeps no meshes (each run is a row)."""
        return {}

    def write(self, outdir, inputs=()):
        """``study.csv``, ``study.md`` and ``study.png`` into ``outdir`` (see :func:`write_results`)."""
        return write_results(self.rows, outdir, title=self.title, inputs=inputs)


def run(scene, outdir=None, *, workers=None, scheduler=None, progress=False, title="Study", **options):
    """Plan and run a study of ``scene`` (options of :func:`plan`); with ``outdir``, write its files.

    Returns
    -------
    StudyResult
    """
    scene = as_scene(scene)
    result = StudyResult(run_study(plan(scene, **options), scheduler=scheduler, workers=workers, progress=progress),
                         title=title)
    if outdir is not None:
        result.write(outdir, inputs=scene.sources)
    return result


def main(args):
    """The ``pneuform study`` handler (see :mod:`compas_pneuform.cli`); returns the exit code."""
    scene = FormworkScene.from_json(args.scene)
    outdir = os.fspath(args.output)
    for name in ("csv", "md", "png"):
        out = os.path.join(outdir, "study." + name)
        if os.path.exists(out) and any(io._same_file(out, src) for src in scene.sources):
            raise InputError("{}: refusing to overwrite an input file; choose another output folder".format(out))
    baseline = None
    if args.set:
        baseline = {}
        for item in args.set:
            key, sep, value = item.partition("=")
            if not sep:
                raise InputError("--set {}: expected KEY=VALUE".format(item))
            try:
                baseline[key.strip()] = json.loads(value)
            except ValueError:
                baseline[key.strip()] = value
    tasks = plan(scene, quick=args.quick, levels=args.levels, baseline=baseline)
    os.makedirs(outdir, exist_ok=True)
    partial = os.path.join(outdir, "study.csv")  # rewritten after every run: a long study can be followed
    rows = run_study(tasks, scheduler=args.scheduler, workers=args.workers, progress=True,
                     on_row=lambda done: io.write_text_atomic(to_csv(done), partial, inputs=scene.sources),
                     timeout=getattr(args, "run_timeout", None))
    title = os.path.splitext(os.path.basename(args.scene))[0].replace(".scene", "")
    written = write_results(rows, outdir, title=title, inputs=scene.sources)
    print("pneuform study: {} runs -> {}".format(len(rows), ", ".join(written["files"].values())))
    failed = [r for r in rows if r.get("error")]
    if failed:
        print("pneuform study: warning: {} of {} runs failed (their rows have the error column filled; see study.md)"
              .format(len(failed), len(rows)), file=sys.stderr)
    for column in ("surface_error", "max_deviation", "fit_max_deviation"):
        levels, errors, p = refinement_rate(rows, column)
        if len(levels) > 1:
            print("pneuform study: {} (% of span) by level {}: {}; observed order {:.2f}".format(
                column, [int(v) for v in levels], ", ".join("{:.4g}".format(100 * e) for e in errors), p))
    return 0
