"""Typed results of the stages: fit, simulate, materialise, group, and the whole pipeline.

Each result holds arrays and solver results (SI units: m, N, Pa); ``to_report()`` gives its plain
JSON report (:mod:`~compas_pneuform.workflow.report`) and ``meshes()`` its COMPAS meshes
(:mod:`~compas_pneuform.workflow.export`, which is also the only writer of files). A
:class:`FitStage` or :class:`SimulateStage` unpacks as ``(mesh, report)``.
"""

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from . import export
from . import report
from .units import mesh_in_units
from .units import report_in_units

__all__ = ["FitStage", "SimulateStage", "MaterialiseStage", "GroupStage", "PipelineResult"]


@dataclass
class FitStage:
    """The best-fit force densities of a scene (:func:`compas_pneuform.api.fit`).

    ``keys`` vertex keys of the target (row order of the arrays), ``vertices`` (n, 3) m the target,
    ``edges`` (m, 2), ``faces``, ``fixed`` indices of the held vertices, ``supports`` the scene's
    supports among them, ``result`` the :class:`~compas_pneuform.fit.FitResult`, ``span`` m,
    ``deviation_tol`` m, ``loads`` (pressure Pa, area_load N/m^2, point_loads N), ``time_s``,
    ``warnings`` (of the scene, e.g. its units). Arrays are in metres; the report and the mesh in
    the scene's units (:mod:`~compas_pneuform.workflow.units`).
    """

    scene: Any
    keys: list
    vertices: np.ndarray
    edges: np.ndarray
    faces: list
    fixed: np.ndarray
    supports: list
    result: Any
    span: float
    deviation_tol: float
    loads: dict
    time_s: float
    warnings: list = field(default_factory=list)

    @property
    def forces(self):
        return np.asarray(self.result.forces, dtype=float)

    @property
    def lengths(self):
        return np.asarray(self.result.lengths, dtype=float)

    @property
    def forcedensities(self):
        return np.asarray(self.result.forcedensities, dtype=float)

    @property
    def fitted_vertices(self):
        return np.asarray(self.result.vertices, dtype=float)

    @property
    def reactions(self):
        return np.asarray(self.result.reactions, dtype=float)

    @property
    def mesh(self):
        return mesh_in_units(export.fit_mesh(self), self.scene)

    def to_report(self):
        return report_in_units(report.fit_report(self), self.scene)

    def meshes(self):
        return {"fit": self.mesh}

    def __iter__(self):
        return iter((self.mesh, self.to_report()))


@dataclass
class SimulateStage:
    """The FEM equilibrium of a scene's rest membrane (:func:`compas_pneuform.api.simulate`).

    ``keys``, ``vertices`` (rest, m), ``faces``, ``fixed``, ``triangles`` (FEM), ``owner`` (face of
    each triangle), ``thickness`` per face (m), ``material`` (E Pa, nu), ``result`` the
    :class:`~compas_pneuform.fem.membrane.MembraneResult`, ``cables`` the scene's cables
    (:class:`~compas_pneuform.cables_scene.SceneCables`, or None), ``time_s``.
    """

    scene: Any
    keys: list
    vertices: np.ndarray
    faces: list
    fixed: np.ndarray
    triangles: np.ndarray
    owner: np.ndarray
    thickness: np.ndarray
    material: dict
    result: Any
    cables: Any
    time_s: float
    field: Any = None  # tension field, principal stresses (Pa) and strains per triangle

    @property
    def mesh(self):
        return mesh_in_units(export.simulate_mesh(self), self.scene)

    def to_report(self):
        return report_in_units(report.simulate_report(self), self.scene)

    def meshes(self):
        return {"simulate": self.mesh}

    def __iter__(self):
        return iter((self.mesh, self.to_report()))


@dataclass
class MaterialiseStage:
    """The per-face materialisation: initial design (eqs 15-17) and optimisation (eq 18).

    ``problem`` the :class:`~compas_pneuform.materialise.MaterialiseProblem`, ``init`` the
    :class:`~compas_pneuform.materialise.InitialMaterialisation`, ``initial_deviation`` (m, max of
    the initial design), ``sum_of_squares`` and ``result`` (the eq-18 stage and the last per-face
    stage, :class:`~compas_pneuform.materialise.MaterialiseResult`), ``norms`` (exponents kept),
    ``bounds`` (keyword bounds shared by every stage), ``time_s``, ``repair`` (None, or how the
    start was repaired when the initial design had no equilibrium:
    :mod:`~compas_pneuform.workflow.deadends`), ``cables`` the cables of a hybrid materialisation
    (:class:`~compas_pneuform.materialise.hybrid.CableSelection`: fitted forces, initial cords and
    rest lengths) or None.
    """

    problem: Any
    init: Any
    initial_deviation: float
    sum_of_squares: Any
    result: Any
    norms: list
    bounds: dict
    time_s: float
    repair: Any = None
    cables: Any = None
    initial_field: Any = None  # tension field of the initial design (MaterialiseProblem.tension_field)
    levels: Any = None  # coarse to fine: the coarser levels solved first (compute.coarse_levels), or None
    from_coarse: bool = False  # the per-face stage started from the coarser level's result


@dataclass
class GroupStage:
    """The membrane of k materials: grouping and re-optimisation.

    ``result`` (:class:`~compas_pneuform.materialise.MaterialiseResult` with labels),
    ``deviation_before`` (m, the grouped membrane at the ungrouped r and p; None without
    equilibrium), ``split`` (None or the record of a re-split of collapsed groups), ``norms``, ``time_s``,
    ``cords`` the catalogue index of each cable's standard cord
    (:data:`~compas_pneuform.materialise.catalogue.CATALOGUE`; None without cables).
    """

    result: Any
    deviation_before: Any
    split: Any
    norms: list
    time_s: float
    cords: Any = None


@dataclass
class PipelineResult:
    """fit -> materialise -> group of one scene (:func:`compas_pneuform.pipeline.run`).

    ``settings`` the :class:`~compas_pneuform.workflow.settings.MaterialiseSettings`, ``material``
    (E Pa, nu, thickness m), ``cables`` the cable-net alternative
    (:class:`~compas_pneuform.materialise.CableNet`), ``time_s``.
    """

    scene: Any
    settings: Any
    material: dict
    fit: FitStage
    materialise: MaterialiseStage
    grouped: GroupStage
    cables: Any
    time_s: float
    fields: Any = None  # tension field per FEM stage ("initial", "materialise", "grouped")

    @property
    def span(self):
        return self.fit.span

    @property
    def problem(self):
        return self.materialise.problem

    @property
    def converged(self):
        return bool(self.fit.result.converged and self.materialise.result.converged and self.grouped.result.converged)

    def to_report(self, files=None):
        return report_in_units(report.pipeline_report(self, files), self.scene)

    def meshes(self):
        return {stem: mesh_in_units(mesh, self.scene) for stem, mesh in export.pipeline_meshes(self).items()}
