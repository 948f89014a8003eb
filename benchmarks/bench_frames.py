#!/usr/bin/env python3
"""Frames per second of ``trunkstab frames``: warm-started against cold, quasi-static and dynamic.

    .venv/bin/python benchmarks/bench_frames.py            # about 2 min
    .venv/bin/python benchmarks/bench_frames.py --quick    # a shorter lift, one repetition

One lift of the reference subject (M, 41.8 yr, 1.73 m, 75.1 kg) written by the project's own
forward simulator (``pipeline.synth.lift``: a squat with a 10 kg box, 100 Hz frames, the seven
electrodes' nEMG, so that the cold ``analyze_task`` of every frame can take the same EMG) is
analysed, in the same run, by

1. ``analyze_frames`` warm-started (the default: each frame starts from the previous one),
2. ``analyze_frames`` with ``warm_start=False`` (every frame solved cold, the model built once),
3. ``analyze_task`` once per frame (the baseline of the issue: cold, the model looked up per
   call, the stability analysis off), in the dynamic mode with the inertial loads of (1),

each quasi-static and dynamic; then a 401-frame four-electrode trial through the command line
(``trunkstab frames --dynamic --json`` in a fresh process: its own ms per frame and the
process's wall time). Printed: ms per frame (median over the repetitions), the ratios against
the baseline of the same run, and the aims (<= 3 ms per frame warm, >= 3x faster than cold).
No asserts.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from benchmarks.common import header, verdict  # noqa: E402
from pipeline.analysis import analyze_task, subject_model  # noqa: E402
from pipeline.anatomy.subject import Subject  # noqa: E402
from pipeline.config import merge_params  # noqa: E402
from pipeline.frames import analyze_frames  # noqa: E402
from pipeline.io.frames import read_frames, write_frames_tsv  # noqa: E402
from pipeline.synth.lift import LiftSpec, lift_columns, simulate_lift  # noqa: E402
from pipeline.vocabulary import ELECTRODES  # noqa: E402

SUBJECT = Subject(sex="M", age_yr=41.8, height_m=1.73, mass_kg=75.1)
SUBJECT_ARGS = ["--sex", "M", "--age-yr", "41.8", "--height-m", "1.73", "--mass-kg", "75.1"]
G = 9.81


def _lift(params, *, rate_hz: float, electrodes) -> tuple[Path, object]:
    model, layout = subject_model(SUBJECT, params)
    spec = LiftSpec(rate_hz=rate_hz, t11_peak_deg=45.0, s1_peak_deg=20.0, l5s1_drop_m=0.3,
                    box_kg=10.0, stand_s=0.25, down_s=1.6, bottom_s=0.3, up_s=1.6)
    truth = simulate_lift(model, layout, spec, params=params)
    path = Path(tempfile.mkdtemp()) / "lift_frames.tsv"
    write_frames_tsv(path, lift_columns(truth, electrodes=electrodes))
    return path, truth


def _per_task(frames, params, *, inertia) -> float:
    """Seconds for analyze_task on every frame (cold: a fresh call each)."""
    t0 = time.perf_counter()
    for i in range(frames.n_frames):
        analyze_task(subject=SUBJECT, hand_lever_m=float(frames.hand_lever_m[i]),
                     hand_height_m=float(frames.hand_height_m[i]),
                     load_kg=float(frames.load_n[i]) / G, recruitment="emg-assisted",
                     nemg={e: float(v[i]) for e, v in frames.nemg.items()},
                     t11_flexion_deg=float(frames.t11_deg[i]),
                     s1_flexion_deg=float(frames.s1_deg[i]), params=params, stability=False,
                     inertial_loads=None if inertia is None else inertia[i])
    return time.perf_counter() - t0


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--rate-hz", type=float, default=100.0)
    ap.add_argument("--quick", action="store_true", help="a 25 Hz lift, one repetition")
    args = ap.parse_args()
    reps, rate = (1, 25.0) if args.quick else (args.reps, args.rate_hz)
    params = merge_params(None)
    path, _ = _lift(params, rate_hz=rate, electrodes=ELECTRODES)
    frames = read_frames(path, electrodes=ELECTRODES)
    n = frames.n_frames
    header(f"trunkstab frames: {n} frames of a simulated squat (seven electrodes), "
           f"median of {reps} repetition(s), ms per frame")
    analyze_frames(subject=SUBJECT, frames=frames, params=params)  # imports, caches
    rows = {}
    for dynamic in (False, True):
        mode = "dynamic" if dynamic else "quasi-static"
        warm, cold, task = [], [], []
        solved = {}
        for _ in range(reps):
            tr = analyze_frames(subject=SUBJECT, frames=frames, params=params, dynamic=dynamic)
            warm.append(tr.wall_s)
            solved["warm"] = tr.n_solved
            inertia = [r.inertial for r in tr.results] if dynamic else None
            tc = analyze_frames(subject=SUBJECT, frames=frames, params=params,
                                dynamic=dynamic, warm_start=False)
            cold.append(tc.wall_s)
            solved["cold"] = tc.n_solved
            task.append(_per_task(frames, params, inertia=inertia))
        ms = {k: 1e3 * float(np.median(v)) / n for k, v in
              (("warm", warm), ("cold", cold), ("task", task))}
        rows[mode] = ms
        print(f"{mode:>13}: warm {ms['warm']:6.2f}  cold (analyze_frames) {ms['cold']:6.2f}  "
              f"cold analyze_task {ms['task']:6.2f}   task/warm {ms['task'] / ms['warm']:5.2f}x"
              f"  cold/warm {ms['cold'] / ms['warm']:5.2f}x   solved warm {solved['warm']}/{n},"
              f" cold {solved['cold']}/{n}")
    header("aims")
    for mode, ms in rows.items():
        print(f"{mode:>13}: <= 3 ms per frame warm: {ms['warm']:.2f} ms "
              f"{verdict(ms['warm'] <= 3.0)};  >= 3x faster than cold analyze_task: "
              f"{ms['task'] / ms['warm']:.2f}x {verdict(ms['task'] / ms['warm'] >= 3.0)}")

    header("the command line: trunkstab frames --dynamic --json on a 401-frame, "
           "four-electrode trial (a fresh process)")
    path4, _ = _lift(params, rate_hz=100.0, electrodes=("longissimus_l1", "iliocostalis",
                                                        "external_oblique",
                                                        "rectus_abdominis"))
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "pipeline", "frames", str(path4),
                           *SUBJECT_ARGS, "--dynamic", "--json"], capture_output=True,
                          text=True, cwd=ROOT)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        print(f"exit {proc.returncode}: {proc.stderr.strip()}")
        return 1
    s = json.loads(proc.stdout)
    print(f"{s['frames']} frames, {s['solved']} solved: {s['ms_per_frame']:.2f} ms per frame "
          f"({s['wall_s']:.2f} s in the analysis); the whole process {wall:.2f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
