"""Materialisation optimisers compared on one vault: adjoint L-BFGS-B vs a genetic algorithm.

    python benchmarks/bench_materialise.py [--scene data/barrel_vault.scene.json] [--generations 20]

All start from the same initial materialisation of the same fit (eqs 15-17) and minimise the
same objective (eq 18) with the same FEM, the paper's parametrisation (rest shape = target scaled
by r); a third row adds the free rest shape (beyond the paper) for reference. The adjoint optimiser moves every face thickness, r and
p with exact gradients; the genetic algorithm (scipy's differential evolution, the paper's kind of
optimiser) moves a reduced set (a smooth multiplicative thickness field of six plan polynomials,
r and p) because per-face variables are out of its reach. Printed: max deviation reached (m and %
of the span), objective, FEM evaluations and wall time; and how long the adjoint optimiser took to
get below the genetic algorithm's final objective.

The concrete is a dead load (fixed nodal forces from the target area, symmetric tangent, LDL^T)
as in the pipeline; one more row repeats the first with the concrete per *current* area
(non-symmetric tangent, LU) to show the cost of each per objective evaluation (FEM equilibrium
and adjoint; column "ms / evaluation").
"""

import argparse
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))


def main(argv=None):
    from compas_pneuform import api
    from compas_pneuform import materialise as mt
    from compas_pneuform.pipeline import DEFAULTS
    from compas_pneuform.scene import FormworkScene

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scene", default=os.path.join(HERE, "..", "data", "barrel_vault.scene.json"))
    p.add_argument("--generations", type=int, default=20, help="GA generations")
    p.add_argument("--popsize", type=int, default=10, help="GA population per dimension")
    p.add_argument("--maxiter", type=int, default=300, help="L-BFGS-B iterations")
    args = p.parse_args(argv)

    scene = FormworkScene.from_json(args.scene)
    material = dict(mt.STANDARD_MEMBRANE, **(scene.material or {}))
    t = time.perf_counter()
    fitted, rep = api.fit(scene)
    print("fit: {:.1f} s, max deviation {:.4g} m ({:.3%} of span {:.2f} m)".format(
        time.perf_counter() - t, rep["max_deviation"], rep["max_deviation_ratio"], rep["span"]))
    keys, V, _, faces = api.mesh_arrays(scene.target)
    _, _, edges, _ = api.mesh_arrays(fitted)
    forces = np.array([fitted.edge_attribute((keys[u], keys[v]), "force") for u, v in edges])
    fixed = np.array([i for i, k in enumerate(keys) if fitted.vertex_attribute(k, "is_support")])
    init = mt.initial_materialisation(forces, target_vertices=V, faces=faces, edges=edges, fixed=fixed,
                                      E=material["E"], thickness=material["thickness"],
                                      strain_bounds=DEFAULTS["strain_bounds"])

    def problem(concrete="dead"):
        return mt.MaterialiseProblem(target_vertices=V, faces=faces, fixed=fixed, E=material["E"], nu=material["nu"],
                                     thickness=material["thickness"], area_load=scene.area_load, concrete=concrete)

    rows = []
    trace = []  # (time, objective) of the adjoint run
    t0 = [None]

    def cb(it, f):
        trace.append((time.perf_counter() - t0[0], f))

    t0[0] = time.perf_counter()
    adj = mt.optimise(problem(), thickness0=init.relative_thickness, strain0=init.strain, pressure0=scene.pressure,
                      method="adjoint", maxiter=args.maxiter, callback=cb)
    rows.append(("adjoint L-BFGS-B", adj))
    cur = mt.optimise(problem("current"), thickness0=init.relative_thickness, strain0=init.strain,
                      pressure0=scene.pressure, method="adjoint", maxiter=args.maxiter)
    rows.append(("adjoint L-BFGS-B, concrete per current area", cur))
    free = mt.optimise(problem(), thickness0=init.relative_thickness, strain0=init.strain, pressure0=scene.pressure,
                       method="adjoint", maxiter=args.maxiter, free_rest=True)
    rows.append(("adjoint L-BFGS-B, free rest shape", free))
    ga = mt.optimise(problem(), thickness0=init.relative_thickness, strain0=init.strain, pressure0=scene.pressure,
                     method="ga", maxiter=args.generations, popsize=args.popsize)
    rows.append(("genetic (differential evolution)", ga))

    span = rep["span"]
    print()
    print("| optimiser | variables | max deviation (m) | % of span | objective | FEM solves | time (s) | ms / evaluation |")
    print("|---|---|---|---|---|---|---|---|")
    nvar = {"adjoint L-BFGS-B": len(faces) + 2, "genetic (differential evolution)": 6 + 2,
            "adjoint L-BFGS-B, concrete per current area": len(faces) + 2,
            "adjoint L-BFGS-B, free rest shape": len(faces) + 2 + 3 * (len(V) + sum(len(f) > 3 for f in faces))}
    for name, r in rows:
        print("| {} | {} | {:.4g} | {:.3f} | {:.4g} | {} | {:.1f} | {:.1f} |".format(
            name, nvar[name], r.max_deviation, 100 * r.max_deviation / span, r.objective, r.nfev, r.time_s,
            1e3 * r.time_s / max(r.nfev, 1)))
    reach = next((tt for tt, f in trace if f <= ga.objective), None)  # trace of the first (paper) adjoint run
    if reach is not None:
        print("\nadjoint reached the GA's final objective after {:.1f} s ({:.0f}x faster)".format(reach, ga.time_s / max(reach, 1e-9)))
    else:
        print("\nadjoint did not reach the GA's final objective")
    return 0


if __name__ == "__main__":
    sys.exit(main())
