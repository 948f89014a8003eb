"""Which truth difference drives the pipeline's error: the one-difference-at-a-time study.

For a subject of ``synth_cohort.yaml: driver_study``, the truth is generated once per variant:
``none`` (every difference of :mod:`pipeline.synth.forward` off: the pipeline's physiology,
minimum cubed stress), each difference alone, and ``all`` (the demo cohort's truth). The
pipeline's inverse model (``analyze_task``, EMG-assisted, the given params) then analyses each
variant from the nEMG a perfect ingestion would report (maximal MVCs, no noise, the variant's
crosstalk) at the true rotations. The rows pair every truth quantity with the pipeline's
estimate; what the full cohort adds on top of ``all`` is the recording and ingestion (noise,
sub-maximal MVCs, peak picking).
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from pipeline.synth.forward import DIFFERENCES
from pipeline.synth.raw_signals import envelope_level
from pipeline.synth.recovery import drivers_path as drivers_file
from pipeline.synth.truth import SubjectTruth, subject_truth
from pipeline.vocabulary import ELECTRODES, POSTURE_LOADS, task_name

__all__ = ["VARIANTS", "drivers_file", "perfect_nemg", "truth_electrode_forces",
           "driver_rows"]

VARIANTS = ("none",) + DIFFERENCES + ("all",)
COMPARED = ("l5s1_compression_n", "l5s1_shear_n", "sm_hand_n", "sm_t1_n",
            "trunk_stiffness_total", "trunk_stiffness_first", "trunk_stiffness_second")


def perfect_nemg(*, setup, excitation: dict[str, float], crosstalk) -> dict[str, float]:
    """nEMG per electrode of a perfect ingestion with maximal, isolated MVCs: each channel's
    envelope over its own envelope at full excitation of its muscle alone, sides averaged."""
    labels = {ch.label: excitation[ch.electrode] for ch in setup.channels}
    out = {}
    for e in ELECTRODES:
        vals = [envelope_level(setup=setup, excitation=labels, label=ch.label,
                               crosstalk=crosstalk) / ch.gain_v
                for ch in setup.channels if ch.electrode == e]
        out[e] = float(np.mean(vals))
    return out


def truth_electrode_forces(truth: SubjectTruth, pipeline_model, task: str
                           ) -> dict[str, tuple[float, float]]:
    """Per electrode: (truth active force of the fascicles the pipeline drives from it, the
    pipeline's maximal active force of those fascicles), N. The truth gain of an electrode at
    nEMG n is the first over (the second x n)."""
    electrodes = np.asarray(pipeline_model.anatomy.muscles.electrodes)
    force = truth.tasks[task].active_force_n
    fmax = pipeline_model.max_active_force_n
    return {e: (float(force[electrodes == e].sum()), float(fmax[electrodes == e].sum()))
            for e in ELECTRODES}


def _truth_row(truth: SubjectTruth, task: str) -> dict:
    tt = truth.tasks[task]
    return {"l5s1_compression_n": tt.l5s1_compression_n, "l5s1_shear_n": tt.l5s1_shear_n,
            **{k: tt.stability.get(k) for k in COMPARED[2:]}}


def driver_rows(*, participant_id: str, subject, draws, rotations, setup, params: dict,
                data: dict, pipeline_model, variants=VARIANTS) -> pd.DataFrame:
    """Long table: participant_id, variant, task, quantity, truth, pipeline (see module)."""
    from pipeline.analysis import AnalysisError, analyze_task

    rows = []
    tasks = [task_name(p, load) for p, load in POSTURE_LOADS]
    for variant in variants:
        switches = DIFFERENCES if variant == "all" else (() if variant == "none"
                                                         else (variant,))
        truth = subject_truth(subject=subject, params=params, data=data, draws=draws,
                              rotations=rotations, switches=switches, tasks=tasks)
        cross = draws.crosstalk if "crosstalk" in switches else ()
        for task in tasks:
            tt = truth.tasks[task]
            nemg = perfect_nemg(setup=setup, excitation=tt.excitation, crosstalk=cross)
            base = {"participant_id": participant_id, "variant": variant, "task": task}
            try:
                res = analyze_task(subject=subject, posture=tt.posture, load_pct=tt.load_pct,
                                   recruitment="emg-assisted", nemg=nemg,
                                   t11_flexion_deg=tt.t11_deg, s1_flexion_deg=tt.s1_deg,
                                   params=params)
                est = res.to_dict()
            except AnalysisError as exc:
                rows.append({**base, "quantity": "error", "truth": np.nan,
                             "pipeline": np.nan, "note": str(exc)})
                continue
            true = _truth_row(truth, task)
            ts = est["trunk_stiffness_nm_per_rad"] or {}
            mine = {"l5s1_compression_n": est["l5s1_compression_n"],
                    "l5s1_shear_n": est["l5s1_shear_n"], "sm_hand_n": est["sm_hand_n"],
                    "sm_t1_n": est["sm_t1_n"], "trunk_stiffness_total": ts.get("total"),
                    "trunk_stiffness_first": ts.get("first"),
                    "trunk_stiffness_second": ts.get("second")}
            for q in COMPARED:
                rows.append({**base, "quantity": q, "truth": true[q], "pipeline": mine[q],
                             "note": ""})
            forces = truth_electrode_forces(truth, pipeline_model, task)
            gains = est["electrode_gains"] or {}
            for e in ELECTRODES:
                force, fmax = forces[e]
                g_true = force / (fmax * nemg[e]) if fmax * nemg[e] > 0 else np.nan
                g_est = (gains.get(e) or {}).get("gain_median")
                rows.append({**base, "quantity": f"gain_{e}", "truth": g_true,
                             "pipeline": np.nan if g_est is None else g_est, "note": ""})
    return pd.DataFrame(rows, columns=["participant_id", "variant", "task", "quantity",
                                       "truth", "pipeline", "note"])
