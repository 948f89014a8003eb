"""``trunkstab frames --mcap`` and ``trunkstab view --mcap``: the frames on a time axis.

The MCAP is written by the command from a short simulated lift; the recording by
``view --save``, read back with ``rerun.chunk.RrdReader``. Expected values come from the
results table the same command wrote (or from the MCAP for the geometry), never from the
viewer.
"""

from __future__ import annotations

import csv

import numpy as np
import pytest

from pipeline.analysis import subject_model
from pipeline.anatomy.subject import Subject
from pipeline.cli import main
from pipeline.cli import view as view_cli
from pipeline.config import merge_params
from pipeline.io.frames import write_frames_tsv
from pipeline.io.frames_log import FRAMES_TOPICS
from pipeline.io.mcap_log import read_channel_metadata, read_mcap
from pipeline.synth.lift import LiftSpec, lift_columns, simulate_lift
from pipeline.viewer.style import LOAD_SCALE_M_PER_N

from .rrd_rows import read_rrd

SUBJECT_ARGS = ["--sex", "F", "--age-yr", "30", "--height-m", "1.65", "--mass-kg", "60"]


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    out = tmp_path_factory.mktemp("frames_view")
    params = merge_params(None)
    subject = Subject(sex="F", age_yr=30.0, height_m=1.65, mass_kg=60.0)
    model, layout = subject_model(subject, params)
    spec = LiftSpec(rate_hz=15.0, box_kg=5.0, stand_s=0.2, down_s=0.8, bottom_s=0.2, up_s=0.8)
    truth = simulate_lift(model, layout, spec, params=params)
    frames = out / "lift.tsv"
    write_frames_tsv(frames, lift_columns(truth))
    table, mcap, rrd = out / "lift_out.tsv", out / "lift.mcap", out / "lift.rrd"
    assert main(["frames", str(frames), *SUBJECT_ARGS, "--dynamic", "--stability-every", "3",
                 "--out", str(table), "--mcap", str(mcap)]) == 0
    assert view_cli.main(["view", "--mcap", str(mcap), "--save", str(rrd)]) == 0
    with open(table, newline="") as fh:
        rows = list(csv.DictReader(fh, delimiter="\t"))
    return rows, mcap, rrd


def test_the_mcap_describes_itself(written):
    rows, mcap, _ = written
    meta = read_channel_metadata(mcap)
    assert set(meta) == set(FRAMES_TOPICS)
    assert all({"units", "time", "description"} <= set(m) for m in meta.values())
    times = [t for topic, t, _ in read_mcap(mcap, topics=["/frames/l5s1"])]
    expected = [round((float(r["time_s"]) - float(rows[0]["time_s"])) * 1e9) for r in rows]
    assert times == expected


def test_the_recording_plots_the_tables_values_on_the_trial_time(written):
    rows, mcap, rrd = written
    got = read_rrd(rrd, timeline="trial_time")
    moment = [r["Scalars:scalars"][0] for r in got["/l5s1/extension_moment_nm"]
              if r.get("trial_time") is not None]
    np.testing.assert_allclose(moment, [float(r["l5s1_extension_moment_nm"]) for r in rows],
                               rtol=1e-9)
    comp = [r["Scalars:scalars"][0] for r in got["/l5s1/compression_n"]
            if r.get("trial_time") is not None]
    np.testing.assert_allclose(comp, [float(r["l5s1_compression_n"]) for r in rows], rtol=1e-9)
    margins = [r for r in got["/stability/sm_hand_n"] if r.get("trial_time") is not None]
    assert len(margins) == sum(r["sm_hand_n"] != "" for r in rows)
    muscles = [e for e in got if e.startswith("/muscles/")]
    assert len(muscles) == 83
    n = len(rows)
    assert all(len([r for r in got[e] if r.get("trial_time") is not None]) == n
               for e in muscles + ["/spine/origins", "/spine/arms", "/loads/hand", "/loads/L5S1"])
    # the hand-load arrow: the load of the frame, drawn at LOAD_SCALE_M_PER_N, downward
    hand = [r for r in got["/loads/hand"] if r.get("trial_time") is not None]
    loads = [m["load_n"] for _, _, m in read_mcap(mcap, topics=["/frames/hand"])]
    for r, load in zip(hand, loads, strict=True):
        vec = r["Arrows3D:vectors"][0]
        assert vec[1] == pytest.approx(-load * LOAD_SCALE_M_PER_N, rel=1e-6, abs=1e-12)


def test_view_refuses_a_task_for_a_frames_mcap(written, capsys, tmp_path):
    _, mcap, _ = written
    code = view_cli.main(["view", "--mcap", str(mcap), "--task", "shoulder10", "--save",
                          str(tmp_path / "x.rrd")])
    assert code == 2 and "is a frames MCAP" in capsys.readouterr().err
