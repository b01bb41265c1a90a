"""The workflow over the numerics: typed settings, the stages and their typed results, reports and
exports (the only writer of files)."""

from .compute import as_scene, fit_stage, run_pipeline, simulate_stage
from .settings import FitSettings, MaterialiseSettings, SimulateSettings
from .stages import FitStage, GroupStage, MaterialiseStage, PipelineResult, SimulateStage

__all__ = ["FitSettings", "FitStage", "GroupStage", "MaterialiseSettings", "MaterialiseStage", "PipelineResult",
           "SimulateSettings", "SimulateStage", "as_scene", "fit_stage", "run_pipeline", "simulate_stage"]
