"""Long calls as background jobs: start -> job id, status (stage, fraction), result, cancel.

A job runs one function of :mod:`compas_pneuform.interop.rpc` (``materialise``, ``fit``,
``simulate``, ``study``) in its own worker process (``python -m compas_pneuform.interop.jobs
WORKDIR``), so the caller -- the RPC server, or Grasshopper in-process -- stays responsive, and
cancelling a job terminates its process and every process it started (a study's pool): the work
really stops, whatever it was doing. The worker reads its
request from ``WORKDIR/request.json`` and writes

* ``progress.jsonl``: one line ``{"stage", "fraction", "elapsed_s"}`` per stage begun
  (``materialise`` reports the stages of :data:`compas_pneuform.pipeline.STAGES`, then ``done``);
* ``result.json`` (COMPAS JSON, written atomically) or ``error.json`` (``{"error": one line}``).

Only the standard library and :mod:`compas` are imported here; the numerics load in the worker.

Examples
--------
>>> from compas_pneuform.interop import jobs
>>> manager = jobs.JobManager()
>>> job = manager.start("group", values=[1.0, 1.1, 3.0, 3.2], materials=2)
>>> manager.wait(job, timeout=120)["state"]
'done'
>>> manager.result(job)["labels"]
[0, 0, 1, 1]
>>> manager.close()
"""

import atexit
import contextlib
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
import traceback
import uuid

import compas

__all__ = ["JOBS", "STATES", "JobError", "JobManager", "manager", "worker_python"]

#: Functions of :mod:`compas_pneuform.interop.rpc` a job can run.
JOBS = ("materialise", "study", "fit", "simulate", "group")
#: Jobs whose function reports its own stages through an ``on_stage(stage, fraction)`` argument.
_STAGED = ("materialise", "study")
#: States of a job.
STATES = ("running", "done", "failed", "cancelled")


class JobError(RuntimeError):
    """A job that does not exist, has not finished, failed or was cancelled (one line)."""


def worker_python():
    """The interpreter that runs job workers: ``PNEUFORM_PYTHON``, else this Python.

    In an embedded Python (Rhino 8), :data:`sys.executable` may be the host application; then
    the ``python`` of :data:`sys.prefix` is used.

    Returns
    -------
    str
    """
    python = os.environ.get("PNEUFORM_PYTHON")
    if python:
        return python
    name = os.path.basename(sys.executable or "").lower()
    if name.startswith("python"):
        return sys.executable
    for candidate in (os.path.join(sys.prefix, "python.exe"), os.path.join(sys.prefix, "bin", "python3")):
        if os.path.isfile(candidate):
            return candidate
    return sys.executable


class _Job:
    def __init__(self, job_id, function, workdir, process, log):
        self.id = job_id
        self.function = function
        self.workdir = workdir
        self.process = process
        self.log = log
        self.started = time.monotonic()
        self.cancelled = False


class JobManager:
    """Start, watch, cancel and collect jobs (one worker process each).

    Parameters
    ----------
    python : str, optional
        Interpreter of the workers (default :func:`worker_python`).
    cwd : str, optional
        Working directory of the workers (relative scene paths resolve against it); default the
        current one at :meth:`start`.
    """

    def __init__(self, python=None, cwd=None):
        self.python = python or worker_python()
        self.cwd = cwd
        self._jobs = {}

    # -- lifecycle ---------------------------------------------------------------------------

    def start(self, function, *args, **kwargs):
        """Start ``rpc.<function>(*args, **kwargs)`` in a worker process.

        Parameters
        ----------
        function : str
            One of :data:`JOBS`.
        *args, **kwargs
            Its arguments (JSON-able with COMPAS' encoder: scenes, meshes, plain values).

        Returns
        -------
        str
            The job id.
        """
        if function not in JOBS:
            raise JobError("job: {!r} cannot run as a job (one of: {})".format(function, ", ".join(JOBS)))
        job_id = uuid.uuid4().hex[:12]
        workdir = tempfile.mkdtemp(prefix="pneuform-job-{}-".format(job_id))
        compas.json_dump({"function": function, "args": list(args), "kwargs": kwargs},
                         os.path.join(workdir, "request.json"))
        log = os.path.join(workdir, "log.txt")
        # Windows: no console window from Rhino, and a process group of its own; POSIX: a session of
        # its own, so that a cancel reaches the worker's children too
        flags = getattr(subprocess, "CREATE_NO_WINDOW", 0) | getattr(subprocess, "CREATE_NEW_PROCESS_GROUP", 0)
        with open(log, "wb") as out:
            process = subprocess.Popen([self.python, "-m", "compas_pneuform.interop.jobs", workdir, str(os.getpid())],
                                       stdin=subprocess.DEVNULL, stdout=out, stderr=subprocess.STDOUT,
                                       cwd=self.cwd or os.getcwd(), creationflags=flags,
                                       start_new_session=os.name == "posix",
                                       env=dict(os.environ, PYTHONUNBUFFERED="1"))
        self._jobs[job_id] = _Job(job_id, function, workdir, process, log)
        return job_id

    def _job(self, job_id):
        try:
            return self._jobs[job_id]
        except (KeyError, TypeError):
            raise JobError("job {!r}: no such job (finished jobs are forgotten once their result is read)".format(
                job_id)) from None

    def status(self, job_id):
        """The job's state and progress.

        Returns
        -------
        dict
            ``{"id", "function", "pid"`` (of the worker), ``"state"`` (one of :data:`STATES`), ``"stage"`` (the last stage
            begun, or None), ``"fraction"`` (share of stages finished, 0..1), ``"progress"`` (every
            ``{"stage", "fraction", "elapsed_s"}`` so far), ``"elapsed_s"``, ``"error"`` (one line
            or None)``}``.
        """
        job = self._job(job_id)
        progress = []
        with contextlib.suppress(OSError):
            with open(os.path.join(job.workdir, "progress.jsonl"), encoding="utf-8") as f:
                for line in f:
                    with contextlib.suppress(ValueError):
                        progress.append(json.loads(line))
        error = None
        if job.cancelled:
            state, error = "cancelled", "job {}: cancelled".format(job.id)
        elif os.path.exists(os.path.join(job.workdir, "result.json")):
            state = "done"
        elif os.path.exists(os.path.join(job.workdir, "error.json")):
            state = "failed"
            with open(os.path.join(job.workdir, "error.json"), encoding="utf-8") as f:
                error = json.load(f)["error"]
        elif job.process.poll() is not None:
            state = "failed"
            error = "job {}: the worker exited with status {} without a result: {}".format(
                job.id, job.process.returncode, " ".join(self._log_tail(job).split())[-300:])
        else:
            state = "running"
        last = progress[-1] if progress else {"stage": None, "fraction": 0.0}
        return {"id": job.id, "function": job.function, "pid": job.process.pid, "state": state, "stage": last["stage"],
                "fraction": 1.0 if state == "done" else float(last["fraction"]), "progress": progress,
                "elapsed_s": time.monotonic() - job.started, "error": error}

    def _log_tail(self, job):
        try:
            with open(job.log, encoding="utf-8", errors="replace") as f:
                return "".join(f.readlines()[-5:])
        except OSError:
            return ""

    def wait(self, job_id, timeout=None, interval=0.1):
        """Block until the job is no longer running (or ``timeout`` s passed); return its status."""
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            status = self.status(job_id)
            if status["state"] != "running" or (deadline is not None and time.monotonic() > deadline):
                return status
            time.sleep(interval)

    def result(self, job_id, forget=True):
        """The function's return value once the job is done.

        Parameters
        ----------
        job_id : str
        forget : bool, optional
            Remove the job (its files and id) after reading the result.

        Raises
        ------
        JobError
            The job is still running, failed (its one-line error) or was cancelled.
        """
        status = self.status(job_id)
        if status["state"] == "running":
            raise JobError("job {}: still running (stage {}, {:.0%})".format(job_id, status["stage"], status["fraction"]))
        if status["state"] != "done":
            if forget:
                self.forget(job_id)
            raise JobError(status["error"])
        job = self._job(job_id)
        job.process.wait()
        value = compas.json_load(os.path.join(job.workdir, "result.json"))
        if forget:
            self.forget(job_id)
        return value

    def cancel(self, job_id, timeout=10.0):
        """Stop the job: terminate its worker and the processes it started (then kill them).

        Returns
        -------
        dict
            Its status (``state`` ``"cancelled"`` unless it had finished already).
        """
        job = self._job(job_id)
        if job.process.poll() is None and not os.path.exists(os.path.join(job.workdir, "result.json")):
            job.cancelled = True
            _stop(job.process, timeout)
        return self.status(job_id)

    def forget(self, job_id):
        """Stop the job if it runs and remove its files."""
        job = self._jobs.get(job_id)
        if job is None:
            return
        if job.process.poll() is None:
            _stop(job.process, 10.0)
        self._jobs.pop(job_id, None)
        shutil.rmtree(job.workdir, ignore_errors=True)

    def jobs(self):
        """Ids of the jobs this manager knows."""
        return list(self._jobs)

    def close(self):
        """Stop and remove every job."""
        for job_id in list(self._jobs):
            self.forget(job_id)


def _stop(process, timeout):
    """Terminate a worker and its process group (POSIX) or tree (Windows); kill after ``timeout``."""
    if os.name == "posix":
        for sig in (signal.SIGTERM, signal.SIGKILL):
            with contextlib.suppress(OSError):
                os.killpg(process.pid, sig)  # the worker leads its own session: its group is the job
            try:
                process.wait(timeout)
                break
            except subprocess.TimeoutExpired:
                continue
        with contextlib.suppress(OSError):
            os.killpg(process.pid, signal.SIGKILL)  # children that outlive the worker
        return
    subprocess.run(["taskkill", "/F", "/T", "/PID", str(process.pid)], capture_output=True,
                   creationflags=getattr(subprocess, "CREATE_NO_WINDOW", 0))
    if process.poll() is None:
        process.kill()
    process.wait(timeout)


_MANAGER = None


def manager():
    """The process-wide :class:`JobManager` (the RPC server's and Grasshopper's in-process one)."""
    global _MANAGER
    if _MANAGER is None:
        _MANAGER = JobManager()
        atexit.register(_MANAGER.close)
    return _MANAGER


# ==============================================================================
# the worker process
# ==============================================================================


def _one_line(error):
    return "{}: {}".format(type(error).__name__, " ".join(str(error).split()))


def _watch_parent(parent):
    """Exit when the process that started this worker is gone (POSIX: an orphan gets a new parent)."""
    while os.getppid() == parent:
        time.sleep(1.0)
    os._exit(1)


def _work(workdir, parent=None):
    if parent and os.name == "posix":
        threading.Thread(target=_watch_parent, args=(parent,), daemon=True).start()
    start = time.monotonic()
    progress = open(os.path.join(workdir, "progress.jsonl"), "a", encoding="utf-8")

    def report(stage, fraction):
        progress.write(json.dumps({"stage": stage, "fraction": float(fraction),
                                   "elapsed_s": time.monotonic() - start}) + "\n")
        progress.flush()

    try:
        request = compas.json_load(os.path.join(workdir, "request.json"))
        from compas_pneuform.interop import rpc  # here, not at the top: rpc imports this module

        function = request["function"]
        kwargs = dict(request.get("kwargs") or {})
        if function in _STAGED:
            kwargs["on_stage"] = report
        else:
            report(function, 0.0)
        value = getattr(rpc, function)(*request.get("args", []), **kwargs)
        if function not in _STAGED:
            report("done", 1.0)
        tmp = os.path.join(workdir, "result.json.tmp")
        compas.json_dump(value, tmp)
        os.replace(tmp, os.path.join(workdir, "result.json"))
    except Exception as error:  # the parent reads one line; the traceback goes to the log
        traceback.print_exc()
        with open(os.path.join(workdir, "error.json.tmp"), "w", encoding="utf-8") as f:
            json.dump({"error": _one_line(error)}, f)
        os.replace(os.path.join(workdir, "error.json.tmp"), os.path.join(workdir, "error.json"))
    finally:
        progress.close()


if __name__ == "__main__":
    _work(sys.argv[1], int(sys.argv[2]) if len(sys.argv) > 2 else None)
