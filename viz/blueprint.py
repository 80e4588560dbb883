"""The viewer layout of a recording."""

from __future__ import annotations

import rerun.blueprint as rrb

__all__ = ["blueprint"]


def blueprint(
    scene: str = "state", scene_title: str = "state", *, title: str = "smcsim"
) -> rrb.Blueprint:
    """The layout: the plant, states, control, sliding variable and phase portrait.

    ``scene`` and ``scene_title`` are the plant family's view
    (:class:`smcsim.scenarios.View`): a ``mujoco`` scene is drawn in 3-D, the others in
    2-D."""
    if scene == "mujoco":
        view = rrb.Spatial3DView(origin="/scene", name=scene_title)
    else:
        view = rrb.Spatial2DView(origin="/scene", name=scene_title)
    return rrb.Blueprint(
        rrb.Vertical(
            rrb.Horizontal(
                view,
                rrb.Spatial2DView(origin="/phase", name="phase portrait (e, -e')"),
                rrb.TextLogView(origin="/events", name="events"),
                column_shares=[2, 2, 1],
            ),
            rrb.Horizontal(
                rrb.TimeSeriesView(origin="/states", name="states"),
                rrb.TimeSeriesView(origin="/error", name="error"),
            ),
            rrb.Horizontal(
                rrb.TimeSeriesView(origin="/control", name="control"),
                rrb.TimeSeriesView(origin="/sliding", name="sliding variable"),
            ),
            rrb.Horizontal(
                rrb.TimeSeriesView(origin="/lyapunov", name="Lyapunov V, V'"),
                rrb.TimeSeriesView(origin="/disturbance", name="disturbance"),
            ),
            row_shares=[3, 2, 2, 1],
        ),
        collapse_panels=False,
    )
