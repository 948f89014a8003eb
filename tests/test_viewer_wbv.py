"""``trunkstab view --mcap wbv.mcap``: a whole-body-vibration run's MCAP -> rerun recording.

The MCAPs are written by the command itself (``trunkstab wbv ... --out DIR``: 2 s of white
noise, active and passive model), the recordings by ``view --save``, and read back with
``rerun.chunk.RrdReader``. Every expected value is read from the MCAP (or, for the muscle
groups, from the prefix table of ``pipeline/data/trunk_model.yaml``), never from the viewer.
"""

from __future__ import annotations

import json
from collections import defaultdict
from pathlib import Path

import numpy as np
import pytest
import yaml

from pipeline.anatomy.data import DATA_DIR
from pipeline.cli import view as view_cli
from pipeline.cli import wbv as wbv_cli
from pipeline.io.mcap_log import read_mcap

from .rrd_rows import read_rrd

DURATION_S = 2.0
LEVELS = ("L5S1", "L4L5", "L3L4", "L2L3", "L1L2", "T12L1")


def _wbv_run(out: Path, muscles: str) -> Path:
    code = wbv_cli.main(["wbv", "--excitation", "white-noise", "--duration-s",
                         f"{DURATION_S:g}", "--band-hz", "1", "15", "--muscles", muscles,
                         "--out", str(out)])
    assert code == 0
    return out / "wbv.mcap"


@pytest.fixture(scope="module")
def mcap_file(tmp_path_factory) -> Path:
    return _wbv_run(tmp_path_factory.mktemp("wbv_active"), "active")


@pytest.fixture(scope="module")
def passive_mcap(tmp_path_factory) -> Path:
    return _wbv_run(tmp_path_factory.mktemp("wbv_passive"), "passive")


def _source(path: Path) -> dict[str, list]:
    out: dict[str, list] = defaultdict(list)
    for topic, t_ns, msg in read_mcap(path):
        out[topic].append((t_ns, msg))
    return out


@pytest.fixture(scope="module")
def source(mcap_file) -> dict:
    """The MCAP's messages by topic: [(log_time_ns, payload)]."""
    return _source(mcap_file)


def _read_rrd(path: Path, store=None) -> dict[str, list[dict]]:
    return read_rrd(path, timeline="sim_time", store=store)


def _temporal(rows: list[dict]) -> list[dict]:
    return [r for r in rows if r.get("sim_time") is not None]


def _static(rows: list[dict]) -> list[dict]:
    return [r for r in rows if r.get("sim_time") is None]


def _values(rows: list[dict]) -> np.ndarray:
    return np.array([r["Scalars:scalars"][0] for r in _temporal(rows)], dtype=float)


def _times(rows: list[dict]) -> list[int]:
    return [r["sim_time"] for r in _temporal(rows)]


@pytest.fixture(scope="module")
def rrd(mcap_file, tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("wbv_rrd") / "wbv.rrd"
    assert view_cli.main(["view", "--mcap", str(mcap_file), "--save", str(out)]) == 0
    return out


@pytest.fixture(scope="module")
def rows(rrd) -> dict[str, list[dict]]:
    return _read_rrd(rrd)


def _groups(names: list[str]) -> dict[str, list[int]]:
    table = yaml.safe_load((DATA_DIR / "trunk_model.yaml").read_text(encoding="utf-8"))
    out: dict[str, list[int]] = defaultdict(list)
    for i, name in enumerate(names):
        out[next(e["group"] for e in table["muscle_groups"]
                 if name.startswith(e["prefix"]))].append(i)
    return out


# ----------------------------------------------------------------------------------------------
# the recording
# ----------------------------------------------------------------------------------------------


def test_stores_and_blueprint(rrd):
    from rerun.chunk import RrdReader

    reader = RrdReader(rrd)
    recordings = reader.recordings()
    assert len(recordings) == 1 and recordings[0].application_id == "trunkstab"
    assert recordings[0].recording_id.startswith("wbv-")
    blueprints = reader.blueprints()
    assert len(blueprints) == 1
    kinds: dict[str, int] = defaultdict(int)
    names = set()
    for chunk in reader.stream(store=blueprints[0]):
        for row in chunk.to_record_batch().to_pylist():
            for value in row.get("ViewBlueprint:class_identifier") or []:
                kinds[value] += 1
            names.update(row.get("ViewBlueprint:display_name") or [])
    # accelerations, base reaction, L5-S1, level compression, level shear, muscle groups,
    # largest muscles, critical q
    assert kinds["TimeSeries"] == 8 and kinds["TextDocument"] == 2
    assert {"accelerations (m/s^2)", "L5-S1 compression and shear (N)", "critical q",
            "muscle groups (N)", "results", "about"} <= names


def test_entity_paths_counts_and_times(rows, source):
    names = source["/wbv/summary"][0][1]["muscle_names"]
    forces = np.array([m["force_n"] for _, m in source["/wbv/muscles"]])
    peak = forces.max(axis=0)
    largest = sorted(range(len(names)), key=lambda i: (-peak[i], i))[:10]
    per_step = {"/seat/accel_ms2", "/seat/base_reaction_n", "/l5s1/compression_n",
                "/l5s1/shear_n", "/accel/head_ms2", "/accel/l3_ms2"}
    per_step |= {f"/levels/{lv}/{name}" for lv in LEVELS
                 for name in ("compression_n", "shear_n")}
    per_step |= {f"/muscles/groups/{g}/force_n" for g in _groups(names)}
    per_step |= {f"/muscles/largest/{names[i]}/force_n" for i in largest}
    expected = per_step | {"/stability/critical_q", "/results/summary", "/results/about"}
    ours = {e for e in rows if not e.startswith("/__properties")}
    assert ours == expected, sorted(ours ^ expected)
    assert len([e for e in rows if e.startswith("/muscles/groups/")]) == 10
    assert len([e for e in rows if e.startswith("/muscles/largest/")]) == 10
    step_times = [t for t, _ in source["/wbv/seat"]]
    n_steps = int(round(DURATION_S / 0.002)) + 1
    assert len(step_times) == n_steps
    assert step_times == [int(round(k * 0.002 * 1e9)) for k in range(n_steps)]
    for topic in ("/wbv/l5s1", "/wbv/levels", "/wbv/accel", "/wbv/muscles"):
        assert [t for t, _ in source[topic]] == step_times, topic
    for entity in per_step:
        assert len(_temporal(rows[entity])) == len(source["/wbv/seat"]), entity
        assert _times(rows[entity]) == step_times, entity
        style = _static(rows[entity])
        assert len(style) == 1 and style[0]["SeriesLines:names"], entity
    assert _times(rows["/stability/critical_q"]) == [t for t, _ in source["/wbv/stability"]]
    assert len(source["/wbv/stability"]) == 41  # every 0.05 s over 2 s
    for entity in ("/results/summary", "/results/about"):
        assert _temporal(rows[entity]) == [] and len(rows[entity]) == 1, entity


def test_values_match_the_mcap(rows, source):
    summary = source["/wbv/summary"][0][1]
    seat = source["/wbv/seat"]
    np.testing.assert_array_equal(_values(rows["/seat/accel_ms2"]),
                                  [m["accel_ms2"] for _, m in seat])
    np.testing.assert_array_equal(_values(rows["/seat/base_reaction_n"]),
                                  [m["base_reaction_n"] for _, m in seat])
    compression = _values(rows["/l5s1/compression_n"])
    np.testing.assert_array_equal(compression, [m["compression_n"]
                                                for _, m in source["/wbv/l5s1"]])
    np.testing.assert_array_equal(_values(rows["/l5s1/shear_n"]),
                                  [m["shear_n"] for _, m in source["/wbv/l5s1"]])
    assert compression.max() == max(m["compression_n"] for _, m in source["/wbv/l5s1"])
    assert compression.max() == summary["l5s1_compression_max_n"]
    assert _values(rows["/seat/base_reaction_n"]).max() == summary["base_reaction_max_n"]
    for k, lv in enumerate(LEVELS):
        assert all(m["levels"][k] == lv for _, m in source["/wbv/levels"])
        for name in ("compression_n", "shear_n"):
            np.testing.assert_array_equal(_values(rows[f"/levels/{lv}/{name}"]),
                                          [m[name][k] for _, m in source["/wbv/levels"]])
    for key in ("head_ms2", "l3_ms2"):
        np.testing.assert_array_equal(_values(rows[f"/accel/{key}"]),
                                      [m[key] for _, m in source["/wbv/accel"]])
    assert np.abs(_values(rows["/accel/head_ms2"])).max() == summary["head_accel_peak_ms2"]
    cq = _values(rows["/stability/critical_q"])
    expected = [np.nan if m["critical_q"] is None else m["critical_q"]
                for _, m in source["/wbv/stability"]]
    np.testing.assert_array_equal(cq, expected)
    assert np.nanmax(cq) == summary["critical_q_max"]


def test_muscles_match_the_mcap(rows, source):
    names = source["/wbv/summary"][0][1]["muscle_names"]
    forces = np.array([m["force_n"] for _, m in source["/wbv/muscles"]])
    assert forces.shape[1] == len(names) == 83
    for group, idx in _groups(names).items():
        np.testing.assert_allclose(_values(rows[f"/muscles/groups/{group}/force_n"]),
                                   forces[:, idx].sum(axis=1), rtol=1e-12, atol=1e-9)
    largest = [e.split("/")[3] for e in rows if e.startswith("/muscles/largest/")]
    peaks = {name: forces[:, names.index(name)].max() for name in largest}
    others = [forces[:, i].max() for i, n in enumerate(names) if n not in peaks]
    assert min(peaks.values()) >= max(others) and min(peaks.values()) > 0
    for name in largest:
        np.testing.assert_array_equal(_values(rows[f"/muscles/largest/{name}/force_n"]),
                                      forces[:, names.index(name)])


def test_results_panel(rows, source):
    summary = source["/wbv/summary"][0][1]
    row = rows["/results/summary"][0]
    text = row["TextDocument:text"][0]
    assert row["apms_peak_hz"] == [summary["apms_peak_hz"]]
    assert row["stht_peak_hz"] == [summary["stht_peak_hz"]]
    assert row["l5s1_compression_max_n"] == [summary["l5s1_compression_max_n"]]
    assert row["critical_q_max"] == [summary["critical_q_max"]]
    assert row["natural_frequencies_hz"] == summary["natural_frequencies_hz"]
    assert f"| apparent mass peak | {summary['apms_peak_hz']:.2f} Hz" in text
    assert f"| seat-to-head transmissibility peak | {summary['stht_peak_hz']:.2f} Hz" in text
    assert ", ".join(f"{f:.2f}" for f in summary["natural_frequencies_hz"]) + " Hz" in text
    assert f"{summary['l5s1_compression_max_n']:.1f} N" in text
    for lv in summary["levels_max"]:
        assert f"| {lv['name']} | {lv['compression_max_n']:.1f} |" in text
    about = rows["/results/about"][0]["TextDocument:text"][0]
    assert "wbv.mcap" in about and "`/wbv/seat` 1001" in about


def test_passive_run(passive_mcap, tmp_path, capsys):
    """No /wbv/muscles: no muscle entities or views; critical q is null (NaN) throughout."""
    out = tmp_path / "passive.rrd"
    assert view_cli.main(["view", "--mcap", str(passive_mcap), "--save", str(out)]) == 0
    assert capsys.readouterr().err == ""  # expected gaps are notes, not warnings
    rows = _read_rrd(out)
    source = _source(passive_mcap)
    assert "/wbv/muscles" not in source
    assert not [e for e in rows if e.startswith("/muscles")]
    assert len(_temporal(rows["/l5s1/compression_n"])) == len(source["/wbv/l5s1"])
    cq = _values(rows["/stability/critical_q"])
    assert cq.size == len(source["/wbv/stability"]) and np.all(np.isnan(cq))
    assert "passive model" in rows["/results/about"][0]["TextDocument:text"][0]


def test_content_is_deterministic(mcap_file, tmp_path):
    """Same recording id, entities, times and values on every run (rerun's row ids aside)."""
    from rerun.chunk import RrdReader

    digests, ids = [], []
    for k in range(2):
        out = tmp_path / f"run{k}.rrd"
        assert view_cli.main(["view", "--mcap", str(mcap_file), "--save", str(out)]) == 0
        ids.append(RrdReader(out).recordings()[0].recording_id)
        digests.append({e: sorted(json.dumps({c: v for c, v in r.items()
                                              if c != "rerun.controls.RowId"},
                                             sort_keys=True, default=str) for r in rs)
                        for e, rs in _read_rrd(out).items()})
    assert ids[0] == ids[1]
    assert digests[0] == digests[1]


# ----------------------------------------------------------------------------------------------
# the command line
# ----------------------------------------------------------------------------------------------


def _run(argv, capsys):
    from pipeline.cli.parser import OneLineParser

    parser = OneLineParser(prog="trunkstab")
    view_cli.add_parser(parser.add_subparsers(dest="command", required=True,
                                              parser_class=OneLineParser), OneLineParser)
    try:
        args = parser.parse_args(argv)
        code = args.run(args)
    except SystemExit as exc:
        code = exc.code
    out, err = capsys.readouterr()
    return code, out, err


def test_save_message(mcap_file, tmp_path, capsys):
    out = tmp_path / "w.rrd"
    code, stdout, err = _run(["view", "--mcap", str(mcap_file), "--save", str(out)], capsys)
    assert code == 0 and err == ""
    assert "WBV run (erect, active model, default buttocks, white-noise, 2 s)" in stdout
    assert "1001 steps" in stdout and f"rerun {out}" in stdout


@pytest.mark.parametrize("argv, message", [
    (["--mcap", "WBV", "--task", "shoulder10", "--save", "x.rrd"],
     "--task: WBV is a whole-body-vibration MCAP, which has no tasks"),
    (["--subject", "sub-01", "--save", "x.rrd"],
     "--subject: SUBJECT_MCAP is a whole-body-vibration MCAP"),
])
def test_subject_and_task_do_not_apply(argv, message, mcap_file, tmp_path, capsys,
                                       monkeypatch):
    monkeypatch.chdir(tmp_path)
    target = view_cli.subject_mcap(".", "sub-01")
    target.parent.mkdir(parents=True)
    target.write_bytes(mcap_file.read_bytes())
    names = {"WBV": str(mcap_file), "SUBJECT_MCAP": str(target)}
    argv = [names.get(a, a) for a in argv]
    message = message.replace("WBV", names["WBV"]).replace("SUBJECT_MCAP", str(target))
    code, out, err = _run(["view", *argv], capsys)
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and err.startswith("trunkstab view: error: "), err
    assert message in err, err
    assert not (tmp_path / "x.rrd").exists()


def test_damaged_wbv_mcap_is_one_line_exit_2(source, tmp_path, capsys):
    """A /wbv/summary without the step topics: the message names the file and the topics."""
    from pipeline.io.mcap_log import McapLog

    bad = tmp_path / "partial.mcap"
    with McapLog(bad) as log:
        log.write("/wbv/summary", 0, source["/wbv/summary"][0][1],
                  {"title": "trunkstab.WbvSummary", "type": "object"})
    code, out, err = _run(["view", "--mcap", str(bad), "--save", str(tmp_path / "x.rrd")],
                          capsys)
    assert code == 2 and out == ""
    assert err.count("\n") == 1
    assert f"{bad}: a WBV MCAP without /wbv/seat, /wbv/l5s1, /wbv/levels, /wbv/accel" in err
    assert not (tmp_path / "x.rrd").exists()
