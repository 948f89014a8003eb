"""pipeline/stats: the cases the mutation run found untested (scripts/mutation.py).

Figures are checked for what they show, read back from the matplotlib objects: every bar,
point, error bar and fitted line against group means, SDs and least-squares fits computed
here with pandas and numpy; labels against the variable table. Layout constants (sizes,
widths, spacing) are not restated. The regression helpers are checked on hand-sized cases.
"""

from __future__ import annotations

import base64
import math

import numpy as np
import pandas as pd
import pytest

from pipeline.stats import figures as F
from pipeline.stats.regression import (
    MARGINS,
    VARIABLES,
    analysis_rows,
    belsley,
    belsley_of,
    cluster_bootstrap_r,
    coef_unit,
    correlation_matrix,
    derived_parameters,
    label,
    mixed_fit,
    ols_fit,
    pearson_p,
    reml_variance_ratio,
    select_predictors,
    unit,
)
from pipeline.vocabulary import SEED_TASKS, parse_task

COLUMNS = sorted(set(F.FIG2_VARIABLES) | set(F.FIG4_PARAMETERS) | set(MARGINS))


def _cohort(sexes="FFFMM", seed=0) -> pd.DataFrame:
    rng = np.random.default_rng(seed)
    rows = []
    for s, sex in enumerate(sexes):
        for t in SEED_TASKS:
            rows.append({"participant_id": f"s{s}", "sex": sex, "task": t,
                         **{v: float(rng.normal(10.0, 3.0)) for v in COLUMNS}})
    return pd.DataFrame(rows)


def _means(df, v, sex):
    g = df[df["sex"] == sex].groupby("task")[v]
    return g.mean().reindex(SEED_TASKS), g.std(ddof=1).reindex(SEED_TASKS)


# ------------------------------------------------------------------ task means


def test_task_means_by_hand():
    df = pd.DataFrame({
        "task": ["shoulder10"] * 3 + ["l5s100"] * 2,
        "sex": ["F", "F", "M", "F", "M"],
        "sm_hand_n": [1.0, 3.0, 7.0, "x", 2.0],     # a text value counts as missing
    })
    t = F.task_means(df, variables=("sm_hand_n", "sm_t1_n"))  # sm_t1_n: not a column
    assert list(t.columns) == ["task", "posture", "load_pct", "sex", "variable", "mean",
                               "sd", "n"]
    # the seed's task order (l5s100 before shoulder10); F of l5s100 has no value: left out
    assert t[["task", "sex"]].values.tolist() == [["l5s100", "M"], ["shoulder10", "F"],
                                                  ["shoulder10", "M"]]
    row = t.iloc[1]
    assert (row["posture"], row["load_pct"], row["variable"]) == ("shoulder", 10.0, "sm_hand_n")
    # mean 2, sample SD sqrt(((1 - 2)^2 + (3 - 2)^2) / 1) = sqrt(2), n 2
    assert (row["mean"], row["sd"], row["n"]) == (2.0, pytest.approx(math.sqrt(2.0)), 2)
    assert (t.iloc[2]["mean"], t.iloc[2]["sd"], t.iloc[2]["n"]) == (7.0, 0.0, 1)  # one value
    assert F.task_means(df.iloc[:0], variables=("sm_hand_n",)).empty


def test_axis_labels_carry_the_unit_or_a_dash():
    assert F.axis_label("sm_hand_n") == "hand-load stability margin (N)"
    assert F.axis_label("emg_coactivity") == "EMG coactivity (–)"  # dimensionless
    assert label("nonsense") == "nonsense" and unit("nonsense") == ""
    assert coef_unit("emg_coactivity", "sm_t1_n") == "1/N"


# ------------------------------------------------------------------ Fig. 2


def _bars(ax):
    return [c for c in ax.containers if type(c).__name__ == "BarContainer"]


def _errorbars(ax):
    return [c for c in ax.containers if type(c).__name__ == "ErrorbarContainer"]


def test_fig2_bars_are_the_means_and_sds_by_task_and_sex():
    df = _cohort()
    fig = F.fig_task_means(df)
    for k, v in enumerate(F.FIG2_VARIABLES):
        ax = fig.axes[k]
        bars, errs = _bars(ax), _errorbars(ax)
        assert len(bars) == len(errs) == 2  # females, then males
        for sex, b, e in zip("FM", bars, errs, strict=True):
            mean, sd = _means(df, v, sex)
            assert [p.get_height() for p in b.patches] == pytest.approx(mean.to_numpy())
            assert b.get_label() == {"F": "female", "M": "male"}[sex]
            assert {p.get_facecolor()[:3] for p in b.patches} == {
                tuple(int(F.COLORS[sex][i:i + 2], 16) / 255 for i in (1, 3, 5))}
            segs = e.lines[2][0].get_segments()
            assert [s[0][1] for s in segs] == pytest.approx((mean - sd).to_numpy())
            assert [s[1][1] for s in segs] == pytest.approx((mean + sd).to_numpy())
        xf = np.array([p.get_x() + p.get_width() / 2 for p in bars[0].patches])
        xm = np.array([p.get_x() + p.get_width() / 2 for p in bars[1].patches])
        assert np.all(xf < xm) and np.all(np.diff(xf) > 0)   # F left of M, tasks in order
        gaps = np.diff(xf)
        # three groups of three loads: the two gaps between groups are the widest
        assert set(np.argsort(gaps)[-2:]) == {2, 5}
        centres = (xf + xm) / 2
        assert [t.get_position()[0] for t in ax.get_xticklabels()] == pytest.approx(centres)
        assert [t.get_text() for t in ax.get_xticklabels()] == [
            f"{parse_task(t)[1]:g}" for t in SEED_TASKS]
        assert ax.get_ylabel() == F.axis_label(v)
        assert ax.get_title(loc="left") == f"({'abcde'[k]}) {label(v)}"
        sec = [c for c in ax.get_children() if type(c).__name__ == "SecondaryAxis"][0]
        assert [t.get_text() for t in sec.get_xticklabels()] == ["L5-S1", "shoulder",
                                                                 "extended"]
        ticks = [t.get_position()[0] for t in sec.get_xticklabels()]
        for g in range(3):  # each group's label sits within its three bars
            assert xf[3 * g] <= ticks[g] <= xm[3 * g + 2]
        assert sec.get_xlabel() == "hand load (% BW) by load position"
    legend = fig.axes[5]
    assert not legend.axison
    assert [t.get_text() for t in legend.get_legend().get_texts()] == ["female", "male"]
    assert "Mean ± SD" in legend.texts[0].get_text()


def test_fig2_with_one_sex_has_one_bar_per_task():
    fig = F.fig_task_means(_cohort("MM"))
    bars = _bars(fig.axes[0])
    assert len(bars) == 1 and len(bars[0].patches) == len(SEED_TASKS)
    assert bars[0].get_label() == "male"
    assert [t.get_text() for t in fig.axes[5].get_legend().get_texts()] == ["male"]


# ------------------------------------------------------------------ Fig. 3


def test_fig3_lines_are_the_means_against_the_load():
    df = _cohort()
    fig = F.fig_load_means(df)
    for k, v in enumerate(F.FIG2_VARIABLES):
        ax = fig.axes[k]
        errs = _errorbars(ax)
        assert len(errs) == 6  # three load positions x two sexes
        styles = set()
        for e, (p, sex) in zip(errs, [(p, s) for p in F.POSTURES for s in "FM"], strict=True):
            line = e.lines[0]
            tasks = [t for t in SEED_TASKS if parse_task(t)[0] == p]
            mean, sd = _means(df, v, sex)
            x = np.asarray(line.get_xdata(), float)
            assert np.asarray(line.get_ydata(), float) == pytest.approx(
                mean[tasks].to_numpy())
            # the loads 0, 5, 10 % offset sideways by less than 1 % (readability)
            assert np.abs(x - np.array([0.0, 5.0, 10.0])).max() < 1.0
            assert np.diff(x) == pytest.approx([5.0, 5.0])
            segs = e.lines[2][0].get_segments()
            assert [s[1][1] - s[0][1] for s in segs] == pytest.approx(2 * sd[tasks].to_numpy())
            assert line.get_color() == F.COLORS[sex]
            styles.add((p, line.get_marker(), line.get_linestyle()))
        # each load position its own marker and line style
        assert len({m for _, m, _ in styles}) == 3 and len({s for _, _, s in styles}) == 3
        xs = [round(float(e.lines[0].get_xdata()[0]), 9) for e in errs]
        assert len(set(xs)) == 6  # no two lines on top of each other
        assert [t for t in ax.get_xticks()] == [0, 5, 10]
        assert ax.get_xlabel() == "hand load (% body weight)"
        assert ax.get_ylabel() == F.axis_label(v)
        assert ax.get_title(loc="left") == f"({'abcde'[k]}) {label(v)}"
    texts = [t.get_text() for t in fig.axes[5].get_legend().get_texts()]
    assert texts == ["female", "male", "load at L5-S1 height", "load at shoulder height",
                     "load arms extended"]
    assert "offset" in fig.axes[5].texts[0].get_text()


# ------------------------------------------------------------------ Fig. 4


def test_fig4_points_lines_and_r2_are_the_data_and_its_least_squares_fit():
    df = _cohort()
    df.loc[3, "sm_t1_n"] = np.nan  # a missing value drops that point from its panels only
    fig = F.fig_margins_vs_parameters(df)
    axes = np.array(fig.axes).reshape(2, 4)
    for i, m in enumerate(MARGINS):
        for j, x in enumerate(F.FIG4_PARAMETERS):
            ax = axes[i, j]
            data = df[[x, m, "sex"]].dropna()
            for coll, sex in zip(ax.collections, "FM", strict=True):
                pts = data[data["sex"] == sex][[x, m]].to_numpy()
                assert np.asarray(coll.get_offsets()) == pytest.approx(pts)
            xv, yv = data[x].to_numpy(), data[m].to_numpy()
            design = np.column_stack([np.ones_like(xv), xv])
            (a, b), *_ = np.linalg.lstsq(design, yv, rcond=None)
            line = ax.lines[0].get_xydata()
            assert line[:, 0] == pytest.approx([xv.min(), xv.max()])
            assert line[:, 1] == pytest.approx(a + b * line[:, 0])
            r2 = 1 - np.sum((yv - design @ [a, b]) ** 2) / np.sum((yv - yv.mean()) ** 2)
            assert [t.get_text() for t in ax.texts] == [f"R² = {r2:.2f}\nn = {len(xv)}"]
            assert ax.get_xlabel() == F.axis_label(x)
            assert ax.get_ylabel() == (F.axis_label(m) if j == 0 else "")
            assert ax.get_title(loc="left") == (f"({'abcd'[j]}) {label(x)}" if i == 0 else "")
    assert [t.get_text() for t in fig.legends[0].get_texts()] == ["female", "male", "OLS fit"]


def test_fig4_draws_no_line_through_fewer_than_three_points_or_a_constant():
    df = _cohort("FM").iloc[:2].copy()  # two rows
    fig = F.fig_margins_vs_parameters(df)
    assert all(not ax.lines and not ax.texts for ax in fig.axes)
    df = _cohort("FM")
    df["force_coactivity"] = 0.3
    fig = F.fig_margins_vs_parameters(df)
    assert not fig.axes[0].lines and fig.axes[1].lines



def test_fig4_with_one_sex_plots_and_names_that_sex_only():
    df = _cohort("FF")
    fig = F.fig_margins_vs_parameters(df)
    for ax in fig.axes:
        assert len(ax.collections) == 1 and len(ax.collections[0].get_offsets()) == 18
    assert [t.get_text() for t in fig.legends[0].get_texts()] == ["female", "OLS fit"]

# ------------------------------------------------------------------ SVG


def _small_figure(df):
    from matplotlib.figure import Figure
    fig = Figure(figsize=(2.0, 1.5))
    ax = fig.subplots()
    ax.plot(df["x"], df["y"])
    ax.set_title("a title")
    return fig


def test_svg_has_no_doctype_no_metadata_and_is_reproducible():
    df = pd.DataFrame({"x": [0.0, 1.0, 2.0], "y": [1.0, 0.0, 2.0]})
    svg = F.render(_small_figure, df)
    assert svg.startswith("<?xml") and "<svg" in svg and svg.rstrip().endswith("</svg>")
    assert "<!DOCTYPE" not in svg and "<metadata>" not in svg and "dc:date" not in svg
    assert F.render(_small_figure, df) == svg  # byte-identical (fixed hash salt, no date)
    assert "<text" not in svg  # text drawn as paths: no font needed to view it
    assert F.to_svg(_small_figure(df)).count("<svg") == 1
    uri = F.data_uri(svg)
    assert uri.startswith("data:image/svg+xml;base64,")
    assert base64.b64decode(uri.split(",", 1)[1]).decode("utf-8") == svg


# ------------------------------------------------------------------ regression helpers


def test_derived_parameters_marks_rows_with_a_missing_nemg():
    electrodes = ("longissimus_t11", "longissimus_l1", "iliocostalis", "multifidus",
                  "external_oblique", "internal_oblique", "rectus_abdominis")
    base = {"participant_id": "s1", "sex": " f ", "task": "l5s100", "load_height_m": 0.3,
            "external_moment_nm": 5.0, **{f"nemg_{e}": 0.1 for e in electrodes}}
    df = pd.DataFrame([base, {**base, "nemg_multifidus": np.nan}])
    out = derived_parameters(df)
    assert list(out["sex"].astype(str)) == ["F", "F"]  # stripped, upper case
    # back sum 0.4, abdominal sum 0.3, coactivity 0.3 / 0.7 (Eq. 5-6 by hand)
    assert out.loc[0, ["emg_back_sum", "emg_abd_sum", "emg_coactivity"]].tolist() == \
        pytest.approx([0.4, 0.3, 0.3 / 0.7])
    assert out.loc[1, ["emg_back_sum", "emg_abd_sum", "emg_coactivity"]].isna().all()
    assert out.attrs["emg_recompute_max_abs_diff"] == 0.0   # no columns of its own
    assert "stiffness_sum_max_abs_diff" not in out.attrs


_ELECTRODES = ("longissimus_t11", "longissimus_l1", "iliocostalis", "multifidus",
               "external_oblique", "internal_oblique", "rectus_abdominis")
_EQ56 = ["emg_back_sum", "emg_abd_sum", "emg_coactivity"]


def test_derived_parameters_text_nemg_own_columns_and_the_sex_factor():
    base = {"participant_id": "s1", "sex": "M", "task": "l5s100", "load_height_m": 0.3,
            "external_moment_nm": 5.0, **{f"nemg_{e}": 0.1 for e in _ELECTRODES},
            "emg_back_sum": 0.4, "emg_abd_sum": 0.3, "emg_coactivity": 0.3 / 0.7}
    # a text nEMG entry (a lab's "n/a") counts as missing: that row's Eq. 5-6 measures are
    # NaN, its own columns are replaced, and the other row still matches its own columns
    df = pd.DataFrame([base, {**base, "sex": "F", "nemg_rectus_abdominis": "n/a"}])
    out = derived_parameters(df)
    assert out.loc[0, _EQ56].tolist() == pytest.approx([0.4, 0.3, 0.3 / 0.7])
    assert out.loc[1, _EQ56].isna().all()
    assert out.attrs["emg_recompute_max_abs_diff"] == pytest.approx(0.0, abs=1e-15)
    # sex is the ordered factor F < M (the docstring's contract)
    assert out["sex"].cat.ordered and list(out["sex"].cat.categories) == ["F", "M"]
    assert out["sex"].min() == "F" and out["sex_code"].tolist() == [2.0, 1.0]
    # no row with a usable nEMG: the measures are float NaN columns (not None)
    none = derived_parameters(df.assign(nemg_multifidus="n/a"))
    for col in _EQ56:
        assert none[col].dtype == np.float64 and none[col].isna().all()
    assert none.attrs["emg_recompute_max_abs_diff"] == 0.0  # NaN differences count as 0


def test_derived_parameters_stiffness_sum_check():
    base = {"participant_id": "s1", "sex": "F", "task": "l5s100", "load_height_m": 0.3,
            "external_moment_nm": 5.0}
    st = {"trunk_stiffness_first": [10.0, 20.0], "trunk_stiffness_second": [1.0, 2.0],
          "trunk_stiffness_total": [11.5, 22.0]}
    out = derived_parameters(pd.DataFrame([base, base]).assign(**st))
    assert out.attrs["stiffness_sum_max_abs_diff"] == pytest.approx(0.5)  # |10 + 1 - 11.5|
    # no stiffness at all (every row NaN): no difference, 0
    nan = {k: [math.nan, math.nan] for k in st}
    out = derived_parameters(pd.DataFrame([base, base]).assign(**nan))
    assert out.attrs["stiffness_sum_max_abs_diff"] == 0.0


def test_analysis_rows_read_feasible_as_text_or_number():
    df = pd.DataFrame({"participant_id": ["a"] * 7, "task": ["l5s100"] * 7,
                       "feasible": ["True", " yes ", "1", "false", None, float("nan"), 1.0]})
    used, left = analysis_rows(df)
    assert list(used.index) == [0, 1, 2, 6]
    assert list(left["reason"]) == ["infeasible equilibrium"] * 3
    used, left = analysis_rows(df.drop(columns=["feasible"]))
    assert len(used) == 7 and left.empty


def test_ols_with_too_few_rows_and_its_adjusted_r2():
    df = pd.DataFrame({"y": [1.0, 2.0], "x": [0.0, 1.0]})
    fit = ols_fit(df, "y", ["x"])
    assert math.isnan(fit.r2) and fit.note == "n = 2: too few rows" and fit.n == 2
    assert [r["predictor"] for r in fit.rows] == ["intercept", "x"]
    assert all(math.isnan(r["coef"]) for r in fit.rows) and fit.model == "ols"
    # y = 1 + 2x + e on 5 points: R^2 and adjusted R^2 = 1 - (1 - R^2)(n - 1)/(n - 2)
    x = np.array([0.0, 1.0, 2.0, 3.0, 4.0])
    e = np.array([0.1, -0.2, 0.0, 0.2, -0.1])
    fit = ols_fit(pd.DataFrame({"y": 1 + 2 * x + e, "x": x}), "y", ["x"])
    r2 = 1 - np.sum((e - 0.0) ** 2) / np.sum((1 + 2 * x + e - np.mean(1 + 2 * x + e)) ** 2)
    # the residuals above are orthogonal to 1 and x, so they are the fit's residuals
    assert fit.r2 == pytest.approx(r2, rel=1e-12)
    assert fit.extra["adj_r2"] == pytest.approx(1 - (1 - r2) * 4 / 3, rel=1e-12)
    assert fit.coef("x")["coef"] == pytest.approx(2.0) and fit.coef("nothing") is None
    assert {r["n"] for r in fit.rows} == {5} and {r["outcome"] for r in fit.rows} == {"y"}


def test_a_fit_of_too_few_rows_has_the_columns_of_a_fit():
    x = np.array([0.0, 1.0, 2.0, 3.0])
    full = ols_fit(pd.DataFrame({"y": 1 + x * x, "x": x}), "y", ["x"])
    short = ols_fit(pd.DataFrame({"y": [1.0, 2.0], "x": [0.0, 1.0]}), "y", ["x"])
    assert [list(r) for r in short.rows] == [list(r) for r in full.rows]
    assert full.model == "ols" and short.model == "ols"
    for r in short.rows:
        assert r["outcome"] == "y" and r["n"] == 2
        assert all(math.isnan(r[k]) for k in ("coef", "std_err", "p_value", "r2"))


def test_mixed_fit_reports_its_components_and_nakagawa_r2():
    rng = np.random.default_rng(21)
    groups = np.repeat(np.arange(12), 9)
    x = rng.normal(size=groups.size)
    y = 2.0 + 1.5 * x + rng.normal(0, 1.0, 12)[groups] + rng.normal(0, 0.5, groups.size)
    df = pd.DataFrame({"y": y, "x": x, "participant_id": [f"s{g:02d}" for g in groups]})
    fit = mixed_fit(df, "y", ["x"])
    ex = fit.extra
    assert ex["n_groups"] == 12 and fit.n == 108 and fit.model == "mixed"
    fe = np.array([fit.coef("intercept")["coef"], fit.coef("x")["coef"]])
    var_f = np.var(fe[0] + fe[1] * x)
    total = var_f + ex["group_var"] + ex["resid_var"]
    assert ex["r2_marginal"] == pytest.approx(var_f / total) == fit.r2
    assert ex["r2_conditional"] == pytest.approx((var_f + ex["group_var"]) / total)
    assert ex["icc"] == pytest.approx(ex["group_var"] / (ex["group_var"] + ex["resid_var"]))
    assert ex["converged"] is True and fit.note == ""
    # the REML variance ratio it started from is the fitted one
    assert ex["gamma_start"] == pytest.approx(ex["group_var"] / ex["resid_var"], rel=1e-3)
    # simulated: subject SD 1, residual SD 0.5 (12 subjects: loose)
    assert 0.3 < ex["group_var"] < 3.0 and 0.15 < ex["resid_var"] < 0.4


def test_mixed_fit_without_rows_and_with_a_singular_design():
    df = pd.DataFrame({"y": [math.nan] * 4, "x": [1.0, 2.0, 3.0, 4.0],
                       "participant_id": list("abcd")})
    fit = mixed_fit(df, "y", ["x"])
    assert fit.model == "mixed" and fit.n == 0
    assert fit.note == "0 subject(s), n = 0: random intercept not estimable"
    # the same predictor twice: X'X is singular, the fit fails and says so (NaN rows)
    rng = np.random.default_rng(5)
    g = np.repeat(np.arange(6), 4)
    x = rng.normal(size=24)
    df = pd.DataFrame({"y": x + rng.normal(size=24), "x": x, "x2": x, "participant_id": g})
    fit = mixed_fit(df, "y", ["x", "x2"])
    assert fit.model == "mixed" and fit.note.startswith("MixedLM failed: ")
    assert [r["predictor"] for r in fit.rows] == ["intercept", "x", "x2"]
    assert fit.predictors == ("x", "x2") and fit.dropped == {} and fit.n == 24
    assert all(math.isnan(r["coef"]) for r in fit.rows)


def test_mixed_fit_keeps_first_lines_of_the_optimiser_warnings(monkeypatch):
    import warnings

    from pipeline.stats import regression

    class Noisy(regression.MixedLM):
        def fit(self, *args, **kwargs):
            warnings.warn("the fit may be on the boundary\nsecond line", RuntimeWarning,
                          stacklevel=2)
            warnings.warn("short message\nsecond line", RuntimeWarning, stacklevel=2)
            warnings.warn("L" * 200, RuntimeWarning, stacklevel=2)
            return super().fit(*args, **kwargs)

    monkeypatch.setattr(regression, "MixedLM", Noisy)
    rng = np.random.default_rng(21)
    g = np.repeat(np.arange(12), 9)
    x = rng.normal(size=g.size)
    df = pd.DataFrame({"y": 2.0 + 1.5 * x + rng.normal(0, 1.0, 12)[g]
                       + rng.normal(0, 0.5, g.size), "x": x, "participant_id": g})
    fit = mixed_fit(df, "y", ["x"])
    assert fit.extra["icc"] > 0.1 and fit.note == ""
    # away from the boundary the boundary warnings are dropped; the first line of each
    # other message is kept, cut at 120 characters
    assert "short message" in fit.extra["warnings"] and "L" * 120 in fit.extra["warnings"]
    assert not any("boundary" in m or "\n" in m for m in fit.extra["warnings"])
    # no subject effect at all (every subject's mean residual is 0): at the boundary
    e = rng.normal(size=g.size)
    e -= pd.Series(e).groupby(g).transform("mean").to_numpy()
    fit = mixed_fit(df.assign(y=0.5 * x + e), "y", ["x"])
    assert fit.extra["icc"] < 1e-4
    assert fit.note == ("subject variance at the boundary (0): the tasks of a subject are no "
                        "more alike than those of different subjects")
    assert "the fit may be on the boundary" in fit.extra["warnings"]


def test_reml_ratio_is_zero_when_subjects_do_not_differ():
    # every subject has the same two values: no between-subject variance at all
    y = np.tile([1.0, -1.0], 6)
    X = np.ones((12, 1))
    codes = np.repeat(np.arange(6), 2)
    assert reml_variance_ratio(y, X, codes) == 0.0


def test_belsley_checks_its_input_and_tables():
    with pytest.raises(ValueError, match="X has 2 columns, 3 names"):
        belsley(np.ones((4, 2)), ["a", "b", "c"])
    with pytest.raises(ValueError, match="a zero column or fewer rows than columns"):
        belsley(np.array([[1.0, 0.0], [2.0, 0.0], [3.0, 0.0]]), ["a", "b"])
    with pytest.raises(ValueError, match="a zero column or fewer rows than columns"):
        belsley(np.ones((1, 2)), ["a", "b"])
    # orthogonal unit columns: singular values 1, condition indexes 1, proportions identity
    b = belsley(np.array([[1.0, 1.0], [1.0, -1.0]]), ["p", "q"], add_intercept=False)
    assert b.condition_number == pytest.approx(1.0)
    t = b.table()
    assert list(t.columns) == ["dimension", "singular_value", "condition_index", "p", "q"]
    assert list(t["dimension"]) == [1, 2]
    b = belsley(np.array([[1.0], [2.0], [3.0]]), ["x"], add_intercept=True)
    assert b.names == ("intercept", "x")
    # near dependencies: the thresholds are parameters
    rng = np.random.default_rng(2)
    z = rng.normal(size=50)
    d = pd.DataFrame({"a": z, "b": z + 1e-3 * rng.normal(size=50), "c": rng.normal(size=50)})
    d.loc[0, "c"] = np.nan
    bk = belsley_of(d, ["a", "b", "c"])
    assert bk.proportions.shape == (4, 4)
    near = bk.near_dependencies()
    assert len(near) == 1 and set(near[0]["involved"]) == {"a", "b"}
    assert near[0]["dimension"] == 4
    assert bk.near_dependencies(index=1e9) == []
    assert bk.near_dependencies(index=1.0, proportion=1.01) == []


def test_pearson_p_edges():
    assert math.isnan(pearson_p(float("nan"), 10)) and math.isnan(pearson_p(0.3, 2))
    assert pearson_p(-1.0, 5) == 0.0
    assert math.isnan(pearson_p(0.5, 1)) and math.isnan(pearson_p(0.5, 0))  # no df left
    # r = 0.5, n = 6: t = 0.5 sqrt(4 / 0.75) = 2 / sqrt(3); Student's t with 4 df has
    # P(|T| < t) = t (t^2 + 6) / (t^2 + 4)^(3/2) = 11/16 there, so p = 5/16
    assert pearson_p(0.5, 6) == pytest.approx(5 / 16, rel=1e-12)


def test_correlation_matrix_counts_and_text_columns():
    df = pd.DataFrame({"a": [1.0, 2.0, 3.0, 4.0], "b": ["2", "4", "x", "8"]})
    r, p, n = correlation_matrix(df, ["a", "b"])
    assert n.loc["a", "b"] == 3 and n.loc["a", "a"] == 4
    assert r.loc["a", "b"] == pytest.approx(1.0) and p.loc["a", "b"] == 0.0
    assert r.loc["a", "a"] == pytest.approx(1.0)


def test_correlation_matrix_constant_columns_and_the_clip_at_one():
    # y = 0.7 x + 0.3 exactly; these x give a rounded r of 1 + 2^-52 before the clip
    x = [0.36, 1.3, 0.95, -0.7, -1.27]
    df = pd.DataFrame({"a": x, "k": 1.0, "c": [0.0, 0.0, 0.0, 0.0, 1.0],
                       "b": [0.7 * v + 0.3 for v in x]})
    r, p, n = correlation_matrix(df, ["a", "k", "c", "b"])
    assert r.loc["a", "b"] == 1.0 and p.loc["a", "b"] == 0.0   # clipped to [-1, 1]
    # a constant column has no correlation with anything (nor with itself); the pairs
    # after it are still computed
    assert r.loc["k"].isna().all() and r["k"].isna().all()
    assert math.isnan(p.loc["a", "k"]) and n.loc["a", "k"] == 5
    assert r.loc["a", "c"] == pytest.approx(np.corrcoef(x, df["c"])[0, 1], rel=1e-12)


def test_select_predictors_reasons():
    rng = np.random.default_rng(5)
    a = rng.normal(size=100)
    df = pd.DataFrame({"y": a + 0.1 * rng.normal(size=100), "a": a,
                       "b": a + 0.05 * rng.normal(size=100), "k": 1.0})
    sel = select_predictors(df, "y", ["b", "a", "k"])
    t = sel.table.set_index("predictor")
    kept = sel.kept[0]
    other = "a" if kept == "b" else "b"
    r = np.corrcoef(df["a"], df["b"])[0, 1]
    assert t.loc[other, "reason"] == f"|r| = {abs(r):.2f} > 0.8 with {kept}"
    assert t.loc["k", "reason"] == "constant in the data" and not t.loc["k", "kept"]
    assert t.loc["k", "r2_alone"] == 0.0
    assert list(t.columns) == ["outcome", "r2_alone", "kept", "dropped_for", "r_with_kept",
                               "reason"]
    assert set(t["outcome"]) == {"y"}
    assert math.isnan(t.loc[kept, "r_with_kept"]) and t.loc[kept, "dropped_for"] == ""
    assert t.loc[kept, "reason"] == "" and t.loc["k", "dropped_for"] == ""


def test_cluster_bootstrap_level_and_degenerate_cases():
    rng = np.random.default_rng(8)
    g = np.repeat(np.arange(10), 4)
    x = rng.normal(size=40) + rng.normal(size=10)[g]
    df = pd.DataFrame({"x": x, "y": x + rng.normal(size=40), "participant_id": g})
    wide = cluster_bootstrap_r(df, "x", "y", level=0.99, n_boot=500)
    narrow = cluster_bootstrap_r(df, "x", "y", level=0.5, n_boot=500)
    assert wide["r_lo"] < narrow["r_lo"] < narrow["r_hi"] < wide["r_hi"]
    assert wide["n"] == 40 and wide["n_groups"] == 10
    assert wide["r2"] == pytest.approx(wide["r"] ** 2)
    assert 0.0 <= wide["r2_lo"] <= wide["r2_hi"] <= 1.0
    const = cluster_bootstrap_r(df.assign(y=1.0), "x", "y")
    assert math.isnan(const["r"]) and math.isnan(const["r_lo"]) and const["n_groups"] == 10


def test_cluster_bootstrap_with_no_rows_and_with_three_subjects():
    keys = {"r", "r2", "n", "n_groups", "r_lo", "r_hi", "r2_lo", "r2_hi"}
    empty = cluster_bootstrap_r(pd.DataFrame({"x": [math.nan], "y": [1.0],
                                              "participant_id": ["a"]}), "x", "y")
    assert set(empty) == keys and empty["n"] == 0 and empty["n_groups"] == 0
    assert all(math.isnan(empty[k]) for k in keys - {"n", "n_groups"})
    # three subjects is the documented minimum for an interval
    rng = np.random.default_rng(4)
    g = np.repeat(np.arange(3), 5)
    x = rng.normal(size=15)
    df = pd.DataFrame({"x": x, "y": x + 0.5 * rng.normal(size=15), "participant_id": g})
    out = cluster_bootstrap_r(df, "x", "y", n_boot=200)
    assert out["n_groups"] == 3
    assert out["r_lo"] <= out["r_hi"] and out["r2_lo"] <= out["r2_hi"]
    assert all(np.isfinite(out[k]) for k in keys)
    two = cluster_bootstrap_r(df[df["participant_id"] < 2], "x", "y", n_boot=200)
    assert set(two) == keys and two["n_groups"] == 2
    assert all(math.isnan(two[k]) for k in ("r_lo", "r_hi", "r2_lo", "r2_hi"))


def test_belsley_of_an_exactly_dependent_design_warns_nothing():
    import warnings
    # two equal columns: a singular value of exactly 0, an infinite condition index
    X = np.array([[1.0, 1.0], [0.0, 0.0]])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        b = belsley(X, ["a", "b"])
    assert b.singular_values[-1] == 0.0
    assert b.condition_indices.tolist() == [1.0, math.inf]
    # the limit s -> 0: both coefficients have all their variance on the zero dimension
    # (BKW's proportions sum to 1 per coefficient; they were 0 before)
    np.testing.assert_allclose(b.proportions.to_numpy(), [[0.0, 0.0], [1.0, 1.0]], atol=1e-12)


def test_variable_table_units():
    assert VARIABLES["sm_hand_n"] == ("hand-load stability margin", "N")
    assert coef_unit("sm_hand_n", "intercept") == "N"
