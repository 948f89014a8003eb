"""Build the cohort report from the cohort table alone (exclusions, validation and params add
their sections when given).

``build_report`` writes, under ``out_dir``: ``report.html`` (one self-contained file: figures
as SVG data URIs, no script, nothing fetched), ``metrics.json`` (DVC metrics),
``tables/*.csv`` (every table of the report), ``figures/*.svg`` (the embedded figures) and
``plots/*.csv`` (the data of the DVC plots, ``PLOTS``). The same inputs give the same bytes.
"""

from __future__ import annotations

import hashlib
import math
from pathlib import Path

import pandas as pd

from pipeline.config import default_params
from pipeline.io.atomic import atomic_path, write_json_atomic, write_text_atomic
from pipeline.report.gains import gain_summary, gains_section
from pipeline.report.html import Raw, esc, figure, fmt_p, page, section, table
from pipeline.report.lifts import lift_recovery_html, lifts_section
from pipeline.report.methods import methods_html
from pipeline.report.seed003 import ALPHA
from pipeline.report.tables import (
    BOOTSTRAP,
    TABLES,
    CohortStats,
    cohort_statistics,
    csv_tables,
    task_summary,
)
from pipeline.report.uncertainty import UncertaintyTables, uncertainty_section
from pipeline.stats import figures as F
from pipeline.stats.regression import (
    BKW_PROPORTION,
    COLLINEARITY_R,
    MARGINS,
    Belsley,
    analysis_rows,
    coef_unit,
    derived_parameters,
    label,
    unit,
)
from pipeline.vocabulary import ABDOMINAL_ELECTRODES, BACK_ELECTRODES

__all__ = ["FIGURES", "PLOTS", "build_report", "file_digest"]

# name -> (make, title, caption); the captions say what is plotted and how.
FIGURES = {
    "fig2_task_means": (
        F.fig_task_means, "Fig. 2 (like seed 003 Fig. 2)",
        "Mean ± SD over the subjects of each sex, by task: (a) abdominal and (b) back nEMG "
        "sums (Eq. 5), (c) EMG coactivity (Eq. 6), (d) hand-load and (e) T1 stability "
        "margins. Tasks grouped by load position, hand loads 0, 5 and 10 % body weight."),
    "fig3_load_means": (
        F.fig_load_means, "Fig. 3 (like seed 003 Fig. 3)",
        "The same five measures against the hand load, one line per load position and sex "
        "(mean ± SD)."),
    "fig4_margins_vs_parameters": (
        F.fig_margins_vs_parameters, "Fig. 4 (like seed 003 Fig. 4)",
        "Hand-load (top) and T1 (bottom) stability margins against (a) force coactivity, "
        "(b) 2nd and (c) total trunk stiffness (Eq. 8, q = 5) and (d) the back nEMG sum, "
        "every subject-task, with the OLS line of all points and its R² (seed 003: 0.54 "
        "for (a) top, 0.40 for (b) top, 0.93 for (c) bottom)."),
}

# DVC plots (stage-level plot outputs): file under plots/ -> its columns and plot props.
PLOTS = {
    "sm_hand_vs_force_coactivity.csv": {
        "columns": ["participant_id", "task", "sex", "force_coactivity", "sm_hand_n"],
        "props": {"template": "scatter", "x": "force_coactivity", "y": "sm_hand_n",
                  "title": "Hand-load stability margin vs force coactivity (seed 003 Fig. 4a)",
                  "x_label": "force coactivity (1)", "y_label": "hand-load margin (N)"}},
    "sm_t1_vs_trunk_stiffness_total.csv": {
        "columns": ["participant_id", "task", "sex", "trunk_stiffness_total", "sm_t1_n"],
        "props": {"template": "scatter", "x": "trunk_stiffness_total", "y": "sm_t1_n",
                  "title": "T1 stability margin vs total trunk stiffness (seed 003 Fig. 4c)",
                  "x_label": "total trunk stiffness (N m/rad)", "y_label": "T1 margin (N)"}},
    "margins_by_task.csv": {
        "columns": ["task", "sm_hand_n_mean", "sm_t1_n_mean", "n"],
        "props": {"template": "bar_horizontal", "x": "sm_hand_n_mean", "y": "task",
                  "title": "Mean hand-load stability margin by task (seed 003 Fig. 2d)",
                  "x_label": "hand-load margin, mean (N)", "y_label": "task"}},
}

NAV = [("summary", "Seed 003 against this cohort"), ("cohort", "Cohort"),
       ("methods", "Methods"), ("parameters", "Derived parameters"),
       ("regressions", "Regressions: Tables 2-4"), ("margins", "Margins on the parameters"),
       ("correlations", "Correlations: Table 5"), ("figures", "Figures 2-4"),
       ("uncertainty", "Uncertainty")]


def file_digest(path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()[:12]


def _plabel(p: str) -> str:
    return "intercept" if p == "intercept" else label(p)


def _csv(df: pd.DataFrame, path: Path) -> None:
    with atomic_path(path) as tmp:
        df.to_csv(tmp, index=False, float_format="%.10g", lineterminator="\n")


# --- sections ---------------------------------------------------------------------------------

def _cohort_section(data: pd.DataFrame, left: pd.DataFrame, exclusions, validation,
                    source: str) -> str:
    n_sub = int(data["participant_id"].nunique())
    per = data.drop_duplicates("participant_id")
    counts = per["sex"].value_counts()
    rows = []
    for sex, name in (("F", "female"), ("M", "male")):
        g = per[per["sex"] == sex]
        if g.empty:
            continue
        rows.append([name, len(g)] + [Raw(f"{g[c].mean():.3g} ({g[c].std(ddof=1):.2g})"
                                          if len(g) > 1 else f"{g[c].mean():.3g}")
                                      for c in ("age_yr", "height_m", "mass_kg")
                                      if c in g])
    if validation is None:
        kind = ("No validation file was given, so the report does not say whether the cohort "
                "is simulated or recorded.")
    elif validation.get("available"):
        kind = ("This is the simulated demo cohort (trunkstab synth): recordings made from "
                "each subject's model with a known truth. Agreement or disagreement with "
                "seed 003 below is a property of the simulator and the model, not a finding "
                "about people.")
    else:
        kind = "No demo truth was found: the cohort is taken to be recorded data."
    excluded = 0 if exclusions is None else int((exclusions["task"] == "").sum())
    body = (f"<p>Cohort table: {esc(source)}. {n_sub} subjects included "
            f"({int(counts.get('F', 0))} female, {int(counts.get('M', 0))} male), "
            f"{len(data)} subject-tasks of the nine seed 003 tasks analysed"
            + (f", {len(left)} row(s) of the table left out (listed under Exclusions)"
               if len(left) else "")
            + (f"; {excluded} subject(s) excluded upstream" if exclusions is not None else "")
            + f".</p><p class=\"note\">{esc(kind)}</p>")
    body += "<p>Like seed 003 Table 1: mean (SD) per sex.</p>" + table(
        ["sex", "n", "age (yr)", "height (m)", "mass (kg)"], rows)
    body += "<p>Tasks (load height above L5-S1 and external moment about L5-S1, means):</p>"
    body += table(["task", "load position", "hand load (% BW)", "load height (m)",
                   "external moment (N m)", "n"], task_summary(data))
    return body


def _summary_section(stats: CohortStats) -> str:
    rows, classes = [], []
    counts = {"agrees": 0, "partly": 0, "disagrees": 0, "not estimable": 0}
    for c in stats.comparison:
        counts[c["verdict"]] = counts.get(c["verdict"], 0) + 1
    head = ["seed 003 finding", "source", "seed 003", "this cohort", "95 % interval / p",
            "verdict", "why", "mixed model", "verdict (mixed model)"]

    def row(c):
        return [Raw(esc(c["claim"]) + (f'<br><span class="small note">{esc(c["note"])}'
                                        "</span>" if c["note"] else "")),
                c["source"], c["seed"], c["cohort"], c["interval"],
                Raw(f"<b>{esc(c['verdict'])}</b>"), c["why"], c["mixed"] or "",
                c["verdict_mixed"]]

    for c in stats.comparison:
        if c["headline"]:
            rows.append(row(c))
            classes.append(c["verdict"])
    lines = []
    for c in stats.comparison:
        if c["headline"]:
            lines.append(f"<li>{esc(c['claim'])}: seed 003 {esc(c['seed'])}; this cohort "
                         f"{esc(c['cohort'])} ({esc(c['interval'])}): "
                         f"<b>{esc(c['verdict'])}</b>, {esc(c['why'])}.</li>")
    n = len(stats.comparison)
    body = (f"<p>Of the {n} findings of seed 003 compared here, {counts['agrees']} agree, "
            f"{counts['partly']} agree partly and {counts['disagrees']} disagree with this "
            f"cohort" + (f" ({counts['not estimable']} not estimable)"
                         if counts["not estimable"] else "") + ". The headline findings:</p>"
            f"<ul>{''.join(lines)}</ul>")
    body += table(head, rows, row_classes=classes)
    body += ("<p class=\"note\">The rule, fixed in advance: a correlation or R² agrees when "
             "the seed's value lies in the cohort's 95 % interval (subjects resampled, "
             f"{BOOTSTRAP['n_boot']} resamples), partly when only the sign agrees; a "
             "regression coefficient (OLS on sex, load height and external moment, like the "
             f"seed) agrees when its sign and its significance (p &lt; {ALPHA:g}) are the "
             "seed's, partly when only the sign is. The mixed-model column gives the same "
             "coefficient with a random intercept per subject.</p>")
    others = [c for c in stats.comparison if not c["headline"]]
    body += "<h3>The other findings of seed 003</h3>" + table(
        head, [row(c) for c in others], row_classes=[c["verdict"] for c in others])
    return body


def _parameters_section(df: pd.DataFrame) -> str:
    emg = df.attrs.get("emg_recompute_max_abs_diff")
    ts = df.attrs.get("stiffness_sum_max_abs_diff")
    back = ", ".join(e.replace("_", " ") for e in BACK_ELECTRODES)
    abd = ", ".join(e.replace("_", " ") for e in ABDOMINAL_ELECTRODES)
    body = (
        "<ul>"
        f"<li>Eq. 5: back muscles activity = Σ nEMG of the back electrodes ({esc(back)}); "
        f"abdominal muscles activity = Σ nEMG of the abdominal electrodes ({esc(abd)}).</li>"
        "<li>Eq. 6: EMG coactivity = Σ nEMG abdominal / Σ nEMG of all seven electrodes.</li>"
        "<li>Force coactivity: global abdominal muscle force / all global muscle force at "
        "the thorax level (the model's T11-level muscles).</li>"
        "<li>Eq. 7-8: trunk stiffness = ∂M/∂θ of the muscle moment about S1 for the T11 "
        "rotation: 1st = Σ q F r²/l (q = 5), 2nd = Σ (∂²l/∂θ²) F, total = 1st + 2nd "
        "(N m/rad).</li>"
        "<li>Predictors: external moment = hand load × its horizontal lever about L5-S1 "
        "(N m); load height = grip height above L5-S1 (m); sex coded Female = 1, Male = 2 "
        "(seed 003 Tables 2-4) and kept as a factor (F, M). With two levels the coded "
        "number and the factor give the same slope (male minus female).</li></ul>")
    checks = []
    if emg is not None:
        checks.append(f"Eq. 5-6 recomputed from the table's nEMG columns: largest difference "
                      f"to the table's own columns {emg:.2g}.")
    if ts is not None:
        checks.append(f"Eq. 8 total against 1st + 2nd: largest difference {ts:.2g} N m/rad.")
    if checks:
        body += f"<p class=\"note\">{esc(' '.join(checks))}</p>"
    return body


def _fit_table(ols: dict, mixed: dict, outcomes) -> str:
    rows = []
    summary = []
    for o in outcomes:
        a, b = ols[o], mixed[o]
        for k, r in enumerate(a.rows):
            m = b.coef(r["predictor"])
            rows.append([label(o) if k == 0 else "", _plabel(r["predictor"]),
                         coef_unit(o, r["predictor"]), r["coef"], r["std_err"],
                         fmt_p(r["p_value"]),
                         m["coef"] if m else math.nan, m["std_err"] if m else math.nan,
                         fmt_p(m["p_value"]) if m else "–"])
        e = b.extra
        notes = "; ".join(filter(None, [a.note, b.note] + [f"{p}: {why}" for p, why in
                                                          a.dropped.items()]
                                 + (e.get("warnings") or [])))
        summary.append([label(o), a.r2, a.n, e.get("r2_marginal", math.nan),
                        e.get("r2_conditional", math.nan), e.get("group_var", math.nan),
                        e.get("resid_var", math.nan), e.get("icc", math.nan),
                        e.get("n_groups", 0), Raw(f'<span class="small">{esc(notes)}</span>')])
    out = table(["outcome", "predictor", "coefficient unit", "OLS coef", "OLS SE", "OLS p",
                 "LMM coef", "LMM SE", "LMM p"], rows)
    out += table(["outcome", "OLS R²", "n", "LMM R² marginal", "LMM R² conditional",
                  "subject variance", "residual variance", "ICC", "subjects",
                  "notes"], summary)
    return out


def _belsley_table(b: Belsley | None, title: str) -> str:
    if b is None:
        return f"<p class=\"note\">{esc(title)}: not computed (too few rows or a constant " \
               "column).</p>"
    t = b.table()
    names = list(b.names)
    flagged = {d["dimension"] for d in b.near_dependencies()}
    rows, classes = [], []
    for _, r in t.iterrows():
        ci = r["condition_index"]
        rows.append([int(r["dimension"]), r["singular_value"],
                     "∞" if not math.isfinite(ci) else float(ci)]
                    + [Raw(f"<b>{r[c]:.2f}</b>") if r[c] >= BKW_PROPORTION else float(r[c])
                       for c in names])
        classes.append("disagrees" if int(r["dimension"]) in flagged else "")
    deps = b.near_dependencies()
    verdict = ("no near-dependency (condition number "
               f"{b.condition_number:.3g})" if not deps else
               "; ".join(f"dimension {d['dimension']}: condition index "
                         f"{d['condition_index']:.3g} involving "
                         f"{', '.join(_plabel(c) for c in d['involved'])}"
                         for d in deps))
    return (f"<p>{esc(title)}: {esc(verdict)}.</p>"
            + table(["dimension", "singular value", "condition index"]
                    + [_plabel(n) for n in names], rows, row_classes=classes, digits=2))


def _regressions_section(stats: CohortStats) -> str:
    body = ("<p>OLS as in seed 003 (each row: coefficient, standard error, p) beside the "
            "linear mixed model with a random intercept per subject (LMM). The predictors are "
            "sex (F = 1, M = 2), load height (m) and external moment (N m).</p>")
    body += _belsley_table(stats.belsley_task, "Collinearity of the design (BKW)")
    for key, (title, outcomes) in TABLES.items():
        body += f"<h3>{esc(title)}</h3>" + _fit_table(stats.ols[key], stats.mixed[key],
                                                      outcomes)
    return body


def _margins_section(stats: CohortStats) -> str:
    body = (f"<p>Each margin on the EMG- and model-based parameters. Seed 003's rule: of "
            f"predictors correlated with |r| &gt; {COLLINEARITY_R:g}, the one with the larger "
            "R² (of the margin on it alone) is kept; applied greedily from the largest R², so "
            "no two kept predictors correlate above the threshold. Belsley diagnostics are "
            "shown for all candidates (1st + 2nd = total trunk stiffness makes that design "
            "exactly singular) and for the kept set.</p>")
    for m in MARGINS:
        sel = stats.selections[m]
        body += f"<h3>{esc(label(m))} ({esc(unit(m))})</h3>"
        body += table(["candidate", "R² alone", "kept", "dropped for", "r with it"],
                      [[_plabel(r["predictor"]), r["r2_alone"], bool(r["kept"]),
                        _plabel(r["dropped_for"]) if r["dropped_for"] else "",
                        r["r_with_kept"]] for _, r in sel.table.iterrows()])
        body += _belsley_table(stats.belsley_candidates[m], "All seven candidates")
        body += _belsley_table(stats.belsley_kept[m], "Kept predictors")
        body += _fit_table({m: stats.margin_ols[m]}, {m: stats.margin_mixed[m]}, [m])
    return body


def _correlation_section(stats: CohortStats) -> str:
    cols = list(stats.corr_r.columns)
    rows = []
    for i, a in enumerate(cols):
        cells = []
        for j, b in enumerate(cols):
            if i == j:
                cells.append("—")
            elif j < i:
                v = stats.corr_r.loc[a, b]
                cells.append(Raw(f"<b>{v:.2f}</b>") if math.isfinite(v) and
                             stats.corr_p.loc[a, b] < ALPHA else (
                                 float(v) if math.isfinite(v) else math.nan))
            else:
                cells.append(fmt_p(stats.corr_p.loc[a, b]))
        rows.append([f"{i + 1}. {label(a)}"] + cells)
    n = int(stats.corr_n.values.max()) if stats.corr_n.size else 0
    return ("<p>Pearson correlations of all variables (like seed 003 Table 5), n = "
            f"{n} subject-tasks (pairwise complete). Lower triangle: r (bold where p &lt; "
            f"{ALPHA:g}); upper triangle: the two-sided p-value. The subject-tasks are not "
            "independent (nine per subject), so these p-values are too small; the intervals "
            "in the seed comparison resample subjects.</p>"
            + table([""] + [str(k + 1) for k in range(len(cols))], rows, cls="matrix",
                    digits=2))


def _figures_section(svgs: dict[str, str]) -> str:
    out = ""
    for name, (_, title, caption) in FIGURES.items():
        out += figure(F.data_uri(svgs[name]), alt=title, anchor=name,
                      caption=f"<b>{esc(title)}.</b> {esc(caption)}")
    return out


_RECOVERY_LABELS = {
    "l5s1_compression_n": "L5-S1 compression", "l5s1_shear_n": "L5-S1 shear",
    "sm_hand_n": "hand-load margin", "sm_t1_n": "T1 margin",
    "trunk_stiffness_total": "total trunk stiffness",
    "trunk_stiffness_first": "1st trunk stiffness",
    "trunk_stiffness_second": "2nd trunk stiffness"}
_DIFFERENCE_LABELS = {
    "none": "none (the pipeline's physiology, minimum cubed stress)",
    "rhythm": "subject-specific lumbar rhythm", "sigma_max": "per-group maximal stress",
    "passive_fibre": "passive fibre force", "coactivation": "abdominal co-activation strategy",
    "emg_nonlinearity": "EMG-to-force nonlinearity", "crosstalk": "electrode crosstalk",
    "all": "all (the demo cohort's truth)",
    "recorded": "all, recorded and ingested (the cohort's own estimates)"}


def _pct(x) -> float:
    return float("nan") if x is None else 100.0 * float(x)


def _recovery_html(rec: dict) -> str:
    rows = []
    for quantity, v in rec.get("relative", {}).items():
        if v.get("n"):
            rows.append([_RECOVERY_LABELS.get(quantity, quantity), v["n"], _pct(v["median"]),
                         _pct(v["median_abs"]), _pct(v["p90_abs"]),
                         float("nan") if v.get("pearson_r") is None else v["pearson_r"]])
    out = ("<p>Recovery by quantity: the pipeline's estimate (EMG-assisted, from the ingested "
           "recordings) against the independent truth, relative error estimate / truth - 1 "
           "over every included subject-task.</p>"
           + table(["quantity", "n", "median error %", "median |error| %",
                    "90th percentile |error| %", "Pearson r"], rows, digits=3))
    for quantity, v in rec.get("absolute", {}).items():
        if v.get("n"):
            out += (f"<p>{esc(_RECOVERY_LABELS.get(quantity, quantity))} "
                    "(can be near zero, so absolute): "
                    f"median error {v['median']:.3g}, median |error| {v['median_abs']:.3g}, "
                    f"90th percentile {v['p90_abs']:.3g} N m/rad (truth mean "
                    f"{v['mean_true']:.3g}).</p>")
    by_task = rec.get("by_task", {})
    if by_task:
        heads = ["l5s1_compression_n", "sm_hand_n", "sm_t1_n"]
        trows = [[task] + [_pct(d.get(key, {}).get("median")) for key in heads]
                 for task, d in by_task.items()]
        out += ("<p>Median relative error % by task:</p>"
                + table(["task"] + [_RECOVERY_LABELS[key] for key in heads], trows, digits=3))
    gains = rec.get("gains", {})
    if gains:
        grows = [[e, v.get("n", 0), _pct(v.get("median")), _pct(v.get("median_abs"))]
                 for e, v in gains.items()]
        out += ("<p>Electrode gains (the force-weighted median gain of the electrode's "
                "fascicles) against the truth gain, the truth force of those fascicles over "
                "the pipeline's sigma_max PCSA nEMG at the ingested nEMG:</p>"
                + table(["electrode", "n", "median error %", "median |error| %"], grows,
                        digits=3))
    return out


def _drivers_html(drv: dict) -> str:
    if not drv or not drv.get("available"):
        return ""
    heads = [key for key in ("l5s1_compression_n", "l5s1_shear_n", "sm_hand_n", "sm_t1_n",
                         "trunk_stiffness_total") if key in drv.get("drivers", {})]
    rows = []
    for variant, entry in drv["variants"].items():
        rows.append([_DIFFERENCE_LABELS.get(variant, variant)]
                    + [Raw(f"{_pct(entry.get(key, {}).get('median')):+.0f} / "
                           f"{_pct(entry.get(key, {}).get('median_abs')):.0f}")
                       if entry.get(key, {}).get("n") else "" for key in heads])
    out = ("<p>Which truth difference drives the error: for "
           f"{esc(', '.join(drv['subjects']))} the truth is generated with no difference, "
           "with each difference alone and with all of them, and the pipeline's inverse "
           "model analyses each from the nEMG a perfect ingestion would give (maximal MVCs, "
           "no noise) at the true rotations; the last row is the same subjects' estimates "
           "from their recordings. Median error % / median |error| %:</p>"
           + table(["truth difference"] + [_RECOVERY_LABELS[key] for key in heads], rows))
    lines = []
    for key in heads:
        d = drv["drivers"][key]
        if d.get("largest") is None or d.get("baseline_median_abs") is None:
            continue
        change = d["change_median_abs"][d["largest"]]
        lines.append(f"{_RECOVERY_LABELS[key]}: baseline {_pct(d['baseline_median_abs']):.0f} %"
                     f", largest change {_DIFFERENCE_LABELS.get(d['largest'], d['largest'])}"
                     f" ({_pct(change):+.0f} points)")
    if lines:
        out += "<ul>" + "".join(f"<li>{esc(x)}</li>" for x in lines) + "</ul>"
    out += ("<p>The first row's error is there before any listed difference: the truth's "
            "recruitment (minimum cubed stress) and the deep muscles the pipeline drives "
            "from surface electrodes (psoas, quadratus lumborum, latissimus; in the truth "
            "their activity is their own). The baseline, change and largest change are of "
            "the median |error|; docs/signals.md discusses them.</p>")
    return out


def _validation_section(val: dict) -> str:
    if not val.get("available"):
        return f"<p>{esc(val.get('reason', 'no validation'))}</p>"
    loads = val["loads"]
    out = ("<p>The demo cohort is simulated with a known truth from a forward model that "
           "differs from the pipeline's inverse model in documented ways (its own lumbar "
           "rhythm per subject, per-group maximal stresses, passive fibre force, an abdominal "
           "co-activation strategy per subject, EMG-to-force nonlinearity, crosstalk; a "
           "recruitment the pipeline does not use; each subject's values are in its truth "
           "file's forward_model section). These are the pipeline's errors against it.</p>")
    if val.get("recovery"):
        out += _recovery_html(val["recovery"])
    out += _drivers_html(val.get("drivers", {}))
    out += lift_recovery_html(val.get("lifts"))
    rows = []
    for col in ("l5s1_compression_n", "l5s1_shear_n"):
        v = loads[col]
        rows.append([col, loads["n"], v["error_n"]["mean"], v["error_n"]["sd"],
                     v["error_n"]["rms"], 100 * v["relative"]["mean"], v["pearson_r"]])
    out += ("<p>L5-S1 loads in newtons:</p>"
            + table(["quantity", "n", "mean error N", "sd N", "rms N", "mean error %",
                     "Pearson r"], rows))
    sig = val["signals"]["electrodes"]
    srows = [[e, s.get("relative_to_expected", {}).get("n", 0),
              100 * s.get("relative_to_expected", {}).get("mean", float("nan")),
              100 * s.get("relative_to_activation", {}).get("mean", float("nan"))]
             for e, s in sig.items()]
    out += ("<p>nEMG recovery (truth activation >= 0.05), mean relative error %, against a "
            "perfect ingestion (the envelope over the largest MVC envelope, crosstalk "
            "included) and against the truth activation (which the EMG-to-force "
            "nonlinearity and the sub-maximal MVCs separate from the nEMG):</p>")
    out += table(["electrode", "n", "vs perfect ingestion", "vs activation"], srows)
    return out


def _exclusions_section(exclusions, left: pd.DataFrame, data: pd.DataFrame) -> str:
    out = ""
    if exclusions is None:
        out += "<p class=\"note\">No exclusions file was given.</p>"
    elif len(exclusions):
        out += "<p>Excluded upstream (subject: task empty; or one task):</p>" + table(
            ["participant", "task", "stage", "reason"],
            exclusions[["participant_id", "task", "stage", "reason"]].values.tolist())
    else:
        out += "<p>No subject or task was excluded upstream.</p>"
    if len(left):
        out += "<p>Rows of the cohort table left out of the statistics:</p>" + table(
            ["participant", "task", "reason"], left.values.tolist())
    if "converged" in data.columns:
        nc = data[~data["converged"].map(lambda v: str(v).strip().lower() in ("true", "1"))]
        if len(nc):
            out += ("<p>Kept but not converged within the iteration limit (feasible; the "
                    "largest level residual is given):</p>" + table(
                        ["participant", "task", "iterations", "max residual (N m)"],
                        nc[["participant_id", "task", "iterations",
                            "max_residual_nm"]].values.tolist()))
    if "ingest_flags" in data.columns:
        flags = data["ingest_flags"].map(lambda v: "" if pd.isna(v) else str(v))
        flagged = data[flags != ""]
        if len(flagged):
            out += ("<p>Kept with ingestion flags (docs/signals.md):</p>" + table(
                ["participant", "task", "flags"],
                [[pid, task, f.replace(";", "; ")] for pid, task, f in
                 zip(flagged["participant_id"], flagged["task"], flags[flags != ""],
                     strict=True)]))
    return out


# --- outputs ----------------------------------------------------------------------------------

def _plot_frames(data: pd.DataFrame) -> dict[str, pd.DataFrame]:
    out = {}
    for name, spec in PLOTS.items():
        if name == "margins_by_task.csv":
            g = data.groupby("task", sort=False)
            frame = pd.DataFrame({"task": list(g.groups)})
            frame["sm_hand_n_mean"] = [float(g.get_group(t)["sm_hand_n"].mean())
                                       for t in frame["task"]]
            frame["sm_t1_n_mean"] = [float(g.get_group(t)["sm_t1_n"].mean())
                                     for t in frame["task"]]
            frame["n"] = [len(g.get_group(t)) for t in frame["task"]]
        else:
            frame = data[spec["columns"]].copy()
            frame["sex"] = frame["sex"].astype(str)
        out[name] = frame[spec["columns"]]
    return out


def _metrics(stats: CohortStats, data, exclusions, validation) -> dict:
    metrics = {"subjects_included": int(data["participant_id"].nunique()),
               "subject_tasks": int(len(data)),
               "subjects_excluded": 0 if exclusions is None else
               int((exclusions["task"] == "").sum())}
    if validation and validation.get("available"):
        for col in ("l5s1_compression_n", "l5s1_shear_n"):
            metrics[f"{col}_rms_error"] = validation["loads"][col]["error_n"]["rms"]
        for key, v in validation.get("recovery", {}).get("relative", {}).items():
            if v.get("n"):
                metrics[f"{key}_median_abs_rel_error"] = round(float(v["median_abs"]), 6)
                metrics[f"{key}_p90_abs_rel_error"] = round(float(v["p90_abs"]), 6)
    seed = {}
    for c in stats.comparison:
        if c["headline"]:
            v = c["cohort_value"]
            seed[c["key"]] = None if not math.isfinite(v) else round(float(v), 6)
    for verdict in ("agrees", "partly", "disagrees"):
        seed[f"findings_{verdict}"] = sum(c["verdict"] == verdict for c in stats.comparison)
    seed["findings"] = len(stats.comparison)
    metrics["seed003"] = seed
    icc = {}
    for o, fit in stats.task_fits("mixed").items():
        v = fit.extra.get("icc")
        if v is not None and math.isfinite(v):
            icc[o] = round(float(v), 6)
    metrics["lmm_icc"] = icc
    return metrics


def build_report(cohort: pd.DataFrame, *, out_dir, exclusions: pd.DataFrame | None = None,
                 validation: dict | None = None, params=None, params_source: str = "",
                 cohort_source: str = "", lifts: pd.DataFrame | None = None,
                 uncertainty: UncertaintyTables | None = None) -> dict:
    """Write the report and its files under ``out_dir``; return the metrics. ``params``: the
    processing settings stated in the methods (None: that section says so). ``lifts``: the
    per-trial lift summary (reports/lift_summary.csv; None: no lift section).
    ``uncertainty``: the uncertainty stage's tables (pipeline.report.uncertainty
    .read_uncertainty; None: no uncertainty section)."""
    out_dir = Path(out_dir)
    df = derived_parameters(cohort)
    data, left = analysis_rows(df)
    data.attrs = dict(df.attrs)
    if exclusions is not None:
        exclusions = exclusions.fillna("").astype(str)
    if data.empty:
        return _empty_report(out_dir, data, left, exclusions, validation, params,
                             params_source, cohort_source, lifts=lifts)
    stats = cohort_statistics(data)
    svgs = {name: F.render(make, data) for name, (make, _, _) in FIGURES.items()}

    gains = gain_summary(data)
    for name, frame in {**csv_tables(stats), "electrode_gains.csv": gains}.items():
        _csv(frame, out_dir / "tables" / name)
    for name, frame in _plot_frames(data).items():
        _csv(frame, out_dir / "plots" / name)
    unc_html = None
    if uncertainty is not None:
        u = (params or default_params())["uncertainty"]
        unc_html, unc_svgs, unc_csvs = uncertainty_section(
            uncertainty, interval=u["interval"], survive_fraction=u["survive_fraction"])
        svgs_out = {**svgs, **unc_svgs}
        for name, frame in unc_csvs.items():
            _csv(frame, out_dir / "tables" / name)
    else:
        svgs_out = svgs
    for name, svg in svgs_out.items():
        write_text_atomic(out_dir / "figures" / f"{name}.svg", svg)

    sections = [
        section("Seed 003 against this cohort", _summary_section(stats), anchor="summary"),
        section("Cohort", _cohort_section(data, left, exclusions, validation,
                                          cohort_source or "given as a table"),
                anchor="cohort"),
        section("Methods", _methods(params, params_source, data), anchor="methods"),
        section("Derived parameters (seed 003 Eq. 5-8)", _parameters_section(data),
                anchor="parameters"),
        section("EMG-assisted gains per electrode", gains_section(gains, data),
                anchor="gains"),
        section("Regressions on sex, load height and external moment (Tables 2-4)",
                _regressions_section(stats), anchor="regressions"),
        section("Stability margins on the EMG- and model-based parameters",
                _margins_section(stats), anchor="margins"),
        section("Correlation matrix (Table 5)", _correlation_section(stats),
                anchor="correlations"),
        section("Figures", _figures_section(svgs), anchor="figures"),
    ]
    if unc_html is not None:
        sections.append(section("How sure are the margins? Parameter uncertainty", unc_html,
                                anchor="uncertainty"))
    _write_page(out_dir, sections, validation, exclusions, left, data, lifts=lifts)
    metrics = _metrics(stats, data, exclusions, validation)
    if lifts is not None:
        metrics["lift_trials"] = int(len(lifts))
    if uncertainty is not None:
        f = uncertainty.findings
        metrics["uncertainty"] = {
            "draws": uncertainty.meta.get("draws"),
            "failed_draws": uncertainty.meta.get("failed_draws"),
            "infeasible_draws": uncertainty.meta.get("infeasible_draws"),
            "findings": int(len(f)),
            "findings_surviving": int(f["survives"].astype(bool).sum()) if len(f) else 0}
    write_json_atomic(out_dir / "metrics.json", metrics)
    return metrics


def _methods(params, params_source: str, data: pd.DataFrame) -> str:
    if params is None:
        return "<p class=\"note\">No params given: the processing settings are not stated.</p>"
    cohort_q = sorted(set(pd.to_numeric(data["q"], errors="coerce").dropna())) \
        if "q" in data else None
    return methods_html(params, source=params_source or "the given params", cohort_q=cohort_q)


def _write_page(out_dir: Path, sections: list[str], validation, exclusions, left, data, *,
                lifts: pd.DataFrame | None = None) -> None:
    nav = [n for n in NAV if any(f'id="{n[0]}"' in s for s in sections)]
    if lifts is not None:
        sections.append(section("Lifts, frame by frame", lifts_section(lifts), anchor="lifts"))
        nav.append(("lifts", "Lifts"))
    if validation is not None:
        sections.append(section("Validation against the demo truth",
                                _validation_section(validation), anchor="validation"))
        nav.append(("validation", "Validation against the demo truth"))
    sections.append(section("Exclusions and flags", _exclusions_section(exclusions, left, data),
                            anchor="exclusions"))
    nav.append(("exclusions", "Exclusions and flags"))
    intro = ("<p class=\"note\">trunkstab's reproduction of seed 003's statistics "
             "(Ghezelbash, Shirazi-Adl et al.: EMG-assisted trunk model, 40 subjects, "
             "stability margins). Tables as CSV in tables/, figures as SVG in figures/.</p>")
    write_text_atomic(out_dir / "report.html",
                      page("trunkstab cohort report", sections, nav=nav, intro=intro))


def _empty_report(out_dir, data, left, exclusions, validation, params, params_source,
                  cohort_source, *, lifts: pd.DataFrame | None = None) -> dict:
    """No analysable row (every subject excluded, or an empty table): the page says so and
    keeps the methods, validation and exclusions."""
    excluded = 0 if exclusions is None else int((exclusions["task"] == "").sum())
    sections = [
        section("Cohort", f"<p>Cohort table: {esc(cohort_source or 'given as a table')}. No "
                "subject-task of the nine seed 003 tasks to analyse: no statistics, tables or "
                "figures.</p>", anchor="cohort"),
        section("Methods", _methods(params, params_source, data), anchor="methods")]
    _write_page(out_dir, sections, validation, exclusions, left, data, lifts=lifts)
    for sub in ("tables", "figures"):
        (out_dir / sub).mkdir(parents=True, exist_ok=True)
    for name, spec in PLOTS.items():   # DVC requires every declared output
        _csv(pd.DataFrame(columns=spec["columns"]), out_dir / "plots" / name)
    metrics = {"subjects_included": 0, "subject_tasks": 0, "subjects_excluded": excluded,
               "seed003": {"findings": 0, "findings_agrees": 0, "findings_partly": 0,
                           "findings_disagrees": 0}, "lmm_icc": {}}
    write_json_atomic(out_dir / "metrics.json", metrics)
    return metrics
