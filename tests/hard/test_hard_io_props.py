"""Property-based hard cases at the boundary: random valid scenes, random corruptions of valid
scene / mesh JSON through the CLI (in-process and as a process) and the RPC server; inputs are never
modified; a killed run never leaves a half-written output."""

import hashlib
import json
import os
import signal
import subprocess
import sys
import time

import compas
import numpy as np
import pytest
from hard_helpers import fdm_residual, grid, mesh_of
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from compas_pneuform import api, cli, rpc
from compas_pneuform.errors import PneuformError
from compas_pneuform.scene import FormworkScene

PNEUFORM = os.path.join(os.path.dirname(sys.executable), "pneuform")
HYP = dict(deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
           derandomize=True)


def dome(n=3, h=0.4):
    return grid(n, n, dx=1.0, z=lambda x, y: h * np.sin(np.pi * x / n) * np.sin(np.pi * y / n))


def write_case(folder, n=3, maxiter=8):
    V, F = dome(n)
    compas.json_dump(mesh_of(V, F), os.path.join(folder, "target.json"))
    scene = {"target": "target.json", "membrane": "target.json", "supports": "boundary",
             "effects": [{"type": "pressure", "pressure": 40.0}, {"type": "concrete", "thickness": 0.001, "density": 1000.0}],
             "material": {"E": 5e6, "nu": 0.3, "thickness": 0.001}, "settings": {"fit": {"maxiter": maxiter}}}
    with open(os.path.join(folder, "case.scene.json"), "w") as f:
        json.dump(scene, f, indent=1)
    return os.path.join(folder, "case.scene.json"), os.path.join(folder, "target.json")


def digest(*paths):
    return [hashlib.sha256(open(p, "rb").read()).hexdigest() for p in paths]


# ---------------------------------------------------------------------------- corruptions


def _paths(obj, prefix=()):
    yield prefix
    if isinstance(obj, dict):
        for k, v in obj.items():
            yield from _paths(v, prefix + (k,))
    elif isinstance(obj, list):
        for i, v in enumerate(obj):
            yield from _paths(v, prefix + (i,))


BAD_VALUES = [None, "x", -1, 0, 1e308, -1e308, float("nan"), float("inf"), [], {}, True, [1, 2], {"a": 1}, 10 ** 30]


@st.composite
def corruption(draw):
    kind = draw(st.sampled_from(["truncate", "value", "delete", "bytes", "duplicate_face"]))
    which = draw(st.sampled_from(["scene", "target"]))
    return kind, which, draw(st.integers(0, 10 ** 6)), draw(st.sampled_from(range(len(BAD_VALUES)))), draw(
        st.sampled_from(["fit", "simulate"]))


def corrupt(path, kind, seed, bad):
    text = open(path, encoding="utf-8").read()
    rng = np.random.default_rng(seed)
    if kind == "truncate":
        out = text[: int(rng.integers(0, len(text)))]
    elif kind == "bytes":
        raw = bytearray(text.encode())
        for i in rng.integers(0, len(raw), 5):
            raw[i] = int(rng.integers(0, 256))
        open(path, "wb").write(bytes(raw))
        return
    else:
        data = json.loads(text)
        paths = [p for p in _paths(data) if p]
        target = paths[int(rng.integers(0, len(paths)))]
        parent = data
        for k in target[:-1]:
            parent = parent[k]
        if kind == "value":
            parent[target[-1]] = BAD_VALUES[bad]
        elif kind == "delete":
            del parent[target[-1]]
        else:  # a face repeated under another key, or a vertex of a face replaced
            faces = data.get("data", {}).get("face") if isinstance(data.get("data"), dict) else None
            if not faces:
                parent[target[-1]] = BAD_VALUES[bad]
            else:
                key = sorted(faces)[int(rng.integers(0, len(faces)))]
                faces[str(10 ** 6)] = list(faces[key])
        out = json.dumps(data)
    open(path, "w", encoding="utf-8").write(out)


@settings(max_examples=100, **HYP)
@given(corruption())
def test_corrupted_inputs_through_the_cli_in_process(tmp_path_factory, capsys, case):
    kind, which, seed, bad, command = case
    folder = str(tmp_path_factory.mktemp("corrupt"))
    scene, target = write_case(folder)
    corrupt(scene if which == "scene" else target, kind, seed, bad)
    before = digest(scene, target)
    out, report = os.path.join(folder, "fit.json"), os.path.join(folder, "report.json")
    capsys.readouterr()
    code = cli.main([command, scene, "-o", out, "--report", report])
    err = capsys.readouterr().err.strip()
    assert digest(scene, target) == before
    assert code in (0, 2), err  # never an internal error (1)
    if code == 2:
        assert err.startswith("pneuform: error: ") and "\n" not in err and "Traceback" not in err
        assert not os.path.exists(out)
    else:
        json.load(open(out)) and json.load(open(report))


def _truncate(scene, target):
    text = open(target).read()
    open(target, "w").write(text[: len(text) // 2])


def _bad_pressure(scene, target):
    data = json.load(open(scene))
    data["effects"][0]["pressure"] = "high"
    json.dump(data, open(scene, "w"))


def _fin(scene, target):
    data = json.load(open(target))
    data["data"]["face"]["99"] = [0, 1, 5]  # a third face on the edge (0, 1)... and (1, 5)
    data["data"]["face"]["98"] = [1, 0, 4]
    json.dump(data, open(target, "w"))


@pytest.mark.parametrize("edit", [_truncate, _bad_pressure, _fin])
def test_corrupted_inputs_through_the_pneuform_process(tmp_path, edit):
    scene, target = write_case(str(tmp_path))
    edit(scene, target)
    before = digest(scene, target)
    p = subprocess.run([PNEUFORM, "fit", scene, "-o", str(tmp_path / "fit.json")], capture_output=True, text=True,
                       timeout=120)
    assert digest(scene, target) == before
    assert p.returncode == 2, p.stderr
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("pneuform: error: ")
    assert not (tmp_path / "fit.json").exists()


@st.composite
def valid_scene(draw):
    n = draw(st.integers(2, 4))
    h = draw(st.floats(0.05, 1.0))
    pressure = draw(st.sampled_from([0.0, 10.0, 100.0, 500.0]))
    concrete = draw(st.sampled_from([0.0, 0.005, 0.02]))
    effects = [{"type": "pressure", "pressure": pressure}] if pressure else []
    if concrete:
        effects.append({"type": "concrete", "thickness": concrete, "density": 1600.0})
    if not effects:
        effects = [{"type": "point_loads", "loads": {"4": [0.0, 0.0, -10.0]}}]
    return n, h, effects


@settings(max_examples=10, **HYP)
@given(valid_scene())
def test_random_valid_scenes_fit_or_raise_a_named_error(case):
    n, h, effects = case
    V, F = grid(n, n, z=lambda x, y: h * np.sin(np.pi * x / n) * np.sin(np.pi * y / n))
    scene = FormworkScene(target=mesh_of(V, F), supports="boundary", effects=effects, settings={"fit": {"maxiter": 15}})
    try:
        mesh, report = api.fit(scene)
    except PneuformError as e:
        assert str(e) and "\n" not in str(e).strip()
        return
    keys, X, E, faces = api.mesh_arrays(mesh)
    assert np.isfinite(X).all() and np.isfinite(report["max_deviation"])
    if report["converged"]:
        q = np.array([mesh.edge_attribute((keys[u], keys[v]), "q") for u, v in E])
        free = [i for i, k in enumerate(keys) if not mesh.vertex_attribute(k, "is_support")]
        point = scene.point_loads(mesh)
        r = fdm_residual(X, E, q, faces, pressure=scene.pressure, area_load=scene.area_load, point_loads=point)
        assert np.abs(r[free]).max() <= 1e-7 * np.abs(q * np.linalg.norm(X[E[:, 0]] - X[E[:, 1]], axis=1)).max()


# ---------------------------------------------------------------------------- RPC


@pytest.fixture(scope="module")
def server():
    with rpc.start_server(python=sys.executable) as running:
        yield running


@settings(max_examples=25, **HYP)
@given(corruption())
def test_rpc_server_answers_corrupted_scenes_with_an_error_and_keeps_serving(server, tmp_path_factory, case):
    kind, which, seed, bad, command = case
    folder = str(tmp_path_factory.mktemp("rpc"))
    scene, target = write_case(folder)
    corrupt(scene if which == "scene" else target, kind, seed, bad)
    before = digest(scene, target)
    proxy = server.proxy()
    try:
        out = getattr(proxy, command)(scene)
        assert "report" in out
    except Exception as e:  # RPCServerError carrying the one-line error
        first = str(e).strip().splitlines()[0]
        assert first.split(":")[0] in ("InputError", "SceneError", "NoEquilibriumError", "ConvergenceError"), str(e)
        assert len(str(e).strip().splitlines()) == 1
    assert proxy.ping() == "pong"
    assert digest(scene, target) == before


# ---------------------------------------------------------------------------- atomic output


def test_killed_fit_never_leaves_a_half_written_output(tmp_path):
    """SIGKILL a real `pneuform fit` at random times, and also the moment its temporary output file
    appears (mid-write): the output either does not exist or parses completely."""
    scene, target = write_case(str(tmp_path), n=16, maxiter=3)
    before = digest(scene, target)
    rng = np.random.default_rng(7)
    start = time.perf_counter()
    first = tmp_path / "first.json"
    p = subprocess.run([PNEUFORM, "fit", scene, "-o", str(first)], capture_output=True, timeout=300)
    full = time.perf_counter() - start
    assert p.returncode == 0 and json.load(open(first))
    for trial in range(3):  # at random times
        out = tmp_path / "fit{}.json".format(trial)
        proc = subprocess.Popen([PNEUFORM, "fit", scene, "-o", str(out)], stdout=subprocess.DEVNULL,
                                stderr=subprocess.DEVNULL)
        time.sleep(float(rng.uniform(0.6, 1.05)) * full)
        proc.send_signal(signal.SIGKILL)
        proc.wait(timeout=30)
        if out.exists():
            json.load(open(out))  # complete, or not there at all
    caught = 0
    for trial in range(6):  # the moment the temporary file of the output appears
        folder = tmp_path / "mid{}".format(trial)
        folder.mkdir()
        out = folder / "fit.json"
        proc = subprocess.Popen([PNEUFORM, "fit", scene, "-o", str(out)], stdout=subprocess.DEVNULL,
                                stderr=subprocess.DEVNULL)
        while proc.poll() is None:
            if any(name.endswith(".tmp") for name in os.listdir(folder)):
                proc.send_signal(signal.SIGKILL)
                caught += 1
                break
        proc.wait(timeout=30)
        if out.exists():
            json.load(open(out))
        elif caught and proc.returncode == -signal.SIGKILL:
            assert [n for n in os.listdir(folder) if n.endswith(".tmp")]  # killed mid-write: only the temporary
        if caught >= 2:
            break
    assert caught >= 1  # at least one kill landed while the output was being written
    assert digest(scene, target) == before


@settings(max_examples=25, **HYP)
@given(st.integers(0, 10 ** 6), st.sampled_from(["truncate", "bytes", "value"]))
def test_rpc_server_answers_corrupted_inline_scene_dicts(server, tmp_path_factory, seed, kind):
    """The same through an inline scene dict (mesh data inside the request)."""
    folder = str(tmp_path_factory.mktemp("inline"))
    scene, target = write_case(folder)
    data = json.load(open(scene))
    data["target"] = json.load(open(target))
    data.pop("membrane")
    path = os.path.join(folder, "inline.json")
    json.dump(data, open(path, "w"))
    corrupt(path, kind, seed, seed % len(BAD_VALUES))
    try:
        sent = json.load(open(path))
    except ValueError:
        sent = open(path, "rb").read().decode("utf-8", "replace")  # not JSON: sent as a (bad) path string
    proxy = server.proxy()
    try:
        proxy.fit(sent)
    except Exception as e:
        first = str(e).strip().splitlines()[0]
        assert first.split(":")[0] in ("InputError", "SceneError", "NoEquilibriumError", "ConvergenceError"), str(e)
    assert proxy.ping() == "pong"


@settings(max_examples=40, **HYP)
@given(st.integers(0, 10 ** 6), st.sampled_from(["obj", "ply", "off", "stl"]))
def test_corrupted_meshio_files_are_input_errors(tmp_path_factory, seed, ext):
    import meshio

    from compas_pneuform import io

    folder = str(tmp_path_factory.mktemp("meshio"))
    V, F = dome(3)
    tris = [[a, b, c] for a, b, c, d in F for a, b, c in ((a, b, c), (a, c, d))]
    path = os.path.join(folder, "t." + ext)
    meshio.write(path, meshio.Mesh(V, [("triangle", np.array(tris))]), **({"binary": False} if ext in ("ply", "stl") else {}))
    raw = bytearray(open(path, "rb").read())
    rng = np.random.default_rng(seed)
    if seed % 2:
        raw = raw[: int(rng.integers(0, len(raw)))]
    else:
        for i in rng.integers(0, len(raw), 4):
            raw[i] = int(rng.integers(0, 256))
    open(path, "wb").write(bytes(raw))
    before = digest(path)
    try:
        mesh = io.read_mesh(path)
    except PneuformError as e:
        assert "t." + ext in str(e)
    else:
        assert mesh.number_of_faces() > 0
    assert digest(path) == before
