"""The subject recording's default blueprint: the layout of its views (docs/viewer.md,
"Default blueprint").
"""

from __future__ import annotations

import rerun as rr
import rerun.blueprint as rrb

from pipeline.viewer.read import SubjectLog
from pipeline.viewer.style import (
    EYE_POSITION_M,
    EYE_TARGET_M,
    GRID_SPACING_M,
    GRID_Z_M,
    SESSION_TIMELINE,
)

__all__ = ["default_blueprint"]


def default_blueprint(log: SubjectLog) -> rrb.Blueprint:
    """3-D view and results on the left; the EMG (nEMG, raw + envelope per channel) and the
    IMU inclinations in tabs on the right; the time panel on ``session_time``."""
    chans = [rr.escape_entity_path_part(c) for c in log.emg_channels]
    spatial = rrb.Spatial3DView(
        name="trunk (sagittal model)", origin="/",
        contents=["/spine/**", "/muscles/**", "/loads/**", "/modes/**"],
        eye_controls=rrb.EyeControls3D(kind=rrb.Eye3DKind.Orbital, position=EYE_POSITION_M,
                                       look_target=EYE_TARGET_M, eye_up=[0.0, 1.0, 0.0]),
        line_grid=rrb.LineGrid3D(visible=True, spacing=GRID_SPACING_M,
                                 plane=rr.components.Plane3D(normal=[0.0, 0.0, 1.0],
                                                             distance=GRID_Z_M)))
    texts = rrb.Tabs(rrb.TextDocumentView(name="results", origin="/results/summary"),
                     rrb.TextDocumentView(name="about", origin="/results/about"),
                     rrb.TextLogView(name="trials", origin="/trials"))
    nemg = rrb.TimeSeriesView(name="nEMG (fraction of MVC)", origin="/emg",
                              contents=[f"/emg/{c}/nemg" for c in chans],
                              plot_legend=rrb.PlotLegend(visible=False))
    per_channel = rrb.Grid(*[rrb.TimeSeriesView(name=f"{c} (uV)", origin=f"/emg/{c}",
                                                contents=[f"/emg/{c}/raw_uv",
                                                          f"/emg/{c}/envelope_uv"])
                             for c in chans], name="raw + envelope (uV)")
    imu = rrb.TimeSeriesView(name="IMU inclination (deg)", origin="/imu")
    return rrb.Blueprint(
        rrb.Horizontal(rrb.Vertical(spatial, texts, row_shares=[3, 2]),
                       rrb.Tabs(nemg, per_channel, imu), column_shares=[3, 2]),
        rrb.TimePanel(timeline=SESSION_TIMELINE, state="collapsed"),
        rrb.BlueprintPanel(state="collapsed"), rrb.SelectionPanel(state="collapsed"))
