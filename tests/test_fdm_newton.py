"""Newton's method of the FDM equilibrium with ``stall``: a trial solve that crawls gives up."""

import numpy as np
import pytest

from compas_pneuform.errors import ConvergenceError, NoEquilibriumError
from compas_pneuform.fdm.equilibrium import FDMData
from test_fit_speed import grid


def net(n=8, q=100.0):
    """An n x n grid net over 1 m x 1 m (load ceiling about 400 Pa at q = 100 N/m for n = 8)."""
    V, E, fixed, F = grid(n)
    V = V / n
    return FDMData.from_params(vertices=V, edges=E, fixed=fixed, forcedensities=np.full(len(E), q), faces=F), V, E, F


def test_stall_gives_up_on_a_crawl_and_keeps_the_equilibrium():
    data, *_ = net()
    ref = data.solve(pressure=300.0)  # with continuation from the linear solution
    x0 = ref.vertices + 2.0 * np.random.default_rng(0).standard_normal(ref.vertices.shape)  # a poor warm start
    slow = data.solve(x0=x0, pressure=300.0, continuation=False)
    fast = data.solve(x0=x0, pressure=300.0, continuation=False, stall=5)
    # the warm start crawls; with stall it is dropped for the linear solution, which converges at once
    assert slow.converged and fast.converged
    assert fast.iterations < slow.iterations
    for r in (slow, fast):
        assert np.abs(r.vertices - ref.vertices).max() <= 1e-9 * np.abs(ref.vertices).max()


def test_stall_fails_fast_above_the_ceiling():
    data, *_ = net()
    with pytest.raises(NoEquilibriumError):
        data.solve(pressure=1500.0)  # above the load ceiling of q = 100 N/m (about 400 Pa)
    with pytest.raises(ConvergenceError) as slow:
        data.solve(pressure=1500.0, continuation=False)
    with pytest.raises(ConvergenceError) as fast:
        data.solve(pressure=1500.0, continuation=False, stall=5)
    assert fast.value.iterations <= 1 + 5 + 1 < slow.value.iterations  # linear solve, 5 Newton steps


def test_stall_does_not_touch_a_converging_newton():
    data, *_ = net()
    for p in (50.0, 300.0):
        a = data.solve(pressure=p, continuation=False)
        b = data.solve(pressure=p, continuation=False, stall=2)
        assert a.iterations == b.iterations
        assert np.array_equal(a.vertices, b.vertices)
