"""``trunkstab analyze``: one subject-task's muscle forces, spinal loads, stability margins and
trunk stiffness (docs/model.md), printed as a table or as one JSON object.

Exit codes: 0 done; 2 bad arguments or input files; 3 infeasible task (the JSON still reports
the residuals); 4 not converged within the iteration limit.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from pipeline.analysis import analyze_task
from pipeline.anatomy.subject import Subject
from pipeline.cli.parser import EXIT_INFEASIBLE, EXIT_NOT_CONVERGED
from pipeline.config import load_params
from pipeline.errors import UsageError
from pipeline.vocabulary import ELECTRODES, POSTURES

__all__ = ["add_parser"]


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



def add_parser(subparsers, parser_class=None) -> None:
    """Register ``analyze`` on ``subparsers`` (``parser_class`` is only accepted: the
    subparsers' own class is used)."""
    a = subparsers.add_parser("analyze", help="one subject-task: muscle forces and spinal loads")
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
