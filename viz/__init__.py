"""Rerun traces of smcsim runs: headless ``.rrd`` files, a web viewer, or a live viewer.

Every function takes an explicit :class:`rerun.RecordingStream` (never the global one)
and a :class:`smcsim.SimResult`; finished traces go out with ``send_columns`` on the
``sim_time`` timeline. One function per kind of content; :func:`log_run` composes them.
Entity paths (``LABEL`` is the controller, or ``swingup+pid-smc`` and so on):

===================================  ======================================================
``states/LABEL/output``              the controlled output (theta, level or x1)
``states/LABEL/reference``           its reference
``states/LABEL/cart_position``       cart position (cart-pole), with ``states/track/*``
``error/LABEL/e``, ``error/LABEL/e_dot``  tracking error and its rate
``sliding/LABEL/s``                  sliding variable; ``sliding/LABEL/phi_*`` the layer
``control/LABEL/u``, ``/u_eq``, ``/u_sw``, ``/applied``  control and its parts
``control/limits/*``                 actuator limits
``disturbance/LABEL/d``              disturbance (mean over each control period)
``lyapunov/LABEL/V``, ``/V_dot``     ``V = s^2 / 2`` and ``V' = s s'``
``events/LABEL``                     mode switches as text events
``phase/LABEL/trajectory``, ``/state``, ``/sliding_line``  phase portrait (e, e')
``scene/...``                        3-D cart-pole from the model's geoms, tank or VdP state
===================================  ======================================================

This folder is installed as ``smcsim.viz`` (``package-dir`` in ``pyproject.toml``).
"""

from smcsim.viz.rerun_log import (
    ENTITY_ROOTS,
    blueprint,
    log_controls,
    log_events,
    log_lyapunov,
    log_phase_portrait,
    log_run,
    log_scene,
    log_sliding,
    log_states,
)
from smcsim.viz.sinks import Recording, open_recording

__all__ = [
    "ENTITY_ROOTS",
    "Recording",
    "blueprint",
    "log_controls",
    "log_events",
    "log_lyapunov",
    "log_phase_portrait",
    "log_run",
    "log_scene",
    "log_sliding",
    "log_states",
    "open_recording",
]
