"""Stability: buckling margins (hands, T1), critical q, frequencies and trunk stiffness.

Inputs: ``build/solve/sub-XX/`` (the solved equilibria, rebuilt exactly without re-solving),
``build/scale/sub-XX.json``, ``build/ingest/sub-XX/`` (the signals MCAP), params ``model``,
``scaling``, ``stability``. Outputs: ``build/stability/sub-XX/sub-XX_stability.json``
(``pipeline.records.StabilityRecord``), the status record and ``sub-XX.mcap``: the subject's
one MCAP file, holding the ingested signals and, per task, the model state (segment poses,
muscle forces and paths, level loads, buckling and vibration modes).
"""

from __future__ import annotations

from pipeline.analysis import add_stability, restore_analysis
from pipeline.io.mcap_log import McapLog, read_mcap
from pipeline.io.model_log import log_model_state
from pipeline.paths import stage_dir, stage_file
from pipeline.records import SolveRecord, StabilityRecord, StabilityTask
from stages.common import SUBJECT, Target, main_of, require_included
from stages.solve import scaled_subject

SCOPE = SUBJECT
PARAMS = ("model", "scaling", "equilibrium.rhythm_prior", "stability")


def inputs(target: Target) -> list:
    pid = target.participant_id
    return [stage_dir("solve", pid), stage_file("scale", pid, ""), stage_dir("ingest", pid)]


def outputs(target: Target) -> list:
    return [stage_dir("stability", target.participant_id)]


def _task_starts_ns(participant_id: str) -> dict[str, int]:
    starts: dict[str, int] = {}
    signals = stage_file("ingest", participant_id, "signals.mcap")
    for _, t_ns, msg in read_mcap(signals, topics=["/trials"]):
        starts.setdefault(msg["task"], t_ns)
    return starts


def run(target: Target, params) -> dict:
    participant_id = target.participant_id
    require_included(participant_id, "solve")
    subject, scaled = scaled_subject(participant_id, params)  # once for all its tasks
    solved = SolveRecord.read(stage_file("solve", participant_id, "solve.json"))
    q, q_st = params["stability"]["q"], params["stability"]["q_stiffness"]
    starts = _task_starts_ns(participant_id)
    results = {}
    mcap = stage_file("stability", participant_id, "").with_name(f"{participant_id}.mcap")
    with McapLog(mcap) as log:
        log.copy_from(stage_file("ingest", participant_id, "signals.mcap"))
        for task, entry in solved.tasks.items():
            if not entry.solved:
                continue
            analysis = add_stability(restore_analysis(subject=subject, record=entry.record,
                                                      params=params, scaled_model=scaled),
                                     q=q, q_stiffness=q_st)
            d = analysis.to_dict()
            if d["l5s1_compression_n"] != entry.result["l5s1_compression_n"]:
                raise RuntimeError(f"{task}: the rebuilt equilibrium differs from the "
                                   "solved one")
            results[task] = StabilityTask.from_analysis(d)
            log_model_state(log, analysis, time_ns=starts.get(task, 0))
    StabilityRecord(participant_id, q, q_st, results).write(
        stage_file("stability", participant_id, "stability.json"))
    return {"tasks": len(results)}


main = main_of(__name__)
