"""A subject's lift trials, analysed frame by frame in both modes (the lift stage; docs/frames.md).

Each trial of :func:`pipeline.paths.find_lift_trials` (a frames table, or OpenSim kinematics
with optional EMG envelopes, read with params ``frames.column_map``/``emg_column_map``) is
analysed dynamically (the result of record: the segments' inertia included) and
quasi-statically (the same frames without it), EMG-assisted when the trial has nEMG columns
(missing electrodes as ``frames.electrode_proxies`` says, or recruited without EMG) and by
minimum cubed stress otherwise. :func:`lift_summary` is the row of the report's per-subject
lift table.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from pipeline.analysis import subject_model
from pipeline.cohort import LIFT_SUMMARY_COLUMNS
from pipeline.frames import TrialAnalysis, analyze_frames
from pipeline.io.frames import FramesError, read_frames
from pipeline.vocabulary import ELECTRODES

__all__ = ["LIFT_SUMMARY_COLUMNS", "read_lift_frames", "analyze_lift", "lift_summary",
           "combined_columns"]

def read_lift_frames(files: dict[str, Path], *, params: dict):
    """The frames of one trial (``files``: kind -> path, from find_lift_trials)."""
    fp = params["frames"]
    if "frames" in files:
        return read_frames(files["frames"], column_map=fp["column_map"],
                           electrodes=ELECTRODES, where="params frames.column_map")
    if "ik" in files:
        return read_frames(files["ik"], column_map=fp["column_map"], emg_path=files.get("emg"),
                           emg_column_map=fp["emg_column_map"], electrodes=ELECTRODES,
                           where="params frames.column_map")
    raise FramesError(f"{next(iter(files.values()))}: a lift trial needs its _frames.tsv "
                      "(or .csv) or its _ik.mot")


def analyze_lift(subject, files: dict[str, Path], *, params: dict, scaled_model=None
                 ) -> tuple[TrialAnalysis, TrialAnalysis]:
    """(dynamic, quasi-static) analyses of one trial (``scaled_model``: the subject's
    ``(SubjectModel, PathLayout)`` when already built; None: built here)."""
    frames = read_lift_frames(files, params=params)
    recruitment = "emg-assisted" if frames.nemg else "min-cubed-stress"
    every = params["frames"]["stability_every"] or None
    if scaled_model is None:
        scaled_model = subject_model(subject, params)
    dynamic = analyze_frames(subject=subject, frames=frames, recruitment=recruitment,
                             params=params, dynamic=True, stability_every=every,
                             scaled_model=scaled_model)
    static = analyze_frames(subject=subject, frames=frames, recruitment=recruitment,
                            params=params, dynamic=False, scaled_model=scaled_model)
    return dynamic, static


def combined_columns(dynamic: TrialAnalysis, static: TrialAnalysis) -> dict[str, list]:
    """The dynamic result table with the quasi-static L5-S1 results beside it."""
    cols = dynamic.columns()
    other = static.columns()
    for key in ("solved", "l5s1_compression_n", "l5s1_shear_n", "l5s1_extension_moment_nm"):
        cols[f"quasi_static_{key}"] = other[key]
    return cols


def lift_summary(participant_id: str, task: str, run: int, dynamic: TrialAnalysis,
                 static: TrialAnalysis) -> dict:
    d, s = dynamic.summary(), static.summary()
    inertial = np.array(dynamic.columns()["l5s1_inertial_moment_nm"], dtype=float)
    inertial = inertial[np.isfinite(inertial)]
    return {
        "participant_id": participant_id, "task": task, "run": run, "frames": d["frames"],
        "solved": d["solved"], "recruitment": d["recruitment"],
        "electrodes": ";".join(d["electrodes_measured"]),
        "peak_l5s1_compression_n": d["peak_l5s1_compression_n"],
        "peak_l5s1_compression_time_s": d["peak_l5s1_compression_time_s"],
        "peak_l5s1_extension_moment_nm": d["peak_l5s1_extension_moment_nm"],
        "peak_l5s1_extension_moment_time_s": d["peak_l5s1_extension_moment_time_s"],
        "quasi_static_peak_l5s1_compression_n": s["peak_l5s1_compression_n"],
        "quasi_static_peak_l5s1_extension_moment_nm": s["peak_l5s1_extension_moment_nm"],
        "inertial_moment_rms_nm": float(np.sqrt(np.mean(inertial**2))) if inertial.size
        else None,
        "inertial_moment_peak_nm": float(np.max(np.abs(inertial))) if inertial.size else None,
        "ms_per_frame": d["ms_per_frame"], "error": "",
    }
