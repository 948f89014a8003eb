"""Every number of the report, computed once from the analysis rows: ``cohort_statistics``, and
the CSV tables written beside the report (``csv_tables``)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from pipeline.report import seed003
from pipeline.stats.figures import task_means
from pipeline.stats.regression import (
    CORRELATION_VARIABLES,
    EMG_OUTCOMES,
    MARGINS,
    MODEL_OUTCOMES,
    PARAMETER_PREDICTORS,
    STABILITY_OUTCOMES,
    TASK_PREDICTORS,
    Belsley,
    Fit,
    Selection,
    belsley_of,
    cluster_bootstrap_r,
    correlation_matrix,
    mixed_fit,
    ols_fit,
    select_predictors,
)
from pipeline.vocabulary import SEED_TASKS, parse_task

__all__ = ["TABLES", "BOOTSTRAP", "CohortStats", "cohort_statistics", "csv_tables",
           "fits_frame", "side_by_side"]

# table key -> (title, outcomes); predictors: sex, load height, external moment (seed 003).
TABLES = {"table2": ("Table 2: EMG-based parameters", EMG_OUTCOMES),
          "table3": ("Table 3: model-based parameters", MODEL_OUTCOMES),
          "table4": ("Table 4: stability measures", STABILITY_OUTCOMES)}
# subject-level bootstrap of the correlations compared with seed 003
BOOTSTRAP = {"n_boot": 2000, "seed": 3, "level": 0.95}


@dataclass
class CohortStats:
    data: pd.DataFrame
    ols: dict[str, dict[str, Fit]]
    mixed: dict[str, dict[str, Fit]]
    belsley_task: Belsley | None
    selections: dict[str, Selection]
    margin_ols: dict[str, Fit]
    margin_mixed: dict[str, Fit]
    belsley_candidates: dict[str, Belsley | None]
    belsley_kept: dict[str, Belsley | None]
    corr_r: pd.DataFrame
    corr_p: pd.DataFrame
    corr_n: pd.DataFrame
    correlations: dict[str, dict]
    comparison: list[dict]
    task_means: pd.DataFrame

    def task_fits(self, model: str) -> dict[str, Fit]:
        src = self.ols if model == "ols" else self.mixed
        return {o: f for t in src.values() for o, f in t.items()}


def _belsley(df: pd.DataFrame, predictors) -> Belsley | None:
    data = df[list(predictors)].dropna()
    if len(data) <= len(predictors) or (data.nunique() < 2).any():
        return None
    return belsley_of(data, predictors)


def cohort_statistics(data: pd.DataFrame) -> CohortStats:
    """All regressions, diagnostics, correlations and the seed comparison of the rows
    ``data`` (``derived_parameters`` then ``analysis_rows``)."""
    ols, mixed = {}, {}
    for key, (_, outcomes) in TABLES.items():
        ols[key] = {o: ols_fit(data, o, TASK_PREDICTORS) for o in outcomes}
        mixed[key] = {o: mixed_fit(data, o, TASK_PREDICTORS) for o in outcomes}
    present = [p for p in TASK_PREDICTORS if data[p].nunique() > 1]
    belsley_task = _belsley(data, present) if present else None
    selections, m_ols, m_mixed, b_cand, b_kept = {}, {}, {}, {}, {}
    for m in MARGINS:
        sel = select_predictors(data, m, PARAMETER_PREDICTORS)
        selections[m] = sel
        m_ols[m] = ols_fit(data, m, sel.kept)
        m_mixed[m] = mixed_fit(data, m, sel.kept)
        b_cand[m] = _belsley(data.dropna(subset=[m]), PARAMETER_PREDICTORS)
        b_kept[m] = _belsley(data.dropna(subset=[m]), sel.kept) if sel.kept else None
    cols = [c for c in CORRELATION_VARIABLES if c in data.columns]
    r, p, n = correlation_matrix(data, cols)
    correlations = {f.key: cluster_bootstrap_r(data, f.x, f.y, **BOOTSTRAP)
                    for f in seed003.FINDINGS if f.kind in ("r", "r2")}
    stats = CohortStats(data, ols, mixed, belsley_task, selections, m_ols, m_mixed, b_cand,
                        b_kept, r, p, n, correlations, [], task_means(
                            data, tuple(dict.fromkeys((*EMG_OUTCOMES, *MODEL_OUTCOMES,
                                                       *STABILITY_OUTCOMES)))))
    stats.comparison = seed003.compare(correlations, stats.task_fits("ols"),
                                       stats.task_fits("mixed"))
    return stats


def fits_frame(fits, *, table: str = "") -> pd.DataFrame:
    """One row per coefficient: ``[table,] outcome predictor coef std_err p_value r2 n`` and,
    for mixed models, the variance components."""
    rows = []
    for fit in fits:
        for r in fit.rows:
            row = ({"table": table} if table else {}) | dict(r)
            if fit.model == "mixed":
                e = fit.extra
                row |= {"r2_conditional": e.get("r2_conditional", np.nan),
                        "group_var": e.get("group_var", np.nan),
                        "resid_var": e.get("resid_var", np.nan), "icc": e.get("icc", np.nan),
                        "n_groups": e.get("n_groups", 0),
                        "converged": e.get("converged", False)}
            rows.append(row)
    return pd.DataFrame(rows)


def side_by_side(ols: dict[str, Fit], mixed: dict[str, Fit]) -> pd.DataFrame:
    """OLS and the random-intercept model, coefficient by coefficient."""
    a = fits_frame(ols.values())
    b = fits_frame(mixed.values())
    if a.empty:
        return a
    b = b[["outcome", "predictor", "coef", "std_err", "p_value", "r2", "r2_conditional",
           "icc", "n_groups"]].rename(columns={"coef": "lmm_coef", "std_err": "lmm_std_err",
                                              "p_value": "lmm_p_value", "r2": "lmm_r2_marginal",
                                              "r2_conditional": "lmm_r2_conditional",
                                              "icc": "lmm_icc", "n_groups": "lmm_n_groups"})
    a = a.rename(columns={"coef": "ols_coef", "std_err": "ols_std_err",
                          "p_value": "ols_p_value", "r2": "ols_r2"})
    return a.merge(b, on=["outcome", "predictor"], how="left")


def _belsley_frame(name: str, b: Belsley | None) -> pd.DataFrame:
    if b is None:
        return pd.DataFrame()
    t = b.table()
    t.insert(0, "model", name)
    return t


def csv_tables(stats: CohortStats) -> dict[str, pd.DataFrame]:
    """File name -> table, for ``reports/tables/``."""
    out: dict[str, pd.DataFrame] = {}
    names = {"table2": "table2_emg_parameters", "table3": "table3_model_parameters",
             "table4": "table4_stability_measures"}
    for key, fname in names.items():
        out[f"{fname}_ols.csv"] = fits_frame(stats.ols[key].values())
        out[f"{fname}_mixed.csv"] = fits_frame(stats.mixed[key].values())
        out[f"{fname}_ols_vs_mixed.csv"] = side_by_side(stats.ols[key], stats.mixed[key])
    out["table4b_margins_on_parameters_ols.csv"] = fits_frame(stats.margin_ols.values())
    out["table4b_margins_on_parameters_mixed.csv"] = fits_frame(stats.margin_mixed.values())
    out["table4b_predictor_selection.csv"] = pd.concat(
        [s.table for s in stats.selections.values()], ignore_index=True)
    bel = [_belsley_frame("sex + load height + external moment", stats.belsley_task)]
    for m in MARGINS:
        bel.append(_belsley_frame(f"{m}: all candidate parameters",
                                  stats.belsley_candidates[m]))
        bel.append(_belsley_frame(f"{m}: kept by the r > 0.8 rule", stats.belsley_kept[m]))
    out["belsley_collinearity.csv"] = pd.concat([b for b in bel if not b.empty],
                                                ignore_index=True) if any(
        not b.empty for b in bel) else pd.DataFrame()
    cols = list(stats.corr_r.columns)
    long = [{"variable_1": a, "variable_2": b, "r": stats.corr_r.loc[a, b],
             "p_value": stats.corr_p.loc[a, b], "n": int(stats.corr_n.loc[a, b])}
            for i, a in enumerate(cols) for b in cols[i + 1:]]
    out["table5_correlations.csv"] = pd.DataFrame(long)
    out["table5_correlation_r.csv"] = stats.corr_r.rename_axis("variable").reset_index()
    out["table5_correlation_p.csv"] = stats.corr_p.rename_axis("variable").reset_index()
    out["seed003_comparison.csv"] = pd.DataFrame(stats.comparison)[
        ["key", "headline", "claim", "source", "seed", "cohort", "interval", "verdict", "why",
         "mixed", "verdict_mixed", "n", "note"]]
    out["task_means.csv"] = stats.task_means
    return out


def task_summary(data: pd.DataFrame) -> list[list]:
    """task, position, hand load, mean load height, mean external moment, n."""
    rows = []
    for task in SEED_TASKS:
        part = data[data["task"] == task]
        if part.empty:
            continue
        posture, load = parse_task(task)
        rows.append([task, posture, load, float(part["load_height_m"].mean()),
                     float(part["external_moment_nm"].mean()), len(part)])
    return rows
