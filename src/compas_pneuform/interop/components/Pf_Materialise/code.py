# r: compas_pneuform>=0.1
# venv: pneuform
"""Whole pipeline: fit, materialise (rest shape, thickness per face, pressure) and group into k materials (pneuform run).

    Args:
        scene: Scene, from the Scene component (or a scene JSON file path).
        run: Set True (e.g. with a Boolean Toggle) to compute. The pipeline runs in the background: the component shows its stage and refreshes until the result is there; the canvas stays responsive.
        cancel: Set True (e.g. with a Button) to stop the running pipeline.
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
    if gh.ready(ghenv, scene=scene) and (run or cancel):  # noqa: F821
        meshes, geometry, report, max_deviation, thickness, labels = gh.materialise_component(  # noqa: F821
            scene, python=python, ghenv=ghenv, cancel=bool(cancel))  # noqa: F821
