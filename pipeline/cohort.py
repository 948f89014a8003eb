"""The cohort table: one row per included subject-task (seed 003's variables, docs/stats.md), with
each electrode's median EMG-assisted gain, the L4-L5 pressure estimate and the levels whose
rhythm departure sat at its bound."""

from __future__ import annotations

import math

from pipeline.vocabulary import ABDOMINAL_ELECTRODES, BACK_ELECTRODES, ELECTRODES

__all__ = ["COLUMNS", "LIFT_SUMMARY_COLUMNS", "emg_measures", "task_row"]

COLUMNS = ("participant_id", "sex", "age_yr", "height_m", "mass_kg", "task", "posture",
           "load_pct", "load_height_m", "external_moment_nm", "emg_back_sum", "emg_abd_sum",
           "emg_coactivity", "force_coactivity", "trunk_stiffness_first",
           "trunk_stiffness_second", "trunk_stiffness_total", "sm_hand_n", "sm_t1_n",
           "critical_q", "l5s1_compression_n", "l5s1_shear_n", "converged", "feasible",
           "max_residual_nm", "stable", "q", "t11_deg", "s1_deg", "iterations",
           *(f"nemg_{e}" for e in ELECTRODES), *(f"gain_{e}" for e in ELECTRODES),
           "l4l5_disc_pressure_mpa", "rhythm_prior_at_bound", "ingest_flags")

# reports/lift_summary.csv: one row per lift trial (pipeline.lifts.lift_summary; the dynamic
# analysis, with the quasi-static peaks and the inertial loads' moment at L5-S1 beside it)
LIFT_SUMMARY_COLUMNS = (
    "participant_id", "task", "run", "frames", "solved", "recruitment", "electrodes",
    "peak_l5s1_compression_n", "peak_l5s1_compression_time_s",
    "peak_l5s1_extension_moment_nm", "peak_l5s1_extension_moment_time_s",
    "quasi_static_peak_l5s1_compression_n", "quasi_static_peak_l5s1_extension_moment_nm",
    "inertial_moment_rms_nm", "inertial_moment_peak_nm", "error")

def emg_measures(nemg: dict[str, float]) -> dict[str, float]:
    """Seed 003 Eq. 5-6: back and abdominal nEMG sums and the EMG coactivity ratio."""
    back = sum(nemg[e] for e in BACK_ELECTRODES)
    abd = sum(nemg[e] for e in ABDOMINAL_ELECTRODES)
    total = back + abd
    return {"emg_back_sum": back, "emg_abd_sum": abd,
            "emg_coactivity": abd / total if total > 0 else math.nan}


def task_row(*, participant, task: str, solved, stability) -> dict:
    """One row of ``cohort_results.csv`` (columns :data:`COLUMNS`) from the records of the
    stages (``pipeline/records.py``): the participant (``ParticipantRecord``), the solved task
    (``SolvedTask``) and its stability (``StabilityTask``, or None). ``external_moment_nm`` is
    the hand load's moment about L5-S1 (load x horizontal lever), the predictor of seed 003's
    regressions."""
    result, nemg = solved.result, solved.nemg
    st = stability.to_json() if stability is not None else {}
    ts = st.get("trunk_stiffness_nm_per_rad") or {}
    gains = result.get("electrode_gains") or {}
    row = {
        **participant.to_json(), "task": task, "posture": result["task"],
        "load_pct": result["load_pct"], "load_height_m": result["load_height_m"],
        "external_moment_nm": result["hand_load_moment_l5s1_nm"],
        **emg_measures(nemg),
        "force_coactivity": st.get("force_coactivity", result.get("force_coactivity")),
        "trunk_stiffness_first": ts.get("first"), "trunk_stiffness_second": ts.get("second"),
        "trunk_stiffness_total": ts.get("total"), "sm_hand_n": st.get("sm_hand_n"),
        "sm_t1_n": st.get("sm_t1_n"), "critical_q": st.get("critical_q"),
        "l5s1_compression_n": result["l5s1_compression_n"],
        "l5s1_shear_n": result["l5s1_shear_n"], "converged": result["converged"],
        "feasible": result["feasible"], "max_residual_nm": result["max_residual_nm"],
        "stable": st.get("stable"), "q": st.get("q"), "t11_deg": solved.t11_deg,
        "s1_deg": solved.s1_deg, "iterations": result["iterations"],
        **nemg.to_columns(),
        **{f"gain_{e}": (gains.get(e) or {}).get("gain_median") for e in ELECTRODES},
        "l4l5_disc_pressure_mpa": result["levels"][1]["disc_pressure_mpa"],
        "rhythm_prior_at_bound": ";".join(result.get("rhythm_prior_at_bound") or []),
        "ingest_flags": ";".join(solved.ingest_flags),
    }
    return {k: row.get(k) for k in COLUMNS}
