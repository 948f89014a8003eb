"""The typed records between the stages (pipeline/records.py): each reads back what it wrote,
byte for byte; a missing key is an error naming the file and the key; nEMG keeps one form and
the electrode order; a scale record refuses to stand for a model built with other params."""

import json

import pytest

from pipeline.analysis import analyze_task, equilibrium_record, subject_model
from pipeline.anatomy.subject import Subject
from pipeline.cohort import COLUMNS, task_row
from pipeline.config import merge_params
from pipeline.records import (
    Nemg,
    ParticipantRecord,
    RecordError,
    ScaleRecord,
    SolvedTask,
    SolveRecord,
    StabilityRecord,
    StabilityTask,
)
from pipeline.vocabulary import ELECTRODES

PARTICIPANT = ParticipantRecord("sub-07", "M", 41.8, 1.73, 75.1)
NEMG = {e: 0.01 * (k + 1) for k, e in enumerate(ELECTRODES)}


@pytest.fixture(scope="module")
def analysis():
    return analyze_task(subject=PARTICIPANT.subject(), posture="shoulder", load_pct=5.0,
                        nemg=NEMG, t11_flexion_deg=4.0, s1_flexion_deg=1.0,
                        params=merge_params(None))


def _dumps(d) -> str:
    return json.dumps(d, indent=1)


def test_nemg_has_one_form_in_electrode_order():
    n = Nemg(dict(reversed(list(NEMG.items()))))
    assert list(n) == list(ELECTRODES) and n.to_json() == NEMG
    cols = n.to_columns()
    assert list(cols) == [f"nemg_{e}" for e in ELECTRODES]
    assert Nemg.from_columns({**cols, "task": "x"}) == n
    with pytest.raises(RecordError, match="missing electrode"):
        Nemg({e: 0.1 for e in ELECTRODES[1:]})
    with pytest.raises(RecordError, match="unknown electrode.*nope"):
        Nemg({**NEMG, "nope": 0.1})


def test_scale_record_reads_back_and_rebuilds_its_model(tmp_path):
    params = merge_params(None)
    model, _ = subject_model(PARTICIPANT.subject(), params)
    rec = ScaleRecord(status_record={"status": "ok", "reason": ""}, participant=PARTICIPANT,
                      summary=ScaleRecord.summarise(model))
    path = tmp_path / "sub-07.json"
    rec.write(path)
    back = ScaleRecord.read(path)
    assert back == rec and _dumps(back.to_json()) == _dumps(json.loads(path.read_text()))
    assert list(rec.to_json())[:2] == ["participant", "length_scale"]
    rebuilt, _ = back.model(params)
    assert ScaleRecord.summarise(rebuilt) == rec.summary
    other = merge_params({"model": {"sigma_max_pa": 5.0e5}})
    with pytest.raises(RecordError, match="differs from the scale stage's.*max_force_by_group"):
        back.model(other)
    excluded = ScaleRecord(status_record={"status": "excluded", "reason": "scale: x"})
    assert excluded.to_json() == {"status_record": excluded.status_record}
    with pytest.raises(RecordError, match="excluded at scaling"):
        excluded.model(params)


def test_a_missing_key_names_the_file_and_the_key(tmp_path):
    path = tmp_path / "sub-07_solve.json"
    path.write_text(json.dumps({"participant_id": "sub-07", "tasks": {
        "shoulder05": {"result": {}, "record": {}, "t11_deg": 1.0, "s1_deg": 0.0}}}))
    with pytest.raises(RecordError, match=r"sub-07_solve\.json: shoulder05: missing key\(s\) "
                       "ingest_flags"):
        SolveRecord.read(path)
    path.write_text("{broken")
    with pytest.raises(RecordError, match="cannot read"):
        SolveRecord.read(path)
    with pytest.raises(RecordError, match="participant: missing key.*mass_kg"):
        ScaleRecord.from_json({"status_record": {}, "participant": {"participant_id": "x"},
                               **dict.fromkeys(("length_scale", "muscle_area_scale",
                                                "disc_area_scale", "segment_mass_kg",
                                                "arm_mass_kg", "max_force_by_group_n"), 1)})


def test_solve_and_stability_records_read_back_byte_for_byte(analysis, tmp_path):
    solved = SolvedTask(result=analysis.to_dict(), record=equilibrium_record(analysis),
                        t11_deg=4.0, s1_deg=1.0, ingest_flags=("hum:x",))
    rec = SolveRecord("sub-07", {"shoulder05": solved,
                                 "l5s100": SolvedTask(error="no recording of this task")})
    path = tmp_path / "solve.json"
    rec.write(path)
    text = path.read_text()
    back = SolveRecord.read(path)
    assert back == rec and back.tasks["shoulder05"].nemg == Nemg(NEMG)
    back.write(tmp_path / "again.json")
    assert (tmp_path / "again.json").read_text() == text
    assert not back.tasks["l5s100"].solved and back.tasks["l5s100"].nemg is None
    d = analysis.to_dict()
    stab = StabilityRecord("sub-07", 70.0, 5.0, {"shoulder05": StabilityTask.from_analysis(d)})
    stab.write(tmp_path / "stab.json")
    assert StabilityRecord.read(tmp_path / "stab.json") == stab
    row = task_row(participant=PARTICIPANT, task="shoulder05", solved=back.tasks["shoulder05"],
                   stability=stab.tasks["shoulder05"])
    assert list(row) == list(COLUMNS)
    assert row["participant_id"] == "sub-07" and row["ingest_flags"] == "hum:x"
    assert [row[f"nemg_{e}"] for e in ELECTRODES] == [NEMG[e] for e in ELECTRODES]
    assert row["sm_hand_n"] == d["sm_hand_n"] and row["t11_deg"] == 4.0


def test_a_record_needs_a_subject_it_can_build():
    with pytest.raises(ValueError):
        ParticipantRecord("sub-08", "X", 30.0, 1.7, 70.0).subject()
    assert PARTICIPANT.subject() == Subject(sex="M", age_yr=41.8, height_m=1.73, mass_kg=75.1)


def test_a_stale_or_broken_scale_record_excludes_the_subject_with_its_reason(tmp_path,
                                                                            monkeypatch):
    """The stages that model a subject build it once from the scale record: a record made
    with other params (the scale stage not re-run) or one that cannot be read excludes the
    subject with the reason, not as an internal error."""
    from pipeline.paths import stage_file
    from stages.common import Excluded
    from stages.solve import scaled_subject

    monkeypatch.chdir(tmp_path)
    params = merge_params(None)
    model, _ = subject_model(PARTICIPANT.subject(), merge_params(
        {"model": {"sigma_max_pa": 5.0e5}}))
    path = stage_file("scale", "sub-07", "")
    path.parent.mkdir(parents=True)
    ScaleRecord(status_record={"status": "ok", "reason": ""}, participant=PARTICIPANT,
                summary=ScaleRecord.summarise(model)).write(path)
    with pytest.raises(Excluded, match="scale record: sub-07: the model built now differs"):
        scaled_subject("sub-07", params)
    subject, (rebuilt, _) = scaled_subject("sub-07", merge_params(
        {"model": {"sigma_max_pa": 5.0e5}}))
    assert subject == PARTICIPANT.subject() and ScaleRecord.summarise(rebuilt) == \
        ScaleRecord.summarise(model)
    path.write_text("{")
    with pytest.raises(Excluded, match=r"scale record: .*sub-07\.json: cannot read"):
        scaled_subject("sub-07", params)
