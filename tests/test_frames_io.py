"""Reading frames: TSV/CSV tables, OpenSim .sto/.mot files with a column map, and the errors.

Every file is written by the test with values chosen by hand; the expected values are those
numbers (or, for mapped columns, the map's formula applied by hand); the error tests check
the file, line and column the message names against where the test put the fault.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from pipeline.io.frames import FramesError, read_frames, read_table, write_frames_tsv
from pipeline.vocabulary import ELECTRODES

HEADER = "time_s\tt11_deg\ts1_deg\thand_lever_m\thand_height_m\tload_n"


def _write(path, lines):
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def test_tsv_values_nemg_subset_and_ignored_columns(tmp_path):
    f = _write(tmp_path / "trial.tsv", [
        "# a comment line",
        HEADER + "\tnemg_multifidus\tforce_plate_z\tnemg_rectus_abdominis",
        "0.0\t0\t0\t0.30\t0.10\t0\t0.05\t700\t0.02",
        "",
        "0.1\t10.5\t2.5\t0.35\t-0.05\t49.05\t0.10\t720\t0.03",
    ])
    fr = read_frames(f, electrodes=ELECTRODES)
    assert fr.n_frames == 2
    np.testing.assert_array_equal(fr.time_s, [0.0, 0.1])
    np.testing.assert_array_equal(fr.t11_deg, [0.0, 10.5])
    np.testing.assert_array_equal(fr.s1_deg, [0.0, 2.5])
    np.testing.assert_array_equal(fr.hand_height_m, [0.10, -0.05])
    np.testing.assert_array_equal(fr.load_n, [0.0, 49.05])
    assert sorted(fr.nemg) == ["multifidus", "rectus_abdominis"]
    np.testing.assert_array_equal(fr.nemg["multifidus"], [0.05, 0.10])
    assert fr.ignored_columns == ("force_plate_z",)
    assert fr.l5s1_position_m is None
    np.testing.assert_array_equal(fr.lines, [3, 5])  # comment and blank lines counted


def test_csv_with_the_l5s1_position(tmp_path):
    f = _write(tmp_path / "trial.csv", [
        "time_s,t11_deg,s1_deg,hand_lever_m,hand_height_m,load_n,l5s1_x_m,l5s1_y_m",
        "0,1,0.5,0.3,0.1,10,0.01,-0.02",
        "0.05,2,1.0,0.3,0.1,10,0.02,-0.04",
        "0.1,3,1.5,0.3,0.1,10,0.03,-0.06",
    ])
    fr = read_frames(f, electrodes=ELECTRODES)
    np.testing.assert_array_equal(fr.l5s1_position_m, [[0.01, -0.02], [0.02, -0.04],
                                                       [0.03, -0.06]])
    assert fr.nemg == {}


@pytest.mark.parametrize("row, column, fragment", [
    ("0.1\t10\tabc\t0.3\t0.1\t0", "s1_deg", "'abc' is not a number"),
    ("0.1\t10\tnan\t0.3\t0.1\t0", "s1_deg", "not a finite number"),
    ("0.1\t10\t2\t0.3\t0.1\t-5", "load_n", "expected a load >= 0 N"),
    ("0.0\t10\t2\t0.3\t0.1\t0", "time_s", "expected a time after"),
])
def test_a_bad_value_names_the_file_line_and_column(tmp_path, row, column, fragment):
    f = _write(tmp_path / "bad.tsv", [HEADER, "0.0\t0\t0\t0.3\t0.1\t0", row])
    with pytest.raises(FramesError) as err:
        read_frames(f, electrodes=ELECTRODES)
    text = str(err.value)
    assert text.startswith(f"{f}: line 3, column '{column}'")
    assert fragment in text and "\n" not in text


def test_nemg_out_of_range_and_short_rows(tmp_path):
    f = _write(tmp_path / "emg.tsv", [HEADER + "\tnemg_iliocostalis",
                                      "0\t0\t0\t0.3\t0.1\t0\t0.2", "1\t0\t0\t0.3\t0.1\t0\t1.7"])
    with pytest.raises(FramesError, match=r"line 3, column 'nemg_iliocostalis': 1\.7, "
                                          r"expected a fraction of MVC in \[0, 1\.5\]"):
        read_frames(f, electrodes=ELECTRODES)
    g = _write(tmp_path / "short.tsv", [HEADER, "0\t0\t0\t0.3\t0.1"])
    with pytest.raises(FramesError, match=r"line 2: 5 values, expected 6"):
        read_frames(g, electrodes=ELECTRODES)
    h = _write(tmp_path / "missing.tsv", ["time_s\tt11_deg", "0\t0"])
    with pytest.raises(FramesError, match=r"no column s1_deg, hand_lever_m, hand_height_m, "
                                          r"load_n"):
        read_frames(h, electrodes=ELECTRODES)


def _mot(path, labels, rows, *, degrees: str | None = "yes"):
    lines = [path.stem, "version=1", f"nRows={len(rows)}", f"nColumns={len(labels)}"]
    if degrees is not None:
        lines.append(f"inDegrees={degrees}")
    lines += ["endheader", "\t".join(labels)]
    lines += ["\t".join(f"{v:.10g}" for v in r) for r in rows]
    return _write(path, lines)


def test_opensim_mot_in_radians_with_a_column_map(tmp_path):
    """inDegrees=no: the *_deg fields are turned into degrees before scale and offset."""
    times = [0.0, 1 / 15, 2 / 15]
    lumbar = [0.0, 0.2, 0.4]  # rad
    tilt = [0.0, -0.05, -0.1]  # rad, OpenSim pelvis_tilt (negative: anterior = flexion here)
    rows = [[t, a, b, 0.9] for t, a, b in zip(times, lumbar, tilt, strict=True)]
    f = _mot(tmp_path / "ik.mot", ["time", "lumbar_flex", "pelvis_tilt", "knee"], rows,
             degrees="no")
    column_map = {"t11_deg": {"column": "lumbar_flex", "scale": 1.0, "offset": 2.0},
                  "s1_deg": {"column": "pelvis_tilt", "scale": -1.0},
                  "hand_lever_m": {"value": 0.4}, "hand_height_m": {"value": -0.2},
                  "load_n": {"value": 98.1}}
    fr = read_frames(f, column_map=column_map, electrodes=ELECTRODES)
    np.testing.assert_allclose(fr.t11_deg, [math.degrees(x) + 2.0 for x in lumbar],
                               rtol=1e-12)
    np.testing.assert_allclose(fr.s1_deg, [-math.degrees(x) for x in tilt], rtol=1e-12)
    np.testing.assert_allclose(fr.time_s, times, rtol=1e-9)
    np.testing.assert_array_equal(fr.load_n, [98.1] * 3)
    assert fr.ignored_columns == ("knee",)


def test_emg_sto_left_right_mean_interpolated_to_the_frames(tmp_path):
    """A 1 kHz .sto of left/right envelopes: the field is the mean of the pair, linearly
    interpolated to the 15 Hz frames (the envelopes here are linear in time, so the
    interpolation is exact)."""
    t_emg = np.arange(0.0, 0.5001, 0.001)
    left, right = 0.1 + 0.2 * t_emg, 0.3 + 0.1 * t_emg
    emg = _mot(tmp_path / "emg.sto", ["time", "LES_L", "LES_R", "EOL"],
               [[t, a, b, 0.05] for t, a, b in zip(t_emg, left, right, strict=True)],
               degrees=None)
    frames_t = np.arange(0.0, 0.46, 1 / 15)
    kin = _mot(tmp_path / "ik.mot", ["time", "t11", "s1"],
               [[t, 5.0, 1.0] for t in frames_t])
    fr = read_frames(kin, column_map={"t11_deg": "t11", "s1_deg": "s1",
                                      "hand_lever_m": {"value": 0.3},
                                      "hand_height_m": {"value": 0.0},
                                      "load_n": {"value": 0.0}},
                     emg_path=emg, emg_column_map={
                         "nemg_longissimus_l1": {"columns": ["LES_L", "LES_R"]}},
                     electrodes=ELECTRODES)
    assert list(fr.nemg) == ["longissimus_l1"]
    np.testing.assert_allclose(fr.nemg["longissimus_l1"], 0.2 + 0.15 * frames_t, atol=1e-12)
    assert fr.ignored_columns == ("emg.sto:EOL",)


def test_storage_and_map_errors(tmp_path):
    f = _write(tmp_path / "noend.mot", ["ik", "version=1", "time\tt11"])
    with pytest.raises(FramesError, match="no 'endheader' line"):
        read_table(f)
    kin = _mot(tmp_path / "ik.mot", ["time", "t11"], [[0.0, 1.0], [0.1, 2.0], [0.2, 3.0]])
    with pytest.raises(FramesError, match=r"column\(s\) lumbar \(mapped to 't11_deg'"):
        read_frames(kin, column_map={"t11_deg": "lumbar"}, electrodes=ELECTRODES)
    with pytest.raises(FramesError, match="unknown field"):
        read_frames(kin, column_map={"t12_deg": "t11"}, electrodes=ELECTRODES)
    with pytest.raises(FramesError, match="'scale' must be a number"):
        read_frames(kin, column_map={"t11_deg": {"column": "t11", "scale": "x"}},
                    electrodes=ELECTRODES)
    emg = _mot(tmp_path / "emg.sto", ["time", "nemg_multifidus"],
               [[0.05, 0.1], [0.3, 0.1]], degrees=None)
    with pytest.raises(FramesError, match=r"line 8, column 'time_s': 0 s is outside the EMG "
                                          r"file's 0.05-0.3 s"):
        read_frames(kin, column_map={"t11_deg": "t11", "s1_deg": {"value": 0.0},
                                     "hand_lever_m": {"value": 0.3},
                                     "hand_height_m": {"value": 0.0},
                                     "load_n": {"value": 0.0}},
                    emg_path=emg, electrodes=ELECTRODES)
    with pytest.raises(FramesError, match="unknown file type"):
        read_table(tmp_path / "x.xlsx")


def test_written_results_read_back(tmp_path):
    out = tmp_path / "r.tsv"
    write_frames_tsv(out, {"time_s": [0.0, 0.1], "solved": [True, False],
                           "x_n": [1.5, float("nan")], "status": ["solved", "x"]})
    assert out.read_text().splitlines() == ["time_s\tsolved\tx_n\tstatus",
                                            "0\t1\t1.5\tsolved", "0.1\t0\t\tx"]
