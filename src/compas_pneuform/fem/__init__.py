"""Membrane finite elements: the compiled core (``_membrane``) and its Python front end (``membrane``)."""
