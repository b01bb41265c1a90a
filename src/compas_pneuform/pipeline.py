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
``edge_cables.json``            hybrid materialisation (with cables): per cable its vertex keys,
                                kind, cord size, EA, rest length, force, strain and utilisation
                                (also line cells of ``grouped.vtu``, lines in the figures)
``fig_forcedensities.png``      the paper's figures 3-6: fitted force densities and reactions,
``fig_thickness.png``           optimised thickness, grouped thickness,
``fig_grouped.png``             deviation of the grouped membrane from the target
``fig_deviation.png``
==============================  =================================================================

Scene settings (``settings["materialise"]``, all optional, defaults in
:class:`~compas_pneuform.workflow.settings.MaterialiseSettings`):
``bounds`` ([0.12, 1.2], relative thickness), ``smoothing`` (w of eq 18), ``rest`` ("free":
rest vertices optimised too, or "scaled": the paper's target scaled by r), ``rest_smoothing``,
``method`` ("adjoint" | "ga"), ``maxiter``, ``grouped_maxiter``, ``percentile`` (of the initial
thickness mapping), ``objective`` ("surface" | "vertex"), ``optimise_pressure`` (bool),
``pressure_bounds`` (relative to the scene's pressure), ``strain_bounds`` (of c = 1/r - 1),
``deviation_tol`` (stop once the max deviation is below this fraction of the span), ``tol``
(relative objective tolerance), ``change_tol`` and ``change_window`` (a stage is converged once its
objective fell by at most ``change_tol`` over the last ``change_window`` iterations),
``rung_tol`` (0: off; the stages below the last exponent of the ladder also stop once their max
deviation fell by at most this fraction over ``change_window`` iterations),
``precondition`` (scale each L-BFGS-B stage's variables by their Gauss-Newton diagonal), ``norm`` (exponent P of the power-mean objective of the later
per-face stages and of the grouped stage; 2 = eq 18's sum of squares throughout), ``norm_maxiter``
(iterations of each power-mean per-face stage; 0 skips them), ``norm_continuation`` (climb the
exponent 4, 8, ..., P instead of jumping to P; see :func:`stages`), ``split_collapsed`` (re-split
two groups that end on the same thickness), ``coarse_to_fine`` and ``coarse_faces`` (a target
that is exactly a coarser mesh subdivided once is solved on that mesh first, see
:mod:`~compas_pneuform.workflow.multilevel`), ``concrete`` ("dead": the concrete's
weight as fixed nodal forces from the target area, or "current": per current area, see
:class:`~compas_pneuform.materialise.MaterialiseProblem`), ``popsize`` (genetic algorithm) and
``cable_EA`` (N).
The standard membrane is ``material`` {"E", "nu", "thickness"} (defaults
:data:`compas_pneuform.constants.STANDARD_MEMBRANE`); the number of materials is the
scene's ``materials`` (default 3).
"""


from .workflow.compute import STAGES
from .workflow.compute import as_scene
from .workflow.compute import run_pipeline
from .workflow.deadends import StageFailure
from .workflow.export import write_failure
from .workflow.export import write_pipeline
from .workflow.settings import MaterialiseSettings

__all__ = ["run", "DEFAULTS", "STAGES"]

#: Defaults of ``settings["materialise"]`` (:class:`~compas_pneuform.workflow.settings.MaterialiseSettings`).
DEFAULTS = MaterialiseSettings().as_dict()


def run(scene, outdir=None, *, progress=False, method=None, on_stage=None):
    """Fit, materialise and group a scene; with ``outdir``, write every result there.

    The stages: 1. **fit** of the force densities (:func:`compas_pneuform.api.fit`); 2. **initial**
    materialisation, eqs 15-17; 3. **optimise** per face (eq 18's sum of squares, ``method``);
    then, with ``norm`` P > 2 and ``norm_maxiter`` > 0 (adjoint only), the same per-face
    optimisation of the power-mean objective ``n M_P(d / h)^2``, a smooth approximation of the
    squared *max* deviation (the acceptance metric); with ``norm_continuation`` the exponent
    climbs 4, 8, ..., P, each stage started from the last and kept only while it lowers the max
    deviation; 4. **group** into k materials and re-optimise
    (:func:`compas_pneuform.workflow.grouped.group_stage`).

    Parameters
    ----------
    scene : :class:`~compas_pneuform.scene.FormworkScene`, str or dict
        The scene (or its file). ``materials`` gives the number of materials k.
    outdir : str, optional
        Output folder (created if missing). Files listed in the module docstring.
    progress : bool or callable
        Show the fit's progress bar and one line per materialisation stage, or call
        ``progress(stage, message)`` for each.
    method : {"adjoint", "ga"}, optional
        Overrides ``settings["materialise"]["method"]``.
    on_stage : callable, optional
        ``on_stage(stage, fraction)`` as each stage of :data:`STAGES` begins (``fraction``: the
        share of stages already finished; ``export`` writes the files, if ``outdir`` is given), then
        ``on_stage("done", 1.0)``.

    Raises
    ------
    :class:`~compas_pneuform.workflow.deadends.StageFailure`
        A stage failed (e.g. the initial membrane has no equilibrium and no repaired start has one):
        its message names the stage, where and why; with ``outdir`` the fit and a ``report.json``
        with ``failed`` (``stage``, ``error``, ``vertices``) are written first.

    Returns
    -------
    dict or :class:`~compas_pneuform.workflow.stages.PipelineResult`
        With ``outdir``: the report written to ``report.json``: ``fit`` (the fit's report),
        ``materialise`` and ``grouped``, each with ``converged``, ``max_deviation`` (m),
        ``span`` (m), ``max_deviation_ratio``; ``materialise`` and ``grouped`` also
        ``thickness_min``, ``thickness_max`` (relative to the standard membrane), ``pressure``
        (Pa), ``r`` (rest scale); ``grouped`` also ``materials``, ``group_thickness`` (relative),
        ``max_deviation_before_reoptimisation``; ``materialise`` also ``levels`` (the coarser levels
        solved first, coarse to fine; empty without); plus ``initial`` (eqs 15-17), ``cables``,
        ``material``, ``files`` and ``time_s``. Without ``outdir``: the typed result (its
        ``to_report()`` is that report without ``files``).
    """
    try:
        result = run_pipeline(as_scene(scene), settings=None if method is None else {"method": method},
                              progress=progress, on_stage=on_stage)
    except StageFailure as e:  # no dead end: what there is (the fit, a report naming the failed stage) is written
        if outdir is not None:
            write_failure(e, outdir)
            raise StageFailure("{} (the fit and report.json with the failed stage are in {})".format(
                " ".join(str(e).split()), outdir), e.stage, e.partial, e.vertices) from None
        raise
    if on_stage is not None:
        on_stage("export", STAGES.index("export") / len(STAGES))
    if outdir is not None:
        result = write_pipeline(result, outdir)
    if on_stage is not None:
        on_stage("done", 1.0)
    return result
