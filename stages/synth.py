"""Synthesise the demo cohort: each subject's recordings and truth (docs/signals.md).

Inputs: ``subjects/participants.tsv`` (committed), params ``synth``. Outputs:
``subjects/sub-XX/`` per participant (recordings, truth files; the lift
trials of ``synth_cohort.yaml: lifts`` with their truth; for the subjects of
``synth_cohort.yaml: driver_study`` also the one-difference-at-a-time table).

The recordings are treated as *recorded data* once made: a subject whose directory holds a
complete set made with the same key (seed, its row, the simulator's data and code) is left
alone, so a raw file edited or corrupted by hand stays as it is and only that subject's
downstream stages re-run. The key is kept in ``build/synth/sub-XX.json`` (not in the
recordings' directory, whose hash is what the subject's ingest stage depends on). Delete a
subject's directory to regenerate it. The model behind the
truth always uses the packaged default parameters (the "real world" does not change when the
analysis assumptions in params.yaml do).
"""

from __future__ import annotations

import hashlib
import json
import sys
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context
from pathlib import Path

from pipeline.config import merge_params
from pipeline.io.atomic import write_json_atomic
from pipeline.paths import BUILD, SUBJECTS, lift_file, subject_dir, trial_file, truth_file
from pipeline.synth import driver_subjects, lift_tasks, synth_data, synthesize_subject
from pipeline.synth.recovery import drivers_path
from pipeline.vocabulary import HOLD_TASKS, MVC_TASKS
from stages.common import COHORT, Target, cohort, main_of
from stages.deps import code_deps

SCOPE = COHORT
DEMO_ONLY = True  # not in a lab's pipeline (stages/dag.py --lab): subjects/ are recorded data
PARAMS = ("synth.seed", "synth.workers")
LEGACY_MANIFEST = ".synth.json"  # where the key was kept before (inside the output)


def manifest_file(participant_id: str) -> Path:
    """The key a subject's recordings were made with, kept outside the recordings' directory
    (``build/synth/sub-XX.json``): the directory holds only the recorded data, so its hash,
    which the subject's ingest stage depends on, changes only when a recording does, not when
    an edit of the simulator's code remakes the same bytes."""
    return BUILD / "synth" / f"{participant_id}.json"


def inputs(target: Target) -> list[Path]:
    return [SUBJECTS / "participants.tsv"]


def outputs(target: Target) -> list:
    return [subject_dir(SUBJECTS, pid) for pid in target.participant_ids]


OUT_OPTIONS = {"persist": True}  # the recordings are data once made (see above)


def simulator_code() -> list[str]:
    """What a subject's recordings are made with: the pipeline/ part of this stage's derived
    code deps (the simulator, the mechanics and stability analysis the truth runs, the data
    files they read), not the stage wrappers (an edit there does not remake the recordings)."""
    return [f for f in code_deps(__name__) if f.startswith("pipeline/")]


def _code_hash(root: Path) -> str:
    h = hashlib.sha1()
    for entry in simulator_code():
        h.update(entry.encode())
        h.update((root / entry).read_bytes())
    return h.hexdigest()


def _key(seed: int, index: int, participant, code: str) -> str:
    s = participant.subject
    row = f"{participant.participant_id}:{s.sex}:{s.age_yr}:{s.height_m}:{s.mass_kg}"
    data = json.dumps(synth_data(), sort_keys=True)
    return hashlib.sha1(f"{seed}|{index}|{row}|{data}|{code}".encode()).hexdigest()


def _expected_files(pid: str) -> list[Path]:
    runs = range(1, synth_data()["timing"]["runs"] + 1)
    drivers = [drivers_path(SUBJECTS, pid)] if pid in driver_subjects(synth_data()) else []
    lifts = [lift_file(SUBJECTS, pid, task, 1, kind) for task, fmt in lift_tasks(synth_data())
             for kind in (("frames",) if fmt == "frames" else ("ik", "emg")) + ("truth",)]
    return [trial_file(SUBJECTS, pid, t, r) for t in HOLD_TASKS + MVC_TASKS for r in runs] + \
        [truth_file(SUBJECTS, pid)] + drivers + lifts


def _up_to_date(pid: str, key: str) -> bool:
    manifest = manifest_file(pid)
    try:
        if json.loads(manifest.read_text())["key"] != key:
            return False
    except (OSError, ValueError, KeyError):
        return False
    return all(p.exists() for p in _expected_files(pid))


def _make(job) -> str:
    participant, index, key, seed = job
    model_params = merge_params(None)  # the truth's physiology: always the defaults
    model_params["synth"]["seed"] = seed
    synthesize_subject(SUBJECTS, participant, index, params=model_params)
    pid = participant.participant_id
    (subject_dir(SUBJECTS, pid) / LEGACY_MANIFEST).unlink(missing_ok=True)
    write_json_atomic(manifest_file(pid),
                      {"key": key, "note": f"made by stages/synth.py; delete "
                                           f"{subject_dir(SUBJECTS, pid)} to regenerate"})
    return participant.participant_id


def run(target: Target, params) -> list[str]:
    seed = params["synth"]["seed"]
    participants, bad = cohort()
    for pid, reason in bad.items():
        print(f"synth: {pid} skipped: {reason}", file=sys.stderr)
        subject_dir(SUBJECTS, pid).mkdir(parents=True, exist_ok=True)
    code = _code_hash(Path("."))
    jobs = []
    for k, p in enumerate(participants, start=1):
        key = _key(seed, k, p, code)
        if not _up_to_date(p.participant_id, key):
            jobs.append((p, k, key, seed))
    workers = max(1, min(params["synth"]["workers"], len(jobs)))
    if workers == 1:
        made = [_make(j) for j in jobs]
    else:
        with ProcessPoolExecutor(max_workers=workers, mp_context=get_context("fork")) as pool:
            made = list(pool.map(_make, jobs))
    return made


def summary(target: Target, made: list[str]) -> str:
    return (f"synth: {len(made)} subject(s) generated, "
            f"{len(cohort()[0]) - len(made)} already up to date")


main = main_of(__name__)
