"""Scale: each participant's subject-specific model from the reference model (Fig. S1).

Inputs: ``subjects/participants.tsv``, params ``model`` and ``scaling``. Outputs:
``build/scale/sub-XX.json`` per participant (``pipeline.records.ScaleRecord``):
anthropometrics, scale factors, segment masses, muscle strength per group, and the status
record (a row that is not a valid subject is excluded here with its reason).
"""

from __future__ import annotations

from pipeline.analysis import subject_model
from pipeline.paths import SUBJECTS, stage_file
from pipeline.records import ParticipantRecord, ScaleRecord
from stages.common import COHORT, Excluded, Target, cohort, guarded, main_of

SCOPE = COHORT
PARAMS = ("model", "scaling")


def inputs(target: Target) -> list:
    return [SUBJECTS / "participants.tsv"]


def outputs(target: Target) -> list:
    return [stage_file("scale", pid, "") for pid in target.participant_ids]


def _participant(participant) -> ParticipantRecord:
    s = participant.subject
    return ParticipantRecord(participant_id=participant.participant_id, sex=s.sex,
                             age_yr=s.age_yr, height_m=s.height_m, mass_kg=s.mass_kg)


def _scaled(participant, params) -> ScaleRecord:
    """The subject's record: the scaled model's summary and the status record (excluded:
    the status record alone)."""
    summary: dict = {}
    record = guarded("scale", participant.participant_id, lambda: summary.update(
        ScaleRecord.summarise(subject_model(participant.subject, params)[0])))
    if not summary:
        return ScaleRecord(status_record=record)
    return ScaleRecord(status_record=record, participant=_participant(participant),
                       summary=summary)


def _bad_row(reason: str):
    raise Excluded(reason)  # a row of participants.tsv that is not a valid subject


def run(target: Target, params) -> dict[str, str]:
    participants, bad = cohort()
    status = {}
    for p in participants:
        rec = _scaled(p, params)
        rec.write(stage_file("scale", p.participant_id, ""))
        status[p.participant_id] = rec.status_record["reason"] or "ok"
    for pid, reason in bad.items():
        record = guarded("scale", pid, lambda reason=reason: _bad_row(reason))
        ScaleRecord(status_record=record).write(stage_file("scale", pid, ""))
        status[pid] = record["reason"]
    return status


def summary(target: Target, status: dict[str, str]) -> str:
    return (f"scale: {sum(v == 'ok' for v in status.values())} ok, "
            f"{sum(v != 'ok' for v in status.values())} excluded")


main = main_of(__name__)
