"""The ``pneuform`` command line.

    pneuform fit SCENE.json -o FIT.json [--report REPORT.json] [--progress] [--strict]
    pneuform simulate SCENE.json -o OUT.json [--report REPORT.json] [--strict]
    pneuform run SCENE.json -o OUTDIR [--method adjoint|ga] [--progress] [--strict]
    pneuform study SCENE.json -o OUTDIR [--workers N] [--scheduler tcp://...] [--quick] [--levels ...] [--set K=V]
    pneuform example [NAME -o DIR [--force]]
    pneuform demo -o DIR [--scene NAME] [--quick] [--force] [--progress]

Exit codes: 0 done; 2 bad input or a solver error (one line on stderr, a PneuformError);
3 finished but not converged with ``--strict`` (results are written, the report says so);
1 an unexpected error (one line; ``--debug`` shows the traceback).
Outputs are written atomically and never over an input file.

Adding a subcommand (``run``, ``study``, ...)::

    @command("run", "the whole pipeline into a folder")
    def _run(parser):                      # configure the subparser
        parser.add_argument("scene")
        parser.add_argument("-o", "--output", required=True)
        return _do_run                     # the handler: args -> exit code
"""

import argparse
import json
import os
import sys
import traceback

from . import api
from . import bundled
from . import study
from .errors import InputError
from .errors import PneuformError
from .io import _same_file
from .pipeline import run as run_pipeline
from .scene import FormworkScene
from .workflow.export import write_stage

__all__ = ["main", "command", "COMMANDS"]

#: name -> (help, configure(parser) -> handler(args) -> int)
COMMANDS = {}


def command(name, help):
    """Register a subcommand: decorate ``configure(parser) -> handler``."""

    def register(configure):
        COMMANDS[name] = (help, configure)
        return configure

    return register


def _add_common(parser, output_help):
    parser.add_argument("scene", help="scene JSON file")
    parser.add_argument("-o", "--output", required=True, help=output_help)
    parser.add_argument("--report", help="write the report (plain JSON) to this file")
    parser.add_argument("--strict", action="store_true", help="exit with status 3 if the solver did not converge")


def _finish(name, stage, args):
    report = write_stage(stage, args.output, args.report)
    shown = ("converged", "met", "iterations", "max_deviation", "max_deviation_ratio", "residual", "time_s", "units")
    summary = {k: report[k] for k in shown if k in report}
    print("pneuform {}: {}".format(name, json.dumps(summary)))
    _print_warnings(name, report)
    if not report["converged"]:
        print("pneuform {}: warning: did not converge (see the report)".format(name), file=sys.stderr)
        return 3 if args.strict else 0
    return 0


@command("fit", "best-fit force densities of the network to the scene's target")
def _fit(parser):
    _add_common(parser, "fitted network (COMPAS mesh JSON)")
    parser.add_argument("--progress", action="store_true", help="show a progress bar")

    def handler(args):
        scene = FormworkScene.from_json(args.scene)
        _check_outputs(args, scene)
        return _finish("fit", api.fit(scene, progress=args.progress), args)

    return handler


@command("simulate", "inflate and load the scene's rest membrane (FEM)")
def _simulate(parser):
    _add_common(parser, "deformed membrane (COMPAS mesh JSON)")

    def handler(args):
        scene = FormworkScene.from_json(args.scene)
        _check_outputs(args, scene)
        return _finish("simulate", api.simulate(scene), args)

    return handler


@command("run", "the whole pipeline (fit, materialise, group into k materials) into a folder")
def _run(parser):
    parser.add_argument("scene", help="scene JSON file")
    parser.add_argument("-o", "--output", required=True, help="output folder (report.json, meshes, .vtu, PNGs)")
    parser.add_argument("--method", choices=("adjoint", "ga"), help="materialisation optimiser (default: scene setting or adjoint)")
    parser.add_argument("--progress", action="store_true", help="show progress")
    parser.add_argument("--strict", action="store_true",
                        help="exit with status 3 if a stage did not converge or the grouped result missed the target")

    def handler(args):
        scene = FormworkScene.from_json(args.scene)
        report = run_pipeline(scene, args.output, progress=args.progress, method=args.method)
        summary = {name: {k: report[name][k] for k in ("converged", "met", "max_deviation", "max_deviation_ratio")
                          if k in report[name]} for name in ("fit", "materialise", "grouped")}
        summary["units"] = report.get("units")
        print("pneuform run: {}".format(json.dumps(summary)))
        _print_warnings("run", report)
        failed = False
        if not report["converged"]:
            print("pneuform run: warning: a stage did not converge (see report.json)", file=sys.stderr)
            failed = True
        if not report.get("met", True):
            failed = True
        return 3 if (failed and args.strict) else 0

    return handler


@command("study", "what accuracy costs in time: sweep resolution, tolerance, optimisers and materials")
def _study(parser):
    parser.add_argument("scene", help="scene JSON file")
    parser.add_argument("-o", "--output", required=True, help="output folder (study.csv, study.md, study.png)")
    parser.add_argument("--scheduler", help="Dask scheduler address (tcp://host:8786); default a local process pool")
    parser.add_argument("--workers", type=int, help="processes of the local pool (default: all CPUs)")
    parser.add_argument("--quick", action="store_true", help="small iteration limits and fewer values (a smoke test)")
    parser.add_argument("--levels", type=int, nargs="+", help="subdivision levels of the resolution sweep (default 1 2)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="baseline setting, e.g. fit_maxiter=20 (repeatable; see compas_pneuform.study.BASELINE)")
    parser.add_argument("--run-timeout", type=float, metavar="SECONDS",
                        help="stop a run after this many seconds, recorded as failed (default: 10 x the baseline's "
                             "time, at least 60 s; local pool only)")

    def handler(args):
        return study.main(args)

    return handler


@command("example", "list the bundled example scenes, or copy one with its target into a folder")
def _example(parser):
    parser.add_argument("name", nargs="?", help="example to copy (without it: list them)")
    parser.add_argument("-o", "--output", help="folder to copy the scene and its target into")
    parser.add_argument("--force", action="store_true", help="overwrite files that exist")

    def handler(args):
        if args.name is None:
            for name in bundled.example_names():
                print(bundled.describe(name))
            return 0
        if not args.output:
            raise InputError("example {}: give -o DIR, the folder to copy it into".format(args.name))
        for path in bundled.copy_example(args.name, args.output, force=args.force):
            print(path)
        return 0

    return handler


@command("demo", "copy a bundled scene into a folder and run the whole pipeline on it there")
def _demo(parser):
    parser.add_argument("-o", "--output", required=True, help="folder for the scene, its target and the results (DIR/result)")
    parser.add_argument("--scene", default=None, help="bundled example to run (default barrel_vault; see `pneuform example`)")
    parser.add_argument("--quick", action="store_true", help="few iterations (a smoke test; see compas_pneuform.bundled.QUICK)")
    parser.add_argument("--force", action="store_true", help="overwrite the copied scene files if they exist")
    parser.add_argument("--progress", action="store_true", help="show progress")

    def handler(args):
        name = args.scene or bundled.DEMO
        paths = bundled.copy_example(name, args.output, force=args.force, settings=bundled.QUICK if args.quick else None)
        result = os.path.join(args.output, "result")
        report = run_pipeline(FormworkScene.from_json(paths[0]), result, progress=args.progress)
        summary = {k: {key: report[k][key] for key in ("converged", "max_deviation", "max_deviation_ratio")}
                   for k in ("fit", "materialise", "grouped")}
        print("pneuform demo: {} -> {}: {}".format(paths[0], os.path.join(result, "report.json"), json.dumps(summary)))
        return 0

    return handler


def _print_warnings(name, report):
    """The report's own warnings (e.g. a target that looks drawn in another unit) on stderr."""
    for warning in report.get("warnings", []) or []:
        print("pneuform {}: warning: {}".format(name, warning), file=sys.stderr)


def _check_outputs(args, scene):
    """Refuse before any work if an output would overwrite an input."""
    for out in (args.output, getattr(args, "report", None)):
        if out and os.path.exists(out) and any(_same_file(out, src) for src in scene.sources):
            raise InputError("{}: refusing to overwrite an input file; choose another output path".format(out))


def build_parser():
    parser = argparse.ArgumentParser(prog="pneuform", description="Inverse design of restrained pneumatic formwork (SI units).")
    parser.add_argument("--debug", action="store_true", help="show the full traceback of errors")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    sub.required = True
    for name, (help, configure) in COMMANDS.items():
        p = sub.add_parser(name, help=help, description=help)
        p.add_argument("--debug", action="store_true", default=argparse.SUPPRESS, help="show the full traceback of errors")
        p.set_defaults(handler=configure(p))
    return parser


def _one_line(error):
    return " ".join(str(error).split()) or type(error).__name__


def main(argv=None):
    """Entry point of ``pneuform``; returns the exit code."""
    args = build_parser().parse_args(argv)
    try:
        return args.handler(args)
    except PneuformError as e:
        if args.debug:
            traceback.print_exc()
        print("pneuform: error: {}".format(_one_line(e)), file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("pneuform: interrupted", file=sys.stderr)
        return 130
    except Exception as e:  # unexpected: one line, the traceback only on request
        if args.debug:
            traceback.print_exc()
        message = "{}: {} (run with --debug for the traceback)".format(type(e).__name__, _one_line(e))
        print("pneuform: internal error: " + message, file=sys.stderr)
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
