# r: compas_pneuform>=0.1
# venv: pneuform
"""Build a compas_pneuform scene: target vault, supports, effects (pressure, concrete) and membrane material. SI units.

    Args:
        target: Target vault: Rhino mesh, COMPAS mesh or a mesh/RhinoVAULT file path.
        supports: 'mesh' (default: the target's is_support flags), 'boundary', vertex keys, or points snapped to target vertices.
        pressure: Inflation pressure, Pa (no pressure effect if empty).
        concrete_thickness: Concrete layer thickness, m (no concrete effect if empty).
        concrete_density: Concrete density, kg/m^3 (default 1600).
        E: Membrane Young's modulus, Pa.
        nu: Membrane Poisson's ratio.
        thickness: Standard membrane thickness, m.
        materials: Number of membrane materials for grouping (default 3).
        membrane: Optional rest membrane mesh for Simulate.
        settings: Optional solver settings as JSON text, e.g. {"fit": {"maxiter": 200}}.
        save: Optional path: write the scene JSON there (run it headless with `pneuform run`).
    Returns:
        scene: The scene.
        saved: Path of the scene file written, if any.
"""
from compas_pneuform.interop import ghpython as gh

scene = saved = None
with gh.guard(ghenv):  # noqa: F821
    if gh.ready(ghenv, target=target):  # noqa: F821
        scene, saved = gh.scene_component(target, supports, pressure, concrete_thickness, concrete_density,  # noqa: F821
                                          E, nu, thickness, materials, membrane, settings, save)  # noqa: F821
