"""``trunkstab c3d-info``: the channels, units, rates and angle points of a C3D file and the
reader's notes (to write a label map; docs/signals.md).

Exit codes: 0 done; 2 bad arguments; 5 a file the C3D reader rejects (one line naming it).
"""

from __future__ import annotations

import json
import sys

from pipeline.cli.parser import EXIT_BAD_RECORDING

__all__ = ["add_parser"]


def _c3d_info(args) -> int:
    from pipeline.io.c3d import C3DError, read_c3d

    try:
        rec = read_c3d(args.file)
    except C3DError as exc:
        print(f"trunkstab c3d-info: error: {exc}", file=sys.stderr)
        return EXIT_BAD_RECORDING
    par = rec.parameters
    angles = set(rec.angle_labels)
    info = {"file": str(rec.path), "processor": par.processor,
            "format": "integer" if par.integer_format else "float",
            "analog_rate_hz": rec.analog_rate_hz, "analog_samples": int(rec.analog.shape[1])
            if rec.analog.size else 0,
            "analog": [{"label": lab, "units": unit} for lab, unit in
                       zip(rec.analog_labels, rec.analog_units, strict=True)],
            "point_rate_hz": rec.point_rate_hz, "point_frames": int(rec.points.shape[1]),
            "point_units": rec.point_units, "points": list(rec.point_labels),
            "point_units_each": list(rec.point_units_each),
            "angles": list(rec.angle_labels), "angle_units": rec.angle_units,
            "notes": list(rec.notes)}
    if args.json:
        json.dump(info, sys.stdout, indent=2)
        sys.stdout.write("\n")
        return 0
    print(f"{info['file']}: {info['format']} format ({info['processor']}); "
          f"{len(info['analog'])} analog channels at {info['analog_rate_hz']:g} Hz "
          f"({info['analog_samples']} samples), {len(info['points'])} points at "
          f"{info['point_rate_hz']:g} Hz ({info['point_frames']} frames, POINT:UNITS "
          f"{info['point_units'] or 'none'})")
    for ch in info["analog"]:
        print(f"  analog {ch['label']:30s} {ch['units'] or '(no units)'}")
    markers = [lab for lab in info["points"] if lab not in angles]
    print("  points: " + (", ".join(markers) or "none"))
    if info["angles"]:
        print(f"  angle points (POINT:ANGLES, POINT:ANGLE_UNITS "
              f"{info['angle_units'] or 'none'}): " + ", ".join(info["angles"]))
    others = [f"{lab} {u or '(no units)'}" for lab, u in
              zip(info["points"], info["point_units_each"], strict=True)
              if lab not in angles and u != info["point_units"]]
    if others:
        print("  points in other units (POINT:FORCES/MOMENTS/POWERS): " + ", ".join(others))
    for note in info["notes"]:
        print(f"  note: {note}")
    return 0



def add_parser(subparsers, parser_class=None) -> None:
    """Register ``c3d-info`` on ``subparsers`` (``parser_class`` is only accepted: the
    subparsers' own class is used)."""
    c = subparsers.add_parser("c3d-info", help="channels, units and rates of a C3D file "
                              "(to write a label map)")
    c.add_argument("file")
    c.add_argument("--json", action="store_true")
    c.set_defaults(run=_c3d_info)
