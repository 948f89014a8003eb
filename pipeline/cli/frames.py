"""``trunkstab frames``: a recorded trial (TSV/CSV or OpenSim .mot/.sto) analysed frame by
frame, its results per frame and an MCAP of the model states (docs/frames.md).

Exit codes: 0 done; 2 bad arguments or input files; 3 some frame infeasible or its task
unreachable, 4 some frame not converged (every frame is still written).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from pipeline.anatomy.subject import Subject
from pipeline.cli.parser import EXIT_INFEASIBLE, EXIT_NOT_CONVERGED
from pipeline.config import load_params
from pipeline.errors import UsageError
from pipeline.vocabulary import ELECTRODES

__all__ = ["add_parser"]


class _Progress:
    """A one-line progress bar on stderr (a terminal only), redrawn at most 10 times a s."""

    def __init__(self, enabled: bool):
        self.enabled = enabled
        self._last = 0.0

    def __call__(self, done: int, total: int) -> None:
        import time

        now = time.monotonic()
        if not self.enabled or (done < total and now - self._last < 0.1):
            return
        self._last = now
        width = 30
        filled = int(width * done / max(total, 1))
        sys.stderr.write(f"\rframes {done}/{total} [{'#' * filled}{' ' * (width - filled)}] "
                         f"{100 * done / max(total, 1):3.0f} %")
        if done >= total:
            sys.stderr.write("\n")
        sys.stderr.flush()


def _column_maps(path: str | None, params: dict) -> tuple[dict | None, dict | None]:
    fp = params["frames"]
    if path is None:
        return fp["column_map"], fp["emg_column_map"]
    import yaml

    file = Path(path)
    try:
        text = file.read_text(encoding="utf-8")
        data = json.loads(text) if file.suffix == ".json" else yaml.safe_load(text)
    except OSError as exc:
        raise UsageError(f"--column-map: cannot read {file} ({exc.strerror})") from None
    except (json.JSONDecodeError, yaml.YAMLError) as exc:
        raise UsageError(f"--column-map: {file} is not valid YAML/JSON ({type(exc).__name__})"
                         ) from None
    if not isinstance(data, dict) or set(data) - {"frames", "emg"} or not all(
            v is None or isinstance(v, dict) for v in data.values()):
        raise UsageError(f"--column-map: {file} must hold a mapping with 'frames' and/or "
                         "'emg', each {field: column, ...} (docs/frames.md)")
    return data.get("frames"), data.get("emg")


def _print_frames(summary: dict) -> None:
    mode = "dynamic" if summary["dynamic"] else "quasi-static"
    print(f"{summary['source']}: {summary['frames']} frames, {summary['solved']} solved "
          f"({summary['infeasible']} infeasible, {summary['not_converged']} not converged, "
          f"{summary['task_errors']} unreachable); {summary['recruitment']}, {mode}; "
          f"{summary['ms_per_frame']:.1f} ms per frame ({summary['wall_s']:.2f} s)")
    if summary["recruitment"] == "emg-assisted":
        proxies = ", ".join(f"{k} <- {v}" for k, v in summary["electrodes_proxied"].items())
        print("electrodes: measured " + (", ".join(summary["electrodes_measured"]) or "none")
              + "; recruited without EMG: " + (", ".join(summary["electrodes_optimised"])
                                               or "none")
              + (f"; proxies: {proxies}" if proxies else ""))

    def at(value, when, unit):
        return "none" if value is None else f"{value:.1f} {unit} at {when:.3f} s"

    print(f"peak L5-S1 compression {at(summary['peak_l5s1_compression_n'], summary['peak_l5s1_compression_time_s'], 'N')}; "  # noqa: E501
          f"peak L5-S1 extension moment {at(summary['peak_l5s1_extension_moment_nm'], summary['peak_l5s1_extension_moment_time_s'], 'N m')}")  # noqa: E501
    if summary["unsolved"]:
        print("unsolved frames at t = " + ", ".join(f"{t:g}" for t in
                                                     summary["unsolved_times_s"]) + " s")
    if summary["ignored_columns"]:
        print("ignored columns: " + ", ".join(summary["ignored_columns"]))
    for note in summary["notes"]:
        print(f"note: {note}")


def _frames(args) -> int:
    from pipeline.frames import analyze_frames
    from pipeline.io.frames import read_frames, write_frames_tsv

    params = load_params(args.params)
    subject = Subject(sex=args.sex, age_yr=args.age_yr, height_m=args.height_m,
                      mass_kg=args.mass_kg)
    if args.stability_every is not None and args.stability_every < 1:
        raise UsageError(f"--stability-every: {args.stability_every} must be >= 1")
    if args.out is not None and not args.out.endswith((".tsv", ".csv")):
        raise UsageError(f"--out: {args.out} must end in .tsv")
    if args.mcap is not None and not args.mcap.endswith(".mcap"):
        raise UsageError(f"--mcap: {args.mcap} must end in .mcap")
    frame_map, emg_map = _column_maps(args.column_map, params)
    frames = read_frames(args.file, column_map=frame_map, emg_path=args.emg,
                         emg_column_map=emg_map, electrodes=ELECTRODES,
                         where=args.column_map or "params frames.column_map")
    recruitment = args.recruitment or ("emg-assisted" if frames.nemg else None)
    if recruitment is None:
        raise UsageError(f"{args.file}: no nemg_<electrode> columns: give --emg FILE, or "
                         "--recruitment min-cubed-stress")
    trial = analyze_frames(subject=subject, frames=frames, recruitment=recruitment,
                           params=params, dynamic=args.dynamic,
                           stability_every=args.stability_every, q=args.q,
                           q_stiffness=args.q_stiffness,
                           warm_start=False if args.no_warm_start else None,
                           progress=_Progress(sys.stderr.isatty() and not args.json))
    summary = trial.summary()
    if args.out:
        write_frames_tsv(args.out, trial.columns())
        summary["out"] = args.out
    if args.mcap:
        from pipeline.io.frames_log import write_frames_mcap

        write_frames_mcap(args.mcap, trial)
        summary["mcap"] = args.mcap
    if args.json:
        json.dump(summary, sys.stdout, indent=2)
        sys.stdout.write("\n")
    else:
        _print_frames(summary)
        for key, what in (("out", "results"), ("mcap", "MCAP (trunkstab view --mcap)")):
            if key in summary:
                print(f"wrote {what}: {summary[key]}")
    if summary["infeasible"] or summary["task_errors"]:
        return EXIT_INFEASIBLE
    if summary["not_converged"]:
        return EXIT_NOT_CONVERGED
    return 0



def add_parser(subparsers, parser_class=None) -> None:
    """Register ``frames`` on ``subparsers`` (``parser_class`` is only accepted: the
    subparsers' own class is used)."""
    f = subparsers.add_parser("frames", help="a recorded trial frame by frame: loads per frame "
                              "(TSV/CSV or OpenSim .mot/.sto; docs/frames.md)")
    f.add_argument("file", help="frames table (.tsv/.csv) or OpenSim kinematics (.mot/.sto)")
    f.add_argument("--emg", metavar="FILE", help="EMG envelopes (.sto/.tsv/.csv, nEMG), "
                   "interpolated to the frame times")
    f.add_argument("--column-map", metavar="FILE", help="YAML/JSON {frames: {field: column}, "
                   "emg: {...}} (default: params frames.column_map / emg_column_map)")
    f.add_argument("--sex", required=True, choices=["F", "M"])
    f.add_argument("--age-yr", required=True, type=float)
    f.add_argument("--height-m", required=True, type=float)
    f.add_argument("--mass-kg", required=True, type=float)
    f.add_argument("--recruitment", choices=["emg-assisted", "min-cubed-stress"],
                   help="default: emg-assisted when the frames have nEMG")
    f.add_argument("--dynamic", action="store_true", help="add the segments' inertial "
                   "forces and moments (accelerations by smoothed finite differences)")
    f.add_argument("--stability-every", type=int, metavar="N", help="margins and critical q "
                   "every N frames (default: none)")
    f.add_argument("--q", type=float, help="q for the margins (default: params stability.q)")
    f.add_argument("--q-stiffness", type=float, help="q for the trunk stiffness")
    f.add_argument("--out", metavar="FILE.tsv", help="write one result row per frame")
    f.add_argument("--mcap", metavar="FILE.mcap", help="write the frames' model states "
                   "(open with trunkstab view --mcap FILE)")
    f.add_argument("--no-warm-start", action="store_true", help="solve every frame cold")
    f.add_argument("--params", metavar="FILE", help="YAML/JSON parameters over the defaults")
    f.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    f.set_defaults(run=_frames)
