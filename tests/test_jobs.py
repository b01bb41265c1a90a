"""Long calls as jobs (start, progress, result, cancel) through a real RPC server process and
in-process, and the Grasshopper Materialise component polling its job instead of blocking."""

import json
import os
import subprocess
import sys
import time

import pytest
from compas.rpc import RPCServerError

from compas_pneuform import bundled
from compas_pneuform.interop import jobs
from compas_pneuform.pipeline import STAGES

#: Report numbers compared between a job and `pneuform run` on the same scene.
KEYS = [("fit", "max_deviation"), ("fit", "iterations"), ("materialise", "max_deviation"),
        ("materialise", "pressure"), ("materialise", "r"), ("grouped", "max_deviation"),
        ("grouped", "group_thickness"), ("grouped", "pressure"), ("initial", "max_deviation")]


def _alive(pid):
    """True while process ``pid`` exists and is not a zombie (it has stopped working)."""
    psutil = pytest.importorskip("psutil")  # os.kill(pid, 0) would terminate the process on Windows
    try:
        return psutil.Process(pid).status() != psutil.STATUS_ZOMBIE
    except psutil.NoSuchProcess:
        return False


@pytest.fixture(scope="module")
def quick_scene(tmp_path_factory):
    """The bundled barrel vault with few iterations, as files (the CLI runs the same files)."""
    folder = tmp_path_factory.mktemp("barrel")
    return bundled.copy_example("barrel_vault", folder, settings=bundled.QUICK)[0]


@pytest.fixture(scope="module")
def full_scene(tmp_path_factory):
    """The bundled barrel vault with its full settings (a run of a minute or more: to cancel)."""
    folder = tmp_path_factory.mktemp("barrel_full")
    return bundled.copy_example("barrel_vault", folder)[0]


@pytest.fixture(scope="module")
def cli_report(quick_scene, tmp_path_factory):
    out = tmp_path_factory.mktemp("cli")
    done = subprocess.run([os.path.join(os.path.dirname(sys.executable), "pneuform"), "run", quick_scene,
                           "-o", str(out)], capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    with open(os.path.join(out, "report.json"), encoding="utf-8") as f:
        return json.load(f)


def _same_report(report, reference):
    for section, key in KEYS:
        assert report[section][key] == pytest.approx(reference[section][key], rel=1e-9, abs=1e-15), (section, key)
    assert report["converged"] == reference["converged"]


def test_materialise_job_through_the_server(proxy, quick_scene, cli_report):
    job = proxy.job_start("materialise", quick_scene)
    seen = []
    deadline = time.monotonic() + 600
    while True:
        status = proxy.job_status(job)
        seen.append(status)
        if status["state"] != "running":
            break
        assert time.monotonic() < deadline
        time.sleep(0.05)
    assert status["state"] == "done" and status["fraction"] == 1.0 and status["error"] is None
    assert any(s["state"] == "running" for s in seen)  # the server answered while the job ran
    stages = [p["stage"] for p in status["progress"]]
    assert stages == list(STAGES) + ["done"]  # every stage reported, in order
    fractions = [p["fraction"] for p in status["progress"]]
    assert fractions == sorted(fractions) and fractions[0] == 0.0 and fractions[-1] == 1.0
    result = proxy.job_result(job)
    _same_report(result["report"], cli_report)
    assert "grouped_inflated" in result["meshes"]
    with pytest.raises(RPCServerError, match=r"^JobError: job .*no such job"):
        proxy.job_status(job)  # forgotten once its result is read


def test_cancel_a_materialise_job_through_the_server(proxy, full_scene):
    job = proxy.job_start("materialise", full_scene)
    deadline = time.monotonic() + 300
    status = proxy.job_status(job)
    while status["stage"] not in ("materialise", "group", "export"):  # well inside the numerics
        assert status["state"] == "running" and time.monotonic() < deadline, status
        time.sleep(0.1)
        status = proxy.job_status(job)
    pid = status["pid"]
    assert _alive(pid)
    start = time.perf_counter()
    assert proxy.ping() == "pong"
    assert time.perf_counter() - start < 1.0  # the server answers while the job works
    cancelled = proxy.job_cancel(job)
    assert cancelled["state"] == "cancelled"
    time.sleep(0.2)
    assert not _alive(pid)  # the work really stopped
    assert proxy.ping() == "pong"
    out = proxy.group(values=[1.0, 1.5, 3.5, 3.0], materials=2)  # and the server serves the next call
    assert out["labels"] == [0, 0, 1, 1]
    with pytest.raises(RPCServerError, match=r"^JobError: job [0-9a-f]+: cancelled$"):
        proxy.job_result(job)


def test_bad_jobs_are_one_line_errors(proxy, tmp_path):
    with pytest.raises(RPCServerError, match=r"^JobError: job: 'deviation' cannot run as a job"):
        proxy.job_start("deviation", {}, {})
    job = proxy.job_start("fit", str(tmp_path / "missing.scene.json"))
    deadline = time.monotonic() + 120
    while proxy.job_status(job)["state"] == "running":
        assert time.monotonic() < deadline
        time.sleep(0.05)
    status = proxy.job_status(job)
    assert status["state"] == "failed"
    assert status["error"].startswith("InputError:") and "missing.scene.json" in status["error"]
    with pytest.raises(RPCServerError) as info:
        proxy.job_result(job)
    assert len(str(info.value).strip().splitlines()) == 1
    assert proxy.ping() == "pong"


def test_jobs_in_process(quick_scene, full_scene, cli_report):
    manager = jobs.JobManager()
    try:
        job = manager.start("materialise", quick_scene)
        status = manager.wait(job, timeout=600)
        assert status["state"] == "done"
        assert [p["stage"] for p in status["progress"]] == list(STAGES) + ["done"]
        _same_report(manager.result(job)["report"], cli_report)

        job = manager.start("materialise", full_scene)
        while manager.status(job)["stage"] is None:
            time.sleep(0.05)
        pid = manager.status(job)["pid"]
        assert manager.cancel(job)["state"] == "cancelled"
        assert not _alive(pid)
        with pytest.raises(jobs.JobError, match="cancelled"):
            manager.result(job)
        assert manager.jobs() == []
    finally:
        manager.close()


# ------------------------------------------------------------------------------
# the Grasshopper Materialise component polls its job
# ------------------------------------------------------------------------------

COMPONENT = os.path.join(bundled.component_dir(), "Pf_Materialise")


class _Document:
    def __init__(self):
        self.scheduled = []

    def ScheduleSolution(self, ms, callback):
        self.scheduled.append((ms, callback))


class _Component:
    def __init__(self, document):
        self.document = document
        self.InstanceGuid = "component-under-test"
        self.Message = ""
        self.messages = []
        self.expired = 0

    def OnPingDocument(self):
        return self.document

    def ExpireSolution(self, recompute):
        self.expired += 1

    def AddRuntimeMessage(self, level, text):
        self.messages.append((str(level), text))


def _solve(component, **inputs):
    """One Grasshopper solution of Pf_Materialise/code.py with this component; its outputs."""
    with open(os.path.join(COMPONENT, "metadata.json"), encoding="utf-8") as f:
        meta = json.load(f)["ghpython"]
    with open(os.path.join(COMPONENT, "code.py"), encoding="utf-8") as f:
        code = compile(f.read(), os.path.join(COMPONENT, "code.py"), "exec")
    scope = {"__name__": "__main__", "ghenv": type("GhEnv", (), {"Component": component})()}
    scope.update({p["name"]: inputs.get(p["name"]) for p in meta["inputParameters"]})
    exec(code, scope)
    return {p["name"]: scope[p["name"]] for p in meta["outputParameters"]}


@pytest.fixture
def sticky(monkeypatch):
    import types

    store = {}
    monkeypatch.setitem(sys.modules, "scriptcontext", types.SimpleNamespace(sticky=store))
    return store


def test_materialise_component_polls_instead_of_blocking(sticky, quick_scene, cli_report):
    document = _Document()
    component = _Component(document)
    start = time.perf_counter()
    outputs = _solve(component, scene=quick_scene, run=True)
    first = time.perf_counter() - start
    assert outputs["report"] is None and component.messages == []
    assert first < 5.0, first  # returned at once: the job runs in its worker process
    assert len(document.scheduled) == 1 and document.scheduled[0][0] > 0
    assert component.Message.endswith("%")
    solutions = 1
    deadline = time.monotonic() + 600
    while outputs["report"] is None:
        assert time.monotonic() < deadline
        ms, callback = document.scheduled[-1]
        time.sleep(ms / 1000.0)
        callback(document)  # Grasshopper calls it: the component expires and solves again
        outputs = _solve(component, scene=quick_scene, run=True)
        solutions += 1
    assert component.expired == solutions - 1 and len(document.scheduled) == solutions - 1
    assert component.messages == [] and component.Message == ""
    report = json.loads(outputs["report"])
    _same_report(report, cli_report)
    assert outputs["max_deviation"] == report["grouped"]["max_deviation"]
    # the same inputs give the kept result without a new job
    again = _solve(component, scene=quick_scene, run=True)
    assert json.loads(again["report"]) == report and len(document.scheduled) == solutions - 1


def test_materialise_component_cancel(sticky, full_scene):
    document = _Document()
    component = _Component(document)
    assert _solve(component, scene=full_scene, run=True)["report"] is None
    key = [k for k in sticky if k.startswith("compas_pneuform.job.")][0]
    pid = jobs.manager().status(sticky[key]["job"])["pid"]
    assert _alive(pid)
    outputs = _solve(component, scene=full_scene, run=True, cancel=True)
    assert outputs["report"] is None and component.Message == "cancelled"
    time.sleep(0.2)
    assert not _alive(pid) and key not in sticky
    assert len(document.scheduled) == 1  # no more solutions scheduled after the cancel


def _group_members(pgid):
    """Live (non-zombie) processes of process group ``pgid`` (Linux /proc)."""
    members = []
    for name in os.listdir("/proc"):
        if name.isdigit():
            try:
                with open("/proc/{}/stat".format(name)) as f:
                    fields = f.read().split(") ", 1)[1].split()
            except OSError:
                continue
            if int(fields[2]) == pgid and fields[0] != "Z":
                members.append(int(name))
    return members


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="reads /proc")
def test_cancel_a_study_job_stops_its_pool(proxy, quick_scene, tmp_path):
    """A study runs a process pool; cancelling its job stops the worker and every pool process."""
    job = proxy.job_start("study", quick_scene, str(tmp_path / "study"), quick=True, workers=2)
    deadline = time.monotonic() + 300
    status = proxy.job_status(job)
    while True:
        assert status["state"] == "running" and time.monotonic() < deadline, status
        if status["stage"] == "runs" and len(_group_members(status["pid"])) >= 3:  # worker + 2 pool processes
            break
        time.sleep(0.1)
        status = proxy.job_status(job)
    members = _group_members(status["pid"])
    assert proxy.job_cancel(job)["state"] == "cancelled"
    time.sleep(0.5)
    assert [pid for pid in members if _alive(pid)] == []
    assert proxy.ping() == "pong"
    with pytest.raises(RPCServerError, match="cancelled"):
        proxy.job_result(job)
