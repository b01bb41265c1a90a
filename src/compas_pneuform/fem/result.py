"""The result of a membrane solve and the argument checks of the FEM front end (SI units)."""

from typing import NamedTuple

import numpy as np

from ..errors import InputError

__all__ = ["MembraneResult", "check_array"]


class MembraneResult(NamedTuple):
    """Result of a membrane simulation (SI units).

    Attributes
    ----------
    vertices : (n, 3) ndarray
        Deformed positions (the last accepted load step if not converged).
    converged : bool
    iterations : int
        Newton iterations over all load steps (failed attempts included).
    residual : float
        Max-norm of the free residual (N) at the last iterate.
    residual_history : list of float
        Max-norm of the free residual at every Newton iterate, in order.
    load_steps : int
        Accepted load steps (1 when the full load converged at once).
    stress : (f, 2) ndarray
        Principal values of ``F S F^T / J`` per face (Pa): membrane force per current length
        divided by the rest thickness (true Cauchy stress if the thickness were unchanged); the
        relaxed stresses (no compression) with ``wrinkling=True``.
    membrane_forces : (f, 2) ndarray
        Principal membrane forces per face (N/m), ``stress * thickness``.
    reactions : (n, 3) ndarray
        Support forces at fixed dofs (N), zero at free dofs. ``stress``, ``membrane_forces`` and
        ``reactions`` are None for a solve with ``details=False``
        (:meth:`~compas_pneuform.fem.membrane.MembraneModel.solve`).
    load_factor : float
        Fraction of the load reached (1.0 when converged).
    time_s : float
        Wall time of the solve.
    info : dict
        Details: ``criterion`` ("tolerance", "round-off floor" or "not converged"),
        ``residual_floor`` (N), step iterations, load factors, factorisations, regularisation
        history, timings. With ``wrinkling=True`` also the tension field of the final state:
        ``state`` (f,) int (0 taut, 1 wrinkled, 2 slack), ``wrinkle_direction`` (f, 3) unit
        tension direction of the wrinkled faces in the deformed configuration (zero otherwise),
        ``wrinkled_area_ratio`` and ``slack_area_ratio`` (fractions of the rest area).
    cable_forces : (m,) ndarray
        Axial force of each cable (N, >= 0); empty without cables.
    cable_slack : (m,) bool ndarray
        True for a cable no longer than its rest length (it carries nothing).
    cable_strain : (m,) ndarray
        Engineering strain ``(l - l0) / l0`` of each cable (negative when slack).
    """

    vertices: np.ndarray
    converged: bool
    iterations: int
    residual: float
    residual_history: list
    load_steps: int
    stress: np.ndarray
    membrane_forces: np.ndarray
    reactions: np.ndarray
    load_factor: float
    time_s: float
    info: dict
    cable_forces: np.ndarray = np.zeros(0)
    cable_slack: np.ndarray = np.zeros(0, dtype=bool)
    cable_strain: np.ndarray = np.zeros(0)


def check_array(value, shape, name, dtype=float):
    try:
        a = np.array(value, dtype=dtype)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a numeric array of shape {shape}") from None
    if a.ndim != len(shape) or any(s is not None and s != t for s, t in zip(shape, a.shape)):
        raise InputError(f"{name} must have shape {shape}, got {a.shape}")
    if dtype is float and not np.all(np.isfinite(a)):
        bad = np.argwhere(~np.isfinite(a))[0]
        raise InputError(f"{name} contains NaN or inf (at index {tuple(int(i) for i in bad)})")
    return a
