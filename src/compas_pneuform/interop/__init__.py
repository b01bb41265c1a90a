"""CAD interoperability: the RPC functions, their server, jobs, and the Grasshopper glue.

* :mod:`compas_pneuform.interop.rpc` -- the functions a Rhino/Grasshopper client calls through
  ``compas.rpc.Proxy`` (also importable as ``compas_pneuform.rpc``);
* :mod:`compas_pneuform.interop.server` -- the loopback-only XML-RPC server
  (``python -m compas_pneuform.rpc_server``);
* :mod:`compas_pneuform.interop.jobs` -- long calls as background jobs (start, progress, result,
  cancel);
* :mod:`compas_pneuform.interop.ghpython` -- the Grasshopper components' glue
  (also importable as ``compas_pneuform.ghpython``);
* :mod:`compas_pneuform.interop.background` -- a component's long call as a job it polls;
* ``components/`` -- the Grasshopper component sources (input of the componentizer).

Nothing is imported here, so Rhino's own Python can import the Rhino-side modules without numpy.
"""
