"""Timeline names and display choices shared by the viewer's modules (docs/viewer.md).

The subject recording's two timelines and the display-only choices used by more than one module:
the arrow and muscle-radius scales and the mode amplitude (drawn by :mod:`pipeline.viewer.log`,
stated in the about text of :mod:`pipeline.viewer.text`), the load and force colours, and the 3-D
view's camera and grid (:mod:`pipeline.viewer.blueprint`); the frames and seated-vibration
viewers use some of them too. A choice of one module alone stays in that module.
"""

from __future__ import annotations

__all__ = ["SESSION_TIMELINE", "TASK_TIMELINE", "LOAD_SCALE_M_PER_N", "MUSCLE_MIN_RADIUS_M",
           "MUSCLE_RADIUS_M_PER_N", "MODE_DISPLAY_M", "GRID_SPACING_M", "GRID_Z_M",
           "EYE_TARGET_M", "EYE_POSITION_M", "COMPRESSION_RGB", "SHEAR_RGB", "HAND_LOAD",
           "SILENT", "force_colour"]

SESSION_TIMELINE = "session_time"
TASK_TIMELINE = "task"

LOAD_SCALE_M_PER_N = 5.0e-5  # load arrows: 1 kN is drawn 50 mm long
MUSCLE_MIN_RADIUS_M = 8.0e-4  # a muscle without force is a 0.8 mm line
MUSCLE_RADIUS_M_PER_N = 3.0e-6  # ... and 1 kN adds 3 mm to its radius
MODE_DISPLAY_M = 0.02  # a mode shape is drawn with its largest point displacement 20 mm
GRID_SPACING_M = 0.1  # 3-D view grid: 0.1 m squares, parallel to the sagittal plane
GRID_Z_M = -0.02  # ... just behind it (seen from +z)
EYE_TARGET_M = [0.02, 0.22, 0.0]  # default camera: from the subject's right (+z), x anterior
EYE_POSITION_M = [0.02, 0.22, 0.75]  # to the right of the screen, y up

COMPRESSION_RGB = (200, 40, 40)
SHEAR_RGB = (240, 150, 0)
HAND_LOAD = (40, 120, 220)
SILENT = (150, 150, 150)
_FORCE_STOPS = ((0.0, (60, 110, 210)), (0.5, (250, 200, 40)), (1.0, (215, 25, 25)))


def force_colour(fraction: float) -> tuple[int, int, int]:
    f = min(max(fraction, 0.0), 1.0)
    for (f0, c0), (f1, c1) in zip(_FORCE_STOPS[:-1], _FORCE_STOPS[1:], strict=True):
        if f <= f1:
            w = (f - f0) / (f1 - f0)
            return tuple(int(round(a + w * (b - a))) for a, b in zip(c0, c1, strict=True))
    return _FORCE_STOPS[-1][1]
