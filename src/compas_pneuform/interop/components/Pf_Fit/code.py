# r: compas_pneuform>=0.1
# venv: pneuform
"""Fit force densities so that the network under the scene's pressure and concrete weight matches the target (pneuform fit).

    Args:
        scene: Scene, from the Scene component (or a scene JSON file path).
        run: Set True (e.g. with a Boolean Toggle) to compute.
        python: Optional. Path of the python of the environment where compas_pneuform is installed; used to start the loopback RPC server when this Python cannot compute (Rhino 7, plain Rhino 8).
    Returns:
        mesh: Fitted COMPAS mesh: per-edge q (N/m), force (N), length (m); per-vertex deviation (m) and reactions (N).
        geometry: Fitted mesh for display.
        report: Report of `pneuform fit` (JSON text).
        max_deviation: Largest distance of the fitted network to the target, m.
        q: Force density per edge, N/m.
"""
from compas_pneuform.interop import ghpython as gh

mesh = geometry = report = max_deviation = q = None
with gh.guard(ghenv):  # noqa: F821
    if gh.ready(ghenv, scene=scene) and run:  # noqa: F821
        mesh, geometry, report, max_deviation, q = gh.fit_component(scene, python=python)  # noqa: F821
