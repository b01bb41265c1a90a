"""Fixtures shared by the test modules: a real loopback RPC server process and its proxy."""

import sys

import pytest

from compas_pneuform.interop import rpc


@pytest.fixture(scope="module")
def server():
    """A real ``compas_pneuform.rpc_server`` process on this interpreter, one per test module."""
    with rpc.start_server(python=sys.executable) as running:
        yield running


@pytest.fixture(scope="module")
def proxy(server):
    return server.proxy()
