"""Old import path of :mod:`compas_pneuform.interop.ghpython` (kept: ``compas.rpc.Proxy`` and existing scripts name it).

``import compas_pneuform.ghpython`` gives the very module object ``compas_pneuform.interop.ghpython``.
"""

import sys

from compas_pneuform.interop import ghpython as _module

sys.modules[__name__] = _module
