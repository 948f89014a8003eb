"""Solve: the EMG-assisted, kinematics-driven equilibrium of every hold task (seed 003 2.2).

Inputs: ``build/scale/sub-XX.json`` (the subject), ``build/ingest/sub-XX/`` (nEMG and T11/S1
rotations per task), params ``model``, ``scaling``, ``equilibrium``. Outputs:
``build/solve/sub-XX/sub-XX_solve.json`` (``pipeline.records.SolveRecord``: per task the
results and the exact record of the solution) and the status record. The subject's model is
built once, from its scale record, for all its tasks. A task that cannot be analysed (e.g. nEMG
out of range) is recorded with its reason; an infeasible or unconverged task is kept with those
flags.
"""

from __future__ import annotations

import pandas as pd

from pipeline.analysis import AnalysisError, analyze_task, equilibrium_record
from pipeline.paths import stage_dir, stage_file
from pipeline.records import Nemg, RecordError, ScaleRecord, SolvedTask, SolveRecord
from pipeline.vocabulary import POSTURE_LOADS, task_name
from stages.common import SUBJECT, Excluded, Target, main_of, read_status, require_included

SCOPE = SUBJECT
PARAMS = ("model", "scaling", "equilibrium")


def inputs(target: Target) -> list:
    pid = target.participant_id
    return [stage_file("scale", pid, ""), stage_dir("ingest", pid)]


def outputs(target: Target) -> list:
    return [stage_dir("solve", target.participant_id)]


def scaled_subject(participant_id: str, params) -> tuple:
    """``(Subject, (SubjectModel, PathLayout))``: the subject and its scaled model, built once
    from its scale record for all the stage's tasks (``ScaleRecord.model``). A record that
    cannot be read, or whose model these params no longer give (the scale stage ran with
    others), excludes the subject with that reason."""
    try:
        scale = ScaleRecord.read(stage_file("scale", participant_id, ""))
        return scale.participant.subject(), scale.model(params)
    except RecordError as exc:
        raise Excluded(f"scale record: {exc}") from None


def solve_tasks(participant_id: str, params) -> dict[str, SolvedTask]:
    subject, scaled = scaled_subject(participant_id, params)  # once for the nine tasks
    table = pd.read_parquet(stage_file("ingest", participant_id, "tasks.parquet"))
    rows = table.set_index("task")
    out: dict[str, SolvedTask] = {}
    for posture, load in POSTURE_LOADS:
        name = task_name(posture, load)
        if name not in rows.index:
            out[name] = SolvedTask(error="no recording of this task")
            continue
        row = rows.loc[name]
        nemg = Nemg.from_columns(row)
        try:
            res = analyze_task(subject=subject, posture=posture, load_pct=float(load),
                               recruitment="emg-assisted", nemg=nemg.to_json(),
                               t11_flexion_deg=float(row["t11_deg"]),
                               s1_flexion_deg=float(row["s1_deg"]), params=params,
                               stability=False, scaled_model=scaled)
        except AnalysisError as exc:
            out[name] = SolvedTask(error=str(exc))
            continue
        out[name] = SolvedTask(result=res.to_dict(), record=equilibrium_record(res),
                               t11_deg=float(row["t11_deg"]), s1_deg=float(row["s1_deg"]),
                               ingest_flags=tuple(f for f in str(row["flags"]).split(";")
                                                  if f))
    return out


def run(target: Target, params) -> dict:
    pid = target.participant_id
    require_included(pid, "scale", "ingest")
    tasks = solve_tasks(pid, params)
    SolveRecord(pid, tasks).write(stage_file("solve", pid, "solve.json"))
    solved = [t for t, d in tasks.items() if d.solved]
    if not solved:
        raise Excluded("no task could be analysed: " +
                       "; ".join(f"{t}: {d.error}" for t, d in tasks.items()))
    return {"tasks": len(solved), "task_errors": {t: d.error for t, d in tasks.items()
                                                  if not d.solved},
            "ingest_flags": read_status("ingest", pid).get("flags", [])}


main = main_of(__name__)
