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

Use :func:`compas_pneuform.rpc.start_server` / :func:`compas_pneuform.rpc.start_proxy` rather
than starting it by hand: they pick a free port and check that the server answering is theirs.
"""

import argparse
import json
import os
import threading
import time
import traceback

from compas.data import DataDecoder
from compas.data import DataEncoder
from compas.rpc import Dispatcher
from compas.rpc import Server

__all__ = ["PneuformService", "serve"]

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
