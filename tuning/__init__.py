"""Offline gain tuning (Section III). For now: the modified PSO's coefficient schedules.

The swarm itself (batched cost over the engine, subpopulations, checkpoints) builds on
these; see PAPER-NOTES section 5 for why the printed schedule needs velocity clamping.

This folder is installed as ``smcsim.tuning`` (``package-dir`` in ``pyproject.toml``).
"""

from smcsim.tuning.schedules import c1_schedule, c2_schedule, inertia_schedule, stability_bound

__all__ = ["c1_schedule", "c2_schedule", "inertia_schedule", "stability_bound"]
