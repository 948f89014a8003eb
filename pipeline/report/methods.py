"""The methods section in the terms of ISEK's standards for reporting EMG data (Merletti 1999):
detection, filters with their type, designed and effective orders and cut-offs,
rectification, smoothing, normalisation, analysis windows; then the model and the statistics.

Every number comes from the params (``signals``, ``equilibrium``, ``stability``,
``ingest.mvc_tasks``) or from the code's fixed statistical settings; nothing is typed here.
"""

from __future__ import annotations

import math

from pipeline.report.html import esc, table
from pipeline.stats.regression import BKW_CONDITION_INDEX, BKW_PROPORTION, COLLINEARITY_R
from pipeline.vocabulary import ABDOMINAL_ELECTRODES, BACK_ELECTRODES

__all__ = ["methods_html", "emg_methods_rows"]


def _names(electrodes) -> str:
    return ", ".join(e.replace("_", " ") for e in electrodes)


def emg_methods_rows(params) -> list[list[str]]:
    """(step, setting) rows: what ISEK asks to be reported, from the params."""
    e, imu, hold = params["signals"]["emg"], params["signals"]["imu"], params["signals"]["hold"]
    q = params["signals"]["quality"]
    n, le, io = e["bandpass_order"], e["envelope_order"], imu["order"]
    lo, hi = e["bandpass_hz"]
    w0 = hold["window_start_s"]
    mvc = ", ".join(params["ingest"]["mvc_tasks"])
    return [
        ["Electrode sites", f"{len(BACK_ELECTRODES) + len(ABDOMINAL_ELECTRODES)} bilateral "
         f"sites ({2 * (len(BACK_ELECTRODES) + len(ABDOMINAL_ELECTRODES))} channels): back "
         f"{_names(BACK_ELECTRODES)}; abdominal {_names(ABDOMINAL_ELECTRODES)}"],
        ["Electrodes, inter-electrode distance, amplifier (gain, CMRR, input impedance)",
         "not known to the pipeline: state them from the recording system (the demo cohort "
         "is simulated)"],
        ["Sampling", f"EMG at >= {e['min_rate_hz']:g} Hz required (2 x the band edge)"],
        ["Band-pass", f"Butterworth {lo:g}-{hi:g} Hz; designed order {2 * n} (scipy N = {n}, "
         f"a band-pass has 2N poles), applied forward and backward: zero phase, effective "
         f"order {4 * n}, the cut-offs at -6 dB"],
        ["Rectification", "full-wave"],
        ["Smoothing (linear envelope)", f"Butterworth low-pass {e['envelope_cutoff_hz']:g} "
         f"Hz, designed order {le}, forward and backward (effective order {2 * le}, -6 dB "
         "at the cut-off)"],
        ["Normalisation", f"each channel by its maximal envelope over the MVC trials ({mvc}); "
         f"envelope samples within {e['mvc_edge_s']:g} s of a trial's ends are not peaks"],
        ["Analysis window", f"mean envelope over {w0:g}-{w0 + hold['window_duration_s']:g} s "
         "of each hold; left and right averaged; the two runs averaged"],
        ["Quality flags", f"line hum: 50/60 Hz +- {q['hum_band_hz']:g} Hz power over "
         f"{q['hum_flag_ratio']:g} of the 20-450 Hz raw power; clipping above "
         f"{q['clip_flag_fraction']:g} of samples (error above {q['clip_error_fraction']:g});"
         f" flat channel below {q['flat_rms_v']:g} V rms (error); task nEMG above "
         f"{q['nemg_flag']:g}"],
        ["Kinematics", f"IMU sagittal inclinations (C7, T11, S1): Butterworth low-pass "
         f"{imu['lowpass_hz']:g} Hz, designed order {io}, forward and backward (effective "
         f"order {2 * io}); T11 and S1 rotations relative to relaxed standing"],
    ]


def methods_html(params, *, source: str, cohort_q: list[float] | None = None) -> str:
    eq, st = params["equilibrium"], params["stability"]
    out = (f"<p class=\"note\">Settings from {esc(source)}.</p>"
           + table(["EMG and kinematics (ISEK)", "setting"], emg_methods_rows(params)))
    out += (
        "<p>Model: EMG-assisted optimisation of the muscle gains (seed 003 Eq. 1-3) at the six "
        f"lumbar levels, iterated until the muscle forces change by less than "
        f"{100 * eq['force_change_tol']:g} % (at most {eq['max_iterations']} iterations); "
        f"linear-buckling stability margins at the hands and at T1 with muscle stiffness "
        f"k = qF/l, q = {st['q']:g}; trunk stiffness (Eq. 8) at q = {st['q_stiffness']:g}; "
        "critical q: the q at which the lowest margin reaches zero.</p>")
    if cohort_q:
        bad = sorted({v for v in cohort_q if math.isfinite(v) and abs(v - st["q"]) > 1e-9})
        if bad:
            out += (f"<p class=\"warn\">The cohort table's margins were computed at q = "
                    f"{', '.join(f'{v:g}' for v in bad)}, not the q = {st['q']:g} of these "
                    "settings: pass the params file of the run.</p>")
    out += (
        "<p>Statistics (seed 003 section 2.4, and beyond it): ordinary least squares "
        "(statsmodels OLS) of each EMG-based, model-based and stability measure on sex "
        "(Female = 1, Male = 2, as the paper; the coefficient is male minus female), load "
        "height and external moment; of the two margins on the EMG- and model-based "
        "parameters, after seed 003's rule for predictors correlated with |r| > "
        f"{COLLINEARITY_R:g} (keep the one with the larger R^2 alone, applied greedily); "
        "Belsley, Kuh &amp; Welsch (1980) collinearity diagnostics of every design "
        "(intercept included, columns scaled to unit length, not centred; a near-dependency "
        f"is a condition index >= {BKW_CONDITION_INDEX:g} with two or more "
        f"variance-decomposition proportions >= {BKW_PROPORTION:g}); Pearson correlations "
        "with two-sided p-values (Table 5). Beyond the paper: the same regressions as linear "
        "mixed models with a random intercept per subject (statsmodels MixedLM, REML, Wald "
        "p-values; marginal and conditional R^2 of Nakagawa &amp; Schielzeth 2013), since "
        "each subject contributes nine tasks. OLS p-values and the correlation p-values treat "
        "the subject-tasks as independent and are therefore too small; the intervals "
        "compared with seed 003 resample whole subjects (2000 resamples, fixed seed).</p>")
    return out
