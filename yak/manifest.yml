# Yak package of the Grasshopper components (Rhino 8, CPython). Packed by the `ghuser` job of
# .github/workflows/wheels.yml together with the .ghuser files built from
# src/compas_pneuform/interop/components. The components install the Python package themselves
# on first use (`# r: compas_pneuform>=0.1` in each code.py, into the `pneuform` environment).
# Keep `version` equal to [project].version of pyproject.toml (a test checks it).
name: compas-pneuform
version: 0.1.0
authors:
  - compas_pneuform developers
description: >
  Inverse design of restrained pneumatic formwork in Grasshopper: scene, fit of force densities,
  membrane simulation, materialisation into a few membrane thicknesses, deviation from the
  target. SI units.
keywords:
  - compas
  - pneumatic
  - formwork
  - membrane
  - shell
icon: icon.png
