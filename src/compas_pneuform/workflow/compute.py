"""The stages of a scene, computed without any file: fit, simulate, and the pipeline fit ->
materialise -> group. SI units throughout.

Only the effects a scene lists are passed to the numerics; the others are passed as 0 / None and
are not computed.
"""

import os
import time

import numpy as np

from ..cables_scene import scene_cables
from ..constants import GRAVITY
from ..constants import STANDARD_MEMBRANE
from ..discrete.arrays import mesh_arrays
from ..discrete.arrays import span
from ..discrete.boundary import boundary
from ..discrete.checks import check_pressure_side
from ..discrete.checks import face_quality
from ..discrete.surface import TargetSurface
from ..discrete.triangulation import triangulate
from ..errors import ConvergenceError
from ..errors import NoEquilibriumError
from ..errors import PneuformError
from ..errors import SceneError
from ..errors import SingularSystemError
from ..fem.membrane import MembraneModel
from ..fem.membrane import simulate_membrane
from ..fit import fit_forcedensities
from ..materialise import MaterialiseProblem
from ..materialise import cable_net
from ..materialise import initial_materialisation
from ..materialise import optimise
from ..materialise.hybrid import add_ties
from ..materialise.hybrid import membrane_share
from ..materialise.hybrid import select_cables
from ..materialise.hybrid import size_cables
from ..materialise.hybrid import tie_vertices
from ..materialise.problem import principal_strains
from ..scene import FormworkScene
from .continuation import exponents
from .deadends import StageFailure
from .deadends import repaired_start
from .continuation import ladder
from .grouped import group_stage
from .multilevel import levels
from .multilevel import prolonged_forcedensities
from .multilevel import prolonged_start
from .multilevel import restricted_cables
from .settings import FitSettings
from .settings import MaterialiseSettings
from .settings import SimulateSettings
from .stages import FitStage
from .stages import MaterialiseStage
from .stages import PipelineResult
from .stages import SimulateStage
from .units import units_warning

__all__ = ["STAGES", "as_scene", "fit_stage", "simulate_stage", "materialise_stage", "run_pipeline", "Reporter"]

#: The stages of the pipeline in order, as reported to an ``on_stage(stage, fraction)`` callback
#: (``fraction``: the share of stages already finished; ``export`` when files are written).
STAGES = ("fit", "initial", "materialise", "group", "export")

#: Below this triangle quality (2 area / longest edge^2) a failed FEM solve names the worst sliver.
SLIVER_HINT = 1e-2


def as_scene(scene):
    """A :class:`~compas_pneuform.scene.FormworkScene` from a Scene, the path of a scene file or a scene dict."""
    if isinstance(scene, FormworkScene):
        return scene
    if isinstance(scene, (str, os.PathLike)):
        return FormworkScene.from_json(os.fspath(scene))
    if isinstance(scene, dict):
        return FormworkScene.from_dict(scene)
    raise SceneError("scene: expected a Scene, a scene dict or the path of a scene JSON file, got {}".format(
        type(scene).__name__))


def one_line(error):
    """An error message on one line (its type name if it has none)."""
    return " ".join(str(error).split()) or type(error).__name__


class Reporter:
    """Progress of the stages: ``progress`` False (silent), True (one printed line per step) or a
    callable ``progress(stage, message)`` (e.g. a job's progress record); ``on_stage(stage,
    fraction)`` is called as each stage of :data:`STAGES` begins."""

    def __init__(self, progress, on_stage=None):
        self.progress = progress
        self.on_stage = on_stage

    def begin(self, stage):
        if self.on_stage is not None:
            self.on_stage(stage, STAGES.index(stage) / len(STAGES))

    @property
    def bar(self):
        return self.progress is True

    def __call__(self, stage, message):
        if callable(self.progress):
            self.progress(stage, message)
        elif self.progress:
            print("pneuform run: " + message, flush=True)


def area_load(scene):
    """Concrete weight plus, if named, the membrane's own weight (N/m^2, acting in -z)."""
    load = scene.area_load
    if scene.effect("self_weight"):
        t = (scene.material or {}).get("thickness")
        if t is None:
            raise SceneError("material.thickness: needed for the self_weight effect of the fit")
        load += scene.membrane_density * t * GRAVITY
    return load


def fit_stage(scene, *, progress=False, q0=None):
    """Best-fit force densities so that the inflated, loaded network matches the scene's target.

    See :func:`compas_pneuform.api.fit`; ``q0`` (one per edge of the target, N/m) replaces the fit's
    own start. Returns a :class:`~compas_pneuform.workflow.stages.FitStage`.
    """
    start = time.perf_counter()
    scene = as_scene(scene)
    target = scene.target
    if target is None:
        raise SceneError("target: the scene has no target")
    keys, vertices, edges, faces = mesh_arrays(target)
    warning = units_warning(scene, vertices)
    vertices = vertices * scene.length_scale - scene.origin  # the numerics run in metres, about scene.origin
    index = {key: i for i, key in enumerate(keys)}
    supports = [index[k] for k in scene.fixed_keys(target)]
    loose = sorted(set(range(len(keys))) - {i for face in faces for i in face})  # on no loaded face
    fixed = np.array(sorted(set(supports) | set(loose)), dtype=int)
    if len(fixed) == len(keys):
        raise SceneError("supports: every vertex of the target is supported, nothing to fit; support fewer vertices "
                         "or refine the mesh")
    check_pressure_side(vertices, faces, scene.pressure, source="target")
    settings = FitSettings.from_scene(scene)
    s = span(vertices[supports])
    deviation_tol = float(settings.deviation_tol) * s  # a scene's deviation_tol is a fraction of the span
    loads = dict(pressure=scene.pressure, area_load=area_load(scene), point_loads=scene.point_loads(target))
    options = dict(settings.as_dict(), deviation_tol=deviation_tol)
    if q0 is not None:
        options["q0"] = q0
    try:
        result = fit_forcedensities(vertices=vertices, edges=edges, fixed=fixed, faces=faces, target_vertices=vertices,
                                    target_surface=TargetSurface(vertices, faces), progress=Reporter(progress).bar,
                                    **loads, **options)
    except SingularSystemError as e:  # the vertices by their keys in the target
        named = [keys[i] for i in e.vertices]
        raise SingularSystemError("fit: {} (vertex keys {})".format(one_line(e), named), vertices=named,
                                  iterations=e.iterations) from None
    return FitStage(scene=scene, keys=keys, vertices=vertices, edges=edges, faces=faces, fixed=fixed,
                    supports=supports, result=result, span=s, deviation_tol=deviation_tol, loads=loads,
                    time_s=time.perf_counter() - start, warnings=[warning] if warning else [])


def simulate_stage(scene):
    """Inflate and load a scene's rest membrane with the FEM; see :func:`compas_pneuform.api.simulate`."""
    start = time.perf_counter()
    scene = as_scene(scene)
    membrane = scene.membrane
    if membrane is None:
        raise SceneError("membrane: simulate needs the rest mesh of the membrane")
    material = scene.material or {}
    for field in ("E", "nu"):
        if field not in material:
            raise SceneError("material.{}: needed to simulate the membrane".format(field))
    keys, vertices, _, faces = mesh_arrays(membrane)
    scale, origin = scene.length_scale, scene.origin
    vertices = vertices * scale - origin  # the numerics run in metres, about scene.origin
    index = {key: i for i, key in enumerate(keys)}
    fixed = np.array(sorted(index[k] for k in scene.fixed_keys(membrane)), dtype=int)
    tri = triangulate(vertices, faces, scheme="shorter diagonal")
    triangles, owner = tri.triangles, tri.face
    written = [membrane.face_attribute(f, "thickness") for f in membrane.faces()]
    if scene.thickness is not None:
        face_thickness = np.asarray(scene.thickness, dtype=float)
    elif all(isinstance(t, (int, float)) and not isinstance(t, bool) for t in written):
        face_thickness = np.asarray(written, dtype=float)  # the rest membrane's own (a pipeline's *_rest.json)
    elif "thickness" in material:
        face_thickness = np.full(len(faces), float(material["thickness"]))
    else:
        raise SceneError("thickness: give per-face \"thickness\", a \"thickness\" attribute on every face of the "
                         "membrane or material.thickness (m)")
    # supports of a rest membrane written by the pipeline are held at their "anchor" (m), others where they are
    anchors = [membrane.vertex_attribute(keys[i], "anchor") for i in fixed]
    fixed_positions = np.array([np.asarray(a, dtype=float) * scale - origin if a is not None else vertices[i]
                                for a, i in zip(anchors, fixed)], dtype=float)
    settings = SimulateSettings.from_scene(scene)
    cables = scene_cables(cables_in_metres(scene), index, vertices)  # tension-only cables on the rest membrane, or None
    load, point_loads = scene.area_load, scene.point_loads(membrane)
    if load and membrane.attributes.get("concrete") == "dead" and membrane.attributes.get("area_load"):
        # a rest membrane written by the pipeline carries its concrete as a fixed mass per vertex (dead
        # load, N, for the pipeline's area load): scaled to this scene's concrete, not per current area
        dead = np.array([membrane.vertex_attribute(k, "concrete_load") or [0.0, 0.0, 0.0] for k in keys], dtype=float)
        dead *= load / float(membrane.attributes["area_load"])
        point_loads = dead if point_loads is None else np.asarray(point_loads, dtype=float) + dead
        load = 0.0
    check_pressure_side(vertices, faces, scene.pressure, source="membrane")
    try:
        result = simulate_membrane(
            rest_vertices=vertices, triangles=triangles, fixed=fixed, E=float(material["E"]), nu=float(material["nu"]),
            wrinkling=bool(material.get("wrinkling", STANDARD_MEMBRANE["wrinkling"])),
            thickness=face_thickness[owner], pressure=scene.pressure, area_load=load,
            membrane_density=scene.membrane_density, point_loads=point_loads,
            fixed_positions=fixed_positions.reshape(-1, 3), **(cables.solve_kwargs() if cables else {}),
            **settings.as_dict())
    except ConvergenceError as e:
        quality = face_quality(vertices, triangles.tolist())
        worst = int(np.argmin(quality))
        if quality[worst] < SLIVER_HINT:
            raise ConvergenceError("{}; the membrane has sliver triangles (worst: in face {}, 2 area / longest edge^2 = "
                                   "{:.2g}): remesh them or loosen settings.simulate.tol".format(
                                       one_line(e), list(membrane.faces())[owner[worst]], quality[worst]),
                                   iterations=e.iterations, residual=e.residual) from None
        raise
    if "state" in result.info:
        field = {k: result.info[k] for k in ("state", "wrinkle_direction", "wrinkled_area_ratio", "slack_area_ratio")}
    else:  # plain SVK: the faces that would wrinkle, by the same mixed criterion
        field = MembraneModel(rest_vertices=vertices, triangles=triangles, fixed=fixed, E=float(material["E"]),
                              nu=float(material["nu"])).tension_state(result.vertices)
    field["stress"] = np.asarray(result.stress, dtype=float)
    field["strain"] = principal_strains(vertices, result.vertices, triangles)
    return SimulateStage(scene=scene, keys=keys, vertices=vertices, faces=faces, fixed=fixed, triangles=triangles,
                         owner=owner, thickness=face_thickness, material={"E": float(material["E"]), "nu": float(material["nu"]),
                                   "wrinkling": bool(material.get("wrinkling", STANDARD_MEMBRANE["wrinkling"])),
                                   "strength": float(material.get("strength", STANDARD_MEMBRANE["strength"]))},
                         result=result, cables=cables, time_s=time.perf_counter() - start, field=field)


def cables_in_metres(scene):
    """The scene's cables with their rest lengths in metres."""
    if scene.length_scale == 1.0:
        return scene.cables
    out = []
    for cable in scene.cables:
        cable = dict(cable)
        rest = cable.get("rest_length")
        if isinstance(rest, (int, float)) and not isinstance(rest, bool):
            cable["rest_length"] = float(rest) * scene.length_scale
        elif isinstance(rest, (list, tuple)):
            cable["rest_length"] = [float(r) * scene.length_scale for r in rest]
        out.append(cable)
    return out


def material(scene):
    """The standard membrane of a scene: :data:`~compas_pneuform.constants.STANDARD_MEMBRANE` updated by its ``material``."""
    m = dict(STANDARD_MEMBRANE)
    m.update(scene.material or {})
    return m


def cable_selection(fit, settings, mat):
    """(rows of ``fit.edges``, kind of each) that become cables (:func:`~compas_pneuform.materialise.hybrid.select_cables`)."""
    return select_cables(vertices=fit.vertices, faces=fit.faces, edges=fit.edges, forces=fit.forces,
                         fixed=fit.fixed, keys=fit.keys, E=mat["E"],
                         thickness_max=float(settings.bounds[1]) * mat["thickness"],
                         strain_max=float(settings.strain_bounds[1]), edge_cables=settings.edge_cables,
                         crease_cables=settings.crease_cables, crease_angle=settings.crease_angle)


def hybrid_cables(fit, settings, mat, selection=None):
    """The cables of the hybrid materialisation (:mod:`compas_pneuform.materialise.hybrid`), or None;
    ``selection`` (rows, kinds) replaces :func:`cable_selection`."""
    rows, kind = cable_selection(fit, settings, mat) if selection is None else selection
    if not len(rows):
        return None
    return size_cables(rows, kind, vertices=fit.vertices, edges=fit.edges, forces=fit.forces,
                       strain=float(settings.cable_strain), safety_factor=float(settings.cable_safety_factor))


def materialise_stage(fit, settings, mat, say, coarse=None, cables=None, ties=None):
    """Initial materialisation (eqs 15-17), then the per-face optimisation (eq 18) and its
    max-deviation (power mean) ladder; see :func:`compas_pneuform.pipeline.run`.

    With cables (hybrid materialisation) the membrane's initial thickness is sized without the
    cable edges' forces (:func:`~compas_pneuform.materialise.hybrid.membrane_share`) and the
    cables' rest lengths are optimised with the thicknesses.

    ``coarse`` (the per-face stage of the coarser level and the
    :class:`~compas_pneuform.discrete.hierarchy.Coarsening` onto it): the per-face stage starts
    from that result carried over (:func:`~compas_pneuform.workflow.multilevel.prolonged_start`),
    with the last exponent of the ladder only and the coarse level's rest-offset bound; when that
    start has no equilibrium, the stage runs as without ``coarse``. ``cables`` (rows of
    ``fit.edges``, kinds) replaces the selection of the hybrid materialisation. ``ties`` (true,
    false or a list of vertex keys; default ``settings.ties``, ``"auto"`` meaning none here): the
    vertices tied to anchors on the ground (:func:`~compas_pneuform.materialise.hybrid.tie_vertices`);
    with ties the stage does not start from a coarser level."""
    t0 = time.perf_counter()
    scene, span_ = fit.scene, fit.span
    bounds = tuple(map(float, settings.bounds))
    cables = hybrid_cables(fit, settings, mat, cables)
    ties = settings.ties if ties is None else ties
    if ties is not False and ties != "auto":
        rows, ground = tie_vertices(fit.vertices, fit.fixed, fit.keys, ties)
        if len(rows):
            cables = add_ties(cables, rows, ground, vertices=fit.vertices)
            coarse = None
    forces = fit.forces if cables is None else membrane_share(vertices=fit.vertices, faces=fit.faces, edges=fit.edges,
                                                                forces=fit.forces, rows=cables.edge_index)
    init = initial_materialisation(forces, target_vertices=fit.vertices, faces=fit.faces, edges=fit.edges,
                                   fixed=fit.fixed, E=mat["E"], thickness=mat["thickness"], bounds=bounds,
                                   percentile=settings.percentile, network_vertices=fit.fitted_vertices,
                                   strain_bounds=tuple(map(float, settings.strain_bounds)))
    problem = MaterialiseProblem(
        target_vertices=fit.vertices, faces=fit.faces, fixed=fit.fixed, E=mat["E"], nu=mat["nu"],
        thickness=mat["thickness"], area_load=scene.area_load, concrete=settings.concrete,
        membrane_density=scene.membrane_density, smoothing=settings.smoothing,
        rest_smoothing=settings.rest_smoothing, objective=settings.objective,
        **({} if cables is None else {"cables": cables.edges, "cable_EA": cables.EA,
                                      "cable_rest_length": cables.rest_lengths, "cable_forces": cables.forces,
                                      "cable_force_weight": settings.cable_force_weight,
                                      "anchors": cables.anchors}),
        wrinkling=bool(mat["wrinkling"]),
        taut_weight=settings.taut_weight, taut_pretension=settings.taut_pretension, free_edges=settings.free_edges,
    )
    ga = settings.method == "ga"
    free_rest = settings.rest == "free" and not ga
    pressure_bounds = tuple(float(b) * scene.pressure for b in settings.pressure_bounds)
    bkw = {"strain_bounds": tuple(map(float, settings.strain_bounds)),
           "deviation_tol": float(settings.deviation_tol) * span_,
           # one bound of the rest offsets (m) for every stage, from the initial strain
           "rest_limit": float(settings.rest_bound) * init.strain * problem.h,
           "pressure_bounds": pressure_bounds if scene.pressure else None,
           "bounds": bounds, "optimise_pressure": settings.optimise_pressure, "tol": settings.tol,
           "change_tol": float(settings.change_tol), "change_window": int(settings.change_window),
           "precondition": bool(settings.precondition)}
    if cables is not None:  # the scale of each cable's rest-length variable: its working strain at the start
        bkw["cable_strain"] = np.where(cables.edge_rows, np.maximum(cables.forces / cables.EA, 1e-4),
                                       float(settings.tie_range))
    say.begin("initial")
    ev0, tau0, strain0, pressure0, repair = repaired_start(problem, init, scene.pressure, settings, say,
                                                           free_boundary(fit), fit.keys)
    initial_field = problem.tension_field(ev0.vertices, problem.rest_vertices(strain0))
    d0 = float(problem.surface_deviation(ev0.vertices).max())
    say("materialise", "initial materialisation: r = {:.5f}, max deviation {:.4g} m{}".format(
        1.0 / (1.0 + strain0), d0, "" if cables is None else ", {} cables ({} at free edges, {} at creases, {} ties)".format(
            len(cables.kind), cables.kind.count("edge"), cables.kind.count("crease"), cables.kind.count("tie"))))
    say.begin("materialise")
    laddered = float(settings.norm) != 2.0 and int(settings.norm_maxiter) > 0 and not ga
    norm = float(settings.norm)
    if coarse is not None:
        initial_state = problem.state  # the initial design's equilibrium: the warm start if the coarse start fails
        finished = finish_from_coarse(problem, coarse, settings, bkw, free_rest, laddered, say)
        if finished is None:
            problem.warm_start(*initial_state)
        else:
            return MaterialiseStage(problem=problem, init=init, initial_deviation=d0,
                                    sum_of_squares=coarse[0].sum_of_squares, result=finished[0],
                                    norms=[norm if laddered else 2.0], bounds=finished[1],
                                    time_s=time.perf_counter() - t0, repair=repair, cables=cables,
                                    initial_field=initial_field, from_coarse=True)
    # the eq 18 stage and the rungs below the last exponent only start the next rung: rung_tol
    rung_tol = float(settings.rung_tol) if laddered else 0.0
    opt = optimise(problem, thickness0=tau0, strain0=strain0, pressure0=pressure0,
                   method=settings.method, maxiter=settings.maxiter, free_rest=free_rest,
                   popsize=settings.popsize, rung_tol=rung_tol, **bkw)
    say("materialise", "materialise ({}): max deviation {:.4g} m in {:.1f} s".format(opt.method, opt.max_deviation, opt.time_s))
    opt_sq = opt

    def per_face(res, P):
        return optimise(problem, thickness0=res.relative_thickness, strain0=res.strain, pressure0=res.pressure,
                        maxiter=int(settings.norm_maxiter), free_rest=free_rest, offset0=res.rest_offset,
                        norm=P, cable_rest0=res.cable_rest_length, rung_tol=rung_tol if P < norm else 0.0, **bkw)

    if laddered:
        opt, norms = ladder([P for P in exponents(settings) if P > 2.0], per_face, opt, say, "materialise")
    else:
        norms = [2.0]
    return MaterialiseStage(problem=problem, init=init, initial_deviation=d0, sum_of_squares=opt_sq, result=opt,
                            norms=norms, bounds=bkw, time_s=time.perf_counter() - t0, repair=repair,
                            cables=cables, initial_field=initial_field)


#: Message of a fine per-face stage stopped by ``settings.materialise.coarse_finish``.
COARSE_MESSAGE = "max deviation {:.4g} m <= the coarser level's {:.4g} m"


def finish_from_coarse(problem, coarse, settings, bkw, free_rest, laddered, say):
    """The per-face stage from the coarser level's result carried over; None (and a line) when that
    start has no FEM equilibrium or the stage cannot move from it; otherwise (result, the stage's
    keyword bounds)."""
    stage, c = coarse
    kw = dict(bkw, rest_limit=stage.bounds["rest_limit"])  # one offset bound for every level
    start = prolonged_start(c, stage, problem, free_rest=free_rest, rest_limit=kw["rest_limit"])
    if start is None:
        return None
    try:
        problem.equilibrium(start.relative_thickness, start.strain, start.pressure, offset=start.rest_offset,
                            x0=start.vertices, cable_rest_length=start.cable_rest_length)
    except PneuformError as e:
        say("materialise", "the coarse level's result has no equilibrium on the fine mesh ({}): the per-face stage "
            "starts from the initial materialisation".format(one_line(e)))
        return None
    # the iterations the whole ladder would have had (eq 18 stage and every rung), in one stage
    budget = int(settings.maxiter) + (int(settings.norm_maxiter) * len([P for P in exponents(settings) if P > 2.0])
                                      if laddered else 0)
    # the optimisation happened on the coarse mesh: the fine stage ends once it carries the converged
    # coarse level's quality over (max deviation no worse), unless told to run on to the objective-change test
    bar = float(stage.result.max_deviation) if settings.coarse_finish and stage.result.converged else 0.0
    opt = optimise(problem, thickness0=start.relative_thickness, strain0=start.strain, pressure0=start.pressure,
                   maxiter=budget, free_rest=free_rest,
                   offset0=start.rest_offset, norm=float(settings.norm) if laddered else 2.0,
                   cable_rest0=start.cable_rest_length, first_step=float(settings.coarse_first_step),
                   **dict(kw, deviation_tol=max(kw["deviation_tol"], bar)))
    if opt.criterion == "deviation" and bar > kw["deviation_tol"]:
        opt = opt._replace(criterion="coarse_deviation", message=COARSE_MESSAGE.format(opt.max_deviation, bar))
    h = opt.history
    if opt.criterion != "coarse_deviation" and not (len(h) and h[-1] < (1.0 - float(settings.change_tol)) * h[0]):
        # ended without lowering its objective by change_tol: a start L-BFGS-B cannot move from
        # (every line search failed, or it stalled) is no optimum, and the stage starts afresh
        say("materialise", "the per-face stage did not move from the coarse level's result ({}, {} iterations): it "
            "starts from the initial materialisation".format(" ".join(str(opt.message).split()), opt.iterations))
        return None
    say("materialise", "materialise from the coarse level ({}{}): max deviation {:.4g} m in {:.1f} s".format(
        opt.method, ", P = {:g}".format(float(settings.norm)) if laddered else "", opt.max_deviation, opt.time_s))
    return opt, kw


def slack_edge_cables(cables, result, ratio=0.5):
    """(count below ``ratio``, count, min, max) of FEM force / fitted force over the free-edge cables
    with a fitted force when some carry less than ``ratio`` of it at ``result``; otherwise None."""
    if cables is None or result.cable_forces is None:
        return None
    edge = np.array([k == "edge" for k in cables.kind], dtype=bool) & (cables.forces > 0)
    if not edge.any():
        return None
    r = np.asarray(result.cable_forces, dtype=float)[edge] / cables.forces[edge]
    low = int(np.sum(r < ratio))
    return (low, int(edge.sum()), float(r.min()), float(r.max())) if low else None


def free_boundary(fit):
    """Indices of the free vertices of the fit on a free edge (an edge of one face only)."""
    return set(boundary(fit.faces, fit.fixed)[1].tolist())


class CoarsePlan:
    """The coarser levels of a scene (coarse to fine, :mod:`~compas_pneuform.workflow.multilevel`)
    and their fits: ``levels`` finest first, ``fits`` one per level, ``q0`` the start force
    densities of the scene's own fit (N/m), ``records`` one dict per level, coarsest first."""

    def __init__(self, levels, fits, q0, records):
        self.levels, self.fits, self.q0, self.records = levels, fits, q0, records


def level_reporter(say, level, faces):
    return Reporter(lambda stage, message: say(stage, "level {} ({} faces): {}".format(level, faces, message)))


def coarse_plan(scene, ms, say):
    """Fit each coarser level of a scene, coarsest first, each from the force densities of the one
    below; None when the target is no subdivision, coarse to fine is off, or a coarse fit fails
    (then the scene is solved on its own mesh, with a warning)."""
    tied = ms.ties is not False and ms.ties != "auto"  # ties start on the finest level
    chain = levels(scene, ms.coarse_faces) if ms.coarse_to_fine and ms.method != "ga" and not tied else []
    if not chain:
        return None
    fits, records, below = [None] * len(chain), [], None
    for j in reversed(range(len(chain))):
        lscene = chain[j].scene
        faces = lscene.target.number_of_faces()
        try:
            q0 = None if below is None else carried_forcedensities(below, chain[j + 1].coarsening, lscene)
            fit = fit_from(lscene, q0, say=say)
        except PneuformError as e:
            say("fit", "warning: the fit of the coarse level of {} faces failed ({}); the scene is solved on its own "
                "mesh".format(faces, one_line(e)))
            return None
        level_reporter(say, len(chain) - 1 - j, faces)("fit", "fit: max deviation {:.4g} m in {:.1f} s".format(
            float(np.max(fit.result.deviation)), fit.time_s))
        fr = fit.result
        records.append({"faces": faces, "fit": {"converged": bool(fr.converged), "iterations": int(fr.iterations),
                                                "max_deviation_ratio": float(np.max(fr.deviation)) / fit.span,
                                                "time_s": fit.time_s}})
        fits[j], below = fit, fit
    return CoarsePlan(chain, fits, carried_forcedensities(below, chain[0].coarsening, scene), records)


def coarse_materialise(plan, fit, ms, mat, say):
    """The per-face stage of each coarser level, coarsest first, each started from the one below,
    all with the cables the scene's own fit selects (restricted to each level's edges).

    Returns (per-face stage of the level below the scene, its Coarsening), or None (and a warning)
    when a level fails; ``plan.records`` gain each level's ``materialise`` section.
    """
    given = cable_selection(fit, ms, mat)
    selections, edges = [], fit.edges
    for level, lfit in zip(plan.levels, plan.fits):  # finest first
        given = restricted_cables(level.coarsening, edges, given, lfit.edges)
        selections.append(given)
        edges = lfit.edges
    below = None
    for j in reversed(range(len(plan.levels))):
        lfit = plan.fits[j]
        record = plan.records[len(plan.levels) - 1 - j]
        lsay = level_reporter(say, len(plan.levels) - 1 - j, record["faces"])
        start = time.perf_counter()
        try:
            mstage = materialise_stage(lfit, ms, mat, lsay, coarse=None if below is None else
                                       (below, plan.levels[j + 1].coarsening), cables=selections[j])
        except PneuformError as e:
            say("materialise", "warning: the coarse level of {} faces failed ({}); the scene is materialised from its own "
                "initial design".format(record["faces"], one_line(e)))
            record["error"] = one_line(e)
            return None
        mr = mstage.result
        record.update({"fem_triangles": len(mstage.problem.tri.triangles), "cables": len(selections[j][0]),
                       "materialise": {"converged": bool(mr.converged), "iterations": int(mr.iterations),
                                       "max_deviation_ratio": float(mr.max_deviation) / lfit.span,
                                       "time_s": time.perf_counter() - start}})
        below = mstage
    return below, plan.levels[0].coarsening


#: Carried force densities without an equilibrium are scaled to put the load at 1 / this of their ceiling.
CEILING_MARGIN = 1.1


def fit_from(scene, q0, progress=False, say=None):
    """:func:`fit_stage` from the force densities ``q0`` carried over from a coarser level (None: the
    fit's own start). Where the carried values leave the finer network without an FDM equilibrium
    (short of the pressure somewhere: the fitted coarse network can sit near its load ceiling), they
    are scaled so that the load lies at 1 / :data:`CEILING_MARGIN` of their ceiling (the FDM
    equilibrium of s q under the loads is that of q under the loads / s, so the ceiling scales with
    s) and the fit starts from those; if that fails too, the fit starts on its own. Each says so in a
    line to ``say``."""
    tell = say if say is not None else (lambda stage, message: None)
    if q0 is not None:
        q0 = np.asarray(q0, dtype=float)
        try:
            return fit_stage(scene, progress=progress, q0=q0)
        except NoEquilibriumError as e:
            load = scene.pressure or area_load(scene)
            if e.limit and e.limit > 0 and load:
                s = CEILING_MARGIN * abs(load) / e.limit
                tell("fit", "the force densities of the coarser level have no equilibrium on this mesh ({}): the fit "
                     "starts from them scaled by {:.4g}".format(one_line(e), s))
                try:
                    return fit_stage(scene, progress=progress, q0=s * q0)
                except NoEquilibriumError as e2:
                    e = e2
            tell("fit", "the force densities of the coarser level have no equilibrium on this mesh ({}): the fit "
                 "starts on its own".format(one_line(e)))
    return fit_stage(scene, progress=progress)



def carried_forcedensities(coarse_fit, c, scene):
    """The coarse fit's force densities carried over to the edges of ``scene``'s target (N/m)."""
    return prolonged_forcedensities(c, coarse_fit.edges, coarse_fit.forcedensities, mesh_arrays(scene.target)[2])


def with_ties(fit, ms, mat, say, mstage, gstage, materials):
    """``settings.materialise.ties: "auto"``: the grouped membrane ``gstage`` missed the target after a
    converged per-face stage, so the stages run again with every free vertex tied to the ground
    (:mod:`~compas_pneuform.materialise.hybrid`); the result with the lower grouped max deviation is
    kept (the stages as they were when the ties do not lower it, or fail)."""
    span_, target = fit.span, float(ms.target_ratio) * fit.span
    rows, _ = tie_vertices(fit.vertices, fit.fixed, fit.keys, True)
    if not len(rows):
        return mstage, gstage
    say("materialise", "the grouped membrane misses the target ({:.3%} of span > {:.3%}): materialise again with {} "
        "ties to the ground".format(gstage.result.max_deviation / span_, float(ms.target_ratio), len(rows)))
    try:
        tied = materialise_stage(fit, ms, mat, say, ties=True)
        tied.levels = mstage.levels
        tgroup = group_stage(tied, materials, ms, say, target=target)
    except PneuformError as e:
        say("grouped", "with ties: {}; the result without ties is kept".format(one_line(e)))
        return mstage, gstage
    if not tgroup.result.max_deviation < gstage.result.max_deviation:
        say("grouped", "ties did not lower the grouped max deviation ({:.4g} m, without: {:.4g} m): the result without "
            "ties is kept".format(tgroup.result.max_deviation, gstage.result.max_deviation))
        return mstage, gstage
    say("grouped", "with ties: grouped max deviation {:.4g} m ({:.3%} of span; without: {:.3%})".format(
        tgroup.result.max_deviation, tgroup.result.max_deviation / span_, gstage.result.max_deviation / span_))
    return tied, tgroup


def run_pipeline(scene, *, settings=None, progress=False, on_stage=None):
    """fit -> initial -> optimise -> group of a scene, without any file.

    Parameters
    ----------
    scene : :class:`~compas_pneuform.scene.FormworkScene`, str or dict
    settings : dict, optional
        Overrides of the scene's ``settings["materialise"]``.
    progress : bool or callable
        See :class:`Reporter`.
    on_stage : callable, optional
        ``on_stage(stage, fraction)`` as each of the first four :data:`STAGES` begins.

    Returns
    -------
    :class:`~compas_pneuform.workflow.stages.PipelineResult`
    """
    start = time.perf_counter()
    scene = as_scene(scene)
    ms = MaterialiseSettings.from_scene(scene, settings)
    mat = material(scene)
    say = Reporter(progress, on_stage)
    say.begin("fit")
    plan = coarse_plan(scene, ms, say)
    fit = fit_from(scene, None if plan is None else plan.q0, progress, say)
    dev = float(np.max(fit.result.deviation))  # m (the report is in the scene's units)
    say("fit", "fit: max deviation {:.4g} m ({:.3%} of span)".format(dev, dev / fit.span if fit.span else 0.0))
    stage, mstage = "initial", None
    try:
        coarse = None if plan is None else coarse_materialise(plan, fit, ms, mat, say)
        mstage = materialise_stage(fit, ms, mat, say, coarse=coarse)
        mstage.levels = None if plan is None else plan.records
        stage = "group"
        say.begin("group")
        gstage = group_stage(mstage, int(scene.materials), ms, say, target=float(ms.target_ratio) * fit.span)
        # a converged per-face optimum that misses: the membrane cannot form the target by itself
        if (ms.ties == "auto" and mstage.result.converged
                and gstage.result.max_deviation > float(ms.target_ratio) * fit.span):
            mstage, gstage = with_ties(fit, ms, mat, say, mstage, gstage, int(scene.materials))
    except StageFailure as e:
        e.partial["fit"] = fit
        raise
    except (ConvergenceError, NoEquilibriumError) as e:  # a solver failed later: the same one line, what there is kept
        partial = {"fit": fit} if mstage is None else {"fit": fit, "materialise": mstage, "settings": ms}
        raise StageFailure("{}: {}".format("materialise" if stage == "initial" else stage, one_line(e)),
                           stage="materialise" if stage == "initial" else stage, partial=partial) from None
    cables = cable_net(edges=fit.edges, forces=fit.forces, lengths=fit.lengths, EA=float(ms.cable_EA))
    problem = mstage.problem
    fields = {"initial": mstage.initial_field}
    for tag, res in (("materialise", mstage.result), ("grouped", gstage.result)):
        fields[tag] = problem.tension_field(res.vertices, res.rest_vertices)
    for tag, field in fields.items():
        peak = float(np.max(field["stress"])) if field["stress"].size else 0.0
        if peak > float(mat["strength"]):
            say(tag, "warning: {} membrane: largest principal stress {:.3g} MPa exceeds material.strength {:.3g} MPa "
                "(utilisation {:.2f})".format(tag, peak / 1e6, float(mat["strength"]) / 1e6, peak / float(mat["strength"])))
    slack = slack_edge_cables(mstage.cables, gstage.result)
    if slack is not None:
        say("grouped", "warning: {} of {} free-edge cables carry less than half their fitted force (FEM / fitted force "
            "{:.2f} to {:.2f}) at {:.4g} Pa (scene: {:.4g} Pa): the membrane beside them carries the boundary force "
            "(settings.materialise.cable_force_weight > 0 holds the cables at their fitted forces)".format(
                *slack, gstage.result.pressure, scene.pressure))
    return PipelineResult(scene=scene, settings=ms, material=mat, fit=fit, materialise=mstage, grouped=gstage,
                          cables=cables, time_s=time.perf_counter() - start, fields=fields)
