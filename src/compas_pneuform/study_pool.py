"""The local process pool of a study: every run in its own spawned process, bounded in time.

A run that raises, crashes or outlives its time limit becomes a row with its ``error`` filled the
moment it ends; the other runs go on. The limit of each run (``timeout``, s) is either given or,
by default, :data:`TIMEOUT_FACTOR` times the wall time of the baseline (task 0, started first),
at least :data:`MIN_TIMEOUT` seconds; until the baseline has finished no run is stopped.
"""

import multiprocessing
import queue
import time
import traceback

__all__ = ["TIMEOUT_FACTOR", "MIN_TIMEOUT", "run_local", "error_line"]

#: Default time limit of a run: this many times the baseline's wall time ...
TIMEOUT_FACTOR = 10.0
#: ... and never less than this (s).
MIN_TIMEOUT = 60.0


def error_line(error):
    """An exception as one line: ``Type: message``."""
    return "{}: {}".format(type(error).__name__, " ".join(str(error).split()) or type(error).__name__)


def _worker(function, task, out):
    try:
        out.put(("row", function(task)))
    except BaseException as e:  # the parent turns it into a row with the error
        out.put(("error", error_line(e), traceback.format_exc(limit=3)))


def run_local(function, tasks, *, workers, timeout, failed_row, done, poll=0.05):
    """Run ``function(task)`` for every task in at most ``workers`` processes at a time.

    Parameters
    ----------
    function : callable
        Picklable (module level), ``task -> row``.
    tasks : list of dict
    workers : int
    timeout : float or None
        Time limit of each run (s); None: the default from the baseline (see the module).
    failed_row : callable
        ``failed_row(task, error, time_s) -> row`` for a run that failed or timed out.
    done : callable
        ``done(index, row)`` as each run ends (in the order they end).
    """
    ctx = multiprocessing.get_context("spawn")
    pending = list(range(len(tasks)))
    running = {}  # index -> (process, queue, start)
    limit = timeout
    while pending or running:
        while pending and len(running) < max(1, int(workers)):
            i = pending.pop(0)
            q = ctx.Queue()
            p = ctx.Process(target=_worker, args=(function, tasks[i], q), daemon=True)
            p.start()
            running[i] = (p, q, time.perf_counter())
        for i in list(running):
            p, q, start = running[i]
            elapsed = time.perf_counter() - start
            try:
                message = q.get_nowait()
            except queue.Empty:
                message = None
            if message is None and not p.is_alive():
                try:  # the last message may arrive just after the process ended
                    message = q.get(timeout=1.0)
                except queue.Empty:
                    message = ("error", "the run's process ended without a result (exit code {})".format(p.exitcode), "")
            if message is None and limit is not None and elapsed > limit:
                p.kill()
                message = ("error", "timeout: stopped after {:.0f} s (--run-timeout {:.0f} s)".format(elapsed, limit), "")
            if message is None:
                continue
            p.join(timeout=5.0)
            del running[i]
            row = message[1] if message[0] == "row" else failed_row(tasks[i], message[1], elapsed)
            if i == 0 and timeout is None:
                limit = max(MIN_TIMEOUT, TIMEOUT_FACTOR * elapsed)
            done(i, row)
        time.sleep(poll)
