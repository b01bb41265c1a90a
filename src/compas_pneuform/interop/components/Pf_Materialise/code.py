# r: compas_pneuform>=0.1
# venv: pneuform
"""Whole pipeline: fit, materialise (rest shape, thickness per face, pressure) and group into k materials (pneuform run).

    Args:
        scene: Scene, from the Scene component (or a scene JSON file path).
        run: Set True (e.g. with a Boolean Toggle) to compute.
        python: Optional. Path of the python of the environment where compas_pneuform is installed; used to start the loopback RPC server when this Python cannot compute (Rhino 7, plain Rhino 8).
    Returns:
        meshes: Result meshes by name (COMPAS).
        geometry: Grouped membrane for display.
        report: Report of `pneuform run` (JSON text: fit, materialise, grouped).
        max_deviation: Largest deviation of the grouped design from the target, m.
        thickness: Thickness per face of the grouped membrane.
        labels: Material per face.
"""
from compas_pneuform.interop import ghpython as gh

meshes = geometry = report = max_deviation = thickness = labels = None
with gh.guard(ghenv):  # noqa: F821
    if gh.ready(ghenv, scene=scene) and run:  # noqa: F821
        meshes, geometry, report, max_deviation, thickness, labels = gh.materialise_component(scene, python=python)  # noqa: F821
