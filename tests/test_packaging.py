"""How users reach the package: the stock ``compas.rpc.Proxy`` (with this package's service and with
compas' default one), the files bundled in the package, and the wheel/CI configuration."""

import os
import socket
import sys

import pytest
from compas.datastructures import Mesh
from compas.rpc import Proxy
from compas.rpc import RPCServerError

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DATA = os.path.join(ROOT, "data")
BARREL_TARGET = os.path.join(DATA, "barrel_vault.json")


def _free_port():
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _scene_dict():
    """A scene-file dict (what a script or Grasshopper sends): the bundled barrel vault."""
    return {"target": BARREL_TARGET, "supports": "boundary",
            "effects": [{"type": "pressure", "pressure": 800.0},
                        {"type": "concrete", "thickness": 0.02, "density": 1600.0}],
            "settings": {"fit": {"maxiter": 40}}}  # few iterations: the transport is tested, not the optimum


# ------------------------------------------------------------------------------
# stock compas.rpc.Proxy
# ------------------------------------------------------------------------------


@pytest.mark.parametrize("autoreload", [False, True])
def test_stock_proxy_starts_this_service(autoreload):
    """``Proxy(..., service="compas_pneuform.rpc_server")`` starts ``python -m SERVICE --port N
    --[no-]autoreload``; the server accepts both flags, fits, and answers a bad scene with one line."""
    port = _free_port()
    with Proxy("compas_pneuform.rpc", python=sys.executable, port=port, service="compas_pneuform.rpc_server",
               autoreload=autoreload, capture_output=False) as proxy:
        assert proxy._implicitely_started_server  # it started our service, it did not find another one
        out = proxy.fit(_scene_dict())
        assert isinstance(out["mesh"], Mesh) and out["mesh"].number_of_vertices() == 315
        report = out["report"]
        assert 0.0 <= report["max_deviation"] < 0.05 * report["span"]
        assert report["span"] == pytest.approx(11.66, abs=0.01)  # plan diagonal of the 10 m x 6 m vault
        with pytest.raises(RPCServerError) as info:
            proxy.fit(dict(_scene_dict(), supports=3.5))
        text = str(info.value).strip()
        assert len(text.splitlines()) == 1 and text.startswith("SceneError:") and "supports" in text
        # the loopback-only service's identity call answers: this is compas_pneuform's server
        assert proxy._server.identify()["service"] == "compas_pneuform"
        assert proxy.ping() == "pong"
    with pytest.raises(OSError):
        socket.create_connection(("127.0.0.1", port), timeout=1.0).close()  # stopped on exit


def test_stock_proxy_with_the_default_compas_service():
    """Without ``service=``, compas' own server imports ``compas_pneuform.rpc``: it fits, and a
    bad scene ends in one readable line (compas' default service sends its whole traceback)."""
    port = _free_port()
    with Proxy("compas_pneuform.rpc", python=sys.executable, port=port, autoreload=False,
               capture_output=False) as proxy:
        assert proxy._implicitely_started_server
        out = proxy.fit(_scene_dict())
        assert isinstance(out["mesh"], Mesh) and out["mesh"].number_of_vertices() == 315
        assert 0.0 <= out["report"]["max_deviation"] < 0.05 * out["report"]["span"]
        with pytest.raises(RPCServerError) as info:
            proxy.fit(dict(_scene_dict(), supports=3.5))
        last = str(info.value).strip().splitlines()[-1]
        assert last.startswith("compas_pneuform.errors.SceneError: ") or last.startswith("SceneError: ")
        assert "supports" in last
        assert proxy.ping() == "pong"
