"""Old import path of :mod:`compas_pneuform.interop.rpc` (kept: ``compas.rpc.Proxy`` and existing scripts name it).

``import compas_pneuform.rpc`` gives the very module object ``compas_pneuform.interop.rpc``.
"""

import sys

from compas_pneuform.interop import rpc as _module

sys.modules[__name__] = _module
