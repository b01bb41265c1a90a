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
(relative objective tolerance) and ``cable_EA`` (N).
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

__all__ = ["run", "DEFAULTS"]

#: Defaults of ``settings["materialise"]``.
DEFAULTS = {
    "bounds": (0.12, 1.2),
    "smoothing": 1e-3,
    "rest": "scaled",
    "rest_smoothing": 1e-2,
    "rest_bound": 3.0,
    "method": "adjoint",
    "maxiter": 300,
    "grouped_maxiter": 100,
    "percentile": 95.0,
    "objective": "surface",
    "optimise_pressure": True,
    "pressure_bounds": (0.25, 4.0),
    "strain_bounds": (0.002, 0.25),
    "cable_EA": 1.0e6,
    "tol": 1e-9,
    "deviation_tol": 2e-4,
}


def _settings(scene):
    s = dict(DEFAULTS)
    given = scene.settings_for("materialise")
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
        if deviation is not None:
            attr["deviation"] = float(deviation[i])
        mesh.add_vertex(key=i, x=float(p[0]), y=float(p[1]), z=float(p[2]), **attr)
    for t, (a, b, c) in enumerate(tri.triangles):
        f = int(tri.face[t])
        attr = {"source_face": f, "thickness": float(res.thickness[f]), "relative_thickness": float(res.relative_thickness[f])}
        if res.labels is not None:
            attr["group"] = int(res.labels[f])
        mesh.add_face([int(a), int(b), int(c)], fkey=t, **attr)
    mesh.attributes.update({"r": res.r, "pressure": res.pressure, "units": "SI (m, N, Pa)"})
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


def run(scene, outdir, *, progress=False, method=None):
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

    Returns
    -------
    dict
        The report written to ``report.json``: ``fit`` (the fit's report), ``materialise`` and
        ``grouped``, each with ``converged``, ``max_deviation`` (m), ``span`` (m),
        ``max_deviation_ratio``; ``materialise`` and ``grouped`` also ``thickness_min``,
        ``thickness_max`` (relative to the standard membrane), ``pressure`` (Pa), ``r`` (rest
        scale); ``grouped`` also ``materials``, ``group_thickness`` (relative) and
        ``max_deviation_before_reoptimisation``; plus ``initial`` (eqs 15-17), ``cables``,
        ``material``, ``files`` and ``time_s``.
    """
    from . import api

    start = time.perf_counter()
    scene = api._as_scene(scene)
    settings = _settings(scene)
    if method is not None:
        settings["method"] = method
    material = _material(scene)
    outdir = os.fspath(outdir)

    def say(msg):
        if progress:
            print("pneuform run: " + msg, flush=True)

    # -- fit --------------------------------------------------------------------------------
    fitted, fit_report = api.fit(scene, progress=progress)
    span = float(fit_report["span"])
    say("fit: max deviation {:.4g} m ({:.3%} of span)".format(fit_report["max_deviation"], fit_report["max_deviation_ratio"] or 0))
    keys, V, _, faces = api.mesh_arrays(scene.target)
    fkeys, _, fedges, _ = api.mesh_arrays(fitted)
    assert fkeys == keys
    forces = np.array([fitted.edge_attribute((keys[u], keys[v]), "force") for u, v in fedges], dtype=float)
    lengths = np.array([fitted.edge_attribute((keys[u], keys[v]), "length") for u, v in fedges], dtype=float)
    qs = np.array([fitted.edge_attribute((keys[u], keys[v]), "q") for u, v in fedges], dtype=float)
    fixed = np.array([i for i, k in enumerate(keys) if fitted.vertex_attribute(k, "is_support")], dtype=int)
    Xfit = np.array([fitted.vertex_coordinates(k) for k in keys])
    R = np.array([[fitted.vertex_attribute(k, a) for a in ("rx", "ry", "rz")] for k in keys])

    # -- initial materialisation (eqs 15-17) ----------------------------------------------
    bounds = tuple(map(float, settings["bounds"]))
    init = mt.initial_materialisation(forces, target_vertices=V, faces=faces, edges=fedges, fixed=fixed,
                                      E=material["E"], thickness=material["thickness"], bounds=bounds,
                                      percentile=settings["percentile"], network_vertices=Xfit)
    problem = mt.MaterialiseProblem(
        target_vertices=V, faces=faces, fixed=fixed, E=material["E"], nu=material["nu"],
        thickness=material["thickness"], area_load=scene.area_load, membrane_density=scene.membrane_density,
        smoothing=settings["smoothing"], rest_smoothing=settings["rest_smoothing"], objective=settings["objective"],
    )
    free_rest = settings["rest"] == "free" and settings["method"] == "adjoint"
    pressure_bounds = tuple(float(b) * scene.pressure for b in settings["pressure_bounds"])
    bkw = {"strain_bounds": tuple(map(float, settings["strain_bounds"])),
           "deviation_tol": float(settings["deviation_tol"]) * span,
           "rest_bound": float(settings["rest_bound"]),
           "pressure_bounds": pressure_bounds if scene.pressure else None}
    ev0 = problem.evaluate(init.relative_thickness, init.strain, scene.pressure, gradient=False)
    d0 = problem.surface_deviation(ev0.vertices)
    initial = {"r": init.r, "strain": init.strain, "pressure": scene.pressure,
               "thickness_min": float(init.relative_thickness.min()),
               "thickness_max": float(init.relative_thickness.max()),
               "max_deviation": float(d0.max()), "max_deviation_ratio": float(d0.max()) / span if span > 0 else None}
    say("initial materialisation: r = {:.5f}, max deviation {:.4g} m".format(init.r, d0.max()))

    # -- optimisation (eq 18) ---------------------------------------------------------------
    opt = mt.optimise(problem, thickness0=init.relative_thickness, strain0=init.strain, pressure0=scene.pressure,
                      bounds=bounds, method=settings["method"], optimise_pressure=settings["optimise_pressure"],
                      maxiter=settings["maxiter"], tol=settings["tol"], free_rest=free_rest, **bkw)
    say("materialise ({}): max deviation {:.4g} m in {:.1f} s".format(opt.method, opt.max_deviation, opt.time_s))

    # -- grouping into k materials -----------------------------------------------------------
    k = int(scene.materials)
    grouping = group_thickness(opt.relative_thickness, k, weights=problem.area)
    try:
        before = problem.evaluate(grouping.centres[grouping.labels], opt.strain, opt.pressure, offset=opt.rest_offset,
                                  gradient=False)
        d_before = float(problem.surface_deviation(before.vertices).max())
    except PneuformError:  # the grouped membrane at the ungrouped r, p has no equilibrium
        d_before = None
    gkw = dict(group_thickness0=grouping.centres, strain0=opt.strain, pressure0=opt.pressure, bounds=bounds,
               optimise_pressure=settings["optimise_pressure"], maxiter=settings["grouped_maxiter"], tol=settings["tol"])
    try:
        grp = mt.optimise_grouped(problem, grouping.labels, free_rest=free_rest, offset0=opt.rest_offset, **gkw, **bkw)
    except PneuformError:
        if not free_rest:
            raise
        # no equilibrium at the start of the grouped stage: fall back to the paper's scaled rest shape
        say("grouped stage with the free rest shape found no start equilibrium; using the scaled rest shape")
        grp = mt.optimise_grouped(problem, grouping.labels, free_rest=False, **gkw, **bkw)
    say("grouped ({} materials): max deviation {:.4g} m".format(len(grouping.centres), grp.max_deviation))

    # -- outputs ------------------------------------------------------------------------------
    os.makedirs(outdir, exist_ok=True)
    inputs = list(scene.sources)
    P = lambda name: os.path.join(outdir, name)  # noqa: E731
    files = {}

    def out(name, obj):
        io.write_json_atomic(obj, P(name), inputs=inputs)
        files[name.rsplit(".", 1)[0]] = name

    out("fit.json", fitted)
    for tag, res in (("materialise", opt), ("grouped", grp)):
        d_all = problem.distance_all(res.vertices)
        out(tag + "_rest.json", _membrane_mesh(problem, res.rest_vertices, res, keys))
        out(tag + "_inflated.json", _membrane_mesh(problem, res.vertices, res, keys, deviation=d_all))
    _write_vtu(P("grouped.vtu"), problem, grp, problem.distance_all(grp.vertices))
    files["vtu"] = "grouped.vtu"
    cables = cable_net(edges=fedges, forces=forces, lengths=lengths, EA=float(settings["cable_EA"]))
    out("cables.json", cables.to_data(keys))

    from . import plotting

    tri_faces = faces  # plot the original faces at the target vertices' positions
    plotting.plot_forcedensities(P("fig_forcedensities.png"), vertices=Xfit, edges=fedges, forcedensities=qs,
                                 fixed=fixed, reactions=R)
    plotting.plot_thickness(P("fig_thickness.png"), vertices=opt.vertices[: len(keys)], faces=tri_faces,
                            thickness=opt.relative_thickness, bounds=bounds)
    plotting.plot_thickness(P("fig_grouped.png"), vertices=grp.vertices[: len(keys)], faces=tri_faces,
                            thickness=grp.relative_thickness, bounds=bounds,
                            title="Grouped thickness ({} materials)".format(len(grouping.centres)))
    plotting.plot_deviation(P("fig_deviation.png"), vertices=grp.vertices[: len(keys)], faces=tri_faces,
                            deviation=grp.deviation, span=span)
    for name in ("forcedensities", "thickness", "grouped", "deviation"):
        files["fig_" + name] = "fig_{}.png".format(name)

    grouped = _section(grp, span)
    grouped.update({
        "materials": int(len(grouping.centres)),
        "group_thickness": [float(g) for g in grp.group_thickness],
        "group_thickness_m": [float(g) * material["thickness"] for g in grp.group_thickness],
        "group_area": [float(problem.area[grouping.labels == j].sum()) for j in range(len(grouping.centres))],
        "max_deviation_before_reoptimisation": d_before,
        "max_deviation_ratio_before_reoptimisation": d_before / span if (span > 0 and d_before is not None) else None,
    })
    report = {
        "fit": fit_report,
        "initial": initial,
        "materialise": _section(opt, span),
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
    report["converged"] = bool(fit_report["converged"] and opt.converged and grp.converged)
    io.write_json_atomic(report, P("report.json"), inputs=inputs)
    return report
