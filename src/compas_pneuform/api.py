"""The importable verbs behind the CLI: ``fit`` and ``simulate`` a scene. SI units throughout.

Both take a :class:`~compas_pneuform.scene.FormworkScene` (or the path of a scene file, or a scene dict)
and return a typed result (:class:`~compas_pneuform.workflow.stages.FitStage`,
:class:`~compas_pneuform.workflow.stages.SimulateStage`) with ``.mesh``, ``.to_report()`` and
``.meshes()``; it unpacks as ``(mesh, report)``. Only the effects the scene lists are passed to the
numerics; the others are passed as 0 / None and are not computed.
"""

from .discrete.arrays import mesh_arrays
from .discrete.arrays import span
from .workflow.compute import SLIVER_HINT
from .workflow.compute import as_scene
from .workflow.compute import fit_stage
from .workflow.compute import simulate_stage
from .workflow.settings import FIT_DEVIATION_TOL

__all__ = ["fit", "simulate", "mesh_arrays", "span", "as_scene", "FIT_DEVIATION_TOL", "SLIVER_HINT"]

_as_scene = as_scene  # the name earlier releases used


def fit(scene, *, progress=False):
    """Best-fit force densities so that the inflated, loaded network matches the target.

    Parameters
    ----------
    scene : :class:`~compas_pneuform.scene.FormworkScene`, str or dict
        The scene (or its file): target, supports, effects (pressure Pa, concrete m and kg/m^3,
        point loads N, self_weight kg/m^3) and ``settings["fit"]``
        (:class:`~compas_pneuform.workflow.settings.FitSettings`, passed on to
        :func:`compas_pneuform.fit.fit_forcedensities`, except ``deviation_tol``, which a scene
        gives as a fraction of the span; default :data:`FIT_DEVIATION_TOL`; 0: fit to stationarity).
    progress : bool, optional
        Show a progress bar.

    Returns
    -------
    :class:`~compas_pneuform.workflow.stages.FitStage`
        Unpacks as ``(mesh, report)``. ``mesh``: the fitted network with the target's vertex
        keys (vertex attributes ``deviation`` m, ``rx, ry, rz`` N, ``is_support``; edge attributes
        ``q`` N/m, ``force`` N, ``length`` m). ``report``: plain JSON with ``converged``,
        ``iterations``, ``max_deviation`` (m, to the centroid-fan target surface, ``surface``),
        ``mean_deviation`` (m, over free vertices), ``span`` (m, see :func:`span`),
        ``max_deviation_ratio``, ``effects``, ``time_s``, ``stationarity``, ``outer_iterations``,
        ``check_start`` and ``branch`` (see :class:`compas_pneuform.fit.Certificate`),
        ``fixed_edges`` and more. ``converged`` means: stationary, matched to ``tol`` or within
        ``deviation_tol`` (m, in the report) of the target everywhere (``criterion`` says which),
        and reproduced by a fresh solve from the target geometry; ``branch: "other"`` (with a
        warning) says that inflating the flat network reaches another equilibrium.
    """
    return fit_stage(scene, progress=progress)


def simulate(scene):
    """Inflate and load a rest membrane with the FEM (St. Venant-Kirchhoff membrane triangles).

    The scene's ``"membrane"`` is the rest (unstressed) mesh; its faces are triangulated without
    added vertices (the ``"shorter diagonal"`` scheme of
    :func:`compas_pneuform.discrete.triangulation.triangulate`); the thickness is ``scene.thickness`` per face (m) or
    ``material["thickness"]``; ``E`` (Pa) and ``nu`` come from ``material``;
    ``settings["simulate"]`` (:class:`~compas_pneuform.workflow.settings.SimulateSettings`) is
    passed on to :func:`compas_pneuform.fem.membrane.simulate_membrane`.

    Returns
    -------
    :class:`~compas_pneuform.workflow.stages.SimulateStage`
        Unpacks as ``(mesh, report)``. ``mesh``: the membrane's faces and vertex keys at the
        deformed positions (face attributes ``thickness`` m, ``stress`` Pa per triangle,
        ``stress_max`` Pa; vertex attributes ``rest`` m, ``is_support``, ``rx, ry, rz`` N).
        ``report``: ``converged``, ``iterations``, ``residual`` (N), ``load_steps``, ``effects``,
        ``time_s`` and more; with the scene's ``"cables"`` (:mod:`compas_pneuform.cables_scene`) a
        ``cables`` section: ``count``, ``segments``, ``max_force`` (N), ``max_strain``,
        ``slack_segments`` and per cable its segment forces.

    Raises
    ------
    ConvergenceError
        When the FEM does not reach equilibrium (never returned as a result).
    """
    return simulate_stage(scene)
