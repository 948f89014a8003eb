"""The project's one path helper: every file name of the cohort layout is derived here.

Layout (BIDS-like entities: ``sub-<label>``, ``task-<posture><load>``, ``run-<n>``)::

    subjects/participants.tsv                     participant_id sex age_yr height_m mass_kg
    subjects/participants.json                    column descriptions (sidecar)
    subjects/sub-01/sub-01_task-shoulder10_run-1.c3d      one recording (C3D), or
    subjects/sub-01/sub-01_task-shoulder10_run-1_emg.tsv  + _emg.json       (BIDS-style TSV)
    subjects/sub-01/sub-01_task-shoulder10_run-1_motion.tsv + _motion.json
    subjects/sub-01/sub-01_truth.tsv, sub-01_truth_muscles.tsv, sub-01_truth.json
                                                  demo cohort only; no analysis stage reads them
    subjects/sub-01/sub-01_task-liftstoop05_run-1_frames.tsv   a lift trial: a frames table,
    subjects/sub-01/sub-01_task-liftsquat15_run-1_ik.mot       or OpenSim kinematics
    subjects/sub-01/sub-01_task-liftsquat15_run-1_emg.sto      (+ its EMG envelopes)
    subjects/sub-01/sub-01_task-liftsquat15_run-1_truth.tsv    demo cohort only (validate)

What the DVC stages write (``stage_file``/``stage_dir``; relative to the project root)::

    build/scale/sub-01.json                       scaled model summary + status
    build/ingest/sub-01/                          ingest outputs + sub-01_status.json
    build/solve/sub-01/                           sub-01_solve.json + sub-01_status.json
    build/stability/sub-01/                       sub-01_stability.json + status + sub-01.mcap
    build/lift/sub-01/                            per lift trial its results TSV and MCAP,
                                                  sub-01_lift.json + status
    reports/cohort_results.csv, reports/exclusions.csv, reports/validation.json,
    reports/report.html, reports/metrics.json
"""

from __future__ import annotations

import re
from pathlib import Path

BUILD = Path("build")
REPORTS = Path("reports")
SUBJECTS = Path("subjects")

__all__ = ["BUILD", "REPORTS", "SUBJECTS", "stage_dir", "stage_file", "status_file",
           "report_file",
           "participants_file", "participants_sidecar", "subject_dir", "trial_stem",
           "trial_file", "truth_file", "truth_muscles_file", "truth_sidecar", "ingest_dir",
           "ingest_file", "TRIAL_RE", "LIFT_RE", "LIFT_KINDS", "lift_file", "find_lift_trials"]

TRIAL_RE = re.compile(r"^(?P<sub>sub-[A-Za-z0-9]+)_task-(?P<task>[A-Za-z0-9]+)_run-(?P<run>\d+)"
                      r"(?P<suffix>_emg|_motion)?\.(?P<ext>c3d|tsv)$")


# Lift trials (docs/frames.md): a frames table (.tsv/.csv), or OpenSim kinematics (.mot) with
# optional EMG envelopes (.sto); the demo cohort adds its truth (.tsv). The EMG is .sto only:
# an _emg.tsv would be taken by ingestion for a recording (TRIAL_RE).
LIFT_RE = re.compile(r"^(?P<sub>sub-[A-Za-z0-9]+)_task-(?P<task>lift[A-Za-z0-9]+)_run-"
                     r"(?P<run>\d+)_(?P<kind>frames|ik|emg|truth)\.(?P<ext>tsv|csv|mot|sto)$")
LIFT_KINDS = {"frames": ("tsv", "csv"), "ik": ("mot",), "emg": ("sto",), "truth": ("tsv",)}


def lift_file(root: str | Path, participant_id: str, task: str, run: int, kind: str,
              ext: str | None = None) -> Path:
    """``kind``: frames (.tsv, or ``ext`` csv), ik (.mot), emg (.sto), truth (.tsv)."""
    if kind not in LIFT_KINDS:
        raise ValueError(f"lift file kind '{kind}'")
    ext = ext or LIFT_KINDS[kind][0]
    return subject_dir(root, participant_id) / \
        f"{trial_stem(participant_id, task, run)}_{kind}.{ext}"


def find_lift_trials(subject_dir_: str | Path, participant_id: str
                     ) -> dict[tuple[str, int], dict[str, Path]]:
    """``{(task, run): {kind: path}}`` of the lift trials in a subject directory (files whose
    extension does not suit their kind are left out)."""
    found: dict[tuple[str, int], dict[str, Path]] = {}
    directory = Path(subject_dir_)
    if not directory.is_dir():
        return found
    for path in sorted(directory.iterdir()):
        m = LIFT_RE.match(path.name)
        if not m or m.group("sub") != participant_id or \
                m.group("ext") not in LIFT_KINDS[m.group("kind")]:
            continue
        found.setdefault((m.group("task"), int(m.group("run"))), {})[m.group("kind")] = path
    return dict(sorted(found.items()))


def participants_file(root: str | Path) -> Path:
    return Path(root) / "participants.tsv"


def participants_sidecar(root: str | Path) -> Path:
    return Path(root) / "participants.json"


def subject_dir(root: str | Path, participant_id: str) -> Path:
    return Path(root) / participant_id


def trial_stem(participant_id: str, task: str, run: int) -> str:
    return f"{participant_id}_task-{task}_run-{run}"


def trial_file(root: str | Path, participant_id: str, task: str, run: int,
               kind: str = "c3d") -> Path:
    """``kind``: ``c3d``, ``emg`` / ``motion`` (TSV) or ``emg.json`` / ``motion.json``."""
    stem = trial_stem(participant_id, task, run)
    base = subject_dir(root, participant_id)
    if kind == "c3d":
        return base / f"{stem}.c3d"
    if kind in ("emg", "motion"):
        return base / f"{stem}_{kind}.tsv"
    if kind in ("emg.json", "motion.json"):
        return base / f"{stem}_{kind}"
    raise ValueError(f"trial kind '{kind}'")


def truth_file(root: str | Path, participant_id: str) -> Path:
    return subject_dir(root, participant_id) / f"{participant_id}_truth.tsv"


def truth_muscles_file(root: str | Path, participant_id: str) -> Path:
    return subject_dir(root, participant_id) / f"{participant_id}_truth_muscles.tsv"


def truth_sidecar(root: str | Path, participant_id: str) -> Path:
    return subject_dir(root, participant_id) / f"{participant_id}_truth.json"


def ingest_dir(root: str | Path, participant_id: str) -> Path:
    """Per-subject output directory under ``root`` (``trunkstab ingest --out``; every
    per-subject stage under ``build/<stage>``)."""
    return Path(root) / participant_id


def ingest_file(root: str | Path, participant_id: str, what: str) -> Path:
    """``what``: ``tasks.parquet``, ``channels.parquet``, ``mvc.parquet``, ``ingest.json``,
    ``signals.mcap``."""
    return ingest_dir(root, participant_id) / f"{participant_id}_{what}"


def stage_dir(stage: str, participant_id: str, root: str | Path = ".") -> Path:
    """Per-subject output directory of a per-subject stage (ingest, solve, stability)."""
    return ingest_dir(Path(root) / BUILD / stage, participant_id)


def stage_file(stage: str, participant_id: str, what: str, root: str | Path = ".") -> Path:
    """``build/<stage>/sub-XX/sub-XX_<what>``; scale writes ``build/scale/sub-XX.json``."""
    if stage == "scale":
        return Path(root) / BUILD / "scale" / f"{participant_id}.json"
    return ingest_file(Path(root) / BUILD / stage, participant_id, what)


def status_file(stage: str, participant_id: str, root: str | Path = ".") -> Path:
    """Where a per-subject stage records ok / excluded (the scale stage: inside its JSON)."""
    if stage == "scale":
        return stage_file("scale", participant_id, "", root)
    return stage_file(stage, participant_id, "status.json", root)


def report_file(name: str, root: str | Path = ".") -> Path:
    return Path(root) / REPORTS / name
