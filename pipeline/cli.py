"""``trunkstab`` command line (also ``python -m pipeline``).

Exit codes: 0 done; 2 bad arguments or input files (one line on stderr naming the argument or
the file); 3 infeasible task (the recruitment cannot balance every level within the bounds; the
JSON still reports the residuals); 4 not converged within the iteration limit; 5 recordings that
cannot be ingested (one line naming the file and the channel). ``trunkstab frames`` exits 3 or
4 when some frame is infeasible or not converged (every frame is still written).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from pipeline.analysis import AnalysisError, analyze_task
from pipeline.anatomy.subject import Subject, SubjectError
from pipeline.cli_parser import OneLineParser
from pipeline.config import ConfigError, load_params
from pipeline.errors import UsageError
from pipeline.io.frames import FramesError
from pipeline.io.osim import OsimError
from pipeline.vocabulary import ELECTRODES, POSTURES

__all__ = ["main"]

EXIT_INFEASIBLE = 3
EXIT_NOT_CONVERGED = 4
EXIT_BAD_RECORDING = 5

_FIELD_TO_ARG = {
    "sex": "--sex", "age_yr": "--age-yr", "height_m": "--height-m", "mass_kg": "--mass-kg",
    "task": "--task", "load_pct": "--load-pct", "load_kg": "--load-kg",
    "hand_lever_m": "--hand-lever-m", "hand_height_m": "--hand-height-m",
    "hand_lever_m, hand_height_m": "--hand-lever-m, --hand-height-m",
    "load_pct, load_kg": "--load-pct, --load-kg",
    "t11_deg": "--t11-deg", "s1_deg": "--s1-deg",
    "nemg": "--nemg", "recruitment": "--recruitment", "q": "--q",
    "q_stiffness": "--q-stiffness",
}


_Parser = OneLineParser


def _argument_message(exc: Exception) -> str:
    text = str(exc)
    field, _, rest = text.partition(":")
    if field in _FIELD_TO_ARG:
        return f"{_FIELD_TO_ARG[field]}:{rest}"
    return text


def _read_nemg(path: str) -> dict:
    file = Path(path)
    try:
        data = json.loads(file.read_text(encoding="utf-8"))
    except OSError as exc:
        raise UsageError(f"--nemg: cannot read {file} ({exc.strerror})") from None
    except json.JSONDecodeError as exc:
        raise UsageError(f"--nemg: {file} is not valid JSON ({exc.msg} at line {exc.lineno})") \
            from None
    if not isinstance(data, dict):
        raise UsageError(f"--nemg: {file} must hold a JSON object keyed by electrode "
                         f"({', '.join(ELECTRODES)})")
    return data


def _print_stability(result: dict) -> None:
    if result["stable"] is None:
        print("stability: not analysed (infeasible equilibrium)")
        return
    ts = result["trunk_stiffness_nm_per_rad"]
    fmt = lambda x: "none" if x is None else f"{x:.1f}"  # noqa: E731
    print(f"stability at q = {result['q']:g}: {'stable' if result['stable'] else 'UNSTABLE'}; "
          f"margins hand {fmt(result['sm_hand_n'])} N, T1 {fmt(result['sm_t1_n'])} N; "
          f"critical q {fmt(result['critical_q'])}; lowest frequencies "
          + ", ".join(f"{f:.2f}" for f in result["natural_frequencies_hz"][:3]) + " Hz")
    print(f"trunk stiffness (q = {ts['q']:g}): first {ts['first']:.1f}, second "
          f"{ts['second']:.1f}, total {ts['total']:.1f} N m/rad")


def _print_summary(result: dict) -> None:
    print(f"task {result['task']} {result['load_kg']:.1f} kg ({result['load_pct']:.3g} % BW) at "
          f"{result['load_lever_m']:.3f} m forward, {result['load_height_m']:.3f} m up from "
          f"L5-S1, {result['recruitment']}: "
          f"{'converged' if result['converged'] else 'NOT converged'}, "
          f"{'feasible' if result['feasible'] else 'INFEASIBLE'}, "
          f"{result['iterations']} iterations, solver {result['solver_status']}")
    if result["rhythm_prior_at_bound"]:
        print("note: the rhythm departure is at its bound at "
              + ", ".join(result["rhythm_prior_at_bound"])
              + " (the EMG pattern, the kinematics and the model disagree; see docs/model.md)")
    if result["arm_overreach_m"] > 0.0:
        print(f"arms stretched: the grip is {result['arm_overreach_m']:.3f} m beyond their reach")
    print(f"{'level':7s} {'compr N':>9s} {'IDP MPa':>8s} {'shear N':>9s} {'ext Nm':>8s} "
          f"{'musc Nm':>8s} {'pass Nm':>8s} {'resid Nm':>10s} {'corr deg':>8s}")
    for lv in result["levels"]:
        print(f"{lv['name']:7s} {lv['compression_n']:9.1f} {lv['disc_pressure_mpa']:8.2f} "
              f"{lv['shear_n']:9.1f} "
              f"{lv['external_moment_nm']:8.2f} {lv['muscle_moment_nm']:8.2f} "
              f"{lv['passive_moment_nm']:8.2f} {lv['residual_nm']:10.2e} "
              f"{lv['rhythm_correction_deg']:8.2f}")
    gains = result["electrode_gains"]
    if gains:
        print("gains per electrode (median weighted by EMG force; min, max):")
        for e, g in gains.items():
            if g["gain_median"] is None:
                print(f"  {e:17s} nEMG {g['nemg']:.3f}: no fascicle driven")
            else:
                print(f"  {e:17s} nEMG {g['nemg']:.3f}: {g['gain_median']:.2f} "
                      f"({g['gain_min']:.2f}, {g['gain_max']:.2f})")
    _print_stability(result)


def _analyze(args) -> int:
    params = load_params(args.params)
    subject = Subject(sex=args.sex, age_yr=args.age_yr, height_m=args.height_m,
                      mass_kg=args.mass_kg)
    nemg = _read_nemg(args.nemg) if args.nemg else None
    recruitment = args.recruitment or ("emg-assisted" if nemg is not None else None)
    if recruitment is None:
        raise UsageError("give --nemg FILE (EMG-assisted) or --recruitment min-cubed-stress")
    if recruitment == "emg-assisted" and nemg is None:
        raise UsageError("--recruitment emg-assisted needs --nemg FILE")
    if recruitment == "min-cubed-stress" and nemg is not None:
        raise UsageError("--nemg and --recruitment min-cubed-stress exclude each other")
    grip = args.hand_lever_m is not None or args.hand_height_m is not None
    if args.task is None and not grip:
        raise UsageError("--task: give a task preset (stand, l5s1, shoulder, extended) or the "
                         "grip (--hand-lever-m and --hand-height-m)")
    if args.task is not None and grip:
        raise UsageError("--task and --hand-lever-m/--hand-height-m exclude each other (the "
                         "preset fixes the grip)")
    if args.load_pct is not None and args.load_kg is not None:
        raise UsageError("--load-pct and --load-kg exclude each other")
    analysis = analyze_task(subject=subject, posture=args.task, load_pct=args.load_pct,
                            load_kg=args.load_kg, hand_lever_m=args.hand_lever_m,
                            hand_height_m=args.hand_height_m, recruitment=recruitment,
                            nemg=nemg, t11_flexion_deg=args.t11_deg,
                            s1_flexion_deg=args.s1_deg, params=params, q=args.q,
                            q_stiffness=args.q_stiffness)
    result = analysis.to_dict()
    if args.json:
        json.dump(result, sys.stdout, indent=2)
        sys.stdout.write("\n")
    else:
        _print_summary(result)
    if not result["feasible"]:
        return EXIT_INFEASIBLE
    if not result["converged"]:
        return EXIT_NOT_CONVERGED
    return 0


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
    from pipeline.vocabulary import ELECTRODES as _ELECTRODES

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
                         emg_column_map=emg_map, electrodes=_ELECTRODES,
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


def _ingest(args) -> int:
    from pipeline.ingest import IngestError, ingest_subject
    from pipeline.io.ingest_out import write_ingest

    params = load_params(args.params)
    if args.label_map:
        params["ingest"]["label_map"] = args.label_map
    try:
        result = ingest_subject(args.subject_dir, params=params)
    except IngestError as exc:
        for problem in exc.problems:
            print(f"trunkstab ingest: error: {problem}", file=sys.stderr)
        n = len(exc.problems)
        print(f"trunkstab ingest: {n} problem{'s' if n != 1 else ''} in {args.subject_dir}; "
              "nothing written", file=sys.stderr)
        return EXIT_BAD_RECORDING
    if args.out:
        written = write_ingest(result, args.out, params=params)
        if not args.json:
            print(f"wrote {len(written)} files under {Path(args.out) / result.participant_id}")
    if args.json:
        json.dump(result.to_dict(), sys.stdout, indent=2)
        sys.stdout.write("\n")
    elif not args.out:
        _print_ingest(result)
    return 0


def _print_ingest(result) -> None:
    print(f"{result.participant_id}: {len(result.tasks)} hold tasks, "
          f"{len(result.channels)} EMG channels")
    names = list(ELECTRODES)
    print(f"{'task':11s} " + " ".join(f"{n[:9]:>9s}" for n in names) + "  t11 deg  s1 deg")
    for task, d in result.tasks.items():
        print(f"{task:11s} " + " ".join(f"{d['nemg'][n]:9.3f}" for n in names)
              + f"  {d['t11_deg']:7.2f} {d['s1_deg']:7.2f}"
              + (f"  flags: {', '.join(d['flags'])}" if d["flags"] else ""))
    if result.missing_tasks:
        print(f"missing tasks: {', '.join(result.missing_tasks)}")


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


def _synth(args) -> int:
    from pipeline.synth import synthesize_cohort

    params = load_params(args.params)
    for key in ("seed", "n_female", "n_male"):
        value = getattr(args, key)
        if value is not None:
            if value < 0:
                raise UsageError(f"--{key.replace('_', '-')}: {value} must be >= 0")
            params["synth"][key] = value
    only = args.subjects.split(",") if args.subjects else None
    people = synthesize_cohort(args.out, params=params, only=only, redraw=args.redraw)
    made = [p.participant_id for p in people if only is None or p.participant_id in only]
    if only:
        unknown = sorted(set(only) - {p.participant_id for p in people})
        if unknown:
            raise UsageError(f"--subjects: {', '.join(unknown)} not in the cohort "
                             f"(sub-01 ... {people[-1].participant_id})")
    print(f"wrote participants.tsv and {len(made)} subject(s) under {args.out}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="trunkstab", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    a = sub.add_parser("analyze", help="one subject-task: muscle forces and spinal loads")
    a.add_argument("--sex", required=True, choices=["F", "M"])
    a.add_argument("--age-yr", required=True, type=float)
    a.add_argument("--height-m", required=True, type=float)
    a.add_argument("--mass-kg", required=True, type=float)
    a.add_argument("--task", choices=POSTURES, help="a task preset (seed 003's hand "
                   "positions); or give the grip with --hand-lever-m and --hand-height-m")
    a.add_argument("--load-pct", type=float, help="hand load, %% body weight (default 0)")
    a.add_argument("--load-kg", type=float, help="hand load, kg (both hands)")
    a.add_argument("--hand-lever-m", type=float, help="grip horizontally in front of the "
                   "L5-S1 centre, m (global frame of the pose)")
    a.add_argument("--hand-height-m", type=float, help="grip above the L5-S1 centre, m "
                   "(negative: below)")
    a.add_argument("--t11-deg", type=float, default=0.0,
                   help="T11 sagittal rotation from relaxed standing, flexion positive "
                   "(-60..100)")
    a.add_argument("--s1-deg", type=float, default=0.0,
                   help="S1 sagittal rotation from relaxed standing, flexion positive "
                   "(-60..70)")
    a.add_argument("--nemg", metavar="FILE", help="JSON object of nEMG per electrode")
    a.add_argument("--recruitment", choices=["emg-assisted", "min-cubed-stress"])
    a.add_argument("--q", type=float, help="muscle stiffness coefficient for the margins "
                   "(default: params stability.q = 70)")
    a.add_argument("--q-stiffness", type=float, help="q for the trunk stiffness "
                   "(default: params stability.q_stiffness = 5)")
    a.add_argument("--params", metavar="FILE", help="YAML/JSON parameters over the defaults")
    a.add_argument("--json", action="store_true", help="print the result as one JSON object")
    a.set_defaults(run=_analyze)

    f = sub.add_parser("frames", help="a recorded trial frame by frame: loads per frame "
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

    i = sub.add_parser("ingest", help="one subject's raw EMG/IMU recordings -> nEMG, rotations")
    i.add_argument("subject_dir", help="directory sub-XX holding the C3D or TSV recordings")
    i.add_argument("--out", metavar="DIR", help="write Parquet tables, JSON and MCAP here")
    i.add_argument("--json", action="store_true", help="print the result as one JSON object")
    i.add_argument("--label-map", metavar="TSV", help="source_label -> channel renaming")
    i.add_argument("--params", metavar="FILE", help="YAML/JSON parameters over the defaults")
    i.set_defaults(run=_ingest)

    c = sub.add_parser("c3d-info", help="channels, units and rates of a C3D file "
                       "(to write a label map)")
    c.add_argument("file")
    c.add_argument("--json", action="store_true")
    c.set_defaults(run=_c3d_info)

    s = sub.add_parser("synth", help="write the demo cohort (recordings + truth)")
    s.add_argument("--out", required=True, metavar="DIR", help="cohort root, e.g. subjects")
    s.add_argument("--seed", type=int, help="default: params synth.seed")
    s.add_argument("--n-female", type=int)
    s.add_argument("--n-male", type=int)
    s.add_argument("--subjects", metavar="IDS", help="comma-separated ids to (re)generate")
    s.add_argument("--redraw", action="store_true", help="draw the participants from the seed "
                   "even if DIR/participants.tsv exists (and overwrite it)")
    s.add_argument("--params", metavar="FILE", help="YAML/JSON parameters over the defaults")
    s.set_defaults(run=_synth)

    from pipeline.report.commands import add_report_parser  # report (stats load on use)
    from pipeline.uncertainty.commands import add_uncertainty_parser  # dask loads on use
    from pipeline.viewer.commands import add_view_parser  # view (rerun loads on use)
    from pipeline.wbv.commands import add_wbv_parsers  # wbv, iso2631

    add_report_parser(sub, _Parser)
    add_uncertainty_parser(sub, _Parser)
    add_view_parser(sub, _Parser)
    add_wbv_parsers(subparsers=sub, parser_class=_Parser)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.run(args)
    except (UsageError, AnalysisError, SubjectError, ConfigError, OsimError,
            FramesError) as exc:
        print(f"trunkstab {args.command}: error: {_argument_message(exc)}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    raise SystemExit(main())
