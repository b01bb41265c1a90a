"""Benchmark of the membrane FEM: Hencky's disc and a wrinkling annulus against Kratos, wrinkling on vs off.

Times model set-up (pattern, fill-reducing order), assembly, factorisation, Newton iterations and
total for a solve from the flat, stress-free disc, a re-solve near the solution (+10 %
pressure from the converged state) and, from the same state, the pipeline's common case: an
added concrete load per current area (0.2 p, non-symmetric tangent: GMRES preconditioned by the
Cholesky factor of its symmetric part). When KratosMultiphysics and its
StructuralMechanicsApplication are importable, Kratos' MembraneElement3D3N (with
SurfaceLoadCondition3D3N pressure and a Newton-Raphson strategy) runs on the same meshes in the
same run (in a subprocess, so that its OpenMP threads do not load our timings) and the ratios
are printed. Kratos' linear solver is the best direct solver its installed wheels register, as a
Kratos user would configure it (``"solver_type": "LinearSolversApplication.pardiso_lu"`` when the
LinearSolversApplication was built with MKL, else its Eigen ``sparse_lu``, else the core's
``skyline_lu_factorization``); the header prints which.

Wrinkling case (``--wrinkle-sizes``, numbers of vertices per ring): the Stein-Hedgepeth annulus
(hub radius 1 m, rim 50 m, E = 1 MPa, nu = 0.3, h = 1 mm, uniform pretension by a 1e-4
pre-stretch of hub and rim, z held), the hub turned rigidly by the angle that gives the torque
ratio m = M / (2 pi a^2 T) = 3 (found by our solver beforehand, untimed); both codes solve it
from the unstressed shape with the final boundary positions: ours with ``wrinkling=True``,
Kratos' MembraneElement3D3N with ``WrinklingLinear2DLaw`` (ConstitutiveLawsApplication) around
``LinearElasticPlaneStress2DLaw`` by material modification (sub-properties). Printed: times,
Newton iterations, the torque ratio each code's reactions give, the outer radius R/a of the
wrinkled zone (area-equivalent, from the state of each face by the mixed criterion, evaluated
on either solution with our model; Stein-Hedgepeth: 1.9025 at m = 3, b/a = 50), the number of
faces whose state differs between the two solutions, and the largest displacement difference
relative to the largest displacement.

Then the tension-field membrane (``wrinkling=True``) at about 10k triangles: the Hencky disc
(taut everywhere: the same answer, the cost of the relaxed law alone) with wrinkling on and off,
and a case that wrinkles: a 1 m square, E = 1 MPa, nu = 0.3, 1 mm, its edges pulled 5 % in x and
pushed in 2 % in y, inflated by 20 Pa (a taut centre, wrinkled bands along the pushed edges).
The same solve without the local correction of the tension-field front (``local=False``) is
timed beside it. Plain SVK on that case carries compression and has no stable equilibrium (its Newton fails, which
is printed), so its wrinkling time is set against the plain solve of its taut twin (the same
square with the y edges held, not pushed in).

Usage: python benchmarks/bench_membrane.py [--sizes 13 41 91] [--kratos-limit 300] [--wrinkling-grid 71]
[--wrinkle-sizes 32 90] (sizes are numbers of rings; 6 r^2 triangles; the wrinkling square has
2 g^2 triangles; wrinkle sizes are vertices per ring of the annulus).
"""

import argparse
import importlib.util
import json
import os
import subprocess
import sys
import time

import numpy as np

from compas_pneuform.fem.membrane import MembraneModel

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "tests"))
from test_membrane_meshes import disc  # noqa: E402  (the tests' mesh generators)
from test_wrinkling_validation import A_HUB, B_RIM, annulus_mesh  # noqa: E402

E, NU, H, A, LOAD = 1e6, 0.3, 1e-3, 1.0, 1e-3  # p a / (E h) = 1e-3
K_HENCKY = 0.6534


def run_ours(V, T, rim, p):
    t0 = time.perf_counter()
    model = MembraneModel(rest_vertices=V, triangles=T, fixed=rim, E=E, nu=NU)
    setup = time.perf_counter() - t0
    res = model.solve(thickness=H, pressure=p)
    near = model.solve(thickness=H, pressure=1.1 * p, x0=res.vertices)
    # the pipeline's common case: concrete weight per current area on top (non-symmetric tangent)
    conc = model.solve(thickness=H, pressure=p, area_load=0.2 * p, x0=res.vertices)
    i = res.info
    return dict(
        setup=setup,
        assembly=i["time_assembly"],
        factorization=i["time_factorization"],
        factorizations=i["factorizations"],
        iterations=res.iterations,
        solve=res.time_s,
        total=setup + res.time_s,
        near_iterations=near.iterations,
        near_time=near.time_s,
        conc_iterations=conc.iterations,
        conc_time=conc.time_s,
        w0=res.vertices[0, 2],
        converged=res.converged and near.converged and conc.converged,
    )


def square(n, a=1.0):
    """Structured n x n square of side a (m) with alternating diagonals; returns V, T, rim."""
    s = np.linspace(-a / 2, a / 2, n + 1)
    X, Y = np.meshgrid(s, s, indexing="ij")
    V = np.c_[X.ravel(), Y.ravel(), np.zeros(X.size)]
    T = []
    for i in range(n):
        for j in range(n):
            p, q, r, t = i * (n + 1) + j, (i + 1) * (n + 1) + j, (i + 1) * (n + 1) + j + 1, i * (n + 1) + j + 1
            T += [[p, q, r], [p, r, t]] if (i + j) % 2 == 0 else [[p, q, t], [q, r, t]]
    rim = np.where((np.abs(V[:, 0]) > a / 2 * (1 - 1e-9)) | (np.abs(V[:, 1]) > a / 2 * (1 - 1e-9)))[0]
    return V, np.array(T), rim


def timed_solve(V, T, rim, wrinkling, repeat=3, **solve):
    """Set-up and solve from the rest state; the best of `repeat` runs (the machine is shared)."""
    elapsed = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        model = MembraneModel(rest_vertices=V, triangles=T, fixed=rim, E=E, nu=NU, wrinkling=wrinkling)
        res = model.solve(thickness=H, raise_on_failure=False, **solve)
        elapsed = min(elapsed, time.perf_counter() - t0)
    state = model.tension_state(res.vertices)
    return dict(
        time=elapsed,
        iterations=res.iterations,
        factorizations=res.info["factorizations"],
        chord=res.info["chord_steps"],
        local=res.info["local_steps"],
        converged=res.converged,
        wrinkled=state["wrinkled_area_ratio"],
        slack=state["slack_area_ratio"],
        min_stress=float(res.stress[:, 1].min()),
        vertices=res.vertices,
    )


def bench_wrinkling(rings, grid):
    print("\nTension field (wrinkling=True) against plain SVK, times in s (set-up + solve, best of 3)", flush=True)
    print(
        f"{'case':<34} {'triangles':>9} {'wrinkling':>9} {'time':>7} {'Newton':>6} {'#fact':>5} {'chord':>5} {'local':>5} "
        f"{'wrinkled':>8} {'slack':>6} {'min s2 Pa':>10} {'converged':>9}",
        flush=True,
    )

    def row(name, ntri, wr, o):
        print(
            f"{name:<34} {ntri:>9} {str(wr):>9} {o['time']:>7.3f} {o['iterations']:>6} {o['factorizations']:>5} {o['chord']:>5} {o['local']:>5} "
            f"{o['wrinkled']:>8.3f} {o['slack']:>6.3f} {o['min_stress']:>10.4g} {str(o['converged']):>9}",
            flush=True,
        )

    V, T, rim = disc(A, rings)
    p = LOAD * E * H / A
    off = timed_solve(V, T, rim, False, pressure=p)
    on = timed_solve(V, T, rim, True, pressure=p)
    row("Hencky disc (taut)", len(T), False, off)
    row("Hencky disc (taut)", len(T), True, on)
    V, T, rim = square(grid)
    pushed = V[rim] * [1.05, 0.98, 1.0]
    held = V[rim] * [1.05, 1.0, 1.0]
    twin = timed_solve(V, T, rim, False, pressure=20.0, fixed_positions=held)
    # (one attempt of 50 Newton iterations without load stepping: it does not converge)
    plain = timed_solve(V, T, rim, False, repeat=1, pressure=20.0, fixed_positions=pushed, maxiter=50, load_stepping=False)
    wr = timed_solve(V, T, rim, True, pressure=20.0, fixed_positions=pushed)
    # the same two solves with Newton steps only (no chord steps)
    twin_n = timed_solve(V, T, rim, False, pressure=20.0, fixed_positions=held, chord=False)
    wr_n = timed_solve(V, T, rim, True, pressure=20.0, fixed_positions=pushed, chord=False)
    # ... and without the local correction of the tension-field front
    wr_l = timed_solve(V, T, rim, True, pressure=20.0, fixed_positions=pushed, local=False)
    row("square, y held (taut twin)", len(T), False, twin)
    row("square, y pushed in 2 % (wrinkles)", len(T), False, plain)
    row("square, y pushed in 2 % (wrinkles)", len(T), True, wr)
    row("square, y held, no chord steps", len(T), False, twin_n)
    row("square, y pushed, no chord steps", len(T), True, wr_n)
    row("square, y pushed, no local steps", len(T), True, wr_l)
    print(
        f"ratio wrinkling / plain: Hencky disc {on['time'] / off['time']:.2f}x "
        f"(same answer: max |dx| = {np.abs(on['vertices'] - off['vertices']).max():.1e} m); "
        f"wrinkling square / plain taut twin {wr['time'] / twin['time']:.2f}x (goal <= 1.5x; "
        f"without chord steps {wr_n['time'] / twin_n['time']:.2f}x, without local steps "
        f"{wr_l['time'] / twin['time']:.2f}x)",
        flush=True,
    )


def run_kratos(V, T, rim, p, maxiter=100):
    """Kratos MembraneElement3D3N; starts from a paraboloid at half the Hencky deflection
    (a flat start has a singular tangent). Returns time, iterations, centre deflection."""
    import KratosMultiphysics as KM
    import KratosMultiphysics.StructuralMechanicsApplication as SMA

    KM.Logger.GetDefaultOutput().SetSeverity(KM.Logger.Severity.WARNING)

    t0 = time.perf_counter()
    model = KM.Model()
    mp = model.CreateModelPart("disc")
    mp.ProcessInfo[KM.DOMAIN_SIZE] = 3
    for var in (KM.DISPLACEMENT, KM.REACTION, KM.POSITIVE_FACE_PRESSURE, KM.VOLUME_ACCELERATION):
        mp.AddNodalSolutionStepVariable(var)
    for i, (x, y, z) in enumerate(V):
        mp.CreateNewNode(i + 1, x, y, z)
    for c in "XYZ":
        KM.VariableUtils().AddDof(getattr(KM, "DISPLACEMENT_" + c), getattr(KM, "REACTION_" + c), mp)
    prop = mp.GetProperties()[1]
    prop.SetValue(KM.YOUNG_MODULUS, E)
    prop.SetValue(KM.POISSON_RATIO, NU)
    prop.SetValue(KM.THICKNESS, H)
    prop.SetValue(KM.DENSITY, 1.0)
    prop.SetValue(KM.CONSTITUTIVE_LAW, SMA.LinearElasticPlaneStress2DLaw())
    for e, tri in enumerate(T):
        ids = [int(v) + 1 for v in tri]
        mp.CreateNewElement("MembraneElement3D3N", e + 1, ids, prop)
        mp.CreateNewCondition("SurfaceLoadCondition3D3N", e + 1, ids, prop)
    w_guess = 0.5 * K_HENCKY * A * LOAD ** (1 / 3)
    for node in mp.Nodes:
        node.SetSolutionStepValue(KM.POSITIVE_FACE_PRESSURE, -p)  # Kratos: positive acts against the normal
        r2 = node.X0**2 + node.Y0**2
        node.SetSolutionStepValue(KM.DISPLACEMENT_Z, w_guess * (1 - r2))
    for i in rim:
        n = mp.GetNode(int(i) + 1)
        n.SetSolutionStepValue(KM.DISPLACEMENT_Z, 0.0)
        for c in "XYZ":
            n.Fix(getattr(KM, "DISPLACEMENT_" + c))
    KM.VariableUtils().UpdateCurrentPosition(mp.Nodes)
    its, converged = kratos_newton(mp, maxiter)
    elapsed = time.perf_counter() - t0
    w0 = mp.GetNode(1).Z  # node 1 is the centre
    return dict(time=elapsed, iterations=its, w0=w0, converged=converged, solver=kratos_solver_type())


def kratos_solver_type():
    """The best direct linear solver the installed Kratos wheels register (see module docstring)."""
    import KratosMultiphysics as KM

    try:
        import KratosMultiphysics.LinearSolversApplication  # noqa: F401  (registers its solvers)
    except ImportError:
        return "skyline_lu_factorization"
    factory = KM.LinearSolverFactory()
    for name in ("pardiso_lu", "sparse_lu"):
        if factory.Has(name):
            return "LinearSolversApplication." + name
    return "skyline_lu_factorization"


def kratos_newton(mp, maxiter):
    """Static Newton-Raphson of Kratos on model part ``mp`` (residual criterion 1e-10 relative,
    1e-14 absolute, as ours); returns (iterations, converged)."""
    import KratosMultiphysics as KM
    from KratosMultiphysics.python_linear_solver_factory import ConstructSolver

    solver = ConstructSolver(KM.Parameters('{"solver_type": "%s"}' % kratos_solver_type()))
    scheme = KM.ResidualBasedIncrementalUpdateStaticScheme()
    crit = KM.ResidualCriteria(1e-10, 1e-14)
    crit.SetEchoLevel(0)
    bs = KM.ResidualBasedBlockBuilderAndSolver(solver)
    strategy = KM.ResidualBasedNewtonRaphsonStrategy(mp, scheme, crit, bs, maxiter, True, False, True)
    strategy.SetEchoLevel(0)
    strategy.Initialize()
    mp.CloneTimeStep(1.0)
    mp.ProcessInfo[KM.STEP] = 1
    strategy.InitializeSolutionStep()
    strategy.Predict()
    converged = strategy.SolveSolutionStep()
    strategy.FinalizeSolutionStep()
    its = mp.ProcessInfo[KM.NL_ITERATION_NUMBER]
    return its, bool(converged) and its < maxiter


def _last_json(out):
    """The JSON line a worker printed (Kratos writes its own messages around it, also at exit)."""
    return json.loads([line for line in out.splitlines() if line.startswith("{")][-1])


KRATOS_ENV = None  # environment of the Kratos subprocesses (OMP_NUM_THREADS from --kratos-threads)


def _kratos_run(*args):
    return subprocess.run([sys.executable, __file__, *args], capture_output=True, text=True, check=True, env=KRATOS_ENV).stdout


def kratos_subprocess(rings, p):
    """Run Kratos in its own process: its OpenMP threads would otherwise slow our solver."""
    out = _kratos_run("--kratos-worker", str(rings))
    return _last_json(out)


# -- wrinkling case: Stein-Hedgepeth annulus ------------------------------------------------------
ANN_A, ANN_B, ANN_STRETCH, ANN_M = 1.0, 50.0, 1.0 + 1e-4, 3.0


def annulus(nth, seed=1):
    """Polar mesh of the annulus ANN_A <= r <= ANN_B, rings of ratio about 1 + 6.4 / nth (the
    validation test's mesh: tests/test_wrinkling_validation.annulus_mesh). Returns V, T, hub, rim."""
    assert (ANN_A, ANN_B) == (A_HUB, B_RIM)
    return annulus_mesh(6.4 / nth, nth, seed)


def annulus_targets(V, hub, rim, beta):
    """Final positions of hub (pre-stretched and turned by beta, rad) and rim (pre-stretched)."""
    c, s = np.cos(beta), np.sin(beta)
    rot = np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
    return np.r_[ANN_STRETCH * V[hub] @ rot, ANN_STRETCH * V[rim]]


def torque_ratio(x, reactions, hub):
    """m = M / (2 pi a^2 T) from the hub reactions (N) at positions x (m)."""
    tension = E * H / (1 - NU) * (ANN_STRETCH**2 - 1) / 2
    torque = abs(np.sum(x[hub, 0] * reactions[hub, 1] - x[hub, 1] * reactions[hub, 0]))
    return torque / (2 * np.pi * (ANN_STRETCH * ANN_A) ** 2 * tension)


def annulus_model(V, T, hub, rim):
    fd = np.zeros((len(V), 3), bool)
    fd[:, 2] = True
    return MembraneModel(rest_vertices=V, triangles=T, fixed=np.r_[hub, rim], E=E, nu=NU, fixed_dofs=fd, wrinkling=True)


def annulus_beta(V, T, hub, rim):
    """Hub rotation (rad) giving m = ANN_M with our solver (secant, warm-started; untimed)."""
    model = annulus_model(V, T, hub, rim)
    x = ANN_STRETCH * V

    def m_of(beta):
        nonlocal x
        res = model.solve(thickness=H, x0=x, fixed_positions=annulus_targets(V, hub, rim, beta), maxiter=100)
        x = res.vertices
        return torque_ratio(res.vertices, res.reactions, hub)

    tension = E * H / (1 - NU) * (ANN_STRETCH**2 - 1) / 2
    torque = ANN_M * 2 * np.pi * ANN_A**2 * tension
    b0 = torque / (4 * np.pi * E * H / (2 * (1 + NU))) * (1 / ANN_A**2 - 1 / ANN_B**2)  # taut torsion
    b1 = 1.2 * b0
    m0, m1 = m_of(b0), m_of(b1)
    while abs(m1 / ANN_M - 1) > 1e-6:
        b0, b1 = b1, b1 + (ANN_M - m1) * (b1 - b0) / (m1 - m0)
        m0, m1 = m1, m_of(b1)
    return b1


def run_ours_wrinkle(V, T, hub, rim, beta):
    """Ours with wrinkling on, from the unstressed annulus to the final boundary positions."""
    t0 = time.perf_counter()
    model = annulus_model(V, T, hub, rim)
    res = model.solve(thickness=H, fixed_positions=annulus_targets(V, hub, rim, beta), maxiter=100)
    elapsed = time.perf_counter() - t0
    return dict(time=elapsed, iterations=res.iterations, converged=res.converged, x=res.vertices,
                m=torque_ratio(res.vertices, res.reactions, hub), model=model, load_steps=res.load_steps)


def run_kratos_wrinkle(nth, beta, maxiter=200):
    """Kratos MembraneElement3D3N with WrinklingLinear2DLaw (around LinearElasticPlaneStress2DLaw,
    as sub-properties) on the same annulus, from the unstressed shape with the boundary
    displacements prescribed."""
    import KratosMultiphysics as KM
    import KratosMultiphysics.StructuralMechanicsApplication as SMA
    import KratosMultiphysics.ConstitutiveLawsApplication as CLA

    KM.Logger.GetDefaultOutput().SetSeverity(KM.Logger.Severity.WARNING)
    V, T, hub, rim = annulus(nth)
    fixed = np.r_[hub, rim]
    u_fixed = annulus_targets(V, hub, rim, beta) - V[fixed]
    t0 = time.perf_counter()
    model = KM.Model()
    mp = model.CreateModelPart("annulus")
    mp.ProcessInfo[KM.DOMAIN_SIZE] = 3
    for var in (KM.DISPLACEMENT, KM.REACTION, KM.VOLUME_ACCELERATION):
        mp.AddNodalSolutionStepVariable(var)
    for i, (x, y, z) in enumerate(V):
        mp.CreateNewNode(i + 1, x, y, z)
    for c in "XYZ":
        KM.VariableUtils().AddDof(getattr(KM, "DISPLACEMENT_" + c), getattr(KM, "REACTION_" + c), mp)
    prop, base = mp.GetProperties()[1], mp.GetProperties()[2]
    for pr in (prop, base):
        pr.SetValue(KM.YOUNG_MODULUS, E)
        pr.SetValue(KM.POISSON_RATIO, NU)
        pr.SetValue(KM.THICKNESS, H)
        pr.SetValue(KM.DENSITY, 1.0)
    base.SetValue(KM.CONSTITUTIVE_LAW, SMA.LinearElasticPlaneStress2DLaw())
    prop.SetValue(KM.CONSTITUTIVE_LAW, CLA.WrinklingLinear2DLaw())
    prop.AddSubProperties(base)
    for e, tri in enumerate(T):
        mp.CreateNewElement("MembraneElement3D3N", e + 1, [int(v) + 1 for v in tri], prop)
    for node in mp.Nodes:
        node.Fix(KM.DISPLACEMENT_Z)
    for i, u in zip(fixed, u_fixed):
        node = mp.GetNode(int(i) + 1)
        for k, c in enumerate("XY"):
            node.Fix(getattr(KM, "DISPLACEMENT_" + c))
            node.SetSolutionStepValue(getattr(KM, "DISPLACEMENT_" + c), float(u[k]))
    its, converged = kratos_newton(mp, maxiter)
    elapsed = time.perf_counter() - t0
    x = np.array([[n.X, n.Y, n.Z] for n in mp.Nodes])
    r = np.array([[n.GetSolutionStepValue(getattr(KM, "REACTION_" + c)) for c in "XYZ"] for n in mp.Nodes])
    return dict(time=elapsed, iterations=its, converged=converged, x=x.tolist(), m=torque_ratio(x, r, hub),
                solver=kratos_solver_type(), threads=KM.ParallelUtilities.GetNumThreads())


def kratos_wrinkle_subprocess(nth, beta):
    out = _kratos_run("--kratos-wrinkle-worker", str(nth), repr(float(beta)))
    return _last_json(out)


def kratos_info():
    """Linear solver and thread count of the installed Kratos (in a subprocess)."""
    out = _kratos_run("--kratos-info")
    return _last_json(out)


def wrinkle_table(sizes, have_kratos):
    print(
        f"\nWrinkling: Stein-Hedgepeth annulus b/a = {ANN_B / ANN_A:g}, torque ratio m = {ANN_M:g}, pre-stretch "
        f"{ANN_STRETCH - 1:g}, nu = {NU}, from the unstressed shape; times in s",
        flush=True,
    )
    head = f"{'triangles':>9} {'ours s':>7} {'its':>4} {'m':>8} {'R/a':>6}"
    if have_kratos:
        head += f" | {'Kratos s':>8} {'Kr it':>5} {'Kr m':>8} {'Kr R/a':>6} {'#states':>8} {'max|du|/max|u|':>14} {'ratio':>6}"
    print(head, flush=True)
    for nth in sizes:
        V, T, hub, rim = annulus(nth)
        beta = annulus_beta(V, T, hub, rim)
        o = run_ours_wrinkle(V, T, hub, rim, beta)
        area = 0.5 * np.linalg.norm(np.cross(V[T[:, 1]] - V[T[:, 0]], V[T[:, 2]] - V[T[:, 0]]), axis=1)

        def wrinkled_radius(state):  # area-equivalent outer radius of the wrinkled zone, m
            return np.sqrt(ANN_A**2 + area[state == 1].sum() / np.pi)

        state = o["model"].tension_state(o["x"])["state"]
        line = f"{len(T):>9} {o['time']:>7.3f} {o['iterations']:>4} {o['m']:>8.5f} {wrinkled_radius(state):>6.4f}"
        line += "" if o["converged"] else " (not converged)"
        if have_kratos:
            try:
                kr = kratos_wrinkle_subprocess(nth, beta)
                xk = np.array(kr["x"])
                state_k = o["model"].tension_state(xk)["state"]
                u = o["x"] - V
                du = np.abs(xk - o["x"]).max() / np.abs(u).max()
                flag = "" if kr["converged"] else " (not converged)"
                line += (
                    f" | {kr['time']:>8.2f} {kr['iterations']:>5} {kr['m']:>8.5f} {wrinkled_radius(state_k):>6.4f} "
                    f"{int(np.sum(state_k != state)):>8} {du:>14.2e} "
                    f"{kr['time'] / o['time']:>5.0f}x{flag}"
                )
            except Exception as exc:  # report, do not hide
                line += f" | Kratos failed: {type(exc).__name__}: {exc}"
        print(line, flush=True)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[13, 41, 91], help="rings of the disc meshes")
    ap.add_argument("--kratos-limit", type=float, default=300.0, help="skip Kratos on larger meshes once a run took longer (s)")
    ap.add_argument("--no-kratos", action="store_true")
    ap.add_argument("--kratos-threads", type=int, help="OMP_NUM_THREADS for Kratos (default: Kratos' own, all cores)")
    ap.add_argument("--wrinkle-sizes", type=int, nargs="*", default=[32, 90], help="vertices per ring of the annulus meshes")
    ap.add_argument("--wrinkling-rings", type=int, default=41, help="rings of the disc of the wrinkling comparison")
    ap.add_argument("--wrinkling-grid", type=int, default=71, help="divisions of the square of the wrinkling comparison")
    ap.add_argument("--no-wrinkling", action="store_true")
    ap.add_argument("--kratos-worker", type=int, help=argparse.SUPPRESS)
    ap.add_argument("--kratos-wrinkle-worker", nargs=2, help=argparse.SUPPRESS)
    ap.add_argument("--kratos-info", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    global KRATOS_ENV
    if args.kratos_threads:
        KRATOS_ENV = dict(os.environ, OMP_NUM_THREADS=str(args.kratos_threads))
    if args.kratos_info:
        import KratosMultiphysics as KM

        print(json.dumps(dict(solver=kratos_solver_type(), threads=KM.ParallelUtilities.GetNumThreads())))
        return
    if args.kratos_wrinkle_worker:
        kr = run_kratos_wrinkle(int(args.kratos_wrinkle_worker[0]), float(args.kratos_wrinkle_worker[1]))
        print(json.dumps(kr))
        return
    if args.kratos_worker:
        V, T, rim = disc(A, args.kratos_worker)
        print(json.dumps(run_kratos(V, T, rim, LOAD * E * H / A)))
        return
    # availability only: importing Kratos here would start its OpenMP threads in our process
    spec = importlib.util.find_spec("KratosMultiphysics")
    have_kratos = (
        not args.no_kratos
        and spec is not None
        and any(os.path.isdir(os.path.join(d, "StructuralMechanicsApplication")) for d in spec.submodule_search_locations)
    )
    p = LOAD * E * H / A
    w_exact = K_HENCKY * A * LOAD ** (1 / 3)
    head = (
        f"{'triangles':>9} {'setup':>7} {'assembly':>8} {'factor':>7} {'#fact':>5} {'Newton':>6} {'total':>7} "
        f"{'near it':>7} {'near s':>7} {'conc it':>7} {'conc s':>7} {'w0 err':>7}"
    )
    if have_kratos:
        head += f" | {'Kratos s':>8} {'Kr it':>5} {'Kr w0 err':>9} {'ratio':>7}"
    if have_kratos:
        info = kratos_info()
        print(f"Kratos: linear solver {info['solver']}, {info['threads']} OpenMP threads", flush=True)
    print(f"Hencky disc, p a/(E h) = {LOAD:g}, nu = {NU}, times in s (w0 err vs K = {K_HENCKY})", flush=True)
    print(head, flush=True)
    kratos_time = 0.0
    for rings in args.sizes:
        V, T, rim = disc(A, rings)
        o = run_ours(V, T, rim, p)
        line = (
            f"{len(T):>9} {o['setup']:>7.3f} {o['assembly']:>8.3f} {o['factorization']:>7.3f} {o['factorizations']:>5} "
            f"{o['iterations']:>6} {o['total']:>7.3f} {o['near_iterations']:>7} {o['near_time']:>7.3f} "
            f"{o['conc_iterations']:>7} {o['conc_time']:>7.3f} "
            f"{o['w0'] / w_exact - 1:>+7.2%}" + ("" if o["converged"] else " (not converged)")
        )
        if have_kratos:
            if kratos_time > args.kratos_limit:
                line += " | (skipped: previous Kratos run over --kratos-limit)"
            else:
                try:
                    kr = kratos_subprocess(rings, p)
                    kratos_time = kr["time"]
                    flag = "" if kr["converged"] else " (not converged)"
                    line += (
                        f" | {kr['time']:>8.2f} {kr['iterations']:>5} {kr['w0'] / w_exact - 1:>+9.2%} "
                        f"{kr['time'] / o['total']:>6.0f}x{flag}"
                    )
                except Exception as exc:  # report, do not hide
                    line += f" | Kratos failed: {type(exc).__name__}: {exc}"
        print(line, flush=True)
    if args.wrinkle_sizes:
        wrinkle_table(args.wrinkle_sizes, have_kratos)
    if not have_kratos:
        print("(no Kratos comparison: --no-kratos, or KratosMultiphysics + KratosStructuralMechanicsApplication not installed)")
    if not args.no_wrinkling:
        bench_wrinkling(args.wrinkling_rings, args.wrinkling_grid)


if __name__ == "__main__":
    main()
