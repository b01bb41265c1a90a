# r: compas_pneuform>=0.1
# venv: pneuform
"""Inflate the scene's rest membrane with the membrane FEM under the scene's effects (pneuform simulate).

    Args:
        scene: Scene, from the Scene component (or a scene JSON file path).
        run: Set True (e.g. with a Boolean Toggle) to compute.
        python: Optional. Path of the python of the environment where compas_pneuform is installed; used to start the loopback RPC server when this Python cannot compute (Rhino 7, plain Rhino 8).
    Returns:
        mesh: Deformed membrane (same vertex keys) with per-face stresses, Pa.
        geometry: Deformed membrane for display.
        report: Report of `pneuform simulate` (JSON text).
        converged: True if the FEM converged.
"""
from compas_pneuform.interop import ghpython as gh

mesh = geometry = report = converged = None
with gh.guard(ghenv):  # noqa: F821
    if gh.ready(ghenv, scene=scene) and run:  # noqa: F821
        mesh, geometry, report, converged = gh.simulate_component(scene, python=python)  # noqa: F821
