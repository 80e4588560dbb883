"""smcsim: a testbed for PID-type sliding mode control (Singh & Padhy).

MuJoCo and analytic plants, a batched closed-loop engine, metrics and scenarios. The
top-level folders ``models/``, ``viz/`` and ``tuning/`` of a checkout are installed as
``smcsim.models``, ``smcsim.viz`` and ``smcsim.tuning`` (``pip install -e .`` for a
checkout you edit).
"""

from smcsim.controllers import CONTROLLERS, build_controller
from smcsim.engine import simulate
from smcsim.metrics import METRIC_KEYS, compute_metrics
from smcsim.result import SimResult, Status
from smcsim.scenarios import SCENARIOS, build, load, run, scenario_metrics
from smcsim.spec import SimSpec

__version__ = "0.1.0"


def __getattr__(name: str):
    # the MuJoCo policy adapter loads MuJoCo: imported when first asked for
    if name in ("make_policy", "run_policy"):
        from smcsim import policy

        return getattr(policy, name)
    raise AttributeError(f"module 'smcsim' has no attribute {name!r}")


__all__ = [
    "CONTROLLERS",
    "METRIC_KEYS",
    "SCENARIOS",
    "SimResult",
    "SimSpec",
    "Status",
    "build",
    "build_controller",
    "compute_metrics",
    "load",
    "make_policy",
    "run",
    "run_policy",
    "scenario_metrics",
    "simulate",
]
