"""Every table the report writes (``tables/*.csv``) re-fitted from the cohort table alone.

The cohort table is made here from a known generating model (``known_cohort``): each outcome is
linear in sex (F = 1, M = 2), load height and external moment with its own coefficients
(``TRUTH``), a random intercept per subject and a residual. ``trunkstab report`` runs on its
CSV; the test then reads the same CSV, applies the documented row rule (the nine seed 003 tasks,
feasible equilibria) and refits every table with statsmodels formulas, scipy and numpy written
here, never with ``pipeline.stats``. The generating model anchors the refits themselves: the
random-intercept fits recover ``TRUTH`` within their standard errors.
"""

from __future__ import annotations

import json
import math
import warnings

import numpy as np
import pandas as pd
import pytest
import statsmodels.formula.api as smf
from scipy import stats as sps
from statsmodels.tools.sm_exceptions import ConvergenceWarning

from pipeline.cli.report import main as report_cli
from pipeline.cohort import COLUMNS
from pipeline.report.seed003 import FINDINGS

# --- the generating model ----------------------------------------------------------------------

# Seed 003 Tables 2-4 footnote: "Female=1; Male=2".
SEX_CODE = {"F": 1.0, "M": 2.0}
# seed 003 Eq. 5: back = longissimus T11 + longissimus L1 + iliocostalis + multifidus;
# abdominal = external oblique + internal oblique + rectus abdominis (docs/stats.md)
BACK = ("longissimus_t11", "longissimus_l1", "iliocostalis", "multifidus")
ABDOMINAL = ("external_oblique", "internal_oblique", "rectus_abdominis")
TASKS_9 = tuple(f"{p}{load:02d}" for p in ("l5s1", "shoulder", "extended") for load in (0, 5, 10))
FORMULA_RHS = "sex_code + load_height_m + external_moment_nm"

# outcome -> (intercept, sex_code, load_height_m per m, external_moment_nm per N m), subject SD,
# residual SD. Every outcome has its own coefficients, so a table fitted on the wrong outcome
# or with two predictors swapped gives other numbers.
TRUTH = {
    "emg_back_sum": ((0.40, -0.030, 0.15, 0.010), 0.05, 0.02),
    "emg_abd_sum": ((0.15, -0.020, 0.0, 0.004), 0.03, 0.015),
    "force_coactivity": ((0.45, 0.020, -0.10, -0.003), 0.03, 0.02),
    "trunk_stiffness_first": ((800.0, 120.0, 250.0, 6.0), 80.0, 40.0),
    "trunk_stiffness_second": ((-150.0, -20.0, 60.0, 1.5), 15.0, 10.0),
    "l5s1_compression_n": ((500.0, 150.0, 400.0, 25.0), 60.0, 40.0),
    "l5s1_shear_n": ((100.0, 20.0, -50.0, 5.0), 20.0, 15.0),
    "sm_hand_n": ((350.0, -30.0, -150.0, -2.0), 25.0, 20.0),
    "sm_t1_n": ((1200.0, -100.0, -300.0, -6.0), 60.0, 50.0),
    "critical_q": ((4.0, 0.3, 1.0, 0.05), 0.4, 0.3),
}
# total = 1st + 2nd (Eq. 8), so its coefficients are the sums
TRUTH_TOTAL = tuple(a + b for a, b in zip(TRUTH["trunk_stiffness_first"][0],
                                           TRUTH["trunk_stiffness_second"][0], strict=True))
# the margins also move with the residual part of a parameter (their mean given the task
# predictors stays TRUTH's): hand-load margin with force coactivity (N per unit ratio), T1 margin
# with total trunk stiffness (N per N m/rad), as in seed 003 Fig. 4a, c
MARGIN_LINKS = {"sm_hand_n": ("force_coactivity", 800.0),
                "sm_t1_n": ("trunk_stiffness_total", 0.8)}
N_SUBJECTS = 16


def known_cohort(*, n_subjects: int = N_SUBJECTS, seed: int = 2024) -> pd.DataFrame:
    """A cohort table (``pipeline.cohort.COLUMNS``) from ``TRUTH``; plus, per subject, a
    ``stand`` row, and in the cohort one infeasible row with absurd margins and one missing
    critical q, which the report must leave out (the first two) or drop from that model only
    (the last)."""
    rng = np.random.default_rng(seed)
    rows = []
    for i in range(n_subjects):
        sex = "FM"[i % 2]
        height_m = (1.64 if sex == "F" else 1.77) + 0.05 * rng.normal()
        mass_kg = (62.0 if sex == "F" else 78.0) + 6.0 * rng.normal()
        u = {k: sd_u * rng.normal() for k, (_, sd_u, _) in TRUTH.items()}
        for task in ("stand", *TASKS_9):
            posture, load_pct = (task, 0.0) if task == "stand" else (task[:-2],
                                                                   float(task[-2:]))
            grip = {"stand": 0.0, "l5s1": 0.0, "shoulder": 0.30, "extended": 0.28}[posture]
            lever = {"stand": 0.0, "l5s1": 0.25, "shoulder": 0.20, "extended": 0.60}[posture]
            lh = grip * height_m + 0.01 * rng.normal()
            em = load_pct / 100 * mass_kg * 9.81 * lever * height_m / 1.75
            x = np.array([1.0, SEX_CODE[sex], lh, em])
            y = {k: float(x @ np.array(b)) + u[k] + sd_e * rng.normal()
                 for k, (b, _, sd_e) in TRUTH.items()}
            y["trunk_stiffness_total"] = y["trunk_stiffness_first"] + y["trunk_stiffness_second"]
            for m, (p, gain) in MARGIN_LINKS.items():
                mean_p = (float(x @ np.array(TRUTH_TOTAL)) if p == "trunk_stiffness_total"
                          else float(x @ np.array(TRUTH[p][0])))
                y[m] += gain * (y[p] - mean_p)
            # each EMG sum split over its electrodes (random shares summing to 1), so the sums
            # recomputed from the nEMG columns (Eq. 5) are the modelled ones
            nemg = {}
            for group, total in ((BACK, y["emg_back_sum"]), (ABDOMINAL, y["emg_abd_sum"])):
                share = rng.dirichlet(np.full(len(group), 20.0))
                for e, s in zip(group, share, strict=True):
                    nemg[e] = float(total * s)
            back, abd = sum(nemg[e] for e in BACK), sum(nemg[e] for e in ABDOMINAL)
            row = {"participant_id": f"sub-{i + 1:02d}", "sex": sex, "age_yr": 30.0 + i,
                   "height_m": height_m, "mass_kg": mass_kg, "task": task, "posture": posture,
                   "load_pct": load_pct, "load_height_m": lh, "external_moment_nm": em,
                   # the table's own Eq. 5-6 columns are off by 0.05: the report recomputes
                   # them from the nEMG columns (docs/stats.md), and so does the test
                   "emg_back_sum": back + 0.05, "emg_abd_sum": abd + 0.05,
                   "emg_coactivity": abd / (abd + back) + 0.05,
                   **{k: v for k, v in y.items() if not k.startswith("emg_")},
                   "converged": True, "feasible": True, "max_residual_nm": 1e-7,
                   "stable": True, "q": 70.0, "t11_deg": 0.0, "s1_deg": 0.0, "iterations": 6,
                   **{f"nemg_{e}": v for e, v in nemg.items()},
                   # EMG-assisted gains: log-normal around 1 (some outside 1/3-3), and a
                   # departure at its bound in every seventh row
                   **{f"gain_{e}": float(np.exp(0.8 * rng.normal())) for e in BACK + ABDOMINAL},
                   "rhythm_prior_at_bound": "T12L1" if len(rows) % 7 == 0 else "",
                   "ingest_flags": ""}
            rows.append({k: row.get(k) for k in COLUMNS})
    df = pd.DataFrame(rows, columns=list(COLUMNS))
    bad = df.index[df["task"] == "extended10"][0]
    df.loc[bad, ["feasible", "stable", "sm_hand_n", "sm_t1_n"]] = [False, False, -9e4, -9e4]
    df.loc[df.index[df["task"] == "shoulder05"][1], "critical_q"] = np.nan
    assert (df[[f"nemg_{e}" for e in BACK + ABDOMINAL]] > 0).all().all()
    return df


# --- what the report is checked against: the spec, transcribed ---------------------------------

# Seed 003 Tables 2-4 (captions: regression of the EMG-based parameters, the model-based
# parameters, the stability measures) on sex, load height and external moment; file names as
# docs/stats.md lists them.
TABLE_OUTCOMES = {
    "table2_emg_parameters": ("emg_abd_sum", "emg_back_sum", "emg_coactivity"),
    "table3_model_parameters": ("force_coactivity", "trunk_stiffness_first",
                                "trunk_stiffness_second", "trunk_stiffness_total",
                                "l5s1_compression_n", "l5s1_shear_n"),
    "table4_stability_measures": ("sm_hand_n", "sm_t1_n", "critical_q"),
}
TASK_TERMS = ("sex_code", "load_height_m", "external_moment_nm")
# the margins on the parameters (seed 003 section 2.4 and Table 4): seven candidates, and among
# two with |r| > 0.8 the one with the larger R^2 alone is kept (greedy, docs/stats.md)
MARGINS = ("sm_hand_n", "sm_t1_n")
CANDIDATES = ("emg_back_sum", "emg_abd_sum", "emg_coactivity", "force_coactivity",
              "trunk_stiffness_first", "trunk_stiffness_second", "trunk_stiffness_total")
SELECTION_R = 0.8
# Table 5, "correlation matrix of all variables": the three predictors and the Table 2-4
# outcomes
TABLE5 = (*TASK_TERMS, *(o for outs in TABLE_OUTCOMES.values() for o in outs))
ALPHA = 0.05                 # docs/stats.md: "significant" is p < 0.05
N_BOOT, LEVEL = 2000, 0.95   # docs/stats.md: 2000 subject resamples, 95 % interval

# Tolerances, each with its reason:
# - OLS refits: the same least-squares problem solved twice; the CSV keeps 10 significant
#   digits (build.py's float format: up to 5e-10 relative), so rounding only.
OLS_RTOL = 1e-9
# - random-intercept refits: statsmodels' default start and optimiser against the report's
#   start at the REML optimum; the two stop within optimiser tolerance of the same optimum
#   (observed: coefficients within 2e-6 standard errors, variances within 1e-4 relative).
#   A wrong outcome, predictor or model moves a coefficient by more than one standard error.
LMM_COEF_SE = 1e-3           # in units of the coefficient's standard error
LMM_RTOL = 2e-3              # variances, standard errors, R^2, ICC, p-values (relative)
# - Belsley: eigen-decomposition of Z'Z here, an SVD of Z in the report; rounding only, but the
#   smallest eigenvalue loses digits when squared (condition indexes up to ~150 here).
BKW_RTOL, BKW_ATOL = 1e-7, 1e-9
# - text cells round as they say (2 decimals, 4 significant digits): compared as rounded.


def _truthy(v) -> bool:
    return str(v).strip().lower() in ("true", "1")


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    """``trunkstab report`` on the known cohort's CSV: (cohort csv, out dir, tables)."""
    d = tmp_path_factory.mktemp("known")
    csv = d / "cohort_results.csv"
    known_cohort().to_csv(csv, index=False)
    out = d / "out"
    assert report_cli(["report", "--cohort", str(csv), "--out", str(out)]) == 0
    tables = {p.name: pd.read_csv(p) for p in sorted((out / "tables").glob("*.csv"))}
    return csv, out, tables


@pytest.fixture(scope="module")
def data(report):
    """The analysis rows from the cohort CSV, by the documented rule, with sex coded as seed
    003 and the EMG sums recomputed from the nEMG columns (Eq. 5-6)."""
    raw = pd.read_csv(report[0])
    d = raw[raw["task"].isin(TASKS_9) & raw["feasible"].map(_truthy)].copy()
    d["sex_code"] = d["sex"].map(SEX_CODE)
    d["emg_back_sum"] = d[[f"nemg_{e}" for e in BACK]].sum(axis=1)
    d["emg_abd_sum"] = d[[f"nemg_{e}" for e in ABDOMINAL]].sum(axis=1)
    d["emg_coactivity"] = d["emg_abd_sum"] / (d["emg_abd_sum"] + d["emg_back_sum"])
    assert len(d) == N_SUBJECTS * 9 - 1          # the stand rows and the infeasible row out
    return d.reset_index(drop=True)


_FITS: dict = {}


def _key(kind, data, outcome, terms):
    """Cache key of a refit: the model, the outcome, the terms and which rows."""
    return (kind, outcome, tuple(terms), len(data), int(data.index.to_numpy().sum()))


def ols(data, outcome, terms):
    key = _key("ols", data, outcome, terms)
    if key not in _FITS:
        _FITS[key] = smf.ols(f"{outcome} ~ {' + '.join(terms)}", data=data).fit()
    return _FITS[key]


def lmm(data, outcome, terms):
    """Random intercept per subject, REML, statsmodels' own start and optimiser."""
    key = _key("lmm", data, outcome, terms)
    if key not in _FITS:
        d = data.dropna(subset=[outcome, *terms])
        with warnings.catch_warnings():
            # statsmodels warns "on the boundary" when the subject variance is small in
            # absolute terms (nEMG sums and ratios: ~1e-3); ICC 0.7-0.9 here, not a boundary
            warnings.filterwarnings("ignore", "The MLE may be on the boundary",
                                    ConvergenceWarning)
            fit = smf.mixedlm(f"{outcome} ~ {' + '.join(terms)}", data=d,
                              groups=d["participant_id"]).fit(reml=True)
        assert _lmm_summary(fit)["icc"] > 0.3, outcome   # far from the boundary
        assert fit.converged, outcome
        _FITS[key] = fit
    return _FITS[key]


def _lmm_summary(fit) -> dict:
    """Variance components, ICC and Nakagawa & Schielzeth's (2013) R^2: sigma_f^2 the variance
    of the fixed-effect predictions (the population variance, as the report computes it),
    marginal = sigma_f^2 / total, conditional = (sigma_f^2 + subject) / total."""
    group_var, resid_var = float(fit.cov_re.iloc[0, 0]), float(fit.scale)
    var_f = float(np.var(fit.model.exog @ fit.fe_params.to_numpy()))
    total = var_f + group_var + resid_var
    return {"group_var": group_var, "resid_var": resid_var,
            "icc": group_var / (group_var + resid_var), "r2": var_f / total,
            "r2_conditional": (var_f + group_var) / total,
            "n_groups": len(fit.model.group_labels), "n": int(fit.nobs)}


def _name(term: str) -> str:
    return "intercept" if term == "Intercept" else term


def _check_ols(table: pd.DataFrame, data, outcome, terms, *, prefix=""):
    fit = ols(data, outcome, terms)
    rows = table[table["outcome"] == outcome].set_index("predictor")
    assert list(rows.index) == ["intercept", *terms], outcome
    for term in fit.params.index:
        r = rows.loc[_name(term)]
        for col, want in (("coef", fit.params[term]), ("std_err", fit.bse[term]),
                          ("p_value", fit.pvalues[term])):
            assert r[prefix + col] == pytest.approx(want, rel=OLS_RTOL, abs=1e-300), \
                (outcome, term, col)
        assert r[prefix + "r2"] == pytest.approx(fit.rsquared, rel=OLS_RTOL), outcome
        assert r["n"] == fit.nobs, outcome


def _check_lmm(table: pd.DataFrame, data, outcome, terms, *, prefix="", side=False):
    fit = lmm(data, outcome, terms)
    want = _lmm_summary(fit)
    rows = table[table["outcome"] == outcome].set_index("predictor")
    assert list(rows.index) == ["intercept", *terms], outcome
    for term in fit.fe_params.index:
        r = rows.loc[_name(term)]
        se = fit.bse[term]
        assert abs(r[prefix + "coef"] - fit.fe_params[term]) <= LMM_COEF_SE * se, \
            (outcome, term)
        assert r[prefix + "std_err"] == pytest.approx(se, rel=LMM_RTOL), (outcome, term)
        # Wald p-values compared as their |z| (a relative error dz/z in z is one of about
        # z^2 dz/z in p: 1e-38 p-values differ by 1 % at the same 1e-4 in z)
        assert sps.norm.isf(r[prefix + "p_value"] / 2) == pytest.approx(
            sps.norm.isf(fit.pvalues[term] / 2), rel=LMM_RTOL), (outcome, term)
        names = ({"r2": "lmm_r2_marginal", "r2_conditional": "lmm_r2_conditional",
                  "icc": "lmm_icc", "n_groups": "lmm_n_groups"} if side else
                 {k: k for k in ("r2", "r2_conditional", "group_var", "resid_var", "icc",
                                 "n_groups")})
        for key, col in names.items():
            assert r[col] == pytest.approx(want[key], rel=LMM_RTOL), (outcome, key)
        if not side:
            assert r["n"] == want["n"] and _truthy(r["converged"]), outcome


# --- the oracle itself recovers the generating model ---------------------------------------------

def test_the_refits_recover_the_generating_model(data):
    """Anchors the refits to the truth, not only to statsmodels: the random-intercept
    coefficients lie within 4 standard errors of TRUTH (a two-sided 4-SE band holds with
    probability 0.99994 per coefficient), and the subject variance is where it was put."""
    truth = {o: b for o, (b, _, _) in TRUTH.items()} | {"trunk_stiffness_total": TRUTH_TOTAL}
    for outcome, b in truth.items():
        fit = lmm(data, outcome, TASK_TERMS)
        for term, want in zip(("Intercept", *TASK_TERMS), b, strict=True):
            assert abs(fit.fe_params[term] - want) < 4 * fit.bse[term], (outcome, term)


# --- Tables 2-4: OLS, mixed, side by side ----------------------------------------------------

@pytest.mark.parametrize("name", list(TABLE_OUTCOMES))
def test_tables_2_to_4_are_the_ols_and_mixed_refits(report, data, name):
    tables = report[2]
    outcomes = TABLE_OUTCOMES[name]
    for suffix in ("ols", "mixed", "ols_vs_mixed"):
        assert list(dict.fromkeys(tables[f"{name}_{suffix}.csv"]["outcome"])) == \
            list(outcomes), (name, suffix)
    for outcome in outcomes:
        _check_ols(tables[f"{name}_ols.csv"], data, outcome, TASK_TERMS)
        _check_lmm(tables[f"{name}_mixed.csv"], data, outcome, TASK_TERMS)
        side = tables[f"{name}_ols_vs_mixed.csv"]
        _check_ols(side, data, outcome, TASK_TERMS, prefix="ols_")
        _check_lmm(side, data, outcome, TASK_TERMS, prefix="lmm_", side=True)


# --- Table 4b: the r > 0.8 rule and the margins on the kept parameters -------------------------

def _selection(data, margin) -> tuple[list[str], dict[str, str]]:
    """Seed 003's rule, greedily, written here: candidates by decreasing R^2 alone (ties: the
    candidates' order); kept unless |r| > 0.8 with one already kept."""
    d = data.dropna(subset=[margin, *CANDIDATES])
    r2 = {c: ols(d, margin, [c]).rsquared for c in CANDIDATES}
    corr = d[list(CANDIDATES)].corr()
    kept, dropped_for = [], {}
    for c in sorted(CANDIDATES, key=lambda c: (-r2[c], CANDIDATES.index(c))):
        partner = next((k for k in kept if abs(corr.loc[c, k]) > SELECTION_R), None)
        if partner is None:
            kept.append(c)
        else:
            dropped_for[c] = partner
    return [c for c in CANDIDATES if c in kept], dropped_for


def test_the_predictor_selection_is_seed_003s_rule(report, data):
    sel = report[2]["table4b_predictor_selection.csv"]
    for m in MARGINS:
        kept, dropped_for = _selection(data, m)
        # by design: total = 1st + 2nd with a small 2nd, so 1st and total correlate > 0.8
        # and exactly one of them is kept
        assert len({"trunk_stiffness_first", "trunk_stiffness_total"} & set(kept)) == 1
        t = sel[sel["outcome"] == m].set_index("predictor")
        assert list(t.index) == list(CANDIDATES)
        for c in CANDIDATES:
            assert t.loc[c, "r2_alone"] == pytest.approx(ols(data, m, [c]).rsquared,
                                                         rel=OLS_RTOL), (m, c)
            assert _truthy(t.loc[c, "kept"]) == (c in kept), (m, c)
            if c in dropped_for:
                partner = dropped_for[c]
                assert t.loc[c, "dropped_for"] == partner
                r = sps.pearsonr(data[c], data[partner]).statistic
                assert t.loc[c, "r_with_kept"] == pytest.approx(r, rel=OLS_RTOL)
            else:
                assert pd.isna(t.loc[c, "dropped_for"]) and pd.isna(t.loc[c, "r_with_kept"])


def test_the_margins_on_the_kept_parameters_are_the_refits(report, data):
    tables = report[2]
    for m in MARGINS:
        kept, _ = _selection(data, m)
        _check_ols(tables["table4b_margins_on_parameters_ols.csv"], data, m, kept)
        _check_lmm(tables["table4b_margins_on_parameters_mixed.csv"], data, m, kept)


# --- Belsley, Kuh & Welsch ----------------------------------------------------------------------

def _bkw(data, columns):
    """BKW (1980) from the eigen-decomposition of Z'Z, Z = [1, X] with unit-length columns:
    singular values sqrt(eigenvalues), condition indexes sqrt(max / each), proportions
    pi[k, j] = (v_jk^2 / l_k) / sum_k (v_jk^2 / l_k)."""
    X = np.column_stack([np.ones(len(data))] + [data[c].to_numpy(float) for c in columns])
    Z = X / np.linalg.norm(X, axis=0)
    lam, V = np.linalg.eigh(Z.T @ Z)
    order = np.argsort(lam)[::-1]
    lam, V = np.clip(lam[order], 0.0, None), V[:, order]
    with np.errstate(divide="ignore", invalid="ignore"):   # an exact dependency: lam = 0
        phi = V ** 2 / lam
        return np.sqrt(lam), np.sqrt(lam[0] / lam), (phi / phi.sum(axis=1, keepdims=True)).T


def test_the_belsley_tables_are_the_designs_of_the_models(report, data):
    bel = report[2]["belsley_collinearity.csv"]
    designs = [("sex + load height + external moment", data, TASK_TERMS)]
    for m in MARGINS:
        d = data.dropna(subset=[m])
        designs += [(f"{m}: all candidate parameters", d, CANDIDATES),
                    (f"{m}: kept by the r > 0.8 rule", d, _selection(data, m)[0])]
    assert list(dict.fromkeys(bel["model"])) == [name for name, _, _ in designs]
    for name, d, columns in designs:
        t = bel[bel["model"] == name].reset_index(drop=True)
        sv, ci, props = _bkw(d, columns)
        cols = ["intercept", *columns]
        assert list(t["dimension"]) == list(range(1, len(cols) + 1))
        # the candidates hold 1st + 2nd = total exactly: the last dimension's singular value is
        # rounding noise (compared only as "below 1e-12 of the largest") and so are the
        # proportions that share its normalisation, except that the exact dependency takes all
        # of 1st, 2nd and total; the other dimensions are compared in full
        exact = "candidate" in name
        ok = slice(0, len(cols) - 1) if exact else slice(None)
        np.testing.assert_allclose(t["singular_value"][ok], sv[ok], rtol=BKW_RTOL)
        np.testing.assert_allclose(t["condition_index"][ok], ci[ok], rtol=BKW_RTOL)
        if exact:
            assert t["singular_value"].iloc[-1] < 1e-12 * t["singular_value"].iloc[0]
            trio = ["trunk_stiffness_first", "trunk_stiffness_second",
                    "trunk_stiffness_total"]
            np.testing.assert_allclose(t.loc[len(cols) - 1, trio], 1.0, atol=1e-6)
        else:
            np.testing.assert_allclose(t[cols].to_numpy(), props, rtol=BKW_RTOL,
                                       atol=BKW_ATOL)
            assert t.drop(columns=["model", "dimension", "singular_value",
                                   "condition_index", *cols]).isna().all().all()


# --- Table 5 ------------------------------------------------------------------------------------

def test_table_5_is_pearsons_r_of_every_pair(report, data):
    tables = report[2]
    long = tables["table5_correlations.csv"]
    pairs = [(a, b) for i, a in enumerate(TABLE5) for b in TABLE5[i + 1:]]
    assert list(zip(long["variable_1"], long["variable_2"], strict=True)) == pairs
    rmat = tables["table5_correlation_r.csv"].set_index("variable")
    pmat = tables["table5_correlation_p.csv"].set_index("variable")
    assert list(rmat.index) == list(rmat.columns) == list(TABLE5)
    for (a, b), (_, row) in zip(pairs, long.iterrows(), strict=True):
        both = data[[a, b]].dropna()
        ref = sps.pearsonr(both[a], both[b])
        # scipy's p from the beta distribution, the report's from Student's t: rounding only
        assert row["r"] == pytest.approx(ref.statistic, rel=OLS_RTOL), (a, b)
        assert row["p_value"] == pytest.approx(ref.pvalue, rel=1e-7, abs=1e-300), (a, b)
        assert row["n"] == len(both), (a, b)
        assert rmat.loc[a, b] == rmat.loc[b, a] == row["r"]
        assert pmat.loc[a, b] == pmat.loc[b, a] == row["p_value"]


# --- the task means -----------------------------------------------------------------------------

def test_the_task_means_are_the_group_means(report, data):
    t = report[2]["task_means.csv"]
    outcomes = [o for outs in TABLE_OUTCOMES.values() for o in outs]
    want = (data.melt(id_vars=["task", "sex"], value_vars=outcomes, var_name="variable")
            .dropna().groupby(["task", "sex", "variable"])["value"]
            .agg(mean="mean", sd=lambda v: v.std(ddof=1), n="count"))
    got = t.set_index(["task", "sex", "variable"]).sort_index()
    assert len(got) == len(want) == 9 * 2 * len(outcomes)
    want = want.loc[got.index]
    np.testing.assert_allclose(got["mean"], want["mean"], rtol=OLS_RTOL)
    np.testing.assert_allclose(got["sd"], want["sd"], rtol=OLS_RTOL)
    assert (got["n"] == want["n"]).all()
    assert list(dict.fromkeys(t["task"])) == list(TASKS_9)
    assert all(task == f"{p}{int(load):02d}" for task, p, load in
               zip(t["task"], t["posture"], t["load_pct"], strict=True))


# --- the seed 003 comparison --------------------------------------------------------------------

def _boot(data, x, y, *, seed: int = 99) -> np.ndarray:
    """r of x and y over N_BOOT explicit resamples of whole subjects (rows concatenated)."""
    d = data[[x, y, "participant_id"]].dropna()
    codes = pd.factorize(d["participant_id"])[0]
    members = [np.flatnonzero(codes == k) for k in range(codes.max() + 1)]
    xv, yv = d[x].to_numpy(float), d[y].to_numpy(float)
    rng = np.random.default_rng(seed)
    out = np.empty(N_BOOT)
    for b in range(N_BOOT):
        rows = np.concatenate([members[k] for k in rng.integers(0, len(members),
                                                                 len(members))])
        out[b] = np.corrcoef(xv[rows], yv[rows])[0, 1]
    return out


def _interval_band(reps: np.ndarray, tail: float) -> tuple[float, float]:
    """Where another N_BOOT-resample percentile estimate of the ``tail`` quantile can lie:
    the count of resamples below a quantile is binomial (N_BOOT, tail), SD
    s = sqrt(tail (1 - tail) / N_BOOT); two independent estimates differ by up to 4 s sqrt 2
    in level (a 4-sigma band), widened by the 0.005 rounding of the printed interval."""
    s = math.sqrt(tail * (1 - tail) / N_BOOT)
    lo, hi = np.quantile(reps, [max(tail - 4 * s * math.sqrt(2), 0.0),
                                min(tail + 4 * s * math.sqrt(2), 1.0)])
    return float(lo) - 0.005, float(hi) + 0.005


def _printed(text: str) -> float:
    return float(text.replace("−", "-"))


def _close_to_print(text: str, value: float, *, sig: int) -> bool:
    """A number printed with ``sig`` significant digits (``:+.4g``) is ``value`` rounded."""
    got = _printed(text)
    if value == 0:
        return got == 0
    half_ulp = 0.5 * 10 ** (math.floor(math.log10(abs(value))) - sig + 1)
    return abs(got - value) <= 1.01 * half_ulp


def _p_text(p: float) -> str:
    return "p < 0.001" if p < 0.001 else f"p = {p:.3f}"


def _coef_verdict(*, sign: int, significant, coef: float, p: float) -> set[str]:
    """docs/stats.md's rule for a coefficient, written here."""
    same = sign == 0 or np.sign(coef) == sign
    sig = p < ALPHA
    if significant is None:
        return {"agrees" if same else "disagrees"}
    if significant:
        return {"agrees" if same and sig else "partly" if same else "disagrees"}
    return {"agrees" if same and not sig else "disagrees" if sig and not same else "partly"}


def _r_verdicts(*, kind: str, value: float, sign: int, r: float, lo: float, hi: float
                ) -> set[str]:
    """docs/stats.md's rule for r or R^2 (the interval of R^2 for R^2), the sign first (r:
    the seed value's; R^2: the stated ``sign``, none when 0), on an interval printed to 2
    decimals: the verdicts consistent with the interval before rounding (both sides of an
    edge when the seed's value is within 0.005 of it)."""
    want_sign = np.sign(value) if kind == "r" else sign
    if want_sign and np.sign(r) != want_sign:
        return {"disagrees"}
    out = set()
    if lo - 0.005 <= value <= hi + 0.005:
        out.add("agrees")
    if value < lo + 0.005 or value > hi - 0.005:
        out.add("partly")
    return out


def test_the_seed_comparison_shows_this_cohorts_numbers_and_its_verdicts(report, data):
    comp = report[2]["seed003_comparison.csv"].set_index("key")
    assert list(comp.index) == [f.key for f in FINDINGS]
    for f in FINDINGS:
        row = comp.loc[f.key]
        n = len(data[[f.x, f.y]].dropna())
        assert row["n"] == n, f.key
        if f.kind in ("r", "r2"):
            r = sps.pearsonr(data[f.x], data[f.y]).statistic
            reps = _boot(data, f.x, f.y)
            lo_txt, hi_txt = row["interval"].split(" to ")
            lo, hi = _printed(lo_txt), _printed(hi_txt)
            if f.kind == "r":
                assert row["seed"] == f"r = {f.value:.2f}"
                assert row["cohort"] == f"r = {r:.2f}", f.key
                tail_reps = reps
            else:
                assert row["seed"] == f"R² = {f.value:.2f}"
                assert row["cohort"] == f"R² = {r * r:.2f} (r = {r:+.2f})", f.key
                tail_reps = reps ** 2
            a = (1 - LEVEL) / 2
            band_lo, band_hi = _interval_band(tail_reps, a), _interval_band(tail_reps, 1 - a)
            assert band_lo[0] <= lo <= band_lo[1], (f.key, lo, band_lo)
            assert band_hi[0] <= hi <= band_hi[1], (f.key, hi, band_hi)
            verdicts = _r_verdicts(kind=f.kind, value=f.value, sign=f.sign, r=r, lo=lo,
                                   hi=hi)
            assert row["verdict"] in verdicts, (f.key, row["verdict"], verdicts)
            if row["verdict"] == "partly":
                side = "weaker" if abs(f.value) > max(abs(lo), abs(hi)) else "stronger"
                if verdicts == {"partly"}:
                    assert side in row["why"], f.key
            assert pd.isna(row["mixed"]) and pd.isna(row["verdict_mixed"])
        else:
            for model, fit, col_cohort in (("ols", ols(data, f.y, TASK_TERMS), "cohort"),
                                           ("lmm", lmm(data, f.y, TASK_TERMS), "mixed")):
                coef = fit.params[f.x]
                p = fit.pvalues[f.x]
                # a verdict must not hang on optimiser tolerance: no p this close to 0.05
                assert abs(p - ALPHA) > LMM_RTOL * ALPHA, (f.key, model, p)
                number = row[col_cohort].split(" ")[0].rstrip(",")
                assert _close_to_print(number, coef, sig=4), (f.key, model, number, coef)
                verdict = row["verdict" if model == "ols" else "verdict_mixed"]
                assert verdict in _coef_verdict(sign=f.sign, significant=f.significant,
                                                coef=coef, p=p), (f.key, model, verdict)
                if model == "ols":
                    assert row["interval"] == _p_text(p), f.key
                else:
                    assert row["mixed"].endswith(_p_text(p)), f.key


def test_the_metrics_are_this_cohorts(report, data):
    comp = report[2]["seed003_comparison.csv"]
    metrics = json.loads((report[1] / "metrics.json").read_text())
    s = metrics["seed003"]
    for verdict in ("agrees", "partly", "disagrees"):
        assert s[f"findings_{verdict}"] == int((comp["verdict"] == verdict).sum())
    assert s["findings"] == len(FINDINGS)
    for f in FINDINGS:
        if not f.headline:
            assert f.key not in s
        elif f.kind == "r":
            assert s[f.key] == pytest.approx(sps.pearsonr(data[f.x], data[f.y]).statistic,
                                             abs=1e-6)       # rounded to 6 decimals
        elif f.kind == "r2":
            assert s[f.key] == pytest.approx(sps.pearsonr(data[f.x], data[f.y]).statistic ** 2,
                                             abs=1e-6)
        else:
            assert s[f.key] == pytest.approx(ols(data, f.y, TASK_TERMS).params[f.x],
                                             rel=1e-6, abs=1e-6)
    assert metrics["subjects_included"] == N_SUBJECTS
    assert metrics["subject_tasks"] == len(data)
    for outcomes in TABLE_OUTCOMES.values():
        for o in outcomes:
            assert metrics["lmm_icc"][o] == pytest.approx(
                _lmm_summary(lmm(data, o, TASK_TERMS))["icc"], rel=LMM_RTOL, abs=1e-6)


def test_every_table_is_checked(report):
    """A table added to the report without a refit here fails this test."""
    checked = {f"{name}_{s}.csv" for name in TABLE_OUTCOMES
               for s in ("ols", "mixed", "ols_vs_mixed")} | {
        "table4b_predictor_selection.csv", "table4b_margins_on_parameters_ols.csv",
        "table4b_margins_on_parameters_mixed.csv", "belsley_collinearity.csv",
        "table5_correlations.csv", "table5_correlation_r.csv", "table5_correlation_p.csv",
        "seed003_comparison.csv", "task_means.csv", "electrode_gains.csv"}
    assert set(report[2]) == checked


def test_electrode_gains_table(report, data):
    """Per electrode over the analysis rows: count, median, quartiles (linear interpolation,
    numpy's default), range and the share of gains within 1/3-3, computed here."""
    table = report[2]["electrode_gains.csv"].set_index("electrode")
    assert set(table.index) == set(BACK + ABDOMINAL)
    for e in BACK + ABDOMINAL:
        g = data[f"gain_{e}"].to_numpy(dtype=float)
        row = table.loc[e]
        assert row["n"] == g.size
        # the CSV keeps 10 significant digits
        np.testing.assert_allclose(
            [row["median"], row["q25"], row["q75"], row["min"], row["max"]],
            [np.median(g), np.quantile(g, 0.25), np.quantile(g, 0.75), g.min(), g.max()],
            rtol=1e-9)
        inside = np.mean((g >= 1.0 / 3.0) & (g <= 3.0))
        assert row["share_within_1/3_to_3"] == pytest.approx(inside, rel=1e-9)
        assert 0.0 < inside < 1.0  # the constructed gains fall on both sides of the band
    page = (report[1] / "report.html").read_text(encoding="utf-8")
    n_at = int((data["rhythm_prior_at_bound"].fillna("") != "").sum())
    assert f"{n_at} of {len(data)} subject-tasks have a rhythm departure at its bound" in page
