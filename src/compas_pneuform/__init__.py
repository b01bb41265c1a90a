"""compas_pneuform: inverse design of restrained pneumatic formwork.

Units are SI throughout: metres, newtons, pascals, kilograms per cubic metre.
"""

__version__ = "0.1.0"

__all_plugins__ = ["compas_pneuform.drawing"]
