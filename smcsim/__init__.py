"""smcsim: a testbed for PID-type sliding mode control (Singh & Padhy).

MuJoCo and analytic plants, a batched closed-loop engine, metrics and scenarios. The
top-level folders ``models/``, ``viz/`` and ``tuning/`` of a checkout are installed as
``smcsim.models``, ``smcsim.viz`` and ``smcsim.tuning`` (``pip install -e .`` for a
checkout you edit).
"""

import importlib

__version__ = "0.1.0"

# Public names and the modules that define them, imported when first asked for: the
# command line starts (and answers Ctrl-C) before numpy, numba or MuJoCo load, and the
# policy adapter alone loads MuJoCo.
_EXPORTS = {
    "CONTROLLERS": "smcsim.control.controllers",
    "build_controller": "smcsim.control.controllers",
    "simulate": "smcsim.sim.engine",
    "METRIC_KEYS": "smcsim.sim.metrics",
    "compute_metrics": "smcsim.sim.metrics",
    "SimResult": "smcsim.result",
    "Status": "smcsim.result",
    "SCENARIOS": "smcsim.scenarios",
    "build": "smcsim.scenarios",
    "load": "smcsim.scenarios",
    "run": "smcsim.scenarios",
    "scenario_metrics": "smcsim.scenarios",
    "SimSpec": "smcsim.sim.spec",
    "make_policy": "smcsim.adapters.policy",
    "run_policy": "smcsim.adapters.policy",
}


def __getattr__(name: str):
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'smcsim' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *_EXPORTS})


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
