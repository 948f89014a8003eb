"""The report's uncertainty section, from the uncertainty stage's outputs (reports/uncertainty/,
docs/uncertainty.md): the declared inputs, the intervals of the margins and the other
outputs by task (a figure and a table), the Sobol indices of the reference subject-tasks (a
figure and a table, the Morris screening beside them) and the robustness of seed 003's
findings (which keep the seed's sign in at least ``survive_fraction`` of the draws).

:func:`read_uncertainty` reads the directory (one line naming the file on a problem);
:func:`uncertainty_section` returns the HTML, the figures (SVG) and the tables (CSV) the
report writes.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from pipeline.errors import TrunkstabError
from pipeline.report.html import esc, figure, table
from pipeline.stats import figures as F
from pipeline.stats.regression import label
from pipeline.uncertainty.tables import sensitivity_table, task_table
from pipeline.vocabulary import SEED_TASKS

__all__ = ["UncertaintyTables", "UncertaintyReadError", "read_uncertainty",
           "uncertainty_section", "INTERVAL_OUTPUTS"]

# the outputs of the interval figure and table, in panel order (pipeline/uncertainty/model.py
# OUTPUTS: the margins first, as the section's question is about them)
INTERVAL_OUTPUTS = ("sm_hand_n", "sm_t1_n", "critical_q", "l5s1_compression_n",
                    "trunk_stiffness_total")
_LOG_SCALE = {"trunk_stiffness_total"}     # spans decades (q_stiffness is log-uniform)
_FILES = {"summary": "summary.csv", "findings": "findings.csv",
          "coefficients": "coefficients.csv", "sobol": "sobol.csv", "morris": "morris.csv"}


class UncertaintyReadError(TrunkstabError, ValueError):
    """An uncertainty output that cannot be read (names the file)."""


@dataclass
class UncertaintyTables:
    summary: pd.DataFrame
    findings: pd.DataFrame
    coefficients: pd.DataFrame
    sobol: pd.DataFrame
    morris: pd.DataFrame
    meta: dict = field(default_factory=dict)


def read_uncertainty(directory) -> UncertaintyTables:
    """The tables of an uncertainty run's directory (``trunkstab uncertainty --out``); an
    empty CSV (no reference subject-task: no Sobol or Morris rows) is an empty table."""
    directory = Path(directory)
    frames = {}
    for key, name in _FILES.items():
        path = directory / name
        try:
            frames[key] = pd.read_csv(path)
        except pd.errors.EmptyDataError:  # a table without rows or columns (no Sobol run)
            frames[key] = pd.DataFrame()
        except FileNotFoundError:
            raise UncertaintyReadError(f"{path}: missing (run the uncertainty stage or "
                                       "trunkstab uncertainty)") from None
        except (OSError, pd.errors.ParserError, UnicodeDecodeError) as exc:
            raise UncertaintyReadError(f"{path}: cannot read ({exc})") from None
    path = directory / "uncertainty.json"
    try:
        meta = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise UncertaintyReadError(f"{path}: missing") from None
    except (OSError, json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise UncertaintyReadError(f"{path}: cannot read ({exc})") from None
    if not isinstance(meta, dict):
        raise UncertaintyReadError(f"{path}: expected a JSON object")
    need = {"summary": {"participant_id", "task", "output", "nominal", "median", "lo", "hi",
                        "n_draws", "n_unstable", "n_infeasible"},
            "findings": {"claim", "nominal", "share_seed_sign", "share_significant",
                         "survives", "rule"}}
    for key, cols in need.items():
        missing = cols - set(frames[key].columns)
        if missing:
            raise UncertaintyReadError(f"{directory / _FILES[key]}: lacks column(s) "
                                       f"{', '.join(sorted(missing))}")
    return UncertaintyTables(**frames, meta=meta)


# ------------------------------------------------------------------------------ figures


def _task_order(tasks) -> list[str]:
    known = [t for t in SEED_TASKS if t in set(tasks)]
    return known + sorted(set(tasks) - set(known))


def fig_intervals(tt: pd.DataFrame):
    """Per output (panels) and task: the nominal value (median over the task's subjects), the
    median of the draw medians and the median interval (lo, hi)."""
    fig = Figure(figsize=(7.6, 4.9))
    axes = fig.subplots(2, 3, squeeze=False)
    fig.subplots_adjust(left=0.08, right=0.99, top=0.94, bottom=0.14, wspace=0.42,
                        hspace=0.75)
    tasks = _task_order(tt["task"])
    x = np.arange(len(tasks))
    for k, out in enumerate(INTERVAL_OUTPUTS):
        ax = axes.flat[k]
        g = tt[tt["output"] == out].set_index("task").reindex(tasks)
        lo, hi = g["lo_median"].to_numpy(float), g["hi_median"].to_numpy(float)
        med = g["draw_median"].to_numpy(float)
        ax.vlines(x, lo, hi, color="#0072b2", linewidth=2.2, alpha=0.55)
        ax.plot(x, med, "D", color="#0072b2", markersize=3.2)
        ax.plot(x, g["nominal_median"].to_numpy(float), "o", mfc="none", color="#222222",
                markersize=4.0)
        if out in _LOG_SCALE and np.nanmin(np.r_[lo, hi]) > 0:
            ax.set_yscale("log")
        ax.set_xticks(x, tasks, rotation=60, ha="right")
        ax.tick_params(axis="x", length=2, pad=1.5, labelsize=6.5)
        ax.set_ylabel(F.axis_label(out))
        ax.set_title(f"({'abcde'[k]}) {label(out)}", loc="left")
    leg = axes.flat[5]
    leg.axis("off")
    leg.legend(handles=[Line2D([], [], marker="o", mfc="none", color="#222222", ls=""),
                        Line2D([], [], marker="D", color="#0072b2", ls=""),
                        Line2D([], [], color="#0072b2", linewidth=2.2, alpha=0.55)],
               labels=["nominal analysis", "median over the draws",
                       "interval over the draws"], loc="upper left", frameon=False)
    leg.text(0.0, 0.42, "Each a median over the task's\nsubjects (tables/\n"
             "uncertainty_by_task.csv).", transform=leg.transAxes, va="top", fontsize=7.0)
    return fig


def fig_sensitivity(sobol: pd.DataFrame):
    """Sobol total-order (light) and first-order (dark) indices with their confidence
    half-widths: one row of panels per reference subject-task, one panel per output."""
    sts = list(dict.fromkeys(sobol["subject_task"]))
    outs = [o for o in INTERVAL_OUTPUTS if o in set(sobol["output"])]
    inputs = list(dict.fromkeys(sobol["input"]))
    fig = Figure(figsize=(7.6, 0.6 + 0.16 * len(inputs) * len(sts) + 0.5 * len(sts)))
    axes = fig.subplots(len(sts), len(outs), squeeze=False, sharey=True)
    fig.subplots_adjust(left=0.2, right=0.99, top=0.9, bottom=0.1, wspace=0.12, hspace=0.5)
    y = np.arange(len(inputs))
    for i, st in enumerate(sts):
        for j, out in enumerate(outs):
            ax = axes[i, j]
            g = sobol[(sobol["subject_task"] == st) & (sobol["output"] == out)]
            g = g.set_index("input").reindex(inputs)
            ax.barh(y, g["ST"].clip(lower=0), xerr=g["ST_conf"], height=0.8, color="#9ecae1",
                    ecolor="#555555", error_kw={"elinewidth": 0.5, "capsize": 1.0})
            ax.barh(y, g["S1"].clip(lower=0), height=0.4, color="#08519c")
            ax.set_xlim(0, 1.2)
            ax.axvline(1.0, color="#999999", linewidth=0.5)
            ax.set_yticks(y, inputs)
            ax.tick_params(axis="y", labelsize=6.5)
            ax.set_title(label(out) if i == 0 else "", fontsize=6.5)
            if j == 0:
                ax.set_ylabel(st, fontsize=7.0)
            if i == len(sts) - 1:
                ax.set_xlabel("Sobol index")
    axes[0, 0].invert_yaxis()  # shared: once for all panels (the inputs top-down)
    return fig


# ------------------------------------------------------------------------------ section


def _cell(r) -> str:
    if not np.isfinite(r.draw_median):
        return "–"
    return f"{r.draw_median:.3g} [{r.lo_median:.3g}, {r.hi_median:.3g}]"


def _interval_table(tt: pd.DataFrame) -> str:
    tasks = _task_order(tt["task"])
    by = {(r.task, r.output): r for r in tt.itertuples()}
    rows = []
    for t in tasks:
        cells = [_cell(by[(t, o)]) if (t, o) in by else "–" for o in INTERVAL_OUTPUTS]
        any_out = next((by[(t, o)] for o in INTERVAL_OUTPUTS if (t, o) in by), None)
        rows.append([t, *cells, 100 * any_out.share_unstable if any_out else np.nan,
                     100 * any_out.share_infeasible if any_out else np.nan])
    return table(["task", *[label(o) for o in INTERVAL_OUTPUTS], "unstable draws %",
                  "infeasible draws %"], rows, digits=3)


def _inputs_table(meta: dict) -> str:
    rows = []
    for name, d in (meta.get("inputs") or {}).items():
        args = ", ".join(f"{a:g}" for a in d.get("args", []))
        per = f" per {d['per']}" if d.get("per") else ""
        rows.append([name, f"{d.get('dist', '?')} ({args})", f"{d.get('level', '?')}{per}",
                     d.get("source", "")])
    return table(["input", "law (parameters)", "varies per", "source"], rows)


def _findings_table(fd: pd.DataFrame) -> str:
    rows = [[r.claim, r.nominal, 100 * r.share_seed_sign,
             "–" if pd.isna(r.share_significant) else 100 * r.share_significant,
             "yes" if bool(r.survives) else "no", r.rule] for r in fd.itertuples()]
    return table(["seed 003 finding", "nominal", "draws with the seed's sign %",
                  "draws significant %", "survives", "rule"], rows, digits=3)


def _screening_html(morris: pd.DataFrame) -> str:
    if morris.empty or "kept_for_sobol" not in morris:
        return ""
    dropped = morris[~morris["kept_for_sobol"].astype(bool)]
    if dropped.empty:
        return ("<p>Morris screening kept every input group for the Sobol indices.</p>")
    names = ", ".join(sorted(set(dropped["input"])))
    return (f"<p>Morris screening (tables/uncertainty_morris.csv) pooled the groups with the "
            f"smallest effects into one Sobol group <code>(screened out)</code>: "
            f"{esc(names)}.</p>")


def uncertainty_section(u: UncertaintyTables, *, interval: float, survive_fraction: float
                        ) -> tuple[str, dict[str, str], dict[str, pd.DataFrame]]:
    """``(html, {figure name: svg}, {csv name: table})`` of the section; ``interval`` and
    ``survive_fraction``: the run's params ``uncertainty`` (stated in the text)."""
    meta = u.meta
    tt = task_table(u.summary)
    svgs = {"uncertainty_intervals": F.render(fig_intervals, tt)}
    csvs = {"uncertainty_by_task.csv": tt, "uncertainty_findings.csv": u.findings,
            "uncertainty_coefficients.csv": u.coefficients}
    n_find = len(u.findings)
    n_surv = int(u.findings["survives"].astype(bool).sum()) if n_find else 0
    out = (f"<p>Each subject-task analysed again under {esc(meta.get('draws', '?'))} draws "
           f"of the declared input laws ({esc(meta.get('sampler', '?'))} design, seed "
           f"{esc(meta.get('seed', '?'))}): {esc(meta.get('analyses', '?'))} analyses of "
           f"{esc(meta.get('subject_tasks', '?'))} subject-tasks, "
           f"{esc(meta.get('failed_draws', '?'))} failed and "
           f"{esc(meta.get('infeasible_draws', '?'))} infeasible draws (left out of the "
           f"intervals), on {esc(meta.get('workers', '?'))} Dask worker(s). Not seed 003's "
           "cohort: this model on this cohort under the laws below (docs/uncertainty.md; the "
           "draws and every table under <code>reports/uncertainty/</code>).</p>")
    out += "<h3>Declared inputs</h3>" + _inputs_table(meta)
    out += (f"<h3>Intervals by task</h3><p>Per task: the median over its subjects of the "
            f"nominal value, of the draws' median and of the {100 * interval:.0f} % interval's "
            "ends (median [lo, hi]). A margin is 0 in a draw whose q lies below the trunk's "
            "critical q (unstable): the share of such draws is the column beside.</p>")
    out += figure(F.data_uri(svgs["uncertainty_intervals"]), alt="uncertainty intervals",
                  anchor="fig-uncertainty-intervals",
                  caption="Nominal values, draw medians and intervals by task.")
    out += _interval_table(tt)
    out += "<h3>Global sensitivity</h3>"
    if u.sobol.empty:
        out += ("<p>No reference subject-task (params "
                "<code>uncertainty.sensitivity.subject_tasks</code> empty): no Sobol "
                "indices.</p>")
    else:
        svgs["uncertainty_sensitivity"] = F.render(fig_sensitivity, u.sobol)
        st = sensitivity_table(u.sobol, "ST")
        csvs["uncertainty_sobol.csv"] = u.sobol
        csvs["uncertainty_morris.csv"] = u.morris
        out += ("<p>Sobol first-order (S1: the share of an output's variance due to the "
                "input alone) and total-order indices (ST: with all its interactions), with "
                "their bootstrap confidence half-widths, at the reference subject-tasks. An "
                "index whose half-width exceeds about 0.5 is not resolved at this sample "
                "size.</p>")
        out += _screening_html(u.morris)
        out += figure(F.data_uri(svgs["uncertainty_sensitivity"]),
                      alt="Sobol indices", anchor="fig-uncertainty-sensitivity",
                      caption="Sobol indices: total-order (light bars, with the confidence "
                              "half-width) and first-order (dark).")
        out += "<p>Total-order indices (± confidence half-width):</p>" + table(
            ["subject-task", "input", *[label(c) for c in st.columns[2:]]],
            st.to_numpy().tolist())
        notes = u.sobol[u.sobol["note"].notna() & (u.sobol["note"].astype(str) != "")] \
            if "note" in u.sobol else u.sobol.iloc[:0]
        if len(notes):
            out += "<p class=\"note\">" + "; ".join(
                sorted({f"{r.subject_task} {r.output}: {r.note}" for r in notes.itertuples()}
                       )) + "</p>"
    out += (f"<h3>Seed 003's findings under the uncertainty</h3><p>{n_surv} of {n_find} "
            "findings survive: the nominal cohort has the seed's sign and at least "
            f"{100 * survive_fraction:.0f} % of the draws do (a finding of "
            "no significant effect: that share of draws not significant). The coefficients "
            "of Tables 2-4 with their sign stability: "
            "tables/uncertainty_coefficients.csv.</p>")
    out += _findings_table(u.findings)
    return out, svgs, csvs
