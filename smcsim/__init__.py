"""smcsim: a testbed for PID-type sliding mode control (Singh & Padhy).

MuJoCo and analytic plants, a batched closed-loop engine, metrics and scenarios.
"""

from pathlib import Path as _Path

# An installed smcsim maps the top-level folders models/, viz/ and tuning/ to
# smcsim.models, smcsim.viz and smcsim.tuning. In a source checkout they sit beside
# smcsim/, so the checkout's root joins the package path (only there: it holds pyproject).
_root = _Path(__file__).resolve().parent.parent
if (_root / "pyproject.toml").is_file() and (_root / "viz" / "__init__.py").is_file():
    __path__.append(str(_root))

from smcsim.controllers import CONTROLLERS, build_controller  # noqa: E402
from smcsim.engine import simulate  # noqa: E402
from smcsim.metrics import METRIC_KEYS, compute_metrics  # noqa: E402
from smcsim.policy import make_policy, run_policy  # noqa: E402
from smcsim.result import SimResult, Status  # noqa: E402
from smcsim.scenarios import SCENARIOS, load, run, scenario_metrics  # noqa: E402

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
    "make_policy",
    "run",
    "run_policy",
    "scenario_metrics",
    "simulate",
]
