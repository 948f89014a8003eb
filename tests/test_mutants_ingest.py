"""pipeline/ingest.py: the cases the mutation run found untested (scripts/mutation.py).

A subject is written here as BIDS-style TSV (exact doubles: no ADC rounding, so no sample
repeats an extreme) with constant-amplitude sines at 151.3 Hz. The chain is linear up to the
rectifier and the rectifier is homogeneous, so an envelope is proportional to the sine's
amplitude: a hold's nEMG is the ratio of its amplitude to the MVC amplitude of that channel,
whatever the filters (test_ingest_oracle.py checks the filters themselves). The rectified mean
of a sampled 151.3 Hz sine is 2/pi of its amplitude to within 1e-4 (no harmonic of the
rectified sine aliases to within 2.5 Hz of DC below the 76th), and the band-pass gain there is
1 - 1e-6, so an envelope level is (2/pi) A to within 2e-4.

Signals start 1.5 s before and end at least 1 s after every window that is averaged, and
amplitude changes lie at least 1 s from it: the envelope low-pass (2.5 Hz, 4th order) decays
as exp(-6 t / s) at the slowest, so its transients leave < 1e-4 of the level in a window mean.
Tolerance of every nEMG and MVC value: 1e-3 relative (five times those two errors).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

import pipeline.io.trials as trials_mod
from pipeline.config import merge_params
from pipeline.ingest import (
    IngestError,
    IngestResult,
    _flags_for,
    _process,
    find_trials,
    ingest_subject,
)
from pipeline.io.c3d import write_c3d
from pipeline.io.trials import Trial
from pipeline.paths import trial_file
from pipeline.signals.chain import SignalChain
from pipeline.signals.filters import Channels
from pipeline.vocabulary import ELECTRODES, HOLD_TASKS

PID = "sub-Ab1"  # upper and lower case and a digit: sub-<label>, label alphanumeric
FS, FS_IMU = 1000.0, 100.0
CARRIER_HZ = 151.3
CHANNELS = tuple(f"{e}_{s}" for e in ELECTRODES for s in ("l", "r"))
IMU = ("imu_c7", "imu_t11", "imu_s1")
# channels stored in mV in the files (the sidecar's Units mapping), the rest in V
MV_CHANNELS = {"multifidus_r", "rectus_abdominis_l"}
# lab labels renamed by the label map
LAB_LABELS = {"LES_T11_L": "longissimus_t11_l", "RA_R": "rectus_abdominis_r"}
EDGE_S = 2.0                       # mvc_edge_s: MVC candidates 2-3 s of a 5 s trial
PARAMS = merge_params(None)


def mvc_amplitude(c: int) -> float:
    return 8e-3 * (1.0 + 0.1 * c)


# each channel's best MVC recording; channel 0 ties in mvcflex run 1 and mvcext run 1
MVC_RECORDINGS = [("mvcflex", 1), ("mvcflex", 2), ("mvcext", 1), ("mvcext", 2),
                  ("mvclat", 1), ("mvcaxial", 1)]


def best_mvc(c: int) -> tuple[str, int]:
    return MVC_RECORDINGS[c % len(MVC_RECORDINGS)]


# hold level over the MVC amplitude: left 0.2, right 0.4, times (1 + 0.1 electrode);
# rectus abdominis above 1 (a flag)
def level(c: int) -> float:
    e, right = divmod(c, 2)
    if ELECTRODES[e] == "rectus_abdominis":
        return 1.2 if not right else 1.4
    return (0.4 if right else 0.2) * (1.0 + 0.1 * e)


TASK_X = {"stand": 0.3, "shoulder10": 1.0, "l5s105": 0.7}
RUN_X = {1: 1.0, 2: 1.5}
# inclinations (deg) per recording: c7, t11, s1; the stand run is the reference
INCLINATION = {("stand", 1): (20.0, 10.0, -5.0), ("shoulder10", 1): (35.0, 22.0, -1.0),
               ("shoulder10", 2): (38.0, 24.0, 1.0), ("l5s105", 1): (25.0, 15.0, -3.0)}


def _sine(rng, amp_course, n):
    t = np.arange(n) / FS
    return amp_course * np.sin(2 * np.pi * CARRIER_HZ * t + rng.uniform(0, 2 * np.pi))


def _write_tsv(root, pid, task, run, volts, angles, *, labels=CHANNELS):
    path = trial_file(root, pid, task, run, "emg")
    path.parent.mkdir(parents=True, exist_ok=True)
    data = volts.copy()
    units = {}
    file_labels = []
    inverse = {v: k for k, v in LAB_LABELS.items()}
    for c, lab in enumerate(labels):
        units_c = "mV" if lab in MV_CHANNELS else "V"
        if units_c == "mV":
            data[c] = volts[c] * 1e3
        name = inverse.get(lab, lab)
        file_labels.append(name)
        units[name] = units_c
    np.savetxt(path, data.T, delimiter="\t", header="\t".join(file_labels), comments="",
               fmt="%.17g")
    trial_file(root, pid, task, run, "emg.json").write_text(json.dumps(
        {"SamplingFrequency": FS, "Units": units}))
    mpath = trial_file(root, pid, task, run, "motion")
    np.savetxt(mpath, angles.T, delimiter="\t", header="\t".join(IMU), comments="",
               fmt="%.17g")
    trial_file(root, pid, task, run, "motion.json").write_text(json.dumps(
        {"SamplingFrequency": FS_IMU, "Units": "deg"}))


def _angles(values, seconds):
    return np.repeat(np.asarray(values, dtype=float)[:, None], int(seconds * FS_IMU), axis=1)


def _write_mvc(root, pid, rng, *, zero_channel=None):
    n = int(5.0 * FS)
    t = np.arange(n) / FS
    burst = np.where((t < 0.3) | (t > 4.7), 3.0, 1.0)  # 3x in the first and last 0.3 s
    tie = rng.uniform(0, 2 * np.pi)
    for task, run in MVC_RECORDINGS:
        volts = np.zeros((len(CHANNELS), n))
        for c in range(len(CHANNELS)):
            if best_mvc(c) == (task, run) or (c == 0 and (task, run) == ("mvcext", 1)):
                if c == 0:  # the same samples in both recordings: a tie
                    volts[c] = mvc_amplitude(c) * burst * np.sin(2 * np.pi * CARRIER_HZ * t
                                                                 + tie)
                else:
                    volts[c] = _sine(rng, mvc_amplitude(c) * burst, n)
            else:
                volts[c] = _sine(rng, 0.6 * mvc_amplitude(c), n)
        if zero_channel is not None:
            volts[zero_channel] = 0.0
        _write_tsv(root, pid, task, run, volts, _angles((0.0, 0.0, 0.0), 5.0))


def _write_c3d_mvc(root, pid, rng, *, zero_channel=None):
    """mvcaxial run 2: 4.0 s (4000 samples, twice the 2000-sample edge: every sample is a
    candidate), C3D, 0.3 x the MVC amplitude: never a channel's peak."""
    n = 4000
    volts = np.stack([_sine(rng, 0.3 * mvc_amplitude(c), n) for c in range(len(CHANNELS))])
    if zero_channel is not None:
        volts[zero_channel] = 0.0
    scale = 1e-6
    counts = np.round(volts / scale).astype(np.int16)
    write_c3d(trial_file(root, pid, "mvcaxial", 2), point_labels=list(IMU),
              points=np.zeros((3, 400, 3)), point_rate_hz=FS_IMU, point_units="deg",
              point_scale=0.01, analog_labels=list(CHANNELS), analog_counts=counts,
              analog_rate_hz=FS, analog_scale=np.full(len(CHANNELS), scale),
              analog_offset=np.zeros(len(CHANNELS)), analog_units=["V"] * len(CHANNELS))


def _write_hold(root, pid, rng, task, run, *, seconds=7.0, head_tail=False, imu_seconds=None):
    n = int(seconds * FS)
    t = np.arange(n) / FS
    course = np.ones(n)
    if head_tail:  # twice the level in 0-0.5 s and from 5.5 s: 1 s from the 1.5-4.5 s window
        course = np.where((t < 0.5) | (t >= 5.5), 2.0, 1.0)
    volts = np.stack([_sine(rng, level(c) * TASK_X[task] * RUN_X[run] * mvc_amplitude(c)
                            * course, n) for c in range(len(CHANNELS))])
    _write_tsv(root, pid, task, run, volts,
               _angles(INCLINATION[task, run], seconds if imu_seconds is None else imu_seconds))


def write_subject(root, pid=PID, *, holds=True, seed=3, **kw):
    rng = np.random.default_rng(seed)
    _write_mvc(root, pid, rng, **kw)
    _write_c3d_mvc(root, pid, rng, **kw)
    _write_hold(root, pid, rng, "stand", 1)
    if holds:
        _write_hold(root, pid, rng, "shoulder10", 1, head_tail=True)
        _write_hold(root, pid, rng, "shoulder10", 2)
        # exactly 4.5 s: the window 1.5-4.5 s ends on the last sample
        _write_hold(root, pid, rng, "l5s105", 1, seconds=4.5)
    return root / pid


def _params(root, signals=None, **ingest):
    """The defaults but the MVC edge, with the label map of the files written here."""
    path = root / "labels.tsv"
    path.write_text("source_label\tchannel\n" + "".join(f"{k}\t{v}\n"
                                                         for k, v in LAB_LABELS.items()))
    sig = {"emg": {"mvc_edge_s": EDGE_S}}
    for k, v in (signals or {}).items():
        sig.setdefault(k, {}).update(v)
    return merge_params({"signals": sig, "ingest": {"label_map": str(path), **ingest}})


@pytest.fixture(scope="module")
def subject(tmp_path_factory):
    root = tmp_path_factory.mktemp("mutants_ingest")
    sub = write_subject(root)
    params = _params(root, c3d_reader="numpy")
    readers = []
    real = trials_mod.read_c3d
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(trials_mod, "read_c3d",
                   lambda path, reader: readers.append(reader) or real(path, reader=reader))
        res = ingest_subject(sub, params=params)
    return sub, params, res, readers


# ------------------------------------------------------------------ the subject


def test_mvc_is_the_interior_peak_with_ties_to_the_first_recording(subject):
    _, _, res, _ = subject
    for c, lab in enumerate(CHANNELS):
        # the 3x bursts lie in the excluded 2 s at each end
        assert res.mvc[lab]["value"] == pytest.approx(2 / np.pi * mvc_amplitude(c),
                                                      rel=1e-3), lab
        task, run = best_mvc(c)
        assert res.mvc[lab]["trial"] == f"{task}_run-{run}", lab
        assert res.mvc[lab]["units"] == "V"
    assert res.mvc[CHANNELS[0]]["trial"] == "mvcflex_run-1"  # tied with mvcext run 1


def test_nemg_is_the_amplitude_ratio_left_and_right_averaged(subject):
    _, _, res, _ = subject
    task = res.tasks["shoulder10"]
    runs = np.mean([RUN_X[1], RUN_X[2]])
    for c, lab in enumerate(CHANNELS):
        assert task["nemg_channels"][lab] == pytest.approx(level(c) * runs, rel=1e-3), lab
    for e, electrode in enumerate(ELECTRODES):
        expected = 0.5 * (level(2 * e) + level(2 * e + 1)) * runs
        assert task["nemg"][electrode] == pytest.approx(expected, rel=1e-3), electrode
    assert task["posture"] == "shoulder" and task["load_pct"] == 10.0
    assert task["runs"] == [1, 2]


def test_rotations_are_the_change_from_stand(subject):
    _, _, res, _ = subject
    # constant inclinations: the low-pass keeps a constant exactly
    for task, runs in (("shoulder10", (1, 2)), ("l5s105", (1,))):
        t11 = np.mean([INCLINATION[task, r][1] for r in runs]) - INCLINATION["stand", 1][1]
        s1 = np.mean([INCLINATION[task, r][2] for r in runs]) - INCLINATION["stand", 1][2]
        assert res.tasks[task]["t11_deg"] == pytest.approx(t11, abs=1e-9)
        assert res.tasks[task]["s1_deg"] == pytest.approx(s1, abs=1e-9)
    assert res.tasks["stand"]["t11_deg"] == pytest.approx(0.0, abs=1e-9)


def test_tasks_flags_and_missing(subject):
    _, _, res, _ = subject
    # l5s100 is missing and comes before l5s105 in the task order
    assert list(res.tasks) == ["stand", "l5s105", "shoulder10"]
    assert res.missing_tasks == [t for t in HOLD_TASKS
                                 if t not in ("stand", "l5s105", "shoulder10")]
    assert res.tasks["shoulder10"]["flags"] == ["nemg>1:rectus_abdominis"]
    assert res.tasks["l5s105"]["flags"] == ["single_run"]
    assert res.tasks["stand"]["flags"] == ["single_run"]
    assert res.to_dict() == {"participant_id": PID, "tasks": res.tasks, "mvc": res.mvc,
                             "channels": list(CHANNELS), "missing_tasks": res.missing_tasks,
                             "processing": res.params}
    assert res.params["hold_window_s"] == [1.5, 4.5]


def test_channel_rows_and_trials(subject):
    sub, _, res, readers = subject
    assert readers == ["numpy"]  # the configured reader reads the one C3D recording
    recordings = [(t, r) for t, r in MVC_RECORDINGS] + [("mvcaxial", 2), ("stand", 1),
                                                      ("shoulder10", 1), ("shoulder10", 2),
                                                      ("l5s105", 1)]
    assert len(res.channel_rows) == len(recordings) * len(CHANNELS)
    seen = set()
    for row in res.channel_rows:
        task, run = row["task"], row["run"]
        seen.add((task, run))
        is_c3d = (task, run) == ("mvcaxial", 2)
        name = trial_file(sub.parent, PID, task, run, "c3d" if is_c3d else "emg").name
        assert row["file"] == name
        assert row["rate_hz"] == FS
        assert row["source_units"] == ("mV" if row["channel"] in MV_CHANNELS and not is_c3d
                                       else "V")
        if (task, run) == ("shoulder10", 2):
            c = CHANNELS.index(row["channel"])
            # a sine of amplitude A has rms A / sqrt(2) (to 1e-4: 1051 cycles, not a whole
            # number of them)
            amp = level(c) * RUN_X[2] * mvc_amplitude(c)
            assert row["rms_v"] == pytest.approx(amp / math.sqrt(2), rel=1e-3)
            assert row["clip_fraction"] == 0.0
            # all the power is at 151.3 Hz; off a frequency bin, its leakage into each
            # 1/7 Hz bin of the line bands ~100 Hz away is < 1 / (pi 100 Hz 7 s)^2 = 2e-7,
            # into the 30 bins of the two bands < 1e-5
            assert 0.0 <= row["hum_ratio"] < 1e-5
    assert seen == set(recordings)
    got = {(ts.task, ts.run, ts.path.name) for ts in res.trials}
    assert got == {(t, r, trial_file(sub.parent, PID, t, r,
                                     "c3d" if (t, r) == ("mvcaxial", 2) else "emg").name)
                   for t, r in recordings}
    ts = next(ts for ts in res.trials if (ts.task, ts.run) == ("shoulder10", 2))
    assert ts.raw_v.labels == CHANNELS and ts.raw_v.units == ("V",) * len(CHANNELS)
    c = CHANNELS.index("multifidus_r")  # stored in mV, read back in V
    assert np.max(np.abs(ts.raw_v.data[c])) == pytest.approx(
        level(c) * RUN_X[2] * mvc_amplitude(c), rel=1e-3)


def test_the_nemg_flag_is_for_values_above_the_threshold(subject):
    sub, params, res, _ = subject
    value = res.tasks["shoulder10"]["nemg"]["multifidus"]
    at = _params(sub.parent, {"quality": {"nemg_flag": value}})
    flags = ingest_subject(sub, params=at).tasks["shoulder10"]["flags"]
    assert not any(f.endswith(":multifidus") for f in flags)  # equal is not above
    assert f"nemg>{value:g}:rectus_abdominis" in flags


# ------------------------------------------------------------------ errors


def test_errors_name_the_directory(tmp_path):
    with pytest.raises(IngestError, match=r"nope: not a directory"):
        ingest_subject(tmp_path / "nope", params=PARAMS)
    (tmp_path / "sub_1").mkdir()
    with pytest.raises(IngestError, match=r"directory name 'sub_1' is not sub-<label>"):
        ingest_subject(tmp_path / "sub_1", params=PARAMS)
    (tmp_path / PID).mkdir()
    bad_map = merge_params({"ingest": {"label_map": str(tmp_path / "missing.tsv")}})
    with pytest.raises(IngestError, match=r"missing\.tsv: cannot read the label map"):
        ingest_subject(tmp_path / PID, params=bad_map)


def test_the_rate_floor_is_the_configured_one(tmp_path):
    sub = write_subject(tmp_path, holds=False)
    params = _params(tmp_path, {"emg": {"min_rate_hz": 1500.0}})
    with pytest.raises(IngestError, match=r"EMG rate 1000 Hz is below 1500 Hz"):
        ingest_subject(sub, params=params)


def test_a_channel_with_a_zero_mvc_envelope(tmp_path):
    """All-zero in every MVC recording: no positive reference. The flat and clipping checks
    are switched off to reach it (rms 0 is not below 0; an all-zero channel sits at its
    rails): merge_params refuses those values, ingest_subject takes the dict as given."""
    sub = write_subject(tmp_path, holds=False, zero_channel=5)
    params = _params(tmp_path)
    params["signals"]["quality"].update(flat_rms_v=0.0, clip_error_fraction=3.0,
                                        clip_flag_fraction=3.0)
    with pytest.raises(IngestError, match=rf"{PID}: channel '{CHANNELS[5]}' has no positive "
                                          r"MVC envelope"):
        ingest_subject(sub, params=params)


def test_short_holds_name_their_file(tmp_path):
    rng = np.random.default_rng(8)
    sub = write_subject(tmp_path, holds=False)
    _write_hold(tmp_path, PID, rng, "shoulder10", 1, seconds=4.0)
    name = f"{PID}_task-shoulder10_run-1_emg.tsv"
    with pytest.raises(IngestError, match=rf"{name}: the hold lasts 4\.00 s, shorter than "
                                          r"the steady window 1\.5-4\.5 s"):
        ingest_subject(sub, params=_params(tmp_path))
    # the EMG is long enough, its inclinations (4 s) are not
    _write_hold(tmp_path, PID, rng, "shoulder10", 1, seconds=7.0, imu_seconds=4.0)
    with pytest.raises(IngestError, match=rf"{name}: the hold lasts 4\.00 s"):
        ingest_subject(sub, params=_params(tmp_path))


# ------------------------------------------------------------------ files and thresholds


def test_find_trials_keeps_this_subjects_emg_and_prefers_c3d(tmp_path):
    for name in (f"{PID}_task-stand_run-1_emg.tsv", f"{PID}_task-stand_run-1_motion.tsv",
                 f"{PID}_task-stand_run-3_motion.tsv",    # IMU without EMG: not a recording
                 f"{PID}_task-mvcext_run-1_emg.tsv", f"{PID}_task-mvcext_run-1.c3d",
                 "sub-other_task-stand_run-2_emg.tsv", "notes.txt"):
        (tmp_path / name).write_text("")
    found = find_trials(tmp_path, PID)
    assert found == {"stand": {1: tmp_path / f"{PID}_task-stand_run-1_emg.tsv"},
                     "mvcext": {1: tmp_path / f"{PID}_task-mvcext_run-1.c3d"}}


def test_flags_are_for_values_above_their_thresholds():
    q = PARAMS["signals"]["quality"]
    row = {"channel": "multifidus_l", "run": 2}
    at = [dict(row, clip_fraction=q["clip_flag_fraction"], hum_ratio=q["hum_flag_ratio"])]
    assert _flags_for(at, q) == []
    above = [dict(row, clip_fraction=np.nextafter(q["clip_flag_fraction"], 1.0),
                  hum_ratio=np.nextafter(q["hum_flag_ratio"], 1.0))]
    assert _flags_for(above, q) == ["clipping:multifidus_l:run-2", "hum:multifidus_l:run-2"]


def _trial(data):
    emg = Channels(np.asarray(data, dtype=float), FS, ("multifidus_l",), ("V",), "t.tsv")
    imu = Channels(np.zeros((3, 100)), FS_IMU, IMU, ("deg",) * 3, "t.tsv")
    return Trial(path=Path("t.tsv"), emg=emg, imu=imu, emg_source_units=("V",))


def _process_with(data, **quality):
    sig = merge_params({"signals": {"quality": quality}})["signals"]
    return _process(_trial(data), "shoulder10", 1, sig, SignalChain.from_params(sig))


def test_flat_and_clipping_errors_are_strictly_above_their_thresholds():
    # +-2^-10 alternating, 4096 samples: mean 0 and rms 2^-10, both exact in binary
    x = np.tile([2.0 ** -10, -(2.0 ** -10)], 2048)[None]
    ts, rows = _process_with(x, flat_rms_v=2.0 ** -10, clip_error_fraction=1.0,
                             clip_flag_fraction=1.0)
    assert rows[0]["rms_v"] == 2.0 ** -10 and ts.task == "shoulder10"
    # 1000 samples, 3 at the maximum and 3 at the minimum: (3 - 1 + 3 - 1) / 1000 = 0.004
    y = np.linspace(-0.4, 0.4, 1000) * 1e-3
    y[:3], y[-3:] = -1e-3, 1e-3
    _, rows = _process_with(y[None], clip_error_fraction=0.004)
    assert rows[0]["clip_fraction"] == 0.004
    with pytest.raises(IngestError, match=r"t\.tsv: EMG channel 'multifidus_l' is clipped "
                                          r"\(0\.4 % of samples at the rails > 0\.3 %\)"):
        _process_with(y[None], clip_error_fraction=0.003)
    # 101 samples at each extreme of 1000: (100 + 100) / 1000 = 20 % against the default 2 %
    z = np.linspace(-0.4, 0.4, 1000) * 1e-3
    z[:101], z[-101:] = -1e-3, 1e-3
    with pytest.raises(IngestError, match=r"is clipped \(20\.0 % of samples at the rails "
                                          r"> 2 %\)"):
        _process_with(z[None])


def test_ingest_result_defaults():
    res = IngestResult(participant_id=PID, tasks={}, mvc={}, channels=[], params={})
    assert res.to_dict()["missing_tasks"] == [] and res.trials == []
