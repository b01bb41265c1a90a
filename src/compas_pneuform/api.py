"""The importable verbs behind the CLI: ``fit`` and ``simulate`` a scene. SI units throughout.

Both take a :class:`~compas_pneuform.scene.Scene` (or the path of a scene file) and return a
new COMPAS mesh with the same vertex keys plus a plain-JSON report. Only the effects the scene
lists are passed to the numerics; the others are passed as 0 / None and are not computed.
"""

import inspect
import os
import time

import numpy as np
from compas.datastructures import Mesh
from scipy.spatial import ConvexHull
from scipy.spatial import QhullError

from .errors import ConvergenceError
from .errors import SceneError
from .scene import GRAVITY
from .scene import Scene

__all__ = ["fit", "simulate", "mesh_arrays", "triangulate", "span"]

# ---------------------------------------------------------------------------
# mesh <-> arrays
# ---------------------------------------------------------------------------


def mesh_arrays(mesh):
    """Index arrays of a mesh for the numerics.

    Returns
    -------
    keys : list of int
        Vertex keys; row i of ``vertices`` is vertex ``keys[i]``.
    vertices : (n, 3) float array, m
    edges : (m, 2) int array
        Edges of the faces (each once), as vertex indices.
    faces : list of list of int
        Face vertex indices in the order of ``mesh.faces()``.
    """
    keys = list(mesh.vertices())
    index = {key: i for i, key in enumerate(keys)}
    vertices = np.array([mesh.vertex_coordinates(key) for key in keys], dtype=float)
    edges = np.array([[index[u], index[v]] for u, v in mesh.edges()], dtype=int).reshape(-1, 2)
    faces = [[index[v] for v in mesh.face_vertices(f)] for f in mesh.faces()]
    return keys, vertices, edges, faces


def triangulate(vertices, faces):
    """Triangles of polygon faces: quads split along their shorter diagonal, other polygons fanned.

    Returns
    -------
    triangles : (f, 3) int array
        Same orientation as the faces.
    owner : (f,) int array
        The face each triangle comes from.

    Examples
    --------
    >>> import numpy as np
    >>> v = np.array([[0, 0, 0], [2, 0, 0], [2, 1, 0], [0, 1, 0.0]])
    >>> triangulate(v, [[0, 1, 2, 3]])[0].tolist()
    [[0, 1, 2], [0, 2, 3]]
    """
    triangles, owner = [], []
    for i, face in enumerate(faces):
        if len(face) == 4:
            a, b, c, d = face
            if np.linalg.norm(vertices[b] - vertices[d]) < np.linalg.norm(vertices[a] - vertices[c]):
                tris = [[a, b, d], [b, c, d]]
            else:
                tris = [[a, b, c], [a, c, d]]
        else:
            tris = [[face[0], face[j], face[j + 1]] for j in range(1, len(face) - 1)]
        triangles += tris
        owner += [i] * len(tris)
    return np.array(triangles, dtype=int).reshape(-1, 3), np.array(owner, dtype=int)


def span(points):
    """The span of a structure: the largest plan (xy) distance between two of its support points, m.

    Examples
    --------
    >>> span([[0, 0, 0], [3, 0, 1], [3, 4, 0]])
    5.0
    """
    xy = np.asarray(points, dtype=float).reshape(-1, 3)[:, :2]
    if len(xy) < 2:
        return 0.0
    try:
        xy = xy[ConvexHull(xy).vertices]
    except (QhullError, ValueError):  # collinear or too few points: use them all
        pass
    d = np.linalg.norm(xy[:, None, :] - xy[None, :, :], axis=-1)
    return float(d.max())


#: Default ``settings.fit.deviation_tol`` of a scene: a fit stops, converged, once every vertex is
#: within this fraction of the span of the target (1e-4: 1.4 mm on a 14 m vault).
FIT_DEVIATION_TOL = 1e-4

#: Below this triangle quality (2 area / longest edge^2) a failed FEM solve names the worst sliver.
SLIVER_HINT = 1e-2


def _one_line(error):
    return " ".join(str(error).split()) or type(error).__name__


def _as_scene(scene):
    if isinstance(scene, Scene):
        return scene
    if isinstance(scene, (str, os.PathLike)):
        return Scene.from_json(scene)
    raise SceneError("expected a Scene or the path of a scene file, got {}".format(type(scene).__name__))


def _settings(scene, section, functions, reserved):
    """Scene settings of ``section`` checked against the keyword arguments of ``functions``."""
    settings = scene.settings_for(section)
    allowed = set()
    for function in functions:
        params = inspect.signature(function).parameters.values()
        allowed |= {p.name for p in params if p.kind not in (p.VAR_KEYWORD, p.VAR_POSITIONAL) and p.name != "self"}
    allowed -= set(reserved)
    defaults = {}
    for function in functions:
        for p in inspect.signature(function).parameters.values():
            if p.default is not inspect.Parameter.empty and p.default is not None:
                defaults.setdefault(p.name, p.default)
    for key, value in settings.items():
        if key not in allowed:
            raise SceneError("settings.{}.{}: unknown setting (known: {})".format(section, key, ", ".join(sorted(allowed))))
        _check_setting("settings.{}.{}".format(section, key), value, defaults.get(key))
    return settings


def _check_setting(name, value, default):
    """A setting must have the kind of its default (number, flag, text or list); numbers finite."""
    if default is None or value is None and default is None:
        return
    if isinstance(default, bool):
        ok = isinstance(value, bool)
    elif isinstance(default, int):
        ok = isinstance(value, int) and not isinstance(value, bool) and 0 <= value <= 10 ** 9
    elif isinstance(default, float):
        ok = isinstance(value, (int, float)) and not isinstance(value, bool) and abs(value) <= 1e300
    elif isinstance(default, str):
        ok = isinstance(value, str)
    elif isinstance(default, (tuple, list)):
        ok = isinstance(value, (tuple, list)) and len(value) == len(default) and all(
            v is None or (isinstance(v, (int, float)) and not isinstance(v, bool) and abs(v) <= 1e300) for v in value)
    else:
        ok = True
    if not ok:
        raise SceneError("{}: expected a value like {!r}, got {!r}".format(name, default, value))


def _area_load(scene):
    """Concrete weight plus, if named, the membrane's own weight (N/m^2, acting in -z)."""
    load = scene.area_load
    if scene.effect("self_weight"):
        t = (scene.material or {}).get("thickness")
        if t is None:
            raise SceneError("material.thickness: needed for the self_weight effect of the fit")
        load += scene.membrane_density * t * GRAVITY
    return load


# ---------------------------------------------------------------------------
# fit
# ---------------------------------------------------------------------------


def fit(scene, *, progress=False):
    """Best-fit force densities so that the inflated, loaded network matches the target.

    Parameters
    ----------
    scene : :class:`~compas_pneuform.scene.Scene` or str
        The scene (or its file): target, supports, effects (pressure Pa, concrete m and kg/m^3,
        point loads N, self_weight kg/m^3) and ``settings["fit"]`` passed on to
        :func:`compas_pneuform.fitting.fit_forcedensities`, except ``deviation_tol``, which a scene
        gives as a fraction of the span (default :data:`FIT_DEVIATION_TOL`; 0: fit to stationarity).
    progress : bool, optional
        Show a progress bar.

    Returns
    -------
    mesh : :class:`compas.datastructures.Mesh`
        The fitted network with the target's vertex keys. Vertex attributes: ``deviation`` (m,
        distance to the target surface), ``rx, ry, rz`` (reactions, N; zero at free vertices),
        ``is_support``. Edge attributes: ``q`` (N/m), ``force`` (N), ``length`` (m).
    report : dict
        Plain JSON: ``converged``, ``iterations``, ``max_deviation`` (m), ``mean_deviation`` (m,
        over free vertices), ``span`` (m, see :func:`span`: largest plan distance between two
        supports), ``max_deviation_ratio`` (= max_deviation / span), ``effects`` (the effect
        types simulated), ``time_s``, ``stationarity``, ``outer_iterations``, ``check_start`` and
        ``branch`` (see :class:`compas_pneuform.fitting.Certificate`), ``fixed_edges`` and more.
        ``converged`` means: stationary, matched to ``tol`` or within ``deviation_tol`` (m, in the
        report) of the target everywhere (``criterion`` says which), and reproduced by a fresh solve from
        the target geometry; ``branch: "other"`` (with a warning) says that inflating the flat
        network reaches another equilibrium.
    """
    start = time.perf_counter()
    scene = _as_scene(scene)
    target = scene.target
    if target is None:
        raise SceneError("target: the scene has no target")
    keys, vertices, edges, faces = mesh_arrays(target)
    index = {key: i for i, key in enumerate(keys)}
    supports = [index[k] for k in scene.fixed_keys(target)]
    loose = sorted(set(range(len(keys))) - {i for face in faces for i in face})  # on no loaded face
    fixed = np.array(sorted(set(supports) | set(loose)), dtype=int)
    if len(fixed) == len(keys):
        raise SceneError("supports: every vertex of the target is supported, nothing to fit; support fewer vertices "
                         "or refine the mesh")
    triangles, _ = triangulate(vertices, faces)
    from .fitting import fit_forcedensities
    from .validation import check_pressure_side

    check_pressure_side(vertices, faces, scene.pressure, source="target")

    reserved = ("vertices", "edges", "fixed", "faces", "target_vertices", "target_triangles", "pressure", "area_load",
                "point_loads", "progress")
    settings = _settings(scene, "fit", [fit_forcedensities], reserved)
    s = span(vertices[supports])
    # a scene's deviation_tol is a fraction of the span (like settings.materialise.deviation_tol)
    settings["deviation_tol"] = float(settings.get("deviation_tol", FIT_DEVIATION_TOL)) * s
    loads = dict(pressure=scene.pressure, area_load=_area_load(scene), point_loads=scene.point_loads(target))
    result = fit_forcedensities(vertices=vertices, edges=edges, fixed=fixed, faces=faces, target_vertices=vertices,
                                target_triangles=triangles, progress=progress, **loads, **settings)

    mesh = Mesh()
    mesh.attributes.update({"pressure": loads["pressure"], "area_load": loads["area_load"], "effects": scene.effect_types})
    fixed_set = set(fixed.tolist())
    X, R, deviation = np.asarray(result.vertices), np.asarray(result.reactions), np.asarray(result.deviation)
    for i, key in enumerate(keys):
        mesh.add_vertex(key=key, x=float(X[i, 0]), y=float(X[i, 1]), z=float(X[i, 2]), is_support=i in fixed_set,
                        deviation=float(deviation[i]), rx=float(R[i, 0]), ry=float(R[i, 1]), rz=float(R[i, 2]))
    for fkey in target.faces():
        mesh.add_face(target.face_vertices(fkey), fkey=fkey)
    q, forces, lengths = (np.asarray(a, dtype=float) for a in (result.forcedensities, result.forces, result.lengths))
    for j, (u, v) in enumerate(edges):
        mesh.edge_attributes((keys[u], keys[v]), ["q", "force", "length"], [float(q[j]), float(forces[j]), float(lengths[j])])

    free = np.setdiff1d(np.arange(len(keys)), fixed)
    max_dev = float(deviation.max()) if len(deviation) else 0.0
    mean_dev = float(deviation[free].mean()) if len(free) else 0.0
    # the fit certifies its state: a fresh solve of the fitted q from the target geometry must land on it;
    # whether inflating the unloaded network (continuation in load) reaches it is reported as "branch"
    cert = result.certificate
    check = cert.equilibrium
    warnings = []
    if not result.stationary:
        warnings.append("the fit stopped before the objective was stationary (stationarity {:.3g} > gtol): "
                        "not converged".format(result.stationarity))
    if check is None:
        warnings.append("the fitted force densities have no equilibrium reachable from the {} geometry ({}): "
                        "not converged".format(cert.start, cert.error))
    elif not cert.reproduced:
        warnings.append("the equilibrium of the fitted force densities solved from the {} geometry differs from the "
                        "fit's state by {:.3g} m: not converged".format(cert.start, cert.mismatch))
    if cert.branch == "other":
        warnings.append("inflating the unloaded network with the fitted force densities (continuation in load) "
                        "reaches another equilibrium, {:.3g} m away: the fitted state is a second branch".format(
                            cert.inflation_mismatch))
    elif cert.branch == "none":
        warnings.append("inflating the unloaded network with the fitted force densities (continuation in load) finds "
                        "no equilibrium: the fitted state is only reached from the target geometry")
    report = {
        "converged": bool(result.converged),
        "fit_converged": bool(result.stationary),
        "warnings": warnings,
        "iterations": int(result.iterations),
        "outer_iterations": int(result.outer_iterations),
        "stationarity": float(result.stationarity),
        "criterion": result.criterion,
        "deviation_tol": settings["deviation_tol"],
        "check_start": cert.start,
        "branch": cert.branch,
        "inflation_mismatch": cert.inflation_mismatch,
        "fixed_edges": int(len(result.fixed_edges)),
        "fixed_edges_note": "edges between two supports do not change the equilibrium: not optimised, q kept at its "
                            "start value",
        "max_deviation": max_dev,
        "mean_deviation": mean_dev,
        "span": s,
        "max_deviation_ratio": max_dev / s if s > 0 else None,
        "effects": scene.effect_types,
        "time_s": time.perf_counter() - start,
        "fit_time_s": float(getattr(result, "time_s", float("nan"))),
        "objective": float(result.objective),
        "gradient_norm": float(result.gradient_norm),
        "residual": float(result.equilibrium.residual),
        "equilibrium_iterations": int(check.iterations) if check is not None else None,
        "load_steps": int(check.load_steps) if check is not None else None,
        "equilibrium_mismatch": cert.mismatch,
        "equilibrium_error": cert.error,
        "pressure": loads["pressure"],
        "area_load": loads["area_load"],
        "span_definition": "largest plan (xy) distance between two support vertices",
        "vertices": len(keys),
        "edges": len(edges),
        "faces": len(faces),
        "supports": len(fixed),
        "q_min": float(q.min()) if len(q) else None,
        "q_max": float(q.max()) if len(q) else None,
        "force_max": float(forces.max()) if len(forces) else None,
    }
    return mesh, report


# ---------------------------------------------------------------------------
# simulate
# ---------------------------------------------------------------------------


def simulate(scene):
    """Inflate and load a rest membrane with the FEM (St. Venant-Kirchhoff membrane triangles).

    The scene's ``"membrane"`` is the rest (unstressed) mesh; its faces are triangulated by
    :func:`triangulate` (quads along their shorter diagonal, polygons fanned); the thickness is
    ``scene.thickness`` per face (m) or ``material["thickness"]``; ``E`` (Pa) and ``nu`` come from
    ``material``; ``settings["simulate"]`` is passed on to
    :func:`compas_pneuform.fem.membrane.simulate_membrane`.

    Returns
    -------
    mesh : :class:`compas.datastructures.Mesh`
        The membrane's faces and vertex keys at the deformed positions. Face attributes
        ``thickness`` (m), ``stress`` (list of the principal Cauchy stresses, Pa, of each of its
        triangles) and ``stress_max`` (Pa); vertex attributes ``rest`` ([x, y, z] m), ``is_support``
        and ``rx, ry, rz`` (support reactions, N).
    report : dict
        ``converged``, ``iterations``, ``residual`` (N), ``load_steps``, ``effects``, ``time_s`` and more;
        with the scene's ``"cables"`` (:mod:`compas_pneuform.cables_scene`) a ``cables`` section: ``count``,
        ``segments``, ``max_force`` (N), ``max_strain``, ``slack_segments`` and per cable its segment forces.

    Raises
    ------
    ConvergenceError
        When the FEM does not reach equilibrium (never returned as a result).
    """
    start = time.perf_counter()
    scene = _as_scene(scene)
    membrane = scene.membrane
    if membrane is None:
        raise SceneError("membrane: simulate needs the rest mesh of the membrane")
    material = scene.material or {}
    for field in ("E", "nu"):
        if field not in material:
            raise SceneError("material.{}: needed to simulate the membrane".format(field))
    keys, vertices, _, faces = mesh_arrays(membrane)
    index = {key: i for i, key in enumerate(keys)}
    fixed = np.array(sorted(index[k] for k in scene.fixed_keys(membrane)), dtype=int)
    triangles, owner = triangulate(vertices, faces)
    from .fem.membrane import MembraneModel
    from .fem.membrane import simulate_membrane

    if scene.thickness is not None:
        face_thickness = np.asarray(scene.thickness, dtype=float)
    elif "thickness" in material:
        face_thickness = np.full(len(faces), float(material["thickness"]))
    else:
        raise SceneError("thickness: give per-face \"thickness\" or material.thickness (m)")
    reserved = ("rest_vertices", "triangles", "fixed", "E", "nu", "thickness", "pressure", "area_load", "membrane_density",
                "point_loads", "fixed_positions", "cables", "cable_EA", "cable_rest_length")
    from .cables_scene import scene_cables

    cables = scene_cables(scene.cables, index, vertices)  # tension-only cables on the rest membrane, or None
    # supports of a rest membrane written by the pipeline are held at their "anchor" (m), others where they are
    anchors = [membrane.vertex_attribute(keys[i], "anchor") for i in fixed]
    fixed_positions = np.array([a if a is not None else vertices[i] for a, i in zip(anchors, fixed)], dtype=float)
    settings = _settings(scene, "simulate", [simulate_membrane, MembraneModel.solve], reserved)
    area_load, point_loads = scene.area_load, scene.point_loads(membrane)
    if area_load and membrane.attributes.get("concrete") == "dead" and membrane.attributes.get("area_load"):
        # a rest membrane written by the pipeline carries its concrete as a fixed mass per vertex (dead
        # load, N, for the pipeline's area load): scaled to this scene's concrete, not per current area
        dead = np.array([membrane.vertex_attribute(k, "concrete_load") or [0.0, 0.0, 0.0] for k in keys], dtype=float)
        dead *= area_load / float(membrane.attributes["area_load"])
        point_loads = dead if point_loads is None else np.asarray(point_loads, dtype=float) + dead
        area_load = 0.0
    from .validation import check_pressure_side
    from .validation import face_quality

    check_pressure_side(vertices, faces, scene.pressure, source="membrane")
    try:
        result = simulate_membrane(
            rest_vertices=vertices,
            triangles=triangles,
            fixed=fixed,
            E=float(material["E"]),
            nu=float(material["nu"]),
            thickness=face_thickness[owner],
            pressure=scene.pressure,
            area_load=area_load,
            membrane_density=scene.membrane_density,
            point_loads=point_loads,
            fixed_positions=fixed_positions.reshape(-1, 3),
            **(cables.solve_kwargs() if cables else {}),
            **settings,
        )
    except ConvergenceError as e:
        quality = face_quality(vertices, triangles.tolist())
        worst = int(np.argmin(quality))
        if quality[worst] < SLIVER_HINT:
            raise ConvergenceError("{}; the membrane has sliver triangles (worst: in face {}, 2 area / longest edge^2 = "
                                   "{:.2g}): remesh them or loosen settings.simulate.tol".format(
                                       _one_line(e), list(membrane.faces())[owner[worst]], quality[worst]),
                                   iterations=e.iterations, residual=e.residual) from None
        raise

    X, R = np.asarray(result.vertices), np.asarray(result.reactions)
    stress = np.asarray(result.stress, dtype=float).reshape(len(triangles), -1)
    mesh = Mesh()
    mesh.attributes.update({"effects": scene.effect_types, "E": float(material["E"]), "nu": float(material["nu"])})
    fixed_set = set(fixed.tolist())
    for i, key in enumerate(keys):
        mesh.add_vertex(key=key, x=float(X[i, 0]), y=float(X[i, 1]), z=float(X[i, 2]), rest=vertices[i].tolist(),
                        is_support=i in fixed_set, rx=float(R[i, 0]), ry=float(R[i, 1]), rz=float(R[i, 2]))
    per_face = [[] for _ in faces]
    for t, f in enumerate(owner):
        per_face[f].append(stress[t].tolist())
    for f, fkey in enumerate(membrane.faces()):
        mesh.add_face(membrane.face_vertices(fkey), fkey=fkey, thickness=float(face_thickness[f]),
                      stress=per_face[f], stress_max=float(np.max(per_face[f])))
    displacement = np.linalg.norm(X - vertices, axis=1)
    report = {
        "converged": bool(result.converged),
        "iterations": int(result.iterations),
        "residual": float(result.residual),
        "load_steps": int(result.load_steps),
        "effects": scene.effect_types,
        "time_s": time.perf_counter() - start,
        "fem_time_s": float(result.time_s),
        "load_factor": float(result.load_factor),
        "residual_history": [float(r) for r in getattr(result, "residual_history", [])],
        "pressure": scene.pressure,
        "area_load": scene.area_load,
        "vertices": len(keys),
        "triangles": len(triangles),
        "supports": len(fixed),
        "max_displacement": float(displacement.max()) if len(displacement) else 0.0,
        "stress_max": float(stress.max()) if stress.size else None,
    }
    if cables:
        report["cables"] = cables.report(result)
    return mesh, report
