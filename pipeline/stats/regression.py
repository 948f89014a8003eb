"""Cohort statistics of seed 003 (sections 2.3-2.4, Tables 2-5) and the mixed models beyond it.

- ``derived_parameters``: the analysis table. Seed 003 Eq. 5-6 (back and abdominal nEMG sums,
  EMG coactivity) recomputed from the ``nemg_<electrode>`` columns with the cohort table's own
  definition (``pipeline.cohort.emg_measures``); force coactivity and the trunk stiffness
  parts (Eq. 7-8) as the model wrote them; sex coded as in the paper (Female = 1, Male = 2,
  footnote of Tables 2-4) and as a factor; external moment and load height as numbers.
- ``ols_fit``: statsmodels OLS, one row per coefficient (``outcome predictor coef std_err
  p_value``) with the model's ``r2`` and ``n``.
- ``mixed_fit``: statsmodels MixedLM with a random intercept per subject (REML), Wald p-values,
  the subject and residual variances, the ICC and Nakagawa & Schielzeth's (2013) marginal and
  conditional R^2.
- ``belsley``: Belsley, Kuh & Welsch's (1980) collinearity diagnostics: the design matrix with
  its intercept, columns scaled to unit length and not centred, its singular values, condition
  indexes and variance-decomposition proportions.
- ``select_predictors``: seed 003's rule for predictors correlated with |r| > 0.8 (keep the one
  with the larger R^2), applied greedily (docs/stats.md).
- ``correlation_matrix``: Pearson r with two-sided p-values (Table 5), pairwise complete.
- ``cluster_bootstrap_r``: a confidence interval for r that resamples subjects, not rows (the
  nine tasks of a subject are not independent).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field

import numpy as np
import pandas as pd
from scipy import stats as sps
from scipy.optimize import minimize_scalar
from statsmodels.regression.linear_model import OLS
from statsmodels.regression.mixed_linear_model import MixedLM, MixedLMParams

from pipeline.cohort import emg_measures
from pipeline.vocabulary import ABDOMINAL_ELECTRODES, BACK_ELECTRODES, SEED_TASKS

__all__ = ["SEX_CODES", "VARIABLES", "TASK_PREDICTORS", "EMG_OUTCOMES",
           "MODEL_OUTCOMES", "STABILITY_OUTCOMES", "MARGINS", "PARAMETER_PREDICTORS",
           "CORRELATION_VARIABLES", "COLLINEARITY_R", "Fit", "Belsley", "Selection",
           "derived_parameters", "analysis_rows", "ols_fit", "mixed_fit", "reml_variance_ratio",
           "belsley", "belsley_of",
           "select_predictors", "correlation_matrix", "pearson_p", "cluster_bootstrap_r",
           "label", "unit", "coef_unit"]

# Seed 003 Tables 2-4, footnote: "Female=1; Male=2".
SEX_CODES = {"F": 1, "M": 2}
# The nine hold tasks of seed 003 (three positions x three hand loads); relaxed standing is
# the rotations' reference, not a task of the statistics.

# name -> (label, unit); "1" for dimensionless ratios; nEMG is a fraction of the MVC envelope.
VARIABLES: dict[str, tuple[str, str]] = {
    "sex_code": ("sex (F = 1, M = 2)", "1"),
    "load_height_m": ("load height above L5-S1", "m"),
    "external_moment_nm": ("external moment about L5-S1", "N m"),
    "emg_abd_sum": ("abdominal nEMG sum", "frac. of MVC"),
    "emg_back_sum": ("back nEMG sum", "frac. of MVC"),
    "emg_coactivity": ("EMG coactivity", "1"),
    "force_coactivity": ("force coactivity", "1"),
    "trunk_stiffness_first": ("1st trunk stiffness", "N m/rad"),
    "trunk_stiffness_second": ("2nd trunk stiffness", "N m/rad"),
    "trunk_stiffness_total": ("total trunk stiffness", "N m/rad"),
    "l5s1_compression_n": ("L5-S1 compression", "N"),
    "l5s1_shear_n": ("L5-S1 shear", "N"),
    "sm_hand_n": ("hand-load stability margin", "N"),
    "sm_t1_n": ("T1 stability margin", "N"),
    "critical_q": ("critical q", "1"),
}

TASK_PREDICTORS = ("sex_code", "load_height_m", "external_moment_nm")
EMG_OUTCOMES = ("emg_abd_sum", "emg_back_sum", "emg_coactivity")                  # Table 2
MODEL_OUTCOMES = ("force_coactivity", "trunk_stiffness_first", "trunk_stiffness_second",
                  "trunk_stiffness_total", "l5s1_compression_n", "l5s1_shear_n")  # Table 3
STABILITY_OUTCOMES = ("sm_hand_n", "sm_t1_n", "critical_q")                       # Table 4
MARGINS = ("sm_hand_n", "sm_t1_n")
PARAMETER_PREDICTORS = ("emg_back_sum", "emg_abd_sum", "emg_coactivity", "force_coactivity",
                        "trunk_stiffness_first", "trunk_stiffness_second",
                        "trunk_stiffness_total")
CORRELATION_VARIABLES = ("sex_code", "load_height_m", "external_moment_nm", *EMG_OUTCOMES,
                         *MODEL_OUTCOMES, *STABILITY_OUTCOMES)                     # Table 5
# Seed 003 section 2.4: "among predictors with correlation coefficient > 0.8, the one
# yielding the largest coefficient of determination in regression analysis was chosen".
COLLINEARITY_R = 0.8
# Belsley, Kuh & Welsch (1980) section 3.3: condition index >= 30 with two or more
# variance-decomposition proportions >= 0.5 marks a degrading near-dependency.
BKW_CONDITION_INDEX = 30.0
BKW_PROPORTION = 0.5


def label(name: str) -> str:
    return VARIABLES.get(name, (name, ""))[0]


def unit(name: str) -> str:
    return VARIABLES.get(name, (name, ""))[1]


def coef_unit(outcome: str, predictor: str) -> str:
    """The unit of a regression coefficient: the outcome's per the predictor's ("1" none)."""
    if predictor == "intercept":
        return unit(outcome)
    uo, up = unit(outcome), unit(predictor)
    if up == "1":
        return uo
    return f"1/{up}" if uo == "1" else f"{uo} per {up}"


_REQUIRED = ("participant_id", "sex", "task", "load_height_m", "external_moment_nm")
_NEMG = tuple(f"nemg_{e}" for e in (*BACK_ELECTRODES, *ABDOMINAL_ELECTRODES))


def derived_parameters(cohort: pd.DataFrame) -> pd.DataFrame:
    """The analysis table: the cohort table plus ``sex_code`` (F = 1, M = 2), ``sex`` as an
    ordered factor (F, M) and the seed 003 Eq. 5-6 measures recomputed from the nEMG columns
    when they are present (``attrs["emg_recompute_max_abs_diff"]`` holds the largest
    difference to the table's own columns, ``attrs["stiffness_sum_max_abs_diff"]`` that of
    Eq. 8's total against first + second). Raises ``ValueError`` naming a missing column or
    an unknown sex."""
    missing = [c for c in _REQUIRED if c not in cohort.columns]
    if missing:
        raise ValueError(f"cohort table lacks column(s) {', '.join(missing)}")
    df = cohort.copy()
    sex = df["sex"].astype(str).str.strip().str.upper()
    bad = sorted(set(sex) - set(SEX_CODES))
    if bad:
        raise ValueError(f"sex: {', '.join(bad)} not one of F, M")
    df["sex"] = pd.Categorical(sex, categories=list(SEX_CODES), ordered=True)
    df["sex_code"] = sex.map(SEX_CODES).astype(float)
    for col in VARIABLES:
        if col in df.columns and col != "sex_code":
            df[col] = pd.to_numeric(df[col], errors="coerce")
    if all(c in df.columns for c in _NEMG):
        nemg = df[list(_NEMG)].apply(pd.to_numeric, errors="coerce")
        rows = []
        for rec in nemg.to_dict("records"):
            values = {c[len("nemg_"):]: float(v) for c, v in rec.items()}
            rows.append(emg_measures(values) if all(map(math.isfinite, values.values()))
                        else dict.fromkeys(("emg_back_sum", "emg_abd_sum", "emg_coactivity"),
                                           math.nan))
        eq56 = pd.DataFrame(rows, index=df.index)
        diff = 0.0
        for col in eq56.columns:
            if col in df.columns:
                d = (eq56[col] - df[col]).abs().max()
                diff = max(diff, float(d) if np.isfinite(d) else 0.0)
            df[col] = eq56[col]
        df.attrs["emg_recompute_max_abs_diff"] = diff
    ts = ("trunk_stiffness_first", "trunk_stiffness_second", "trunk_stiffness_total")
    if all(c in df.columns for c in ts):
        d = (df[ts[0]] + df[ts[1]] - df[ts[2]]).abs().max()
        df.attrs["stiffness_sum_max_abs_diff"] = float(d) if np.isfinite(d) else 0.0
    return df


def analysis_rows(df: pd.DataFrame) -> tuple[pd.DataFrame, pd.DataFrame]:
    """(rows the statistics use, rows left out with a ``reason``): the nine seed 003 tasks of
    feasible equilibria. Non-converged but feasible rows stay in (their residual is in the
    table; the report lists them)."""
    reasons = pd.Series("", index=df.index, dtype=object)
    reasons[~df["task"].isin(SEED_TASKS)] = "not one of the nine seed 003 tasks"
    if "feasible" in df.columns:
        infeasible = ~df["feasible"].map(_truthy)
        reasons[infeasible & (reasons == "")] = "infeasible equilibrium"
    used = reasons == ""
    left = df.loc[~used, ["participant_id", "task"]].copy()
    left["reason"] = reasons[~used]
    return df.loc[used].copy(), left


def _truthy(v) -> bool:
    if isinstance(v, str):
        return v.strip().lower() in ("true", "1", "yes")
    return bool(v) if v is not None and not (isinstance(v, float) and math.isnan(v)) else False


@dataclass
class Fit:
    """One regression: ``rows`` are ``{outcome, predictor, coef, std_err, p_value, r2, n}``;
    mixed models add the variance components in ``extra``."""

    model: str
    outcome: str
    predictors: tuple[str, ...]
    rows: list[dict]
    r2: float
    n: int
    dropped: dict[str, str] = field(default_factory=dict)
    extra: dict = field(default_factory=dict)
    note: str = ""

    def coef(self, predictor: str) -> dict | None:
        return next((r for r in self.rows if r["predictor"] == predictor), None)


def _design(df: pd.DataFrame, outcome: str, predictors, group: str | None = None):
    cols = [outcome, *predictors] + ([group] if group else [])
    data = df[cols].dropna()
    dropped = {}
    keep = []
    for p in predictors:
        if data[p].nunique() < 2:
            dropped[p] = "constant in the data (one level only)"
        else:
            keep.append(p)
    X = np.column_stack([np.ones(len(data))] + [data[p].to_numpy(float) for p in keep])
    return data, keep, X, data[outcome].to_numpy(float), dropped


def _nan_fit(model, outcome, predictors, n, note, dropped=None) -> Fit:
    rows = [{"outcome": outcome, "predictor": p, "coef": math.nan, "std_err": math.nan,
             "p_value": math.nan, "r2": math.nan, "n": n} for p in ("intercept", *predictors)]
    return Fit(model, outcome, tuple(predictors), rows, math.nan, n, dropped or {}, note=note)


def ols_fit(df: pd.DataFrame, outcome: str, predictors) -> Fit:
    """OLS of ``outcome`` on ``predictors`` with an intercept (rows with a missing value
    dropped; a predictor constant in the data is dropped and named in ``dropped``)."""
    predictors = tuple(predictors)
    data, keep, X, y, dropped = _design(df, outcome, predictors)
    n = len(y)
    if n <= X.shape[1]:
        return _nan_fit("ols", outcome, predictors, n, f"n = {n}: too few rows", dropped)
    res = OLS(y, X).fit()
    r2 = float(res.rsquared)
    rows = []
    for name, b, se, p in zip(("intercept", *keep), res.params, res.bse, res.pvalues,
                              strict=True):
        rows.append({"outcome": outcome, "predictor": name, "coef": float(b),
                     "std_err": float(se), "p_value": float(p), "r2": r2, "n": n})
    return Fit("ols", outcome, predictors, rows, r2, n, dropped,
               extra={"adj_r2": float(res.rsquared_adj)})


def reml_variance_ratio(y: np.ndarray, X: np.ndarray, codes: np.ndarray) -> float:
    """The REML estimate of gamma = subject variance / residual variance of the model
    ``y = X b + u_subject + e``, from the profile REML likelihood in gamma alone (closed form
    per subject: V_i / s^2 = I + gamma J). A bounded scalar search in log gamma; 0 when the
    optimum is at the boundary. Used to start MixedLM at its optimum."""
    N, p = X.shape
    g = int(codes.max()) + 1
    n = np.bincount(codes, minlength=g).astype(float)
    xtx, xty, yty = X.T @ X, X.T @ y, float(y @ y)
    sx = np.zeros((g, p))
    np.add.at(sx, codes, X)
    sy = np.bincount(codes, weights=y, minlength=g)

    def neg_reml(gamma: float) -> float:
        w = gamma / (1.0 + n * gamma)
        a = xtx - (sx.T * w) @ sx
        b = xty - (sx.T * w) @ sy
        c = yty - float(np.sum(w * sy * sy))
        chol = np.linalg.cholesky(a)
        z = np.linalg.solve(chol, b)
        s2 = max((c - z @ z) / (N - p), 1e-300)
        return 0.5 * ((N - p) * math.log(s2) + float(np.sum(np.log1p(n * gamma)))
                      + 2.0 * float(np.sum(np.log(np.diag(chol)))))

    res = minimize_scalar(lambda lg: neg_reml(math.exp(lg)), bounds=(-20.0, 10.0),
                          method="bounded", options={"xatol": 1e-9})
    gamma = math.exp(float(res.x))
    return 0.0 if neg_reml(0.0) <= neg_reml(gamma) else gamma


def mixed_fit(df: pd.DataFrame, outcome: str, predictors, group: str = "participant_id",
              *, min_groups: int = 3) -> Fit:
    """Linear mixed model ``outcome ~ predictors + (1 | group)`` by REML (statsmodels
    MixedLM), started at the REML optimum of ``reml_variance_ratio`` (statsmodels' own start
    and optimisers can stop short near a zero subject variance). ``extra``: ``group_var``,
    ``resid_var``, ``icc``, ``r2_marginal``, ``r2_conditional`` (Nakagawa & Schielzeth
    2013), ``n_groups``, ``converged``, the REML log-likelihood ``llf`` and the optimiser's
    ``warnings``. ``r2`` is the marginal R^2."""
    predictors = tuple(predictors)
    data, keep, X, y, dropped = _design(df, outcome, predictors, group)
    n = len(y)
    codes, _ = pd.factorize(data[group].astype(str), sort=True)
    n_groups = int(codes.max()) + 1 if n else 0
    if n_groups < min_groups or n <= X.shape[1] + 1:
        return _nan_fit("mixed", outcome, predictors, n,
                        f"{n_groups} subject(s), n = {n}: random intercept not estimable",
                        dropped)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            gamma = reml_variance_ratio(y, X, codes)
            beta = np.linalg.lstsq(X, y, rcond=None)[0]
            start = MixedLMParams.from_components(fe_params=beta,
                                                  cov_re=np.array([[max(gamma, 1e-10)]]))
            res = MixedLM(y, X, groups=codes).fit(reml=True, start_params=start)
        except (np.linalg.LinAlgError, ValueError) as exc:
            return _nan_fit("mixed", outcome, predictors, n, f"MixedLM failed: {exc}",
                            dropped)
    k = X.shape[1]
    fe = np.asarray(res.fe_params, float)
    bse = np.asarray(res.bse, float)[:k]
    pv = np.asarray(res.pvalues, float)[:k]
    group_var = max(float(np.asarray(res.cov_re, float).ravel()[0]), 0.0)
    resid_var = float(res.scale)
    var_f = float(np.var(X @ fe))
    total = var_f + group_var + resid_var
    r2m = var_f / total if total > 0 else math.nan
    r2c = (var_f + group_var) / total if total > 0 else math.nan
    icc = group_var / (group_var + resid_var) if group_var + resid_var > 0 else math.nan
    rows = [{"outcome": outcome, "predictor": name, "coef": float(b), "std_err": float(se),
             "p_value": float(p), "r2": r2m, "n": n}
            for name, b, se, p in zip(("intercept", *keep), fe, bse, pv, strict=True)]
    boundary = not icc > 1e-4
    msgs = sorted({str(w.message).split("\n")[0][:120] for w in caught
                   if boundary or "on the boundary" not in str(w.message)})
    note = "subject variance at the boundary (0): the tasks of a subject are no more alike " \
        "than those of different subjects" if boundary else ""
    return Fit("mixed", outcome, predictors, rows, r2m, n, dropped, note=note, extra={
        "group_var": group_var, "resid_var": resid_var, "icc": icc, "r2_marginal": r2m,
        "r2_conditional": r2c, "n_groups": n_groups, "converged": bool(res.converged),
        "gamma_start": gamma, "llf": float(res.llf), "warnings": msgs})


@dataclass
class Belsley:
    """Belsley, Kuh & Welsch (1980) diagnostics of one design. ``proportions`` is indexed by
    the dimension (1 = largest singular value) with one column per coefficient: the share of
    that coefficient's variance associated with the dimension (each column sums to 1)."""

    names: tuple[str, ...]
    singular_values: np.ndarray
    condition_indices: np.ndarray
    proportions: pd.DataFrame

    @property
    def condition_number(self) -> float:
        return float(self.condition_indices.max())

    def near_dependencies(self, *, index: float = BKW_CONDITION_INDEX,
                          proportion: float = BKW_PROPORTION) -> list[dict]:
        """Dimensions with condition index >= ``index`` and two or more proportions >=
        ``proportion`` (BKW's degrading collinearity), with the coefficients involved."""
        out = []
        for k, ci in enumerate(self.condition_indices):
            row = self.proportions.iloc[k]
            involved = [c for c in self.names if row[c] >= proportion]
            if ci >= index and len(involved) >= 2:
                out.append({"dimension": k + 1, "condition_index": float(ci),
                            "involved": involved})
        return out

    def table(self) -> pd.DataFrame:
        t = self.proportions.copy()
        t.insert(0, "condition_index", self.condition_indices)
        t.insert(0, "singular_value", self.singular_values)
        t.insert(0, "dimension", np.arange(1, len(self.names) + 1))
        return t.reset_index(drop=True)


def belsley(X, names, *, add_intercept: bool = False) -> Belsley:
    """BKW diagnostics of the design ``X`` (rows = observations; include the intercept
    column, or pass ``add_intercept=True``). Columns are scaled to unit Euclidean length and
    not centred (BKW 1980 section 3.3); an exactly dependent design gives an infinite
    condition index."""
    X = np.asarray(X, float)
    names = tuple(names)
    if add_intercept:
        X = np.column_stack([np.ones(len(X)), X])
        names = ("intercept", *names)
    if X.ndim != 2 or X.shape[1] != len(names):
        raise ValueError(f"X has {X.shape[-1]} columns, {len(names)} names")
    norms = np.linalg.norm(X, axis=0)
    if np.any(norms == 0) or X.shape[0] < X.shape[1]:
        raise ValueError("belsley: a zero column or fewer rows than columns")
    Z = X / norms
    _, s, vt = np.linalg.svd(Z, full_matrices=False)
    with np.errstate(divide="ignore", invalid="ignore"):
        ci = np.where(s > 0, s[0] / s, np.inf)
        phi = vt.T ** 2 / s ** 2                     # phi[j, k]: coefficient j, dimension k
        pi = phi / phi.sum(axis=1, keepdims=True)
    pi = np.nan_to_num(pi, nan=0.0)
    zero = ~(s > 0)
    if zero.any():
        # an exact dependency: the limit s_k -> 0 of phi / sum(phi) gives each coefficient
        # that loads on the zero dimensions all its variance there (shared by v_jk^2)
        w = vt.T[:, zero] ** 2
        loads = w.sum(axis=1) > 0
        pi[loads] = 0.0
        pi[np.ix_(loads, zero)] = w[loads] / w[loads].sum(axis=1, keepdims=True)
    props = pd.DataFrame(pi.T, columns=list(names), index=pd.RangeIndex(1, len(names) + 1,
                                                                      name="dimension"))
    return Belsley(names, s, ci, props)


def belsley_of(df: pd.DataFrame, predictors) -> Belsley:
    """BKW diagnostics of ``intercept + predictors`` on the rows without a missing value."""
    data = df[list(predictors)].dropna()
    return belsley(data.to_numpy(float), predictors, add_intercept=True)


def pearson_p(r: float, n: int) -> float:
    """Two-sided p-value of Pearson's r under H0: rho = 0 (t = r sqrt((n-2)/(1-r^2)),
    n - 2 degrees of freedom)."""
    if n < 3 or not np.isfinite(r):
        return math.nan
    if abs(r) >= 1.0:
        return 0.0
    t = abs(r) * math.sqrt((n - 2) / (1.0 - r * r))
    return float(2.0 * sps.t.sf(t, n - 2))


def correlation_matrix(df: pd.DataFrame, columns) -> tuple[pd.DataFrame, pd.DataFrame,
                                                            pd.DataFrame]:
    """(r, p, n): Pearson correlations, two-sided p-values and pair counts, each pair on the
    rows where both values are present. A constant column gives NaN."""
    columns = list(columns)
    data = df[columns].apply(pd.to_numeric, errors="coerce").to_numpy(float)
    m = len(columns)
    r = np.full((m, m), np.nan)
    p = np.full((m, m), np.nan)
    n = np.zeros((m, m), int)
    ok = np.isfinite(data)
    for i in range(m):
        for j in range(i, m):
            both = ok[:, i] & ok[:, j]
            x, y = data[both, i], data[both, j]
            n[i, j] = n[j, i] = len(x)
            if len(x) < 2 or np.ptp(x) == 0 or np.ptp(y) == 0:
                continue
            xc, yc = x - x.mean(), y - y.mean()
            rij = float(np.dot(xc, yc) / math.sqrt(np.dot(xc, xc) * np.dot(yc, yc)))
            rij = max(-1.0, min(1.0, rij))
            r[i, j] = r[j, i] = rij
            p[i, j] = p[j, i] = pearson_p(rij, len(x))
    frame = lambda a: pd.DataFrame(a, index=columns, columns=columns)  # noqa: E731
    return frame(r), frame(p), frame(n)


@dataclass
class Selection:
    """The r > 0.8 rule for one outcome: ``kept`` predictors (in the candidates' order) and a
    table of every candidate (R^2 alone, kept, the retained predictor it was dropped for)."""

    outcome: str
    kept: tuple[str, ...]
    table: pd.DataFrame


def select_predictors(df: pd.DataFrame, outcome: str, candidates, *,
                      threshold: float = COLLINEARITY_R) -> Selection:
    """Seed 003's rule, greedily: candidates in decreasing R^2 of the outcome on each alone
    (ties: the candidates' order); a candidate is kept unless it correlates with |r| >
    ``threshold`` with one already kept, which has the larger R^2. So no two kept predictors
    correlate above the threshold, and each dropped one has a kept partner that explains more
    of the outcome. Rows with a missing outcome or candidate are dropped first."""
    candidates = tuple(candidates)
    data = df[[outcome, *candidates]].dropna()
    r, _, _ = correlation_matrix(data, [outcome, *candidates])
    r2 = {c: float(r.loc[outcome, c] ** 2) if np.isfinite(r.loc[outcome, c]) else 0.0
          for c in candidates}
    order = sorted(candidates, key=lambda c: (-r2[c], candidates.index(c)))
    kept: list[str] = []
    rows = {}
    for c in order:
        partner = next((k for k in kept if np.isfinite(r.loc[c, k])
                        and abs(r.loc[c, k]) > threshold), None)
        if partner is None and not np.isfinite(r.loc[outcome, c]):
            rows[c] = (False, "", math.nan, "constant in the data")
            continue
        if partner is None:
            kept.append(c)
            rows[c] = (True, "", math.nan, "")
        else:
            rows[c] = (False, partner, float(r.loc[c, partner]),
                       f"|r| = {abs(r.loc[c, partner]):.2f} > {threshold:g} with {partner}")
    table = pd.DataFrame([{"outcome": outcome, "predictor": c, "r2_alone": r2[c],
                           "kept": rows[c][0], "dropped_for": rows[c][1],
                           "r_with_kept": rows[c][2], "reason": rows[c][3]}
                          for c in candidates])
    return Selection(outcome, tuple(c for c in candidates if c in kept), table)


def cluster_bootstrap_r(df: pd.DataFrame, x: str, y: str, group: str = "participant_id", *,
                        n_boot: int = 2000, seed: int = 3, level: float = 0.95) -> dict:
    """Pearson r of ``x`` and ``y`` with a percentile interval from resampling whole
    subjects (``group``) with replacement: ``{r, r_lo, r_hi, r2, r2_lo, r2_hi, n,
    n_groups}``. Deterministic for a given ``seed``. With fewer than 3 subjects the
    interval is NaN."""
    data = df[[x, y, group]].dropna()
    xv, yv = data[x].to_numpy(float), data[y].to_numpy(float)
    n = len(xv)
    r = float(np.corrcoef(xv, yv)[0, 1]) if n >= 2 and np.ptp(xv) > 0 and np.ptp(yv) > 0 \
        else math.nan
    codes, _ = pd.factorize(data[group], sort=True)
    g = int(codes.max()) + 1 if n else 0
    out = {"r": r, "r2": r * r, "n": n, "n_groups": g, "r_lo": math.nan, "r_hi": math.nan,
           "r2_lo": math.nan, "r2_hi": math.nan}
    if g < 3 or not np.isfinite(r):
        return out
    # per-subject sufficient statistics; a resample's totals are counts @ sums
    sums = np.zeros((g, 6))
    for k, v in enumerate((np.ones(n), xv, yv, xv * xv, yv * yv, xv * yv)):
        sums[:, k] = np.bincount(codes, weights=v, minlength=g)
    rng = np.random.default_rng(seed)
    counts = rng.multinomial(g, np.full(g, 1.0 / g), size=n_boot)
    t = counts @ sums
    m, sx, sy, sxx, syy, sxy = t.T
    with np.errstate(divide="ignore", invalid="ignore"):
        rb = (m * sxy - sx * sy) / np.sqrt((m * sxx - sx * sx) * (m * syy - sy * sy))
    rb = rb[np.isfinite(rb)]
    a = (1.0 - level) / 2.0
    out["r_lo"], out["r_hi"] = (float(v) for v in np.quantile(rb, [a, 1.0 - a]))
    out["r2_lo"], out["r2_hi"] = (float(v) for v in np.quantile(rb * rb, [a, 1.0 - a]))
    return out
