"""A subject recording as a rerun stream and an .rrd file (docs/viewer.md).

:func:`open_recording` opens the stream (deterministic id), :func:`write_rrd` saves a stream to an
.rrd atomically (shared with the frames and seated-vibration viewers), :func:`save_recording`
reads the MCAP (:mod:`pipeline.viewer.read`), logs it (:mod:`pipeline.viewer.log`) and writes it
with its default blueprint (:mod:`pipeline.viewer.blueprint`).
"""

from __future__ import annotations

from pathlib import Path

import rerun as rr

from pipeline.viewer.blueprint import default_blueprint
from pipeline.viewer.log import log_subject
from pipeline.viewer.read import SubjectLog, read_subject_log

__all__ = ["APPLICATION_ID", "open_recording", "write_rrd", "save_recording"]

APPLICATION_ID = "trunkstab"


def _recording_id(log: SubjectLog) -> str:
    return f"{log.participant_id}" + (f"-{log.task}" if log.task else "")


def open_recording(log: SubjectLog) -> rr.RecordingStream:
    """A recording stream for ``log`` (deterministic id; no automatic properties)."""
    return rr.RecordingStream(APPLICATION_ID, recording_id=_recording_id(log),
                              send_properties=False)


def write_rrd(rec: rr.RecordingStream, rrd: str | Path, *, blueprint, log_into):
    """Save ``rec`` to ``rrd`` (atomically) with ``blueprint`` as its default, logging
    ``log_into(rec)`` into it; returns what ``log_into`` returns (the subject, frames and
    seated-vibration recordings share this)."""
    from pipeline.io.atomic import atomic_path

    with atomic_path(rrd) as tmp:
        rec.save(tmp, default_blueprint=blueprint)
        out = log_into(rec)
        rec.flush()
        rec.disconnect()
    return out


def save_recording(mcap: str | Path, rrd: str | Path, *, task: str | None = None,
                   params: dict | None = None) -> SubjectLog:
    """Read ``mcap`` and write the recording with its default blueprint to ``rrd``
    (atomically)."""
    from pipeline.config import merge_params

    log = read_subject_log(mcap, task=task)
    params = params if params is not None else merge_params(None)
    log.notes = write_rrd(open_recording(log), rrd, blueprint=default_blueprint(log),
                          log_into=lambda rec: log_subject(rec, log, params=params))
    return log
