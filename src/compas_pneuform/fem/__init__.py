"""Membrane finite elements: the Python front end (``membrane``) over the compiled core (``compas_pneuform._core``)."""
