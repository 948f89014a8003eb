"""The demo cohort's forward simulator (docs/signals.md): a known truth, realistic files.

``synthesize_cohort`` writes ``participants.tsv`` (+ sidecar) and, per subject, the C3D
recordings of every task and run plus the truth files that no analysis stage reads (the
validate stage compares with them). The truth comes from a forward model that differs from
the pipeline's inverse model in documented ways (:mod:`pipeline.synth.forward`, listed per
subject in the truth sidecar's ``forward_model``); for the subjects of ``driver_study`` the
one-difference-at-a-time table is written too (:mod:`pipeline.synth.drivers`). Everything
is a pure function of ``params["synth"]["seed"]``: subject ``k`` draws from its own random
stream (seed, k), so one subject can be regenerated alone and files are identical run to run.
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

import numpy as np
import pandas as pd
import yaml

from pipeline.anatomy.data import DATA_DIR
from pipeline.anatomy.subject import Subject
from pipeline.io.atomic import atomic_path, write_json_atomic
from pipeline.io.c3d import write_c3d
from pipeline.participants import Participant, read_participants, write_participants
from pipeline.paths import (
    lift_file,
    participants_file,
    trial_file,
    truth_file,
    truth_muscles_file,
    truth_sidecar,
)
from pipeline.synth.drivers import driver_rows, drivers_file, truth_electrode_forces
from pipeline.synth.forward import draw_forward, excitation_of_activation, forward_model_record
from pipeline.synth.raw_signals import (
    activation_course,
    draw_setup,
    emg_counts,
    envelope_level,
    imu_points,
)
from pipeline.synth.truth import QUANTITIES, SubjectTruth, draw_rotations, subject_truth
from pipeline.vocabulary import ELECTRODES, HOLD_TASKS, MVC_TASKS

__all__ = ["synth_data", "draw_participants", "synthesize_subject", "synthesize_cohort",
           "expected_nemg", "driver_subjects", "lift_tasks", "write_lifts"]

DATA_FILES = ("synth_cohort.yaml",)  # read by synth_data (stages/deps.py)


@lru_cache(maxsize=2)
def synth_data(path: str | None = None) -> dict:
    with open(path or DATA_DIR / "synth_cohort.yaml", encoding="utf-8") as fh:
        return yaml.safe_load(fh)


def _stream(seed: int, index: int, purpose: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence([seed, index, purpose]))


def _normal(rng: np.random.Generator, spec: dict) -> float:
    return float(rng.normal(spec["mean"], spec["sd"]))


def draw_participants(*, seed: int, n_female: int, n_male: int,
                      data: dict | None = None) -> list[Participant]:
    """Anthropometrics: F then M, ids sub-01...; truncated normal height and BMI."""
    data = data or synth_data()
    anth = data["anthropometrics"]
    out = []
    for k, sex in enumerate(["F"] * n_female + ["M"] * n_male, start=1):
        rng = _stream(seed, k, 0)
        lo_h, hi_h = anth["height_limits_m"]
        lo_b, hi_b = anth["bmi_limits_kg_m2"]
        h = float(np.clip(_normal(rng, anth[sex]["height_m"]), lo_h, hi_h))
        bmi = float(np.clip(_normal(rng, anth[sex]["bmi_kg_m2"]), lo_b, hi_b))
        age = float(rng.uniform(anth["age_yr"]["low"], anth["age_yr"]["high"]))
        width = max(2, len(str(n_female + n_male)))
        out.append(Participant(f"sub-{k:0{width}d}",
                               Subject(sex=sex, age_yr=round(age, 1), height_m=round(h, 3),
                                       mass_kg=round(bmi * h * h, 1))))
    return out


def distribution_notes(seed: int, data: dict | None = None) -> dict[str, str]:
    """How the demo cohort's columns were drawn, for the participants.json sidecar."""
    anth = (data or synth_data())["anthropometrics"]
    src = f"synthetic demo cohort, seed {seed}, pipeline/data/synth_cohort.yaml"

    def normal(key):
        return ", ".join(f"{sex} normal(mean {anth[sex][key]['mean']}, sd {anth[sex][key]['sd']})"
                         for sex in ("F", "M"))
    return {
        "participant_id": src,
        "age_yr": f"uniform({anth['age_yr']['low']}, {anth['age_yr']['high']}) ({src})",
        "height_m": f"{normal('height_m')}, clipped to {anth['height_limits_m']} ({src})",
        "mass_kg": f"BMI {normal('bmi_kg_m2')} kg/m^2 clipped to {anth['bmi_limits_kg_m2']},"
                   f" times height^2 ({src})",
    }


def _mvc_levels(rng, data: dict, channels) -> dict[str, dict[str, np.ndarray]]:
    """True activation of each channel in each MVC task and run."""
    runs = data["timing"]["runs"]
    out = {}
    for task in MVC_TASKS:
        spec = data["mvc_activation"][task]
        levels = {}
        for ch in channels:
            e = ch.electrode
            if e in ("external_oblique", "internal_oblique"):
                key = "obliques" if "obliques" in spec else "abdominal"
            elif e == "rectus_abdominis":
                key = "rectus_abdominis" if "rectus_abdominis" in spec else "abdominal"
            else:
                key = "back"
            lo, hi = spec[key]
            levels[ch.label] = rng.uniform(lo, hi, size=runs)
        out[task] = levels
    return out


def _shape(truth: SubjectTruth, electrode: str, data: dict) -> float:
    """The EMG-force shape A of an electrode's muscle group in this truth (0: linear)."""
    if "emg_nonlinearity" not in truth.switches:
        return 0.0
    return truth.draws.nonlinearity_a[data["electrode_groups"][electrode]]


def _mvc_excitation(truth: SubjectTruth, mvc: dict, data: dict) -> dict:
    """Per MVC task: the excitation (EMG level) of each channel in each run."""
    return {task: {label: excitation_of_activation(levels, _shape(
        truth, label.rsplit("_", 1)[0], data)) for label, levels in per.items()}
        for task, per in mvc.items()}


def expected_nemg(truth: SubjectTruth, setup, mvc_exc: dict, task: str) -> dict[str, float]:
    """What a perfect ingestion would report: per electrode, the mean over its two channels
    of the task envelope over the largest MVC envelope (crosstalk included, adding in
    power; no noise, no fluctuation, no peak picking)."""
    cross = truth.draws.crosstalk if "crosstalk" in truth.switches else ()
    exc = {ch.label: truth.tasks[task].excitation[ch.electrode] for ch in setup.channels}
    runs = len(next(iter(next(iter(mvc_exc.values())).values())))
    out = {}
    for e in ELECTRODES:
        vals = []
        for ch in setup.channels:
            if ch.electrode != e:
                continue
            peak = max(envelope_level(setup=setup, crosstalk=cross, label=ch.label,
                                      excitation={k: float(v[r]) for k, v in per.items()})
                       for per in mvc_exc.values() for r in range(runs))
            vals.append(envelope_level(setup=setup, excitation=exc, label=ch.label,
                                       crosstalk=cross) / peak)
        out[e] = float(np.mean(vals))
    return out


def _write_truth(root: Path, pid: str, truth: SubjectTruth, setup, mvc_max: dict,
                 mvc_exc: dict, pipeline_model, data: dict) -> None:
    rows, mrows = [], []
    for task, tt in truth.tasks.items():
        row = {"task": task, "posture": tt.posture, "load_pct": tt.load_pct,
               "t11_deg": tt.t11_deg, "s1_deg": tt.s1_deg,
               "hand_moment_nm": tt.hand_moment_nm,
               "l5s1_compression_n": tt.l5s1_compression_n, "l5s1_shear_n": tt.l5s1_shear_n,
               "converged": tt.converged}
        row.update({k: tt.stability.get(k) for k in QUANTITIES})
        for e in ELECTRODES:
            row[f"act_{e}"] = tt.activation[e]
        for e in ELECTRODES:
            row[f"exc_{e}"] = tt.excitation[e]
        expected = expected_nemg(truth, setup, mvc_exc, task)
        for e in ELECTRODES:
            row[f"nemg_expected_{e}"] = expected[e]
        for e, (force, fmax) in truth_electrode_forces(truth, pipeline_model, task).items():
            # the truth gain of electrode e at nEMG n: force_e / (fmax_pipeline_e x n)
            row[f"force_{e}_n"] = force
            row[f"fmax_pipeline_{e}_n"] = fmax
        rows.append(row)
        for name, group, f, fa, fm in zip(truth.muscle_names, truth.muscle_groups, tt.force_n,
                                          tt.active_force_n, truth.max_force_n, strict=True):
            mrows.append({"task": task, "muscle": name, "group": group, "force_n": float(f),
                          "active_force_n": float(fa), "max_force_n": float(fm),
                          "activation": float(fa / fm)})
    with atomic_path(truth_file(root, pid)) as tmp:
        pd.DataFrame(rows).to_csv(tmp, sep="\t", index=False, float_format="%.6g")
    with atomic_path(truth_muscles_file(root, pid)) as tmp:
        pd.DataFrame(mrows).to_csv(tmp, sep="\t", index=False, float_format="%.6g")
    stand = truth.tasks.get("stand")
    passive = None if stand is None else float((stand.force_n - stand.active_force_n).sum())
    mvc_exc_max = {label: float(max(per[label].max() for per in mvc_exc.values()))
                   for label in mvc_max}
    write_json_atomic(truth_sidecar(root, pid), {
        "note": "ground truth of the demo cohort; no pipeline stage reads this file",
        "forward_model": forward_model_record(truth.draws, truth.model,
                                              published_rhythm=pipeline_model.rhythm,
                                              data=data, passive_standing_n=passive),
        "emg_units": setup.units,
        "heart_rate_hz": setup.heart_rate_hz,
        "imu_standing_deg": setup.imu_standing_deg,
        "channels": {ch.label: {"full_activation_rms_v": ch.gain_v, "noise_rms_v": ch.noise_v,
                                "hum_rms_v": ch.hum_v, "ecg_peak_v": ch.ecg_v,
                                "offset_counts": ch.offset_counts,
                                "mvc_true_activation": mvc_max[ch.label],
                                "mvc_true_excitation": mvc_exc_max[ch.label]}
                     for ch in setup.channels},
    })


def lift_tasks(data: dict) -> list[tuple[str, str]]:
    """(task, format) of the lift trials every demo subject has (``synth_cohort.yaml: lifts``)."""
    return [(t["task"], t["format"]) for t in (data.get("lifts") or {}).get("trials") or []]


def _storage_text(name: str, labels: list[str], columns: list[np.ndarray], *,
                  in_degrees: bool | None) -> str:
    """An OpenSim storage file (header, endheader, labels, tab-separated rows)."""
    rows = np.column_stack(columns)
    head = [name, "version=1", f"nRows={rows.shape[0]}", f"nColumns={rows.shape[1]}"]
    if in_degrees is not None:
        head.append(f"inDegrees={'yes' if in_degrees else 'no'}")
    body = ["\t".join(f"{v:.8g}" for v in row) for row in rows]
    return "\n".join(head + ["endheader", "\t".join(labels)] + body) + "\n"


def write_lifts(root: Path, participant_id: str, model, layout, *, params: dict, data: dict,
                rng: np.random.Generator) -> None:
    """The subject's lift trials and their truth files (``synth_cohort.yaml: lifts``)."""
    from pipeline.io.frames import write_frames_tsv
    from pipeline.synth.lift import LiftSpec, lift_columns, simulate_lift

    spec = data.get("lifts") or {}
    electrodes = tuple(spec.get("electrodes") or ())
    for trial in spec.get("trials") or []:
        def draw(key, trial=trial):
            lo, hi = trial[key] if key in trial else spec[key]
            return float(rng.uniform(lo, hi))

        ls = LiftSpec(t11_peak_deg=draw("t11_peak_deg"), s1_peak_deg=draw("s1_peak_deg"),
                      l5s1_drop_m=draw("l5s1_drop_m"), box_kg=float(trial["box_kg"]),
                      stand_s=float(spec["stand_s"]), down_s=draw("down_s"),
                      bottom_s=float(spec["bottom_s"]), up_s=draw("up_s"),
                      rate_hz=float(trial["rate_hz"]),
                      angle_noise_deg=float(spec["angle_noise_deg"]))
        truth = simulate_lift(model, layout, ls, params=params, rng=rng)
        task = trial["task"]
        cols = lift_columns(truth, electrodes=electrodes, positions=ls.l5s1_drop_m > 0.0)
        if trial["format"] == "frames":
            write_frames_tsv(lift_file(root, participant_id, task, 1, "frames"), cols)
        else:
            kin = [k for k in cols if not k.startswith("nemg_")]
            text = _storage_text(f"{participant_id}_{task}_ik", ["time"] + kin[1:],
                                 [cols[k] for k in kin], in_degrees=True)
            with atomic_path(lift_file(root, participant_id, task, 1, "ik")) as tmp:
                tmp.write_text(text, encoding="utf-8")
            # the EMG record covers the last kinematic frame (its samples reach past it)
            rate = float(spec["emg_rate_hz"])
            t = np.arange(int(np.ceil(truth.time_s[-1] * rate)) + 1) / rate
            labels, columns = ["time"], [t]
            for e in electrodes:
                level = np.interp(t, truth.time_s, truth.nemg[e])
                labels += [f"{e}_l", f"{e}_r"]
                columns += [level, level]
            text = _storage_text(f"{participant_id}_{task}_emg", labels, columns,
                                 in_degrees=None)
            with atomic_path(lift_file(root, participant_id, task, 1, "emg")) as tmp:
                tmp.write_text(text, encoding="utf-8")
        write_frames_tsv(lift_file(root, participant_id, task, 1, "truth"), {
            "time_s": truth.time_s, "l5s1_extension_moment_nm": truth.l5s1_moment_nm,
            "l5s1_inertial_moment_nm": truth.l5s1_inertial_moment_nm,
            "l5s1_compression_n": truth.l5s1_compression_n, "converged": truth.converged})


def driver_subjects(data: dict) -> list[str]:
    """The participants of the one-difference-at-a-time study (``data``: synth_cohort.yaml)."""
    return list((data.get("driver_study") or {}).get("subjects") or [])


def synthesize_subject(root: str | Path, participant: Participant, index: int, *,
                       params: dict, model_layout=None, data: dict | None = None
                       ) -> SubjectTruth:
    """Write one subject's recordings and truth under ``root`` (see module docstring).
    ``data`` replaces ``synth_cohort.yaml`` (e.g. with the artefacts switched off)."""
    from pipeline.analysis import subject_model  # the mechanics import only when simulating

    root = Path(root)
    data = data or synth_data()
    seed = params["synth"]["seed"]
    timing = data["timing"]
    runs, fs, fp = timing["runs"], timing["emg_rate_hz"], timing["point_rate_hz"]
    rng_truth, rng_sig = _stream(seed, index, 1), _stream(seed, index, 2)
    subject = participant.subject
    pipeline_model, pipeline_layout = model_layout or subject_model(subject, params)
    rotations = draw_rotations(rng_truth, data=data, runs=runs)
    draws = draw_forward(rng_truth, subject=subject, model=pipeline_model, data=data)
    truth = subject_truth(subject=subject, params=params, data=data, draws=draws,
                          rotations=rotations)
    setup = draw_setup(rng_truth, electrodes=ELECTRODES, data=data)
    mvc = _mvc_levels(rng_truth, data, setup.channels)
    mvc_max = {ch.label: float(max(mvc[t][ch.label].max() for t in MVC_TASKS))
               for ch in setup.channels}
    mvc_exc = _mvc_excitation(truth, mvc, data)
    stand_exc = truth.tasks["stand"].excitation
    labels = [ch.label for ch in setup.channels]
    common = dict(point_labels=["imu_c7", "imu_t11", "imu_s1"], point_rate_hz=fp,
                  point_units="deg", point_scale=0.01, analog_labels=labels,
                  analog_rate_hz=fs, analog_units=[setup.units] * len(labels),
                  analog_offset=[ch.offset_counts for ch in setup.channels])
    for task in HOLD_TASKS + MVC_TASKS:
        hold = task in HOLD_TASKS
        duration = timing["hold_s"] if hold else timing["mvc_s"]
        for run in range(1, runs + 1):
            exc = {}
            for ch in setup.channels:
                if hold:
                    level = truth.tasks[task].excitation[ch.electrode]
                    start = stand_exc[ch.electrode]
                else:
                    level, start = float(mvc_exc[task][ch.label][run - 1]), 0.0
                exc[ch.label] = activation_course(
                    kind="hold" if hold else "mvc", level=level, start_level=start,
                    duration_s=duration, rate_hz=fs, ramp_s=timing["ramp_s"],
                    fluctuation=data["emg"]["fluctuation"], rng=rng_sig)
            counts, scale = emg_counts(setup=setup, excitation=exc, rate_hz=fs, data=data,
                                       crosstalk=draws.crosstalk, rng=rng_sig)
            if hold:
                t11 = truth.tasks[task].t11_deg_runs[run - 1]
                s1 = truth.tasks[task].s1_deg_runs[run - 1]
            else:
                t11 = s1 = 0.0
            pts = imu_points(setup=setup, t11_deg=float(t11), s1_deg=float(s1),
                             duration_s=duration, rate_hz=fp, ramp_s=timing["ramp_s"],
                             data=data, rng=rng_sig)
            write_c3d(trial_file(root, participant.participant_id, task, run), points=pts,
                      analog_counts=counts, analog_scale=scale, **common)
    _write_truth(root, participant.participant_id, truth, setup, mvc_max, mvc_exc,
                 pipeline_model, data)
    write_lifts(root, participant.participant_id, pipeline_model, pipeline_layout, params=params,
                data=data, rng=_stream(seed, index, 3))
    if participant.participant_id in driver_subjects(data):
        table = driver_rows(participant_id=participant.participant_id, subject=subject,
                            draws=draws, rotations=rotations, setup=setup, params=params,
                            data=data, pipeline_model=pipeline_model)
        with atomic_path(drivers_file(root, participant.participant_id)) as tmp:
            table.to_csv(tmp, sep="\t", index=False, float_format="%.6g")
    return truth


def synthesize_cohort(root: str | Path, *, params: dict, only: list[str] | None = None,
                      data: dict | None = None, redraw: bool = False) -> list[Participant]:
    """Every subject's recordings and truth (or those in ``only``).

    The participants come from ``root/participants.tsv`` when it exists (the committed cohort
    definition; subject k of the table draws from stream (seed, k)); otherwise, or with
    ``redraw``, they are drawn from the seed and the table and its sidecar are written."""
    syn = params["synth"]
    table = participants_file(root)
    if table.exists() and not redraw:
        participants = read_participants(table)
    else:
        participants = draw_participants(seed=syn["seed"], n_female=syn["n_female"],
                                         n_male=syn["n_male"], data=data)
        write_participants(table, participants, notes=distribution_notes(syn["seed"], data))
    for k, p in enumerate(participants, start=1):
        if only is None or p.participant_id in only:
            synthesize_subject(root, p, k, params=params, data=data)
    return participants
