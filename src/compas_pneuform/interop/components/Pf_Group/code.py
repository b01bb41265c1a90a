# r: compas_pneuform>=0.1
# venv: pneuform
"""Group per-face thicknesses into k materials with the exact optimal 1-D grouping.

    Args:
        values: Thickness per face (m, or relative).
        materials: Number of materials k (default: the scene's, else 3).
        scene: Optional scene giving 'thickness' and 'materials' when values/materials are empty.
        python: Optional. Path of the python of the environment where compas_pneuform is installed; used to start the loopback RPC server when this Python cannot compute (Rhino 7, plain Rhino 8).
    Returns:
        labels: Material index per face.
        thickness: Grouped thickness per face.
        centres: Thickness of each material.
        report: Grouping report (JSON text).
"""
from compas_pneuform.interop import ghpython as gh

labels = thickness = centres = report = None
with gh.guard(ghenv):  # noqa: F821
    if values or scene is not None:  # noqa: F821
        labels, thickness, centres, report = gh.group_component(values, materials, scene, python=python)  # noqa: F821
    else:
        gh.message(ghenv, "Input 'values' or 'scene' is missing", "Warning")  # noqa: F821
