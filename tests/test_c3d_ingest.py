"""C3D files as labs write them, through ingestion: the Vicon way, IMU channels, every problem.

A subject is written here twice from the same samples (EMG at 2000 Hz, inclinations at 100 Hz):

- the demo's way (as ``trunkstab synth`` writes): canonical ANALOG labels, 16-bit ADC counts with
  SCALE/OFFSET in V, the inclinations as POINTs in deg, integer storage;
- the Vicon way: float storage (Nexus), EMG as ``Voltage.EMG<k>`` in mV (SCALE 1, OFFSET 0),
  an extra ``Voltage.Trigger`` channel, the inclinations as angle points (listed in
  POINT:ANGLES, POINT:ANGLE_UNITS deg, three components) beside two markers in mm (POINT:UNITS),
  and a label map from the lab's labels to the canonical channels.

The expected values are the demo way's ingestion of the same samples; the Vicon way must give
the same nEMG, MVC references and rotations up to the 32-bit storage of its values.

Why one EMG rate for both: the chain designs its filters for each sampling rate, and the
band-pass at 1000 Hz is warped near its 450 Hz edge where the 2000 Hz one is not; the same
signals (band-limited interpolation of a synthesised subject from 1000 to 2000 Hz) ingest to
nEMG differing by up to 2.8 % (low-level channels) and MVC references by 1.4 % (measured on
the demo's sub-01 when this test was written). That is the signal chain's, not the reader's.
"""

from __future__ import annotations

import json
import shutil

import numpy as np
import pytest

from pipeline.cli import main
from pipeline.config import merge_params
from pipeline.ingest import IngestError, ingest_subject
from pipeline.io.c3d import read_c3d, write_c3d
from pipeline.io.trials import IMU_CHANNELS, TrialError, emg_channel_names, load_trial
from pipeline.paths import trial_file
from pipeline.vocabulary import ELECTRODES, HOLD_TASKS, MVC_TASKS

PID = "sub-01"
EMG_HZ, IMU_HZ, SECONDS = 2000.0, 100.0, 5.0
N_EMG, N_IMU = int(EMG_HZ * SECONDS), int(IMU_HZ * SECONDS)
CHANNELS = emg_channel_names(ELECTRODES)
COUNT_V = 2e-7                       # one ADC count of the demo way (V)
LAB = {ch: f"Voltage.EMG{k + 1}" for k, ch in enumerate(CHANNELS)}
LAB_IMU = {"imu_c7": "C7_IMUAngles", "imu_t11": "T11_IMUAngles", "imu_s1": "S1_IMUAngles"}


def _band_noise(rng, n: int) -> np.ndarray:
    """Unit-rms Gaussian noise, flat 20-300 Hz (the surface-EMG band)."""
    f = np.fft.rfftfreq(n, d=1.0 / EMG_HZ)
    spec = np.where((f >= 20) & (f <= 300), 1.0, 0.0) * (
        rng.normal(size=f.size) + 1j * rng.normal(size=f.size))
    x = np.fft.irfft(spec, n)
    return x / np.sqrt(np.mean(x * x))


def _signals(seed: int = 3) -> dict:
    """{(task, run): (emg_v (14, N_EMG), inclinations_deg (3, N_IMU))} of one subject."""
    rng = np.random.default_rng(seed)
    t = np.arange(N_EMG) / EMG_HZ
    ti = np.arange(N_IMU) / IMU_HZ
    out = {}
    for k, task in enumerate(list(MVC_TASKS) + list(HOLD_TASKS)):
        mvc = task in MVC_TASKS
        for run in (1, 2):
            level = np.array([0.5e-3 if mvc else (0.02 + 0.01 * ((c + k) % 7)) * 1e-3 * 8
                              for c in range(len(CHANNELS))])
            course = 1.0 + 0.1 * np.sin(2 * np.pi * 0.3 * t + k + run)
            emg = np.stack([level[c] * course * _band_noise(rng, N_EMG)
                            for c in range(len(CHANNELS))])
            incl = np.stack([np.full(N_IMU, base + 2.0 * k + 0.3 * run)
                             + 0.2 * np.sin(2 * np.pi * 0.4 * ti + j)
                             for j, base in enumerate((25.0, 12.0, -8.0))])
            out[task, run] = emg, incl
    return out


def _write_demo(root, signals) -> None:
    (root / PID).mkdir(parents=True)
    for (task, run), (emg, incl) in signals.items():
        counts = np.round(emg / COUNT_V).astype(np.int16)
        pts = np.zeros((3, N_IMU, 3))
        pts[:, :, 0] = incl
        write_c3d(trial_file(root, PID, task, run), point_labels=list(IMU_CHANNELS),
                  points=pts, point_rate_hz=IMU_HZ, point_units="deg", point_scale=0.01,
                  analog_labels=list(CHANNELS), analog_counts=counts, analog_rate_hz=EMG_HZ,
                  analog_scale=np.full(len(CHANNELS), COUNT_V),
                  analog_offset=np.zeros(len(CHANNELS), int), analog_units=["V"] * 14)


def _write_vicon(root, demo_root) -> None:
    """The demo files' decoded samples, re-encoded the Vicon way."""
    (root / PID).mkdir(parents=True)
    for path in sorted((demo_root / PID).glob("*.c3d")):
        rec = read_c3d(path)
        n = rec.points.shape[1]
        trigger = np.where(np.arange(rec.analog.shape[1]) < 100, 5.0, 0.0)
        analog = np.vstack([trigger[None], rec.analog * 1e3])            # V -> mV
        labels = ["Voltage.Trigger"] + [LAB[ch] for ch in rec.analog_labels]
        markers = np.stack([np.tile([[10.0, 20.0, 1400.0]], (n, 1)),
                            np.tile([[0.0, 50.0, 1000.0]], (n, 1))])      # C7, SACR (mm)
        angles = np.zeros((3, n, 3))
        angles[:, :, 0] = rec.points[:, :, 0]                            # the inclination
        write_c3d(root / PID / path.name,
                  point_labels=["C7", "SACR"] + [LAB_IMU[c] for c in rec.point_labels],
                  points=np.concatenate([markers, angles]), point_rate_hz=IMU_HZ,
                  point_units="mm", point_scale=0.01, analog_labels=labels,
                  analog_counts=analog, analog_rate_hz=EMG_HZ,
                  analog_scale=np.ones(15), analog_offset=np.zeros(15, int),
                  analog_units=["V"] + ["mV"] * 14, storage="float",
                  software="Vicon Nexus (as written by this test)",
                  extra_parameters={"POINT": {"ANGLES": list(LAB_IMU.values()),
                                              "ANGLE_UNITS": "deg"}})


@pytest.fixture(scope="module")
def subjects(tmp_path_factory):
    root = tmp_path_factory.mktemp("vicon_way")
    demo, vicon = root / "demo", root / "vicon"
    _write_demo(demo, _signals())
    _write_vicon(vicon, demo)
    label_map = root / "vicon_labels.tsv"
    label_map.write_text("source_label\tchannel\n" + "".join(
        f"{a}\t{b}\n" for b, a in [*LAB.items(), *LAB_IMU.items()]))
    return demo, vicon, label_map


def test_a_subject_recorded_the_vicon_way_ingests_as_the_demo_way(subjects):
    demo, vicon, label_map = subjects
    ref = ingest_subject(demo / PID, params=merge_params(None))
    got = ingest_subject(vicon / PID, params=merge_params({"ingest": {
        "label_map": str(label_map)}}))
    assert list(got.tasks) == list(HOLD_TASKS) and got.channels == ref.channels
    # the Vicon values are the demo's as 32-bit floats (relative rounding 2^-24 per sample);
    # the chain is linear up to the rectifier, which is homogeneous: ratios of window means
    # and peaks of such samples agree to a few times that
    for ch in ref.channels:
        assert got.mvc[ch]["value"] == pytest.approx(ref.mvc[ch]["value"], rel=1e-6)
        assert got.mvc[ch]["trial"] == ref.mvc[ch]["trial"]
    for task, d in ref.tasks.items():
        for e in ELECTRODES:
            assert got.tasks[task]["nemg"][e] == pytest.approx(d["nemg"][e], rel=1e-6)
        # inclinations: 0.01-deg integers in the demo file, their float32 in the Vicon file
        # (|x| < 60 deg: float32 spacing < 4e-6 deg)
        assert got.tasks[task]["t11_deg"] == pytest.approx(d["t11_deg"], abs=1e-5)
        assert got.tasks[task]["s1_deg"] == pytest.approx(d["s1_deg"], abs=1e-5)
        assert got.tasks[task]["flags"] == d["flags"]
    rows = {(r["task"], r["run"], r["channel"]): r for r in got.channel_rows}
    assert {r["source_units"] for r in rows.values()} == {"mV"}
    assert {r["rate_hz"] for r in rows.values()} == {EMG_HZ}


def test_the_vicon_file_as_c3d_info_lists_it(subjects, capsys):
    _, vicon, _ = subjects
    path = trial_file(vicon, PID, "stand", 1)
    assert main(["c3d-info", str(path), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["format"] == "float" and info["analog_rate_hz"] == EMG_HZ
    assert info["analog"][0] == {"label": "Voltage.Trigger", "units": "V"}
    assert info["point_units"] == "mm" and info["angle_units"] == "deg"
    assert info["angles"] == list(LAB_IMU.values())
    assert info["point_units_each"] == ["mm", "mm", "deg", "deg", "deg"]
    assert main(["c3d-info", str(path)]) == 0
    text = capsys.readouterr().out
    assert "  points: C7, SACR\n" in text
    assert ("  angle points (POINT:ANGLES, POINT:ANGLE_UNITS deg): C7_IMUAngles, "
            "T11_IMUAngles, S1_IMUAngles") in text


def test_angle_points_without_angle_units_need_imu_units(subjects, tmp_path):
    """The same file with POINT:ANGLE_UNITS blanked: the angle points state no units;
    ``imu_units`` says which (rad here, so the inclinations come out x 180/pi)."""
    demo, vicon, label_map = subjects
    src = trial_file(vicon, PID, "stand", 1)
    data = bytearray(src.read_bytes())
    i = data.index(b"ANGLE_UNITS")
    k = data.index(b"deg", i)
    data[k:k + 3] = b"   "
    path = tmp_path / src.name
    path.write_bytes(bytes(data))
    from pipeline.io.trials import load_label_map

    lm = load_label_map(label_map)
    with pytest.raises(TrialError, match=r"IMU channel 'imu_c7' \(file label 'C7_IMUAngles'\): "
                                         r"the file states no units, expected deg or rad; set "
                                         r"ingest\.imu_units"):
        load_trial(path, electrodes=ELECTRODES, label_map=lm)
    deg = load_trial(src, electrodes=ELECTRODES, label_map=lm)
    rad = load_trial(path, electrodes=ELECTRODES, label_map=lm, imu_units="rad")
    assert np.allclose(rad.imu.data, deg.imu.data * 180.0 / np.pi, rtol=1e-12)


def _analog_imu_file(path, *, units, rate_hz=1000.0):
    """EMG and the three inclinations all as analog channels (an IMU system's analog out)."""
    rng = np.random.default_rng(4)
    n = int(rate_hz * 2)
    emg = np.round(rng.normal(0, 2000, size=(14, n))).astype(np.int16)
    incl = np.array([25.0, 12.0, -8.0])[:, None] + np.zeros((3, n))
    counts = np.vstack([emg, np.round(incl / 0.01).astype(np.int16)])
    write_c3d(path, point_labels=[], points=np.zeros((0, 200, 3)), point_rate_hz=100.0,
              point_units="mm", point_scale=0.01,
              analog_labels=list(CHANNELS) + list(IMU_CHANNELS), analog_counts=counts,
              analog_rate_hz=rate_hz, analog_scale=np.r_[np.full(14, 1e-7), np.full(3, 0.01)],
              analog_offset=np.zeros(17, int), analog_units=["V"] * 14 + list(units))
    return incl


@pytest.mark.parametrize("unit,factor", [("deg", 1.0), ("rad", 180.0 / np.pi)])
def test_inclinations_recorded_as_analog_channels(tmp_path, unit, factor):
    incl = _analog_imu_file(tmp_path / "a.c3d", units=[unit] * 3)
    tr = load_trial(tmp_path / "a.c3d", electrodes=ELECTRODES)
    assert tr.imu.rate_hz == 1000.0 and tr.imu.labels == IMU_CHANNELS
    # 0.01-unit counts: the stored values are exact multiples, scale float32(0.01)
    assert np.allclose(tr.imu.data, incl * factor, rtol=1e-6)


def test_analog_inclinations_without_units_take_imu_units(tmp_path):
    incl = _analog_imu_file(tmp_path / "a.c3d", units=["", "", ""])
    with pytest.raises(TrialError, match=r"a\.c3d: IMU channel 'imu_c7': the file states no "
                                         r"units, expected deg or rad; set ingest\.imu_units") \
            as exc:
        load_trial(tmp_path / "a.c3d", electrodes=ELECTRODES)
    assert len(exc.value.problems) == 3
    tr = load_trial(tmp_path / "a.c3d", electrodes=ELECTRODES, imu_units="deg")
    assert np.allclose(tr.imu.data, incl, rtol=1e-6)


def test_inclinations_split_between_points_and_analog_are_refused(tmp_path):
    rng = np.random.default_rng(5)
    counts = np.round(rng.normal(0, 2000, size=(16, 2000))).astype(np.int16)
    write_c3d(tmp_path / "m.c3d", point_labels=["imu_c7"], points=np.zeros((1, 200, 3)),
              point_rate_hz=100.0, point_units="deg", point_scale=0.01,
              analog_labels=list(CHANNELS) + ["imu_t11", "imu_s1"], analog_counts=counts,
              analog_rate_hz=1000.0, analog_scale=np.full(16, 1e-7),
              analog_offset=np.zeros(16, int), analog_units=["V"] * 14 + ["deg"] * 2)
    with pytest.raises(TrialError, match=r"m\.c3d: IMU channels imu_c7 are points and imu_t11, "
                                         r"imu_s1 analog channels"):
        load_trial(tmp_path / "m.c3d", electrodes=ELECTRODES)


def test_imu_units_is_validated():
    from pipeline.config import ConfigError

    assert merge_params(None)["ingest"]["imu_units"] is None
    with pytest.raises(ConfigError, match=r"'ingest\.imu_units' is 'grad', expected deg, rad "
                                          r"or null"):
        merge_params({"ingest": {"imu_units": "grad"}})


# ----------------------------------------------------------------- every problem, one pass


def test_every_problem_of_a_subject_in_one_pass(subjects, tmp_path, capsys):
    """Two MVC tasks missing, a corrupt file, a flat channel, a file without one electrode
    (label-mapped subject): each is one line, with the label map's names, then the count."""
    _, vicon, label_map = subjects
    sub = tmp_path / PID
    shutil.copytree(vicon / PID, sub)
    for task in ("mvcaxial", "mvclat"):
        for p in sub.glob(f"*_task-{task}_*"):
            p.unlink()
    trial_file(tmp_path, PID, "shoulder05", 2).write_bytes(b"\x00" * 3000)
    # flatten EMG3 (longissimus_l1_l) and drop EMG8 (multifidus_r) in two recordings
    for task, change in (("l5s110", "flat"), ("extended05", "drop")):
        path = trial_file(tmp_path, PID, task, 1)
        rec = read_c3d(path)
        analog, labels = rec.analog.copy(), list(rec.analog_labels)
        if change == "flat":
            analog[labels.index("Voltage.EMG3")] = 0.0
        else:
            k = labels.index("Voltage.EMG8")
            analog, labels = np.delete(analog, k, axis=0), labels[:k] + labels[k + 1:]
        write_c3d(path, point_labels=list(rec.point_labels), points=rec.points,
                  point_rate_hz=IMU_HZ, point_units="mm", point_scale=0.01,
                  analog_labels=labels, analog_counts=analog, analog_rate_hz=EMG_HZ,
                  analog_scale=np.ones(len(labels)), analog_offset=np.zeros(len(labels), int),
                  analog_units=list(rec.analog_units[:len(labels)]), storage="float",
                  extra_parameters={"POINT": {"ANGLES": list(LAB_IMU.values()),
                                              "ANGLE_UNITS": "deg"}})
    params = merge_params({"ingest": {"label_map": str(label_map)}})
    with pytest.raises(IngestError) as exc:
        ingest_subject(sub, params=params)
    problems = exc.value.problems
    assert len(problems) == 5, "\n".join(problems)
    assert problems[0] == (f"{sub}: missing trial 'mvclat' (expected {PID}_task-mvclat_run-1"
                           ".c3d or _emg.tsv)")
    assert problems[1].startswith(f"{sub}: missing trial 'mvcaxial'")
    text = "\n".join(problems)
    assert "sub-01_task-shoulder05_run-2.c3d: not a C3D file" in text
    assert "sub-01_task-l5s110_run-1.c3d: EMG channel 'longissimus_l1_l' is flat" in text
    # the missing channel under its canonical name, the file's channels as the map names them
    assert ("sub-01_task-extended05_run-1.c3d: missing EMG channel 'multifidus_r' (channels "
            "in the file, as the label map names them: Voltage.Trigger, longissimus_t11_l "
            "(Voltage.EMG1), longissimus_t11_r (Voltage.EMG2)") in text
    assert str(exc.value).startswith("5 problems: ")
    assert main(["ingest", str(sub), "--label-map", str(label_map)]) == 5
    err = capsys.readouterr().err.strip().splitlines()
    assert err[:-1] == [f"trunkstab ingest: error: {p}" for p in problems]
    assert err[-1] == f"trunkstab ingest: 5 problems in {sub}; nothing written"


def test_c3d_info_lists_a_file_without_analog_units(tmp_path, capsys):
    """Without ANALOG:UNITS the file can still be listed (to write the label map)."""
    path = tmp_path / "n.c3d"
    write_c3d(path, point_labels=["imu_c7"], points=np.zeros((1, 20, 3)), point_rate_hz=100.0,
              point_units="deg", point_scale=0.01, analog_labels=["EMG1", "EMG2"],
              analog_counts=np.zeros((2, 200), np.int16), analog_rate_hz=1000.0,
              analog_scale=np.ones(2), analog_offset=np.zeros(2, int), analog_units=["V", "V"])
    data = bytearray(path.read_bytes())
    i = data.index(b"\x05\x02UNITS")                  # ANALOG (group 2) UNITS, renamed
    data[i + 2:i + 7] = b"UNITX"
    path.write_bytes(bytes(data))
    assert main(["c3d-info", str(path)]) == 0
    out = capsys.readouterr().out
    assert "  analog EMG1                           (no units)\n" in out
    assert ("  note: ANALOG:UNITS has 0 of 2 units; the other 2 channel(s) have unknown units "
            "('')") in out
