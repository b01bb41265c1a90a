"""Outputs of the stages: COMPAS meshes, the ``.vtu`` for ParaView, the figures, and the folder of
``pneuform run``. The only module that writes files (atomically, never over an input). SI units.
"""

import os
import tempfile

import meshio
import numpy as np
from compas.datastructures import Mesh

from .. import io
from ..constants import STANDARD_MEMBRANE
from .. import plotting
from . import report
from .units import report_in_units

#: Names of the tension-field states (0, 1, 2) in the meshes.
STATES = ("taut", "wrinkled", "slack")

__all__ = ["fit_mesh", "simulate_mesh", "membrane_mesh", "pipeline_meshes", "grouped_scene", "write_pipeline",
           "write_failure", "write_stage"]


def fit_mesh(stage):
    """The fitted network with the target's vertex keys.

    Vertex attributes ``deviation`` (m, distance to the target surface), ``rx, ry, rz`` (reactions,
    N; zero at free vertices), ``is_support``; edge attributes ``q`` (N/m), ``force`` (N), ``length`` (m).
    """
    result, keys, target = stage.result, stage.keys, stage.scene.target
    mesh = Mesh()
    mesh.attributes.update({"pressure": stage.loads["pressure"], "area_load": stage.loads["area_load"],
                            "effects": stage.scene.effect_types})
    fixed = set(stage.fixed.tolist())
    X, R, deviation = stage.fitted_vertices, stage.reactions, np.asarray(result.deviation)
    for i, key in enumerate(keys):
        mesh.add_vertex(key=key, x=float(X[i, 0]), y=float(X[i, 1]), z=float(X[i, 2]), is_support=i in fixed,
                        deviation=float(deviation[i]), rx=float(R[i, 0]), ry=float(R[i, 1]), rz=float(R[i, 2]))
    for fkey in target.faces():
        mesh.add_face(target.face_vertices(fkey), fkey=fkey)
    q, forces, lengths = stage.forcedensities, stage.forces, stage.lengths
    for j, (u, v) in enumerate(stage.edges):
        mesh.edge_attributes((keys[u], keys[v]), ["q", "force", "length"], [float(q[j]), float(forces[j]), float(lengths[j])])
    return mesh


def simulate_mesh(stage):
    """The membrane's faces and vertex keys at the deformed positions.

    Face attributes ``thickness`` (m), ``stress`` (principal Cauchy stresses of each of its
    triangles, Pa) and ``stress_max`` (Pa), ``state`` (tension-field state of each of its
    triangles: taut / wrinkled / slack) and ``wrinkle_direction`` (unit tension direction of each
    of its triangles, zero unless wrinkled); vertex attributes ``rest`` ([x, y, z] m),
    ``is_support`` and ``rx, ry, rz`` (support reactions, N).
    """
    result, keys, membrane = stage.result, stage.keys, stage.scene.membrane
    X, R = np.asarray(result.vertices), np.asarray(result.reactions)
    stress = np.asarray(result.stress, dtype=float).reshape(len(stage.triangles), -1)
    mesh = Mesh()
    mesh.attributes.update({"effects": stage.scene.effect_types, "E": stage.material["E"], "nu": stage.material["nu"]})
    fixed = set(stage.fixed.tolist())
    for i, key in enumerate(keys):
        mesh.add_vertex(key=key, x=float(X[i, 0]), y=float(X[i, 1]), z=float(X[i, 2]), rest=stage.vertices[i].tolist(),
                        is_support=i in fixed, rx=float(R[i, 0]), ry=float(R[i, 1]), rz=float(R[i, 2]))
    per_face = [[] for _ in stage.faces]
    states, directions = [[] for _ in stage.faces], [[] for _ in stage.faces]
    for t, f in enumerate(stage.owner):
        per_face[f].append(stress[t].tolist())
        if stage.field is not None:
            states[f].append(STATES[int(stage.field["state"][t])])
            directions[f].append(np.asarray(stage.field["wrinkle_direction"][t], dtype=float).tolist())
    for f, fkey in enumerate(membrane.faces()):
        attr = {"state": states[f], "wrinkle_direction": directions[f]} if stage.field is not None else {}
        mesh.add_face(membrane.face_vertices(fkey), fkey=fkey, thickness=float(stage.thickness[f]),
                      stress=per_face[f], stress_max=float(np.max(per_face[f])), **attr)
    return mesh


def membrane_mesh(problem, positions, res, keys, deviation=None, field=None):
    """COMPAS mesh of the FEM triangles at ``positions`` (m), with thickness per face and, with the
    ``field`` of the state (:meth:`~compas_pneuform.materialise.MaterialiseProblem.tension_field`),
    per face its tension-field ``state`` (taut / wrinkled / slack), ``wrinkle_direction`` (unit,
    inflated configuration; zero unless wrinkled) and principal ``stress`` (Pa)."""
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
        if field is not None:
            attr.update({"state": STATES[int(field["state"][t])], "wrinkle_direction": field["wrinkle_direction"][t].tolist(),
                         "stress": field["stress"][t].tolist()})
        mesh.add_face([int(a), int(b), int(c)], fkey=t, **attr)
    mesh.attributes.update({"r": res.r, "pressure": res.pressure, "concrete": problem.concrete,
                            "area_load": problem.area_load, "units": "SI (m, N, Pa)"})
    return mesh


def rest_cables(problem, res):
    """The cables of ``res`` on the rest membrane's vertex keys: ``vertices``, ``EA`` (N), ``rest_length`` (m)."""
    if not len(problem.cables) or res.cable_rest_length is None:
        return []
    EA = np.broadcast_to(np.asarray(res.cable_EA, dtype=float), (len(problem.cables),))
    return [{"vertices": [int(u), int(v)], "EA": float(EA[j]), "rest_length": float(res.cable_rest_length[j])}
            for j, (u, v) in enumerate(problem.cables)]


def grouped_scene(result, membrane="grouped_rest.json"):
    """A scene for ``pneuform simulate`` that reproduces the grouped membrane (+ cables).

    The rest membrane ``membrane`` (the file name, next to the scene; its faces carry their
    thickness, m), supports held at their anchors (``"supports": "mesh"``), the scene's effects at
    the grouped pressure (Pa), the material and the cables with their cords' EA (N) and rest lengths
    (in the scene's units, as the rest membrane's coordinates).
    """
    scene, problem, grp = result.scene, result.problem, result.grouped.result
    effects = [dict(e, pressure=float(grp.pressure)) if e.get("type") == "pressure" else dict(e) for e in scene.effects]
    material = dict(STANDARD_MEMBRANE, **(scene.material or {}))
    cables = [dict(c, rest_length=c["rest_length"] / scene.length_scale) for c in rest_cables(problem, grp)]
    data = {"membrane": membrane, "supports": "mesh", "effects": effects, "material": material, "cables": cables}
    if scene.units is not None:
        data["units"] = scene.units
    return data


def pipeline_meshes(result):
    """The meshes of a pipeline result by file stem: ``fit``, ``materialise_rest``,
    ``materialise_inflated``, ``grouped_rest``, ``grouped_inflated``."""
    problem, keys = result.problem, result.fit.keys
    meshes = {"fit": fit_mesh(result.fit)}  # in metres, as the others
    fields = result.fields or {}
    for tag, res in (("materialise", result.materialise.result), ("grouped", result.grouped.result)):
        field = fields.get(tag)
        meshes[tag + "_rest"] = membrane_mesh(problem, res.rest_vertices, res, keys, field=field)
        meshes[tag + "_rest"].attributes["cables"] = rest_cables(problem, res)  # hybrid: its cables (m, N)
        meshes[tag + "_inflated"] = membrane_mesh(problem, res.vertices, res, keys, deviation=problem.distance_all(res.vertices),
                                                  field=field)
    return meshes


def write_vtu(path, problem, res, deviation_all, scale=1.0, field=None, origin=(0.0, 0.0, 0.0)):
    """The inflated membrane for ParaView: thickness and group per cell, deviation and displacement per point;
    with ``field`` also the tension-field ``state`` (0 taut, 1 wrinkled, 2 slack) and ``wrinkle_direction`` per cell.

    Points (``res.vertices`` about ``origin``, m: the scene's
    :attr:`~compas_pneuform.scene.FormworkScene.origin`), deviation and displacement in units of ``scale``
    metres (the scene's unit and coordinates); thickness_m in m.
    The cables of a hybrid materialisation are a second block of ``line`` cells with their force
    (N), EA (N), rest length (m) and strain per cell (``cable_*``; NaN on the triangles, and the
    triangles' fields NaN / -1 on the lines)."""
    tri = problem.tri
    cell_data = {
        "thickness": [res.relative_thickness[tri.face]],
        "thickness_m": [res.thickness[tri.face]],
        "source_face": [tri.face.astype(np.int64)],
    }
    if res.labels is not None:
        cell_data["group"] = [res.labels[tri.face].astype(np.int64)]
    if field is not None:
        cell_data["state"] = [np.asarray(field["state"], dtype=np.int64)]
        cell_data["wrinkle_direction"] = [np.asarray(field["wrinkle_direction"], dtype=float)]
    cells = [("triangle", tri.triangles.astype(np.int64))]
    if len(problem.cables) and res.cable_forces is not None:
        m, T = len(problem.cables), len(tri.triangles)
        cells.append(("line", problem.cables.astype(np.int64)))
        for name, values in list(cell_data.items()):
            shape = (m,) + values[0].shape[1:]
            fill = np.full(shape, -1, dtype=np.int64) if values[0].dtype.kind == "i" else np.full(shape, np.nan)
            values.append(fill)
        for name, values in (("cable_force", res.cable_forces), ("cable_EA", res.cable_EA),
                             ("cable_rest_length", res.cable_rest_length), ("cable_strain", res.cable_strain)):
            cell_data[name] = [np.full(T, np.nan), np.asarray(values, dtype=float)]
    m = meshio.Mesh((np.asarray(res.vertices) + np.asarray(origin, dtype=float)) / scale, cells,
                    point_data={"deviation": np.asarray(deviation_all) / scale,
                                "displacement": (np.asarray(res.vertices) - res.rest_vertices) / scale},
                    cell_data=cell_data)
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


def write_figures(result, path):
    """The paper's figures 3-6 into ``path(name)``; returns their names by key."""
    fit, opt, grp = result.fit, result.materialise.result, result.grouped.result
    n, faces = len(fit.keys), fit.faces  # the original faces at the target vertices' positions
    bounds = tuple(map(float, result.settings.bounds))
    plotting.plot_forcedensities(path("fig_forcedensities.png"), vertices=fit.fitted_vertices, edges=fit.edges,
                                 forcedensities=fit.forcedensities, fixed=fit.fixed, reactions=fit.reactions)
    cables = result.problem.cables if len(result.problem.cables) else None  # hybrid: drawn over the membrane
    if len(result.problem.anchors):  # ties: drawn down to their anchors, the last FEM vertices
        n = len(opt.vertices)
    plotting.plot_thickness(path("fig_thickness.png"), vertices=opt.vertices[:n], faces=faces,
                            thickness=opt.relative_thickness, bounds=bounds, cables=cables, cable_forces=opt.cable_forces)
    plotting.plot_thickness(path("fig_grouped.png"), vertices=grp.vertices[:n], faces=faces,
                            thickness=grp.relative_thickness, bounds=bounds,
                            title="Grouped thickness ({} materials)".format(len(grp.group_thickness)),
                            cables=cables, cable_forces=grp.cable_forces)
    plotting.plot_deviation(path("fig_deviation.png"), vertices=grp.vertices[:n], faces=faces,
                            deviation=grp.deviation, span=result.span, cables=cables, cable_forces=grp.cable_forces)
    names = ["forcedensities", "thickness", "grouped", "deviation"]
    field = (result.fields or {}).get("grouped")
    if field is not None:
        plotting.plot_wrinkling(path("fig_wrinkling.png"), vertices=grp.vertices, triangles=result.problem.tri.triangles,
                                state=field["state"], direction=field["wrinkle_direction"],
                                title="Grouped membrane: wrinkled {:.1%}, slack {:.1%} of the area".format(
                                    field["wrinkled_area_ratio"], field["slack_area_ratio"]))
        names.append("wrinkling")
    return {"fig_" + name: "fig_{}.png".format(name) for name in names}


def write_pipeline(result, outdir):
    """Write a pipeline result into ``outdir`` (files listed in :mod:`compas_pneuform.pipeline`);
    returns the report written to ``report.json``."""
    outdir = os.fspath(outdir)
    os.makedirs(outdir, exist_ok=True)
    inputs = list(result.scene.sources)
    path = lambda name: os.path.join(outdir, name)  # noqa: E731
    files = {}
    for stem, mesh in result.meshes().items():
        io.write_json_atomic(mesh, path(stem + ".json"), inputs=inputs)
        files[stem] = stem + ".json"
    grp = result.grouped.result
    write_vtu(path("grouped.vtu"), result.problem, grp, result.problem.distance_all(grp.vertices),
              scale=result.scene.length_scale, field=(result.fields or {}).get("grouped"), origin=result.scene.origin)
    files["vtu"] = "grouped.vtu"
    io.write_json_atomic(grouped_scene(result, files["grouped_rest"]), path("grouped.scene.json"), inputs=inputs)
    files["grouped_scene"] = "grouped.scene.json"
    io.write_json_atomic(result.cables.to_data(result.fit.keys), path("cables.json"), inputs=inputs)
    files["cables"] = "cables.json"
    records = report.hybrid_cable_records(result)
    if records is not None:
        io.write_json_atomic({"units": {"force": "N", "length": "m", "EA": "N", "diameter": "m"}, "cables": records},
                             path("edge_cables.json"), inputs=inputs)
        files["edge_cables"] = "edge_cables.json"
    files.update(write_figures(result, path))
    data = result.to_report(files=files)
    io.write_json_atomic(data, path("report.json"), inputs=inputs)
    return data


def write_failure(failure, outdir):
    """What a failed pipeline has (:class:`~compas_pneuform.workflow.deadends.StageFailure`): the fit
    (``fit.json``, ``fig_forcedensities.png``) and ``report.json`` with the failed stage; returns the report."""
    outdir = os.fspath(outdir)
    os.makedirs(outdir, exist_ok=True)
    fit = failure.partial.get("fit")
    inputs = list(fit.scene.sources) if fit is not None else []
    files = {}
    if fit is not None:
        io.write_json_atomic(fit.mesh, os.path.join(outdir, "fit.json"), inputs=inputs)
        plotting.plot_forcedensities(os.path.join(outdir, "fig_forcedensities.png"), vertices=fit.fitted_vertices,
                                     edges=fit.edges, forcedensities=fit.forcedensities, fixed=fit.fixed,
                                     reactions=fit.reactions)
        files = {"fit": "fit.json", "fig_forcedensities": "fig_forcedensities.png"}
    rep = report.failure_report(failure)
    if fit is not None:
        report_in_units(rep, fit.scene)
    rep["files"] = files
    io.write_json_atomic(rep, os.path.join(outdir, "report.json"), inputs=inputs)
    return rep


def write_stage(stage, output, report_path=None):
    """Write a fit or simulate stage: its mesh to ``output`` and, if given, its report to ``report_path``."""
    inputs = list(stage.scene.sources)
    data = stage.to_report()
    io.write_json_atomic(stage.mesh, output, inputs=inputs)
    if report_path:
        io.write_json_atomic(data, report_path, inputs=inputs + [output])
    return data
