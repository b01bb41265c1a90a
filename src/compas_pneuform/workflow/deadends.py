"""No dead ends: when the initial membrane has no equilibrium, repair the start or say where and why.

The initial materialisation (eqs 15-17) is a guess; under the full load its FEM may find no
equilibrium (typically at a free edge, which a membrane strip within the thickness bounds cannot
carry: it needs an edge cable). :func:`repaired_start` then tries, in this order, each from the
target with the FEM's own load stepping: the thickest membrane (``bounds`` upper), the thickest
membrane with a larger prestrain (up to the ``strain_bounds`` upper), and pressure continuation
(1.5, 2, 3 and 4 times the scene's pressure, within ``pressure_bounds``). The first start with an
equilibrium is kept and the report says which (``initial.repair``). If none has one,
:class:`StageFailure` names the stage, the load factor the FEM reached and the region where the
membrane fails: the free vertices that moved farthest from the target at that load factor, and
whether they lie on a free edge. SI units (m, Pa).
"""

import numpy as np

from ..errors import ConvergenceError
from ..errors import PneuformError

__all__ = ["StageFailure", "repaired_start", "failure_region"]


class StageFailure(ConvergenceError):
    """A stage of the pipeline failed; ``stage`` names it and ``partial`` holds what was computed
    before (the :class:`~compas_pneuform.workflow.stages.FitStage` as ``partial["fit"]``)."""

    def __init__(self, message, stage, partial=None, vertices=()):
        super().__init__(message)
        self.stage = stage
        self.partial = dict(partial or {})
        self.vertices = list(vertices)


def failure_region(problem, keys, tau, strain, pressure, free_edge, count=6):
    """(load_factor, vertex keys, text): where the FEM of (tau, strain, pressure) fails, from the
    last equilibrium of its load stepping (the free vertices that moved farthest from the target)."""
    problem.model.set_rest_vertices(problem.rest_vertices(strain, None))
    res = problem.model.solve(x0=problem.target, fixed_positions=problem.target[problem.fixed], tol=problem.tol,
                              maxiter=50, load_stepping=True, raise_on_failure=False, **problem.loads(tau, pressure))
    n = len(keys)
    X = np.asarray(res.vertices, dtype=float)[:n]
    moved = np.linalg.norm(X - problem.target[:n], axis=1)
    moved[np.asarray(problem.fixed)[np.asarray(problem.fixed) < n]] = -1.0
    if not np.isfinite(moved).all():
        moved = np.where(np.isfinite(moved), moved, np.inf)
    worst = [int(i) for i in np.argsort(-moved)[:count] if moved[i] >= 0]
    on_edge = [i for i in worst if i in free_edge]
    where = "on a free edge" if len(on_edge) * 2 >= len(worst) and on_edge else "inside the membrane"
    text = ("{}: vertices {} (moved up to {:.3g} m from the target at load factor {:.4g})".format(
        where, [keys[i] for i in worst], float(moved[worst[0]]) if worst else 0.0, float(res.load_factor)))
    return float(res.load_factor), [keys[i] for i in worst], text, bool(on_edge)


def _starts(init, pressure, settings):
    """The repaired starts to try: (what, relative thickness, strain, pressure)."""
    lo, hi = map(float, settings.bounds)
    stiff = np.full(len(init.relative_thickness), hi)
    c_hi = float(settings.strain_bounds[1])
    p_hi = float(settings.pressure_bounds[1]) * pressure
    out = [("the thickest membrane (relative thickness {:g})".format(hi), stiff, init.strain, pressure)]
    prestrain = min(2.0 * init.strain, c_hi)
    if prestrain > init.strain:
        out.append(("the thickest membrane with prestrain c = {:.4g}".format(prestrain), stiff, prestrain, pressure))
    for factor in (1.5, 2.0, 3.0, 4.0):
        p = factor * pressure
        if pressure > 0 and p <= p_hi * (1 + 1e-12):
            out.append(("the thickest membrane at {:g} x the pressure ({:.4g} Pa)".format(factor, p), stiff, prestrain, p))
    return out


def repaired_start(problem, init, pressure, settings, say, free_edge, keys):
    """The initial evaluation, or that of the first repaired start with an equilibrium.

    Returns
    -------
    (evaluation, relative thickness, strain, pressure, repair)
        ``repair`` None when the initial materialisation has an equilibrium, else
        ``{"start": what, "error": why the initial one failed}``.

    Raises
    ------
    StageFailure
        Stage ``"initial"``: no start has an equilibrium; the message names where.
    """
    try:
        ev = problem.evaluate(init.relative_thickness, init.strain, pressure, gradient=False)
        return ev, init.relative_thickness, init.strain, pressure, None
    except PneuformError as e:
        first = " ".join(str(e).split())
    say("materialise", "initial materialisation has no equilibrium ({}); repairing the start".format(first))
    for what, tau, c, p in _starts(init, pressure, settings):
        try:
            ev = problem.evaluate(tau, c, p, gradient=False, x0=problem.target)
        except PneuformError:
            continue
        say("materialise", "initial materialisation repaired: {}".format(what))
        return ev, tau, c, p, {"start": what, "error": first}
    load_factor, vertices, where, on_edge = failure_region(problem, keys, init.relative_thickness, init.strain, pressure,
                                                           free_edge)
    why = ("a free edge of a pressurised membrane needs an edge cable" if on_edge else
           "the membrane cannot carry the load there within the thickness, strain and pressure bounds")
    raise StageFailure("initial: the initial membrane has no equilibrium under the full load (the FEM reached load "
                       "factor {:.4g}; neither the thickest membrane, a larger prestrain nor up to {:g} x the pressure "
                       "repairs it); it fails {}: {}".format(load_factor, float(settings.pressure_bounds[1]), where, why),
                       stage="initial", vertices=vertices)
