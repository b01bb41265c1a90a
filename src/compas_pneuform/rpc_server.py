"""Old import path of :mod:`compas_pneuform.interop.server`, and the service module that
``compas.rpc.Proxy(..., service="compas_pneuform.rpc_server")`` starts as
``python -m compas_pneuform.rpc_server --port N --no-autoreload``.
"""

import sys

from compas_pneuform.interop import server as _module

if __name__ == "__main__":
    _module.main()
else:
    sys.modules[__name__] = _module
