"""The wheel as a user gets it: build it, install it in a fresh virtual environment outside the
clone, and use it there without the clone.

    python .ci/check_wheel.py [--wheel-dir DIR] [--keep DIR]

1. ``pip wheel . -w DIR --no-deps`` (portable: PNEUFORM_NATIVE is OFF by default; its own build
   directory build/wheel-<tag>, so the dev install's native build is not reconfigured);
2. on Linux, ``auditwheel show`` must name a manylinux platform tag;
3. a fresh venv in a temporary folder, ``pip install WHEEL`` (dependencies from the index);
4. from a folder outside the clone: the package imports from the venv (not from the clone),
   ``pneuform example`` lists the bundled scenes, ``pneuform example NAME -o DIR`` copies a scene
   and its target (byte-identical to data/), refuses to overwrite without ``--force``,
   ``pneuform demo -o DIR --quick`` runs the whole pipeline and writes its report; the component
   sources are in the installed package with their ``# r:`` line;
5. ``compas.rpc.Proxy("compas_pneuform.rpc", python=<the venv's python>, ...)`` with
   ``service="compas_pneuform.rpc_server"`` and with compas' default service: fits a scene dict and
   answers a bad one with one error line that names the field.

Prints one line per check and exits non-zero at the first failure. Used by tests/test_packaging.py.
"""

import argparse
import glob
import json
import os
import platform
import shutil
import socket
import subprocess
import sys
import sysconfig
import tempfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DATA = os.path.join(ROOT, "data")


def step(text):
    print("check_wheel: " + text, flush=True)


def fail(text):
    print("check_wheel: FAILED: " + text, file=sys.stderr, flush=True)
    sys.exit(1)


def run(args, cwd=None, env=None, check=True, timeout=1800):
    done = subprocess.run(args, cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)
    if check and done.returncode != 0:
        fail("{} exited with {}:\n{}\n{}".format(" ".join(map(str, args)), done.returncode, done.stdout[-3000:],
                                                done.stderr[-3000:]))
    return done


def build_wheel(outdir):
    tag = "{}-{}".format(sys.implementation.cache_tag, sysconfig.get_platform().replace("-", "_").replace(".", "_"))
    start = time.perf_counter()
    run([sys.executable, "-m", "pip", "wheel", ROOT, "-w", outdir, "--no-deps",
         "-Cbuild-dir=build/wheel-{}".format(tag)], cwd=ROOT)
    wheels = glob.glob(os.path.join(outdir, "compas_pneuform-*.whl"))
    if len(wheels) != 1:
        fail("expected one wheel in {}, found {}".format(outdir, wheels))
    step("built {} in {:.0f} s".format(os.path.basename(wheels[0]), time.perf_counter() - start))
    return wheels[0]


def check_auditwheel(wheel):
    if not sys.platform.startswith("linux"):
        step("auditwheel: skipped (not Linux)")
        return
    auditwheel = shutil.which("auditwheel") or os.path.join(os.path.dirname(sys.executable), "auditwheel")
    done = run([auditwheel, "show", wheel])
    text = " ".join(done.stdout.split())
    if "manylinux_" not in text or "platform tag" not in text:
        fail("auditwheel show names no manylinux tag:\n" + done.stdout)
    tag = text.split('"manylinux_', 1)[1].split('"', 1)[0] if '"manylinux_' in text else "?"
    step("auditwheel show: consistent with manylinux_{}".format(tag))


def venv_bin(venv, name):
    sub = "Scripts" if os.name == "nt" else "bin"
    return os.path.join(venv, sub, name + (".exe" if os.name == "nt" else ""))


def free_port():
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


PROXY_CHECK = r"""
import json, sys
from compas.rpc import Proxy, RPCServerError
python, port, service, target = sys.argv[1], int(sys.argv[2]), sys.argv[3] or None, sys.argv[4]
scene = {"target": target, "supports": "boundary",
         "effects": [{"type": "pressure", "pressure": 800.0}, {"type": "concrete", "thickness": 0.02, "density": 1600.0}],
         "settings": {"fit": {"maxiter": 30}}}
with Proxy("compas_pneuform.rpc", python=python, port=port, service=service, autoreload=False, capture_output=False) as p:
    assert p._implicitely_started_server
    info = p.version()
    out = p.fit(scene)
    try:
        p.fit(dict(scene, supports=3.5))
    except RPCServerError as e:
        lines = str(e).strip().splitlines()
    else:
        raise SystemExit("a bad scene did not raise")
    print(json.dumps({"executable": info["executable"], "vertices": out["mesh"].number_of_vertices(),
                      "max_deviation": out["report"]["max_deviation"], "span": out["report"]["span"],
                      "error_lines": len(lines), "last": lines[-1]}))
"""


def check_fresh_venv(wheel, work):
    venv = os.path.join(work, "venv")
    start = time.perf_counter()
    run([sys.executable, "-m", "venv", venv])
    python = venv_bin(venv, "python")
    run([python, "-m", "pip", "install", "-q", wheel])
    step("fresh venv {} with the wheel and its dependencies in {:.0f} s".format(venv, time.perf_counter() - start))
    user = os.path.join(work, "user")  # a folder outside the clone
    os.makedirs(user)
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    where = run([python, "-c", "import compas_pneuform, compas_pneuform._core as c; print(compas_pneuform.__file__)"],
                cwd=user, env=env).stdout.strip()
    if not os.path.realpath(where).startswith(os.path.realpath(venv)) or os.path.realpath(where).startswith(ROOT):
        fail("compas_pneuform imports from {}, not from the fresh venv".format(where))
    step("imports from " + where)
    pneuform = venv_bin(venv, "pneuform")

    listed = run([pneuform, "example"], cwd=user, env=env).stdout.split("\n")
    names = sorted(line.split(":", 1)[0] for line in listed if line.strip())
    expected = sorted(f[: -len(".scene.json")] for f in os.listdir(DATA) if f.endswith(".scene.json"))
    if names != expected:
        fail("pneuform example lists {}, data/ has {}".format(names, expected))
    step("pneuform example lists {}".format(", ".join(names)))

    run([pneuform, "example", "cross_vault", "-o", "copied"], cwd=user, env=env)
    for fname in ("cross_vault.scene.json", "cross_vault.json"):
        with open(os.path.join(user, "copied", fname), "rb") as a, open(os.path.join(DATA, fname), "rb") as b:
            if a.read() != b.read():
                fail("copied {} differs from data/{}".format(fname, fname))
    again = run([pneuform, "example", "cross_vault", "-o", "copied"], cwd=user, env=env, check=False)
    if again.returncode != 2 or "--force" not in again.stderr:
        fail("copying over existing files: exit {} ({!r}); expected 2 and a hint at --force".format(
            again.returncode, again.stderr.strip()))
    run([pneuform, "example", "cross_vault", "-o", "copied", "--force"], cwd=user, env=env)
    step("pneuform example cross_vault -o copied: scene and target identical to data/; no overwrite without --force")

    start = time.perf_counter()
    demo = run([pneuform, "demo", "-o", "demo", "--quick"], cwd=user, env=env)
    with open(os.path.join(user, "demo", "result", "report.json"), encoding="utf-8") as f:
        report = json.load(f)
    for section in ("fit", "materialise", "grouped"):
        if not (report[section]["max_deviation"] >= 0 and report[section]["span"] > 0):
            fail("demo report section {} is incomplete: {}".format(section, report[section]))
    if abs(report["fit"]["span"] - 11.66) > 0.01:
        fail("demo: span {} m, expected 11.66 m (the barrel vault's plan diagonal)".format(report["fit"]["span"]))
    step("pneuform demo -o demo --quick in {:.0f} s: {}".format(time.perf_counter() - start, demo.stdout.strip()[:200]))

    code = run([python, "-c", (
        "from compas_pneuform import bundled; import os\n"
        "for n in bundled.component_names():\n"
        "    src = open(os.path.join(bundled.component_dir(), n, 'code.py'), encoding='utf-8').read()\n"
        "    assert '# r: compas_pneuform>=' in src and '# venv: pneuform' in src, n\n"
        "    assert os.path.isfile(os.path.join(bundled.component_dir(), n, 'metadata.json')), n\n"
        "print(len(bundled.component_names()))\n")], cwd=user, env=env)
    step("{} component sources in the installed package, each with '# r:' and '# venv:'".format(code.stdout.strip()))

    for service in ("compas_pneuform.rpc_server", ""):
        port = free_port()
        done = run([sys.executable, "-c", PROXY_CHECK, python, str(port), service, os.path.join(DATA, "barrel_vault.json")],
                   cwd=user, timeout=600)
        out = json.loads([line for line in done.stdout.splitlines() if line.startswith("{")][-1])
        if os.path.realpath(out["executable"]) != os.path.realpath(python):
            fail("the proxy's server runs {}, not the fresh venv's python".format(out["executable"]))
        if out["vertices"] != 315 or not 0 <= out["max_deviation"] < 0.05 * out["span"]:
            fail("the proxy's fit is wrong: {}".format(out))
        if not (out["last"].split(": ", 1)[0].endswith("SceneError") and "supports" in out["last"]):
            fail("bad scene: last error line {!r}".format(out["last"]))
        if out["error_lines"] != 1:
            fail("bad scene through {}: {} lines, expected one".format(service or "compas' default service",
                                                                         out["error_lines"]))
        step("compas.rpc.Proxy(service={!r}) on the venv's python: fit max deviation {:.3g} m; bad scene -> {!r}".format(
            service or "compas default", out["max_deviation"], out["last"]))


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--wheel-dir", help="where to put the wheel (default: a temporary folder)")
    parser.add_argument("--keep", help="make the venv and the user folder here and keep them")
    args = parser.parse_args(argv)
    step("python {} on {}".format(platform.python_version(), platform.platform()))
    with tempfile.TemporaryDirectory(prefix="pneuform-wheel-") as tmp:
        work = args.keep or tmp
        os.makedirs(work, exist_ok=True)
        if os.path.realpath(work).startswith(ROOT + os.sep):
            fail("the fresh venv must be outside the clone")
        wheel = build_wheel(args.wheel_dir or os.path.join(tmp, "dist"))
        check_auditwheel(wheel)
        check_fresh_venv(wheel, work)
    step("all checks passed")


if __name__ == "__main__":
    main()
