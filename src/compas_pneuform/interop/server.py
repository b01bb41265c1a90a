"""A loopback-only XML-RPC server for :mod:`compas_pneuform.rpc`.

Run it with the interpreter of the environment that holds compas_pneuform::

    python -m compas_pneuform.rpc_server --port 50123

or let ``compas.rpc.Proxy("compas_pneuform.rpc", python=..., service="compas_pneuform.rpc_server")``
start it: the proxy runs ``python -m compas_pneuform.rpc_server --port N --autoreload`` (or
``--no-autoreload``), which this module accepts (modules are never reloaded either way).

It speaks the protocol of :class:`compas.rpc.Proxy` (``ping``, ``remote_shutdown`` and
``compas_pneuform.rpc.<function>`` calls with a JSON-encoded ``{"args", "kwargs"}`` string),
but unlike ``compas.rpc.services.default`` it

* binds ``127.0.0.1`` only (never ``0.0.0.0``),
* serves only the functions listed in ``compas_pneuform.rpc.SERVED`` (called as
  ``compas_pneuform.rpc.<name>`` or ``compas_pneuform.interop.rpc.<name>``),
* never reloads modules (no file watchers) and logs no requests (nothing to fill a pipe),
* returns a :class:`~compas_pneuform.errors.PneuformError` as one line ``"SceneError: ..."``
  and any other failure as its traceback, and keeps serving either way.

Use :func:`start_server` / :func:`start_proxy` (also importable from :mod:`compas_pneuform.rpc`) rather
than starting it by hand: they pick a free port and check that the server answering is theirs.
"""

import argparse
import contextlib
import json
import os
import shutil
import socket
import subprocess
import sys
import tempfile
import threading
import time
import traceback
import uuid
from xmlrpc.client import ServerProxy
from xmlrpc.client import Transport

from compas.data import DataDecoder
from compas.data import DataEncoder
from compas.rpc import Dispatcher
from compas.rpc import Proxy
from compas.rpc import RPCServerError
from compas.rpc import Server

__all__ = ["PneuformService", "serve", "ServerProcess", "BoundProxy", "start_server", "start_proxy"]

HOST = "127.0.0.1"
MODULE = "compas_pneuform.rpc"
#: Module names a client may call the served functions under (the old path and the new one).
MODULES = (MODULE, "compas_pneuform.interop.rpc")
#: Port of ``compas.rpc.Proxy`` and ``compas.rpc.services.default`` when none is given.
DEFAULT_PORT = 1753


class PneuformService(Dispatcher):
    """Dispatch ``compas_pneuform.rpc.<name>`` calls; refuse everything else.

    Parameters
    ----------
    token : str
        Returned by :meth:`identify` so a client can tell this server from any other one
        listening on the same port.
    """

    def __init__(self, token=""):
        super().__init__()
        self.token = token

    def identify(self):
        """Return ``{"service": "compas_pneuform", "token", "pid", "version"}``."""
        from compas_pneuform import __version__

        return {"service": "compas_pneuform", "token": self.token, "pid": os.getpid(), "version": __version__}

    def _dispatch(self, name, args):
        if name == "identify":
            return self.identify()
        odict = {"data": None, "error": None, "profile": None}
        module, _, function = name.rpartition(".")
        try:
            from compas_pneuform.interop import rpc

            if module not in MODULES or function not in rpc.SERVED:
                raise LookupError("{!r} is not a function of {} (available: {})".format(
                    name, MODULE, ", ".join(rpc.SERVED)))
            idict = _decode(args[0])
            odict["data"] = getattr(rpc, function)(*idict.get("args", ()), **idict.get("kwargs", {}))
            return json.dumps(odict, cls=DataEncoder)
        except Exception as error:  # the server must answer and keep serving whatever happens
            odict["data"] = None
            odict["error"] = _describe(error)
        return json.dumps(odict, cls=DataEncoder)


def _decode(text):
    """The request's ``{"args", "kwargs"}``; COMPAS data that does not decode is an InputError."""
    from compas_pneuform.errors import InputError

    try:
        return json.loads(text, cls=DataDecoder)
    except json.JSONDecodeError:
        raise
    except Exception as error:  # e.g. a {"dtype": ...} object whose data compas cannot rebuild
        raise InputError("request: the arguments are not valid COMPAS JSON data ({}: {})".format(
            type(error).__name__, " ".join(str(error).split()))) from None


def _describe(error):
    """One line ``"ErrorType: message"``; the traceback follows for unexpected errors."""
    from compas_pneuform.errors import PneuformError

    line = "{}: {}".format(type(error).__name__, error)
    from compas_pneuform.interop.jobs import JobError

    if isinstance(error, (PneuformError, JobError)) or type(error) is LookupError:
        return line
    return line + "\n" + traceback.format_exc()


def serve(port, *, token="", parent=None):
    """Serve :mod:`compas_pneuform.rpc` on ``127.0.0.1:port`` until ``remote_shutdown``.

    Parameters
    ----------
    port : int
        TCP port on the loopback interface.
    token : str, optional
        Identity returned by the ``identify`` call.
    parent : int, optional
        Process id of the client that started the server: the server shuts down when that
        process is gone (checked every second; POSIX, where an orphan gets a new parent).
    """
    server = Server((HOST, int(port)), logRequests=False)
    server.register_instance(PneuformService(token))
    if parent and os.name == "posix":
        threading.Thread(target=_watch_parent, args=(server, int(parent)), daemon=True).start()
    try:
        server.serve_forever()
    finally:
        server.server_close()


def _watch_parent(server, parent):
    while os.getppid() == parent:
        time.sleep(1.0)
    server.shutdown()


# ==============================================================================
# starting the server (client side: process management)
# ==============================================================================


def _free_port():
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind((HOST, 0))
        return s.getsockname()[1]


def _answers(port, timeout=0.2):
    """True if something accepts TCP connections on 127.0.0.1:port."""
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.settimeout(timeout)
        return s.connect_ex((HOST, port)) == 0


class _TimeoutTransport(Transport):
    def __init__(self, timeout):
        super().__init__()
        self._timeout = timeout

    def make_connection(self, host):
        connection = super().make_connection(host)
        connection.timeout = self._timeout
        return connection


class ServerProcess:
    """A compas_pneuform RPC server in its own process, on the loopback interface only.

    This avoids the known traps of ``compas.rpc.Proxy`` starting its own server:

    * the interpreter is explicit (``python``, default :data:`sys.executable`), never whatever
      ``python`` is first on PATH;
    * no autoreload (no file watchers to leak);
    * the server's output goes to a log file, not to a pipe nobody drains (no deadlock);
    * it binds ``127.0.0.1`` only, on a free port chosen here; a port that already answers is
      refused, and the server that answers must return this process's random token, so an
      unrelated server is never silently reused;
    * the server exits by itself when this (client) process dies (POSIX), so a crashed Rhino
      leaves no server behind.

    Parameters
    ----------
    python : str, optional
        Interpreter of the environment that holds compas_pneuform. In Rhino, pass the path of
        that environment's ``python`` (``python.exe`` on Windows).
    port : int, optional
        Port on 127.0.0.1; default a free one.
    timeout : float, optional
        Seconds to wait for the server to answer.
    cwd : str, optional
        Working directory of the server (relative scene paths resolve against it).

    Attributes
    ----------
    port : int
    url : str
    pid : int
    log : str
        Path of the server's log file (stdout and stderr).

    Examples
    --------
    >>> with ServerProcess() as server:  # doctest: +SKIP
    ...     proxy = server.proxy()
    ...     proxy.ping()
    'pong'
    """

    def __init__(self, *, python=None, port=None, timeout=60.0, cwd=None):
        python = python or sys.executable
        self.python = python if os.path.isabs(python) else shutil.which(python)
        if not self.python or not os.path.isfile(self.python):
            raise RPCServerError("no Python interpreter at {!r}: pass python= the interpreter of the "
                                 "environment where compas_pneuform is installed".format(python))
        if port is not None and _answers(port):
            raise RPCServerError("port {} on {} is already in use by another process; not reusing it "
                                 "(leave port=None to pick a free one)".format(port, HOST))
        self.token = uuid.uuid4().hex
        for attempt in range(1 if port is not None else 3):
            self.port = port or _free_port()
            self.url = "http://{}:{}".format(HOST, self.port)
            self._start(cwd)
            try:
                self._wait(timeout)
                return
            except RPCServerError:
                self.stop()
                # a free port may be taken between choosing it and binding it: choose again
                if port is not None or attempt == 2 or not _answers(self.port):
                    raise

    def _start(self, cwd):
        fd, self.log = tempfile.mkstemp(prefix="pneuform-rpc-", suffix=".log")
        args = [self.python, "-m", "compas_pneuform.rpc_server", "--port", str(self.port), "--token", self.token,
                "--parent", str(os.getpid())]
        env = dict(os.environ, PYTHONUNBUFFERED="1")
        flags = getattr(subprocess, "CREATE_NO_WINDOW", 0)  # Windows: no console window from Rhino
        with os.fdopen(fd, "wb") as logfile:
            self._process = subprocess.Popen(args, stdin=subprocess.DEVNULL, stdout=logfile, stderr=subprocess.STDOUT,
                                             env=env, cwd=cwd, creationflags=flags)
        self.pid = self._process.pid

    def _client(self, timeout=5.0):
        """A bare XML-RPC client for the control calls (identify, shutdown), with a timeout."""
        return ServerProxy(self.url, transport=_TimeoutTransport(timeout))

    def _wait(self, timeout):
        deadline = time.monotonic() + timeout
        while True:
            if self._process.poll() is not None:
                raise RPCServerError("the RPC server exited with status {} before answering:\n{}".format(
                    self._process.returncode, self._log_tail()))
            if _answers(self.port):
                try:
                    info = self._client().identify()
                except Exception:
                    info = None
                if isinstance(info, dict) and info.get("token") == self.token:
                    return
                if info is not None:
                    raise RPCServerError("another server answers on port {}; not using it".format(self.port))
            if time.monotonic() > deadline:
                raise RPCServerError("the RPC server did not answer within {} s:\n{}".format(timeout, self._log_tail()))
            time.sleep(0.05)

    def _log_tail(self, lines=20):
        try:
            with open(self.log, encoding="utf-8", errors="replace") as f:
                return "".join(f.readlines()[-lines:])
        except OSError:
            return ""

    def alive(self):
        """True while the server process runs and answers with its token."""
        if self._process.poll() is not None:
            return False
        try:
            return self._client().identify().get("token") == self.token
        except Exception:
            return False

    def proxy(self, package="compas_pneuform.rpc"):
        """A :class:`compas.rpc.Proxy` bound to this server (it never starts or stops a server).

        Parameters
        ----------
        package : str, optional
            Module whose functions the proxy calls.

        Returns
        -------
        compas.rpc.Proxy
        """
        return BoundProxy(package=package, python=self.python, url="http://" + HOST, port=self.port,
                           autoreload=False, capture_output=False)

    def stop(self, timeout=10.0):
        """Shut the server down (remote shutdown, then terminate, then kill) and remove its log."""
        if self._process.poll() is None:
            try:
                self._client(timeout=2.0).remote_shutdown()  # a busy server is terminated instead
                self._process.wait(timeout)
            except Exception:
                self._process.terminate()
                try:
                    self._process.wait(timeout)
                except subprocess.TimeoutExpired:
                    self._process.kill()
                    self._process.wait(timeout)
        with contextlib.suppress(OSError):
            os.remove(self.log)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.stop()


class BoundProxy(Proxy):
    """A :class:`compas.rpc.Proxy` for an already running server: it never starts, reuses by
    accident, or stops a server (the :class:`ServerProcess` owns the server's lifetime)."""

    def _try_reconnect(self):
        return ServerProxy(self.address)

    def start_server(self):
        raise RPCServerError("BoundProxy does not start servers; use compas_pneuform.rpc.start_server")

    def stop_server(self):
        pass

    def __exit__(self, *args):
        pass


def start_server(*, python=None, port=None, timeout=60.0, cwd=None):
    """Start a loopback-only compas_pneuform RPC server process; see :class:`ServerProcess`.

    Returns
    -------
    ServerProcess
        Call ``.proxy()`` for a client and ``.stop()`` (or use it in ``with``) when done.
    """
    return ServerProcess(python=python, port=port, timeout=timeout, cwd=cwd)


@contextlib.contextmanager
def start_proxy(*, python=None, port=None, timeout=60.0, cwd=None):
    """Context manager: start a server, yield a ``compas.rpc.Proxy`` for it, stop it on exit.

    Parameters
    ----------
    python : str, optional
        Interpreter of the environment with compas_pneuform (default :data:`sys.executable`).
    port : int, optional
        Port on 127.0.0.1 (default: a free one; a busy port is refused).
    timeout : float, optional
        Seconds to wait for the server.
    cwd : str, optional
        Working directory of the server.

    Examples
    --------
    >>> from compas_pneuform.rpc import start_proxy
    >>> with start_proxy() as pneuform:  # doctest: +SKIP
    ...     result = pneuform.fit("data/barrel.scene.json")
    ...     result["report"]["max_deviation"]
    """
    with ServerProcess(python=python, port=port, timeout=timeout, cwd=cwd) as server:
        yield server.proxy()


def main(argv=None):
    parser = argparse.ArgumentParser(prog="python -m compas_pneuform.rpc_server", description=__doc__.splitlines()[0])
    parser.add_argument("--port", "-p", type=int, default=DEFAULT_PORT,
                        help="TCP port on 127.0.0.1 (default {}, as compas.rpc)".format(DEFAULT_PORT))
    # compas.rpc.Proxy always passes one of these; this server never reloads modules, so both are
    # accepted and neither starts a file watcher.
    parser.add_argument("--autoreload", dest="autoreload", action="store_true",
                        help="accepted for compas.rpc.Proxy; modules are not reloaded")
    parser.add_argument("--no-autoreload", dest="autoreload", action="store_false",
                        help="accepted for compas.rpc.Proxy (the behaviour either way)")
    parser.add_argument("--token", default="", help="identity string returned by `identify`")
    parser.add_argument("--parent", type=int, help="exit when the process with this id is gone (POSIX)")
    args = parser.parse_args(argv)
    serve(args.port, token=args.token, parent=args.parent)


if __name__ == "__main__":
    main()
