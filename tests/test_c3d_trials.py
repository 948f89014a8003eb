"""C3D writer/checker/reader, BIDS-style TSV trials, label maps and their bad inputs."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from pipeline.io.c3d import C3DError, read_c3d, read_parameters, write_c3d
from pipeline.io.trials import (
    IMU_CHANNELS,
    TrialError,
    emg_channel_names,
    load_label_map,
    load_trial,
)
from pipeline.vocabulary import ELECTRODES

NAMES = emg_channel_names(ELECTRODES)
REAL = Path(__file__).parent / "data" / "real_c3d" / "20112017_560605v073_01.c3d"


def write_trial(path, *, labels=NAMES, rate_hz=1000.0, units="mV", seconds=2.0, counts=None,
                offset=None, scale=None, point_units="deg", extra=None, seed=0):
    rng = np.random.default_rng(seed)
    frames = int(seconds * 100)
    ratio = int(round(rate_hz / 100.0))
    n = frames * ratio
    if counts is None:
        counts = rng.normal(0, 800, size=(len(labels), n)).round().astype(np.int16)
    pts = np.zeros((3, frames, 3))
    pts[:, :, 0] = rng.normal(5.0, 0.5, size=(3, frames))
    write_c3d(path, point_labels=list(IMU_CHANNELS), points=pts, point_rate_hz=100.0,
              point_units=point_units, point_scale=0.01, analog_labels=list(labels),
              analog_counts=counts, analog_rate_hz=rate_hz,
              analog_scale=np.full(len(labels), 1e-4) if scale is None else scale,
              analog_offset=np.zeros(len(labels), int) if offset is None else offset,
              analog_units=[units] * len(labels), extra_parameters=extra)
    return path, counts, pts


def test_roundtrip_applies_scale_offset_and_gen_scale(tmp_path):
    rng = np.random.default_rng(1)
    counts = rng.integers(-3000, 3000, size=(3, 400)).astype(np.int16)
    scale = np.array([1e-3, 2e-3, 5e-4])
    offset = np.array([0, 12, 7])
    pts = np.zeros((2, 40, 3))
    pts[:, :, 0] = rng.normal(0, 10, size=(2, 40))
    write_c3d(tmp_path / "a.c3d", point_labels=["p1", "p2"], points=pts, point_rate_hz=100.0,
              point_units="deg", point_scale=0.01, analog_labels=["a", "b", "c"],
              analog_counts=counts, analog_rate_hz=1000.0, analog_scale=scale,
              analog_offset=offset, analog_units=["mV", "mV", "V"], gen_scale=2.0)
    rec = read_c3d(tmp_path / "a.c3d")
    expected = (counts - offset[:, None]) * scale[:, None] * 2.0
    assert rec.analog_labels == ("a", "b", "c") and rec.analog_units == ("mV", "mV", "V")
    assert rec.analog_rate_hz == 1000.0 and rec.point_rate_hz == 100.0
    # SCALE is stored as float32: relative agreement to its precision
    assert np.allclose(rec.analog, expected, rtol=1e-6, atol=0)
    assert np.allclose(rec.points[:, :, 0], np.round(pts[:, :, 0] / 0.01) * 0.01, atol=1e-6)
    par = read_parameters(tmp_path / "a.c3d")
    assert par.integer_format and par.processor == "intel" and par.n_frames == 40
    assert par.get("ANALOG", "OFFSET") == [0, 12, 7]


def test_writing_is_deterministic(tmp_path):
    write_trial(tmp_path / "a.c3d")
    write_trial(tmp_path / "b.c3d")
    assert (tmp_path / "a.c3d").read_bytes() == (tmp_path / "b.c3d").read_bytes()


def test_negative_offsets_are_refused_by_the_writer(tmp_path):
    with pytest.raises(ValueError, match="OFFSET must be >= 0"):
        write_trial(tmp_path / "a.c3d", offset=np.full(len(NAMES), -3))


def test_a_text_file_is_not_c3d(tmp_path):
    p = tmp_path / "sub-01_task-stand_run-1.c3d"
    p.write_text("time,emg\n" * 200)
    with pytest.raises(C3DError, match=r"not a C3D file.*0x50"):
        read_c3d(p)


def test_a_tiny_file_is_not_c3d(tmp_path):
    p = tmp_path / "x.c3d"
    p.write_bytes(b"\x02\x50")
    with pytest.raises(C3DError, match="shorter than the 512-byte header"):
        read_c3d(p)


@pytest.mark.parametrize("keep", [0.6, 0.3])
def test_a_truncated_file_is_refused_before_ezc3d(tmp_path, keep):
    path, _, _ = write_trial(tmp_path / "t.c3d")
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * keep)])
    with pytest.raises(C3DError, match=r"t\.c3d: truncated"):
        read_c3d(path)


@pytest.mark.parametrize("name", ["SCALE", "OFFSET"])
def test_empty_analog_scale_or_offset_is_an_error_not_a_crash(tmp_path, name):
    kind = "float[]" if name == "SCALE" else "int[]"
    path, _, _ = write_trial(tmp_path / "e.c3d", extra={"ANALOG": {name: (kind, [])}})
    with pytest.raises(C3DError, match=rf"ANALOG:{name} has 0 value\(s\), expected"):
        read_c3d(path)


def test_the_empty_scale_file_is_what_endangers_ezc3d(tmp_path):
    """Document why the check exists: ezc3d itself, in a child process, on the same file.
    Whatever ezc3d does (crash or raise), our reader already refused the file above."""
    path, _, _ = write_trial(tmp_path / "e.c3d", extra={"ANALOG": {"SCALE": ("float[]", [])}})
    proc = subprocess.run([sys.executable, "-c", f"import ezc3d; ezc3d.c3d({str(path)!r})"],
                          capture_output=True, timeout=60)
    assert proc.returncode != 0  # ezc3d does not read it cleanly (it may kill the process)


def test_missing_gen_scale_and_rate_mismatch(tmp_path):
    path, _, _ = write_trial(tmp_path / "g.c3d", extra={"ANALOG": {"GEN_SCALE":
                                                                   ("float[]", [])}})
    with pytest.raises(C3DError, match="ANALOG:GEN_SCALE is missing or empty"):
        read_c3d(path)
    path, _, _ = write_trial(tmp_path / "r.c3d", extra={"ANALOG": {"RATE": ("float", [1050.0])}})
    with pytest.raises(C3DError, match="not a whole multiple of POINT:RATE"):
        read_c3d(path)


def test_load_trial_converts_to_volts_and_degrees(tmp_path):
    path, counts, pts = write_trial(tmp_path / "sub-01_task-stand_run-1.c3d", units="mV")
    tr = load_trial(path, electrodes=ELECTRODES)
    assert tr.emg.labels == NAMES and tr.emg.units == ("V",) * 14
    assert tr.emg_source_units == ("mV",) * 14
    assert np.allclose(tr.emg.data, counts * 1e-4 * 1e-3, rtol=1e-6)
    assert tr.imu.labels == IMU_CHANNELS and tr.imu.rate_hz == 100.0
    assert np.allclose(tr.imu.data, np.round(pts[:, :, 0] / 0.01) * 0.01, atol=1e-6)


def test_missing_electrode_names_file_and_channel(tmp_path):
    labels = [n for n in NAMES if n != "multifidus_r"]
    path, _, _ = write_trial(tmp_path / "m.c3d", labels=labels)
    with pytest.raises(TrialError, match=r"m\.c3d: missing EMG channel 'multifidus_r'"):
        load_trial(path, electrodes=ELECTRODES)


def test_rate_below_900_hz_is_refused(tmp_path):
    path, _, _ = write_trial(tmp_path / "slow.c3d", rate_hz=800.0)
    with pytest.raises(TrialError, match=r"slow\.c3d: EMG rate 800 Hz is below 900 Hz"):
        load_trial(path, electrodes=ELECTRODES)


@pytest.mark.parametrize("units", ["uV", "counts"])
def test_units_other_than_v_or_mv_are_refused(tmp_path, units):
    path, _, _ = write_trial(tmp_path / "u.c3d", units=units)
    with pytest.raises(TrialError, match=rf"u\.c3d: EMG channel 'longissimus_t11_l' has "
                                         rf"units '{units}', expected V or mV") as exc:
        load_trial(path, electrodes=ELECTRODES)
    assert len(exc.value.problems) == 14  # every channel, one line each


def test_emg_without_units_is_refused_saying_so(tmp_path):
    path, _, _ = write_trial(tmp_path / "u.c3d", units=" ")
    with pytest.raises(TrialError, match=r"u\.c3d: EMG channel 'longissimus_t11_l': the file "
                                         r"states no units, expected V or mV"):
        load_trial(path, electrodes=ELECTRODES)


def test_imu_in_millimetres_is_refused(tmp_path):
    path, _, _ = write_trial(tmp_path / "mm.c3d", point_units="mm")
    with pytest.raises(TrialError, match="IMU channel 'imu_c7' has units 'mm'"):
        load_trial(path, electrodes=ELECTRODES)


def test_nan_in_a_float_c3d_written_by_ezc3d(tmp_path):
    import ezc3d

    c = ezc3d.c3d()
    c["parameters"]["POINT"]["RATE"]["value"] = [100.0]
    c["parameters"]["POINT"]["LABELS"]["value"] = list(IMU_CHANNELS)
    c["parameters"]["ANALOG"]["RATE"]["value"] = [1000.0]
    c["parameters"]["ANALOG"]["LABELS"]["value"] = list(NAMES)
    c.add_parameter("ANALOG", "UNITS", ["V"] * 14)
    c.add_parameter("POINT", "UNITS", ["deg"])
    pts = np.zeros((4, 3, 100))
    pts[3] = 1.0
    c["data"]["points"] = pts
    an = np.random.default_rng(0).normal(0, 1e-4, size=(1, 14, 1000))
    an[0, 5, 100:130] = np.nan
    c["data"]["analogs"] = an
    path = tmp_path / "nan.c3d"
    c.write(str(path))
    with pytest.raises(TrialError, match=r"nan\.c3d: EMG channel 'iliocostalis_r' has 30 NaN"):
        load_trial(path, electrodes=ELECTRODES)


def test_label_map_renames_lab_labels(tmp_path):
    lab = [f"EMG{i + 1}" for i in range(14)]
    path, counts, _ = write_trial(tmp_path / "v.c3d", labels=lab)
    mp = tmp_path / "map.tsv"
    mp.write_text("source_label\tchannel\n" + "".join(f"{a}\t{b}\n" for a, b in
                                                      zip(lab[::-1], NAMES, strict=True)))
    tr = load_trial(path, electrodes=ELECTRODES, label_map=load_label_map(mp))
    # NAMES[0] is the file's last channel
    assert np.allclose(tr.emg.data[0], counts[-1] * 1e-7, rtol=1e-6)


@pytest.mark.parametrize("text,match", [
    ("label\tchannel\nA\tB\n", "must start with the header"),
    ("source_label\tchannel\nA\n", "row 2: expected"),
    ("source_label\tchannel\nA\tx\nA\ty\n", "row 3: source label 'A' mapped twice"),
])
def test_bad_label_maps(tmp_path, text, match):
    mp = tmp_path / "map.tsv"
    mp.write_text(text)
    with pytest.raises(TrialError, match=match):
        load_label_map(mp)


def _tsv_trial(tmp_path, *, units="mV", rate=1000.0, nan=False):
    rng = np.random.default_rng(2)
    emg = rng.normal(0, 0.1, size=(2000, 14))
    if nan:
        emg[10, 3] = np.nan
    stem = tmp_path / "sub-01_task-stand_run-1"
    np.savetxt(f"{stem}_emg.tsv", emg, delimiter="\t", header="\t".join(NAMES), comments="")
    Path(f"{stem}_emg.json").write_text(json.dumps({"SamplingFrequency": rate,
                                                    "Units": units}))
    imu = rng.normal(0, 1, size=(200, 3))
    np.savetxt(f"{stem}_motion.tsv", imu, delimiter="\t", header="\t".join(IMU_CHANNELS),
               comments="")
    Path(f"{stem}_motion.json").write_text(json.dumps({"SamplingFrequency": 100.0,
                                                       "Units": "deg"}))
    return Path(f"{stem}_emg.tsv"), emg, imu


def test_bids_style_tsv_trial(tmp_path):
    path, emg, imu = _tsv_trial(tmp_path)
    tr = load_trial(path, electrodes=ELECTRODES)
    assert np.allclose(tr.emg.data, emg.T * 1e-3)
    assert np.allclose(tr.imu.data, imu.T) and tr.imu.rate_hz == 100.0


def test_tsv_units_per_channel_and_errors(tmp_path):
    path, emg, _ = _tsv_trial(tmp_path, units={n: "V" for n in NAMES})
    assert np.allclose(load_trial(path, electrodes=ELECTRODES).emg.data, emg.T)
    path, _, _ = _tsv_trial(tmp_path, units={n: "V" for n in NAMES[1:]})
    with pytest.raises(TrialError, match="'Units' has no entry for longissimus_t11_l"):
        load_trial(path, electrodes=ELECTRODES)
    path, _, _ = _tsv_trial(tmp_path, nan=True)
    with pytest.raises(TrialError, match="EMG channel 'longissimus_l1_r' has 1 NaN"):
        load_trial(path, electrodes=ELECTRODES)
    path, _, _ = _tsv_trial(tmp_path, rate="fast")
    with pytest.raises(TrialError, match="'SamplingFrequency' is 'fast'"):
        load_trial(path, electrodes=ELECTRODES)
    Path(str(path).replace("_emg.tsv", "_motion.tsv")).unlink()
    _tsv_sidecar_ok = json.dumps({"SamplingFrequency": 1000.0, "Units": "mV"})
    Path(str(path).replace(".tsv", ".json")).write_text(_tsv_sidecar_ok)
    with pytest.raises(TrialError, match="missing IMU file"):
        load_trial(path, electrodes=ELECTRODES)


def test_real_vicon_c3d_with_a_label_map(tmp_path):
    """A real Vicon Nexus recording (PyBiomech example data, MIT; tests/data/real_c3d):
    34 analog channels at 1000 Hz (force plates in N / N mm, 16 EMG in V), 106 points in mm.
    Its leg EMG channels stand in for the trunk electrodes through a label map."""
    rec = read_c3d(REAL)
    assert rec.analog.shape == (34, 2740) and rec.analog_rate_hz == 1000.0
    assert rec.point_rate_hz == 100.0 and rec.points.shape == (106, 274, 3)
    assert rec.point_units == "mm" and not rec.parameters.integer_format
    emg_labels = [lab for lab in rec.analog_labels if lab.startswith("Voltage.")]
    assert len(emg_labels) == 16
    assert {rec.analog_units[rec.analog_labels.index(lab)] for lab in emg_labels} == {"V"}
    assert rec.analog_units[0] == "N" and "Nmm" in rec.analog_units
    mp = tmp_path / "map.tsv"
    sources = [lab for lab in emg_labels if not lab.endswith("REF")][:14]
    mp.write_text("source_label\tchannel\n" + "".join(f"{a}\t{b}\n" for a, b in
                                                      zip(sources, NAMES, strict=True)))
    tr = load_trial(REAL, electrodes=ELECTRODES, label_map=load_label_map(mp), imu=False)
    assert tr.emg.rate_hz == 1000.0 and tr.emg.n_samples == 2740 and tr.imu is None
    first = rec.analog_labels.index(sources[0])
    assert np.array_equal(tr.emg.data[0], rec.analog[first])  # V stays V
    rms = np.sqrt(np.mean((tr.emg.data - tr.emg.data.mean(axis=1, keepdims=True)) ** 2,
                          axis=1))
    assert np.all((rms > 1e-6) & (rms < 1e-3))  # surface EMG amplitudes, in volts
    # no inclinations in it; the channels listed are the file's, as the label map names them
    with pytest.raises(TrialError, match=r"missing IMU channels 'imu_c7', 'imu_t11', 'imu_s1' "
                                         r"\(channels in the file, as the label map names them: "
                                         r"PELO, PELA") as exc:
        load_trial(REAL, electrodes=ELECTRODES, label_map=load_label_map(mp))
    assert len(exc.value.problems) == 1


def test_numpy_reader_is_bit_identical_to_ezc3d(tmp_path):
    """The project's reader against ezc3d (in its guarded worker): a real Vicon float file
    (with missing points) and an integer file with offsets and a general scale."""
    rng = np.random.default_rng(5)
    counts = rng.integers(-30000, 30000, size=(4, 600)).astype(np.int16)
    pts = rng.normal(0, 50, size=(2, 60, 3))
    write_c3d(tmp_path / "i.c3d", point_labels=["a", "b"], points=pts, point_rate_hz=100.0,
              point_units="mm", point_scale=0.1, analog_labels=list("wxyz"),
              analog_counts=counts, analog_rate_hz=1000.0,
              analog_scale=np.array([1e-4, 3e-3, 1.0, 0.5]),
              analog_offset=np.array([0, 5, 100, 2047]), analog_units=["V"] * 4,
              gen_scale=0.25)
    for path in (REAL, tmp_path / "i.c3d"):
        a, b = read_c3d(path, reader="ezc3d"), read_c3d(path, reader="numpy")
        assert np.array_equal(a.analog, b.analog)
        assert np.array_equal(a.points, b.points, equal_nan=True)
        assert a.analog_labels == b.analog_labels and a.point_labels == b.point_labels
    assert np.isnan(read_c3d(REAL, reader="numpy").points).any()
    with pytest.raises(ValueError, match="reader 'btk'"):
        read_c3d(REAL, reader="btk")
