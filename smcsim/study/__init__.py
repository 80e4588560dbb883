"""Robustness studies: Monte Carlo samples and grids of a true plant the controller does
not know, run through the batched engine here, on local workers or on a Dask cluster.

:class:`Study` defines one (scenario, controllers, ``--vary`` specs, samples, seed);
:func:`run_study` runs it and returns every row; :func:`summarize` gives success rates
with 95 % Wilson intervals, metric quantiles, the worst samples and the per-cell table.
"""

from smcsim.study.core import Study, Task, build_setup, controller_config, run_task
from smcsim.study.runner import Outcome, run_study
from smcsim.study.summary import rank_worst, summarize, wilson
from smcsim.study.vary import Design, Variation, design, parse_variation

__all__ = [
    "Design",
    "Outcome",
    "Study",
    "Task",
    "Variation",
    "build_setup",
    "controller_config",
    "design",
    "parse_variation",
    "rank_worst",
    "run_study",
    "run_task",
    "summarize",
    "wilson",
]
