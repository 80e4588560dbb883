"""smcsim: a testbed for PID-type sliding mode control (Singh & Padhy).

MuJoCo and analytic plants, a batched closed-loop engine, metrics and scenarios.
"""

from smcsim.controllers import CONTROLLERS, build_controller
from smcsim.engine import simulate
from smcsim.metrics import METRIC_KEYS, compute_metrics
from smcsim.result import SimResult, Status
from smcsim.scenarios import SCENARIOS, load, run

__version__ = "0.1.0"

__all__ = [
    "CONTROLLERS",
    "METRIC_KEYS",
    "SCENARIOS",
    "SimResult",
    "Status",
    "build_controller",
    "compute_metrics",
    "load",
    "run",
    "simulate",
]
