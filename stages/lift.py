"""Lift: each lift trial of a subject, frame by frame, dynamic and quasi-static (docs/frames.md).

Inputs: ``subjects/sub-XX/`` (the trials ``sub-XX_task-lift<name>_run-<n>_frames.tsv``, or
``_ik.mot`` with ``_emg.sto``), ``build/scale/sub-XX.json``, params ``model``, ``scaling``,
``equilibrium``, ``frames``, ``stability``. Outputs: ``build/lift/sub-XX/``: per trial its
result table (``<trial>_frames.tsv``: the dynamic results, the quasi-static L5-S1 results
beside them) and MCAP (``<trial>.mcap``, ``trunkstab view --mcap``), ``sub-XX_lift.json``
(each trial's summary, or its error) and the status record. A subject without lift trials is
ok with none; a trial that cannot be read is recorded with its reason, the others go on.
"""

from __future__ import annotations

from pipeline.analysis import AnalysisError
from pipeline.io.atomic import write_json_atomic
from pipeline.io.frames import FramesError, write_frames_tsv
from pipeline.io.frames_log import write_frames_mcap
from pipeline.lifts import analyze_lift, combined_columns, lift_summary
from pipeline.paths import (
    SUBJECTS,
    find_lift_trials,
    stage_dir,
    stage_file,
    subject_dir,
    trial_stem,
)
from stages.common import SUBJECT, Target, main_of, require_included
from stages.solve import scaled_subject

SCOPE = SUBJECT
PARAMS = ("model", "scaling", "equilibrium", "frames", "stability")


def inputs(target: Target) -> list:
    pid = target.participant_id
    return [subject_dir(SUBJECTS, pid), stage_file("scale", pid, "")]


def outputs(target: Target) -> list:
    return [stage_dir("lift", target.participant_id)]


def run(target: Target, params) -> dict:
    participant_id = target.participant_id
    out = stage_dir("lift", participant_id)
    require_included(participant_id, "scale")
    trials = {}
    subject, scaled = scaled_subject(participant_id, params)  # once for all its tasks
    for (task, run_no), files in find_lift_trials(subject_dir(SUBJECTS, participant_id),
                                                  participant_id).items():
        stem = trial_stem(participant_id, task, run_no)
        try:
            dynamic, static = analyze_lift(subject, files, params=params,
                                           scaled_model=scaled)
        except (FramesError, AnalysisError) as exc:  # this trial only: the others go on
            trials[stem] = {"task": task, "run": run_no, "error": str(exc)}
            continue
        write_frames_tsv(out / f"{stem}_frames.tsv", combined_columns(dynamic, static))
        write_frames_mcap(out / f"{stem}.mcap", dynamic, wall_clock=False)
        summary_ = lift_summary(participant_id, task, run_no, dynamic, static)
        summary_.pop("ms_per_frame")  # wall-clock: not an output (outputs are deterministic)
        trials[stem] = summary_
    write_json_atomic(stage_file("lift", participant_id, "lift.json"),
                      {"participant_id": participant_id, "trials": trials})
    return {"trials": len(trials), "trial_errors": {k: v["error"] for k, v in trials.items()
                                                    if "error" in v and v["error"]}}


def summary(target: Target, record: dict) -> str:
    return (f"lift {target.participant_id}: {record['status']} ({record.get('trials', 0)} "
            "trial(s))" + (f" ({record['reason']})" if record["reason"] else ""))


main = main_of(__name__)
