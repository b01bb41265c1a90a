# r: compas_pneuform>=0.1
# venv: pneuform
"""Colour a result mesh by its deviation from the target (blue 0, red max).

    Args:
        mesh: Result mesh (COMPAS mesh with per-vertex 'deviation', or any mesh with a target).
        target: Optional target mesh: deviation is computed as the distance to its surface.
        vmax: Deviation shown in full red, m (default: the largest).
        python: Optional. Path of the python of the environment where compas_pneuform is installed; used to start the loopback RPC server when this Python cannot compute (Rhino 7, plain Rhino 8).
    Returns:
        geometry: Coloured mesh.
        colors: Colour per vertex.
        deviation: Deviation per vertex, m.
        max_deviation: Largest deviation, m.
"""
from compas_pneuform.interop import ghpython as gh

geometry = colors = deviation = max_deviation = None
with gh.guard(ghenv):  # noqa: F821
    if gh.ready(ghenv, mesh=mesh):  # noqa: F821
        geometry, colors, deviation, max_deviation = gh.deviation_component(mesh, target, vmax, python=python)  # noqa: F821
