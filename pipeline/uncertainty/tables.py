"""The tables of the uncertainty analysis (what the report section shows), from the draws.

- :func:`subject_task_summary`: per subject-task and output the nominal value, the median and
  the central interval over the draws, and how many draws failed, were infeasible or
  unstable.
- :func:`draw_cohort`: the cohort table of one draw (the nominal table with the draw's nEMG
  and model outcomes in place, rows whose draw failed or was infeasible marked infeasible).
- :func:`refit_draws`: seed 003's regressions (Tables 2-4: each outcome on sex, load height
  and external moment, OLS as the seed) and the correlations of the findings and of Table 5,
  re-fitted on every draw.
- :func:`coefficient_stability` and :func:`findings_survival`: which coefficients keep their
  sign, and which seed 003 findings survive the uncertainty (sign in at least
  ``survive_fraction`` of the draws).
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pandas as pd

from pipeline.report import seed003
from pipeline.report.tables import TABLES
from pipeline.stats.regression import (
    CORRELATION_VARIABLES,
    TASK_PREDICTORS,
    analysis_rows,
    derived_parameters,
    ols_fit,
)
from pipeline.uncertainty.model import OUTPUTS, RECORDED
from pipeline.vocabulary import ELECTRODES

__all__ = ["subject_task_summary", "draw_cohort", "refit_draws", "coefficient_stability",
           "findings_survival", "task_table", "sensitivity_table", "ALPHA", "SUMMARY_COLUMNS",
           "FINDINGS_COLUMNS"]

ALPHA = seed003.ALPHA
# the columns of the summary and findings tables (also those of an empty run's tables)
SUMMARY_COLUMNS = ("participant_id", "task", "output", "nominal", "median", "lo", "hi",
                   "n_draws", "n_used", "n_failed", "n_infeasible", "n_unstable")
FINDINGS_COLUMNS = ("key", "kind", "x", "y", "claim", "seed_sign", "seed_significant",
                    "nominal", "nominal_has_seed_sign", "draws", "share_seed_sign",
                    "share_significant", "survives", "rule", "headline")


def subject_task_summary(draws: pd.DataFrame, cohort: pd.DataFrame, *,
                         interval: float = 0.90, outputs=OUTPUTS) -> pd.DataFrame:
    """One row per subject-task and output: ``participant_id, task, output, nominal, median,
    lo, hi, n_draws, n_used, n_failed, n_infeasible, n_unstable`` (``lo``/``hi``: the
    ``interval`` central interval over the feasible draws; failed draws are left out)."""
    q = (0.5 - interval / 2.0, 0.5 + interval / 2.0)
    nominal = cohort.set_index(["participant_id", "task"])
    rows = []
    for (pid, task), g in draws.groupby(["participant_id", "task"], sort=False):
        failed = g["error"].astype(str) != ""
        infeasible = ~failed & ~g["feasible"].astype(bool)
        unstable = ~failed & g["feasible"].astype(bool) & ~g["stable"].astype(bool)
        used = g[~failed & g["feasible"].astype(bool)]
        for out in outputs:
            v = used[out].to_numpy(float)
            v = v[np.isfinite(v)]
            nom = nominal.loc[(pid, task), out] if (pid, task) in nominal.index and \
                out in nominal.columns else np.nan
            rows.append({"participant_id": pid, "task": task, "output": out,
                         "nominal": float(nom), "median": float(np.median(v)) if v.size
                         else np.nan, "lo": float(np.quantile(v, q[0])) if v.size else np.nan,
                         "hi": float(np.quantile(v, q[1])) if v.size else np.nan,
                         "n_draws": len(g), "n_used": int(v.size),
                         "n_failed": int(failed.sum()), "n_infeasible": int(infeasible.sum()),
                         "n_unstable": int(unstable.sum())})
    return pd.DataFrame(rows, columns=list(SUMMARY_COLUMNS))


def draw_cohort(cohort: pd.DataFrame, draws_of_one: pd.DataFrame) -> pd.DataFrame:
    """The cohort table of one draw: the nominal rows with the draw's nEMG and outcomes."""
    d = draws_of_one.set_index(["participant_id", "task"])
    df = cohort.copy()
    idx = pd.MultiIndex.from_frame(df[["participant_id", "task"]])
    cols = [*RECORDED, *(f"nemg_{e}" for e in ELECTRODES), "stable"]
    for c in cols:
        df[c] = d[c].reindex(idx).to_numpy()
    ok = (d["error"].astype(str) == "") & d["feasible"].astype(bool)
    df["feasible"] = ok.reindex(idx).fillna(False).to_numpy()
    return df


def _fits(table: pd.DataFrame) -> tuple[list[dict], pd.DataFrame]:
    """(coefficient rows of Tables 2-4, the analysis rows) of one cohort table."""
    data, _ = analysis_rows(derived_parameters(table))
    rows = []
    for key, (_, outcomes) in TABLES.items():
        for o in outcomes:
            with warnings.catch_warnings():  # a constant outcome (e.g. all margins 0)
                warnings.simplefilter("ignore", RuntimeWarning)
                fit = ols_fit(data, o, TASK_PREDICTORS)
            for r in fit.rows:
                rows.append({"table": key, "outcome": o, "predictor": r["predictor"],
                             "coef": r["coef"], "p_value": r["p_value"], "n": r["n"]})
    return rows, data


def _correlations(data: pd.DataFrame) -> list[dict]:
    cols = [c for c in CORRELATION_VARIABLES if c in data.columns]
    pairs = {(a, b) for i, a in enumerate(cols) for b in cols[i + 1:]}
    pairs |= {(f.x, f.y) for f in seed003.FINDINGS if f.kind in ("r", "r2")}
    rows = []
    for a, b in sorted(pairs):
        xy = data[[a, b]].apply(pd.to_numeric, errors="coerce").dropna()
        r = float(np.corrcoef(xy[a], xy[b])[0, 1]) if len(xy) > 2 and \
            xy[a].nunique() > 1 and xy[b].nunique() > 1 else math.nan
        rows.append({"table": "table5", "outcome": b, "predictor": a, "coef": r,
                     "p_value": math.nan, "n": len(xy)})
    return rows


def refit_draws(cohort: pd.DataFrame, draws: pd.DataFrame) -> pd.DataFrame:
    """Every draw's re-fit: rows ``draw, table, outcome, predictor, coef, p_value, n``
    (``table5``: Pearson r of ``predictor`` with ``outcome``); draw -1 is the nominal
    cohort table itself."""
    out = []
    nominal_rows, data = _fits(cohort)
    out += [{"draw": -1, **r} for r in nominal_rows + _correlations(data)]
    for d, g in draws.groupby("draw", sort=True):
        rows, data = _fits(draw_cohort(cohort, g))
        out += [{"draw": int(d), **r} for r in rows + _correlations(data)]
    return pd.DataFrame(out)


def _sign(v) -> int:
    return 0 if not np.isfinite(v) or v == 0 else int(np.sign(v))


def coefficient_stability(refits: pd.DataFrame, *, survive_fraction: float = 0.95,
                          interval: float = 0.90) -> pd.DataFrame:
    """Per coefficient (and Table 5 correlation): the nominal value, median and interval over
    the draws, the share of draws with the nominal sign, the share significant (p < 0.05;
    OLS only), and ``sign_stable`` (share >= ``survive_fraction``)."""
    q = (0.5 - interval / 2.0, 0.5 + interval / 2.0)
    keys = ["table", "outcome", "predictor"]
    nominal = refits[refits["draw"] == -1].set_index(keys)
    rows = []
    for key, g in refits[refits["draw"] >= 0].groupby(keys, sort=False):
        if key[2] == "intercept":
            continue
        nom = float(nominal.loc[key, "coef"]) if key in nominal.index else math.nan
        c = g["coef"].to_numpy(float)
        fin = c[np.isfinite(c)]
        same = float(np.mean(np.sign(fin) == _sign(nom))) if fin.size and _sign(nom) else \
            math.nan
        p = g["p_value"].to_numpy(float)
        sig = float(np.mean(p[np.isfinite(p)] < ALPHA)) if np.isfinite(p).any() else math.nan
        rows.append({"table": key[0], "outcome": key[1], "predictor": key[2], "nominal": nom,
                     "median": float(np.median(fin)) if fin.size else math.nan,
                     "lo": float(np.quantile(fin, q[0])) if fin.size else math.nan,
                     "hi": float(np.quantile(fin, q[1])) if fin.size else math.nan,
                     "draws": int(fin.size), "share_nominal_sign": same,
                     "share_significant": sig,
                     "sign_stable": bool(np.isfinite(same) and same >= survive_fraction)})
    return pd.DataFrame(rows)


def findings_survival(refits: pd.DataFrame, *, survive_fraction: float = 0.95
                      ) -> pd.DataFrame:
    """One row per seed 003 finding: the cohort's nominal value, the share of draws with the
    seed's sign (and significant, where the seed calls the effect significant), and
    ``survives``: the nominal cohort has the seed's sign and at least ``survive_fraction`` of
    the draws do. For a finding of no significant effect (no sign stated) it survives when
    at least that share of the draws is not significant."""
    rows = []
    for f in seed003.FINDINGS:
        if f.kind == "coef":
            sel = refits[(refits["table"] != "table5") & (refits["outcome"] == f.y)
                         & (refits["predictor"] == f.x)]
        else:
            sel = refits[(refits["table"] == "table5")
                         & (((refits["outcome"] == f.y) & (refits["predictor"] == f.x))
                            | ((refits["outcome"] == f.x) & (refits["predictor"] == f.y)))]
        nom = sel[sel["draw"] == -1]["coef"]
        nom = float(nom.iloc[0]) if len(nom) else math.nan
        g = sel[sel["draw"] >= 0]
        c = g["coef"].to_numpy(float)
        p = g["p_value"].to_numpy(float)
        fin = np.isfinite(c)
        share_sign = float(np.mean(np.sign(c[fin]) == f.sign)) if f.sign and fin.any() \
            else math.nan
        share_sig = float(np.mean(p[np.isfinite(p)] < ALPHA)) if np.isfinite(p).any() \
            else math.nan
        if f.sign:
            survives = _sign(nom) == f.sign and np.isfinite(share_sign) and \
                share_sign >= survive_fraction
            rule = f"seed's sign in >= {survive_fraction:.0%} of draws"
        else:
            survives = np.isfinite(share_sig) and 1.0 - share_sig >= survive_fraction
            rule = f"not significant in >= {survive_fraction:.0%} of draws"
        rows.append({"key": f.key, "kind": f.kind, "x": f.x, "y": f.y, "claim": f.claim,
                     "seed_sign": f.sign, "seed_significant": f.significant,
                     "nominal": nom, "nominal_has_seed_sign": bool(f.sign and
                                                                   _sign(nom) == f.sign),
                     "draws": int(fin.sum()), "share_seed_sign": share_sign,
                     "share_significant": share_sig, "survives": bool(survives),
                     "rule": rule, "headline": f.headline})
    return pd.DataFrame(rows, columns=list(FINDINGS_COLUMNS))


def task_table(summary: pd.DataFrame) -> pd.DataFrame:
    """The report's compact view of :func:`subject_task_summary`: per task and output, over
    the task's subjects, the median of the nominal values and of the draw medians, the
    median 90 % interval (lo, hi) and its median width relative to the nominal value, and
    the share of the task's draws that were unstable or infeasible."""
    rows = []
    for (task, out), g in summary.groupby(["task", "output"], sort=False):
        nom = g["nominal"].to_numpy(float)
        width = (g["hi"] - g["lo"]).to_numpy(float)
        rel = np.where(np.abs(nom) > 0, width / np.abs(nom), np.nan)
        draws = g["n_draws"].sum()
        rows.append({"task": task, "output": out, "subjects": len(g),
                     "nominal_median": float(np.nanmedian(nom)),
                     "draw_median": float(np.nanmedian(g["median"])),
                     "lo_median": float(np.nanmedian(g["lo"])),
                     "hi_median": float(np.nanmedian(g["hi"])),
                     "relative_width_median": float(np.nanmedian(rel))
                     if np.isfinite(rel).any() else np.nan,
                     "share_unstable": float(g["n_unstable"].sum() / draws) if draws else
                     np.nan,
                     "share_infeasible": float(g["n_infeasible"].sum() / draws) if draws
                     else np.nan})
    return pd.DataFrame(rows)


def sensitivity_table(sobol: pd.DataFrame, index: str = "ST") -> pd.DataFrame:
    """Sobol indices as the report shows them: one row per subject-task and input, one
    column per output, ``"0.42 ± 0.05"`` (``index`` S1 or ST, its confidence half-width)."""
    if sobol.empty:
        return sobol
    cell = sobol.apply(lambda r: "–" if not np.isfinite(r[index]) else
                       f"{r[index]:.2f} ± {r[index + '_conf']:.2f}", axis=1)
    t = sobol.assign(cell=cell).pivot_table(index=["subject_task", "input"],
                                            columns="output", values="cell",
                                            aggfunc="first", sort=False)
    t = t.reindex(columns=list(dict.fromkeys(sobol["output"])))
    t.columns.name = None
    return t.reset_index()
