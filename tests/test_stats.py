"""Cohort statistics on data of known structure and against published numbers.

- OLS and the random-intercept model recover simulated coefficients and a simulated subject
  variance; OLS standard errors match the spread of the estimates over replications.
- Belsley, Kuh & Welsch diagnostics against a textbook example: the body-fat data of Kutner,
  Nachtsheim, Neter & Li, *Applied Linear Statistical Models*, 5th ed. (2005), Table 7.1
  (20 women: triceps skinfold, thigh and midarm circumference, body fat), whose condition
  indexes and variance-decomposition proportions are published as SYSTAT output in F.
  Nielsen's course notes "Advanced collinearity diagnostics for body fat example" (UNC SOCI
  709, module 11): eigenvalues of the unit-scaled X'X 3.967957, 0.020523, 0.011512,
  0.000009; condition indices 1, 13.904816, 18.565705, 677.372065. The same text gives the
  fit (b0 = 117.084695, R^2 = 0.801359, standard error of estimate 2.479981); Kutner et al.
  give b = 117.08, 4.334, -2.857, -2.186 and the VIFs 708.84, 564.34, 104.61 (section 10.5).
- Pearson p-values against scipy.stats.pearsonr; seed 003's r > 0.8 rule on constructed
  designs.
"""

import math

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import stats as sps
from statsmodels.regression.mixed_linear_model import MixedLM

from pipeline.cohort import emg_measures
from pipeline.stats.regression import (
    TASK_PREDICTORS,
    analysis_rows,
    belsley,
    belsley_of,
    cluster_bootstrap_r,
    coef_unit,
    correlation_matrix,
    derived_parameters,
    mixed_fit,
    ols_fit,
    pearson_p,
    reml_variance_ratio,
    select_predictors,
)
from pipeline.vocabulary import SEED_TASKS

# Kutner et al. (2005) Table 7.1: triceps skinfold X1, thigh circumference X2, midarm
# circumference X3 (cm), body fat Y (%), 20 healthy females aged 25-34.
BODY_FAT = np.array([
    [19.5, 43.1, 29.1, 11.9], [24.7, 49.8, 28.2, 22.8], [30.7, 51.9, 37.0, 18.7],
    [29.8, 54.3, 31.1, 20.1], [19.1, 42.2, 30.9, 12.9], [25.6, 53.9, 23.7, 21.7],
    [31.4, 58.5, 27.6, 27.1], [27.9, 52.1, 30.6, 25.4], [22.1, 49.9, 23.2, 21.3],
    [25.5, 53.5, 24.8, 19.3], [31.1, 56.6, 30.0, 25.4], [30.4, 56.7, 28.3, 27.2],
    [18.7, 46.5, 23.0, 11.7], [19.7, 44.2, 28.6, 17.8], [14.6, 42.7, 21.3, 12.8],
    [29.5, 54.4, 30.1, 23.9], [27.7, 55.3, 25.7, 22.6], [30.2, 58.6, 24.6, 25.4],
    [22.7, 48.2, 27.1, 14.8], [25.2, 51.0, 27.5, 21.1]])
# SYSTAT output (Nielsen, UNC SOCI 709 m11): variance proportions, rows CONSTANT, TRICEPS,
# THIGH, MIDARM; columns the four dimensions.
SYSTAT_PROPORTIONS = np.array([
    [0.000002, 0.000372, 0.000599, 0.999027],
    [0.000003, 0.001319, 0.000219, 0.998459],
    [0.000001, 0.000033, 0.000326, 0.999641],
    [0.000010, 0.001389, 0.006934, 0.991668]])


def _body_fat() -> pd.DataFrame:
    return pd.DataFrame(BODY_FAT, columns=["triceps", "thigh", "midarm", "body_fat"])


# --- Belsley against the textbook example -----------------------------------------------------

def test_belsley_reproduces_the_published_body_fat_diagnostics():
    b = belsley_of(_body_fat(), ["triceps", "thigh", "midarm"])
    assert b.names == ("intercept", "triceps", "thigh", "midarm")
    # every published number has 6 decimals: half a unit in the last place, 5e-7, absolute
    np.testing.assert_allclose(b.singular_values ** 2, [3.967957, 0.020523, 0.011512,
                                                        0.000009], rtol=0, atol=5e-7)
    np.testing.assert_allclose(b.condition_indices, [1.0, 13.904816, 18.565705, 677.372065],
                               rtol=0, atol=5e-7)
    np.testing.assert_allclose(b.proportions.to_numpy().T, SYSTAT_PROPORTIONS, rtol=0,
                               atol=5e-7)
    np.testing.assert_allclose(b.proportions.sum(axis=0), 1.0)
    deps = b.near_dependencies()
    assert [d["dimension"] for d in deps] == [4]
    assert deps[0]["involved"] == ["intercept", "triceps", "thigh", "midarm"]
    assert b.condition_number == pytest.approx(677.372065, abs=5e-7)


def test_ols_reproduces_the_published_body_fat_fit_and_vifs():
    df = _body_fat()
    fit = ols_fit(df, "body_fat", ["triceps", "thigh", "midarm"])
    coefs = [r["coef"] for r in fit.rows]
    # half a unit in the last published place: b0 and R^2 to 6 decimals (Nielsen), the slopes
    # to 3 (Kutner et al.)
    assert coefs[0] == pytest.approx(117.084695, abs=5e-7)
    np.testing.assert_allclose(coefs[1:], [4.334, -2.857, -2.186], rtol=0, atol=5e-4)
    assert fit.r2 == pytest.approx(0.801359, abs=5e-7) and fit.n == 20
    assert {k for k in fit.rows[0]} == {"outcome", "predictor", "coef", "std_err", "p_value",
                                        "r2", "n"}
    # VIF_j = 1 / (1 - R^2 of X_j on the other predictors), Kutner et al. section 10.5
    for x, vif in (("triceps", 708.84), ("thigh", 564.34), ("midarm", 104.61)):
        others = [c for c in ("triceps", "thigh", "midarm") if c != x]
        # published to 2 decimals: half a unit, 0.005
        assert 1.0 / (1.0 - ols_fit(df, x, others).r2) == pytest.approx(vif, abs=0.005)


def test_belsley_on_orthogonal_and_exactly_dependent_designs():
    rng = np.random.default_rng(0)
    q, _ = np.linalg.qr(rng.normal(size=(30, 3)))
    b = belsley(q, ["a", "b", "c"])
    np.testing.assert_allclose(b.condition_indices, 1.0, atol=1e-12)   # rounding only
    assert not b.near_dependencies()
    x = rng.normal(size=(30, 2))
    exact = np.column_stack([x, x.sum(axis=1)])   # like 1st + 2nd = total trunk stiffness
    d = belsley(exact, ["first", "second", "total"], add_intercept=True)
    # exactly dependent: infinite but for rounding (~1e16); BKW's "degrading" starts at 30
    assert d.condition_number > 1e10
    assert set(d.near_dependencies()[-1]["involved"]) >= {"first", "second", "total"}
    with pytest.raises(ValueError, match="columns"):
        belsley(exact, ["only", "two"])


# --- OLS and mixed models on data of known structure -------------------------------------------

def _design(n_subjects: int, rng) -> pd.DataFrame:
    """Seed 003's layout: nine tasks per subject, sex between subjects, load height and
    external moment within."""
    rows = []
    for i in range(n_subjects):
        sex = "F" if i % 2 == 0 else "M"
        for t in SEED_TASKS:
            height = 0.0 if t.startswith("l5s1") else 0.41
            load = float(t[-2:])
            lever = 0.55 if t.startswith("extended") else 0.2
            rows.append({"participant_id": f"s{i:03d}", "sex": sex, "task": t,
                         "load_height_m": height + 0.01 * rng.normal(),
                         "external_moment_nm": load / 100 * 70 * 9.81 * lever})
    df = pd.DataFrame(rows)
    df["sex_code"] = df["sex"].map({"F": 1.0, "M": 2.0})
    return df


TRUE = {"intercept": 300.0, "sex_code": 40.0, "load_height_m": -250.0,
        "external_moment_nm": -2.0}


def _simulate(df, rng, *, sd_subject: float, sd_resid: float) -> np.ndarray:
    u = {s: rng.normal(0.0, sd_subject) for s in df["participant_id"].unique()}
    return (TRUE["intercept"] + sum(TRUE[p] * df[p] for p in TASK_PREDICTORS)
            + df["participant_id"].map(u) + rng.normal(0.0, sd_resid, len(df))).to_numpy()


def test_ols_recovers_coefficients_and_its_standard_errors_match_the_spread():
    rng = np.random.default_rng(11)
    df = _design(10, rng)
    est, ses, cover = [], [], []
    for _ in range(300):
        df["y"] = _simulate(df, rng, sd_subject=0.0, sd_resid=30.0)
        fit = ols_fit(df, "y", TASK_PREDICTORS)
        b = np.array([r["coef"] for r in fit.rows])
        se = np.array([r["std_err"] for r in fit.rows])
        truth = np.array([TRUE[r["predictor"]] for r in fit.rows])
        est.append(b)
        ses.append(se)
        cover.append(np.abs(b - truth) <= sps.t.ppf(0.975, fit.n - 4) * se)
    est, ses = np.array(est), np.array(ses)
    truth = np.array([TRUE[k] for k in ("intercept", *TASK_PREDICTORS)])
    spread = est.std(axis=0, ddof=1)
    # unbiased: the mean of 300 estimates within 4 of its standard errors of the truth
    assert np.all(np.abs(est.mean(axis=0) - truth) < 4 * spread / math.sqrt(len(est)))
    # an SD from 300 replications has a relative SE of 1/sqrt(2 x 299) = 0.041: 0.15 is 3.7 SE
    np.testing.assert_allclose(ses.mean(axis=0), spread, rtol=0.15)
    # coverage of 300 intervals: binomial SE sqrt(0.95 x 0.05 / 300) = 0.0126; 0.04 is 3.2 SE
    assert np.all(np.abs(np.mean(cover, axis=0) - 0.95) < 0.04)


def test_mixed_model_recovers_fixed_effects_and_the_subject_variance():
    rng = np.random.default_rng(5)
    df = _design(200, rng)
    df["y"] = _simulate(df, rng, sd_subject=40.0, sd_resid=20.0)   # ICC 0.8
    fit = mixed_fit(df, "y", TASK_PREDICTORS)
    for r in fit.rows:   # a 4-SE band: probability 0.99994 per coefficient
        assert abs(r["coef"] - TRUE[r["predictor"]]) < 4 * r["std_err"], r
    e = fit.extra
    assert e["converged"] and e["n_groups"] == 200
    # about 3 standard errors each: the subject variance's SE is (1600 + 400/9) sqrt(2/199)
    # = 165 (10 %), the residual variance's 400 sqrt(2/1596) = 14 (3.5 %), the ICC's (delta
    # method) 0.017
    assert e["group_var"] == pytest.approx(1600.0, rel=0.3)
    assert e["resid_var"] == pytest.approx(400.0, rel=0.1)
    assert e["icc"] == pytest.approx(0.8, abs=0.05)
    # sex is between subjects: OLS, blind to the subjects, understates its standard error by
    # about the square root of the design effect, sqrt(1 + (9 - 1) x 0.8) = 2.7
    ols = ols_fit(df, "y", TASK_PREDICTORS)
    assert fit.coef("sex_code")["std_err"] > 2 * ols.coef("sex_code")["std_err"]
    assert fit.extra["r2_conditional"] > fit.r2


def test_reml_start_is_the_statsmodels_optimum():
    rng = np.random.default_rng(8)
    df = _design(30, rng)
    y = _simulate(df, rng, sd_subject=25.0, sd_resid=20.0)
    X = np.column_stack([np.ones(len(df))] + [df[p].to_numpy() for p in TASK_PREDICTORS])
    codes = pd.factorize(df["participant_id"], sort=True)[0]
    gamma = reml_variance_ratio(y, X, codes)
    ref = MixedLM(y, X, groups=codes).fit(reml=True)   # statsmodels' own start and optimiser
    assert ref.converged
    # statsmodels stops within its optimiser's gradient tolerance of the optimum
    assert gamma == pytest.approx(float(np.asarray(ref.cov_re).ravel()[0]) / ref.scale,
                                  rel=1e-4)


@pytest.mark.filterwarnings("ignore::statsmodels.tools.sm_exceptions.ConvergenceWarning")
def test_mixed_model_with_no_subject_effect_reports_the_boundary():
    rng = np.random.default_rng(2)
    df = _design(30, rng)
    y = _simulate(df, rng, sd_subject=0.0, sd_resid=20.0)
    fixed = TRUE["intercept"] + sum(TRUE[p] * df[p] for p in TASK_PREDICTORS)
    resid = pd.Series(y - fixed, index=df.index)
    # residuals centred within each subject: the subjects' means carry no variance beyond
    # the fixed effects, so the REML subject variance is 0 by design (the boundary)
    df["y"] = fixed + resid - resid.groupby(df["participant_id"]).transform("mean")
    fit = mixed_fit(df, "y", TASK_PREDICTORS)
    X = np.column_stack([np.ones(len(df))] + [df[p].to_numpy() for p in TASK_PREDICTORS])
    ref = MixedLM(df["y"].to_numpy(), X, groups=df["participant_id"].to_numpy()).fit(reml=True)
    assert fit.extra["icc"] < 1e-4 and "at the boundary" in fit.note
    # never a worse REML fit than statsmodels' default (1e-6: the optimisers' precision)
    assert fit.extra["llf"] >= ref.llf - 1e-6


def test_too_few_subjects_for_a_random_intercept():
    rng = np.random.default_rng(1)
    df = _design(2, rng)
    df["y"] = _simulate(df, rng, sd_subject=10.0, sd_resid=10.0)
    fit = mixed_fit(df, "y", TASK_PREDICTORS)
    assert "not estimable" in fit.note and math.isnan(fit.rows[1]["coef"])


def test_a_constant_predictor_is_dropped_and_named():
    rng = np.random.default_rng(3)
    df = _design(6, rng)
    df = df[df["sex"] == "F"].copy()
    df["y"] = _simulate(df, rng, sd_subject=0.0, sd_resid=10.0)
    fit = ols_fit(df, "y", TASK_PREDICTORS)
    assert "sex_code" in fit.dropped and fit.coef("sex_code") is None
    assert [r["predictor"] for r in fit.rows] == ["intercept", "load_height_m",
                                                  "external_moment_nm"]


# --- derived parameters -------------------------------------------------------------------------

def _cohort_rows(n=4):
    rng = np.random.default_rng(4)
    rows = []
    for i in range(n):
        for t in SEED_TASKS:
            nemg = {e: float(rng.uniform(0.02, 0.6)) for e in
                    ("longissimus_t11", "longissimus_l1", "iliocostalis", "multifidus",
                     "external_oblique", "internal_oblique", "rectus_abdominis")}
            rows.append({"participant_id": f"sub-{i:02d}", "sex": "FM"[i % 2], "task": t,
                         "load_height_m": 0.4, "external_moment_nm": 10.0,
                         "trunk_stiffness_first": 60.0, "trunk_stiffness_second": 2.0,
                         "trunk_stiffness_total": 62.0, "feasible": True,
                         **{f"nemg_{e}": v for e, v in nemg.items()},
                         **{k: v + 0.01 for k, v in emg_measures(nemg).items()}})
    return pd.DataFrame(rows)


def test_derived_parameters_recompute_eq5_6_and_code_sex_as_the_paper():
    raw = _cohort_rows()
    df = derived_parameters(raw)
    assert df.attrs["emg_recompute_max_abs_diff"] == pytest.approx(0.01)  # the table's +0.01
    back = raw[["nemg_longissimus_t11", "nemg_longissimus_l1", "nemg_iliocostalis",
                "nemg_multifidus"]].sum(axis=1)
    abd = raw[["nemg_external_oblique", "nemg_internal_oblique",
               "nemg_rectus_abdominis"]].sum(axis=1)
    np.testing.assert_allclose(df["emg_back_sum"], back)
    np.testing.assert_allclose(df["emg_coactivity"], abd / (abd + back))
    assert dict(zip(df["sex"].astype(str), df["sex_code"], strict=True)) == {"F": 1.0,
                                                                             "M": 2.0}
    assert list(df["sex"].cat.categories) == ["F", "M"]
    assert df.attrs["stiffness_sum_max_abs_diff"] == 0.0
    with pytest.raises(ValueError, match="not one of F, M"):
        derived_parameters(raw.assign(sex="X"))
    with pytest.raises(ValueError, match="lacks column"):
        derived_parameters(raw.drop(columns=["task"]))


def test_sex_as_number_and_as_factor_give_the_same_slope():
    rng = np.random.default_rng(9)
    df = _design(20, rng)
    df["y"] = _simulate(df, rng, sd_subject=5.0, sd_resid=10.0)
    df["male"] = (df["sex"] == "M").astype(float)
    a = ols_fit(df, "y", TASK_PREDICTORS).coef("sex_code")
    b = ols_fit(df, "y", ("male", "load_height_m", "external_moment_nm")).coef("male")
    # the same fit reparametrised (male = sex_code - 1): equal but for rounding
    assert a["coef"] == pytest.approx(b["coef"]) and a["p_value"] == pytest.approx(b["p_value"])


def test_analysis_rows_keep_the_nine_tasks_of_feasible_equilibria():
    df = derived_parameters(_cohort_rows(2))
    df.loc[0, "feasible"] = False
    df.loc[1, "task"] = "stand"
    used, left = analysis_rows(df)
    assert len(used) == len(df) - 2
    assert list(left["reason"]) == ["infeasible equilibrium",
                                    "not one of the nine seed 003 tasks"]


def test_coefficient_units():
    assert coef_unit("sm_hand_n", "load_height_m") == "N per m"
    assert coef_unit("force_coactivity", "external_moment_nm") == "1/N m"
    assert coef_unit("sm_t1_n", "sex_code") == "N"
    assert coef_unit("sm_t1_n", "intercept") == "N"


# --- correlations -----------------------------------------------------------------------------

@settings(max_examples=60, deadline=None)
@given(n=st.integers(3, 80), rho=st.floats(-0.99, 0.99), seed=st.integers(0, 10_000))
def test_correlation_p_values_match_scipy(n, rho, seed):
    rng = np.random.default_rng(seed)
    x = rng.normal(size=n)
    y = rho * x + math.sqrt(1 - rho * rho) * rng.normal(size=n)
    r, p, count = correlation_matrix(pd.DataFrame({"x": x, "y": y}), ["x", "y"])
    ref = sps.pearsonr(x, y)
    assert r.loc["x", "y"] == pytest.approx(ref.statistic, abs=1e-12)
    # scipy's p from the beta distribution, ours from Student's t: the same number through
    # other special functions, rounding only (abs for a p that underflows)
    assert p.loc["x", "y"] == pytest.approx(ref.pvalue, rel=1e-7, abs=1e-300)
    assert count.loc["x", "y"] == n and p.loc["y", "x"] == p.loc["x", "y"]


def test_correlation_matrix_is_pairwise_complete():
    rng = np.random.default_rng(6)
    df = pd.DataFrame(rng.normal(size=(40, 3)), columns=["a", "b", "c"])
    df.loc[:9, "a"] = np.nan
    df.loc[30:, "c"] = np.nan
    df["const"] = 1.0
    r, p, n = correlation_matrix(df, ["a", "b", "c", "const"])
    both = df[["a", "c"]].dropna()
    ref = sps.pearsonr(both["a"], both["c"])
    assert n.loc["a", "c"] == len(both) == 20
    assert r.loc["a", "c"] == pytest.approx(ref.statistic)
    assert p.loc["a", "c"] == pytest.approx(ref.pvalue)
    assert math.isnan(r.loc["a", "const"]) and math.isnan(p.loc["b", "const"])
    assert pearson_p(1.0, 10) == 0.0 and math.isnan(pearson_p(0.5, 2))


def test_cluster_bootstrap_is_deterministic_and_resamples_subjects():
    rng = np.random.default_rng(7)
    df = _design(40, rng)
    u = {s: rng.normal() for s in df["participant_id"].unique()}
    df["x"] = df["participant_id"].map(u) + 0.3 * rng.normal(size=len(df))
    df["y"] = df["participant_id"].map(u) + 0.3 * rng.normal(size=len(df))
    a = cluster_bootstrap_r(df, "x", "y")
    assert a == cluster_bootstrap_r(df, "x", "y")
    assert a["r"] == pytest.approx(np.corrcoef(df["x"], df["y"])[0, 1])
    assert a["r_lo"] < a["r"] < a["r_hi"] and a["n_groups"] == 40
    assert a["r2_lo"] <= a["r"] ** 2 <= a["r2_hi"]
    # rows are not independent: the subject-level interval is wider than the one that treats
    # the 360 rows as independent (Fisher z), by about the square root of the design effect,
    # sqrt(1 + (9 - 1) x 0.92) = 2.9 (ICC of x and y: 1 / 1.09); 1.5 is half that
    half = 1.96 / math.sqrt(len(df) - 3)
    fisher = np.tanh(np.arctanh(a["r"]) + np.array([-half, half]))
    assert a["r_hi"] - a["r_lo"] > 1.5 * (fisher[1] - fisher[0])
    few = cluster_bootstrap_r(df[df["participant_id"].isin(["s000", "s001"])], "x", "y")
    assert math.isnan(few["r_lo"])


# --- seed 003's r > 0.8 rule ------------------------------------------------------------------

def test_the_r_08_rule_keeps_the_better_of_each_correlated_pair():
    # y = 2a + 2c + e; b and d are a and -c with extra noise (SD 0.5): r(a, b) = 1/sqrt(1.25)
    # = 0.89 and r(c, d) = -0.89 (|r| counts), both above 0.8. By design R^2 alone is
    # 4/9 = 0.44 for a and c, 4/(9 x 1.25) = 0.36 for b and d, so the rule keeps a and c.
    rng = np.random.default_rng(10)
    n = 300
    a, c = rng.normal(size=n), rng.normal(size=n)
    b = a + 0.5 * rng.normal(size=n)
    d = -c + 0.5 * rng.normal(size=n)
    y = 2 * a + 2 * c + rng.normal(size=n)
    df = pd.DataFrame({"y": y, "a": a, "b": b, "c": c, "d": d})
    r2 = {k: np.corrcoef(y, df[k])[0, 1] ** 2 for k in "abcd"}
    # the sample keeps the design's order within each pair: 0.089 apart in expectation with
    # a sampling SD of 0.025 at n = 300 (4000 simulated samples), so the wrong order has a
    # chance of about 3e-4; checked here, so the expectation below is the design's
    assert r2["a"] > r2["b"] and r2["c"] > r2["d"]
    sel = select_predictors(df, "y", ["b", "a", "d", "c"])
    assert sel.kept == ("a", "c")                # in the input order
    t = sel.table.set_index("predictor")
    assert (t.loc["b", "dropped_for"], t.loc["d", "dropped_for"]) == ("a", "c")
    assert not t.loc["b", "kept"] and not t.loc["d", "kept"]
    assert t.loc["d", "r_with_kept"] == pytest.approx(np.corrcoef(c, d)[0, 1], rel=1e-12)
    for k in "abcd":   # the table's R^2 alone, against numpy's r^2 (rounding only)
        assert t.loc[k, "r2_alone"] == pytest.approx(r2[k], rel=1e-12)


def test_the_r_08_rule_on_a_chain_keeps_the_ends():
    # B correlates 0.71 with A and with C, A and C do not correlate; y depends most on A
    rng = np.random.default_rng(12)
    n = 2000
    z1, z2 = rng.normal(size=n), rng.normal(size=n)
    df = pd.DataFrame({"A": z1, "B": z1 + z2, "C": z2})
    df["y"] = 3 * df["A"] + 0.5 * df["B"] + 0.2 * df["C"] + rng.normal(size=n)
    assert select_predictors(df, "y", ["A", "B", "C"]).kept == ("A", "B", "C")  # all < 0.8
    sel = select_predictors(df, "y", ["A", "B", "C"], threshold=0.6)
    # B goes for A; C stays, though it correlates with B: B is no longer kept
    assert sel.kept == ("A", "C")
    assert sel.table.set_index("predictor").loc["B", "dropped_for"] == "A"


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10_000), k=st.integers(2, 6))
def test_the_r_08_rule_invariants(seed, k):
    rng = np.random.default_rng(seed)
    n = 60
    base = rng.normal(size=(n, 2))
    X = base @ rng.normal(size=(2, k)) + rng.uniform(0.05, 1.0, size=k) * rng.normal(size=(n, k))
    names = [f"x{i}" for i in range(k)]
    df = pd.DataFrame(X, columns=names)
    df["y"] = X @ rng.normal(size=k) + rng.normal(size=n)
    sel = select_predictors(df, "y", names)
    r, _, _ = correlation_matrix(df, names)
    t = sel.table.set_index("predictor")
    kept = list(sel.kept)
    assert kept
    for i, a in enumerate(kept):
        for b in kept[i + 1:]:
            assert abs(np.corrcoef(df[a], df[b])[0, 1]) <= 0.8
    r2 = {p: np.corrcoef(df["y"], df[p])[0, 1] ** 2 for p in names}   # computed here
    for p in names:
        if p not in kept:
            partner = t.loc[p, "dropped_for"]
            assert partner in kept and abs(np.corrcoef(df[p], df[partner])[0, 1]) > 0.8
            assert r2[partner] >= r2[p]
