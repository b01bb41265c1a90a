"""Profile of the pipeline (fit -> initial -> materialise -> group) per stage and per subdivision level.

    python benchmarks/bench_pipeline.py [--scene data/creased_vault.scene.json] [--levels 0 1 2] [--fit-only]
                                        [--materialise '{"rung_tol": 0.01}']

Each level is the scene's target subdivided with :func:`compas_pneuform.study.subdivide` (as the
study's resolution sweep does) and run through :func:`compas_pneuform.workflow.compute.run_pipeline`
with the scene's own settings, as ``pneuform run`` does. The numerics are not changed: the
counters wrap the FDM equilibrium (fit) and the C++ membrane solver (FEM) and only count calls.

Printed per stage (a stage ends at each progress line of the pipeline): wall time (s), the share of
it spent in FEM Newton solves and in FDM solves, objective evaluations (materialisation: one FEM
equilibrium + adjoint gradient each; fit: FDM equilibria), Newton iterations, factorisations,
FEM solves that did not converge (each is retried), parameter continuations entered (and the
solves spent inside them), cold restarts with load stepping, and the stage's max deviation.
Timings depend on the load of the machine (printed with ``os.getloadavg``); the counts do not.
"""

import argparse
import json
import os
import sys
import time
from collections import OrderedDict
from contextlib import contextmanager

import numpy as np

from compas_pneuform import _core
from compas_pneuform.fdm import equilibrium as fdm_equilibrium
from compas_pneuform.fit import methods as fit_methods
from compas_pneuform.fdm.equilibrium import FDMData
from compas_pneuform.fit.kkt import StepSystem
from compas_pneuform.materialise.problem import MaterialiseProblem
from compas_pneuform.scene import FormworkScene
from compas_pneuform.study import subdivide
from compas_pneuform.workflow.compute import fit_stage, run_pipeline

HERE = os.path.dirname(os.path.abspath(__file__))

FIELDS = ("time_s", "fem_s", "fdm_s", "evaluations", "fdm_solves", "fdm_newton", "fdm_factorisations",
          "kkt_factorisations", "fdm_failed", "fdm_failed_factorisations", "fem_solves",
          "fem_newton", "factorisations", "fem_failed", "continuations", "continuation_solves", "cold_starts",
          "adjoints")


class Profile:
    """Counters of the solvers, split into segments (one per progress line of the pipeline)."""

    def __init__(self):
        self.segments = []  # (label, counters, extra)
        self.count = dict.fromkeys(FIELDS, 0)
        self.t = time.perf_counter()
        self.in_continuation = 0

    def close(self, label, extra=""):
        now = time.perf_counter()
        self.count["time_s"] = now - self.t
        self.segments.append((label, self.count, extra))
        self.count = dict.fromkeys(FIELDS, 0)
        self.t = now

    def add(self, key, value=1):
        self.count[key] += value


@contextmanager
def instrumented(profile):
    """Count (without changing) the FDM and FEM solves while the block runs."""
    saved = (_core.Model.solve, _core.Model.adjoint, FDMData.solve, FDMData.adjoint, MaterialiseProblem.evaluate,
             MaterialiseProblem._continuation, fdm_equilibrium.splu, fit_methods.splu, StepSystem.solve)
    core_solve, core_adjoint, fdm_solve, fdm_adjoint, evaluate, continuation, fdm_splu, kkt_splu, step_solve = saved

    def fdm_factor(*args, **kwargs):
        profile.add("fdm_factorisations")
        return fdm_splu(*args, **kwargs)

    def kkt_factor(*args, **kwargs):  # the step system's fallback
        profile.add("kkt_factorisations")
        return kkt_splu(*args, **kwargs)

    def step_factor(self, *args, **kwargs):
        profile.add("kkt_factorisations")
        return step_solve(self, *args, **kwargs)

    def c_solve(self, *args, **kwargs):
        t = time.perf_counter()
        x, info = core_solve(self, *args, **kwargs)
        profile.add("fem_s", time.perf_counter() - t)
        profile.add("fem_solves")
        profile.add("fem_newton", int(info["iterations"]))
        profile.add("factorisations", int(info.get("factorizations", 0)))
        profile.add("fem_failed", 0 if info["converged"] else 1)
        profile.add("cold_starts", 1 if kwargs.get("load_stepping") else 0)
        profile.add("continuation_solves", 1 if profile.in_continuation else 0)
        return x, info

    def c_adjoint(self, *args, **kwargs):
        t = time.perf_counter()
        out = core_adjoint(self, *args, **kwargs)
        profile.add("fem_s", time.perf_counter() - t)
        profile.add("adjoints")
        return out

    def f_solve(self, *args, **kwargs):
        t, lu = time.perf_counter(), profile.count["fdm_factorisations"]
        try:
            res = fdm_solve(self, *args, **kwargs)
        except Exception:
            profile.add("fdm_failed")
            profile.add("fdm_failed_factorisations", profile.count["fdm_factorisations"] - lu)
            raise
        finally:
            profile.add("fdm_s", time.perf_counter() - t)
            profile.add("fdm_solves")
        r = res[0] if kwargs.get("return_state") else res
        profile.add("fdm_newton", int(r.iterations))
        return res

    def f_adjoint(self, *args, **kwargs):
        profile.add("adjoints")
        return fdm_adjoint(self, *args, **kwargs)

    def m_evaluate(self, *args, **kwargs):
        profile.add("evaluations")
        return evaluate(self, *args, **kwargs)

    def m_continuation(self, *args, **kwargs):
        profile.add("continuations")
        profile.in_continuation += 1
        try:
            return continuation(self, *args, **kwargs)
        finally:
            profile.in_continuation -= 1

    _core.Model.solve, _core.Model.adjoint = c_solve, c_adjoint
    FDMData.solve, FDMData.adjoint = f_solve, f_adjoint
    MaterialiseProblem.evaluate, MaterialiseProblem._continuation = m_evaluate, m_continuation
    fdm_equilibrium.splu, fit_methods.splu, StepSystem.solve = fdm_factor, kkt_factor, step_factor
    try:
        yield profile
    finally:
        (_core.Model.solve, _core.Model.adjoint, FDMData.solve, FDMData.adjoint, MaterialiseProblem.evaluate,
         MaterialiseProblem._continuation, fdm_equilibrium.splu, fit_methods.splu, StepSystem.solve) = saved


def level_scene(scene0, level):
    mesh, supports = subdivide(scene0.target, scene0.supports, level)
    return FormworkScene(target=mesh, supports=supports, effects=scene0.effects, material=scene0.material,
                 materials=scene0.materials, settings={s: dict(v) for s, v in scene0.settings.items()}, units=scene0.units)


def profile_level(scene0, level, settings=None):
    """Run one level (``settings``: overrides of ``settings.materialise``, as
    :func:`~compas_pneuform.workflow.compute.run_pipeline` takes them); returns (profile,
    PipelineResult, faces, FEM triangles, total s)."""
    scene = level_scene(scene0, level)
    profile = Profile()

    def progress(stage, message):
        parts = message.split(":")
        label = ":".join(parts[:2]) if message.startswith("level ") else parts[0]  # a coarser level's stage
        extra = message.split("max deviation")[-1].split(" m")[0].strip() if "max deviation" in message else ""
        profile.close(label, extra)

    t = time.perf_counter()
    with instrumented(profile):
        res = run_pipeline(scene, settings=settings, progress=progress)
    total = time.perf_counter() - t
    profile.close("group (rest: split check, result)")
    return profile, res, len(res.fit.faces), len(res.problem.tri.triangles), total


def profile_fit(scene0, level):
    """The fit stage alone of one level (``--fit-only``); returns (profile, FitStage, total s)."""
    scene = level_scene(scene0, level)
    profile = Profile()
    t = time.perf_counter()
    with instrumented(profile):
        stage = fit_stage(scene)
    total = time.perf_counter() - t
    profile.close("fit")
    return profile, stage, total


def table(profile, level, faces, ntri):
    head = ("| level | stage | time s | FEM s | FDM s | evals | FDM solves | FDM Newton | FDM LU | FDM failed (LU) | fit KKT factors "
            "| FEM solves | FEM Newton "
            "| factorisations | FEM failed | continuations (solves) | cold starts | adjoints | max dev m |")
    lines = [head, "|" + "---|" * (head.count("|") - 1)]
    tot = dict.fromkeys(FIELDS, 0)
    for label, c, extra in profile.segments:
        for k in FIELDS:
            tot[k] += c[k]
        lines.append("| {} | {} | {:.1f} | {:.1f} | {:.1f} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} ({}) | {} | {} | {} |".format(
            level, label, c["time_s"], c["fem_s"], c["fdm_s"], c["evaluations"], c["fdm_solves"], c["fdm_newton"],
            c["fdm_factorisations"], "{} ({})".format(c["fdm_failed"], c["fdm_failed_factorisations"]),
            c["kkt_factorisations"],
            c["fem_solves"], c["fem_newton"], c["factorisations"], c["fem_failed"], c["continuations"],
            c["continuation_solves"], c["cold_starts"], c["adjoints"], extra))
    c = tot
    lines.append("| {} | **total** ({} faces, {} FEM triangles) | {:.1f} | {:.1f} | {:.1f} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} ({}) | {} | {} | |".format(
        level, faces, ntri, c["time_s"], c["fem_s"], c["fdm_s"], c["evaluations"], c["fdm_solves"], c["fdm_newton"],
        c["fdm_factorisations"], "{} ({})".format(c["fdm_failed"], c["fdm_failed_factorisations"]),
        c["kkt_factorisations"],
        c["fem_solves"], c["fem_newton"], c["factorisations"], c["fem_failed"], c["continuations"],
        c["continuation_solves"], c["cold_starts"], c["adjoints"]))
    return "\n".join(lines), tot


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--scene", default=os.path.join(HERE, "..", "data", "creased_vault.scene.json"))
    p.add_argument("--levels", type=int, nargs="+", default=[0, 1, 2])
    p.add_argument("--json", help="also write the counters of every stage to this JSON file")
    p.add_argument("--fit-only", action="store_true", help="only the fit stage of every level (same counters)")
    p.add_argument("--materialise", type=json.loads, default=None,
                   help='overrides of settings.materialise as a JSON object, e.g. \'{"rung_tol": 0.01}\'')
    args = p.parse_args(argv)
    scene0 = FormworkScene.from_json(args.scene)
    print("load average (1, 5, 15 min) at start: {:.2f} {:.2f} {:.2f}".format(*os.getloadavg()))
    if args.fit_only:
        for level in args.levels:
            profile, stage, total = profile_fit(scene0, level)
            r = stage.result
            print(table(profile, level, len(stage.faces), 0)[0].rsplit("\n", 1)[0])
            print("level {}: {} faces, fit {:.1f} s, converged {} ({}), {} LM iterations, {} outer, max deviation "
                  "{:.4g} m, load average {:.2f}".format(level, len(stage.faces), total, r.converged, r.criterion,
                                                        r.iterations, r.outer_iterations, float(r.deviation.max()),
                                                        os.getloadavg()[0]), flush=True)
        return 0
    summary, dump = [], {}
    for level in args.levels:
        profile, res, faces, ntri, total = profile_level(scene0, level, args.materialise)
        text, tot = table(profile, level, faces, ntri)
        print(text, flush=True)
        rep = res.to_report()
        conv = {"fit": bool(res.fit.result.converged), "materialise": bool(res.materialise.result.converged),
                "grouped": bool(res.grouped.result.converged)}
        coarser = sum(lv.get("fit", {}).get("time_s", 0.0) + lv.get("materialise", {}).get("time_s", 0.0)
                      for lv in rep["materialise"].get("levels", []))
        stage_time = OrderedDict((("coarser", coarser), ("fit", res.fit.time_s), ("materialise", res.materialise.time_s),
                                  ("grouped", res.grouped.time_s)))
        summary.append((level, faces, ntri, stage_time, total, conv, float(res.grouped.result.max_deviation),
                        float(res.materialise.result.max_deviation), os.getloadavg()[0]))
        dump[level] = {"segments": [dict(c, stage=label, extra=extra) for label, c, extra in profile.segments],
                       "converged": conv, "total_s": total, "faces": faces, "triangles": ntri,
                       "max_deviation": summary[-1][6], "report_keys": sorted(rep)}
        print("", flush=True)
    print("| level | faces | FEM triangles | coarser levels s | fit s | materialise s | grouped s | total s | converged "
          "(fit, per-face, grouped) | per-face max dev m | grouped max dev m | load avg |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|")
    for level, faces, ntri, st, total, conv, dev, mdev, load in summary:
        print("| {} | {} | {} | {:.1f} | {:.1f} | {:.1f} | {:.1f} | {:.1f} | {} | {:.4g} | {:.4g} | {:.2f} |".format(
            level, faces, ntri, st["coarser"], st["fit"], st["materialise"], st["grouped"], total,
            ", ".join("yes" if conv[k] else "no" for k in ("fit", "materialise", "grouped")), mdev, dev, load))
    if len(summary) > 1:
        a, b = summary[0], summary[-1]
        print("exponent of total time vs faces, levels {}-{}: {:.2f}".format(
            a[0], b[0], np.log(b[4] / a[4]) / np.log(b[1] / a[1])))
    if args.json:
        with open(args.json, "w") as f:
            json.dump(dump, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
