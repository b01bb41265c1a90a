"""Benchmark: our forward solve vs compas_fd.fd_numpy, and our fit vs jax_fdm (optional).

Run ``python benchmarks/bench_fit.py`` (add ``--sizes 50 100`` for grids of 51^2 = 2.6k and
101^2 = 10.2k nodes, the default). Every timing is end to end: building the matrices (and for
jax_fdm its network, structure, JIT compilation) is included. Same problems for both codes:

* forward: a square grid net, boundary fixed, random q in [1, 5] N/m, random downward point
  loads; same inputs to ``fd_numpy`` and ``solve_equilibrium``; coordinates must agree to 1e-9.
* fit: the target is the equilibrium of the grid under known random q; both fits start from
  uniform q and minimise the squared distance of the free nodes to the target nodes (the
  vertex objective); each stops at its own tolerance, and both final deviations are printed
  so the accuracy can be compared (ours must be at least as close).

jax_fdm is optional (``pip install jax-fdm``); without it that part is skipped with a message.
"""

import argparse
import time

import numpy as np
from compas_fd.solvers import fd_numpy

from compas_pneuform.fdm.equilibrium import solve_equilibrium
from compas_pneuform.fit import fit_forcedensities


def grid(nx, size=10.0):
    t = np.linspace(0.0, size, nx + 1)
    X, Y = np.meshgrid(t, t, indexing="ij")
    xyz = np.c_[X.ravel(), Y.ravel(), np.zeros(X.size)]
    idx = np.arange(X.size).reshape(nx + 1, nx + 1)
    edges = np.r_[np.c_[idx[:-1].ravel(), idx[1:].ravel()], np.c_[idx[:, :-1].ravel(), idx[:, 1:].ravel()]]
    fixed = np.unique(np.r_[idx[0], idx[-1], idx[:, 0], idx[:, -1]])
    return xyz, edges, fixed


def best_of(fun, repeat):
    times, out = [], None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fun()
        times.append(time.perf_counter() - t)
    return min(times), out


def bench_forward(xyz, edges, fixed, q, loads, repeat=3):
    args = dict(vertices=xyz.tolist(), fixed=fixed.tolist(), edges=edges.tolist(), forcedensities=q.tolist(),
                loads=loads.tolist())
    t_fd, ref = best_of(lambda: fd_numpy(**args), repeat)
    t_us, ours = best_of(lambda: solve_equilibrium(vertices=xyz, edges=edges, fixed=fixed, forcedensities=q,
                                                   point_loads=loads), repeat)
    assert np.abs(np.asarray(ref.vertices) - ours.vertices).max() < 1e-9
    return t_us, t_fd


def bench_fit_ours(xyz, edges, fixed, target, loads):
    t = time.perf_counter()
    r = fit_forcedensities(vertices=xyz, edges=edges, fixed=fixed, target_vertices=target, point_loads=loads,
                           objective="vertex", q0=np.full(len(edges), 3.0), qbounds=(1e-3, None), tol=1e-9)
    return time.perf_counter() - t, r.deviation.max(), r.iterations


def _jax_worker(queue, *args):
    try:
        queue.put(bench_fit_jax(*args))
    except Exception as err:  # report, do not hang the parent
        queue.put((None, f"jax_fdm failed: {err}"))


def bench_fit_jax_timeout(timeout, *args):
    """jax_fdm fit in a separate process; (elapsed, deviation) or (None, reason)."""
    import multiprocessing as mp

    ctx = mp.get_context("spawn")
    queue = ctx.Queue()
    proc = ctx.Process(target=_jax_worker, args=(queue,) + args)
    t = time.perf_counter()
    proc.start()
    proc.join(timeout)
    if proc.is_alive():
        proc.terminate()
        proc.join()
        return -(time.perf_counter() - t), f"jax_fdm stopped after {timeout:.0f} s (time is a lower bound)"
    return queue.get() if not queue.empty() else (None, "jax_fdm process ended without a result")


def bench_fit_jax(xyz, edges, fixed, target, loads, maxiter):
    try:
        from jax_fdm.datastructures import FDNetwork
        from jax_fdm.equilibrium import constrained_fdm
        from jax_fdm.goals import NodePointGoal
        from jax_fdm.losses import Loss, SquaredError
        from jax_fdm.optimization import LBFGSB
        from jax_fdm.parameters import EdgeForceDensityParameter
    except ImportError as err:
        return None, f"jax_fdm not importable ({err}); pip install jax-fdm to compare"
    t = time.perf_counter()
    network = FDNetwork.from_nodes_and_edges(xyz.tolist(), [tuple(map(int, e)) for e in edges])
    network.nodes_supports([int(i) for i in fixed])
    network.edges_forcedensities(3.0)
    for i in range(len(xyz)):
        network.node_load(i, loads[i].tolist())
    free = np.setdiff1d(np.arange(len(xyz)), fixed)
    goals = [NodePointGoal(int(i), target=target[i].tolist()) for i in free]
    parameters = [EdgeForceDensityParameter(edge, 1e-3, None) for edge in network.edges()]
    result = constrained_fdm(network, optimizer=LBFGSB(), loss=Loss(SquaredError(goals)), parameters=parameters,
                             maxiter=maxiter, tol=1e-12)
    elapsed = time.perf_counter() - t
    x = np.array([result.node_coordinates(i) for i in range(len(xyz))])
    return elapsed, float(np.linalg.norm(x - target, axis=1).max())


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[50, 100], help="grid cells per side")
    parser.add_argument("--jax-maxiter", type=int, default=1000, help="iteration cap of the jax_fdm fit")
    parser.add_argument("--jax-timeout", type=float, default=900.0, help="seconds before the jax_fdm fit is stopped")
    args = parser.parse_args()
    rows = []
    for nx in args.sizes:
        xyz, edges, fixed = grid(nx)
        rng = np.random.default_rng(nx)
        q = rng.uniform(1.0, 5.0, len(edges))
        loads = np.zeros_like(xyz)
        loads[:, 2] = -rng.uniform(0.5, 1.5, len(xyz)) * (10.0 / nx) ** 2
        t_us, t_fd = bench_forward(xyz, edges, fixed, q, loads)
        rows.append((f"forward  {len(xyz):6d} nodes", t_us, "compas_fd.fd_numpy", t_fd, ""))
        target = solve_equilibrium(vertices=xyz, edges=edges, fixed=fixed, forcedensities=q, point_loads=loads,
                                   tol=1e-14).vertices
        t_fit, dev, its = bench_fit_ours(xyz, edges, fixed, target, loads)
        jax = bench_fit_jax_timeout(args.jax_timeout, xyz, edges, fixed, target, loads, args.jax_maxiter)
        if jax[0] is None:
            rows.append((f"fit      {len(xyz):6d} nodes", t_fit, "jax_fdm (skipped)", None, jax[1]))
        elif jax[0] < 0:
            rows.append((f"fit      {len(xyz):6d} nodes", t_fit, "jax_fdm constrained_fdm LBFGSB", -jax[0],
                         f"{jax[1]}; ours: max deviation {dev:.1e} m ({its} it)"))
        else:
            rows.append((f"fit      {len(xyz):6d} nodes", t_fit, "jax_fdm constrained_fdm LBFGSB", jax[0],
                         f"max deviation: ours {dev:.1e} m ({its} it), jax_fdm {jax[1]:.1e} m"))
    print(f"\n{'problem':22s} {'ours (s)':>9s}  {'reference':32s} {'ref (s)':>9s} {'speed-up':>9s}  note")
    for name, t_us, ref, t_ref, note in rows:
        ratio = f"{t_ref / t_us:8.1f}x" if t_ref else "      n/a"
        ratio = (">" + ratio.strip()).rjust(9) if "lower bound" in note else ratio
        tr = f"{t_ref:9.3f}" if t_ref else "      n/a"
        print(f"{name:22s} {t_us:9.3f}  {ref:32s} {tr} {ratio}  {note}")


if __name__ == "__main__":
    main()
