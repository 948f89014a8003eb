"""``trunkstab wbv`` and ``trunkstab iso2631``: argparse sub-commands and their run functions.

Hook into the main parser with ``add_parser(subparsers, parser_class)`` (the parser class
of the ``iso2631`` sub-commands); each sub-command sets ``run`` (``args.run(args) -> exit
code``). Exit codes: 0 done; 2 bad arguments or input file (one line on stderr naming the
argument or the file); 4 the time integration failed (one line naming the step and time). The
commands catch their own errors, so the caller needs no extra ``except``. ``main(argv)`` runs
them stand-alone (``python -m pipeline.cli.wbv wbv ...``). The model and the numerics are
pipeline/wbv/.

``wbv``: one seated run (pipeline/wbv/simulate.py) under white noise (seed 001: 0.5-15 Hz,
1 m/s^2 rms), a sine (seed 002's frequencies) or a recorded seat acceleration (CSV
``time_s,accel_ms2``); ``--json`` prints the summary, ``--out DIR`` writes ``wbv.json`` and
``wbv.mcap`` (JSON-schema channels on the simulated time axis).

``iso2631 exposure``: ISO 2631-1 weighted r.m.s., VDV, MTVV and crest factor of an
acceleration CSV. ``iso2631 spinal-dose``: the ISO 2631-5 daily compressive dose ``S_ed`` and
risk factor ``R`` of the L5-S1 compression that the seated model computes for that seat
acceleration (seed 002 section 2.6's use of the formulae), with the edition and the exposure
assumptions printed; also the peak dose of the seat acceleration itself.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

import numpy as np

from pipeline.cli.parser import EXIT_BAD_ARGUMENTS, EXIT_NOT_CONVERGED, run_subcommands
from pipeline.errors import UsageError

__all__ = ["add_parser", "run_wbv", "run_exposure", "run_spinal_dose", "main"]


def _positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (math.isfinite(value) and value > 0.0):
        raise argparse.ArgumentTypeError(f"{text!r} must be a positive number")
    return value


def _non_negative(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
    if not (math.isfinite(value) and value >= 0.0):
        raise argparse.ArgumentTypeError(f"{text!r} must be a number >= 0")
    return value


def add_parser(subparsers, parser_class) -> None:
    """Register ``wbv`` and ``iso2631`` (with ``exposure`` and ``spinal-dose``)."""
    w = subparsers.add_parser("wbv", help="seated whole-body vibration: one run of the model")
    w.add_argument("--excitation", required=True, choices=["white-noise", "sine", "file"])
    w.add_argument("--duration-s", required=True, type=_positive)
    w.add_argument("--buttocks", default="default", choices=["default", "rigid", "soft"])
    w.add_argument("--muscles", default="active", choices=["active", "passive"])
    w.add_argument("--coupling", default=None, choices=["modal", "full", "none"],
                   help="which inertial moments the active model's muscles balance "
                        "(default: seated_model.yaml, modal; docs/wbv.md section 1)")
    w.add_argument("--posture", default="erect", choices=["erect", "flexed"],
                   help="seed 000 Table 3 posture (default erect)")
    w.add_argument("--thighs", default=None, choices=["rigid", "none"],
                   help="the thighs' supported mass in the seat force: moving with the seat, "
                        "or left out (default: seated_model.yaml, rigid; docs/wbv.md)")
    w.add_argument("--rms-ms2", type=_positive,
                   help="white noise / sine r.m.s. (default 1 m/s^2, seed 001)")
    w.add_argument("--band-hz", nargs=2, type=_positive, metavar=("LOW", "HIGH"),
                   help="white-noise band (default 0.5 15, seed 001)")
    w.add_argument("--seed", type=int, default=1, help="white-noise generator seed")
    w.add_argument("--freq-hz", type=_positive, help="sine frequency (seed 002: 4-7, 15, 20)")
    w.add_argument("--amplitude-ms2", type=_positive, help="sine acceleration amplitude")
    w.add_argument("--displacement-mm", type=_positive,
                   help="sine displacement amplitude (seed 002: 5 mm)")
    w.add_argument("--ramp-s", type=_non_negative, default=0.5, help="sine ramp-in (s)")
    w.add_argument("--input", metavar="FILE", help="seat acceleration CSV (time_s,accel_ms2)")
    w.add_argument("--dt-s", type=_positive, help="time step (default 0.002 s)")
    w.add_argument("--alpha", type=float, help="HHT alpha in [-1/3, 0] (default -0.05)")
    w.add_argument("--stability-every-s", type=_non_negative,
                   help="critical-q interval (default 0.05 s; 0: none)")
    w.add_argument("--json", action="store_true", help="print the summary as one JSON object")
    w.add_argument("--out", metavar="DIR", help="write wbv.json and wbv.mcap here")
    w.set_defaults(run=run_wbv)

    iso = subparsers.add_parser("iso2631", help="ISO 2631-1 exposure, ISO 2631-5 spinal dose")
    sub = iso.add_subparsers(dest="iso_command", required=True, parser_class=parser_class)
    e = sub.add_parser("exposure", help="weighted r.m.s., VDV, MTVV, crest factor")
    e.add_argument("--input", required=True, metavar="FILE", help="CSV time_s,accel_ms2")
    e.add_argument("--weighting", default="Wk", choices=["Wk", "Wd"])
    e.add_argument("--json", action="store_true")
    e.set_defaults(run=run_exposure)
    d = sub.add_parser("spinal-dose", help="ISO 2631-5 dose and risk factor (model L5-S1)")
    d.add_argument("--input", required=True, metavar="FILE", help="CSV time_s,accel_ms2")
    d.add_argument("--buttocks", default="default", choices=["default", "rigid", "soft"])
    d.add_argument("--muscles", default="active", choices=["active", "passive"])
    d.add_argument("--posture", default="erect", choices=["erect", "flexed"])
    d.add_argument("--daily-exposure-h", type=_positive, default=6.0,
                   help="t_d (default 6 h: seed 002's stated value; ISO 2631-5 states none)")
    d.add_argument("--years", type=int, default=15,
                   help="n (default 15: seed 002's stated value; ISO 2631-5 states none)")
    d.add_argument("--start-age-yr", type=_non_negative, required=True,
                   help="b, age at which the exposure starts (required: neither ISO 2631-5 "
                        "nor seed 002 states one)")
    d.add_argument("--days-per-year", type=_positive, required=True,
                   help="N, exposure days a year (required: neither ISO 2631-5 nor seed 002 "
                        "states one)")
    d.add_argument("--json", action="store_true")
    d.set_defaults(run=run_spinal_dose)


def _fail(command: str, message: str) -> int:
    print(f"trunkstab {command}: error: {message}", file=sys.stderr)
    return EXIT_BAD_ARGUMENTS


def _excitation(args, rate_hz: float):
    from pipeline.wbv.excitation import (
        amplitude_from_displacement,
        band_limited_white_noise,
        read_acceleration_csv,
        sine,
    )

    kind = args.excitation
    sine_only = {"--freq-hz": args.freq_hz, "--amplitude-ms2": args.amplitude_ms2,
                 "--displacement-mm": args.displacement_mm}
    if kind != "sine":
        given = [k for k, v in sine_only.items() if v is not None]
        if given:
            raise UsageError(f"{given[0]}: only with --excitation sine")
    if kind != "white-noise" and args.band_hz is not None:
        raise UsageError("--band-hz: only with --excitation white-noise")
    if kind != "file" and args.input is not None:
        raise UsageError("--input: only with --excitation file")
    # one extra sample so that the record covers the whole duration
    length = args.duration_s + 1.0 / rate_hz
    if kind == "white-noise":
        band = tuple(args.band_hz) if args.band_hz else (0.5, 15.0)
        if not band[0] < band[1] <= rate_hz / 2.0:
            raise UsageError(f"--band-hz: need LOW < HIGH <= {rate_hz / 2:g} Hz, got {band}")
        if args.duration_s < 2.0 / band[0]:
            raise UsageError(f"--duration-s: {args.duration_s:g} s holds fewer than two "
                            f"periods of the band's lower edge {band[0]:g} Hz")
        exc = band_limited_white_noise(duration_s=length, rate_hz=rate_hz, band_hz=band,
                                       rms_ms2=args.rms_ms2 or 1.0, seed=args.seed)
        info = {"kind": "white-noise", "band_hz": list(band), "rms_ms2": args.rms_ms2 or 1.0,
                "seed": args.seed, "rate_hz": rate_hz}
    elif kind == "sine":
        if args.freq_hz is None:
            raise UsageError("--freq-hz: required with --excitation sine")
        if not args.freq_hz < rate_hz / 4.0:
            raise UsageError(f"--freq-hz: {args.freq_hz:g} Hz needs a step below "
                            f"{1.0 / (4.0 * args.freq_hz):g} s (give --dt-s)")
        given = [k for k in ("rms_ms2", "amplitude_ms2", "displacement_mm")
                 if getattr(args, k) is not None]
        if len(given) > 1:
            raise UsageError("--rms-ms2, --amplitude-ms2 and --displacement-mm exclude each other")
        if args.displacement_mm is not None:
            amp = amplitude_from_displacement(displacement_m=args.displacement_mm / 1000.0,
                                              freq_hz=args.freq_hz)
        elif args.amplitude_ms2 is not None:
            amp = args.amplitude_ms2
        else:
            amp = math.sqrt(2.0) * (args.rms_ms2 or 1.0)
        if args.ramp_s > args.duration_s:
            raise UsageError(f"--ramp-s: {args.ramp_s:g} s is longer than --duration-s")
        exc = sine(freq_hz=args.freq_hz, duration_s=length, rate_hz=rate_hz,
                   amplitude_ms2=amp, ramp_s=args.ramp_s)
        info = {"kind": "sine", "freq_hz": args.freq_hz, "amplitude_ms2": amp,
                "ramp_s": args.ramp_s, "rate_hz": rate_hz}
    else:
        if args.input is None:
            raise UsageError("--input: required with --excitation file")
        exc = read_acceleration_csv(args.input)
        info = {"kind": "file", "input": str(args.input), "rate_hz": exc.rate_hz}
    return exc, info


def run_wbv(args) -> int:
    """``trunkstab wbv``."""
    from pipeline.wbv.build import build_seated_model
    from pipeline.wbv.coupled import CoupledConvergenceError
    from pipeline.wbv.errors import SeatedError
    from pipeline.wbv.excitation import AccelerationCSVError
    from pipeline.wbv.hht import NewtonConvergenceError
    from pipeline.wbv.seated import seated_model_data
    from pipeline.wbv.simulate import frequency_response, simulate, summary, write_mcap

    dt = args.dt_s or float(seated_model_data()["integration"]["dt_s"])
    try:
        if args.alpha is not None and not -1.0 / 3.0 <= args.alpha <= 0.0:
            raise UsageError(f"--alpha: {args.alpha} is outside [-1/3, 0]")
        if args.duration_s < 20 * dt:
            raise UsageError(f"--duration-s: {args.duration_s:g} s is shorter than 20 steps")
        exc, info = _excitation(args, 1.0 / dt)
        sm = build_seated_model(posture=args.posture, buttocks=args.buttocks,
                                muscles=args.muscles, coupling=args.coupling,
                                thighs=args.thighs)
        run = simulate(sm, exc, duration_s=args.duration_s, dt_s=dt, alpha=args.alpha,
                       stability_every_s=args.stability_every_s)
        settle = min(1.0, 0.25 * args.duration_s)
        response = frequency_response(run, settle_s=settle)
        result = summary(run, response=response, excitation=info)
        if info["kind"] == "sine":  # a sine excites one frequency: report the response there
            f = args.freq_hz
            result["apms_at_excitation_kg"] = float(np.interp(f, response.apms.freq_hz,
                                                              np.abs(response.apms.h1)))
            result["stht_at_excitation"] = float(np.interp(f, response.stht.freq_hz,
                                                           np.abs(response.stht.h1)))
    except UsageError as exc_:
        return _fail("wbv", str(exc_))
    except (AccelerationCSVError, SeatedError) as exc_:
        return _fail("wbv", str(exc_))
    except (NewtonConvergenceError, CoupledConvergenceError) as exc_:
        print(f"trunkstab wbv: error: {exc_}", file=sys.stderr)
        return EXIT_NOT_CONVERGED
    except ValueError as exc_:
        return _fail("wbv", f"--excitation {args.excitation}: {exc_}")
    if args.out:
        from pipeline.io.atomic import write_json_atomic

        out = Path(args.out)
        try:
            out.mkdir(parents=True, exist_ok=True)
        except OSError as exc_:
            return _fail("wbv", f"--out: cannot create {out} ({exc_.strerror})")
        write_json_atomic(out / "wbv.json", result)
        write_mcap(run, out / "wbv.mcap", summary_dict=result)
    if args.json:
        json.dump(result, sys.stdout, indent=2)
        sys.stdout.write("\n")
    else:
        _print_wbv(result, out=args.out)
    return 0


def _fmt(x, spec: str = ".2f") -> str:
    return "none" if x is None else format(x, spec)


def _print_wbv(r: dict, *, out) -> None:
    print(f"seated WBV, {r['posture']} posture, {r['muscles']} model, {r['buttocks']} buttocks, "
          f"{r['excitation']['kind']} for {r['duration_s']:g} s "
          f"({_fmt(r['simulated_s_per_wall_s'], '.1f')} simulated s per wall s)")
    print("natural frequencies (Hz): " + ", ".join(f"{f:.2f}"
                                                   for f in r["natural_frequencies_hz"][:4]))
    print(f"apparent mass peak {_fmt(r['apms_peak_hz'])} Hz "
          f"(normalised by {r['static_seat_mass_kg']:.1f} kg on the seat, thighs "
          f"{r['thighs']}: {_fmt(r['apms_peak_normalised'])}); seat-to-head transmissibility "
          f"peak {_fmt(r['stht_peak_hz'])} Hz ({_fmt(r['stht_peak_modulus'])})")
    print(f"L5-S1 compression static {r['l5s1_compression_static_n']:.0f} N, max "
          f"{r['l5s1_compression_max_n']:.0f} N; shear static {r['l5s1_shear_static_n']:.0f} N, "
          f"max {r['l5s1_shear_max_n']:.0f} N; critical q max {_fmt(r['critical_q_max'])}")
    c = r.get("coupling")
    if c:
        print(f"coupled step ({c['inertia']}, {c['coupled_modes']} mode(s)): "
              f"{c['iterations_mean']:.2f} passes per step (at most {c['iterations_max']}), "
              f"residual at most {c['coupled_residual_max_nm']:.1e} N m; inertial moment left "
              f"to the imposed kinematics at most "
              f"{max(c['unbalanced_inertial_moment_max_nm'].values()):.2f} N m")
    if out:
        print(f"wrote {Path(out) / 'wbv.json'} and {Path(out) / 'wbv.mcap'}")


def run_exposure(args) -> int:
    """``trunkstab iso2631 exposure``."""
    from pipeline.wbv.excitation import AccelerationCSVError, read_acceleration_csv
    from pipeline.wbv.iso2631 import exposure_metrics

    try:
        rec = read_acceleration_csv(args.input)
        metrics = exposure_metrics(accel_ms2=rec.accel_ms2, time_s=rec.time_s,
                                   weighting=args.weighting)
    except AccelerationCSVError as exc:
        return _fail("iso2631 exposure", f"--input: {exc}")
    except ValueError as exc:
        return _fail("iso2631 exposure", f"--input {args.input}: {exc}")
    result = {"input": str(args.input), **metrics.__dict__}
    if args.json:
        json.dump(result, sys.stdout, indent=2)
        sys.stdout.write("\n")
    else:
        print(f"{metrics.edition}, {metrics.weighting}: a_w {metrics.a_w_ms2:.4g} m/s^2, "
              f"VDV {metrics.vdv_ms175:.4g} m/s^1.75, MTVV {metrics.mtvv_ms2:.4g} m/s^2, "
              f"crest factor {metrics.crest_factor:.3g}")
    return 0


def run_spinal_dose(args) -> int:
    """``trunkstab iso2631 spinal-dose``."""
    from pipeline.wbv.build import build_seated_model
    from pipeline.wbv.coupled import CoupledConvergenceError
    from pipeline.wbv.errors import SeatedError
    from pipeline.wbv.excitation import AccelerationCSVError, read_acceleration_csv
    from pipeline.wbv.hht import NewtonConvergenceError
    from pipeline.wbv.iso2631 import (
        risk_factor,
        seat_acceleration_dose,
        spinal_dose_from_compression,
    )
    from pipeline.wbv.simulate import simulate

    command = "iso2631 spinal-dose"
    if args.years < 1:
        return _fail(command, f"--years: {args.years} must be >= 1")
    try:
        rec = read_acceleration_csv(args.input)
        t_d = args.daily_exposure_h * 3600.0
        sm = build_seated_model(posture=args.posture, buttocks=args.buttocks,
                                muscles=args.muscles)
        run = simulate(sm, rec, stability_every_s=0.0)
        area = float(sm.model.passive.disc_area_m2[0])
        dose = spinal_dose_from_compression(
            compression_n=run.compression_n[:, 0], time_s=run.time_s, disc_area_m2=area,
            static_compression_n=float(run.compression_n[0, 0]), daily_exposure_s=t_d)
        risk = risk_factor(daily_dose_mpa=dose.daily_dose_mpa,
                           static_stress_mpa=dose.static_stress_mpa,
                           start_age_years=args.start_age_yr, years=args.years,
                           days_per_year=args.days_per_year)
        seat = seat_acceleration_dose(accel_ms2=rec.accel_ms2, time_s=rec.time_s,
                                      daily_exposure_s=t_d)
    except AccelerationCSVError as exc:
        return _fail(command, f"--input: {exc}")
    except (NewtonConvergenceError, CoupledConvergenceError) as exc:
        print(f"trunkstab {command}: error: {exc}", file=sys.stderr)
        return EXIT_NOT_CONVERGED
    except (ValueError, SeatedError) as exc:
        return _fail(command, f"--input {args.input}: {exc}")
    result = {
        "input": str(args.input),
        "edition": dose.edition,
        "method": dose.method,
        "compression_source": (f"L5-S1 compression of the seated model ({sm.posture}, "
                               f"{sm.muscles}, {sm.buttocks} buttocks), pipeline.wbv.simulate"),
        "disc_area_m2": area,
        "static_compression_n": float(run.compression_n[0, 0]),
        "dose": dose.__dict__,
        "risk_factor": risk.__dict__,
        "daily_dose_mpa": dose.daily_dose_mpa,
        "r": risk.r,
        "category": risk.category,
        "assumptions": {"daily_exposure_s": t_d, "years": args.years,
                        "start_age_years": args.start_age_yr,
                        "days_per_year": args.days_per_year,
                        "record_taken_as_representative_of_the_day": True},
        "seat_acceleration_dose": seat.__dict__,
    }
    if args.json:
        json.dump(result, sys.stdout, indent=2, default=float)
        sys.stdout.write("\n")
    else:
        print(f"{dose.edition}: S_ed {dose.daily_dose_mpa:.4g} MPa ({dose.n_peaks} peaks, "
              f"static stress {dose.static_stress_mpa:.3g} MPa); R = {risk.r:.3g} "
              f"({risk.category}); {args.daily_exposure_h:g} h/day, {args.days_per_year:g} "
              f"days/year, {args.years} years from age {args.start_age_yr:g}")
    return 0


def main(argv: list[str] | None = None) -> int:
    """Stand-alone entry: ``python -m pipeline.cli.wbv {wbv,iso2631} ...``."""
    return run_subcommands(add_parser, argv)


if __name__ == "__main__":
    raise SystemExit(main())

