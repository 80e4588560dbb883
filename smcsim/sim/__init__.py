"""The simulation core: ``simulate(SimSpec, controller) -> SimResult`` (``engine``), the
spec it runs (``spec``), the laws' compiled form (``fused``), the closed loop itself in
Python or compiled on threads (``loops``), the inputs of a run (``disturbances``,
``references``) and what it is measured by (``metrics``).

The wing's modules are imported by name (``smcsim.sim.engine``); this package imports
nothing, so that importing one module loads only what that module needs.
"""
