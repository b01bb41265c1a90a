"""Reports of the stages: plain JSON (SI units: m, N, Pa; ratios relative to the span; the lengths
go into the scene's ``units`` in :mod:`~compas_pneuform.workflow.units`, which adds ``"units"``).

Every stage says ``converged`` (its solver met its stopping criterion, named in ``criterion``; see
:func:`~compas_pneuform.materialise.optimise`), ``met`` (its max deviation is within
``settings.materialise.target_ratio`` of the span, default 0.005) and, in ``message``, why it
stopped in words (e.g. ``"not converged: iteration limit (100)"``).

Every deviation is the distance to the target surface of
:class:`~compas_pneuform.discrete.surface.TargetSurface` (``"surface"`` names its triangulation).
"""

import numpy as np

from ..materialise.catalogue import CATALOGUE
from ..discrete.arrays import SPAN_DEFINITION
from ..discrete.boundary import boundary, closest_on_segments
from ..discrete.triangulation import SCHEME
from .settings import FitSettings
from .settings import MaterialiseSettings

__all__ = ["fit_report", "simulate_report", "pipeline_report", "failure_report", "hybrid_cables_report",
           "hybrid_cable_records"]

FIXED_EDGES_NOTE = "edges between two supports do not change the equilibrium: not optimised, q kept at its start value"
SURFACE = "target, {} triangulation".format(SCHEME)


def ratio(value, span):
    return value / span if (span > 0 and value is not None) else None


def target_ratio(scene):
    """``settings.materialise.target_ratio`` of a scene (fraction of the span a result must meet)."""
    return float(scene.settings_for("materialise").get("target_ratio", MaterialiseSettings.target_ratio))


def rim_deviation(vertices, faces, fixed, X):
    """Largest distance (m) of the free boundary vertices at the positions ``X`` (rows as ``vertices``)
    to the target's boundary (the polylines of its edges of one face), or None without a free
    boundary. The deviations measure the distance to the target *surface*, along which a free edge
    can slide; this measures how far the edge of the membrane lies from the edge of the design."""
    rim, free = boundary(faces, fixed)
    if not len(free):
        return None
    V = np.asarray(vertices, dtype=float)
    return float(closest_on_segments(np.asarray(X, dtype=float)[free], V[rim[:, 0]], V[rim[:, 1]])[1].max())


def met(value, span, target):
    """A stage met the target: its max deviation is within ``target`` x span (None without a deviation)."""
    r = ratio(value, span)
    return None if r is None else bool(r <= target)


#: Optimiser messages of a stop at an iteration limit (scipy's L-BFGS-B and differential evolution).
LIMIT_MESSAGES = ("ITERATIONS REACHED LIMIT", "F,G EVALUATIONS EXCEEDS LIMIT", "MAXIMUM NUMBER OF ITERATIONS")


def stage_message(converged, message, iterations):
    """A stage's message in its own words: the optimiser's message when converged, else
    ``"not converged: iteration limit (N)"`` (N iterations made), ``"not converged: line search
    failed"`` (L-BFGS-B ABNORMAL_TERMINATION_IN_LNSRCH) or ``"not converged: <optimiser's message>"``."""
    message = str(message)
    if converged:
        return message
    upper = message.upper()
    if any(m in upper for m in LIMIT_MESSAGES):
        return "not converged: iteration limit ({})".format(int(iterations))
    if "ABNORMAL" in upper:
        return "not converged: line search failed (no descent along the search direction)"
    return "not converged: " + message


def fit_message(stage):
    """The fit's stopping reason in words."""
    result = stage.result
    if result.converged:
        return "converged: {}".format(result.criterion)
    if not result.stationary and int(result.iterations) >= int(FitSettings.from_scene(stage.scene).maxiter):
        return "not converged: iteration limit ({})".format(int(result.iterations))
    if not result.stationary:
        return "not converged: stopped before the objective was stationary"
    return "not converged: the fitted force densities fail their equilibrium check"


def fit_warnings(result):
    cert, warnings = result.certificate, []
    if not result.stationary:
        warnings.append("the fit stopped before the objective was stationary (stationarity {:.3g} > gtol): "
                        "not converged".format(result.stationarity))
    if cert.equilibrium is None:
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
    return warnings


def fit_report(stage):
    """The fit's report; see :func:`compas_pneuform.api.fit`."""
    result, s = stage.result, stage.span
    deviation = np.asarray(result.deviation)
    free = np.setdiff1d(np.arange(len(stage.keys)), stage.fixed)
    max_dev = float(deviation.max()) if len(deviation) else 0.0
    q, forces = stage.forcedensities, stage.forces
    cert = result.certificate
    check = cert.equilibrium
    target = target_ratio(stage.scene)
    return {
        "converged": bool(result.converged),
        "met": met(max_dev, s, target),
        "target_ratio": target,
        "message": fit_message(stage),
        "fit_converged": bool(result.stationary),
        "warnings": list(getattr(stage, "warnings", [])) + fit_warnings(result),
        "iterations": int(result.iterations),
        "outer_iterations": int(result.outer_iterations),
        "stationarity": float(result.stationarity),
        "criterion": result.criterion,
        "deviation_tol": stage.deviation_tol,
        "check_start": cert.start,
        "branch": cert.branch,
        "inflation_mismatch": cert.inflation_mismatch,
        "fixed_edges": int(len(result.fixed_edges)),
        "fixed_edges_note": FIXED_EDGES_NOTE,
        "max_deviation": max_dev,
        "mean_deviation": float(deviation[free].mean()) if len(free) else 0.0,
        "span": s,
        "max_deviation_ratio": max_dev / s if s > 0 else None,
        "surface": SURFACE,
        "effects": stage.scene.effect_types,
        "time_s": stage.time_s,
        "fit_time_s": float(getattr(result, "time_s", float("nan"))),
        "objective": float(result.objective),
        "gradient_norm": float(result.gradient_norm),
        "residual": float(result.equilibrium.residual),
        "equilibrium_iterations": int(check.iterations) if check is not None else None,
        "load_steps": int(check.load_steps) if check is not None else None,
        "equilibrium_mismatch": cert.mismatch,
        "equilibrium_error": cert.error,
        "pressure": stage.loads["pressure"],
        "area_load": stage.loads["area_load"],
        "span_definition": SPAN_DEFINITION,
        "vertices": len(stage.keys),
        "edges": len(stage.edges),
        "faces": len(stage.faces),
        "supports": len(stage.fixed),
        "q_min": float(q.min()) if len(q) else None,
        "q_max": float(q.max()) if len(q) else None,
        "force_max": float(forces.max()) if len(forces) else None,
    }


def simulate_report(stage):
    """The simulation's report; see :func:`compas_pneuform.api.simulate`."""
    result, scene = stage.result, stage.scene
    stress = np.asarray(result.stress, dtype=float).reshape(len(stage.triangles), -1)
    displacement = np.linalg.norm(np.asarray(result.vertices) - stage.vertices, axis=1)
    report = {
        "converged": bool(result.converged),
        "iterations": int(result.iterations),
        "residual": float(result.residual),
        "load_steps": int(result.load_steps),
        "effects": scene.effect_types,
        "time_s": stage.time_s,
        "fem_time_s": float(result.time_s),
        "load_factor": float(result.load_factor),
        "residual_history": [float(r) for r in getattr(result, "residual_history", [])],
        "pressure": scene.pressure,
        "area_load": scene.area_load,
        "vertices": len(stage.keys),
        "triangles": len(stage.triangles),
        "triangulation": "shorter diagonal",
        "supports": len(stage.fixed),
        "max_displacement": float(displacement.max()) if len(displacement) else 0.0,
        "stress_max": float(stress.max()) if stress.size else None,
    }
    if stage.cables:
        report["cables"] = stage.cables.report(result)
    if stage.field is not None:
        report["wrinkling"] = bool(stage.material.get("wrinkling", True))
        report.update(tension_section(stage.field, stage.material["strength"], stage.owner))
    return report


def tension_section(field, strength, owner=None):
    """Tension field and utilisation of one FEM state (``field`` as of
    :meth:`~compas_pneuform.materialise.MaterialiseProblem.tension_field`; ``strength`` Pa).

    ``utilisation`` is the largest principal membrane stress over ``strength``; its ``worst_triangle``
    (FEM triangle index; ``worst_face`` its face) carries it. Above 1 a warning is listed.
    """
    stress, strain = np.asarray(field["stress"], float), np.asarray(field["strain"], float)
    worst = int(np.argmax(stress.max(axis=1))) if stress.size else None
    peak = float(stress.max()) if stress.size else 0.0
    value = peak / float(strength)
    util = {"value": value, "max_stress": peak, "max_strain": float(strain.max()) if strain.size else 0.0,
            "strength": float(strength), "worst_triangle": worst,
            "worst_face": None if (worst is None or owner is None) else int(owner[worst]), "exceeded": bool(value > 1.0)}
    warnings = []
    if value > 1.0:
        warnings.append("the largest principal stress {:.4g} Pa (triangle {}) exceeds material.strength {:.4g} Pa: "
                        "utilisation {:.3g}".format(peak, worst, float(strength), value))
    section = {"wrinkled_area_ratio": float(field["wrinkled_area_ratio"]), "slack_area_ratio": float(field["slack_area_ratio"]),
               "utilisation": util, "warnings": warnings}
    if "taut_penalty" in field:
        section["taut_penalty"] = float(field["taut_penalty"])
    return section


def fem_section(res, span, target):
    """The common section of a materialisation stage (``materialise``, ``grouped``); ``target`` the
    target ratio of ``met``."""
    return {
        "converged": bool(res.converged),
        "met": met(res.max_deviation, span, target),
        "target_ratio": target,
        "max_deviation": res.max_deviation,
        "mean_deviation": float(np.mean(res.deviation)),
        "span": span,
        "max_deviation_ratio": ratio(res.max_deviation, span),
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
        "message": stage_message(res.converged, res.message, res.iterations),
        "criterion": res.criterion,
        "optimiser_message": str(res.message),
        "time_s": res.time_s,
    }


def hybrid_cable_records(result):
    """One record per cable of the grouped hybrid materialisation (``edge_cables.json``), or None.

    ``vertices`` the two vertex keys (a tie: the one it holds, and ``anchor`` [x, y, z] its anchor in the
    scene's coordinates and units), ``kind`` (edge / crease / given / tie), ``size`` the cord's name,
    ``diameter`` m, ``EA`` N, ``rest_length`` m (to cut), ``length`` m (at equilibrium),
    ``force`` N, ``fitted_force`` N, ``strain`` (l - l0) / l0, ``working_load`` N and
    ``utilisation`` force / working load (``overloaded`` when above 1).
    """
    sel, grp, cords = result.materialise.cables, result.grouped.result, result.grouped.cords
    if sel is None or cords is None:
        return None
    keys, sf = result.fit.keys, float(result.settings.cable_safety_factor)
    out = []
    scene = result.scene
    for j, (u, v) in enumerate(sel.edges):
        cord = CATALOGUE[int(cords[j])]
        F, l0, e = float(grp.cable_forces[j]), float(grp.cable_rest_length[j]), float(grp.cable_strain[j])
        wl = cord.working_load(sf)
        where = {"vertices": [keys[int(u)]], "anchor": ((sel.anchors[-1 - int(v)] + scene.origin) / scene.length_scale
                                                        ).tolist()} if v < 0 else {"vertices": [keys[int(u)], keys[int(v)]]}
        out.append({**where, "kind": sel.kind[j], "size": cord.name,
                    "diameter": cord.diameter, "EA": float(grp.cable_EA[j]), "rest_length": l0, "length": l0 * (1.0 + e),
                    "force": F, "fitted_force": float(sel.forces[j]), "strain": e, "working_load": wl,
                    "utilisation": F / wl, "overloaded": bool(F > wl)})
    return out


def hybrid_cables_report(result):
    """The ``cables.hybrid`` section of ``report.json``: the cables of the grouped membrane + cables.

    ``count``, ``edge`` / ``crease`` / ``given`` / ``tie`` counts, ``sizes`` (one record per standard cord:
    name, diameter m, EA N, breaking load N, working load N, count, length m), ``total_length`` m
    (rest lengths), ``max_force`` N, ``max_strain``, ``utilisation_max`` (force / working load),
    ``overloaded`` (indices of the cables above their working load), ``safety_factor``,
    ``edge_force_ratio_max`` (max over free-edge cables of |FEM force / fitted force - 1|), the
    ``catalogue`` and ``file`` (per-cable records). None without cables.
    """
    records = hybrid_cable_records(result)
    if records is None:
        return None
    cords = result.grouped.cords
    sizes = []
    for i in sorted(set(int(c) for c in cords)):
        cord = CATALOGUE[i]
        mine = [r for r, c in zip(records, cords) if int(c) == i]
        sizes.append({"size": cord.name, "diameter": cord.diameter, "EA": cord.EA, "breaking_load": cord.breaking_load,
                      "working_load": cord.working_load(result.settings.cable_safety_factor), "count": len(mine),
                      "length": float(sum(r["rest_length"] for r in mine))})
    edge = [r for r in records if r["kind"] == "edge" and r["fitted_force"] > 0]
    return {
        "count": len(records),
        "edge": sum(r["kind"] == "edge" for r in records),
        "crease": sum(r["kind"] == "crease" for r in records),
        "given": sum(r["kind"] == "given" for r in records),
        "tie": sum(r["kind"] == "tie" for r in records),
        "sizes": sizes,
        "total_length": float(sum(r["rest_length"] for r in records)),
        "max_force": float(max(r["force"] for r in records)),
        "max_strain": float(max(r["strain"] for r in records)),
        "utilisation_max": float(max(r["utilisation"] for r in records)),
        "overloaded": [j for j, r in enumerate(records) if r["overloaded"]],
        "safety_factor": float(result.settings.cable_safety_factor),
        "edge_force_ratio_max": float(max(abs(r["force"] / r["fitted_force"] - 1.0) for r in edge)) if edge else None,
        "catalogue": "steel wire rope 6x36WS-IWRC 1770 (EN 12385-4), see compas_pneuform.materialise.catalogue",
    }


def pipeline_report(result, files=None):
    """The report of ``pneuform run`` (``report.json``); see :func:`compas_pneuform.pipeline.run`."""
    span, problem, mat = result.span, result.problem, result.material
    m, g = result.materialise, result.grouped
    init, opt, grp, sq = m.init, m.result, g.result, m.sum_of_squares
    k = len(grp.group_thickness)
    target = float(result.settings.target_ratio)
    grouped = fem_section(grp, span, target)
    grouped.update({
        "materials": int(k),
        "group_thickness": [float(x) for x in grp.group_thickness],
        "group_thickness_m": [float(x) * mat["thickness"] for x in grp.group_thickness],
        "group_area": [float(problem.area[grp.labels == j].sum()) for j in range(k)],
        "max_deviation_before_reoptimisation": g.deviation_before,
        "max_deviation_ratio_before_reoptimisation": ratio(g.deviation_before, span),
        "split_collapsed": g.split,
        "time_s": g.time_s,
        "norm_stages": g.norms,
    })
    materialise = fem_section(opt, span, target)
    fit = result.fit
    for section, res in ((materialise, opt), (grouped, grp)):
        rim = rim_deviation(fit.vertices, fit.faces, fit.fixed, res.vertices)
        section.update({"rim_deviation": rim, "rim_deviation_ratio": ratio(rim, span)})
    materialise.update({"time_s": m.time_s, "norm_stages": m.norms, "levels": list(m.levels or []),
                        "sum_of_squares": {"max_deviation": sq.max_deviation, "max_deviation_ratio": ratio(sq.max_deviation, span),
                                           "iterations": sq.iterations, "converged": bool(sq.converged),
                                           "criterion": sq.criterion,
                                           "time_s": sq.time_s}})
    pressure = result.scene.pressure
    initial = {"r": init.r, "strain": init.strain, "pressure": pressure,
               "thickness_min": float(init.relative_thickness.min()),
               "thickness_max": float(init.relative_thickness.max()),
               "max_deviation": m.initial_deviation, "max_deviation_ratio": ratio(m.initial_deviation, span),
               "met": met(m.initial_deviation, span, target), "target_ratio": target,
               "repair": getattr(m, "repair", None)}
    if result.fields is not None:
        for section, tag in ((initial, "initial"), (materialise, "materialise"), (grouped, "grouped")):
            section.update(tension_section(result.fields[tag], mat["strength"], problem.tri.face))
    cables = result.cables
    report = {
        "fit": fit_report(result.fit),  # in metres here: the whole report goes into the scene's units at once
        "initial": initial,
        "materialise": materialise,
        "grouped": grouped,
        "cables": {"EA": float(result.settings.cable_EA), "count": len(result.fit.edges),
                   "total_rest_length": float(cables.rest_lengths.sum()),
                   "strain_max": float(cables.strain.max()), "hybrid": hybrid_cables_report(result)},
        "material": {"E": float(mat["E"]), "nu": float(mat["nu"]), "thickness": float(mat["thickness"]),
                     "Et": float(mat["E"] * mat["thickness"]), "wrinkling": bool(mat["wrinkling"]),
                     "strength": float(mat["strength"])},
        "effects": result.scene.effect_types,
        "triangulation": "{} ({} FEM vertices, {} triangles)".format(SCHEME, len(problem.tri.vertices), len(problem.tri.triangles)),
        "surface": SURFACE,
        "time_s": result.time_s,
        "converged": result.converged,
        "met": bool(grouped["met"]),
        "target_ratio": target,
        "warnings": list(result.fit.warnings) + ([] if grouped["met"] else [
            "the grouped membrane misses the target: max deviation {:.3%} of the span > target_ratio {:.3%}".format(
                grouped["max_deviation_ratio"], target)]) + ([] if not (grouped["rim_deviation_ratio"] or 0) > target else [
            "the grouped membrane's free edge lies up to {:.3%} of the span from the target's boundary (rim_deviation; "
            "it slides along the surface, which max_deviation does not measure)".format(grouped["rim_deviation_ratio"])]),
    }
    if files is not None:
        report["files"] = dict(files)
    return report


def failure_report(failure):
    """The report of a pipeline that stopped at a failed stage (``report.json``): the fit's report,
    ``failed`` (``stage``, ``error``: one line, ``vertices``: keys of the region) and
    ``converged``/``met`` false (lengths in metres; see :mod:`~compas_pneuform.workflow.units`)."""
    fit = failure.partial.get("fit")
    report = {"fit": fit_report(fit)} if fit is not None else {}
    m = failure.partial.get("materialise")
    if m is not None:  # the group stage failed: the per-face result is kept
        report["materialise"] = fem_section(m.result, fit.span, float(failure.partial["settings"].target_ratio))
    report.update({
        "failed": {"stage": failure.stage, "error": " ".join(str(failure).split()), "vertices": list(failure.vertices)},
        "converged": False,
        "met": False,
        "warnings": (list(fit.warnings) if fit is not None else []) + ["the {} stage failed: {}".format(
            failure.stage, " ".join(str(failure).split()))],
    })
    return report
