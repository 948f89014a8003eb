"""Reading a subject's MCAP into typed records for the viewer (docs/viewer.md).

The MCAP (``build/stability/sub-XX/sub-XX.mcap``, :mod:`pipeline.io.model_log` and
:mod:`pipeline.io.ingest_out`) holds the signals on the subject's session axis (the recordings
laid end to end) and, per analysed task, the model state stamped at the start of the task's first
recording. :func:`read_subject_log` reads it into a :class:`SubjectLog` (the trials, each analysed
task's :class:`TaskState` in time order, the signals); :func:`read_topics` gives any MCAP's
messages by topic (the frames and seated-vibration readers). An MCAP that cannot be shown is a
:class:`ViewerError` naming the file.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pipeline.errors import TrunkstabError
from pipeline.io.mcap_log import read_channel_metadata, read_mcap, read_mcap_metadata

__all__ = ["ViewerError", "TrialWindow", "TaskState", "SubjectLog", "read_topics",
           "read_subject_log"]


class ViewerError(TrunkstabError, ValueError):
    """An MCAP that cannot be shown; the message names the file."""


@dataclass(frozen=True)
class TrialWindow:
    task: str
    run: int
    file: str
    start_ns: int
    duration_s: float


@dataclass(frozen=True)
class TaskState:
    """One task's model state as logged (payloads of the five /model topics)."""

    name: str
    index: int  # position among the MCAP's tasks, in time order (the ``task`` timeline)
    time_ns: int
    segments: list[dict]
    muscles: list[dict]
    levels: list[dict]
    buckling: dict
    summary: dict


@dataclass
class SubjectLog:
    """What the viewer reads of one subject's MCAP (signals restricted to ``task`` if given)."""

    path: Path
    participant_id: str
    task: str | None
    trials: list[TrialWindow]
    tasks: dict[str, TaskState]  # analysed tasks, in time order
    emg_channels: list[str]
    raw_uv: dict[str, tuple[np.ndarray, np.ndarray]]  # channel -> (time ns, uV)
    nemg: dict[str, tuple[np.ndarray, np.ndarray]]  # channel -> (time ns, fraction of MVC)
    imu_deg: dict[str, tuple[np.ndarray, np.ndarray]]  # field (e.g. imu_c7_deg) -> (ns, deg)
    mvc_v: dict[str, float]
    metadata: list[tuple[str, dict[str, str]]]
    channel_metadata: dict[str, dict[str, str]]
    notes: list[str] = field(default_factory=list)


def _series(blocks: dict[str, list[tuple[np.ndarray, np.ndarray]]]
            ) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    out = {}
    for name, parts in blocks.items():
        t = np.concatenate([p[0] for p in parts]).astype(np.int64)
        v = np.concatenate([p[1] for p in parts]).astype(np.float64)
        order = np.argsort(t, kind="stable")
        out[name] = (t[order], v[order])
    return out


def read_topics(path: Path, *, kind: str, required: tuple[str, ...], written_by: str
                ) -> dict[str, list[tuple[int, dict]]]:
    """Every message of the MCAP ``path`` by topic, ``(log time ns, message)`` in file order;
    a damaged file or a missing ``required`` topic is a :class:`ViewerError` naming the
    ``kind`` of MCAP and the command that writes it (``written_by``)."""
    topics: dict[str, list[tuple[int, dict]]] = {}
    try:
        for topic, t_ns, msg in read_mcap(path):
            topics.setdefault(topic, []).append((int(t_ns), msg))
    except Exception as exc:  # the mcap reader raises several types on damaged files
        raise ViewerError(f"{path}: not a readable {kind} MCAP ({type(exc).__name__}: "
                          f"{exc})") from None
    missing = [t for t in required if not topics.get(t)]
    if missing:
        raise ViewerError(f"{path}: a {kind} MCAP without {', '.join(missing)} (written by "
                          f"{written_by}?)")
    return topics


def read_subject_log(path: str | Path, *, task: str | None = None) -> SubjectLog:
    """Read a subject MCAP. ``task``: keep only that task's model state and signals."""
    path = Path(path)
    if not path.is_file():
        raise ViewerError(f"{path}: no such MCAP file")
    try:
        metadata = read_mcap_metadata(path)
        channel_metadata = read_channel_metadata(path)
        messages = list(read_mcap(path))
    except ViewerError:
        raise
    except Exception as exc:  # the mcap reader raises several types on damaged files
        raise ViewerError(f"{path}: not a readable trunkstab MCAP ({type(exc).__name__}: "
                          f"{exc})") from None
    trials: list[TrialWindow] = []
    model: dict[str, dict] = {}
    model_time: dict[str, int] = {}
    raw: dict[str, list] = {}
    nemg: dict[str, list] = {}
    imu: dict[str, list] = {}
    ingest: dict | None = None
    raw_order: list[str] = []
    for topic, t_ns, msg in messages:
        if topic == "/trials":
            trials.append(TrialWindow(task=msg["task"], run=int(msg["run"]), file=msg["file"],
                                      start_ns=int(t_ns), duration_s=float(msg["duration_s"])))
        elif topic == "/ingest/summary":
            ingest = msg
        elif topic.startswith("/model/"):
            name = msg.get("task")
            if name is None:
                raise ViewerError(f"{path}: a {topic} message without a task field")
            if task is not None and name != task:
                continue
            model.setdefault(name, {})[topic] = msg
            model_time[name] = min(model_time.get(name, int(t_ns)), int(t_ns))
        elif topic in ("/emg/raw", "/emg/nemg", "/imu/inclination"):
            if task is not None and msg.get("task") != task:
                continue
            if topic == "/emg/raw":
                rate = float(msg["rate_hz"])
                for ch, values in msg["channels"].items():
                    if ch not in raw:
                        raw_order.append(ch)
                    v = np.asarray(values, dtype=np.float64)
                    times = int(t_ns) + np.rint(np.arange(v.size) * (1e9 / rate)).astype(np.int64)
                    raw.setdefault(ch, []).append((times, v))
            else:
                target = nemg if topic == "/emg/nemg" else imu
                for key, value in msg.items():
                    if key in ("task", "run", "t_s"):
                        continue
                    target.setdefault(key, []).append(
                        (np.array([t_ns], dtype=np.int64),
                         np.array([np.nan if value is None else value], dtype=np.float64)))
    if task is not None:
        trials = [t for t in trials if t.task == task]
        if not trials and task not in model:
            known = ", ".join(dict.fromkeys([t.task for t in _all_trials(messages)]
                                            + _model_tasks(messages)))
            raise ViewerError(f"{path}: no task '{task}' (tasks: {known or 'none'})")
    participant = None
    for name, data in metadata:
        if name == "trunkstab.subject" and data.get("participant_id"):
            participant = data["participant_id"]
    if participant is None and ingest is not None:
        participant = ingest.get("participant_id")
    notes = []
    if participant is None:
        participant = path.stem
        notes.append(f"no participant id in the MCAP: named after the file ({path.stem})")
    channels = list(ingest["channels"]) if ingest and ingest.get("channels") else raw_order
    channels = list(dict.fromkeys(channels + raw_order + list(nemg)))
    mvc = {c: float(m["value"]) for c, m in (ingest or {}).get("mvc", {}).items()
           if isinstance(m, dict) and m.get("value") is not None}
    all_model = _model_tasks(messages)
    tasks: dict[str, TaskState] = {}
    for name in sorted(model, key=lambda n: (model_time[n], n)):
        parts = model[name]
        missing = [t for t in ("/model/segments", "/model/muscles", "/model/levels",
                               "/model/buckling", "/model/summary") if t not in parts]
        if missing:
            raise ViewerError(f"{path}: task {name} lacks {', '.join(missing)}")
        tasks[name] = TaskState(
            name=name, index=all_model.index(name), time_ns=model_time[name],
            segments=parts["/model/segments"]["bodies"],
            muscles=parts["/model/muscles"]["muscles"], levels=parts["/model/levels"]["levels"],
            buckling=parts["/model/buckling"], summary=parts["/model/summary"])
    return SubjectLog(path=path, participant_id=participant, task=task, trials=trials,
                      tasks=tasks, emg_channels=channels, raw_uv=_series(raw),
                      nemg=_series(nemg), imu_deg=_series(imu), mvc_v=mvc, metadata=metadata,
                      channel_metadata=channel_metadata, notes=notes)


def _all_trials(messages) -> list[TrialWindow]:
    return [TrialWindow(task=m["task"], run=int(m["run"]), file=m["file"], start_ns=int(t),
                        duration_s=float(m["duration_s"]))
            for topic, t, m in messages if topic == "/trials"]


def _model_tasks(messages) -> list[str]:
    """The analysed tasks in time order (the ``task`` timeline's indices)."""
    first: dict[str, int] = {}
    for topic, t, m in messages:
        if topic == "/model/summary":
            first[m["task"]] = min(first.get(m["task"], int(t)), int(t))
    return sorted(first, key=lambda n: (first[n], n))
