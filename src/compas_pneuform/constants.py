"""Physical constants and the standard membrane (SI units: m, N, Pa, kg/m^3)."""

__all__ = ["GRAVITY", "STANDARD_MEMBRANE"]

#: Standard gravity, m/s^2.
GRAVITY = 9.81

#: The standard membrane (scene ``"material"`` defaults). E*t0 = 100 kN/m: an elastomeric
#: (TPU-like) film of E = 50 MPa and 2 mm, whose strains under inflation pressures of a few
#: hundred Pa plus 2 cm of concrete over vaults of 5-15 m span are a few percent.
STANDARD_MEMBRANE = {"E": 50.0e6, "nu": 0.38, "thickness": 2.0e-3}
