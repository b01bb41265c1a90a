"""Benchmark of the cable element against Kratos' CableElement3D2N on a square cable net.

The net: an n x n grid of cables over a square of side SPAN, every grid edge a cable of axial
stiffness EA, rest length = its length in the flat rest grid. The perimeter nodes are fixed,
pulled outward by the factor 1 + STRETCH about the centre (the pretension), and every inner node
carries a point load P along -z. Both codes use the same law: a tension-only truss with the
Green-Lagrange strain e = (l^2 - l0^2) / (2 l0^2) and N = EA e l / l0 (Kratos: TrussConstitutiveLaw,
no prestress; ours: cpp/core/cable.hpp, whose smoothing band of 1e-5 strain above slack is not
reached here: every cable is taut; with --case slack a light pretension and in-plane loads shorten
some cables below their rest length, and the peers must agree on which go slack). Compared: node positions (max difference / span) and the
cable forces (max relative difference), with the wall time of each solve.

Ours: MembraneModel with cables only (no triangles), one solve from the flat rest grid (support
displacement and loads stepped together). Kratos: ResidualBasedNewtonRaphsonStrategy with
ResidualBasedBlockBuilderAndSolver and the Eigen "sparse_lu" of LinearSolversApplication (the
best linear solver in the PyPI wheels: no pardiso/cholmod/umfpack), ResidualCriteria(1e-10, 1e-12),
in two steps: the perimeter displacement with the inner nodes held in z (the flat, unstressed net
has no transverse stiffness), then the loads with the nodes free. Kratos runs in a subprocess so
that its OpenMP threads do not load our timings, with OMP_NUM_THREADS=1 by default (our solver is
single-threaded; on a loaded machine Kratos' spinning OpenMP threads cost it up to 50x:
--kratos-threads sets it).

Usage: python benchmarks/bench_cables.py [--sizes 10 30 60] [--case taut|slack] [--kratos-threads 1]
"""

import argparse
import json
import os
import subprocess
import sys
import time

import numpy as np

from compas_pneuform.fem.membrane import MembraneModel

SPAN, EA, STRETCH, P = 10.0, 1.5e7, 2e-3, 1e3  # m, N (12 mm steel cable), pretension strain, N per inner node
# case "slack": a light pretension (strain 1e-4) and in-plane loads that shorten some cables below
# their rest length: the two peers must agree on which cables go slack
SLACK_STRETCH = 1e-4


def grid(n, case="taut"):
    """Rest nodes (flat), cables (grid edges not on the perimeter), perimeter nodes and their positions."""
    xs = np.linspace(-SPAN / 2, SPAN / 2, n + 1)
    V = np.array([[x, y, 0.0] for y in xs for x in xs])
    idx = lambda i, j: j * (n + 1) + i  # noqa: E731
    border = sorted({idx(i, j) for i in range(n + 1) for j in range(n + 1) if i in (0, n) or j in (0, n)})
    bset = set(border)
    cables = []
    for j in range(n + 1):
        for i in range(n + 1):
            for a, b in ((idx(i, j), idx(i + 1, j) if i < n else None), (idx(i, j), idx(i, j + 1) if j < n else None)):
                if b is not None and not (a in bset and b in bset):
                    cables.append((a, b))
    cables = np.array(cables)
    stretch = STRETCH if case == "taut" else SLACK_STRETCH
    support = V[border] * np.array([1 + stretch, 1 + stretch, 1.0])
    loads = np.zeros_like(V)
    inner = np.setdiff1d(np.arange(len(V)), border)
    if case == "taut":
        loads[inner, 2] = -P
    else:  # pull the centre node in +x, its neighbour two cells on in -x (and +y), one node down
        c = (n // 2) * (n + 1) + n // 2
        loads[c] = [4 * P, 0.0, 0.0]
        loads[c + 2] = [-4 * P, P, 0.0]
        loads[c + 3 * (n + 1)] = [0.0, 0.0, -3 * P]
    l0 = np.linalg.norm(V[cables[:, 1]] - V[cables[:, 0]], axis=1)
    return V, cables, np.array(border), support, loads, l0


def run_ours(n, case):
    V, cables, border, support, loads, l0 = grid(n, case)
    t0 = time.perf_counter()
    model = MembraneModel(rest_vertices=V, triangles=None, fixed=border, E=1.0, nu=0.3, cables=cables)
    res = model.solve(cable_EA=EA, cable_rest_length=l0, point_loads=loads, fixed_positions=support, tol=1e-12)
    elapsed = time.perf_counter() - t0
    return dict(time=elapsed, iterations=res.iterations, converged=res.converged, x=res.vertices,
                forces=res.cable_forces, slack=int(res.cable_slack.sum()))


def run_kratos(n, case, maxiter=100):
    import KratosMultiphysics as KM
    import KratosMultiphysics.LinearSolversApplication  # noqa: F401  (registers Eigen "sparse_lu")
    import KratosMultiphysics.StructuralMechanicsApplication as SMA
    from KratosMultiphysics.python_linear_solver_factory import ConstructSolver

    KM.Logger.GetDefaultOutput().SetSeverity(KM.Logger.Severity.WARNING)
    V, cables, border, support, loads, l0 = grid(n, case)
    t0 = time.perf_counter()
    model = KM.Model()
    mp = model.CreateModelPart("net")
    mp.ProcessInfo[KM.DOMAIN_SIZE] = 3
    for var in (KM.DISPLACEMENT, KM.REACTION, KM.VOLUME_ACCELERATION, SMA.POINT_LOAD):
        mp.AddNodalSolutionStepVariable(var)
    for i, (x, y, z) in enumerate(V):
        mp.CreateNewNode(i + 1, x, y, z)
    for c in "XYZ":
        KM.VariableUtils().AddDof(getattr(KM, "DISPLACEMENT_" + c), getattr(KM, "REACTION_" + c), mp)
    prop = mp.GetProperties()[1]
    prop.SetValue(KM.YOUNG_MODULUS, EA)  # unit cross-section: E A = EA
    prop.SetValue(SMA.CROSS_AREA, 1.0)
    prop.SetValue(KM.DENSITY, 0.0)
    prop.SetValue(SMA.TRUSS_PRESTRESS_PK2, 0.0)
    prop.SetValue(KM.CONSTITUTIVE_LAW, SMA.TrussConstitutiveLaw())
    for e, (a, b) in enumerate(cables):
        mp.CreateNewElement("CableElement3D2N", e + 1, [int(a) + 1, int(b) + 1], prop)
    inner = np.setdiff1d(np.arange(len(V)), border)
    loaded = np.flatnonzero(np.abs(loads).sum(axis=1))
    for c, i in enumerate(loaded):
        mp.CreateNewCondition("PointLoadCondition3D1N", c + 1, [int(i) + 1], prop)
    solver = ConstructSolver(KM.Parameters('{"solver_type": "sparse_lu"}'))
    scheme = KM.ResidualBasedIncrementalUpdateStaticScheme()
    crit = KM.ResidualCriteria(1e-10, 1e-12)
    crit.SetEchoLevel(0)
    bs = KM.ResidualBasedBlockBuilderAndSolver(solver)
    strategy = KM.ResidualBasedNewtonRaphsonStrategy(mp, scheme, crit, bs, maxiter, True, False, True)
    strategy.SetEchoLevel(0)
    strategy.Initialize()
    its = []
    # step 1: the perimeter displacement (pretension), inner nodes held in z
    for k, i in enumerate(border):
        node = mp.GetNode(int(i) + 1)
        for c, comp in enumerate("XYZ"):
            node.Fix(getattr(KM, "DISPLACEMENT_" + comp))
    for i in inner:
        mp.GetNode(int(i) + 1).Fix(KM.DISPLACEMENT_Z)
    mp.CloneTimeStep(1.0)
    mp.ProcessInfo[KM.STEP] = 1
    for k, i in enumerate(border):
        node = mp.GetNode(int(i) + 1)
        for c, comp in enumerate("XYZ"):
            node.SetSolutionStepValue(getattr(KM, "DISPLACEMENT_" + comp), float(support[k, c] - V[i, c]))
    strategy.Solve()
    its.append(mp.ProcessInfo[KM.NL_ITERATION_NUMBER])
    # step 2: the loads, inner nodes free
    for i in inner:
        mp.GetNode(int(i) + 1).Free(KM.DISPLACEMENT_Z)
    mp.CloneTimeStep(2.0)
    mp.ProcessInfo[KM.STEP] = 2
    for i in loaded:
        mp.GetNode(int(i) + 1).SetSolutionStepValue(SMA.POINT_LOAD, [float(v) for v in loads[i]])
    strategy.Solve()
    its.append(mp.ProcessInfo[KM.NL_ITERATION_NUMBER])
    elapsed = time.perf_counter() - t0
    x = np.array([[node.X, node.Y, node.Z] for node in mp.Nodes])
    d = x[cables[:, 1]] - x[cables[:, 0]]
    lengths = np.linalg.norm(d, axis=1)
    forces = EA * (lengths ** 2 - l0 ** 2) / (2 * l0 ** 2) * lengths / l0  # the law; compression -> 0 below
    forces = np.where(lengths > l0, forces, 0.0)
    return dict(time=elapsed, iterations=its, converged=max(its) < maxiter, x=x.tolist(), forces=forces.tolist(),
                slack=int(np.sum(lengths <= l0)))


def kratos_subprocess(n, case, threads):
    env = dict(os.environ, OMP_NUM_THREADS=str(threads))
    out = subprocess.run([sys.executable, __file__, "--kratos-worker", str(n), "--case", case], capture_output=True,
                         text=True, check=True, env=env).stdout
    return json.loads(out.strip().splitlines()[-1])


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[10, 30, 60], help="cells per side of the net")
    ap.add_argument("--case", choices=["taut", "slack"], default="taut")
    ap.add_argument("--kratos-threads", type=int, default=1, help="OMP_NUM_THREADS of the Kratos run")
    ap.add_argument("--kratos-worker", type=int, help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.kratos_worker:
        print(json.dumps(run_kratos(args.kratos_worker, args.case)))
        return
    what = (f"perimeter stretch {STRETCH:g}, P {P:g} N per inner node" if args.case == "taut" else
            f"perimeter stretch {SLACK_STRETCH:g}, in-plane loads {4 * P:g} N at two nodes, {3 * P:g} N down at one")
    print(f"square cable net ({args.case}), span {SPAN:g} m, EA {EA:g} N, {what}; "
          f"Kratos CableElement3D2N with linear solver sparse_lu (Eigen SparseLU), OMP_NUM_THREADS={args.kratos_threads}; "
          "times in s", flush=True)
    print(f"{'cells':>5} {'nodes':>6} {'cables':>6} {'ours s':>7} {'it':>3} {'Kratos s':>8} {'Kr it':>6} "
          f"{'max sag m':>9} {'max |dx|/span':>13} {'max dN/N':>9} {'max N kN':>8} {'slack':>5} {'Kr slack':>8} {'ratio':>6}",
          flush=True)
    for n in args.sizes:
        o = run_ours(n, args.case)
        kr = kratos_subprocess(n, args.case, args.kratos_threads)
        dx = np.max(np.abs(o["x"] - np.array(kr["x"]))) / SPAN
        fk = np.array(kr["forces"])
        dN = np.max(np.abs(o["forces"] - fk)) / np.max(fk)
        flags = ("" if o["converged"] else " (ours not converged)") + ("" if kr["converged"] else " (Kratos not converged)")
        print(f"{n:>5} {len(o['x']):>6} {len(o['forces']):>6} {o['time']:>7.3f} {o['iterations']:>3} {kr['time']:>8.3f} "
              f"{'+'.join(str(i) for i in kr['iterations']):>6} {-o['x'][:, 2].min():>9.4f} {dx:>13.2e} {dN:>9.2e} "
              f"{o['forces'].max() / 1e3:>8.2f} {o['slack']:>5} {kr['slack']:>8} {kr['time'] / o['time']:>5.1f}x{flags}", flush=True)


if __name__ == "__main__":
    main()
