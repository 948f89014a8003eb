"""Ingestion of one subject's recordings: nEMG of the seven electrodes and T11/S1 rotations.

Seed 003's chain (section 2.1), every number from ``params["signals"]``:

1. EMG in volts; zero-lag Butterworth band-pass (30-450 Hz), full-wave rectification, zero-lag
   low-pass envelope (2.5 Hz); IMU inclinations zero-lag low-pass (3 Hz).
2. Each channel is normalised by its maximum envelope over all MVC trials (both runs of each of
   ``ingest.mvc_tasks``; samples within ``mvc_edge_s`` of a trial's ends are not candidates).
3. A hold's value is the mean over its steady window (``signals.hold``); left and right are
   averaged, then the runs.
4. T11 and S1 rotations: the window means of the filtered inclinations, minus those of the
   subject's ``stand`` trial (runs averaged), flexion positive.

Errors (:class:`IngestError`): a missing MVC or ``stand`` trial, a recording that does not load
(see :mod:`pipeline.io.trials`), a flat channel, clipping above ``clip_error_fraction``, a hold
shorter than its window, a channel with no positive MVC envelope. Every problem of the subject is
collected in one pass and reported together (``IngestError.problems``, one line each naming the
file and the channel, channel names as the label map gives them). Flags (kept in the result,
the subject goes on): clipping above ``clip_flag_fraction``, mains hum, task nEMG above
``nemg_flag``, a task with a single run, a hold task with no recording.

The result's processing record (``processing`` in the JSON) is measured from the filter designs
the chain applied (:mod:`pipeline.signals.chain`), not copied from the parameters.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pipeline.errors import TrunkstabError
from pipeline.io.trials import IMU_CHANNELS, Trial, TrialError, load_label_map, load_trial
from pipeline.paths import TRIAL_RE
from pipeline.signals.chain import SignalChain
from pipeline.signals.emg import channel_quality
from pipeline.signals.filters import Channels
from pipeline.vocabulary import ELECTRODES, HOLD_TASKS, parse_task

__all__ = ["IngestError", "TrialSignals", "IngestResult", "find_trials", "ingest_subject"]


class IngestError(TrunkstabError, ValueError):
    """A subject whose recordings cannot be ingested.

    ``problems``: one line per problem, each naming the file and the channel; ``str()`` is the
    one problem, or ``N problems: first; second; ...`` on one line."""

    def __init__(self, *problems: str):
        self.problems = list(problems)
        text = problems[0] if len(problems) == 1 else \
            f"{len(problems)} problems: " + "; ".join(problems)
        super().__init__(text)


@dataclass
class TrialSignals:
    """What the MCAP log and the viewer need of one recording."""

    task: str
    run: int
    path: Path
    raw_v: Channels
    envelope_v: Channels
    imu_deg: Channels


@dataclass
class IngestResult:
    participant_id: str
    tasks: dict[str, dict]
    mvc: dict[str, dict]
    channels: list[str]
    params: dict
    missing_tasks: list[str] = field(default_factory=list)
    trials: list[TrialSignals] = field(default_factory=list)
    channel_rows: list[dict] = field(default_factory=list)

    def to_dict(self) -> dict:
        return {"participant_id": self.participant_id, "tasks": self.tasks, "mvc": self.mvc,
                "channels": self.channels, "missing_tasks": self.missing_tasks,
                "processing": self.params}


def find_trials(subject_dir: str | Path, participant_id: str) -> dict[str, dict[int, Path]]:
    """``{task: {run: path}}`` of the recordings in ``subject_dir`` (C3D preferred over TSV)."""
    found: dict[str, dict[int, Path]] = {}
    for path in sorted(Path(subject_dir).iterdir()):
        m = TRIAL_RE.match(path.name)
        if not m or m.group("sub") != participant_id or m.group("suffix") == "_motion":
            continue
        runs = found.setdefault(m.group("task"), {})
        run = int(m.group("run"))
        if run not in runs or path.suffix == ".c3d":
            runs[run] = path
    return found


def _window(ch: Channels, *, start_s: float, duration_s: float, path: Path) -> slice:
    i0 = int(round(start_s * ch.rate_hz))
    i1 = i0 + int(round(duration_s * ch.rate_hz))
    if i1 > ch.n_samples:
        raise IngestError(f"{path}: the hold lasts {ch.duration_s:.2f} s, shorter than the "
                          f"steady window {start_s:g}-{start_s + duration_s:g} s "
                          "(signals.hold)")
    return slice(i0, i1)


def _hold_means(ts: TrialSignals, hold: dict, ref: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(nEMG per channel, mean inclination per IMU channel) over the steady window."""
    w = _window(ts.envelope_v, start_s=hold["window_start_s"],
                duration_s=hold["window_duration_s"], path=ts.path)
    wi = _window(ts.imu_deg, start_s=hold["window_start_s"],
                 duration_s=hold["window_duration_s"], path=ts.path)
    return ts.envelope_v.data[:, w].mean(axis=1) / ref, ts.imu_deg.data[:, wi].mean(axis=1)


def _process(trial: Trial, task: str, run: int, sig: dict,
             chain: SignalChain) -> tuple[TrialSignals, list[dict]]:
    limits = sig["quality"]
    quality = channel_quality(trial.emg, hum_band_hz=limits["hum_band_hz"])
    rows, problems = [], []
    for i, label in enumerate(trial.emg.labels):
        if quality.rms_v[i] < limits["flat_rms_v"]:
            problems.append(f"{trial.path}: EMG channel '{label}' is flat (rms "
                            f"{quality.rms_v[i]:.2e} V < {limits['flat_rms_v']:g} V)")
        elif quality.clip_fraction[i] > limits["clip_error_fraction"]:  # flat: at both rails
            problems.append(f"{trial.path}: EMG channel '{label}' is clipped "
                            f"({100 * quality.clip_fraction[i]:.1f} % of samples at the "
                            f"rails > {100 * limits['clip_error_fraction']:g} %)")
        rows.append({"task": task, "run": run, "channel": label, "file": trial.path.name,
                     "source_units": trial.emg_source_units[i], "rate_hz": trial.emg.rate_hz,
                     "rms_v": float(quality.rms_v[i]),
                     "clip_fraction": float(quality.clip_fraction[i]),
                     "hum_ratio": float(quality.hum_ratio[i])})
    if problems:
        raise IngestError(*problems)
    env = chain.emg_envelope(trial.emg)
    imu = chain.imu_inclination(trial.imu)
    return TrialSignals(task, run, trial.path, trial.emg, env, imu), rows


def _flags_for(rows: list[dict], limits: dict) -> list[str]:
    flags = []
    for r in rows:
        if r["clip_fraction"] > limits["clip_flag_fraction"]:
            flags.append(f"clipping:{r['channel']}:run-{r['run']}")
        if r["hum_ratio"] > limits["hum_flag_ratio"]:
            flags.append(f"hum:{r['channel']}:run-{r['run']}")
    return flags


def ingest_subject(subject_dir: str | Path, *, params: dict,
                   participant_id: str | None = None) -> IngestResult:
    """Ingest every recording of one subject directory (module docstring). All problems of
    the subject are found in one pass and raised together as one :class:`IngestError`."""
    subject_dir = Path(subject_dir)
    if not subject_dir.is_dir():
        raise IngestError(f"{subject_dir}: not a directory")
    pid = participant_id or subject_dir.name
    if not re.fullmatch(r"sub-[A-Za-z0-9]+", pid):
        raise IngestError(f"{subject_dir}: directory name '{pid}' is not sub-<label>")
    sig, ing = params["signals"], params["ingest"]
    try:
        label_map = load_label_map(ing["label_map"])
    except TrialError as exc:
        raise IngestError(*exc.problems) from None
    problems: list[str] = []
    found = find_trials(subject_dir, pid)
    for task in [*ing["mvc_tasks"], "stand"]:
        if task not in found:
            problems.append(f"{subject_dir}: missing trial '{task}' "
                            f"(expected {pid}_task-{task}_run-1.c3d or _emg.tsv)")
    chain = SignalChain.from_params(sig)
    processed: dict[str, list[TrialSignals]] = {}
    rows_by_task: dict[str, list[dict]] = {}
    for task, runs in found.items():
        for run, path in sorted(runs.items()):
            try:
                trial = load_trial(path, electrodes=ELECTRODES, label_map=label_map,
                                   min_rate_hz=sig["emg"]["min_rate_hz"],
                                   c3d_reader=ing["c3d_reader"],
                                   imu_units=ing.get("imu_units"))
                ts, rows = _process(trial, task, run, sig, chain)
            except (TrialError, IngestError) as exc:
                problems.extend(exc.problems)
                continue
            processed.setdefault(task, []).append(ts)
            rows_by_task.setdefault(task, []).extend(rows)
    hold = sig["hold"]
    for task in HOLD_TASKS:      # a hold too short for the window, whatever else is wrong
        for ts in processed.get(task, []):
            for ch in (ts.envelope_v, ts.imu_deg):
                try:
                    _window(ch, start_s=hold["window_start_s"],
                            duration_s=hold["window_duration_s"], path=ts.path)
                except IngestError as exc:
                    problems.extend(exc.problems)
                    break
    first = next((ts for tss in processed.values() for ts in tss), None)
    channels = list(first.envelope_v.labels) if first is not None else []

    # MVC reference per channel: the largest envelope value over all MVC trials (those that
    # loaded: the others are problems already)
    mvc = {}
    edge_s = sig["emg"]["mvc_edge_s"]
    mvc_loaded = any(processed.get(task) for task in ing["mvc_tasks"])
    for c, label in enumerate(channels if mvc_loaded else []):
        best = (-np.inf, None)
        for task in ing["mvc_tasks"]:
            for ts in processed.get(task, []):
                env = ts.envelope_v
                k = int(round(edge_s * env.rate_hz))
                seg = env.data[c, k:env.n_samples - k] if env.n_samples > 2 * k else env.data[c]
                peak = float(seg.max())
                if peak > best[0]:
                    best = (peak, f"{task}_run-{ts.run}")
        if not best[0] > 0.0:
            problems.append(f"{subject_dir}: channel '{label}' has no positive MVC envelope")
            continue
        mvc[label] = {"value": best[0], "units": "V", "trial": best[1]}
    if problems:
        raise IngestError(*problems)
    ref = np.array([mvc[c]["value"] for c in channels])

    window_means: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {}
    for task in HOLD_TASKS:
        for ts in processed.get(task, []):
            window_means.setdefault(task, []).append(_hold_means(ts, hold, ref))
    stand_imu = np.mean([imu for _, imu in window_means["stand"]], axis=0)
    t11, s1 = IMU_CHANNELS.index("imu_t11"), IMU_CHANNELS.index("imu_s1")
    tasks, missing = {}, [t for t in HOLD_TASKS if t not in window_means]
    for task in HOLD_TASKS:
        if task not in window_means:
            continue
        per_run = window_means[task]
        channel_nemg = np.mean([n for n, _ in per_run], axis=0)
        imu = np.mean([i for _, i in per_run], axis=0) - stand_imu
        nemg = {e: float(0.5 * (channel_nemg[channels.index(f"{e}_l")]
                                + channel_nemg[channels.index(f"{e}_r")])) for e in ELECTRODES}
        flags = _flags_for(rows_by_task[task], sig["quality"])
        flags += [f"nemg>{sig['quality']['nemg_flag']:g}:{e}" for e, v in nemg.items()
                  if v > sig["quality"]["nemg_flag"]]
        if len(per_run) < 2:
            flags.append("single_run")
        posture, load = parse_task(task)
        tasks[task] = {"posture": posture, "load_pct": load, "nemg": nemg,
                       "nemg_channels": {c: float(v) for c, v in zip(channels, channel_nemg,
                                                                     strict=True)},
                       "t11_deg": float(imu[t11]), "s1_deg": float(imu[s1]),
                       "runs": [ts.run for ts in processed[task]], "flags": flags}
    channel_rows = [r for task in rows_by_task for r in rows_by_task[task]]
    trials = [ts for task in processed for ts in processed[task]]
    return IngestResult(participant_id=pid, tasks=tasks, mvc=mvc, channels=channels,
                        params=_processing_record(chain, sig, ing), missing_tasks=missing,
                        trials=trials, channel_rows=channel_rows)


def _processing_record(chain: SignalChain, sig: dict, ing: dict) -> dict:
    """What was applied (orders and cut-offs measured from the designs the chain used)."""
    hold = sig["hold"]
    start = hold["window_start_s"]
    return chain.record(mvc_tasks=ing["mvc_tasks"],
                        hold_window_s=(start, start + hold["window_duration_s"]))
