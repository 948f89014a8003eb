"""Figures like seed 003 Figs 2-4: matplotlib (no pyplot, so no global state), SVG, byte-stable.

- Fig. 2 (``fig_task_means``): mean and SD by task and sex of the abdominal and back nEMG sums,
  the EMG coactivity and the two stability margins.
- Fig. 3 (``fig_load_means``): the same against the hand load, one line per load position and
  sex.
- Fig. 4 (``fig_margins_vs_parameters``): the hand-load and T1 margins against force
  coactivity, 2nd and total trunk stiffness and the back nEMG sum, every subject-task, with
  the OLS line and its R^2.

SVGs are made with a fixed hash salt and no date (the same data give the same bytes) and text
as paths (no font needed to view them); ``data_uri`` embeds one in the report.
"""

from __future__ import annotations

import base64
import io
import re

import matplotlib as mpl
import matplotlib.font_manager  # noqa: F401  (loads the font list once, at import)
import numpy as np
import pandas as pd
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from pipeline.stats.regression import MARGINS, label, unit
from pipeline.vocabulary import HOLD_POSTURES as POSTURES
from pipeline.vocabulary import SEED_TASKS, parse_task

__all__ = ["FIG2_VARIABLES", "FIG4_PARAMETERS", "task_means", "fig_task_means",
           "fig_load_means", "fig_margins_vs_parameters", "to_svg", "render", "data_uri",
           "axis_label"]

FIG2_VARIABLES = ("emg_abd_sum", "emg_back_sum", "emg_coactivity", "sm_hand_n", "sm_t1_n")
FIG4_PARAMETERS = ("force_coactivity", "trunk_stiffness_second", "trunk_stiffness_total",
                   "emg_back_sum")
COLORS = {"F": "#d55e00", "M": "#0072b2"}        # colour-blind safe (Okabe-Ito)
SEX_NAMES = {"F": "female", "M": "male"}
POSTURE_NAMES = {"l5s1": "at L5-S1 height", "shoulder": "at shoulder height",
                 "extended": "arms extended"}
GROUP_NAMES = {"l5s1": "L5-S1", "shoulder": "shoulder", "extended": "extended"}
MARKERS = {"l5s1": "o", "shoulder": "s", "extended": "^"}
LINESTYLES = {"l5s1": "-", "shoulder": "--", "extended": ":"}
RC = {"svg.hashsalt": "trunkstab", "svg.fonttype": "path", "font.size": 8.0,
      "axes.titlesize": 8.5, "axes.labelsize": 8.0, "legend.fontsize": 7.5,
      "xtick.labelsize": 7.5, "ytick.labelsize": 7.5, "axes.spines.top": False,
      "axes.spines.right": False, "figure.dpi": 100.0}
_PANEL = "abcdefgh"


def axis_label(name: str) -> str:
    u = unit(name)
    return f"{label(name)} ({'–' if u == '1' else u})"


def task_means(df: pd.DataFrame, variables=FIG2_VARIABLES) -> pd.DataFrame:
    """Long table: task, posture, load_pct, sex, variable, mean, sd, n (the nine seed 003
    tasks in order; a group with no value is left out)."""
    rows = []
    for task in SEED_TASKS:
        posture, load = parse_task(task)
        part = df[df["task"] == task]
        for sex in ("F", "M"):
            g = part[part["sex"] == sex]
            for v in variables:
                vals = pd.to_numeric(g[v], errors="coerce").dropna() if v in g else []
                if len(vals):
                    rows.append({"task": task, "posture": posture, "load_pct": load,
                                 "sex": sex, "variable": v, "mean": float(vals.mean()),
                                 "sd": float(vals.std(ddof=1)) if len(vals) > 1 else 0.0,
                                 "n": int(len(vals))})
    return pd.DataFrame(rows, columns=["task", "posture", "load_pct", "sex", "variable",
                                       "mean", "sd", "n"])


def _figure(width_in: float, height_in: float, nrows: int, ncols: int, **adjust):
    # a fixed layout: constrained layout draws the figure several times (about 1 s more for
    # the three figures)
    fig = Figure(figsize=(width_in, height_in))
    axes = fig.subplots(nrows, ncols, squeeze=False)
    fig.subplots_adjust(**adjust)
    return fig, axes


def fig_task_means(df: pd.DataFrame):
    """Fig. 2: bars of mean +- SD by task (grouped by load position) for females and males."""
    means = task_means(df)
    fig, axes = _figure(7.6, 5.2, 2, 3, left=0.08, right=0.99, top=0.95, bottom=0.12,
                        wspace=0.45, hspace=0.62)
    sexes = [s for s in ("F", "M") if (means["sex"] == s).any()]
    width = 0.8 / max(len(sexes), 1)
    xpos = {t: POSTURES.index(parse_task(t)[0]) * 3.7 + [0, 5, 10].index(
        int(parse_task(t)[1])) for t in SEED_TASKS}
    for k, v in enumerate(FIG2_VARIABLES):
        ax = axes.flat[k]
        sub = means[means["variable"] == v]
        for j, sex in enumerate(sexes):
            s = sub[sub["sex"] == sex]
            x = np.array([xpos[t] for t in s["task"]]) + (j - (len(sexes) - 1) / 2) * width
            ax.bar(x, s["mean"], width=width * 0.92, yerr=s["sd"], color=COLORS[sex],
                   ecolor="#333333", error_kw={"elinewidth": 0.7, "capsize": 1.5},
                   label=SEX_NAMES[sex])
        ax.set_xticks([xpos[t] for t in SEED_TASKS],
                      [f"{parse_task(t)[1]:g}" for t in SEED_TASKS])
        ax.tick_params(axis="x", length=2, pad=1.5)
        sec = ax.secondary_xaxis(-0.11)
        sec.set_xticks([POSTURES.index(p) * 3.7 + 1 for p in POSTURES],
                       [GROUP_NAMES[p] for p in POSTURES])
        sec.tick_params(axis="x", length=0, labelsize=7.0)
        sec.spines["bottom"].set_visible(False)
        sec.set_xlabel("hand load (% BW) by load position")
        ax.set_ylabel(axis_label(v))
        ax.set_title(f"({_PANEL[k]}) {label(v)}", loc="left")
    _legend_panel(axes.flat[5], [("bar", s) for s in sexes],
                  "Mean ± SD over the subjects\nof each sex and task (n: tables/\n"
                  "task_means.csv).")
    return fig


def fig_load_means(df: pd.DataFrame):
    """Fig. 3: mean +- SD against the hand load, one line per load position and sex."""
    means = task_means(df)
    fig, axes = _figure(7.6, 4.9, 2, 3, left=0.08, right=0.99, top=0.95, bottom=0.09,
                        wspace=0.42, hspace=0.45)
    sexes = [s for s in ("F", "M") if (means["sex"] == s).any()]
    offsets = {(p, s): (POSTURES.index(p) - 1) * 0.35 + (0.12 if s == "M" else -0.12)
               for p in POSTURES for s in ("F", "M")}
    for k, v in enumerate(FIG2_VARIABLES):
        ax = axes.flat[k]
        sub = means[means["variable"] == v]
        for p in POSTURES:
            for sex in sexes:
                s = sub[(sub["posture"] == p) & (sub["sex"] == sex)].sort_values("load_pct")
                if s.empty:
                    continue
                ax.errorbar(s["load_pct"] + offsets[(p, sex)], s["mean"], yerr=s["sd"],
                            color=COLORS[sex], marker=MARKERS[p], ls=LINESTYLES[p], lw=1.0,
                            ms=3.5, elinewidth=0.6, capsize=1.5)
        ax.set_xticks([0, 5, 10])
        ax.set_xlabel("hand load (% body weight)")
        ax.set_ylabel(axis_label(v))
        ax.set_title(f"({_PANEL[k]}) {label(v)}", loc="left")
    _legend_panel(axes.flat[5], [("line", s) for s in sexes] +
                  [("posture", p) for p in POSTURES],
                  "Mean ± SD over the subjects\nof each sex and task; points\noffset "
                  "sideways for readability.")
    return fig


def _legend_panel(ax, entries, note: str) -> None:
    handles = []
    for kind, key in entries:
        if kind == "bar":
            handles.append(Patch(color=COLORS[key], label=SEX_NAMES[key]))
        elif kind == "line":
            handles.append(Line2D([], [], color=COLORS[key], lw=1.5, label=SEX_NAMES[key]))
        else:
            handles.append(Line2D([], [], color="#555555", marker=MARKERS[key],
                                  ls=LINESTYLES[key], label=f"load {POSTURE_NAMES[key]}"))
    ax.axis("off")
    ax.legend(handles=handles, loc="upper left", frameon=False)
    ax.text(0.0, 0.02, note, transform=ax.transAxes, fontsize=6.8, va="bottom", color="#444444")


def fig_margins_vs_parameters(df: pd.DataFrame):
    """Fig. 4: each margin (rows) against each parameter (columns), every subject-task,
    coloured by sex, with the OLS line of all points and its R^2 and n."""
    fig, axes = _figure(9.6, 5.0, 2, 4, left=0.07, right=0.99, top=0.89, bottom=0.09,
                        wspace=0.3, hspace=0.4)
    sexes = [s for s in ("F", "M") if (df["sex"] == s).any()]
    for i, m in enumerate(MARGINS):
        for j, x in enumerate(FIG4_PARAMETERS):
            ax = axes[i, j]
            data = df[[x, m, "sex"]].dropna()
            for sex in sexes:
                s = data[data["sex"] == sex]
                ax.scatter(s[x], s[m], s=5, color=COLORS[sex], alpha=0.55, lw=0,
                           label=SEX_NAMES[sex])
            xv, yv = data[x].to_numpy(float), data[m].to_numpy(float)
            if len(xv) >= 3 and np.ptp(xv) > 0:
                b, a = np.polyfit(xv, yv, 1)
                r = np.corrcoef(xv, yv)[0, 1]
                grid = np.linspace(xv.min(), xv.max(), 2)
                ax.plot(grid, a + b * grid, color="#222222", lw=1.0, label="OLS fit")
                ax.text(0.97, 0.96, f"R² = {r * r:.2f}\nn = {len(xv)}", ha="right", va="top",
                        transform=ax.transAxes, fontsize=7.2,
                        bbox={"boxstyle": "round,pad=0.2", "fc": "white", "ec": "none",
                              "alpha": 0.8})
            ax.set_xlabel(axis_label(x))
            if j == 0:
                ax.set_ylabel(axis_label(m))
            if i == 0:
                ax.set_title(f"({_PANEL[j]}) {label(x)}", loc="left")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    if handles:
        fig.legend(handles, labels, loc="upper right", bbox_to_anchor=(0.99, 1.0),
                   ncols=len(handles), frameon=False, markerscale=2.0)
    return fig


def to_svg(fig) -> str:
    """The figure as SVG text: fixed ids, no DOCTYPE and no metadata block (no date, no
    version, nothing a browser could fetch)."""
    buf = io.BytesIO()
    with mpl.rc_context(RC):
        fig.savefig(buf, format="svg", metadata={"Date": None})
    text = buf.getvalue().decode("utf-8")
    text = re.sub(r"<!DOCTYPE[^>]*>\s*", "", text, count=1)
    return re.sub(r"\s*<metadata>.*?</metadata>", "", text, count=1, flags=re.S)


def render(make, df: pd.DataFrame) -> str:
    """``make(df)`` under the figure style, as SVG text."""
    with mpl.rc_context(RC):
        fig = make(df)
        return to_svg(fig)


def data_uri(svg: str) -> str:
    return "data:image/svg+xml;base64," + base64.b64encode(svg.encode("utf-8")).decode("ascii")
