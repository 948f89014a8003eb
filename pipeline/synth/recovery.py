"""Ingested signals against the demo cohort's truth: error statistics (used by the report).

For each subject-task and electrode: the ingested nEMG against (a) the truth activation
(``act_<e>``: fraction of the maximal force) and (b) the value a perfect ingestion would give,
``nemg_expected_<e>`` = activation / the channel's true MVC activation. (b) isolates what the
processing and the simulated artefacts do; (a) - (b) is the sub-maximal MVC bias.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from pipeline.vocabulary import ELECTRODES

__all__ = ["recovery_table", "recovery_summary", "lift_recovery"]

DATA_FILES = ("synth_cohort.yaml",)  # read by driver_subjects (stages/deps.py)


def recovery_table(ingested: pd.DataFrame, truth: pd.DataFrame) -> pd.DataFrame:
    """Long table: participant, task, electrode, nemg, act, expected; rotations alongside.

    ``ingested``: rows of ``tasks.parquet`` (participant_id, task, nemg_<e>, t11_deg, s1_deg);
    ``truth``: rows of the truth TSVs with a participant_id column."""
    merged = ingested.merge(truth, on=["participant_id", "task"], suffixes=("", "_true"))
    rows = []
    for e in ELECTRODES:
        part = merged[["participant_id", "task", "t11_deg", "t11_deg_true", "s1_deg",
                       "s1_deg_true"]].copy()
        part["electrode"] = e
        part["nemg"] = merged[f"nemg_{e}"]
        part["act"] = merged[f"act_{e}"]
        part["expected"] = merged[f"nemg_expected_{e}"]
        rows.append(part)
    return pd.concat(rows, ignore_index=True)


def _stats(err: np.ndarray) -> dict:
    return {"n": int(err.size), "mean": float(np.mean(err)), "sd": float(np.std(err)),
            "rms": float(np.sqrt(np.mean(err**2))), "p05": float(np.percentile(err, 5)),
            "p95": float(np.percentile(err, 95))}


def recovery_summary(table: pd.DataFrame, *, active_threshold: float = 0.05) -> dict:
    """Relative errors where the truth activation is at least ``active_threshold``; absolute
    errors elsewhere; rotation errors (deg) once per subject-task."""
    out = {"active_threshold": active_threshold, "electrodes": {}}
    for e, part in table.groupby("electrode", sort=False):
        active = part["act"] >= active_threshold
        entry = {}
        if active.any():
            p = part[active]
            entry["relative_to_expected"] = _stats((p["nemg"] / p["expected"] - 1.0).to_numpy())
            entry["relative_to_activation"] = _stats((p["nemg"] / p["act"] - 1.0).to_numpy())
        if (~active).any():
            p = part[~active]
            entry["absolute_low_activation"] = _stats((p["nemg"] - p["expected"]).to_numpy())
        out["electrodes"][e] = entry
    once = table.drop_duplicates(["participant_id", "task"])
    once = once[once["task"] != "stand"]
    out["t11_deg"] = _stats((once["t11_deg"] - once["t11_deg_true"]).to_numpy())
    out["s1_deg"] = _stats((once["s1_deg"] - once["s1_deg_true"]).to_numpy())
    return out


def load_recovery(cohort: pd.DataFrame, truth: pd.DataFrame) -> dict:
    """Model L5-S1 compression and shear (EMG-assisted, from the ingested signals) against the
    demo truth, per task and over all included subject-tasks (N and %)."""
    merged = cohort.merge(truth, on=["participant_id", "task"], suffixes=("", "_true"))
    out = {"n": int(len(merged))}
    for col in ("l5s1_compression_n", "l5s1_shear_n"):
        est, true = merged[col].to_numpy(float), merged[f"{col}_true"].to_numpy(float)
        err = est - true
        entry = {"error_n": _stats(err), "relative": _stats(err / np.abs(true)),
                 "pearson_r": float(np.corrcoef(est, true)[0, 1]) if len(err) > 2 else None,
                 "by_task": {}}
        for task, part in merged.groupby("task", sort=False):
            e = part[col].to_numpy(float) - part[f"{col}_true"].to_numpy(float)
            entry["by_task"][task] = {"mean_error_n": float(np.mean(e)),
                                      "rms_error_n": float(np.sqrt(np.mean(e**2))),
                                      "mean_true_n": float(part[f"{col}_true"].mean())}
        out[col] = entry
    return out


# --- recovery by quantity and the one-difference-at-a-time study ----------------------------

# quantities compared as relative errors (estimate / truth - 1); the 2nd trunk stiffness can
# be near zero or change sign, so it is compared by its absolute error only
RELATIVE = ("l5s1_compression_n", "l5s1_shear_n", "sm_hand_n", "sm_t1_n",
            "trunk_stiffness_total", "trunk_stiffness_first")
ABSOLUTE = ("trunk_stiffness_second",)
HEADLINE = ("l5s1_compression_n", "sm_hand_n", "sm_t1_n")


def drivers_path(root, participant_id: str):
    """``sub-XX_truth_drivers.tsv`` of a driver-study subject (pipeline.synth.drivers)."""
    from pathlib import Path

    return Path(root) / participant_id / f"{participant_id}_truth_drivers.tsv"


def driver_subjects(path=None) -> list[str]:
    """The driver study's participants (``synth_cohort.yaml: driver_study``)."""
    import yaml

    from pipeline.anatomy.data import DATA_DIR

    with open(path or DATA_DIR / "synth_cohort.yaml", encoding="utf-8") as fh:
        data = yaml.safe_load(fh)
    return list((data.get("driver_study") or {}).get("subjects") or [])


def _relative(est: np.ndarray, true: np.ndarray) -> dict:
    ok = np.isfinite(est) & np.isfinite(true) & (np.abs(true) > 0)
    rel = est[ok] / true[ok] - 1.0
    if rel.size == 0:
        return {"n": 0}
    return {"n": int(rel.size), "median": float(np.median(rel)),
            "median_abs": float(np.median(np.abs(rel))),
            "p90_abs": float(np.percentile(np.abs(rel), 90)),
            "mean": float(np.mean(rel)),
            "pearson_r": float(np.corrcoef(est[ok], true[ok])[0, 1]) if rel.size > 2 else None}


def _absolute(est: np.ndarray, true: np.ndarray) -> dict:
    ok = np.isfinite(est) & np.isfinite(true)
    err = est[ok] - true[ok]
    if err.size == 0:
        return {"n": 0}
    return {"n": int(err.size), "median": float(np.median(err)),
            "median_abs": float(np.median(np.abs(err))),
            "p90_abs": float(np.percentile(np.abs(err), 90)),
            "mean_true": float(np.mean(true[ok]))}


def _num(frame: pd.DataFrame, col: str) -> np.ndarray:
    return pd.to_numeric(frame[col], errors="coerce").to_numpy(float)


def quantity_recovery(cohort: pd.DataFrame, truth: pd.DataFrame) -> dict:
    """The pipeline's estimates (``cohort_results.csv``) against the independent truth, per
    quantity: relative errors (median, median and 90th percentile of |error|) over all
    included subject-tasks and per task; electrode gains against the truth gain
    ``force_e / (fmax_pipeline_e x nEMG_e)`` at the ingested nEMG."""
    merged = cohort.merge(truth, on=["participant_id", "task"], suffixes=("", "_true"))
    out: dict = {"n": int(len(merged)), "relative": {}, "absolute": {}, "by_task": {},
                 "gains": {}}
    for q in RELATIVE:
        if q in merged and f"{q}_true" in merged:
            out["relative"][q] = _relative(_num(merged, q), _num(merged, f"{q}_true"))
    for q in ABSOLUTE:
        if q in merged and f"{q}_true" in merged:
            out["absolute"][q] = _absolute(_num(merged, q), _num(merged, f"{q}_true"))
    for task, part in merged.groupby("task", sort=False):
        out["by_task"][task] = {q: _relative(_num(part, q), _num(part, f"{q}_true"))
                                for q in HEADLINE if f"{q}_true" in part}
    for e in ELECTRODES:
        need = (f"gain_{e}", f"nemg_{e}", f"force_{e}_n", f"fmax_pipeline_{e}_n")
        if not all(c in merged for c in need):
            continue
        denom = _num(merged, f"fmax_pipeline_{e}_n") * _num(merged, f"nemg_{e}")
        with np.errstate(divide="ignore", invalid="ignore"):
            true_gain = np.where(denom > 0, _num(merged, f"force_{e}_n") / denom, np.nan)
        out["gains"][e] = _relative(_num(merged, f"gain_{e}"), true_gain)
    return out


def recorded_rows(cohort: pd.DataFrame, truth: pd.DataFrame, participants) -> pd.DataFrame:
    """The cohort's own estimates (from the recordings, through ingestion) for the driver
    study's participants, in its long format as variant ``recorded``: what recording and
    ingestion add to the ``all`` variant's perfect-ingestion error."""
    merged = cohort.merge(truth, on=["participant_id", "task"], suffixes=("", "_true"))
    merged = merged[merged["participant_id"].isin(list(participants))]
    rows = []
    for q in RELATIVE + ABSOLUTE:
        if q in merged and f"{q}_true" in merged:
            rows.append(pd.DataFrame({"participant_id": merged["participant_id"],
                                      "variant": "recorded", "task": merged["task"],
                                      "quantity": q, "truth": _num(merged, f"{q}_true"),
                                      "pipeline": _num(merged, q)}))
    return pd.concat(rows, ignore_index=True) if rows else pd.DataFrame()


def drivers_summary(table: pd.DataFrame) -> dict:
    """Per variant of the one-difference-at-a-time study and per quantity: the relative error
    of the pipeline against that variant's truth; per quantity, each difference's change of
    the median |error| from the baseline (``none``) and the difference that changes it most
    (``all`` and ``recorded``, the cohort's own estimates, are shown, not ranked)."""
    if table.empty:
        return {"available": False}
    out: dict = {"available": True,
                 "subjects": sorted(table["participant_id"].unique().tolist()),
                 "variants": {}, "drivers": {}}
    quantities = [q for q in RELATIVE if q in set(table["quantity"])]
    gains = sorted(q for q in set(table["quantity"]) if q.startswith("gain_"))
    for variant, part in table.groupby("variant", sort=False):
        entry = {}
        for q in quantities + gains:
            rows = part[part["quantity"] == q]
            entry[q] = _relative(_num(rows, "pipeline"), _num(rows, "truth"))
        out["variants"][variant] = entry
    base = out["variants"].get("none", {})
    for q in quantities + gains:
        ref = base.get(q, {}).get("median_abs")
        changes = {}
        for variant, entry in out["variants"].items():
            if variant in ("none", "all", "recorded") or ref is None:
                continue
            value = entry.get(q, {}).get("median_abs")
            if value is not None:
                changes[variant] = float(value - ref)
        top = max(changes, key=lambda v: abs(changes[v])) if changes else None
        out["drivers"][q] = {"baseline_median_abs": ref, "change_median_abs": changes,
                             "largest": top}
    return out


def lift_recovery(trials: list[tuple[str, pd.DataFrame, pd.DataFrame]]) -> dict:
    """The lifts' L5-S1 tissue moment against the simulator's truth: per trial the r.m.s.
    error over its frames as a fraction of the truth's peak |moment|, dynamic and
    quasi-static, and the r.m.s. of the truth's inertial moment; summarised per task.

    ``trials``: (task, truth table, result table) with the truth's ``time_s``,
    ``l5s1_extension_moment_nm``, ``l5s1_inertial_moment_nm`` and the lift stage's
    ``time_s``, ``l5s1_extension_moment_nm``, ``quasi_static_l5s1_extension_moment_nm``
    (frames matched by time; unsolved frames count as they were reported)."""
    per: dict[str, dict[str, list[float]]] = {}
    for task, truth, result in trials:
        merged = truth.merge(result, on="time_s", suffixes=("_truth", ""))
        if merged.empty:
            continue
        m_true = merged["l5s1_extension_moment_nm_truth"].to_numpy(float)
        peak = float(np.max(np.abs(m_true)))
        entry = per.setdefault(task, {"dynamic": [], "quasi": [], "inertial": []})
        for key, col in (("dynamic", "l5s1_extension_moment_nm"),
                         ("quasi", "quasi_static_l5s1_extension_moment_nm")):
            err = merged[col].to_numpy(float) - m_true
            entry[key].append(float(np.sqrt(np.nanmean(err**2))) / peak)
        entry["inertial"].append(float(np.sqrt(np.mean(
            merged["l5s1_inertial_moment_nm_truth"].to_numpy(float) ** 2))))

    def stats(values):
        return {"median": float(np.median(values)), "max": float(np.max(values))}

    return {"n": int(sum(len(v["dynamic"]) for v in per.values())),
            "by_task": {task: {"n": len(v["dynamic"]),
                               "dynamic_rms_over_peak": stats(v["dynamic"]),
                               "quasi_static_rms_over_peak": stats(v["quasi"]),
                               "truth_inertial_rms_nm": stats(v["inertial"])}
                        for task, v in sorted(per.items())}}
