"""Physical constants and the standard membrane (SI units: m, N, Pa, kg/m^3)."""

__all__ = ["GRAVITY", "STANDARD_MEMBRANE"]

#: Standard gravity, m/s^2.
GRAVITY = 9.81

#: The standard membrane (scene ``"material"`` defaults). E*t0 = 100 kN/m: an elastomeric
#: (TPU-like) film of E = 50 MPa and 2 mm, whose strains under inflation pressures of a few
#: hundred Pa plus 2 cm of concrete over vaults of 5-15 m span are a few percent.
#:
#: ``wrinkling``: the FEM is the tension-field membrane (no compression; ``False``: plain SVK, the
#: paper's model). ``strength``: the working stress (Pa) that ``utilisation`` is measured against,
#: 11 MPa = 55 MPa / 5: 55 MPa is the lowest tensile stress at break (DIN EN ISO 527) of the TPU
#: films of the Covestro "Platilon U" product information (release 2015/09; 55-70 MPa, 6-10 MPa
#: at 50 % strain), 5 a safety factor of the order applied to the short-term tensile strength of
#: membrane materials for sustained loads. 11 MPa is reached by the linear E = 50 MPa law at 22 %
#: strain, well inside the film's elongation at break (450-650 %).
STANDARD_MEMBRANE = {"E": 50.0e6, "nu": 0.38, "thickness": 2.0e-3, "wrinkling": True, "strength": 11.0e6}
