"""Named scenarios shared by the CLI, the environments, the tests and the benchmarks.

A scenario is a plant family (:mod:`.cartpole`, :mod:`.tank`, :mod:`.vdp`), a set of
documented parameters with defaults, and a description. :func:`load` validates
overrides (``--set key=value``) before anything runs: an unknown key or a bad value is
a ``ValueError`` that names the key and lists the valid ones or the allowed range.
:func:`build` makes the :class:`~smcsim.sim.spec.SimSpec` and the controller; :func:`run`
simulates; numeric parameters may be given per run as ``(n,)`` arrays (``batch=``), e.g.
a swarm's gains. :func:`scenario_metrics` gives the numbers ``smcsim run`` prints.
"""

from smcsim.scenarios import cartpole, tank, vdp  # noqa: F401  (registers the scenarios)
from smcsim.scenarios.core import (
    FAMILIES,
    SCENARIOS,
    Family,
    Scenario,
    ScenarioConfig,
    Setup,
    View,
    build,
    check_config,
    check_gains_read,
    disturbance_of,
    gains_read,
    load,
    overrides_of,
    register,
    resolve_controller,
    run,
)
from smcsim.scenarios.outcome import (
    check_judged,
    final_window,
    in_final_window,
    scenario_metrics,
    success_note,
)
from smcsim.scenarios.params import Param

__all__ = [
    "FAMILIES",
    "SCENARIOS",
    "Family",
    "Param",
    "Scenario",
    "ScenarioConfig",
    "Setup",
    "View",
    "build",
    "check_config",
    "check_gains_read",
    "check_judged",
    "disturbance_of",
    "final_window",
    "gains_read",
    "in_final_window",
    "load",
    "overrides_of",
    "register",
    "resolve_controller",
    "run",
    "scenario_metrics",
    "success_note",
]
