"""Long calls from Grasshopper without a frozen canvas: a component runs its call as a job.

The component starts the job (:mod:`compas_pneuform.interop.jobs`, in-process or through the RPC
server, the backend :mod:`compas_pneuform.interop.ghpython` picks for every call), shows its stage
and fraction in its message and asks Grasshopper to solve it again in :data:`POLL_MS` ms
(``GH_Document.ScheduleSolution``, as a background worker does) until the result is there; its
``cancel`` input stops the job's worker process. Headless (no Grasshopper document to schedule
on) the job is waited for. Like ``ghpython``, importable without numpy, scipy or the compiled FEM.
"""

import contextlib
import os
import time

import compas

from compas_pneuform.interop import ghpython

__all__ = ["POLL_MS", "JOB_KEY", "run_job"]

#: Milliseconds between two solutions of a component whose job runs.
POLL_MS = 500

#: Key prefix of a component's job (or finished result) in the sticky dict, + its InstanceGuid.
JOB_KEY = "compas_pneuform.job."

#: Where jobs and their server are kept when there is no Grasshopper sticky dict.
_STORE = {}


class _RemoteJobs:
    """The job calls of the RPC server, with the names of :class:`~compas_pneuform.interop.jobs.JobManager`."""

    def __init__(self, proxy):
        self.proxy = proxy

    def start(self, name, *args, **kwargs):
        return self.proxy.job_start(name, *args, **kwargs)

    def status(self, job):
        return self.proxy.job_status(job)

    def result(self, job):
        return self.proxy.job_result(job)

    def cancel(self, job):
        return self.proxy.job_cancel(job)


def _job_backend(python, store):
    backend = os.environ.get("PNEUFORM_BACKEND", "auto")
    if backend == "local" or (backend == "auto" and ghpython.local_available()):
        from compas_pneuform.interop import jobs

        return jobs.manager()
    return _RemoteJobs(ghpython.server(python=python, store=store).proxy())


def _document(ghenv):
    try:
        return ghenv.Component.OnPingDocument()
    except Exception:  # headless, or a stand-in component
        return None


def _schedule(document, component):
    def expire(doc):
        component.ExpireSolution(False)

    try:
        from Grasshopper.Kernel import GH_Document

        callback = GH_Document.GH_ScheduleDelegate(expire)
    except ImportError:
        callback = expire
    document.ScheduleSolution(POLL_MS, callback)


def run_job(ghenv, name, *args, cancel=False, python=None, store=None, **kwargs):
    """Run ``compas_pneuform.rpc.<name>`` as a job for this component, one solution at a time.

    Each solution of the component calls this once: the first starts the job; while it runs the
    component's message shows the stage and fraction, a new solution is scheduled in
    :data:`POLL_MS` ms and None is returned; once it is done its result is returned (and kept: the
    same inputs give it again without recomputing). New inputs cancel a running job and start
    another. ``cancel`` stops the job. Headless (no document) the job is waited for.

    Parameters
    ----------
    ghenv : object
        The component's ``ghenv``.
    name : str
        One of :data:`compas_pneuform.interop.jobs.JOBS`.
    cancel : bool, optional
        Stop the running job (its worker process is terminated).
    python : str, optional
        Interpreter for the RPC server when this Python cannot compute (see :func:`server`).
    store : dict, optional
        Where the job is kept between solutions (default: Grasshopper's sticky dict).

    Returns
    -------
    object or None
        What ``rpc.<name>`` returns, or None while the job runs or after a cancel.
    """
    store = ghpython.sticky() if store is None else store
    store = _STORE if store is None else store
    component = ghenv.Component
    key = JOB_KEY + str(getattr(component, "InstanceGuid", id(component)))
    fingerprint = compas.json_dumps([name, list(args), kwargs])
    entry = store.get(key)
    backend = _job_backend(python, store)
    if entry is not None and entry.get("job") and (cancel or entry["fingerprint"] != fingerprint):
        backend.cancel(entry["job"])
        with contextlib.suppress(Exception):  # reading a cancelled job's result forgets it (its files)
            backend.result(entry["job"])
        store.pop(key, None)
        entry = None
    if cancel:
        store.pop(key, None)
        component.Message = "cancelled"
        return None
    if entry is not None and "result" in entry and entry["fingerprint"] == fingerprint:
        return entry["result"]
    if entry is None or not entry.get("job"):
        entry = {"job": backend.start(name, *args, **kwargs), "fingerprint": fingerprint}
        store[key] = entry
    document = _document(ghenv)
    status = backend.status(entry["job"])
    while document is None and status["state"] == "running":  # headless: no canvas to keep responsive
        time.sleep(0.1)
        status = backend.status(entry["job"])
    if status["state"] == "running":
        component.Message = "{} {:.0%}".format(status["stage"] or name, status["fraction"])
        _schedule(document, component)
        return None
    store.pop(key, None)
    result = backend.result(entry["job"])  # a failed job raises its one-line error
    if document is not None:  # kept for the next solutions of this component
        store[key] = {"fingerprint": fingerprint, "result": result}
    component.Message = ""
    return result
