"""The stages in one process on a two-subject workspace: outputs, statuses, exclusions."""

import json
import os
import subprocess
import sys
import time

import numpy as np
import pandas as pd
import pytest

from pipeline.cohort import COLUMNS
from pipeline.io.mcap_log import read_mcap
from pipeline.io.model_log import MODEL_TOPICS
from stages import (
    cohort,
    ingest,
    lift,
    report,
    scale,
    solve,
    stability,
    synth,
    uncertainty,
    validate,
)
from stages.workspace import make_workspace

REQUIRED = ["participant_id", "sex", "age_yr", "height_m", "mass_kg", "task", "posture",
            "load_pct", "load_height_m", "external_moment_nm", "emg_back_sum", "emg_abd_sum",
            "emg_coactivity", "force_coactivity", "trunk_stiffness_first",
            "trunk_stiffness_second", "trunk_stiffness_total", "sm_hand_n", "sm_t1_n",
            "critical_q", "l5s1_compression_n", "l5s1_shear_n", "converged", "feasible",
            "max_residual_nm"]


def _all(pids):
    synth.main([])
    scale.main([])
    for pid in pids:
        ingest.main([pid])
        solve.main([pid])
        stability.main([pid])
        lift.main([pid])
    cohort.main([])
    validate.main([])
    uncertainty.main([])
    report.main([])


@pytest.fixture(scope="module")
def workspace(tmp_path_factory):
    ws = make_workspace(tmp_path_factory.mktemp("ws"), subjects=2)
    old = os.getcwd()
    os.chdir(ws)
    try:
        _all(["sub-01", "sub-02"])
        yield ws
    finally:
        os.chdir(old)


def test_cohort_table_has_every_subject_task_and_column(workspace):
    df = pd.read_csv(workspace / "reports" / "cohort_results.csv")
    assert list(df.columns) == list(COLUMNS)
    assert set(REQUIRED) <= set(df.columns)
    assert len(df) == 18 and sorted(df["participant_id"].unique()) == ["sub-01", "sub-02"]
    assert df[REQUIRED].notna().all().all()
    assert df["converged"].all() and df["feasible"].all()
    # seed 003 Eq. 5-6 recomputed from the nEMG columns
    back = df[["nemg_longissimus_t11", "nemg_longissimus_l1", "nemg_iliocostalis",
               "nemg_multifidus"]].sum(axis=1)
    abd = df[["nemg_external_oblique", "nemg_internal_oblique",
              "nemg_rectus_abdominis"]].sum(axis=1)
    assert np.allclose(df["emg_back_sum"], back) and np.allclose(df["emg_abd_sum"], abd)
    assert np.allclose(df["emg_coactivity"], abd / (abd + back))
    l5 = df[df["posture"] == "l5s1"]
    assert np.allclose(l5["external_moment_nm"],
                       l5["load_pct"] / 100 * l5["mass_kg"] * 9.81 * 0.12 * l5["height_m"],
                       rtol=0.02)
    assert (pd.read_csv(workspace / "reports" / "exclusions.csv")).empty


def test_status_records_and_the_subject_mcap(workspace):
    for stage in ("ingest", "solve", "stability"):
        rec = json.loads((workspace / "build" / stage / "sub-02" /
                          "sub-02_status.json").read_text())
        assert rec["status"] == "ok" and rec["stage"] == stage
    topics = {}
    for topic, _, msg in read_mcap(workspace / "build" / "stability" / "sub-02" /
                                   "sub-02.mcap"):
        topics.setdefault(topic, []).append(msg)
    for t in MODEL_TOPICS:
        assert len(topics[t]) == 9, t
    assert {"/emg/raw", "/emg/nemg", "/imu/inclination", "/trials"} <= set(topics)
    muscles = topics["/model/muscles"][0]["muscles"]
    assert len(muscles) == 83 and all(len(m["path_m"]) >= 2 for m in muscles)
    stab = json.loads((workspace / "build" / "stability" / "sub-02" /
                       "sub-02_stability.json").read_text())
    df = pd.read_csv(workspace / "reports" / "cohort_results.csv")
    row = df[(df["participant_id"] == "sub-02") & (df["task"] == "shoulder10")].iloc[0]
    assert row["sm_hand_n"] == pytest.approx(stab["tasks"]["shoulder10"]["sm_hand_n"])


def test_validation_and_report(workspace):
    val = json.loads((workspace / "reports" / "validation.json").read_text())
    assert val["available"] and val["loads"]["n"] == 18
    # recovery by quantity over the 18 subject-tasks; the driver study of both subjects
    # (sub-01 and sub-02 are in synth_cohort.yaml's driver_study) with the cohort's own row
    rel = val["recovery"]["relative"]
    assert {"l5s1_compression_n", "sm_hand_n", "sm_t1_n"} <= set(rel)
    assert all(rel[q]["n"] == 18 for q in ("l5s1_compression_n", "sm_hand_n", "sm_t1_n"))
    drivers = val["drivers"]
    assert drivers["available"] and drivers["subjects"] == ["sub-01", "sub-02"]
    assert set(drivers["variants"]) == {"none", "all", "recorded", "rhythm", "sigma_max",
                                        "passive_fibre", "coactivation", "emg_nonlinearity",
                                        "crosstalk"}
    assert drivers["variants"]["recorded"]["l5s1_compression_n"]["n"] == 18
    html = (workspace / "reports" / "report.html").read_text()
    for anchor in ("methods", "cohort", "exclusions", "validation"):
        assert f'id="{anchor}"' in html
    metrics = json.loads((workspace / "reports" / "metrics.json").read_text())
    assert metrics["subjects_included"] == 2


def test_lift_trials_per_subject_against_their_truth(workspace):
    lifts = pd.read_csv(workspace / "reports" / "lift_summary.csv")
    assert sorted(zip(lifts["participant_id"], lifts["task"], strict=True)) == [
        ("sub-01", "liftsquat15"), ("sub-01", "liftstoop05"),
        ("sub-02", "liftsquat15"), ("sub-02", "liftstoop05")]
    assert (lifts["error"].isna()).all() and (lifts["solved"] == lifts["frames"]).all()
    # four electrode pairs recorded, the others recruited without EMG
    assert set(lifts["electrodes"]) == {
        "longissimus_l1;iliocostalis;external_oblique;rectus_abdominis"}
    # the peaks' times lie inside the trial (a lift: down, pause with the box, up)
    for row in lifts.itertuples():
        frames = pd.read_csv(workspace / "build" / "lift" / row.participant_id /
                             f"{row.participant_id}_task-{row.task}_run-1_frames.tsv", sep="\t")
        assert len(frames) == row.frames
        i = frames["l5s1_extension_moment_nm"].idxmax()
        assert frames["time_s"][i] == pytest.approx(row.peak_l5s1_extension_moment_time_s)
        assert row.inertial_moment_rms_nm > 1.0
    # the dynamic mode recovers the simulator's L5-S1 moment within 5 % r.m.s. of its peak;
    # the quasi-static mode is off by the inertia it leaves out
    val = json.loads((workspace / "reports" / "validation.json").read_text())["lifts"]
    assert val["n"] == 4
    for task, s in val["by_task"].items():
        assert s["dynamic_rms_over_peak"]["max"] < 0.05, task
        assert s["quasi_static_rms_over_peak"]["median"] > \
            s["dynamic_rms_over_peak"]["median"], task
    html = (workspace / "reports" / "report.html").read_text()
    assert 'id="lifts"' in html and "liftsquat15" in html


def test_a_corrupt_recording_excludes_only_its_subject(workspace, tmp_path):
    bad = workspace / "subjects" / "sub-01" / "sub-01_task-mvcext_run-2.c3d"
    keep = bad.read_bytes()
    old = os.getcwd()
    os.chdir(workspace)
    try:
        bad.write_bytes(b"\x00" * 100)
        synth.main([])  # the recordings are data: the corrupted file is left as it is
        assert bad.read_bytes() == b"\x00" * 100
        for stage in (ingest, solve, stability):
            stage.main(["sub-01"])
        cohort.main([])
        exc = pd.read_csv("reports/exclusions.csv")
        assert list(exc["participant_id"]) == ["sub-01"] and list(exc["stage"]) == ["ingest"]
        assert "sub-01_task-mvcext_run-2.c3d: not a C3D file" in exc["reason"][0]
        df = pd.read_csv("reports/cohort_results.csv")
        assert set(df["participant_id"]) == {"sub-02"} and len(df) == 9
    finally:
        bad.write_bytes(keep)
        for stage in (ingest, solve, stability):
            stage.main(["sub-01"])
        cohort.main([])
        os.chdir(old)


def _run(ws, *args, server: bool):
    env = dict(os.environ, TRUNKSTAB_NO_SERVER="0" if server else "1")
    return subprocess.run([sys.executable, "stages/run.py", *args], cwd=ws, env=env,
                          capture_output=True, text=True, timeout=300)


def test_fork_server_and_plain_process_give_identical_outputs(workspace):
    out = workspace / "build" / "solve" / "sub-02" / "sub-02_solve.json"
    a = _run(workspace, "solve", "sub-02", server=False)
    first = out.read_bytes()
    b = _run(workspace, "solve", "sub-02", server=True)
    c = _run(workspace, "solve", "sub-02", server=True)  # a warm server this time
    assert a.returncode == b.returncode == c.returncode == 0, a.stderr + b.stderr
    assert "solve sub-02: ok" in b.stdout and "solve sub-02: ok" in c.stdout
    assert out.read_bytes() == first
    bad = _run(workspace, "nonsense", server=True)
    assert bad.returncode == 2 and "expected a stage" in bad.stderr


def test_killing_the_launcher_stops_the_stage(tmp_path):
    ws = make_workspace(tmp_path / "k", subjects=3)
    params = (ws / "params.yaml").read_text().replace("workers: 2 ", "workers: 1 ")
    (ws / "params.yaml").write_text(params)
    _run(ws, "scale", server=True)  # starts the server for this workspace
    proc = subprocess.Popen([sys.executable, "stages/run.py", "synth"], cwd=ws,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.monotonic() + 60
    first = ws / "build" / "synth" / "sub-01.json"
    while not first.exists() and time.monotonic() < deadline:
        time.sleep(0.01)
    proc.kill()
    proc.wait()
    time.sleep(3.0)  # the stage would have made the other two subjects by now
    made = [p for p in ("sub-01", "sub-02", "sub-03")
            if (ws / "build" / "synth" / f"{p}.json").exists()]
    assert made[0] == "sub-01" and "sub-03" not in made
