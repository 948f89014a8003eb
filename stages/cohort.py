"""Cohort table: one row per included subject-task, and every exclusion with its reason.

Inputs: per participant ``build/stability/sub-XX/`` and ``build/solve/sub-XX/`` (results and
status records, which carry upstream exclusions), ``build/scale/sub-XX.json`` (read as the
records of ``pipeline/records.py``),
``build/lift/sub-XX/``, ``subjects/participants.tsv``. Outputs: ``reports/cohort_results.csv``
(columns: ``pipeline.cohort.COLUMNS``), ``reports/exclusions.csv`` (participant_id, task,
stage, reason; task empty when the whole subject is excluded) and ``reports/lift_summary.csv``
(one row per lift trial: ``pipeline.cohort.LIFT_SUMMARY_COLUMNS``).
"""

from __future__ import annotations

import json

import pandas as pd

from pipeline.cohort import COLUMNS, LIFT_SUMMARY_COLUMNS, task_row
from pipeline.io.atomic import atomic_path
from pipeline.paths import SUBJECTS, participants_file, report_file, stage_dir, stage_file
from pipeline.records import ScaleRecord, SolveRecord, StabilityRecord
from stages.common import COHORT, Target, main_of, read_status

SCOPE = COHORT
PARAMS: tuple[str, ...] = ()


def inputs(target: Target) -> list:
    return [participants_file(SUBJECTS)] + [
        p for pid in target.participant_ids for p in (stage_dir("stability", pid),
                                                      stage_dir("solve", pid),
                                                      stage_file("scale", pid, ""),
                                                      stage_dir("lift", pid))]


def outputs(target: Target) -> list:
    return [report_file("cohort_results.csv"), report_file("exclusions.csv"),
            report_file("lift_summary.csv")]


def lift_rows(pid: str) -> list[dict]:
    """The subject's lift trials (reports/lift_summary.csv rows; none when excluded)."""
    if read_status("lift", pid)["status"] != "ok":
        return []
    trials = json.loads(stage_file("lift", pid, "lift.json").read_text())["trials"]
    rows = []
    for entry in trials.values():
        row = {k: entry.get(k) for k in LIFT_SUMMARY_COLUMNS}
        row["participant_id"] = pid
        row["error"] = entry.get("error") or ""
        rows.append(row)
    return rows


def _csv(df: pd.DataFrame, path) -> None:
    with atomic_path(path) as tmp:
        df.to_csv(tmp, index=False, float_format="%.10g")


def run(target: Target, params) -> tuple[pd.DataFrame, pd.DataFrame]:
    rows, excluded, lifts = [], [], []
    for pid in sorted(target.participant_ids):
        lifts += lift_rows(pid)
        status = read_status("stability", pid)
        if status["status"] != "ok":
            stage = status["reason"].split(":", 1)[0]
            excluded.append({"participant_id": pid, "task": "", "stage": stage,
                             "reason": status["reason"]})
            continue
        participant = ScaleRecord.read(stage_file("scale", pid, "")).participant
        solved = SolveRecord.read(stage_file("solve", pid, "solve.json")).tasks
        stab = StabilityRecord.read(stage_file("stability", pid, "stability.json")).tasks
        for task, entry in solved.items():
            if not entry.solved:
                excluded.append({"participant_id": pid, "task": task, "stage": "solve",
                                 "reason": entry.error})
                continue
            rows.append(task_row(participant=participant, task=task, solved=entry,
                                 stability=stab.get(task)))
    table = pd.DataFrame(rows, columns=list(COLUMNS))
    exclusions = pd.DataFrame(excluded, columns=["participant_id", "task", "stage", "reason"])
    _csv(table, report_file("cohort_results.csv"))
    _csv(exclusions, report_file("exclusions.csv"))
    _csv(pd.DataFrame(lifts, columns=list(LIFT_SUMMARY_COLUMNS)),
         report_file("lift_summary.csv"))
    return table, exclusions


def summary(target: Target, result: tuple[pd.DataFrame, pd.DataFrame]) -> str:
    table, exclusions = result
    return (f"cohort: {table['participant_id'].nunique()} subjects, {len(table)} "
            f"subject-tasks; {len(exclusions)} exclusion(s)")


main = main_of(__name__)
