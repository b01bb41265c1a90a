"""A real compas_pneuform RPC server process (loopback, this venv's interpreter) and its clients."""

import json
import os
import socket
import subprocess
import sys
import time
from xmlrpc.client import ServerProxy

import numpy as np
import pytest
from compas.datastructures import Mesh
from compas.rpc import Proxy
from compas.rpc import RPCServerError

from compas_pneuform.interop import rpc
from compas_pneuform.scene import FormworkScene

DATA = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "data")
BARREL = os.path.join(DATA, "barrel_vault.scene.json")
#: Few iterations: these tests check the transport and the plumbing, not the optimum.
QUICK = {"fit": {"maxiter": 40}, "materialise": {"maxiter": 10, "grouped_maxiter": 5}}


def _listening_addresses(pid):
    """(ip, port) of every TCP socket in LISTEN state owned by process ``pid`` (Linux /proc)."""
    inodes = set()
    for fd in os.listdir("/proc/{}/fd".format(pid)):
        try:
            target = os.readlink("/proc/{}/fd/{}".format(pid, fd))
        except OSError:
            continue
        if target.startswith("socket:["):
            inodes.add(target[8:-1])
    found = []
    for table, width in (("/proc/net/tcp", 8), ("/proc/net/tcp6", 32)):
        if not os.path.exists(table):
            continue
        with open(table) as f:
            next(f)
            for line in f:
                fields = line.split()
                local, state, inode = fields[1], fields[3], fields[9]
                if state == "0A" and inode in inodes:  # 0A = LISTEN
                    ip_hex, port_hex = local.split(":")
                    if width == 8:
                        ip = socket.inet_ntop(socket.AF_INET, bytes.fromhex(ip_hex)[::-1])
                    else:
                        raw = b"".join(bytes.fromhex(ip_hex[i:i + 8])[::-1] for i in range(0, 32, 8))
                        ip = socket.inet_ntop(socket.AF_INET6, raw)
                    found.append((ip, int(port_hex, 16)))
    return found


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_server_listens_on_loopback_only(server):
    addresses = _listening_addresses(server.pid)
    assert addresses == [("127.0.0.1", server.port)]


def test_server_runs_the_given_interpreter(proxy):
    info = proxy.version()
    assert os.path.realpath(info["executable"]) == os.path.realpath(sys.executable)


def test_two_thousand_calls(server, proxy):
    values = [0.31, 0.3, 1.2, 1.25, 0.29, 1.22]
    expected = [0, 0, 1, 1, 0, 1]  # two obvious clusters
    fds_before = len(os.listdir("/proc/{}/fd".format(server.pid))) if sys.platform.startswith("linux") else 0
    start = time.perf_counter()
    for _ in range(2000):
        out = proxy.group(values=values, materials=2)
        assert out["labels"] == expected
    elapsed = time.perf_counter() - start
    assert server.alive()
    if sys.platform.startswith("linux"):
        fds_after = len(os.listdir("/proc/{}/fd".format(server.pid)))
        assert fds_after <= fds_before + 2  # no descriptor (watcher, socket, pipe) leaks per call
    assert np.allclose(out["report"]["centres"], [np.mean([0.31, 0.3, 0.29]), np.mean([1.2, 1.25, 1.22])], rtol=0, atol=1e-15)
    print("2000 RPC calls in {:.2f} s ({:.2f} ms per call)".format(elapsed, 1e3 * elapsed / 2000))


def test_bad_input_is_a_clear_error_and_the_server_keeps_serving(proxy, tmp_path):
    with pytest.raises(RPCServerError) as info:
        proxy.fit(str(tmp_path / "missing.scene.json"))
    first = str(info.value).splitlines()[0]
    assert first.startswith("InputError:") and "missing.scene.json" in first and "not found" in first
    assert len(str(info.value).strip().splitlines()) == 1

    with pytest.raises(RPCServerError, match=r"^SceneError: .*supports"):
        proxy.fit({"target": os.path.join(DATA, "barrel_vault.json"), "supports": 3.5})
    with pytest.raises(RPCServerError, match=r"^InputError: group: materials must be a positive integer"):
        proxy.group(values=[1.0, 2.0], materials=0)
    with pytest.raises(RPCServerError, match=r"^InputError: group: values must be a list of numbers"):
        proxy.group(values=["thick", "thin"], materials=1)
    with pytest.raises(RPCServerError, match=r"^LookupError: .*not a function of compas_pneuform.rpc"):
        proxy.ServerProcess()
    with pytest.raises(RPCServerError, match=r"^TypeError: "):
        proxy.group(values=[1.0], materials=1, colour="red")
    assert proxy.ping() == "pong"


def test_garbage_request_answers_with_an_error(server, proxy):
    raw = getattr(ServerProxy(server.url), "compas_pneuform.rpc.ping")
    answer = json.loads(raw("this is not json", ""))
    assert answer["data"] is None and answer["error"].startswith("JSONDecodeError:")
    answer = json.loads(getattr(ServerProxy(server.url), "os.system")(json.dumps({"args": ["true"], "kwargs": {}})))
    assert answer["error"].startswith("LookupError:")  # only compas_pneuform.rpc is served
    assert proxy.ping() == "pong"


def test_stock_compas_proxy_talks_to_the_server(server):
    stock = Proxy("compas_pneuform.rpc", python=sys.executable, url="http://127.0.0.1", port=server.port,
                  autoreload=False, capture_output=False)
    assert stock.ping() == "pong"
    assert server.alive()


def test_busy_port_is_refused():
    with socket.socket() as other:
        other.bind(("127.0.0.1", 0))
        other.listen()
        port = other.getsockname()[1]
        with pytest.raises(RPCServerError, match="already in use"):
            rpc.ServerProcess(python=sys.executable, port=port)


def test_missing_interpreter_is_a_clear_error(tmp_path):
    with pytest.raises(RPCServerError, match="no Python interpreter"):
        rpc.ServerProcess(python=str(tmp_path / "python"))


def test_stop_ends_the_process():
    running = rpc.start_server(python=sys.executable)
    pid, port = running.pid, running.port
    running.stop()
    assert not running.alive() and running._process.returncode is not None
    assert not os.path.exists("/proc/{}".format(pid)) or open("/proc/{}/stat".format(pid)).read().split()[2] == "Z"
    assert not rpc._answers(port)


def test_fit_through_rpc(proxy):
    scene = FormworkScene.from_json(BARREL)
    scene.settings = QUICK
    remote = proxy.fit(scene)
    mesh, report = remote["mesh"], remote["report"]
    assert isinstance(mesh, Mesh)
    assert sorted(mesh.vertices()) == sorted(scene.target.vertices())
    assert isinstance(report["converged"], bool) and 0 < report["iterations"] <= 40
    assert report["effects"] == ["pressure", "concrete"]
    # the deviation reported is the distance of the returned network to the target surface,
    # measured independently here by the closest-point query of rpc.deviation
    measured = rpc.deviation(mesh, scene.target)
    assert np.isclose(report["max_deviation"], measured["report"]["max_deviation"], rtol=1e-9, atol=1e-12)
    boundary = np.array([scene.target.vertex_coordinates(k) for k in scene.target.vertices_on_boundary()])[:, :2]
    span = np.max(np.linalg.norm(boundary[:, None] - boundary[None, :], axis=-1))
    assert np.isclose(report["span"], span, rtol=1e-12)
    q = np.array([mesh.edge_attribute(e, "q") for e in mesh.edges()])
    assert q.min() > 0 and np.isclose(report["q_min"], q.min(), rtol=1e-12)


def test_pipeline_through_rpc(proxy, tmp_path):
    scene = FormworkScene.from_json(BARREL)
    scene.settings = QUICK
    out = proxy.materialise(scene, str(tmp_path))
    report = out["report"]
    for section in ("fit", "materialise", "grouped"):
        for key in ("converged", "max_deviation", "span", "max_deviation_ratio"):
            assert key in report[section], (section, key)
        assert np.isclose(report[section]["max_deviation_ratio"],
                          report[section]["max_deviation"] / report[section]["span"], rtol=1e-12)
    assert report["grouped"]["materials"] == 3
    assert {"fit", "grouped_inflated", "grouped_rest"} <= set(out["meshes"])
    assert all(isinstance(m, Mesh) for m in out["meshes"].values())
    inflated = out["meshes"]["grouped_inflated"]
    # the report measures the deviation at the target's vertices (not at added triangulation vertices)
    deviation = [inflated.vertex_attribute(k, "deviation") for k in inflated.vertices()
                 if inflated.vertex_attribute(k, "target_key") is not None]
    assert len(deviation) == scene.target.number_of_vertices()
    assert np.isclose(max(deviation), report["grouped"]["max_deviation"], rtol=1e-12)
    assert len({inflated.face_attribute(f, "group") for f in inflated.faces()}) <= 3
    with open(tmp_path / "report.json") as f:
        assert json.load(f)["grouped"]["max_deviation"] == report["grouped"]["max_deviation"]


@pytest.mark.skipif(sys.platform.startswith("win"), reason="uses a shell script as interpreter")
def test_server_that_dies_reports_its_output(tmp_path):
    fake = tmp_path / "python"
    fake.write_text("#!/bin/sh\necho 'No module named compas_pneuform' >&2\nexit 1\n")
    fake.chmod(0o755)
    with pytest.raises(RPCServerError, match=r"(?s)exited with status 1.*No module named compas_pneuform"):
        rpc.ServerProcess(python=str(fake), timeout=20)


@pytest.mark.skipif(os.name != "posix", reason="orphan detection is POSIX only")
def test_server_exits_when_its_client_dies():
    client = subprocess.Popen([sys.executable, "-c", (
        "import sys, time\n"
        "from compas_pneuform import rpc\n"
        "s = rpc.start_server(python=sys.executable)\n"
        "print(s.pid, s.port, flush=True)\n"
        "time.sleep(60)\n")], stdout=subprocess.PIPE, text=True)
    try:
        pid, port = (int(v) for v in client.stdout.readline().split())
        assert rpc._answers(port)
    finally:
        client.kill()  # no clean-up code runs: like a crashed Rhino
        client.wait()
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline and rpc._answers(port):
        time.sleep(0.1)
    assert not rpc._answers(port)


def test_simulate_through_rpc_from_a_plain_scene_dict(proxy):
    """A client without numpy sends the scene as a plain dict holding COMPAS meshes."""
    target = FormworkScene.from_json(BARREL).target
    scene = {"target": target, "membrane": target, "supports": "boundary",
             "effects": [{"type": "pressure", "pressure": 200.0}], "material": {"E": 5.0e7, "nu": 0.38, "thickness": 0.002}}
    out = proxy.simulate(scene)
    mesh, report = out["mesh"], out["report"]
    assert report["converged"] is True and report["effects"] == ["pressure"]
    assert sorted(mesh.vertices()) == sorted(target.vertices())
    fixed = set(target.vertices_on_boundary())
    moved = {k: np.linalg.norm(np.subtract(mesh.vertex_coordinates(k), target.vertex_coordinates(k))) for k in mesh.vertices()}
    assert max(moved[k] for k in fixed) == 0.0 and max(moved.values()) > 0.0


def test_deviation_through_rpc():
    # analytic: a flat square target and a copy lifted by 0.25 m, one vertex by 1 m more
    target = Mesh.from_vertices_and_faces([[0, 0, 0], [4, 0, 0], [4, 3, 0], [0, 3, 0], [2, 1.5, 0]],
                                          [[0, 1, 4], [1, 2, 4], [2, 3, 4], [3, 0, 4]])
    lifted = target.copy()
    for key in lifted.vertices():
        lifted.vertex_attribute(key, "z", 0.25 + (1.0 if key == 4 else 0.0))
    with rpc.start_proxy(python=sys.executable) as proxy:
        out = proxy.deviation(lifted, target)
    assert np.allclose(out["deviation"], [0.25, 0.25, 0.25, 0.25, 1.25], rtol=0, atol=1e-12)
    assert out["report"]["span"] == 5.0 and out["report"]["max_deviation_ratio"] == 0.25
