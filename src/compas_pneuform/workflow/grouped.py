"""The grouped stage: the per-face thickness grouped into k materials, then the group thicknesses,
r and p (and the free rest shape) re-optimised with the assignment fixed. SI units."""

import time

import numpy as np

from ..errors import PneuformError
from ..materialise import group_thickness
from ..materialise import optimise_grouped
from ..materialise import split_collapsed
from ..materialise.catalogue import CATALOGUE
from ..materialise.catalogue import group_cords
from ..materialise.catalogue import required_cord
from ..materialise.catalogue import rest_length_for_force
from .continuation import exponents
from .continuation import ladder
from .stages import GroupStage

__all__ = ["choose_cords", "group_cables", "group_stage", "needs_ladder", "recut_cables"]


#: Message of a grouped stage stopped by ``settings.materialise.coarse_finish``.
PER_FACE_MESSAGE = "max deviation {:.4g} m <= the per-face stage's {:.4g} m"


def choose_cords(res, settings):
    """Cords for the cable forces of the materialisation result ``res``.

    Each cable needs the thinnest cord that carries its force within the working load and working
    strain (a slack cable needs the thinnest); the required sizes are grouped into
    ``settings.cable_sizes`` cords (:func:`~compas_pneuform.materialise.catalogue.group_cords`).
    Returns the catalogue index of each cable's cord, their EA (N) and the rest lengths (m) at
    which each cable carries its force of ``res`` at its length of ``res`` with its new cord
    (:func:`~compas_pneuform.materialise.catalogue.rest_length_for_force`): with these the
    equilibrium of ``res`` stays an equilibrium.
    """
    F = np.asarray(res.cable_forces, dtype=float)
    length = res.cable_rest_length * (1.0 + res.cable_strain)
    strain, sf = float(settings.cable_strain), float(settings.cable_safety_factor)
    need = [required_cord(f, strain=strain, safety_factor=sf) for f in F]
    cords = group_cords(need, length, int(settings.cable_sizes))
    EA = np.array([CATALOGUE[i].EA for i in cords])
    return cords, EA, rest_length_for_force(length, F, EA)


def group_cables(problem, opt, settings, bkw):
    """The cables of the per-face result ``opt`` in ``settings.cable_sizes`` standard cords
    (:func:`choose_cords`). The problem's EA becomes the cords' and its rest lengths are re-cut, so
    that the equilibrium of ``opt`` is the grouped stage's start. Returns the cord of each cable, or
    None without cables; ``bkw`` gets the new scales of the rest-length variables.
    """
    if opt.cable_forces is None:
        return None
    cords, EA, l0 = choose_cords(opt, settings)
    problem.set_cable_EA(EA)
    problem.cable_rest_length = l0
    bkw["cable_strain"] = np.maximum(np.asarray(opt.cable_forces, dtype=float) / EA, 1e-4)
    return cords


def recut_cables(problem, grp, cords, settings, say):
    """The cords re-chosen for the cable forces of the grouped result ``grp`` (:func:`choose_cords`).

    The cords of the grouped stage were chosen for the forces of the per-face optimum; the grouped
    stage changes the forces. When the cords for its own forces differ, the cables get them with
    rest lengths re-cut to carry the same forces at the same lengths, and the FEM equilibrium is
    solved again from ``grp``: the membrane and the cables stay where they were (checked: every
    vertex within 1e-6 of the mean edge length, else the old cords are kept and ``say`` tells). Returns the
    result and the cord of each cable.
    """
    if cords is None or grp.cable_forces is None:
        return grp, cords
    new, EA, l0 = choose_cords(grp, settings)
    if np.array_equal(new, cords):
        return grp, cords
    old = problem.cable_EA.copy()
    problem.set_cable_EA(EA)
    try:
        ev = problem.evaluate(grp.relative_thickness, grp.strain, grp.pressure, offset=grp.rest_offset, gradient=False,
                              x0=grp.vertices, cable_rest_length=l0)
        moved = float(np.abs(ev.vertices - grp.vertices).max())
    except PneuformError:
        ev, moved = None, np.inf
    if not moved <= 1e-6 * problem.h:
        problem.set_cable_EA(old)
        say("grouped", "cords for the grouped forces not taken: the equilibrium moved by {:.3g} m".format(moved))
        return grp, cords
    say("grouped", "cords re-chosen for the grouped forces: {} of {} cables change size".format(
        int(np.sum(new != cords)), len(cords)))
    return grp._replace(cable_EA=EA, cable_rest_length=np.asarray(l0, dtype=float),
                        cable_forces=np.asarray(ev.fem.cable_forces, dtype=float).copy(),
                        cable_strain=np.asarray(ev.fem.cable_strain, dtype=float).copy()), new


def grouped_optimisation(problem, labels, g0, strain0, pressure0, offset0, *, free_rest, gkw, say):
    """One grouped optimisation. With the free rest shape, when the start has no equilibrium or the
    optimiser stalls there (max deviation not 1 % below the start's: every trial step leaves the
    equilibrium branch), the paper's scaled rest shape is optimised first and the rest shape freed
    again from that grouped equilibrium (zero offset); the better result is returned."""
    free = None
    if free_rest:
        try:
            start = problem.evaluate(np.asarray(g0, float)[labels], strain0, pressure0, offset=offset0, gradient=False)
            free = optimise_grouped(problem, labels, group_thickness0=g0, strain0=strain0, pressure0=pressure0,
                                    free_rest=True, offset0=offset0, **gkw)
            moved = free.max_deviation < 0.99 * float(problem.surface_deviation(start.vertices).max())
            if moved or free.criterion == "deviation":  # or it met its deviation bar right at its start
                return free
            say("grouped", "grouped stage with the free rest shape stalled at its start; trying from the scaled rest shape")
        except PneuformError:
            say("grouped", "grouped stage with the free rest shape found no start equilibrium; starting from the scaled "
                "rest shape")
    try:
        scaled = optimise_grouped(problem, labels, group_thickness0=g0, strain0=strain0, pressure0=pressure0,
                                  free_rest=False, **gkw)
    except PneuformError:
        if free is None:
            raise
        return free
    best = scaled
    if free_rest:
        try:
            freed = optimise_grouped(problem, labels, group_thickness0=scaled.group_thickness, strain0=scaled.strain,
                                     pressure0=scaled.pressure, free_rest=True,
                                     **dict(gkw, cable_rest0=scaled.cable_rest_length))
            best = freed if freed.max_deviation < scaled.max_deviation else scaled
        except PneuformError:
            pass
    return free if free is not None and free.max_deviation <= best.max_deviation else best


def needs_ladder(direct, per_face, target=None):
    """Whether the grouped stage climbs the ladder of exponents from P = 2 after the direct stage at P.

    The direct stage starts from the per-face optimum, which the per-face ladder has already
    carried to P; climbing again from P = 2 only pays when the direct stage found no equilibrium,
    when it stopped without meeting its stopping criterion (``converged`` false) above the per-face
    optimum's max deviation, or when it misses the target (max deviation above ``target``, m) that
    the per-face optimum meets. Otherwise a converged direct stage is kept: grouping removes
    variables, so its max deviation is in general above the per-face optimum's, and the ladder from
    P = 2 (four stages) did not beat it on the bundled creased vault."""
    if direct is None:
        return True
    above = not direct.max_deviation <= per_face.max_deviation
    if target is not None and above and per_face.max_deviation <= target and not direct.max_deviation <= target:
        return True
    return not bool(getattr(direct, "converged", False)) and above


def group_stage(mstage, k, settings, say, target=None):
    """Group the per-face optimum of ``mstage`` into ``k`` materials and re-optimise.

    The exact 1-D k-partition of the per-face thickness, then the k group thicknesses, r and p
    (and the free rest shape) re-optimised with the assignment fixed, at P directly and, with
    ``norm_continuation``, also along the ladder of exponents from 2 (each rung kept while it
    lowers the max deviation); the better of the two is kept. When two groups end on the same
    thickness (within 0.01 t0; ``split_collapsed``) they are merged, the most heterogeneous other
    group is split in two (:func:`compas_pneuform.materialise.split_collapsed`) and the grouped
    stage repeated at P; the new assignment is kept only if its objective is lower. The ladder
    runs only when the direct stage failed, did not converge and ended above the per-face
    optimum's max deviation, or misses the ``target`` max deviation (m) that the per-face optimum
    meets (:func:`needs_ladder`).
    """
    t0 = time.perf_counter()
    problem, opt = mstage.problem, mstage.result
    free_rest = settings.rest == "free" and settings.method != "ga"
    norm = float(settings.norm)
    steps = exponents(settings)
    grouping = group_thickness(opt.relative_thickness, k, weights=problem.area)
    bkw = dict(mstage.bounds)
    cords = group_cables(problem, opt, settings, bkw)
    try:
        before = problem.evaluate(grouping.centres[grouping.labels], opt.strain, opt.pressure, offset=opt.rest_offset,
                                  gradient=False)
        d_before = float(problem.surface_deviation(before.vertices).max())
    except PneuformError:  # the grouped membrane at the ungrouped r, p has no equilibrium
        d_before = None
    # the preconditioner serves the per-face stages only: on two real designs (compas_tna cross vault
    # on 4 corners, RhinoVAULT lips) the preconditioned grouped stage ended above the unscaled one
    gkw = dict(maxiter=settings.grouped_maxiter, norm=norm, **dict(bkw, precondition=False))
    # coarse to fine: the optimisation happened on the coarse mesh, and the grouped stage ends once
    # it carries the converged per-face stage's quality over (max deviation no worse)
    bar = float(opt.max_deviation) if mstage.from_coarse and settings.coarse_finish and opt.converged else 0.0
    gkw["deviation_tol"] = max(float(gkw["deviation_tol"]), bar)
    if mstage.from_coarse:  # from an optimum carried over from the coarser level: a short first step
        gkw["first_step"] = float(settings.coarse_first_step)

    def grouped(res, P):
        if res is None:
            args = (grouping.labels, grouping.centres, opt.strain, opt.pressure, opt.rest_offset, free_rest)
            l0 = problem.cable_rest_length if cords is not None else None
        else:
            args = (res.labels, res.group_thickness, res.strain, res.pressure, res.rest_offset, res.rest_offset is not None)
            l0 = res.cable_rest_length
        return grouped_optimisation(problem, *args[:5], free_rest=args[5], gkw=dict(gkw, norm=P, cable_rest0=l0), say=say)

    name = "grouped ({} materials)".format(len(grouping.centres))
    try:
        grp, norms = grouped(None, norm), [norm]
        say("grouped", "{} (P = {:g}): max deviation {:.4g} m in {:.1f} s".format(name, norm, grp.max_deviation, grp.time_s))
    except PneuformError:
        if len(steps) == 1:
            raise
        grp, norms = None, []
    if len(steps) > 1 and needs_ladder(grp, opt, target):  # the ladder from P = 2 as well: the better of the two
        try:
            climbed, kept = ladder(steps, grouped, None, say, name + " ladder")
        except PneuformError:
            if grp is None:
                raise
            climbed = None
        if climbed is not None and (grp is None or climbed.max_deviation < grp.max_deviation):
            grp, norms = climbed, kept
    split = None
    repair = split_collapsed(grp.labels, grp.group_thickness, opt.relative_thickness, weights=problem.area, tol=0.01) \
        if settings.split_collapsed else None
    if repair is not None:
        try:
            cand = grouped_optimisation(problem, repair[0], repair[1], grp.strain, grp.pressure, grp.rest_offset,
                                        free_rest=grp.rest_offset is not None,
                                        gkw=dict(gkw, cable_rest0=grp.cable_rest_length), say=say)
        except PneuformError:
            cand = None
        split = {"group_thickness_before": [float(x) for x in grp.group_thickness],
                 "max_deviation_before": grp.max_deviation, "objective_before": grp.objective,
                 "max_deviation": None if cand is None else cand.max_deviation,
                 "objective": None if cand is None else cand.objective,
                 "accepted": bool(cand is not None and cand.objective < grp.objective)}
        say("grouped", "collapsed groups {} re-split: max deviation {} m ({})".format(
            split["group_thickness_before"], "none" if cand is None else "{:.4g}".format(cand.max_deviation),
            "kept" if split["accepted"] else "rejected"))
        if split["accepted"]:
            grp = cand
    if grp.criterion == "deviation" and bar > float(bkw["deviation_tol"]):
        grp = grp._replace(criterion="per_face_deviation", message=PER_FACE_MESSAGE.format(grp.max_deviation, bar))
    grp, cords = recut_cables(problem, grp, cords, settings, say)
    return GroupStage(result=grp, deviation_before=d_before, split=split, norms=norms, time_s=time.perf_counter() - t0,
                      cords=cords)
