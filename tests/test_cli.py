"""The ``pneuform`` command, run for real in a subprocess."""

import json
import math
import os
import subprocess
import sys

import compas
import pytest
from compas.datastructures import Mesh

PNEUFORM = os.path.join(os.path.dirname(sys.executable), "pneuform")


def run(*args, cwd=None):
    return subprocess.run([PNEUFORM, *map(str, args)], capture_output=True, text=True, cwd=cwd, timeout=300)


def net(n=4, size=2.0, supports=True):
    """Plain COMPAS mesh data of an n x n grid, boundary marked as supports."""
    h = size / n
    mesh = Mesh()
    for j in range(n + 1):
        for i in range(n + 1):
            mesh.add_vertex(key=j * (n + 1) + i, x=i * h, y=j * h, z=0.0,
                            is_support=supports and (i in (0, n) or j in (0, n)))
    for j in range(n):
        for i in range(n):
            a = j * (n + 1) + i
            mesh.add_face([a, a + 1, a + n + 2, a + n + 1])
    return json.loads(compas.json_dumps(mesh))


def write(path, obj):
    path.write_text(obj if isinstance(obj, str) else json.dumps(obj))
    return path


def project(tmp_path, target_data, **scene):
    """target.json + scene.json in tmp_path; returns (scene path, target path, their bytes)."""
    target_path = write(tmp_path / "target.json", target_data)
    scene_data = {"target": "target.json", "supports": "mesh",
                  "effects": [{"type": "point_loads", "loads": {"12": [0.0, 0.0, -5.0]}}]}
    scene_data.update(scene)
    scene_path = write(tmp_path / "scene.json", scene_data)
    return scene_path, target_path, {p: p.read_bytes() for p in (scene_path, target_path)}


def assert_one_line_error(result, *words):
    assert result.returncode == 2, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("pneuform: error: ")
    for word in words:
        assert word in lines[0], lines[0]


def nan_target():
    data = net()
    data["data"]["vertex"]["7"]["z"] = math.nan
    return json.dumps(data)  # json writes NaN, which json.load accepts: the reader must catch it


def nonmanifold_target():
    data = net()
    data["data"]["face"]["99"] = [6, 7, 0]  # a third face on the interior edge (6, 7)
    return data


def unsupported_target():
    return net(supports=False)


@pytest.mark.parametrize("target, words", [
    (nan_target(), ["target.json", "vertex 7", "z=nan"]),
    (nonmanifold_target(), ["target.json", "non-manifold edge (6, 7)"]),
    (unsupported_target(), ["supports", "no supports"]),
    ('{"dtype": "compas.datastructures/Mesh", "data": {"vertex": {', ["target.json", "not valid JSON"]),
])
def test_bad_targets_exit_2_with_one_line_and_leave_inputs_untouched(tmp_path, target, words):
    scene, _, before = project(tmp_path, target)
    result = run("fit", scene, "-o", tmp_path / "fit.json", "--report", tmp_path / "report.json")
    assert_one_line_error(result, *words)
    assert {p: p.read_bytes() for p in before} == before
    assert not (tmp_path / "fit.json").exists() and not (tmp_path / "report.json").exists()


def test_bad_scenes(tmp_path):
    scene, _, before = project(tmp_path, net(), effects=[{"type": "wind"}])
    assert_one_line_error(run("fit", scene, "-o", tmp_path / "o.json"), "scene.json", "effects[0].type", "'wind'")
    write(scene, "{not json")
    assert_one_line_error(run("simulate", scene, "-o", tmp_path / "o.json"), "scene.json", "not valid JSON")
    assert_one_line_error(run("fit", tmp_path / "nope.json", "-o", tmp_path / "o.json"), "nope.json", "file not found")
    scene, _, _ = project(tmp_path, net(), target="missing.json")
    assert_one_line_error(run("fit", scene, "-o", tmp_path / "o.json"), "missing.json", "file not found")
    scene, _, _ = project(tmp_path, net())
    assert_one_line_error(run("simulate", scene, "-o", tmp_path / "o.json"), "membrane")
    assert not (tmp_path / "o.json").exists()


def test_refuses_to_overwrite_inputs(tmp_path):
    scene, target, before = project(tmp_path, net())
    assert_one_line_error(run("fit", scene, "-o", target), "refusing to overwrite an input file")
    assert_one_line_error(run("fit", scene, "-o", tmp_path / "fit.json", "--report", scene), "refusing")
    assert {p: p.read_bytes() for p in before} == before


def test_fit_writes_mesh_and_report(tmp_path):
    scene, _, before = project(tmp_path, net())
    out, report = tmp_path / "out" / "fit.json", tmp_path / "out" / "report.json"
    result = run("fit", scene, "-o", out, "--report", report)
    assert result.returncode == 0, result.stderr
    assert result.stdout.startswith("pneuform fit: {")
    rep = json.loads(report.read_text())
    for key in ("converged", "iterations", "max_deviation", "mean_deviation", "span", "max_deviation_ratio", "effects", "time_s"):
        assert key in rep, key
    assert rep["effects"] == ["point_loads"] and rep["span"] == pytest.approx(2.0 * math.sqrt(2))
    mesh = compas.json_load(str(out))
    assert sorted(mesh.vertices()) == list(range(25))
    u, v = next(iter(mesh.edges()))
    assert {"q", "force", "length"} <= set(mesh.edge_attributes((u, v)))
    assert {"deviation", "rx", "ry", "rz"} <= set(mesh.vertex_attributes(0))
    assert {p: p.read_bytes() for p in before} == before
    assert sorted(os.listdir(out.parent)) == ["fit.json", "report.json"]  # no temporary files left


def test_strict_reports_non_convergence(tmp_path):
    target = net()
    for k, attr in target["data"]["vertex"].items():
        attr["z"] = 0.3 * math.sin(math.pi * attr["x"] / 2) * math.sin(math.pi * attr["y"] / 2)
    scene, _, _ = project(tmp_path, target, effects=[{"type": "pressure", "pressure": 300.0}], settings={"fit": {"maxiter": 1}})
    result = run("fit", scene, "-o", tmp_path / "fit.json", "--report", tmp_path / "r.json", "--strict")
    assert result.returncode == 3, result.stderr
    assert json.loads((tmp_path / "r.json").read_text())["converged"] is False
    assert "did not converge" in result.stderr
    assert run("fit", scene, "-o", tmp_path / "fit.json").returncode == 0  # without --strict: results, a warning


def test_simulate_writes_deformed_membrane(tmp_path):
    membrane = net(4, size=2.0)
    scene = write(tmp_path / "m.scene.json", {"membrane": membrane, "supports": "boundary",
                                             "effects": [{"type": "pressure", "pressure": 300.0}],
                                             "material": {"E": 5.0e6, "nu": 0.38, "thickness": 0.001}})
    result = run("simulate", scene, "-o", tmp_path / "out.json", "--report", tmp_path / "rep.json")
    assert result.returncode == 0, result.stderr
    rep = json.loads((tmp_path / "rep.json").read_text())
    for key in ("converged", "iterations", "residual", "load_steps", "effects", "time_s"):
        assert key in rep, key
    assert rep["converged"] and rep["effects"] == ["pressure"]
    out = compas.json_load(str(tmp_path / "out.json"))
    assert sorted(out.vertices()) == list(range(25))
    assert out.vertex_attribute(12, "z") > 0 and "stress" in out.face_attributes(0)


def test_unexpected_errors_exit_1_in_one_line_and_debug_shows_traceback():
    code = ("import sys, compas_pneuform.cli as cli\n"
            "cli.COMMANDS['boom'] = ('fail', lambda parser: (lambda args: 1 / 0))\n"
            "sys.exit(cli.main(sys.argv[1:]))\n")
    result = subprocess.run([sys.executable, "-c", code, "boom"], capture_output=True, text=True, timeout=60)
    assert result.returncode == 1
    assert result.stderr.strip().splitlines() == ["pneuform: internal error: ZeroDivisionError: division by zero (run with --debug for the traceback)"]
    result = subprocess.run([sys.executable, "-c", code, "--debug", "boom"], capture_output=True, text=True, timeout=60)
    assert result.returncode == 1 and "Traceback" in result.stderr


def test_help_lists_subcommands():
    result = run("--help")
    assert result.returncode == 0 and "fit" in result.stdout and "simulate" in result.stdout
