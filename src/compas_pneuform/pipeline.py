"""The whole pipeline: fit -> materialise -> group, written into one folder. SI units.

``pneuform run SCENE.json -o OUTDIR`` (and :func:`run`) writes, all atomically:

==============================  =================================================================
``report.json``                 sections ``fit``, ``materialise``, ``grouped`` (see :func:`run`)
``fit.json``                    fitted network (COMPAS mesh: q, force, length per edge)
``materialise_rest.json``       rest (cutting) membrane, per-triangle thickness (COMPAS mesh)
``materialise_inflated.json``   inflated membrane with per-vertex deviation (COMPAS mesh)
``grouped_rest.json``           rest membrane of k materials (face attribute ``group``)
``grouped_inflated.json``       its inflated state with per-vertex deviation
``grouped.vtu``                 inflated grouped membrane for ParaView: thickness and group per
                                cell, deviation and displacement per point
``cables.json``                 the cable-net alternative: unstressed length per cable
``fig_forcedensities.png``      the paper's figures 3-6: fitted force densities and reactions,
``fig_thickness.png``           optimised thickness, grouped thickness,
``fig_grouped.png``             deviation of the grouped membrane from the target
``fig_deviation.png``
==============================  =================================================================

Scene settings (``settings["materialise"]``, all optional, defaults in :data:`DEFAULTS`):
``bounds`` ([0.12, 1.2], relative thickness), ``smoothing`` (w of eq 18), ``rest`` ("free":
rest vertices optimised too, or "scaled": the paper's target scaled by r), ``rest_smoothing``,
``method`` ("adjoint" | "ga"), ``maxiter``, ``grouped_maxiter``, ``percentile`` (of the initial
thickness mapping), ``objective`` ("surface" | "vertex"), ``optimise_pressure`` (bool),
``pressure_bounds`` (relative to the scene's pressure), ``strain_bounds`` (of c = 1/r - 1),
``deviation_tol`` (stop once the max deviation is below this fraction of the span), ``tol``
(relative objective tolerance), ``norm`` (exponent P of the power-mean objective of the later
per-face stages and of the grouped stage; 2 = eq 18's sum of squares throughout), ``norm_maxiter``
(iterations of each power-mean per-face stage; 0 skips them), ``norm_continuation`` (climb the
exponent 4, 8, ..., P instead of jumping to P; see :func:`stages`), ``split_collapsed`` (re-split
two groups that end on the same thickness), ``concrete`` ("dead": the concrete's
weight as fixed nodal forces from the target area, or "current": per current area, see
:class:`~compas_pneuform.fem.materialise.MaterialiseProblem`), ``popsize`` (genetic algorithm) and
``cable_EA`` (N).
The standard membrane is ``material`` {"E", "nu", "thickness"} (defaults
:data:`compas_pneuform.fem.materialise.STANDARD_MEMBRANE`); the number of materials is the
scene's ``materials`` (default 3).
"""

import os
import tempfile
import time

import numpy as np
from compas.datastructures import Mesh

from . import io
from .errors import PneuformError
from .errors import SceneError
from .fem import materialise as mt
from .fem.cables import cable_net
from .fem.grouping import group_thickness
from .fem.grouping import split_collapsed

__all__ = ["run", "stages", "DEFAULTS", "STAGES"]

#: The stages :func:`run` reports to its ``on_stage`` callback, in order (``stages`` reports the
#: first four); the fraction passed with a stage is the share of stages already finished.
STAGES = ("fit", "initial", "materialise", "group", "export")


def _notify(on_stage, stage):
    if on_stage is not None:
        on_stage(stage, STAGES.index(stage) / len(STAGES))

#: Defaults of ``settings["materialise"]``.
DEFAULTS = {
    "bounds": (0.12, 1.2),
    "smoothing": 1e-3,
    "rest": "free",
    "rest_smoothing": 1e-2,
    "rest_bound": 3.0,
    "method": "adjoint",
    "maxiter": 300,
    "grouped_maxiter": 100,
    "norm": 16.0,
    "norm_maxiter": 100,
    "popsize": 10,
    "split_collapsed": True,
    "norm_continuation": True,
    "percentile": 95.0,
    "objective": "surface",
    "concrete": "dead",
    "optimise_pressure": True,
    "pressure_bounds": (0.25, 4.0),
    "strain_bounds": (0.002, 0.25),
    "cable_EA": 1.0e6,
    "tol": 1e-9,
    "deviation_tol": 2e-4,
}


def _settings(scene, overrides=None):
    s = dict(DEFAULTS)
    given = dict(scene.settings_for("materialise"), **(overrides or {}))
    unknown = sorted(set(given) - set(DEFAULTS))
    if unknown:
        raise SceneError("settings.materialise.{}: unknown setting (known: {})".format(unknown[0], ", ".join(sorted(DEFAULTS))))
    s.update(given)
    lo, hi = s["bounds"]
    if not 0 < lo < hi:
        raise SceneError("settings.materialise.bounds: expected 0 < lower < upper, got {}".format(s["bounds"]))
    if s["rest"] not in ("free", "scaled"):
        raise SceneError("settings.materialise.rest: expected 'free' or 'scaled', got {!r}".format(s["rest"]))
    if s["method"] not in ("adjoint", "ga"):
        raise SceneError("settings.materialise.method: expected 'adjoint' or 'ga', got {!r}".format(s["method"]))
    return s


def _material(scene):
    m = dict(mt.STANDARD_MEMBRANE)
    m.update(scene.material or {})
    return m


def _section(res, span, init=None):
    ratio = res.max_deviation / span if span > 0 else None
    out = {
        "converged": bool(res.converged),
        "max_deviation": res.max_deviation,
        "mean_deviation": float(np.mean(res.deviation)),
        "span": span,
        "max_deviation_ratio": ratio,
        "thickness_min": float(res.relative_thickness.min()),
        "thickness_max": float(res.relative_thickness.max()),
        "pressure": res.pressure,
        "r": res.r,
        "strain": res.strain,
        "objective": res.objective,
        "iterations": res.iterations,
        "evaluations": res.nfev,
        "method": res.method,
        "rest": "free" if res.rest_offset is not None else "scaled",
        "rest_offset_max": float(np.linalg.norm(res.rest_offset, axis=1).max()) if res.rest_offset is not None else 0.0,
        "message": res.message,
        "time_s": res.time_s,
    }
    return out


def _membrane_mesh(problem, positions, res, keys, deviation=None):
    """COMPAS mesh of the FEM triangles at ``positions``, with thickness per face."""
    mesh = Mesh()
    tri = problem.tri
    fixed = set(problem.fixed.tolist())
    for i, p in enumerate(positions):
        attr = {"is_support": i in fixed, "target_key": keys[i] if i < tri.n_target else None}
        if i in fixed:
            attr["anchor"] = problem.target[i].tolist()  # where the support holds this vertex (m)
        if problem.point_loads is not None:
            attr["concrete_load"] = problem.point_loads[i].tolist()  # dead concrete weight on this vertex (N)
        if deviation is not None:
            attr["deviation"] = float(deviation[i])
        mesh.add_vertex(key=i, x=float(p[0]), y=float(p[1]), z=float(p[2]), **attr)
    for t, (a, b, c) in enumerate(tri.triangles):
        f = int(tri.face[t])
        attr = {"source_face": f, "thickness": float(res.thickness[f]), "relative_thickness": float(res.relative_thickness[f])}
        if res.labels is not None:
            attr["group"] = int(res.labels[f])
        mesh.add_face([int(a), int(b), int(c)], fkey=t, **attr)
    mesh.attributes.update({"r": res.r, "pressure": res.pressure, "concrete": problem.concrete,
                            "area_load": problem.area_load, "units": "SI (m, N, Pa)"})
    return mesh


def _write_vtu(path, problem, res, deviation_all):
    import meshio

    tri = problem.tri
    cells = [("triangle", tri.triangles.astype(np.int64))]
    cell_data = {
        "thickness": [res.relative_thickness[tri.face]],
        "thickness_m": [res.thickness[tri.face]],
        "source_face": [tri.face.astype(np.int64)],
    }
    if res.labels is not None:
        cell_data["group"] = [res.labels[tri.face].astype(np.int64)]
    m = meshio.Mesh(
        res.vertices, cells,
        point_data={"deviation": deviation_all, "displacement": res.vertices - res.rest_vertices},
        cell_data=cell_data,
    )
    folder = os.path.dirname(os.path.abspath(path))
    os.makedirs(folder, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=folder, prefix="." + os.path.basename(path) + ".", suffix=".vtu")
    os.close(fd)
    try:
        meshio.write(tmp, m, file_format="vtu")
        with open(tmp, "rb") as f:
            data = f.read()
    finally:
        os.unlink(tmp)
    io.write_bytes_atomic(data, path)


def _grouped_stage(problem, labels, g0, strain0, pressure0, offset0, *, free_rest, gkw, say):
    """One grouped optimisation. With the free rest shape, when the start has no equilibrium or the
    optimiser stalls there (max deviation not 1 % below the start's: every trial step leaves the
    equilibrium branch), the paper's scaled rest shape is optimised first and the rest shape freed
    again from that grouped equilibrium (zero offset); the better result is returned."""
    free = None
    if free_rest:
        try:
            start = problem.evaluate(np.asarray(g0, float)[labels], strain0, pressure0, offset=offset0, gradient=False)
            free = mt.optimise_grouped(problem, labels, group_thickness0=g0, strain0=strain0, pressure0=pressure0,
                                       free_rest=True, offset0=offset0, **gkw)
            if free.max_deviation < 0.99 * float(problem.surface_deviation(start.vertices).max()):
                return free
            say("grouped stage with the free rest shape stalled at its start; trying from the scaled rest shape")
        except PneuformError:
            say("grouped stage with the free rest shape found no start equilibrium; starting from the scaled rest shape")
    try:
        scaled = mt.optimise_grouped(problem, labels, group_thickness0=g0, strain0=strain0, pressure0=pressure0,
                                     free_rest=False, **gkw)
    except PneuformError:
        if free is None:
            raise
        return free
    best = scaled
    if free_rest:
        try:
            freed = mt.optimise_grouped(problem, labels, group_thickness0=scaled.group_thickness, strain0=scaled.strain,
                                        pressure0=scaled.pressure, free_rest=True, **gkw)
            best = freed if freed.max_deviation < scaled.max_deviation else scaled
        except PneuformError:
            pass
    return free if free is not None and free.max_deviation <= best.max_deviation else best


def _ladder(exponents, stage, start, say, name):
    """Continuation in the exponent P of the objective: ``stage(result, P)`` for each P in turn,
    each started from the last result kept; a result is kept only while it lowers the max
    deviation (by more than 0.1 %), the first that does not (or finds no equilibrium) ends the
    ladder. Returns the last result kept and the exponents kept."""
    kept = []
    for P in exponents:
        try:
            res = stage(start, P)
        except PneuformError:
            if start is None:
                raise
            break
        say("{} (P = {:g}): max deviation {:.4g} m in {:.1f} s".format(name, P, res.max_deviation, res.time_s))
        if start is not None and not res.max_deviation < (1.0 - 1e-3) * start.max_deviation:
            break
        start = res
        kept.append(float(P))
    return start, kept


def stages(scene, *, settings=None, progress=False, on_stage=None):
    """The stage sequence fit -> initial -> optimise -> group, without any file.

    Used by :func:`run` (which writes the results) and by :func:`compas_pneuform.study.run_one`.

    1. **fit** of the force densities (:func:`compas_pneuform.api.fit`);
    2. **initial** materialisation, eqs 15-17;
    3. **optimise** per face (eq 18's sum of squares, ``method``); then, with ``norm`` P > 2 and
       ``norm_maxiter`` > 0 (adjoint only), the same per-face optimisation of the power-mean
       objective ``n M_P(d / h)^2``, a smooth approximation of the squared *max* deviation (the
       acceptance metric). With ``norm_continuation`` the exponent climbs 4, 8, ..., P, each
       stage started from the last; a stage is kept only while it lowers the max deviation;
    4. **group**: the exact 1-D k-partition of the per-face thickness, then the k group
       thicknesses, r and p (and the free rest shape) re-optimised with the assignment fixed,
       at P directly and, with ``norm_continuation``, also along the ladder of exponents from 2
       (each rung kept while it lowers the max deviation); the better of the two is kept.
       When two groups end on the same thickness (within 0.01 t0; ``split_collapsed``) they are
       merged, the most heterogeneous other group is split in two
       (:func:`compas_pneuform.fem.grouping.split_collapsed`) and the grouped stage repeated at
       P; the new assignment is kept only if its objective is lower.

    Parameters
    ----------
    scene : :class:`~compas_pneuform.scene.Scene` or str
    settings : dict, optional
        Overrides of the scene's ``settings["materialise"]`` (keys of :data:`DEFAULTS`).
    progress : bool
        Show the fit's progress bar and one line per stage.
    on_stage : callable, optional
        ``on_stage(stage, fraction)`` when a stage of :data:`STAGES` begins (``fraction`` in [0, 1):
        the share of stages finished); an exception it raises stops the run.

    Returns
    -------
    dict
        ``scene``, ``settings``, ``material``, ``fitted`` (mesh), ``fit_report``, ``span`` (m),
        ``keys``, ``V``, ``faces``, ``edges``, ``forces`` (N), ``lengths`` (m), ``q``, ``fixed``,
        ``Xfit``, ``reactions`` (N), ``init`` (:class:`~compas_pneuform.fem.materialise.InitialMaterialisation`),
        ``initial`` (its report), ``problem``, ``opt_sq`` (the sum-of-squares stage), ``opt`` (the
        last per-face stage) and ``grp``
        (:class:`~compas_pneuform.fem.materialise.MaterialiseResult`), ``d_before`` (m, the grouped
        membrane at the ungrouped r, p before any re-optimisation; None without equilibrium),
        ``split`` (None, or the record of the re-split of collapsed groups), ``norms`` (the
        exponents kept, per stage) and ``times`` (s per stage: fit, materialise, group).
    """
    from . import api

    scene = api._as_scene(scene)
    settings = _settings(scene, settings)
    material = _material(scene)

    def say(msg):
        if progress:
            print("pneuform run: " + msg, flush=True)

    t0 = time.perf_counter()
    _notify(on_stage, "fit")
    fitted, fit_report = api.fit(scene, progress=progress)
    t1 = time.perf_counter()
    span = float(fit_report["span"])
    say("fit: max deviation {:.4g} m ({:.3%} of span)".format(fit_report["max_deviation"], fit_report["max_deviation_ratio"] or 0))
    keys, V, _, faces = api.mesh_arrays(scene.target)
    fkeys, _, fedges, _ = api.mesh_arrays(fitted)
    assert fkeys == keys
    attr = lambda name: np.array([fitted.edge_attribute((keys[u], keys[v]), name) for u, v in fedges], dtype=float)  # noqa: E731
    forces, lengths, qs = attr("force"), attr("length"), attr("q")
    fixed = np.array([i for i, k in enumerate(keys) if fitted.vertex_attribute(k, "is_support")], dtype=int)
    Xfit = np.array([fitted.vertex_coordinates(k) for k in keys])
    R = np.array([[fitted.vertex_attribute(k, a) for a in ("rx", "ry", "rz")] for k in keys])

    # -- initial materialisation (eqs 15-17) ----------------------------------------------
    _notify(on_stage, "initial")
    bounds = tuple(map(float, settings["bounds"]))
    init = mt.initial_materialisation(forces, target_vertices=V, faces=faces, edges=fedges, fixed=fixed,
                                      E=material["E"], thickness=material["thickness"], bounds=bounds,
                                      percentile=settings["percentile"], network_vertices=Xfit,
                                      strain_bounds=tuple(map(float, settings["strain_bounds"])))
    problem = mt.MaterialiseProblem(
        target_vertices=V, faces=faces, fixed=fixed, E=material["E"], nu=material["nu"],
        thickness=material["thickness"], area_load=scene.area_load, concrete=settings["concrete"],
        membrane_density=scene.membrane_density, smoothing=settings["smoothing"],
        rest_smoothing=settings["rest_smoothing"], objective=settings["objective"],
    )
    ga = settings["method"] == "ga"
    free_rest = settings["rest"] == "free" and not ga
    norm = float(settings["norm"])
    pressure_bounds = tuple(float(b) * scene.pressure for b in settings["pressure_bounds"])
    bkw = {"strain_bounds": tuple(map(float, settings["strain_bounds"])),
           "deviation_tol": float(settings["deviation_tol"]) * span,
           # one bound of the rest offsets (m) for every stage, from the initial strain
           "rest_limit": float(settings["rest_bound"]) * init.strain * problem.h,
           "pressure_bounds": pressure_bounds if scene.pressure else None,
           "bounds": bounds, "optimise_pressure": settings["optimise_pressure"], "tol": settings["tol"]}
    ev0 = problem.evaluate(init.relative_thickness, init.strain, scene.pressure, gradient=False)
    d0 = problem.surface_deviation(ev0.vertices)
    initial = {"r": init.r, "strain": init.strain, "pressure": scene.pressure,
               "thickness_min": float(init.relative_thickness.min()),
               "thickness_max": float(init.relative_thickness.max()),
               "max_deviation": float(d0.max()), "max_deviation_ratio": float(d0.max()) / span if span > 0 else None}
    say("initial materialisation: r = {:.5f}, max deviation {:.4g} m".format(init.r, d0.max()))

    # -- optimisation (eq 18), then its max-deviation (power mean) version --------------------
    _notify(on_stage, "materialise")
    opt = mt.optimise(problem, thickness0=init.relative_thickness, strain0=init.strain, pressure0=scene.pressure,
                      method=settings["method"], maxiter=settings["maxiter"], free_rest=free_rest,
                      popsize=settings["popsize"], **bkw)
    say("materialise ({}): max deviation {:.4g} m in {:.1f} s".format(opt.method, opt.max_deviation, opt.time_s))
    opt_sq = opt
    ladder = [P for P in 2.0 ** np.arange(1, 8) if P < norm] + [norm] if settings["norm_continuation"] else [norm]

    def per_face(res, P):
        return mt.optimise(problem, thickness0=res.relative_thickness, strain0=res.strain, pressure0=res.pressure,
                           maxiter=int(settings["norm_maxiter"]), free_rest=free_rest, offset0=res.rest_offset,
                           norm=P, **bkw)

    if norm != 2.0 and int(settings["norm_maxiter"]) > 0 and not ga:
        opt, opt_norms = _ladder([P for P in ladder if P > 2.0], per_face, opt, say, "materialise")
    else:
        opt_norms = [2.0]
    t2 = time.perf_counter()

    # -- grouping into k materials -----------------------------------------------------------
    _notify(on_stage, "group")
    k = int(scene.materials)
    grouping = group_thickness(opt.relative_thickness, k, weights=problem.area)
    try:
        before = problem.evaluate(grouping.centres[grouping.labels], opt.strain, opt.pressure, offset=opt.rest_offset,
                                  gradient=False)
        d_before = float(problem.surface_deviation(before.vertices).max())
    except PneuformError:  # the grouped membrane at the ungrouped r, p has no equilibrium
        d_before = None
    gkw = dict(maxiter=settings["grouped_maxiter"], norm=norm, **bkw)

    def grouped(res, P):
        if res is None:
            args = (grouping.labels, grouping.centres, opt.strain, opt.pressure, opt.rest_offset, free_rest)
        else:
            args = (res.labels, res.group_thickness, res.strain, res.pressure, res.rest_offset, res.rest_offset is not None)
        return _grouped_stage(problem, *args[:5], free_rest=args[5], gkw=dict(gkw, norm=P), say=say)

    name = "grouped ({} materials)".format(len(grouping.centres))
    try:
        grp, grp_norms = grouped(None, norm), [norm]
        say("{} (P = {:g}): max deviation {:.4g} m in {:.1f} s".format(name, norm, grp.max_deviation, grp.time_s))
    except PneuformError:
        if len(ladder) == 1:
            raise
        grp, grp_norms = None, []
    if len(ladder) > 1:  # the ladder from P = 2 as well: the better of the two by max deviation
        try:
            climbed, kept = _ladder(ladder, grouped, None, say, name + " ladder")
        except PneuformError:
            if grp is None:
                raise
            climbed = None
        if climbed is not None and (grp is None or climbed.max_deviation < grp.max_deviation):
            grp, grp_norms = climbed, kept
    split = None
    repair = split_collapsed(grp.labels, grp.group_thickness, opt.relative_thickness, weights=problem.area, tol=0.01) \
        if settings["split_collapsed"] else None
    if repair is not None:
        try:
            cand = _grouped_stage(problem, repair[0], repair[1], grp.strain, grp.pressure, grp.rest_offset,
                                  free_rest=grp.rest_offset is not None, gkw=gkw, say=say)
        except PneuformError:
            cand = None
        split = {"group_thickness_before": [float(x) for x in grp.group_thickness],
                 "max_deviation_before": grp.max_deviation, "objective_before": grp.objective,
                 "max_deviation": None if cand is None else cand.max_deviation,
                 "objective": None if cand is None else cand.objective,
                 "accepted": bool(cand is not None and cand.objective < grp.objective)}
        say("collapsed groups {} re-split: max deviation {} m ({})".format(
            split["group_thickness_before"], "none" if cand is None else "{:.4g}".format(cand.max_deviation),
            "kept" if split["accepted"] else "rejected"))
        if split["accepted"]:
            grp = cand

    t3 = time.perf_counter()
    return {"scene": scene, "settings": settings, "material": material, "fitted": fitted, "fit_report": fit_report,
            "span": span, "keys": keys, "V": V, "faces": faces, "edges": fedges, "forces": forces,
            "lengths": lengths, "q": qs, "fixed": fixed, "Xfit": Xfit, "reactions": R, "init": init,
            "initial": initial, "problem": problem, "opt": opt, "opt_sq": opt_sq, "grp": grp, "d_before": d_before, "split": split,
            "norms": {"materialise": opt_norms, "grouped": grp_norms},
            "times": {"fit": t1 - t0, "materialise": t2 - t1, "group": t3 - t2}}


def run(scene, outdir, *, progress=False, method=None, on_stage=None):
    """Fit, materialise and group a scene; write every result into ``outdir``.

    Parameters
    ----------
    scene : :class:`~compas_pneuform.scene.Scene` or str
        The scene (or its file). ``materials`` gives the number of materials k.
    outdir : str
        Output folder (created if missing). Files listed in the module docstring.
    progress : bool
        Show the fit's progress bar and one line per materialisation stage.
    method : {"adjoint", "ga"}, optional
        Overrides ``settings["materialise"]["method"]``.
    on_stage : callable, optional
        ``on_stage(stage, fraction)`` as each stage of :data:`STAGES` begins, then
        ``on_stage("done", 1.0)`` (see :func:`stages`).

    Returns
    -------
    dict
        The report written to ``report.json``: ``fit`` (the fit's report), ``materialise`` and
        ``grouped``, each with ``converged``, ``max_deviation`` (m), ``span`` (m),
        ``max_deviation_ratio``; ``materialise`` and ``grouped`` also ``thickness_min``,
        ``thickness_max`` (relative to the standard membrane), ``pressure`` (Pa), ``r`` (rest
        scale); ``grouped`` also ``materials``, ``group_thickness`` (relative),
        ``max_deviation_before_reoptimisation``;
        plus ``initial`` (eqs 15-17), ``cables``, ``material``, ``files`` and ``time_s``.
    """
    start = time.perf_counter()
    st = stages(scene, settings=None if method is None else {"method": method}, progress=progress, on_stage=on_stage)
    _notify(on_stage, "export")
    scene, settings, material, problem = st["scene"], st["settings"], st["material"], st["problem"]
    opt, grp, span, keys = st["opt"], st["grp"], st["span"], st["keys"]
    fedges, forces, fixed, Xfit, faces = st["edges"], st["forces"], st["fixed"], st["Xfit"], st["faces"]
    bounds = tuple(map(float, settings["bounds"]))
    outdir = os.fspath(outdir)

    # -- outputs ------------------------------------------------------------------------------
    os.makedirs(outdir, exist_ok=True)
    inputs = list(scene.sources)
    P = lambda name: os.path.join(outdir, name)  # noqa: E731
    files = {}

    def out(name, obj):
        io.write_json_atomic(obj, P(name), inputs=inputs)
        files[name.rsplit(".", 1)[0]] = name

    out("fit.json", st["fitted"])
    for tag, res in (("materialise", opt), ("grouped", grp)):
        d_all = problem.distance_all(res.vertices)
        out(tag + "_rest.json", _membrane_mesh(problem, res.rest_vertices, res, keys))
        out(tag + "_inflated.json", _membrane_mesh(problem, res.vertices, res, keys, deviation=d_all))
    _write_vtu(P("grouped.vtu"), problem, grp, problem.distance_all(grp.vertices))
    files["vtu"] = "grouped.vtu"
    cables = cable_net(edges=fedges, forces=forces, lengths=st["lengths"], EA=float(settings["cable_EA"]))
    out("cables.json", cables.to_data(keys))

    from . import plotting

    tri_faces = faces  # plot the original faces at the target vertices' positions
    plotting.plot_forcedensities(P("fig_forcedensities.png"), vertices=Xfit, edges=fedges, forcedensities=st["q"],
                                 fixed=fixed, reactions=st["reactions"])
    plotting.plot_thickness(P("fig_thickness.png"), vertices=opt.vertices[: len(keys)], faces=tri_faces,
                            thickness=opt.relative_thickness, bounds=bounds)
    plotting.plot_thickness(P("fig_grouped.png"), vertices=grp.vertices[: len(keys)], faces=tri_faces,
                            thickness=grp.relative_thickness, bounds=bounds,
                            title="Grouped thickness ({} materials)".format(len(grp.group_thickness)))
    plotting.plot_deviation(P("fig_deviation.png"), vertices=grp.vertices[: len(keys)], faces=tri_faces,
                            deviation=grp.deviation, span=span)
    for name in ("forcedensities", "thickness", "grouped", "deviation"):
        files["fig_" + name] = "fig_{}.png".format(name)

    k = len(grp.group_thickness)
    d_before = st["d_before"]
    grouped = _section(grp, span)
    grouped.update({
        "materials": int(k),
        "group_thickness": [float(g) for g in grp.group_thickness],
        "group_thickness_m": [float(g) * material["thickness"] for g in grp.group_thickness],
        "group_area": [float(problem.area[grp.labels == j].sum()) for j in range(k)],
        "max_deviation_before_reoptimisation": d_before,
        "max_deviation_ratio_before_reoptimisation": d_before / span if (span > 0 and d_before is not None) else None,
        "split_collapsed": st["split"],
    })
    materialise = _section(opt, span)
    sq = st["opt_sq"]
    materialise.update({"time_s": st["times"]["materialise"], "norm_stages": st["norms"]["materialise"],
                        "sum_of_squares": {"max_deviation": sq.max_deviation, "max_deviation_ratio": sq.max_deviation / span if span > 0 else None,
                                           "iterations": sq.iterations, "converged": bool(sq.converged),
                                           "time_s": sq.time_s}})
    grouped["time_s"] = st["times"]["group"]
    grouped["norm_stages"] = st["norms"]["grouped"]
    report = {
        "fit": st["fit_report"],
        "initial": st["initial"],
        "materialise": materialise,
        "grouped": grouped,
        "cables": {"EA": float(settings["cable_EA"]), "count": len(fedges),
                   "total_rest_length": float(cables.rest_lengths.sum()),
                   "strain_max": float(cables.strain.max())},
        "material": {"E": float(material["E"]), "nu": float(material["nu"]), "thickness": float(material["thickness"]),
                     "Et": float(material["E"] * material["thickness"])},
        "effects": scene.effect_types,
        "triangulation": "centroid fan ({} FEM vertices, {} triangles)".format(len(problem.tri.vertices), len(problem.tri.triangles)),
        "files": files,
        "time_s": time.perf_counter() - start,
    }
    report["converged"] = bool(st["fit_report"]["converged"] and opt.converged and grp.converged)
    io.write_json_atomic(report, P("report.json"), inputs=inputs)
    if on_stage is not None:
        on_stage("done", 1.0)
    return report
