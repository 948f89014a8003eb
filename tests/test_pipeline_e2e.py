"""The real ``dvc repro`` on a two-subject copy: cold run, no-op, params and raw-file changes,
a corrupt recording, and a run killed mid-stage."""

import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from stages.workspace import make_workspace

pytestmark = pytest.mark.slow

DVC = str(Path(sys.executable).with_name("dvc"))
RUNNING = re.compile(r"Running stage '([^']+)'")


def _env(ws: Path) -> dict:
    return dict(os.environ, DVC_NO_ANALYTICS="1",
                DVC_SITE_CACHE_DIR=str(ws / ".dvc" / "tmp" / "site"),
                PATH=f"{Path(sys.executable).parent}:{os.environ['PATH']}")


def repro(ws: Path) -> tuple[set[str], str]:
    proc = subprocess.run([DVC, "repro"], cwd=ws, env=_env(ws), capture_output=True, text=True,
                          timeout=600)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return set(RUNNING.findall(proc.stdout)), proc.stdout


def per_subject(pid: str, *stages: str) -> set[str]:
    return {f"pipelines/{pid}/dvc.yaml:{s}" for s in stages}


@pytest.fixture(scope="module")
def ws(tmp_path_factory):
    return make_workspace(tmp_path_factory.mktemp("e2e"), subjects=2)


def test_cold_run_then_nothing_to_do(ws):
    ran, _ = repro(ws)
    everything = {"synth", "scale", "cohort", "validate", "uncertainty", "report"} | \
        per_subject("sub-01", "ingest", "solve", "stability", "lift") | \
        per_subject("sub-02", "ingest", "solve", "stability", "lift")
    assert ran == everything
    table = pd.read_csv(ws / "reports" / "cohort_results.csv")
    assert len(table) == 18 and table["sm_hand_n"].notna().all()
    ran, out = repro(ws)
    assert ran == set() and "Data and pipelines are up to date" in out


def test_changing_q_reruns_only_stability_and_what_follows(ws):
    params = ws / "params.yaml"
    text = params.read_text()
    new = re.sub(r"(?m)^  q: 70\.0", "  q: 60.0", text)
    assert new != text
    params.write_text(new)
    try:
        ran, _ = repro(ws)
        # the lift stage reads the stability params too (its margins every N frames)
        assert ran == per_subject("sub-01", "stability", "lift") | \
            per_subject("sub-02", "stability", "lift") | \
            {"cohort", "validate", "uncertainty", "report"}
        assert set(pd.read_csv(ws / "reports" / "cohort_results.csv")["q"]) == {60.0}
    finally:
        params.write_text(text)
    repro(ws)


def test_changing_one_raw_file_reruns_only_that_subject(ws):
    path = ws / "subjects" / "sub-02" / "sub-02_task-shoulder05_run-1.c3d"
    data = bytearray(path.read_bytes())
    data[-4000] ^= 0x11  # one EMG sample of a hold, still a valid file
    path.write_bytes(bytes(data))
    ran, _ = repro(ws)
    assert ran == {"synth"} | per_subject("sub-02", "ingest", "solve", "stability", "lift") | \
        {"cohort", "validate", "uncertainty", "report"}
    assert path.read_bytes() == bytes(data)  # the recording was not regenerated


def test_a_corrupt_recording_is_excluded_and_the_other_subject_finishes(ws):
    path = ws / "subjects" / "sub-01" / "sub-01_task-stand_run-2.c3d"
    keep = path.read_bytes()
    path.write_bytes(keep[:3000])
    try:
        repro(ws)
        exc = pd.read_csv(ws / "reports" / "exclusions.csv")
        assert list(exc["participant_id"]) == ["sub-01"]
        assert "sub-01_task-stand_run-2.c3d: truncated" in exc["reason"][0]
        table = pd.read_csv(ws / "reports" / "cohort_results.csv")
        assert set(table["participant_id"]) == {"sub-02"} and len(table) == 9
        assert "sub-01" in (ws / "reports" / "report.html").read_text()
    finally:
        path.write_bytes(keep)
    repro(ws)
    assert len(pd.read_csv(ws / "reports" / "cohort_results.csv")) == 18


def test_a_run_killed_mid_stage_is_redone_not_trusted(ws):
    reference = (ws / "reports" / "cohort_results.csv").read_bytes()
    shutil.rmtree(ws / "build" / "solve" / "sub-02")  # forces sub-02's solve to run again
    proc = subprocess.Popen([DVC, "repro"], cwd=ws, env=_env(ws), stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, start_new_session=True)
    seen = ""
    deadline = time.monotonic() + 120
    while "stages/run.py solve sub-02" not in seen and time.monotonic() < deadline:
        line = proc.stdout.readline()
        if not line:
            break
        seen += line
    assert "solve sub-02" in seen, seen
    os.killpg(proc.pid, signal.SIGKILL)  # dvc, its shell and the stage launcher
    proc.wait()
    status = subprocess.run([DVC, "status"], cwd=ws, env=_env(ws), capture_output=True,
                            text=True).stdout
    assert "pipelines/sub-02/dvc.yaml:solve" in status  # not trusted: it will run again
    ran, _ = repro(ws)
    assert per_subject("sub-02", "solve") <= ran
    assert not any(p.name.endswith(".tmp") for p in (ws / "build").rglob("*"))
    assert (ws / "reports" / "cohort_results.csv").read_bytes() == reference


def _edit(path: Path, old: str, new: str) -> None:
    text = path.read_text()
    assert old in text, (path, old)
    path.write_text(text.replace(old, new, 1))


def test_editing_a_docstring_reruns_only_the_stages_that_import_the_module(ws):
    repro(ws)  # whatever the earlier tests left: up to date first
    # pipeline/signals/emg.py is in the ingest stages' import closure only (stages/deps.py);
    # their outputs come out the same, so DVC goes no further
    _edit(ws / "pipeline" / "signals" / "emg.py", '"""EMG channel quality:',
          '"""EMG channel quality (an edited docstring):')
    ran, _ = repro(ws)
    assert ran == per_subject("sub-01", "ingest") | per_subject("sub-02", "ingest")
    _edit(ws / "pipeline" / "report" / "html.py", '"""', '"""An edited docstring. ')
    ran, _ = repro(ws)
    assert ran == {"report"}


def test_editing_the_electrode_vocabulary_reruns_every_stage_that_reads_it(ws):
    # the electrodes of trunk_model.yaml are read through pipeline/anatomy/data.py (ELECTRODES,
    # ABDOMINAL_ELECTRODES) by ingest, solve, stability, lift and the cohort stages; every
    # stage reads it (pipeline/config.py imports pipeline/anatomy/data.py), synth too
    repro(ws)
    _edit(ws / "pipeline" / "data" / "trunk_model.yaml", "\nelectrodes:",
          "\n# the seven surface electrodes (an edited comment)\nelectrodes:")
    ran, _ = repro(ws)
    assert per_subject("sub-01", "ingest", "solve", "stability") | \
        per_subject("sub-02", "ingest", "solve", "stability") | \
        {"cohort", "validate", "uncertainty", "report"} <= ran
    assert ran == {"synth", "scale", "cohort", "validate", "uncertainty", "report"} | \
        per_subject("sub-01", "ingest", "solve", "stability", "lift") | \
        per_subject("sub-02", "ingest", "solve", "stability", "lift")
