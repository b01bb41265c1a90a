"""Trial steps of the fit fail fast beyond the load ceiling and agree with the full solve otherwise."""

import numpy as np
import pytest

import compas_pneuform.fdm.equilibrium as fdm_equilibrium
from compas_pneuform.errors import ConvergenceError, NoEquilibriumError
from compas_pneuform.fdm.equilibrium import FDMData
from compas_pneuform.fit.problem import FitProblem


def grid(n=6):
    """A square n x n net of 1 m cells, boundary supported, with its quad faces (m)."""
    ij = np.array([(i, j) for j in range(n + 1) for i in range(n + 1)], float)
    V = np.c_[ij, np.zeros(len(ij))]
    k = lambda i, j: j * (n + 1) + i  # noqa: E731
    E = [(k(i, j), k(i + 1, j)) for j in range(n + 1) for i in range(n)] + \
        [(k(i, j), k(i, j + 1)) for j in range(n) for i in range(n + 1)]
    F = [[k(i, j), k(i + 1, j), k(i + 1, j + 1), k(i, j + 1)] for j in range(n) for i in range(n)]
    fixed = [k(i, j) for j in range(n + 1) for i in range(n + 1) if i in (0, n) or j in (0, n)]
    return V, np.array(E), fixed, F


def problem(q, pressure):
    V, E, fixed, F = grid()
    data = FDMData.from_params(vertices=V, edges=E, fixed=fixed, forcedensities=np.full(len(E), q), faces=F)
    return FitProblem(data, None, V, "vertex", dict(pressure=pressure, area_load=0.0, point_loads=None)), len(E)


def count_factorisations(monkeypatch):
    count = {"n": 0}
    splu = fdm_equilibrium.splu

    def counted(*args, **kwargs):
        count["n"] += 1
        return splu(*args, **kwargs)

    monkeypatch.setattr(fdm_equilibrium, "splu", counted)
    return count


def test_trial_equals_solve_where_an_equilibrium_exists():
    pb, m = problem(100.0, 20.0)
    ref, _ = pb.solve(np.full(m, 100.0))
    q = np.full(m, 100.0) * (1.0 + 0.05 * np.cos(np.arange(m)))
    full, _ = pb.solve(q)
    pb.warm_start(ref.vertices)
    trial, _ = pb.trial(q)
    assert full.converged and trial.converged
    assert np.abs(trial.vertices - full.vertices).max() <= 1e-9 * np.abs(full.vertices).max()
    assert pb.continuation  # restored


def test_trial_beyond_the_ceiling_fails_fast(monkeypatch):
    pb, m = problem(100.0, 20.0)
    ok, _ = pb.solve(np.full(m, 100.0))
    low = np.full(m, 1.0)  # far below the force densities that carry 20 Pa
    count = count_factorisations(monkeypatch)
    pb.warm_start(ok.vertices)
    with pytest.raises(NoEquilibriumError):
        pb.solve(low)
    full = count["n"]
    count["n"] = 0
    pb.warm_start(ok.vertices)
    with pytest.raises((ConvergenceError, NoEquilibriumError)):
        pb.trial(low)
    assert pb.continuation
    assert count["n"] < full
